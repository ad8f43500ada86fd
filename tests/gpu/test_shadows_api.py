"""Shadows from the outside: LightSet flags, scene-file keys, pass options, the packed light order,
and the debug outputs through the API and the CLI."""

from __future__ import annotations

import re

import numpy as np
import pytest

from prepass.assets import parse_scene_text
from prepass.errors import ParameterError, SceneFileError
from prepass.renderers import create_renderer
from prepass.scene import Camera, Scene
from prepass.scene.lights import LightSet

SCENE = """
[render]
size = [96, 64]
shadow_atlas = 1024
shadow_budget = 8
shadow_pcf = 2
cascades = 2
cascade_resolution = 512
cascade_lambda = 0.5
shadow_distance = 30
cascade_blend = 0.2

[camera]
position = [3, 4, 6]
target = [0, 0.5, 0]

[[light]]
type = "directional"
direction = [0.4, -1, 0.3]
intensity = 3
shadows = true

[[light]]
type = "point"
position = [1, 2, 1]
intensity = 10
range = 6

[[light]]
type = "point"
position = [-1, 2, 0]
intensity = 10
range = 6
shadows = true
shadow_kind = "paraboloid"

[[light]]
type = "spot"
position = [0, 4, 2]
direction = [0, -1, -0.4]
intensity = 50
range = 9
shadows = true

[[object]]
shape = "plane"
size = [10, 10]

[[object]]
shape = "box"
position = [0, 0.5, 0]
"""


def test_lightset_shadow_columns():
    ls = LightSet()
    ls.add_points([(0, 1, 0), (1, 1, 0), (2, 1, 0)], shadows=[True, False, True], shadow_kind=["cube", "cube",
                                                                                                "paraboloid"])
    ls.add_spots((0, 3, 0), (0, -1, 0), shadows=True)
    ls.add_directional((0, -1, 0))
    assert ls.point["shadows"].tolist() == [True, False, True] and ls.point["shadow_kind"].tolist() == [0, 0, 1]
    assert ls.spot["shadows"].tolist() == [True] and ls.directional["shadows"].tolist() == [False]
    ls.set_shadows("point", 1, True, "paraboloid")
    assert ls.point["shadows"].all() and ls.point["shadow_kind"].tolist() == [0, 1, 1]
    ls.set_shadows("directional", slice(None), True)
    assert ls.directional["shadows"].all()
    for bad in (dict(shadows="yes"), dict(shadows=[True, False]), dict(shadow_kind="sphere"),
                dict(shadow_kind=["cube", "cube"])):
        with pytest.raises(ParameterError):
            LightSet().add_points([(0, 1, 0), (1, 1, 0), (2, 1, 0)], **bad)
    with pytest.raises(ParameterError, match="point lights only"):
        ls.set_shadows("spot", 0, True, "cube")
    with pytest.raises(ParameterError, match=r"index 5 does not select point lights \(there are 3\)"):
        ls.set_shadows("point", 5, True)
    before = ls.point["shadows"].copy()
    for flag in (True, False):  # an index, not the flag (found in review: True switched every light)
        with pytest.raises(ParameterError, match=f"set_shadows: index must select point lights .* got {flag}"):
            ls.set_shadows("point", flag)
    assert (ls.point["shadows"] == before).all()


@pytest.mark.parametrize("name, options, message", [
    ("csm", dict(enabled="no"), "enabled must be true or false"),
    ("csm", dict(cache="no"), "cache must be true or false"),
    ("csm", dict(max_distance=float("inf")), r"max_distance must be a number in \(0, 1e\+09\]"),
    ("csm", dict(max_distance=1e15), r"max_distance must be a number in \(0, 1e\+09\]"),  # (degenerate cascades)
    ("shadow_atlas", dict(enabled="no"), "enabled must be true or false"),
    ("shadow_atlas", dict(rank_levels=4), "rank_levels must be a sequence"),
    ("shadow_atlas", dict(rank_weights=1.0), "rank_weights must be three exponents"),
    ("shadow_atlas", dict(rank_weights=("a", 1, 1)), "rank_weights must be three exponents"),
    ("shadow_atlas", dict(max_tile=8192, atlas_size=1024), r"max_tile \(8192\) must not exceed atlas_size"),
])
def test_bad_shadow_options_name_the_option(gpu, name, options, message):
    """Every bad value is a ParameterError naming the option — through the pass and through a
    scene's shadow_options (before: TypeErrors from inside, or silently taken)."""
    r = create_renderer("lightprepass", gpu)
    with pytest.raises(ParameterError, match=message):
        r.update(name, **options)
    scene = Scene()
    scene.camera = Camera(position=(0, 2, 5), target=(0, 0, 0))
    scene.lights.add_directional((0, -1, 0.2), shadows=True)
    scene.lights.add_spots((0, 3, 0), (0, -1, 0), shadows=True)
    scene.lights.shadow_options = {name: options}
    with pytest.raises(ParameterError, match=message):
        r.render(scene, (32, 24))


