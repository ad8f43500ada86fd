"""GPU side of the shadow system: the persistent shadow textures, the per-frame shadow constants,
the bind group every lit shader reads (group 3 of passes/shadow_lookup.wgsl) and the tile
renderer both shadow passes draw their maps with.

Shadow maps outlive a frame (the cache reuses them), so they are not frame targets from the
transient pool: :class:`ShadowResources` (one per renderer, ``SceneData.shadow_resources()``)
owns them —

    cascades  depth32float 2D array, one layer per (directional light, cascade), resolution²
    atlas     depth32float 2D, the shadow-map cache of point and spot lights (tiles)

— plus the uniform ``ShadowGlobals`` (cascade matrices and spheres, biases, filter radii) and the
storage buffer of ``ShadowLight`` records (one per shadowed point light, then one per shadowed
spot light, in the lights' packed order). Until a pass needs them the textures are 1×1 dummies,
so a scene without shadows allocates nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...frame.uniforms import gpu_matrix
from ...gpu.buffers import DynamicBuffer
from ...scene.mesh import VERTEX_STRIDE
from ..common import (MAX_MULTI_DRAW, MESH_VERTEX_LAYOUT, RECORD_BYTES, bind_group_layout, indexed_records, multi_draw,
                      pipeline_layout, render_pipeline, storage_entry, texture_set_layout, uniform_entry)

#: lib/shadows.wgsl limits
MAX_CASCADES = 4
MAX_DIRECTIONAL = 4
#: floats of struct Cascade / ShadowGlobals / ShadowLight
CASCADE_FLOATS = 16 + 4 + 4
GLOBALS_FLOATS = MAX_CASCADES * MAX_DIRECTIONAL * CASCADE_FLOATS + 5 * 4
LIGHT_RECORD_FLOATS = 16 + 4 + 6 * 4
#: offsets (floats) of the ShadowGlobals fields after the cascades
G_CSM, G_CSM_BIAS, G_ATLAS, G_ATLAS_BIAS, G_BASES = (MAX_CASCADES * MAX_DIRECTIONAL * CASCADE_FLOATS + 4 * i
                                                     for i in range(5))
#: shadow kinds (lib/shadows.wgsl SHADOW_*)
KIND_NONE, KIND_SPOT, KIND_CUBE, KIND_PARABOLOID = 0, 1, 2, 3
#: atlas tiles per kind
TILES_OF_KIND = {KIND_NONE: 0, KIND_SPOT: 1, KIND_CUBE: 6, KIND_PARABOLOID: 2}
#: bytes per tile slot of the tile renderer's uniform (dynamic offsets must be multiples of 256)
TILE_SLOT = 256
TILE_FLOATS = 16 + 4 + 4

#: positions only, from the interleaved mesh vertex buffer
SHADOW_VERTEX_LAYOUT = {
    "array_stride": VERTEX_STRIDE,
    "step_mode": "vertex",
    "attributes": [{"format": "float32x3", "offset": 0, "shader_location": 0}],
}


def shadow_bind_group_layout(gpu):
    """Group 3 of every shader that includes passes/shadow_lookup.wgsl."""
    import wgpu

    f = wgpu.ShaderStage.FRAGMENT
    return bind_group_layout(gpu, "shadow-lookup", [
        uniform_entry(0, f), storage_entry(1, f),
        {"binding": 2, "visibility": f, "texture": {"sample_type": "depth", "view_dimension": "2d-array",
                                                   "multisampled": False}},
        {"binding": 3, "visibility": f, "texture": {"sample_type": "depth", "view_dimension": "2d",
                                                   "multisampled": False}},
        {"binding": 4, "visibility": f, "sampler": {"type": "comparison"}},
    ])


def empty_bind_group_layout(gpu):
    return bind_group_layout(gpu, "empty", [])


def _usage():
    import wgpu

    return (wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.TEXTURE_BINDING
            | wgpu.TextureUsage.COPY_SRC)


class ShadowResources:
    """The persistent shadow textures and buffers of one renderer (see the module docstring)."""

    def __init__(self, gpu):
        import wgpu

        self.gpu = gpu
        dev = gpu.device
        self.globals = np.zeros(GLOBALS_FLOATS, np.float32)
        self.globals_buffer = dev.create_buffer(label="shadow-globals", size=self.globals.nbytes,
                                                usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.records = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, "shadow-lights")
        self.records.write(np.zeros(LIGHT_RECORD_FLOATS, np.float32))
        self.sampler = gpu.caches.sampler(compare="greater-equal", mag_filter="linear", min_filter="linear",
                                          address_mode_u="clamp-to-edge", address_mode_v="clamp-to-edge")
        self.cascade_texture = self.cascade_view = None
        self.cascade_size, self.cascade_layers = 0, 0
        self.atlas_texture = self.atlas_view = None
        self.atlas_size = 0
        self._set_cascades(1, 1)
        self._set_atlas(1)
        self._groups: dict = {}
        self._empty = None
        #: filled by the passes for tests and debug views (see csm.py / atlas.py)
        self.cascade_fits: list = []
        self.atlas_cache = None

    # -- textures --------------------------------------------------------------------------------
    def _set_cascades(self, size: int, layers: int) -> None:
        if self.cascade_texture is not None:
            self.cascade_texture.destroy()
        self.cascade_texture = self.gpu.device.create_texture(
            label="shadow-cascades", size=(size, size, layers), format="depth32float", usage=_usage(),
            dimension="2d")
        self.cascade_view = self.cascade_texture.create_view(dimension="2d-array")
        self.layer_views = [self.cascade_texture.create_view(dimension="2d", base_array_layer=i, array_layer_count=1)
                            for i in range(layers)]
        self.cascade_size, self.cascade_layers = size, layers

    def ensure_cascades(self, size: int, layers: int) -> bool:
        """Cascade array of ``size``² × ≥ ``layers``; True when (re)created (every layer then needs drawing)."""
        if self.cascade_size == size and self.cascade_layers >= layers:
            return False
        self._set_cascades(size, max(layers, self.cascade_layers if self.cascade_size == size else layers))
        return True

    def _set_atlas(self, size: int) -> None:
        if self.atlas_texture is not None:
            self.atlas_texture.destroy()
        self.atlas_texture = self.gpu.device.create_texture(
            label="shadow-atlas", size=(size, size, 1), format="depth32float", usage=_usage())
        self.atlas_view = self.atlas_texture.create_view()
        self.atlas_size = size

    def ensure_atlas(self, size: int) -> bool:
        """Atlas of ``size``²; True when (re)created (its contents are then undefined)."""
        if self.atlas_size == size:
            return False
        self._set_atlas(size)
        return True

    # -- uploads and bindings ----------------------------------------------------------------------
    def write_globals(self) -> None:
        self.gpu.device.queue.write_buffer(self.globals_buffer, 0, self.globals)

    def set_u32(self, offset: int, values) -> None:
        self.globals[offset: offset + len(values)] = np.asarray(values, np.uint32).view(np.float32)

    def bind_group(self, layout=None):
        """Group 3 (passes/shadow_lookup.wgsl) over the current textures and buffers."""
        layout = layout or shadow_bind_group_layout(self.gpu)
        key = (id(layout), id(self.records.buffer), id(self.cascade_view), id(self.atlas_view))
        bg = self._groups.get(key)
        if bg is None:
            self._groups.clear()  # old textures / buffers are gone
            bg = self._groups[key] = self.gpu.device.create_bind_group(layout=layout, entries=[
                {"binding": 0, "resource": {"buffer": self.globals_buffer, "offset": 0,
                                            "size": self.globals_buffer.size}},
                {"binding": 1, "resource": {"buffer": self.records.buffer, "offset": 0,
                                            "size": self.records.buffer.size}},
                {"binding": 2, "resource": self.cascade_view},
                {"binding": 3, "resource": self.atlas_view},
                {"binding": 4, "resource": self.sampler},
            ])
        return bg

    def empty_bind_group(self):
        """The empty groups 1 and 2 of the screen-space light pipelines that read shadows (group 3)."""
        if self._empty is None:
            self._empty = self.gpu.device.create_bind_group(layout=empty_bind_group_layout(self.gpu), entries=[])
        return self._empty

    def read_atlas(self) -> np.ndarray:
        """(S, S) float32 copy of the atlas (debug view, tests)."""
        return _read_layer(self.gpu, self.atlas_texture, self.atlas_size, 0)

    def read_cascades(self) -> np.ndarray:
        """(layers, R, R) float32 copy of the cascade array (debug view, tests)."""
        return np.stack([_read_layer(self.gpu, self.cascade_texture, self.cascade_size, i)
                         for i in range(self.cascade_layers)])


def _read_layer(gpu, texture, size: int, layer: int) -> np.ndarray:
    import wgpu

    from ...gpu.readback import padded_bytes_per_row, strip_rows

    dev = gpu.device
    bpr = padded_bytes_per_row(size, 4)
    buf = dev.create_buffer(size=bpr * size, usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)
    enc = dev.create_command_encoder()
    enc.copy_texture_to_buffer({"texture": texture, "mip_level": 0, "origin": (0, 0, layer), "aspect": "depth-only"},
                               {"buffer": buf, "offset": 0, "bytes_per_row": bpr, "rows_per_image": size},
                               (size, size, 1))
    dev.queue.submit([enc.finish()])
    buf.map_sync("read")
    try:
        raw = np.frombuffer(buf.read_mapped(copy=True), np.uint8)
    finally:
        buf.unmap()
        buf.destroy()
    return np.ascontiguousarray(strip_rows(raw, size, size, 4, bpr)).view(np.float32).reshape(size, size)


# -- tile rendering ---------------------------------------------------------------------------------
@dataclass
class Tile:
    """One shadow map (a cascade layer or an atlas tile) to draw this frame."""

    view: object  # texture view to draw into
    viewport: tuple  # x, y, width, height in texels
    matrix: np.ndarray  # world → clip (or → light frame for a paraboloid)
    planes: np.ndarray  # (P, 4) world planes of its frustum (the SpatialGraph picks the casters)
    paraboloid: float = 0.0  # ±1: a dual-paraboloid hemisphere; 0: a matrix projection
    scale: float = 1.0  # paraboloid scale s
    near: float = 0.0  # paraboloid near (depth = near / distance)
    min_cos: float = -1.0  # paraboloid: lowest cosine to the axis that is drawn
    reach: tuple | None = None  # (centre, radius): casters must also touch this sphere (a light's range)


class TileRenderer:
    """Draws shadow maps: per tile, the SpatialGraph's casters in its frustum, instanced per mesh.

    One upload per frame of each kind: every object's world matrix, the caster object index per
    instance (tiles concatenated, each sorted by mesh) and one 256-byte uniform slot per tile
    (bound with a dynamic offset). Tiles sharing a texture view are drawn in one render pass;
    ``clear="tile"`` clears each tile with a triangle at depth 0 (the atlas keeps its other
    tiles), ``clear="view"`` clears the whole view (a cascade layer)."""

    def __init__(self, gpu, label: str):
        import wgpu

        self.gpu = gpu
        dev = gpu.device
        self.label = label
        self.worlds = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, f"{label}-caster-worlds")
        self.casters = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, f"{label}-casters")
        self.slots = DynamicBuffer(dev, wgpu.BufferUsage.UNIFORM, f"{label}-tiles")
        # every run's draw as an indexed indirect record, where the device multi-draws with first
        # instances: a tile's runs of one pipeline (and texture set) are then one call
        self.args = DynamicBuffer(dev, wgpu.BufferUsage.INDIRECT | wgpu.BufferUsage.COPY_DST, f"{label}-draws")
        self._bg = None
        self._bg_key = None

    def _layouts(self):
        import wgpu

        v, f = wgpu.ShaderStage.VERTEX, wgpu.ShaderStage.FRAGMENT
        bgl = bind_group_layout(self.gpu, "shadow-depth", [
            {"binding": 0, "visibility": v | f, "buffer": {"type": "uniform", "has_dynamic_offset": True,
                                                          "min_binding_size": TILE_FLOATS * 4}},
            storage_entry(1, v), storage_entry(2, v)])
        return bgl, pipeline_layout(self.gpu, "shadow-depth", [bgl])

    def _masked_pipelines(self, bgl):
        """(depth, paraboloid) pipelines of casters with a masked material: the mesh's texcoords and
        the material's texture set (group 1) for the alpha test."""
        layout = pipeline_layout(self.gpu, "shadow-depth-masked", [bgl, texture_set_layout(self.gpu)])
        shader = "passes/shadow_depth.wgsl"
        test = {"format": "depth32float", "depth_write_enabled": True, "depth_compare": "greater"}
        return tuple(render_pipeline(self.gpu, f"shadow-{kind}-masked", shader, layout,
                                     vertex_buffers=[MESH_VERTEX_LAYOUT], cull="none", vs=f"vs_{kind}_masked",
                                     fs=f"fs_{kind}_masked", depth=test) for kind in ("depth", "paraboloid"))

    def _pipelines(self, layout):
        shader = "passes/shadow_depth.wgsl"
        gpu = self.gpu
        clear = render_pipeline(gpu, "shadow-clear", shader, layout, cull="none", fs=None, vs="vs_clear",
                                depth={"format": "depth32float", "depth_write_enabled": True,
                                       "depth_compare": "always"})
        test = {"format": "depth32float", "depth_write_enabled": True, "depth_compare": "greater"}
        depth = render_pipeline(gpu, "shadow-depth", shader, layout, vertex_buffers=[SHADOW_VERTEX_LAYOUT],
                                cull="none", fs=None, vs="vs_depth", depth=test)
        para = render_pipeline(gpu, "shadow-paraboloid", shader, layout, vertex_buffers=[SHADOW_VERTEX_LAYOUT],
                               cull="none", vs="vs_paraboloid", fs="fs_paraboloid", depth=test)
        return clear, depth, para

    def render(self, ctx, encoder, tiles: list, clear: str = "tile") -> int:
        """Record ``tiles``; returns the number of draw calls."""
        if not tiles:
            return 0
        data = ctx.data
        n_obj = data.scene.object_count if data.scene is not None else 0
        # each tile's casters: its frustum ∩ the light's range, all tiles in one query (one per tile
        # had cost ~100 µs a tile: 16 ms a frame with 160 tiles redrawn)
        if n_obj:
            tile_of, objs = data.spatial.query_frusta([t.planes for t in tiles], [t.reach for t in tiles])
        else:
            tile_of = objs = np.zeros(0, np.int64)
        if data.blended is not None and len(objs):  # blended (transparent) objects cast no shadow
            keep = ~data.blended[objs]
            tile_of, objs = tile_of[keep], objs[keep]
        if len(objs):  # nor objects scaled to nothing (world radius 0: no pixel in any map)
            keep = data.spatial.world_spheres[1][objs] > 0
            if not keep.all():
                tile_of, objs = tile_of[keep], objs[keep]
        mesh_ids = data.scene.mesh_ids if n_obj else np.zeros(0, np.int64)
        n_mesh = max(len(data.mesh_ranges), 1)
        # casters with a masked material draw by texture set (their alpha test's textures); the
        # others share set 0 (their draws need no material)
        masked = data.scene.alpha_sets("mask") if n_obj else np.zeros(1, bool)
        n_set = len(masked)
        texset = data.scene.texset_ids[objs] if len(objs) else np.zeros(0, np.int64)
        texset = np.where(masked[texset], texset, 0)
        key = (tile_of * n_set + texset) * n_mesh + (mesh_ids[objs] if len(objs) else 0)
        order = np.argsort(key, kind="stable")
        objs, key = objs[order], key[order]
        if len(key):
            starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
            runs = np.stack([key[starts] // (n_set * n_mesh), key[starts] // n_mesh % n_set, key[starts] % n_mesh,
                             starts, np.diff(np.r_[starts, len(key)])], axis=1)
        else:
            runs = np.zeros((0, 5), np.int64)
        # uploads: world matrices (all objects), caster indices, tile slots
        data.check_binding(n_obj, 64, "objects in a scene with shadows", "use fewer objects, or lights without shadows")
        data.check_binding(len(objs), 4, "(shadow tile, caster) pairs", "use fewer shadowed lights or objects")
        if n_obj:
            self.worlds.write(gpu_matrix(data.world).reshape(n_obj, 16))
        else:
            self.worlds.write(np.zeros(16, np.float32))
        self.casters.write(objs.astype(np.uint32) if len(objs) else np.zeros(1, np.uint32))
        slots = np.zeros((len(tiles), TILE_SLOT // 4), np.float32)
        for i, t in enumerate(tiles):
            slots[i, 0:16] = gpu_matrix(t.matrix).ravel()
            slots[i, 16:20] = (t.paraboloid, t.scale, t.near, t.min_cos)
            slots[i, 20:24] = t.viewport
        self.slots.write(slots)
        bgl, layout = self._layouts()
        key_bg = (self.slots.buffer, self.worlds.buffer, self.casters.buffer)
        if self._bg_key != key_bg:
            self._bg = self.gpu.device.create_bind_group(layout=bgl, entries=[
                {"binding": 0, "resource": {"buffer": self.slots.buffer, "offset": 0, "size": TILE_FLOATS * 4}},
                {"binding": 1, "resource": {"buffer": self.worlds.buffer, "offset": 0,
                                            "size": self.worlds.buffer.size}},
                {"binding": 2, "resource": {"buffer": self.casters.buffer, "offset": 0,
                                            "size": self.casters.buffer.size}},
            ])
            self._bg_key = key_bg
        clear_pipe, depth_pipe, para_pipe = self._pipelines(layout)
        masked_pipes = self._masked_pipelines(bgl) if (runs[:, 1] > 0).any() else None
        multi = len(runs) > 0 and self.gpu.multi_draw
        if multi:
            self.args.write(indexed_records(data.mesh_ranges, runs[:, 2], runs[:, 4], runs[:, 3]))
            # the groups of one call: a tile's runs of one texture set (sorted together), ≤ MAX_MULTI_DRAW
            change = np.zeros(len(runs), bool)
            change[0] = True
            change[1:] = (runs[1:, 0] != runs[:-1, 0]) | (runs[1:, 1] != runs[:-1, 1])
            change[::MAX_MULTI_DRAW] = True
            group_starts = np.flatnonzero(change)
            group_end = dict(zip(group_starts.tolist(), np.r_[group_starts[1:], len(runs)].tolist()))
        draws = 0
        run_i = 0
        rows = runs.tolist()  # (Python ints: one conversion, not one a run)
        i = 0
        while i < len(tiles):  # one render pass per run of tiles sharing a view
            j = i
            while j < len(tiles) and tiles[j].view is tiles[i].view:
                j += 1
            att = {"view": tiles[i].view, "depth_store_op": "store"}
            if clear == "view":
                att.update(depth_load_op="clear", depth_clear_value=0.0)
            else:
                att.update(depth_load_op="load")
            rp = ctx.begin_render_pass(encoder, label=f"{self.label} maps", color_attachments=[],
                                       depth_stencil_attachment=att)
            if n_obj:
                rp.set_vertex_buffer(0, data.vertex_buffer)
                rp.set_index_buffer(data.index_buffer, "uint32")
            for k in range(i, j):
                t = tiles[k]
                x, y, w, h = (int(v) for v in t.viewport)
                rp.set_viewport(x, y, w, h, 0.0, 1.0)
                rp.set_scissor_rect(x, y, w, h)
                rp.set_bind_group(0, self._bg, [k * TILE_SLOT])
                if clear == "tile":
                    rp.set_pipeline(clear_pipe)
                    rp.draw(3, 1, 0, 0)
                    draws += 1
                current = None
                while run_i < len(rows) and rows[run_i][0] == k:
                    _, texset, mesh, first, count = rows[run_i]
                    pipe = (masked_pipes[int(t.paraboloid)] if texset else
                            para_pipe if t.paraboloid else depth_pipe)
                    if pipe is not current:
                        rp.set_pipeline(pipe)
                        current = pipe
                    if texset:
                        rp.set_bind_group(1, data.texture_set_bind_group(texset))
                    if multi:  # this tile's runs of this texture set: one call
                        end = group_end[run_i]
                        multi_draw(rp, self.args.buffer, run_i * RECORD_BYTES, end - run_i)
                        draws += 1
                        run_i = end
                        continue
                    index_count, first_index, base_vertex = data.mesh_ranges[mesh]
                    rp.draw_indexed(int(index_count), count, int(first_index), int(base_vertex), first)
                    draws += 1
                    run_i += 1
            rp.end()
            i = j
        ctx.draw(draws)
        return draws
