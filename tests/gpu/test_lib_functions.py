"""Every stand-alone function of prepass/shaders/lib/*.wgsl, run on the GPU through
prepass.shaders.harness.evaluate and held to the float64 numpy references in tests/reference.py.

Inputs are seeded random float32 rows plus the edge cases of each function; the references are
evaluated on the *same* float32 inputs, so each bound measures only the GPU's float32 arithmetic.
Bounds are absolute where the outputs are O(1), relative (to the value, or to the size of the
terms that were summed) where they are not.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/ (for reference.py)
try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import reference as ref  # noqa: E402

from prepass.renderers.base import oct_decode_np  # noqa: E402
from prepass.scene.camera import perspective_reverse_z  # noqa: E402
from prepass.shaders.harness import evaluate  # noqa: E402

N = 4096
EPS32 = float(np.finfo(np.float32).eps)  # 1.19e-7


def f32(a) -> np.ndarray:
    return np.ascontiguousarray(a, np.float32)


def run(gpu, includes, expr, prelude="", **inputs) -> np.ndarray:
    """evaluate() on the shared test device; float64 result for the comparisons."""
    return evaluate(includes, expr, gpu=gpu, prelude=prelude, **inputs).astype(np.float64)


def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def units(r: np.random.Generator, n: int) -> np.ndarray:
    """n random unit vectors (float32, normalised in float64 first)."""
    v = r.normal(size=(n, 3))
    return f32(v / np.linalg.norm(v, axis=1, keepdims=True))


def rel_err(got, want, floor) -> float:
    """max |got − want| / max(|want|, floor), elementwise."""
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    assert got.shape == want.shape, (got.shape, want.shape)
    assert np.isfinite(got).all(), "non-finite GPU result"
    return float(np.max(np.abs(got - want) / np.maximum(np.abs(want), floor)))


def pow_growth(x, p) -> np.ndarray:
    """How much pow(x, p) = exp2(p·log2 x) amplifies float32 error: one rounding per unit of the
    exponent |p·log2 x|, plus p times log2's absolute error (Vulkan allows 2^-21 for x in
    [0.5, 2]; lavapipe's is 2.5e-7 near 1, i.e. ~100 % relative) — 4p in units of EPS32."""
    x = np.clip(np.abs(np.asarray(x, np.float64)), 1e-38, None)
    p = np.asarray(p, np.float64)
    return 1.0 + np.abs(p * np.log2(x)) + p * 2.0**-21 / EPS32


def abs_err(got, want) -> float:
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    assert got.shape == want.shape, (got.shape, want.shape)
    assert np.isfinite(got).all(), "non-finite GPU result"
    return float(np.max(np.abs(got - want)))


def test_every_lib_function_is_tested():
    """A new function in lib/*.wgsl needs a test here (called in an evaluate() expression)."""
    from prepass.shaders.compose import SHADER_ROOT

    here = Path(__file__).read_text()
    names = {m for f in (SHADER_ROOT / "lib").glob("*.wgsl")
             for m in re.findall(r"^\s*fn\s+(\w+)\s*\(", f.read_text(), flags=re.M)}
    assert len(names) >= 26
    strings = re.findall(r'"[^"\n]*"', here)  # the WGSL expressions (and parametrized names)
    called = {m for t in strings for m in re.findall(r"\b(\w+)\(", t)} | {t.strip('"') for t in strings}
    untested = sorted(names - called)
    assert not untested, f"lib functions without a GPU test: {untested}"


# == lib/color.wgsl ================================================================
COLOR = "lib/color.wgsl"


def _colour_inputs(seed, lo, hi, edges):
    r = rng(seed)
    c = r.uniform(lo, hi, size=(N, 3))
    e = np.asarray(edges, np.float64).reshape(-1, 1).repeat(3, axis=1)
    return f32(np.concatenate([c, e]))


def test_srgb_to_linear(gpu):
    t = 0.04045
    c = _colour_inputs(1, -0.5, 1.5, [0.0, -0.0, 1.0, t, np.nextafter(np.float32(t), 1, dtype=np.float32),
                                      np.nextafter(np.float32(t), 0, dtype=np.float32), -0.2, -3.0, 10.0, 1e-8])
    c[:512] = f32(rng(101).uniform(0.5 * t, 2 * t, size=(512, 3)))  # dense around the segment switch
    got = run(gpu, COLOR, "vec4f(srgb_to_linear(a.xyz), 0.0)", a=c)[:, :3]
    want = ref.srgb_to_linear(c)
    err = rel_err(got, want, 1e-3)  # relative, absolute below 1e-3
    assert err < 2e-6, f"max err {err}"
    assert got[N, 0] == 0.0 and got[N + 1, 0] == 0.0
    assert abs(got[N + 2, 0] - 1.0) < 2e-7, "srgb 1 must decode to 1"


