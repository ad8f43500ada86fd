"""Geometry passes: what opaque objects write before any light is evaluated.

GeometryPass (Light Pre-Pass stage 1) writes ``geometry.depth`` (depth32float,
reverse-Z, test ``greater``, clear 0) and ``geometry.normals`` (octahedral
normal + specular power). Nothing else.

GBufferPass (classic deferred) writes the same two plus ``deferred.albedo`` and
``deferred.specular`` through the material's ``fs_gbuffer`` (multiple render
targets): the fat G-buffer the Light Pre-Pass exists to avoid.

Both cull occluded objects on the GPU when the frame has many (option
``occlusion``, passes/occlusion.py): the objects visible last frame are drawn,
a depth pyramid of that tests the rest, the newly visible ones are drawn in a
second render pass, and every later mesh pass of the frame draws just those.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..checks import is_integer, switch
from ..errors import ParameterError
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


def _load(view):
    return {"view": view, "load_op": "load", "store_op": "store"}


def _depth_load(view):
    return {"view": view, "depth_load_op": "load", "depth_store_op": "store"}


@dataclass
class GeometryOptions:
    # two-phase GPU occlusion culling: True, False, or "auto" = from `occlusion_min_objects`
    # instances on (below, the pyramid and the two extra dispatches cost more than they save;
    # measured in docs/scene.md)
    occlusion: bool | str = "auto"
    occlusion_min_objects: int = 4000

    def validate(self):
        self.occlusion = switch(self.occlusion, "geometry occlusion")
        if not is_integer(self.occlusion_min_objects) or self.occlusion_min_objects < 0:
            raise ParameterError(
                f"geometry occlusion_min_objects must be an integer ≥ 0, got {self.occlusion_min_objects!r}")


class _GeometryDraw(RenderPass):
    """What GeometryPass and GBufferPass share: the (optionally occlusion-culled) opaque draws."""

    Options = GeometryOptions

    def use_occlusion(self, gpu, data) -> bool:
        from .occlusion import supported

        o = self.options
        if not data.instance_count or o.occlusion is False or not supported(gpu):
            return False
        return o.occlusion is True or data.instance_count >= o.occlusion_min_objects

    def draw(self, ctx, encoder, pipes, colour_names) -> None:
        gpu, data = ctx.gpu, ctx.data
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances")
        occ = None
        if self.use_occlusion(gpu, data):
            occ = data.occlusion_culler()
            occ.prepare(data, ctx.size, data._spatial_key)
            occ.record_split(ctx, encoder)
            data.draw_phases = (0,)
        ctx.stats["occlusion"] = occ is not None
        depth = ctx.view("geometry.depth")
        rp = ctx.begin_render_pass(encoder, label=self.name, color_attachments=[_clear(ctx.view(n)) for n in colour_names],
                                   depth_stencil_attachment=_depth_clear(depth))
        if data.instance_count:
            rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl))
            draw_meshes(rp, data, ctx, pipelines=pipes)
        rp.end()
        if occ is None:
            return
        occ.record_cull(ctx, encoder, depth)
        data.draw_phases = (1,)
        rp = ctx.begin_render_pass(encoder, label=f"{self.name} phase 2",
                                   color_attachments=[_load(ctx.view(n)) for n in colour_names],
                                   depth_stencil_attachment=_depth_load(depth))
        rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl))
        draw_meshes(rp, data, ctx, pipelines=pipes)
        rp.end()
        data.draw_phases = (0, 1)  # the later passes of this frame draw what the two phases drew


class GeometryPass(_GeometryDraw):
    name = "geometry"
    shader = MATERIAL_SHADER
    reads: dict = {}
    writes = (Target.of("geometry.depth"), Target.of("geometry.normals"))

    def execute(self, ctx, encoder) -> None:
        gpu = ctx.gpu
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances")
        pipes = material_pipelines(
            gpu, "geometry", pipeline_layout(gpu, "geometry", [bgl, texture_set_layout(gpu)]),
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=[(ctx.targets["geometry.normals"].format, None)],
            depth=DEPTH_WRITE, fs="fs_geometry",
        )
        self.draw(ctx, encoder, pipes, ("geometry.normals",))


class GBufferPass(_GeometryDraw):
    name = "gbuffer"
    shader = MATERIAL_SHADER
    reads: dict = {}
    writes = (Target.of("geometry.depth"), Target.of("geometry.normals"), Target.of("deferred.albedo"),
              Target.of("deferred.specular"), Target.of("deferred.emissive"))
    COLOR = ("geometry.normals", "deferred.albedo", "deferred.specular", "deferred.emissive")

    def execute(self, ctx, encoder) -> None:
        gpu = ctx.gpu
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances")
        pipes = material_pipelines(
            gpu, "gbuffer", pipeline_layout(gpu, "geometry", [bgl, texture_set_layout(gpu)]),
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=[(ctx.targets[n].format, None) for n in self.COLOR],
            depth=DEPTH_WRITE, fs="fs_gbuffer",
        )
        self.draw(ctx, encoder, pipes, self.COLOR)
