"""The three renderers agree (DESIGN §1, §8): forward is the ground truth, lightprepass and
deferred are built from the same lib/ functions. Errors are in exposed units (radiance ×
exposure; 1.0 = display white), so 1/255 is one 8-bit step of linear output."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from prepass.geometry import PRESETS, plane, supershape, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene

ONE_STEP = 1.0 / 255.0
SIZE = (200, 120)


def shapes_scene(seed=1, diffuse_only=False) -> Scene:
    rng = np.random.default_rng(seed)
    scene = Scene(ambient=(0.02, 0.02, 0.025), background=(0.1, 0.15, 0.3), ev100=2.0)
    scene.camera = Camera(position=(0.0, 3.0, 7.5), target=(0.0, 0.5, 0.0), fov_deg=50)
    scene.add(plane((14, 10)), Material((0.5, 0.48, 0.45), (0.0,) * 3 if diffuse_only else (0.2,) * 3, 12))
    names = [n for n in PRESETS]
    for i, x in enumerate(np.linspace(-3.2, 3.2, 5)):
        for j, z in enumerate((-1.0, 1.2)):
            r1, r2 = PRESETS[names[(i + 2 * j) % len(names)]]
            mesh = supershape(r1, r2, segments=(48, 24))
            lo, hi = mesh.aabb
            s = 1.1 / float(np.max(hi - lo))
            albedo = tuple(rng.uniform(0.1, 0.9, 3))
            specular = (0.0,) * 3 if diffuse_only else tuple(rng.uniform(0.05, 0.8, 3))
            power = float(rng.choice([4, 16, 48, 128, 400]))
            scene.add(mesh, Material(albedo, specular, power), position=(x, -lo[1] * s, z),
                      rotation_deg=(0, float(rng.uniform(0, 360)), 0), scale=s)
    return scene


def one_light(scene: Scene, kind: str) -> Scene:
    if kind == "directional":
        scene.lights.add_directional((0.4, -0.8, -0.5), (1.0, 0.9, 0.8), 8.0)
    elif kind == "point":
        scene.lights.add_points((1.0, 1.5, 1.8), (0.3, 0.6, 1.0), 12.0, 4.0)
    else:
        scene.lights.add_spots((-2.0, 3.5, 2.5), (0.5, -1.0, -0.6), (1.0, 0.5, 0.3), 60.0, 8.0, 15.0, 35.0)
    return scene


def many_lights(scene: Scene, n=32, seed=5) -> Scene:
    rng = np.random.default_rng(seed)
    k = n // 2
    pos = np.c_[rng.uniform(-4, 4, k), rng.uniform(0.4, 1.8, k), rng.uniform(-2, 2.5, k)]
    scene.lights.add_points(pos, rng.uniform(0.1, 1.0, (k, 3)), rng.uniform(0.5, 3, k), rng.uniform(1.5, 3.5, k))
    spos = np.c_[rng.uniform(-4, 4, k), rng.uniform(2.5, 4, k), rng.uniform(-1, 3, k)]
    sdir = np.c_[rng.uniform(-0.4, 0.4, k), -np.ones(k), rng.uniform(-0.4, 0.4, k)]
    scene.lights.add_spots(spos, sdir, rng.uniform(0.1, 1.0, (k, 3)), rng.uniform(5, 20, k), 6.0,
                           rng.uniform(5, 20, k), rng.uniform(25, 45, k))
    return scene


@pytest.fixture(scope="module")
def renderers(gpu):
    return {name: create_renderer(name, gpu) for name in ("forward", "lightprepass", "deferred")}


def render_all(renderers, scene):
    out = {name: r.render(scene, SIZE, ("hdr", "color")) for name, r in renderers.items()}
    exposure = out["forward"].exposure
    return {k: v["hdr"] * exposure for k, v in out.items()}


def max_err(a, b):
    """Largest difference, in exposed units up to display white and relative above it: the HDR
    targets are fp16 (2^-11 relative precision), so a highlight at 8× white cannot be held to an
    absolute 1/255."""
    return float((np.abs(a - b) / np.maximum(1.0, np.abs(b))).max())


@pytest.mark.parametrize("kind", ["directional", "point", "spot"])
def test_renderers_agree_with_one_light(renderers, kind):
    hdr = render_all(renderers, one_light(shapes_scene(), kind))
    assert hdr["forward"].max() > 0.3  # lit, not black
    for name in ("lightprepass", "deferred"):
        err = max_err(hdr[name], hdr["forward"])
        print(f"{name} vs forward, one {kind} light: {err * 255:.3f}/255")
        assert err <= ONE_STEP, f"{name} differs from forward by {err * 255:.2f}/255"


def test_diffuse_materials_agree_with_32_lights(gpu, renderers):
    """Diffuse-only, 32 coloured point and spot lights: the Light Pre-Pass is exact here up to
    storage. Its tiled light pass (chosen by default from 8 lights on) sums the lights in fp32
    and stores once:
    ≤ 1/255 everywhere (measured 0.23/255). Light volumes (``tiled=False``) and deferred's
    shading sum by fp16 blending, which on lavapipe truncates, losing up to one fp16 ulp
    (2^-10 relative) per overlapping light. Measured: max 1.13/255 on 2 of 24,000 pixels
    (values > white), 0.14/255 with fp32 targets; so for them: ≤ 1/255 on all but 0.1 % of
    pixels and ≤ 1.5/255 everywhere."""
    scene = many_lights(shapes_scene(diffuse_only=True))
    hdr = render_all(renderers, scene)
    volumes = create_renderer("lightprepass", gpu)
    volumes.update("lights", tiled=False)
    res = volumes.render(scene, SIZE, ("hdr",))
    hdr["lightprepass volumes"] = res["hdr"] * res.exposure
    for name in ("lightprepass", "lightprepass volumes", "deferred"):
        e = np.abs(hdr[name] - hdr["forward"]) / np.maximum(1.0, np.abs(hdr["forward"]))
        print(f"{name} vs forward, 32 lights, diffuse: max {e.max() * 255:.3f}/255, "
              f"{(e > ONE_STEP).any(-1).mean():.4%} of pixels over 1/255")
        if name == "lightprepass":
            assert e.max() <= ONE_STEP
        else:
            assert (e > ONE_STEP).any(-1).mean() <= 0.001
            assert e.max() <= 1.5 * ONE_STEP


def test_lightprepass_specular_approximation_is_within_its_bound(gpu, renderers):
    """With several lights the Light Pre-Pass gives every light the specular colour
    chroma(L.rgb), where L.rgb = Σ E_i·N·L_i. chroma(L.rgb) is a convex combination of the
    lights' chromas (weights lum(E_i)·N·L_i), so per channel c the error is bounded by

        |lpp − forward|_c ≤ specular_c · (n+8)/(8π) · L.a · (max_i chroma_c(E_i) − min_i chroma_c(E_i))

    (docs/renderers.md). The test evaluates the bound per pixel from the light buffer's L.a,
    with the largest specular colour and power of the scene, plus the fp16 storage tolerance."""
    scene = many_lights(shapes_scene())
    hdr = render_all(renderers, scene)
    lpp = renderers["lightprepass"].render(scene, SIZE, ("lightbuffer",))
    la = lpp["lightbuffer"][..., 3] * lpp.exposure
    colours = np.concatenate([scene.lights.point["color"], scene.lights.spot["color"]])
    chroma = colours / (colours @ [0.2126, 0.7152, 0.0722])[:, None]
    spread = chroma.max(0) - chroma.min(0)
    norm = (scene.power.max() + 8) / (8 * np.pi)
    bound = scene.specular.max(0) * norm * la[..., None] * spread + 1.5 * ONE_STEP * np.maximum(1, hdr["forward"])
    err = np.abs(hdr["lightprepass"] - hdr["forward"])
    rel = err / np.maximum(1.0, np.abs(hdr["forward"]))
    print(f"lightprepass specular vs forward, 32 lights: max {rel.max() * 255:.1f}/255, "
          f"p99 {np.percentile(rel, 99) * 255:.2f}/255, mean {rel.mean() * 255:.3f}/255, "
          f"{(rel > ONE_STEP).any(-1).mean():.2%} of pixels over 1/255")
    assert (err <= bound).all(), f"{(err > bound).sum()} channel values exceed the bound"
    # deferred evaluates every light's own colour: exact up to storage, as in the diffuse case
    e = np.abs(hdr["deferred"] - hdr["forward"]) / np.maximum(1.0, np.abs(hdr["forward"]))
    assert (e > ONE_STEP).any(-1).mean() <= 0.001 and e.max() <= 1.5 * ONE_STEP


@pytest.mark.parametrize("name", ["lightprepass", "forward"])
def test_msaa_interior_equals_1x_and_edges_blend(gpu, name):
    # smooth shapes: inside a smooth mesh, the triangles sharing a pixel shade alike, so
    # "interior" is a property of the surface, not of the tessellation (sharp supershape creases
    # would make forward MSAA average two very different fragments inside one object)
    scene = Scene(ambient=(0.02, 0.02, 0.025), background=(0.1, 0.15, 0.3), ev100=2.0)
    scene.camera = Camera(position=(0.0, 2.5, 7.0), target=(0.0, 0.5, 0.0), fov_deg=45)
    scene.add(plane((8, 6)), Material((0.5, 0.48, 0.45), (0.2,) * 3, 12))
    for i, x in enumerate((-2.0, 0.0, 2.0)):
        mesh = uv_sphere(0.7, (64, 32)) if i != 1 else supershape(*PRESETS["rounded_cube"], segments=(64, 32))
        scene.add(mesh, Material((0.7, 0.3 + 0.2 * i, 0.2), (0.4, 0.4, 0.4), 24.0), position=(x, 0.7, 0))
    one_light(scene, "directional")
    one = create_renderer(name, gpu).render(scene, SIZE, ("hdr", "depth"))
    four = create_renderer(name, gpu, msaa=4).render(scene, SIZE, ("hdr",))
    depth = one["depth"]
    # interior: the pixel and its 8 neighbours are covered and lie on one smooth surface. Reverse-Z
    # depth (near/z) is affine in screen space on a plane, so its second differences vanish there
    # and jump at silhouettes.
    pad = np.pad(depth, 1, mode="edge")
    neigh = np.stack([pad[1 + dy: 1 + dy + depth.shape[0], 1 + dx: 1 + dx + depth.shape[1]]
                      for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    d2x = np.abs(neigh[3] + neigh[5] - 2 * depth)
    d2y = np.abs(neigh[1] + neigh[7] - 2 * depth)
    smooth = (neigh > 0).all(0) & (np.maximum(d2x, d2y) < 0.01 * depth)
    interior = smooth.copy()  # and two pixels away from anything that is not smooth
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            interior &= np.roll(np.roll(smooth, dy, 0), dx, 1)
    assert interior.mean() > 0.2
    diff = np.abs(four["hdr"] - one["hdr"])[interior].max(-1) * one.exposure
    print(f"{name} msaa 4 vs 1, interior: max {diff.max() * 255:.3f}/255, "
          f"{(diff > ONE_STEP).mean():.3%} over 1/255")
    if name == "lightprepass":
        # every sample reads the same light-buffer texel and the same material: equal up to fp16
        assert diff.max() <= 2.0 ** -10 * max(1.0, float(one["hdr"].max() * one.exposure)), diff.max()
    else:
        # forward MSAA shades once per triangle per pixel (at the pixel centre, extrapolated), so where
        # two triangles of one mesh share a pixel the resolve averages two slightly different fragments
        assert (diff > ONE_STEP).mean() <= 0.01 and diff.max() <= 4 * ONE_STEP
    # edges against the background: some pixels take values strictly between object and background
    bg = scene.background
    silhouette = (depth > 0) & (neigh == 0).any(0)
    blended = np.abs(four["hdr"] - one["hdr"]).max(-1) > 0.02 / one.exposure
    assert (silhouette & blended).sum() > 20
    between = [np.all(np.minimum(one["hdr"][y, x], bg) - 1e-3 <= four["hdr"][y, x])
               for y, x in zip(*np.nonzero(silhouette & blended))]
    assert np.mean(between) > 0.5


@pytest.mark.parametrize("background", [(0.0, 0.0, 0.0), (0.3, 0.3, 0.3)])
def test_msaa_silhouettes_take_the_light_of_their_own_object(gpu, background):
    """Light Pre-Pass with MSAA: a pixel whose centre shows the background but whose samples the
    object partly covers — the light buffer has nothing there — takes the light of the nearest pixel
    of its own object (G-buffer slot), so a uniformly lit square's rim matches forward's MSAA rim
    (the same coverage, the same light) — before, those samples came out unlit: black."""
    scene = Scene(ambient=(0.0, 0.0, 0.0), background=background, ev100=0.0)
    scene.camera = Camera(position=(0.0, 0.0, 4.0), target=(0.0, 0.0, 0.0), fov_deg=45)
    scene.add(plane((2.0, 2.0)), Material((0.8, 0.8, 0.8), (0.0,) * 3, 8), rotation_deg=(90, 0, 17))
    scene.lights.add_directional((0.0, 0.0, -1.0), (1, 1, 1), 3.0)  # N·L = 1 everywhere on it
    size = (96, 72)
    one = create_renderer("lightprepass", gpu).render(scene, size, ("hdr", "depth"))
    lpp = create_renderer("lightprepass", gpu, msaa=4).render(scene, size, ("hdr",))["hdr"]
    fwd = create_renderer("forward", gpu, msaa=4).render(scene, size, ("hdr",))["hdr"]
    # partly covered pixels whose centre is not: no surface at 1×, not the background at 4×
    rim = (one["depth"] == 0) & (np.abs(fwd - fwd[0, 0]).max(-1) > 1e-3 * fwd.max())
    assert rim.sum() > 40
    err = np.abs(lpp - fwd)[rim].max() / fwd.max()
    assert err < 2e-3, err


def test_deferred_rejects_msaa_with_a_reason(gpu):
    from prepass.errors import ParameterError

    with pytest.raises(ParameterError, match="MSAA"):
        create_renderer("deferred", gpu, msaa=4)


def test_light_count_changes_need_no_recompile_in_forward(gpu):
    r = create_renderer("forward", gpu)
    scene = shapes_scene()
    r.render(scene, (32, 24))
    before = gpu.caches.stats()
    many_lights(scene, 64)
    r.render(scene, (32, 24))
    after = gpu.caches.stats()
    assert after["shader_modules"]["misses"] == before["shader_modules"]["misses"]
    assert after["pipelines"]["misses"] == before["pipelines"]["misses"]


def test_render_arguments_of_the_wrong_type_are_named(gpu):
    """The Python API's render(): a non-Scene, msaa "4", fractional or boolean sizes are
    ParameterErrors naming the argument (before: AttributeErrors and TypeErrors from inside, or a
    size of 10.5 taken as 10); one output name given as a string is that output."""
    from prepass.errors import ParameterError
    from prepass.scene import Scene

    r = create_renderer("lightprepass", gpu)
    with pytest.raises(ParameterError, match="prepass Scene"):
        r.render(None, (16, 16))
    with pytest.raises(ParameterError, match="msaa must be 1 or 4"):
        r.set_msaa("4")
    for bad in (True, 1.0):  # checked at creation too (found in review: taken as 1 there)
        with pytest.raises(ParameterError, match="msaa must be 1 or 4"):
            create_renderer("forward", gpu, msaa=bad)
    for size in ((10.5, 10), (True, 10), (16,)):
        with pytest.raises(ParameterError, match="size must be"):
            r.render(Scene(), size)
    assert set(r.render(Scene(), (16, 16), "hdr").arrays) == {"hdr"}


def test_a_sun_of_100000_lux_at_ev100_0_is_the_same_radiance_in_every_renderer(gpu):
    """The light buffer holds illuminance (π/albedo times radiance) in fp16, scaled by
    LIGHT_BUFFER_SCALE: a 100,000 lux sun on 18 % grey at EV100 0 (83,300 exposed lux) no longer
    saturates it (found in review: lightprepass 21 % dim, forward and deferred exact)."""
    from prepass.geometry import plane
    from prepass.renderers import create_renderer
    from prepass.scene import Camera, Material, Scene

    s = Scene(ambient=(0, 0, 0), background=(0, 0, 0), ev100=0.0)
    s.camera = Camera(position=(0, 2, 6), target=(0, 0.5, 0), fov_deg=50)
    s.add(plane((2, 2)), Material((0.18, 0.18, 0.18), (0, 0, 0), 1), position=(-1.2, 0, 0))
    s.lights.add_directional((0, -1, 0), (1, 1, 1), 100000.0)
    exact = 0.18e5 / np.pi
    for name in ("forward", "deferred", "lightprepass"):
        hdr = create_renderer(name, gpu).render(s, (96, 56), ("hdr",))["hdr"][..., 0]
        assert abs(hdr.max() - exact) / exact < 2e-3, (name, hdr.max())


@pytest.mark.parametrize("pass_name", ["forward", "forward_depth"])
def test_forward_msaa_given_to_one_pass_is_given_to_both(gpu, pass_name):
    """The forward renderer's lit pass tests against its pre-pass's depth: an msaa given to either
    is given to both (found in review: a raw wgpu "differing sample counts" error), and the frame
    equals the renderer made with that MSAA; a float or bool msaa is refused by name."""
    from prepass.errors import ParameterError

    scene = Scene(ambient=(0.2, 0.2, 0.2))
    scene.camera = Camera(position=(0, 1, 4), target=(0, 0, 0), fov_deg=45)
    scene.add(uv_sphere(0.8, (24, 12)), Material(albedo=(0.8, 0.3, 0.2)))
    scene.lights.add_directional((0.3, -1, -0.4), (1, 1, 1), 3.0)
    r = create_renderer("forward", gpu)
    r.update(pass_name, msaa=4)
    got = r.render(scene, (64, 48), ("color",))["color"]
    assert np.array_equal(got, create_renderer("forward", gpu, msaa=4).render(scene, (64, 48), ("color",))["color"])
    r.update(pass_name, msaa=1)
    assert np.array_equal(r.render(scene, (64, 48), ("color",))["color"],
                          create_renderer("forward", gpu).render(scene, (64, 48), ("color",))["color"])
    for bad in (4.0, True):
        with pytest.raises(ParameterError, match="msaa"):
            r.update(pass_name, msaa=bad)
        with pytest.raises(ParameterError, match="msaa"):
            create_renderer("lightprepass", gpu).update("material", msaa=bad)


def test_a_light_range_past_the_volumes_float_range_is_refused():
    """Light volumes are position + range·p in float32 clip space: past ~1e38 they overflowed and
    the light went dark in lightprepass and deferred (found in review); ranges are at most 1e15 m."""
    from prepass.errors import ParameterError

    s = Scene()
    s.lights.add_points((0, 0, 0), range=1e15)
    for add in (lambda: s.lights.add_points((0, 0, 0), range=1e38),
                lambda: s.lights.add_spots((0, 0, 0), (0, -1, 0), range=2e15)):
        with pytest.raises(ParameterError, match="range must be in"):
            add()


def test_a_refused_forward_msaa_update_changes_nothing(gpu):
    """update("forward", msaa=4, bogus=1) is refused before the linked passes change (found in
    review: both were left at 4), and a linked msaa update sets the renderer's msaa."""
    from prepass.errors import ParameterError

    r = create_renderer("forward", gpu)
    with pytest.raises(ParameterError):
        r.update("forward", msaa=4, bogus=1)
    assert r.frame.pass_named("forward").options.msaa == 1 and r.frame.pass_named("forward_depth").options.msaa == 1
    r.update("forward_depth", msaa=4)
    assert r.msaa == 4 and r.frame.pass_named("forward").options.msaa == 4


