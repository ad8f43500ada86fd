"""Geometry passes: what opaque objects write before any light is evaluated.

GeometryPass (Light Pre-Pass stage 1) writes ``geometry.depth`` (depth32float,
reverse-Z, test ``greater``, clear 0) and ``geometry.normals`` (octahedral
normal + specular power). Nothing else.

GBufferPass (classic deferred) writes the same two plus ``deferred.albedo`` and
``deferred.specular`` through the material's ``fs_gbuffer`` (multiple render
targets): the fat G-buffer the Light Pre-Pass exists to avoid.
"""

from __future__ import annotations

from ..frame.base import RenderPass
from ..frame.resources import Target
from .common import (
    MATERIAL_SHADER, MESH_VERTEX_LAYOUT, material_pipelines, draw_meshes, mesh_bind_group_layout, pipeline_layout, texture_set_layout,
)

DEPTH_WRITE = {"format": "depth32float", "depth_write_enabled": True, "depth_compare": "greater"}


def _clear(view):
    return {"view": view, "load_op": "clear", "store_op": "store", "clear_value": (0.0, 0.0, 0.0, 0.0)}


def _depth_clear(view):
    return {"view": view, "depth_load_op": "clear", "depth_store_op": "store", "depth_clear_value": 0.0}


class GeometryPass(RenderPass):
    name = "geometry"
    shader = MATERIAL_SHADER
    reads: dict = {}
    writes = (Target.of("geometry.depth"), Target.of("geometry.normals"))

    def execute(self, ctx, encoder) -> None:
        gpu, data = ctx.gpu, ctx.data
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances")
        pipes = material_pipelines(
            gpu, "geometry", pipeline_layout(gpu, "geometry", [bgl, texture_set_layout(gpu)]),
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=[(ctx.targets["geometry.normals"].format, None)],
            depth=DEPTH_WRITE, fs="fs_geometry",
        )
        rp = ctx.begin_render_pass(encoder, label=self.name, color_attachments=[_clear(ctx.view("geometry.normals"))],
                                   depth_stencil_attachment=_depth_clear(ctx.view("geometry.depth")))
        if data.instance_count:
            rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl))
            draw_meshes(rp, data, ctx, pipelines=pipes)
        rp.end()


class GBufferPass(RenderPass):
    name = "gbuffer"
    shader = MATERIAL_SHADER
    reads: dict = {}
    writes = (Target.of("geometry.depth"), Target.of("geometry.normals"), Target.of("deferred.albedo"),
              Target.of("deferred.specular"), Target.of("deferred.emissive"))
    COLOR = ("geometry.normals", "deferred.albedo", "deferred.specular", "deferred.emissive")

    def execute(self, ctx, encoder) -> None:
        gpu, data = ctx.gpu, ctx.data
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances")
        pipes = material_pipelines(
            gpu, "gbuffer", pipeline_layout(gpu, "geometry", [bgl, texture_set_layout(gpu)]),
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=[(ctx.targets[n].format, None) for n in self.COLOR],
            depth=DEPTH_WRITE, fs="fs_gbuffer",
        )
        rp = ctx.begin_render_pass(encoder, label=self.name, color_attachments=[_clear(ctx.view(n)) for n in self.COLOR],
                                   depth_stencil_attachment=_depth_clear(ctx.view("geometry.depth")))
        if data.instance_count:
            rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl))
            draw_meshes(rp, data, ctx, pipelines=pipes)
        rp.end()
