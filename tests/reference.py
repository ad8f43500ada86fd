"""Independent float64 numpy references for the WGSL library (prepass/shaders/lib/*.wgsl).

Written from the formulas (the comments of the WGSL files, the papers they cite), not by
translating the WGSL line by line; the tests hold the GPU results to these.
Every function takes arrays with the vector components on the last axis.
"""

from __future__ import annotations

import numpy as np

PI = np.pi
_f64 = lambda a: np.asarray(a, np.float64)  # noqa: E731


# -- colour ---------------------------------------------------------------------
def srgb_to_linear(c):
    """IEC 61966-2-1 decoding (applied per channel, linear segment for c ≤ 0.04045)."""
    c = _f64(c)
    with np.errstate(invalid="ignore"):
        hi = ((c + 0.055) / 1.055) ** 2.4
    return np.where(c <= 0.04045, c / 12.92, hi)


def linear_to_srgb(c):
    """IEC 61966-2-1 encoding; negative input is treated as 0."""
    c = np.maximum(_f64(c), 0.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)


REC709 = np.array([0.2126, 0.7152, 0.0722])


def luminance(c):
    return _f64(c) @ REC709


def chroma(c):
    """c / luminance(c); white (1, 1, 1) where the luminance is ≤ 1e-20."""
    c = _f64(c)
    lum = luminance(c)[..., None]
    ok = lum > 1e-20
    return np.where(ok, c / np.where(ok, lum, 1.0), 1.0)


