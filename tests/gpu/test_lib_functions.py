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

from prepass.renderers.base import oct_decode_np, oct_decode_u16_np  # noqa: E402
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
    here += "".join(p.read_text() for p in sorted(Path(__file__).parent.glob("test_postfx*.py")))  # PostFX lib tests
    here += "".join(p.read_text() for p in sorted(Path(__file__).parent.glob("test_shadows*.py")))  # shadow lib tests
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


# -- lib/normals.wgsl: the G-buffer's 16-bit codes ------------------------------------
# The largest angular error round-to-nearest 16-bit octahedral codes can have: each component
# of e is off by at most half a step (1/65535), |δe| ≤ √2/65535, and the octahedral map
# stretches by at most 3 (at the face centres ±(1, 1, 1)/√3, along e's diagonal). The float64
# reference quantizer reaches 6.44e-5 rad there; 5e-5 rad is not attainable with these codes.
OCT_U16_MAX_ANGLE = 3.0 * np.sqrt(2.0) / 65535.0  # 6.47e-5 rad


def test_oct_encode_u16(gpu):
    n = np.concatenate([units(rng(41), N), EDGE_NORMALS])
    got = run(gpu, NORMALS, "vec4f(oct_encode(a.xyz), vec2f(oct_encode_u16(a.xyz)))", a=n)
    e32, q = f32(got[:, :2]), got[:, 2:]
    assert np.array_equal(q, np.round(q)) and (q >= 0).all() and (q <= 65535).all(), "codes are integers in [0, 65535]"
    # exactly the quantizer applied to the GPU's own float32 oct_encode, in float32 arithmetic
    assert np.array_equal(q, ref.oct_encode_u16(e32, np.float32)), "quantization differs from round((e+1)/2·65535)"
    # against the float64 reference: equal, except for one step where float32 rounding of e
    # decided a near-tie (|fraction − ½| below 6e-8 relative · 65535 ≈ 0.004)
    want = ref.oct_encode_u16(n)
    x = (np.clip(ref.oct_encode(n), -1, 1) + 1) / 2 * 65535
    near_tie = np.abs(x - np.floor(x) - 0.5) < 0.01
    diff = np.abs(q - want)
    assert diff.max() <= 1 and not (diff[~near_tie] > 0).any(), f"{int((diff > 0).sum())} codes off"
    assert (diff > 0).mean() < 0.01
    e = q[N:]
    assert np.array_equal(e[0], [32768, 32768]), "+z: e = (0, 0) → the tie 32767.5 rounds to even"
    assert np.array_equal(np.minimum(e[1], 65535 - e[1]), [0, 0]), "−z: a corner of the square"


def test_oct_decode_u16(gpu):
    r = rng(42)
    q = r.integers(0, 65536, size=(N, 2))
    t = r.integers(0, 65536, size=64)
    lo, hi = np.zeros_like(t), np.full_like(t, 65535)
    border = np.concatenate([np.column_stack([lo, t]), np.column_stack([hi, t]),
                             np.column_stack([t, lo]), np.column_stack([t, hi])])
    corners = [[0, 0], [0, 65535], [65535, 0], [65535, 65535], [32767, 32767], [32768, 32768], [32767, 32768]]
    q = f32(np.concatenate([q, border, corners]))
    got = run(gpu, NORMALS, "vec4f(oct_decode_u16(vec2u(a.xy)), 0.0)", a=q)[:, :3]
    want = ref.oct_decode_u16(q)
    err = abs_err(got, want)
    assert err < 3e-7, f"max err {err}"
    assert abs_err(np.linalg.norm(got, axis=1), np.ones(len(got))) < 3e-7
    c = got[-7:]
    assert np.array_equal(c[:4], [[0, 0, -1]] * 4), "the square's corners are −z"
    assert (c[4:, 2] > 1 - 1e-9).all(), "the middle codes are +z (to 1.5e-5 rad)"
    # and the numpy mirror the renderers decode geometry.normals with agrees
    mine = oct_decode_u16_np(q.astype(np.uint16))
    assert mine.dtype == np.float32
    assert abs_err(got, mine) < 2 * EPS32


def test_oct_u16_round_trip(gpu):
    # normal → code → normal: within the quantization's worst case, and (float32 noise aside) exactly
    # the float64 reference quantizer's normal
    n = np.concatenate([units(rng(43), N), EDGE_NORMALS])
    got = run(gpu, NORMALS, "vec4f(oct_decode_u16(oct_encode_u16(a.xyz)), 0.0)", a=n)[:, :3]
    angle = ref.angle_between(got, n)
    assert angle.max() <= OCT_U16_MAX_ANGLE + 4e-7, f"max angle {angle.max()} rad"
    want = ref.oct_decode_u16(ref.oct_encode_u16(n))
    codes_agree = (ref.oct_encode_u16(n) == ref.oct_encode_u16(
        run(gpu, NORMALS, "vec4f(oct_encode(a.xyz), 0.0, 0.0)", a=n)[:, :2].astype(np.float32), np.float32)).all(axis=1)
    assert codes_agree.mean() > 0.99
    assert abs_err(got[codes_agree], want[codes_agree]) < 3e-7
    # code → normal → code is the identity inside the square; on its border (the lower
    # hemisphere's fold seams, where two codes mean the same normal) it may give the mirror code
    r = rng(44)
    q = r.integers(1, 65535, size=(N, 2))
    t = r.integers(0, 65536, size=256)
    edge = np.concatenate([np.column_stack([np.zeros_like(t), t]), np.column_stack([t, np.full_like(t, 65535)])])
    q = f32(np.concatenate([q, edge]))
    back = run(gpu, NORMALS, "vec4f(vec2f(oct_encode_u16(oct_decode_u16(vec2u(a.xy)))), 0.0, 0.0)", a=q)[:, :2]
    assert np.array_equal(back[:N], q[:N]), "interior codes must survive decode → encode"
    mirror = np.where((q[N:] == 0) | (q[N:] == 65535), q[N:], 65535 - q[N:])
    assert ((back[N:] == q[N:]) | (back[N:] == mirror)).all(axis=1).all()
    assert abs_err(ref.oct_decode_u16(back[N:]), ref.oct_decode_u16(q[N:])) < 1e-12, "the seam's codes alias"


def test_encode_power(gpu):
    # every multiple of 1/16 the format holds, ties (odd multiples of 1/32), random powers, clamping
    k = np.arange(65536)
    r = rng(45)
    ties = (2 * r.integers(0, 65535, size=512) + 1) / 32.0
    edges = [0.0, -0.0, -1.0, -1e30, -np.inf, 4095.9375, 4095.96875, 4096.0, 1e30, np.inf, 1.0 / 64, 1e-30]
    p = f32(np.concatenate([k / 16.0, ties, r.uniform(0, 4096, size=N), 10.0 ** r.uniform(-3, 3.6, size=N), edges]))
    got = run(gpu, NORMALS, "vec4f(f32(encode_power(a.x)), decode_power(encode_power(a.x)), 0.0, 0.0)", a=p)
    want = ref.encode_power(p)
    assert np.array_equal(got[:, 0], want), f"{int((got[:, 0] != want).sum())} codes differ"
    assert np.array_equal(got[:65536, 0], k), "each multiple of 1/16 has its own code"
    assert np.array_equal(got[:65536, 1], k / 16.0), "multiples of 1/16 round-trip exactly"
    assert (got[65536:65536 + 512, 0] % 2 == 0).all(), "ties round to even"
    e = got[-len(edges):, 0]
    assert np.array_equal(e, [0, 0, 0, 0, 0, 65535, 65535, 65535, 65535, 65535, 0, 0]), "clamped to [0, 4095.9375]"
    inside = (p >= 0) & (p <= ref.POWER_MAX)
    assert np.abs(got[inside, 1] - p[inside]).max() <= 1.0 / 32, "within half a step"


def test_decode_power(gpu):
    q = f32(np.arange(65536))
    got = run(gpu, NORMALS, "vec4f(decode_power(u32(a.x)), f32(encode_power(decode_power(u32(a.x)))), 0.0, 0.0)", a=q)
    assert np.array_equal(got[:, 0], ref.decode_power(q)), "q / 16 exactly"
    assert np.array_equal(got[:, 1], q), "encode ∘ decode is the identity on every code"
    assert got[-1, 0] == ref.POWER_MAX == 4095.9375


