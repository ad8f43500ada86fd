"""OutputPass: pre-exposed HDR → ACES-fitted tone curve → sRGB, into ``output.color`` (rgba8unorm).

The simple output stage of the foundation; the camera-driven PostFX chain replaces it later.
``source`` names the HDR target of the renderer it ends.
"""

from __future__ import annotations

from ..frame.base import RenderPass
from ..frame.resources import Target
from .common import bind_group_layout, pipeline_layout, render_pipeline, texture_entry


class OutputPass(RenderPass):
    name = "output"
    shader = "passes/output.wgsl"
    writes = (Target.of("output.color"),)

    def __init__(self, source: str = "material.hdr", **options):
        self.source = source
        super().__init__(**options)

    @property
    def reads(self):
        return {self.source: "rgba16float"}

    def execute(self, ctx, encoder) -> None:
        import wgpu

        gpu = ctx.gpu
        bgl = bind_group_layout(gpu, "output", [texture_entry(0, wgpu.ShaderStage.FRAGMENT)])
        pipe = render_pipeline(gpu, "output", self.shader, pipeline_layout(gpu, "output", [bgl]),
                               targets=[("rgba8unorm", None)], cull="none")
        bg = ctx.data.texture_bind_group(bgl, ctx.view(self.source))
        rp = ctx.begin_render_pass(
            encoder, label=self.name,
            color_attachments=[{"view": ctx.view("output.color"), "load_op": "clear", "store_op": "store",
                                "clear_value": (0, 0, 0, 1)}],
        )
        rp.set_pipeline(pipe)
        rp.set_bind_group(0, bg)
        rp.draw(3, 1, 0, 0)
        ctx.draw()
        rp.end()