def test_a_lightprepass_material_msaa_update_sets_the_renderers_msaa(gpu):
    """update("material", msaa=4) is lightprepass's sample count, as forward's linked passes are
    forward's (found in review: renderer.msaa stayed 1)."""
    r = create_renderer("lightprepass", gpu)
    r.update("material", msaa=4)
    assert r.msaa == 4 and r.frame.pass_named("material").options.msaa == 4
    r.update("material", msaa=1)
    assert r.msaa == 1


def test_the_api_names_unhashable_or_missing_arguments(gpu):
    """render's outputs, renderer and msaa are named when they are of the wrong kind (found in
    review: TypeError "'NoneType' object is not iterable" and "unhashable type: 'list'")."""
    import prepass
    from prepass.errors import ParameterError

    scene = Scene()
    for kw, what in (({"outputs": None}, "outputs must be output names"), ({"outputs": [3]}, "outputs must be"),
                     ({"renderer": ["forward"]}, "unknown renderer"), ({"renderer": {"forward": 1}}, "unknown renderer"),
                     ({"msaa": [4]}, "msaa must be 1 or 4")):
        with pytest.raises(ParameterError, match=what):
            prepass.render(scene, (16, 16), **kw)
    assert prepass.render(scene, (16, 16), outputs=["color"])["color"].shape == (16, 16, 4)