def test_shadow_options_for_an_unknown_pass_are_refused(gpu):
    scene = Scene()
    scene.lights.add_directional((0, -1, 0.2), shadows=True)
    scene.lights.shadow_options = {"csm ": {"cascades": 2}}
    with pytest.raises(ParameterError, match=r"unknown passes \['csm '\]; the shadow passes are csm, shadow_atlas"):
        create_renderer("lightprepass", gpu).render(scene, (32, 24))


def test_an_unknown_shadow_option_is_named_with_the_valid_ones(gpu):
    scene = Scene()
    scene.lights.add_directional((0, -1, 0.2), shadows=True)
    scene.lights.shadow_options = {"csm": {"cascadez": 2}}
    with pytest.raises(ParameterError, match=r"shadow_options\['csm'\]: unknown option\(s\) cascadez; the options are "
                                             r"enabled, cascades, resolution"):
        create_renderer("lightprepass", gpu).render(scene, (32, 24))


@pytest.mark.parametrize("renderer", ["lightprepass", "forward"])
def test_a_shadow_distance_inside_the_near_plane_is_refused(gpu, renderer):
    """max_distance ≤ the camera's near plane put no pixel in a cascade, and the four cascades were
    drawn anyway (found in review); the refused frame leaves the renderer as it was."""
    from prepass.assets import parse_scene_text

    r, uninterrupted = create_renderer(renderer, gpu), create_renderer(renderer, gpu)
    scene = parse_scene_text(SCENE).scene
    scene.camera.near = 0.5
    for each in (r, uninterrupted):
        each.render(scene, (48, 32))
    scene.lights.shadow_options = {"csm": {"max_distance": 0.5}}
    with pytest.raises(ParameterError, match=r"csm max_distance \(0.5 m\) must be beyond the camera's near plane \(0.5 m\)"):
        r.render(scene, (48, 32))
    scene.lights.shadow_options = {}
    np.testing.assert_array_equal(r.render(scene, (48, 32), ("hdr",))["hdr"],
                                  uninterrupted.render(scene, (48, 32), ("hdr",))["hdr"])
    scene.lights.set_shadows("directional", [0], False)  # no cascades: the distance is not read
    scene.lights.shadow_options = {"csm": {"max_distance": 0.5}}
    r.render(scene, (48, 32))


def test_scene_file_shadow_keys():
    from prepass.assets.scenefile import parse_scene_text

    sf = parse_scene_text(SCENE)
    L = sf.scene.lights
    assert L.directional["shadows"].tolist() == [True]
    assert L.point["shadows"].tolist() == [False, True] and L.point["shadow_kind"].tolist() == [0, 1]
    assert L.spot["shadows"].tolist() == [True]
    assert L.shadow_options == {
        "csm": {"pcf_radius": 2, "cascades": 2, "resolution": 512, "cascade_lambda": 0.5, "max_distance": 30.0,
                "blend": 0.2},
        "shadow_atlas": {"atlas_size": 1024, "update_budget": 8, "pcf_radius": 2}}
    off = parse_scene_text("[render]\nshadows = false\n")
    assert off.scene.lights.shadow_options == {"csm": {"enabled": False}, "shadow_atlas": {"enabled": False}}


