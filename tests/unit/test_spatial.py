"""SpatialGraph (prepass.scene.spatial): frustum planes of the infinite reverse-Z camera and of
finite projections, world bounds that contain the transformed local bounds, culling equal to a
brute-force per-object reference on random scenes and frusta (brute-force and BVH paths),
frustum/sphere queries equal brute force, statistics, and ParameterErrors on bad input."""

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
from prepass.scene import spatial
from prepass.scene.camera import look_at, perspective_reverse_z
from prepass.scene.spatial import SpatialGraph, frustum_planes
from prepass.scene.tree import compose_trs


def _random_world(rng, n, spread=50.0):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    s = rng.uniform(0.2, 3.0, (n, 3))
    s[rng.random(n) < 0.02] = 0.0  # some collapsed objects
    return compose_trs(rng.uniform(-spread, spread, (n, 3)), q, s)


def _random_scene(rng, n, accel="brute", spread=50.0):
    c = rng.normal(scale=0.5, size=(n, 3))
    r = rng.uniform(0.05, 2.0, n)
    half = rng.uniform(0.05, 1.5, (n, 3))
    g = SpatialGraph(c, r, c - half, c + half, accel=accel, aabbs=True)
    w = _random_world(rng, n, spread)
    g.update(w)
    return g, w, c, r


def _random_camera(rng, spread=50.0):
    eye = rng.uniform(-spread, spread, 3)
    target = rng.uniform(-spread / 2, spread / 2, 3)
    view = look_at(eye, target, [0.0, 1.0, 0.0])
    proj = perspective_reverse_z(rng.uniform(20, 100), rng.uniform(0.5, 2.5), rng.uniform(0.05, 2.0))
    return view, proj


