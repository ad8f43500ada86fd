"""RenderQueue (prepass.scene.queue): the 64-bit key fields never overlap and cover 64 bits as
the docstring draws them, keys round-trip, ordering by key is lexicographic ordering of
(pass, pipeline, mesh, depth), opaque buckets run front to back, every run of equal
(pass, pipeline, mesh) is one instanced draw, range errors are ParameterErrors, and the
foundation ``build_draws`` keeps its behaviour."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from prepass.errors import ParameterError
from prepass.scene import queue
from prepass.scene.queue import (
    DEPTH_MAX,
    FIELDS,
    RenderQueue,
    build_draws,
    field_mask,
    pack_keys,
    quantize_depth,
    unpack_keys,
    view_depths,
)

ORDER = ("pass", "pipeline", "mesh", "depth")


def _random_fields(rng, n):
    return {name: rng.integers(0, 1 << FIELDS[name][1], n, dtype=np.int64) for name in ORDER}


# ----------------------------------------------------------------------------- layout
def test_fields_are_disjoint_and_cover_64_bits():
    masks = [int(field_mask(f)) for f in ORDER]
    for i in range(4):
        for j in range(i + 1, 4):
            assert masks[i] & masks[j] == 0, (ORDER[i], ORDER[j])
    assert sum(masks) == (1 << 64) - 1
    assert sum(bits for _, bits in FIELDS.values()) == 64
    # most significant first, in the documented order
    shifts = [FIELDS[f][0] for f in ORDER]
    assert shifts == sorted(shifts, reverse=True)
    for f in ORDER:
        s, b = FIELDS[f]
        assert masks[ORDER.index(f)] == ((1 << b) - 1) << s


def test_docstring_draws_the_layout():
    doc = queue.__doc__
    for name, (shift, bits) in FIELDS.items():
        assert f"{bits} bits" in doc
        assert re.search(rf"\b{shift + bits - 1}\b", doc), name  # the field's top bit is labelled
    assert "pipeline/material" in doc and "quantized depth" in doc


def test_keys_round_trip():
    rng = np.random.default_rng(0)
    f = _random_fields(rng, 10_000)
    # include the extremes of every field
    for name in ORDER:
        f[name][:2] = (0, (1 << FIELDS[name][1]) - 1)
    keys = pack_keys(f["pass"], f["pipeline"], f["mesh"], f["depth"])
    assert keys.dtype == np.uint64
    back = unpack_keys(keys)
    for name in ORDER:
        np.testing.assert_array_equal(back[name], f[name])


def test_key_order_is_lexicographic():
    rng = np.random.default_rng(1)
    # few distinct values per field so ties in the upper fields are frequent
    f = {name: rng.integers(0, 3, 5000) * ((1 << FIELDS[name][1]) // 3) for name in ORDER}
    f["depth"] = rng.integers(0, DEPTH_MAX + 1, 5000)
    keys = pack_keys(f["pass"], f["pipeline"], f["mesh"], f["depth"])
    by_key = np.argsort(keys, kind="stable")
    lex = np.lexsort((f["depth"], f["mesh"], f["pipeline"], f["pass"]))
    for name in ORDER:
        np.testing.assert_array_equal(f[name][by_key], f[name][lex])


@pytest.mark.parametrize("field, value", [
    ("pass", 16), ("pipeline", 1 << 16), ("mesh", 1 << 20), ("depth", 1 << 24),
    ("pass", -1), ("mesh", -5),
])
def test_out_of_range_fields_raise(field, value):
    args = {"pass": 0, "pipeline": 0, "mesh": 0, "depth": 0}
    args[field] = np.array([0, value])
    with pytest.raises(ParameterError, match=field):
        pack_keys(args["pass"], args["pipeline"], args["mesh"], args["depth"])


def test_bad_types_and_lengths_raise():
    with pytest.raises(ParameterError):
        pack_keys(0, np.array([1.5]), 0, 0)
    with pytest.raises(ParameterError):
        pack_keys(0, np.arange(3), np.arange(4), 0)
    with pytest.raises(ParameterError):
        quantize_depth([1.0, np.nan])
    with pytest.raises(ParameterError):
        RenderQueue().build(np.array([0, 5]), 0, np.zeros(3, np.int64), np.ones(3))


# ----------------------------------------------------------------------------- depth
def test_depth_quantization_is_monotonic_and_reversible():
    rng = np.random.default_rng(2)
    d = np.sort(np.concatenate([rng.uniform(0, 1, 1000), 10 ** rng.uniform(-30, 38, 1000), [0, 1e-45, 3e38]]))
    q = quantize_depth(d)
    assert (np.diff(q.astype(np.int64)) >= 0).all()
    assert q.max() <= DEPTH_MAX
    assert (quantize_depth([-1.0, 0.0, -1e30]) == 0).all()
    assert quantize_depth([1e300])[0] == quantize_depth([3.4e38])[0]  # clipped, not inf
    b = quantize_depth(d, back_to_front=True)
    np.testing.assert_array_equal(b, DEPTH_MAX - q)
    # relative resolution 2^-16: distances 0.01 % apart get different keys
    assert (np.diff(quantize_depth(1.0001 ** np.arange(100) * 7.0).astype(np.int64)) > 0).all()
    mixed = quantize_depth([1.0, 1.0], back_to_front=[False, True])
    assert mixed[0] == quantize_depth([1.0])[0] and mixed[1] == DEPTH_MAX - mixed[0]


def test_view_depths():
    from prepass.scene.camera import look_at

    view = look_at([0, 0, 10], [0, 0, 0], [0, 1, 0])
    pts = np.array([[0, 0, 0], [0, 0, 9], [3, 4, -5], [0, 0, 20]], np.float64)
    np.testing.assert_allclose(view_depths(view, pts), [10, 1, 15, -10])
    np.testing.assert_allclose(view_depths(view, pts.T.copy(), soa=True), [10, 1, 15, -10])


# ----------------------------------------------------------------------------- build
def _check_build(order, draws, keys, visible, pipe, mesh, depth, q):
    assert sorted(order.tolist()) == sorted(visible.tolist())
    assert draws[:, 3].sum() == len(order)
    np.testing.assert_array_equal(draws[:, 2], np.r_[0, np.cumsum(draws[:, 3])[:-1]])
    seen = set()
    for p_id, m_id, first, count in draws:
        objs = order[first: first + count]
        assert (pipe[objs] == p_id).all() and (mesh[objs] == m_id).all()
        dd = depth[objs]
        assert (np.diff(quantize_depth(dd).astype(np.int64)) >= 0).all(), "front to back inside a run"
        assert (np.diff(dd) >= -2.0 ** -15 * dd[1:]).all()  # ties only inside one depth quantum
        seen.add((p_id, m_id))
    # one draw per distinct (pipeline, mesh): runs are maximal
    assert len(seen) == len(draws) == len(set(zip(pipe[visible].tolist(), mesh[visible].tolist())))
    assert q.stats.items == len(order) and q.stats.draws == len(draws)
    # keys in draw order are sorted
    assert (keys[1:] >= keys[:-1]).all()


def test_build_groups_runs_into_instanced_draws():
    rng = np.random.default_rng(3)
    n = 20_000
    pipe = rng.integers(0, 5, n)
    mesh = rng.integers(0, 40, n)
    depth = rng.uniform(0.1, 500, n)
    visible = np.sort(rng.choice(n, 12_000, replace=False))
    q = RenderQueue()
    order, draws = q.build(visible, pipe, mesh, depth)
    _check_build(order, draws, q.keys, visible, pipe, mesh, depth, q)
    # draws come in (pipeline, mesh) order
    rows = [tuple(r) for r in draws[:, :2]]
    assert rows == sorted(rows)
    # everything visible (None) and scalar pipeline
    order2, draws2 = q.build(None, 0, mesh, depth)
    assert len(order2) == n and len(draws2) == len(np.unique(mesh))


def test_back_to_front_and_passes():
    rng = np.random.default_rng(4)
    n = 3000
    mesh = rng.integers(0, 3, n)
    depth = rng.uniform(1, 100, n)
    passes = (rng.random(n) < 0.3).astype(np.int64)  # pass 1: blended, back to front
    q = RenderQueue()
    order, draws = q.build(None, 0, mesh, depth, pass_id=passes, back_to_front=passes.astype(bool))
    assert (np.diff(q.draw_passes) >= 0).all() and set(q.draw_passes.tolist()) == {0, 1}
    for (p_id, m_id, first, count), ps in zip(draws, q.draw_passes):
        objs = order[first: first + count]
        assert (passes[objs] == ps).all()
        d = depth[objs]
        qd = quantize_depth(d).astype(np.int64)
        if ps == 1:
            assert (np.diff(qd) <= 0).all()  # far first
        else:
            assert (np.diff(qd) >= 0).all()  # near first
    assert len(draws) == 6


def test_empty_and_tiny_builds():
    q = RenderQueue()
    order, draws = q.build(np.zeros(0, np.int64), np.zeros(5, np.int64), np.zeros(5, np.int64), np.ones(5))
    assert order.shape == (0,) and draws.shape == (0, 4)
    order, draws = q.build([2], np.array([0, 0, 7]), np.array([0, 0, 9]), np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(order, [2])
    np.testing.assert_array_equal(draws, [[7, 9, 0, 1]])


# ----------------------------------------------------------------------------- build_draws
def _old_build_draws(mesh_ids):
    order = np.argsort(mesh_ids, kind="stable")
    if len(order) == 0:
        return order, np.zeros((0, 3), np.int64)
    s = mesh_ids[order]
    starts = np.flatnonzero(np.r_[True, s[1:] != s[:-1]])
    counts = np.diff(np.r_[starts, len(s)])
    return order, np.stack([s[starts], starts, counts], axis=1).astype(np.int64)


@pytest.mark.parametrize("ids", [
    np.zeros(0, np.int64),
    np.array([3]),
    np.array([2, 2, 1, 0, 1, 2, 0]),
    np.random.default_rng(5).integers(0, 30, 20_000),
    np.random.default_rng(6).integers(0, 5 << 24, 5000),  # beyond the mesh field: uses pipeline bits too
])
def test_build_draws_is_unchanged(ids):
    order, rows = build_draws(ids)
    o2, r2 = _old_build_draws(ids)
    np.testing.assert_array_equal(order, o2)
    np.testing.assert_array_equal(rows, r2)
    assert rows.dtype == np.int64 and rows.shape[1] == 3


def test_build_draws_rejects_bad_ids():
    with pytest.raises(ParameterError):
        build_draws(np.array([-1, 2]))
    with pytest.raises(ParameterError):
        build_draws(np.array([0.5]))


def test_a_distance_of_minus_zero_is_the_nearest_key():
    """−0.0 (a view distance of exactly zero, e.g. an object centred on the camera) quantises to 0
    like +0.0 (found in review: its sign bit became 2²⁴, past the 24-bit field, and every renderer
    refused the frame)."""
    from prepass.scene.queue import DEPTH_MAX, quantize_depth

    assert quantize_depth([-0.0, 0.0, -2.0]).tolist() == [0, 0, 0]
    assert quantize_depth([-0.0], back_to_front=True).tolist() == [DEPTH_MAX]


def test_depth_field_has_the_documented_resolution_and_range():
    """quantize_depth keeps the top 24 magnitude bits of the float32 distance: distances 2⁻¹⁶ apart
    (relative) stay apart, and the largest distance reaches the field's top bit (found by the
    mutation audit: a shift by 8, half the resolution and an unused top bit, passed every test)."""
    d = 1.0 + np.arange(4) * 2.0 ** -16
    q = quantize_depth(d)
    assert (np.diff(q.astype(np.int64)) > 0).all()
    assert quantize_depth(1.0 + 2.0 ** -18) == quantize_depth(1.0)  # below the step: one bucket
    assert 2 ** 23 <= int(quantize_depth(3.0e38)) <= DEPTH_MAX


def test_view_depths_of_an_oblique_camera():
    """view_depths is −z_view of each point, for a camera looking along no axis (found by the
    mutation audit: the transposed element v[0, 2] for v[2, 0] passed, every test's view being
    axis-aligned, where the two are 0), in both layouts."""
    from prepass.scene.camera import look_at

    view = look_at([3.0, 1.0, 10.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    pts = np.random.default_rng(0).normal(size=(50, 3)) * 5
    want = -(view @ np.c_[pts, np.ones(50)].T)[2]
    np.testing.assert_allclose(view_depths(view, pts), want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(view_depths(view, pts.T.copy(), soa=True), want, rtol=1e-12, atol=1e-12)


def test_draw_rows_name_the_pipeline_whatever_the_pass():
    """A draw row's pipeline id is the pipeline field alone, also in passes other than 0 (found by
    the mutation audit: a mask as wide as the mesh field let the pass bits into the pipeline id,
    and the renderers only use pass 0)."""
    q = RenderQueue()
    order, draws = q.build(None, np.array([7, 7, 3]), np.array([1, 1, 2]), np.array([1.0, 2.0, 3.0]),
                           pass_id=np.array([2, 2, 1]))
    assert draws[:, :2].tolist() == [[3, 2], [7, 1]] and q.draw_passes.tolist() == [1, 2]
    assert order.tolist() == [2, 0, 1] and draws[:, 2:].tolist() == [[0, 1], [1, 2]]


def test_stable_build_keeps_the_order_of_equal_keys():
    """stable=True: objects with equal keys keep their index order (found by the mutation audit:
    dropping it passed, as numpy's default sort happens to keep all-equal keys in order)."""
    mesh = np.random.default_rng(0).integers(0, 4, 100_000)
    order, draws = RenderQueue().build(None, 0, mesh, np.ones(len(mesh)), stable=True)
    assert np.array_equal(order, np.argsort(mesh, kind="stable"))
