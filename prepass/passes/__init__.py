"""The passes every renderer is assembled from."""

from .geometry import GeometryPass
from .light_accumulation import LightAccumulationPass
from .material import MaterialPass
from .output import OutputPass

__all__ = ["GeometryPass", "LightAccumulationPass", "MaterialPass", "OutputPass"]
