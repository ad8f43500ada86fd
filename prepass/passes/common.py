"""Pipeline building blocks shared by the passes: cached layouts and pipelines, vertex layouts,
the material texture-set layout and the instanced mesh draws."""

from __future__ import annotations

import numpy as np

from ..scene.mesh import VERTEX_STRIDE
from ..shaders.compose import shader_module

#: the standard material: every mesh-drawing pass uses its entry points
MATERIAL_SHADER = "materials/standard.wgsl"

# The mesh vertex layout (prepass/scene/mesh.py): position, normal, uv, tangent, uv1, colour.
MESH_VERTEX_LAYOUT = {
    "array_stride": VERTEX_STRIDE,
    "step_mode": "vertex",
    "attributes": [
        {"format": "float32x3", "offset": 0, "shader_location": 0},
        {"format": "float32x3", "offset": 12, "shader_location": 1},
        {"format": "float32x2", "offset": 24, "shader_location": 2},
        {"format": "float32x4", "offset": 32, "shader_location": 3},
        {"format": "float32x2", "offset": 48, "shader_location": 4},
        {"format": "float32x4", "offset": 56, "shader_location": 5},
    ],
}

# Light volumes carry positions only.
POSITION_VERTEX_LAYOUT = {
    "array_stride": 12,
    "step_mode": "vertex",
    "attributes": [{"format": "float32x3", "offset": 0, "shader_location": 0}],
}


