"""The PostFX chain (prepass/passes/postfx) on the GPU, each effect against its oracle:

- the default chain (no physical camera) is the foundation's output: ACES fitted then sRGB, and no
  other pass runs or allocates anything;
- exposure: "sunny 16" renders 0.18·100000/π · 1/(1.2·2^EV100) ≈ 0.149 before the tone curve;
  auto-exposure meters numpy's log-average and adapts by 1 − e^(−Δt·speed);
- tone curves and colour: the whole tonemap pass against a numpy mirror of it (every operator,
  white balance, saturation, contrast, lift/gamma/gain, vignette, grain);
- bloom: the merged 9-tap blur equals the discrete Gaussian to float precision; energy;
- depth of field: the CoC map equals numpy; pixels at the focus distance are unchanged; blur grows
  as the f-number falls and matches the disk the CoC predicts;
- motion blur: a static scene is bit-identical to no blur; a known camera pan blurs by
  f_px·tan(Δ)·shutter·frame rate pixels; an object's own motion gives its velocity;
- no NaN/Inf in any HDR buffer of the chain with every effect on and a 1e6 cd light in view.
"""

from __future__ import annotations

import numpy as np
import pytest

from prepass import Material, Scene
from prepass.errors import ParameterError
from prepass.geometry import box, plane, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene.camera import Camera, PhysicalCamera

