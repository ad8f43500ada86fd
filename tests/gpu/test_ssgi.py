"""One bounce of screen-space indirect light (passes/ssgi.py): the GTAO slices gather the radiance
of the sample that hides each arc. Oracles: the analytic bounce from a glowing wall onto the floor
beside it; the numpy mirror of the gather on the frame's own depth and image; renderer equality;
bit-identity when off."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.assets.default_scene import default_scene
from prepass.errors import ParameterError
from prepass.geometry import plane
from prepass.passes.ssao import gtao_np, pixel_positions_np, projection_terms
from prepass.passes.ssgi import SSGIOptions
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene

RENDERERS = ("lightprepass", "deferred", "forward")
FLOOR = Material(albedo=(0.8, 0.8, 0.8), specular=(0.0, 0.0, 0.0), power=1)
GLOW = (1.0, 0.3, 0.1)


def glowing_wall(glow=GLOW):
    """A grey floor (y = 0) and an emissive black wall at z = −2 facing +z, no lights, no ambient."""
    s = Scene(ambient=(0.0, 0.0, 0.0), background=(0.0, 0.0, 0.0), ev100=0.0)
    s.camera = Camera(position=(0.0, 1.6, 2.5), target=(0.0, 0.2, -1.5), fov_deg=50)
    s.add(plane((20, 20)), FLOOR)
    s.add(plane((20, 20)), Material(albedo=(0, 0, 0), specular=(0, 0, 0), power=1, emissive=glow),
          position=(0, 0, -2), rotation_deg=(90, 0, 0))
    return s


def floor_distances(s, depth, size):
    proj, view = s.camera.projection_matrix(size[0] / size[1]), s.camera.view_matrix()
    with np.errstate(all="ignore"):
        pv = pixel_positions_np(depth, projection_terms(proj, size))
    pw = np.concatenate([pv, np.ones(pv.shape[:2] + (1,))], -1) @ np.linalg.inv(view).T
    d = pw[..., 2] + 2.0
    floor = (depth > 0) & (np.abs(pw[..., 1]) < 1e-3) & (np.abs(pw[..., 0]) < 1.0) & (d > 0.05)
    return d, floor


@pytest.mark.parametrize("name", RENDERERS)
@pytest.mark.parametrize("slices, steps, blur, bound", [(16, 16, False, 0.012), (4, 16, False, 0.02),
                                                       (4, 4, True, 0.07)])
def test_a_floor_beside_a_glowing_wall_gets_the_analytic_bounce(gpu, name, slices, steps, blur, bound):
    """The wall sends radiance L_e from every point; a floor point at d = c·R from it (hard radius R)
    receives E = L_e·(acos c − c√(1 − c²)) — π times the cosine-weighted measure of the directions
    the wall hides within R, the disc segment beyond c — and reflects albedo/π·E. Few steps leave
    the discrete search short of R (4: 0.06 of L_e with the default blur, which keeps to neighbours
    facing alike — before, it mixed the wall's texels 2 px from the crease into the floor's: 0.1)."""
    s = glowing_wall()
    size = (256, 192)
    r = create_renderer(name, gpu=gpu)
    r.update("ssgi", enabled=True, radius=1.0, falloff=1.0, slices=slices, steps=steps, blur=blur,
             max_pixels=1024.0)
    res = r.render(s, size, ("exposed", "depth"))
    d, floor = floor_distances(s, res["depth"], size)
    assert floor.sum() > 10000
    c = np.clip(d[floor], 0.0, 1.0)
    glow = res["exposed"][4, 128]  # the wall's exposed radiance
    assert np.allclose(glow, GLOW, rtol=2e-3)
    expected = 0.8 / np.pi * glow[None, :] * (np.arccos(c) - c * np.sqrt(1.0 - c * c))[:, None]
    err = res["exposed"][floor] - expected
    assert np.abs(err).max() <= bound * glow.max(), np.abs(err).max()
    assert np.abs(err.mean(0)).max() <= 0.005
    off = create_renderer(name, gpu=gpu).render(s, size, ("exposed",))["exposed"]
    assert np.all(off[floor] == 0.0)  # nothing lights the floor but the bounce


def test_the_gather_matches_the_numpy_mirror(gpu):
    """ssgi.raw against gtao_np's gather on the frame's own depth and lit image (no blur): the
    irradiance within fp16 of the brightest gathered value."""
    s = default_scene().scene
    size = (160, 90)
    o = SSGIOptions(enabled=True, blur=False, radius=1.5)
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssgi", enabled=True, blur=False, radius=1.5)
    ctx, raw = r.run_frame(s, size, readback=("ssgi.raw", "geometry.depth", "material.hdr"))
    hdr = np.nan_to_num(raw["material.hdr"][..., :3].astype(np.float32), posinf=65504.0)
    vis, e = gtao_np(raw["geometry.depth"], s.camera.projection_matrix(size[0] / size[1]), o, radiance=hdr)
    got = raw["ssgi.raw"].astype(np.float32)
    scale = max(float(e.max()), 1e-6)
    err = np.abs(got[..., :3] - e) / scale
    assert e.max() > 0.0 and (err > 4e-3).mean() <= 1e-3, err.max()
    dv = np.abs(got[..., 3] - vis)  # the visibility: ssao.raw's value (a pixel or two at the edge may differ)
    assert (dv > 2e-3).mean() <= 1e-3


@pytest.mark.parametrize("ssao", [False, True], ids=["ssgi", "ssgi and ssao"])
def test_the_renderers_agree(gpu, ssao):
    """The glowing wall in all three renderers, with ambient light and SSAO too (found in review:
    forward's albedo target carried SSAO × the material's occlusion, which the composite then
    counted twice)."""
    s = glowing_wall()
    if ssao:
        s.ambient = np.array([0.5, 0.5, 0.5])
    size = (128, 96)
    out = {}
    for name in RENDERERS:
        r = create_renderer(name, gpu=gpu)
        r.update("ssgi", enabled=True)
        if ssao:
            r.update("ssao", enabled=True)
        out[name] = r.render(s, size, ("exposed",))["exposed"]
    assert out["forward"].max() > 0.9
    for name in ("lightprepass", "deferred"):
        assert np.abs(out[name] - out["forward"]).max() <= 2e-3, name


def test_off_is_bit_identical_and_nothing_bounces_without_occluders(gpu):
    s = default_scene().scene
    size = (128, 72)
    for name in RENDERERS:
        fresh = create_renderer(name, gpu=gpu).render(s, size, ("exposed",))["exposed"]
        r = create_renderer(name, gpu=gpu)
        r.update("ssgi", enabled=True)
        on = r.render(s, size, ("exposed",))["exposed"]
        # the bounce is added, and the ambient light of the directions it now comes from taken out:
        # at most the ambient term (albedo ≤ 1) darker (and a step of the fp16 image: 2⁻¹⁰ of the value)
        ambient = np.asarray(s.ambient, np.float32) * np.float32(s.exposure)
        assert (on >= fresh - ambient - np.maximum(1e-3, fresh * 2.0 ** -10)).all(), name
        assert (on > fresh + 1e-3).any(), name
        r.update("ssgi", enabled=False)
        assert np.array_equal(r.render(s, size, ("exposed",))["exposed"], fresh), name
    lone = Scene(ambient=(0.2, 0.2, 0.2))
    lone.camera = Camera(position=(0, 3, 3), target=(0, 0, 0))
    lone.add(plane((10, 10)), FLOOR)
    lone.lights.add_directional((0.3, -1.0, -0.2), (1, 1, 1), 3.0)
    r = create_renderer("lightprepass", gpu=gpu)
    base = r.render(lone, size, ("exposed",))["exposed"]
    r.update("ssgi", enabled=True)
    # a plane's own samples sit on its tangent-plane horizon: nothing but rounding (a few fp16 steps)
    assert np.abs(r.render(lone, size, ("exposed",))["exposed"] - base).max() <= 4e-3 * base.max()


def test_overrides_errors_and_msaa(gpu):
    s = glowing_wall()
    r = create_renderer("forward", gpu=gpu)
    s.ssgi_options = {"enabled": True, "strength": 2.0}
    two = r.render(s, (96, 72), ("exposed",))["exposed"]
    s.ssgi_options = {"enabled": True}
    one = r.render(s, (96, 72), ("exposed",))["exposed"]
    glow = (one[..., 0] > 0.01) & (one[..., 0] < 0.9)  # the floor's bounce (the wall is 1)
    assert glow.sum() > 200
    assert np.allclose(two[..., 0][glow], 2 * one[..., 0][glow], rtol=2e-2, atol=2e-3)
    s.ssgi_options = {"enabled": True, "strenght": 1.0}
    with pytest.raises(ParameterError, match="no option 'strenght'"):
        r.render(s, (96, 72))
    s.ssgi_options = {}
    for bad, match in (({"radius": 0}, "radius"), ({"strength": 9}, "strength"), ({"slices": 0}, "slices"),
                       ({"enabled": "yes"}, "enabled")):
        with pytest.raises(ParameterError, match=match):
            r.update("ssgi", **bad)
    s.ssgi_options = {"enabled": True}
    for name in ("lightprepass", "forward"):  # MSAA: the albedo resolved, forward's gather on sample 0
        m = create_renderer(name, gpu=gpu, msaa=4)
        multi = m.render(s, (96, 72), ("exposed",))["exposed"]
        single = create_renderer(name, gpu=gpu).render(s, (96, 72), ("exposed",))["exposed"]
        # silhouettes, and the rows beside the crease (forward gathers at sample 0: docs/ssgi.md)
        assert (np.abs(multi - single).max(-1) > 0.02).mean() < 0.05, name
        assert ((multi[..., 0] > 0.05) & (multi[..., 0] < 0.9)).sum() > 200, name


def test_scene_file_cli_and_viewer_reach_it(gpu, tmp_path):
    from PIL import Image

    from prepass.assets.scenefile import parse_scene_text
    from prepass.errors import SceneFileError
    from tests.unit.test_cli import assert_ok, invoke

    text = """
