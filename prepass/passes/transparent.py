"""Transparent objects (frame pass ``"transparent"``): the objects of blended materials
(``Material(alpha_mode="blend")``, glTF alphaMode BLEND) over the renderer's finished opaque image,
before the particles and the PostFX chain (DESIGN §1: "[Particles, transparents]").

No renderer can put them in its opaque passes — a light buffer or a G-buffer holds one surface per
pixel — so SceneData leaves them out of every opaque pass (depth, G-buffer, material, forward,
deferred, shadow casters, occlusion, motion vectors) and lists them back to front by their centre's
depth along the view axis (``SceneData.transparent_rows``: runs of consecutive equal (texture set, mesh,
mirrored) are instanced draws). This pass blits the opaque image into ``transparent.hdr`` and draws them over it
forward-lit — materials/standard.wgsl ``fs_transparent``: the forward renderer's lighting with
every light and shadow, premultiplied by opacity × base colour alpha, composited "over" — hidden
where the opaque scene is nearer (its depth read in the fragment shader). They write no depth, so
a blended object's own overlapping faces and interpenetrating blended objects are composited in
draw order, not per pixel. On when the scene has objects of a blended material; off, it declares
no target and records nothing.

MSAA (option ``msaa``, set with the renderer's — set_msaa, or an ``msaa`` given to the renderer's lit
pass, Renderer.update): the renderer's multisampled image is blitted
sample by sample into ``transparent.hdr_msaa`` (its pass stores the samples: ``keep_samples``) and
the objects drawn multisampled (``fs_transparent_msaa``), hidden per sample by the renderer's
multisampled depth as a read-only depth attachment, then resolved into ``transparent.hdr`` — their
edges, and the opaque edges in front of them, are antialiased, and a pixel they cover whole is
what the single-sampled pass gives. With SSGI before it, the resolved image (with the indirect
light) goes into every sample instead. (``msaa`` and the renderer's depth disagreeing — this pass's
option changed on its own — gives the single-sampled draw, against the depth's sample 0 when it has
several.)
"""

from __future__ import annotations

from dataclasses import dataclass


from ..frame.resources import Target
from .common import (MATERIAL_SHADER, MESH_VERTEX_LAYOUT, PipelineVariants, bind_group_layout, draw_meshes,
                     pipeline_layout, render_pipeline, texture_set_layout, variant_cull, variant_defines,
                     variant_front)
from .material import check_msaa
from .particles import OVER, begin_over
from .postfx.base import HDR_FORMAT, PostFXPass, check_enabled, stage_entries


@dataclass
class TransparentOptions:
    enabled: bool | None = None  # None: on when the scene has objects of a blended material
    msaa: int = 1  # samples per pixel: 1 or 4 (the renderer's MSAA sets it)

    def validate(self):
        check_enabled(self.enabled, "transparent", "on when the scene has blended objects")
        check_msaa(self.msaa, "transparent msaa")