# -- lib/normals.wgsl: normal maps -------------------------------------------------------
def _tangent_normals(r, n):
    """Unit tangent-space normals of the upper hemisphere (z > 0), from grazing to straight up."""
    v = units(r, n).astype(np.float64)
    v[:, 2] = np.abs(v[:, 2])
    v[: n // 8, 2] *= 1e-2  # near the tangent plane: steep slopes
    return f32(v / np.linalg.norm(v, axis=1, keepdims=True))


def test_tangent_to_derivative(gpu):
    n = np.concatenate([_tangent_normals(rng(51), N), [[0, 0, 1], [0.6, 0, 0.8], [1, 0, 0], [0, -1, 0],
                                                       [0.6, 0.8, -0.0], [0.8, 0, -0.6]]])
    n = f32(n)
    got = run(gpu, NORMALS, "vec4f(tangent_to_derivative(a.xyz), 0.0, 0.0)", a=n)[:, :2]
    want = ref.tangent_to_derivative(n)
    scale = np.abs(want).max(axis=1, keepdims=True)  # one division per component
    err = float(np.max(np.abs(got - want) / np.maximum(scale, 1e-30)))
    assert err < 3 * EPS32, f"max err {err} (relative)"
    e = got[N:]
    assert np.array_equal(e[0], [0, 0]) and abs_err(e[1], [-0.75, 0]) < 2 * EPS32
    clamped = -n[N + 2:, :2].astype(np.float64) / np.float32(1e-4)
    assert rel_err(e[2:], clamped, 1.0) < 2 * EPS32, "n_z ≤ 1e-4 is clamped to 1e-4"


def test_derivative_to_tangent(gpu):
    r = rng(52)
    d = r.normal(size=(N, 2)) * 10.0 ** r.uniform(-4, 3, size=(N, 1))
    d = f32(np.concatenate([d, [[0, 0], [-0.0, 0], [1e4, -1e4], [0.75, 0], [3e38, 1e30], [-1e25, 2e25]]]))
    got = run(gpu, NORMALS, "vec4f(derivative_to_tangent(a.xy), 0.0)", a=d)[:, :3]
    want = ref.derivative_to_tangent(d)  # (the last two: slopes whose squares leave float32)
    err = abs_err(got, want)
    assert err < 4e-7, f"max err {err}"
    assert (got[:, 2] > 0).all(), "always the upper hemisphere"
    assert np.array_equal(got[N:N + 2], [[0, 0, 1]] * 2) and abs_err(got[N + 3], [-0.6, 0, 0.8]) < 2e-7
    # inverse of tangent_to_derivative above the clamp (n_z ≥ 1e-4)
    n = _tangent_normals(r, N)
    n = n[n[:, 2] >= 1e-4]
    assert len(n) > N * 0.95
    back = run(gpu, NORMALS, "vec4f(derivative_to_tangent(tangent_to_derivative(a.xyz)), 0.0)", a=n)[:, :3]
    assert abs_err(back, n) < 1e-6


def test_height_to_normal(gpu):
    r = rng(53)
    g = r.normal(size=(N, 2)) * 10.0 ** r.uniform(-4, 3, size=(N, 1))
    g = f32(np.concatenate([g, [[0, 0], [1, 0], [0, -1], [3, 4]]]))
    got = run(gpu, NORMALS, "vec4f(height_to_normal(a.x, a.y), 0.0)", a=g)[:, :3]
    want = ref.height_to_normal(g[:, 0], g[:, 1])
    err = abs_err(got, want)
    assert err < 4e-7, f"max err {err}"
    s = np.sqrt(0.5)
    assert np.array_equal(got[N], [0, 0, 1])
    assert abs_err(got[N + 1:N + 3], [[-s, 0, s], [0, s, s]]) < 2e-7, "rising in x tilts the normal to −x"
    # the same normal as derivative_to_tangent for the same gradient
    same = run(gpu, NORMALS, "vec4f(derivative_to_tangent(a.xy), 0.0)", a=g)[:, :3]
    assert abs_err(got, same) < 2 * EPS32


MATERIAL = "lib/material.wgsl"


def test_perturb_normal_tangent(gpu):
    r = rng(54)
    n = units(r, N)
    t = units(r, N)
    # degenerate frames, where the geometric normal is kept: no tangent (t = 0, what tangent generation
    # gives for degenerate uvs), or t exactly along n (axis-aligned, so the projection is exactly 0)
    t[:32] = 0.0
    axes = np.repeat(np.eye(3), 11, axis=0)[:32] * np.where(np.arange(32) % 2, 1, -1)[:, None]
    n[32:64], t[32:64] = axes, f32(axes * r.uniform(-3, 3, size=(32, 1)))
    t[64:128] = f32(n[64:128] + 1e-3 * units(r, 64))  # nearly along it: a well-defined but short projection
    sign = np.where(r.random(N) < 0.5, -1.0, 1.0)
    sample = r.uniform(0, 1, size=(N, 3))
    scale = r.uniform(0, 2, size=N)
    k = 128  # the frame's axes: sample (1, ½, ½) → T, (½, 1, ½) → B, (½, ½, 1) → N, (½, ½, ½) → m = 0 → n
    sample[k:k + 4], scale[k:k + 4] = [[1, 0.5, 0.5], [0.5, 1, 0.5], [0.5, 0.5, 1], [0.5, 0.5, 0.5]], 1.0
    scale[k + 4:k + 36] = 10.0 ** r.uniform(19, 38, 32)  # scales a material takes: |m| must not overflow
    a = f32(np.column_stack([n, sign]))
    b = f32(np.column_stack([sample, scale]))
    got = run(gpu, MATERIAL, "vec4f(perturb_normal_tangent(a.xyz, t.xyz, a.w, b.xyz, b.w), 0.0)", a=a, t=t, b=b)[:, :3]
    want = ref.perturb_normal_tangent(a[:, :3], t, a[:, 3], b[:, :3], b[:, 3])
    # error growth: 1/|T| (t's projection off n is short), |ts|₁/|ts| (a short mapped vector)
    n64, t64 = a[:, :3].astype(np.float64), t.astype(np.float64)
    tl = np.linalg.norm(t64 - n64 * np.sum(n64 * t64, axis=1, keepdims=True), axis=1)
    ts = b[:, :3].astype(np.float64) * 2 - 1
    ts[:, :2] *= b[:, 3:4]
    tsl = np.linalg.norm(ts, axis=1)
    grow = (1.0 + 1.0 / np.maximum(tl, 1e-30)) * np.maximum(np.abs(ts).sum(axis=1) / np.maximum(tsl, 1e-30), 1.0)
    ok = slice(64, None)
    err = float(np.max(np.abs(got[ok] - want[ok]).max(axis=1) / grow[ok]))
    assert err < 4 * EPS32, f"max err {err} (per unit of growth)"
    assert np.array_equal(got[:64], a[:64, :3]), "degenerate tangent frame: the geometric normal, exactly"
    assert np.array_equal(want[:64], a[:64, :3])
    assert abs_err(np.linalg.norm(got, axis=1), np.ones(N)) < 4e-7
    frame = got[k:k + 4]

    def tangent_axis(i):  # T of row i's frame: t with its component along n removed
        tt = t64[i] - n64[i] * np.dot(n64[i], t64[i])
        return tt / np.linalg.norm(tt)

    assert abs_err(frame[0], tangent_axis(k)) < 1e-6, "(1, ½, ½) → T"
    assert abs_err(frame[1], np.cross(n64[k + 1], tangent_axis(k + 1)) * sign[k + 1]) < 1e-6, "(½, 1, ½) → sign · N × T"
    assert abs_err(frame[2], n[k + 2]) < 2e-7, "(½, ½, 1) → N"
    assert np.array_equal(frame[3], n[k + 3]), "a zero mapped vector keeps the normal, exactly"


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


def test_facet_normal_from_neighbouring_depths(gpu):
    """lib/view.wgsl facet_neighbour + facet_from_neighbours (the shadow lookups' geometric normal):
    pixels of a random plane seen through a random projection give the plane's normal, turned
    towards the eye; a neighbour on another surface (much nearer or farther) or outside the frame
    is passed over for the one across; with no neighbour on an axis, the fallback. Half the rows read
    their neighbours' depths at sample 0 of a 4× pixel (0.375, 0.125), the centre at its centre, as
    the multisampled forward pass does."""
    r = rng(41)
    n = N
    proj, fov, aspect, near = _random_projections(r, n)
    inv = f32(np.linalg.inv(proj))
    size = np.column_stack([r.integers(16, 400, n), r.integers(16, 300, n)]).astype(np.float64)
    px = np.floor(r.uniform(0.1, 0.9, (n, 2)) * size)
    normal = units(r, n).astype(np.float64)
    offsets = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]], np.float64)

    at = np.where((np.arange(n) % 2 == 0)[:, None], [0.5, 0.5], [0.375, 0.125])  # where each depth is

    def ray(q, at=0.5):  # view-space direction through point `at` of pixel q (z = −1)
        uv = (q + at) / size
        ty = np.tan(np.radians(fov) / 2)
        return np.column_stack([(2 * uv[:, 0] - 1) * ty * aspect, (1 - 2 * uv[:, 1]) * ty, -np.ones(n)])
    d0 = ray(px)
    centre = d0 * (near * 10.0 ** r.uniform(0.5, 3, n))[:, None]  # the plane passes through it
    normal *= np.where(np.sum(normal * d0, 1) > 0, -1.0, 1.0)[:, None]  # facing the eye
    normal = np.where((np.abs(np.sum(normal * d0, 1)) / np.linalg.norm(d0, axis=1) < 0.2)[:, None],
                      -d0 / np.linalg.norm(d0, axis=1, keepdims=True), normal)  # not grazing
    depths = []
    for k, o in enumerate(offsets):
        d = ray(px + o, 0.5 if k == 0 else at)
        t = np.sum(normal * centre, 1) / np.sum(normal * d, 1)
        depths.append(near / t)  # reverse-Z depth of the plane at that pixel (−z = t)
    depths = np.column_stack(depths)
    inside = np.ones((n, 5), bool)
    ok = (depths > 0).all(1)
    # rows 0–63: the left neighbour on a far surface, the upper one outside the frame
    depths[:64, 1] *= 0.01
    inside[:64, 3] = False
    # rows 64–79: a speck (no neighbour on x)
    depths[64:80, 1:3] = 0.0
    cols = {f"c{j}": inv[:, :, j] for j in range(4)}
    vp = f32(np.column_stack([size, 1 / size]))
    inputs = {f"dd{k}": f32(np.column_stack([depths[:, k], inside[:, k]])) for k in range(5)}
    got = evaluate(VIEW, "vec4f(facet_test(q, vp, c0, c1, c2, c3, dd0, dd1, dd2, dd3, dd4, at), 0.0)", gpu=gpu,
                   prelude="\n".join([
        "fn facet_test(q: vec4f, vp: vec4f, c0: vec4f, c1: vec4f, c2: vec4f, c3: vec4f, dd0: vec4f,",
        "                                   dd1: vec4f, dd2: vec4f, dd3: vec4f, dd4: vec4f, at: vec4f) -> vec3f {",
        "    let m = mat4x4f(c0, c1, c2, c3);",
        "    let p = view_position_from_depth((q.xy + 0.5) * vp.zw, dd0.x, m);",
        "    let z = p.z;",
        "    let b = vec2i(q.xy);",
        "    return facet_from_neighbours(p, facet_neighbour(b + vec2i(-1, 0), at.xy, dd1.x, dd1.y > 0.5, z, vp, m),",
        "                                 facet_neighbour(b + vec2i(1, 0), at.xy, dd2.x, dd2.y > 0.5, z, vp, m),",
        "                                 facet_neighbour(b + vec2i(0, -1), at.xy, dd3.x, dd3.y > 0.5, z, vp, m),",
        "                                 facet_neighbour(b + vec2i(0, 1), at.xy, dd4.x, dd4.y > 0.5, z, vp, m),",
        "                                 normalize(-p), vec3f(0.0, 0.0, 7.0));",
        "}",
    ]), q=f32(px), vp=vp, at=f32(at), **cols, **inputs).astype(np.float64)[:, :3]
    plane = ok.copy()
    plane[64:80] = False
    err = np.degrees(np.arccos(np.clip(np.sum(got[plane] * normal[plane], 1), -1, 1)))
    assert plane.sum() > n * 0.6 and err.max() < 0.05, err.max()  # float32 depths of neighbouring pixels
    assert np.array_equal(got[64:80], np.tile([0.0, 0.0, 7.0], (16, 1))), "a speck: the fallback"


