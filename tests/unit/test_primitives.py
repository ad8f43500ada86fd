"""Primitive meshes (prepass.geometry.primitives) and the shared normal/tangent
helpers (prepass.geometry.tangents): correct shapes, outward CCW winding, unit
orthogonal frames whose handedness matches the UVs, and ParameterErrors that
name the parameter."""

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

from prepass.errors import ParameterError
from prepass.geometry import (
    any_orthogonal,
    box,
    compute_tangents,
    compute_vertex_normals,
    cone,
    icosphere,
    plane,
    uv_sphere,
)

ATTRS = ("positions", "normals", "uvs", "tangents")

PRIMITIVES = {
    "uv_sphere": lambda: uv_sphere(2.0, (12, 6)),
    "uv_sphere_default": lambda: uv_sphere(),
    "uv_sphere_min": lambda: uv_sphere(1.0, (3, 2)),
    "icosphere0": lambda: icosphere(1.5, 0),
    "icosphere1": lambda: icosphere(1.5, 1),
    "icosphere3": lambda: icosphere(0.5, 3),
    "cone": lambda: cone(0.5, 2.0, 7),
    "cone_default": lambda: cone(),
    "box": lambda: box((1.0, 2.0, 3.0)),
    "plane": lambda: plane((2.0, 3.0)),
}
CLOSED = [k for k in PRIMITIVES if k != "plane"]


def tris(mesh):
    return mesh.indices.reshape(-1, 3).astype(np.int64)


def face_normals(mesh):
    p = mesh.positions.astype(np.float64)
    t = tris(mesh)
    return np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])


def signed_volume(mesh) -> float:
    p = mesh.positions.astype(np.float64)
    t = tris(mesh)
    return float(np.einsum("ij,ij->i", p[t[:, 0]], np.cross(p[t[:, 1]], p[t[:, 2]])).sum() / 6.0)


# ------------------------------------------------------------------ all primitives
@pytest.mark.parametrize("key", sorted(PRIMITIVES))
def test_attributes_finite_and_frames_orthonormal(key):
    mesh = PRIMITIVES[key]()
    for attr in ATTRS:
        assert np.isfinite(getattr(mesh, attr)).all(), attr
    n = mesh.normals.astype(np.float64)
    t = mesh.tangents.astype(np.float64)
    assert np.abs(np.linalg.norm(n, axis=1) - 1).max() < 1e-5
    assert np.abs(np.linalg.norm(t[:, :3], axis=1) - 1).max() < 1e-5
    assert np.abs((n * t[:, :3]).sum(axis=1)).max() < 1e-4
    assert set(np.unique(t[:, 3]).tolist()) <= {-1.0, 1.0}
    assert mesh.indices.dtype == np.uint32 and mesh.triangle_count > 0
    # every vertex is used
    assert len(np.unique(mesh.indices)) == mesh.vertex_count


@pytest.mark.parametrize("key", sorted(PRIMITIVES))
def test_winding_ccw_matches_vertex_normals(key):
    mesh = PRIMITIVES[key]()
    fn = face_normals(mesh)
    assert (np.linalg.norm(fn, axis=1) > 1e-9).all(), "degenerate triangle"
    vn = mesh.normals[tris(mesh)].astype(np.float64)  # (T, 3, 3)
    assert (np.einsum("tj,tkj->tk", fn, vn) > 0).all()


@pytest.mark.parametrize("key", CLOSED)
def test_closed_primitives_have_positive_volume(key):
    assert signed_volume(PRIMITIVES[key]()) > 0