def test_linear_to_srgb(gpu):
    t = 0.0031308
    c = _colour_inputs(2, -0.5, 1.5, [0.0, -0.0, 1.0, t, np.nextafter(np.float32(t), 1, dtype=np.float32),
                                      np.nextafter(np.float32(t), 0, dtype=np.float32), -0.2, -3.0, 10.0, 1e-8])
    c[:512] = f32(rng(102).uniform(0.5 * t, 2 * t, size=(512, 3)))  # dense around the segment switch
    got = run(gpu, COLOR, "vec4f(linear_to_srgb(a.xyz), 0.0)", a=c)[:, :3]
    want = ref.linear_to_srgb(c)
    err = rel_err(got, want, 1e-3)
    assert err < 2e-6, f"max err {err}"
    neg = c < 0
    assert (got[neg] == 0.0).all(), "negative linear values must encode to exactly 0"
    assert got[N, 0] == 0.0
    assert abs(got[N + 2, 0] - 1.0) < 2e-7, "linear 1 must encode to 1"


def test_luminance(gpu):
    c = _colour_inputs(3, -2.0, 10.0, [0.0, 1.0, -1.0])
    got = run(gpu, COLOR, "vec4f(luminance(a.xyz))", a=c)[:, 0]
    want = ref.luminance(c)
    scale = np.abs(c.astype(np.float64)) @ ref.REC709  # size of the summed terms
    err = float(np.max(np.abs(got - want) / np.maximum(scale, 1e-30)))
    assert err < 4 * EPS32, f"max err {err}"
    assert got[N] == 0.0 and abs(got[N + 1] - 1.0) < 2 * EPS32, "Rec.709 weights must sum to 1"


def test_chroma(gpu):
    r = rng(4)
    c = r.uniform(0.0, 10.0, size=(N, 3)) * 10.0 ** r.uniform(-6, 3, size=(N, 1))
    edges = np.array([
        [0, 0, 0], [-0.0, 0, 0], [1e-22, 1e-22, 1e-22],  # luminance ≤ 1e-20 → white
        [-1, -2, -3], [1, -1, -0.1],  # negative luminance → white
        [2e-19, 1e-19, 5e-19], [1, 1, 1], [5, 0, 0],  # tiny but > 1e-20: still c / lum
    ])
    c = f32(np.concatenate([c, edges]))
    got = run(gpu, COLOR, "vec4f(chroma(a.xyz), 0.0)", a=c)[:, :3]
    want = ref.chroma(c)
    err = rel_err(got, want, 1e-3)
    assert err < 4 * EPS32, f"max err {err}"
    assert (got[N:N + 5] == 1.0).all(), "zero / negative luminance must give exactly white"
    assert abs_err(got[N + 6], [1, 1, 1]) < 4 * EPS32


@pytest.mark.parametrize("fn, matrix", [
    ("rgb_to_xyz", ref.RGB_TO_XYZ), ("xyz_to_rgb", ref.XYZ_TO_RGB),
    ("rgb_to_xyz_alt", ref.RGB_TO_XYZ_ALT), ("xyz_to_rgb_alt", ref.XYZ_TO_RGB_ALT),
])
def test_colour_matrices(gpu, fn, matrix):
    c = _colour_inputs(5, -1.0, 2.0, [0.0, 1.0])
    c[-3:] = np.eye(3, dtype=np.float32)  # the basis vectors: the GPU matrix's columns
    got = run(gpu, COLOR, f"vec4f({fn}(a.xyz), 0.0)", a=c)[:, :3]
    want = ref.apply_matrix(matrix, c)
    scale = ref.apply_matrix(np.abs(matrix), np.abs(c)).max(axis=1, keepdims=True)  # size of the summed terms
    err = float(np.max(np.abs(got - want) / np.maximum(scale, 1e-30)))
    assert err < 4 * EPS32, f"max err {err}"
    # the basis vectors read back the written table's columns, so no row/column mix-up
    cols = abs_err(got[-3:], np.asarray(matrix).T)
    assert cols < 2 * EPS32 * np.abs(matrix).max(), f"columns off by {cols}"


@pytest.mark.parametrize("fwd, inv, residual_bound", [
    # bounds: the row sums of |M⁻¹·M − I| of the published 4-digit tables (5.2e-4 and 4.4e-5,
    # see test_colour_matrix_pairs_are_inverse) plus float32 rounding
    ("rgb_to_xyz", "xyz_to_rgb", 6e-4),
    ("rgb_to_xyz_alt", "xyz_to_rgb_alt", 5e-5),
])
def test_rgb_xyz_round_trip(gpu, fwd, inv, residual_bound):
    c = _colour_inputs(6, 0.0, 1.0, [0.0, 1.0])
    got = run(gpu, COLOR, f"vec4f({inv}({fwd}(a.xyz)), 0.0)", a=c)[:, :3]
    err = abs_err(got, c)  # |c| ≤ 1
    assert err < residual_bound, f"max err {err}"
    # and it is exactly the two written tables composed (float32 rounding only)
    m_fwd = {"rgb_to_xyz": ref.RGB_TO_XYZ, "rgb_to_xyz_alt": ref.RGB_TO_XYZ_ALT}[fwd]
    m_inv = {"xyz_to_rgb": ref.XYZ_TO_RGB, "xyz_to_rgb_alt": ref.XYZ_TO_RGB_ALT}[inv]
    exact = abs_err(got, ref.apply_matrix(m_inv @ m_fwd, c))
    assert exact < 2e-6, f"max err {exact}"


