"""Particle systems' checks without a GPU: the renderer's one-pass check of every system
(prepass.scene.particles.validate_systems) against each system's own validate."""

from __future__ import annotations

import numpy as np

from prepass.errors import ParameterError
from prepass.scene.particles import Particles


def _outcome(f):
    try:
        f()
    except ParameterError as e:
        return str(e)
    return None


def test_validating_many_systems_at_once_accepts_and_refuses_as_each_systems_validate():
    """validate_systems (the renderer's per-frame check of every system in one numpy pass per field)
    against each system's own validate: the same systems accepted, the same first error raised — over
    valid forms of every field and one defect at a time, set after creation or written in place."""
    from fractions import Fraction

    from prepass.scene.particles import validate_systems

    rng = np.random.default_rng(7)

    def systems():
        return [Particles(positions=rng.uniform(-3, 3, (5, 3)), color=(1.0, 0.5, 0.2), size=4.0, name="a"),
                Particles(positions=rng.uniform(-3, 3, (4, 3)).astype(np.float32), color=rng.uniform(0, 2, (4, 3)),
                          size=rng.uniform(1, 8, 4), alpha=rng.uniform(0, 1, 4), attenuation=(0, 0, 1), name="b"),
                Particles(positions=np.zeros((0, 3)), size=np.float32(2.0), alpha=1, size_min=1, size_max=64,
                          fade_threshold=2, blend="alpha", soft_distance=0.5, name="c"),
                Particles(positions=rng.integers(-3, 3, (3, 3)), color=np.array([2, 1, 0]), size=np.array(3.0),
                          name="d")]

    defects = [
        ("positions", np.full((5, 3), np.nan)), ("positions", np.zeros((5, 2))), ("positions", [[0, 0, 0]]),
        ("positions", np.array([[1e39, 0, 0]])), ("positions", np.zeros((5, 3), bool)), ("positions", "x"),
        ("color", (1.0, -0.1, 0.0)), ("color", (1.0, 0.5)), ("color", np.full((5, 3), 70000.0)),
        ("color", np.zeros((4, 3))), ("color", [1.0, 0.5, 0.2]), ("color", (True, 0.0, 0.0)),
        ("color", (Fraction(1, 2), 0.0, 0.0)), ("size", -1.0), ("size", 5000.0), ("size", np.zeros(4)),
        ("size", np.nan), ("size", True), ("size", "4"), ("alpha", 1.5), ("alpha", np.full(5, 0.5)),
        ("attenuation", (0, 0, 0)), ("attenuation", (1, -1, 0)), ("attenuation", (1, 0)),
        ("attenuation", np.array([1.0, 0.0, 0.0])), ("attenuation", (np.inf, 0, 0)), ("size_min", 10000.0),
        ("size_min", 100.0), ("size_max", -1.0), ("fade_threshold", np.nan), ("soft_distance", 2e6),
        ("soft_distance", Fraction(1, 4)), ("blend", "screen"), ("blend", 3), ("texture", "t.png"), ("name", 3),
    ]
    assert _outcome(lambda: validate_systems(systems())) is None
    for field, value in defects:
        for k in range(4):
            ps = systems()
            setattr(ps[k], field, value)
            want = _outcome(lambda: [p.validate() for p in ps])
            assert _outcome(lambda: validate_systems(ps)) == want, (field, value, k)
    for k, edit in ((0, lambda p: p.positions.__setitem__((0, 0), np.inf)), (1, lambda p: p.color.__setitem__((0, 0), -1)),
                    (1, lambda p: p.alpha.__setitem__(2, 2.0)), (1, lambda p: p.size.__setitem__(0, np.nan))):
        ps = systems()
        edit(ps[k])  # in place, after creation: found by the frame's check
        want = _outcome(lambda: [p.validate() for p in ps])
        assert want is not None and _outcome(lambda: validate_systems(ps)) == want


def test_alpha_particles_sort_back_to_front_with_ties_in_index_order():
    """back_to_front_order (the alpha systems' draw order, two 16-bit radix passes over float32 squared
    distances) equals a stable argsort of the negated float64 distances wherever distances differ by
    more than float32 rounding; equal distances keep their index order; distances whose square
    passes float32 tie at ∞ (in index order)."""
    from prepass.passes.particles import back_to_front_order

    rng = np.random.default_rng(5)
    eye = np.array([0.3, -2.0, 40.0])
    pos = rng.uniform(-20, 20, (20000, 3)).astype(np.float32)
    d = np.linalg.norm(pos.astype(np.float64) - eye, axis=1)
    order = back_to_front_order(pos, eye)
    assert sorted(order.tolist()) == list(range(len(pos)))
    assert np.all(np.diff(d[order]) <= 1e-5)  # farthest first, to float32 rounding of d²
    gaps = np.diff(np.sort(d))
    if gaps.min() > 1e-5 * d.max():  # (distinct enough here to be the exact float64 order)
        np.testing.assert_array_equal(order, np.argsort(-d, kind="stable"))
    ring = np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, 0, 5], [0, -1, 0], [0, 0, -1]], np.float32)
    assert back_to_front_order(ring, np.zeros(3)).tolist() == [3, 0, 1, 2, 4, 5]
    far = np.array([[1e20, 0, 0], [3e38, 0, 0], [1, 0, 0], [-1e25, 0, 0]], np.float32)
    assert back_to_front_order(far, np.zeros(3)).tolist() == [0, 1, 3, 2]
    assert back_to_front_order(np.zeros((0, 3), np.float32), np.zeros(3)).tolist() == []
