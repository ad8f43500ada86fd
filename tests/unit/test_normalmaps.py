"""Normal-map utilities (prepass.assets.normalmaps) against scalar and analytic references:
a sphere cap height field (whose normals and gradient are known in closed form), per-texel
Python loops, and the round trips tangent -> derivative -> tangent."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from prepass.assets.normalmaps import (
    NZ_MIN,
    decode_normals,
    derivative_to_tangent,
    encode_normals,
    height_to_normals,
    tangent_to_derivative,
)
from prepass.errors import ParameterError

R = 40.0  # sphere radius in texels
N = 33  # map size; the cap covers |x|, |y| <= 16 < R


def _grid():
    """Texel centres: x to the right (columns), y up (toward row 0), origin at the centre."""
    c = np.arange(N) - (N - 1) / 2
    x = np.tile(c, (N, 1))
    y = -np.tile(c[:, None], (1, N))
    return x, y


def _cap():
    x, y = _grid()
    h = np.sqrt(R * R - x * x - y * y)
    normals = np.stack([x, y, h], axis=-1) / R  # analytic unit normals of the sphere
    grad = np.stack([-x / h, -y / h], axis=-1)  # (h_x, h_y)
    return h, normals, grad


def _scalar_derivative(n):
    """Per-texel reference of tangent_to_derivative on float normals."""
    out = np.zeros(n.shape[:2] + (2,))
    for r in range(n.shape[0]):
        for c in range(n.shape[1]):
            v = n[r, c]
            length = math.sqrt(sum(t * t for t in v))
            if length <= 1e-12:
                continue
            nx, ny, nz = (t / length for t in v)
            nz = max(nz, NZ_MIN)
            out[r, c] = (-nx / nz, -ny / nz)
    return out


def test_derivative_of_the_sphere_cap_is_its_gradient():
    _, normals, grad = _cap()
    d = tangent_to_derivative(normals)
    assert d.shape == (N, N, 2) and d.dtype == np.float32
    np.testing.assert_allclose(d, grad, atol=1e-5)
    np.testing.assert_allclose(d, _scalar_derivative(normals), atol=1e-5)


def test_derivative_to_tangent_rebuilds_the_sphere_normals():
    _, normals, grad = _cap()
    n = derivative_to_tangent(grad)
    assert n.shape == (N, N, 3) and n.dtype == np.float32
    np.testing.assert_allclose(n, normals, atol=1e-6)
    for r, c in ((0, 0), (5, 20), (N - 1, N - 1)):  # scalar formula normalize(-dx, -dy, 1)
        v = np.array([-grad[r, c, 0], -grad[r, c, 1], 1.0])
        np.testing.assert_allclose(n[r, c], v / np.linalg.norm(v), atol=1e-6)


def test_height_to_normals_matches_the_analytic_sphere():
    h, normals, _ = _cap()
    n = height_to_normals(h)
    # central differences are second order: the error is far below a texel-level effect
    inner = (slice(1, -1), slice(1, -1))
    np.testing.assert_allclose(n[inner], normals[inner], atol=2e-4)
    np.testing.assert_allclose(n, normals, atol=1e-3)  # second-order one-sided at the border
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-6)
    # scale: heights twice as tall == a sphere cap with doubled slopes
    n2 = height_to_normals(h, scale=2.0)
    ref = derivative_to_tangent(2.0 * tangent_to_derivative(height_to_normals(h)))
    np.testing.assert_allclose(n2, ref, atol=1e-5)


def test_height_to_normals_scalar_reference_and_wrap():
    rng = np.random.default_rng(3)
    h = rng.random((6, 7))
    n = height_to_normals(h, scale=3.0, wrap=True)
    for r in range(6):
        for c in range(7):
            hx = (h[r, (c + 1) % 7] - h[r, (c - 1) % 7]) / 2 * 3.0
            hy = (h[(r - 1) % 6, c] - h[(r + 1) % 6, c]) / 2 * 3.0  # +y is up: toward row 0
            v = np.array([-hx, -hy, 1.0])
            np.testing.assert_allclose(n[r, c], v / np.linalg.norm(v), atol=1e-6)
    # a ramp rising to the right tilts normals to the left (-x); rising upward tilts them down (-y)
    ramp = np.tile(np.arange(5.0), (5, 1))
    assert (height_to_normals(ramp)[..., 0] < 0).all()
    up = np.tile(np.arange(5.0)[::-1, None], (1, 5))
    assert (height_to_normals(up)[..., 1] < 0).all()
    assert height_to_normals(np.zeros((1, 1))).tolist() == [[[0.0, 0.0, 1.0]]]


def test_round_trip_through_8_bit_maps():
    _, normals, _ = _cap()
    rgb = encode_normals(normals)
    assert rgb.dtype == np.uint8
    back = decode_normals(rgb)
    np.testing.assert_allclose(back, normals, atol=1 / 255 + 1e-9)
    n = derivative_to_tangent(tangent_to_derivative(rgb))
    unit = back / np.linalg.norm(back, axis=-1, keepdims=True)
    np.testing.assert_allclose(n, unit, atol=1e-5)
    rgba = np.concatenate([rgb, np.full((N, N, 1), 7, np.uint8)], axis=-1)  # alpha is ignored
    np.testing.assert_array_equal(tangent_to_derivative(rgba), tangent_to_derivative(rgb))
    flat = np.full((2, 2, 3), (128, 128, 255), np.uint8)
    np.testing.assert_allclose(tangent_to_derivative(flat), 0.0, atol=0.01)


def test_clamp_near_and_below_the_horizon():
    grazing = np.array([[[1.0, 0.0, 0.0], [0.0, -1.0, 0.001], [0.6, 0.0, -0.8], [0.0, 0.0, 0.0]]])
    d = tangent_to_derivative(grazing)
    assert np.isfinite(d).all()
    limit = math.sqrt(1 - NZ_MIN**2) / NZ_MIN
    assert np.abs(d).max() <= 1 / NZ_MIN + 1e-6
    np.testing.assert_allclose(d[0, 0], (-1 / NZ_MIN, 0.0), rtol=1e-6)  # nz = 0 -> NZ_MIN
    np.testing.assert_allclose(d[0, 2], (-0.6 / NZ_MIN, 0.0), rtol=1e-6)  # below the surface -> NZ_MIN
    np.testing.assert_array_equal(d[0, 3], (0.0, 0.0))  # zero texel -> flat
    assert limit < 1 / NZ_MIN
    n = derivative_to_tangent(np.array([[[1e30, -1e30], [0.0, 0.0]]]))
    assert np.isfinite(n).all()
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-6)
    np.testing.assert_allclose(n[0, 1], (0, 0, 1))


def test_bad_arguments():
    with pytest.raises(ParameterError):
        tangent_to_derivative(np.zeros((4, 4)))
    with pytest.raises(ParameterError):
        tangent_to_derivative(np.full((1, 1, 3), np.nan))
    with pytest.raises(ParameterError):
        tangent_to_derivative(np.zeros((1, 1, 3)), nz_min=0.0)
    with pytest.raises(ParameterError):
        derivative_to_tangent(np.zeros((2, 2, 3)))
    with pytest.raises(ParameterError):
        height_to_normals(np.zeros((2, 2, 2)))
    with pytest.raises(ParameterError):
        height_to_normals(np.array([[np.inf]]))
    with pytest.raises(ParameterError):
        decode_normals(np.zeros((1, 1, 3), np.int32))


@pytest.mark.parametrize("call", [
    lambda: height_to_normals(np.zeros((4, 4)), scale="2"), lambda: height_to_normals(np.zeros((4, 4)), scale=None),
    lambda: height_to_normals(np.zeros((4, 4)), scale=[1, 2]), lambda: height_to_normals(np.zeros((4, 4)), scale=np.inf),
    lambda: tangent_to_derivative(np.full((2, 2, 3), 128, np.uint8), nz_min="x"),
    lambda: tangent_to_derivative(np.full((2, 2, 3), 128, np.uint8), nz_min=None),
])
def test_scalar_parameters_are_named(call):
    """scale and nz_min must be finite numbers: a ParameterError naming them (found in review: raw
    TypeError / ValueError from numpy for strings, None and lists)."""
    with pytest.raises(ParameterError, match="scale|nz_min"):
        call()


def test_scalar_parameters_take_any_real_number():
    """0-d arrays and numpy scalars are numbers (a first check took numbers.Real only)."""
    assert height_to_normals(np.zeros((3, 3)), scale=np.array(2.0)).shape == (3, 3, 3)
    assert tangent_to_derivative(np.full((2, 2, 3), 128, np.uint8), nz_min=np.float32(0.1)).shape == (2, 2, 2)
