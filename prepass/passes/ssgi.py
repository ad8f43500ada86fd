"""SSGIPass: one bounce of screen-space indirect light (docs/ssgi.md) — the first pass of the PostFX
chain, over the renderer's finished opaque image.

Indirect light needs the direct light first: the frame's HDR image is what every visible surface
sends out, so this pass runs after the renderer's shading (DESIGN §1 draws "[SSAO/SSGI]" before the
light accumulation, which only a renderer reusing the previous frame's image could do; a headless
frame has no previous one). It gathers with the SSAO pass's GTAO slices (passes/ssao_common.wgsl
with GATHER): marching each slice outwards, the arc of directions a sample newly hides is lit by
that sample's radiance, weighted by the arc's cosine-weighted measure — so E = ∫ L cos θ dω over the
occluded directions within ``radius`` — and adds the diffuse reflection albedo/π · strength · E.

Draws: ``fs_normals`` → ``ssgi.normals`` (each texel's depth normal), ``fs_gtao`` → ``ssgi.raw`` (E rgb,
visibility a), the separable plane-aware blur → ``ssgi.blur`` → ``ssgi.gi`` (with ``resolution="half"``
all of them on the half grid — ``fs_half_depth`` → ``ssgi.half_depth`` first, the blur → ``ssgi.lowres``,
then ``fs_upsample`` → ``ssgi.gi``, as passes/ssao.py), ``fs_composite`` →
``ssgi.hdr`` (also taking out the ambient light the image still has in directions the bounce lights). The albedo comes from the renderer: deferred's
G-buffer, or an extra target the material pass (lightprepass) or the forward pass writes while this
pass is on (``material.albedo``, ``forward.albedo``; resolved from multisampled ones with MSAA, where
forward's gather reads its depth's sample 0, passes/ssgi_msaa.wgsl). Off by default;
``scene.ssgi_options`` overrides the pass's options for a scene (scene files' ``[render] ssgi*`` keys).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from ..frame.resources import Target
from .postfx.base import HDR_FORMAT, PostFXPass
from .ssao import MSAA4_SAMPLE0, RESOLUTIONS, ao_view, grid_targets, pack_params, target_shape, validate_gtao, with_overrides

#: the renderer's HDR target → where its albedo is (deferred's G-buffer; the others write it for this pass)
ALBEDO_OF = {"material.hdr": "material.albedo", "deferred.hdr": "deferred.albedo", "forward.hdr": "forward.albedo"}


@dataclass
class SSGIOptions:
    enabled: bool = False
    radius: float = 1.0        # metres, (0, 1000]: how far light is gathered from
    falloff: float = 0.6       # [0, 1]: senders fade out from falloff · radius to the radius
    strength: float = 1.0      # [0, 8]: × the bounce (1: physical)
    slices: int = 4            # 1..16
    steps: int = 4             # 1..32 samples per side of each slice
    max_pixels: float = 128.0  # [1, 1024]
    blur: bool = True
    resolution: str = "full"   # "full", or "half": gathered on every 2×2 block's first pixel, then upsampled

    def validate(self) -> None:
        validate_gtao(self, "ssgi", "strength")


def scene_options(base: SSGIOptions, overrides) -> SSGIOptions:
    """``base`` with a scene's SSGI overrides (``scene.ssgi_options``), validated."""
    return with_overrides(base, overrides, "ssgi")


