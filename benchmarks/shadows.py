"""Shadow-map cache speed (docs/shadows.md): 64 shadowed spot/point lights and a 4-cascade sun.

    python benchmarks/shadows.py [--frames 7] [--size 1280x720] [--lights 64] [--renderer lightprepass]
                                 [--adapter auto] [--json out.json]

The scene (:func:`shadow_bench_scene`): a 40 m floor, an 8 × 8 grid of boxes, spheres and
supershapes 2.5 m apart, a sun with 4 cascades (2048², shadow distance 50 m), and ``--lights``
shadowed lights over the grid — half spot lights, a quarter cube-map and a quarter
dual-paraboloid point lights (fixed seed) — seen from above at 1280×720.

Modes, each timed like ``prepass bench`` (2 warm-up frames, then the median of ``--frames``
frames, readback of the final image included, with timestamp queries off; the per-pass GPU times
come from a twin renderer that runs the same frames with them on, where the adapter has them):

    warm      the cache as it is meant to run: a static scene and camera, every map reused
    rerender  every map drawn again every frame (``cache=False``: 4 cascades + every atlas tile)
    moving    one object moves every frame: only the maps whose frustum it is in are drawn
    none      the same scene with both shadow passes disabled (what the shadows cost in total)
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

SEED = 20240611


def shadow_bench_scene(n_lights: int = 64, seed: int = SEED):
    from prepass.geometry import PRESETS, box, plane, supershape, uv_sphere
    from prepass.scene import Camera, Material, Scene

    rng = np.random.default_rng(seed)
    scene = Scene(ambient=(0.004, 0.004, 0.005), ev100=1.5)
    scene.camera = Camera(position=(0.0, 16.0, 19.0), target=(0.0, 0.0, -1.0), fov_deg=50, near=0.1)
    scene.add(plane((40, 40)), Material((0.55, 0.55, 0.55), (0.05,) * 3, 16))
    meshes = [box((1.0, 1.2, 1.0)), uv_sphere(0.6, (32, 16)),
              supershape(*PRESETS[list(PRESETS)[3]], segments=(48, 24))]
    xs = (np.arange(8) - 3.5) * 2.5
    for i, x in enumerate(xs):
        for j, z in enumerate(xs):
            k = (i + j) % 3
            albedo = tuple(rng.uniform(0.2, 0.9, 3))
            scene.add(meshes[k], Material(albedo, (0.2,) * 3, 32), position=(x, 0.6, z),
                      rotation_deg=(0, float(rng.uniform(0, 360)), 0))
    scene.lights.add_directional((0.9, -0.8, 0.35), (1.0, 0.93, 0.85), 6.0, shadows=True)
    n_spot = n_lights // 2
    n_point = n_lights - n_spot
    cells = rng.permutation(64)
    cx, cz = xs[cells % 8], xs[cells // 8]
    spot_pos = np.c_[cx[:n_spot] + 1.25, rng.uniform(3.5, 5.0, n_spot), cz[:n_spot] + 1.25]
    spot_dir = np.c_[rng.uniform(-0.3, 0.3, n_spot), -np.ones(n_spot), rng.uniform(-0.3, 0.3, n_spot)]
    scene.lights.add_spots(spot_pos, spot_dir, rng.uniform(0.4, 1.0, (n_spot, 3)), 10.0, 8.0,
                           rng.uniform(20, 30, n_spot), rng.uniform(35, 50, n_spot), shadows=True)
    pt = cells[n_spot:n_spot + n_point] if n_spot + n_point <= 64 else rng.integers(0, 64, n_point)
    point_pos = np.c_[xs[pt % 8] - 1.25, rng.uniform(1.5, 2.5, n_point), xs[pt // 8] - 1.25]
    kinds = ["cube" if i % 2 == 0 else "paraboloid" for i in range(n_point)]
    scene.lights.add_points(point_pos, rng.uniform(0.4, 1.0, (n_point, 3)), 4.0, 5.0, shadows=True,
                            shadow_kind=kinds)
    return scene


def time_frames(fn, frames: int, warmup: int = 2):
    for _ in range(warmup):
        fn()
    wall, cpu, out = [], [], []
    for _ in range(frames):
        t0, c0 = time.perf_counter(), time.thread_time()
        out.append(fn())
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    return wall, cpu, out


def run(n_lights=64, size=(1280, 720), frames=7, renderer="lightprepass", adapter=None, log=print) -> list[dict]:
    from prepass.bench import make_renderer
    from prepass.gpu.device import get_gpu

    gpu = get_gpu(adapter)
    log(f"adapter: {gpu.describe()}")
    records = []
    for mode in ("warm", "rerender", "moving", "none"):
        def frames_of(timestamps: bool):
            """A fresh scene and renderer for ``mode``; returns its frame function."""
            scene = shadow_bench_scene(n_lights)
            r = make_renderer(renderer, gpu, timestamps=timestamps)
            r.update("csm", cascades=4, resolution=2048, max_distance=50.0)
            if mode == "rerender":
                r.update("csm", cache=False)
                r.update("shadow_atlas", cache=False)
            if mode == "none":
                r.update("csm", enabled=False)
                r.update("shadow_atlas", enabled=False)
            step = [0]

            def frame():
                if mode == "moving":
                    step[0] += 1
                    scene.move([1], translations=[(-8.75 + 0.05 * step[0], 0.6, -8.75)])
                return r.render(scene, size, ("color",))

            return frame

        wall, cpu, results = time_frames(frames_of(False), frames)  # what is timed: no timestamp queries
        stats = [res.stats for res in results]
        _, _, twins = time_frames(frames_of(True), frames)  # the same frames, instrumented
        per = [res.stats.get("gpu_ms") for res in twins]
        gpu_ms = None
        if per and all(per):
            names = list(dict.fromkeys(k for p in per for k in p))  # every pass any frame reported
            gpu_ms = {k: statistics.median(p.get(k, 0.0) for p in per) for k in names}
        sh = stats[-1].get("shadows", {})
        rec = {"mode": mode, "renderer": renderer, "lights": n_lights, "size": list(size),
               "median_ms": statistics.median(wall) * 1e3, "min_ms": min(wall) * 1e3, "max_ms": max(wall) * 1e3,
               "cpu_ms": statistics.median(cpu) * 1e3, "draw_calls": stats[-1]["draw_calls"], "gpu_ms": gpu_ms,
               "shadows": {k: (float(v) if isinstance(v, float) else v) for k, v in sh.items()},
               "adapter": gpu.describe()}
        records.append(rec)
        maps_ms = (gpu_ms or {}).get("csm", 0.0) + (gpu_ms or {}).get("shadow_atlas", 0.0)
        g = f", GPU {sum(gpu_ms.values()):.1f} ms (shadow passes {maps_ms:.1f})" if gpu_ms else ""
        log(f"{mode:>9}: {rec['median_ms']:7.1f} ms (min {rec['min_ms']:.1f}, max {rec['max_ms']:.1f}), "
            f"CPU {rec['cpu_ms']:.1f} ms, {rec['draw_calls']} draws{g}; shadows {sh}")
    return records


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=7)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--lights", type=int, default=64)
    ap.add_argument("--renderer", default="lightprepass")
    ap.add_argument("--adapter", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.lower().split("x"))
    records = run(a.lights, (w, h), a.frames, a.renderer, a.adapter)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(records, f, indent=2)
        print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
