"""LightAccumulationPass: Light Pre-Pass stage 2 — every light adds into ``lights.buffer``.

One draw call per light type, light records in one storage buffer per type:
directional lights are instanced full-screen triangles; point and spot lights
are instanced light volumes (sphere, cone) drawn back-face with a
``less-equal`` reverse-Z depth test against the scene, so a light costs the
pixels its volume covers. The depth buffer is bound read-only as the depth
attachment *and* sampled for position reconstruction.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..frame.base import RenderPass
from ..frame.resources import Target
from .common import (
    ADDITIVE, POSITION_VERTEX_LAYOUT, bind_group_layout, pipeline_layout, render_pipeline, storage_entry,
    texture_entry, uniform_entry,
)

SHADERS = {
    "directional": "passes/light_directional.wgsl",
    "point": "passes/light_point.wgsl",
    "spot": "passes/light_spot.wgsl",
}


@dataclass
class LightOptions:
    directional: bool = True  # draw directional lights
    point: bool = True  # draw point lights
    spot: bool = True  # draw spot lights
    volumes: bool = True  # False: point/spot lights also draw full-screen (reference mode; same result)


def light_bind_group_layout(gpu):
    import wgpu

    vf = wgpu.ShaderStage.VERTEX | wgpu.ShaderStage.FRAGMENT
    return bind_group_layout(gpu, "light", [
        uniform_entry(0, vf), storage_entry(1, vf),
        texture_entry(2, wgpu.ShaderStage.FRAGMENT, "depth"),
        texture_entry(3, wgpu.ShaderStage.FRAGMENT, "unfilterable-float"),
    ])


class LightAccumulationPass(RenderPass):
    name = "lights"
    Options = LightOptions
    shader = "passes/light_*.wgsl"
    reads = {"geometry.depth": "depth32float", "geometry.normals": "rgba16float"}
    writes = (Target.of("lights.buffer"),)

    def _pipeline(self, gpu, kind: str, bgl, fullscreen: bool):
        layout = pipeline_layout(gpu, "light", [bgl])
        if kind == "directional" or fullscreen:
            # full-screen triangle at depth 0 (infinity): `less` passes wherever geometry was drawn
            return render_pipeline(
                gpu, f"light-{kind}-fullscreen", SHADERS[kind] if kind == "directional" else "passes/light_fullscreen.wgsl",
                layout, targets=[("rgba16float", ADDITIVE)], cull="none",
                depth={"format": "depth32float", "depth_write_enabled": False, "depth_compare": "less"},
                defines=None if kind == "directional" else {"SPOT": kind == "spot"},
            )
        return render_pipeline(
            gpu, f"light-{kind}", SHADERS[kind], layout,
            vertex_buffers=[POSITION_VERTEX_LAYOUT], targets=[("rgba16float", ADDITIVE)], cull="front",
            depth={"format": "depth32float", "depth_write_enabled": False, "depth_compare": "less-equal"},
        )

    def execute(self, ctx, encoder) -> None:
        gpu, data, opt = ctx.gpu, ctx.data, self.options
        bgl = light_bind_group_layout(gpu)
        rp = encoder.begin_render_pass(
            label="lights",
            color_attachments=[{
                "view": ctx.view("lights.buffer"), "load_op": "clear", "store_op": "store",
                "clear_value": (0.0, 0.0, 0.0, 0.0),
            }],
            depth_stencil_attachment={"view": ctx.view("geometry.depth"), "depth_read_only": True},
        )
        for kind in ("directional", "point", "spot"):
            n = data.light_counts[kind]
            if n == 0 or not getattr(opt, kind):
                continue
            fullscreen = kind == "directional" or not opt.volumes
            rp.set_pipeline(self._pipeline(gpu, kind, bgl, fullscreen))
            rp.set_bind_group(0, data.light_bind_group(gpu, bgl, kind, ctx.view("geometry.depth"),
                                                       ctx.view("geometry.normals")))
            if fullscreen:
                rp.draw(3, n, 0, 0)
            else:
                vb, count = data.volume(kind)
                rp.set_vertex_buffer(0, vb)
                rp.draw(count, n, 0, 0)
            ctx.draw()
        rp.end()
