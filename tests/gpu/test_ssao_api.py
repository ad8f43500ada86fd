"""Ambient occlusion from the outside: scene-file keys, prepass render --ssao / --ssao-radius /
--output ao, and the viewer's setting and view (the maths: test_ssao.py)."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from prepass.assets.scenefile import parse_scene_text
from prepass.errors import ParameterError, SceneFileError

SCENE = """
[render]
size = [96, 64]
ambient = [1.0, 1.0, 1.0]
{keys}

[camera]
position = [0, 1.6, 2.5]
target = [0, 0.2, -1.5]

[[object]]
shape = "plane"
size = [10, 10]

[[object]]
shape = "box"
size = [1, 1, 1]
position = [0, 0.5, -1]
"""


def test_scene_file_keys_become_the_scenes_overrides():
    sf = parse_scene_text(SCENE.format(keys="ssao = true\nssao_radius = 0.8\nssao_falloff = 1\nssao_power = 2\n"
                                            "ssao_slices = 8\nssao_steps = 12"))
    assert sf.scene.ssao_options == {"enabled": True, "radius": 0.8, "falloff": 1.0, "power": 2.0, "slices": 8,
                                     "steps": 12}
    assert parse_scene_text(SCENE.format(keys="")).scene.ssao_options == {}


@pytest.mark.parametrize("keys, where", [
    ("ssao = 1", "ssao"), ("ssao_radius = 0", "ssao_radius"), ("ssao_radius = -2", "ssao_radius"),
    ("ssao_falloff = 2", "ssao_falloff"), ("ssao_power = 9", "ssao_power"), ("ssao_slices = 0", "ssao_slices"),
    ("ssao_steps = 1.5", "ssao_steps"), ("ssao_radius = \"big\"", "ssao_radius"),
])
def test_bad_scene_file_keys_name_themselves(keys, where):
    with pytest.raises(SceneFileError, match=where):
        parse_scene_text(SCENE.format(keys=keys))


def test_a_scene_file_with_ssao_renders_with_it(gpu):
    from prepass.api import render

    on = parse_scene_text(SCENE.format(keys="ssao = true"))
    off = parse_scene_text(SCENE.format(keys=""))
    a = render(on.scene, on.size, outputs=("hdr", "ao"))
    b = render(off.scene, off.size, outputs=("hdr",))
    assert a["ao"].min() < 0.8  # the box's foot on the floor
    assert (a["hdr"] <= b["hdr"] + 1e-3).all() and (a["hdr"] < b["hdr"] - 1e-3).any()


def test_cli_ssao_flags_and_the_ao_view(tmp_path):
    from PIL import Image

    from tests.unit.test_cli import assert_ok, invoke

    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.format(keys=""))
    plain, ao, lit = tmp_path / "plain.png", tmp_path / "ao.png", tmp_path / "lit.png"
    assert_ok(invoke("render", str(scene), "-o", str(plain)))
    assert_ok(invoke("render", str(scene), "--ssao", "-o", str(lit)))
    r = invoke("render", str(scene), "--output", "ao", "-o", str(ao))  # the view turns it on for itself
    assert_ok(r)
    assert ", ao," in r.output
    g = np.asarray(Image.open(ao))
    assert g.shape == (64, 96, 3) and (g[..., 0] == g[..., 1]).all() and g.min() < 200 and g.max() == 255
    p, q = np.asarray(Image.open(plain)).astype(int), np.asarray(Image.open(lit)).astype(int)
    assert (q <= p).all() and (q < p).any()
    npy = tmp_path / "ao.npy"
    assert_ok(invoke("render", str(scene), "--output", "ao", "--ssao-radius", "0.3", "-o", str(npy)))
    a = np.load(npy)
    assert a.shape == (64, 96) and a.dtype == np.float32 and 0 <= a.min() < 1 and a.max() == 1
    for args, msg in ((("--ssao-radius", "-1"), "--ssao-radius"), (("--ssao-radius", "x"), "--ssao-radius"),
                      # contradictory flags (found in review: taken without a word)
                      (("--no-ssao", "--ssao-radius", "0.8"), "--ssao-radius sets what --ssao computes, but --no-ssao"),
                      (("--no-ssgi", "--ssgi-resolution", "half"), "--ssgi-resolution sets what --ssgi computes"),
                      # (found in a CLI journey: the AO was drawn anyway)
                      (("--output", "ao", "--no-ssao"), "--output ao draws the screen-space ambient occlusion, "
                                                        "which --no-ssao turns off: drop one"),
                      (("--output", "ao", "--pass", "ssao.enabled=false"), "which --pass ssao.enabled=false turns off")):
        bad = invoke("render", str(scene), *args, "-o", str(tmp_path / "bad.png"))
        assert bad.exit_code == 2 and msg in bad.output
        assert not (tmp_path / "bad.png").exists()


def test_the_api_ao_view_leaves_the_scene_as_it_was(gpu, tmp_path):
    from prepass.api import render_to_file, view_image

    sf = parse_scene_text(SCENE.format(keys="ssao_radius = 0.4"))
    opts = sf.scene.ssao_options
    img, res = view_image(sf.scene, sf.size, view="ao")
    assert img.shape == (64, 96, 4) and img[..., 0].min() < 200
    # the user's own dict, unchanged (found in review: a copy replaced it, so later edits of
    # the dict no longer reached the scene)
    assert sf.scene.ssao_options is opts and opts == {"radius": 0.4}
    with pytest.raises(ParameterError, match="ssao"):
        from prepass.api import render

        render(sf.scene, sf.size, outputs=("ao",))
    render_to_file(sf.scene, tmp_path / "ao.exr", sf.size, view="ao")
    assert (tmp_path / "ao.exr").stat().st_size > 0


def test_frames_with_ssao_and_ssgi_do_not_grow_the_process(gpu):
    """The gather's loop counts are shader defines (SLICES, STEPS): with uniform trip counts in its
    nested loops, llvmpipe kept ~0.9 MB per frame of every fs_gtao draw (measured: 189 → 1000 MB
    over 800 frames). Frames with both passes on, at full and half resolution, now keep the
    resident set: of three windows of 30 frames, one at least grows it by less than 10 MB (the leak:
    ~27 MB in every window; a single late allocation of the process — earlier tests' garbage, an
    allocator arena — had once put one 60-frame window at 15.4 MB in the full suite)."""
    from prepass.assets.default_scene import default_scene
    from prepass.renderers import create_renderer

    def rss_mb():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096 / 2**20

    s = default_scene().scene
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True)
    r.update("ssgi", enabled=True)
    for res in ("full", "half"):  # compile every pipeline first
        r.update("ssao", resolution=res)
        r.update("ssgi", resolution=res)
        for _ in range(3):
            r.render(s, (32, 24))
    growth = []
    for _window in range(3):
        gc.collect()  # (earlier tests' garbage, freed late, had once grown the set past the bound by itself)
        before = rss_mb()
        for i in range(30):
            res = "half" if i % 2 else "full"
            r.update("ssao", resolution=res)
            r.update("ssgi", resolution=res)
            r.render(s, (32, 24))
        gc.collect()
        growth.append(rss_mb() - before)
    print("rss growth MB per 30 frames", growth)
    assert min(growth) < 10.0, growth