def _finite_perspective(fov, aspect, near, far):
    """Standard (non-reversed) WebGPU perspective, depth [0, 1] from near to far."""
    f = 1.0 / math.tan(math.radians(fov) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = far / (near - far)
    m[2, 3] = near * far / (near - far)
    m[3, 2] = -1.0
    return m


def _ortho_reverse_z(half_w, half_h, near, far):
    m = np.eye(4)
    m[0, 0], m[1, 1] = 1 / half_w, 1 / half_h
    m[2, 2] = 1 / (far - near)  # z_view = −near → 1, −far → 0
    m[2, 3] = far / (far - near)
    return m


def _reference_visible(world, centres, radii, planes):
    """Per object, in plain Python: world sphere (centre M·c, radius r·max column norm) tested
    against every plane; returns (visible indices, indices within 1e-7 of a plane: undecided)."""
    vis, close = [], []
    for i in range(len(world)):
        m = world[i]
        c = m[:3, :3] @ centres[i] + m[:3, 3]
        r = radii[i] * max(math.sqrt(float(m[0, j] ** 2 + m[1, j] ** 2 + m[2, j] ** 2)) for j in range(3))
        margins = [float(p[:3] @ c + p[3] + r) for p in planes]
        if min(margins) >= 0:
            vis.append(i)
        if min(abs(x) for x in margins) < 1e-7:
            close.append(i)
    return np.array(vis, np.int64), np.array(close, np.int64)


def _agree(got, want, undecided):
    a = np.setdiff1d(got, undecided)
    b = np.setdiff1d(want, undecided)
    np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------------- planes
def test_camera_has_five_planes_and_no_far_plane():
    view = look_at([1, 2, 8], [0, 0, 0], [0, 1, 0])
    proj = perspective_reverse_z(50, 1.5, 0.1)
    planes = frustum_planes(proj @ view)
    assert planes.shape == (5, 4)
    np.testing.assert_allclose(np.linalg.norm(planes[:, :3], axis=1), 1.0)
    # a point a million units straight ahead is inside; one behind the near plane is not
    fwd = np.array([0, 0, 0]) - np.array([1, 2, 8])
    fwd = fwd / np.linalg.norm(fwd)
    far = np.array([1, 2, 8]) + fwd * 1e6
    assert (planes[:, :3] @ far + planes[:, 3] >= 0).all()
    behind = np.array([1, 2, 8]) + fwd * 0.05
    assert (planes[:, :3] @ behind + planes[:, 3] < 0).any()


@pytest.mark.parametrize("proj, count", [
    (perspective_reverse_z(60, 1.0, 0.5), 5),
    (_finite_perspective(60, 1.3, 0.5, 40.0), 6),
    (_ortho_reverse_z(10, 5, 1, 30), 6),
])
def test_planes_match_clip_space(proj, count):
    rng = np.random.default_rng(0)
    view = look_at([3, 1, 10], [0, 0, 0], [0, 1, 0])
    vp = proj @ view
    planes = frustum_planes(vp)
    assert len(planes) == count
    pts = rng.uniform(-60, 60, (20000, 3))
    clip = np.c_[pts, np.ones(len(pts))] @ vp.T
    x, y, z, w = clip.T
    inside = (np.abs(x) <= w) & (np.abs(y) <= w) & (z >= 0) & (z <= w) & (w > 0)
    d = pts @ planes[:, :3].T + planes[:, 3]
    by_planes = (d >= 0).all(axis=1)
    tight = (np.abs(d) < 1e-9).any(axis=1)
    np.testing.assert_array_equal(by_planes[~tight], inside[~tight])
    assert inside.sum() > 50


def test_bad_view_proj():
    with pytest.raises(ParameterError):
        frustum_planes(np.full((4, 4), np.nan))
    with pytest.raises(ParameterError):
        frustum_planes(np.eye(3))


# ----------------------------------------------------------------------------- bounds
def test_world_bounds_contain_transformed_local_bounds():
    rng = np.random.default_rng(1)
    g, w, c, r = _random_scene(rng, 300)
    wc, wr = g.world_spheres
    dirs = rng.normal(size=(64, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for i in range(300):
        m = w[i]
        pts = c[i] + r[i] * dirs  # on the local sphere
        wp = pts @ m[:3, :3].T + m[:3, 3]
        assert (np.linalg.norm(wp - wc[i], axis=1) <= wr[i] * (1 + 1e-12) + 1e-12).all()
    # AABB of the transformed local box corners, exactly
    gc = SpatialGraph(np.zeros((1, 3)), [1.0], [[-1, -2, -0.5]], [[1, 0.5, 3]], aabbs=True)
    m = _random_world(rng, 1)
    gc.update(m)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-2, 0.5) for z in (-0.5, 3)])
    wp = corners @ m[0, :3, :3].T + m[0, :3, 3]
    lo, hi = gc.world_aabbs
    np.testing.assert_allclose(lo[0], wp.min(axis=0), atol=1e-12)
    np.testing.assert_allclose(hi[0], wp.max(axis=0), atol=1e-12)