@pytest.mark.parametrize("text,where", [
    ("[render]\nshadow_atlas = 3000", "render.shadow_atlas: must be a power of two"),
    ("[render]\ncascades = 0", "render.cascades"),
    ("[render]\ncascade_lambda = 1.5", "render.cascade_lambda"),
    ("[render]\nshadow_distance = 0", "render.shadow_distance"),
    ("[render]\nshadows = 1", "render.shadows: must be true or false"),
    ('[[light]]\ntype = "directional"\nshadow_kind = "cube"', "light[0].shadow_kind: 'shadow_kind' is not valid"),
    ('[[light]]\ntype = "point"\nposition = [0, 1, 0]\nshadow_kind = "dual"', "light[0].shadow_kind: unknown"),
    ('[[light]]\ntype = "spot"\nposition = [0, 1, 0]\nshadows = "on"', "light[0].shadows: must be true or false"),
    # the cascades' distance inside the near plane (the renderer refuses such a frame): at the key
    ('[render]\nshadow_distance = 5\n[camera]\nnear = 5\n[[light]]\ntype = "directional"\nshadows = true',
     "render.shadow_distance: the shadow distance (5 m) must be beyond the camera's near plane (5 m)"),
])
def test_scene_file_shadow_errors_name_the_key(text, where):
    from prepass.assets.scenefile import parse_scene_text

    with pytest.raises(SceneFileError, match=re.escape(where)):
        parse_scene_text(text)
    if "near" in text:  # without shadows the distance is not read
        parse_scene_text(text.replace("shadows = true", "shadows = false"))


def test_a_near_plane_past_the_default_shadow_distance_is_left_to_the_renderer(gpu):
    """Without [render] shadow_distance the renderer's own distance applies, which Python may set
    after loading: the file loads, and the frame is refused only while the distance is inside the
    near plane (found in review: the loader had refused it against the class default)."""
    sf = parse_scene_text('[render]\nsize = [32, 18]\n[camera]\nposition = [0, 80, 80]\nnear = 60\n'
                          '[[light]]\ntype = "directional"\nshadows = true\n[[object]]\nshape = "plane"\n')
    r = create_renderer("lightprepass", gpu)
    with pytest.raises(ParameterError, match=r"csm max_distance \(50 m\) must be beyond the camera's near plane \(60 m\)"):
        r.render(sf.scene, sf.size)
    r.update("csm", max_distance=500.0)
    r.render(sf.scene, sf.size)


def test_lights_with_shadows_are_packed_first_and_the_scene_options_apply(gpu):
    from prepass.assets.scenefile import parse_scene_text
    from prepass.renderers import create_renderer

    sf = parse_scene_text(SCENE)
    r = create_renderer("lightprepass", gpu)
    res = r.render(sf.scene, sf.size)
    d = r.data
    assert d.light_order["point"].tolist() == [1, 0] and d.shadowed_counts == {"directional": 1, "point": 1, "spot": 1}
    sh = res.stats["shadows"]
    assert sh["cascade_updates"] == 2 and sh["atlas_size"] == 1024 and sh["tile_updates"] == 3
    fits = d.shadow_resources().cascade_fits
    assert len(fits) == 2 and fits[-1].split[1] == 30.0 and d.shadow_resources().cascade_size == 512
    # a renderer option is overridden by the scene; a scene without overrides gets the renderer's
    r.update("csm", cascades=4)
    assert r.render(sf.scene, sf.size).stats["shadows"]["cascade_reuses"] == 2
    with pytest.raises(ParameterError, match="cascades"):
        r.update("csm", cascades=7)
    sf.scene.lights.shadow_options = {"csm": {"cascades": 9}}
    with pytest.raises(ParameterError, match="cascades"):
        r.render(sf.scene, sf.size)