def dispatch_rows(gpu, groups: int, width: int | None = None) -> tuple[int, int]:
    """(x, y) workgroups of a compute grid of ``groups`` workgroups laid out in rows: a dimension
    holds at most the device's ``max-compute-workgroups-per-dimension`` (or ``width``, for tests)."""
    limit = width or int(gpu.device.limits["max-compute-workgroups-per-dimension"])
    return min(groups, limit), -(-groups // limit)


def uniform_entry(binding: int, visibility) -> dict:
    return {"binding": binding, "visibility": visibility, "buffer": {"type": "uniform"}}


def storage_entry(binding: int, visibility) -> dict:
    return {"binding": binding, "visibility": visibility, "buffer": {"type": "read-only-storage"}}


def texture_entry(binding: int, visibility, sample_type: str = "unfilterable-float", multisampled=False) -> dict:
    return {
        "binding": binding,
        "visibility": visibility,
        "texture": {"sample_type": sample_type, "view_dimension": "2d", "multisampled": multisampled},
    }


def sampler_entry(binding: int, visibility) -> dict:
    return {"binding": binding, "visibility": visibility, "sampler": {"type": "filtering"}}


def bind_group_layout(gpu, name: str, entries: list):
    key = (name, repr(entries))
    return gpu.caches.bind_group_layouts.get(
        key, lambda: gpu.device.create_bind_group_layout(label=name, entries=entries)
    )


def pipeline_layout(gpu, name: str, bgls: list):
    key = (name, tuple(id(b) for b in bgls))
    return gpu.caches.pipeline_layouts.get(
        key, lambda: gpu.device.create_pipeline_layout(label=name, bind_group_layouts=bgls)
    )


def render_pipeline(gpu, name: str, shader: str, layout, *, vertex_buffers=(), targets=(), depth=None,
                    cull="back", samples=1, defines=None, vs="vs_main", fs="fs_main", front_face="ccw"):
    """Cached render pipeline. ``targets`` is a list of (format, blend or None); ``depth`` a
    depth_stencil dict or None; ``fs=None`` makes a depth-only pipeline (no fragment stage);
    ``front_face`` "cw" for mirrored objects (:func:`variant_front`). Every input is part of the
    cache key."""
    key = (name, shader, id(layout), repr(vertex_buffers), repr(targets), repr(depth), cull, samples,
           tuple(sorted((defines or {}).items())), vs, fs, front_face)

    def create():
        module = shader_module(gpu, shader, defines)
        frag_targets = [{"format": f, "blend": b, "write_mask": 0xF} for f, b in targets]
        desc = dict(
            label=name,
            layout=layout,
            vertex={"module": module, "entry_point": vs, "buffers": list(vertex_buffers)},
            primitive={"topology": "triangle-list", "front_face": front_face, "cull_mode": cull},
            multisample={"count": samples, "mask": 0xFFFFFFFF, "alpha_to_coverage_enabled": False},
        )
        if fs is not None:
            desc["fragment"] = {"module": module, "entry_point": fs, "targets": frag_targets}
        if depth is not None:
            desc["depth_stencil"] = depth
        return gpu.device.create_render_pipeline(**desc)

    return gpu.caches.pipelines.get(key, create)


ADDITIVE = {
    "color": {"operation": "add", "src_factor": "one", "dst_factor": "one"},
    "alpha": {"operation": "add", "src_factor": "one", "dst_factor": "one"},
}


def mesh_bind_group_layout(gpu, name: str, extra_entries=()):
    """Group 0 of every mesh-drawing pass: view uniform (0), instances (1), the instance-index →
    slot remap (7, vertex stage; SceneData.mesh_bind_group binds it), plus extras."""
    import wgpu

    vf = wgpu.ShaderStage.VERTEX | wgpu.ShaderStage.FRAGMENT
    return bind_group_layout(gpu, name, [uniform_entry(0, vf), storage_entry(1, vf), *extra_entries,
                                         storage_entry(7, wgpu.ShaderStage.VERTEX)])


def texture_set_layout(gpu):
    """Group 1 of every mesh-drawing pass: the material's five textures, samplers and texcoord sets."""
    import wgpu

    f = wgpu.ShaderStage.FRAGMENT
    entries = [texture_entry(i, f, "float") for i in range(5)] + [sampler_entry(5 + i, f) for i in range(5)]
    entries.append(uniform_entry(10, f))
    return bind_group_layout(gpu, "texture-set", entries)


#: How many :func:`pipeline_variant` values there are (bits: 1 textured, 2 double-sided, 4 masked,
#: 8 mirrored).
VARIANT_COUNT = 16
MIRRORED = 8


def variant_cull(variant: int) -> str:
    """The face culling of a :func:`pipeline_variant`: none for double-sided materials."""
    return "none" if variant & 2 else "back"


def variant_front(variant: int) -> str:
    """The front face of a :func:`pipeline_variant`: a mirrored object (a model matrix of negative
    determinant — a negative scale — which reverses its triangles' winding on the screen, glTF's
    rule too) has clockwise front faces, so its culling and ``front_facing`` stay right."""
    return "cw" if variant & MIRRORED else "ccw"


def variant_label(name: str, variant: int) -> str:
    return (f"{name}{'-textured' if variant & 1 else ''}{'-double' if variant & 2 else ''}"
            f"{'-masked' if variant & 4 else ''}{'-mirrored' if variant & MIRRORED else ''}")


def variant_defines(variant: int) -> dict:
    """The standard material's defines for a :func:`pipeline_variant`."""
    return {"TEXTURED": bool(variant & 1), "MASKED": bool(variant & 4)}


class PipelineVariants:
    """A pass's pipelines by :func:`pipeline_variant`, each built the first time a draw asks for it
    (a scene without double-sided or masked materials never compiles those variants)."""

    def __init__(self, build):
        self._build = build
        self._made: dict = {}

    def __getitem__(self, variant: int):
        if not 0 <= variant < VARIANT_COUNT:
            raise IndexError(variant)
        if variant not in self._made:
            self._made[variant] = self._build(variant)
        return self._made[variant]

    def __len__(self) -> int:
        return VARIANT_COUNT


def material_pipelines(gpu, name: str, layout, **kw) -> PipelineVariants:
    """The variants of a standard-material pipeline, indexed by :func:`pipeline_variant`:
    (untextured, textured) × (back faces culled, both faces drawn) × (opaque, alpha-tested) ×
    (counter-clockwise, clockwise front faces: mirrored); defines TEXTURED and MASKED."""
    def build(v):
        return render_pipeline(gpu, variant_label(name, v), MATERIAL_SHADER, layout, defines=variant_defines(v),
                               cull=variant_cull(v), front_face=variant_front(v), **kw)
    return PipelineVariants(build)


def _set_variant(material) -> int:
    """A texture set's part of :func:`pipeline_variant` (0 for set 0 and the vertex-colour set, None)."""
    if material is None:
        return 0
    return int(material.textured) + 2 * bool(material.double_sided) + 4 * bool(material.masked)


def pipeline_variant(data, texset: int, mirrored: int = 0) -> int:
    """Which of :func:`material_pipelines` a run of texture set ``texset`` draws with: + 1 for the
    textured variant (a set with textures), + 2 for a double-sided material (no culling; the
    shader reverses the normal of back faces), + 4 for a masked one (the alpha test), + 8 for a
    run of mirrored objects (clockwise front faces). Texture set 0 is untextured, single-sided and
    opaque, and so is the set (None) of untextured objects with vertex colours
    (renderers/scene_data.py)."""
    m = MIRRORED if mirrored else 0
    return m if texset == 0 else _set_variant(data.texture_sets[texset]) + m


def pipeline_variants(data, rows: np.ndarray) -> np.ndarray:
    """:func:`pipeline_variant` of every run of ``rows`` ((R, 5): texture set, mesh, first slot,
    count, mirrored), vectorised."""
    flags = np.array([0] + [_set_variant(m) for m in data.texture_sets[1:]], np.int64)
    return flags[rows[:, 0]] + MIRRORED * (rows[:, 4] != 0)


#: records per multi-draw call: Vulkan promises maxDrawIndirectCount ≥ 2¹⁶ − 1 only
MAX_MULTI_DRAW = 65535
RECORD_BYTES = 20  # an indexed indirect draw: 5 u32


def indexed_records(mesh_ranges: np.ndarray, meshes, counts, firsts) -> np.ndarray:
    """Indexed indirect draw records (index count, instance count, first index, base vertex, first
    instance) of runs of ``meshes`` (rows of ``mesh_ranges``: index count, first index, base vertex)
    with ``counts`` instances from slot ``firsts``, as the u32 words a buffer takes (base vertex is
    signed)."""
    ranges = mesh_ranges[np.asarray(meshes, np.int64)]
    counts = np.broadcast_to(np.asarray(counts, np.int64), (len(ranges),))
    rec = np.stack([ranges[:, 0], counts, ranges[:, 1], ranges[:, 2], np.asarray(firsts, np.int64)], axis=1)
    return rec.astype(np.int32).view(np.uint32).reshape(-1)


def multi_draw(rp, buffer, offset: int, count: int) -> None:
    """``count`` consecutive indexed indirect records of ``buffer`` from byte ``offset``, one call
    (wgpu-native's multi_draw_indexed_indirect; where GPU.multi_draw holds)."""
    from wgpu.backends.wgpu_native.extras import multi_draw_indexed_indirect

    multi_draw_indexed_indirect(rp, buffer, offset=offset, count=count)


def draw_meshes(rp, data, ctx, texture_group: int | None = 1, pipelines: tuple | None = None,
                rows: tuple | None = None, transparent: bool = False) -> None:
    """Record the instanced draws of this frame's opaque runs (``data.draw_rows``; ``rows`` =
    (start, stop): a part of them) or of its transparent runs (``transparent``:
    ``data.transparent_rows``, back to front): one per run of equal (texture set, mesh, mirrored),
    binding the run's texture set at ``texture_group`` (None: the pipeline has no texture group)
    and, given ``pipelines`` (indexed by :func:`pipeline_variant`, as :func:`material_pipelines`
    returns them), the variant the run needs. Runs are (texture set, mesh, first slot, count,
    mirrored).

    A span of consecutive runs with one pipeline and texture set is one multi-draw where the
    device has it (GPU.multi_draw): of the occlusion culler's records (one per phase; a phase's
    records are consecutive: occlusion.record_offset), else of this frame's record of every run
    (SceneData.direct_args) — in run order, so the same image. 10,000 distinct meshes: one call
    instead of 10,000 a phase, the spans found by numpy."""
    if transparent:  # direct draws: their records follow the opaque runs' in direct_args, the culler has none
        rows_all, base, phases = data.transparent_rows, len(data.draw_rows), None
    else:
        rows_all, base, phases = data.draw_rows, 0, data.draw_phases  # phases None: direct draws
    start, stop = (0, len(rows_all)) if rows is None else rows
    if stop <= start:
        return
    d = rows_all[start:stop]
    rp.set_vertex_buffer(0, data.vertex_buffer)
    rp.set_index_buffer(data.index_buffer, "uint32")
    variants = None if pipelines is None else pipeline_variants(data, d)
    # span starts: where the pipeline or the bound texture set changes, and every MAX_MULTI_DRAW runs
    change = np.zeros(len(d), bool)
    change[0] = True
    if variants is not None:
        change[1:] |= variants[1:] != variants[:-1]
    if texture_group is not None:
        change[1:] |= d[1:, 0] != d[:-1, 0]
    change[::MAX_MULTI_DRAW] = True
    starts = np.flatnonzero(change)
    ends = np.r_[starts[1:], len(d)]
    multi = ctx.gpu.multi_draw
    direct_records = phases is None and data.direct_records()
    calls = 0
    variant = bound = None
    for a, b in zip(starts.tolist(), ends.tolist()):
        texset = int(d[a, 0])
        if variants is not None and int(variants[a]) != variant:
            variant = int(variants[a])
            rp.set_pipeline(pipelines[variant])
        if texture_group is not None and texset != bound:
            rp.set_bind_group(texture_group, data.texture_set_bind_group(texset))
            bound = texset
        if phases is not None:
            calls += len(phases) * (1 if multi else b - a)
            for phase in phases:
                draw_records(rp, data, phase, start + a, b - a, multi)
        elif direct_records:
            multi_draw(rp, data.direct_args.buffer, (base + start + a) * RECORD_BYTES, b - a)
            calls += 1
        else:
            for _, mesh_id, first, count, _ in d[a:b].tolist():
                index_count, first_index, base_vertex = data.mesh_ranges[mesh_id]
                rp.draw_indexed(int(index_count), count, int(first_index), int(base_vertex), first)
            calls += b - a
    ctx.draw(calls)


def draw_records(rp, data, phase: int, run: int, count: int, multi: bool) -> None:
    """The occlusion culler's indirect records of phase ``phase`` for runs ``run`` … ``run +
    count − 1`` of draw_rows: one multi-draw, or one indirect draw each."""
    from .occlusion import record_offset

    args = data.occlusion.args.buffer
    offset = record_offset(phase, run, len(data.draw_rows))
    if multi:
        multi_draw(rp, args, offset, count)
        return
    for k in range(count):
        rp.draw_indexed_indirect(args, offset + k * RECORD_BYTES)


def depth_prepass(gpu, ctx, encoder, depth_view, samples: int, label: str) -> None:
    """Depth-only draw of every object (the material's vertex stage; no fragment stage, except the
    alpha test of masked materials, fs_mask)."""
    data = ctx.data
    bgl = mesh_bind_group_layout(gpu, "mesh-view-instances")
    layout = pipeline_layout(gpu, "depth-only", [bgl, texture_set_layout(gpu)])

    def build(v):  # only the culling and the alpha test matter here
        masked = bool(v & 4)
        return render_pipeline(
            gpu, "depth-only-masked" if masked else "depth-only", MATERIAL_SHADER, layout,
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=(), fs="fs_mask" if masked else None, samples=samples,
            defines=variant_defines(v) if masked else {"TEXTURED": False, "MASKED": False},
            depth={"format": "depth32float", "depth_write_enabled": True, "depth_compare": "greater"},
            cull=variant_cull(v), front_face=variant_front(v))
    rp = ctx.begin_render_pass(encoder, label=label, color_attachments=[], depth_stencil_attachment={
        "view": depth_view, "depth_load_op": "clear", "depth_store_op": "store", "depth_clear_value": 0.0})
    if data.instance_count:
        rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl))
        draw_meshes(rp, data, ctx, pipelines=PipelineVariants(build))
    rp.end()
