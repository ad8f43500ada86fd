"""GPU skinning: the scene's skinned meshes posed into the mesh vertex buffer, once per frame.

What it owns: ``SkinBuffers`` — the bind-pose records of every skinned vertex (position, normal,
tangent, weights, joints and where its mesh's palette starts), the palettes of all skinned meshes
in one buffer (written once per frame, when a pose changed), and each skinned vertex's position
in the previous frame — and ``SkinningPass``, the first pass of every renderer, which dispatches
``passes/skinning.wgsl cs_skin`` over all skinned vertices at once.

``renderers/scene_data.py`` lays the skinned meshes out first in the interleaved mesh vertex
buffer (so skinned vertex i is vertex i, and the buffer's skinned part is one binding even when
the whole is larger than a storage binding may be), and every later pass draws them as it draws
rigid meshes: one skinning per frame serves the geometry, shadow, forward, velocity and occlusion
passes. The dispatch runs in a frame whose palettes changed, and once more in the frame after
(with the same palettes) so that the previous positions the velocity pass reads catch up: a
mesh that stopped moving has no motion. Frames without a pose change record nothing.
"""

from __future__ import annotations

import numpy as np

from ..frame.base import RenderPass
from ..gpu.buffers import DynamicBuffer, bind_entries, static_buffer
from ..scene.mesh import VERTEX_FLOATS
from .common import bind_group_layout, pipeline_layout, storage_entry, uniform_entry

SHADER = "passes/skinning.wgsl"
WORKGROUP = 64
RECORD_FLOATS = 20  # passes/skinning.wgsl SkinVertex: position, normal, tangent, weights, joints


def rest_records(meshes, palette_bases) -> np.ndarray:
    """(S, 20) float32 bind-pose records of the skinned ``meshes`` in vertex-buffer order, each
    with the first palette matrix of its mesh (``palette_bases``) in the normal's w (as bits)."""
    out = []
    for m, base in zip(meshes, palette_bases):
        r = np.zeros((m.vertex_count, RECORD_FLOATS), np.float32)
        r[:, 0:3] = m.positions
        r[:, 3] = 1.0
        r[:, 4:7] = m.normals
        r[:, 7] = np.array([base], np.uint32).view(np.float32)[0]
        r[:, 8:12] = m.tangents
        r[:, 12:16] = m.skin.weights
        r[:, 16:20] = m.skin.joints.view(np.float32)
        out.append(r)
    return np.concatenate(out) if out else np.zeros((0, RECORD_FLOATS), np.float32)


