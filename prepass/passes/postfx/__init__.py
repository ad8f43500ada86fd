"""PostFX: the camera-driven passes after a renderer's HDR target, up to ``output.color``
(docs/postfx.md).

``output_chain(source)`` returns the passes every renderer appends after its HDR target
``source``, in the order light meets a camera — after the scene's particles, which are light too:

    ssgi         one bounce of screen-space indirect light (passes/ssgi.py)           (ssgi.hdr)
    transparent  blended materials, forward-lit, back to front (passes/transparent.py) (transparent.hdr)
    particles    point-sprite particles over the image (passes/particles.py)   (particles.hdr)
    exposure     auto-exposure: metering (compute reduction), adaptation, rescale   (exposure.hdr)
    dof          depth of field: CoC from the lens, near/far gather blur            (dof.hdr)
    motion_blur  per-pixel velocity × shutter / frame time                          (motion.hdr)
    bloom        threshold, half-resolution chain, merged-tap Gaussian blurs        (bloom.hdr)
    tonemap      vignette, grain, white balance, grading, tone curve, sRGB          (output.color)

Each is a frame pass with an options dataclass (``frame.update("bloom", strength=0.1)``); the
scene's camera (a PhysicalCamera and its model) turns the effects on and supplies the settings
an option leaves at None. An effect that is off records nothing and allocates nothing; the next
one reads the last active one's output. Every pass reads HDR through ``hdr_sanitize``, so inf/NaN
from an overflowing fp16 light buffer never reaches the picture.
"""

from __future__ import annotations

from .base import DEPTH_OF, PostFXChain, PostFXPass
from .bloom import BloomOptions, BloomPass, discrete_gaussian, gaussian_taps
from .dof import DepthOfFieldOptions, DepthOfFieldPass
from .exposure import AutoExposureOptions, AutoExposurePass
from .motion_blur import MotionBlurOptions, MotionBlurPass
from .tonemap import OutputPass, ToneMapOptions, ToneMapPass

#: the chain's pass names, in order (transparent objects and particles first)
CHAIN = ("ssgi", "transparent", "particles", "exposure", "dof", "motion_blur", "bloom", "tonemap")


def output_chain(source: str, depth: str | None = None) -> list:
    """The PostFX passes after HDR target ``source`` (``depth``: its depth target; default the one
    that goes with ``source`` in DEPTH_OF)."""
    from ..particles import ParticlePass  # transparent objects and particles go over the image first
    from ..ssgi import SSGIPass  # indirect light needs the direct light: it opens the chain
    from ..transparent import TransparentPass  # (DESIGN §1)

    passes = [SSGIPass(), TransparentPass(), ParticlePass(), AutoExposurePass(), DepthOfFieldPass(), MotionBlurPass(), BloomPass(),
              ToneMapPass(source)]
    PostFXChain(source, depth or DEPTH_OF.get(source, "geometry.depth"), passes)
    return passes


def chain_of(frame) -> PostFXChain | None:
    """The PostFX chain of a frame (None if it has none)."""
    for p in frame.passes:
        if isinstance(p, PostFXPass):
            return p.chain
    return None


__all__ = [
    "CHAIN", "AutoExposureOptions", "AutoExposurePass", "BloomOptions", "BloomPass", "DepthOfFieldOptions",
    "DepthOfFieldPass", "MotionBlurOptions", "MotionBlurPass", "OutputPass", "PostFXChain", "PostFXPass",
    "ToneMapOptions", "ToneMapPass", "chain_of", "discrete_gaussian", "gaussian_taps", "output_chain",
]
