"""MaterialPass: Light Pre-Pass stage 3 — opaque geometry again, each material resolving the light buffer.

Depth compare ``equal`` against ``geometry.depth`` (read-only, no write): the
vertex transform is the same function as the geometry pass (lib/instance.wgsl,
``@invariant`` position), so exactly the visible surface shades once.
Writes pre-exposed radiance into ``material.hdr``, cleared to the background.
"""

from __future__ import annotations

from ..frame.base import RenderPass
from ..frame.resources import Target
from .common import MESH_VERTEX_LAYOUT, draw_meshes, pipeline_layout, render_pipeline, texture_entry
from .geometry import mesh_bind_group_layout


class MaterialPass(RenderPass):
    name = "material"
    shader = "materials/blinn.wgsl"
    reads = {"geometry.depth": "depth32float", "lights.buffer": "rgba16float"}
    writes = (Target.of("material.hdr"),)

    def execute(self, ctx, encoder) -> None:
        import wgpu

        gpu, data = ctx.gpu, ctx.data
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances-light",
                                     [texture_entry(2, wgpu.ShaderStage.FRAGMENT, "unfilterable-float")])
        pipe = render_pipeline(
            gpu, "material-blinn", self.shader, pipeline_layout(gpu, "material", [bgl]),
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=[("rgba16float", None)],
            depth={"format": "depth32float", "depth_write_enabled": False, "depth_compare": "equal"},
        )
        bg = data.background_exposed
        rp = encoder.begin_render_pass(
            label="material",
            color_attachments=[{
                "view": ctx.view("material.hdr"), "load_op": "clear", "store_op": "store",
                "clear_value": (float(bg[0]), float(bg[1]), float(bg[2]), 1.0),
            }],
            depth_stencil_attachment={"view": ctx.view("geometry.depth"), "depth_read_only": True},
        )
        if data.instance_count:
            rp.set_pipeline(pipe)
            rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl, extra={2: ctx.view("lights.buffer")}))
            draw_meshes(rp, data, ctx)
        rp.end()