# icosphere0 is left out: on 20 flat facets the analytic sphere tangents can be
# up to 90 degrees off a facet's own dP/du.
@pytest.mark.parametrize("key", sorted(set(PRIMITIVES) - {"icosphere0"}))
def test_tangents_follow_uv_derivatives(key):
    """Per triangle, dP/du (from positions and uvs) points along the corners' tangents, and the
    handedness is the opposite of the UV area's sign: texture v grows down the image, so an
    unmirrored layout (w = +1, the bitangent up the image) is clockwise in uv."""
    mesh = PRIMITIVES[key]()
    p = mesh.positions.astype(np.float64)
    uv = mesh.uvs.astype(np.float64)
    t = tris(mesh)
    e1, e2 = p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]
    d1, d2 = uv[t[:, 1]] - uv[t[:, 0]], uv[t[:, 2]] - uv[t[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-9
    dpdu = (d2[:, 1:2] * e1 - d1[:, 1:2] * e2) / np.where(ok, det, 1.0)[:, None]
    tan = mesh.tangents[t].astype(np.float64)  # (T, 3, 4)
    along = np.einsum("tj,tkj->tk", dpdu, tan[..., :3])
    assert (along[ok] > 0).all()
    assert (-np.sign(det[ok])[:, None] == tan[ok][..., 3]).all()


# ------------------------------------------------------------------ spheres
@pytest.mark.parametrize("make, radius", [(lambda: uv_sphere(2.0, (12, 6)), 2.0), (lambda: icosphere(1.5, 2), 1.5)])
def test_spheres_radius_and_normals(make, radius):
    mesh = make()
    p = mesh.positions.astype(np.float64)
    assert np.abs(np.linalg.norm(p, axis=1) - radius).max() < 1e-5
    np.testing.assert_allclose(mesh.normals, p / radius, atol=1e-6)
    lo, hi = mesh.aabb
    np.testing.assert_allclose(lo, -radius, atol=0.1 * radius)
    np.testing.assert_allclose(hi, radius, atol=0.1 * radius)


def test_uv_sphere_layout():
    nu, nv = 12, 6
    mesh = uv_sphere(1.0, (nu, nv))
    assert mesh.vertex_count == 2 * nu + (nv - 1) * (nu + 1)
    assert mesh.triangle_count == 2 * nu * (nv - 1)
    uv = mesh.uvs
    assert uv.min() >= 0 and uv.max() <= 1
    # seam duplicated: no triangle spans more than one column in u
    span = np.ptp(uv[tris(mesh)][..., 0], axis=1)
    assert span.max() <= 1 / nu + 1e-6
    # volume approaches the sphere's
    assert signed_volume(uv_sphere(1.0, (64, 32))) == pytest.approx(4 / 3 * math.pi, rel=0.01)


@pytest.mark.parametrize("s", [0, 1, 2, 3])
def test_icosphere_counts_and_seam(s):
    mesh = icosphere(1.0, s)
    assert mesh.triangle_count == 20 * 4**s
    # seam/pole splitting only duplicates vertices: distinct positions = 10 * 4^s + 2
    assert len(np.unique(np.round(mesh.positions, 5), axis=0)) == 10 * 4**s + 2
    uv = mesh.uvs[tris(mesh)]
    # no triangle wraps across the seam (at s = 0 the pole-side faces legitimately
    # span half a turn: their corners sit at u = 0, 0.25, 0.5)
    assert np.ptp(uv[..., 0], axis=1).max() <= (0.5 if s == 0 else 0.2)
    assert mesh.uvs[:, 1].min() >= 0 and mesh.uvs[:, 1].max() <= 1


def test_icosphere_volume_converges():
    assert signed_volume(icosphere(1.0, 4)) == pytest.approx(4 / 3 * math.pi, rel=0.01)


# ------------------------------------------------------------------ cone
def test_cone_shape():
    r, h, n = 0.5, 2.0, 7
    mesh = cone(r, h, n)
    p = mesh.positions.astype(np.float64)
    assert p[:, 1].min() == pytest.approx(0.0) and p[:, 1].max() == pytest.approx(h)
    assert np.hypot(p[:, 0], p[:, 2]).max() == pytest.approx(r, rel=1e-6)
    # cap: every y = 0 vertex with a -Y normal; side normals tilt up by atan(r / h)
    cap = mesh.normals[:, 1] < -0.99
    assert cap.sum() == n + 1 and np.allclose(p[cap, 1], 0)
    side = ~cap
    np.testing.assert_allclose(mesh.normals[side, 1], r / math.hypot(r, h), atol=1e-6)
    # inscribed polygonal pyramid volume
    area = 0.5 * n * r * r * math.sin(2 * math.pi / n)
    assert signed_volume(mesh) == pytest.approx(area * h / 3, rel=1e-5)


# ------------------------------------------------------------------ box & plane
def test_box_shape():
    size = (1.0, 2.0, 3.0)
    mesh = box(size)
    assert mesh.vertex_count == 24 and mesh.triangle_count == 12
    lo, hi = mesh.aabb
    np.testing.assert_allclose(lo, -np.array(size) / 2)
    np.testing.assert_allclose(hi, np.array(size) / 2)
    assert signed_volume(mesh) == pytest.approx(6.0)
    # flat faces: 4 vertices per face share an axis-aligned normal and lie on that face
    n = mesh.normals.reshape(6, 4, 3)
    assert (n == n[:, :1]).all()
    assert sorted(map(tuple, n[:, 0].astype(int).tolist())) == sorted(
        [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    )
    p = mesh.positions.reshape(6, 4, 3)
    offset = (p * n).sum(-1)  # signed distance along the face normal
    half = np.abs(n[:, 0]) @ (np.array(size) / 2)
    np.testing.assert_allclose(offset, np.repeat(half[:, None], 4, axis=1))
    assert sorted(map(tuple, mesh.uvs[:4].tolist())) == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_plane_shape():
    mesh = plane((2.0, 3.0))
    assert mesh.vertex_count == 4 and mesh.triangle_count == 2
    assert np.allclose(mesh.positions[:, 1], 0)
    np.testing.assert_allclose(mesh.aabb[0], (-1.0, 0.0, -1.5))
    np.testing.assert_allclose(mesh.aabb[1], (1.0, 0.0, 1.5))
    assert np.allclose(mesh.normals, (0, 1, 0))
    fn = face_normals(mesh)
    assert (fn[:, 1] > 0).all() and np.allclose(fn[:, [0, 2]], 0)
    # the image convention: texture v = 0 at the far edge (−Z: the image's top row, seen from above
    # with −Z up), growing towards +Z; the bitangent w·(N × T) points up the image (decreasing v):
    # −Z, w = +1 (glTF's frame for a standard layout)
    np.testing.assert_allclose(mesh.tangents, np.tile([1.0, 0.0, 0.0, 1.0], (4, 1)))
    far = mesh.positions[:, 2] < 0
    assert np.allclose(mesh.uvs[far, 1], 0.0) and np.allclose(mesh.uvs[~far, 1], 1.0)
    b = mesh.tangents[:, 3:] * np.cross(mesh.normals, mesh.tangents[:, :3])
    assert np.allclose(b, (0, 0, -1))


def test_default_sizes():
    assert np.allclose(box().aabb[1], 0.5)
    assert np.allclose(plane().aabb[1], (0.5, 0.0, 0.5))
    assert cone().aabb[1][1] == pytest.approx(1.0)


# ------------------------------------------------------------------ tangents module
def test_compute_vertex_normals_safe_for_degenerate_triangles():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 2], [3, 3, 3], [5, 5, 5]], dtype=np.float64)
    idx = np.array([0, 1, 2, 3, 4, 3, 0, 0, 0], dtype=np.uint32)  # one good, two degenerate; vertex 5 unused
    n = compute_vertex_normals(pos, idx)
    assert np.isfinite(n).all()
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1)
    np.testing.assert_allclose(n[1], (0, 0, 1))
    fb = np.tile([0.0, 0.0, -3.0], (6, 1))
    n2 = compute_vertex_normals(pos, idx, fallback=fb)
    np.testing.assert_allclose(n2[3:], np.tile([0.0, 0.0, -1.0], (3, 1)))
    # area weighting: a big and a small triangle sharing vertex 0
    pos = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 1], [0, 1, 0]], dtype=np.float64)
    n = compute_vertex_normals(pos, [0, 1, 2, 0, 3, 4])  # normals +Z (area 50) and -X... (area 0.5)
    expected = np.array([-0.5, 0, 50.0]) / np.linalg.norm([-0.5, 0, 50.0])
    np.testing.assert_allclose(n[0], expected, atol=1e-12)


