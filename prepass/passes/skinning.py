"""GPU skinning and morph targets: the scene's deformed meshes posed into the mesh vertex buffer,
once per frame.

What it owns: ``SkinBuffers`` — the base records of every deformed vertex (position, normal,
tangent, skin weights, joints, where its mesh's palette starts, where its morph offsets and
weights are), the palettes of all deformed meshes in one buffer (a mesh without a skin has one
identity matrix), the morph offsets of every morphed vertex (per vertex and target: position,
normal, tangent) and the morph weights in one buffer (written once per frame, when a pose or a
weight changed), and each deformed vertex's position in the previous frame — and
``SkinningPass``, the first pass of every renderer, which dispatches ``passes/skinning.wgsl
cs_skin`` over all deformed vertices at once: morph, then skin.

``renderers/scene_data.py`` lays the deformed meshes out first in the interleaved mesh vertex
buffer (so deformed vertex i is vertex i, and the buffer's deformed part is one binding even when
the whole is larger than a storage binding may be), and every later pass draws them as it draws
rigid meshes: one deformation per frame serves the geometry, shadow, forward, velocity and
occlusion passes. The dispatch runs in a frame whose palettes or weights changed (a mesh's
``version``), and once more in the frame after (with the same data) so that the previous positions
the velocity pass reads catch up: a mesh that stopped moving has no motion. Frames without a change
record nothing.
"""

from __future__ import annotations

import numpy as np

from ..frame.base import RenderPass
from ..gpu.buffers import DynamicBuffer, bind_entries, static_buffer
from ..scene.mesh import VERTEX_FLOATS
from .common import bind_group_layout, dispatch_rows, pipeline_layout, storage_entry, uniform_entry

SHADER = "passes/skinning.wgsl"
WORKGROUP = 64
RECORD_FLOATS = 32  # passes/skinning.wgsl SkinVertex: position, normal, tangent, weights, joints, morph, uvs, colour


def layout_of(meshes) -> dict:
    """Where each deformed mesh's data starts: palette matrices (a skin's joints, else 1 identity),
    morph offsets (vertices × targets) and morph weights (targets) — (N,) arrays, in order."""
    joints = np.array([m.skin.joint_count if m.skin is not None else 1 for m in meshes], np.int64)
    targets = np.array([m.morph.target_count if m.morph is not None else 0 for m in meshes], np.int64)
    offsets = targets * np.array([m.vertex_count for m in meshes], np.int64)

    def starts(a):
        return np.r_[0, np.cumsum(a)[:-1]].astype(np.int64) if len(a) else np.zeros(0, np.int64)

    return {"palette": starts(joints), "offsets": starts(offsets), "weights": starts(targets), "targets": targets}


def rest_records(meshes, layout: dict, which=None) -> np.ndarray:
    """(S, 32) float32 base records of the deformed ``meshes`` (entries ``which`` of the layout;
    default all) in vertex-buffer order: the mesh's first palette matrix in the normal's w (as
    bits), its morph's first offset for the vertex, target count and first weight in the last
    vec4u (passes/skinning.wgsl SkinVertex)."""
    out = []
    for k, m in zip(range(len(meshes)) if which is None else which, meshes):
        v = m.vertex_count
        r = np.zeros((v, RECORD_FLOATS), np.float32)
        u = r.view(np.uint32)
        r[:, 0:3] = m.positions
        r[:, 3] = 1.0
        r[:, 4:7] = m.normals
        u[:, 7] = layout["palette"][k]
        r[:, 8:12] = m.tangents
        if m.skin is not None:
            r[:, 12:16] = m.skin.weights
            u[:, 16:20] = m.skin.joints
        else:
            r[:, 12] = 1.0  # joint 0 of its one identity matrix
        r[:, 24:26] = m.uvs
        r[:, 26:28] = m.uvs if m.uv1 is None else m.uv1
        r[:, 28:32] = 1.0 if m.colors is None else m.colors  # the pass writes the whole vertex
        t = int(layout["targets"][k])
        if t:
            u[:, 20] = layout["offsets"][k] + np.arange(v, dtype=np.int64) * t
            u[:, 21] = t
            u[:, 22] = layout["weights"][k]
        out.append(r)
    return np.concatenate(out) if out else np.zeros((0, RECORD_FLOATS), np.float32)


