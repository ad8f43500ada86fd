"""A scene's own pass options: ``scene.postfx_options`` (exposure, dof, motion_blur, bloom,
tonemap) and a scene file's ``[passes.NAME]`` tables (those and csm, shadow_atlas, ssao, ssgi),
over the renderer's options for that scene's frames only.

Oracle: a scene with overrides draws bit-identically to the same scene drawn by a renderer given
those options with ``Renderer.update``; the renderer's next scene without them draws as if they
had never been (they are the scene's, not the renderer's)."""

from __future__ import annotations

import numpy as np
import pytest

from prepass import Material, Scene
from prepass.assets.scenefile import load_scene_file
from prepass.errors import ParameterError, SceneFileError
from prepass.geometry import box, plane, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene.camera import PhysicalCamera

SIZE = (96, 64)


def scene(**postfx) -> Scene:
    s = Scene(ambient=(0.2, 0.2, 0.25), background=(0.3, 0.4, 0.7))
    s.camera = PhysicalCamera(position=(0, 1.5, 4.5), target=(0, 0.4, 0), model="super-35 cine 180° shutter")
    s.camera.focus_distance = 2.5
    s.add(plane((8, 8)), Material(albedo=(0.5, 0.45, 0.4)))
    s.add(uv_sphere(0.5, (24, 12)), Material(albedo=(0.8, 0.3, 0.2), specular=(0.6, 0.6, 0.6), power=64),
          position=(-0.6, 0.5, 0))
    s.add(box((0.6, 0.6, 0.6)), Material(albedo=(0.2, 0.4, 0.8), emissive=(3.0, 3.0, 3.0)), position=(0.8, 0.3, -1.0))
    s.lights.add_directional(direction=(-0.4, -1, -0.3), intensity=20.0, shadows=True)
    s.lights.add_points(position=[(0.0, 1.2, 1.0)], color=[(1, 0.6, 0.3)], intensity=40.0, range=4.0)
    s.postfx_options = postfx
    return s


CASES = {
    "bloom": {"threshold": 0.3, "strength": 0.3, "levels": 3, "knee": 0.2},
    "tonemap": {"operator": "hable", "lift": (0.02, 0.0, 0.0), "gain": (1.1, 1.0, 0.9), "saturation": 1.3,
                "vignette": 0.6},
    "dof": {"samples": 16, "max_coc_px": 12.0, "model": "simple", "rate": 4.0},
    "exposure": {"enabled": True, "min_ev100": 3.0, "max_ev100": 4.0},
}


@pytest.mark.parametrize("renderer", ["lightprepass", "forward"])
@pytest.mark.parametrize("name", list(CASES))
def test_a_scenes_pass_options_draw_as_the_renderers_own(gpu, name, renderer):
    options = CASES[name]
    mine = create_renderer(renderer, gpu=gpu)
    got = mine.render(scene(**{name: options}), SIZE)["color"]
    theirs = create_renderer(renderer, gpu=gpu)
    theirs.update(name, **options)
    want = theirs.render(scene(), SIZE)["color"]
    assert np.array_equal(got, want)
    plain = create_renderer(renderer, gpu=gpu).render(scene(), SIZE)["color"]
    assert np.abs(got.astype(int) - plain).max() > 10  # the options show
    # the renderer's own options are untouched: its next scene without them draws the plain picture
    assert np.array_equal(mine.render(scene(), SIZE)["color"], plain)
    assert mine.frame.pass_named(name).options == type(mine.frame.pass_named(name).options)()


def test_scene_options_go_over_the_renderers(gpu):
    """A scene's option wins over the renderer's for that option; the renderer's others stay."""
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("bloom", strength=0.3, threshold=5.0)
    got = r.render(scene(bloom={"threshold": 0.3}), SIZE)["color"]
    ref = create_renderer("lightprepass", gpu=gpu)
    ref.update("bloom", strength=0.3, threshold=0.3)
    assert np.array_equal(got, ref.render(scene(), SIZE)["color"])