def test_colour_matrix_pairs_are_inverse():
    """The tables as written are inverse pairs to their published 4-digit precision."""
    w3c = np.abs(ref.XYZ_TO_RGB @ ref.RGB_TO_XYZ - np.eye(3)).sum(axis=1).max()
    alt = np.abs(ref.XYZ_TO_RGB_ALT @ ref.RGB_TO_XYZ_ALT - np.eye(3)).sum(axis=1).max()
    assert w3c < 5.5e-4, f"W3C pair residual {w3c}"
    assert alt < 5e-5, f"alternative pair residual {alt}"
    # the first row of RGB→XYZ (W3C) is the Rec.709 luminance used by luminance()
    assert np.array_equal(ref.RGB_TO_XYZ[1], ref.REC709)


def test_tonemap_aces_fitted(gpu):
    r = rng(7)
    x = np.concatenate([r.uniform(-1.0, 4.0, size=(N // 2, 3)), 10.0 ** r.uniform(-4, 4, size=(N // 2, 3))])
    edges = [0.0, -0.0, -5.0, 1e-30, 1e6, 1e15]
    x = f32(np.concatenate([x, np.repeat(np.reshape(edges, (-1, 1)), 3, axis=1)]))
    got = run(gpu, COLOR, "vec4f(tonemap_aces_fitted(a.xyz), 0.0)", a=x)[:, :3]
    want = ref.tonemap_aces_fitted(x)
    err = abs_err(got, want)  # output in [0, 1]
    assert err < 5e-7, f"max err {err}"
    assert ((got >= 0.0) & (got <= 1.0)).all()
    assert (got[x <= 0] == 0.0).all(), "x ≤ 0 must map to exactly 0"
    assert (got[N + 4:] == 1.0).all(), "large x must clamp to exactly 1"


# == lib/normals.wgsl ==============================================================
NORMALS = "lib/normals.wgsl"
_S = np.sqrt(0.5)
EDGE_NORMALS = f32([
    [0, 0, 1], [0, 0, -1], [-0.0, 0.0, -1], [0.6, -0.8, -0.0],  # ±z poles (also with −0), equator at z = −0
    [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0],  # equator on the axes (z = 0 exactly)
    [_S, _S, 0], [-_S, _S, 0], [_S, -_S, 0], [-_S, -_S, 0],  # equator between the axes
    [0.6, 0, -0.8], [-0.6, 0, -0.8], [0, 0.6, -0.8], [0, -0.6, -0.8],  # fold edges (x = 0 or y = 0, z < 0)
    [0.6, 0, 0.8], [0, -0.6, 0.8],
    [1 / 3 ** 0.5] * 3, [-(1 / 3 ** 0.5)] * 3,  # octahedron face centres
])


def test_oct_sign(gpu):
    v = f32(np.concatenate([rng(8).uniform(-2, 2, size=(N, 2)),
                            [[0.0, -0.0], [-0.0, 0.0], [1e-38, -1e-38], [-5, 5]]]))
    got = run(gpu, NORMALS, "vec4f(oct_sign(a.xy), 0.0, 0.0)", a=v)[:, :2]
    want = np.where(v >= 0, 1.0, -1.0)  # ±0 → +1
    assert np.array_equal(got, want), "oct_sign must be exactly ±1 (+1 for ±0)"


def test_oct_encode(gpu):
    n = np.concatenate([units(rng(9), N), EDGE_NORMALS])
    got = run(gpu, NORMALS, "vec4f(oct_encode(a.xyz), 0.0, 0.0)", a=n)[:, :2]
    want = ref.oct_encode(n)
    err = abs_err(got, want)
    assert err < 2.5e-7, f"max err {err}"
    assert (np.abs(got) <= 1.0).all()
    e = got[N:]
    assert np.array_equal(e[0], [0, 0]) and np.array_equal(np.abs(e[1]), [1, 1]), "poles: +z → (0,0), −z → corner"
    assert np.allclose(np.abs(e[4:12]).sum(axis=1), 1.0, atol=2e-7), "equator → the diamond |u|+|v| = 1"
    assert np.allclose(np.abs(e[12:16]).max(axis=1), 1.0, atol=2e-7), "lower fold edges → the square's border"


def test_oct_decode(gpu):
    r = rng(10)
    e = r.uniform(-1, 1, size=(N, 2))
    t = r.uniform(-1, 1, size=64)
    one = np.ones_like(t)
    border = np.concatenate([  # the square's border: the fold seams of the lower hemisphere
        np.column_stack([one, t]), np.column_stack([-one, t]), np.column_stack([t, one]), np.column_stack([t, -one])])
    mirrored = np.where(np.abs(border) == 1, border, -border)  # (±1, t) ↔ (±1, −t): the other side of a seam
    diamond = np.column_stack([t, (1 - np.abs(t)) * np.sign(r.uniform(-1, 1, 64))])  # |u|+|v| = 1: the equator
    poles = [[0, 0], [-0.0, -0.0], [1, 1], [-1, 1], [1, -1], [-1, -1], [1, 0], [-1, 0], [0, 1], [0, -1]]
    e = f32(np.concatenate([e, poles, border, mirrored, diamond]))
    got = run(gpu, NORMALS, "vec4f(oct_decode(a.xy), 0.0)", a=e)[:, :3]
    want = ref.oct_decode(e)
    err = abs_err(got, want)
    assert err < 2.5e-7, f"max err {err}"
    norm_err = abs_err(np.linalg.norm(got, axis=1), np.ones(len(got)))
    assert norm_err < 3e-7, f"max |n| − 1 {norm_err}"
    g = got[N:]
    assert np.array_equal(g[:2], [[0, 0, 1]] * 2) and np.array_equal(g[2:6], [[0, 0, -1]] * 4), "poles"
    assert np.array_equal(g[6:10], [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]), "equator on the axes"
    b = 10
    seam = abs_err(g[b:b + 256], g[b + 256:b + 512])
    assert seam < 2e-7, f"the two sides of a fold seam differ by {seam}"
    # the seams decode onto the meridians y = 0 / x = 0 (exactly for (±1, t); (t, ±1) rounds 1 − |t| − 1)
    off = max(np.abs(g[b:b + 128, 1]).max(), np.abs(g[b + 128:b + 256, 0]).max())
    assert off < 1e-7, f"seam normals off their meridian by {off}"
    assert np.abs(g[b + 512:, 2]).max() < 2e-7, "the diamond must decode onto the equator"


def test_oct_round_trip(gpu):
    n = np.concatenate([units(rng(11), N), EDGE_NORMALS])
    got = run(gpu, NORMALS, "vec4f(oct_decode(oct_encode(a.xyz)), 0.0)", a=n)[:, :3]
    err = abs_err(got, n)
    assert err < 1e-6, f"max err {err}"


def test_oct_decode_np_matches_wgsl(gpu):
    r = rng(12)
    e = f32(np.concatenate([r.uniform(-1, 1, size=(N, 2)),
                            [[0, 0], [1, 1], [-1, -1], [1, -0.3], [1, 0.3], [0.5, 0.5], [-0.0, 0.0]]]))
    got = run(gpu, NORMALS, "vec4f(oct_decode(a.xy), 0.0)", a=e)[:, :3]
    mine = oct_decode_np(e)
    assert mine.dtype == np.float32
    err = abs_err(got, mine)
    assert err < 2 * EPS32, f"max err {err}"  # both float32; only the rounding of the normalisation differs


def test_safe_normalize(gpu):
    r = rng(13)
    u = units(r, N)
    v = u * 10.0 ** r.uniform(-10, 10, size=(N, 1))
    edges = np.array([[0, 0, 0], [-0.0, 0, 0], [1e-13, 0, 0], [0, 3e-13, -3e-13],  # |v|² ≤ 1e-24 → fallback
                      [1e-11, 0, 0], [0, -2e-12, 0], [1e18, -1e18, 1e18], [3, 4, 0]])
    v = f32(np.concatenate([v, edges]))
    fb = units(r, len(v))
    got = run(gpu, NORMALS, "vec4f(safe_normalize(a.xyz, b.xyz), 0.0)", a=v, b=fb)[:, :3]
    want = ref.safe_normalize(v, fb)
    err = abs_err(got, want)  # unit vectors
    assert err < 4e-7, f"max err {err}"
    assert np.array_equal(got[N:N + 4], fb[N:N + 4]), "(near-)zero vectors must return the fallback exactly"
    assert abs_err(got[N + 4:N + 6], [[1, 0, 0], [0, -1, 0]]) < 2e-7


# == lib/view.wgsl =================================================================
VIEW = "lib/view.wgsl"


def test_clip_to_uv(gpu):
    r = rng(14)
    clip = r.uniform(-10, 10, size=(N, 4))
    clip[:, 3] = np.where(r.random(N) < 0.8, 1, -1) * r.uniform(0.1, 10, size=N)
    edges = np.array([[-1, -1, 0, 1], [1, 1, 0, 1], [0, 0, 0.5, 1], [-2, 2, 1, 2], [3, -1, 0, 1]])
    clip = f32(np.concatenate([clip, edges]))
    got = run(gpu, VIEW, "vec4f(clip_to_uv(a), 0.0, 0.0)", a=clip)[:, :2]
    want = ref.clip_to_uv(clip)
    ndc = np.abs(clip[:, :2].astype(np.float64) / clip[:, 3:4])
    err = float(np.max(np.abs(got - want) / (1.0 + ndc)))  # absolute for |ndc| ≤ 1, relative beyond
    assert err < 2 * EPS32, f"max err {err}"
    corners = got[N:]
    assert np.array_equal(corners[:3], [[0, 1], [1, 0], [0.5, 0.5]]), "NDC (−1,−1) → uv (0,1), v points down"


def _random_projections(r, n):
    """Per-row infinite reverse-Z projections (random fov, aspect, near) and their inverses."""
    fov = r.uniform(20, 120, size=n)
    aspect = r.uniform(0.5, 2.5, size=n)
    near = 10.0 ** r.uniform(-3, 0, size=n)
    proj = np.stack([perspective_reverse_z(f, a, z) for f, a, z in zip(fov, aspect, near)])
    return proj, fov, aspect, near


def test_view_position_from_depth(gpu):
    r = rng(15)
    proj, fov, aspect, near = _random_projections(r, N)
    # view points inside each frustum: −z from near to 1e4·near, x, y within the view
    z = -near * 10.0 ** r.uniform(0, 4, size=N)
    ty = np.tan(np.radians(fov) / 2)
    p = np.column_stack([r.uniform(-1, 1, N) * ty * aspect * -z, r.uniform(-1, 1, N) * ty * -z, z])
    p[:8] *= (near[:8] / -p[:8, 2])[:, None]  # slid along their rays onto the near plane: depth 1
    p[8:16, :2] = np.column_stack([ty * aspect, -ty])[8:16] * -p[8:16, 2:3]  # the frustum's corner edge: uv (1, 1)
    clip = np.einsum("nij,nj->ni", proj, np.column_stack([p, np.ones(N)]))
    uv = ref.clip_to_uv(clip)
    depth = clip[:, 2] / clip[:, 3]
    assert np.allclose(depth, near / -p[:, 2]) and np.allclose(depth[:8], 1.0)
    assert np.allclose(uv[8:16], 1.0) and (uv >= -1e-12).all() and (uv <= 1 + 1e-12).all()
    inv = f32(np.linalg.inv(proj))
    q = f32(np.column_stack([uv, depth]))
    cols = {f"c{j}": inv[:, :, j] for j in range(4)}  # WGSL mat4x4f(c0, c1, c2, c3) takes columns
    got = run(gpu, VIEW, "vec4f(view_position_from_depth(q.xy, q.z, mat4x4f(c0, c1, c2, c3)), 0.0)",
              q=q, **cols)[:, :3]
    want = ref.view_position_from_depth(q[:, :2], q[:, 2], inv)
    scale = np.linalg.norm(want, axis=1, keepdims=True)
    err = float(np.max(np.abs(got - want) / scale))  # relative to the distance from the eye
    assert err < 4e-7, f"max err {err}"
    # and the reconstruction finds the projected points again (float32 uv/depth/matrix quantisation)
    back = float(np.max(np.abs(got - p) / np.linalg.norm(p, axis=1, keepdims=True)))
    assert back < 1e-6, f"max reconstruction err {back}"
    assert np.allclose(got[:8, 2], -near[:8], rtol=1e-6), "depth 1 is the near plane"


def test_linear_depth(gpu):
    r = rng(16)
    depth = np.concatenate([10.0 ** r.uniform(-8, 0, size=N), [1.0, 0.0, -0.0, 1e-31, 1e-30, 0.5]])
    near = np.concatenate([10.0 ** r.uniform(-3, 1, size=N), [0.1, 0.1, 0.1, 0.1, 0.1, 2.0]])
    a = f32(np.column_stack([depth, near]))
    got = run(gpu, VIEW, "vec4f(linear_depth(a.x, a.y))", a=a)[:, 0]
    want = ref.linear_depth(a[:, 0], a[:, 1])
    err = rel_err(got, want, 0.0)
    assert err < 3 * EPS32, f"max err {err}"
    assert abs(got[N] - 0.1) <= 0.1 * EPS32 and abs(got[N + 5] - 4.0) <= 4.0 * EPS32
    assert (np.abs(got[N + 1:N + 4] / 1e29 - 1) < 4 * EPS32).all(), "depth ≤ 1e-30 (background) is clamped"


# == lib/lighting.wgsl =============================================================
LIGHTING = "lib/lighting.wgsl"


def test_attenuation_point(gpu):
    r = rng(17)
    light_range = 10.0 ** r.uniform(-1, 2, size=N)
    d = light_range * r.uniform(0, 1.3, size=N)
    edges_d = [0.0, 5.0, 5.0, 7.5, 1e-3, 0.01, 0.02, 4.999, 1e6]
    edges_r = [5.0, 5.0, 4.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
    a = f32(np.column_stack([np.concatenate([d, edges_d]), np.concatenate([light_range, edges_r])]))
    got = run(gpu, LIGHTING, "vec4f(attenuation_point(a.x, a.y))", a=a)[:, 0]
    want = ref.attenuation_point(a[:, 0], a[:, 1])
    envelope = 1.0 / np.maximum(a[:, 0].astype(np.float64) ** 2, 1e-4)  # the un-windowed inverse square
    err = float(np.max(np.abs(got - want) / envelope))
    assert err < 5e-7, f"max err {err}"  # relative to the inverse-square envelope
    e = got[N:]
    assert e[0] == np.float32(1e4), "d = 0 gives 1 / 1e-4"
    assert e[1] * 25.0 < 1e-12, "d = range gives 0"
    assert (got[a[:, 0] > a[:, 1] * (1 + 1e-6)] == 0.0).all(), "d > range must give exactly 0"
    assert e[4] == np.float32(1e4) and abs(e[5] - 1e4) < 1e4 * 4 * EPS32, "d² clamped to 1e-4 below d = 0.01"
    # the scene-side reference (prepass.scene.lights) is the same function
    from prepass.scene import lights

    assert np.allclose(lights.attenuation_point(a[:, 0], a[:, 1]), want, rtol=1e-12, atol=0)


def test_attenuation_spot(gpu):
    r = rng(18)
    light_range = 10.0 ** r.uniform(-1, 2, size=N)
    d = light_range * r.uniform(0, 1.1, size=N)
    outer = r.uniform(1, 89, size=N)
    inner = outer * r.uniform(0, 0.99, size=N)
    cos_inner, cos_outer = np.cos(np.radians(inner)), np.cos(np.radians(outer))
    cos_angle = r.uniform(cos_outer - 0.1, 1.0)
    a = f32(np.column_stack([d, light_range, cos_angle]))
    b = f32(np.column_stack([cos_inner, cos_outer]))
    # cos_angle exactly at the inner and the outer cone, and outside the cone
    k = 256
    a[:k, 2], a[k:2 * k, 2] = b[:k, 0], b[k:2 * k, 1]
    a[2 * k:3 * k, 2] = b[2 * k:3 * k, 1] - f32(r.uniform(1e-6, 0.5, k))
    a[3 * k, 0] = 0.0  # d = 0 inside the cone
    a[3 * k, 2] = 1.0
    got = run(gpu, LIGHTING, "vec4f(attenuation_spot(a.x, a.y, a.z, b.x, b.y))", a=a, b=b)[:, 0]
    want = ref.attenuation_spot(a[:, 0], a[:, 1], a[:, 2], b[:, 0], b[:, 1])
    point = ref.attenuation_point(a[:, 0], a[:, 1])
    envelope = 1.0 / np.maximum(a[:, 0].astype(np.float64) ** 2, 1e-4)
    err = float(np.max(np.abs(got - want) / envelope))
    assert err < 5e-7, f"max err {err}"
    at_inner = float(np.max(np.abs(got[:k] - point[:k]) / envelope[:k]))
    assert at_inner < 5e-7, f"cos_angle = cos_inner must give the point attenuation, err {at_inner}"
    assert (got[k:3 * k] == 0.0).all(), "cos_angle ≤ cos_outer must give exactly 0"
    assert got[3 * k] == np.float32(1e4)


def test_specular_lobe(gpu):
    r = rng(19)
    x = r.uniform(-1, 1, size=N)
    x[: N // 2] = 1.0 - 10.0 ** r.uniform(-7, 0, size=N // 2)  # the peak, where high powers live
    power = 10.0 ** r.uniform(0, 3.3, size=N)  # 1 … 2000
    edges = [[0.0, 8.0], [-0.0, 8.0], [-1e-30, 1.0], [-0.5, 32.0], [1.0, 1000.0], [1.0, 1.0], [1e-30, 2.0]]
    a = f32(np.concatenate([np.column_stack([x, power]), edges]))
    got = run(gpu, LIGHTING, "vec4f(specular_lobe(a.x, a.y))", a=a)[:, 0]
    want = ref.specular_lobe(a[:, 0], a[:, 1])
    err = float(np.max(np.abs(got - want) / (np.maximum(want, 1e-30) * pow_growth(a[:, 0], a[:, 1]))))
    assert err < 2 * EPS32, f"max err {err} (relative, per unit of pow_growth)"
    e = got[N:]
    assert (e[:4] == 0.0).all(), "N·H ≤ 0 gives exactly 0"
    assert e[4] == 1.0 and e[5] == 1.0, "N·H = 1 gives exactly 1"


def test_blinn_phong_norm(gpu):
    p = f32(np.concatenate([10.0 ** rng(20).uniform(0, 4, size=N), [0.0, 1.0, 8.0]]))
    got = run(gpu, LIGHTING, "vec4f(blinn_phong_norm(a.x), PI, 0.0, 0.0)", a=p)
    want = ref.blinn_phong_norm(p)
    err = rel_err(got[:, 0], want, 0.0)
    assert err < 3 * EPS32, f"max err {err}"
    assert got[0, 1] == np.float32(np.pi), "PI must be π rounded to f32"
    assert abs(got[N, 0] - 1 / np.pi) < 2 * EPS32


def _shading_inputs(seed):
    """n, l, v unit vectors (random, then the N·L ≤ 0 and N·H ≤ 0 cases), E, albedo, specular, power."""
    r = rng(seed)
    n, l, v = units(r, N), units(r, N), units(r, N)
    l = np.where((np.sum(n * l, axis=1) < 0)[:, None] & (r.random((N, 1)) < 0.7), -l, l)  # mostly lit
    z, x = [0, 0, 1], [1, 0, 0]
    s = np.sqrt(0.5)
    edge_n = [z, z, z, z, z, z]
    edge_l = [x, [0, 0, -1], [0.6, 0, 0.8], [0.6, 0, 0.8], [0, 0, 1], [s, 0, s]]
    edge_v = [z, z, [0, 0.6, -0.8], [0, 0.43588989, -0.9], [0, 0, 1], [-s, 0, s]]
    # N·L = 0, N·L < 0, N·H = 0 with N·L > 0, N·H < 0 with N·L > 0, all along N, mirror (h = n)
    n = f32(np.concatenate([n, edge_n]))
    l = f32(np.concatenate([l, edge_l]))
    v = f32(np.concatenate([v, edge_v]))
    m = len(n)
    e = f32(r.uniform(0, 10, size=(m, 3)))
    albedo = f32(r.uniform(0, 1, size=(m, 3)))
    specular = f32(r.uniform(0, 1, size=(m, 3)))
    power = f32(10.0 ** r.uniform(0, 2.7, size=m))  # 1 … 500
    return n, l, v, e, albedo, specular, power


def _lobe_and_growth(n, l, v, power):
    nh = np.nan_to_num(np.sum(n * ref._half(l, v), axis=1), nan=0.0)  # l = −v (no h) only where N·L ≤ 0
    return ref.specular_lobe(nh, power), pow_growth(nh, power)


def test_blinn_phong(gpu):
    n, l, v, e, albedo, specular, power = _shading_inputs(21)
    got = run(gpu, LIGHTING, "vec4f(blinn_phong(n.xyz, l.xyz, v.xyz, e.xyz, albedo.xyz, specular.xyz, n.w), 0.0)",
              n=np.column_stack([n, power]), l=l, v=v, e=e, albedo=albedo, specular=specular)[:, :3]
    want = ref.blinn_phong(n, l, v, e, albedo, specular, power)
    # error scale: E × the two BRDF terms, the specular one amplified by pow's error growth
    lobe, grow = _lobe_and_growth(n, l, v, power)
    scale = e * (albedo / np.pi + specular * (ref.blinn_phong_norm(power) * lobe * grow)[:, None])
    err = float(np.max(np.abs(got - want) / np.maximum(scale, 1e-30)))
    assert err < 4 * EPS32, f"max err {err} (relative to the terms' size)"
    k = N
    assert (got[k:k + 2] == 0.0).all(), "N·L ≤ 0 gives exactly 0"
    diffuse_only = e[k + 2:k + 4] * np.sum(n[k + 2:k + 4] * l[k + 2:k + 4], axis=1)[:, None] * albedo[k + 2:k + 4] / np.pi
    assert rel_err(got[k + 2:k + 4], diffuse_only, 1e-30) < 1e-6, "N·H ≤ 0: no specular"


def test_lpp_light_term(gpu):
    n, l, v, e, _, _, power = _shading_inputs(22)
    got = run(gpu, LIGHTING, "lpp_light_term(n.xyz, l.xyz, v.xyz, e.xyz, n.w)",
              n=np.column_stack([n, power]), l=l, v=v, e=e)
    want = ref.lpp_light_term(n, l, v, e, power)
    lobe, grow = _lobe_and_growth(n, l, v, power)
    scale = np.column_stack([e, ref.luminance(e) * lobe * grow])
    err = float(np.max(np.abs(got - want) / np.maximum(scale, 1e-30)))
    assert err < 4 * EPS32, f"max err {err} (relative to the terms' size)"
    k = N
    assert (got[k:k + 2] == 0.0).all(), "N·L ≤ 0 gives exactly 0"
    assert (got[k + 2:k + 4, 3] == 0.0).all() and (got[k + 2:k + 4, :3] > 0).all(), "N·H ≤ 0: a = 0, rgb lit"
    assert rel_err(got[k + 4], np.append(e[k + 4], ref.luminance(e[k + 4])), 1e-30) < 4 * EPS32, "l = v = n"


def test_lpp_blinn_phong(gpu):
    r = rng(23)
    light = np.column_stack([r.uniform(0, 20, size=(N, 3)), r.uniform(0, 20, size=N)])
    light[:16] = 0.0  # no light: ambient only (chroma of black is white, times a = 0)
    light[16:32, :3] = 0.0  # a without colour (several lights' approximation): white specular
    light = f32(light)
    ambient, albedo = f32(r.uniform(0, 0.5, size=(N, 3))), f32(r.uniform(0, 1, size=(N, 3)))
    specular = f32(r.uniform(0, 1, size=(N, 3)))
    power = f32(10.0 ** r.uniform(0, 3, size=N))
    got = run(gpu, LIGHTING, "vec4f(lpp_blinn_phong(light, ambient.xyz, albedo.xyz, s.xyz, s.w), 0.0)",
              light=light, ambient=ambient, albedo=albedo, s=np.column_stack([specular, power]))[:, :3]
    want = ref.lpp_blinn_phong(light, ambient, albedo, specular, power)
    # error scale: the size of the three terms that were summed
    scale = (ambient * albedo + albedo * light[:, :3] / np.pi
             + specular * (ref.blinn_phong_norm(power) * light[:, 3])[:, None] * ref.chroma(light[:, :3]))
    err = float(np.max(np.abs(got - want) / np.maximum(scale, 1e-30)))
    assert err < 5 * EPS32, f"max err {err}"
    assert rel_err(got[:16], ambient[:16] * albedo[:16], 1e-30) < 2 * EPS32


# == lib/fullscreen.wgsl ===========================================================
def test_fullscreen_position(gpu):
    r = rng(24)
    vi = np.tile([0, 1, 2], 400)
    depth = r.uniform(0, 1, size=len(vi))
    depth[:6] = [0, 0, 0, 1, 1, 1]
    a = f32(np.column_stack([vi, depth]))
    got = run(gpu, "lib/fullscreen.wgsl", "fullscreen_position(u32(a.x), a.y)", a=a)
    want = ref.fullscreen_position(vi, a[:, 1])
    assert np.array_equal(got, want), f"max err {abs_err(got, want)}"  # exact: small integers
    tri = want[:3, :2]
    (ux, uy), (wx, wy) = tri[1] - tri[0], tri[2] - tri[0]
    area2 = ux * wy - uy * wx
    assert area2 > 0, "counter-clockwise"


# == lib/instance.wgsl =============================================================
INSTANCE_PRELUDE = """
fn make_instance(m0: vec4f, m1: vec4f, m2: vec4f, m3: vec4f, nx: vec4f, ny: vec4f, nz: vec4f) -> Instance {
    return Instance(mat4x4f(m0, m1, m2, m3), nx, ny, nz, vec4f(0.5), vec4f(1.0, 1.0, 1.0, 32.0));
}
"""


def _random_models(r, n):
    """Random affine object→world matrices (rotation·scale, shear, translation), row-major (n, 4, 4)."""
    m = np.zeros((n, 4, 4))
    m[:, :3, :3] = r.normal(size=(n, 3, 3)) * 10.0 ** r.uniform(-1, 1, size=(n, 1, 1))
    m[:, :3, 3] = r.uniform(-100, 100, size=(n, 3))
    m[:, 3, 3] = 1.0
    m[: n // 4, 3, :] = r.normal(size=(n // 4, 4))  # and some projective ones: the full 4×4 is used
    return m


def test_instance_world_position(gpu):
    r = rng(25)
    m = f32(_random_models(r, N))
    p = f32(r.uniform(-10, 10, size=(N, 3)))
    cols = {f"m{j}": m[:, :, j] for j in range(4)}
    zero = np.zeros((N, 4), np.float32)
    got = run(gpu, "lib/instance.wgsl", "instance_world_position(make_instance(m0, m1, m2, m3, z, z, z), p.xyz)",
              INSTANCE_PRELUDE, p=p, z=zero, **cols)
    want = ref.transform_points(m, p)
    scale = np.einsum("nij,nj->ni", np.abs(m.astype(np.float64)), np.column_stack([np.abs(p), np.ones(N)]))
    err = float(np.max(np.abs(got - want) / scale))  # relative to the size of the summed terms
    assert err < 4 * EPS32, f"max err {err}"


def test_instance_world_normal(gpu):
    r = rng(26)
    m = _random_models(r, N)[:, :3, :3]
    # the normal matrix as the renderer packs it: cofactor of the 3×3 (inverse-transpose × det), sign-corrected
    cof = np.linalg.inv(m).transpose(0, 2, 1) * np.abs(np.linalg.det(m))[:, None, None]
    cof = f32(cof)
    nrm = units(r, N)
    cols = {k: np.column_stack([cof[:, :, j], np.zeros(N)]) for j, k in enumerate(("nx", "ny", "nz"))}
    zero = np.zeros((N, 4), np.float32)
    got = run(gpu, "lib/instance.wgsl",
              "vec4f(instance_world_normal(make_instance(z, z, z, z, nx, ny, nz), n.xyz), 0.0)",
              INSTANCE_PRELUDE, n=nrm, z=zero, **cols)[:, :3]
    want = ref.transform_vectors(cof, nrm)
    scale = np.einsum("nij,nj->ni", np.abs(cof.astype(np.float64)), np.abs(nrm))
    err = float(np.max(np.abs(got - want) / scale))
    assert err < 4 * EPS32, f"max err {err}"
    # the transformed normal stays perpendicular to transformed tangents (what the matrix is for)
    t = np.cross(nrm, r.normal(size=(N, 3)))
    wt = np.einsum("nij,nj->ni", m, t)
    cosang = np.sum(got * wt, axis=1) / (np.linalg.norm(got, axis=1) * np.linalg.norm(wt, axis=1))
    assert np.abs(cosang).max() < 1e-4
