"""The forward renderer (the ground truth): a depth pre-pass, then every material loops over every light."""

from __future__ import annotations

from ..passes import ForwardPass
from ..passes.postfx import output_chain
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
        return [ForwardPass(), *output_chain("forward.hdr")]
