"""Colour maths done once per frame on the CPU: the white-balance gains of lib/color.wgsl's
``white_balance`` (von Kries in Bradford LMS, through the library's RGB↔XYZ).

The camera's ``white_balance_k`` names the illuminant it neutralises: a camera balanced for 3200 K
tungsten turns a 3200 K white to display white, and daylight (the renderer's white, D65) bluish.
The illuminant's chromaticity (``illuminant_uv``) is a blackbody's below 3500 K (the Planckian
locus: Krystek 1985's rational fit in CIE 1960 uv), CIE daylight's from 4500 K (the D series, on
which D65 is 6504 K), blended between, and shifted by the few 10⁻⁵ that make 6504 K exactly the
library's white (the white of lib/color.wgsl's RGB→XYZ, D65 to four digits):
``white_balance_k = 6504, tint = 0`` is the identity. ``tint`` moves the illuminant perpendicular
to the locus, +1 = 0.02 Δuv towards green
(so the picture turns magenta, as in photo editors).
"""

from __future__ import annotations

import numpy as np

#: lib/color.wgsl rgb_to_xyz, row-major
RGB_TO_XYZ = np.array([[0.4125, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
#: Bradford XYZ → LMS (Lam 1985), row-major, as in lib/color.wgsl xyz_to_lms_bradford
BRADFORD = np.array([[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]])
NEUTRAL_K = 6504.0
TINT_DUV = 0.02


def planck_uv(t_k) -> np.ndarray:
    """CIE 1960 (u, v) of a blackbody at ``t_k`` kelvin (Krystek's approximation)."""
    t = np.asarray(t_k, np.float64)
    u = (0.860117757 + 1.54118254e-4 * t + 1.28641212e-7 * t * t) / (1.0 + 8.42420235e-4 * t + 7.08145163e-7 * t * t)
    v = (0.317398726 + 4.22806245e-5 * t + 4.20481691e-8 * t * t) / (1.0 - 2.89741816e-5 * t + 1.61456053e-7 * t * t)
    return np.stack([u, v], axis=-1)


def xyz_to_uv(xyz) -> np.ndarray:
    x, y, z = np.asarray(xyz, np.float64)
    d = x + 15.0 * y + 3.0 * z
    return np.array([4.0 * x / d, 6.0 * y / d])


def uv_to_xyz(uv) -> np.ndarray:
    """XYZ with Y = 1 of CIE 1960 (u, v)."""
    u, v = uv
    d = 2.0 * u - 8.0 * v + 4.0
    x, y = 3.0 * u / d, 2.0 * v / d
    return np.array([x / y, 1.0, (1.0 - x - y) / y])


def library_white() -> np.ndarray:
    """XYZ of linear sRGB (1, 1, 1) through the library's matrix (D65)."""
    return RGB_TO_XYZ @ np.ones(3)


def daylight_uv(t_k) -> np.ndarray:
    """CIE 1960 (u, v) of the CIE daylight illuminant at ``t_k`` kelvin (the D series, CIE 15:2004's
    x_D(T) for 4000–25000 K and y_D = −3x² + 2.87x − 0.275; D65 at 6504 K)."""
    t = np.asarray(t_k, np.float64)
    x = np.where(t <= 7000.0, -4.6070e9 / t ** 3 + 2.9678e6 / t ** 2 + 0.09911e3 / t + 0.244063,
                 -2.0064e9 / t ** 3 + 1.9018e6 / t ** 2 + 0.24748e3 / t + 0.237040)
    y = -3.0 * x * x + 2.870 * x - 0.275
    return np.stack([4.0 * x / (-2.0 * x + 12.0 * y + 3.0), 6.0 * y / (-2.0 * x + 12.0 * y + 3.0)], axis=-1)


#: illuminants from here up are daylight (the D series), from DAYLIGHT_FROM[0] down blackbodies
#: (tungsten): between, the one fades into the other
DAYLIGHT_FROM = (3500.0, 4500.0)


def illuminant_uv(t_k) -> np.ndarray:
    """CIE 1960 (u, v) of the white ``white_balance_k = t_k`` names (tint 0): a blackbody below
    3500 K (tungsten, candles), CIE daylight from 4500 K (the D series lies ~0.003 Δuv above the
    Planckian locus), a smooth blend between — shifted by the few 10⁻⁵ that make 6504 K exactly the
    library's white. (A blackbody shifted by D65's offset at every temperature had left tungsten
    under a 3200 K balance 5 % red and 10 % blue of neutral: found in review.)"""
    t = np.asarray(t_k, np.float64)
    lo, hi = DAYLIGHT_FROM
    s = np.clip((t - lo) / (hi - lo), 0.0, 1.0)
    w = (s * s * (3.0 - 2.0 * s))[..., None]
    t_day = np.maximum(t, hi)
    residual = xyz_to_uv(library_white()) - daylight_uv(NEUTRAL_K)
    return planck_uv(t) + w * (daylight_uv(t_day) - planck_uv(t_day) + residual)


def illuminant_xyz(t_k: float, tint: float = 0.0) -> np.ndarray:
    """XYZ (Y = 1) of the illuminant the camera neutralises at ``t_k`` K with ``tint``."""
    uv = illuminant_uv(t_k)
    if tint:
        h = 1.0
        d = planck_uv(t_k + h) - planck_uv(t_k - h)
        n = np.array([-d[1], d[0]])
        n /= np.linalg.norm(n)
        if n[1] < 0:
            n = -n  # towards +v: green
        uv = uv + tint * TINT_DUV * n
    return uv_to_xyz(uv)


def white_balance_gain(t_k: float, tint: float = 0.0) -> np.ndarray:
    """The LMS gains (destination white / source white in Bradford LMS) for lib ``white_balance``."""
    src = BRADFORD @ illuminant_xyz(t_k, tint)
    dst = BRADFORD @ (library_white() / library_white()[1])
    return dst / src


def white_balance_matrix(t_k: float, tint: float = 0.0) -> np.ndarray:
    """The whole 3×3 linear-sRGB matrix ``white_balance`` applies (for numpy and the docs)."""
    return np.linalg.inv(RGB_TO_XYZ) @ np.linalg.inv(BRADFORD) @ np.diag(white_balance_gain(t_k, tint)) @ BRADFORD \
        @ RGB_TO_XYZ