class SSGIPass(PostFXPass):
    name = "ssgi"
    shader = "passes/ssgi.wgsl"
    Options = SSGIOptions
    output = "ssgi.hdr"
    lights_scene = True  # indirect light is the scene's light: part of the renderer's "hdr" output

    ssao = None  # the renderer's SSAOPass: the composite takes out the ambient light it left in hidden directions

    def __init__(self, **options):
        self.scene_overrides: dict = {}
        self._validated = None  # (active, blur) when the frame last read what this pass writes
        super().__init__(**options)

    @property
    def effective(self) -> SSGIOptions:
        return scene_options(self.options, self.scene_overrides)

    @property
    def active(self) -> bool:
        return self.effective.enabled

    @property
    def albedo(self) -> str:
        if self.chain.source not in ALBEDO_OF:
            raise ParameterError(f"ssgi needs a renderer's HDR target ({', '.join(ALBEDO_OF)}) to find its albedo; "
                                 f"this chain starts from {self.chain.source!r}")
        return ALBEDO_OF[self.chain.source]

    def prepare(self, scene, data) -> bool:
        overrides = getattr(scene, "ssgi_options", {})
        scene_options(self.options, overrides)  # a bad override fails here, naming the option
        self.scene_overrides = dict(overrides)
        reshaped = self._validated is not None and target_shape(self.effective) != self._validated
        return super().prepare(scene, data) or reshaped

    @property
    def writes(self):
        self._validated = target_shape(self.effective)  # the frame validates (and allocates) from this
        return super().writes

    def active_reads(self) -> dict:
        from .ssao import ao_reads

        return {self.source: HDR_FORMAT, self.depth: "depth32float", self.albedo: None, **ao_reads(self.ssao)}

    def active_writes(self) -> tuple:
        return (*grid_targets("ssgi", self.effective), Target.of("ssgi.gi"), Target.of(self.output))

    def record(self, ctx, encoder) -> None:
        from .postfx.base import stage_entries

        data, o = ctx.data, self.effective
        ms = ctx.targets[self.depth].samples > 1  # forward with MSAA: its depth's sample 0
        step = RESOLUTIONS[o.resolution]
        half = step > 1
        shader = "passes/ssgi_msaa.wgsl" if ms else self.shader
        at = MSAA4_SAMPLE0 if ms else (0.5, 0.5)  # where in its pixel the depth was taken
        full = self.uniform(ctx, "ssgi", pack_params(o, o.strength, data.proj_matrix, ctx.size, 1, at))
        grid = self.uniform(ctx, "ssgi-half", pack_params(o, o.strength, data.proj_matrix, ctx.size, step, at)) \
            if half else full
        kinds = ["uniform", "depth_ms" if ms else "depth", "uniform", "float", "float", "float", "float", "float",
                 "float", "float"]
        bgl = self.layout(ctx, f"ssgi{'-ms' if ms else ''}", stage_entries(kinds))
        half_bgl = self.layout(ctx, "ssgi-half", stage_entries(["uniform", "float", *kinds[2:9]]))
        out = "ssgi.lowres" if half else "ssgi.gi"
        draws = [("fs_half_depth", 2, self.source, "ssgi.half_depth", False)] if half else []
        draws += [("fs_normals", 2, self.source, "ssgi.normals", half), ("fs_gtao", 2, self.source, "ssgi.raw", half)]
        if o.blur:
            draws += [("fs_blur", 0, "ssgi.raw", "ssgi.blur", half), ("fs_blur", 1, "ssgi.blur", out, half)]
        else:
            draws += [("fs_blur", 2, "ssgi.raw", out, half)]
        if half:
            draws += [("fs_upsample", 2, "ssgi.lowres", "ssgi.gi", False)]
        draws += [("fs_composite", 2, self.source, self.output, False)]
        hdr = ctx.view(self.source)  # also the stand-in for bindings a draw does not read (never its output)
        for fs, axis, src, dst, on_grid in draws:
            name = f"ssgi-{fs}{'-half' if on_grid else '-ms' if ms else ''}"
            pipe = self.fullscreen(ctx, name, "passes/ssgi_half.wgsl" if on_grid else shader,
                                   [half_bgl if on_grid else bgl], fs, [ctx.targets[dst].format], defines={"AXIS": axis, "SLICES": o.slices, "STEPS": o.steps})
            normals = hdr if fs in ("fs_normals", "fs_half_depth") else ctx.view("ssgi.normals")
            groups = {0: data.view_buffer, 1: ctx.view("ssgi.half_depth") if on_grid else ctx.view(self.depth),
                      2: grid if on_grid else full, 3: ctx.view(src),  # 3: the draw's input
                      4: hdr, 5: ctx.view(self.albedo),
                      6: ctx.view("ssgi.gi") if fs == "fs_composite" else hdr,
                      7: ao_view(ctx, self.ssao), 8: normals}
            if not on_grid:
                groups[9] = ctx.view("ssgi.half_depth") if fs == "fs_upsample" else hdr
            bg = self.bind_group(ctx, half_bgl if on_grid else bgl, groups)
            self.draw_fullscreen(ctx, encoder, f"ssgi {dst}", pipe, [bg], [ctx.view(dst)])


class ScreenSpaceLinks:
    """What a shading pass of the Light Pre-Pass or forward frame knows of the screen-space passes
    (the renderer sets them): ``ssao`` — its ssao.ao multiplies the ambient term; ``ssgi`` — while it
    is on, the pass also writes its albedo target for it."""

    ssao = None
    ssgi = None

    def albedo(self) -> bool:
        return self.ssgi is not None and self.ssgi.active

    def albedo_targets(self, name: str, samples: int) -> tuple:
        """The albedo target ``name`` (and its multisampled twin) while the SSGI pass is on, else ()."""
        if not self.albedo():
            return ()
        return (Target.of(name),) if samples == 1 else (Target.of(name), Target.of(f"{name}_msaa", samples=samples))

    @staticmethod
    def albedo_attachment(ctx, name: str, samples: int) -> dict:
        """The colour attachment writing albedo target ``name`` (resolved from its twin with MSAA).
        Cleared to occlusion (alpha) 1: with MSAA a silhouette pixel's uncovered samples then count
        as unoccluded — the resolved rgb is already the covered part's albedo × coverage."""
        clear = {"load_op": "clear", "clear_value": (0.0, 0.0, 0.0, 1.0)}
        if samples == 1:
            return {"view": ctx.view(name), "store_op": "store", **clear}
        return {"view": ctx.view(f"{name}_msaa"), "resolve_target": ctx.view(name), "store_op": "discard", **clear}
