"""Screen-space light passes: Light Pre-Pass accumulation and classic deferred shading.

Light volumes (both passes): one draw call per light type, light records in one
storage buffer per type: directional lights are instanced full-screen
triangles; point and spot lights are instanced light volumes (sphere, cone)
drawn back-face with a ``less-equal`` reverse-Z depth test against the scene,
so a light costs the pixels its volume covers. The depth buffer is bound
read-only as the depth attachment *and* sampled for position reconstruction.

LightAccumulationPass writes the Light Pre-Pass light buffer (two G-buffer
reads per light pixel: depth, normals). DeferredShadePass evaluates the full
material per light from the fat G-buffer (four reads: depth, normals, albedo,
specular) into the HDR target, after an ambient/composition draw.

Tiled light culling (LightAccumulationPass only; option ``tiled``, by default
from ``tiled_min_lights`` unshadowed point and spot lights on): the light
buffer is cleared, ``cs_cull`` of passes/light_tiled.wgsl gives every 8×8 tile
one bit per light whose sphere touches the box of the tile's frustum between its
depths and that can face one of its normals — in one of two sets, by whether the
light's specular lobe can exceed ``specular_cutoff`` in the tile — and lists the
tiles with a surface; ``cs_shade``, dispatched indirectly over that list, sums
each pixel's lights in fp32 (the second set's diffuse terms only) and stores once. Where the device has subgroups of ≥ 8 invocations the
cull's light tests move into ``cs_shade`` (passes/light_tiled_subgroup.wgsl,
option ``tiled_cull``; the same light buffer). The light types present are
compile-time defines of the shaders (one pipeline per set of types, cached;
counts compile nothing). Below the
threshold the volumes are cheaper (the tiled pass has a fixed per-pixel cost;
crossover measured in docs/lightprepass.md). The result is the same light
buffer up to fp16 rounding (volumes blend in fp16 once per light).

Shadows: the lights of a type that have shadow maps this frame are packed first
(``data.shadowed_counts``); they are drawn with one instanced draw of the
``fs_KIND_shadowed`` entry point, whose pipeline adds the shadow bindings
(group 3, passes/shadow_lookup.wgsl) and scales each light's E by its lit
fraction; the others with the plain pipeline, first instance after them — or,
on the tiled path, by the tiled dispatch, before the shadowed volumes blend on
top. A frame without shadowed lights draws exactly what it drew before.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..checks import is_choice, is_integer, switch
from ..errors import ParameterError
from ..frame.base import RenderPass
from ..gpu.buffers import DynamicBuffer
from ..frame.resources import Target
from .ssao import ao_reads
from .common import (
    ADDITIVE, POSITION_VERTEX_LAYOUT, bind_group_layout, pipeline_layout, render_pipeline, storage_entry,
    texture_entry, uniform_entry,
)

log = logging.getLogger("prepass.lights")

KINDS = ("directional", "point", "spot")
#: the most unshadowed lights the tiled path sums on a CPU adapter: lavapipe stops a shader run
#: after 65,535 loop iterations, which the tiled walk reached near 28,000 overlapping lights (measured:
#: 16,384 point and spot lights in any mix sum exactly in both cull forms, 32,768 did not); above
#: it the volumes draw them
CPU_MAX_TILED_LIGHTS = 16384
TILE = 8  # pixels per side of a light-culling tile (passes/light_tiled.wgsl)
FULLSCREEN_TEST = {"format": "depth32float", "depth_write_enabled": False, "depth_compare": "less"}
VOLUME_TEST = {"format": "depth32float", "depth_write_enabled": False, "depth_compare": "less-equal"}


@dataclass
class LightOptions:
    directional: bool = True  # draw directional lights
    point: bool = True  # draw point lights
    spot: bool = True  # draw spot lights
    volumes: bool = True  # False: point/spot lights draw full-screen triangles (reference mode; same result)
    # lightprepass: sum the point/spot/directional lights without shadow maps with tiled culling
    # (passes/light_tiled.wgsl) instead of one volume per light: True, False, or "auto" = tiled
    # when at least `tiled_min_lights` point and spot lights are unshadowed (the crossover measured
    # on lavapipe, docs/lightprepass.md)
    tiled: bool | str = "auto"
    tiled_min_lights: int = 8
    # how the tiled path culls: "separate" (a cull pass writes each tile's light bits:
    # passes/light_tiled.wgsl), "subgroup" (the shade tests the lights itself, through subgroup
    # operations: passes/light_tiled_subgroup.wgsl; needs the device feature "subgroup" with the
    # layout GPU.subgroup_size probes for), or "auto" = "subgroup" on a CPU adapter that can (where
    # it was measured faster), else "separate"
    tiled_cull: str = "auto"
    # tiled path: a tile drops a light's specular lobe where (n+8)/(8π)·(N·H)^n is at most this at
    # every one of its pixels (a bound from cones around its normals, view and light directions):
    # the dropped specular radiance is at most specular_cutoff · specular · L.rgb (L the light
    # buffer). 0 evaluates every lobe (docs/lightprepass.md, "The specular cull")
    specular_cutoff: float = 2.0 ** -10
    shadow_maps: bool = True  # read the shadow maps of lights that have them (False: every light unshadowed)

    def validate(self):
        for k in ("directional", "point", "spot", "volumes", "shadow_maps"):
            if not isinstance(getattr(self, k), (bool, np.bool_)):  # "false" would act as True
                raise ParameterError(f"lights {k} must be true or false, got {getattr(self, k)!r}")
        self.tiled = switch(self.tiled, "lights tiled")
        if not is_integer(self.tiled_min_lights) or self.tiled_min_lights < 0:
            raise ParameterError(f"lights tiled_min_lights must be an integer ≥ 0, got {self.tiled_min_lights!r}")
        c = self.specular_cutoff
        if isinstance(c, bool) or not isinstance(c, (int, float, np.integer, np.floating)) or not (0.0 <= c <= 0.0625):
            raise ParameterError(f"lights specular_cutoff must be a number in [0, 0.0625] (0: every specular lobe "
                                 f"is evaluated; default 2⁻¹⁰), got {c!r}")
        if not is_choice(self.tiled_cull, ("auto", "separate", "subgroup")):
            raise ParameterError(f"lights tiled_cull must be \"auto\", \"separate\" or \"subgroup\", "
                                 f"got {self.tiled_cull!r}")


def light_bind_group_layout(gpu, extra_textures: int = 0):
    import wgpu

    vf = wgpu.ShaderStage.VERTEX | wgpu.ShaderStage.FRAGMENT
    f = wgpu.ShaderStage.FRAGMENT
    entries = [uniform_entry(0, vf), storage_entry(1, vf), texture_entry(2, f, "depth"), texture_entry(3, f, "uint")]
    entries += [texture_entry(4 + i, f) for i in range(extra_textures)]
    return bind_group_layout(gpu, f"light+{extra_textures}", entries)


class _ScreenSpaceLights(RenderPass):
    Options = LightOptions
    target = ""  # the HDR target lights add into
    gbuffer_extra: tuple = ()  # G-buffer textures beyond depth and normals

    def _pipeline(self, gpu, kind: str, bgl, fullscreen: bool, shadowed: bool = False):
        if shadowed:
            from .shadows.resources import empty_bind_group_layout, shadow_bind_group_layout

            empty = empty_bind_group_layout(gpu)
            layout = pipeline_layout(gpu, f"{self.name}-shadowed", [bgl, empty, empty, shadow_bind_group_layout(gpu)])
        else:
            layout = pipeline_layout(gpu, self.name, [bgl])
        fmt = self.writes[0].format
        fs = f"fs_{kind}_shadowed" if shadowed else f"fs_{kind}"
        if fullscreen:
            return render_pipeline(gpu, f"{self.name}-{kind}-fullscreen", self.shader, layout,
                                   targets=[(fmt, ADDITIVE)], cull="none", depth=FULLSCREEN_TEST,
                                   vs="vs_fullscreen", fs=fs)
        return render_pipeline(gpu, f"{self.name}-{kind}", self.shader, layout,
                               vertex_buffers=[POSITION_VERTEX_LAYOUT], targets=[(fmt, ADDITIVE)], cull="front",
                               depth=VOLUME_TEST, vs=f"vs_{kind}", fs=fs)

    def _bind_group(self, ctx, bgl, kind):
        return ctx.data.light_bind_group(bgl, kind, ctx.view("geometry.depth"), ctx.view("geometry.normals"),
                                         *self.extra_views(ctx))

    def extra_views(self, ctx) -> list:
        """The texture views bound after depth and normals (bindings 4, 5, …)."""
        return [ctx.view(n) for n in self.gbuffer_extra]

    def _draw_lights(self, ctx, rp, bgl, shadowed_only: bool = False) -> None:
        gpu, data, opt = ctx.gpu, ctx.data, self.options
        shadow_group = None
        for kind in KINDS:
            n_shadowed = shadowed_count(data, kind, opt)
            n = n_shadowed if shadowed_only else data.light_counts[kind]
            if n == 0 or not getattr(opt, kind):
                continue
            fullscreen = kind == "directional" or not opt.volumes
            rp.set_bind_group(0, self._bind_group(ctx, bgl, kind))
            if fullscreen:
                count = 3
            else:
                vb, count = data.volume(kind)
                rp.set_vertex_buffer(0, vb)
            if n_shadowed:  # instances [0, n_shadowed): with their shadow maps
                if shadow_group is None:
                    res = data.shadow_resources()
                    empty = res.empty_bind_group()
                    rp.set_bind_group(1, empty)
                    rp.set_bind_group(2, empty)
                    shadow_group = res.bind_group()
                    rp.set_bind_group(3, shadow_group)
                rp.set_pipeline(self._pipeline(gpu, kind, bgl, fullscreen, shadowed=True))
                rp.draw(count, n_shadowed, 0, 0)
                ctx.draw()
            if n > n_shadowed:
                rp.set_pipeline(self._pipeline(gpu, kind, bgl, fullscreen))
                rp.draw(count, n - n_shadowed, 0, n_shadowed)
                ctx.draw()

    def _begin(self, ctx, encoder, clear):
        load = {"load_op": "load"} if clear is None else {"load_op": "clear", "clear_value": clear}
        return ctx.begin_render_pass(
            encoder, label=self.name,
            color_attachments=[{"view": ctx.view(self.writes[0].name), "store_op": "store", **load}],
            depth_stencil_attachment={"view": ctx.view("geometry.depth"), "depth_read_only": True},
        )


def shadowed_count(data, kind: str, opt) -> int:
    """How many of the packed lights of ``kind`` (the first ones) are drawn with shadow maps."""
    if not opt.shadow_maps:
        return 0
    return min(getattr(data, "shadowed_counts", {}).get(kind, 0), data.light_counts[kind])


class LightAccumulationPass(_ScreenSpaceLights):
    name = "lights"
    shader = "passes/light_accumulation.wgsl"
    tiled_shader = "passes/light_tiled.wgsl"
    subgroup_shader = "passes/light_tiled_subgroup.wgsl"
    reads = {"geometry.depth": "depth32float", "geometry.normals": "rgba16uint"}
    writes = (Target.of("lights.buffer", storage=True),)

    #: Workgroups per row of the tiled dispatches' grids; None: the device's
    #: ``max-compute-workgroups-per-dimension`` (tests set a small width to exercise several rows).
    dispatch_width: int | None = None

    def __init__(self, **options):
        super().__init__(**options)
        self._bits = None  # DynamicBuffer of the tile bits
        self._list = None  # DynamicBuffer of the indirect dispatch and the tiles with a surface
        self._sparse = None  # the same for the subgroup form's tiles at most half covered
        self._warned_volumes = False  # said once that too many lights for the tiled path draw as volumes

    def _unshadowed(self, data, kind: str) -> int:
        opt = self.options
        return data.light_counts[kind] - shadowed_count(data, kind, opt) if getattr(opt, kind) else 0

    def bits_bytes(self, data, size) -> int:
        """Bytes of the tile-bits buffer the tiled path needs at ``size``: per 8×8 tile two bits
        per unshadowed point and spot light (the lights whose specular lobes it keeps, the others),
        each set rounded up to words."""
        tiles = -(-size[0] // TILE) * -(-size[1] // TILE)
        return 8 * tiles * sum(-(-self._unshadowed(data, k) // 32) for k in ("point", "spot"))

    def use_tiled(self, data, size, limit: int | None = None) -> bool:
        """Whether this frame sums its unshadowed lights with tiled culling (the ``tiled`` option).
        A frame whose tile bits would not fit in one storage binding (``limit`` bytes: the separate
        cull's; at 1280×720 with a 128 MiB binding some 37,000 lights; None: no limit — the
        subgroup form keeps its bits in registers) draws volumes instead, and so does one with more
        than CPU_MAX_TILED_LIGHTS unshadowed lights on a CPU adapter — under ``tiled="auto"``; with
        ``tiled=True`` either is a ParameterError."""
        opt = self.options
        if limit is not None and DynamicBuffer.capacity_for(self.bits_bytes(data, size)) > limit:
            if opt.tiled is True:  # asked for and out of reach: said, not drawn otherwise without a word
                need = DynamicBuffer.capacity_for(self.bits_bytes(data, size))  # (what is bound: the whole buffer)
                raise ParameterError(f"lights tiled=True: the separate cull's tile bits for this frame "
                                     f"({self.bits_bytes(data, size):,} bytes at {size[0]}x{size[1]}, a buffer of "
                                     f"{need:,}) exceed one storage binding ({limit:,} bytes); use fewer lights, a "
                                     f"smaller frame, or tiled='auto' (light volumes)")
            return False
        count = sum(self._unshadowed(data, k) for k in KINDS)
        if data.gpu.is_cpu and count > CPU_MAX_TILED_LIGHTS:
            # (lavapipe's loop limit: past it the walk had left lights out, found in review). The volumes
            # blend into the fp16 light buffer, whose 11-bit steps stop adding a light to a sum ~2,048 times
            # larger: a pixel under 16,385 equal lights got 9 % of its light (found in a journey)
            why = (f"{count:,} unshadowed lights: above {CPU_MAX_TILED_LIGHTS:,} a CPU adapter's loop limit "
                   f"keeps lightprepass from its tiled path")
            if opt.tiled is True:
                raise ParameterError(f"lights tiled=True: {why}; use the forward renderer (which sums up to "
                                     f"32,768 exactly), fewer lights, or a GPU")
            if not self._warned_volumes:
                self._warned_volumes = True
                log.warning("%s; its light volumes draw them, and where more than ~2,000 of them overlap a "
                            "pixel the fp16 light buffer loses light: the forward renderer sums them exactly", why)
            return False
        if opt.tiled != "auto":
            return bool(opt.tiled)
        return self._unshadowed(data, "point") + self._unshadowed(data, "spot") >= opt.tiled_min_lights

    def execute(self, ctx, encoder) -> None:
        bgl = light_bind_group_layout(ctx.gpu)
        # the tile bits are the separate cull's (the subgroup form keeps them in registers)
        form = self.tiled_cull(ctx.gpu)
        tiled = self.use_tiled(ctx.data, ctx.size, ctx.data.binding_limit if form == "separate" else None)
        ctx.stats["light_path"] = "tiled" if tiled else "volumes"
        if not tiled:
            rp = self._begin(ctx, encoder, (0.0, 0.0, 0.0, 0.0))
            self._draw_lights(ctx, rp, bgl)
            rp.end()
            return
        # clear; the tiled dispatch writes the tiles that have surfaces; lights with shadow maps follow
        self._begin(ctx, encoder, (0.0, 0.0, 0.0, 0.0)).end()
        self._dispatch_tiled(ctx, encoder, form)
        if any(shadowed_count(ctx.data, k, self.options) and getattr(self.options, k) for k in KINDS):
            rp = self._begin(ctx, encoder, None)
            self._draw_lights(ctx, rp, bgl, shadowed_only=True)
            rp.end()

    def tiled_cull(self, gpu) -> str:
        """How the tiled path culls on ``gpu`` (the ``tiled_cull`` option): "subgroup" or
        "separate". "auto" takes the subgroup form on CPU adapters (llvmpipe, where it was
        measured faster and its subgroup layout is fixed) whose probe passes (GPU.subgroup_size),
        else the separate one; "subgroup" asks for it on any device whose probe passes."""
        opt = self.options.tiled_cull
        can = gpu.subgroup_size is not None
        if opt == "subgroup" and not can:
            raise ParameterError(
                "lights tiled_cull=\"subgroup\" needs the device feature \"subgroup\" with subgroups of at least "
                "8 invocations laid out as the pass assumes (GPU.subgroup_size is None on this device): "
                "use \"auto\" or \"separate\"")
        if opt == "subgroup" or (opt == "auto" and can and getattr(gpu, "is_cpu", False)):
            return "subgroup"
        return "separate"

    def _dispatch_tiled(self, ctx, encoder, form: str) -> None:
        """Record the tiled light pass (one compute pass): the cull — cs_cull of
        passes/light_tiled.wgsl, or cs_cover of passes/light_tiled_subgroup.wgsl — then cs_shade,
        dispatched indirectly over the tiles the cull found a surface in. ``form``: tiled_cull(gpu)."""
        import wgpu

        from ..shaders.compose import shader_module

        gpu, data, opt = ctx.gpu, ctx.data, self.options
        dev = gpu.device
        ctx.stats["tiled_cull"] = form
        shader = self.tiled_shader if form == "separate" else self.subgroup_shader
        c = wgpu.ShaderStage.COMPUTE
        common = [uniform_entry(0, c), uniform_entry(1, c), storage_entry(2, c), storage_entry(3, c),
                  storage_entry(4, c), texture_entry(5, c, "depth"), texture_entry(6, c, "uint")]
        rw = {"visibility": c, "buffer": {"type": "storage"}}
        out = {"binding": 9, "visibility": c,
               "storage_texture": {"access": "write-only", "format": self.writes[0].format, "view_dimension": "2d"}}
        if form == "separate":
            cull_entries = common + [{"binding": 7, **rw}, {"binding": 10, **rw}]
            shade_entries = common + [storage_entry(8, c), out, storage_entry(11, c)]
        else:
            cull_entries = common + [{"binding": 10, **rw}, {"binding": 12, **rw}]
            shade_entries = common + [out, storage_entry(11, c)]
        cull_bgl = bind_group_layout(gpu, f"lights-cull-{form}", cull_entries)
        shade_bgl = bind_group_layout(gpu, f"lights-shade-{form}", shade_entries)
        # which light types the pass sums: compile-time constants (see the shaders' headers)
        defines = {f"{k.upper()}_LIGHTS": bool(self._unshadowed(data, k)) for k in KINDS}

        def compute(entry, bgl, slots=8):
            layout = pipeline_layout(gpu, f"lights-{entry}-{form}", [bgl])
            d = {**defines, "SLOTS": slots}
            return gpu.caches.pipelines.get(
                ("lights-tiled", shader, entry, id(layout), tuple(sorted(d.items()))),
                lambda: dev.create_compute_pipeline(label=f"lights-{entry}-{form}", layout=layout, compute={
                    "module": shader_module(gpu, shader, d), "entry_point": entry}))

        if not any(defines.values()):
            return  # no light to sum: the cleared buffer is the result
        params = np.zeros(20, np.uint32)
        words = {}
        for row, kind in enumerate(("point", "spot", "directional")):  # [first, end) of the unshadowed
            n = data.light_counts[kind] if getattr(opt, kind) else 0
            words[kind] = -(-self._unshadowed(data, kind) // 32) if kind != "directional" else 0
            params[4 * row:4 * row + 3] = (n - self._unshadowed(data, kind), n, words[kind])
        w, h = ctx.size
        tx, ty = -(-w // TILE), -(-h // TILE)
        # dispatch grids are (width, rows): a dimension holds at most the device's limit of workgroups
        grid_w = self.dispatch_width or int(dev.limits["max-compute-workgroups-per-dimension"])
        params[12:16] = (tx, ty, words["point"] + words["spot"], grid_w)
        params[16:20] = np.array([opt.specular_cutoff, 0, 0, 0], np.float32).view(np.uint32)
        ubuf = self.uniform(ctx, "tiled", params)
        if self._list is None or self._list.device is not dev:
            self._bits = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE, "lights-tile-bits")
            self._list = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.INDIRECT,
                                       "lights-tile-list")
            self._sparse = DynamicBuffer(dev, wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.INDIRECT,
                                         "lights-sparse-tile-list")
        self._list.reserve(16 + 4 * tx * ty)
        # the list header: (indirect workgroups x, y, z, count), counted up by the cull
        header = np.array([0, 1, 1, 0], np.uint32)
        dev.queue.write_buffer(self._list.buffer, 0, header)
        cull_extra, shade_extra = {10: self._list.buffer}, {9: ctx.view(self.writes[0].name), 11: self._list.buffer}
        if form == "separate":
            self._bits.reserve(max(4, self.bits_bytes(data, ctx.size)))
            cull_extra[7] = shade_extra[8] = self._bits.buffer
        else:  # the subgroup form lists the tiles at most half covered apart (3 words each)
            self._sparse.reserve(16 + 12 * tx * ty)
            dev.queue.write_buffer(self._sparse.buffer, 0, header)
            cull_extra[12] = self._sparse.buffer
        views = (ctx.view("geometry.depth"), ctx.view("geometry.normals"))
        cp = ctx.begin_compute_pass(encoder, label="lights tiled")
        cp.set_pipeline(compute("cs_cull" if form == "separate" else "cs_cover", cull_bgl))
        cp.set_bind_group(0, data.tiled_light_bind_group(cull_bgl, ubuf, *views, cull_extra))
        groups = -(-tx * ty // 64)
        cp.dispatch_workgroups(min(groups, grid_w), -(-groups // grid_w), 1)
        cp.set_pipeline(compute("cs_shade", shade_bgl))
        cp.set_bind_group(0, data.tiled_light_bind_group(shade_bgl, ubuf, *views, shade_extra))
        cp.dispatch_workgroups_indirect(self._list.buffer, 0)
        if form == "subgroup":
            cp.set_pipeline(compute("cs_shade", shade_bgl, slots=4))
            cp.set_bind_group(0, data.tiled_light_bind_group(shade_bgl, ubuf, *views,
                                                             {**shade_extra, 11: self._sparse.buffer}))
            cp.dispatch_workgroups_indirect(self._sparse.buffer, 0)
        cp.end()
        ctx.draw(3 if form == "subgroup" else 2)


class DeferredShadePass(_ScreenSpaceLights):
    name = "shade"
    shader = "passes/deferred_shade.wgsl"
    writes = (Target.of("deferred.hdr"),)
    gbuffer_extra = ("deferred.albedo", "deferred.specular", "deferred.emissive")
    ssao = None  # the renderer's SSAOPass: its ssao.ao (binding 7) multiplies the ambient term

    @property
    def reads(self):
        return {"geometry.depth": "depth32float", "geometry.normals": "rgba16uint",
                "deferred.albedo": "rgba16float", "deferred.specular": "rgba16float",
                "deferred.emissive": "rgba16float", **ao_reads(self.ssao)}

    def extra_views(self, ctx) -> list:
        from .ssao import ao_view

        return [*super().extra_views(ctx), ao_view(ctx, self.ssao)]

    def execute(self, ctx, encoder) -> None:
        gpu, data = ctx.gpu, ctx.data
        bgl = light_bind_group_layout(gpu, extra_textures=len(self.gbuffer_extra) + 1)
        bg = data.background_exposed
        rp = self._begin(ctx, encoder, (float(bg[0]), float(bg[1]), float(bg[2]), 1.0))
        # composition: ambient·albedo replaces the background on covered pixels (no blending)
        ambient = render_pipeline(gpu, "shade-ambient", self.shader, pipeline_layout(gpu, self.name, [bgl]),
                                  targets=[(self.writes[0].format, None)], cull="none", depth=FULLSCREEN_TEST,
                                  vs="vs_fullscreen", fs="fs_ambient")
        rp.set_pipeline(ambient)
        rp.set_bind_group(0, self._bind_group(ctx, bgl, "directional"))
        rp.draw(3, 1, 0, 0)
        ctx.draw()
        self._draw_lights(ctx, rp, bgl)
        rp.end()