def test_gbuffer_surface(gpu):
    """lib/gbuffer.wgsl gbuffer_surface: the position, normal, view direction and power a light
    shader rebuilds from a pixel's depth and normals texel, vs the numpy mirrors of its parts; a
    background pixel (depth 0) stays finite."""
    r = rng(40)
    proj, _fov, _aspect, _near = _random_projections(r, N)
    inv = f32(np.linalg.inv(proj))
    uv = r.uniform(0, 1, size=(N, 2))
    depth = 10.0 ** r.uniform(-4, 0, size=N)
    depth[:4] = 0.0
    q = f32(np.column_stack([uv, depth]))
    g = np.column_stack([r.integers(0, 65536, size=(N, 2)), r.integers(0, 65536, size=N), np.ones(N)])
    cols = {f"c{j}": inv[:, :, j] for j in range(4)}
    expr = "gbuffer_surface(q.xy, q.z, vec4u(g), mat4x4f(c0, c1, c2, c3))"
    got = {f: run(gpu, "lib/gbuffer.wgsl", f"vec4f({expr}.{f}, 0.0)" if f != "power" else f"vec4f({expr}.power)",
                  q=q, g=f32(g), **cols) for f in ("position", "normal", "view_dir", "power")}
    pos = ref.view_position_from_depth(q[:, :2], np.maximum(q[:, 2], 1e-30), inv)
    assert np.isfinite(got["position"]).all()
    ok = depth > 0
    scale = np.linalg.norm(pos[ok], axis=1, keepdims=True)
    assert np.max(np.abs(got["position"][ok, :3] - pos[ok]) / scale) < 4e-7
    assert abs_err(got["normal"][:, :3], ref.oct_decode_u16(g[:, :2])) < 4 * EPS32
    want_v = ref.safe_normalize(-pos, (0.0, 0.0, 1.0))
    assert abs_err(got["view_dir"][ok, :3], want_v[ok]) < 1e-6
    n_dot_v = run(gpu, "lib/gbuffer.wgsl", f"vec4f({expr}.n_dot_v)", q=q, g=f32(g), **cols)[:, 0]
    assert abs_err(n_dot_v[ok], np.sum(got["normal"][ok, :3] * got["view_dir"][ok, :3], axis=1)) < 4 * EPS32
    assert np.array_equal(got["power"][:, 0], f32(ref.decode_power(g[:, 2])))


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


def _lobe_slope(n, l, v, power):
    """The lobe's error from computing N·H as (N·L + N·V)/√(2 + 2·L·V) (the prepared light terms):
    a few ulps of N·L + N·V, and the rounding of 2 + 2·L·V amplified by 2/|L + V|² where L ≈ −V
    (only back-facing points, N·V < 0, reach that with N·L > 0), times the slope p·(N·H)^(p−1)."""
    hh = np.sum((np.asarray(l, np.float64) + np.asarray(v, np.float64)) ** 2, axis=1)
    nh = np.maximum(np.nan_to_num(np.sum(n * ref._half(l, v), axis=1), nan=0.0), 0.0)
    return 2.0 * power * nh ** np.maximum(power - 1.0, 0.0) * (1.0 + nh * 2.0 / np.maximum(hh, 1e-30))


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
    # the branch-free form the prepared lights use (attenuation 1): the same values
    prepared = run(gpu, LIGHTS, "lpp_prepared_term(PreparedLight(vec3f(0.0), 0.0, e.xyz, luminance(e.xyz), "
                   "vec3f(0.0), 0.0, 0.0), dot(n.xyz, l.xyz), dot(l.xyz, v.xyz), 1.0, dot(n.xyz, v.xyz), n.w)",
                   n=np.column_stack([n, power]), l=l, v=v, e=e)
    # N·H as (N·L + N·V)/|L + V| carries a few ulps of absolute error (a sum of two cosines): the
    # lobe's error is then its slope p·(N·H)^(p−1) times that
    prepared_scale = scale + np.column_stack([np.zeros_like(e), ref.luminance(e) * _lobe_slope(n, l, v, power)])
    assert float(np.max(np.abs(prepared - want) / np.maximum(prepared_scale, 1e-30))) < 4 * EPS32
    assert (prepared[k:k + 2] == 0.0).all() and (prepared[k + 2:k + 4, 3] == 0.0).all()
    # a light behind the surface almost on the view ray (L ≈ −V, N·V < 0, N·L > 0: a back-facing
    # shading normal at a silhouette): 2 + 2·L·V is rounding there; N·H is clamped at 1, so the
    # term stays finite and its lobe ≤ 1 (the reference's N·H is ≤ 1 too)
    m = 64
    vv = units(rng(25), m)
    tilt = np.cross(vv, [0.0, 0.0, 1.0])
    tilt /= np.linalg.norm(tilt, axis=1, keepdims=True)
    ll = f32(-vv + tilt * (10.0 ** np.linspace(-7, -2, m))[:, None])
    ll /= np.linalg.norm(ll, axis=1, keepdims=True)
    nn = f32(0.9 * ll - 0.05 * vv + 0.3 * tilt)
    nn /= np.linalg.norm(nn, axis=1, keepdims=True)
    ee, pp = f32(np.ones((m, 3))), f32(np.full(m, 100.0))
    behind = run(gpu, LIGHTS, "lpp_prepared_term(PreparedLight(vec3f(0.0), 0.0, e.xyz, luminance(e.xyz), "
                 "vec3f(0.0), 0.0, 0.0), dot(n.xyz, l.xyz), dot(l.xyz, v.xyz), 1.0, dot(n.xyz, v.xyz), n.w)",
                 n=np.column_stack([nn, pp]), l=ll, v=vv, e=ee)
    assert (np.sum(nn * vv, axis=1) < 0).all() and (np.sum(nn * ll, axis=1) > 0).all()
    assert np.isfinite(behind).all() and (behind[:, 3] <= behind[:, 1] * (1 + 1e-6)).all()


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