def test_compute_vertex_normals_extreme_scales():
    for scale in (1e-30, 1e30):
        mesh = box((1, 1, 1))
        n = compute_vertex_normals(mesh.positions.astype(np.float64) * scale, mesh.indices)
        assert np.isfinite(n).all()
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1)


def test_compute_tangents_reproduces_box_frames_and_handles_degenerate_uvs():
    mesh = box((1.0, 2.0, 3.0))
    t = compute_tangents(mesh.positions, mesh.normals, mesh.uvs, mesh.indices)
    np.testing.assert_allclose(t, mesh.tangents, atol=1e-6)
    # mirrored u -> handedness flips
    uv = mesh.uvs.copy()
    uv[:, 0] = 1 - uv[:, 0]
    t = compute_tangents(mesh.positions, mesh.normals, uv, mesh.indices)
    assert (t[:, 3] == -mesh.tangents[:, 3]).all()
    # all-zero uvs: fallback tangents, still unit and orthogonal
    t = compute_tangents(mesh.positions, mesh.normals, np.zeros_like(mesh.uvs), mesh.indices)
    assert np.isfinite(t).all()
    np.testing.assert_allclose(np.linalg.norm(t[:, :3], axis=1), 1)
    assert np.abs((t[:, :3] * mesh.normals).sum(1)).max() < 1e-6