def test_motion_blur_options_of_a_scene(gpu):
    r, ref = create_renderer("lightprepass", gpu=gpu), create_renderer("lightprepass", gpu=gpu)
    ref.update("motion_blur", shutter="1/4", max_blur_px=6.0)
    a, b = scene(motion_blur={"shutter": "1/4", "max_blur_px": 6.0}), scene()
    for s in (a, b):
        s.camera.focus_distance = 4.0
    frames = []
    for renderer, s in ((r, a), (ref, b)):
        renderer.render(s, SIZE)
        s.camera.position = s.camera.position + np.array([0.3, 0.0, 0.0])
        frames.append(renderer.render(s, SIZE)["color"])
    assert np.array_equal(frames[0], frames[1])


def test_a_scene_refuses_pass_options_that_are_no_dict_when_they_are_set():
    s = scene()
    with pytest.raises(ParameterError, match=r"scene postfx_options must be a dict \{pass name: \{option: value\}\}"):
        s.postfx_options = "bloom"
    assert s.postfx_options == {}


@pytest.mark.parametrize("bad,match", [
    ({"blom": {}}, r"unknown pass\(es\) 'blom'.*exposure, dof, motion_blur, bloom, tonemap"),
    ({"bloom": {"thresh": 1.0}}, r"scene.postfx_options\['bloom'\]: no option 'thresh'; the options are enabled"),
    ({"bloom": {"threshold": -1.0}}, r"scene.postfx_options\['bloom'\]: bloom threshold must be in \[0, 1000\]"),
    ({"tonemap": 3}, r"scene.postfx_options\['tonemap'\] must be a dict of options, got int"),
])
def test_bad_scene_pass_options_are_refused_by_name(gpu, bad, match):
    r = create_renderer("lightprepass", gpu=gpu)
    good = r.render(scene(), SIZE)["color"]
    s = scene()
    s.postfx_options = bad
    with pytest.raises(ParameterError, match=match):
        r.render(s, SIZE)
    assert np.array_equal(r.render(scene(), SIZE)["color"], good)  # the refused frame changed nothing


SCENE = """[render]
size = [96, 64]
ambient = [0.2, 0.2, 0.25]
background = [0.3, 0.4, 0.7]
[camera]
position = [0.0, 1.5, 4.5]
target = [0.0, 0.4, 0.0]
model = "super-35 cine 180° shutter"
focus_distance = 2.5
[[light]]
type = "directional"
direction = [-0.4, -1.0, -0.3]
intensity = 20.0
shadows = true
[[object]]
shape = "plane"
size = [8.0, 8.0]
material = { albedo = [0.5, 0.45, 0.4] }
[[object]]
shape = "sphere"
position = [-0.6, 0.5, 0.0]
material = { albedo = [0.8, 0.3, 0.2], specular = [0.6, 0.6, 0.6], power = 64.0 }
"""


