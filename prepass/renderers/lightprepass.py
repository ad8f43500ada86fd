"""The Light Pre-Pass renderer (the default): skinning → shadow maps → geometry → [SSAO] → light accumulation → material →
output."""

from __future__ import annotations

from ..passes import GeometryPass, LightAccumulationPass, MaterialPass
from ..passes.postfx import output_chain
from ..passes.postfx.dof import DepthOfFieldPass
from ..passes.postfx.motion_blur import MotionBlurPass
from ..passes.transparent import TransparentPass
from ..passes.shadows import shadow_passes
from ..passes.skinning import SkinningPass
from ..passes.ssao import SSAOPass
from .base import Renderer


class LightPrePassRenderer(Renderer):
    name = "lightprepass"
    MSAA_PASSES = ("material", "transparent")  # the light buffer stays single-sampled
    LINKED_MSAA = ("material",)  # update("material", msaa=…) is the renderer's sample count too
    SOURCES = {
        "color": "output.color",
        "hdr": "material.hdr",
        "normals": "geometry.normals",
        "depth": "geometry.depth",
        "lightbuffer": "lights.buffer",
        "ao": "ssao.ao",
    }

    def build_passes(self) -> list:
        ssao, material = SSAOPass("geometry.depth"), MaterialPass()
        material.ssao = ssao
        chain = output_chain("material.hdr")
        material.ssgi = chain[0]  # the SSGI pass opens the chain; it reads the material pass's albedo
        chain[0].ssao = ssao
        transparent = next(p for p in chain if isinstance(p, TransparentPass))
        # blended objects under MSAA: tested against the material pass's multisampled depth
        transparent.msaa_depth, transparent.msaa_pass = "material.depth_msaa", material
        transparent.msaa_colour = (material, "material.hdr_msaa")
        motion = next(p for p in chain if isinstance(p, MotionBlurPass))  # its velocity: the nearest sample
        motion.msaa_depth, motion.msaa_pass = "material.depth_msaa", material
        dof = next(p for p in chain if isinstance(p, DepthOfFieldPass))  # its CoC: the nearest sample too
        dof.msaa_depth, dof.msaa_pass = "material.depth_msaa", material
        return [SkinningPass(), *shadow_passes(), GeometryPass(), ssao, LightAccumulationPass(), material, *chain]