def test_computed_tangents_are_gltfs_frame():
    """A quad facing +Z with glTF's standard layout (texture v = 0 on its top row, growing down
    the screen): tangent +x and handedness +1 — the bitangent N × T = +y up the image, as
    MikkTSpace writes glTF TANGENTs, so a file's tangents and computed ones agree; mirrored in u,
    −1."""
    pos = np.array([[-1, 1, 0], [1, 1, 0], [1, -1, 0], [-1, -1, 0]], np.float64)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float64)
    nrm = np.tile([0.0, 0.0, 1.0], (4, 1))
    idx = np.array([0, 2, 1, 0, 3, 2])
    np.testing.assert_allclose(compute_tangents(pos, nrm, uv, idx), np.tile([1.0, 0, 0, 1.0], (4, 1)), atol=1e-12)
    uv[:, 0] = 1 - uv[:, 0]
    np.testing.assert_allclose(compute_tangents(pos, nrm, uv, idx), np.tile([-1.0, 0, 0, -1.0], (4, 1)), atol=1e-12)


def test_any_orthogonal():
    rng = np.random.default_rng(7)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n = np.concatenate([n, np.eye(3), -np.eye(3)])
    t = any_orthogonal(n)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1)
    assert np.abs((t * n).sum(1)).max() < 1e-12


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: compute_vertex_normals(np.zeros((3, 2)), [0, 1, 2]), "positions"),
        (lambda: compute_vertex_normals(np.zeros((3, 3)), [0, 1]), "indices"),
        (lambda: compute_vertex_normals(np.zeros((3, 3)), [0, 1, 3]), "indices"),
        (lambda: compute_vertex_normals(np.full((3, 3), np.nan), [0, 1, 2]), "positions"),
        (lambda: compute_tangents(np.zeros((3, 3)), np.zeros((2, 3)), np.zeros((3, 2)), [0, 1, 2]), "normals"),
        (lambda: compute_tangents(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), [0, 1, 2]), "uvs"),
    ],
)
def test_tangent_helpers_bad_input(call, name):
    with pytest.raises(ParameterError, match=name):
        call()