def _file(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(SCENE + text)
    return p


def test_a_scene_files_passes_tables(gpu, tmp_path):
    """[passes.NAME] sets any option of the PostFX, shadow and screen-space passes: the file draws as
    its scene without them drawn by a renderer given those options."""
    sf = load_scene_file(str(_file(tmp_path, """[passes.bloom]
threshold = 0.3
strength = 0.3
[passes.tonemap]
gain = [1.1, 1.0, 0.9]
operator = "reinhard"
[passes.csm]
pcf_radius = 0
depth_bias = 3.0
cascades = 2
[passes.ssao]
enabled = true
radius = 0.4
""")))
    assert sf.scene.postfx_options == {"bloom": {"threshold": 0.3, "strength": 0.3},
                                       "tonemap": {"gain": (1.1, 1.0, 0.9), "operator": "reinhard"}}
    assert sf.scene.lights.shadow_options == {"csm": {"pcf_radius": 0, "depth_bias": 3.0, "cascades": 2}}
    assert sf.scene.ssao_options == {"enabled": True, "radius": 0.4}
    got = create_renderer("lightprepass", gpu=gpu).render(sf.scene, SIZE)["color"]
    plain = load_scene_file(str(_file(tmp_path, "")))
    ref = create_renderer("lightprepass", gpu=gpu)
    ref.update("bloom", threshold=0.3, strength=0.3)
    ref.update("tonemap", gain=(1.1, 1.0, 0.9), operator="reinhard")
    ref.update("csm", pcf_radius=0, depth_bias=3.0, cascades=2)
    ref.update("ssao", enabled=True, radius=0.4)
    assert np.array_equal(got, ref.render(plain.scene, SIZE)["color"])


@pytest.mark.parametrize("text,key,match,line", [
    ("[passes.blom]\nx = 1\n", "passes.blom", "unknown key 'blom' in [passes]", 1),
    ("[passes.bloom]\nthresh = 1.0\n", "passes.bloom.thresh", "allowed keys: enabled, knee, levels", 2),
    ("[passes.bloom]\nstrength = 0.1\nthreshold = -1.0\n", "passes.bloom.threshold", "must be in [0, 1000]", 3),
    ("[passes.tonemap]\ngain = [1.0, 2.0]\n", "passes.tonemap.gain", "three numbers", 2),
    ("[passes.dof]\nmsaa = 4\n", "passes.dof.msaa", "unknown key 'msaa'", 2),
    ("[passes.exposure]\nmin_ev100 = 30.0\n", "passes.exposure.min_ev100", "must not exceed max_ev100", 2),
    ("[passes.bloom]\nlevels = 2.5\n", "passes.bloom.levels", "an integer in [1, 8]", 2),
    ("[passes]\nbloom = 3\n", "passes.bloom", "must be a table", 2),
])
def test_a_scene_files_bad_passes_tables_name_the_key(tmp_path, text, key, match, line):
    with pytest.raises(SceneFileError) as e:
        load_scene_file(str(_file(tmp_path, text)))
    assert e.value.key == key and match in str(e.value)
    assert f"s.toml:{SCENE.count(chr(10)) + line}:" in str(e.value)


def test_an_option_given_by_render_and_passes_is_refused(tmp_path):
    text = SCENE.replace("[render]\n", "[render]\nshadow_pcf = 1\nssao_radius = 0.3\n")
    p = tmp_path / "s.toml"
    p.write_text(text + "[passes.csm]\npcf_radius = 2\n")
    with pytest.raises(SceneFileError, match=r"passes.csm.pcf_radius: is also set by \[render\] shadow_pcf \(line 2\)"):
        load_scene_file(str(p))
    p.write_text(text + "[passes.ssao]\nradius = 0.3\n")
    with pytest.raises(SceneFileError, match=r"passes.ssao.radius: is also set by \[render\] ssao_radius \(line 3\)"):
        load_scene_file(str(p))
    p.write_text(text + "[passes.csm]\ndepth_bias = 2.0\n[passes.ssao]\nfalloff = 0.5\n")  # other options: merged
    sf = load_scene_file(str(p))
    assert sf.scene.lights.shadow_options["csm"] == {"pcf_radius": 1, "depth_bias": 2.0}
    assert sf.scene.ssao_options == {"radius": 0.3, "falloff": 0.5}


def test_a_passes_shadow_distance_inside_the_near_plane_is_refused_at_its_key(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE.replace("focus_distance = 2.5\n", "focus_distance = 2.5\nnear = 0.5\n")
                 + "[passes.csm]\nmax_distance = 0.2\n")
    with pytest.raises(SceneFileError) as e:
        load_scene_file(str(p))
    assert e.value.key == "passes.csm.max_distance" and "beyond the camera's near plane" in str(e.value)


def test_a_refused_scene_option_leaves_the_renderer_as_it_was(gpu):
    """A frame refused for a bad override leaves no trace on the renderer: its option changes and
    its MSAA switch work, and its frames draw as before (found in review: the bad override stayed on
    its pass; every later Renderer.update raised it and still changed the option; set_msaa left the
    passes at mixed sample counts)."""
    r = create_renderer("lightprepass", gpu=gpu)
    with pytest.raises(ParameterError, match="bloom threshold"):
        r.render(scene(bloom={"threshold": -1.0}), SIZE)
    r.update("tonemap", saturation=1.2)
    ref = create_renderer("lightprepass", gpu=gpu)
    ref.update("tonemap", saturation=1.2)
    assert np.array_equal(r.render(scene(), SIZE)["color"], ref.render(scene(), SIZE)["color"])
    with pytest.raises(ParameterError, match="bloom threshold"):
        r.render(scene(bloom={"threshold": -1.0}), SIZE)
    r.set_msaa(4)
    assert {p.options.msaa for p in r.frame.passes if hasattr(p.options, "msaa")} == {4}
    ref.set_msaa(4)
    assert np.array_equal(r.render(scene(), SIZE)["color"], ref.render(scene(), SIZE)["color"])


def test_a_renderer_option_against_the_last_scenes_is_the_renderers(gpu):
    """Renderer.update of an option that no longer goes with the last scene's (max_ev100 under its
    min_ev100) is the renderer's to make: taken, and that scene's next frame is refused naming its
    option, while a scene without it draws (found in review: the update raised the scene's error
    and was applied anyway)."""
    r = create_renderer("lightprepass", gpu=gpu)
    s = scene(exposure={"enabled": True, "min_ev100": 3.0})
    r.render(s, SIZE)
    r.update("exposure", max_ev100=2.0)
    assert r.frame.pass_named("exposure").options.max_ev100 == 2.0
    with pytest.raises(ParameterError, match=r"scene.postfx_options\['exposure'\]: exposure min_ev100 3 must not "
                                             r"exceed max_ev100 2"):
        r.render(s, SIZE)
    r.render(scene(), SIZE)


def test_numpy_values_as_scene_options(gpu):
    """numpy scalars and arrays are options like numbers (found in review: a scalar changed to a 0-d
    array raised a bare ValueError in the cache's comparison, on every later frame)."""
    r = create_renderer("lightprepass", gpu=gpu)
    s = scene(bloom={"strength": np.float64(0.3)})
    r.render(s, SIZE)
    s.postfx_options["bloom"]["strength"] = np.array(0.4)
    got = r.render(s, SIZE)["color"]
    assert np.array_equal(got, create_renderer("lightprepass", gpu=gpu).render(s, SIZE)["color"])
    s.postfx_options["bloom"]["strength"] = [0.4]
    with pytest.raises(ParameterError, match=r"scene.postfx_options\['bloom'\]: bloom strength must be a number"):
        r.render(s, SIZE)
    s.postfx_options = {"tonemap": {"gain": np.array([1.1, 1.0, 0.9])}}
    r.render(s, SIZE)


def test_render_and_passes_keys_are_checked_together(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE.replace("[render]\n", "[render]\nshadow_atlas = 512\n") + "[passes.shadow_atlas]\nmax_tile = 1024\n")
    with pytest.raises(SceneFileError) as e:
        load_scene_file(str(p))
    assert e.value.key == "passes.shadow_atlas.max_tile" and "must not exceed atlas_size (512)" in str(e.value)


def test_a_scene_after_an_update_draws_with_the_updates_targets(gpu):
    """Renderer.update between scenes: the next scene's frame is validated whatever the last one was
    (found in review: a scene whose overrides matched the last scene's from before the update drew
    with the update's targets — KeyError 'bloom.down4' — and every later frame of it failed too)."""
    r = create_renderer("lightprepass", gpu=gpu)
    r.render(scene(bloom={"enabled": True, "strength": 0.3}), SIZE)
    r.update("bloom", levels=3)
    c = scene(bloom={"enabled": True, "strength": 0.3, "levels": 5})
    got = r.render(c, SIZE)["color"]
    ref = create_renderer("lightprepass", gpu=gpu)
    ref.update("bloom", levels=3)
    assert np.array_equal(got, ref.render(c, SIZE)["color"])
    assert np.array_equal(r.render(c, SIZE)["color"], ref.render(c, SIZE)["color"])
