"""Normal-map utilities (numpy): tangent-space maps, partial-derivative maps, height maps.

Conventions (glTF's normal-texture convention): a texel holds a tangent-space
unit normal ``n = (nx, ny, nz)`` with +X to the right (increasing column, +u),
+Y *up* (toward row 0) and +Z out of the surface; 8-bit maps store
``c = (n + 1) / 2 * 255``.

A *partial-derivative* (derivative) map stores ``d = (-nx/nz, -ny/nz)``: for a
surface ``z = h(x, y)`` with normal ``normalize(-h_x, -h_y, 1)`` that is exactly
the height gradient ``(h_x, h_y)``, so derivative maps blend by addition and
filter linearly; the normal is rebuilt as ``normalize(-dx, -dy, 1)``.

* :func:`tangent_to_derivative` -- (H, W, 3|4) normal map -> (H, W, 2) float32.
  ``nz`` is clamped to at least :data:`NZ_MIN` (0.05, a normal about 87 degrees
  from the surface normal) before dividing, so ``|d| <= ~20``; texels with
  ``nz <= 0`` (pointing into the surface, invalid in a tangent-space map) are
  treated as ``nz = NZ_MIN``; an all-zero texel gives ``d = 0`` (flat).
* :func:`derivative_to_tangent` -- (H, W, 2) -> (H, W, 3) float32 unit normals.
* :func:`height_to_normals` -- (H, W) height map -> (H, W, 3) float32 unit
  normals by central differences (second-order one-sided at the borders, or
  wrapped for tiling maps); ``scale`` converts height values to texel units.
* :func:`decode_normals` / :func:`encode_normals` -- uint8 <-> unit float.
* :func:`encode_derivatives` -- (H, W, 2) slopes -> the (H, W, 4) uint8 texture a
  material with ``normal_map_kind="derivative"`` reads: ``rg = d / (2 * DERIVATIVE_RANGE) + 0.5``,
  slopes clamped to +-DERIVATIVE_RANGE (4: 76 degrees), b 0, alpha 255.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["DERIVATIVE_RANGE", "NZ_MIN", "decode_normals", "derivative_to_tangent", "encode_derivatives",
           "encode_normals", "height_to_normals", "tangent_to_derivative"]

#: smallest nz used when converting to a derivative map (|d| <= sqrt(1 - NZ_MIN^2) / NZ_MIN ~ 20)
NZ_MIN = 0.05

#: the largest slope a derivative texture holds (materials/standard.wgsl DERIVATIVE_RANGE)
DERIVATIVE_RANGE = 4.0


def _image(value, name: str, channels: tuple) -> np.ndarray:
    arr = np.asarray(value)
    if arr.ndim != 3 or arr.shape[2] not in channels:
        raise ParameterError(f"{name} must have shape (H, W, {'|'.join(map(str, channels))}), got {arr.shape}")
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise ParameterError(f"{name} must be numeric, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.floating) and not np.isfinite(arr).all():
        raise ParameterError(f"{name} contains NaN or inf")
    return arr


def _real(value, name: str) -> float:
    """A finite real number (not a bool, string or array), else a ParameterError naming ``name``
    (found in review: raw TypeErrors and ValueErrors from numpy)."""
    from ..checks import real_number

    v = real_number(value)  # any real, a 0-d array; NaN for the rest, ±inf past float range
    if not np.isfinite(v):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    return v


def _unit(v: np.ndarray, fallback=(0.0, 0.0, 1.0)) -> np.ndarray:
    length = np.sqrt((v * v).sum(axis=-1, keepdims=True))
    ok = length > 1e-12
    out = np.where(ok, v / np.where(ok, length, 1.0), np.asarray(fallback, dtype=v.dtype))
    return out


def decode_normals(rgb) -> np.ndarray:
    """(H, W, 3|4) map -> (H, W, 3) float64 normals (not renormalised).

    uint8 maps decode as ``c / 255 * 2 - 1``, uint16 as ``c / 65535 * 2 - 1``;
    float maps are taken as already in [-1, 1]. A fourth (alpha) channel is dropped.
    """
    arr = _image(rgb, "normal map", (3, 4))[..., :3]
    if arr.dtype == np.uint8:
        return arr.astype(np.float64) / 255.0 * 2.0 - 1.0
    if arr.dtype == np.uint16:
        return arr.astype(np.float64) / 65535.0 * 2.0 - 1.0
    if np.issubdtype(arr.dtype, np.integer):
        raise ParameterError(f"integer normal maps must be uint8 or uint16, got {arr.dtype}")
    return arr.astype(np.float64)


def encode_normals(normals) -> np.ndarray:
    """(H, W, 3) normals in [-1, 1] -> uint8 RGB (normalised first, rounded to nearest)."""
    n = _unit(_image(normals, "normals", (3,)).astype(np.float64))
    return np.clip(np.rint((n + 1.0) * 0.5 * 255.0), 0, 255).astype(np.uint8)


def tangent_to_derivative(normal_map_rgb, nz_min: float = NZ_MIN) -> np.ndarray:
    """Tangent-space normal map -> (H, W, 2) float32 derivative map ``(-nx/nz, -ny/nz)``.

    The input is decoded (:func:`decode_normals`) and normalised; ``nz`` is
    clamped to ``>= nz_min`` (see the module docstring), zero texels are flat.
    """
    if not 0.0 < _real(nz_min, "nz_min") <= 1.0:
        raise ParameterError(f"nz_min must be in (0, 1], got {nz_min}")
    n = _unit(decode_normals(normal_map_rgb))
    nz = np.maximum(n[..., 2], nz_min)
    return np.stack([-n[..., 0] / nz, -n[..., 1] / nz], axis=-1).astype(np.float32)


def encode_derivatives(d) -> np.ndarray:
    """(H, W, 2) slopes (:func:`tangent_to_derivative`) -> (H, W, 4) uint8 RGBA derivative texture:
    ``rg = clip(d, ±DERIVATIVE_RANGE) / (2·DERIVATIVE_RANGE) + 0.5`` rounded to nearest, b 0, a 255 —
    what the shader decodes (a raw slope given as a texture clamps to [0, 1]: found in review)."""
    arr = _image(d, "derivative map", (2,)).astype(np.float64)
    if not np.isfinite(arr).all():
        raise ParameterError("derivative map: slopes must be finite")
    rg = np.clip(arr, -DERIVATIVE_RANGE, DERIVATIVE_RANGE) / (2.0 * DERIVATIVE_RANGE) + 0.5
    out = np.zeros(arr.shape[:2] + (4,), np.uint8)
    out[..., :2] = np.clip(np.rint(rg * 255.0), 0, 255)
    out[..., 3] = 255
    return out


def derivative_to_tangent(d) -> np.ndarray:
    """(H, W, 2) derivative map -> (H, W, 3) float32 unit normals ``normalize(-dx, -dy, 1)``."""
    arr = _image(d, "derivative map", (2,)).astype(np.float64)
    # divide by max(1, |d|) first so huge slopes cannot overflow the squared length
    scale = np.maximum(1.0, np.abs(arr).max(axis=-1, keepdims=True))
    v = np.concatenate([-arr / scale, 1.0 / scale], axis=-1)
    return _unit(v).astype(np.float32)


def height_to_normals(height, scale: float = 1.0, *, wrap: bool = False) -> np.ndarray:
    """(H, W) height map -> (H, W, 3) float32 unit tangent-space normals.

    Central differences in texel units, ``h_x = (h[r, c+1] - h[r, c-1]) / 2`` and
    ``h_y = (h[r-1, c] - h[r+1, c]) / 2`` (+Y is up, toward row 0), times
    ``scale`` (height units -> texels); the normal is ``normalize(-h_x, -h_y, 1)``.
    Borders use second-order one-sided differences, or wrap around when ``wrap``
    (tiling maps).
    """
    h = np.asarray(height)
    if h.ndim != 2 or min(h.shape) < 1:
        raise ParameterError(f"height must have shape (H, W), got {h.shape}")
    if not (np.issubdtype(h.dtype, np.integer) or np.issubdtype(h.dtype, np.floating)):
        raise ParameterError(f"height must be numeric, got dtype {h.dtype}")
    h = h.astype(np.float64)
    if not np.isfinite(h).all():
        raise ParameterError("height contains NaN or inf")
    scale = _real(scale, "scale")
    if wrap:
        hx = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) * 0.5
        hrow = (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0)) * 0.5
    else:
        # second-order one-sided differences at the borders where there are 3+ texels
        hx = np.gradient(h, axis=1, edge_order=2 if h.shape[1] > 2 else 1) if h.shape[1] > 1 else np.zeros_like(h)
        hrow = np.gradient(h, axis=0, edge_order=2 if h.shape[0] > 2 else 1) if h.shape[0] > 1 else np.zeros_like(h)
    d = np.stack([hx * scale, -hrow * scale], axis=-1)  # (h_x, h_y) with y up
    return derivative_to_tangent(d)
