"""Supershapes (prepass.geometry.supershape): the superformula matches its scalar
definition, the mesh is the spherical product it claims to be (closed once its
seam and pole copies are identified, with the UV sphere's texture layout), and no
parameter -- however extreme -- lets NaN/inf, inward faces or bad frames through."""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from prepass.errors import ParameterError
from prepass.geometry import PRESETS, superformula, supershape, supershape_preset

SPHERE = (0, 1, 1, 1, 1, 1)
ATTRS = ("positions", "normals", "uvs", "tangents")


# ------------------------------------------------------------------ helpers
def ref_superformula(phi, m, a, b, n1, n2, n3):
    t = m * phi / 4.0
    return (abs(math.cos(t) / a) ** n2 + abs(math.sin(t) / b) ** n3) ** (-1.0 / n1)


def signed_volume(mesh) -> float:
    p = mesh.positions.astype(np.float64)
    t = mesh.indices.reshape(-1, 3).astype(np.int64)
    return float(np.einsum("ij,ij->i", p[t[:, 0]], np.cross(p[t[:, 1]], p[t[:, 2]])).sum() / 6.0)


def assert_finite(mesh):
    for attr in ATTRS:
        assert np.isfinite(getattr(mesh, attr)).all(), f"{mesh.name}: {attr} has NaN/inf"


def assert_frames(mesh, tol=1e-4):
    n = mesh.normals.astype(np.float64)
    t = mesh.tangents.astype(np.float64)
    assert np.abs(np.linalg.norm(n, axis=1) - 1).max() < tol, "normals not unit"
    assert np.abs(np.linalg.norm(t[:, :3], axis=1) - 1).max() < tol, "tangents not unit"
    assert np.abs((n * t[:, :3]).sum(axis=1)).max() < tol, "tangents not orthogonal to normals"
    assert set(np.unique(t[:, 3]).tolist()) <= {-1.0, 1.0}, "handedness not ±1"


def ring_vertex(i, j, nu):
    """Index of ring j (1 .. v-1), column i (0 .. u, u the seam's copy of 0); the first
    and last u vertices are the poles' copies."""
    return nu + (j - 1) * (nu + 1) + i


def rings(mesh, attr, nu, nv):
    """(v - 1, u + 1, k) grid of a per-vertex attribute on the rings."""
    a = getattr(mesh, attr)
    return a[nu:-nu].reshape(nv - 1, nu + 1, -1)


# ------------------------------------------------------------------ superformula
def test_superformula_matches_scalar_reference():
    rng = np.random.default_rng(1234)
    phi = rng.uniform(-math.pi, math.pi, 40)
    for _ in range(25):
        m = rng.uniform(0, 20)
        a, b = rng.uniform(0.3, 3, 2) * rng.choice([-1, 1], 2)
        n1 = rng.uniform(0.2, 5) * rng.choice([-1, 1])
        n2, n3 = rng.uniform(0.2, 10, 2)
        got = superformula(phi, m, a, b, n1, n2, n3)
        want = np.array([ref_superformula(p, m, a, b, n1, n2, n3) for p in phi])
        np.testing.assert_allclose(got, want, rtol=1e-9)


def test_superformula_shape_and_scalar():
    assert superformula(np.zeros((3, 4)), *SPHERE).shape == (3, 4)
    assert float(superformula(0.3, 4, 1, 1, 2, 2, 2)) == pytest.approx(1.0)


def test_superformula_is_exact_where_pow_underflows():
    # m=4, a=b=1, n1=n2=n3=N at phi=pi/4: r = (2 * 2^(-N/2))^(-1/N) = sqrt(2) * 2^(-1/N);
    # the direct formula underflows the sum to 0 (r = inf) for N = 1e4.
    n = 1e4
    r = superformula(math.pi / 4, 4, 1, 1, n, n, n)
    assert float(r) == pytest.approx(math.sqrt(2) * 2 ** (-1 / n), rel=1e-12)


def test_superformula_limits_are_zero_or_inf_never_nan():
    phi = np.linspace(-math.pi, math.pi, 101)
    for params in [(4, 1e-6, 1e-6, 1, 1e3, 1e3), (4, 1e6, 1e6, 1e-3, 1, 1), (3, 1, 1, 1, -2, -2), (0, 1, 1, 1, 0, 0)]:
        r = superformula(phi, *params)
        assert not np.isnan(r).any(), params
        assert (r >= 0).all(), params


