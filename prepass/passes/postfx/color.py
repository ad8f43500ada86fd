"""Colour maths done once per frame on the CPU: the white-balance gains of lib/color.wgsl's
``white_balance`` (von Kries in Bradford LMS, through the library's RGB↔XYZ).

The camera's ``white_balance_k`` names the illuminant it neutralises: a camera balanced for 3200 K
tungsten turns a 3200 K white to display white, and daylight (the renderer's white, D65) bluish.
The illuminant's chromaticity follows the Planckian locus (Krystek 1985's rational fit in CIE
1960 uv, 1000–15000 K) *shifted so that 6504 K is exactly the library's white* (the white of
lib/color.wgsl's RGB→XYZ, D65 to four digits): ``white_balance_k = 6504, tint = 0`` is the
identity. ``tint`` moves the illuminant perpendicular to the locus, +1 = 0.02 Δuv towards green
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


def illuminant_xyz(t_k: float, tint: float = 0.0) -> np.ndarray:
    """XYZ (Y = 1) of the illuminant the camera neutralises at ``t_k`` K with ``tint``."""
    uv = planck_uv(t_k) - planck_uv(NEUTRAL_K) + xyz_to_uv(library_white())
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
