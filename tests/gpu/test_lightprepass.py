"""Light Pre-Pass renderer against analytic oracles (DESIGN §8).

Comparisons are made in *exposed* units — radiance × exposure, the value the tone curve
receives, where 1.0 is display white — so "≤ 1/255" means one 8-bit step of linear output.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from prepass.geometry import plane, uv_sphere
from prepass.passes.light_accumulation import LightOptions
from prepass.renderers import LightPrePassRenderer
from prepass.scene import Camera, Material, Scene

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/ (for reference.py)
import reference as ref  # noqa: E402

ONE_STEP = 1.0 / 255.0


def pixel_rays(camera: Camera, size):
    """World-space ray origins/directions through every pixel centre (numpy reference camera)."""
    w, h = size
    view = camera.view_matrix()
    proj = camera.projection_matrix(w / h)
    inv = np.linalg.inv(proj @ view)
    xs = (np.arange(w) + 0.5) / w * 2 - 1
    ys = 1 - (np.arange(h) + 0.5) / h * 2
    X, Y = np.meshgrid(xs, ys)
    far = np.stack([X, Y, np.full_like(X, 0.5), np.ones_like(X)], -1) @ inv.T
    far = far[..., :3] / far[..., 3:]
    d = far - camera.position
    return camera.position, d / np.linalg.norm(d, axis=-1, keepdims=True)


def erode(mask: np.ndarray, r: int) -> np.ndarray:
    out = mask.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out &= np.roll(np.roll(mask, dy, 0), dx, 1)
    return out


@pytest.fixture(scope="module")
def renderer(gpu):
    return LightPrePassRenderer(gpu)


def test_directional_sphere_matches_analytic_shading(renderer):
    size = (160, 120)
    albedo, spec, power, lux = np.array([0.8, 0.5, 0.3]), np.array([0.5, 0.5, 0.5]), 16.0, 2.0
    ambient = np.array([0.05, 0.04, 0.03])
    scene = Scene(ambient=ambient, ev100=0.0)
    scene.camera = Camera(position=(0.4, 0.8, 3.5), target=(0, 0, 0), fov_deg=45)
    scene.add(uv_sphere(1.0, (256, 128)), Material(tuple(albedo), tuple(spec), power))
    ldir = np.array([-0.4, -0.6, -0.7])
    ldir /= np.linalg.norm(ldir)
    colour = np.array([1.0, 0.9, 0.8])
    scene.lights.add_directional(ldir, colour, lux)
    res = renderer.render(scene, size, outputs=("hdr",))

    o, d = pixel_rays(scene.camera, size)
    b = d @ o
    disc = b * b - (o @ o - 1.0)
    hit = disc > 0
    t = -b - np.sqrt(np.where(hit, disc, 0))
    p = o + t[..., None] * d
    n = p / np.linalg.norm(p, axis=-1, keepdims=True)
    v = -d
    l = -ldir
    nl = n @ l
    h = (l + v) / np.linalg.norm(l + v, axis=-1, keepdims=True)
    nh = np.einsum("ijk,ijk->ij", n, h)
    e = lux * colour
    spec_term = np.where(nl[..., None] > 0, spec * (power + 8) / (8 * np.pi) * np.maximum(nh, 0)[..., None] ** power, 0)
    ref = ambient * albedo + e * np.maximum(nl, 0)[..., None] * (albedo / np.pi + spec_term)

    covered = erode(hit, 2) & erode(res["hdr"].sum(-1) > 0, 2)
    assert covered.sum() > 3000
    err = np.abs(res["hdr"] - ref)[covered].max() * res.exposure
    print(f"sphere: max exposed error {err * 255:.3f}/255")
    assert err <= ONE_STEP, f"max exposed error {err * 255:.3f}/255"
    # the background is exactly the (zero) background radiance
    assert np.all(res["hdr"][~erode(~hit, 2) == False] >= 0)
    assert np.abs(res["hdr"][erode(~hit, 2)]).max() == 0.0


def _lit_scene(kind: str, shiny: bool = False) -> Scene:
    """A plane and three spheres (powers 24 and 8, 48, 88; ``shiny``: 16× those) under 12 point or
    spot lights."""
    rng = np.random.default_rng(3)
    scene = Scene(ambient=(0.01, 0.01, 0.01), ev100=1.0)
    scene.camera = Camera(position=(0.5, 2.5, 6.0), target=(0, 0.3, 0), fov_deg=55)
    k = 16 if shiny else 1
    scene.add(plane((12, 12)), Material((0.7, 0.7, 0.7), (0.3, 0.3, 0.3), 24 * k))
    sph = uv_sphere(0.6, (48, 24))
    for i, x in enumerate((-2.0, 0.0, 2.0)):
        scene.add(sph, Material((0.3 + 0.2 * i, 0.5, 0.8 - 0.2 * i), (0.6, 0.6, 0.6), (8 + 40 * i) * k),
                  position=(x, 0.6, 0))
    n = 12
    pos = np.c_[rng.uniform(-3, 3, n), rng.uniform(0.2, 1.5, n), rng.uniform(-2, 2, n)]
    pos[0] = (0.5, 2.3, 5.0)  # the camera is inside this light's volume
    col = rng.uniform(0.2, 1.0, (n, 3))
    if kind == "point":
        scene.lights.add_points(pos, col, rng.uniform(2, 8, n), rng.uniform(1.0, 3.0, n))
        scene.lights.point["range"][0] = 3.0
    else:
        dirs = np.c_[rng.uniform(-0.5, 0.5, n), -np.ones(n), rng.uniform(-0.5, 0.5, n)]
        dirs[0] = (-0.1, -0.5, -1.0)
        scene.lights.add_spots(pos + [0, 1.0, 0], dirs, col, rng.uniform(5, 20, n), rng.uniform(2.0, 5.0, n),
                               rng.uniform(5, 20, n), rng.uniform(25, 60, n))
    return scene


@pytest.mark.parametrize("kind", ["point", "spot"])
@pytest.mark.parametrize("mode", ["volumes", "tiled"])
def test_light_culling_is_invisible(renderer, kind, mode):
    """The same lights drawn as volumes, or culled per tile (the default), give the image of
    drawing every light over the whole screen (the reference: no culling at all). Spot cones
    of 25–60° exercise both cases of the tiled pass's cone-bounding sphere; one light's volume
    holds the camera; the size is no multiple of the 8-pixel tile. Volumes blend exactly like
    the reference (bit-identical); the tiled pass
    sums in fp32 where the reference rounds once per light in fp16 (lavapipe truncates), so it
    is compared relative to the value above display white (fp16 keeps 2^-11 of it)."""
    scene = _lit_scene(kind)
    size = (197, 123)
    outputs = ("hdr", "lightbuffer")
    renderer.update("lights", tiled=False, volumes=False)
    try:
        full = renderer.render(scene, size, outputs)
        renderer.update("lights", tiled=mode == "tiled", volumes=True)
        got = renderer.render(scene, size, outputs)
    finally:
        renderer.update("lights", tiled="auto", volumes=True)
    assert full["lightbuffer"][..., :3].max() > 0.05 / full.exposure  # the lights do light the scene
    for out in outputs:
        ref = full[out] * full.exposure
        err = (np.abs(got[out] * got.exposure - ref) / np.maximum(1.0, np.abs(ref))).max()
        if mode == "volumes":
            assert np.array_equal(got[out], full[out])
        print(f"{kind} {mode} {out}: {err * 255:.4f}/255")
        assert err <= ONE_STEP, f"{kind} {out}: {mode} vs full-screen differ by {err * 255:.3f}/255"


@pytest.mark.parametrize("form", ["separate", "subgroup"])
def test_tiled_cull_keeps_spots_of_huge_range(renderer, form):
    """A spot light's cone sphere is tested relative to its apex: with the centre formed in f32, a
    spot of range 10¹¹–10¹⁵ m (ranges up to MAX_RANGE are accepted) 2 m above a floor lost every
    tile (found in review: the floor lit by ambient only, 99/255 off). Both cull forms against
    drawing every light over the whole screen."""
    if form == "subgroup":
        _need_subgroups(renderer)
    scene = Scene(ambient=(0.02, 0.02, 0.02), ev100=2.0)
    scene.camera = Camera(position=(0.0, 3.0, 7.5), target=(0.0, 0.5, 0.0), fov_deg=50)
    scene.add(plane((14, 10)), Material((0.5, 0.48, 0.45), (0.2,) * 3, 12))
    xs = np.linspace(-3, 3, 12)
    for direction, rng_ in (((0, -1, 0), 1e11), ((0, -1, 0), 1e15), ((0.3, -1, -0.4), 1e14),
                            ((0, -1, 0), 2.4e8)):
        scene.lights.add_spots(np.c_[xs, np.full(12, 2.0), np.ones(12)], direction, (1, 1, 1), 0.5, rng_, 20.0, 40.0)
    size = (96, 64)
    renderer.update("lights", tiled=False, volumes=False)
    try:
        full = renderer.render(scene, size, ("lightbuffer",))
        renderer.update("lights", tiled=True, tiled_cull=form)
        got = renderer.render(scene, size, ("lightbuffer",))
    finally:
        renderer.update("lights", tiled="auto", tiled_cull="auto", volumes=True)
    assert got.stats["light_path"] == "tiled"
    ref_ = full["lightbuffer"] * full.exposure
    assert ref_[..., :3].max() > 0.05
    err = (np.abs(got["lightbuffer"] * got.exposure - ref_) / np.maximum(1.0, np.abs(ref_))).max()
    assert err <= ONE_STEP, f"{form}: tiled vs full-screen differ by {err * 255:.2f}/255"


@pytest.mark.parametrize("form", ["separate", "subgroup"])
def test_the_tiled_window_holds_for_ranges_past_f32s_fourth_power(gpu, form):
    """The tiled path's attenuation window takes (d/r)⁴ as ((d²)·(1/r²))²: 1/r⁴ overflowed f32 past
    4.3·10⁹ m, so such lights came out 2.9× too bright or vanished (found in review: the sun as a
    point light went dark once eight lamps switched the frame to the tiled path)."""
    r = LightPrePassRenderer(gpu)
    if form == "subgroup":
        _need_subgroups(r)
    scene = Scene(ambient=(0.0, 0.0, 0.0), ev100=2.0)
    scene.camera = Camera(position=(0.0, 3.0, 7.5), target=(0.0, 0.5, 0.0), fov_deg=50)
    scene.add(plane((14, 10)), Material((0.5, 0.48, 0.45), (0.2,) * 3, 12))
    for height, rng_ in ((4e9, 5e9), (6e9, 1e10), (2e9, 3e9)):
        scene.lights.add_points((0.0, height, 0.0), intensity=10.0 * height ** 2, range=rng_)
    scene.lights.add_points(np.c_[np.linspace(-3, 3, 6), np.full(6, 1.0), np.zeros(6)], intensity=1.0, range=3.0)
    size = (64, 48)
    r.update("lights", tiled=False, volumes=False)
    full = r.render(scene, size, ("lightbuffer",))
    r.update("lights", tiled=True, tiled_cull=form)
    got = r.render(scene, size, ("lightbuffer",))
    assert got.stats["light_path"] == "tiled"
    ref_ = full["lightbuffer"] * full.exposure
    err = (np.abs(got["lightbuffer"] * got.exposure - ref_) / np.maximum(1.0, np.abs(ref_))).max()
    assert ref_[..., :3].max() > 0.05 and err <= ONE_STEP, err * 255


def test_surface_beyond_range_receives_exactly_zero(renderer):
    scene = Scene(ev100=0.0)
    scene.camera = Camera(position=(0, 6, 6), target=(0, 0, 0), fov_deg=60)
    scene.add(plane((20, 20)), Material((0.8, 0.8, 0.8), (0.5, 0.5, 0.5), 32))
    light_pos, rng_ = np.array([0.5, 0.5, 0.0]), 2.5
    scene.lights.add_points(light_pos, (1, 1, 1), 50.0, rng_)
    size = (160, 120)
    res = renderer.render(scene, size, ("lightbuffer", "depth"))
    o, d = pixel_rays(scene.camera, size)
    t = -o[1] / d[..., 1]  # ray/plane y = 0
    p = o + t[..., None] * d
    dist = np.linalg.norm(p - light_pos, axis=-1)
    beyond = (dist > rng_ * 1.02) & (res["depth"] > 0)
    inside = dist < rng_ * 0.9
    assert beyond.sum() > 1000 and inside.sum() > 200
    assert np.all(res["lightbuffer"][beyond] == 0.0), "light leaked beyond its range"
    assert (res["lightbuffer"][inside][..., :3] > 0).all()


def test_material_pass_shades_every_covered_pixel_once(renderer):
    """Depth-equal material pass: with only ambient light every covered pixel is exactly ambient·albedo."""
    scene = _lit_scene("point")
    scene.lights = type(scene.lights)()
    scene.ambient = np.array([0.5, 0.25, 0.125])
    res = renderer.render(scene, (160, 100), ("hdr", "depth"))
    covered = res["depth"] > 0
    assert covered.mean() > 0.5
    expected = scene.ambient * scene.albedo  # one row per object
    px = res["hdr"][covered]
    dist = np.abs(px[:, None, :] - expected[None, :, :]).max(-1).min(-1)
    # fp16 storage of the pre-exposed value: one fp16 ulp (2^-10 relative; lavapipe may truncate)
    assert dist.max() <= 2.0 ** -10 * expected.max(), f"max distance to an expected colour {dist.max()}"
    # and no covered pixel was left at the background colour
    assert not np.any(np.all(px == 0, axis=-1))


def _encode_power_np(p):
    """numpy mirror of lib/normals.wgsl encode_power, in float32: round(clamp(p, 0, 4095.9375)·16)."""
    p = np.clip(np.asarray(p, np.float32), np.float32(0.0), np.float32(4095.9375))
    return np.round(p * np.float32(16.0)).astype(np.uint32)


def _decode_power_np(q):
    return np.asarray(q, np.uint32).astype(np.float32) / np.float32(16.0)


def test_specular_power_round_trips_through_the_gbuffer(renderer, gpu):
    from prepass.frame.resources import TARGETS
    from prepass.renderers.base import oct_decode_u16_np
    from prepass.shaders.harness import evaluate

    assert TARGETS["geometry.normals"][0] == "rgba16uint"
    # 12.4 fixed point: exact for every multiple of 1/16 the materials allow ([1, 2048]) and for
    # every integer up to 4095; the codes fit the 16-bit channel
    sixteenths = np.arange(16, 2048 * 16 + 1) / 16.0
    integers = np.arange(0, 4096, dtype=np.float64)
    for p in (sixteenths, integers):
        q = _encode_power_np(p)
        assert q.max() <= 0xFFFF
        assert np.array_equal(_decode_power_np(q), p.astype(np.float32))
    assert _encode_power_np([-1.0, 4095.9375, 5000.0]).tolist() == [0, 0xFFFF, 0xFFFF], "clamped"

    # the WGSL codec itself, through the compute harness
    p = np.concatenate([sixteenths, integers, [100.03, 0.01, 5000.0]]).astype(np.float32)
    got = evaluate("lib/normals.wgsl", "vec4f(decode_power(encode_power(a.x)), f32(encode_power(a.x)), 0.0, 0.0)",
                   gpu=gpu, a=p)
    assert np.array_equal(got[:, 1], _encode_power_np(p)), "GPU codes differ from the numpy mirror"
    assert np.array_equal(got[:, 0], _decode_power_np(_encode_power_np(p)))
    assert np.array_equal(got[:-3, 0], p[:-3]), "multiples of 1/16 and integers must round-trip exactly"

    # and through a real frame: the geometry pass writes the code into geometry.normals.b
    size = (24, 16)
    for power in (1.0, 37.5625, 100.03, 2048.0):
        scene = Scene(ev100=0.0)
        scene.camera = Camera(position=(0.3, 4.0, 1.0), target=(0, 0, 0), fov_deg=40)
        scene.add(plane((100, 100)), Material((0.5, 0.5, 0.5), (0.5, 0.5, 0.5), power))
        renderer.data.update(scene, size)
        _, raw = renderer.frame.run(gpu, size, renderer.data, readback=("geometry.normals",))
        g = raw["geometry.normals"]
        assert g.dtype == np.uint16 and g.shape == (size[1], size[0], 4)
        assert (g[..., 3] == 1).all(), "the plane covers every pixel"
        code = _encode_power_np(power)
        assert (g[..., 2] == code).all(), f"power {power}: stored {np.unique(g[..., 2])}, expected {code}"
        assert _decode_power_np(code) == (power if power != 100.03 else 100.0)  # nearest 1/16
        # the rg code decodes to the plane's view-space normal (16-bit octahedral: ≤ 6.5e-5 rad)
        view_up = scene.camera.view_matrix()[:3, :3] @ np.array([0.0, 1.0, 0.0])
        n = oct_decode_u16_np(g[..., :2]).reshape(-1, 3).astype(np.float64)
        angle = np.arctan2(np.linalg.norm(np.cross(n, view_up), axis=1), n @ view_up)  # accurate near 0
        assert angle.max() < 6.5e-5 + 1e-6, f"normal off by {angle.max()} rad"


@pytest.mark.parametrize("form", ["separate", "subgroup"])
@pytest.mark.parametrize("types", ["directional", "spot+directional", "point+directional", "point+spot"])
def test_every_light_type_variant_of_the_tiled_pass(renderer, types, form):
    """The tiled pass is compiled per set of light types present (absent types have no loop);
    each variant sums what the volumes do (relative above white), and a type's lights switched
    off by the options are not summed. Both forms of the cull."""
    if form == "subgroup":
        _need_subgroups(renderer)
    from prepass.scene.lights import LightSet

    scene = _lit_scene("point")
    points, spots = scene.lights.point, _lit_scene("spot").lights.spot
    scene.lights = LightSet()
    k = 6  # of each type: 12 fp16 blends keep the volumes' rounding within the bound
    if "point" in types:
        scene.lights.add_points(points["position"][:k], points["color"][:k], points["intensity"][:k],
                                points["range"][:k])
    if "spot" in types:
        scene.lights.add_spots(spots["position"][:k], spots["direction"][:k], spots["color"][:k],
                               spots["intensity"][:k], spots["range"][:k], 20.0, 40.0)
    if "directional" in types:
        scene.lights.add_directional([(0.3, -1.0, -0.4), (-0.5, -0.2, -1.0)], [(1.0, 0.9, 0.8), (0.2, 0.3, 1.0)],
                                     [2.0, 0.5])
    size = (101, 67)
    try:
        renderer.update("lights", tiled=True, tiled_cull=form)
        tiled = renderer.render(scene, size, ("lightbuffer",))
        assert tiled.stats["tiled_cull"] == form
        renderer.update("lights", tiled=False)
        volumes = renderer.render(scene, size, ("lightbuffer",))
    finally:
        renderer.update("lights", tiled="auto", tiled_cull="auto")
    assert tiled.stats["light_path"] == "tiled" and volumes.stats["light_path"] == "volumes"
    ref = volumes["lightbuffer"] * volumes.exposure
    assert ref[..., :3].max() > 0.05
    err = (np.abs(tiled["lightbuffer"] * tiled.exposure - ref) / np.maximum(1.0, np.abs(ref))).max()
    print(f"{types} ({form} cull): tiled vs volumes {err * 255:.4f}/255")
    assert err <= ONE_STEP
    if "directional" in types and types != "directional":
        try:
            renderer.update("lights", tiled=True, tiled_cull=form, directional=False)
            no_sun = renderer.render(scene, size, ("lightbuffer",))
            renderer.update("lights", tiled=False)
            want = renderer.render(scene, size, ("lightbuffer",))
        finally:
            renderer.update("lights", tiled="auto", tiled_cull="auto", directional=True)
        w = want["lightbuffer"] * want.exposure
        assert (no_sun["lightbuffer"][..., :3] < tiled["lightbuffer"][..., :3] - 1e-3).any()
        assert (np.abs(no_sun["lightbuffer"] * no_sun.exposure - w) / np.maximum(1.0, np.abs(w))).max() <= ONE_STEP


def _many_points(n: int, seed: int = 5, shiny: bool = False):
    scene = _lit_scene("point", shiny)
    from prepass.scene.lights import LightSet

    rng = np.random.default_rng(seed)
    scene.lights = LightSet()
    pos = np.c_[rng.uniform(-3, 3, n), rng.uniform(0.1, 1.5, n), rng.uniform(-2, 2, n)]
    scene.lights.add_points(pos, rng.uniform(0.2, 1.0, (n, 3)), 2.0, rng.uniform(0.5, 2.0, n))
    return scene


def _speckled(n: int = 40, seed: int = 9) -> Scene:
    """Small spheres (a few pixels each at 197×123) over a black background and 12 point lights:
    nearly every tile with a surface has at most 32 covered pixels (the subgroup form's sparse
    tiles)."""
    lit = _lit_scene("point")  # its camera and lights
    rng = np.random.default_rng(seed)
    speck = Scene(ambient=(0.01, 0.01, 0.01), ev100=1.0)
    speck.camera, speck.lights = lit.camera, lit.lights
    xy = np.c_[rng.uniform(-3.5, 3.5, n * n // 8), rng.uniform(-0.5, 2.0, n * n // 8)]
    speck.add_instances(uv_sphere(0.045, (12, 6)), material=Material((0.6, 0.5, 0.4), (0.5, 0.5, 0.5), 20),
                        translations=np.c_[xy, rng.uniform(-1.5, 1.5, len(xy))])
    return speck


def _need_subgroups(renderer):
    if renderer.gpu.subgroup_size is None:
        pytest.skip("the device has no usable subgroups (GPU.subgroup_size is None): only the separate cull runs")


@pytest.mark.parametrize("case", ["point", "spot", "all types", "600 points", "sparse tiles"])
def test_the_two_tiled_cull_forms_agree(renderer, case):
    """The tiled pass culls either in a separate pass (light_tiled.wgsl) or inside the shade with
    subgroup operations (light_tiled_subgroup.wgsl, the default on CPU adapters whose subgroups
    pass the probe, as lavapipe's do). Both sum the lights they keep in index order; they cull with
    different boxes (the tile's frustum between its depths vs its points' own box), and a light
    one keeps and the other culls adds at most rounding (at the range's edge) — so the light
    buffers agree to f32 rounding (bit-identical here). 600 lights take 3 batches of the
    subgroup form (256 lights per batch) and 19 bit words of the separate one. The specular cull
    is off here: its boxes differ the same way, and where one form drops a lobe the other keeps,
    the buffers differ by up to the cutoff's bound (test_specular_cull_drops_only_lobes_below_the_cutoff)."""
    _need_subgroups(renderer)
    if case == "600 points":
        scene = _many_points(600)
    elif case == "sparse tiles":
        scene = _speckled()
    else:
        scene = _lit_scene("spot" if case == "spot" else "point")
        if case == "all types":
            spots = _lit_scene("spot").lights.spot
            scene.lights.add_spots(spots["position"], spots["direction"], spots["color"], spots["intensity"],
                                   spots["range"], 20.0, 40.0)
            scene.lights.add_directional((0.3, -1.0, -0.4), (1.0, 0.9, 0.8), 2.0)
    size = (197, 123)
    got = {}
    try:
        for form in ("separate", "subgroup"):
            renderer.update("lights", tiled=True, tiled_cull=form, specular_cutoff=0.0)
            got[form] = renderer.render(scene, size, ("lightbuffer", "depth"))
            assert got[form].stats["tiled_cull"] == form
    finally:
        renderer.update("lights", tiled="auto", tiled_cull="auto", specular_cutoff=LightOptions.specular_cutoff)
    # the subgroup form shades tiles at most half covered 4 pixels to an invocation (cs_shade with
    # SLOTS = 4); every case has such tiles at its silhouettes, the speckled scene almost only those
    d = got["subgroup"]["depth"].reshape(size[1], size[0])
    h8, w8 = -(-size[1] // 8) * 8, -(-size[0] // 8) * 8
    cover = np.zeros((h8, w8), bool)
    cover[:size[1], :size[0]] = d > 0
    per_tile = cover.reshape(h8 // 8, 8, w8 // 8, 8).sum(axis=(1, 3))
    sparse = ((per_tile > 0) & (per_tile <= 32)).sum() / (per_tile > 0).sum()
    print(f"{case}: {sparse:.0%} of the tiles with a surface are sparse")
    assert sparse > (0.8 if case == "sparse tiles" else 0.05)
    a, b = got["separate"]["lightbuffer"], got["subgroup"]["lightbuffer"]
    assert a[..., :3].max() > 0.05 / got["separate"].exposure
    err = (np.abs(a - b) / np.maximum(np.abs(a), 1e-3 * a.max())).max()
    print(f"{case}: subgroup vs separate cull {err:.2e} (relative), {(a != b).mean():.2%} of values differ")
    assert err < 1e-5


@pytest.mark.parametrize("form", ["separate", "subgroup"])
@pytest.mark.parametrize("case", ["12 points", "spots", "600 points", "shiny"])
def test_specular_cull_drops_only_lobes_below_the_cutoff(renderer, form, case):
    """The tiled pass drops a light's specular lobe in a tile where (n+8)/(8π)·(N·H)^n ≤ c at every
    pixel (a bound from cones around the tile's normals, view and light directions). Against the
    same pass evaluating every lobe (c = 0): the diffuse sums are the same (to the fp16 buffer's
    rounding: the dropped lights are summed after the others), and the specular sum loses at most
    c · lum(L.rgb) / ((n+8)/(8π)) — the dropped radiance at most c · specular · L.rgb — and never
    gains. At the default c = 2⁻¹⁰ what it drops is mostly below the fp16 buffer's step; at the
    largest c = 1/16 it must drop visibly (else the test would prove nothing), except on the shiny
    scene, which checks that no narrow highlight is dropped."""
    if form == "subgroup":
        _need_subgroups(renderer)
    if case == "600 points":
        scene = _many_points(600)
    elif case == "shiny":  # powers 128 to 1408: a small cutoff angle, where the cones' sizes matter most
        scene = _many_points(200, seed=8, shiny=True)
    else:
        scene = _lit_scene("spot" if case == "spots" else "point")
    size = (197, 123)
    cutoffs = (0.0, LightOptions.specular_cutoff, 0.0625)
    got = {}
    try:
        for c in cutoffs:
            renderer.update("lights", tiled=True, tiled_cull=form, specular_cutoff=c)
            got[c] = renderer.render(scene, size, ("lightbuffer",))["lightbuffer"].astype(np.float64)
    finally:
        renderer.update("lights", tiled="auto", tiled_cull="auto", specular_cutoff=LightOptions.specular_cutoff)
    full = got[0.0]
    # the light buffer is fp16: another f32 summation order may round to the neighbouring value
    ulp = 2.0 ** -10 * np.abs(full) + 1e-7 * full.max()
    # the smallest power of the scene's (Blinn-Phong) materials, less the G-buffer's 1/16 step
    norm = ref.blinn_phong_norm(scene.material_rows[:, 7].min() - 1.0 / 16.0)
    for c in cutoffs[1:]:
        cut = got[c]
        assert (np.abs(cut[..., :3] - full[..., :3]) <= ulp[..., :3]).all()
        bound = c * ref.luminance(full[..., :3]) / norm
        lost = full[..., 3] - cut[..., 3]
        print(f"{case}/{form} c={c:g}: specular dropped at {(lost > ulp[..., 3]).mean():.1%} of the pixels, "
              f"at most {(lost / np.maximum(bound, 1e-30)).max():.3f} of the bound")
        assert (lost >= -ulp[..., 3]).all()
        assert (lost <= bound * (1 + 1e-4) + ulp[..., 3]).all()
    if case != "shiny":  # there the lobes are so narrow that what c = 1/16 drops is below the fp16 step
        assert (lost > ulp[..., 3]).mean() > 0.01  # c = 1/16 (measured: 1.9 to 5.7 %)


def test_subgroup_cull_needs_subgroups_of_eight(renderer):
    """tiled_cull="subgroup" on a device without usable subgroups (no feature, under 8, or a layout
    the probe rejects: GPU.subgroup_size None) is an error that says what to use; "auto" takes the
    subgroup form only on CPU adapters whose probe passes (where it was measured), else the separate
    one. lavapipe's probe passes with subgroups of 8."""
    from types import SimpleNamespace

    from prepass.errors import ParameterError

    lp = next(p for p in renderer.frame.passes if p.name == "lights")
    no = SimpleNamespace(subgroup_size=None, is_cpu=True)  # no feature, or a layout the probe rejected
    try:
        lp.options.tiled_cull = "subgroup"
        with pytest.raises(ParameterError, match="tiled_cull.*subgroup.*at least 8.*\"auto\" or \"separate\""):
            lp.tiled_cull(no)
        assert lp.tiled_cull(SimpleNamespace(subgroup_size=32, is_cpu=False)) == "subgroup"
        lp.options.tiled_cull = "auto"
        assert lp.tiled_cull(no) == "separate"
        assert lp.tiled_cull(SimpleNamespace(subgroup_size=8, is_cpu=True)) == "subgroup"  # llvmpipe
        assert lp.tiled_cull(SimpleNamespace(subgroup_size=32, is_cpu=False)) == "separate"  # unmeasured on GPUs
    finally:
        lp.options.tiled_cull = "auto"
    with pytest.raises(ParameterError, match="tiled_cull"):
        renderer.update("lights", tiled_cull="fast")


@pytest.mark.parametrize("form", ["separate", "subgroup"])
def test_tiled_dispatches_wrap_into_rows_of_the_grid_limit(renderer, form):
    if form == "subgroup":
        _need_subgroups(renderer)
    """A dispatch dimension holds at most max-compute-workgroups-per-dimension (65535) workgroups,
    which a 4096×4096 frame's tile list would pass; the tiled pass lays its grids out in rows of
    that width. With the width forced to 3 (a 197×123 frame: 7 cull workgroups, dozens of shade
    workgroups) the light buffer is bit-identical to one row."""
    scene = _lit_scene("point")
    size = (197, 123)
    lp = next(p for p in renderer.frame.passes if p.name == "lights")
    renderer.update("lights", tiled=True, tiled_cull=form)
    try:
        one_row = renderer.render(scene, size, ("lightbuffer",))
        lp.dispatch_width = 3
        rows = renderer.render(scene, size, ("lightbuffer",))
    finally:
        lp.dispatch_width = None
        renderer.update("lights", tiled="auto", tiled_cull="auto")
    assert rows.stats["light_path"] == "tiled"
    assert one_row["lightbuffer"][..., :3].max() > 0.05 / one_row.exposure
    assert np.array_equal(rows["lightbuffer"], one_row["lightbuffer"])


def test_tiled_lights_and_shadowed_lights_combine(renderer):
    """Lights with shadow maps are drawn by the volume pipelines after the tiled pass, into the
    same light buffer: with some lights of each type shadowed, tiled and volume-only frames give
    the same light buffer (fp32 vs fp16 summation, relative above white) — and the shadows do
    darken it, so the shadowed lights are not just skipped."""
    scene = _lit_scene("point")
    spots = _lit_scene("spot").lights.spot
    scene.lights.add_spots(spots["position"][:4], spots["direction"][:4], spots["color"][:4],
                           spots["intensity"][:4], spots["range"][:4], 20.0, 40.0, shadows=[True, False, True, False])
    scene.lights.add_directional((0.3, -1.0, -0.4), (1.0, 0.9, 0.8), 2.0, shadows=True)
    scene.lights.set_shadows("point", [0, 3, 5])
    size = (192, 128)
    renderer.update("lights", tiled=True)
    try:
        tiled = renderer.render(scene, size, ("lightbuffer",))
        assert tiled.stats["light_path"] == "tiled"
        renderer.update("lights", tiled=False)
        volumes = renderer.render(scene, size, ("lightbuffer",))
        assert volumes.stats["light_path"] == "volumes"
    finally:
        renderer.update("lights", tiled="auto")
    renderer.update("lights", shadow_maps=False, tiled=True)
    try:
        unshadowed = renderer.render(scene, size, ("lightbuffer",))
    finally:
        renderer.update("lights", shadow_maps=True, tiled="auto")
    ref = volumes["lightbuffer"] * volumes.exposure
    err = (np.abs(tiled["lightbuffer"] * tiled.exposure - ref) / np.maximum(1.0, np.abs(ref))).max()
    print(f"tiled + shadowed vs volumes: {err * 255:.4f}/255")
    assert err <= ONE_STEP
    darker = (unshadowed["lightbuffer"][..., :3] - tiled["lightbuffer"][..., :3]).max(-1) * tiled.exposure
    print(f"shadowed darker by > 0.05 on {(darker > 0.05).mean():.2%}, max {darker.max():.3f}")
    assert (darker > 0.05).mean() > 0.01, "the shadowed lights cast no shadow"


def test_auto_light_path_follows_the_unshadowed_point_and_spot_count(renderer):
    """``tiled="auto"`` (the default) culls per tile from ``tiled_min_lights`` unshadowed point
    and spot lights on, and draws volumes below; bad option values name the option."""
    from prepass.errors import ParameterError

    scene = _lit_scene("point")  # 12 point lights
    size = (64, 48)
    assert renderer.render(scene, size).stats["light_path"] == "tiled"  # default: from 8 lights on
    renderer.update("lights", tiled_min_lights=12)
    try:
        assert renderer.render(scene, size).stats["light_path"] == "tiled"
        scene.lights.set_shadows("point", [0])  # 11 unshadowed
        assert renderer.render(scene, size).stats["light_path"] == "volumes"
    finally:
        renderer.update("lights", tiled_min_lights=8)
    # tile bits that would not fit one storage binding: volumes under "auto"; refused by name when tiled
    # is forced (it had drawn volumes without a word: found in review)
    lp = next(p for p in renderer.frame.passes if p.name == "lights")
    renderer.update("lights", tiled=True)
    try:
        renderer.render(scene, size)
        need = lp.bits_bytes(renderer.data, size)
        assert need == 4 * (8 * 6) * 2  # 48 tiles, two words of 12 point lights (lobes kept, dropped)
        from prepass.gpu.buffers import DynamicBuffer

        bound = DynamicBuffer.capacity_for(need)  # the whole (power-of-two) buffer is bound
        assert lp.use_tiled(renderer.data, size, limit=bound)
        with pytest.raises(ParameterError, match=rf"lights tiled=True: the separate cull's tile bits for this frame "
                                                 rf"\({need:,} bytes at 64x48, a buffer of {bound:,}\) exceed one "
                                                 rf"storage binding"):
            lp.use_tiled(renderer.data, size, limit=bound - 1)
    finally:
        renderer.update("lights", tiled="auto")
    assert not lp.use_tiled(renderer.data, size, limit=bound - 1)
    # (True had passed for tiled_min_lights=1, found in review)
    for bad in ({"tiled": "yes"}, {"tiled_min_lights": -1}, {"tiled_min_lights": True}, {"tiled_min_lights": 8.0}):
        with pytest.raises(ParameterError, match="lights tiled"):
            renderer.update("lights", **bad)
    for bad in (-0.1, 0.1, True, "0", float("nan"), np.float32(1.0)):
        with pytest.raises(ParameterError, match=r"lights specular_cutoff must be a number in \[0, 0.0625\]"):
            renderer.update("lights", specular_cutoff=bad)
    for good in (np.float32(0.01), np.int64(0), 1e-40):
        renderer.update("lights", specular_cutoff=good)
    renderer.update("lights", specular_cutoff=LightOptions.specular_cutoff)


def _mixed_materials_scene() -> Scene:
    """Blinn and PBR, emissive, textured and untextured objects, several meshes, lit by points."""
    from prepass.scene.materials import Texture

    scene = _lit_scene("point")
    rng = np.random.default_rng(11)
    checker = np.zeros((8, 8, 4), np.uint8)
    checker[:] = np.array([[230, 40, 10, 255], [20, 120, 250, 255]], np.uint8)[np.add.outer(np.arange(8),
                                                                                             np.arange(8)) % 2]
    tex = Texture(checker, mag_filter="nearest", min_filter="nearest", mipmaps=False)
    cube_like = uv_sphere(0.35, (12, 6))
    for i in range(8):
        pos = (rng.uniform(-2.5, 2.5), rng.uniform(0.3, 1.5), rng.uniform(-1.5, 1.5))
        if i % 3 == 0:
            mat = Material(albedo=(0.9, 0.9, 0.9), base_color_texture=tex)
        elif i % 3 == 1:
            mat = Material(albedo=tuple(rng.uniform(0.2, 0.9, 3)), model="pbr", metallic=0.6, roughness=0.3,
                           emissive=(0.05, 0.02, 0.0))
        else:
            mat = Material(tuple(rng.uniform(0.2, 0.9, 3)), (0.5, 0.5, 0.5), 64.0, emissive=(0.0, 0.03, 0.01))
        scene.add(cube_like, mat, position=pos)
    return scene


def test_screen_space_resolve_equals_drawing_the_geometry_again(renderer):
    """The material pass resolves untextured instances in screen space (``resolve="auto"``) and
    draws only the textured ones again: the image is bit-identical to drawing every object again
    (``resolve=False``, the classic material pass) — Blinn, PBR, emissive, textured, several meshes."""
    scene = _mixed_materials_scene()
    size = (197, 123)
    auto = renderer.render(scene, size, ("hdr", "color"))
    renderer.update("material", resolve=False)
    try:
        classic = renderer.render(scene, size, ("hdr", "color"))
    finally:
        renderer.update("material", resolve="auto")
    textured = 3
    assert 0 < auto.stats["material_resolved"] == auto.stats["instances"] - textured
    assert classic.stats["material_resolved"] == 0
    assert np.array_equal(auto["hdr"], classic["hdr"]) and np.array_equal(auto["color"], classic["color"])


def test_screen_space_resolve_is_off_with_msaa_and_beyond_65534_instances(gpu, renderer):
    from types import SimpleNamespace

    from prepass.errors import ParameterError
    from prepass.passes.material import MAX_RESOLVE_SLOTS, untextured_slots

    def data(runs, n=None):  # draw_rows: texture set, mesh, first slot, count, mirrored
        rows = np.array([(*r, 0) for r in runs], np.int64).reshape(-1, 5)
        return SimpleNamespace(draw_rows=rows, instance_count=n if n is not None else sum(r[3] for r in runs))

    assert untextured_slots(data([(0, 0, 0, 5), (0, 1, 5, 3), (2, 0, 8, 4)])) == 8
    assert untextured_slots(data([(1, 0, 0, 5)])) == 0  # nothing untextured
    assert untextured_slots(data([(0, 0, 0, 5), (1, 0, 5, 1), (0, 1, 6, 2)])) == 0  # not sorted by texture set
    assert untextured_slots(data([(0, 0, 0, MAX_RESOLVE_SLOTS)])) == MAX_RESOLVE_SLOTS
    assert untextured_slots(data([(0, 0, 0, MAX_RESOLVE_SLOTS + 1)])) == 0  # slot + 1 would not fit 16 bits
    msaa = LightPrePassRenderer(gpu, msaa=4)
    assert msaa.render(_mixed_materials_scene(), (64, 48)).stats["material_resolved"] == 0
    with pytest.raises(ParameterError, match="material resolve"):
        renderer.update("material", resolve="maybe")


def test_msaa_material_pass_reads_the_tiled_light_buffer(gpu):
    """With MSAA the light buffer stays single-sampled and the multisampled material pass reads it
    at each pixel — also at edge pixels whose centre shows the background, which lie in tiles the
    tiled pass may not list (the light buffer is cleared, so they read no light, as with volumes).
    Tiled and volume frames at 4× agree relative above white."""
    scene = _lit_scene("point")
    r = LightPrePassRenderer(gpu, msaa=4)
    size = (131, 77)
    r.update("lights", tiled=True)
    tiled = r.render(scene, size, ("hdr",))
    r.update("lights", tiled=False)
    volumes = r.render(scene, size, ("hdr",))
    assert tiled.stats["light_path"] == "tiled" and volumes.stats["light_path"] == "volumes"
    ref = volumes["hdr"] * volumes.exposure
    assert ref.max() > 0.05
    err = (np.abs(tiled["hdr"] * tiled.exposure - ref) / np.maximum(1.0, np.abs(ref))).max()
    print(f"msaa 4, tiled vs volumes: {err * 255:.4f}/255")
    assert err <= ONE_STEP
