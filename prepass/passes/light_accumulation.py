"""Screen-space light passes: Light Pre-Pass accumulation and classic deferred shading.

Both draw every light with one draw call per light type, light records in one
storage buffer per type: directional lights are instanced full-screen
triangles; point and spot lights are instanced light volumes (sphere, cone)
drawn back-face with a ``less-equal`` reverse-Z depth test against the scene,
so a light costs the pixels its volume covers. The depth buffer is bound
read-only as the depth attachment *and* sampled for position reconstruction.

LightAccumulationPass writes the Light Pre-Pass light buffer (two G-buffer
reads per light pixel: depth, normals). DeferredShadePass evaluates the full
material per light from the fat G-buffer (four reads: depth, normals, albedo,
specular) into the HDR target, after an ambient/composition draw.

Shadows: the lights of a type that have shadow maps this frame are packed first
(``data.shadowed_counts``); they are drawn with one instanced draw of the
``fs_KIND_shadowed`` entry point, whose pipeline adds the shadow bindings
(group 3, passes/shadow_lookup.wgsl) and scales each light's E by its lit
fraction; the others with the plain pipeline, first instance after them. A frame
without shadowed lights draws exactly what it drew before.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..frame.base import RenderPass
from ..frame.resources import Target
from .common import (
    ADDITIVE, POSITION_VERTEX_LAYOUT, bind_group_layout, pipeline_layout, render_pipeline, storage_entry,
    texture_entry, uniform_entry,
)

KINDS = ("directional", "point", "spot")
FULLSCREEN_TEST = {"format": "depth32float", "depth_write_enabled": False, "depth_compare": "less"}
VOLUME_TEST = {"format": "depth32float", "depth_write_enabled": False, "depth_compare": "less-equal"}


@dataclass
class LightOptions:
    directional: bool = True  # draw directional lights
    point: bool = True  # draw point lights
    spot: bool = True  # draw spot lights
    volumes: bool = True  # False: point/spot lights draw full-screen triangles (reference mode; same result)
    shadow_maps: bool = True  # read the shadow maps of lights that have them (False: every light unshadowed)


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
                                         *[ctx.view(n) for n in self.gbuffer_extra])

    def _draw_lights(self, ctx, rp, bgl) -> None:
        gpu, data, opt = ctx.gpu, ctx.data, self.options
        shadow_group = None
        for kind in KINDS:
            n = data.light_counts[kind]
            if n == 0 or not getattr(opt, kind):
                continue
            n_shadowed = min(getattr(data, "shadowed_counts", {}).get(kind, 0), n) if opt.shadow_maps else 0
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
        return ctx.begin_render_pass(
            encoder, label=self.name,
            color_attachments=[{"view": ctx.view(self.writes[0].name), "load_op": "clear", "store_op": "store",
                                "clear_value": clear}],
            depth_stencil_attachment={"view": ctx.view("geometry.depth"), "depth_read_only": True},
        )


class LightAccumulationPass(_ScreenSpaceLights):
    name = "lights"
    shader = "passes/light_accumulation.wgsl"
    reads = {"geometry.depth": "depth32float", "geometry.normals": "rgba16uint"}
    writes = (Target.of("lights.buffer"),)

    def execute(self, ctx, encoder) -> None:
        bgl = light_bind_group_layout(ctx.gpu)
        rp = self._begin(ctx, encoder, (0.0, 0.0, 0.0, 0.0))
        self._draw_lights(ctx, rp, bgl)
        rp.end()


class DeferredShadePass(_ScreenSpaceLights):
    name = "shade"
    shader = "passes/deferred_shade.wgsl"
    reads = {"geometry.depth": "depth32float", "geometry.normals": "rgba16uint",
             "deferred.albedo": "rgba16float", "deferred.specular": "rgba16float",
             "deferred.emissive": "rgba16float"}
    writes = (Target.of("deferred.hdr"),)
    gbuffer_extra = ("deferred.albedo", "deferred.specular", "deferred.emissive")

    def execute(self, ctx, encoder) -> None:
        gpu, data = ctx.gpu, ctx.data
        bgl = light_bind_group_layout(gpu, extra_textures=len(self.gbuffer_extra))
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
