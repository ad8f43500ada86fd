"""GeometryPass: Light Pre-Pass stage 1 — depth and (octahedral normal, specular power).

Writes ``geometry.depth`` (depth32float, reverse-Z, test ``greater``, clear 0)
and ``geometry.normals`` (rgba16float, see frame/resources.py). Nothing else.
"""

from __future__ import annotations

from ..frame.base import RenderPass
from ..frame.resources import Target
from .common import MESH_VERTEX_LAYOUT, bind_group_layout, draw_meshes, pipeline_layout, render_pipeline, storage_entry, uniform_entry


def mesh_bind_group_layout(gpu, name: str, extra_entries=()):
    import wgpu

    vf = wgpu.ShaderStage.VERTEX | wgpu.ShaderStage.FRAGMENT
    return bind_group_layout(gpu, name, [uniform_entry(0, vf), storage_entry(1, vf), *extra_entries])


class GeometryPass(RenderPass):
    name = "geometry"
    shader = "passes/geometry.wgsl"
    reads: dict = {}
    writes = (Target.of("geometry.depth"), Target.of("geometry.normals"))

    def execute(self, ctx, encoder) -> None:
        gpu, data = ctx.gpu, ctx.data
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances")
        pipe = render_pipeline(
            gpu, "geometry", self.shader, pipeline_layout(gpu, "geometry", [bgl]),
            vertex_buffers=[MESH_VERTEX_LAYOUT],
            targets=[("rgba16float", None)],
            depth={"format": "depth32float", "depth_write_enabled": True, "depth_compare": "greater"},
        )
        rp = encoder.begin_render_pass(
            label="geometry",
            color_attachments=[{
                "view": ctx.view("geometry.normals"), "load_op": "clear", "store_op": "store",
                "clear_value": (0.0, 0.0, 0.0, 0.0),
            }],
            depth_stencil_attachment={
                "view": ctx.view("geometry.depth"), "depth_load_op": "clear", "depth_store_op": "store",
                "depth_clear_value": 0.0,
            },
        )
        if data.instance_count:
            rp.set_pipeline(pipe)
            rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl))
            draw_meshes(rp, data, ctx)
        rp.end()
