"""Foundation timing: the default scene at 1280×720 with readback, beside this machine's floor.

    python benchmarks/foundation.py [--frames 9] [--size 1280x720] [--adapter auto]

Frame = upload (view, instances, lights) + every pass + readback of the final
image to numpy. Median of ``--frames`` frames after 2 warm-up frames; the floor
is clear + one full-screen draw + readback of the same size, timed the same way.
``thread_ms`` is the Python main thread's CPU time per frame (time.thread_time).
"""

from __future__ import annotations

import argparse
import statistics
import time



def timed(fn, frames: int, warmup: int = 2):
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(frames):
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    return statistics.median(wall) * 1e3, min(wall) * 1e3, max(wall) * 1e3, statistics.median(cpu) * 1e3


def floor_frame(gpu, size):
    """clear + full-screen triangle + readback: the least a frame can cost here."""
    import wgpu

    from prepass.gpu.readback import encode_copy
    from prepass.shaders import shader_module

    src = """
#include "lib/fullscreen.wgsl"
@vertex fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f { return fullscreen_position(vi, 0.0); }
@fragment fn fs_main() -> @location(0) vec4f { return vec4f(0.25, 0.5, 0.75, 1.0); }
"""
    dev = gpu.device
    mod = shader_module(gpu, "<floor>", source=src)
    pipe = dev.create_render_pipeline(
        layout=dev.create_pipeline_layout(bind_group_layouts=[]),
        vertex={"module": mod, "entry_point": "vs_main"},
        fragment={"module": mod, "entry_point": "fs_main", "targets": [{"format": "rgba8unorm"}]},
        primitive={"topology": "triangle-list"},
    )
    tex = dev.create_texture(size=(size[0], size[1], 1), format="rgba8unorm",
                             usage=wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC)
    view = tex.create_view()

    def frame():
        enc = dev.create_command_encoder()
        rp = enc.begin_render_pass(color_attachments=[{"view": view, "load_op": "clear", "store_op": "store",
                                                       "clear_value": (0, 0, 0, 1)}])
        rp.set_pipeline(pipe)
        rp.draw(3)
        rp.end()
        rb = encode_copy(dev, enc, tex, "rgba8unorm", size)
        dev.queue.submit([enc.finish()])
        return rb.to_numpy()

    return frame


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=9)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--adapter", default=None)
    a = ap.parse_args()
    size = tuple(int(x) for x in a.size.split("x"))

    from prepass import default_scene
    from prepass.gpu import get_gpu
    from prepass.renderers import LightPrePassRenderer

    gpu = get_gpu(a.adapter)
    sf = default_scene()
    r = LightPrePassRenderer(gpu)
    scene_t = timed(lambda: r.render(sf.scene, size, ("color",)), a.frames)
    floor_t = timed(floor_frame(gpu, size), a.frames)
    print(f"adapter: {gpu.describe()}")
    print(f"size {size[0]}x{size[1]}, {a.frames} frames after 2 warm-up, readback included")
    c = sf.scene.lights.counts
    print(f"{'frame':<34} {'median ms':>10} {'min':>8} {'max':>8} {'thread ms':>10}")
    print(f"{'default scene (lightprepass)':<34} {scene_t[0]:10.1f} {scene_t[1]:8.1f} {scene_t[2]:8.1f} {scene_t[3]:10.2f}")
    print(f"{'floor (clear+fullscreen+readback)':<34} {floor_t[0]:10.1f} {floor_t[1]:8.1f} {floor_t[2]:8.1f} {floor_t[3]:10.2f}")
    print(f"ratio scene/floor: {scene_t[0] / floor_t[0]:.1f}x  "
          f"({sf.scene.object_count} objects, {len(sf.scene.meshes)} meshes, lights {c})")


if __name__ == "__main__":
    main()
