"""MaterialPass: Light Pre-Pass stage 3 — opaque geometry again, each material resolving the light buffer.

1× (default): depth compare ``equal`` against ``geometry.depth`` (read-only, no
write); the vertex transform is the same function as the geometry pass
(lib/instance.wgsl, ``@invariant`` position), so exactly the visible surface
shades once.

MSAA (``msaa=4``): the light buffer stays single-sampled; the material pass
runs multisampled with its own multisampled depth pre-pass (depth-only, then
shading with ``equal``) and resolves into ``material.hdr``. Every sample reads
the light buffer at its pixel, so interior pixels equal the 1× render and
edge pixels blend the objects that cover them.

Writes pre-exposed radiance into ``material.hdr``, cleared to the background.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from ..frame.base import RenderPass
from ..frame.resources import Target
from .common import (
    MATERIAL_SHADER, MESH_VERTEX_LAYOUT, material_pipelines, depth_prepass, draw_meshes, mesh_bind_group_layout, pipeline_layout,
    texture_entry, texture_set_layout,
)

MSAA_CHOICES = (1, 4)
DEPTH_EQUAL = {"format": "depth32float", "depth_write_enabled": False, "depth_compare": "equal"}


@dataclass
class MSAAOptions:
    msaa: int = 1  # samples per pixel: 1 or 4

    def validate(self):
        if self.msaa not in MSAA_CHOICES:
            raise ParameterError(f"msaa must be one of {MSAA_CHOICES}, got {self.msaa!r}")


class MaterialPass(RenderPass):
    name = "material"
    shader = MATERIAL_SHADER
    Options = MSAAOptions
    reads = {"geometry.depth": "depth32float", "lights.buffer": "rgba16float"}

    @property
    def writes(self):
        s = self.options.msaa
        if s == 1:
            return (Target.of("material.hdr"),)
        return (Target.of("material.hdr"), Target.of("material.hdr_msaa", samples=s),
                Target.of("material.depth_msaa", samples=s))

    def execute(self, ctx, encoder) -> None:
        import wgpu

        gpu, data, s = ctx.gpu, ctx.data, self.options.msaa
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances-light",
                                     [texture_entry(2, wgpu.ShaderStage.FRAGMENT, "unfilterable-float")])
        pipes = material_pipelines(
            gpu, "material", pipeline_layout(gpu, "material", [bgl, texture_set_layout(gpu)]),
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=[("rgba16float", None)], depth=DEPTH_EQUAL,
            samples=s, fs="fs_lpp",
        )
        if s == 1:
            depth_view = ctx.view("geometry.depth")
            colour = {"view": ctx.view("material.hdr")}
        else:
            depth_view = ctx.view("material.depth_msaa")
            depth_prepass(gpu, ctx, encoder, depth_view, s, "material depth pre-pass")
            colour = {"view": ctx.view("material.hdr_msaa"), "resolve_target": ctx.view("material.hdr")}
        bg = data.background_exposed
        colour.update(load_op="clear", store_op="store" if s == 1 else "discard",
                      clear_value=(float(bg[0]), float(bg[1]), float(bg[2]), 1.0))
        rp = ctx.begin_render_pass(encoder, label=self.name, color_attachments=[colour],
                                   depth_stencil_attachment={"view": depth_view, "depth_read_only": True})
        if data.instance_count:
            rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl, extra={2: ctx.view("lights.buffer")}))
            draw_meshes(rp, data, ctx, pipelines=pipes)
        rp.end()