class SkinBuffers:
    """The GPU side of a scene's skins for one renderer (SceneData.skins)."""

    def __init__(self, gpu):
        import wgpu

        self.gpu = gpu
        dev = gpu.device
        self.palette = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, "skin-palettes")
        self.params = dev.create_buffer(label="skin-params", size=16,
                                        usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.rest = self.previous = None
        self.meshes: list = []  # the skinned meshes (scene indices), in vertex-buffer order
        self.count = 0  # skinned vertices
        self.bases = np.zeros(0, np.int64)  # first palette matrix per skinned mesh
        self._versions = None
        self._settle = False  # a pose changed last frame: skin once more so `previous` catches up
        self._fresh = True  # no pose since the upload: `previous` takes the new positions
        self.pending = False  # dispatch this frame
        self._groups = {}
        self.dispatch_width = None  # workgroups per row of the grid (None: the device limit; tests)

    def upload(self, meshes, skinned: list) -> None:
        """New bind-pose records for the scene's skinned meshes (indices ``skinned``, in the
        vertex buffer's order); the next frame skins them all."""
        import wgpu

        ms = [meshes[i] for i in skinned]
        counts = np.array([m.skin.joint_count for m in ms], np.int64)
        self.bases = np.r_[0, np.cumsum(counts)[:-1]].astype(np.int64) if len(ms) else np.zeros(0, np.int64)
        records = rest_records(ms, self.bases)
        for b in (self.rest, self.previous):
            if b is not None:
                b.destroy()
        dev = self.gpu.device
        self.rest = static_buffer(dev, records, wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_DST, "skin-rest")
        self.previous = dev.create_buffer(label="skin-previous", size=max(16 * len(records), 16),
                                          usage=wgpu.BufferUsage.STORAGE)
        self.meshes, self.count = list(skinned), len(records)
        self._versions = None
        self._fresh = True

    def rewrite(self, meshes, index: int) -> None:
        """A skinned mesh's bind pose changed (Mesh.set_vertices): its records written again."""
        k = self.meshes.index(index)
        first = sum(meshes[i].vertex_count for i in self.meshes[:k])
        self.gpu.device.queue.write_buffer(self.rest, first * RECORD_FLOATS * 4,
                                           rest_records([meshes[index]], self.bases[k:k + 1]))
        self._versions = None

    def update(self, meshes) -> None:
        """This frame's palettes (one write, when a pose changed) and whether to dispatch."""
        if not self.count:
            self.pending = False
            return
        versions = [meshes[i].version for i in self.meshes]
        changed = versions != self._versions
        if changed:
            self.palette.write(np.concatenate([np.swapaxes(meshes[i].skin.palette, -1, -2)  # column-major
                                               for i in self.meshes]).astype(np.float32))
            self._versions = versions
        self.pending = changed or self._settle
        self._settle = changed
        if self.pending:
            width = self._width()
            keep = 0 if self._fresh else 1
            self.gpu.device.queue.write_buffer(self.params, 0, np.array([self.count, keep, width * WORKGROUP, 0],
                                                                        np.uint32))
            self._fresh = False

    def _width(self) -> int:
        groups = -(-self.count // WORKGROUP)
        return min(groups, self.dispatch_width or int(self.gpu.device.limits["max-compute-workgroups-per-dimension"]))

    def record(self, ctx, encoder, vertex_buffer) -> None:
        import wgpu

        gpu, c = self.gpu, wgpu.ShaderStage.COMPUTE
        rw = {"type": "storage"}
        bgl = bind_group_layout(gpu, "skinning", [
            uniform_entry(0, c), storage_entry(1, c), storage_entry(2, c),
            {"binding": 3, "visibility": c, "buffer": rw}, {"binding": 4, "visibility": c, "buffer": rw}])
        layout = pipeline_layout(gpu, "skinning", [bgl])
        from ..shaders.compose import shader_module

        pipe = gpu.caches.pipelines.get(("skinning", id(layout)), lambda: gpu.device.create_compute_pipeline(
            label="skinning", layout=layout, compute={"module": shader_module(gpu, SHADER), "entry_point": "cs_skin"}))
        # the skinned vertices are the buffer's first `count`: bind that part only
        key = (id(bgl), vertex_buffer, self.rest, self.palette.buffer, self.previous)
        bg = self._groups.get(key)
        if bg is None:
            entries = bind_entries({0: self.params, 1: self.rest, 2: self.palette.buffer, 4: self.previous})
            entries.insert(3, {"binding": 3, "resource": {"buffer": vertex_buffer, "offset": 0,
                                                          "size": self.count * VERTEX_FLOATS * 4}})
            self._groups.clear()  # the buffers of older uploads are gone
            bg = self._groups[key] = gpu.device.create_bind_group(layout=bgl, entries=entries)
        cp = ctx.begin_compute_pass(encoder, label="skinning")
        cp.set_pipeline(pipe)
        cp.set_bind_group(0, bg)
        width = self._width()
        cp.dispatch_workgroups(width, -(-(-(-self.count // WORKGROUP)) // width), 1)  # ⌈groups / width⌉ rows
        cp.end()


class SkinningPass(RenderPass):
    """Poses the frame's skinned meshes (records nothing when no pose changed)."""

    name = "skinning"

    def __init__(self, **options):
        super().__init__(**options)
        self.active = False  # the scene has skinned meshes (set by prepare)

    def prepare(self, scene, data) -> bool:
        """Whether this frame's scene has skinned meshes (``active``); changes no targets."""
        self.active = any(m.skin is not None for m in scene.meshes)
        return False

    def execute(self, ctx, encoder) -> None:
        skins = getattr(ctx.data, "skins", None)
        if not self.active or skins is None or not skins.pending:
            return
        skins.record(ctx, encoder, ctx.data.vertex_buffer)
        ctx.stats["skinned_vertices"] = skins.count
