"""Renderers: each assembles a Frame from the shared passes. Switching is one argument."""

from __future__ import annotations

from ..errors import ParameterError
from .base import OUTPUTS, Renderer, RenderResult
from .lightprepass import LightPrePassRenderer

RENDERERS = {"lightprepass": LightPrePassRenderer}
PLANNED = ("forward", "deferred")


def create_renderer(name: str = "lightprepass", gpu=None, adapter: str | None = None) -> Renderer:
    if name not in RENDERERS:
        if name in PLANNED:
            raise ParameterError(f"renderer {name!r} is not available yet; available: {', '.join(RENDERERS)}")
        raise ParameterError(f"unknown renderer {name!r}; available: {', '.join(RENDERERS)}")
    return RENDERERS[name](gpu=gpu, adapter=adapter)


__all__ = ["OUTPUTS", "RENDERERS", "LightPrePassRenderer", "RenderResult", "Renderer", "create_renderer"]