def morph_offsets(meshes) -> np.ndarray:
    """(Σ V·T, 3, 4) float32: every morphed vertex's offsets, vertex-major (vertex v, target t at
    v·T + t): position, normal, tangent xyz (0 where the morph has none)."""
    out = []
    for m in meshes:
        if m.morph is None:
            continue
        mo = m.morph
        d = np.zeros((m.vertex_count, mo.target_count, 3, 4), np.float32)
        d[:, :, 0, :3] = np.swapaxes(mo.positions, 0, 1)
        if mo.normals is not None:
            d[:, :, 1, :3] = np.swapaxes(mo.normals, 0, 1)
        if mo.tangents is not None:
            d[:, :, 2, :3] = np.swapaxes(mo.tangents, 0, 1)
        out.append(d.reshape(-1, 3, 4))
    return np.concatenate(out) if out else np.zeros((1, 3, 4), np.float32)


class SkinBuffers:
    """The GPU side of a scene's skins and morph targets for one renderer (SceneData.skins)."""

    def __init__(self, gpu):
        import wgpu

        self.gpu = gpu
        dev = gpu.device
        self.palette = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, "skin-palettes")
        self.params = dev.create_buffer(label="skin-params", size=16,
                                        usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.rest = self.previous = self.offsets = None
        self.morph_weights = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, "morph-weights")
        self.meshes: list = []  # the deformed meshes (scene indices), in vertex-buffer order
        self.count = 0  # deformed vertices (stats["skinned_vertices"] when a frame dispatches)
        self.layout = layout_of([])
        self._versions = None
        self._settle = False  # a pose changed last frame: skin once more so `previous` catches up
        self._fresh = True  # no pose since the upload: `previous` takes the new positions
        self._before = (False, True)  # (_settle, _fresh) before this frame's update: a failed frame's rollback
        self.pending = False  # dispatch this frame
        self._groups = {}
        self.dispatch_width = None  # workgroups per row of the grid (None: the device limit; tests)

    def upload(self, meshes, skinned: list) -> None:
        """New base records for the scene's deformed meshes (indices ``skinned``, in the vertex
        buffer's order); the next frame poses them all."""
        import wgpu

        ms = [meshes[i] for i in skinned]
        self.layout = layout_of(ms)
        records = rest_records(ms, self.layout)
        for b in (self.rest, self.previous, self.offsets):
            if b is not None:
                b.destroy()
        dev = self.gpu.device
        self.rest = static_buffer(dev, records, wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_DST, "skin-rest")
        self.offsets = static_buffer(dev, morph_offsets(ms), wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_DST,
                                     "morph-offsets")
        self.previous = dev.create_buffer(label="skin-previous", size=max(16 * len(records), 16),
                                          usage=wgpu.BufferUsage.STORAGE)
        self.meshes, self.count = list(skinned), len(records)
        self._versions = None
        self._fresh = True

    def rewrite(self, meshes, index: int) -> None:
        """A deformed mesh's base shape changed (Mesh.set_vertices): its records written again."""
        k = self.meshes.index(index)
        first = sum(meshes[i].vertex_count for i in self.meshes[:k])
        self.gpu.device.queue.write_buffer(self.rest, first * RECORD_FLOATS * 4,
                                           rest_records([meshes[index]], self.layout, [k]))
        self._versions = None

    def update(self, meshes, cut: bool = False) -> None:
        """This frame's palettes and morph weights (one write each, when a pose or a weight
        changed) and whether to dispatch; ``cut``: the frame is a cut (another camera, size or
        model: SceneData.update), whose previous positions are this frame's — it has no motion (the
        last shot's pose had given a skinned or morphed mesh a velocity: found in review)."""
        if not self.count:
            self.pending = False
            return
        versions = [meshes[i].version for i in self.meshes]
        changed = versions != self._versions
        self._before = (self._settle, self._fresh)
        if cut:
            self._fresh = True
            self._settle = True  # dispatched this frame (keep = 0), whether or not a pose changed
        if changed:
            eye = np.eye(4, dtype=np.float32)[None]
            self.palette.write(np.concatenate([np.swapaxes(meshes[i].skin.palette, -1, -2)  # column-major
                                               if meshes[i].skin is not None else eye
                                               for i in self.meshes]).astype(np.float32))
            w = [meshes[i].morph.weights for i in self.meshes if meshes[i].morph is not None]
            self.morph_weights.write(np.concatenate(w).astype(np.float32) if w else np.zeros(4, np.float32))
            self._versions = versions
        self.pending = changed or self._settle
        self._settle = changed
        if self.pending:
            keep = 0 if self._fresh else 1
            self.gpu.device.queue.write_buffer(self.params, 0, np.array([self.count, keep, self._grid()[0] * WORKGROUP,
                                                                         0], np.uint32))
            self._fresh = False

    def changed_everything(self) -> None:
        """The last frame did not run: the next one writes the palettes and weights and poses again
        (its previous positions as the failed frame would have kept them)."""
        self._versions = None
        self._settle, self._fresh = self._before

    def _grid(self) -> tuple[int, int]:
        """The dispatch: one invocation per deformed vertex, WORKGROUP to a workgroup, in rows."""
        return dispatch_rows(self.gpu, -(-self.count // WORKGROUP), self.dispatch_width)

    def record(self, ctx, encoder, vertex_buffer) -> None:
        import wgpu

        gpu, c = self.gpu, wgpu.ShaderStage.COMPUTE
        rw = {"type": "storage"}
        bgl = bind_group_layout(gpu, "skinning", [
            uniform_entry(0, c), storage_entry(1, c), storage_entry(2, c),
            {"binding": 3, "visibility": c, "buffer": rw}, {"binding": 4, "visibility": c, "buffer": rw},
            storage_entry(5, c), storage_entry(6, c)])
        layout = pipeline_layout(gpu, "skinning", [bgl])
        from ..shaders.compose import shader_module

        pipe = gpu.caches.pipelines.get(("skinning", id(layout)), lambda: gpu.device.create_compute_pipeline(
            label="skinning", layout=layout, compute={"module": shader_module(gpu, SHADER), "entry_point": "cs_skin"}))
        # the skinned vertices are the buffer's first `count`: bind that part only
        key = (id(bgl), vertex_buffer, self.rest, self.palette.buffer, self.previous, self.offsets,
               self.morph_weights.buffer)
        bg = self._groups.get(key)
        if bg is None:
            entries = bind_entries({0: self.params, 1: self.rest, 2: self.palette.buffer, 4: self.previous,
                                    5: self.offsets, 6: self.morph_weights.buffer})
            entries.insert(3, {"binding": 3, "resource": {"buffer": vertex_buffer, "offset": 0,
                                                          "size": self.count * VERTEX_FLOATS * 4}})
            self._groups.clear()  # the buffers of older uploads are gone
            bg = self._groups[key] = gpu.device.create_bind_group(layout=bgl, entries=entries)
        cp = ctx.begin_compute_pass(encoder, label="skinning")
        cp.set_pipeline(pipe)
        cp.set_bind_group(0, bg)
        cp.dispatch_workgroups(*self._grid(), 1)
        cp.end()


class SkinningPass(RenderPass):
    """Poses the frame's skinned and morphed meshes (records nothing when no pose or weight changed)."""

    name = "skinning"

    def __init__(self, **options):
        super().__init__(**options)
        self.active = False  # the scene has skinned meshes (set by prepare)
        self._seen, self._deformed = None, False  # (mesh list, its version, mesh_edits()) → any deformed

    def prepare(self, scene, data) -> bool:
        """Whether this frame's scene has skinned or morphed meshes (``active``); changes no targets."""
        from ..scene.mesh import mesh_list_state, same_mesh_state

        state = mesh_list_state(scene)
        if not same_mesh_state(self._seen, state):  # (a look at every mesh only when something changed)
            self._seen, self._deformed = state, any(m.deformed for m in scene.meshes)
        self.active = self._deformed
        return False

    def execute(self, ctx, encoder) -> None:
        skins = getattr(ctx.data, "skins", None)
        if not self.active or skins is None or not skins.pending:
            return
        skins.record(ctx, encoder, ctx.data.vertex_buffer)
        ctx.stats["skinned_vertices"] = skins.count