# ------------------------------------------------------------------ bad parameters
@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: uv_sphere(0), "radius"),
        (lambda: uv_sphere(-1), "radius"),
        (lambda: uv_sphere(float("nan")), "radius"),
        (lambda: uv_sphere("1"), "radius"),
        (lambda: uv_sphere(True), "radius"),
        (lambda: uv_sphere(1, (2, 8)), "segments u"),
        (lambda: uv_sphere(1, (8, 1)), "segments v"),
        (lambda: uv_sphere(1, 8), "segments"),
        (lambda: uv_sphere(1, (8.5, 4)), "segments u"),
        (lambda: icosphere(0), "radius"),
        (lambda: icosphere(1, -1), "subdivisions"),
        (lambda: icosphere(1, 1.5), "subdivisions"),
        (lambda: icosphere(1, 99), "subdivisions"),
        (lambda: cone(0), "radius"),
        (lambda: cone(1, 0), "height"),
        (lambda: cone(1, float("inf")), "height"),
        (lambda: cone(1, 1, 2), "segments"),
        (lambda: cone(1, 1, (8, 8)), "segments"),
        (lambda: box((1, 0, 1)), "size[1]"),
        (lambda: box((1, 1, -2)), "size[2]"),
        (lambda: box((1, 1)), "size"),
        (lambda: box(1), "size"),
        (lambda: plane((0, 1)), "size[0]"),
        (lambda: plane((1, 1, 1)), "size"),
    ],
)
def test_bad_parameters_raise(call, name):
    with pytest.raises(ParameterError) as info:
        call()
    assert name in str(info.value)


def test_segment_counts_beyond_any_device_are_refused():
    """A typo in a segment count is a ParameterError naming the vertex count, not an attempt to
    allocate ~100 GB (before: uv_sphere had no cap, supershape only uint32's)."""
    from prepass.geometry import supershape_preset

    for make in (lambda: uv_sphere(1.0, (70000, 60000)), lambda: supershape_preset("sphere", segments=(70000, 60000)),
                 lambda: cone(1.0, 1.0, 10 ** 9)):
        with pytest.raises(ParameterError, match="vertices; at most 16,777,216"):
            make()


def test_tangent_helpers_name_bad_arguments():
    """any_orthogonal and orthogonalize_tangents refuse malformed arrays with a ParameterError, as
    the other geometry helpers do (found in review: raw numpy reshape/broadcast errors)."""
    from prepass.errors import ParameterError
    from prepass.geometry import any_orthogonal, orthogonalize_tangents

    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    for call in (lambda: any_orthogonal([[1, 0]]), lambda: any_orthogonal("abc"),
                 lambda: orthogonalize_tangents(n, np.ones((2, 3))),
                 lambda: orthogonalize_tangents(n, np.ones((3, 3)), np.ones((2, 3))),
                 lambda: orthogonalize_tangents([[1, 0]], [[0, 1]])):
        with pytest.raises(ParameterError):
            call()
    # one (3,) vector is one row, as before the checks
    np.testing.assert_allclose(any_orthogonal((0, 0, 1)) @ (0, 0, 1), [0.0])
    assert orthogonalize_tangents((0, 0, 1), (1, 0, 0)).shape == (1, 4)
    # and one (3,) tangent serves every normal
    assert orthogonalize_tangents([[0, 0, 1], [0, 1, 0]], (1, 0, 0)).shape == (2, 4)


@pytest.mark.parametrize("make", [lambda: plane((1e20, 1e20)), lambda: uv_sphere(1e300), lambda: box((1e19, 1, 1))])
def test_sizes_past_float32_squares_are_refused_by_name(make):
    """A size whose squared lengths would leave float32 is refused where it is given (found in
    review: a 1e20 plane built, got an infinite bounding radius, and failed in the renderer's
    culling with 'radii must be finite'; uv_sphere(1e300) built inf positions)."""
    with pytest.raises(ParameterError, match="at most 1e"):
        make()
    assert plane((1e18, 1e18)).bounding_sphere[1] == pytest.approx(0.5 * 2 ** 0.5 * 1e18, rel=1e-6)  # finite


