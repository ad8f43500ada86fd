"""The passes every renderer is assembled from."""

from .forward import ForwardPass
from .geometry import GBufferPass, GeometryPass
from .light_accumulation import DeferredShadePass, LightAccumulationPass
from .material import MaterialPass
from .output import OutputPass

__all__ = ["DeferredShadePass", "ForwardPass", "GBufferPass", "GeometryPass", "LightAccumulationPass",
           "MaterialPass", "OutputPass"]