# ------------------------------------------------------------------ geometry
def test_m0_is_unit_sphere():
    mesh = supershape(SPHERE, SPHERE)
    p = mesh.positions.astype(np.float64)
    assert np.abs(np.linalg.norm(p, axis=1) - 1).max() < 1e-6
    assert np.abs(mesh.normals - p).max() < 1e-3
    assert mesh.vertex_count == 65 * 31 + 2 * 64 and mesh.triangle_count == 2 * 64 * 31
    assert signed_volume(mesh) > 0


def test_positions_match_scalar_spherical_product():
    r1, r2 = (5, 1, 1.3, 2, 7, 5), (3, 0.8, 1, 1.5, 2, 3)
    nu, nv = 12, 6
    mesh = supershape(r1, r2, segments=(nu, nv))
    for i, j in [(0, 1), (3, 2), (7, 3), (11, 5), (5, 4)]:
        th = -math.pi + 2 * math.pi * i / nu
        ph = -math.pi / 2 + math.pi * j / nv
        a, b = ref_superformula(th, *r1), ref_superformula(ph, *r2)
        x, y, z = a * math.cos(th) * b * math.cos(ph), a * math.sin(th) * b * math.cos(ph), b * math.sin(ph)
        np.testing.assert_allclose(mesh.positions[ring_vertex(i, j, nu)], (x, z, -y), rtol=1e-6, atol=1e-6)
    # poles: formula (0, 0, ±r2(±pi/2)) -> mesh (0, ±r2, 0)
    np.testing.assert_allclose(mesh.positions[0], (0, -ref_superformula(-math.pi / 2, *r2), 0), atol=1e-6)
    np.testing.assert_allclose(mesh.positions[-1], (0, ref_superformula(math.pi / 2, *r2), 0), atol=1e-6)


def test_r2_defaults_to_r1():
    r1 = (6, 1, 1, 3, 7, 8)
    np.testing.assert_array_equal(supershape(r1).positions, supershape(r1, r1).positions)


def test_uvs():
    nu, nv = 16, 8
    mesh = supershape((4, 1, 1, 2.5, 2.5, 2.5), segments=(nu, nv))
    uv = mesh.uvs
    assert uv.min() >= 0 and uv.max() <= 1
    # the lower pole's copies: the image's bottom row, each at the middle of its column
    np.testing.assert_allclose(uv[:nu], np.stack([(np.arange(nu) + 0.5) / nu, np.ones(nu)], 1))
    np.testing.assert_allclose(uv[-nu:], np.stack([(np.arange(nu) + 0.5) / nu, np.zeros(nu)], 1))
    for i, j in [(0, 1), (5, 3), (15, 7), (16, 4)]:  # column 16 is the seam's copy at u = 1
        np.testing.assert_allclose(uv[ring_vertex(i, j, nu)], (i / nu, 1 - j / nv), atol=1e-7)


def test_texture_wraps_without_a_mirrored_column():
    # found in review: with the seam welded, the last column of triangles had interpolated
    # u from 15/16 back to 0, squeezing the whole texture, mirrored, into it
    nu, nv = 16, 8
    mesh = supershape_preset("star", segments=(nu, nv))
    u = mesh.uvs[mesh.indices.reshape(-1, 3), 0]
    assert np.ptp(u, axis=1).max() <= 1 / nu + 1e-7


def test_sphere_preset_is_the_uv_sphere():
    # the same parametrisation and layout: m = 0 gives uv_sphere's mesh to rounding
    from prepass.geometry import uv_sphere

    a, b = supershape(SPHERE, segments=(16, 8)), uv_sphere(1.0, (16, 8))
    np.testing.assert_array_equal(a.indices, b.indices)
    for attr in ATTRS:
        np.testing.assert_allclose(getattr(a, attr), getattr(b, attr), atol=1e-6, err_msg=attr)


# ------------------------------------------------------------------ closed surface
def welded_triangles(mesh):
    """The triangles with every vertex replaced by the first vertex at its position."""
    _, first, inverse = np.unique(mesh.positions, axis=0, return_index=True, return_inverse=True)
    return first[inverse.reshape(-1)][mesh.indices.reshape(-1, 3).astype(np.int64)]


