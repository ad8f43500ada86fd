"""The camera on the command line: ``prepass cameras``; ``render`` with --camera-model, --aperture,
--shutter, --iso, --focus (bad values: exit 2, a clear message, no file); ``-o out.exr``."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from prepass.cli import main

SUNNY = """\
[render]
size = [32, 24]

[camera]
position = [0, 0, 3]
target = [0, 0, 0]
fov_deg = 30
aperture = 16
shutter = "1/125"
iso = 100

[[light]]
type = "directional"
direction = [0, 0, -1]
intensity = 100000

[[object]]
shape = "plane"
size = [40, 40]
rotation_deg = [90, 0, 0]
[object.material]
albedo = [0.18, 0.18, 0.18]
specular = [0, 0, 0]
"""


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], env={"PREPASS_ADAPTER": None}, catch_exceptions=True)


def test_cameras_lists_the_models_with_their_settings(tmp_path):
    r = invoke("cameras")
    assert r.exit_code == 0, r.output
    for name in ("full-frame 50mm f/1.8", "super-35 cine 180° shutter", "phone", "pinhole"):
        assert name in r.output
    assert "f/1.8" in r.output and "1/48 s" in r.output and "ISO 800" in r.output and "EV100" in r.output
    scene = tmp_path / "s.toml"
    scene.write_text('[camera_model."my cam"]\nbase = "pinhole"\niso = 400\n')
    r = invoke("cameras", scene)
    assert r.exit_code == 0 and "my cam" in r.output and "ISO 400" in r.output
    scene.write_text('[camera_model."my cam"]\niso = 4\n')
    r = invoke("cameras", scene)
    assert r.exit_code == 2 and "iso" in r.output


@pytest.mark.parametrize("flags,match", [
    (["--aperture", "0.2"], "--aperture: camera aperture must be in [0.5, 64]"),
    (["--aperture", "wide"], "--aperture must be a number"),
    (["--shutter", "1/50000"], "1/25000"),
    (["--shutter", "soon"], "seconds"),
    (["--iso", "3"], "--iso: camera iso must be in [10, 204800]"),
    (["--focus", "0"], "--focus: camera focus_distance"),  # the flag the user typed (found in review)
    (["--camera-model", "nikon"], "--camera-model: unknown camera model 'nikon'"),  # (its list names a shutter)
])
def test_bad_camera_flags_exit_2_without_output(tmp_path, flags, match):
    out = tmp_path / "out.png"
    r = invoke("render", "-o", out, "--size", "16x16", *flags)
    assert r.exit_code == 2, r.output
    assert match in r.output
    assert list(tmp_path.iterdir()) == []


@pytest.mark.usefixtures("gpu")
def test_exr_holds_the_exposed_hdr_of_sunny_16(tmp_path):
    from prepass.assets.images import read_exr

    scene = tmp_path / "sunny.toml"
    scene.write_text(SUNNY)
    r = invoke("render", scene, "-o", tmp_path / "out.exr")
    assert r.exit_code == 0, r.output
    img = read_exr(tmp_path / "out.exr")
    assert img.shape == (24, 32, 3) and img.dtype == np.float32
    np.testing.assert_allclose(img, 0.18 * 100000 / np.pi / (1.2 * 16**2 * 125), rtol=1.5e-3)  # ≈ 0.149
    # the flags override the scene: one stop more light from the aperture, one from the ISO
    r = invoke("render", scene, "-o", tmp_path / "brighter.exr", "--aperture", "11.3137", "--iso", "200")
    assert r.exit_code == 0, r.output
    assert read_exr(tmp_path / "brighter.exr").mean() == pytest.approx(4 * img.mean(), rel=2e-3)
    # depth as one Z channel in metres
    r = invoke("render", scene, "-o", tmp_path / "depth.exr", "--output", "depth")
    assert r.exit_code == 0, r.output
    z = read_exr(tmp_path / "depth.exr")
    assert z.shape == (24, 32) and np.allclose(z, 3.0, rtol=1e-5)


@pytest.mark.usefixtures("gpu")
def test_camera_model_flag_on_the_default_scene(tmp_path):
    r = invoke("render", "-o", tmp_path / "a.png", "--size", "48x32", "--camera-model", "super-35 cine 180° shutter",
               "--focus", "12", "--shutter", "1/96")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "a.png").stat().st_size > 0


def test_camera_model_flag_takes_the_scene_files_models(tmp_path):
    """--camera-model looks up the scene file's own [camera_model."…"] tables too (also where its
    [camera] is a plain one), and a file's model of a built-in name replaces the built-in (before:
    'unknown camera model', and the built-in used)."""
    from prepass.api import with_camera
    from prepass.assets.scenefile import load_scene_file

    scene = tmp_path / "s.toml"
    scene.write_text('[camera_model."mine"]\nbase = "phone"\naperture = 4\n\n'
                     '[camera_model."phone"]\naperture = 5.6\nauto_exposure = false\n')
    r = invoke("render", scene, "--camera-model", "mine", "--size", "32x24", "-o", tmp_path / "a.png")
    assert r.exit_code == 0, r.output
    sf = load_scene_file(scene)
    cam = with_camera(sf.scene, "mine", sf.camera_models).camera
    assert cam.aperture == 4.0
    sf = load_scene_file(scene)
    cam = with_camera(sf.scene, "phone", sf.camera_models).camera
    assert cam.aperture == 5.6 and cam.auto_exposure is False


@pytest.mark.parametrize("settings, free", [
    (dict(focus_distance=6.0), "iso"), (dict(iso=400.0), "shutter"), (dict(aperture=2.8), "iso"),
    (dict(iso=400.0, shutter=1 / 60), "aperture"),
])
def test_a_plain_camera_made_physical_keeps_the_scenes_exposure(settings, free):
    """--focus (or one exposure setting) on a scene with a plain camera: the settings not given are
    metered to the scene's ev100 — ISO first, then shutter, then aperture — instead of the sunny-16
    defaults (before: --focus 6 turned the default scene black); given ones are kept."""
    from prepass.api import with_camera
    from prepass.scene import Camera, Scene

    scene = Scene(ev100=4.0)
    scene.camera = Camera()
    cam = with_camera(scene, None, None, **settings).camera
    assert cam.ev100 == pytest.approx(4.0, abs=1e-9)
    for k, v in settings.items():
        if k != "focus_distance":
            assert getattr(cam, k) == pytest.approx(v)
    assert scene.exposure == pytest.approx(1.0 / (1.2 * 2.0 ** 4))
    assert getattr(cam, free) != {"iso": 100.0, "shutter": 1 / 125, "aperture": 16.0}[free]
    # all three given: the user's exposure, not the scene's
    scene.camera = Camera()
    cam = with_camera(scene, None, None, aperture=2.8, shutter=1 / 60, iso=100).camera
    assert cam.ev100 == pytest.approx(np.log2(2.8 ** 2 * 60))


def test_focus_alone_keeps_the_default_scenes_brightness(tmp_path):
    from PIL import Image

    means = []
    for flags in ([], ["--focus", "6"]):
        r = invoke("render", "-o", tmp_path / "a.png", "--size", "48x32", *flags)
        assert r.exit_code == 0, r.output
        means.append(np.asarray(Image.open(tmp_path / "a.png"), np.float64).mean())
    assert means[1] == pytest.approx(means[0], rel=0.05)


def test_with_camera_changes_a_physical_camera_in_place():
    """The viewer's sliders and the CLI flags change a physical camera in place — the same object,
    so motion blur and auto-exposure see the same shot, not a cut — and a bad value changes
    nothing (before: every change replaced the camera)."""
    from prepass.api import with_camera
    from prepass.errors import ParameterError
    from prepass.scene import Scene
    from prepass.scene.camera import PhysicalCamera

    scene = Scene()
    cam = scene.camera = PhysicalCamera(aperture=8, shutter=1 / 60, iso=100)
    with_camera(scene, None, None, aperture=2.8, focus_distance=3.0)
    assert scene.camera is cam and cam.aperture == 2.8 and cam.focus_distance == 3.0
    with_camera(scene, "phone")
    assert scene.camera is cam and cam.model == "phone"
    with pytest.raises(ParameterError):
        with_camera(scene, None, None, aperture=2.0, iso=3)
    assert cam.aperture == 1.8 and cam.model == "phone"  # the phone's, untouched by the failed call


@pytest.mark.parametrize("fov", [172.0, 0.5])
def test_a_wide_or_narrow_plain_camera_made_physical_keeps_its_view(fov):
    """A plain camera may be 0.1–179° wide; made physical (--aperture, --focus) it keeps its field
    of view on a sensor scaled to fit a lens of the 1–2000 mm range (before: refused — "use another
    sensor_mm", which the CLI cannot set)."""
    from prepass.api import with_camera
    from prepass.scene import Camera, Scene

    scene = Scene()
    scene.camera = Camera(fov_deg=fov)
    cam = with_camera(scene, None, None, aperture=2.8).camera
    assert cam.fov_deg == pytest.approx(fov, rel=1e-9)
    assert 1.0 <= cam.focal_length_mm <= 2000.0
    cam.fov_deg = cam.fov_deg  # written back at the lens range's end: no rounding refusal