class TransparentPass(PostFXPass):
    name = "transparent"
    shader = MATERIAL_SHADER
    Options = TransparentOptions
    output = "transparent.hdr"

    #: the pass whose ``msaa`` option sets the sample count of the renderer's multisampled depth
    #: (None: the renderer has none — deferred); the objects are drawn multisampled only when it
    #: and this pass's ``msaa`` agree
    msaa_pass = None
    #: that depth's name where it is not the chain's depth target (the Light Pre-Pass renderer:
    #: material.depth_msaa beside geometry.depth); None: the chain's
    msaa_depth: str | None = None
    #: (pass, target): the pass that writes the renderer's multisampled HDR image, and the image —
    #: blitted sample by sample when the pass draws over the renderer's own image (no SSGI between)
    msaa_colour: tuple | None = None

    def __init__(self, **options):
        super().__init__(**options)
        self._any = False

    @property
    def multisampled(self) -> bool:
        """Whether the objects are drawn multisampled: ``msaa`` > 1 and the renderer's depth as many
        samples (else the single-sampled draw, against the depth's sample 0 when it has several)."""
        m = self.options.msaa
        return m > 1 and self.msaa_pass is not None and getattr(self.msaa_pass.options, "msaa", 1) == m

    @property
    def test_depth(self) -> str:
        """The depth target the objects are tested against."""
        return self.msaa_depth if self.multisampled and self.msaa_depth else self.depth

    @property
    def active(self) -> bool:
        if self.options.enabled is not None:
            return bool(self.options.enabled)
        return self._any

    def prepare(self, scene, data) -> bool:
        blended = scene.alpha_sets("blend")
        self._any = bool(blended.any() and blended[scene.texset_ids].any())
        changed = super().prepare(scene, data)
        samples = self.samples_source
        if self.msaa_colour is not None:
            self.msaa_colour[0].keep_samples = samples is not None
        if samples != self.__dict__.get("_samples_source"):
            self._samples_source = samples
            return True  # what it reads changed
        return changed

    @property
    def samples_source(self) -> str | None:
        """The renderer's multisampled HDR image, where the pass blits it sample by sample: drawn
        multisampled over the renderer's own image (with SSGI's indirect light added in between,
        the resolved image is blitted into every sample)."""
        if not (self.active and self.multisampled and self.msaa_colour is not None):
            return None
        if getattr(self.msaa_colour[0].options, "msaa", 1) != self.options.msaa:
            return None  # the lit pass draws another sample count (an option changed alone)
        return self.msaa_colour[1] if self.source == self.chain.source else None

    def active_reads(self) -> dict:
        reads = {self.source: HDR_FORMAT, self.test_depth: None}
        if self.samples_source is not None:
            reads[self.samples_source] = HDR_FORMAT
        return reads

    def active_writes(self) -> tuple:
        if self.multisampled:
            return (Target.of(self.output), Target.of("transparent.hdr_msaa", samples=self.options.msaa))
        return (Target.of(self.output),)

    def record(self, ctx, encoder) -> None:
        import wgpu

        from .forward import forward_lights_layout
        from .shadows.resources import shadow_bind_group_layout

        gpu, data = ctx.gpu, ctx.data
        depth_target = self.test_depth
        samples = ctx.targets[depth_target].samples
        per_sample = self.multisampled and samples == self.options.msaa  # else: tested against sample 0
        ms = samples > 1 and not per_sample
        vf = wgpu.ShaderStage.VERTEX | wgpu.ShaderStage.FRAGMENT
        depth_binding = 9 if ms else 8
        kind = "msaa" if per_sample else "ms" if ms else "1x"
        bgl = bind_group_layout(gpu, f"transparent-mesh-{kind}", [
            {"binding": 0, "visibility": vf, "buffer": {"type": "uniform"}},
            {"binding": 1, "visibility": vf, "buffer": {"type": "read-only-storage"}},
            *([] if per_sample else stage_entries(["depth_ms" if ms else "depth"], [depth_binding])),
            {"binding": 7, "visibility": wgpu.ShaderStage.VERTEX, "buffer": {"type": "read-only-storage"}}])
        lights_bgl, shadow_bgl = forward_lights_layout(gpu), shadow_bind_group_layout(gpu)
        layout = pipeline_layout(gpu, f"transparent-{kind}", [bgl, texture_set_layout(gpu), lights_bgl, shadow_bgl])
        fs = {"msaa": "fs_transparent_msaa", "ms": "fs_transparent_ms", "1x": "fs_transparent"}[kind]
        # per sample: the renderer's depth as a read-only attachment, the fragment kept where it is
        # as near as the scene or nearer (reverse-Z), as fs_transparent's own test
        depth = {"format": "depth32float", "depth_write_enabled": False, "depth_compare": "greater-equal"} \
            if per_sample else None
        pipes = PipelineVariants(lambda v: render_pipeline(
            gpu, f"transparent-{kind}-{v}", MATERIAL_SHADER, layout, vertex_buffers=[MESH_VERTEX_LAYOUT],
            targets=[(HDR_FORMAT, OVER)], cull=variant_cull(v), front_face=variant_front(v), fs=fs,
            defines=variant_defines(v), depth=depth, samples=samples if per_sample else 1))
        if per_sample:
            rp = begin_over(self, ctx, encoder, target="transparent.hdr_msaa", samples=samples,
                            resolve=self.output, depth=depth_target, source_ms=self.samples_source)
        else:
            rp = begin_over(self, ctx, encoder)
        runs = len(data.transparent_rows)
        ctx.stats["transparent_draws"] = runs
        if runs:
            # direct draws through the identity slot table: the occlusion culler's lists (which the
            # remap binding takes while draw_phases is set) hold opaque slots only
            with data.direct_draws():
                extra = {} if per_sample else {depth_binding: ctx.view(depth_target)}
                rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl, extra=extra))
                rp.set_bind_group(2, data.forward_lights_bind_group(lights_bgl))
                rp.set_bind_group(3, data.shadow_bind_group(shadow_bgl))
                draw_meshes(rp, data, ctx, pipelines=pipes, transparent=True)
        ctx.draw()
        rp.end()