def test_a_refused_lit_pass_msaa_applies_none_of_the_calls_options(gpu):
    """update("material", resolve=False, msaa=3) is refused before resolve changes (found in review:
    the other options were applied first)."""
    from prepass.errors import ParameterError

    r = create_renderer("lightprepass", gpu)
    for bad in (3, 4.0, True, np.array([4])):
        with pytest.raises(ParameterError, match="msaa"):
            r.update("material", resolve=False, msaa=bad)
        assert r.frame.pass_named("material").options.resolve == "auto" and r.msaa == 1


_WRITES = [  # (kind, column, index, value, words of the message) — arrays written in place
    ("point", "intensity", 0, np.nan, "point['intensity'][0] = nan"),
    ("point", "position", 1, (np.nan, 0.0, 0.0), "point['position'][1]"),
    ("point", "range", 1, -1.0, "in (0, 1e+15]"),
    ("point", "color", 0, (1.0, -1.0, 1.0), "≥ 0"),
    ("spot", "intensity", 0, np.inf, "spot['intensity'][0] = inf"),
    ("spot", "cos_outer", 0, 0.99, "cos_outer < cos_inner"),
    ("directional", "direction", 0, (0.0, 0.0, 0.0), "non-zero vector"),
]


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_material_and_camera_arrays_written_in_place_are_checked_every_frame(gpu, name):
    """scene.albedo / specular / power are documented views for changing objects' numbers, and a
    camera's position / target / up are arrays: written in place they skipped every check — a NaN
    albedo went into the HDR output unremarked, a NaN camera position was reported as a non-finite
    view-projection matrix (found in review). Each frame checks them, naming what is wrong; the
    frame after fixing it equals the frame before."""
    from prepass.errors import ParameterError

    scene = shapes_scene(diffuse_only=True)
    scene.lights.add_points([(0.5, 1.5, 1.0)], intensity=20.0, range=6.0)
    r = create_renderer(name, gpu)
    before = r.render(scene, (48, 32), ("color",))["color"].copy()
    for view, i, value, words in (("albedo", 1, (np.nan, 0.5, 0.5), "scene.albedo[1] is [nan, 0.5, 0.5]"),
                                  ("specular", 0, (0.5, 2.0, 0.5), "scene.specular[0] is [0.5, 2.0, 0.5]"),
                                  ("power", 2, -3.0, "scene.power[2] is -3.0: it must be in [1, 2048]")):
        column = getattr(scene, view)
        old = column[i].copy()
        column[i] = value
        with pytest.raises(ParameterError, match=re.escape(words)):
            r.render(scene, (48, 32), ("color",))
        column[i] = old
    for attr in ("position", "target", "up"):
        array = getattr(scene.camera, attr)
        old = array.copy()
        array[1] = np.nan
        with pytest.raises(ParameterError, match=f"camera {attr} must be three finite numbers.*edited in place"):
            r.render(scene, (48, 32), ("color",))
        array[:] = old
    assert np.array_equal(r.render(scene, (48, 32), ("color",))["color"], before)