def test_partial_update_equals_full():
    rng = np.random.default_rng(2)
    g, w, c, r = _random_scene(rng, 5000)
    w2 = w.copy()
    idx = rng.choice(5000, 700, replace=False)
    w2[idx] = _random_world(rng, 700)
    g.update(w2[idx], idx)
    h = SpatialGraph(c, r, *g.local_aabbs, aabbs=True)
    h.update(w2)
    np.testing.assert_allclose(g.world_spheres[0], h.world_spheres[0], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(g.world_spheres[1], h.world_spheres[1], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(g.world_aabbs[1], h.world_aabbs[1], rtol=1e-14, atol=1e-14)


def test_aabbs_are_opt_in():
    g = SpatialGraph(np.zeros((2, 3)), [1.0, 1.0])
    g.update(np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(ParameterError, match="aabbs"):
        g.world_aabbs
    with pytest.raises(ParameterError):
        SpatialGraph(accel="grid")


@pytest.mark.parametrize("aabbs", [False, True])
@pytest.mark.parametrize("use_idx", [False, True])
def test_a_refused_update_of_several_blocks_changes_nothing(aabbs, use_idx):
    """A NaN past the first block of 4,096 objects had left that block's new bounds stored with
    the version not bumped, so a BVH fitted before missed 30 of 69 objects (found in review)."""
    rng = np.random.default_rng(0)
    n = 5000
    c = np.zeros((n, 3))
    g = SpatialGraph(c, np.full(n, 0.1), c - 0.1, c + 0.1, accel="bvh", aabbs=aabbs)
    w = np.tile(np.eye(4), (n, 1, 1))
    w[:, :3, 3] = rng.uniform(-100, 100, (n, 3))
    g.update(w)
    g.query_sphere([0, 0, 0], 1.0)  # fits the BVH
    before = [a.copy() for a in g.world_spheres]
    boxes = [a.copy() for a in g.world_aabbs] if aabbs else None
    w2 = w.copy()
    w2[:, :3, 3] = rng.uniform(-100, 100, (n, 3))
    w2[4500, 0, 0] = np.nan
    with pytest.raises(ParameterError, match="world matrices must be finite"):
        if use_idx:
            g.update(w2[::-1], np.arange(n)[::-1])
        else:
            g.update(w2)
    for a, b in zip(g.world_spheres, before):
        np.testing.assert_array_equal(a, b)
    if aabbs:
        for a, b in zip(g.world_aabbs, boxes):
            np.testing.assert_array_equal(a, b)
    q, radius = np.array([10.0, 10.0, 10.0]), 30.0
    centres, radii = g.world_spheres
    brute = np.flatnonzero(((centres - q) ** 2).sum(1) <= (radii + radius) ** 2)
    assert len(brute) > 30
    np.testing.assert_array_equal(np.sort(g.query_sphere(q, radius)), brute)


def test_non_finite_world_is_rejected():
    g = SpatialGraph(np.zeros((2, 3)), [1.0, 1.0])
    w = np.tile(np.eye(4), (2, 1, 1))
    w[1, 0, 3] = np.inf
    with pytest.raises(ParameterError):
        g.update(w)
    with pytest.raises(ParameterError):
        g.update(np.tile(np.eye(4), (3, 1, 1)))
    with pytest.raises(ParameterError):
        g.update(np.tile(np.eye(4), (1, 1, 1)), [5])
    with pytest.raises(ParameterError):
        g.cull(np.zeros((5, 3)))
    with pytest.raises(ParameterError):
        g.query_sphere([0, 0, np.nan], 1.0)
    with pytest.raises(ParameterError):
        SpatialGraph(np.zeros((1, 3)), [-1.0])


# ----------------------------------------------------------------------------- culling
@pytest.mark.parametrize("seed", range(4))
def test_cull_equals_per_object_reference(seed):
    rng = np.random.default_rng(100 + seed)
    g, w, c, r = _random_scene(rng, 1500)
    for _ in range(3):
        view, proj = _random_camera(rng)
        planes = frustum_planes(proj @ view)
        got = g.cull(planes)
        want, close = _reference_visible(w, c, r, planes)
        _agree(got, want, close)
        assert g.stats.visible == len(got) and g.stats.tested == 1500 and g.stats.method == "brute"
        # the test is conservative: any object whose centre projects inside the clip volume is kept
        wc = g.world_spheres[0]
        clip = np.c_[wc, np.ones(len(wc))] @ (proj @ view).T
        x, y, z, ww = clip.T
        inside = np.flatnonzero((np.abs(x) <= ww) & (np.abs(y) <= ww) & (z <= ww) & (ww > 0))
        assert np.isin(inside, got).all()


def test_bvh_equals_brute_force_at_large_counts():
    rng = np.random.default_rng(7)
    n = 60_000
    g, w, c, r = _random_scene(rng, n, accel="bvh", spread=300.0)
    b = SpatialGraph(c, r, accel="brute")
    b.update(w)
    for k in range(6):
        view, proj = _random_camera(rng, 300.0)
        if k == 5:
            proj = _finite_perspective(40, 1.0, 1.0, 150.0)  # a light's finite frustum
        planes = frustum_planes(proj @ view)
        got = g.cull(planes)
        np.testing.assert_array_equal(got, b.cull(planes))
        assert g.stats.method == "bvh" and g.stats.tested < n
    # moved objects: refit, and a rebuild once the boxes loosen
    w2 = w.copy()
    w2[:, :3, 3] += rng.normal(scale=5.0, size=(n, 3))
    g.update(w2)
    b.update(w2)
    planes = frustum_planes(_random_camera(rng, 300.0)[1] @ _random_camera(rng, 300.0)[0])
    np.testing.assert_array_equal(g.cull(planes), b.cull(planes))
    w3 = _random_world(rng, n, 300.0)
    g.update(w3)
    b.update(w3)
    np.testing.assert_array_equal(g.cull(planes), b.cull(planes))
    for _ in range(4):
        qc, qr = rng.uniform(-300, 300, 3), rng.uniform(1, 80)
        np.testing.assert_array_equal(g.query_sphere(qc, qr), b.query_sphere(qc, qr))


def test_auto_switches_to_bvh_at_the_crossover(monkeypatch):
    rng = np.random.default_rng(8)
    monkeypatch.setattr(spatial, "BVH_MIN_OBJECTS", 2000)
    g, w, c, r = _random_scene(rng, 3000, accel="auto")
    view, proj = _random_camera(rng)
    planes = frustum_planes(proj @ view)
    first = g.cull(planes)
    assert g.stats.method == "brute"  # no BVH yet, and building it costs more than one query
    g.bvh()  # build it: the BVH is now current
    second = g.cull(planes)
    assert g.stats.method == "bvh"
    np.testing.assert_array_equal(first, second)
    g.update(w)  # bounds changed: stale BVH, one query would pay the refit
    g.cull(planes)
    assert g.stats.method == "brute"
    small, _, _, _ = _random_scene(rng, 100, accel="auto")
    small.cull(planes)
    assert small.stats.method == "brute"


@pytest.mark.parametrize("n", [0, 1, 63, 64, 65, 200])
def test_bvh_edge_counts(n):
    rng = np.random.default_rng(n)
    g, w, c, r = _random_scene(rng, n, accel="bvh", spread=5.0)
    b = SpatialGraph(c, r, accel="brute")
    b.update(w)
    view, proj = _random_camera(rng, 5.0)
    planes = frustum_planes(proj @ view)
    np.testing.assert_array_equal(g.cull(planes), b.cull(planes))
    np.testing.assert_array_equal(g.query_sphere([0, 0, 0], 2.0), b.query_sphere([0, 0, 0], 2.0))


# ----------------------------------------------------------------------------- queries
def test_queries_equal_brute_force():
    rng = np.random.default_rng(9)
    g, w, c, r = _random_scene(rng, 2000)
    wc, wr = g.world_spheres
    for _ in range(10):
        q, rad = rng.uniform(-50, 50, 3), rng.uniform(0, 30)
        got = g.query_sphere(q, rad)
        d = np.sqrt(((wc - q) ** 2).sum(axis=1))
        want = np.flatnonzero(d <= wr + rad)
        undecided = np.flatnonzero(np.abs(d - (wr + rad)) < 1e-9)
        _agree(got, want, undecided)
    # a light's frustum: orthographic (directional shadow) and finite perspective (spot)
    for proj in (_ortho_reverse_z(20, 20, 1, 80), _finite_perspective(45, 1.0, 0.5, 60)):
        view = look_at(rng.uniform(-40, 40, 3), [0, 0, 0], [0, 1, 0])
        planes = frustum_planes(proj @ view)
        got = g.query_frustum(planes)
        want, close = _reference_visible(w, c, r, planes)
        _agree(got, want, close)


@pytest.mark.parametrize("accel, n", [("brute", 600), ("brute", 1900), ("bvh", 1900), ("brute", 3000)])
def test_query_frusta_equals_the_single_queries(accel, n, monkeypatch):
    """The shadow maps' casters for every redrawn tile in one call: the same (tile, object) pairs,
    bit for bit, as query_frustum ∩ query_sphere per tile — frusta of 5 and 6 planes mixed (padded),
    reaches and none, objects tangent to a plane included, chunked (a tiny chunk forced here)."""
    rng = np.random.default_rng(21)
    g, w, c, r = _random_scene(rng, n, accel=accel)
    planes, reaches = [], []
    for k in range(40):
        view, proj = _random_camera(rng)
        p = frustum_planes((_finite_perspective(60, 1.3, 0.5, 40) if k % 2 else proj) @ view)
        planes.append(p)
        reaches.append(None if k % 3 == 0 else (rng.uniform(-40, 40, 3), rng.uniform(0, 30)))
    wc, wr = g.world_spheres
    planes.append(np.array([[1.0, 0.0, 0.0, -(wc[5, 0] + wr[5])]]))  # object 5 on this plane: rounding decides
    reaches.append(None)
    want_t, want_o = [], []
    for t, (p, reach) in enumerate(zip(planes, reaches)):
        objs = g.query_frustum(p)
        if reach is not None and len(objs):
            objs = np.intersect1d(objs, g.query_sphere(*reach), assume_unique=True)
        want_t += [t] * len(objs)
        want_o += objs.tolist()
    tiles, objects = g.query_frusta(planes, reaches)
    assert tiles.tolist() == want_t and objects.tolist() == want_o and len(want_o) > n // 3
    if accel == "brute":  # the same in chunks of one frustum
        monkeypatch.setattr(spatial, "QUERY_PAIRS_PER_CHUNK", 1)
        tiles, objects = g.query_frusta(planes, reaches)
        assert tiles.tolist() == want_t and objects.tolist() == want_o
    assert [len(x) for x in g.query_frusta([], [])] == [0, 0]
    with pytest.raises(ParameterError, match="one reach \\(or None\\) per frustum"):
        g.query_frusta(planes, reaches[:-1])


def test_stats_and_queries_do_not_touch_stats():
    rng = np.random.default_rng(10)
    g, _, _, _ = _random_scene(rng, 500)
    planes = frustum_planes(perspective_reverse_z(60, 1, 0.1) @ look_at([0, 0, 80], [0, 0, 0], [0, 1, 0]))
    vis = g.cull(planes)
    s = g.stats
    assert (s.objects, s.tested, s.visible) == (500, 500, len(vis)) and s.time_ms >= 0
    g.query_frustum(planes[:4])
    assert g.stats is s


# ----------------------------------------------------------------------------- construction
def test_append_meshes_remove_and_growth():
    from prepass.geometry import box, uv_sphere

    meshes = [box(), uv_sphere(2.0, (12, 6))]
    ids = np.array([0, 1, 1, 0, 1])
    g = SpatialGraph.from_meshes(meshes, ids, capacity=1, aabbs=True)
    assert g.count == 5
    c, r = g.local_spheres
    for row, k in enumerate(ids):
        mc, mr = meshes[k].bounding_sphere
        np.testing.assert_allclose(c[row], mc, atol=1e-6)
        assert r[row] == pytest.approx(mr)
    lo, hi = g.world_aabbs
    np.testing.assert_allclose(lo[1], meshes[1].aabb[0], atol=1e-6)
    remap = g.remove([1, 3])
    np.testing.assert_array_equal(remap, [0, -1, 1, -1, 2])
    assert g.count == 3
    np.testing.assert_allclose(g.local_spheres[1], [r[0], r[2], r[4]])
    with pytest.raises(ParameterError):
        g.append_meshes(meshes, [2])
    more = g.append(np.zeros((100, 3)), np.ones(100))
    assert g.count == 103 and more[0] == 3


def test_world_spheres_hold_their_objects_under_shear():
    """The world radius scale bounds the largest stretch of the matrix (its spectral norm) also
    under shear — a 45°-turned child of a (3, 1, 1)-scaled parent stretches by 3 where its longest
    column is 2.24 (found in review: the sphere left 165 of 559 vertices out, and culling dropped
    the visible object) — and equals the longest column where the columns are orthogonal."""
    from prepass.scene.spatial import stretch_bound

    rng = np.random.default_rng(4)
    m = rng.normal(size=(2000, 3, 3))
    assert (stretch_bound(m) >= np.linalg.norm(m, 2, axis=(1, 2)) * (1 - 1e-12)).all()
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    scaled = q @ np.diag([3.0, 0.5, 2.0])  # rotation · scale: orthogonal columns
    assert stretch_bound(scaled[None])[0] == pytest.approx(3.0)
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    world = np.eye(4)
    world[:3, :3] = np.diag([3.0, 1.0, 1.0]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    pts = rng.normal(size=(500, 3))
    pts = 0.5 * pts / np.linalg.norm(pts, axis=1, keepdims=True)  # on a sphere of radius 0.5
    g = SpatialGraph(np.zeros((1, 3)), np.array([0.5]))
    g.update(world[None])
    centres, radii = g.world_spheres
    assert (np.linalg.norm(pts @ world[:3, :3].T - centres[0], axis=1) <= radii[0] + 1e-12).all()
    assert 1.5 - 1e-9 <= radii[0] <= 1.5 * 1.2  # the true farthest point is 1.5 away: not far above


def test_spatial_graph_names_bad_indices_and_radii():
    g = SpatialGraph(np.zeros((3, 3)), np.ones(3))
    for idx in ([7], [40], [-1], [0.5]):
        with pytest.raises(ParameterError, match="set_local_bounds"):
            g.set_local_bounds(idx, np.zeros((1, 3)), [1.0], -np.ones((1, 3)), np.ones((1, 3)))
    with pytest.raises(ParameterError, match="radius"):
        g.query_sphere((0, 0, 0), "x")


@pytest.mark.parametrize("accel", ["brute", "bvh"])
def test_touching_is_inside_for_frusta_and_spheres(accel):
    """The documented closed tests, at equality: a sphere tangent to a plane (n·c + d = −r) and a
    zero-radius object on it are not outside; a sphere touching the query sphere (|c − q| = r + R)
    is found — by query_frustum, query_sphere and the batched query_frusta alike (found by the
    mutation audit: `>` for `≥` and `<` for `≤` passed every test, whose inputs never touched)."""
    centres = np.array([[-1.0, 0, 0], [0.0, 0, 0], [-1.0, 5, 0], [3.0, 0, 0], [-3.0, 0, 0]])
    radii = np.array([1.0, 0.0, 0.5, 1.0, 0.5])  # tangent, on the plane, outside, touching, outside
    g = SpatialGraph(centres, radii, accel=accel)
    planes = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 2.0]])  # x ≥ 0 and y ≤ 2
    assert g.query_frustum(planes).tolist() == [0, 1, 3]
    assert g.query_sphere([0.0, 0, 0], 2.0).tolist() == [0, 1, 3]  # 3: |c| = 3 = 1 + 2
    tiles, objs = g.query_frusta([planes, planes], [None, ([0.0, 0, 0], 2.0)])
    assert tiles.tolist() == [0, 0, 0, 1, 1, 1] and objs.tolist() == [0, 1, 3, 0, 1, 3]


def test_set_local_bounds_off_the_origin_moves_the_world_spheres():
    """Primitives' local centres all sit at the origin (the graph then skips the centre transform);
    set_local_bounds giving one a centre off it — a re-posed skin's bounds — must take that centre
    through the world matrix at the next update (found by the mutation audit: dropping the recheck
    of that shortcut passed every test, and culled the object at its old place)."""
    g = SpatialGraph(np.zeros((2, 3)), np.ones(2), accel="brute")
    g.set_local_bounds([1], [[5.0, 0, 0]], [1.0], [[4.0, -1, -1]], [[6.0, 1, 1]])
    w = np.repeat(np.eye(4)[None], 2, 0)
    w[:, 0, 3] = 10.0
    g.update(w)
    c, r = g.world_spheres
    np.testing.assert_allclose(c, [[10.0, 0, 0], [15.0, 0, 0]])
    assert g.query_sphere([15.0, 0, 0], 0.5).tolist() == [1]
