"""The high-level Python API: render a scene to numpy or to a file in one call."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .assets.images import (
    check_output_path, depth_to_png, hdr_to_png, linear_depth, normals_to_png, write_npy, write_png,
)
from .errors import ParameterError
from .renderers import create_renderer

VIEWS = ("color", "normals", "depth", "lightbuffer")

_RENDERERS: dict = {}


def get_renderer(name: str = "lightprepass", adapter: str | None = None, msaa: int = 1):
    """A cached renderer per (name, adapter, msaa): pipelines and buffers persist across frames."""
    key = (name, adapter, msaa)
    if key not in _RENDERERS:
        _RENDERERS[key] = create_renderer(name, adapter=adapter, msaa=msaa)
    return _RENDERERS[key]


def render(scene, size=(1280, 720), renderer: str = "lightprepass", outputs=("color",), adapter: str | None = None,
           msaa: int = 1):
    """Render ``scene`` with ``renderer`` (lightprepass | forward | deferred) and return a
    :class:`~prepass.renderers.RenderResult` with the requested arrays."""
    return get_renderer(renderer, adapter, msaa).render(scene, size, outputs)


def render_to_file(scene, path, size=(1280, 720), renderer: str = "lightprepass", view: str = "color",
                   adapter: str | None = None, msaa: int = 1):
    """Render and write ``path`` (.png: viewable 8-bit image; .npy: float data, see below).

    view = color:       PNG tone-mapped sRGB; NPY linear radiance (H, W, 3) float32 in cd/m²
           normals:     PNG n·0.5+0.5; NPY view-space normals (H, W, 3), 0 where empty
           depth:       PNG log-scaled distance; NPY view depth along −Z in metres (H, W), inf = background
           lightbuffer: PNG tone-mapped light rgb; NPY the light buffer (H, W, 4) with exposure divided out
    Nothing is written if anything fails.
    """
    if view not in VIEWS:
        raise ParameterError(f"output view must be one of {', '.join(VIEWS)}, got {view!r}")
    path = check_output_path(path)
    npy = path.suffix.lower() == ".npy"
    wanted = {"color": "hdr" if npy else "color", "normals": "normals", "depth": "depth",
              "lightbuffer": "lightbuffer"}[view]
    result = render(scene, size, renderer, (wanted,), adapter, msaa)
    a = result[wanted]
    near = scene.camera.near
    if npy:
        data = linear_depth(a, near) if view == "depth" else a
        write_npy(path, data.astype(np.float32))
    else:
        if view == "color":
            img = a
        elif view == "normals":
            img = normals_to_png(a)
        elif view == "depth":
            img = depth_to_png(a, near)
        else:
            img = hdr_to_png(a[..., :3] * result.exposure)
        write_png(path, img)
    return result