def test_debug_outputs_through_the_api_and_the_cli(gpu, tmp_path):
    from click.testing import CliRunner

    from prepass.api import render_to_file
    from prepass.assets.scenefile import parse_scene_text
    from prepass.cli import main

    sf = parse_scene_text(SCENE)
    res = render_to_file(sf.scene, tmp_path / "c.npy", size=(96, 64), view="cascades")
    index = np.load(tmp_path / "c.npy")
    assert index.shape == (64, 96) and set(np.unique(index)) <= {-1.0, 0.0, 1.0} and (index >= 0).mean() > 0.3
    assert res.size == (96, 64)
    res = render_to_file(sf.scene, tmp_path / "a.npy", size=(96, 64), view="shadowatlas")
    atlas = np.load(tmp_path / "a.npy")
    assert atlas.shape == (1024, 1024) and (atlas > 0).any() and atlas.max() <= 1.0
    assert res.size == (1024, 1024)  # the size written (a PNG shows an atlas over 2048² smaller)
    scene_path = tmp_path / "s.toml"
    scene_path.write_text(SCENE)
    for view in ("cascades", "shadowatlas"):
        out = tmp_path / f"{view}.png"
        result = CliRunner().invoke(main, ["render", str(scene_path), "--output", view, "-o", str(out)])
        assert result.exit_code == 0, result.output
        assert out.is_file() and view in result.output
    # the atlas picture spans its depths: the nearest caster white, the farthest dark grey (before, a
    # fixed floor of 2e-3 showed every tile black since the near plane became 1e-4 of the range)
    from PIL import Image

    rgb = np.asarray(Image.open(tmp_path / "shadowatlas.png"))[..., :3].astype(int)
    grey = rgb[..., 0][(atlas > 0) & (rgb[..., 0] == rgb[..., 1]) & (rgb[..., 1] == rgb[..., 2])]  # not outlines
    assert grey.size > 1000 and grey.max() >= 250 and grey.min() <= 25


@pytest.mark.parametrize("view", ["cascades", "shadowatlas"])
def test_a_debug_view_of_switched_off_shadows_is_refused(gpu, view, tmp_path):
    """A scene file with [render] shadows = false and shadowed lights: the debug views say the maps
    are off (found in review: a 1×1 atlas of 0 and a cascade index of −1 everywhere, exit 0)."""
    from prepass.api import render_to_file
    from prepass.assets.scenefile import parse_scene_text

    sf = parse_scene_text("""[render]
size = [32, 24]
shadows = false
[[light]]
type = "directional"
direction = [0, -1, 0]
shadows = true
[[light]]
type = "spot"
position = [0, 3, 0]
direction = [0, -1, 0]
shadows = true
[[object]]
shape = "box"
""")
    with pytest.raises(ParameterError, match="switched off"):
        render_to_file(sf.scene, tmp_path / "v.npy", sf.size, view=view)
    assert not (tmp_path / "v.npy").exists()