# == lib/lights.wgsl ===============================================================
LIGHTS = "lib/lights.wgsl"
INCIDENT = {  # kind → the WGSL expressions of l and of e (Incident holds two vec3f: two evaluations)
    "directional": ("vec4f(incident_directional(Light(a, b, c)).l, 0.0)",
                    "vec4f(incident_directional(Light(a, b, c)).e, 0.0)"),
    "point": ("vec4f(incident_point(Light(a, b, c), p.xyz).l, 0.0)",
              "vec4f(incident_point(Light(a, b, c), p.xyz).e, 0.0)"),
    "spot": ("vec4f(incident_spot(Light(a, b, c), p.xyz).l, 0.0)",
             "vec4f(incident_spot(Light(a, b, c), p.xyz).e, 0.0)"),
}


def _light_records(lights, kind):
    """The three vec4f of each ``struct Light``, packed by the renderer (identity view, exposure 1)."""
    from prepass.frame.uniforms import pack_lights

    rec = pack_lights(getattr(lights, kind), kind, np.eye(4), 1.0)
    return rec[:, 0:4], rec[:, 4:8], rec[:, 8:12]


def _incident(gpu, kind, records, p=None):
    """(l, e) of incident_KIND on the GPU for the records (a, b, c) and shading points p."""
    a, b, c = records
    inputs = {} if p is None else {"p": p}
    return tuple(run(gpu, LIGHTS, expr, a=a, b=b, c=c, **inputs)[:, :3] for expr in INCIDENT[kind])


def _random_lights(r, n):
    pos = r.uniform(-50, 50, size=(n, 3))
    colour = r.uniform(0, 1, size=(n, 3))
    intensity = 10.0 ** r.uniform(-1, 3, size=n)
    light_range = 10.0 ** r.uniform(-1, 2, size=n)
    return pos, colour, intensity, light_range


def _points_around(r, pos, light_range, axis=None, outer_deg=None):
    """Shading points at 0 … 1.3·range from each light; with ``axis``, mostly within 1.2× the cone."""
    n = len(pos)
    dirs = r.normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    if axis is not None:
        perp = np.cross(axis, dirs)
        perp /= np.linalg.norm(perp, axis=1, keepdims=True)
        theta = np.radians(outer_deg) * r.uniform(0, 1.2, size=n)
        cone = np.cos(theta)[:, None] * axis + np.sin(theta)[:, None] * perp
        dirs = np.where((r.random(n) < 0.8)[:, None], cone, dirs)  # from the light, along the beam
    return pos + dirs * (light_range * r.uniform(0, 1.3, size=n))[:, None]


def test_light_record_layout():
    """pack_lights writes what struct Light's fields say (the GPU tests below build Light from it)."""
    from prepass.scene.lights import LightSet

    ls = LightSet()
    ls.add_spots([1, 2, 3], [0, 0, -2], (0.5, 1, 0.25), 8.0, 6.0, 20.0, 30.0)
    a, b, c = _light_records(ls, "spot")
    assert np.array_equal(a[0], f32([1, 2, 3, 6]))  # position_range
    assert np.allclose(b[0], [0, 0, -1, np.cos(np.radians(30))], atol=1e-7)  # direction_cos_outer
    assert np.allclose(c[0], [4, 8, 2, np.cos(np.radians(20))], atol=1e-7)  # color_cos_inner


def test_incident_directional(gpu):
    from prepass.scene.lights import LightSet

    r = rng(46)
    ls = LightSet()
    ls.add_directional(r.normal(size=(N, 3)), r.uniform(0, 1, size=(N, 3)), 10.0 ** r.uniform(-2, 5, size=N))
    a, b, c = _light_records(ls, "directional")
    l, e = _incident(gpu, "directional", (a, b, c))
    want_l, want_e = ref.incident_directional(b[:, :3], c[:, :3])
    assert np.array_equal(l, want_l), "l is exactly −direction"
    assert np.array_equal(e, want_e), "E is exactly the record's intensity·colour"
    # the fields a directional light does not use are ignored
    junk = f32(r.uniform(-9, 9, size=(N, 4)))
    l2, e2 = _incident(gpu, "directional", (junk, np.column_stack([b[:, :3], junk[:, 0]]),
                                            np.column_stack([c[:, :3], junk[:, 1]])))
    assert np.array_equal(l2, l) and np.array_equal(e2, e)


def test_incident_point(gpu):
    from prepass.scene.lights import LightSet

    r = rng(47)
    pos, colour, intensity, light_range = _random_lights(r, N)
    p = _points_around(r, pos, light_range)
    # at the light itself (d = 0), at 1e-3 (d² clamped), at the range, and just beyond it
    k = 8
    p[:k] = pos[:k]
    p[k:2 * k] = pos[k:2 * k] + [1e-3, 0, 0]
    p[2 * k:3 * k] = pos[2 * k:3 * k] + np.column_stack([light_range[2 * k:3 * k], np.zeros((k, 2))])
    p[3 * k:4 * k] = pos[3 * k:4 * k] - np.column_stack([np.zeros((k, 2)), 1.001 * light_range[3 * k:4 * k]])
    ls = LightSet()
    ls.add_points(pos, colour, intensity, light_range)
    a, b, c = _light_records(ls, "point")
    p = f32(p)
    l, e = _incident(gpu, "point", (a, b, c), p)
    want_l, want_e = ref.incident_point(a[:, :3], a[:, 3], c[:, :3], p)
    moved = ~np.all(p == a[:, :3], axis=1)
    assert abs_err(l[moved], want_l[moved]) < 4e-7, "l: unit vectors"
    assert np.array_equal(l[:k], np.zeros((k, 3))), "d = 0: l is the zero vector (no NaN)"
    d = np.linalg.norm(p.astype(np.float64) - a[:, :3], axis=1)
    envelope = c[:, :3] / np.maximum(d * d, 1e-4)[:, None]  # the un-windowed inverse square
    err = float(np.max(np.abs(e - want_e) / np.maximum(envelope, 1e-30)))
    assert err < 1e-6, f"max err {err} (relative to the inverse-square envelope)"  # d is computed here too
    assert np.array_equal(e[:k], f32(c[:k, :3] * f32(1e4))), "d = 0: E = I / 1e-4"
    beyond = d > a[:, 3] * (1 + 1e-5)
    assert beyond.sum() > 300 and (e[beyond] == 0).all(), "beyond the range E is exactly 0"
    assert (e[~beyond & (d < 0.99 * a[:, 3])] > 0).any(axis=1).all()