@pytest.mark.parametrize("name", ["sphere", "rounded_cube", "pillow", "star", "gem"])
def test_closed_and_copies_identical(name):
    nu, nv = 24, 12
    mesh = supershape_preset(name, segments=(nu, nv))
    # the seam column and the pole copies repeat their original bit for bit
    for attr in ("positions", "normals", "tangents"):
        g = rings(mesh, attr, nu, nv)
        np.testing.assert_array_equal(g[:, nu], g[:, 0], err_msg=attr)
    for attr in ("positions", "normals"):
        a = getattr(mesh, attr)
        assert (a[:nu] == a[0]).all() and (a[-nu:] == a[-1]).all(), attr
    # and nothing else shares a place: (u - 1)(v - 1) + 2 distinct positions
    assert len(np.unique(mesh.positions, axis=0)) == nu * (nv - 1) + 2
    assert len(np.unique(np.round(mesh.positions, 5), axis=0)) == nu * (nv - 1) + 2
    # closed 2-manifold once copies are identified: every edge used by exactly two
    # triangles, each directed edge once (consistently oriented)
    t = welded_triangles(mesh)
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    _, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    assert (counts == 2).all()
    assert len(np.unique(directed, axis=0)) == len(directed)


def test_seam_and_pole_normals_are_the_analytic_sphere_normal():
    nu, nv = 32, 16
    mesh = supershape(SPHERE, segments=(nu, nv))
    seam = [ring_vertex(c, j, nu) for j in range(1, nv) for c in (0, nu)]
    for v in seam + [0, mesh.vertex_count - 1]:
        p = mesh.positions[v] / np.linalg.norm(mesh.positions[v])
        np.testing.assert_allclose(mesh.normals[v], p, atol=1e-6)
    np.testing.assert_allclose(mesh.normals[:nu], np.broadcast_to((0, -1, 0), (nu, 3)), atol=1e-6)
    np.testing.assert_allclose(mesh.normals[-nu:], np.broadcast_to((0, 1, 0), (nu, 3)), atol=1e-6)


def test_normals_continuous_across_seam_for_non_spherical_profile():
    # r1 = 1 (m = 0) makes the shape rotationally symmetric about +Y, so every
    # column of a ring -- the seam column and its copy included -- must carry the same
    # normal up to that rotation: same y, horizontal part along the radius.
    nu, nv = 20, 10
    mesh = supershape(SPHERE, (4, 1, 0.5, 2.5, 3, 3), segments=(nu, nv))
    n = rings(mesh, "normals", nu, nv).astype(np.float64)
    p = rings(mesh, "positions", nu, nv).astype(np.float64)
    assert np.ptp(n[..., 1], axis=1).max() < 1e-6
    horiz_n, horiz_p = n[..., [0, 2]], p[..., [0, 2]]
    cross = horiz_n[..., 0] * horiz_p[..., 1] - horiz_n[..., 1] * horiz_p[..., 0]
    assert np.abs(cross).max() < 1e-6
    # the profile has a dimple at the poles, so only the full normal is outward
    assert ((n * p).sum(-1) > 0).all()
    # and the horizontal part's sign is the same all around each ring
    side = np.sign((horiz_n * horiz_p).sum(-1))
    assert (side == side[:, :1]).all()


# ------------------------------------------------------------------ winding & frames
def test_faces_point_outward_on_sphere():
    mesh = supershape(SPHERE, segments=(16, 8))
    p = mesh.positions.astype(np.float64)
    t = mesh.indices.reshape(-1, 3).astype(np.int64)
    face_n = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    centroid = p[t].mean(axis=1) - p.mean(axis=0)
    assert ((face_n * centroid).sum(axis=1) > 0).all()


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets(name):
    mesh = supershape_preset(name)
    assert mesh.name == name
    assert_finite(mesh)
    assert_frames(mesh)
    assert signed_volume(mesh) > 0
    # vertex normals agree with the faces around them (winding matches normals)
    p = mesh.positions.astype(np.float64)
    t = mesh.indices.reshape(-1, 3).astype(np.int64)
    face_n = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    vn = mesh.normals[t].astype(np.float64).mean(axis=1)
    big = np.linalg.norm(face_n, axis=1) > 1e-9
    assert ((face_n * vn).sum(axis=1)[big] > 0).mean() > 0.97


def test_at_least_six_presets():
    assert len(PRESETS) >= 6
    for r1, r2 in PRESETS.values():
        assert len(r1) == 6 and len(r2) == 6