def test_a_refused_material_frame_leaves_the_shadow_cache_as_it_was(gpu):
    """Checked after the cull, a NaN albedo's refusal had started a new shadow epoch: under an update
    budget the next frame redrew tiles and differed from an uninterrupted renderer's by 240/255
    (found in review). The rows are checked first now, as the lights are."""
    from prepass.errors import ParameterError
    from prepass.geometry import box, plane
    from prepass.scene import Camera, Material, Scene

    def scene():
        s = Scene()
        s.camera = Camera(position=(0, 3, 7), target=(0, 0.5, 0))
        s.add(plane((10, 10)), Material())
        for i in range(5):
            s.add(box((0.6, 1, 0.6)), Material(), position=(i - 2.0, 0.5, 0))
        s.lights.add_points([[-1, 2, 1.5], [1.5, 2, -1]], (1, 1, 1), 30.0, 8.0, shadows=True)
        return s

    sa, sb = scene(), scene()
    ra, rb = create_renderer("lightprepass", gpu), create_renderer("lightprepass", gpu)
    for r in (ra, rb):
        r.update("shadow_atlas", update_budget=2)
    for _ in range(8):
        ra.render(sa, (96, 64))
        rb.render(sb, (96, 64))
    sa.albedo[2, 1] = np.nan
    with pytest.raises(ParameterError, match=r"scene\.albedo\[2\]"):
        ra.render(sa, (96, 64))
    sa.albedo[2, 1] = sb.albedo[2, 1]
    a, b = ra.render(sa, (96, 64)), rb.render(sb, (96, 64))
    assert np.array_equal(a["color"], b["color"])
    assert a.stats["shadows"]["tile_updates"] == b.stats["shadows"]["tile_updates"] == 0


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_light_arrays_written_in_place_are_checked_every_frame(gpu, name):
    """The light arrays may be written in place (as node-bound lights are moved); a NaN intensity
    had turned 46 % of lightprepass's pixels white and 99.5 % of forward's black, a zero direction
    every pixel black (found in review). Each frame's packed rows are checked; a bad value is
    refused naming the light type, column and index, and the frame after fixing it equals the
    frame before."""
    from prepass.errors import ParameterError

    scene = shapes_scene(diffuse_only=True)
    scene.lights.add_points([(0.5, 1.5, 1.0), (-1.0, 1.0, 1.5)], color=(1, 0.8, 0.6), intensity=20.0, range=6.0)
    scene.lights.add_spots((0, 3, 2), (0, -1, -0.5), intensity=30.0, range=8.0)
    scene.lights.add_directional((0.3, -1, -0.2), intensity=2.0)
    r = create_renderer(name, gpu)
    before = r.render(scene, (48, 32), ("color",))["color"].copy()
    for kind, key, i, value, words in _WRITES:
        column = getattr(scene.lights, kind)[key]
        old = column[i].copy()
        column[i] = value
        with pytest.raises(ParameterError) as e:
            r.render(scene, (48, 32), ("color",))
        assert words in str(e.value) and f"scene.lights.{kind}" in str(e.value), (kind, key, str(e.value))
        column[i] = old
    assert np.array_equal(r.render(scene, (48, 32), ("color",))["color"], before)
    good = scene.lights.point["position"]
    scene.lights.point["position"] = good[:1]  # a column of the wrong length
    with pytest.raises(ParameterError, match=r"point\['position'\] has shape \(1, 3\), expected \(2, 3\)"):
        r.render(scene, (48, 32), ("color",))
    scene.lights.point["position"] = good
    scene.lights.point["shadows"] = np.array([1, 0])  # not bools: the shadowed-first order would break
    with pytest.raises(ParameterError, match="must be a bool array"):
        r.render(scene, (48, 32), ("color",))
    scene.lights.point["shadows"] = np.zeros(2, bool)
    # what the packed rows alone cannot show (found in the session's review): a colour and an
    # intensity both negative (their product is positive), a colour past float32 (clamped), a
    # column of one component per light (broadcast), a complex intensity
    for key, value, words, flip in (("intensity", np.array([-1.0, 20.0]), "finite (within float32) and ≥ 0", True),
                                    ("color", np.array([[1e39, 1, 1], [1, 1, 1]]), "color'][0]", False),
                                    ("color", np.ones((2, 1)), "has shape (2, 1), expected (2, 3)", False),
                                    ("intensity", np.array([1 + 1j, 2]), "must hold numbers", False)):
        old, colour = scene.lights.point[key], scene.lights.point["color"]
        if flip:
            scene.lights.point["color"] = -colour
        scene.lights.point[key] = value
        with pytest.raises(ParameterError, match=re.escape(words)):
            r.render(scene, (48, 32), ("color",))
        scene.lights.point[key], scene.lights.point["color"] = old, colour
    assert np.array_equal(r.render(scene, (48, 32), ("color",))["color"], before)
    colour = scene.lights.point["color"]
    scene.lights.point["color"] = colour.astype(np.float16)  # (a float16 array had warned every frame)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r.render(scene, (48, 32), ("color",))
    scene.lights.point["color"] = colour