def test_incident_spot(gpu):
    from prepass.scene.lights import LightSet

    r = rng(48)
    pos, colour, intensity, light_range = _random_lights(r, N)
    axis = r.normal(size=(N, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    outer = r.uniform(1, 89, size=N)
    inner = outer * r.uniform(0, 0.99, size=N)
    p = _points_around(r, pos, light_range, axis, outer)
    k = 8
    p[:k] = pos[:k]  # d = 0: l = 0, cos angle 0 → outside the cone
    ls = LightSet()
    ls.add_spots(pos, axis, colour, intensity, light_range, inner, outer)
    a, b, c = _light_records(ls, "spot")
    p = f32(p)
    l, e = _incident(gpu, "spot", (a, b, c), p)
    lp, ep = _incident(gpu, "point", (a, b, c), p)  # the same record read as a point light
    want_l, want_e = ref.incident_spot(a[:, :3], b[:, :3], a[:, 3], c[:, 3], b[:, 3], c[:, :3], p)
    assert np.array_equal(l, lp), "a spot light arrives from where a point light would"
    assert abs_err(l[k:], want_l[k:]) < 4e-7 and np.array_equal(l[:k], np.zeros((k, 3)))
    d = np.linalg.norm(p.astype(np.float64) - a[:, :3], axis=1)
    envelope = c[:, :3] / np.maximum(d * d, 1e-4)[:, None]
    # the cone's edge amplifies the float32 error of cos(angle) by the smoothstep's slope ≤ 1.5/(cos i − cos o)
    grow = 1.0 + 1.5 / (c[:, 3].astype(np.float64) - b[:, 3])
    err = float(np.max(np.abs(e - want_e) / np.maximum(envelope * grow[:, None], 1e-30)))
    assert err < 1e-6, f"max err {err} (relative to the envelope × the edge's slope)"
    cos_angle = np.sum(-want_l * b[:, :3], axis=1)
    inside = (cos_angle > c[:, 3] + 1e-5) & (d > 0)
    outside = cos_angle < b[:, 3] - 1e-5
    assert inside.sum() > 300 and outside.sum() > 300
    assert np.array_equal(e[inside], ep[inside]), "inside the inner cone: exactly the point light"
    assert (e[outside] == 0).all(), "outside the outer cone E is exactly 0"
    assert (e[:k] == 0).all()


@pytest.mark.parametrize("kind", ["point", "spot"])
def test_lpp_terms_of_prepared_lights(gpu, kind):
    """lpp_point_term / lpp_spot_term (prepare_* once per light, no division per point, no branch)
    are lpp_light_term of incident_point / incident_spot: the tiled light pass's shading model is
    the volumes' and forward's; lpp_point_diffuse / lpp_spot_diffuse are their rgb exactly."""
    from prepass.scene.lights import LightSet

    r = rng(49 if kind == "point" else 50)
    pos, colour, intensity, light_range = _random_lights(r, N)
    ls = LightSet()
    if kind == "point":
        p = _points_around(r, pos, light_range)
        ls.add_points(pos, colour, intensity, light_range)
    else:
        axis = units(r, N).astype(np.float64)
        outer = r.uniform(1, 89, size=N)
        p = _points_around(r, pos, light_range, axis, outer)
        ls.add_spots(pos, axis, colour, intensity, light_range, outer * r.uniform(0, 0.99, size=N), outer)
    k = 8
    p[:k] = pos[:k]  # at the light itself: no NaN
    p[k:2 * k] = pos[k:2 * k] + [1e-3, 0, 0]  # d² below the 1e-4 floor
    a, b, c = _light_records(ls, kind)
    p = f32(p)
    n, v = units(r, N), units(r, N)
    power = f32(10.0 ** r.uniform(0, 2.7, size=N))
    expr = {"point": "lpp_point_term(prepare_point(Light(a, b, c)), p.xyz, n.xyz, v.xyz, dot(n.xyz, v.xyz), n.w)",
            "spot": "lpp_spot_term(prepare_spot(Light(a, b, c)), p.xyz, n.xyz, v.xyz, dot(n.xyz, v.xyz), n.w)"}[kind]
    got = run(gpu, LIGHTS, expr, a=a, b=b, c=c, p=p, n=np.column_stack([n, power]), v=v)
    if kind == "point":
        l, e = ref.incident_point(a[:, :3], a[:, 3], c[:, :3], p)
        grow = np.ones(N)
    else:
        l, e = ref.incident_spot(a[:, :3], b[:, :3], a[:, 3], c[:, 3], b[:, 3], c[:, :3], p)
        grow = 1.0 + 1.5 / (c[:, 3].astype(np.float64) - b[:, 3])  # the cone edge's slope (as above)
    want = ref.lpp_light_term(n, l, v, e, power)
    d = np.linalg.norm(p.astype(np.float64) - a[:, :3], axis=1)
    envelope = c[:, :3] / np.maximum(d * d, 1e-4)[:, None] * grow[:, None]
    lobe, pgrow = _lobe_and_growth(n, l, v, power)
    scale = np.column_stack([envelope, ref.luminance(envelope) * (lobe * pgrow + _lobe_slope(n, l, v, power))])
    # floor: 1e-12 of the light's strength (a lobe of 1e-36 underflows to 0 in f32, harmlessly)
    floor = np.maximum(1e-12 * envelope.max(axis=1, keepdims=True), 1e-30)
    err = float(np.max(np.abs(got - want) / np.maximum(scale, floor)))
    assert np.isfinite(got).all()
    assert err < 1e-6, f"max err {err} (relative to the inverse-square envelope and the lobe)"
    assert (want[:, 0] > 0).sum() > 500, "most points are lit"
    assert (got[(want == 0).all(axis=1)] == 0).all(), "no light (beyond the range, N·L ≤ 0, outside the cone) is exactly 0"
    # lpp_point_diffuse / lpp_spot_diffuse (a light whose lobe the tile dropped): the same rgb, bit for bit
    diffuse = {"point": "vec4f(lpp_point_diffuse(prepare_point(Light(a, b, c)), p.xyz, n.xyz), 0.0)",
               "spot": "vec4f(lpp_spot_diffuse(prepare_spot(Light(a, b, c)), p.xyz, n.xyz), 0.0)"}[kind]
    rgb = run(gpu, LIGHTS, diffuse, a=a, b=b, c=c, p=p, n=np.column_stack([n, power]), v=v)
    assert np.array_equal(rgb[:, :3], got[:, :3])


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
fn make_instance(m0: vec4f, m1: vec4f, m2: vec4f, m3: vec4f) -> Instance {
    return Instance(mat4x4f(m0, m1, m2, m3), vec4f(0.5), vec4f(1.0, 1.0, 1.0, 32.0), vec4f(0.0, 0.5, 1.0, 1.0),
                    vec4f(0.0));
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
    got = run(gpu, "lib/instance.wgsl", "instance_world_position(make_instance(m0, m1, m2, m3), p.xyz)",
              INSTANCE_PRELUDE, p=p, **cols)
    want = ref.transform_points(m, p)
    scale = np.einsum("nij,nj->ni", np.abs(m.astype(np.float64)), np.column_stack([np.abs(p), np.ones(N)]))
    err = float(np.max(np.abs(got - want) / scale))  # relative to the size of the summed terms
    assert err < 4 * EPS32, f"max err {err}"


def test_normal_matrix_is_the_inverse_transpose_up_to_a_positive_scale(gpu):
    """lib normal_matrix vs numpy (uniforms.normal_matrices and the inverse-transpose): the same
    matrix up to a positive scale, for random affine matrices, scales from 1e-30 to 1e30 (past 1.8e19
    a column's squared length overflowed float32 and every normal came out zero: found in a
    journey), mirrors (det < 0) and singular ones (finite)."""
    from prepass.frame.uniforms import normal_matrices

    r = rng(26)
    m = _random_models(r, N)
    m[:, 3, :] = [0, 0, 0, 1]
    k = N // 8
    m[:k, :3, :3] *= 10.0 ** r.uniform(-30, 30, size=(k, 1, 1))  # extreme uniform scales
    m[:4, :3, :3] *= np.array([1e-30, 1e-20, 1e20, 1e30])[:, None, None] / np.abs(m[:4, :3, :3]).max(axis=(1, 2),
                                                                                                  keepdims=True)
    m[k:2 * k, :3, 0] *= -1.0  # mirrored
    sing = slice(2 * k, 2 * k + 16)
    m[sing, :3, 2] = 0.0  # singular: a zero column
    # squashed along two axes, 1e-25 against the third (its cofactor columns ~1e-25: divided by a length
    # they had underflowed and read as zero normals, found by a mutation audit), and stretched along one
    aniso = np.array([(1, 1e-25, 1e-25), (1e-25, 1, 1e-25), (1e-25, 1e-25, 1), (1e20, 1, 1), (1, 1, 1e-20)])
    rows = np.arange(2 * k + 16, 2 * k + 16 + len(aniso))
    m[rows, :3, :3] = np.linalg.qr(r.normal(size=(len(aniso), 3, 3)))[0] * aniso[:, None, :]  # rotation · diag
    m = f32(m)
    cols = {f"m{j}": m[:, :, j] for j in range(4)}
    got = np.stack([run(gpu, "lib/instance.wgsl", f"vec4f(normal_matrix(mat4x4f(m0, m1, m2, m3))[{c}], 0.0)",
                        INSTANCE_PRELUDE, **cols)[:, :3] for c in range(3)], axis=2)  # (N, row, column)
    assert np.isfinite(got).all()
    want = normal_matrices(m.astype(np.float64))
    ok = np.ones(N, bool)
    ok[sing] = False
    g, w = got[ok], want[ok]
    # and of a size safe_normalize takes for a direction: its largest entry about 1 (tiny entries read
    # as a zero normal downstream)
    assert ((np.abs(g).max(axis=(1, 2)) > 0.3) & (np.abs(g).max(axis=(1, 2)) < 3.0)).all()
    scale = np.sum(g * w, axis=(1, 2)) / np.sum(w * w, axis=(1, 2))  # least-squares positive factor
    assert (scale > 0).all()
    err = np.abs(g - scale[:, None, None] * w).max(axis=(1, 2)) / np.abs(g).max(axis=(1, 2))
    assert err.max() < 1e-5, f"max relative err {err.max()}"
    it = np.linalg.inv(m[ok, :3, :3].astype(np.float64)).transpose(0, 2, 1)
    ratio = np.sum(g * it, axis=(1, 2)) / np.sum(it * it, axis=(1, 2))
    assert (ratio > 0).all()
    assert (np.abs(g - ratio[:, None, None] * it).max(axis=(1, 2)) / np.abs(g).max(axis=(1, 2))).max() < 1e-4


def test_column_scale_is_the_longest_column_where_squares_fit(gpu):
    """lib column_scale: the longest column's length (numpy, float64) for entries within [1e-15, 1e15],
    the largest absolute entry outside — finite and within √3 of the length at every float32 scale
    (1e-37 … 1e37), 0 for zero columns."""
    r = rng(27)
    n = N // 4
    cols = r.normal(size=(3, n, 3)) * 10.0 ** r.uniform(-37, 37, size=(1, n, 1))
    cols[:, :8] = 0.0
    cols = f32(cols)
    got = run(gpu, "lib/instance.wgsl", "vec4f(column_scale(a.xyz, b.xyz, c.xyz), 0.0, 0.0, 0.0)",
              a=np.pad(cols[0], ((0, 0), (0, 1))), b=np.pad(cols[1], ((0, 0), (0, 1))),
              c=np.pad(cols[2], ((0, 0), (0, 1))))[:, 0]
    c64 = cols.astype(np.float64)
    length = np.linalg.norm(c64, axis=2).max(axis=0)
    entry = np.abs(c64).max(axis=(0, 2))
    inside = (entry > 1e-15) & (entry < 1e15)
    assert np.isfinite(got).all() and (got[:8] == 0).all()
    assert inside.sum() > n // 4 and (~inside).sum() > n // 4
    np.testing.assert_allclose(got[inside], length[inside], rtol=1e-6)
    np.testing.assert_array_equal(got[~inside], entry[~inside].astype(np.float32))
    nz = entry > 0
    assert ((got[nz] <= length[nz] * (1 + 1e-6)) & (got[nz] * np.sqrt(3) * (1 + 1e-6) >= length[nz])).all()


def test_instance_world_normal(gpu):
    r = rng(26)
    m = _random_models(r, N)
    m[:, 3, :] = [0, 0, 0, 1]
    m = f32(m)
    nrm = units(r, N)
    cols = {f"m{j}": m[:, :, j] for j in range(4)}
    got = run(gpu, "lib/instance.wgsl", "vec4f(instance_world_normal(make_instance(m0, m1, m2, m3), n.xyz), 0.0)",
              INSTANCE_PRELUDE, n=nrm, **cols)[:, :3]
    m3 = m[:, :3, :3].astype(np.float64)
    want = np.einsum("nij,nj->ni", np.linalg.inv(m3).transpose(0, 2, 1), nrm)
    cosang = np.sum(got * want, axis=1) / (np.linalg.norm(got, axis=1) * np.linalg.norm(want, axis=1))
    assert (1.0 - cosang).max() < 1e-5  # the same direction (the matrix is defined up to a positive scale)
    # the transformed normal stays perpendicular to transformed tangents (what the matrix is for)
    t = np.cross(nrm, r.normal(size=(N, 3)))
    wt = np.einsum("nij,nj->ni", m3, t)
    cosang = np.sum(got * wt, axis=1) / (np.linalg.norm(got, axis=1) * np.linalg.norm(wt, axis=1))
    assert np.abs(cosang).max() < 1e-4


def test_instance_world_tangent(gpu):
    r = rng(27)
    m = _random_models(r, N)
    m[:, 3, :] = [0, 0, 0, 1]  # affine: tangents transform with the 3×3 part
    m = f32(m)
    t = units(r, N)
    cols = {f"m{j}": m[:, :, j] for j in range(4)}
    got = run(gpu, "lib/instance.wgsl", "vec4f(instance_world_tangent(make_instance(m0, m1, m2, m3), t.xyz), 0.0)",
              INSTANCE_PRELUDE, t=t, **cols)[:, :3]
    want = ref.transform_vectors(m[:, :3, :3], t)  # the translation column plays no part
    scale = np.einsum("nij,nj->ni", np.abs(m[:, :3, :3].astype(np.float64)), np.abs(t))
    err = float(np.max(np.abs(got - want) / scale))
    assert err < 4 * EPS32, f"max err {err}"
    # a tangent stays in the surface: perpendicular to the transformed normal of any normal it was perpendicular to
    nrm = np.cross(t, r.normal(size=(N, 3)))
    wn = run(gpu, "lib/instance.wgsl", "vec4f(instance_world_normal(make_instance(m0, m1, m2, m3), n.xyz), 0.0)",
             INSTANCE_PRELUDE, n=f32(nrm / np.linalg.norm(nrm, axis=1, keepdims=True)), **cols)[:, :3]
    cosang = np.sum(got * wn, axis=1) / (np.linalg.norm(got, axis=1) * np.linalg.norm(wn, axis=1))
    assert np.abs(cosang).max() < 1e-4


def test_instance_world_handedness(gpu):
    """tangent.w · sign(det of the 3×3): then w · cross(world normal, world tangent) points along the
    transformed bitangent M·(w · cross(n, t)) (numpy), mirrors included."""
    r = rng(41)
    m = _random_models(r, N)
    m[:, 3, :] = [0, 0, 0, 1]
    m = f32(m)
    det = np.linalg.det(m[:, :3, :3].astype(np.float64))
    keep = np.abs(det) > 1e-3 * np.abs(m[:, :3, :3]).max(axis=(1, 2)) ** 3  # well-conditioned
    assert (det[keep] < 0).sum() > N // 4 and (det[keep] > 0).sum() > N // 4  # both kinds
    w = f32(np.where(r.uniform(size=N) < 0.5, -1.0, 1.0))
    cols = {f"m{j}": m[:, :, j] for j in range(4)}
    got = run(gpu, "lib/instance.wgsl", "vec4f(instance_world_handedness(make_instance(m0, m1, m2, m3), a.x))",
              INSTANCE_PRELUDE, a=w, **cols)[:, 0]
    assert np.array_equal(got, np.where(det < 0, -w, w).astype(np.float32))
    n, t = units(r, N), units(r, N)
    t = t - (t * n).sum(1, keepdims=True) * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    m3 = m[:, :3, :3].astype(np.float64)
    wn = np.einsum("nij,nj->ni", np.linalg.inv(m3).transpose(0, 2, 1), n)
    wt = np.einsum("nij,nj->ni", m3, t)
    b_true = np.einsum("nij,nj->ni", m3, w[:, None] * np.cross(n, t))
    b_got = got[:, None] * np.cross(wn, wt)
    assert ((b_got * b_true).sum(1)[keep] > 0).all()


# == lib/material.wgsl =============================================================
def test_pbr_power(gpu):
    r = rng(28)
    rough = np.concatenate([r.uniform(0, 1, size=N), 10.0 ** r.uniform(-3, 0, size=N),
                            [0.0, 1.0, 0.5, 0.01, 0.0842, 0.0843, 0.999, 1e-30]])
    rough = f32(rough)
    got = run(gpu, MATERIAL, "vec4f(pbr_power(a.x))", a=rough)[:, 0]
    want = ref.pbr_power(rough)
    # 2/α² − 2 with α² = r⁴: a few roundings in the quotient, then the cancellation against 2
    alpha2 = rough.astype(np.float64) ** 4
    scale = 2.0 / np.maximum(alpha2, 1e-8) + 2.0
    err = float(np.max(np.abs(got - want) / scale))
    assert err < 4 * EPS32, f"max err {err} (relative to the terms' size)"
    assert ((got >= 1.0) & (got <= 2048.0)).all()
    e = got[2 * N:]
    assert e[0] == 2048.0 and e[1] == 1.0 and e[-1] == 2048.0, "clamped to [1, 2048]"
    assert e[2] == 30.0, "roughness ½: α = ¼, 2/α² − 2 = 30 (exact in float32)"
    # the numpy mirror the scene uses (prepass.scene.materials.pbr_to_blinn) is the same function
    from prepass.scene.materials import pbr_to_blinn

    assert np.allclose(pbr_to_blinn(np.zeros((len(rough), 3)), np.zeros(len(rough)), rough)[2], want, rtol=1e-12)


def test_alpha_cut(gpu):
    """glTF alphaMode MASK: cut where opacity × texel alpha < cutoff; alpha equal to the cutoff is kept."""
    r = rng(31)
    opacity = f32(np.r_[r.uniform(0, 1, N), 1.0, 0.5, 1.0, 0.0, 1.0])
    texel = f32(np.r_[r.uniform(0, 1, N), 0.5, 1.0, 0.0, 1.0, 1.0])
    cutoff = f32(np.r_[r.uniform(0, 1, N), 0.5, 0.5, 0.0, 0.0, 1.5])
    got = run(gpu, MATERIAL, "vec4f(select(0.0, 1.0, alpha_cut(a.x, b.x, c.x)))", a=opacity, b=texel, c=cutoff)[:, 0]
    want = (opacity * texel < cutoff).astype(np.float32)  # float32 products, as the GPU rounds them
    assert np.array_equal(got, want)
    assert list(got[N:]) == [0.0, 0.0, 0.0, 0.0, 1.0]  # equal kept; cutoff 0 keeps alpha 0; above 1 cuts all


def test_point_size(gpu):
    """OpenGL point parameters (lib/particles.wgsl) against their numpy mirror (float64): the
    derived size, the clamp, the fade below the threshold."""
    from prepass.scene.particles import point_size

    r = rng(32)
    n = N
    size = f32(np.r_[r.uniform(0, 64, n), 2.0, 100.0, 0.0, 16.0])
    d = f32(np.r_[r.uniform(0.01, 100, n), 4.0, 1.0, 3.0, 4.0])
    att = f32(np.r_[r.uniform(0, 1, (n, 3)), [[1, 0, 0], [1, 0, 0], [1, 0, 0], [0, 0, 0.25]]])
    lims = f32(np.r_[np.c_[r.uniform(0, 4, n), r.uniform(8, 64, n), r.uniform(0, 8, n)],
                     [[0, 4096, 4], [0, 6, 1], [0, 4096, 1], [0, 4096, 1]]])
    got = run(gpu, "lib/particles.wgsl", "vec4f(point_size(a.x, b.x, c.xyz, e.x, e.y, e.z), 0.0, 0.0)",
              a=size, b=d, c=np.c_[att, np.zeros(len(att))], e=np.c_[lims, np.zeros(len(lims))])[:, :2]
    want = np.stack(point_size(size, d, att, lims[:, 0], lims[:, 1], lims[:, 2]), -1)
    err = np.abs(got - want) / np.maximum(np.abs(want), 1.0)
    assert err.max() < 8 * EPS32, err.max()
    assert got[n:].tolist() == [[4.0, 0.25], [6.0, 1.0], [1.0, 0.0], [8.0, 1.0]]  # fade, clamp, size 0, 1/d
    # beyond f32's d²: a zero coefficient adds nothing (found in review: 0·inf = NaN drew the particle
    # at its largest size), a non-zero one attenuates to the smallest
    far = run(gpu, "lib/particles.wgsl", "vec4f(point_size(4.0, a.x, c.xyz, 1.0, 4096.0, 0.0), 0.0, 0.0)",
              a=f32(np.full(4, 1e20)), c=f32([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [1, 1e-30, 0, 0]]))[:, 0]
    assert far.tolist() == [4.0, 1.0, 1.0, 4.0]


def test_eye_distance(gpu):
    """|v| without overflow or underflow (lib/particles.wgsl), against numpy in float64."""
    r = rng(33)
    v = np.r_[r.normal(size=(N, 3)) * 10.0 ** r.uniform(-20, 30, (N, 1)), [[0, 0, 0], [3e38, 3e38, 0], [1e-30, 0, 0]]]
    got = run(gpu, "lib/particles.wgsl", "vec4f(eye_distance(a.xyz), 0.0, 0.0, 0.0)", a=f32(np.c_[v, np.zeros(len(v))]))[:, 0]
    want = np.linalg.norm(f32(v).astype(np.float64), axis=1)
    finite = want < 3.4e38
    assert np.isfinite(got[finite]).all()
    err = np.abs(got[finite] - want[finite]) / np.maximum(want[finite], 1e-37)
    assert err.max() < 8 * EPS32, err.max()
    assert got[N] == 0.0


def _material_rows(r, n):
    """Material rows (albedo, specular, params, emissive) and texture samples; half blinn, half pbr."""
    model = (np.arange(n) % 2).astype(np.float64)  # 0 blinn, 1 pbr
    albedo = r.uniform(0, 1, size=(n, 4))  # pbr: a = metallic
    albedo[:16, 3], albedo[16:32, 3] = 0.0, 1.0  # dielectric, metal
    specular = np.column_stack([r.uniform(0, 1, size=(n, 3)), 10.0 ** r.uniform(0, 3.3, size=n)])
    params = np.column_stack([model, r.uniform(0, 1, size=n), r.uniform(0, 2, size=n), r.uniform(0, 1, size=n)])
    params[32:48, 3] = 0.0  # no occlusion
    emissive = np.column_stack([r.uniform(0, 10, size=(n, 3)), np.zeros(n)])
    tex = [r.uniform(0, 1, size=(n, 4)) for _ in range(4)]
    for t in tex:
        t[48:64] = 1.0  # untextured: white samples
    tex[1][16:32, 2] = 1.0  # metallic texture 1 where the row says metal
    return [f32(a) for a in (albedo, specular, params, emissive, *tex)]


SHADING_INPUTS = "shading_inputs(albedo, specular, params, emissive, base, mr, occ, emis)"  # a ShadingInputs


def test_shading_inputs(gpu):
    rows = _material_rows(rng(29), N)
    albedo, specular, params, emissive, base, mr, occ, emis = rows
    inputs = dict(albedo=albedo, specular=specular, params=params, emissive=emissive, base=base, mr=mr, occ=occ,
                  emis=emis)
    s = SHADING_INPUTS
    a_p = run(gpu, MATERIAL, f"vec4f({s}.albedo, {s}.power)", **inputs)
    s_o = run(gpu, MATERIAL, f"vec4f({s}.specular, {s}.occlusion)", **inputs)
    e = run(gpu, MATERIAL, f"vec4f({s}.emissive, 0.0)", **inputs)[:, :3]
    want = ref.shading_inputs(*rows)
    pbr = params[:, 0] == 1.0
    # colours in [0, 1]: absolute; each a product or a mix of two, so a few roundings
    assert abs_err(a_p[:, :3], want["albedo"]) < 3 * EPS32
    assert abs_err(s_o[:, :3], want["specular"]) < 3 * EPS32
    assert abs_err(s_o[:, 3], want["occlusion"]) < 3 * EPS32
    assert rel_err(e, want["emissive"], 1e-30) < 2 * EPS32
    # blinn rows pass the row through unchanged, the power in the G-buffer's 1/16 steps; pbr rows go
    # through pbr_power (see test_pbr_power) and the same steps
    blinn = ~pbr
    assert np.array_equal(s_o[blinn, :3], specular[blinn, :3])
    assert np.array_equal(a_p[blinn, 3], ref.decode_power(ref.encode_power(specular[blinn, 3])))
    from prepass.scene.materials import shaded_power  # the public mirror of the same steps

    assert np.array_equal(a_p[blinn, 3], shaded_power(specular[blinn, 3]))
    assert (a_p[:, 3] * 16 == np.round(a_p[:, 3] * 16)).all()
    rough = np.clip(params[:, 1].astype(np.float64) * mr[:, 1], 0, 1)
    scale = 2.0 / np.maximum(rough ** 4, 1e-8) + 2.0
    err = np.abs(a_p[pbr, 3] - want["power"][pbr])
    # f32 pbr_power may land on the other side of a half step: then one step off, else exact
    assert (err <= 1 / 16 + scale[pbr] * 6 * EPS32).all() and (err == 0).mean() > 0.95, err.max()
    # metal has no diffuse colour and its specular colour is the base colour; dielectrics reflect 4 %
    metal, dielectric = pbr & (albedo[:, 3] == 1.0) & (mr[:, 2] == 1.0), pbr & (albedo[:, 3] == 0.0)
    assert metal.any() and dielectric.any()
    assert (a_p[metal, :3] == 0).all() and abs_err(s_o[metal, :3], albedo[metal, :3] * base[metal, :3]) < 2 * EPS32
    assert abs_err(s_o[dielectric, :3], np.full((dielectric.sum(), 3), 0.04)) < 2 * EPS32
    assert np.array_equal(s_o[32:48, 3], np.ones(16)), "occlusion strength 0: no occlusion, exactly"



# == lib/skinning.wgsl =============================================================
SKINNING = "lib/skinning.wgsl"


def _skin_inputs(seed: int, joints: int = 6):
    """A random affine palette (rotation·scale·shear, translation; one joint mirrored, one
    singular), random influences (some weights 0, rows summing to 1) and bind-pose attributes."""
    from prepass.scene.skin import Skin

    r = rng(seed)
    pal = np.zeros((joints, 4, 4))
    pal[:, :3, :3] = r.normal(size=(joints, 3, 3)) * 10.0 ** r.uniform(-0.5, 0.5, size=(joints, 1, 1))
    pal[:, :3, 3] = r.uniform(-50, 50, size=(joints, 3))
    pal[:, 3, 3] = 1.0
    pal[1, :3, :3] = np.diag([-1.0, 2.0, 0.5])  # a mirror
    pal[2, :3, 2] = 0.0  # singular: squashes z
    j = r.integers(0, joints, size=(N, 4))
    w = r.uniform(0, 1, size=(N, 4)) * (r.uniform(size=(N, 4)) > 0.3)
    w[:, 0] += 1e-3
    w[-8:] = (1, 0, 0, 0)
    j[-8:, 0] = np.arange(8) % 3  # single influences: the mirror and the singular joint alone
    skin = Skin(j, w, joints)  # normalises the rows
    skin.set_palette(pal)
    pal = skin.palette.astype(np.float64)
    return (skin, pal, f32(r.uniform(-10, 10, size=(N, 3))), units(r, N),
            f32(np.c_[units(r, N), np.where(r.uniform(size=N) < 0.5, -1.0, 1.0)]))


def _palette_prelude(pal) -> str:
    """The palette as a private WGSL array and blend_of(joints, weights) over it."""
    mats = ", ".join("mat4x4f(" + ", ".join(repr(float(x)) for x in np.float32(m).T.ravel()) + ")" for m in pal)
    return (f"var<private> PALETTE: array<mat4x4f, {len(pal)}> = array<mat4x4f, {len(pal)}>({mats});\n"
            "fn blend_of(j: vec4f, w: vec4f) -> mat4x4f {\n"
            "    return skin_blend(PALETTE[u32(j.x)], PALETTE[u32(j.y)], PALETTE[u32(j.z)], PALETTE[u32(j.w)], w);\n"
            "}\n")


def test_skin_blend_and_position_against_numpy(gpu):
    """skin_blend + skin_position = scene/skin.py skin_vertices_np's positions, to float32 rounding
    of the summed terms (the palette and the weights as the GPU receives them)."""
    from prepass.scene.skin import skin_vertices_np

    skin, pal, p, n, t = _skin_inputs(61)
    got = run(gpu, SKINNING, "vec4f(skin_position(blend_of(j, w), p.xyz), 1.0)", _palette_prelude(pal),
              j=f32(skin.joints), w=skin.weights, p=p)[:, :3]
    want = skin_vertices_np(p, n, t, skin.joints, skin.weights, pal)[0].astype(np.float64)
    blend = np.einsum("vk,vkij->vij", skin.weights.astype(np.float64), np.abs(pal)[skin.joints.astype(np.int64)])
    scale = np.einsum("vij,vj->vi", blend[:, :3], np.c_[np.abs(p), np.ones(N)])
    err = float(np.max(np.abs(got - want) / scale))
    assert err < 16 * EPS32, f"max err {err}"


def test_skin_normal_and_tangent_against_numpy(gpu):
    """skin_normal (cofactor · sign(det), normalised) and skin_tangent (3×3, handedness flipped by
    a mirror) = skin_vertices_np's; a normal the singular joint flattens to 0 stays 0 (skin_unit)."""
    from prepass.scene.skin import skin_vertices_np

    skin, pal, p, n, t = _skin_inputs(62)
    prelude = _palette_prelude(pal)
    jw = {"j": f32(skin.joints), "w": skin.weights}
    got_n = run(gpu, SKINNING, "vec4f(skin_normal(blend_of(j, w), n.xyz), 0.0)", prelude, n=n, **jw)[:, :3]
    got_t = run(gpu, SKINNING, "skin_tangent(blend_of(j, w), t)", prelude, t=t, **jw)
    _, want_n, want_t = skin_vertices_np(p, n, t, skin.joints, skin.weights, pal)
    # the singular joint alone: the cofactor has a zero-area pair of columns
    ok = np.linalg.norm(want_n, axis=1) > 0.5
    assert abs_err(got_n[ok], want_n[ok]) < 2e-4
    assert abs_err(got_t, want_t) < 2e-4
    assert (got_t[:, 3] == want_t[:, 3]).all()  # the handedness exactly (the mirror rows flip it)
    assert (want_t[-8:][skin.joints[-8:, 0] == 1, 3] == -t[-8:][skin.joints[-8:, 0] == 1, 3]).all()
    z = run(gpu, SKINNING, "vec4f(skin_unit(v.xyz), length(skin_unit(v.xyz)))", v=f32([[0, 0, 0], [3, 4, 0], [1e-12, 0, 0]]))
    np.testing.assert_allclose(z, [[0, 0, 0, 0], [0.6, 0.8, 0, 1], [1, 0, 0, 1]], atol=1e-5)


def test_vertex_alpha_slack(gpu):
    """lib/instance.wgsl vertex_alpha_slack: none for an uncoloured vertex (offset 0), 2⁻²¹ otherwise."""
    o = f32([0.0, -0.5, -1.0, -1e-7])
    got = run(gpu, "lib/instance.wgsl", "vec4f(vertex_alpha_slack(o.x), 0.0, 0.0, 0.0)", o=o)[:, 0]
    np.testing.assert_array_equal(got, np.float32([0.0, 4.8e-7, 4.8e-7, 4.8e-7]))


def test_cross_direction(gpu):
    """lib/view.wgsl cross_direction: the unit direction of a × b from pixel steps of any size —
    formed directly, steps of 10⁻¹⁰ m gave a squared length below float32's smallest normal
    number, flushed to 0 (SSAO's depth normal NaN, found in review); a zero or parallel pair
    gives NaN (normalize's), which its callers' comparisons reject."""
    r = rng(47)
    a, b = units(r, N), units(r, N)
    scale = 10.0 ** r.uniform(-19, 18, size=(N, 2))
    a32, b32 = f32(a * scale[:, :1]), f32(b * scale[:, 1:])
    got = run(gpu, VIEW, "vec4f(cross_direction(a.xyz, b.xyz), 0.0)", a=a32, b=b32)[:, :3]
    c = np.cross(a32.astype(np.float64), b32.astype(np.float64))
    want = c / np.linalg.norm(c, axis=1, keepdims=True)
    ok = np.abs((a * b).sum(1)) < 0.999  # not nearly parallel (the direction is ill-conditioned there)
    assert abs_err(got[ok], want[ok]) < 2e-6
    edges = f32(np.array([[0, 0, 0], [1, 2, 3], [1e-30, 0, 0], [2e-30, 0, 0], [1e-20, 0, 0], [0, 1e-20, 0]]))
    got = run(gpu, VIEW, "vec4f(cross_direction(a.xyz, b.xyz), 0.0)", a=edges[[0, 1, 2, 4]],
              b=edges[[1, 1, 3, 5]])[:, :3]
    assert not np.isfinite(got[:3]).any(axis=1).any() and abs_err(got[3:], [[0, 0, 1]]) < 1e-6


def test_the_harness_takes_any_number_of_inputs_and_rows(gpu):
    """Inputs share one storage buffer (one buffer each had passed WebGPU's default limit of 8 per
    stage at 8 inputs: found in review) and rows past one dispatch dimension (65535 workgroups of 64)
    go in a second; every row is evaluated once, in its place."""
    from prepass.shaders.harness import evaluate

    inputs = {f"x{k}": np.full((5, 1), float(k), np.float32) for k in range(12)}
    expr = "vec4f(" + " + ".join(f"x{k}.x" for k in range(12)) + ", x11.x, x0.x, 1.0)"
    np.testing.assert_array_equal(evaluate([], expr, gpu=gpu, **inputs), np.tile([66.0, 11.0, 0.0, 1.0], (5, 1)))
    n = 65535 * 64 + 1000
    rows = np.arange(n, dtype=np.float32)
    out = evaluate([], "vec4f(a.x, a.x * 0.5, 0.0, 0.0)", gpu=gpu, a=rows)
    np.testing.assert_array_equal(out[:, 0], rows)
    np.testing.assert_array_equal(out[:, 1], rows * np.float32(0.5))
