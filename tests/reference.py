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


def quantize_unorm16(x, dtype=np.float64):
    """round(x · 65535) of x ∈ [0, 1] as an integer array, ties to even (WGSL round, numpy round).

    ``dtype=np.float32`` evaluates the product in float32, as the GPU does."""
    x = np.asarray(x, dtype)
    return np.round(x * dtype(65535.0)).astype(np.int64)


def oct_encode_u16(n, dtype=np.float64):
    """The 16-bit octahedral code: each component e ∈ [−1, 1] of oct_encode(n) → round((e + 1)/2 · 65535).

    With ``dtype=np.float32`` the argument is taken as an already computed float32 oct_encode
    result (…, 2) and quantized in float32 arithmetic: e·0.5 + 0.5 (both steps exact or correctly
    rounded), then × 65535, then round — the GPU's operations one by one."""
    if dtype == np.float32:
        e = np.clip(np.asarray(n, np.float32), np.float32(-1.0), np.float32(1.0))
        return quantize_unorm16(e * np.float32(0.5) + np.float32(0.5), np.float32)
    e = np.clip(oct_encode(n), -1.0, 1.0)
    return quantize_unorm16((e + 1.0) / 2.0)


def oct_decode_u16(q):
    """oct_decode of the dequantized code q/65535 · 2 − 1 (q: integers in [0, 65535])."""
    return oct_decode(_f64(q) / 65535.0 * 2.0 - 1.0)


def angle_between(a, b):
    """Angle in radians between the rows of ``a`` and ``b`` (atan2 of |a×b| and a·b: accurate near 0)."""
    a, b = _f64(a), _f64(b)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), (a * b).sum(axis=-1))


POWER_FRACTION_BITS = 4
POWER_MAX = (2**16 - 1) / 2**POWER_FRACTION_BITS  # 4095.9375: the largest 12.4 fixed-point value


def encode_power(power):
    """Unsigned 12.4 fixed point: round(clamp(p, 0, 4095.9375) · 16), ties to even."""
    return np.round(np.clip(_f64(power), 0.0, POWER_MAX) * 2**POWER_FRACTION_BITS).astype(np.int64)


def decode_power(q):
    return _f64(q) / 2**POWER_FRACTION_BITS


def _normalize(v):
    v = _f64(v)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def height_to_normal(dhdx, dhdy):
    """Unit normal of the surface z = h(x, y): the cross product of its tangents (1, 0, h_x) × (0, 1, h_y)."""
    hx, hy = np.broadcast_arrays(_f64(dhdx), _f64(dhdy))
    tx = np.stack([np.ones_like(hx), np.zeros_like(hx), hx], axis=-1)
    ty = np.stack([np.zeros_like(hy), np.ones_like(hy), hy], axis=-1)
    return _normalize(np.cross(tx, ty))


def tangent_to_derivative(n):
    """The gradient (h_x, h_y) of the height field whose normal is n: the plane n·x = 0 is
    z = −(n_x x + n_y y)/n_z, so (−n_x/n_z, −n_y/n_z); n_z clamped to ≥ 1e-4."""
    n = _f64(n)
    return -n[..., :2] / np.maximum(n[..., 2:3], 1e-4)


def derivative_to_tangent(d):
    """The unit normal of the height field with gradient d (inverse of tangent_to_derivative for n_z > 0)."""
    d = _f64(d)
    return height_to_normal(d[..., 0], d[..., 1])


def perturb_normal_tangent(n, t, sign, sample, scale):
    """Tangent-space normal mapping: the sample's [0, 1]³ → [−1, 1]³ vector, xy × scale, expressed in
    the frame (T, B, N) with T = t Gram-Schmidt-orthogonalised against n, B = sign · N × T; then
    normalised. Returns n where the frame or the mapped vector degenerates (the tangent's part
    orthogonal to n is ≤ 1e-4·|t| or < 1e-12, or |m| ≤ 1e-12)."""
    n, t, sample = _f64(n), _f64(t), _f64(sample)
    ts = sample * 2.0 - 1.0
    ts[..., :2] *= _f64(scale)[..., None]
    tt = t - n * (n * t).sum(axis=-1, keepdims=True)
    tl = np.linalg.norm(tt, axis=-1, keepdims=True)
    degenerate = (tl <= 1e-4 * np.linalg.norm(t, axis=-1, keepdims=True)) | (tl < 1e-12)
    tn = tt / np.where(degenerate, 1.0, tl)
    b = np.cross(n, tn) * _f64(sign)[..., None]
    m = tn * ts[..., 0:1] + b * ts[..., 1:2] + n * ts[..., 2:3]
    ml = np.linalg.norm(m, axis=-1, keepdims=True)
    ok = ~degenerate & (ml > 1e-12)
    return np.where(ok, m / np.where(ml > 0, ml, 1.0), n)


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


