"""SceneData: the GPU side of a Scene for one renderer — buffers, draws and bind groups.

Static data (every mesh concatenated into one vertex and one index buffer,
the light-volume meshes, material textures — those in renderers/textures.py's
TextureCache) is uploaded once and re-uploaded only when it changes. Per frame,
``update`` runs the scene system with numpy and no per-object Python: the
SceneTree brings world matrices up to date, the SpatialGraph culls the objects
against the view frustum, the RenderQueue sorts the visible ones by (texture set
and mirroring, mesh, depth front-to-back) into instanced draws — then exactly one buffer per kind of data is written: the view
uniform, the instance buffer (visible objects, in draw order), and one light
buffer per light type.

Shadows: lights are packed with those that have ``shadows`` first (per type,
``light_order``), so the light passes draw them with one instanced draw of a
shadow-reading pipeline and the rest with the plain one; the shadow passes
(prepass/passes/shadows/) record per frame how many of them have maps
(``set_shadowed``: ``shadowed_counts``, also the second row of the forward
renderer's light-count uniform) and find here what changed since the last frame
(``moved_spheres``, ``shadow_epoch``). A scene without shadows packs, draws and
allocates exactly what it did without the shadow system.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..frame.uniforms import (F32_MAX, INSTANCE_ROW_FLOATS, LIGHT_FLOATS, lights_rows_ok, pack_instance_rows, pack_lights,
                              pack_view)
from ..gpu.buffers import DynamicBuffer, bind_entries, static_buffer
from ..scene.lights import COLUMNS as LIGHT_COLUMNS
from ..scene.lights import SHADOW_KINDS, column_shape
from ..scene.mesh import VERTEX_FLOATS, mesh_list_state, same_mesh_state
from ..scene.queue import PIPELINE_BITS, RenderQueue, view_depths
from ..scene.skin import posed_boxes
from ..scene.spatial import SpatialGraph, frustum_planes, stretch_bound
from .textures import TextureCache

LIGHT_KINDS = ("directional", "point", "spot")
#: stats["shadows"] keys every shadow pass adds to (RenderResult.stats)
SHADOW_STATS = ("cascade_updates", "cascade_reuses", "tile_updates", "tile_reuses", "evictions", "lights", "tiles",
                "atlas_used")  # every key in every frame (0 where nothing casts)


def _outward(tris: np.ndarray, interior: np.ndarray) -> np.ndarray:
    """Flip triangles (T, 3, 3) so each is counter-clockwise seen from outside ``interior``."""
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    inward = np.einsum("ij,ij->i", n, tris.mean(axis=1) - interior) < 0
    tris[inward] = tris[inward][:, [0, 2, 1]]
    return tris


def sphere_volume(subdivisions: int = 2) -> np.ndarray:
    """Triangle-list positions of an icosphere that circumscribes the unit sphere."""
    from ..geometry import icosphere

    m = icosphere(1.0, subdivisions)
    tris = m.positions[m.indices.reshape(-1, 3)].astype(np.float64)
    tris = _outward(tris, np.zeros(3))
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    inradius = np.einsum("ij,ij->i", n, tris[:, 0]).min()  # closest face plane to the centre
    return (tris / inradius).astype(np.float32).reshape(-1, 3)


def cone_volume(segments: int = 24) -> np.ndarray:
    """Triangle-list positions of a cone, apex at the origin, base at z = 1 whose polygon
    circumscribes the unit circle."""
    a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    r = 1.0 / np.cos(np.pi / segments)
    ring = np.stack([r * np.cos(a), r * np.sin(a), np.ones_like(a)], axis=1)
    nxt = np.roll(ring, -1, axis=0)
    apex = np.zeros_like(ring)
    centre = np.tile([0.0, 0.0, 1.0], (segments, 1))
    tris = np.concatenate([np.stack([apex, ring, nxt], 1), np.stack([centre, nxt, ring], 1)])
    return _outward(tris, np.array([0.0, 0.0, 0.5])).astype(np.float32).reshape(-1, 3)


def _runs(texsets: np.ndarray, meshes: np.ndarray, mirrored: np.ndarray, first: int) -> np.ndarray:
    """(R, 5) int64 rows (texture set, mesh, first slot, count, mirrored) of every run of
    consecutive equal (texture set, mesh, mirrored) in a draw order whose slots start at ``first``."""
    if not len(texsets):
        return np.zeros((0, 5), np.int64)
    change = np.flatnonzero((texsets[1:] != texsets[:-1]) | (meshes[1:] != meshes[:-1])
                            | (mirrored[1:] != mirrored[:-1])) + 1
    starts = np.r_[0, change]
    counts = np.diff(np.r_[starts, len(texsets)])
    return np.stack([np.asarray(texsets)[starts], np.asarray(meshes)[starts], first + starts, counts,
                     np.asarray(mirrored)[starts]], axis=1).astype(np.int64)


#: texture sets a frame can draw: the queue's pipeline field holds 2 · set + mirrored
MAX_TEXTURE_SETS = 1 << (PIPELINE_BITS - 1)


@dataclass(eq=False)
class _ShadowFrame:
    """What a frame's shadow maps were drawn from, kept to compare the next frame with
    (SceneData.moved_spheres): references only — every array here is replaced, not edited, when
    the scene changes (the spatial graph too, when the object set changes)."""
    world: np.ndarray  # (N, 4, 4) object world matrices
    uids: np.ndarray  # Scene.object_uids
    mesh_ids: np.ndarray
    meshes: list  # per mesh (mesh, skin, morph, version), held: their ids stay theirs
    texset_ids: np.ndarray
    texture_sets: list  # held (the alpha tokens name their textures by id)
    alpha: list  # per texture set, _alpha_token
    spatial: object  # the SpatialGraph (its local spheres)
    blended: np.ndarray | None

    def mesh_identities(self) -> list:
        """Per mesh, the ids of (mesh, skin, morph): the same list for the same meshes."""
        return [tuple(map(id, m[:3])) for m in self.meshes]

    def tokens(self) -> np.ndarray:
        """Per object, what its shadow is made of besides its world matrix — its mesh (with its
        skin, morph and version) and its material's alpha test — as one number: two objects compare
        equal when they would cast the same shadow from the same place."""
        mesh = np.array([hash((id(m), id(sk), id(mo), v)) for m, sk, mo, v in self.meshes] or [0], np.int64)
        alpha = np.array(self.alpha or [0], np.int64)
        return mesh[self.mesh_ids] * np.int64(1000003) ^ alpha[self.texset_ids]


def _alpha_token(m) -> int:
    """What a texture set's alpha test gives its objects' shadows: their coverage (masked: the cutoff,
    opacity and base texture with its version — an assigned image redraws; blended: no shadow)."""
    if m is None:
        return 0
    if m.masked:
        return hash((m.alpha_mode, m.alpha_cutoff, m.opacity, m.texture_key(versions=True)[0]))
    return hash((m.alpha_mode,))


def mirrored_objects(world: np.ndarray) -> np.ndarray:
    """Per object, 1 where its model matrix mirrors (det of the 3×3 < 0: an odd number of negative
    scales), which reverses the winding of its triangles on the screen; else 0 (int64). The triple
    product written out: 0.2 ms at 10,000 objects (np.linalg.det: 1.6 ms)."""
    w = np.asarray(world)
    if not len(w):
        return np.zeros(0, np.int64)
    a, b, c = w[:, :3, 0], w[:, :3, 1], w[:, :3, 2]
    det = (a[:, 0] * (b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1]) + a[:, 1] * (b[:, 2] * c[:, 0] - b[:, 0] * c[:, 2])
           + a[:, 2] * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]))
    return (det < 0).astype(np.int64)


#: lavapipe (a CPU adapter) stops a shader after 65,535 loop iterations in all — one count for every
#: loop of the shader run, not one a loop (found in review): the most lights of all types a frame may
#: have there, with room for the shader's other loops (forward's and the transparent pass's light
#: loops take one iteration a light; the tiled light pass's own, lower, bound is
#: passes/light_accumulation.py CPU_MAX_TILED_LIGHTS, above which the volumes draw)
CPU_MAX_LIGHTS = 32768


def _mesh_bounds(meshes, which: list, mesh_ids: np.ndarray) -> tuple:
    """(centres, radii, AABB min, AABB max) per entry of ``mesh_ids`` (all in ``which``): each
    mesh's bounds evaluated once, gathered per object. The skinned meshes without morph targets
    (the re-posed ones of a crowd) are bounded together (skin.posed_boxes, Skin.pose_bounds'
    arithmetic: the same boxes), the others one by one."""
    centres = np.zeros((len(which), 3))
    radii = np.zeros(len(which))
    lo = np.zeros((len(which), 3))
    hi = np.zeros((len(which), 3))
    batch, rows = [], []
    for j, i in enumerate(which):
        m = meshes[i]
        if m.skin is not None and m.morph is None and len(m.positions):
            used, corners = m.skin.used_corners(m.positions)
            if len(used):
                batch.append((m.skin.palette[used], corners))
                rows.append(j)
                continue
        c, r, a, b = m.bounds()
        centres[j], radii[j], lo[j], hi[j] = c, r, a, b
    if batch:
        a, b = posed_boxes(batch)
        lo[rows], hi[rows] = a, b
        centres[rows] = (a + b) * np.float32(0.5)  # Mesh._sphere of a deformed mesh: the box's
        d = (b - a).astype(np.float64)
        radii[rows] = np.sqrt((d * d).sum(axis=1)) * 0.5
    lut = np.zeros(max(which) + 1, np.int64)
    lut[which] = np.arange(len(which))
    k = lut[mesh_ids]
    return centres[k], radii[k], lo[k], hi[k]


class SceneData:
    def __init__(self, gpu):
        import wgpu

        self.gpu = gpu
        dev = gpu.device
        self.view_buffer = dev.create_buffer(label="view", size=4 * 76,
                                             usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.counts_buffer = dev.create_buffer(label="light-counts", size=32,
                                               usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.instances = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, "instances")
        # the most bytes one storage binding may span here (each per-instance and per-light buffer
        # is bound whole): a scene beyond it gets a ParameterError, not a wgpu validation error
        self.binding_limit = min(int(dev.limits["max-storage-buffer-binding-size"]), int(dev.limits["max-buffer-size"]))
        self.lights = {k: DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, f"lights-{k}") for k in LIGHT_KINDS}
        self._mesh_key = None
        self._mesh_state = None  # (the mesh list, its version, mesh_edits()) at the last check
        self._mesh_tuples = (None, [])  # (that state, _ShadowFrame's per-mesh tuples)
        self._mesh_versions = []
        self._mesh_shapes = []
        self._coloured = np.zeros(0, bool)
        self.skins = None  # passes/skinning.py SkinBuffers, once a scene had a skinned mesh
        self.vertex_buffer = self.index_buffer = None
        self.mesh_ranges = np.zeros((0, 3), np.int64)
        self._volumes = {}
        self._bind_groups = {}
        self.textures = TextureCache(gpu)  # material and sprite textures, texture-set bind groups
        self.texture_sets = [None]
        self.instance_count = 0
        #: this frame's opaque runs, (R, 5) int64 rows: texture set, mesh, first slot, count, mirrored —
        #: in draw order (slots ascending); draw_list is the same as a list of tuples
        self.draw_rows = np.zeros((0, 5), np.int64)
        self._draw_list = None  # (draw_rows, its list) — built when asked for
        #: the blended objects' draws, back to front (passes/transparent.py): (T, 5) rows as draw_rows,
        #: their slots after the opaque ones
        self.transparent_rows = np.zeros((0, 5), np.int64)
        self.transparent_count = 0
        self.blended = None  # per object: drawn by the transparent pass (None: no blended material)
        # instance index → slot for the mesh vertex stage (binding 7): the identity, or this frame's
        # occlusion phase lists once a geometry pass set draw_phases (passes/occlusion.py)
        self.identity = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, "instance-identity")
        # every run's direct draw as an indexed indirect record (the opaque runs, then the
        # transparent ones), written once a frame where the device multi-draws: a span of runs with
        # one pipeline and texture set is then one call (passes/common.draw_meshes)
        self.direct_args = DynamicBuffer(dev, wgpu.BufferUsage.INDIRECT | wgpu.BufferUsage.COPY_DST, "direct-draws")
        self._direct_written = False  # direct_args holds this frame's records (written at the first direct draw)
        self._direct_due = False  # this frame's records not written yet
        self.draw_phases = None
        self.occlusion = None  # OcclusionCuller, created by the first pass that culls
        self.light_counts = dict.fromkeys(LIGHT_KINDS, 0)
        self.exposure = 1.0
        self.emission_scale = 1.0
        self.redrawing = False
        self.background_exposed = np.zeros(3)
        # motion (for velocity / motion blur): last frame's camera and object transforms
        self.track_motion = False  # set by a pass that needs previous transforms (costs one upload)
        self.motion = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, "previous-model-matrices")
        self._motion_written = None  # (previous-matrix array, draw order) the motion buffer holds
        self.view_proj = self.prev_view_proj = np.eye(4)
        self._prev_world = None
        self._prev_objects = None  # scene.objects_version of _prev_world (another scene is a cut)
        self._prev_shot = None  # (scene, camera, size) of the last frame: another one is a cut
        self.was_cut = True  # whether the last update was a cut
        self._started = False  # the last update got past its checks (frame_failed has state to undo)
        self._before = None  # (view_proj, prev_view_proj, _prev_world, _prev_objects, _prev_shot) before the last update (frame_failed)
        self.order = np.zeros(0, np.int64)
        self.queue = RenderQueue()
        self.spatial = None
        self._spatial_key = None
        self._reshaped = None  # (objects, old local centres, old radii) of meshes that changed shape
        # (tree, tree version) the spatial graph's world bounds were last brought to; the objects
        # whose nodes the tree recomputed since (SceneTree.stamps) are this frame's candidates to
        # have moved (None: all of them), so a static scene updates no bounds and its BVH stays current
        self._bounds_seen = None
        self._candidates = None
        self._mirrored = np.zeros(0, np.int64)  # per object, mirrored_objects of its world matrix
        self._staging = None
        self.culling = True  # frustum culling (tests can switch it off to compare)
        self.cpu_ms: dict = {}
        # shadows
        self.scene = None
        self.world = np.zeros((0, 4, 4))
        self.light_order = {k: np.zeros(0, np.int64) for k in LIGHT_KINDS}
        self.shadowed_counts = dict.fromkeys(LIGHT_KINDS, 0)  # lights drawn with shadows this frame
        self.shadow_options: dict = {}
        self.shadow_stats: dict = {}
        self.shadow_epoch = 0  # bumps for another scene or after a failed frame (objects: moved_spheres)
        self._shadow_key = None
        self._shadow_prev = None  # the last frame's _ShadowFrame (None: every map is drawn again)
        self._shadow_frame = None  # this frame's
        self._moved = None
        self._shadows = None

    @property
    def draw_list(self) -> list:
        """draw_rows as a list of (texture set, mesh, first slot, count, mirrored) tuples."""
        if self._draw_list is None or self._draw_list[0] is not self.draw_rows:
            self._draw_list = (self.draw_rows, list(map(tuple, self.draw_rows.tolist())))
        return self._draw_list[1]

    def direct_records(self) -> bool:
        """Whether direct_args holds this frame's record of every run — the opaque runs' at their
        rows, the transparent runs' after them — for multi-draws (GPU.multi_draw). Written at the
        first call of a frame: a frame whose opaque draws are all the occlusion culler's and that has
        no transparent runs writes none."""
        if self._direct_due:
            from ..passes.common import indexed_records

            self._direct_due = False
            runs = np.concatenate([self.draw_rows, self.transparent_rows])
            self._direct_written = bool(len(runs)) and self.gpu.multi_draw
            if self._direct_written:
                self.direct_args.write(indexed_records(self.mesh_ranges, runs[:, 1], runs[:, 3], runs[:, 2]))
        return self._direct_written

    # -- static data ---------------------------------------------------------------
    def _upload_meshes(self, scene) -> list:
        """Upload the scene's meshes (all of them when the set of meshes changed); returns the
        indices of the meshes whose vertices or pose changed since the last upload
        (Mesh.set_vertices, Mesh.set_pose, Mesh.set_morph_weights): rigid ones written again in place,
        deformed (skinned or morphed) ones posed by the skinning pass, and first in the vertex buffer
        (passes/skinning.py: deformed vertex i is vertex i)."""
        import wgpu

        # nothing made or changed since the last frame, the same list unchanged: nothing to look at
        # (10,000 distinct meshes: ~6 ms of per-mesh Python a frame otherwise)
        state = mesh_list_state(scene)
        if self._mesh_key is not None and same_mesh_state(self._mesh_state, state):
            return []
        meshes = scene.meshes
        key = tuple((id(m), id(m.skin), id(m.morph)) for m in meshes)
        versions = [m.version for m in meshes]
        shapes = [m.shape_version for m in meshes]
        if key == self._mesh_key:
            changed = [i for i, (v, w) in enumerate(zip(versions, self._mesh_versions)) if v != w]
            for i in changed:
                if shapes[i] == self._mesh_shapes[i]:
                    continue  # posed only: the skinning pass writes it
                if meshes[i].deformed:
                    # a new bind pose: its records again, and the skinning pass poses it over the last
                    # pose (which stays the previous frame's positions for the velocity pass)
                    meshes[i].check_deformers()
                    meshes[i].validate_finite()  # and its colours (the records carry them)
                    self.skins.rewrite(meshes, i)
                else:
                    self.gpu.device.queue.write_buffer(
                        self.vertex_buffer, int(self.mesh_ranges[i, 2]) * VERTEX_FLOATS * 4, meshes[i].interleaved())
                self._coloured[i] = meshes[i].colors is not None  # colours may have come with it
            self._mesh_versions, self._mesh_shapes = versions, shapes
            self._mesh_state = state  # (only once checked: a refused mesh is looked at again)
            return changed
        self._mesh_versions, self._mesh_shapes = versions, shapes
        for m in meshes:
            m.check_deformers()  # a replaced skin: a Skin, a row per vertex, this mesh's
        skinned = [i for i, m in enumerate(meshes) if m.deformed]  # skinned or morphed
        layout = skinned + [i for i, m in enumerate(meshes) if not m.deformed]  # vertex-buffer order
        verts = [m.interleaved() for m in meshes]
        idx = [m.indices for m in meshes]
        vcounts = np.array([len(v) for v in verts], np.int64)
        icounts = np.array([len(i) for i in idx], np.int64)
        base_vertex = np.zeros(len(meshes), np.int64)
        base_vertex[layout] = np.r_[0, np.cumsum(vcounts[layout])[:-1]] if len(meshes) else base_vertex
        first_index = np.r_[0, np.cumsum(icounts)[:-1]] if len(meshes) else np.zeros(0, np.int64)
        vdata = np.concatenate([verts[i] for i in layout]) if verts else np.zeros((1, VERTEX_FLOATS), np.float32)
        idata = np.concatenate(idx) if idx else np.zeros(3, np.uint32)
        for b in (self.vertex_buffer, self.index_buffer):
            if b is not None:
                b.destroy()
        usage = wgpu.BufferUsage.VERTEX | wgpu.BufferUsage.COPY_DST  # COPY_DST: changed meshes are written again
        if skinned:
            from ..passes.skinning import RECORD_FLOATS

            # the base records (RECORD_FLOATS · 4 bytes a vertex) are the skinning pass's largest binding
            self.check_binding(int(vcounts[skinned].sum()), RECORD_FLOATS * 4, "skinned vertices",
                               "use fewer or smaller skinned meshes")
            pairs = sum(m.vertex_count * m.morph.target_count for m in meshes if m.morph is not None)
            self.check_binding(pairs, 48, "(morphed vertex, morph target) pairs",
                               "use fewer morph targets or smaller morphed meshes")  # 3 vec4 each
            usage |= wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC  # the skinning pass writes the skinned part
        self.vertex_buffer = static_buffer(self.gpu.device, vdata, usage, "mesh-vertices")
        self.index_buffer = static_buffer(self.gpu.device, idata, wgpu.BufferUsage.INDEX, "mesh-indices")
        self.mesh_ranges = np.stack([icounts, first_index, base_vertex], axis=1) if len(meshes) else self.mesh_ranges
        self._mesh_key = key
        # the key is of ids: holding what it names keeps another mesh (or skin, morph) from taking a
        # freed one's id and passing for it (a scene's meshes leave it with their last object)
        self._mesh_refs = [(m, m.skin, m.morph) for m in meshes]
        self._coloured = np.array([m.colors is not None for m in meshes], bool)  # vertex colours
        if skinned or self.skins is not None:
            if self.skins is None:
                from ..passes.skinning import SkinBuffers

                self.skins = SkinBuffers(self.gpu)
            self.skins.upload(meshes, skinned)
        self._mesh_state = state
        return []  # all new

    @staticmethod
    def _shot(scene, size) -> tuple:
        cam = scene.camera
        return (id(scene), id(cam), tuple(size), getattr(cam, "model", None))

    def is_cut(self, scene, size) -> bool:
        """Whether a frame of ``scene`` at ``size`` now would be a cut (``update`` says so in ``was_cut``)."""
        return self._shot(scene, size) != self._prev_shot

    def cut(self) -> None:
        """Make the next frame a cut (no previous frame to blur against), as another scene or camera
        would (Renderer.cut)."""
        self._prev_shot = None

    def volume(self, kind: str):
        """(vertex buffer, vertex count) of the light-volume mesh for ``kind``."""
        import wgpu

        if kind not in self._volumes:
            pos = sphere_volume() if kind == "point" else cone_volume()
            self._volumes[kind] = (static_buffer(self.gpu.device, pos, wgpu.BufferUsage.VERTEX, f"volume-{kind}"),
                                   len(pos))
        return self._volumes[kind]

    # -- per frame -------------------------------------------------------------------
    def update(self, scene, size, pre_exposure: float | None = None) -> None:
        """Upload this frame's view, instances, lights and light counts: one write per kind of data.
        ``pre_exposure``: the exposure the targets are written with, when not the scene's (the
        auto-exposure pass's, from the last frame's metering)."""
        self._before = (self.view_proj, self.prev_view_proj, self._prev_world, self._prev_objects,
                        self._prev_shot)  # frame_failed's rollback, also of an update that raises
        self._started = False
        cam = scene.camera
        view = cam.view_matrix()
        proj = cam.projection_matrix(size[0] / size[1])
        exposure = scene.exposure if pre_exposure is None else float(pre_exposure)  # (scene's: the settings')
        # first, before anything changes: the lights may be refused (arrays written in place), and a
        # refused frame then leaves the shadow cache as it was (a new epoch redrew every map: under
        # a budget the shadows took frames to come back, found in review)
        packed = self._pack_lights(scene.lights, view, exposure)
        scene.check_materials()  # (likewise: the documented views are written in place)
        self._started = True
        reshaped_meshes = self._upload_meshes(scene)
        self.view_matrix, self.proj_matrix = view, proj
        # a cut — another scene, camera object or frame size — has no previous frame: no motion
        # (a camera-model switch is a cut too: a new lens and sensor, not a zoom during the shutter);
        # neither of objects (prev = world below) nor of skinned and morphed vertices
        shot = self._shot(scene, size)
        cut = shot != self._prev_shot
        self._prev_shot = shot
        self.was_cut = cut  # this frame is a cut (auto-exposure jumps to its target too)
        if self.skins is not None:
            self.skins.update(scene.meshes, cut)
        self.prev_view_proj = self.view_proj if self._prev_world is not None and not cut else proj @ view
        self.view_proj = proj @ view
        self._size = tuple(size)
        self.redrawing = False  # (re_expose: the same frame drawn again)
        self._write_view(scene, exposure)
        t0 = time.perf_counter()
        world = scene.world  # the tree recomputes what moved
        t1 = time.perf_counter()
        # a new set of meshes (or a replaced skin) means new bounds and new shadow maps
        key = (id(scene), scene.object_count, scene.objects_version, len(scene.meshes), self._mesh_key)
        self._reshaped = None
        rebuilt = key != self._spatial_key
        if rebuilt:
            self.spatial = SpatialGraph.from_meshes(scene.meshes, scene.mesh_ids)
            self._spatial_key = key
        elif reshaped_meshes:
            # meshes that changed shape (a skinned mesh re-posed): new local bounds for their objects
            # only, the old ones kept for the shadow cache (moved_spheres)
            objs = np.flatnonzero(np.isin(scene.mesh_ids, reshaped_meshes))
            if len(objs):
                lc, lr = self.spatial.local_spheres
                self._reshaped = (objs, lc[objs].copy(), lr[objs].copy())
                self.spatial.set_local_bounds(objs, *_mesh_bounds(scene.meshes, reshaped_meshes, scene.mesh_ids[objs]))
        # what the shadow maps depend on besides the objects, their meshes and their materials' alpha
        # tests (which moved_spheres follows per object: added and removed ones too): the scene
        shadow_key = id(scene)
        if shadow_key != self._shadow_key:
            self.shadow_epoch += 1
            self._shadow_key = shadow_key
            self._shadow_prev = None
        else:
            self._shadow_prev = self._shadow_frame
        self.scene, self.world, self._moved = scene, world, None
        candidates = self._candidates = self._moved_candidates(scene, rebuilt)
        if scene.object_count:
            if candidates is None:
                self.spatial.update(world)
            elif len(candidates):
                self.spatial.update(world[candidates], candidates)
            visible = self.spatial.cull(frustum_planes(proj @ view)) if self.culling else None
            if visible is not None and len(visible):
                # a world sphere of radius 0 — scaled to nothing (a glTF animation's way to hide a
                # part, a scale of 0 as a switch) — draws no pixel: not drawn at all (it had been
                # drawn, every vertex, by every pass)
                radii = self.spatial.world_spheres[1][visible]
                if not radii.all():
                    visible = visible[radii > 0]
        else:
            visible = np.zeros(0, np.int64)
        self._bounds_seen = (scene.tree, scene.tree.version)
        t2 = time.perf_counter()
        depth = view_depths(view, self.spatial.world_centres, soa=True) if scene.object_count else np.zeros(0)
        # objects of blended materials leave the opaque passes for the transparent pass
        blend_sets = scene.alpha_sets("blend")
        self.blended = blend_sets[scene.texset_ids] if blend_sets.any() else None  # per object, or None
        if self._mesh_tuples[0] is not self._mesh_state:  # (the tuples of the state just checked)
            self._mesh_tuples = (self._mesh_state, [(m, m.skin, m.morph, m.version) for m in scene.meshes])
        self._shadow_frame = _ShadowFrame(
            world, scene.object_uids, scene.mesh_ids, self._mesh_tuples[1],
            scene.texset_ids, list(scene.texture_sets), [_alpha_token(m) for m in scene.texture_sets],
            self.spatial, self.blended)
        blended_visible = np.zeros(0, np.int64)
        if self.blended is not None:
            vis = np.arange(scene.object_count) if visible is None else np.asarray(visible, np.int64)
            keep = self.blended[vis]
            visible, blended_visible = vis[~keep], vis[keep]
        # objects of untextured materials on meshes with vertex colours draw as a texture set of their
        # own (white textures, after every other set): the material pass's screen-space resolve of the
        # untextured set reads the instance buffer, which has no vertex colours
        texsets, self.texture_sets = scene.texset_ids, scene.texture_sets
        self.textures.new_frame()
        if self._coloured.any() and scene.object_count:
            texsets = np.where((texsets == 0) & self._coloured[scene.mesh_ids], len(scene.texture_sets), texsets)
            self.texture_sets = [*scene.texture_sets, None]
        # runs of equal (texture set, mesh, mirrored) become one instanced draw each, front to back
        # inside a run; mirrored objects (clockwise front faces) sort after the others of their set
        if len(self.texture_sets) > MAX_TEXTURE_SETS:
            raise ParameterError(f"the scene has {len(self.texture_sets)} texture sets (materials with textures, "
                                 f"double_sided or an alpha test of their own); at most {MAX_TEXTURE_SETS} are drawn: "
                                 f"share Texture objects and cutoffs between materials")
        if candidates is None or len(self._mirrored) != scene.object_count:
            self._mirrored = mirrored_objects(world)
        elif len(candidates):
            self._mirrored = self._mirrored.copy()
            self._mirrored[candidates] = mirrored_objects(world[candidates])
        mirrored = self._mirrored
        skins = [i for i, m in enumerate(scene.meshes) if m.skin is not None and m.skin.mirrored]
        if skins and scene.object_count:  # a mirroring palette flips the winding too (Skin.mirrored)
            mirrored = mirrored ^ np.isin(scene.mesh_ids, skins)
        order, draws = self.queue.build(visible, 2 * texsets + mirrored, scene.mesh_ids, depth)
        self.order = order
        self.instance_count = len(order)
        d = np.asarray(draws, np.int64).reshape(-1, 4)  # pipeline id (2·texture set + mirrored), mesh, first, count
        self.draw_rows = np.stack([d[:, 0] >> 1, d[:, 1], d[:, 2], d[:, 3], d[:, 0] & 1], 1)
        self.draw_phases = None
        # the blended objects back to front (whatever their mesh), after the opaque slots: runs of
        # consecutive equal (texture set, mesh, mirrored) are instanced draws
        t_order = blended_visible[np.argsort(-depth[blended_visible], kind="stable")] if len(blended_visible) \
            else blended_visible
        self.transparent_rows = _runs(scene.texset_ids[t_order], scene.mesh_ids[t_order], mirrored[t_order], len(order))
        self.transparent_count = len(t_order)
        self._direct_due = True  # (written by the first direct draw that wants them: direct_records)
        n = len(order) + len(t_order)
        # grown by doubling: rewritten O(log n) times (and written once for an empty scene, whose
        # full-screen draws still bind it)
        if self.identity.buffer is None or n > self.identity.nbytes // 4:
            self.identity.write(np.arange(max(n, self.identity.nbytes // 2, 16), dtype=np.uint32))
        t3 = time.perf_counter()
        self.check_binding(n, INSTANCE_ROW_FLOATS * 4, "visible objects",
                            "draw fewer objects at once (a narrower camera, or the scene in parts)")
        if self._staging is None or len(self._staging) < n:
            self._staging = np.empty((max(n, 16) * 2, INSTANCE_ROW_FLOATS), np.float32)
        both = np.concatenate([order, t_order]) if len(t_order) else order
        self.instances.write(pack_instance_rows(world, scene.material_rows, order=both, out=self._staging))
        t4 = time.perf_counter()
        self.cpu_ms = {"transforms": (t1 - t0) * 1e3, "cull": (t2 - t1) * 1e3, "sort": (t3 - t2) * 1e3,
                       "pack+upload": (t4 - t3) * 1e3, "visible": n, "objects": scene.object_count}
        if self.track_motion:
            prev = self._prev_world
            if prev is None or cut or prev.shape != world.shape or self._prev_objects != scene.objects_version:
                prev = world  # first frame, a cut, or objects added/removed: no object motion
            # the buffer already holds these rows when the previous matrices are the same array
            # (Scene.world's arrays are read-only and replaced on a change) in the same order: a
            # static scene under a still camera uploads nothing (found in review: 50,000 static
            # cubes had spent 3 ms a frame on it)
            last = self._motion_written
            if last is None or last[0] is not prev or prev.flags.writeable or not np.array_equal(last[1], order):
                self.motion.write(np.ascontiguousarray(
                    np.swapaxes(prev[order].astype(np.float32), -1, -2)).reshape(len(order), 16))
                self._motion_written = (prev, np.array(order, copy=True))
        self._prev_world = world
        self._prev_objects = scene.objects_version
        for kind, (n, order, rows) in packed.items():
            self.light_order[kind] = order if order is not None else np.arange(n)
            self.lights[kind].write(rows)
            self.light_counts[kind] = n
        self.shadowed_counts = dict.fromkeys(LIGHT_KINDS, 0)
        self.shadow_options = getattr(scene.lights, "shadow_options", None) or {}
        self.shadow_stats = dict.fromkeys(SHADOW_STATS, 0)
        self.gpu.device.queue.write_buffer(
            self.counts_buffer, 0, np.array([self.light_counts[k] for k in LIGHT_KINDS] + [0, 0, 0, 0, 0], np.uint32))

    def _write_view(self, scene, exposure: float) -> None:
        """The view uniform of this frame at the pre-exposure ``exposure`` (emission keeps the unit
        of the camera's settings, ``scene.exposure``)."""
        self.exposure = exposure  # the pre-exposure: every light, the ambient and the background × it
        self.emission_scale = exposure / scene.exposure
        self.background_exposed = scene.background * self.exposure
        self.gpu.device.queue.write_buffer(
            self.view_buffer, 0,
            pack_view(self.view_matrix, self.proj_matrix, self._size, self.exposure, scene.ambient, scene.background,
                      scene.camera.near, self.emission_scale))

    def re_expose(self, scene, exposure: float) -> None:
        """The frame ``update`` uploaded, to be drawn again at the pre-exposure ``exposure`` (auto-
        exposure's redraw of a first frame metered far from its settings): the view uniform and the
        lights' exposed intensities rewritten, nothing else — the frame keeps its motion (previous
        matrices, poses: a second update had made them this frame's), its skinned vertices (posed
        by the first draw: not dispatched again, which would make them their own previous
        positions), and a redraw that raises rolls back to before the frame as the first draw would."""
        exposure = float(exposure)
        packed = self._pack_lights(scene.lights, self.view_matrix, exposure)
        self._write_view(scene, exposure)
        for kind, (n, order, rows) in packed.items():
            self.lights[kind].write(rows)
        self.shadowed_counts = dict.fromkeys(LIGHT_KINDS, 0)  # the shadow passes count them again
        self.shadow_stats = dict.fromkeys(SHADOW_STATS, 0)
        # the shadow maps are the first draw's: nothing moved since it (found in review: the moved
        # spheres handed over again redrew every map), and the atlas's budget draws no more tiles
        self._moved = (np.zeros((0, 3)), np.zeros(0))
        self.redrawing = True
        if self.skins is not None:
            self.skins.pending = False

    def _pack_lights(self, lights, view, exposure: float) -> dict:
        """{kind: (count, packed order or None, rows)}: each light type's rows for its storage
        buffer, the lights with shadows first (one instanced draw covers them). The arrays may have
        been written in place since the last frame, so the rows are checked (``lights_rows_ok``: a
        few comparisons on the packed rows); where they fail, ``LightSet.validate`` names the
        light type, column and index."""
        packed = {}
        for kind in LIGHT_KINDS:
            group = getattr(lights, kind)
            try:
                n = len(group["intensity"])
                flags = group["shadows"]
                shapes = {k: column_shape(k, n) for k in LIGHT_COLUMNS[kind]}
                if flags.dtype != bool or any(  # arrays of the adders' shapes and kinds (numpy would broadcast)
                        not isinstance(group[k], np.ndarray) or group[k].shape != shape
                        or (k != "shadows" and group[k].dtype.kind not in "iuf") for k, shape in shapes.items()):
                    raise ValueError
                order = np.argsort(~flags, kind="stable") if flags.any() else None
                with np.errstate(all="ignore"):  # (and F32_MAX cast to a float16 array's type is inf)
                    rows = pack_lights(group, kind, view, exposure, order=order)
                    # (the packed radiance is their clamped product: a colour and an intensity both
                    # negative, or past float32, are looked for in the arrays themselves)
                    ok = lights_rows_ok(rows, kind) and all(
                        bool(((group[k] >= 0) & (group[k] <= F32_MAX)).all()) for k in ("intensity", "color"))
                if kind == "point" and flags.any():  # the shadow passes index by the kind
                    sk = group["shadow_kind"]
                    ok = ok and sk.dtype.kind in "iu" and bool(((sk >= 0) & (sk < len(SHADOW_KINDS))).all())
            except (ValueError, TypeError, IndexError, KeyError, AttributeError):
                ok = False
            if not ok:
                lights.validate()  # raises, naming the value
                # valid arrays, rows not: a position so far from the camera that its view-space
                # coordinates overflow float32
                raise ParameterError(f"scene.lights.{kind}: a light's view-space position or direction is not finite "
                                     "in float32 (a light ~1e38 m from the camera?); bring it nearer")
            self.check_binding(n, LIGHT_FLOATS * 4, f"{kind} lights", f"use fewer {kind} lights")
            packed[kind] = (n, order, rows)
        total = sum(v[0] for v in packed.values())
        if total > CPU_MAX_LIGHTS and self.gpu.is_cpu:
            # llvmpipe ends a shader run after 65,535 loop iterations (LP_MAX_TGSI_LOOP_ITERATIONS):
            # past that forward's light loops (and the transparent pass's) stopped and left the rest
            # of the lights out of the image without a word (found in review); the tiled light pass
            # stops sooner and gives way to the volumes instead (LightAccumulationPass.use_tiled)
            raise ParameterError(f"{total:,} lights: on this CPU adapter (lavapipe) at most {CPU_MAX_LIGHTS:,} lights "
                                 "of all types are drawn — its shaders stop after 65,535 loop iterations; use fewer "
                                 "lights (a GPU adapter has no such limit)")
        return packed

    def _moved_candidates(self, scene, rebuilt: bool):
        """The objects whose world matrix may have changed since the last update: those whose
        tree node was recomputed since (SceneTree.stamps), and those whose mesh changed shape;
        None for every object (new bounds, another tree, or most of them moved anyway)."""
        seen, tree = self._bounds_seen, scene.tree
        if rebuilt or seen is None or seen[0] is not tree:
            return None
        cand = np.flatnonzero(tree.stamps[scene.object_nodes] > seen[1]) if tree.version != seen[1] \
            else np.zeros(0, np.int64)
        if self._reshaped is not None:
            cand = np.union1d(cand, self._reshaped[0])
        return None if len(cand) * 4 > scene.object_count else cand

    def frame_failed(self) -> None:
        """The frame this update prepared did not run (a pass or the readback raised): what it would
        have drawn is drawn next frame — every deformed mesh posed again, every shadow map redrawn;
        an update refused before it changed anything (its lights) leaves them as they were."""
        if not self._started:
            return
        if self.skins is not None:
            self.skins.changed_everything()
        self._shadow_key = None  # the next update starts a new shadow epoch
        if self._before is not None:  # motion: as if this update had not happened
            self.view_proj, self.prev_view_proj, self._prev_world, self._prev_objects, self._prev_shot = self._before

    def check_binding(self, count: int, record_bytes: int, what: str, fix: str) -> None:
        """Raise a ParameterError when ``count`` records of ``record_bytes`` would not fit one
        storage binding (DynamicBuffer rounds its size up to a power of two). Every per-object and
        per-light buffer calls this before it is written."""
        need = DynamicBuffer.capacity_for(count * record_bytes)
        if need <= self.binding_limit:
            return
        cap = DynamicBuffer.MIN_SIZE
        while cap * 2 <= self.binding_limit:
            cap *= 2
        lim = self.gpu.device.limits
        which = ("max-storage-buffer-binding-size" if int(lim["max-storage-buffer-binding-size"]) <= int(lim["max-buffer-size"])
                 else "max-buffer-size")
        raise ParameterError(
            f"scene: {count:,} {what} need a {need:,}-byte storage buffer ({record_bytes} bytes each, the size "
            f"rounded up to a power of two), more than this device binds ({self.binding_limit:,} bytes, its "
            f"{which}): at most {cap // record_bytes:,} {what} per frame fit; {fix}")

    # -- shadows -------------------------------------------------------------------------------------
    def shadow_resources(self, create: bool = True):
        """The renderer's persistent shadow textures and buffers (created on first use; with
        ``create=False``, None until something needed them)."""
        if self._shadows is None and create:
            from ..passes.shadows.resources import ShadowResources

            self._shadows = ShadowResources(self.gpu)
        return self._shadows

    def set_shadowed(self, kind: str, n: int) -> None:
        """A shadow pass gave the first ``n`` (packed) lights of type ``kind`` shadow maps this frame."""
        self.shadowed_counts[kind] = int(n)
        self.gpu.device.queue.write_buffer(self.counts_buffer, 16 + 4 * LIGHT_KINDS.index(kind),
                                           np.array([n], np.uint32))

    def moved_spheres(self):
        """(centres (M, 3), radii (M,)) of the old and the new world bounding spheres of every
        object whose world matrix — or whose mesh, or its shape (Mesh.set_vertices, a pose) —
        changed since the last frame, and of every object added (its new sphere) or removed (its
        old one): objects are matched across frames by Scene.object_uids, so an added object
        invalidates only the maps it touches (found in review: any add or remove redrew every map,
        and under a budget the shadows took frames to come back); a masked material's alpha test
        changed counts as its objects changing. Empty when nothing changed; None when there is no
        last frame to compare with (another scene, or after a failed frame: every map is drawn
        again)."""
        if self._moved is not None:
            return self._moved
        prev, cur = self._shadow_prev, self._shadow_frame
        if prev is None or cur is None:
            return None
        same = prev.uids is cur.uids and prev.spatial is cur.spatial and prev.alpha == cur.alpha and \
            prev.texset_ids is cur.texset_ids and (prev.meshes is cur.meshes  # (one cached list while no mesh changed)
                                                   or prev.mesh_identities() == cur.mesh_identities())
        if same:  # the same objects, meshes and alpha tests: row by row
            cand = self._candidates  # only these can differ from the last frame (None: any)
            if cand is None:
                moved = np.flatnonzero((prev.world != cur.world).any(axis=(1, 2)))
            else:
                moved = cand[(prev.world[cand] != cur.world[cand]).any(axis=(1, 2))]
            old_rows = moved
            lc_old, lr_old = prev.spatial.local_spheres
            if self._reshaped is not None:  # objects whose mesh changed shape moved too (from their old bounds)
                objs, c0, r0 = self._reshaped
                moved = np.union1d(moved, objs)
                old_rows = moved
                lc_old, lr_old = lc_old.copy(), lr_old.copy()
                lc_old[objs], lr_old[objs] = c0, r0
        else:  # objects added or removed, meshes or alpha tests changed: match the objects by uid
            _, i_old, i_new = np.intersect1d(prev.uids, cur.uids, assume_unique=True, return_indices=True)
            changed = (prev.world[i_old] != cur.world[i_new]).any(axis=(1, 2))
            changed |= prev.tokens()[i_old] != cur.tokens()[i_new]
            gone = np.ones(len(prev.uids), bool)
            gone[i_old] = False
            new = np.ones(len(cur.uids), bool)
            new[i_new] = False
            old_rows = np.concatenate([i_old[changed], np.flatnonzero(gone)])
            moved = np.concatenate([i_new[changed], np.flatnonzero(new)])
            # the old bounds: a new object set has a new graph (the old one intact); the same graph
            # took new local bounds in place for meshes that changed shape (_reshaped keeps the old)
            lc_old, lr_old = prev.spatial.local_spheres
            if prev.spatial is cur.spatial and self._reshaped is not None:
                objs, c0, r0 = self._reshaped
                lc_old, lr_old = lc_old.copy(), lr_old.copy()
                lc_old[objs], lr_old[objs] = c0, r0
        # blended objects cast no shadow: their motion changes none
        if prev.blended is not None and len(old_rows):
            old_rows = old_rows[~prev.blended[old_rows]]
        if self.blended is not None and len(moved):
            moved = moved[~self.blended[moved]]
        old = prev.world[old_rows]
        m3 = old[:, :3, :3]
        c_old = np.einsum("nij,nj->ni", m3, lc_old[old_rows]) + old[:, :3, 3]
        r_old = lr_old[old_rows] * stretch_bound(m3)
        wc, wr = self.spatial.world_spheres
        self._moved = (np.concatenate([c_old, wc[moved]]).reshape(-1, 3), np.concatenate([r_old, wr[moved]]))
        return self._moved

    def shadow_bind_group(self, layout=None):
        """Group 3 of passes/shadow_lookup.wgsl (1×1 dummies until a shadow pass draws maps)."""
        return self.shadow_resources().bind_group(layout)

    # -- bind groups (rebuilt only when a buffer or view changes; keys hold the objects) --
    def _bind_group(self, key, layout, entries):
        bg = self._bind_groups.get(key)
        if bg is None:
            if len(self._bind_groups) > 64:
                self._bind_groups.clear()
            bg = self._bind_groups[key] = self.gpu.device.create_bind_group(layout=layout, entries=entries)
        return bg

    def occlusion_culler(self):
        """The renderer's OcclusionCuller (created on first use)."""
        if self.occlusion is None:
            from ..passes.occlusion import OcclusionCuller

            self.occlusion = OcclusionCuller(self.gpu)
        return self.occlusion

    @contextlib.contextmanager
    def direct_draws(self, when: bool = True):
        """Inside: draws take every visible object through the identity slot table, not the
        occlusion culler's phase lists (``when`` False: unchanged) — for passes the pixel-centre
        occlusion test does not stand for (multisampled ones) or whose slots it never saw
        (the blended objects)."""
        phases = self.draw_phases
        if when:
            self.draw_phases = None
        try:
            yield
        finally:
            self.draw_phases = phases

    def remap_buffer(self):
        """The instance-index → slot table mesh vertex stages read this frame: the identity, or the
        occlusion culler's phase lists once a geometry pass culled."""
        return self.identity.buffer if self.draw_phases is None else self.occlusion.remap.buffer

    def mesh_bind_group(self, gpu, layout, extra: dict | None = None):
        extra = dict(extra or {})
        extra[7] = self.remap_buffer()
        key = ("mesh", layout, self.instances.buffer, tuple(sorted(extra.items(), key=lambda kv: kv[0])))
        return self._bind_group(key, layout, bind_entries({0: self.view_buffer, 1: self.instances.buffer, **extra}))

    def light_bind_group(self, layout, kind, depth_view, normals_view, *extra_views):
        buf = self.lights[kind]
        key = ("light", kind, layout, buf.buffer, depth_view, normals_view, extra_views)
        return self._bind_group(key, layout, bind_entries(
            [self.view_buffer, buf.buffer, depth_view, normals_view, *extra_views]))

    def tiled_light_bind_group(self, layout, params, depth_view, normals_view, extra: dict):
        """Bind group of the tiled light pass (passes/light_tiled.wgsl, light_tiled_subgroup.wgsl):
        view, params, point/spot/directional lights, the G-buffer, and ``extra`` = {binding: buffer
        or texture view} (tile bits, tile list, output)."""
        bufs = [self.lights[k].buffer for k in ("point", "spot", "directional")]
        key = ("tiled-lights", layout, params, *bufs, depth_view, normals_view, *sorted(extra.items()))
        return self._bind_group(key, layout, bind_entries(
            {0: self.view_buffer, 1: params, 2: bufs[0], 3: bufs[1], 4: bufs[2], 5: depth_view, 6: normals_view,
             **extra}))

    def forward_lights_bind_group(self, layout):
        bufs = [self.lights[k].buffer for k in LIGHT_KINDS]
        key = ("forward-lights", layout, *bufs)
        return self._bind_group(key, layout, bind_entries([*bufs, self.counts_buffer]))

    # -- material textures ---------------------------------------------------------------

    # -- textures (renderers/textures.py) ---------------------------------------------------------
    def texture_set_bind_group(self, texset: int):
        """Bind group (group 1) of texture set ``texset``: 0 is the untextured set (white textures)."""
        return self.textures.texture_set_bind_group(self.texture_sets, texset)

    def sprite_bind_group(self, layout, tex, sampler):
        """The particle pass's group 1 for sprite ``tex`` (None: white)."""
        return self.textures.sprite_bind_group(layout, tex, sampler)
