"""Classic deferred shading: skinning, shadow maps, a fat G-buffer (depth, normal+power, albedo, specular), the
same instanced light volumes evaluating the whole material into an HDR target, then output.

No MSAA: a multisampled G-buffer would store every attribute per sample (4× the G-buffer
memory and bandwidth) and shade lights per sample at edges; see docs/renderers.md.
"""

from __future__ import annotations

from ..passes import DeferredShadePass, GBufferPass
from ..passes.postfx import output_chain
from ..passes.shadows import shadow_passes
from ..passes.skinning import SkinningPass
from ..passes.ssao import SSAOPass
from .base import Renderer


class DeferredRenderer(Renderer):
    name = "deferred"
    SOURCES = {
        "color": "output.color",
        "hdr": "deferred.hdr",
        "normals": "geometry.normals",
        "depth": "geometry.depth",
        "ao": "ssao.ao",
    }

    def build_passes(self) -> list:
        ssao, shade = SSAOPass("geometry.depth"), DeferredShadePass()
        shade.ssao = ssao
        chain = output_chain("deferred.hdr")
        chain[0].ssao = ssao  # the SSGI pass: it takes the hidden ambient light out while SSAO is off
        return [SkinningPass(), *shadow_passes(), GBufferPass(), ssao, shade, *chain]