@pytest.mark.parametrize("x", [1e20, 1e30])
def test_cascades_far_from_the_origin_render(gpu, x):
    """The cascades' depth range keeps a few float64 steps: 10²⁰ m from the origin, centre ± radius
    rounded to one value and the fit divided by zero (found in review: a raw ZeroDivisionError)."""
    import warnings

    from prepass.geometry import box
    from prepass.renderers import create_renderer
    from prepass.scene import Camera, Material, Scene

    s = Scene(ambient=(0.1,) * 3)
    s.add(box((1, 1, 1)), Material(), position=(x, 0, 0))
    s.lights.add_directional((0.2, -1, 0.1), intensity=1.0, shadows=True)
    s.camera = Camera(position=(x, 2, 5), target=(x, 0, 0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # (float32 cannot hold such a frame's texel grid)
        res = create_renderer("lightprepass", gpu).render(s, (32, 24), ("hdr",))
    assert np.isfinite(res["hdr"]).all()


def test_cascades_whose_depth_dwarfs_their_width_render(gpu):
    """A 10¹⁸ m sphere with cascade_lambda 1 and shadow_distance 10⁹ (every value in its range) had
    left some cascades without depth planes and others with them, and np.stack raised (found in
    review: a traceback, exit 1)."""
    from prepass.assets import parse_scene_text

    sf = parse_scene_text('[render]\nsize = [32, 18]\ncascade_lambda = 1\nshadow_distance = 1e9\n'
                          '[[light]]\ntype = "directional"\nshadows = true\n'
                          '[[object]]\nshape = "sphere"\nradius = 1e18\n')
    for name in ("lightprepass", "forward"):
        hdr = create_renderer(name, gpu).render(sf.scene, sf.size, ("hdr",))["hdr"]
        assert np.isfinite(hdr).all()


FAR_SCENE = """\
[render]
size = [64, 36]
[camera]
position = [0, 150, 400]
target = [0, 0, 0]
[[light]]
type = "directional"
direction = [-0.3, -1, -0.5]
intensity = 3
shadows = true
[[object]]
shape = "plane"
size = [800, 800]
[[object]]
shape = "box"
size = [50, 50, 50]
position = [0, 25, 0]
"""


def test_render_says_when_no_object_is_within_the_shadow_distance(gpu, tmp_path):
    """Every object farther from the camera than the cascades reach (a scene in centimetres seen
    from 400 units under the 50 m default): `prepass render` says so on stderr with a distance that
    reaches the camera's target, and that distance draws the shadow (found in a CLI journey: no
    shadow, no word)."""
    from click.testing import CliRunner
    from PIL import Image

    from prepass.cli import main

    (tmp_path / "far.toml").write_text(FAR_SCENE)
    run = CliRunner().invoke
    res = run(main, ["render", str(tmp_path / "far.toml"), "-o", str(tmp_path / "a.png")])
    assert res.exit_code == 0, res.output
    m = re.search(r"note: no object is within the shadow distance \(50 m from the camera; the nearest is 150 m "
                  r"away\): the directional lights cast no shadow here — raise it: --pass csm\.max_distance=(\d+) "
                  r"\(a scene file: \[render\] shadow_distance\)", res.stderr)
    assert m and 427 * 1.5 <= int(m.group(1)) <= 427 * 1.6, res.stderr  # |target − camera| = 427 m, half again
    res = run(main, ["render", str(tmp_path / "far.toml"), "--pass", f"csm.max_distance={m.group(1)}", "-o",
                     str(tmp_path / "b.png")])
    assert res.exit_code == 0 and "shadow distance" not in res.stderr
    a, b = (np.asarray(Image.open(tmp_path / n), int) for n in ("a.png", "b.png"))
    assert (b < a - 20).any()  # the box's shadow on the floor
    lone_box = FAR_SCENE.replace('shape = "plane"\nsize = [800, 800]\n[[object]]\n', "")
    for text in (FAR_SCENE.replace("shadows = true", "shadows = false"),  # no shadow asked
                 FAR_SCENE + "[passes.csm]\nenabled = false\n",  # no cascades drawn (a mutation audit)
                 FAR_SCENE.replace("[0, 150, 400]", "[0, 30, 45]"),  # the box within the distance
                 # 75 m away: past the 50 m, but inside the last cascade's sphere (it reaches ~97 m ahead)
                 lone_box.replace("[0, 150, 400]", "[0, 25, 100]"),
                 # nearer than the distance but out of view (behind the camera, a floor under a camera
                 # looking up): a larger distance would not help; no note (found in review)
                 lone_box.replace("[0, 150, 400]", "[0, 25, 40]").replace("target = [0, 0, 0]", "target = [0, 25, 80]"),
                 FAR_SCENE.replace("[0, 150, 400]", "[0, 5, 0]").replace("target = [0, 0, 0]", "target = [0, 100, 1]")):
        (tmp_path / "s.toml").write_text(text)
        res = run(main, ["render", str(tmp_path / "s.toml"), "-o", str(tmp_path / "c.png")])
        assert res.exit_code == 0 and "shadow distance" not in res.stderr, text
    # 65 m away, past the 50 m, and beside the view's cascades (looking along +x): the note (a mutation audit)
    (tmp_path / "s.toml").write_text(lone_box.replace("[0, 150, 400]", "[0, 25, 90]")
                                     .replace("target = [0, 0, 0]", "target = [100, 25, 90]"))
    res = run(main, ["render", str(tmp_path / "s.toml"), "-o", str(tmp_path / "c.png")])
    assert res.exit_code == 0 and "the nearest is 65 m away" in res.stderr, res.stderr
    # past the largest shadow distance: no value to suggest; near it: the suggestion within the range
    for where, says in (("[0, 0, 2e9]", "the largest is 1e+09 m: scale the scene down"),
                        ("[0, 0, 9e8]", "raise it: --pass csm.max_distance=1e+09 ")):
        (tmp_path / "s.toml").write_text(lone_box.replace("[0, 150, 400]", where))
        res = run(main, ["render", str(tmp_path / "s.toml"), "-o", str(tmp_path / "c.png")])
        assert res.exit_code == 0 and says in res.stderr, res.stderr