[render]
size = [96, 72]
{keys}

[camera]
position = [0, 1.6, 2.5]
target = [0, 0.2, -1.5]

[[object]]
shape = "plane"
size = [20, 20]

[[object]]
shape = "box"
size = [0.6, 0.6, 0.6]
position = [0, 0.3, -1]

[[light]]
type = "spot"
position = [0, 2.5, 0]
direction = [0, -1, -0.4]
intensity = 40
range = 8
"""
    sf = parse_scene_text(text.format(keys="ssgi = true\nssgi_radius = 2\nssgi_strength = 1.5\nssgi_steps = 8"))
    assert sf.scene.ssgi_options == {"enabled": True, "radius": 2.0, "strength": 1.5, "steps": 8}
    with pytest.raises(SceneFileError, match="ssgi_strength"):
        parse_scene_text(text.format(keys="ssgi_strength = 9"))
    path = tmp_path / "s.toml"
    path.write_text(text.format(keys=""))
    plain, lit = tmp_path / "plain.png", tmp_path / "lit.png"
    assert_ok(invoke("render", str(path), "-o", str(plain)))
    assert_ok(invoke("render", str(path), "--ssgi", "-o", str(lit)))
    p, q = (np.asarray(Image.open(f)).astype(int) for f in (plain, lit))
    assert (q >= p - 1).all() and (q > p + 2).any()  # light is only added

    from rendercanvas.offscreen import RenderCanvas

    pytest.importorskip("imgui_bundle")
    from prepass.api import view_image
    from prepass.viewer import Viewer

    sf = parse_scene_text(text.format(keys=""))
    v = Viewer(sf, canvas=RenderCanvas(size=(96, 72)), ui=False)
    v.set(ssgi=True)
    assert sf.scene.ssgi_options == {"enabled": True}
    img = np.asarray(v.canvas.draw())[..., :3]
    assert np.array_equal(img, view_image(sf.scene, (96, 72))[0][..., :3])
    with pytest.raises(ParameterError, match="ssgi"):
        v.set(ssgi="on")


def test_a_surface_facing_away_sends_nothing(gpu):
    """A panel glowing on top, black underneath, floating over the floor: the floor under it sees
    only the black underside (found in review: it got the top's light, +0.6). What is left are a
    few floor pixels beside the panel's corners, where a corner texel's depth normal is taken across
    the silhouette (≤ 0.03 after the blur)."""
    s = Scene(ambient=(0.0, 0.0, 0.0), background=(0.0, 0.0, 0.0), ev100=0.0)
    s.camera = Camera(position=(0, 1.2, 3), target=(0, 0, 0), fov_deg=50)
    s.add(plane((20, 20)), FLOOR)
    s.add(plane((1.2, 1.2)), Material(albedo=(0, 0, 0), specular=(0, 0, 0), power=1, emissive=(1, 1, 1)),
          position=(0, 0.3, 0))
    s.add(plane((1.2, 1.2)), Material(albedo=(0, 0, 0), specular=(0, 0, 0), power=1), position=(0, 0.3, 0),
          rotation_deg=(180, 0, 0))
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssgi", enabled=True, radius=1.0)
    e = r.render(s, (160, 120), ("exposed",))["exposed"]
    glow = e.max(-1) > 0.9
    rows = np.nonzero(glow.any(1))[0]
    below = e[rows.max() + 3:, :, 0]  # the floor in front of and under the panel's near edge
    assert glow.sum() > 500 and below.max() <= 0.03 and np.percentile(below, 99) <= 0.01, below.max()


def test_changing_only_the_blur_revalidates_the_frame(gpu):
    """The blur adds a target: switching it alone through the scene's overrides must rebuild the
    frame (found in review: KeyError 'ssgi.blur' / 'ssao.blur')."""
    s = glowing_wall()
    for what in ("ssgi", "ssao"):
        r = create_renderer("lightprepass", gpu=gpu)
        for blur in (False, True, False):
            setattr(s, f"{what}_options", {"enabled": True, "blur": blur})
            r.render(s, (64, 48))
            assert (f"{what}.blur" in r.frame.targets) == blur
        setattr(s, f"{what}_options", {})


def test_without_ssao_the_hidden_ambient_light_is_taken_out(gpu):
    """Ambient light, a grey floor beside a black wall: the wall hides part of the floor's sky and
    sends nothing back, so with one bounce the floor's ambient term is ambient · albedo · visibility
    — the visibility SSAO computes with the same settings (found in review: it stayed unoccluded,
    the bounce added on top)."""
    s = glowing_wall(glow=(0.0, 0.0, 0.0))
    s.ambient = np.array([1.0, 1.0, 1.0])
    size = (128, 96)
    opts = dict(enabled=True, radius=1.0, falloff=1.0, slices=8, steps=8, blur=False)
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssgi", **opts)
    res = r.render(s, size, ("exposed", "depth"))
    a = create_renderer("lightprepass", gpu=gpu)
    a.update("ssao", **opts)
    ao = a.render(s, size, ("ao",))["ao"]
    _, floor = floor_distances(s, res["depth"], size)
    expected = 0.8 * ao[floor] * s.exposure
    assert np.abs(res["exposed"][floor][:, 0] - expected).max() <= 4e-3 * expected.max()
    assert ao[floor].min() < 0.7  # the wall hides a good part of the sky near it
    # with SSAO on, the ambient term is already occluded: nothing more comes out
    both = create_renderer("lightprepass", gpu=gpu)
    both.update("ssgi", **opts)
    both.update("ssao", **opts)
    assert np.abs(both.render(s, size, ("exposed",))["exposed"][floor][:, 0] - expected).max() <= 4e-3 * expected.max()


def test_the_hdr_output_includes_the_bounce(gpu):
    s = glowing_wall()
    r = create_renderer("deferred", gpu=gpu)
    r.update("ssgi", enabled=True)
    res = r.render(s, (96, 72), ("hdr", "exposed"))
    assert np.allclose(res["hdr"] * res.exposure, res["exposed"], rtol=1e-3, atol=1e-4)
    assert ((res["hdr"][..., 0] > 0.05) & (res["hdr"][..., 0] < 0.9)).sum() > 200


def test_ssao_at_a_smaller_radius_leaves_no_ambient_in_hidden_directions(gpu):
    """SSAO at 0.5 m and SSGI at 1 m: directions hidden between the two keep no ambient light on top
    of the bounce — the composite takes out ambient · albedo · max(ao − V, 0) (found in review:
    turning SSAO on made the image brighter than SSGI alone)."""
    s = glowing_wall(glow=(0.0, 0.0, 0.0))
    s.ambient = np.array([1.0, 1.0, 1.0])
    size = (128, 96)
    gi_only = create_renderer("lightprepass", gpu=gpu)
    gi_only.update("ssgi", enabled=True, blur=False)
    both = create_renderer("lightprepass", gpu=gpu)
    both.update("ssgi", enabled=True, blur=False)
    both.update("ssao", enabled=True, blur=False)  # radius 0.5 < 1.0
    a = gi_only.render(s, size, ("exposed", "depth"))
    b = both.render(s, size, ("exposed",))["exposed"]
    _, floor = floor_distances(s, a["depth"], size)
    assert (b[floor] <= a["exposed"][floor] + 2e-3).all()  # SSAO can only take more ambient light away
    assert np.abs(b[floor] - a["exposed"][floor]).mean() <= 0.01


def test_non_dict_overrides_are_named(gpu):
    """A non-dict assigned to a scene's pass overrides is refused at the assignment, naming it, and
    the scene keeps what it had (found in a dataset journey: "on" waited for the next frame); None
    is none, {} (as postfx_options had always taken it: found in review)."""
    s = glowing_wall()
    s.ssao_options = {"enabled": True}
    for name in ("ssao_options", "ssgi_options", "postfx_options"):
        before = getattr(s, name)
        for bad in (0, "on", [("enabled", True)]):
            with pytest.raises(ParameterError, match=rf"scene {name} must be a dict .*\({{}} or None: none\), "
                                                     rf"got {type(bad).__name__}"):
                setattr(s, name, bad)
            assert getattr(s, name) is before
    assert create_renderer("deferred", gpu=gpu).render(s, (32, 24)).stats is not None
    for name in ("ssao_options", "ssgi_options", "postfx_options"):
        setattr(s, name, None)
        assert getattr(s, name) == {}
    plain = glowing_wall()
    assert np.array_equal(create_renderer("deferred", gpu=gpu).render(s, (32, 24))["color"],
                          create_renderer("deferred", gpu=gpu).render(plain, (32, 24))["color"])


@pytest.mark.parametrize("name, msaa", [("lightprepass", 1), ("deferred", 1), ("forward", 1), ("lightprepass", 4),
                                        ("forward", 4)])  # (deferred has no MSAA)
def test_the_material_occlusion_dims_the_bounce_and_the_hidden_ambient(gpu, name, msaa):
    """A floor with an occlusion texture (R = 128/255 everywhere) receives the bounce × 128/255 —
    indirect light, as the ambient term — and the ambient light the composite takes out of the
    directions the bounce fills is the occluded ambient term: with ambient light on, the floor's
    change from SSGI is the plain floor's × 128/255 (MSAA: lightprepass and forward)."""
    from prepass.scene.materials import Texture

    img = np.full((2, 2, 4), 255, np.uint8)
    img[..., 0] = 128
    occluded = Material(albedo=(0.8, 0.8, 0.8), specular=(0.0, 0.0, 0.0), power=1,
                        occlusion_texture=Texture(img, mipmaps=False))  # (a linear texture: occlusion is data)
    size = (128, 96)
    change = {}
    for label, floor_material in (("plain", FLOOR), ("occluded", occluded)):
        s = glowing_wall()
        s.ambient = np.array([0.3, 0.3, 0.3])
        s2 = Scene(ambient=s.ambient, background=(0.0, 0.0, 0.0), ev100=0.0)
        s2.camera = s.camera
        s2.add(plane((20, 20)), floor_material)
        s2.add(plane((20, 20)), Material(albedo=(0, 0, 0), specular=(0, 0, 0), power=1, emissive=GLOW),
               position=(0, 0, -2), rotation_deg=(90, 0, 0))
        on = create_renderer(name, gpu=gpu, msaa=msaa)
        on.update("ssgi", enabled=True, blur=False)
        off = create_renderer(name, gpu=gpu, msaa=msaa)
        a = on.render(s2, size, ("exposed",))["exposed"]
        b = off.render(s2, size, ("exposed",))["exposed"]
        change[label] = (a - b).astype(np.float64)
    depth = create_renderer("lightprepass", gpu=gpu).render(s2, size, ("depth",))["depth"]  # (1×: readable)
    _, floor = floor_distances(glowing_wall(), depth, size)
    floor &= np.abs(change["plain"]).max(-1) > 0.01  # where the bounce (less the hidden ambient) shows
    assert floor.sum() > 150
    plain, occ = change["plain"][floor], change["occluded"][floor]
    err = np.abs(occ - 128 / 255 * plain)
    assert (err <= 2e-3 + 0.02 * np.abs(plain)).all(), err.max()  # fp16 images
    assert np.abs(plain).max() > 0.05



@pytest.mark.parametrize("name", ["lightprepass", "forward"])
def test_msaa_albedo_targets_say_unoccluded_at_silhouettes(gpu, name):
    """With MSAA the albedo target resolves from its multisampled twin: where a pixel is partly
    covered, the uncovered samples must count as occlusion 1 (found in review: cleared to 0, the
    bounce at silhouettes against the background was scaled by coverage twice). Plain materials:
    the resolved alpha is 1 everywhere."""
    s = default_scene().scene
    r = create_renderer(name, gpu=gpu, msaa=4)
    r.update("ssgi", enabled=True)
    target = "material.albedo" if name == "lightprepass" else "forward.albedo"
    ctx, raw = r.run_frame(s, (160, 90), (target,))
    alpha = raw[target][..., 3].astype(np.float64)
    assert np.abs(alpha - 1.0).max() <= 1e-3


@pytest.mark.parametrize("size", [(128, 96), (128, 97), (192, 144)])
@pytest.mark.parametrize("resolution", ["full", "half"])
def test_the_blur_keeps_the_bounce_within_what_a_wall_can_send(gpu, resolution, size):
    """A grey floor beside a red wall, one directional light: a floor point sees at most half its
    cosine-weighted hemisphere of the wall, so its bounce is at most albedo · ½ · L_wall in every
    channel (found in review: the blur took the wall's own irradiance — the floor's grey light —
    into the floor beside the crease, 1.6–2.9× the bound in green and blue, 200 pixels; then, at
    the other sizes, the floor row beside the crease took its depth normal across it, 2.6–5.1×, and
    the half-resolution upsample the wall's texels)."""
    s = Scene(ambient=(0,) * 3, background=(0, 0, 0), ev100=0.0)
    s.camera = Camera(position=(0.0, 1.2, 1.5), target=(0.0, 0.4, -2.0), fov_deg=60)
    s.add(plane((20, 20)), Material(albedo=(0.8, 0.8, 0.8), specular=(0, 0, 0), power=1))
    s.add(plane((20, 20)), Material(albedo=(0.8, 0.2, 0.1), specular=(0, 0, 0), power=1), position=(0, 0, -2),
          rotation_deg=(90, 0, 0))
    s.lights.add_directional((0.0, -1.0, -1.0), (1, 1, 1), 2.0)
    r = create_renderer("lightprepass", gpu=gpu)
    base = r.render(s, size, ("exposed", "depth"))
    r.update("ssgi", enabled=True, resolution=resolution)
    on = r.render(s, size, ("exposed",))["exposed"]
    proj, view = s.camera.projection_matrix(size[0] / size[1]), s.camera.view_matrix()
    with np.errstate(all="ignore"):
        pv = pixel_positions_np(base["depth"], projection_terms(proj, size))
    pw = np.concatenate([pv, np.ones(pv.shape[:2] + (1,))], -1) @ np.linalg.inv(view).T
    floor = (base["depth"] > 0) & (np.abs(pw[..., 1]) < 1e-3)
    wall = (base["depth"] > 0) & (np.abs(pw[..., 2] + 2) < 1e-3)
    bound = 0.8 * 0.5 * np.median(base["exposed"][wall], 0)
    bounce = on - base["exposed"]
    assert floor.sum() > 3000 and bounce[floor].max() > 0.2 * bound[0]  # some light bounces
    assert not (bounce[floor] > bound + 2e-3).any(), bounce[floor].max(0) / bound