def test_zero_normals_are_refused_naming_the_mesh_and_the_vertex():
    """A zero normal drew its part of the surface as a flat disc facing the camera (the shaders'
    fallback; found in review); the glTF loader repairs them with face normals, the Python API
    names them and the function that computes them."""
    from prepass.errors import ParameterError
    from prepass.geometry import compute_vertex_normals
    from prepass.scene.mesh import Mesh

    pos = np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)], np.float32)
    idx = np.array([0, 1, 2, 2, 1, 3])
    normals = np.tile((0.0, 0.0, 1.0), (4, 1))
    normals[2:] = 0.0
    mesh = Mesh(pos, normals, np.zeros((4, 2)), np.tile((1.0, 0, 0, 1), (4, 1)), idx, name="quad")
    with pytest.raises(ParameterError, match=r"mesh 'quad': 2 normals are zero vectors \(the first at vertex 2\).*"
                                             r"compute_vertex_normals"):
        mesh.validate_finite()
    mesh.normals = compute_vertex_normals(pos, idx).astype(np.float32)
    mesh.validate_finite()
    assert np.allclose(mesh.normals, (0, 0, 1))


def test_mesh_arrays_of_the_wrong_shape_or_kind_are_refused_by_name():
    """A reshape had taken transposed (3, V) arrays (as many numbers) and scrambled the mesh, a
    cast had truncated fractional indices and wrapped −1 to 4294967295, and a string gave numpy's
    own error (found in review)."""
    from prepass.geometry import box
    from prepass.scene.mesh import Mesh

    b = box()
    args = dict(positions=b.positions, normals=b.normals, uvs=b.uvs, tangents=b.tangents, indices=b.indices)

    def make(**changes):
        return Mesh(**{**args, **changes}, name="m")

    with pytest.raises(ParameterError, match=r"mesh 'm': positions must be \(V, 3\).*\(3, 24\) \(transposed\?"):
        make(positions=b.positions.T)
    with pytest.raises(ParameterError, match=r"mesh 'm': tangents must be \(V, 4\)"):
        make(tangents=b.tangents[:, :3])
    with pytest.raises(ParameterError, match=r"mesh 'm': uvs must be a \(V, 2\) array of numbers"):
        make(uvs="abc")
    with pytest.raises(ParameterError, match=r"mesh 'm': index 0 is 0\.7, not a whole number"):
        make(indices=b.indices.astype(float) + 0.7)
    for bad in (np.r_[-1, b.indices[1:].astype(np.int64)], [-1] + b.indices[1:].tolist()):
        with pytest.raises(ParameterError, match=r"mesh 'm': index 0 is -1: indices must be ≥ 0"):
            make(indices=bad)
    # what is right is taken as before: whole floats, (T, 3) rows, lists, an empty mesh
    assert np.array_equal(make(indices=b.indices.astype(float)).indices, b.indices)
    assert np.array_equal(make(indices=b.indices.reshape(-1, 3)).indices, b.indices)
    assert make(positions=b.positions.tolist()).positions.dtype == np.float32
    assert np.array_equal(make(positions=b.positions.reshape(-1)).positions, b.positions)  # flat rows
    assert np.array_equal(make(indices=b.indices.reshape(1, -1)).indices, b.indices)
    assert np.array_equal(make(indices=b.indices.reshape(-1, 1)).indices, b.indices)
    with pytest.raises(ParameterError, match=r"positions must be \(V, 3\)"):
        make(positions=b.positions[:, None, :])
    empty = Mesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 4)), [], name="e")
    assert empty.vertex_count == 0 and empty.triangle_count == 0


