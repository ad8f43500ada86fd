"""Two-phase GPU occlusion culling of the geometry pass (passes/occlusion.wgsl).

What it owns: the per-frame slot tables (object and run of every slot the render
queue sorted, the objects' view-space bounding spheres, the runs), the indirect
draw records and the slot remap they index, the per-object visibility kept on
the GPU across frames, and the min-depth pyramid.

A geometry pass with occlusion culling records:

1. ``split`` — the objects visible last frame become each run's phase-1 list;
2. its render pass with the phase-1 indirect draws (one per run);
3. ``cull`` — the pyramid of that depth, then every object's sphere against it: the
   visible objects that phase 1 did not draw become the phase-2 lists, and the
   visibility of every object is updated for the next frame;
4. a second render pass (load, not clear) with the phase-2 draws.

Every later pass of the frame that draws meshes (``common.draw_meshes``) draws both
phases: ``data.draw_phases`` says which phases exist this frame, and the mesh
bind group's ``remap`` (binding 7) is this culler's remap instead of the identity.
The test is conservative, so the frame's image is that of drawing every object.

Needs the ``indirect-first-instance`` feature (the records' first instance is a
slot offset); without it the passes draw everything directly.
"""

from __future__ import annotations

import numpy as np

from ..gpu.buffers import DynamicBuffer, bind_entries
from .common import (RECORD_BYTES, bind_group_layout, dispatch_rows, indexed_records, pipeline_layout, storage_entry,
                     texture_entry, uniform_entry)

SHADER = "passes/occlusion.wgsl"
FEATURE = "indirect-first-instance"
MAX_LEVELS = 16  # pyramid levels (level 0 up to 65536 px wide)


def supported(gpu) -> bool:
    return FEATURE in gpu.features


def record_offset(phase: int, run: int, runs: int) -> int:
    """Byte offset of run ``run``'s record of phase ``phase`` (0 or 1) among ``runs`` runs: the
    records are phase-major, so consecutive runs' records of one phase are consecutive — one
    multi-draw (common.draw_meshes)."""
    return (phase * runs + run) * RECORD_BYTES


