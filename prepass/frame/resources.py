"""The frame's named render targets: one table, name → (format, meaning).

Every transient texture of a frame is named ``"pass.field"``. The G-buffer
layout of all renderers lives here so passes, debug outputs, the bandwidth
estimate of ``prepass bench`` and the docs agree.
"""

from __future__ import annotations

import math

from dataclasses import dataclass

#: the Light Pre-Pass light buffer holds exposed illuminance × this (lib/lights.wgsl LIGHT_BUFFER_SCALE:
#: fp16 headroom for illuminance, π/albedo times the radiance the HDR targets hold)
LIGHT_BUFFER_SCALE = 0.0625

#: name → (format, meaning)
TARGETS: dict[str, tuple[str, str]] = {
    # shared by lightprepass and deferred
    "geometry.depth": ("depth32float", "reverse-Z depth: near/(−z_view); 1 at the near plane, 0 = background"),
    "geometry.normals": (
        "rgba16uint",
        "rg = octahedral view-space normal quantized to 16 bits per component; b = Blinn-Phong power in "
        "12.4 fixed point (exact for multiples of 1/16 up to 4095.94); a ≥ 1 where covered: lightprepass "
        "writes (instance slot mod 65535) + 1 (the slot + 1 itself below 65535, where the material pass's "
        "screen-space resolve runs; its MSAA same-object test), "
        "deferred 1",
    ),
    # lightprepass
    "lights.buffer": (
        "rgba16float",
        "additive: rgb = Σ E·N·L, a = Σ lum(E)·N·L·(N·H)^n; pre-exposed (× exposure) and × LIGHT_BUFFER_SCALE",
    ),
    "material.hdr": ("rgba16float", "pre-exposed outgoing radiance (background where nothing is drawn)"),
    "material.hdr_msaa": ("rgba16float", "multisampled material pass colour, resolved into material.hdr"),
    "material.depth_msaa": ("depth32float", "multisampled depth of the material pass's own depth pre-pass"),
    # deferred (classic fat G-buffer; fp16 so that the renderers agree to 1/255)
    "deferred.albedo": ("rgba16float", "linear albedo (rgb), ambient occlusion (a)"),
    "deferred.specular": ("rgba16float", "linear specular colour (rgb)"),
    "deferred.emissive": ("rgba16float", "exposed emissive radiance (rgb)"),
    "deferred.hdr": ("rgba16float", "pre-exposed outgoing radiance: ambient·albedo + Σ lights, background where empty"),
    # forward
    "forward.depth": ("depth32float", "reverse-Z depth of the depth pre-pass (multisampled with MSAA)"),
    "forward.hdr": ("rgba16float", "pre-exposed outgoing radiance (resolved with MSAA)"),
    "forward.hdr_msaa": ("rgba16float", "multisampled forward colour, resolved into forward.hdr"),
    # ambient occlusion (prepass/passes/ssao.py), every renderer, from its depth target
    "ssao.normals": ("rgba32float", "every texel's normal rebuilt from the depth (xyz), read by the ssao draws"),
    "ssao.raw": ("r16float", "ground-truth ambient occlusion: visible cosine-weighted fraction of the hemisphere"),
    "ssao.blur": ("r16float", "ssao.raw after the x pass of the blur"),
    "ssao.ao": ("r16float", "ssao.raw blurred (5×5 plane-aware tent, x then y) and raised to the power; multiplies "
                            "ambient"),
    "ssao.half_depth": ("r32float", "resolution \"half\": the depth of pixel (2x, 2y) at texel (x, y)"),
    "ssao.lowres": ("r16float", "resolution \"half\": the blurred occlusion of the half grid, before fs_upsample"),
    # one bounce of screen-space indirect light (prepass/passes/ssgi.py): the first of the PostFX chain
    "material.albedo": ("rgba16float", "linear albedo (rgb) and the material's occlusion (a) of the material pass, written while ssgi is on"),
    "forward.albedo": ("rgba16float", "linear albedo (rgb) and the material's occlusion (a) of the forward pass, written while ssgi is on"),
    "material.albedo_msaa": ("rgba16float", "multisampled material.albedo (MSAA), resolved into it"),
    "forward.albedo_msaa": ("rgba16float", "multisampled forward.albedo (MSAA), resolved into it"),
    "ssgi.normals": ("rgba32float", "every texel's normal rebuilt from the depth (xyz), read by the ssgi draws"),
    "ssgi.raw": ("rgba16float", "gathered irradiance E = ∫ L cos θ dω over the occluded directions (rgb, pre-exposed), "
                                "visibility (a)"),
    "ssgi.blur": ("rgba16float", "ssgi.raw after the x pass of the blur"),
    "ssgi.gi": ("rgba16float", "ssgi.raw blurred (5×5 plane-aware tent, x then y)"),
    "ssgi.hdr": ("rgba16float", "the renderer's HDR image + albedo/π · strength · E"),
    "ssgi.half_depth": ("r32float", "resolution \"half\": the depth of pixel (2x, 2y) at texel (x, y)"),
    "ssgi.lowres": ("rgba16float", "resolution \"half\": the blurred irradiance of the half grid, before fs_upsample"),
    # every renderer
    "output.color": ("rgba8unorm", "tone-mapped, sRGB-encoded final image"),
    # shadows (prepass/passes/shadows): the maps themselves are persistent textures (ShadowResources), not
    # frame targets; this is the `cascades` debug view (frames built by passes/shadows/debug.py)
    "shadows.cascades": ("rgba8unorm", "output.color tinted by the selected cascade; a = cascade index + 1 (/255)"),
    # transparent objects and particles (prepass/passes/transparent.py, particles.py): the first of the PostFX chain
    "transparent.hdr": ("rgba16float", "the renderer's HDR image with the blended materials' objects over it"),
    "transparent.hdr_msaa": ("rgba16float", "MSAA: transparent.hdr per sample (the opaque image in every sample, the objects over it), before its resolve"),
    "particles.hdr": ("rgba16float", "the renderer's HDR image with the point-sprite particles blended over it"),
    # the PostFX chain (prepass/passes/postfx): every HDR target is exposed, sanitised (finite, ≤ 65504)
    "exposure.hdr": ("rgba16float", "auto-exposed HDR: the input × exposure(metered EV100) / pre-exposure"),
    "dof.coc": ("r32float", "signed circle of confusion diameter in pixels (negative: nearer than focus)"),
    "dof.half": ("rgba32float", "half resolution: rgb = colour of each 2×2 block, a = its CoC (near first; "
                                 "a near block's also codes its spread coverage)"),
    "dof.tiles": ("r32float", "1/16 resolution: the widest blur radius (half-res px, |CoC|/4) of each 16×16-pixel tile"),
    "dof.reach": ("r32float", "one texel: the frame's widest blur radius (half-res px), which sets the gather's disk"),
    "dof.far": ("rgba16float", "half resolution far field: rgb = gathered colour, a = 1 where any far sample reached"),
    "dof.near": ("rgba16float", "half resolution near field: premultiplied colour, a = coverage"),
    "dof.behind": ("rgba16float", "half resolution: mean colour of the samples around that are not near "
                                  "(what a near object hides), a = 1 where any"),
    "dof.hdr": ("rgba16float", "HDR after depth of field"),
    "motion.velocity": ("rg16float", "screen motion since the previous frame, pixels (x right, y down)"),
    "motion.depth": ("depth32float", "reverse-Z depth of the velocity pass's own draw (MSAA: its nearest sample)"),
    "motion.velocity_msaa": ("rg16float", "MSAA: motion.velocity per sample, drawn when objects moved, before its nearest-sample resolve"),
    "motion.depth_msaa": ("depth32float", "MSAA: the multisampled velocity draw's depth"),
    "motion.pack": ("rgba32float", "per pixel: reverse-Z depth (of the velocity's draw), blur length and blur vector (px): the reconstruction's taps"),
    "motion.tiles": ("rgba32float", "per 16×16-pixel tile: xy = its longest blur vector (px), z = its nearest reverse-Z depth"),
    "motion.neighbors": ("rgba32float", "per tile: motion.tiles' xy and z over the tiles a longest blur can reach"),
    "motion.hdr": ("rgba16float", "HDR after motion blur"),
    **{f"bloom.{kind}{k}": ("rgba16float", f"bloom level {k} (1/{2 ** k} size): {what}")
       for k in range(1, 9)
       for kind, what in (("down", "thresholded, downsampled"), ("tmp", "horizontal blur"),
                          ("blur", "blurred"), ("up", "sum of this and the coarser levels"))},
    "bloom.hdr": ("rgba16float", "HDR + strength × bloom"),
}


@dataclass(frozen=True)
class Target:
    """A texture a pass writes: its name, format, size relative to the viewport, sample count,
    whether a compute pass writes it as a storage texture, and whether its scaled size rounds up
    (``ceil``: a texel for every block of pixels, the last one partial — the SSAO/SSGI half grid)
    or to the nearest integer (bloom's and depth of field's chains)."""

    name: str
    format: str
    scale: float = 1.0
    samples: int = 1
    storage: bool = False
    ceil: bool = False

    @classmethod
    def of(cls, name: str, scale: float = 1.0, samples: int = 1, storage: bool = False,
           ceil: bool = False) -> "Target":
        return cls(name, TARGETS[name][0], scale, samples, storage, ceil)

    def size(self, viewport) -> tuple[int, int]:
        """The texture's size for a viewport (scaled, at least 1×1)."""
        if self.ceil:
            return (max(1, math.ceil(viewport[0] * self.scale - 1e-9)), max(1, math.ceil(viewport[1] * self.scale - 1e-9)))
        return (max(1, int(round(viewport[0] * self.scale))), max(1, int(round(viewport[1] * self.scale))))