def test_the_light_volumes_circumscribe_what_they_light():
    """The point lights' icosphere encloses the unit sphere — every face plane at distance ≥ 1 from
    the centre, the nearest at 1 (not beyond: wasted pixels) — and the spot lights' cone encloses
    the unit-radius circular cone: its base polygon's edges at distance ≥ 1 from the axis (a
    volume that cut the sphere had lost the light near the range, unnoticed by the image tests)."""
    from prepass.renderers.scene_data import cone_volume, sphere_volume

    tris = sphere_volume().astype(np.float64).reshape(-1, 3, 3)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = np.abs(np.einsum("ij,ij->i", n, tris[:, 0]))
    assert d.min() >= 1.0 - 1e-6 and d.min() <= 1.0 + 1e-6
    cone = cone_volume().astype(np.float64).reshape(-1, 3, 3)
    base = cone[np.all(np.abs(cone[:, :, 2] - 1.0) < 1e-6, axis=1)]  # the base's triangles (z = 1)
    ring = base[:, 1:, :2]  # each base triangle: centre, then two ring points
    mid = ring.mean(axis=1)  # the edge's midpoint is its nearest point to the axis
    assert len(base) == 24 and np.linalg.norm(mid, axis=1).min() >= 1.0 - 1e-6


@pytest.mark.parametrize("n", [3, 8, 33])
def test_cone_apex_vertices_sit_at_their_segments_middle(n):
    """Each side triangle (base i, base i+1, apex i): the apex's u is the mean of its base
    vertices' u, and its normal is the slant normal at the segment's mid angle (found by the
    mutation audit: apex u at the segment's start, half a segment of twist in the UVs and the
    shading, passed every test)."""
    h, r = 2.0, 1.0
    m = cone(r, h, segments=n)
    tri = np.asarray(m.indices).reshape(-1, 3)[:n]
    uv, nr = np.asarray(m.uvs), np.asarray(m.normals)
    np.testing.assert_allclose(uv[tri[:, 2], 0], 0.5 * (uv[tri[:, 0], 0] + uv[tri[:, 1], 0]), atol=1e-7)
    th = -np.pi + 2.0 * np.pi * (np.arange(n) + 0.5) / n  # the mid angle, as the docstring's formula
    want = np.stack([h * np.cos(th), np.full(n, r), -h * np.sin(th)], axis=1) / math.hypot(h, r)
    np.testing.assert_allclose(nr[tri[:, 2]], want, atol=1e-6)


def test_a_meshs_arrays_are_read_only_and_assignments_count():
    """A mesh's arrays cannot be edited in place (found by a dataset journey: `positions[:] *= 2`
    after a frame was drawn by no frame, silently — the renderer uploads on a version change);
    assigning positions, normals or tangents is set_vertices (checked, counted), assigning colours
    counts too, UVs and indices are refused; the caller's own arrays stay theirs to edit."""
    from prepass.scene import Mesh

    b = box()
    pos = np.array(b.positions)
    m = Mesh(pos, b.normals, b.uvs, b.tangents, b.indices)
    for name in ("positions", "normals", "uvs", "tangents", "indices"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(m, name)[0] = 0
    pos[0] = 5.0  # the caller's array: a copy was kept
    assert m.positions[0, 0] != 5.0 and pos.flags.writeable
    view = pos.view()  # a read-only view of a writeable array: copied too (found in review)
    view.flags.writeable = False
    seen = Mesh(view, b.normals, b.uvs, b.tangents, b.indices)
    pos[1] = 7.0
    assert seen.positions[1, 0] != 7.0
    shared = Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices)  # another mesh's arrays: shared
    assert np.shares_memory(shared.positions, m.positions)
    v, sv = m.version, m.shape_version
    m.positions = m.positions * 2
    assert (m.version, m.shape_version) == (v + 1, sv + 1) and not m.positions.flags.writeable
    assert np.allclose(m.aabb[1], 2 * np.asarray(b.aabb[1]))
    with pytest.raises(ParameterError, match=r"set_vertices positions must be \(24, 3\)"):
        m.positions = m.positions[:3]
    m.colors = np.ones((m.vertex_count, 4))
    assert m.version == v + 2
    with pytest.raises(ParameterError, match=r"colors must be a \(V, 3\) or \(V, 4\) array of numbers"):
        m.colors = "abc"
    assert m.version == v + 2 and m.colors.shape == (m.vertex_count, 4)
    for name in ("uvs", "indices"):
        with pytest.raises(ParameterError, match=f"{name} are fixed once the mesh is made"):
            setattr(m, name, getattr(m, name))