# Row-major tables, copied from the comments of lib/color.wgsl.
RGB_TO_XYZ = np.array([[0.4125, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
XYZ_TO_RGB = np.array([[3.2410, -1.5374, -0.4986], [-0.9692, 1.8760, 0.0416], [0.0556, -0.2040, 1.0570]])
RGB_TO_XYZ_ALT = np.array([
    [0.5141364, 0.3238786, 0.16036376],
    [0.265068, 0.67023428, 0.06409157],
    [0.0241188, 0.1228178, 0.84442666],
])
XYZ_TO_RGB_ALT = np.array([[2.5651, -1.1665, -0.3986], [-1.0217, 1.9777, 0.0439], [0.0753, -0.2543, 1.1892]])


def apply_matrix(m, c):
    """Row-major ``m`` applied to colours ``c`` (…, 3)."""
    return _f64(c) @ np.asarray(m, np.float64).T


def tonemap_aces_fitted(x):
    """Narkowicz 2015, 'ACES Filmic Tone Mapping Curve': x(ax+b)/(x(cx+d)+e), clamped to [0, 1]."""
    a, b, c, d, e = 2.51, 0.03, 2.43, 0.59, 0.14
    x = np.maximum(_f64(x), 0.0)
    return np.clip((x * (a * x + b)) / (x * (c * x + d) + e), 0.0, 1.0)


# -- normals --------------------------------------------------------------------
def _sign_nonneg(v):
    """±1 with +1 for v ≥ 0 (also for −0.0, like a ``>= 0`` comparison)."""
    return np.where(_f64(v) >= 0.0, 1.0, -1.0)


def oct_encode(n):
    """Cigolle et al. 2014, 'A Survey of Efficient Representations for Independent Unit Vectors'."""
    n = _f64(n)
    p = n[..., :2] / np.abs(n).sum(axis=-1, keepdims=True)
    folded = (1.0 - np.abs(p[..., ::-1])) * _sign_nonneg(p)
    return np.where(n[..., 2:3] < 0.0, folded, p)


def oct_decode(e):
    e = _f64(e)
    z = 1.0 - np.abs(e[..., 0]) - np.abs(e[..., 1])
    xy = np.where(z[..., None] < 0.0, (1.0 - np.abs(e[..., ::-1])) * _sign_nonneg(e), e)
    n = np.concatenate([xy, z[..., None]], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def safe_normalize(v, fallback):
    v = _f64(v)
    l2 = (v * v).sum(axis=-1, keepdims=True)
    ok = l2 > 1e-24
    return np.where(ok, v / np.sqrt(np.where(ok, l2, 1.0)), _f64(fallback))


# -- view -----------------------------------------------------------------------
def clip_to_uv(clip):
    clip = _f64(clip)
    ndc = clip[..., :2] / clip[..., 3:4]
    return np.stack([(ndc[..., 0] + 1.0) / 2.0, (1.0 - ndc[..., 1]) / 2.0], axis=-1)


def view_position_from_depth(uv, depth, inv_proj):
    """Unproject screen ``uv`` (…, 2) at reverse-Z ``depth`` (…) with per-row ``inv_proj`` (…, 4, 4)."""
    uv, depth = _f64(uv), _f64(depth)
    ndc = np.stack([2.0 * uv[..., 0] - 1.0, 1.0 - 2.0 * uv[..., 1], depth, np.ones_like(depth)], axis=-1)
    p = np.einsum("...ij,...j->...i", _f64(inv_proj), ndc)
    return p[..., :3] / p[..., 3:4]


def linear_depth(depth, near):
    """Infinite reverse-Z: depth = near / −z, so −z = near / depth (depth clamped to ≥ 1e-30 as f32)."""
    return _f64(near) / np.maximum(_f64(depth), float(np.float32(1e-30)))


# -- lighting -------------------------------------------------------------------
def smoothstep(e0, e1, x):
    t = np.clip((_f64(x) - e0) / (_f64(e1) - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def attenuation_point(d, light_range):
    """clamp(1 − (d/range)⁴, 0, 1)² / max(d², 1e−4)."""
    d = _f64(d)
    window = np.clip(1.0 - (d / _f64(light_range)) ** 4, 0.0, 1.0) ** 2
    return window / np.maximum(d * d, 1e-4)


def attenuation_spot(d, light_range, cos_angle, cos_inner, cos_outer):
    return attenuation_point(d, light_range) * smoothstep(cos_outer, cos_inner, cos_angle)


def specular_lobe(n_dot_h, power):
    """max(N·H, 0)^n, 0 for N·H ≤ 0."""
    x = _f64(n_dot_h)
    pos = x > 0.0
    return np.where(pos, np.where(pos, x, 1.0) ** _f64(power), 0.0)


def blinn_phong_norm(power):
    return (_f64(power) + 8.0) / (8.0 * PI)


def _dot(a, b):
    return (_f64(a) * _f64(b)).sum(axis=-1)


def _half(l, v):
    """normalize(l + v); NaN for l = −v (only reached where N·L ≤ 0, whose result is 0 anyway)."""
    h = _f64(l) + _f64(v)
    with np.errstate(invalid="ignore"):
        return h / np.linalg.norm(h, axis=-1, keepdims=True)


def blinn_phong(n, l, v, e, albedo, specular, power):
    """E·max(N·L, 0)·(albedo/π + specular·(n+8)/(8π)·max(N·H, 0)^n); 0 where N·L ≤ 0."""
    n_dot_l = _dot(n, l)
    lobe = specular_lobe(_dot(n, _half(l, v)), power)
    brdf = _f64(albedo) / PI + _f64(specular) * (blinn_phong_norm(power) * lobe)[..., None]
    out = _f64(e) * n_dot_l[..., None] * brdf
    return np.where((n_dot_l > 0.0)[..., None], out, 0.0)


def lpp_light_term(n, l, v, e, power):
    """(E·N·L, lum(E)·N·L·(N·H)^n); 0 where N·L ≤ 0."""
    n_dot_l = _dot(n, l)
    lobe = specular_lobe(_dot(n, _half(l, v)), power)
    out = np.concatenate([_f64(e) * n_dot_l[..., None], (luminance(e) * n_dot_l * lobe)[..., None]], axis=-1)
    return np.where((n_dot_l > 0.0)[..., None], out, 0.0)


def lpp_blinn_phong(light, ambient, albedo, specular, power):
    """ambient·albedo + albedo/π·L.rgb + specular·(n+8)/(8π)·L.a·chroma(L.rgb)."""
    light = _f64(light)
    spec = _f64(specular) * (blinn_phong_norm(power) * light[..., 3])[..., None] * chroma(light[..., :3])
    return _f64(ambient) * _f64(albedo) + _f64(albedo) * light[..., :3] / PI + spec


# -- fullscreen / instance ------------------------------------------------------
FULLSCREEN_CORNERS = {0: (-1.0, -1.0), 1: (3.0, -1.0), 2: (-1.0, 3.0)}


def fullscreen_position(vertex_index, depth):
    xy = np.array([FULLSCREEN_CORNERS[int(i)] for i in np.ravel(vertex_index)])
    depth = np.ravel(_f64(depth))
    return np.column_stack([xy, depth, np.ones_like(depth)])


def transform_points(m, p):
    """Per-row 4×4 ``m`` (…, 4, 4) applied to points ``p`` (…, 3) with w = 1 → (…, 4)."""
    p = _f64(p)
    ph = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)
    return np.einsum("...ij,...j->...i", _f64(m), ph)


def transform_vectors(m, v):
    """Per-row 3×3 ``m`` (…, 3, 3) applied to vectors ``v`` (…, 3)."""
    return np.einsum("...ij,...j->...i", _f64(m), _f64(v))
