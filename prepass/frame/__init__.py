"""Frame: passes, the ordered frame that runs them, targets and uniform packing."""

from .base import RenderPass
from .frame import Frame, FrameContext, FrameValidationError
from .resources import TARGETS, Target

__all__ = ["Frame", "FrameContext", "FrameValidationError", "RenderPass", "TARGETS", "Target"]