def test_sphere_tangents_follow_theta():
    nu, nv = 16, 8
    mesh = supershape(SPHERE, segments=(nu, nv))
    for i, j in [(0, 1), (4, 4), (11, 6), (16, 3)]:
        th = -math.pi + 2 * math.pi * i / nu
        t = mesh.tangents[ring_vertex(i, j, nu)]
        np.testing.assert_allclose(t[:3], (-math.sin(th), 0, -math.cos(th)), atol=1e-6)
        assert t[3] == 1.0  # the bitangent up: towards decreasing texture v


EXTREME_M = [0, 3, 7.5, 100]
EXTREME_N = [1e-3, 1, 1e3, -2]
EXTREME_AB = [1e-6, 1e6]


def test_extreme_parameters_never_produce_nan_or_inf():
    for m, n1, n2, n3, a, b in itertools.product(
        EXTREME_M, EXTREME_N, [1e-3, 1e3], [1e-3, 1e3], EXTREME_AB, EXTREME_AB
    ):
        params = (m, a, b, n1, n2, n3)
        for r2 in (None, SPHERE, (4, b, a, n1, n3, n2)):
            mesh = supershape(params, r2, segments=(12, 6))
            assert_finite(mesh)
            assert_frames(mesh)
            mesh.validate_finite()


@pytest.mark.parametrize(
    "params",
    [(100, 1, 1, 1e3, 1e3, 1e3), (4, 1e-6, 1, 1e-3, 1e-3, 1e-3), (4, 1e6, 1e6, 1e-3, 1, 1), (0, 1e6, 1e6, 1e-3, 1, 1)],
)
def test_extreme_parameters_default_resolution(params):
    mesh = supershape(params)
    assert_finite(mesh)
    assert_frames(mesh)
    assert np.isfinite(mesh.bounding_sphere[1])


# ------------------------------------------------------------------ bad parameters
@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(r1=(4, 0, 1, 1, 1, 1)), "r1.a"),
        (dict(r1=(4, 1, 0, 1, 1, 1)), "r1.b"),
        (dict(r1=(4, 1, 1, 0, 1, 1)), "r1.n1"),
        (dict(r1=(float("nan"), 1, 1, 1, 1, 1)), "r1.m"),
        (dict(r1=(4, 1, 1, 1, float("inf"), 1)), "r1.n2"),
        (dict(r1=(4, 1, 1, 1, 1, -float("inf"))), "r1.n3"),
        (dict(r1=(4, "x", 1, 1, 1, 1)), "r1.a"),
        (dict(r1=SPHERE, r2=(4, 1, 0, 1, 1, 1)), "r2.b"),
        (dict(r1=SPHERE, r2=(4, 1, 1, 0.0, 1, 1)), "r2.n1"),
        (dict(r1=(4, 1, 1, 1, 1)), "r1"),
        (dict(r1=(4, 1, 1, 1, 1, 1, 1)), "r1"),
        (dict(r1=SPHERE, r2=(1, 2)), "r2"),
        (dict(r1=5), "r1"),
        (dict(r1=SPHERE, segments=(2, 8)), "segments u"),
        (dict(r1=SPHERE, segments=(8, 1)), "segments v"),
        (dict(r1=SPHERE, segments=(8,)), "segments"),
        (dict(r1=SPHERE, segments=(8.0, 4)), "segments"),
        (dict(r1=SPHERE, segments=8), "segments"),
    ],
)
def test_bad_parameters_raise(kwargs, name):
    with pytest.raises(ParameterError) as info:
        supershape(**kwargs)
    assert name in str(info.value)


@pytest.mark.parametrize("index, name", [(1, "a"), (2, "b"), (3, "n1")])
def test_superformula_bad_parameters(index, name):
    params = [4, 1, 1, 1, 1, 1]
    params[index] = 0
    with pytest.raises(ParameterError, match=rf"\b{name}\b"):
        superformula(0.5, *params)
    params[index] = float("nan")
    with pytest.raises(ParameterError, match=rf"\b{name}\b"):
        superformula(0.5, *params)


def test_unknown_preset_lists_valid_names():
    with pytest.raises(ParameterError) as info:
        supershape_preset("teapot")
    msg = str(info.value)
    assert "teapot" in msg and "name" in msg
    for valid in PRESETS:
        assert valid in msg
