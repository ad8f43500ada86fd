"""Renderers: each assembles a Frame from the shared passes. Switching is one argument."""

from __future__ import annotations

from ..checks import is_choice
from ..errors import ParameterError
from .base import OUTPUTS, Renderer, RenderResult
from .deferred import DeferredRenderer
from .forward import ForwardRenderer
from .lightprepass import LightPrePassRenderer

RENDERERS = {"lightprepass": LightPrePassRenderer, "forward": ForwardRenderer, "deferred": DeferredRenderer}


def create_renderer(name: str = "lightprepass", gpu=None, adapter: str | None = None, msaa: int = 1,
                    timestamps: bool = False) -> Renderer:
    """A new renderer: ``name`` one of RENDERERS ("lightprepass", "forward", "deferred"), on
    ``gpu`` (default: the device ``adapter`` — "auto", "gpu" or "cpu" — selects), with ``msaa``
    1 or 4 (not for deferred) and, with ``timestamps``, per-pass GPU times in
    ``RenderResult.stats["gpu_ms"]`` where the adapter has timestamp queries."""
    if not is_choice(name, tuple(RENDERERS)):
        raise ParameterError(f"unknown renderer {name!r}; available: {', '.join(RENDERERS)}")
    return RENDERERS[name](gpu=gpu, adapter=adapter, msaa=msaa, timestamps=timestamps)


__all__ = ["OUTPUTS", "RENDERERS", "DeferredRenderer", "ForwardRenderer", "LightPrePassRenderer", "RenderResult",
           "Renderer", "create_renderer"]
