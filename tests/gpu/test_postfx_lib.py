"""The PostFX functions of the shader library (lib/color.wgsl tone curves and colour filters,
lib/postfx.wgsl) on the GPU through the compute harness, held to float64 numpy references written
from the formulas (the papers and the comments of the WGSL files), on the same float32 inputs.

tests/gpu/test_lib_functions.py's completeness check reads the expressions of this file too."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.shaders.harness import evaluate

N = 2048
COLOR = "lib/color.wgsl"
POSTFX = ["lib/color.wgsl", "lib/postfx.wgsl"]

# row-major tables from the comments of lib/color.wgsl
RGB_TO_XYZ = np.array([[0.4125, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
XYZ_TO_RGB = np.array([[3.2410, -1.5374, -0.4986], [-0.9692, 1.8760, 0.0416], [0.0556, -0.2040, 1.0570]])
BRADFORD = np.array([[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]])
REC709 = np.array([0.2126, 0.7152, 0.0722])


def f32(a):
    return np.ascontiguousarray(a, np.float32)


def run(gpu, includes, expr, **inputs):
    return evaluate(includes, expr, gpu=gpu, **inputs).astype(np.float64)


def colours(seed, lo=0.0, hi=8.0, n=N, extra=()):
    r = np.random.default_rng(seed)
    c = r.uniform(lo, hi, size=(n, 3)) * r.choice([0.01, 0.1, 1.0, 10.0], size=(n, 1))
    if len(extra):
        c = np.concatenate([c, np.asarray(extra, np.float64).reshape(-1, 3)])
    return f32(c)


def rel(got, want, floor):
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    assert got.shape == want.shape and np.isfinite(got).all()
    return float(np.max(np.abs(got - want) / np.maximum(np.abs(want), floor)))


# -- references -------------------------------------------------------------------------------
def ref_reinhard_extended(c, white):
    c = np.maximum(np.asarray(c, np.float64), 0.0)
    lum = c @ REC709
    return np.clip(c * ((1.0 + lum / white**2) / (1.0 + lum))[:, None], 0.0, 1.0)


def ref_hable(c):
    A, B, C, D, E, F, W = 0.15, 0.50, 0.10, 0.20, 0.02, 0.30, 11.2
    f = lambda x: (x * (A * x + C * B) + D * E) / (x * (A * x + B) + D * F) - E / F  # noqa: E731
    return np.clip(f(2.0 * np.maximum(np.asarray(c, np.float64), 0.0)) / f(W), 0.0, 1.0)


def ref_pcg(v):
    v = np.asarray(v, np.uint32)
    with np.errstate(over="ignore"):
        state = v * np.uint32(747796405) + np.uint32(2891336453)
        word = ((state >> ((state >> np.uint32(28)) + np.uint32(4))) ^ state) * np.uint32(277803737)
    return (word >> np.uint32(22)) ^ word


def ref_grain_noise(x, y, seed):
    with np.errstate(over="ignore"):
        h1 = ref_pcg(np.asarray(x, np.uint32) + ref_pcg(np.asarray(y, np.uint32) + ref_pcg(np.asarray(seed, np.uint32))))
    h2 = ref_pcg(h1)
    return (h1 >> 8).astype(np.float64) / 2**24 + (h2 >> 8).astype(np.float64) / 2**24 - 1.0


# -- tone curves --------------------------------------------------------------------------------
def test_tonemap_reinhard_extended(gpu):
    c = colours(1, extra=[0, 0, 0, 4, 4, 4, 100, 0, 0])
    for white in (1.0, 4.0, 11.0):
        w = np.full((len(c), 1), white, np.float32)
        got = run(gpu, COLOR, "vec4f(tonemap_reinhard_extended(a.xyz, b.x), 0.0)", a=c, b=w)[:, :3]
        assert rel(got, ref_reinhard_extended(c, white), 1e-3) < 2e-6
    # L = white maps to 1
    got = run(gpu, COLOR, "vec4f(tonemap_reinhard_extended(a.xyz, 4.0), 0.0)", a=f32([[4.0, 4.0, 4.0]]))
    assert abs(got[0, 0] - 1.0) < 1e-6


def test_tonemap_hable(gpu):
    c = colours(2, extra=[0, 0, 0, 5.6, 5.6, 5.6, 1e4, 0.5, 0])
    got = run(gpu, COLOR, "vec4f(tonemap_hable(a.xyz), 0.0)", a=c)[:, :3]
    # the curve's E/F − E/F cancels near 0: an absolute bound of a few ulps of the terms (~0.07)
    assert np.abs(got - ref_hable(c)).max() < 1e-6
    assert abs(got[N, 0]) < 1e-7 and got[N + 1, 0] == pytest.approx(1.0, abs=1e-5)  # f(2·5.6)/f(11.2) = 1
    part = run(gpu, COLOR, "vec4f(hable_partial(a.xyz), 0.0)", a=c)[:, :3]
    A, B, C, D, E, F = 0.15, 0.50, 0.10, 0.20, 0.02, 0.30
    x = c.astype(np.float64)
    want = (x * (A * x + C * B) + D * E) / (x * (A * x + B) + D * F) - E / F
    assert np.abs(part - want).max() < 1e-6 * max(1.0, np.abs(want).max())


# -- colour filters -------------------------------------------------------------------------------
def test_bradford_pair(gpu):
    c = colours(3, -1.0, 2.0)
    lms = run(gpu, COLOR, "vec4f(xyz_to_lms_bradford(a.xyz), 0.0)", a=c)[:, :3]
    assert np.abs(lms - c.astype(np.float64) @ BRADFORD.T).max() < 1e-5
    back = run(gpu, COLOR, "vec4f(lms_bradford_to_xyz(a.xyz), 0.0)", a=c)[:, :3]
    assert np.abs(back - c.astype(np.float64) @ np.linalg.inv(BRADFORD).T).max() < 1e-5  # the printed inverse


def test_white_balance_is_von_kries_in_bradford_lms(gpu):
    c = colours(4, 0.0, 4.0)
    r = np.random.default_rng(5)
    gain = f32(r.uniform(0.3, 3.0, size=(N, 3)))
    got = run(gpu, COLOR, "vec4f(white_balance(a.xyz, b.xyz), 0.0)", a=c, b=gain)[:, :3]
    x = c.astype(np.float64) @ RGB_TO_XYZ.T
    lms = (x @ BRADFORD.T) * gain
    want = (lms @ np.linalg.inv(BRADFORD).T) @ XYZ_TO_RGB.T
    assert np.abs(got - want).max() < 1e-4 * max(1.0, np.abs(want).max())
    # the camera's gains (prepass.passes.postfx.color) turn its illuminant into the library's white
    from prepass.passes.postfx.color import illuminant_xyz, white_balance_gain

    for k, tint in ((3200.0, 0.0), (5600.0, 0.3), (9000.0, -0.5)):
        rgb_illuminant = np.linalg.solve(RGB_TO_XYZ, illuminant_xyz(k, tint))
        g = np.tile(f32(white_balance_gain(k, tint)), (1, 1))
        out = run(gpu, COLOR, "vec4f(white_balance(a.xyz, b.xyz), 0.0)", a=f32([rgb_illuminant]), b=g)[0, :3]
        # XYZ→RGB(RGB→XYZ(1)) is the identity only to the 4 digits of the two matrices
        assert np.abs(out - 1.0).max() < 2e-3, (k, out)


def test_saturation_contrast_lift_gamma_gain(gpu):
    c = colours(6, 0.0, 3.0, extra=[0, 0, 0, 0.18, 0.18, 0.18])
    r = np.random.default_rng(7)
    s = f32(r.uniform(0.0, 2.5, size=(len(c), 1)))
    got = run(gpu, COLOR, "vec4f(adjust_saturation(a.xyz, b.x), 0.0)", a=c, b=s)[:, :3]
    lum = c.astype(np.float64) @ REC709
    want = lum[:, None] + (c - lum[:, None]) * s
    assert np.abs(got - want).max() < 1e-5 * max(1.0, np.abs(want).max())

    k = f32(r.uniform(0.25, 3.0, size=(len(c), 1)))
    got = run(gpu, COLOR, "vec4f(adjust_contrast(a.xyz, b.x), 0.0)", a=c, b=k)[:, :3]
    x = c.astype(np.float64)
    want = np.where(x > 0, 0.18 * (np.maximum(x, 1e-30) / 0.18) ** k.astype(np.float64), 0.0)
    assert rel(got, want, 1e-4) < 2e-5
    assert np.all(got[N] == 0.0) and np.abs(got[N + 1] - 0.18).max() < 1e-6  # mid grey is the pivot

    lift = f32(r.uniform(-0.2, 0.2, size=(len(c), 3)))
    gamma = f32(r.uniform(0.5, 2.0, size=(len(c), 3)))
    gain = f32(r.uniform(0.5, 1.5, size=(len(c), 3)))
    got = run(gpu, COLOR, "vec4f(lift_gamma_gain(a.xyz, b.xyz, g.xyz, k.xyz), 0.0)", a=c, b=lift, g=gamma, k=gain)
    base = np.maximum(c.astype(np.float64) * gain + lift, 0.0)
    want = np.where(base > 0, np.maximum(base, 1e-30) ** (1.0 / gamma.astype(np.float64)), 0.0)
    assert rel(got[:, :3], want, 1e-3) < 3e-5


# -- lib/postfx.wgsl ---------------------------------------------------------------------------------
def test_hdr_sanitize(gpu):
    specials = np.array([np.nan, np.inf, -np.inf, -1.0, 0.0, -0.0, 70000.0, 65504.0, 1e-30, 3.5], np.float32)
    c = np.zeros((len(specials), 3), np.float32)
    c[:, 0] = specials
    c[:, 1] = specials[::-1]
    c[:, 2] = 1.25
    rand = colours(8, 0.0, 1000.0)
    x = np.concatenate([c, rand])
    got = run(gpu, POSTFX, "vec4f(hdr_sanitize(a.xyz), 0.0)", a=x)[:, :3]
    want = np.where(np.isnan(x), 0.0, np.where(np.isposinf(x), 65504.0, np.clip(np.nan_to_num(x, neginf=0.0), 0, 65504)))
    assert np.isfinite(got).all()
    assert np.array_equal(got, want.astype(np.float32).astype(np.float64))


def test_bloom_threshold(gpu):
    c = colours(9, 0.0, 4.0, extra=[0, 0, 0])
    r = np.random.default_rng(10)
    tk = f32(np.column_stack([r.uniform(0.0, 3.0, len(c)), r.uniform(0.0, 1.0, len(c))]))
    got = run(gpu, POSTFX, "vec4f(bloom_threshold(a.xyz, b.x, b.y), 0.0)", a=c, b=tk)[:, :3]
    x = c.astype(np.float64)
    t, k = tk[:, 0].astype(np.float64), tk[:, 1].astype(np.float64)
    k = np.minimum(k, t)  # the knee is at most the threshold
    br = x.max(axis=1)
    soft = np.clip(br - t + k, 0.0, 2.0 * k)
    w = np.maximum(soft * soft / (4.0 * k + 1e-5), br - t) / np.maximum(br, 1e-5)
    want = x * w[:, None]
    assert np.abs(got - want).max() < 2e-5 * max(1.0, np.abs(want).max())
    hard = run(gpu, POSTFX, "vec4f(bloom_threshold(a.xyz, 1.0, 0.0), 0.0)", a=f32([[0.5, 0.2, 0.1], [3.0, 1.0, 0.0]]))
    assert np.all(hard[0, :3] == 0.0) and np.allclose(hard[1, :3], [2.0, 2 / 3, 0.0], atol=1e-6)  # (br − t)/br
    # a knee wider than the threshold: never more than the pixel's own light (before: 6.8× at t = 0)
    dim = f32(np.tile([[0.02, 0.02, 0.02]], (3, 1)))
    tk = f32([[0.0, 0.5], [0.2, 0.5], [0.01, 100.0]])
    w = run(gpu, POSTFX, "vec4f(bloom_threshold(a.xyz, b.x, b.y), 0.0)", a=dim, b=tk)[:, 0] / 0.02
    # t = 0: all of it; t = 0.2 (k → 0.2): the knee's ramp, (br)²/(4t)/br = 0.025; a huge knee: ≤ 1
    assert w[0] == pytest.approx(1.0, abs=1e-5) and w[1] == pytest.approx(0.025, rel=1e-3) and w[2] <= 1.0


def test_coc_physical_and_simple(gpu):
    r = np.random.default_rng(11)
    n = N
    near = 0.1
    depth = f32(np.concatenate([r.uniform(0.0, 1.0, n - 3) ** 3, [0.0, 1.0, near / 5.0]]))
    focus, aperture_mm, focal, px_mm, max_px = 5.0, 50.0 / 1.8, 50.0, 720.0 / 24.0, 40.0
    got = run(gpu, POSTFX, f"vec4f(coc_physical(a.x, {near}, {focus}, {aperture_mm}, {focal}, {px_mm}, {max_px}), 0.0, 0.0, 0.0)",
              a=depth)[:, 0]
    d_mm = np.where(depth > 0, near / np.maximum(depth.astype(np.float64), 1e-30), np.inf) * 1000.0
    s = focus * 1000.0
    with np.errstate(divide="ignore"):
        want = np.clip(aperture_mm * focal / (s - focal) * (1.0 - s / d_mm) * px_mm, -max_px, max_px)
    assert np.abs(got - want).max() < 2e-4
    assert abs(got[n - 1]) < 1e-4  # at the focus distance
    assert got[n - 3] == pytest.approx(aperture_mm * focal / (s - focal) * px_mm, rel=1e-6)  # background: d = ∞

    zn, zf, rate = 3.0, 6.0, 0.4
    got = run(gpu, POSTFX, f"vec4f(coc_simple(a.x, {near}, {zn}, {zf}, {rate}, {max_px}), 0.0, 0.0, 0.0)", a=depth)[:, 0]
    z = near / np.maximum(depth.astype(np.float64), 1e-30)
    outside = np.where(z < zn, z - zn, np.where(z > zf, z - zf, 0.0))
    want = np.where(depth > 0, np.clip(rate * outside, -1, 1) * max_px, max_px)
    assert np.abs(got - want).max() < 2e-4

    params = "DofParams(vec4f(0.1, 5.0, 27.777779, 50.0), vec4f(30.0, 40.0, b.x, 0.4), vec4f(3.0, 6.0, 32.0, 10.0), vec4f(0.0))"
    for model in (0.0, 1.0):
        m = np.full((n, 1), model, np.float32)
        both = run(gpu, POSTFX, f"vec4f(dof_coc(a.x, {params}), 0.0, 0.0, 0.0)", a=depth, b=m)[:, 0]
        expr = "coc_simple(a.x, 0.1, 3.0, 6.0, 0.4, 40.0)" if model else \
            "coc_physical(a.x, 0.1, 5.0, 27.777779, 50.0, 30.0, 40.0)"
        assert np.array_equal(both, run(gpu, POSTFX, f"vec4f({expr}, 0.0, 0.0, 0.0)", a=depth)[:, 0])


def test_vignette_cos4(gpu):
    r = np.random.default_rng(12)
    ndc = f32(np.concatenate([r.uniform(-1, 1, size=(N, 2)), [[0, 0], [1, 1]]]))
    tan_half = np.tan(np.radians([35.0, 20.0]))
    got = run(gpu, POSTFX, f"vec4f(vignette_cos4(a.xy, vec2f({tan_half[0]}, {tan_half[1]})), 0.0, 0.0, 0.0)", a=ndc)[:, 0]
    t = ndc.astype(np.float64) * tan_half
    theta = np.arctan(np.linalg.norm(t, axis=1))
    assert np.abs(got - np.cos(theta) ** 4).max() < 1e-6
    assert got[N] == 1.0


def test_pcg_hash_grain_noise_and_film_grain(gpu):
    r = np.random.default_rng(13)
    v = r.integers(0, 2**24, size=N).astype(np.float32)  # exact as f32
    got = run(gpu, POSTFX, "vec4f(f32(pcg_hash(u32(a.x)) >> 16u), f32(pcg_hash(u32(a.x)) & 0xffffu), 0.0, 0.0)", a=v)
    want = ref_pcg(v.astype(np.uint32))
    assert np.array_equal(got[:, 0], want >> 16) and np.array_equal(got[:, 1], want & 0xFFFF)

    xy = r.integers(0, 4096, size=(N, 3)).astype(np.float32)
    got = run(gpu, POSTFX, "vec4f(grain_noise(vec2u(u32(a.x), u32(a.y)), u32(a.z)), 0.0, 0.0, 0.0)", a=xy)[:, 0]
    want = ref_grain_noise(xy[:, 0].astype(np.uint32), xy[:, 1].astype(np.uint32), xy[:, 2].astype(np.uint32))
    assert np.abs(got - want).max() < 1e-7
    assert abs(want.mean()) < 0.03 and abs(want.var() - 1 / 6) < 0.02  # triangular: mean 0, variance 1/6

    c = colours(14, 0.0, 2.0)
    n = want
    for amount in (0.3, 1.0, 2.26, 4.53):
        got = run(gpu, POSTFX, f"vec4f(film_grain(a.xyz, vec2u(u32(b.x), u32(b.y)), u32(b.z), {amount}), 0.0)",
                  a=c, b=xy)[:, :3]
        b = 1 / max(amount, 1.0)
        mean = 1.0 if amount <= 1 else 0.5 + amount / 6 + b / 2 - b * b / 6  # E[max(1 + a·n, 0)], n triangular
        want = c * (np.maximum(1.0 + amount * n, 0.0) / mean)[:, None]
        assert np.abs(got - want).max() < 4e-6 * max(1.0, want.max())
        # the grain keeps the mean: E(a) is the clipped noise's mean (numeric integral over n)
        t = np.linspace(-1, 1, 200_001)
        density = 1 - np.abs(t)
        assert np.trapezoid(np.maximum(1 + amount * t, 0) * density, t) == pytest.approx(mean, rel=1e-6)
