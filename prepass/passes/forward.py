"""ForwardDepthPass and ForwardPass: the forward renderer's depth pre-pass and its one lit pass —
every pixel loops over every light.

A depth-only pre-pass (``forward_depth``) fills ``forward.depth`` (the SSAO pass, when on, reads it
next); then each material's ``fs_forward`` shades with depth ``equal`` (so each visible pixel shades once),
reading all lights from the per-type storage buffers with the counts in a
uniform: no fixed light count, no recompilation when the count changes. This
is the ground truth the other renderers are measured against. With MSAA the
depth and colour are multisampled and resolved into ``forward.hdr``.

Shadows: group 3 holds the shadow maps (passes/shadow_lookup.wgsl; 1×1
dummies without shadows); the light-count uniform's second row says how many
lights of each type (packed first) have maps this frame.
"""

from __future__ import annotations

from ..frame.base import RenderPass
from ..frame.resources import Target
from .common import (
    MATERIAL_SHADER, MESH_VERTEX_LAYOUT, material_pipelines, bind_group_layout, depth_prepass, draw_meshes, mesh_bind_group_layout,
    pipeline_layout, storage_entry, texture_entry, texture_set_layout, uniform_entry,
)
from .material import DEPTH_EQUAL, MSAAOptions
from .ssao import ao_reads, ao_view
from .ssgi import ScreenSpaceLinks


def forward_lights_layout(gpu):
    import wgpu

    f = wgpu.ShaderStage.FRAGMENT
    return bind_group_layout(gpu, "forward-lights",
                             [storage_entry(0, f), storage_entry(1, f), storage_entry(2, f), uniform_entry(3, f)])


def forward_layouts(gpu, samples: int = 1) -> list:
    """The forward pipeline's groups: mesh/view (with the AO and the depth pre-pass, which the shadow
    lookups' slope bias rebuilds facets from: binding 8, multisampled 9), texture set, lights, shadows."""
    from .shadows.resources import shadow_bind_group_layout

    import wgpu

    f = wgpu.ShaderStage.FRAGMENT
    ao = texture_entry(10, f, "unfilterable-float")
    depth = texture_entry(8, f, "depth") if samples == 1 else texture_entry(9, f, "depth", multisampled=True)
    return [mesh_bind_group_layout(gpu, f"mesh-view-instances-ao-depth{samples}", [depth, ao]), texture_set_layout(gpu),
            forward_lights_layout(gpu), shadow_bind_group_layout(gpu)]


class ForwardDepthPass(RenderPass):
    """The forward renderer's depth pre-pass (multisampled with MSAA, like the lit pass)."""

    name = "forward_depth"
    shader = MATERIAL_SHADER
    Options = MSAAOptions
    reads: dict = {}

    @property
    def writes(self):
        return (Target.of("forward.depth", samples=self.options.msaa),)

    def execute(self, ctx, encoder) -> None:
        depth_prepass(ctx.gpu, ctx, encoder, ctx.view("forward.depth"), self.options.msaa, "forward depth pre-pass")


class ForwardPass(ScreenSpaceLinks, RenderPass):
    name = "forward"
    shader = MATERIAL_SHADER
    Options = MSAAOptions
    keep_samples = False  # True: forward.hdr_msaa is stored, not only resolved (the transparent pass reads it)

    @property
    def reads(self):
        return {"forward.depth": "depth32float", **ao_reads(self.ssao)}

    @property
    def writes(self):
        s = self.options.msaa
        if s == 1:
            return (Target.of("forward.hdr"), *self.albedo_targets("forward.albedo", s))
        return (Target.of("forward.hdr"), Target.of("forward.hdr_msaa", samples=s),
                *self.albedo_targets("forward.albedo", s))

    def execute(self, ctx, encoder) -> None:
        gpu, data, s = ctx.gpu, ctx.data, self.options.msaa
        layouts = forward_layouts(gpu, s)
        bgl, lights_bgl, shadow_bgl = layouts[0], layouts[2], layouts[3]
        albedo = self.albedo()
        pipes = material_pipelines(
            gpu, "forward-albedo" if albedo else "forward", pipeline_layout(gpu, f"forward{s}", layouts),
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=[("rgba16float", None)] * (2 if albedo else 1),
            depth=DEPTH_EQUAL, samples=s,
            fs=("fs_forward_albedo" if albedo else "fs_forward") + ("_ms" if s > 1 else ""),
        )
        depth_view = ctx.view("forward.depth")
        bg = data.background_exposed
        if s == 1:
            colour = {"view": ctx.view("forward.hdr"), "store_op": "store"}
        else:
            colour = {"view": ctx.view("forward.hdr_msaa"), "resolve_target": ctx.view("forward.hdr"),
                      "store_op": "store" if self.keep_samples else "discard"}
        colour.update(load_op="clear", clear_value=(float(bg[0]), float(bg[1]), float(bg[2]), 1.0))
        attachments = [colour]
        if albedo:
            attachments.append(self.albedo_attachment(ctx, "forward.albedo", s))
        rp = ctx.begin_render_pass(encoder, label=self.name, color_attachments=attachments,
                                   depth_stencil_attachment={"view": depth_view, "depth_read_only": True})
        if data.instance_count:
            rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl, extra={10: ao_view(ctx, self.ssao),
                                                                        (8 if s == 1 else 9): depth_view}))
            rp.set_bind_group(2, data.forward_lights_bind_group(lights_bgl))
            rp.set_bind_group(3, data.shadow_bind_group(shadow_bgl))
            draw_meshes(rp, data, ctx, pipelines=pipes)
        rp.end()
