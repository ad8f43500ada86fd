"""The forward renderer (the ground truth): skinning, shadow maps, a depth pre-pass, [SSAO,] then every material loops over
every light (each scaled by its shadow, the same lookup as the other renderers')."""

from __future__ import annotations

from ..passes.forward import ForwardDepthPass, ForwardPass
from ..passes.postfx import output_chain
from ..passes.postfx.motion_blur import MotionBlurPass
from ..passes.transparent import TransparentPass
from ..passes.shadows import shadow_passes
from ..passes.skinning import SkinningPass
from ..passes.ssao import SSAOPass
from .base import Renderer


class ForwardRenderer(Renderer):
    name = "forward"
    MSAA_PASSES = ("forward_depth", "forward", "transparent")
    LINKED_MSAA = ("forward_depth", "forward")  # the lit pass tests against the pre-pass's depth
    SOURCES = {
        "color": "output.color",
        "hdr": "forward.hdr",
        "depth": "forward.depth",
        "ao": "ssao.ao",
    }

    def build_passes(self) -> list:
        ssao, lit = SSAOPass("forward.depth"), ForwardPass()
        lit.ssao = ssao
        chain = output_chain("forward.hdr")
        lit.ssgi = chain[0]  # the SSGI pass opens the chain; it reads the forward pass's albedo
        chain[0].ssao = ssao
        depth = ForwardDepthPass()
        transparent = next(p for p in chain if isinstance(p, TransparentPass))
        transparent.msaa_pass, transparent.msaa_colour = depth, (lit, "forward.hdr_msaa")  # (depth: forward.depth)
        motion = next(p for p in chain if isinstance(p, MotionBlurPass))  # its velocity: the nearest sample
        motion.msaa_depth, motion.msaa_pass = "forward.depth", depth
        return [SkinningPass(), *shadow_passes(), depth, ssao, lit, *chain]