@pytest.mark.parametrize("name, options", [("forward", {}), ("lightprepass", {"tiled_cull": "subgroup"}),
                                           ("lightprepass", {"tiled_cull": "separate"})])
def test_the_cpu_adapter_s_light_limits(gpu, name, options, caplog):
    """lavapipe stops a shader run after 65,535 loop iterations in all: past ~28,000 lights the tiled
    pass, past ~65,500 of all types forward's loops, had left lights out of the image without a word
    (found in review). Up to CPU_MAX_TILED_LIGHTS (points and spots mixed) the tiled sum is exact —
    identical lights give n × one light —, one more is drawn by the volumes; forward sums
    CPU_MAX_LIGHTS of mixed types exactly and refuses one more, the renderer unchanged."""
    from prepass.errors import ParameterError
    from prepass.geometry import plane
    from prepass.passes.light_accumulation import CPU_MAX_TILED_LIGHTS
    from prepass.renderers.scene_data import CPU_MAX_LIGHTS
    from prepass.scene import Camera, Material, Scene

    if not gpu.is_cpu:
        pytest.skip("the limits are lavapipe's (a CPU adapter)")
    if options.get("tiled_cull") == "subgroup" and gpu.subgroup_size is None:
        pytest.skip("the device has no usable subgroups (GPU.subgroup_size is None)")

    def scene(points, spots):
        s = Scene(ambient=(0, 0, 0), ev100=3.0)
        s.camera = Camera(position=(0, 2, 6), target=(0, 0.5, 0), fov_deg=45)
        s.add(plane((10, 10)), Material(albedo=(0.5, 0.5, 0.5), specular=(0, 0, 0)))
        if points:
            s.lights.add_points(np.tile([0, 1.0, 0], (points, 1)), intensity=1e-3, range=5.0)
        if spots:
            s.lights.add_spots(np.tile([0, 1.0, 0], (spots, 1)), np.tile([0, -1.0, 0], (spots, 1)),
                               intensity=1e-3, range=5.0)
        return s

    r = create_renderer(name, gpu)
    if options:
        r.update("lights", tiled=True, **options)

    def total(points, spots):
        res = r.render(scene(points, spots), (16, 16), ("hdr",))
        return res["hdr"].astype(np.float64).sum(), res.stats.get("light_path")

    # (a thousand lights for the unit: one alone is an fp16 subnormal of the HDR target)
    one_point, one_spot = total(1024, 0)[0] / 1024, total(0, 1024)[0] / 1024
    half = (CPU_MAX_TILED_LIGHTS if name == "lightprepass" else CPU_MAX_LIGHTS) // 2
    got, path = total(half, half)
    assert got == pytest.approx(half * (one_point + one_spot), rel=2e-3)
    if name == "lightprepass":
        assert path == "tiled"
        # asked for the tiled path past its limit: refused by name, the renderer unchanged (found in a
        # journey: it drew volumes without a word, whose fp16 sums lose light past ~2,000 overlaps)
        with pytest.raises(ParameterError, match=f"lights tiled=True: {2 * half + 1:,} unshadowed lights: above "
                                                 f"{CPU_MAX_TILED_LIGHTS:,} a CPU adapter's loop limit"):
            total(half + 1, half)
        assert total(half, half) == (got, "tiled")
        r.update("lights", tiled="auto")  # the renderer's choice: volumes, said once
        import logging

        with caplog.at_level(logging.WARNING, logger="prepass.lights"):
            assert total(half + 1, half)[1] == "volumes" and total(half + 2, half)[1] == "volumes"
        said = [m for m in caplog.messages if "its light volumes draw them" in m]
        assert len(said) == 1 and "the forward renderer sums them exactly" in said[0]
    else:
        with pytest.raises(ParameterError, match=f"{CPU_MAX_LIGHTS + 1:,} lights: on this CPU adapter"):
            total(half + 1, half)
        assert total(1024, 0)[0] == one_point * 1024