def pyramid_levels(size) -> list[tuple[int, int, int]]:
    """(offset, width, height) of every pyramid level for a viewport: level 0 is the viewport
    halved rounding up (each texel the min of a 2×2 pixel block), each next level halves rounding
    down (its last texels take the odd remainder), down to 1×1."""
    w, h = max(1, -(-int(size[0]) // 2)), max(1, -(-int(size[1]) // 2))
    out, off = [], 0
    while True:
        out.append((off, w, h))
        off += w * h
        if (w, h) == (1, 1) or len(out) == MAX_LEVELS:
            return out
        w, h = max(1, w // 2), max(1, h // 2)


class OcclusionCuller:
    def __init__(self, gpu):
        import wgpu

        self.gpu = gpu
        dev = gpu.device
        s = wgpu.BufferUsage.STORAGE
        self.slots = DynamicBuffer(dev, s, "occlusion-slots")
        self.spheres = DynamicBuffer(dev, s, "occlusion-spheres")
        self.runs = DynamicBuffer(dev, s, "occlusion-runs")
        self.args = DynamicBuffer(dev, s | wgpu.BufferUsage.INDIRECT | wgpu.BufferUsage.COPY_SRC, "occlusion-args")
        self.remap = DynamicBuffer(dev, s, "occlusion-remap")
        self.visibility = DynamicBuffer(dev, s | wgpu.BufferUsage.COPY_SRC, "occlusion-visibility")
        self.params = dev.create_buffer(label="occlusion-params", size=32 + 16 * MAX_LEVELS,
                                        usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self._visibility_key = None
        self._hzb = None  # (levels, pyramid buffer, per-level uniforms)
        self._groups = {}
        self.n = 0
        self.dispatch_width = None  # workgroups per row of the per-slot grids (None: the device limit; tests)

    # -- per frame ---------------------------------------------------------------------------------
    def prepare(self, data, size, scene_key) -> None:
        """Upload this frame's slot tables and fresh indirect records (instance counts 0)."""
        order = data.order
        n = len(order)
        runs = data.draw_rows  # texture set, mesh, first, count, mirrored
        self.n = n
        run_of_slot = np.repeat(np.arange(len(runs), dtype=np.uint32), runs[:, 3])
        self.slots.write(np.stack([order.astype(np.uint32), run_of_slot], axis=1))
        centres, radii = data.spatial.world_spheres
        view = data.view_matrix
        c = centres[order] @ view[:3, :3].T + view[:3, 3]
        r = radii[order] * np.sqrt((view[:3, :3] ** 2).sum(axis=0).max())  # the view is rigid; stay safe
        self.spheres.write(np.concatenate([c, r[:, None]], axis=1).astype(np.float32))
        self.runs.write(runs[:, 2:4].astype(np.uint32))
        # phase-major (record_offset), instance counts 0 (the cull appends), phase 2's slots after n
        self.args.write(np.concatenate([indexed_records(data.mesh_ranges, runs[:, 1], 0, runs[:, 2]),
                                        indexed_records(data.mesh_ranges, runs[:, 1], 0, n + runs[:, 2])]))
        self.remap.reserve(8 * max(n, 1))
        objects = data.scene.object_count
        key = (scene_key, objects)
        if key != self._visibility_key:  # a new scene or other objects: everything was "visible"
            self.visibility.write(np.ones(max(objects, 1), np.uint32))
            self._visibility_key = key
        levels = pyramid_levels(size)
        p = np.zeros(8 + 4 * MAX_LEVELS, np.uint32)
        p[0:3] = (n, len(runs), len(levels))
        p[4:8] = (size[0], size[1], *levels[0][1:])
        p[8:8 + 4 * len(levels)] = np.array([(o, w, h, 0) for o, w, h in levels], np.uint32).reshape(-1)
        self.gpu.device.queue.write_buffer(self.params, 0, p)
        self._ensure_pyramid(levels)

    def _ensure_pyramid(self, levels) -> None:
        import wgpu

        if self._hzb is not None and self._hzb[0] == levels:
            return
        o, w, h = levels[-1]
        dev = self.gpu.device
        buf = dev.create_buffer(label="occlusion-pyramid", size=4 * (o + w * h),
                                usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
        level_uniforms = []
        for i in range(len(levels)):
            u = dev.create_buffer(label=f"occlusion-level-{i}", size=16,
                                  usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
            dev.queue.write_buffer(u, 0, np.array([i, 0, 0, 0], np.uint32))
            level_uniforms.append(u)
        self._hzb = (levels, buf, level_uniforms)
        self._groups.clear()

    # -- pipelines and bind groups -----------------------------------------------------------------
    def _layouts(self):
        import wgpu

        gpu, c = self.gpu, wgpu.ShaderStage.COMPUTE
        rw = {"type": "storage"}
        main = bind_group_layout(gpu, "occlusion", [
            uniform_entry(0, c), uniform_entry(1, c), storage_entry(2, c), storage_entry(3, c), storage_entry(4, c),
            {"binding": 5, "visibility": c, "buffer": rw}, {"binding": 6, "visibility": c, "buffer": rw},
            {"binding": 7, "visibility": c, "buffer": rw}, storage_entry(8, c)])
        hzb = bind_group_layout(gpu, "occlusion-hzb", [
            texture_entry(9, c, "depth"), {"binding": 10, "visibility": c, "buffer": rw}, uniform_entry(11, c),
            uniform_entry(12, c)])
        return main, hzb

    def _pipeline(self, entry, layouts):
        from ..shaders.compose import shader_module

        gpu = self.gpu
        layout = pipeline_layout(gpu, f"occlusion-{entry}", layouts)
        return gpu.caches.pipelines.get(("occlusion", entry, id(layout)), lambda: gpu.device.create_compute_pipeline(
            label=f"occlusion-{entry}", layout=layout,
            compute={"module": shader_module(gpu, SHADER), "entry_point": entry}))

    def _main_group(self, data, layout):
        bufs = (data.view_buffer, self.params, self.slots.buffer, self.spheres.buffer, self.runs.buffer,
                self.visibility.buffer, self.args.buffer, self.remap.buffer, self._hzb[1])
        key = ("main", *bufs)
        if key not in self._groups:
            if len(self._groups) > 64:
                self._groups.clear()
            self._groups[key] = self.gpu.device.create_bind_group(layout=layout, entries=bind_entries(bufs))
        return self._groups[key]

    def _hzb_group(self, layout, depth_view, level: int):
        _levels, buf, uniforms = self._hzb
        key = ("hzb", depth_view, level)
        if key not in self._groups:
            if len(self._groups) > 64:  # depth views of other frames (the texture pool's): bounded
                self._groups.clear()
            self._groups[key] = self.gpu.device.create_bind_group(
                layout=layout, entries=bind_entries({9: depth_view, 10: buf, 11: uniforms[level], 12: self.params}))
        return self._groups[key]

    # -- recording ---------------------------------------------------------------------------------
    def _dispatch_slots(self, cp) -> None:
        """One invocation per slot, 64 to a workgroup, the workgroups in rows of the device's
        per-dimension limit (occlusion.wgsl slot_index)."""
        cp.dispatch_workgroups(*dispatch_rows(self.gpu, -(-max(self.n, 1) // 64), self.dispatch_width), 1)

    def record_split(self, ctx, encoder) -> None:
        main, _hzb = self._layouts()
        cp = ctx.begin_compute_pass(encoder, label="occlusion split")
        cp.set_pipeline(self._pipeline("cs_split", [main]))
        cp.set_bind_group(0, self._main_group(ctx.data, main))
        self._dispatch_slots(cp)
        cp.end()

    def record_cull(self, ctx, encoder, depth_view) -> None:
        main, hzb = self._layouts()
        levels = self._hzb[0]
        cp = ctx.begin_compute_pass(encoder, label="occlusion cull")
        for level, (_o, w, h) in enumerate(levels):
            cp.set_pipeline(self._pipeline("cs_hzb_depth" if level == 0 else "cs_hzb_down", [hzb]))
            cp.set_bind_group(0, self._hzb_group(hzb, depth_view, level))
            cp.dispatch_workgroups(-(-w // 8), -(-h // 8), 1)
        cp.set_pipeline(self._pipeline("cs_cull", [main]))
        cp.set_bind_group(0, self._main_group(ctx.data, main))
        self._dispatch_slots(cp)
        cp.end()

    # -- inspection (tests, stats) -----------------------------------------------------------------
    def read_counts(self) -> np.ndarray:
        """(runs, 2) instance counts of the last frame's phase-1 and phase-2 draws (a GPU readback)."""
        from ..gpu.readback import read_buffer

        rec = read_buffer(self.gpu.device, self.args.buffer, np.uint32)
        runs = self.runs.nbytes // 8
        return rec[: runs * 10].reshape(2, runs, 5)[:, :, 1].T.copy()
