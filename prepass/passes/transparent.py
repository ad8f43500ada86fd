"""Transparent objects (frame pass ``"transparent"``): the objects of blended materials
(``Material(alpha_mode="blend")``, glTF alphaMode BLEND) over the renderer's finished opaque image,
before the particles and the PostFX chain (DESIGN §1: "[Particles, transparents]").

No renderer can put them in its opaque passes — a light buffer or a G-buffer holds one surface per
pixel — so SceneData leaves them out of every opaque pass (depth, G-buffer, material, forward,
deferred, shadow casters, occlusion, motion vectors) and lists them back to front by their centre's
depth along the view axis (``SceneData.transparent_runs``: runs of consecutive equal (texture set, mesh) are
instanced draws). This pass blits the opaque image into ``transparent.hdr`` and draws them over it
forward-lit — materials/standard.wgsl ``fs_transparent``: the forward renderer's lighting with
every light and shadow, premultiplied by opacity × base colour alpha, composited "over" — hidden
where the opaque scene is nearer (its depth read in the fragment shader: multisampled depth too,
sample 0). They write no depth, so a blended object's own overlapping faces and interpenetrating
blended objects are composited in draw order, not per pixel. On when the scene has objects of a
blended material; off, it declares no target and records nothing.
"""

from __future__ import annotations

from dataclasses import dataclass


from ..frame.resources import Target
from .common import (MATERIAL_SHADER, MESH_VERTEX_LAYOUT, PipelineVariants, bind_group_layout, draw_meshes,
                     pipeline_layout, render_pipeline, texture_set_layout, variant_cull, variant_defines)
from .particles import OVER, begin_over
from .postfx.base import HDR_FORMAT, PostFXPass, check_enabled, stage_entries


@dataclass
class TransparentOptions:
    enabled: bool | None = None  # None: on when the scene has objects of a blended material

    def validate(self):
        check_enabled(self.enabled)


class TransparentPass(PostFXPass):
    name = "transparent"
    shader = MATERIAL_SHADER
    Options = TransparentOptions
    output = "transparent.hdr"

    def __init__(self, **options):
        super().__init__(**options)
        self._any = False

    @property
    def active(self) -> bool:
        if self.options.enabled is not None:
            return bool(self.options.enabled)
        return self._any

    def prepare(self, scene, data) -> bool:
        blended = scene.alpha_sets("blend")
        self._any = bool(blended.any() and blended[scene.texset_ids].any())
        return super().prepare(scene, data)

    def active_reads(self) -> dict:
        return {self.source: HDR_FORMAT, self.depth: None}

    def active_writes(self) -> tuple:
        return (Target.of(self.output),)

    def record(self, ctx, encoder) -> None:
        import wgpu

        from .forward import forward_lights_layout
        from .shadows.resources import shadow_bind_group_layout

        gpu, data = ctx.gpu, ctx.data
        ms = ctx.targets[self.depth].samples > 1
        vf = wgpu.ShaderStage.VERTEX | wgpu.ShaderStage.FRAGMENT
        depth_binding = 9 if ms else 8
        bgl = bind_group_layout(gpu, f"transparent-mesh{'-ms' if ms else ''}", [
            {"binding": 0, "visibility": vf, "buffer": {"type": "uniform"}},
            {"binding": 1, "visibility": vf, "buffer": {"type": "read-only-storage"}},
            *stage_entries(["depth_ms" if ms else "depth"], [depth_binding]),
            {"binding": 7, "visibility": wgpu.ShaderStage.VERTEX, "buffer": {"type": "read-only-storage"}}])
        lights_bgl, shadow_bgl = forward_lights_layout(gpu), shadow_bind_group_layout(gpu)
        layout = pipeline_layout(gpu, f"transparent{'-ms' if ms else ''}",
                                 [bgl, texture_set_layout(gpu), lights_bgl, shadow_bgl])
        fs = "fs_transparent_ms" if ms else "fs_transparent"
        pipes = PipelineVariants(lambda v: render_pipeline(
            gpu, f"transparent-{v}", MATERIAL_SHADER, layout, vertex_buffers=[MESH_VERTEX_LAYOUT],
            targets=[(HDR_FORMAT, OVER)], cull=variant_cull(v), fs=fs, defines=variant_defines(v)))
        rp = begin_over(self, ctx, encoder)
        runs = data.transparent_runs
        ctx.stats["transparent_draws"] = len(runs)
        if runs:
            # direct draws through the identity slot table: the occlusion culler's lists (which the
            # remap binding takes while draw_phases is set) hold opaque slots only
            phases, data.draw_phases = data.draw_phases, None
            try:
                rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl, extra={depth_binding: ctx.view(self.depth)}))
                rp.set_bind_group(2, data.forward_lights_bind_group(lights_bgl))
                rp.set_bind_group(3, data.shadow_bind_group(shadow_bgl))
                draw_meshes(rp, data, ctx, pipelines=pipes, runs=runs)
            finally:
                data.draw_phases = phases
        ctx.draw()
        rp.end()
