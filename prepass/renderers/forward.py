"""The forward renderer (the ground truth): shadow maps, a depth pre-pass, then every material loops over every
light (each scaled by its shadow, the same lookup as the other renderers')."""

from __future__ import annotations

from ..passes import ForwardPass
from ..passes.postfx import output_chain
from ..passes.shadows import shadow_passes
from .base import Renderer


class ForwardRenderer(Renderer):
    name = "forward"
    MSAA_PASSES = ("forward",)
    SOURCES = {
        "color": "output.color",
        "hdr": "forward.hdr",
        "depth": "forward.depth",
    }

    def build_passes(self) -> list:
        return [*shadow_passes(), ForwardPass(), *output_chain("forward.hdr")]