# -- lights (lib/lights.wgsl) ---------------------------------------------------
# A light as the record of prepass/frame/uniforms.py:pack_lights describes it, view space,
# intensity·colour (·exposure) already multiplied in: ``e0`` is the illuminance at normal
# incidence for a directional light, the intensity for point and spot lights. ``direction``
# is the (unit) direction the light travels. Each returns (l, e): the unit direction towards
# the light and the illuminance arriving at normal incidence.
def incident_directional(direction, e0):
    direction, e0 = np.broadcast_arrays(_f64(direction), _f64(e0))
    return -direction, e0.copy()


def _towards(position, p):
    """(unit direction from p to the light, distance); the zero vector where p is the light."""
    to_light = _f64(position) - _f64(p)
    d = np.linalg.norm(to_light, axis=-1)
    return to_light / np.maximum(d, 1e-20)[..., None], d


def incident_point(position, light_range, e0, p):
    l, d = _towards(position, p)
    return l, _f64(e0) * attenuation_point(d, light_range)[..., None]


def incident_spot(position, direction, light_range, cos_inner, cos_outer, e0, p):
    """Point attenuation × smoothstep(cos outer, cos inner, cos of the angle between the axis and −l)."""
    l, d = _towards(position, p)
    cos_angle = (-l * _f64(direction)).sum(axis=-1)
    return l, _f64(e0) * attenuation_spot(d, light_range, cos_angle, cos_inner, cos_outer)[..., None]


# -- materials (lib/material.wgsl) ----------------------------------------------
def pbr_power(roughness):
    """Blinn-Phong exponent matching GGX of α = roughness²: 2/α² − 2, clamped to [1, 2048]
    (α² floored at 1e-8)."""
    alpha = _f64(roughness) ** 2
    return np.clip(2.0 / np.maximum(alpha * alpha, 1e-8) - 2.0, 1.0, 2048.0)


def shading_inputs(albedo, specular, params, emissive, base_tex, mr_tex, occ_tex, emissive_tex):
    """The material row (albedo, specular, params = (model, roughness, normal scale, occlusion
    strength), emissive, each (…, 4)) and its texture samples → dict of albedo, specular, power
    (in 1/16 steps: the G-buffer's fixed point), occlusion, emissive. Model 1 (pbr, glTF metallic-roughness): metallic = albedo.a · mr.b,
    roughness = params.y · mr.g (both clamped to [0, 1]), albedo = base·(1 − metallic),
    specular = 0.04·(1 − metallic) + base·metallic; model 0 (blinn): the row as it is."""
    albedo, specular, params, emissive = (_f64(a) for a in (albedo, specular, params, emissive))
    base_tex, mr_tex, occ_tex, emissive_tex = (_f64(a) for a in (base_tex, mr_tex, occ_tex, emissive_tex))
    base = albedo[..., :3] * base_tex[..., :3]
    pbr = (params[..., 0] == 1.0)[..., None]
    metallic = np.clip(albedo[..., 3] * mr_tex[..., 2], 0.0, 1.0)[..., None]
    roughness = np.clip(params[..., 1] * mr_tex[..., 1], 0.0, 1.0)
    strength = params[..., 3]
    return {
        "albedo": np.where(pbr, base * (1.0 - metallic), base),
        "specular": np.where(pbr, 0.04 * (1.0 - metallic) + base * metallic, specular[..., :3]),
        # the G-buffer's 12.4 fixed point, for every renderer (lib/material.wgsl)
        "power": decode_power(encode_power(np.where(pbr[..., 0], pbr_power(roughness), specular[..., 3]))),
        "occlusion": (1.0 - strength) + occ_tex[..., 0] * strength,
        "emissive": emissive[..., :3] * emissive_tex[..., :3],
    }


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