REC709 = np.array([0.2126, 0.7152, 0.0722])
RGB_TO_XYZ = np.array([[0.4125, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
XYZ_TO_RGB = np.array([[3.2410, -1.5374, -0.4986], [-0.9692, 1.8760, 0.0416], [0.0556, -0.2040, 1.0570]])
BRADFORD = np.array([[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]])
MATTE = dict(specular=(0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def lpp(gpu):
    return create_renderer("lightprepass", gpu=gpu)


def fresh(gpu, name="lightprepass", **kw):
    return create_renderer(name, gpu=gpu, **kw)


def shapes_scene(camera=None, ambient=(0.3, 0.3, 0.35)) -> Scene:
    """A plane, six coloured objects, a sun and a few point lights (plain camera by default)."""
    s = Scene(ambient=ambient, background=(0.4, 0.5, 0.8), ev100=2.0)
    s.camera = camera or Camera(position=(0, 2.5, 6), target=(0, 0.5, 0), fov_deg=45)
    s.add(plane((12, 12)), Material(albedo=(0.5, 0.45, 0.4), specular=(0.05, 0.05, 0.05), power=16))
    rng = np.random.default_rng(3)
    ball, cube = uv_sphere(0.5, (24, 12)), box((0.8, 0.8, 0.8))
    for i, x in enumerate(np.linspace(-2.5, 2.5, 6)):
        s.add(ball if i % 2 else cube, Material(albedo=tuple(rng.uniform(0.1, 0.9, 3)), specular=(0.3, 0.3, 0.3),
                                                power=64), position=(x, 0.5, -0.5 * i))
    s.lights.add_directional(direction=(-0.4, -1, -0.3), color=(1, 0.95, 0.9), intensity=8.0)
    s.lights.add_points(position=[(-1.5, 0.7, 1.0), (1.5, 0.7, 0.5), (0, 1.2, -1.5)],
                        color=[(1, 0.3, 0.2), (0.2, 0.5, 1), (1, 1, 0.4)], intensity=30.0, range=4.0)
    return s


def srgb8(linear):
    c = np.maximum(np.asarray(linear, np.float64), 0.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return np.floor(np.clip(s, 0.0, 1.0) * 255.0 + 0.5)


def assert_close_8bit(got, want, frac=0.002):
    d = np.abs(got[..., :3].astype(np.float64) - want)
    assert d.max() <= 2, d.max()
    assert (d > 1).mean() <= frac and (d > 0).mean() < 0.1, ((d > 1).mean(), (d > 0).mean())


# =============================================================================================
# the chain itself
# =============================================================================================
def test_default_chain_is_aces_then_srgb_and_nothing_else_runs(gpu):
    r = fresh(gpu, timestamps=True)
    res = r.render(shapes_scene(), (96, 64), ("color", "exposed", "hdr"))
    assert [p.name for p in r.frame.passes][-5:] == ["exposure", "dof", "motion_blur", "bloom", "tonemap"]
    # off passes declare, allocate and time nothing
    assert set(r.frame.targets) == {"geometry.depth", "geometry.normals", "lights.buffer", "material.hdr",
                                    "output.color"}
    if "gpu_ms" in res.stats:
        assert set(res.stats["gpu_ms"]) == {"geometry", "lights", "material", "tonemap"}
    # the exposed HDR is the renderer's pre-exposed HDR, and the picture is ACES fitted + sRGB of it
    np.testing.assert_allclose(res["exposed"], res["hdr"] * res.exposure, rtol=1e-6, atol=1e-7)
    x = np.maximum(res["exposed"].astype(np.float64), 0)
    aces = np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0, 1)
    assert_close_8bit(res["color"], srgb8(aces))


def test_camera_models_switch_the_effects_between_frames(gpu):
    r = fresh(gpu)
    cam = PhysicalCamera(position=(0, 2.5, 6), target=(0, 0.5, 0), model="pinhole")
    s = shapes_scene(cam)
    active = lambda: {p.name for p in r.frame.passes if getattr(p, "active", True)}  # noqa: E731
    r.render(s, (64, 48))
    assert active() >= {"tonemap"} and not active() & {"exposure", "dof", "motion_blur", "bloom"}
    cam.model = "full-frame 50mm f/1.8"
    r.render(s, (64, 48))
    assert active() & {"exposure", "dof", "motion_blur", "bloom"} == {"dof", "motion_blur", "bloom"}
    assert "dof.coc" in r.frame.targets and "bloom.down1" in r.frame.targets
    cam.model = "phone"
    r.render(s, (64, 48))
    assert "exposure" in active()
    # pass options override the camera, and are validated with the range in the message
    r.update("bloom", enabled=False)
    r.render(s, (64, 48))
    assert "bloom" not in active() and "bloom.down1" not in r.frame.targets
    for pass_name, bad, match in (("bloom", {"levels": 0}, "levels"), ("dof", {"model": "tilt"}, "model"),
                                  ("tonemap", {"operator": "filmic"}, "operator"),
                                  ("motion_blur", {"samples": 2}, "samples"), ("exposure", {"speed": -1}, "speed"),
                                  ("tonemap", {"gamma": (1, 0, 1)}, "gamma"), ("dof", {"enabled": 1}, "enabled")):
        with pytest.raises(ParameterError, match=match):
            r.update(pass_name, **bad)


@pytest.mark.parametrize("name,msaa", [("forward", 4), ("deferred", 1)])
def test_every_renderer_runs_the_whole_chain(gpu, name, msaa):
    cam = PhysicalCamera(position=(0, 2.5, 6), target=(0, 0.5, 0), model="super-35 cine 180° shutter")
    cam.auto_exposure = True
    r = fresh(gpu, name, msaa=msaa)
    s = shapes_scene(cam)
    r.render(s, (80, 48))
    cam.position = cam.position + np.array([0.2, 0.0, 0.0])
    res = r.render(s, (80, 48), ("color", "exposed"))
    assert {p.name for p in r.frame.passes if getattr(p, "active", True)} >= {"exposure", "dof", "motion_blur", "bloom", "tonemap"}
    assert np.isfinite(res["exposed"]).all() and res["color"][..., :3].std() > 3


# =============================================================================================
# exposure
# =============================================================================================
def card_scene(camera, lux=100_000.0, albedo=0.18) -> Scene:
    """An albedo-0.18 Lambertian card facing a sun straight on (N·L = 1), filling the view."""
    s = Scene(ambient=(0, 0, 0), background=(0, 0, 0))
    s.camera = camera
    s.add(plane((40, 40)), Material(albedo=(albedo,) * 3, **MATTE), rotation_deg=(90, 0, 0))
    s.lights.add_directional(direction=(0, 0, -1), color=(1, 1, 1), intensity=lux)
    return s


def test_sunny_16(lpp):
    cam = PhysicalCamera(position=(0, 0, 3), target=(0, 0, 0), fov_deg=30, aperture=16, shutter="1/125", iso=100)
    ev100 = np.log2(16**2 / (1 / 125) * 100 / 100)
    want = 0.18 * 100_000 / np.pi / (1.2 * 2**ev100)
    assert want == pytest.approx(0.149, abs=5e-4)
    res = lpp.render(card_scene(cam), (64, 48), ("exposed", "color"))
    assert res.exposure == pytest.approx(1 / (1.2 * 2**ev100), rel=1e-12)
    e = res["exposed"]
    np.testing.assert_allclose(e, want, rtol=1.5e-3)  # fp16 storage (2⁻¹¹) + float32 shading
    # compensation: +1 EV doubles it
    cam.exposure_compensation = 1.0
    assert lpp.render(card_scene(cam), (64, 48), ("exposed",))["exposed"].mean() == pytest.approx(2 * want, rel=2e-3)


def test_auto_exposure_meters_the_log_average_and_adapts(gpu):
    r = fresh(gpu)
    cam = PhysicalCamera(position=(0, 0, 4), target=(0, 0, 0), fov_deg=40, aperture=16, shutter=1 / 125, iso=100,
                         auto_exposure=True, adaptation_speed=2.0, frame_rate=24.0)
    cam.dof = cam.motion_blur = False
    s = Scene(ambient=(30, 30, 30), background=(0, 0, 0))
    s.camera = cam
    s.add(plane((40, 40)), Material(albedo=(0.5, 0.5, 0.5), **MATTE), rotation_deg=(90, 0, 0))
    rng = np.random.default_rng(1)
    for i in range(8):  # patches of other reflectances: a non-uniform image
        s.add(box((0.6, 0.6, 0.1)), Material(albedo=tuple(rng.uniform(0.02, 0.95, 3)), **MATTE),
              position=(rng.uniform(-1.5, 1.5), rng.uniform(-1, 1), 0.2))
    res = r.render(s, (96, 64), ("hdr", "exposed"))
    ae = r.frame.pass_named("exposure")
    st = ae.state()
    lum = res["hdr"].astype(np.float64) @ REC709
    metered = lum > 1e-4
    log_avg = np.exp2(np.log2(lum[metered]).mean())
    assert st["count"] == metered.sum()
    assert st["average"] == pytest.approx(log_avg, rel=1e-4)
    ev = np.log2(log_avg * 100 / 12.5)
    assert st["ev100"] == pytest.approx(ev, abs=1e-4)  # the first frame jumps to its target
    np.testing.assert_allclose(res["exposed"], np.minimum(res["hdr"] / (1.2 * 2**ev), 65504), rtol=2e-3, atol=1e-6)
    # four times the light: the target is 2 EV up; one frame of 1/24 s at speed 2 moves 1 − e^(−2/24) of the way
    s.ambient = s.ambient * 4
    r.render(s, (96, 64), ("exposed",))
    st2 = ae.state()
    assert st2["target_ev100"] == pytest.approx(ev + 2, abs=2e-3)
    assert st2["ev100"] == pytest.approx(ev + 2 * (1 - np.exp(-2 / 24)), abs=2e-3)
    ae.reset()
    r.render(s, (96, 64))
    assert ae.state()["ev100"] == pytest.approx(ev + 2, abs=2e-3)


@pytest.mark.parametrize("cut", ["switched back on", "another scene and camera", "another model", "another size",
                                 "Renderer.cut() into black"])
def test_auto_exposure_jumps_to_its_target_after_a_cut(gpu, cut):
    """After auto-exposure was off, or on the first frame of another scene and camera — or camera
    model, or frame size, the cuts motion blur knows — the meter's target is taken at once, as a
    fresh renderer does, not adapted from the last shot (before: EV 14.6 instead of 2.2 for the
    first dark frame after a bright one; a model or size change was not a cut; a cut opening on a
    black frame held the last shot's EV, found in review)."""
    def camera():
        cam = PhysicalCamera(position=(0, 0, 4), target=(0, 0, 0), fov_deg=40, model="phone")
        cam.dof = cam.motion_blur = False
        return cam

    r = fresh(gpu)
    cam = camera()
    bright = card_scene(cam, lux=100_000.0)
    for _ in range(3):
        r.render(bright, (64, 48))
    ae = r.frame.pass_named("exposure")
    if cut == "switched back on":
        cam.auto_exposure = False
        dark = card_scene(cam, lux=10.0)
        r.render(dark, (64, 48))
        cam.auto_exposure = True
    elif cut == "another scene and camera":
        dark = card_scene(camera(), lux=10.0)
    size = (64, 48)
    if cut in ("another model", "another size"):  # the same scene and camera, its light dimmed
        dark = bright
        dark.lights.directional["intensity"][:] = 10.0
        if cut == "another model":
            cam.model = "full-frame 50mm f/1.8"
            cam.dof = cam.motion_blur = False
            cam.auto_exposure = True
        else:
            size = (62, 48)
    elif cut == "Renderer.cut() into black":
        dark = card_scene(cam, lux=0.0)  # the first frame of the new shot meters nothing
        r.cut()
        r.render(dark, size)
        dark.lights.directional["intensity"][:] = 10.0
    r.render(dark, size)
    got = ae.state()["ev100"]
    other = fresh(gpu)
    if cut == "Renderer.cut() into black":
        dark.lights.directional["intensity"][:] = 0.0
        other.render(dark, size)
        dark.lights.directional["intensity"][:] = 10.0
    other.render(dark, size)
    assert got == pytest.approx(other.frame.pass_named("exposure").state()["ev100"], abs=1e-4)
    assert got < 7.5


# =============================================================================================
# tone curves and colour: the tonemap pass against a numpy mirror
# =============================================================================================
def pcg(v):
    v = np.asarray(v, np.uint32)
    with np.errstate(over="ignore"):
        state = v * np.uint32(747796405) + np.uint32(2891336453)
        word = ((state >> ((state >> np.uint32(28)) + np.uint32(4))) ^ state) * np.uint32(277803737)
    return (word >> np.uint32(22)) ^ word


def tonemap_numpy(exposed, s: dict) -> np.ndarray:
    """The tonemap pass from its documented formulas (float64), to 8-bit sRGB."""
    from prepass.passes.postfx.color import white_balance_gain

    c = np.asarray(exposed, np.float64).copy()
    h, w = c.shape[:2]
    c *= 2.0 ** s["exposure_compensation"]
    if s["vignette"] > 0:
        y, x = np.mgrid[0:h, 0:w] + 0.5
        t = np.stack([(x / w * 2 - 1) * s["tan_half_fov"][0], (1 - y / h * 2) * s["tan_half_fov"][1]], -1)
        cos4 = np.cos(np.arctan(np.linalg.norm(t, axis=-1))) ** 4
        c *= (1 + (cos4 - 1) * s["vignette"])[..., None]
    amount = s["grain"] * np.sqrt(s["iso"] / 100) * 0.1
    if amount > 0:
        y, x = np.mgrid[0:h, 0:w].astype(np.uint32)
        with np.errstate(over="ignore"):
            h1 = pcg(x + pcg(y + pcg(np.uint32(s["grain_seed"]))))
        n = (h1 >> 8) / 2**24 + (pcg(h1) >> 8) / 2**24 - 1.0
        b = 1 / max(amount, 1.0)
        mean = 1.0 if amount <= 1 else 0.5 + amount / 6 + b / 2 - b * b / 6
        c = c * (np.maximum(1 + amount * n, 0) / mean)[..., None]
    if s["white_balance_k"] is not None:
        g = white_balance_gain(s["white_balance_k"], s["tint"])
        m = XYZ_TO_RGB @ np.linalg.inv(BRADFORD) @ np.diag(g) @ BRADFORD @ RGB_TO_XYZ
        c = np.maximum(c @ m.T, 0)
    if s["saturation"] != 1:
        lum = (c @ REC709)[..., None]
        c = np.maximum(lum + (c - lum) * s["saturation"], 0)
    if s["contrast"] != 1:
        c = np.where(c > 0, 0.18 * (np.maximum(c, 1e-30) / 0.18) ** s["contrast"], 0)
    lift, gamma, gain = (np.array(s[k]) for k in ("lift", "gamma", "gain"))
    c = np.maximum(c * gain + lift, 0) ** (1 / gamma)
    op = s["operator"]
    if op == "aces":
        c = np.clip(c * (2.51 * c + 0.03) / (c * (2.43 * c + 0.59) + 0.14), 0, 1)
    elif op == "reinhard":
        lum = (c @ REC709)[..., None]
        c = np.clip(c * (1 + lum / s["white"] ** 2) / (1 + lum), 0, 1)
    elif op == "hable":
        f = lambda x: (x * (0.15 * x + 0.05) + 0.004) / (x * (0.15 * x + 0.5) + 0.06) - 0.02 / 0.3  # noqa: E731
        c = np.clip(f(2 * c) / f(11.2), 0, 1)
    else:
        c = np.clip(c, 0, 1)
    return srgb8(c)


def test_a_tint_without_a_white_balance_shifts_the_neutral_white(lpp):
    """A tint alone had done nothing (it applied only with a white_balance_k): it now shifts the
    neutral 6504 K, the same picture as white_balance_k = 6504 with that tint — from the tone-map
    options and from the physical camera alike."""
    from prepass.scene.camera import PhysicalCamera

    s = shapes_scene(ambient=(2.0, 2.0, 2.2))
    plain = lpp.render(s, (64, 48))["color"]
    try:
        lpp.update("tonemap", tint=0.5)
        alone = lpp.render(s, (64, 48))["color"]
        lpp.update("tonemap", tint=0.5, white_balance_k=6504.0)
        explicit = lpp.render(s, (64, 48))["color"]
    finally:
        lpp.update("tonemap", tint=None, white_balance_k=None)
    np.testing.assert_array_equal(alone, explicit)
    assert np.abs(alone.astype(int) - plain).max() > 10  # a positive tint takes green away
    assert alone[..., 1].mean() < plain[..., 1].mean()
    cam = s.camera
    s.camera = PhysicalCamera(position=cam.position, target=cam.target, fov_deg=cam.fov_deg, tint=0.5)
    by_camera = lpp.render(s, (64, 48))["color"]
    s.camera.white_balance_k = 6504.0
    np.testing.assert_array_equal(by_camera, lpp.render(s, (64, 48))["color"])


@pytest.mark.parametrize("options", [
    {"operator": "aces"}, {"operator": "reinhard", "white": 3.0}, {"operator": "hable"}, {"operator": "linear"},
    {"operator": "hable", "exposure_compensation": 0.7, "white_balance_k": 3400.0, "tint": 0.3, "saturation": 1.4,
     "contrast": 1.25, "lift": (0.01, 0.0, -0.01), "gamma": (1.1, 1.0, 0.9), "gain": (1.0, 1.1, 0.95),
     "vignette": 0.8, "grain": 0.6, "grain_seed": 7},
], ids=["aces", "reinhard", "hable", "linear", "graded"])
def test_tonemap_pass_matches_numpy(lpp, options):
    defaults = {"operator": None, "white": 4.0, "exposure_compensation": 0.0, "white_balance_k": None, "tint": None,
                "saturation": None, "contrast": None, "lift": (0.0, 0.0, 0.0), "gamma": (1.0, 1.0, 1.0),
                "gain": (1.0, 1.0, 1.0), "vignette": None, "grain": None, "grain_seed": 0}
    lpp.update("tonemap", **{**defaults, **options})
    try:
        s = shapes_scene(ambient=(2.0, 2.0, 2.2))
        res = lpp.render(s, (96, 64), ("color", "exposed"))
        settings = lpp.frame.pass_named("tonemap").settings((96, 64))
        assert settings["operator"] == options["operator"]
        # the vignette's field of view from the camera itself, not from the pass (a mutation audit
        # had dropped the aspect ratio on both sides of the comparison)
        tan_v = np.tan(np.radians(s.camera.fov_deg) / 2)
        settings = {**settings, "tan_half_fov": (tan_v * 96 / 64, tan_v)}
        assert_close_8bit(res["color"], tonemap_numpy(res["exposed"], settings))
    finally:
        lpp.update("tonemap", **defaults)


def test_grain_is_seeded_and_grows_with_iso(lpp):
    cam = PhysicalCamera(position=(0, 0, 3), target=(0, 0, 0), fov_deg=30, model="pinhole")
    s = card_scene(cam, lux=100_000 * 0.18 / 0.18 * 1.2)  # mid grey-ish exposed value
    lpp.update("tonemap", operator="linear", grain=0.5, grain_seed=1)
    try:
        spread = {}
        for iso in (100, 1600):
            cam.iso = iso
            cam.exposure_compensation = -float(np.log2(iso / 100))  # keep the brightness: only the grain changes
            a = lpp.render(s, (96, 64))["color"][..., 0].astype(np.float64)
            b = lpp.render(s, (96, 64))["color"][..., 0].astype(np.float64)
            assert np.array_equal(a, b), "same seed, same grain"
            spread[iso] = a.std()
        assert spread[1600] / spread[100] == pytest.approx(4.0, rel=0.12)  # √(1600/100)
        lpp.update("tonemap", grain_seed=2)
        assert not np.array_equal(lpp.render(s, (96, 64))["color"], a), "another seed, another grain"
    finally:
        lpp.update("tonemap", operator=None, grain=None, grain_seed=0)


# =============================================================================================
# bloom
# =============================================================================================
def gaussian_kernel(sigma: float) -> np.ndarray:
    """The 9-tap normalised Gaussian exp(−i²/2σ²), i = −4..4, written here from its definition (the
    tests had taken bloom.discrete_gaussian itself as their reference: a kernel 0.7× as wide passed)."""
    i = np.arange(-4.0, 5.0)
    w = np.exp(-i * i / (2.0 * sigma * sigma))
    return w / w.sum()


@pytest.mark.parametrize("sigma", [1.0, 1.5, 2.2])
def test_merged_tap_blur_equals_the_discrete_gaussian(gpu, sigma):
    from prepass.passes.postfx.bloom import blur_image, gaussian_taps

    if "float32-filterable" not in gpu.features:
        pytest.skip("needs float32-filterable for an fp32 test image")
    w, off = gaussian_taps(sigma)
    k = gaussian_kernel(sigma)
    assert len(w) == 3 and w[0] + 2 * w[1:].sum() == pytest.approx(1.0, abs=1e-15)
    img = np.random.default_rng(4).random((37, 53, 4)).astype(np.float32) * 10
    for axis in (1, 0):
        got = blur_image(gpu, img, sigma, axis)
        pad = [(0, 0)] * 3
        pad[axis] = (4, 4)
        p = np.pad(img.astype(np.float64), pad, mode="edge")  # clamp-to-edge
        n = img.shape[axis]
        want = sum(k[i + 4] * np.take(p, np.arange(n) + 4 + i, axis=axis) for i in range(-4, 5))
        err = np.abs(got[..., :3] - want[..., :3]).max() / np.abs(want).max()  # rgb (the blur writes a = 1)
        assert err < 4e-6, err  # float precision: lavapipe's bilinear filter itself is good to ~2⁻¹⁸


def bright_spot_scene(camera):
    s = Scene(ambient=(0.2, 0.2, 0.2), background=(0, 0, 0))
    s.camera = camera
    s.add(plane((20, 20)), Material(albedo=(0.5, 0.5, 0.5), **MATTE), rotation_deg=(90, 0, 0))
    s.add(box((0.12, 0.12, 0.12)), Material(albedo=(1, 1, 1), **MATTE), position=(0, 0, 0.1))
    s.lights.add_points(position=[(0, 0, 0.35)], color=[(1, 0.8, 0.6)], intensity=2.0, range=0.3)
    return s


def test_bloom_adds_the_thresholded_energy_and_nothing_below_it(gpu):
    r = fresh(gpu)
    cam = Camera(position=(0, 0, 3), target=(0, 0, 0), fov_deg=30)
    s = bright_spot_scene(cam)
    r.update("bloom", strength=0.5, threshold=1.0, knee=0.25, levels=3)  # the coarsest level still wider than the kernel
    ctx, raw = r.run_frame(s, (128, 96), ("material.hdr", "bloom.hdr"))
    src = np.minimum(raw["material.hdr"][..., :3].astype(np.float64), 65504)
    out = raw["bloom.hdr"][..., :3].astype(np.float64)
    assert src.max() > 4, "the spot must be above the threshold"
    # prefilter in numpy: 2×2 mean, then the soft-knee threshold on the brightest channel
    half = src.reshape(48, 2, 64, 2, 3).mean(axis=(1, 3))
    br = half.max(-1)
    soft = np.clip(br - 1.0 + 0.25, 0, 0.5)
    wgt = np.maximum(soft**2 / (4 * 0.25 + 1e-5), br - 1.0) / np.maximum(br, 1e-5)
    added = out - src
    assert added.min() > -1e-2 * src.max()
    assert added.mean() == pytest.approx(0.5 * (half * wgt[..., None]).mean(), rel=0.03)  # every level keeps energy
    # a threshold above every value blooms nothing: the picture is bit-identical to no bloom
    r.update("bloom", threshold=1000.0, knee=0.0)
    on = r.render(s, (128, 96))["color"]
    r.update("bloom", enabled=False)
    assert np.array_equal(on, r.render(s, (128, 96))["color"])


def numpy_bloom(src, strength, threshold, knee, sigma, levels):
    """The bloom chain in numpy: ⌈half⌉-size levels of 2×2 means (the last row / column repeated
    at odd sizes), the soft-knee threshold on the first, the discrete Gaussian with clamp-to-edge,
    and bilinear upsampling that reads a pixel centre x + ½ at (x + ½)/2 in the coarser level."""
    def halve(a):
        p = np.pad(a, ((0, a.shape[0] % 2), (0, a.shape[1] % 2), (0, 0)), mode="edge")
        return p.reshape(p.shape[0] // 2, 2, p.shape[1] // 2, 2, -1).mean(axis=(1, 3))

    def blur(a):
        k = gaussian_kernel(sigma)
        for axis in (1, 0):
            pad = [(0, 0)] * 3
            pad[axis] = (4, 4)
            p = np.pad(a, pad, mode="edge")
            a = sum(k[i + 4] * np.take(p, np.arange(a.shape[axis]) + 4 + i, axis=axis) for i in range(-4, 5))
        return a

    def upsample(c, shape):
        def taps(n, m):
            t = (np.arange(n) + 0.5) / 2 - 0.5  # the coarse texel coordinate of each fine centre
            i0 = np.floor(t).astype(int)
            return np.clip(i0, 0, m - 1), np.clip(i0 + 1, 0, m - 1), t - i0
        y0, y1, fy = taps(shape[0], c.shape[0])
        x0, x1, fx = taps(shape[1], c.shape[1])
        rows = c[y0] * (1 - fy)[:, None, None] + c[y1] * fy[:, None, None]
        return rows[:, x0] * (1 - fx)[None, :, None] + rows[:, x1] * fx[None, :, None]

    first = halve(src)
    br = first.max(-1)
    soft = np.clip(br - threshold + knee, 0, 2 * knee)
    levels_ = [first * (np.maximum(soft ** 2 / (4 * knee + 1e-5), br - threshold) / np.maximum(br, 1e-5))[..., None]]
    for _ in range(levels - 1):
        levels_.append(halve(levels_[-1]))
    acc = blur(levels_[-1])
    for lv in reversed(levels_[:-1]):
        acc = blur(lv) + upsample(acc, lv.shape[:2])
    return src + strength / levels * upsample(acc, src.shape[:2])


@pytest.mark.parametrize("size", [(101, 75), (97, 61)])
def test_bloom_at_odd_sizes_equals_the_numpy_chain(gpu, size):
    # sizes that do not halve evenly: rounded-to-nearest levels stretched over the finer ones put
    # 12–13 % of the bloom in the wrong place here (and added 11 % to its energy at 101×75)
    r = fresh(gpu)
    cam = Camera(position=(-0.1, 0.08, 3), target=(-0.1, 0.08, 0), fov_deg=30)
    s = bright_spot_scene(cam)
    r.update("bloom", strength=0.5, threshold=1.0, knee=0.25, levels=5, sigma=1.5)
    ctx, raw = r.run_frame(s, size, ("material.hdr", "bloom.hdr"))
    src = np.minimum(raw["material.hdr"][..., :3].astype(np.float64), 65504)
    out = raw["bloom.hdr"][..., :3].astype(np.float64)
    want = numpy_bloom(src, 0.5, 1.0, 0.25, 1.5, 5)
    added = want - src
    assert np.abs(out - want).max() < 0.03 * added.max()
    assert (out - src).sum() == pytest.approx(added.sum(), rel=0.01)


# =============================================================================================
# depth of field
# =============================================================================================
def bars_scene(aperture, focus=0.5, wall=False):
    """Thin bright vertical bars 10.5 m away; optionally a wall exactly at the focus distance."""
    s = Scene(ambient=(1000, 1000, 1000), background=(0, 0, 0))
    for x in np.linspace(-3, 3, 7):
        s.add(box((0.1, 8, 0.1)), Material(albedo=(1, 1, 1), **MATTE), position=(x, 0, -10))
    if wall:
        s.add(plane((0.4, 0.3)), Material(albedo=(0.5, 0.5, 0.5), **MATTE), rotation_deg=(90, 0, 0))
    s.camera = PhysicalCamera(position=(0, 0, focus), target=(0, 0, 0), focal_length_mm=50, aperture=aperture,
                              shutter=1 / 125, iso=100, exposure_compensation=4.0)
    s.camera.motion_blur = False
    return s


@pytest.mark.parametrize("model", ["physical", "simple"])
def test_coc_map_equals_numpy(lpp, model):
    lpp.update("dof", model=model, max_coc_px=24.0, rate=0.8, focus_near=3.5, focus_far=5.0)
    try:
        s = shapes_scene(PhysicalCamera(position=(0, 1.5, 3.5), target=(0, 0.5, -0.5), aperture=0.7,
                                        focal_length_mm=35, focus_distance=4.5, shutter=1 / 60, iso=800))
        s.camera.motion_blur = False
        ctx, raw = lpp.run_frame(s, (144, 96), ("dof.coc", "geometry.depth"))
        want = lpp.frame.pass_named("dof").coc_numpy(raw["geometry.depth"], (144, 96))
        got = raw["dof.coc"].astype(np.float64)
        assert np.abs(got - want).max() < 1e-3 + 1e-5 * np.abs(want).max()
        assert (got < -0.5).any() and (got > 0.5).any(), "the view spans near and far fields"
        if model == "physical":  # independently: the camera's thin-lens formula at the linear depth
            d = np.where(raw["geometry.depth"] > 0, 0.1 / np.maximum(raw["geometry.depth"], 1e-30), np.inf)
            np.testing.assert_allclose(got, s.camera.coc_px(d, 96, 24.0), atol=2e-3)
    finally:
        lpp.update("dof", model="physical", max_coc_px=32.0, rate=0.5, focus_near=None, focus_far=None)


def test_a_wide_frame_of_a_real_camera_records_the_sensors_width(lpp):
    """A 16:9 frame of the full-frame model (sensor_fit "crop") records the sensor's whole width
    and 20.25 of its 24 mm height (found by the camera review: the height had spanned the sensor's,
    the frame seeing 42.7 mm of a 36 mm sensor): its depth equals a plain camera's of the cropped
    vertical field of view (22.89°), its CoC map the thin lens over the 20.25 mm at 90 px, its
    vignette's half extents the sensor's over 2f."""
    size = (160, 90)
    cam = PhysicalCamera(position=(0, 1.5, 3.5), target=(0, 0.5, -0.5), model="full-frame 50mm f/1.8",
                         aperture=1.0, focus_distance=4.0)
    cam.motion_blur = False
    assert cam.fov_y_deg(16 / 9) == pytest.approx(np.degrees(2 * np.arctan(10.125 / 50)))
    s = shapes_scene(cam)
    ctx, raw = lpp.run_frame(s, size, ("dof.coc", "geometry.depth"))
    tan_h, tan_v = lpp.frame.pass_named("tonemap").settings(size)["tan_half_fov"]  # (this frame's camera)
    assert (tan_h, tan_v) == (pytest.approx(18 / 50), pytest.approx(10.125 / 50))
    plain = shapes_scene(Camera(position=(0, 1.5, 3.5), target=(0, 0.5, -0.5), fov_deg=cam.fov_y_deg(16 / 9)))
    _, raw_plain = lpp.run_frame(plain, size, ("geometry.depth",))
    np.testing.assert_array_equal(raw["geometry.depth"], raw_plain["geometry.depth"])
    d = np.where(raw["geometry.depth"] > 0, cam.near / np.maximum(raw["geometry.depth"], 1e-30), np.inf)
    max_px = lpp.frame.pass_named("dof").options.max_coc_px
    want = cam.coc_px(d, 90, max_px, aspect=16 / 9)
    np.testing.assert_allclose(raw["dof.coc"].astype(np.float64), want, atol=2e-3)
    assert np.abs(want).max() > 1.0  # the frame has blur to measure


@pytest.mark.parametrize("near, far, zone", [(None, 5.0, (5.0, 5.0)), (12.0, None, (12.0, 12.0)),
                                              (None, 15.0, (10.0, 15.0)), (None, None, (10.0, 10.0))])
def test_the_simple_models_zone_never_inverts(lpp, near, far, zone):
    """The simple model's zone in focus: a side not given is the focus distance (10 m), and
    never crosses the given one (before: focus_far 5 m gave the inverted zone [10, 5] — nothing
    in focus, 9.9 m at −1.6 px)."""
    lpp.update("dof", model="simple", focus_near=near, focus_far=far)
    try:
        s = shapes_scene(PhysicalCamera(position=(0, 1.5, 3.5), target=(0, 0.5, -0.5), focus_distance=10.0))
        lpp.render(s, (32, 24))
        p = lpp.frame.pass_named("dof").params((32, 24))
        assert (float(p[8]), float(p[9])) == zone
        coc = lpp.frame.pass_named("dof").coc_numpy(np.array([[0.1 / zone[0], 0.1 / zone[1]]], np.float32), (32, 24))
        assert np.abs(coc).max() < 1e-3  # both ends of the zone are sharp
    finally:
        lpp.update("dof", model="physical", focus_near=None, focus_far=None)


def _near_bar_scene(width: float, bar, wall, focus: float = 20.0) -> Scene:
    """An emissive bar ``width`` m wide and 0.4 m high (inside the frame) 2 m before an 85 mm f/1.4
    lens focused ``focus`` m away (the bar's CoC: −18.7 px at 192 px high for 20 m; the wall behind
    at 20 m); ``wall`` None: no wall (black background)."""
    s = Scene(ambient=(0, 0, 0), background=(0, 0, 0))
    if wall is not None:
        s.add(plane((200, 200)), Material(albedo=(0, 0, 0), emissive=wall, **MATTE), rotation_deg=(90, 0, 0),
              position=(0, 0, -20))
    if width:
        s.add(plane((width, 0.4)), Material(albedo=(0, 0, 0), emissive=bar, **MATTE), rotation_deg=(90, 0, 0),
              position=(0, 0, -2))
    # (the height of the image spans the sensor's: the CoC figures of the tests below are in that frame)
    s.camera = PhysicalCamera(position=(0, 0, 0), target=(0, 0, -1), focal_length_mm=85, aperture=1.4,
                              shutter=1 / 125, iso=100, focus_distance=focus, sensor_fit="vertical")
    s.camera.motion_blur = False
    return s


@pytest.mark.parametrize("width", [0.004, 0.02, 0.3], ids=["1px", "7px", "100px"])
@pytest.mark.parametrize("bar, wall", [((1.0, 0.5, 0.2), None), ((1.0, 0.5, 0.2), (0.3, 0.3, 0.3)),
                                       ((0.0, 0.0, 0.0), (0.3, 0.3, 0.3))],
                         ids=["bright-on-black", "bright-on-wall", "black-on-wall"])
def test_the_near_field_spreads_an_objects_light_and_no_more(gpu, width, bar, wall):
    """Blur moves light, it makes none: a bar in the near field spreads the light it has over its
    CoC, and a black bar hides as much of an in-focus wall as it does sharp (the radiance sums,
    with and without depth of field, agree to 3 %; the light a black bar removes to 3 %). Before,
    the composite put the near field over the bar's own sharp colour, and the downsample gave a
    1-px bar its 2×2 block's area: a 1-px bar 2.76× as bright, a 7-px one 1.84×, a 100-px one
    1.05×; a thin black twig took 2.76× its own light out of the wall. A thin bar has no sharp core
    left: its blur is wider than the bar."""
    size = (320, 192)
    r = fresh(gpu)

    def total(s, dof):
        r.update("dof", enabled=dof)
        img = r.render(s, size, ("exposed",))["exposed"][..., :3].astype(np.float64)
        return img.sum((0, 1)), img

    with_dof, img = total(_near_bar_scene(width, bar, wall), True)
    sharp, sharp_img = total(_near_bar_scene(width, bar, wall), False)
    if wall is not None and bar == (0.0, 0.0, 0.0):
        empty, _ = total(_near_bar_scene(0.0, bar, wall), False)
        np.testing.assert_allclose(empty - with_dof, empty - sharp, rtol=0.03)
    else:
        np.testing.assert_allclose(with_dof, sharp, rtol=0.03)
    if width < 0.03 and wall is None:
        assert img.max() < 0.5 * sharp_img.max()


@pytest.mark.parametrize("focus, coc, rtol", [(2.052, -0.546, 0.005), (2.07, -0.73, 0.005), (2.1, -1.02, 0.005),
                                              (2.15, -1.5, 0.01), (2.3, -2.8, 0.01)])
@pytest.mark.parametrize("width", [0.004, 0.02], ids=["1px", "7px"])
def test_a_near_object_barely_out_of_focus_keeps_its_light(gpu, width, focus, coc, rtol):
    """Between ½ and 2 px of CoC a near pixel keeps part of its light sharp and spreads the rest
    (near_spread): the two parts sum to its light (found in review of the first version of the
    near-field fix: 1.47× at −0.73 px, where the spread part was added on top of the whole sharp
    colour; at −2.8 px 1.28×: the few taps a small disk reaches counted it 1.33 times, which the
    spread table now divides out; at −0.55 px 1.03–1.06×: the spread coverage in 1/64 steps)."""
    size = (320, 192)
    r = fresh(gpu)
    sums = []
    for dof in (True, False):
        r.update("dof", enabled=dof)
        res = r.run_frame(_near_bar_scene(width, (1.0, 0.5, 0.2), None, focus), size, ("dof.coc",) if dof else ())
        sums.append(r.render(_near_bar_scene(width, (1.0, 0.5, 0.2), None, focus), size,
                             ("exposed",))["exposed"][..., :3].astype(np.float64).sum())
        if dof:
            assert res[1]["dof.coc"].min() == pytest.approx(coc, abs=0.02)
    assert sums[0] == pytest.approx(sums[1], rel=rtol)


@pytest.mark.parametrize("distance, focus, samples, max_coc, coc_range", [
    (6.0, 1.5, 32, 32.0, (3, 5)), (0.8, 1.5, 32, 32.0, (3, 5)), (3.0, 0.1, 9, 128.0, (100, 129))])
def test_a_small_blur_stays_centred_and_round(gpu, distance, focus, samples, max_coc, coc_range):
    """A thin-lens blur is a disk around the chief ray. A CoC of 2–8 px reaches only the gather's
    innermost taps: one tap at (+1, 0) had moved a blurred square 0.8 px (far, CoC 3.6 px) and 1.6 px
    (near, −4.2 px) to the left and blurred it along x only (σ 2.32 / 2.09 px; found in review). The
    taps' symmetric pairs and the first pair's cross keep it in place and round; an odd count's
    lone last tap, halved and mirrored, no longer moves a wide blur (9 taps, max_coc_px 128)."""
    r = fresh(gpu)
    r.update("dof", samples=samples, max_coc_px=max_coc)
    r.update("bloom", enabled=False)
    r.update("tonemap", vignette=0.0)
    w, h = 160, 120
    cam = PhysicalCamera(position=(0, 0, 0), target=(0, 0, -1), model="full-frame 50mm f/1.8", focus_distance=focus)
    cam.motion_blur = False
    s = Scene(background=(0, 0, 0))
    s.camera = cam
    px = 2 * distance * np.tan(np.radians(cam.fov_deg) / 2) / h  # metres per pixel there
    s.add(plane((6 * px, 6 * px)), Material(albedo=(0, 0, 0), emissive=(1, 1, 1), **MATTE),
          rotation_deg=(90, 0, 0), position=(0, 0, -distance))  # a 6 × 6 px emitter at the centre
    _, raw = r.run_frame(s, (w, h), ("material.hdr", "dof.hdr", "dof.coc"))
    assert coc_range[0] < abs(raw["dof.coc"][h // 2, w // 2]) < coc_range[1]
    ys, xs = np.mgrid[0:h, 0:w] + 0.5

    def moments(img):
        m = img[..., 0].astype(np.float64)
        cx, cy = (m * xs).sum() / m.sum(), (m * ys).sum() / m.sum()
        return cx, cy, np.sqrt((m * (xs - cx) ** 2).sum() / m.sum()), np.sqrt((m * (ys - cy) ** 2).sum() / m.sum())

    sharp, blurred = moments(raw["material.hdr"]), moments(raw["dof.hdr"])
    assert abs(blurred[0] - sharp[0]) < 0.05 and abs(blurred[1] - sharp[1]) < 0.05, (sharp, blurred)
    assert blurred[2] > sharp[2] + 0.3
    if samples >= 32:  # (9 taps over a 128-px disk are not round, only centred: before, 4.9 px off)
        assert abs(blurred[2] - blurred[3]) < 0.05, blurred


@pytest.mark.parametrize("aperture, coc", [(4.0, 1.62), (5.6, 1.15), (8.0, 0.81), (11.0, 0.59)])
def test_a_far_object_barely_out_of_focus_keeps_its_light(gpu, aperture, coc):
    """Between ½ and 2 px of far CoC a pixel keeps part of its light sharp (the composite's
    smoothstep) and spreads the rest: the downsample weighs a far pixel's colour by that part, as
    it does a near one's. Before, a far block took its far pixels' whole colour, so the light a
    barely blurred pixel kept sharp came back in the blur of the background beside it: a 6-px
    emitter at +1.15 px before a black background at +4.8 px had 1.113× its light, 1.067× at +0.81,
    1.044× at +1.62, 1.025× at +0.59 (found this session); within 1 % now."""
    r = fresh(gpu)
    r.update("bloom", enabled=False)
    r.update("tonemap", vignette=0.0)
    w, h, distance = 160, 120, 6.0
    cam = PhysicalCamera(position=(0, 0, 0), target=(0, 0, -1), model="full-frame 50mm f/1.8", focus_distance=1.5,
                         aperture=aperture)
    cam.motion_blur = False
    s = Scene(background=(0, 0, 0))
    s.camera = cam
    px = 2 * distance * np.tan(np.radians(cam.fov_deg) / 2) / h
    s.add(plane((6 * px, 6 * px)), Material(albedo=(0, 0, 0), emissive=(1, 1, 1), **MATTE),
          rotation_deg=(90, 0, 0), position=(0, 0, -distance))
    _, raw = r.run_frame(s, (w, h), ("material.hdr", "dof.hdr", "dof.coc"))
    assert float(raw["dof.coc"][h // 2, w // 2]) == pytest.approx(coc, abs=0.02)
    sharp = raw["material.hdr"][..., :3].astype(np.float64).sum()
    assert raw["dof.hdr"][..., :3].astype(np.float64).sum() == pytest.approx(sharp, rel=0.01)


@pytest.mark.parametrize("adaptive", [False, True], ids=["fixed", "adaptive"])
def test_a_near_object_cut_by_the_frames_edge_stays_opaque_there(gpu, adaptive):
    """A dark near bar (CoC −18.7 px) running off the top of the frame before a bright wall in
    focus: its rows at the frame's edge look like its rows further down — a tap outside the frame
    sees the frame's edge there, what the frame cuts going on past it. (Before, such a tap saw
    nothing: the bar lost half its coverage at the edge and showed the wall through its top rows,
    a light notch ~140 grey levels above the rows below; found in a journey.)"""
    r = fresh(gpu)
    r.update("dof", adaptive_radius=adaptive)
    r.update("bloom", enabled=False)
    r.update("tonemap", vignette=0.0)
    s = _near_bar_scene(0.0, (0, 0, 0), (1.0, 1.0, 1.0))  # the bright wall at the focus distance
    s.add(plane((0.3, 4.0)), Material(albedo=(0, 0, 0), emissive=(0.02, 0.02, 0.02), **MATTE),
          rotation_deg=(90, 0, 0), position=(0, 2.0, -2))  # 100 px wide, from mid-frame up past the top
    img = r.render(s, (320, 192), ("exposed",))["exposed"][..., 0].astype(np.float64)
    inside = slice(112, 124)  # inside the bar's left edge (x = 110), where the disk sees the wall
    top, lower = img[0:3, inside].mean(), img[40:60, inside].mean()
    assert lower < 0.2  # (the bar there: dark)
    assert top == pytest.approx(lower, abs=0.01), (top, lower)  # (before: 0.43 against 0.09)


@pytest.mark.parametrize("width", [100, 101, 103])
def test_the_far_field_blur_stays_in_place_at_odd_widths(gpu, width):
    """A blurred far bar near the right edge keeps its centre within the 2×2 blocks' ½ px at any
    width: the half grid rounds up and the composite samples it at frag/2 half pixels (found in
    review: at 101 px the half grid was 50 wide, sampled at frag/101, and the blur moved 1.34 px)."""
    r = fresh(gpu)
    r.update("bloom", enabled=False)
    r.update("motion_blur", enabled=False)
    r.update("tonemap", vignette=0.0)
    h = 40
    cam = PhysicalCamera(position=(0, 0, 0), target=(0, 0, -1), model="full-frame 50mm f/1.8", aperture=1.0)
    cam.focus_distance = 2.0
    s = Scene(background=(0, 0, 0))
    s.camera = cam
    half_w = 50 * np.tan(np.radians(cam.fov_y_deg(width / h)) / 2) * width / h
    s.add(box((0.6, 200, 0.1)), Material(albedo=(0, 0, 0), emissive=(1, 1, 1), **MATTE), position=(0.8 * half_w, 0, -50))
    _, raw = r.run_frame(s, (width, h), ("dof.hdr", "material.hdr", "dof.coc"))
    assert raw["dof.coc"][h // 2].max() > 2.0  # the bar is blurred
    x = np.arange(width) + 0.5
    sharp = raw["material.hdr"][..., 0].astype(np.float64).sum(0)
    blurred = raw["dof.hdr"][..., 0].astype(np.float64).sum(0)
    assert abs((blurred * x).sum() / blurred.sum() - (sharp * x).sum() / sharp.sum()) < 0.6


@pytest.mark.parametrize("max_coc, samples, focus", [(128, 32, 2.5), (128, 8, 5.0), (64, 32, 2.6)])
def test_a_wide_near_object_keeps_its_light_at_any_gather_radius(gpu, max_coc, samples, focus):
    """With a gather radius far above the blur (max_coc_px 64–128, 8–32 taps) a uniform near field
    still covers its pixels once: the spread table's coverage is interpolated before it is inverted
    and the spread coverage keeps its precision (found in review: 1.38–1.47× gained, and 0.88–0.93×
    lost where the coverage's code took the CoC's bits). Wide bars: within 1.5 %."""
    size = (320, 192)
    r = fresh(gpu)
    r.update("dof", max_coc_px=float(max_coc), samples=samples)
    sums = []
    for dof in (True, False):
        r.update("dof", enabled=dof)
        sums.append(r.render(_near_bar_scene(0.3, (1.0, 0.5, 0.2), None, focus), size,
                             ("exposed",))["exposed"][..., :3].astype(np.float64).sum())
    assert sums[0] == pytest.approx(sums[1], rel=0.015)


@pytest.mark.parametrize("max_coc, samples, coc", [(128, 8, 30.0), (128, 8, 29.5), (128, 32, 14.0), (32, 8, 6.0)])
def test_a_near_object_keeps_its_light_where_a_tap_starts_to_reach_it(gpu, max_coc, samples, coc):
    """Just before a gather tap reaches a blur disk its coverage is the centre's alone, then climbs
    steeply: the downsample sums it exactly (a table interpolated across that kink was off by up to
    24×: a wide near bar kept 4 % of its light at −30 px with max_coc_px 128 and 8 taps; found in
    review). The simple model puts the bar at exactly ``coc``."""
    size = (320, 192)
    r = fresh(gpu)
    r.update("dof", model="simple", max_coc_px=float(max_coc), samples=samples, rate=coc / max_coc,
             focus_near=3.0, focus_far=3.0)
    sums = []
    for dof in (True, False):
        r.update("dof", enabled=dof)
        sums.append(r.render(_near_bar_scene(0.3, (1.0, 0.5, 0.2), None), size,
                             ("exposed",))["exposed"][..., :3].astype(np.float64).sum())
    assert sums[0] == pytest.approx(sums[1], rel=0.01)


@pytest.mark.parametrize("max_coc", [32.0, 64.0])
def test_a_thin_near_bar_keeps_its_light_at_the_coc_the_gather_decodes(gpu, max_coc):
    """The downsample divides a near block's coverage by the gather's at the CoC the gather decodes
    (1/16 px), not the unrounded one: a tap's weight moves with the CoC, so at the unrounded CoC a
    7-px bar at −6.3 px kept 0.99× its light at max_coc_px 32 and 1.06× at 64 (found this session);
    within 0.5 % now."""
    size = (320, 192)
    r = fresh(gpu)
    r.update("dof", max_coc_px=max_coc)
    sums = []
    for dof in (True, False):
        r.update("dof", enabled=dof)
        sums.append(r.render(_near_bar_scene(0.02, (1.0, 0.5, 0.2), None, 2.85), size,
                             ("exposed",))["exposed"][..., :3].astype(np.float64).sum())
    assert sums[0] == pytest.approx(sums[1], rel=0.005)


def test_the_spread_coverage_mirror_is_one_for_a_filled_disk():
    """spread_coverage (numpy mirror of the shader's) at a blur that every tap reaches with full
    weight: the taps' share is the disk's area over its own, radius²/h²·(taps within)/taps → 1."""
    from prepass.passes.postfx.dof import spread_coverage

    assert spread_coverage(32, 8.0, 0.25) == pytest.approx(1.0)  # the centre alone, a blur under ½ px
    assert spread_coverage(128, 8.0, 8.0) == pytest.approx(1.0, rel=0.1)
    assert spread_coverage(128, 8.5, 8.0, crosses=True) == pytest.approx(1.0, rel=0.05)  # adaptive_radius's disk


def test_the_taps_come_in_crosses_that_fill_the_disk():
    """tap_radii / tap_parts with crosses (adaptive_radius; numpy mirrors of the shader's): every
    quad of samples shares a radius;
    the parts sum to the tap count, and the quads' radii are the middles of equal shares of the
    disk's area (the last partial quad's of its own share)."""
    from prepass.passes.postfx.dof import tap_parts, tap_radii

    for taps in (8, 9, 10, 11, 32, 33, 128):
        r, part = tap_radii(taps, 4.0, crosses=True), tap_parts(taps, crosses=True)
        assert len(r) == len(part) == 4 * -(-taps // 4)
        assert part.sum() == pytest.approx(taps)
        assert np.all(r.reshape(-1, 4) == r.reshape(-1, 4)[:, :1])
        assert np.all(np.diff(r) >= 0) and r[-1] < 4.0
        # area shares: the disk to radius rₖ holds the quads before k and half of quad k (the first
        # quad nearer, at √(½/taps))
        share = np.cumsum(part.reshape(-1, 4).sum(1)) - part.reshape(-1, 4).sum(1) / 2
        share[0] = 0.5
        np.testing.assert_allclose((r[::4] / 4.0) ** 2, share / taps, rtol=1e-12)


def _erode(mask: np.ndarray, iterations: int) -> np.ndarray:
    """Binary erosion with the 4-neighbour cross, ``iterations`` times (outside the image is False),
    like scipy.ndimage.binary_erosion — numpy only."""
    m = mask.copy()
    for _ in range(iterations):
        p = np.pad(m, 1, constant_values=False)
        m = p[1:-1, 1:-1] & p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]
    return m


def test_pixels_at_the_focus_distance_are_unchanged(lpp):
    s = bars_scene(1.4, focus=1.0, wall=True)
    on = lpp.render(s, (128, 96), ("color", "depth"))
    assert lpp.frame.pass_named("dof").active
    lpp.update("dof", enabled=False)
    try:
        off = lpp.render(s, (128, 96), ("color",))
    finally:
        lpp.update("dof", enabled=None)
    wall = np.abs(on["depth"] - 0.1 / 1.0) < 1e-6  # reverse-Z depth of the wall
    # away from its silhouette by more than the largest blur radius

    inner = _erode(wall, 18)
    assert inner.sum() > 200
    assert np.array_equal(on["color"][inner], off["color"][inner])
    assert not np.array_equal(on["color"], off["color"]), "the bars behind are blurred"


def _edge_ramp(row: np.ndarray, lo: float, hi: float) -> float:
    """The 10–90 % width (px, interpolated) of a rising edge in ``row`` from ``lo`` to ``hi``."""
    t = (row - lo) / (hi - lo)

    def cross(v):
        i = int(np.argmax(t > v))
        return i - 1 + (v - t[i - 1]) / (t[i] - t[i - 1])

    return cross(0.9) - cross(0.1)


def _disk_edge_ramp(coc: float) -> float:
    """The 10–90 % width of a straight edge blurred by a uniform disk of diameter ``coc`` px."""
    rho = abs(coc) / 2
    x = np.linspace(-rho, rho, 20001)
    cdf = np.cumsum(np.sqrt(np.maximum(rho * rho - x * x, 0.0)))
    cdf /= cdf[-1]
    return float(x[np.argmax(cdf > 0.9)] - x[np.argmax(cdf > 0.1)])


def test_a_near_edge_blurs_more_at_every_wider_aperture(gpu):
    """With adaptive_radius a near edge's blur follows its CoC at every f-number: its 10–90 % ramp
    grows with every stop from f/16 to f/1.4 and stays within 2.5 px of a disk blur of that CoC (the
    half-resolution blocks add up to ~2 px at the smallest CoCs). The gather's disk is then the
    frame's widest blur (dof.reach); over a disk of max_coc_px/4 (the default) a small blur meets
    only its innermost taps — the ramp is 4.7–4.8 px for every CoC from −3.3 to −6.5 px (f/8 to f/4)
    and 8.0–8.1 px at −9.3 and −13.1 px (f/2.8, f/2: 0.9 px under the disk's)."""
    r = fresh(gpu)
    r.update("dof", adaptive_radius=True)
    r.update("bloom", enabled=False)
    r.update("tonemap", vignette=0.0)
    w, h = 320, 192
    ramps, cocs = [], []
    for n in (16.0, 11.0, 8.0, 5.6, 4.0, 2.8, 2.0, 1.4):
        s = _near_bar_scene(0.3, (1.0, 1.0, 1.0), None)
        s.camera.aperture = n
        _, raw = r.run_frame(s, (w, h), ("dof.hdr", "dof.coc"))
        row = raw["dof.hdr"][h // 2, : w // 2, 0].astype(np.float64)  # the bar's left edge, black to lit
        ramps.append(_edge_ramp(row, row[:20].mean(), raw["dof.hdr"][h // 2, w // 2 - 3: w // 2 + 3, 0].mean()))
        cocs.append(float(raw["dof.coc"][h // 2, w // 2]))
    assert all(b > a + 0.2 for a, b in zip(ramps, ramps[1:])), (ramps, cocs)
    for ramp, coc in zip(ramps, cocs):
        assert _disk_edge_ramp(coc) - 0.5 < ramp < _disk_edge_ramp(coc) + 2.5, (ramp, coc)


def test_the_gather_disk_holds_the_frames_widest_blur(gpu):
    """With adaptive_radius, dof.reach, one texel, is the frame's widest blur radius (half-res px):
    the numpy maximum of |CoC|/4 over the 16 × 16-pixel tiles of dof.tiles (0 within ½ px of focus),
    so the gather's disk (reach + ½) holds every tap whose weight is not 0."""
    r = fresh(gpu)
    r.update("dof", adaptive_radius=True)
    s = _near_bar_scene(0.3, (1.0, 0.5, 0.2), (0.3, 0.3, 0.3))  # a near bar (−18.7 px) before a wall in focus
    w, h = 200, 120
    _, raw = r.run_frame(s, (w, h), ("dof.coc", "dof.tiles", "dof.reach"))
    coc = np.abs(raw["dof.coc"].astype(np.float64))
    tiles_y, tiles_x = -(-h // 16), -(-w // 16)
    pad = np.zeros((tiles_y * 16, tiles_x * 16))
    pad[:h, :w] = coc
    tile = pad.reshape(tiles_y, 16, tiles_x, 16).max(axis=(1, 3))
    tile = np.where(tile > 0.5, tile * 0.25, 0.0)
    np.testing.assert_allclose(raw["dof.tiles"], tile, rtol=1e-6)
    assert tile.min() == 0.0 and 2.5 < tile.max()  # (sharp tiles and blurred ones: the bar at −11.7 px)
    assert raw["dof.reach"].shape[:2] == (1, 1) and float(raw["dof.reach"][0, 0]) == pytest.approx(tile.max())


@pytest.mark.parametrize("samples", [8, 32])
@pytest.mark.parametrize("left", [116, 124, 132, 220])
@pytest.mark.parametrize("adaptive", [False, True], ids=["fixed", "adaptive"])
def test_a_thin_near_bar_keeps_its_light_beside_a_wide_dark_blur(gpu, samples, left, adaptive):
    """A 7-px bright near bar (CoC −18.7 px) beside the edge of a black plane 0.5 m away (CoC −81)
    at max_coc_px 128 keeps its light within 1 %: one gather disk for the frame (max_coc_px/4, or
    with adaptive_radius the frame's widest blur), so the downsample's coverage is the gather's.
    (Found in review of a disk per 16-px tile, the widest blur within reach of it: the bar's
    coverage was taken for its own tile's disk, the pixels of the next tile gathered it over
    another, and it gained 31–85 % of its light, with a seam at the tile border.)"""
    size = (320, 192)
    r = fresh(gpu)
    r.update("dof", max_coc_px=128.0, samples=samples, adaptive_radius=adaptive)
    px_bar = 96 / (2 * 12 / 85)  # pixels per metre at 2 m (85 mm, 24 mm frame height, 192 px)
    px_occ = 96 / (0.5 * 12 / 85)

    def scene(occluder):
        s = Scene(ambient=(0, 0, 0), background=(0, 0, 0))
        x = (left - 160 + 0.02 * px_bar / 2) / px_bar
        s.add(plane((0.02, 0.4)), Material(albedo=(0, 0, 0), emissive=(1.0, 0.5, 0.2), **MATTE),
              rotation_deg=(90, 0, 0), position=(x, 0, -2))
        if occluder:  # its right edge at x = 40 px
            s.add(plane((2.0, 2.0)), Material(albedo=(0, 0, 0), emissive=(0, 0, 0), **MATTE),
                  rotation_deg=(90, 0, 0), position=(-120 / px_occ - 1.0, 0, -0.5))
        s.camera = _near_bar_scene(0.0, (0, 0, 0), None).camera
        return s

    def total(s, dof):
        r.update("dof", enabled=dof)
        return r.render(s, size, ("exposed",))["exposed"][..., :3].astype(np.float64).sum()

    assert total(scene(True), True) == pytest.approx(total(scene(False), False), rel=0.01)


@pytest.mark.parametrize("adaptive", [False, True], ids=["fixed", "adaptive"])
def test_a_wide_blur_entering_the_frame_changes_nothing_far_from_it(gpu, adaptive):
    """A black near plane (CoC −81 px at max_coc_px 128) sliding in at the frame's left edge leaves
    a static bar on the right exactly as it was with the default fixed disk; with adaptive_radius
    the frame's disk grows with it, and the bar's blur changes (the documented limit: for stills)."""
    r = fresh(gpu)
    r.update("dof", max_coc_px=128.0, adaptive_radius=adaptive)
    r.update("bloom", enabled=False)
    r.update("tonemap", vignette=0.0)
    px_occ = 96 / (0.5 * 12 / 85)  # pixels per metre at 0.5 m (85 mm, 24 mm frame height, 192 px)
    frames = []
    for edge in (-200, -156):  # the plane's right edge in px from the centre: outside, then 4 px in
        s = _near_bar_scene(0.0, (0, 0, 0), (0.3, 0.3, 0.3))  # the wall in focus
        s.add(plane((0.02, 0.4)), Material(albedo=(0, 0, 0), emissive=(1.0, 0.5, 0.2), **MATTE),
              rotation_deg=(90, 0, 0), position=(0.25, 0, -2))  # a 7-px bar at −18.7 px, at x ≈ 245
        s.add(plane((2.0, 2.0)), Material(albedo=(0, 0, 0), emissive=(0, 0, 0), **MATTE),
              rotation_deg=(90, 0, 0), position=(edge / px_occ - 1.0, 0, -0.5))
        frames.append(r.render(s, (320, 192), ("exposed",))["exposed"][:, 200:, :3].astype(np.float64))
    assert frames[0].max() > 0.1  # (the bar is in the region)
    change = np.abs(frames[1] - frames[0]).max() / frames[0].max()
    if adaptive:
        assert change > 0.02  # (a review measured 19–65 % on a 1-px bar's peak)
    else:
        assert change == 0.0


def test_blur_grows_as_the_f_number_falls(lpp):
    W, H = 192, 128
    stds, sharpness = [], []
    for n in (16.0, 8.0, 4.0, 2.0, 1.4):
        s = bars_scene(n)
        ctx, raw = lpp.run_frame(s, (W, H), ("dof.hdr", "material.hdr", "dof.coc"))
        row = raw["dof.hdr"][H // 2, :, 0].astype(np.float64)
        src = raw["material.hdr"][H // 2, :, 0].astype(np.float64)
        x = np.arange(W) + 0.5
        win = slice(W // 2 - 14, W // 2 + 14)  # the middle bar

        def spread(p):
            p, xs = p[win], x[win]
            mu = (p * xs).sum() / p.sum()
            return np.sqrt(((xs - mu) ** 2 * p).sum() / p.sum())

        stds.append(spread(row))
        sharpness.append(np.abs(np.diff(row)).sum() / row.sum())
        coc = float(raw["dof.coc"][H // 2, W // 2])
        assert coc == pytest.approx(s.camera.coc_px(10.5, H), rel=1e-3)
        if n <= 2.0:  # a disk of diameter coc: σ along x is coc/4 (plus the bar's own width)
            assert spread(row) == pytest.approx(np.hypot(coc / 4, spread(src)), rel=0.15)
    assert all(a < b for a, b in zip(stds, stds[1:])), stds
    assert all(a > b for a, b in zip(sharpness, sharpness[1:])), sharpness


# =============================================================================================
# motion blur
# =============================================================================================
def line_scene(yaw_deg, shutter=1 / 48):
    s = Scene(ambient=(3000, 3000, 3000), background=(0, 0, 0))
    s.add(box((0.06, 6, 0.06)), Material(albedo=(1, 1, 1), **MATTE), position=(0, 0, -3))
    y = np.radians(yaw_deg)
    s.camera = PhysicalCamera(position=(0, 0, 0), target=(np.sin(y), 0, -np.cos(y)), fov_deg=60, aperture=16,
                              shutter=shutter, iso=100, frame_rate=24)
    s.camera.dof = False
    return s


@pytest.mark.parametrize("always_draw", [False, True], ids=["camera-only velocity", "velocity drawn"])
def test_static_scene_is_bit_identical_to_no_motion_blur(gpu, always_draw):
    r = fresh(gpu)
    r.update("motion_blur", always_draw=always_draw)
    s = shapes_scene(PhysicalCamera(position=(0, 2.5, 6), target=(0, 0.5, 0), aperture=8, shutter=1 / 4, iso=100))
    s.camera.dof = False
    r.render(s, (96, 64))
    ctx, raw = r.run_frame(s, (96, 64), ("output.color", "motion.velocity"))
    assert r.frame.pass_named("motion_blur").active
    assert not raw["motion.velocity"].any()
    r.update("motion_blur", enabled=False)
    _, off = r.run_frame(s, (96, 64), ("output.color",))
    assert np.array_equal(raw["output.color"], off["output.color"])


@pytest.mark.parametrize("always_draw", [False, True], ids=["camera-only velocity", "velocity drawn"])
def test_a_camera_pan_blurs_by_the_computed_pixels(gpu, always_draw):
    r = fresh(gpu)
    r.update("motion_blur", always_draw=always_draw)
    W, H, yaw = 160, 90, 20.0
    s = line_scene(0)
    r.render(s, (W, H))
    y = np.radians(yaw)
    s.camera.target = (np.sin(y), 0, -np.cos(y))  # the same scene and camera, turned: motion (not a cut)
    ctx, raw = r.run_frame(s, (W, H), ("motion.velocity", "motion.hdr", "material.hdr"))
    f_px = (H / 2) / np.tan(np.radians(30))
    shift = f_px * np.tan(np.radians(yaw))  # the line was at the centre; it is now shift px to the left
    row = H // 2
    src = raw["material.hdr"][row, :, 0].astype(np.float64)
    out = raw["motion.hdr"][row, :, 0].astype(np.float64)
    x = np.arange(W) + 0.5
    line_x = (src * x).sum() / src.sum()
    assert line_x == pytest.approx(W / 2 - shift, abs=1.0)
    col = int(line_x)
    v = raw["motion.velocity"][row, col].astype(np.float64)
    # that pixel's own displacement: now at angle atan(x/f), a frame ago yaw further to the right
    x_now = col + 0.5 - W / 2
    expected = x_now - f_px * np.tan(np.arctan(x_now / f_px) + np.radians(yaw))
    assert v[0] == pytest.approx(expected, abs=0.03) and abs(v[1]) < 0.1
    blur = shift * (1 / 48) * 24  # velocity × shutter / frame time: a 180° shutter, half the motion

    def var(p):
        mu = (p * x).sum() / p.sum()
        return ((x - mu) ** 2 * p).sum() / p.sum()

    length = np.sqrt(12 * (var(out) - var(src)))  # a box of length L has variance L²/12
    assert length == pytest.approx(blur, rel=0.04), (length, blur)
    assert out.sum() == pytest.approx(src.sum(), rel=0.01)  # the blur moves light, it does not make it


def test_object_motion_gives_its_velocity(gpu):
    r = fresh(gpu)
    W, H = 128, 96
    s = Scene(ambient=(3000, 3000, 3000), background=(0, 0, 0))
    s.camera = PhysicalCamera(position=(0, 0, 0), target=(0, 0, -1), fov_deg=50, aperture=16, shutter=1 / 48,
                              iso=100)
    s.camera.dof = False
    s.add(box((0.4, 0.4, 0.4)), Material(albedo=(1, 1, 1), **MATTE), position=(0, 0, -3))
    r.render(s, (W, H))
    if hasattr(s, "move"):
        s.move([0], translations=[(0.3, 0.0, -3.0)])  # 0.3 m to the right
    else:  # pragma: no cover - the scene system before its transform tree
        s.world[0, 0, 3] += 0.3
    ctx, raw = r.run_frame(s, (W, H), ("motion.velocity",))
    f_px = (H / 2) / np.tan(np.radians(25))
    vel = raw["motion.velocity"].astype(np.float64)
    # the front face (z = −2.8) moved by f_px·0.3/2.8 pixels
    assert vel[H // 2, W // 2 + 8, 0] == pytest.approx(f_px * 0.3 / 2.8, rel=0.02)
    assert abs(vel[H // 2, W // 2 + 8, 1]) < 0.05
    assert not vel[5, 5].any(), "the background did not move"


# =============================================================================================
# no NaN / Inf anywhere
# =============================================================================================
def test_all_effects_on_no_nan_or_inf_even_with_a_1e6_light(gpu):
    cam = PhysicalCamera(position=(0, 1.5, 4), target=(0, 0.3, 0), model="super-35 cine 180° shutter")
    cam.aperture, cam.shutter, cam.iso = 0.5, 30.0, 204800  # EV100 ≈ −17.9: an enormous exposure
    cam.auto_exposure = True
    s = shapes_scene(cam)
    s.lights.add_points(position=[(0.3, 0.05, 1.0)], color=[(1, 1, 1)], intensity=1e6, range=3.0)
    r = fresh(gpu)
    r.update("tonemap", white_balance_k=4000.0, saturation=1.2, contrast=1.1, vignette=0.5, grain=0.3)
    # the meter held at that exposure: auto-exposure pre-exposes with what it metered, which would
    # otherwise keep the light within fp16
    r.update("exposure", min_ev100=-20.0, max_ev100=-17.9)
    r.render(s, (96, 64))
    cam.position = cam.position + np.array([0.1, 0.0, 0.0])
    floats = ("rgba16float", "rg16float", "r32float")
    names = [n for n, t in r.frame.targets.items() if t.format in floats and t.samples == 1]
    ctx, raw = r.run_frame(s, (96, 64), tuple(names))
    assert {p.name for p in r.frame.passes if getattr(p, "active", True)} == {"geometry", "lights", "material", "exposure", "dof",
                                                           "motion_blur", "bloom", "tonemap"}
    chain = [n for n in names if n.split(".")[0] in ("exposure", "dof", "motion", "bloom")]
    assert len(chain) > 10
    hdr = raw["material.hdr"][..., :3].astype(np.float32)
    saturated = (~np.isfinite(hdr)).any() or hdr.max() >= 65504  # lavapipe converts and blends towards zero: 65504
    bad = [n for n in chain if not np.isfinite(raw[n].astype(np.float32)).all()]
    assert not bad, f"non-finite values in {bad}"
    assert saturated, "the 1e6 cd light must overflow the renderer's fp16 HDR"
    assert all(raw[n].astype(np.float32).max() <= 65504 for n in chain)
    assert r.frame.pass_named("exposure").state()["correction"] > 0


INJECT = """
#include "lib/fullscreen.wgsl"
@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}
struct Out {
    @location(0) colour: vec4f,
    @builtin(frag_depth) depth: f32,
};
@fragment
fn fs_main(@builtin(position) p: vec4f) -> Out {
    let k = (u32(p.x) + 7u * u32(p.y)) % 7u;
    var c = vec3f(0.2, 0.5, 1.0) * (1.0 + 0.05 * p.x);
    if (k == 0u) { c = vec3f(bitcast<f32>(0x7fc00000u)); }           // NaN
    if (k == 1u) { c = vec3f(bitcast<f32>(0x7f800000u), 1.0, 0.0); } // +inf
    if (k == 2u) { c = vec3f(bitcast<f32>(0xff800000u)); }           // -inf
    if (k == 3u) { c = vec3f(1e30, -1.0, 3.0); }                     // beyond half floats
    var out: Out;
    out.colour = vec4f(c, 1.0);
    out.depth = select(0.1 / (1.0 + 0.1 * p.y), 0.0, p.y < 4.0);     // 1 m … far, background on top
    return out;
}
"""


class _Inject:
    """A pass writing an HDR image full of NaN, ±inf and out-of-range values, and a depth."""

    name = "inject"
    reads: dict = {}
    shader = None

    def __init__(self):
        from prepass.frame import Target

        self.writes = (Target("inject.hdr", "rgba16float"), Target("inject.depth", "depth32float"))

    def execute(self, ctx, encoder):
        from prepass.passes.common import pipeline_layout
        from prepass.shaders.compose import shader_module

        module = shader_module(ctx.gpu, "<test-inject>", source=INJECT)
        pipe = ctx.device.create_render_pipeline(
            layout=pipeline_layout(ctx.gpu, "inject", []),
            vertex={"module": module, "entry_point": "vs_main", "buffers": []},
            primitive={"topology": "triangle-list", "cull_mode": "none"},
            depth_stencil={"format": "depth32float", "depth_write_enabled": True, "depth_compare": "always"},
            fragment={"module": module, "entry_point": "fs_main",
                      "targets": [{"format": "rgba16float", "write_mask": 0xF}]})
        rp = ctx.begin_render_pass(
            encoder, color_attachments=[{"view": ctx.view("inject.hdr"), "load_op": "clear", "store_op": "store",
                                         "clear_value": (0, 0, 0, 0)}],
            depth_stencil_attachment={"view": ctx.view("inject.depth"), "depth_load_op": "clear",
                                      "depth_store_op": "store", "depth_clear_value": 0.0})
        rp.set_pipeline(pipe)
        rp.draw(3, 1, 0, 0)
        rp.end()


@pytest.mark.parametrize("over", [False, True], ids=["effects", "with transparent objects and particles"])
def test_nan_and_inf_in_the_input_never_leave_the_first_pass(gpu, over):
    """Whichever pass leads the chain — auto-exposure, or the transparent objects and particles
    drawn over the image — no NaN or inf leaves it."""
    from prepass.frame import Frame
    from prepass.passes.postfx import output_chain
    from prepass.renderers.scene_data import SceneData

    cam = PhysicalCamera(position=(0, 1.5, 4), target=(0, 0.3, 0), model="full-frame 50mm f/1.8")
    cam.auto_exposure = True
    s = shapes_scene(cam)
    if over:
        s.add(box((0.5, 0.5, 0.5)), Material(albedo=(0.3, 0.6, 0.9), alpha_mode="blend", opacity=0.5),
              position=(0.0, 0.5, 1.5))
        s.add_particles(positions=[[0.0, 0.5, 2.0], [0.3, 0.8, 1.0]], color=(2.0, 1.0, 0.5), size=6.0)
    chain = output_chain("inject.hdr", depth="inject.depth")
    frame = Frame([_Inject(), *chain])
    data = SceneData(gpu)
    for frame_no in range(2):
        for p in chain:
            p.prepare(s, data)
        frame.update("tonemap", grain=0.5, vignette=0.5, white_balance_k=3000.0, saturation=1.5)
        data.update(s, (64, 48))
        names = tuple(n for n, t in frame.targets.items() if t.format != "depth32float")
        ctx, raw = frame.run(gpu, (64, 48), data, readback=names)
        cam.position = cam.position + np.array([0.3, 0.0, 0.0])
    assert {p.name for p in chain if p.active} == ({"exposure", "dof", "motion_blur", "bloom", "tonemap"}
                                                   | ({"transparent", "particles"} if over else set()))
    src = raw["inject.hdr"].astype(np.float32)
    assert np.isnan(src).any() and np.isposinf(src).any() and np.isneginf(src).any()
    bad = [n for n in names if n != "inject.hdr" and not np.isfinite(raw[n].astype(np.float32)).all()]
    assert not bad, bad


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_an_empty_scene_renders_with_motion_blur_on(gpu, name):
    """No objects and a physical camera (motion blur on): the velocity pass's full-screen draw still
    binds the instance-slot table, which an empty scene once left unallocated (a wgpu TypeError);
    the image is the background."""
    cam = PhysicalCamera(position=(0.0, 4.0, 0.0), target=(0, 0, 0), up=(0.0, 0.0, -1.0), fov_deg=40,
                         aperture=16, shutter=1 / 48, iso=100)
    cam.dof = False
    s = Scene(background=(0.2, 0.3, 0.4))
    s.camera = cam
    r = fresh(gpu, name)
    r.render(s, (32, 32))
    res = r.render(s, (32, 32), ("color",))
    assert r.frame.pass_named("motion_blur").active
    assert np.array_equal(res["color"], np.broadcast_to(res["color"][0, 0], res["color"].shape))


@pytest.mark.parametrize("grading", [dict(gamma=(0.1, 0.1, 0.1)), dict(contrast=4.0),
                                     dict(gain=(10, 10, 10), gamma=(0.2, 0.2, 0.2))])
@pytest.mark.parametrize("operator", ["aces", "hable", "reinhard"])
def test_grading_beyond_float_range_stays_white(gpu, operator, grading):
    """A steep gamma or contrast (inside their documented ranges) can push a bright pixel past
    float32: it shows white, as without the grading (before: inf/inf in ACES and Hable, black)."""
    s = Scene(ambient=(0, 0, 0), background=(0, 0, 0), ev100=0.0)
    s.camera = Camera(position=(0, 0, 4), target=(0, 0, 0), fov_deg=40)
    s.add(plane((40, 40)), Material(albedo=(0, 0, 0), specular=(0, 0, 0), emissive=(100.0, 100.0, 100.0)),
          rotation_deg=(90, 0, 0))
    r = create_renderer("lightprepass", gpu)
    r.update("tonemap", operator=operator, **grading)
    assert (r.render(s, (32, 24), ("color",))["color"][..., :3] == 255).all()


@pytest.mark.parametrize("cut", ["another scene", "another camera", "another size", "another camera model"])
def test_a_cut_has_no_motion_blur(gpu, cut):
    """Motion blur needs a previous frame of the same shot: after another scene, camera object,
    camera model or frame size the first frame is sharp — equal to a fresh renderer's (before: the
    whole frame smeared by the jump from the last shot; a model switch by a zoom blur)."""
    r = fresh(gpu)
    r.render(line_scene(30), (96, 64))
    s = line_scene(0)
    size = (96, 64)
    if cut == "another camera model":
        s.camera.model = "full-frame 50mm f/1.8"
        s.camera.dof = False
        r.render(s, size)
        s.camera.model = "phone"
        s.camera.dof = False
    elif cut == "another camera":
        r.render(s, size)
        s.camera = line_scene(30).camera
    elif cut == "another size":
        r.render(s, (80, 60))
        s.camera.target = (0.5, 0, -0.85)
    got = r.render(s, size, ("exposed",))["exposed"]
    assert np.array_equal(got, fresh(gpu).render(s, size, ("exposed",))["exposed"])


@pytest.mark.parametrize("renderer", ["forward", "lightprepass"])
def test_under_msaa_a_sharp_object_does_not_bleed_into_the_blurred_background(gpu, renderer):
    """A red box in focus at 2 m before a blue wall at 20 m (CoC 22.6 px): at MSAA 4 a silhouette
    pixel takes its nearest sample's CoC, so no red reaches the wall's blur more than 2 px from the
    box, as at 1× (found in review: sample 0 — or lightprepass's single-sampled depth — gave such
    pixels the wall's CoC, and the box bled ~1,100 pixels of red)."""
    from prepass.geometry import plane

    def scene():
        s = Scene(ambient=(1000, 1000, 1000), background=(0, 0, 0))
        s.add(plane((200, 200)), Material(albedo=(0.0, 0.05, 0.3), specular=(0, 0, 0)), rotation_deg=(90, 0, 0),
              position=(0, 0, -20))
        s.add(box((0.5, 0.5, 0.5)), Material(albedo=(1.0, 0.0, 0.0), specular=(0, 0, 0)), position=(0, 0, -2),
              rotation_deg=(0, 0, 30))
        s.camera = PhysicalCamera(position=(0, 0, 0), target=(0, 0, -1), focal_length_mm=85, aperture=0.7,
                                  shutter=1 / 125, iso=100, exposure_compensation=4.0, focus_distance=1.75)
        s.camera.motion_blur = False
        return s

    size = (160, 96)
    depth = create_renderer("forward", gpu).render(scene(), size, ("depth",))["depth"]
    near = depth > 0.1 / 5.0  # the box (the wall is at depth 0.1/20)
    for _ in range(2):
        p = np.pad(near, 1)
        near = p[1:-1, 1:-1] | p[:-2, 1:-1] | p[2:, 1:-1] | p[1:-1, :-2] | p[1:-1, 2:]
    got = create_renderer(renderer, gpu, msaa=4).render(scene(), size, ("exposed",))["exposed"]
    box_red = np.median(got[..., 0][depth > 0.1 / 5.0])
    assert (got[..., 0][~near] > 0.01 * box_red).sum() == 0


@pytest.mark.parametrize("max_coc", [2.0, 3.0])
def test_a_near_bar_keeps_its_light_with_a_small_blur_limit(gpu, max_coc):
    """A small blur limit: a thin near bar at −2 px of CoC keeps its light (found in review: at
    max_coc_px 2 every tap landed on the block itself, nothing estimated what the bar hid, and its
    spread light came back on top of its own — 1.49×), and from 3 on it is blurred still (a first fix
    had stopped the near field's blur below 4)."""
    r = fresh(gpu)
    r.update("dof", model="simple", max_coc_px=max_coc, samples=32, rate=min(2.0, max_coc) / max_coc,
             focus_near=3.0, focus_far=3.0)
    sums, widths = [], []
    for dof in (True, False):
        r.update("dof", enabled=dof)
        img = r.render(_near_bar_scene(0.004, (1.0, 0.5, 0.2), None), (320, 192), ("exposed",))["exposed"]
        sums.append(img[..., :3].astype(np.float64).sum())
        row = img[96, :, 0].astype(np.float64)
        widths.append(int((row > 0.02 * row.max()).sum()))
    assert sums[0] / sums[1] == pytest.approx(1.0, abs=0.01)
    if max_coc >= 3:
        assert widths[0] > widths[1] + 2, widths  # blurred: wider than the sharp bar


def test_a_prepare_refused_as_the_chain_changes_leaves_the_renderer_working(gpu):
    """A camera model switched in a frame that a later pass's prepare refused (a NaN particle
    written in place) had left the PostFX chain's new signature taken but the frame never
    validated: every later frame raised KeyError 'dof.coc' (found in review)."""
    from prepass import Camera, PhysicalCamera, create_renderer
    from prepass.errors import ParameterError
    from prepass.geometry import box, plane

    def build():
        s = Scene(ambient=(0.05, 0.05, 0.05), background=(0.3, 0.4, 0.6), ev100=4.0)
        s.camera = Camera(position=(0.0, 4.0, 9.0), target=(0.0, 0.5, 0.0))
        s.add(plane((30, 30)), Material(albedo=(0.5, 0.5, 0.5)))
        s.add(box((0.8, 0.8, 0.8)), Material(albedo=(0.8, 0.3, 0.2)), position=(0, 0.4, 0))
        s.lights.add_directional((0.4, -1, -0.3), (1, 0.9, 0.8), 15.0)
        p = s.add_particles(positions=np.random.default_rng(1).uniform(-2, 2, (50, 3)), color=(1, 0.5, 0.2), size=0.1)
        return s, p

    def cine():
        return PhysicalCamera(position=(0.0, 4.0, 9.0), target=(0.0, 0.5, 0.0), model="super-35 cine 180° shutter")

    (s, p), (ref, _) = build(), build()
    r, r_ref = create_renderer("lightprepass", gpu), create_renderer("lightprepass", gpu)
    r.render(s, (96, 72))
    r_ref.render(ref, (96, 72))
    s.camera, ref.camera = cine(), cine()
    good = p.positions.copy()
    p.positions[3] = np.nan
    with pytest.raises(ParameterError, match="positions must be finite"):
        r.render(s, (96, 72))
    p.positions = good
    assert np.array_equal(r.render(s, (96, 72))["color"], r_ref.render(ref, (96, 72))["color"])


def test_a_refused_frame_with_another_camera_keeps_auto_exposure_adapting(gpu):
    """Auto-exposure had recorded a refused frame's camera: the old camera's return was a cut and
    jumped to the metered value (ev100 10.2 against 5.1–5.9 while adapting, found in review)."""
    from prepass import PhysicalCamera, create_renderer
    from prepass.errors import ParameterError

    def build():
        s = Scene(ambient=(0.05, 0.05, 0.05), background=(0.3, 0.4, 0.6))
        s.camera = PhysicalCamera(position=(0.0, 4.0, 9.0), target=(0.0, 0.5, 0.0), model="phone")
        s.add(plane((30, 30)), Material(albedo=(0.5, 0.5, 0.5)))
        s.add(box((0.8, 0.8, 0.8)), Material(albedo=(0.8, 0.3, 0.2)), position=(0, 0.4, 0))
        s.lights.add_directional((0.4, -1, -0.3), (1, 0.9, 0.8), 15.0)
        return s

    s, ref = build(), build()
    r, r_ref = create_renderer("lightprepass", gpu), create_renderer("lightprepass", gpu)
    r.render(s, (64, 48))
    r_ref.render(ref, (64, 48))
    for x in (s, ref):
        x.lights.directional["intensity"][:] = 1500.0  # much brighter: the exposure adapts over frames
    cam = s.camera
    s.camera = PhysicalCamera(position=(0.0, 4.0, 9.0), target=(0.0, 0.5, 0.0), model="phone")
    s.lights.directional["color"][0, 0] = np.nan
    with pytest.raises(ParameterError):
        r.render(s, (64, 48))
    s.lights.directional["color"][0, 0] = 1.0
    s.camera = cam
    for _ in range(2):
        got, want = r.render(s, (64, 48))["color"], r_ref.render(ref, (64, 48))["color"]
        assert np.array_equal(got, want)
