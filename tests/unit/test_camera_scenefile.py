"""Scene files with a physical camera and camera models ([camera] keys, [camera_model."name"]):
what they build, and every mistake named with its key and line."""

from __future__ import annotations

import numpy as np
import pytest

from prepass import parse_scene_text
from prepass.errors import SceneFileError
from prepass.scene.camera import Camera, PhysicalCamera

FULL = '''\
[camera_model."night walk"]
base = "phone"
description = "the phone at night"
iso = 3200
shutter = "1/15"
grain = 0.3
tonemap = "hable"

[camera_model.sharp]
base = "night walk"
dof = false
motion_blur = false

[camera]
position = [0, 2, 6]
target = [0, 0.5, 0]
model = "night walk"
aperture = 2.2
focus_distance = 4.5
exposure_compensation = -0.5
white_balance_k = 3200
tint = 0.1
frame_rate = 30
'''


def test_physical_camera_from_a_file():
    sf = parse_scene_text(FULL)
    cam = sf.scene.camera
    assert isinstance(cam, PhysicalCamera) and cam.physical
    assert cam.model == "night walk"
    assert (cam.aperture, cam.iso, cam.focus_distance, cam.white_balance_k, cam.tint, cam.frame_rate) == \
        (2.2, 3200.0, 4.5, 3200.0, 0.1, 30.0)
    assert cam.shutter == pytest.approx(1 / 15) and cam.sensor_mm == (7.6, 5.7) and cam.look.tonemap == "hable"
    assert set(sf.camera_models) == {"night walk", "sharp"}
    ev = np.log2(2.2**2 * 15 * 100 / 3200)
    assert sf.scene.exposure == pytest.approx(1 / (1.2 * 2 ** (ev + 0.5)))
    cam.model = "sharp"  # the file's models switch like the built-ins
    assert not cam.dof and cam.iso == 3200
    cam.model = "pinhole"
    assert cam.aperture == 16


@pytest.mark.parametrize("keys", ["white_balance_k = 6504\ntint = 0", "iso = 100", "exposure_compensation = 0",
                                  "frame_rate = 24", "sensor_mm = [36, 24]", "aperture = 2.8\nshutter = \"1/60\""])
def test_colour_and_exposure_keys_keep_the_documented_field_of_view(keys):
    """A [camera] without fov_deg, focal_length_mm or model keeps the documented 50° whatever other
    keys it has, as the CLI's --iso / --aperture do (found in review: any of these keys reframed
    the shot to the default model's 50 mm lens, 27°); a model or focal length sets the lens."""
    cam = parse_scene_text(f"[camera]\nposition = [0, 2, 6]\n{keys}\n").scene.camera
    assert isinstance(cam, PhysicalCamera) and cam.fov_deg == pytest.approx(50.0)
    assert parse_scene_text("[camera]\nfocal_length_mm = 50\n").scene.camera.fov_deg == pytest.approx(26.99, abs=0.01)
    assert parse_scene_text('[camera]\nmodel = "pinhole"\n').scene.camera.fov_deg == pytest.approx(26.99, abs=0.01)


def test_lens_only_camera_keeps_ev100():
    sf = parse_scene_text('[render]\nev100 = 3\n[camera]\nfocal_length_mm = 85\nsensor_mm = [36, 24]\n')
    cam = sf.scene.camera
    assert isinstance(cam, PhysicalCamera) and not cam.physical
    assert cam.fov_deg == pytest.approx(np.degrees(2 * np.arctan(12 / 85)))
    assert sf.scene.exposure == pytest.approx(1 / (1.2 * 8))
    assert type(parse_scene_text("[camera]\nfov_deg = 40\n").scene.camera) is Camera  # unchanged without lens keys


@pytest.mark.parametrize("text,key,line", [
    ("[camera]\naperture = 0.3\n", "camera.aperture", 2),
    ('[camera]\nposition = [0, 1, 5]\nshutter = "1/30000"\n', "camera.shutter", 3),
    ('[camera]\nshutter = "quick"\n', "camera.shutter", 2),
    ("[camera]\niso = 204801\n", "camera.iso", 2),
    ("[camera]\nfocal_length_mm = 50\nfov_deg = 45\n", "camera.fov_deg", 3),
    ("[render]\nev100 = 2\n[camera]\niso = 400\n", "render.ev100", 2),
    ('[camera]\nmodel = "hasselblad"\n', "camera.model", 2),
    ("[camera]\nsensor_mm = [36]\n", "camera.sensor_mm", 2),
    ("[camera]\nwhite_balance_k = 20000\n", "camera.white_balance_k", 2),
    ("[camera]\nfocus_distance = -1\n", "camera.focus_distance", 2),
    ("[camera]\nauto_exposure = 1\n", "camera.auto_exposure", 2),
    ("[camera]\nzoom = 2\n", "camera.zoom", 2),
    ("[camera]\nnear = 1e-30\n", "camera.near", 2),  # found in review: every light lost, or a black frame
    ('[camera_model.a]\nbase = "b"\n', "camera_model.a.base", 2),
    ('[camera_model.a]\ntonemap = "filmic"\n', "camera_model.a.tonemap", 2),
    ("[camera_model.a]\nvignette = 1.5\n", "camera_model.a.vignette", 2),
    ("[camera_model.a]\naperture = 100\n", "camera_model.a.aperture", 2),
    ("[camera_model.a]\ncolour = 1\n", "camera_model.a.colour", 2),
    ('[camera_model."my cam"]\niso = 1\n', 'camera_model."my cam".iso', 2),
])
def test_bad_camera_values_name_key_and_line(text, key, line):
    with pytest.raises(SceneFileError) as e:
        parse_scene_text(text, path="cam.toml")
    assert e.value.key == key and e.value.line == line, str(e.value)
    assert str(e.value).startswith(f"cam.toml:{line}: {key}: ")
