"""The physical camera (prepass.scene.camera) without a GPU: exposure, ranges and their messages,
the lens (field of view, circle of confusion against the thin-lens formulas), camera models and
switching between them, and the white-balance maths of prepass.passes.postfx.color."""

from __future__ import annotations

import numpy as np
import pytest

from prepass import Scene
from prepass.errors import ParameterError
from prepass.scene.camera import (
    CAMERA_MODELS, Camera, CameraModel, PhysicalCamera, ev100_from_settings, exposure_from_ev100, make_camera_model,
    parse_shutter,
)


def test_ev100_and_the_exposure_of_sunny_16():
    assert ev100_from_settings(1.0, 1.0, 100.0) == 0.0
    assert ev100_from_settings(16.0, 1 / 125, 100.0) == pytest.approx(np.log2(256 * 125))
    assert ev100_from_settings(16.0, 1 / 125, 200.0) == pytest.approx(np.log2(256 * 125) - 1)  # twice the ISO: −1 EV
    cam = PhysicalCamera(aperture=16, shutter="1/125", iso=100)
    assert cam.exposure_scale() == pytest.approx(1 / (1.2 * 2 ** np.log2(32000)))
    # the 18 % card under a 100,000 lux sun: 0.18·E/π cd/m², exposed
    assert 0.18 * 100_000 / np.pi * cam.exposure_scale() == pytest.approx(0.1492, abs=1e-4)
    cam.exposure_compensation = 1.5
    assert cam.exposure_scale() == pytest.approx(exposure_from_ev100(cam.ev100 - 1.5))


def test_scene_exposure_comes_from_the_physical_camera():
    s = Scene(ev100=4.0)
    assert s.exposure == pytest.approx(1 / (1.2 * 16))  # a plain camera: [render] ev100
    s.camera = PhysicalCamera(aperture=2.8, shutter=1 / 60, iso=400)
    assert s.exposure == pytest.approx(exposure_from_ev100(np.log2(2.8**2 * 60 * 100 / 400)))
    s.camera.physical = False  # only a lens: the scene's ev100 again (plus the compensation)
    s.camera.exposure_compensation = -1.0
    assert s.exposure == pytest.approx(exposure_from_ev100(5.0))


@pytest.mark.parametrize("key,value,match", [
    ("aperture", 0.4, r"\[0.5, 64\]"), ("aperture", 65, r"\[0.5, 64\]"), ("aperture", float("nan"), "aperture"),
    ("shutter", 1 / 30000, "1/25000"), ("shutter", 61, "60"), ("shutter", "1/0", "1/125"), ("shutter", "x", "seconds"),
    ("iso", 9, "204800"), ("iso", 204801, "204800"), ("focal_length_mm", 0.5, "focal_length_mm"),
    ("sensor_mm", (36, 0), "sensor_mm"), ("sensor_mm", 36, "sensor_mm"), ("focus_distance", 0.0, "focus_distance"),
    ("white_balance_k", 900, "1000"), ("tint", 1.5, "tint"), ("frame_rate", 0, "frame_rate"),
    ("exposure_compensation", 11, "exposure_compensation"), ("auto_exposure", 1, "true or false"),
    ("adaptation_speed", -1, "adaptation_speed"), ("model", "nikon", "models:"),
])
def test_bad_settings_are_clear_errors(key, value, match):
    with pytest.raises(ParameterError, match=match):
        PhysicalCamera(**{key: value})
    cam = PhysicalCamera()
    before = cam.settings()
    with pytest.raises(ParameterError, match=match):
        setattr(cam, key, value)
    assert cam.settings() == before, "a rejected assignment changes nothing"


def test_shutter_strings():
    assert parse_shutter("1/125") == pytest.approx(0.008)
    assert parse_shutter(" 0.5 ") == 0.5 and parse_shutter(2) == 2.0
    assert PhysicalCamera(shutter="1/48").shutter == pytest.approx(1 / 48)


def test_focal_length_drives_the_field_of_view():
    cam = PhysicalCamera(focal_length_mm=50)  # full frame
    assert cam.fov_deg == pytest.approx(np.degrees(2 * np.arctan(12 / 50)))  # 26.99°
    cam.sensor_mm = (24.89, 18.66)
    assert cam.fov_deg == pytest.approx(np.degrees(2 * np.arctan(9.33 / 50)))
    cam.fov_deg = 60
    assert cam.focal_length_mm == pytest.approx(9.33 / np.tan(np.radians(30)))
    proj = cam.projection_matrix(24.89 / 18.66)  # an image of the sensor's aspect: 60° high
    assert proj[1, 1] == pytest.approx(1 / np.tan(np.radians(30)))
    assert PhysicalCamera(fov_deg=40).fov_deg == pytest.approx(40)
    assert PhysicalCamera(fov_deg=26.99, focal_length_mm=50).focal_length_mm == 50  # agreeing: fine
    with pytest.raises(ParameterError, match="disagrees"):
        PhysicalCamera(fov_deg=40, focal_length_mm=50)


@pytest.mark.parametrize("aspect", [16 / 9, 1.0, 2.39, 9 / 16])
def test_the_sensor_fit_frames_as_a_real_camera(aspect):
    """sensor_fit "crop" (the models' default): the image records the largest rectangle of its
    aspect on the sensor — a 16:9 image of a 36×24 mm sensor its whole width (50 mm: 39.60° wide,
    22.89° high), a 1:1 image its whole height (26.99°) — as a real camera does (found by the
    camera review: the height had always spanned the sensor's, a 16:9 "full frame" seeing a
    42.7 mm wide area); "vertical" and "horizontal" span one side; the projection, the CoC in
    pixels and the field of view agree on the area."""
    cam = PhysicalCamera(model="full-frame 50mm f/1.8")
    assert cam.sensor_fit == "crop"
    wide = aspect > 36 / 24
    w, h = (36.0, 36.0 / aspect) if wide else (24.0 * aspect, 24.0)
    assert cam.frame_mm(aspect) == pytest.approx((w, h))
    fov_y = np.degrees(2 * np.arctan(h / 2 / 50))
    assert cam.fov_y_deg(aspect) == pytest.approx(fov_y)
    proj = cam.projection_matrix(aspect)
    assert proj[1, 1] == pytest.approx(100 / h) and proj[0, 0] == pytest.approx(100 / w)  # 1/tan = 2f/side
    if aspect == 16 / 9:
        assert np.degrees(2 * np.arctan(1 / proj[0, 0])) == pytest.approx(39.5978, abs=1e-4)
    assert cam.coc_px(3.0, 720, aspect=aspect) == pytest.approx(cam.coc_mm(3.0) / h * 720)
    assert cam.coc_px(3.0, 720) == pytest.approx(cam.coc_mm(3.0) / 24 * 720)  # the whole sensor height
    cam.sensor_fit = "vertical"
    assert cam.frame_mm(aspect) == pytest.approx((24.0 * aspect, 24.0)) and cam.fov_y_deg(aspect) == pytest.approx(
        cam.fov_deg)
    cam.sensor_fit = "horizontal"
    assert cam.frame_mm(aspect) == pytest.approx((36.0, 36.0 / aspect))
    with pytest.raises(ParameterError, match="sensor_fit must be one of 'crop', 'vertical', 'horizontal'"):
        cam.sensor_fit = "fill"
    cam.model = "full-frame 50mm f/1.8"  # a model brings its fit
    assert cam.sensor_fit == "crop"


def test_a_field_of_view_given_is_the_images_at_every_aspect():
    """A plain camera made physical, and a physical camera given fov_deg (no lens), keep that
    vertical field of view at every aspect: their fit is "vertical" (a given fit stays)."""
    from prepass.scene import Camera, Scene

    plain = Camera(fov_deg=52.0)
    cam = PhysicalCamera.from_camera(plain, aperture=2.8)
    assert cam.sensor_fit == "vertical"
    for aspect in (16 / 9, 1.0, 3.0):
        np.testing.assert_allclose(cam.projection_matrix(aspect), plain.projection_matrix(aspect), rtol=1e-12)
    assert PhysicalCamera(fov_deg=40).fov_y_deg(2.0) == pytest.approx(40)
    assert PhysicalCamera(fov_deg=40, sensor_fit="crop").fov_y_deg(2.0) < 40
    assert PhysicalCamera.from_camera(plain, sensor_fit="crop").sensor_fit == "crop"
    assert PhysicalCamera.from_camera(plain, model="phone").sensor_fit == "crop"
    # every way a field of view reaches a physical camera (found in the diff review: with_camera's
    # and an assignment's had kept "crop", the image 34.1° high at 16:9 for a given 40°)
    from prepass.api import with_camera

    cam = PhysicalCamera(model="phone")
    cam.fov_deg = 40
    assert cam.sensor_fit == "vertical" and cam.fov_y_deg(16 / 9) == pytest.approx(40)
    s = Scene(camera=PhysicalCamera(model="full-frame 50mm f/1.8"))
    with_camera(s, fov_deg=40)
    assert s.camera.sensor_fit == "vertical" and s.camera.fov_y_deg(16 / 9) == pytest.approx(40)
    with_camera(s, fov_deg=30, sensor_fit="crop")  # a fit given with it wins, whatever the order
    assert s.camera.sensor_fit == "crop" and s.camera.fov_deg == pytest.approx(30)
    assert PhysicalCamera(model="phone", fov_deg=40, sensor_fit="horizontal").sensor_fit == "horizontal"
    given_first = PhysicalCamera.from_camera(PhysicalCamera(), sensor_fit="crop", fov_deg=30)  # either order
    assert given_first.sensor_fit == "crop" and given_first.fov_deg == pytest.approx(30)
    with pytest.raises(ParameterError, match="sensor_fit must be one of"):  # a model's fit is checked too
        CameraModel(name="x", sensor_fit="fill")
    plain_scene = Scene(camera=Camera(fov_deg=50.0))  # a plain camera given a field of view takes it (found
    with_camera(plain_scene, fov_deg=30)              # in review: the plain camera's 50° had overwritten it)
    assert plain_scene.camera.fov_deg == pytest.approx(30) and plain_scene.camera.sensor_fit == "vertical"


def test_circle_of_confusion_is_the_thin_lens_formula():
    cam = PhysicalCamera(focal_length_mm=50, aperture=2, focus_distance=3.0)
    f, n, s = 50.0, 2.0, 3000.0
    d = np.array([0.5, 1.0, 3.0, 10.0, np.inf])
    want = (f / n) * f / (s - f) * (1 - s / (d * 1000))
    np.testing.assert_allclose(cam.coc_mm(d), want, rtol=1e-12)
    assert cam.coc_mm(3.0) == 0 and cam.coc_mm(1.0) < 0 < cam.coc_mm(10.0)  # signed: near negative
    # independently, from similar triangles: the image of d forms at v = fd/(d−f); the sensor sits at
    # v_s = fS/(S−f); the blur disk on the sensor is A·|v − v_s|/v
    v = f * d[:-1] * 1000 / (d[:-1] * 1000 - f)
    vs = f * s / (s - f)
    np.testing.assert_allclose(np.abs(cam.coc_mm(d[:-1])), (f / n) * np.abs(v - vs) / v, rtol=1e-12)
    # pixels through the sensor height, clamped
    assert cam.coc_px(10.0, 720) == pytest.approx(cam.coc_mm(10.0) / 24 * 720)
    assert cam.coc_px(0.2, 720, max_px=16) == -16
    # the hyperfocal distance: focused there, infinity is exactly at the chosen CoC
    c = 0.03
    h = cam.hyperfocal_distance(c)
    cam.focus_distance = h
    assert cam.coc_mm(np.inf) == pytest.approx(c, rel=1e-12)


def test_focus_defaults_to_the_target_distance():
    cam = PhysicalCamera(position=(0, 0, 5), target=(0, 0, 1))
    assert cam.focus_distance == pytest.approx(4.0)
    cam.focus_distance = 2.5
    assert cam.focus_distance == 2.5
    cam.focus_distance = None
    assert cam.focus_distance == pytest.approx(4.0)


def test_camera_models_switch_every_setting_at_once():
    assert {"full-frame 50mm f/1.8", "super-35 cine 180° shutter", "phone", "pinhole"} <= set(CAMERA_MODELS)
    cine = CAMERA_MODELS["super-35 cine 180° shutter"]
    assert cine.shutter * cine.frame_rate == pytest.approx(0.5)  # 180°: half the frame interval
    cam = PhysicalCamera(position=(1, 2, 3), model="full-frame 50mm f/1.8")
    assert (cam.aperture, cam.focal_length_mm, cam.look.bloom) == (1.8, 50.0, 0.04)
    cam.aperture = 4.0  # a later setting overrides the model …
    cam.model = "pinhole"  # … until the next switch
    assert (cam.aperture, cam.dof, cam.motion_blur, cam.look.bloom) == (16.0, False, False, 0.0)
    assert cam.position.tolist() == [1, 2, 3], "the place stays"
    cam.model = "phone"
    assert cam.auto_exposure and cam.sensor_mm == (7.6, 5.7) and cam.look.tonemap == "reinhard"
    with pytest.raises(ParameterError, match="unknown camera model 'leica'"):
        cam.model = "leica"
    assert cam.model == "phone"


def test_defining_camera_models():
    m = make_camera_model("night", base="phone", iso=3200, grain=0.4, description="phone at night")
    assert (m.iso, m.look.grain, m.look.saturation, m.sensor_mm) == (3200.0, 0.4, 1.15, (7.6, 5.7))
    plain = make_camera_model("plain")
    assert plain.look.tonemap == "aces" and plain.aperture == 16.0
    cam = PhysicalCamera(model="night", models={**CAMERA_MODELS, "night": m})
    assert cam.iso == 3200
    with pytest.raises(ParameterError, match="grain"):
        make_camera_model("x", grain=2)
    with pytest.raises(ParameterError, match="unknown base"):
        make_camera_model("x", base="nope")
    with pytest.raises(ParameterError, match="settings"):
        make_camera_model("x", zoom=2)


def test_from_camera_keeps_the_place_and_the_view():
    plain = Camera(position=(0, 5, 13.5), target=(0, 0.4, -1.5), fov_deg=52, near=0.2)
    cam = PhysicalCamera.from_camera(plain, aperture=2.8)
    assert cam.fov_deg == pytest.approx(52) and cam.near == 0.2 and cam.aperture == 2.8
    np.testing.assert_array_equal(cam.view_matrix(), plain.view_matrix())
    cam2 = PhysicalCamera.from_camera(plain, model="phone")
    assert cam2.focal_length_mm == 6.0


def test_white_balance_gains():
    from prepass.passes.postfx.color import (
        RGB_TO_XYZ, illuminant_xyz, planck_uv, white_balance_gain, white_balance_matrix, xyz_to_uv,
    )

    np.testing.assert_allclose(white_balance_gain(6504, 0), 1.0, atol=1e-12)  # neutral
    # Krystek's locus against CIE illuminant A (2856 K: x, y = 0.44757, 0.40745)
    x, y = 0.44757, 0.40745
    a_uv = xyz_to_uv(np.array([x / y, 1.0, (1 - x - y) / y]))
    np.testing.assert_allclose(planck_uv(2856.0), a_uv, atol=3e-4)
    # a camera balanced for K makes that illuminant white and daylight bluer (K < 6504) or warmer
    for k in (2800.0, 4000.0, 9000.0):
        m = white_balance_matrix(k)
        np.testing.assert_allclose(m @ np.linalg.solve(RGB_TO_XYZ, illuminant_xyz(k)), 1.0, atol=1e-9)
        blue_minus_red = (m @ np.ones(3))[2] - (m @ np.ones(3))[0]
        assert (blue_minus_red > 0) == (k < 6504)
    # a positive tint neutralises a greener illuminant: the picture loses green
    assert (white_balance_matrix(6504, 0.5) @ np.ones(3))[1] < 1.0


@pytest.mark.parametrize("name, value", [("fov_deg", -50), ("fov_deg", 200), ("fov_deg", 0), ("fov_deg", "40"),
                                         ("near", 0), ("near", float("nan")), ("position", "x"),
                                         ("target", (1, 2)), ("up", (0, float("inf"), 0))])
def test_camera_fields_are_checked_on_every_assignment(name, value):
    """Between frames too: a plain Camera's fields are checked when assigned, as the physical
    camera's settings are (before: a negative field of view rendered upside down, 0 failed later
    without naming fov_deg); the camera keeps its old value."""
    from prepass.errors import ParameterError
    from prepass.scene import Camera
    from prepass.scene.camera import PhysicalCamera

    for cam in (Camera(), PhysicalCamera()):
        if name == "fov_deg" and isinstance(cam, PhysicalCamera) and isinstance(value, str):
            continue  # (the physical camera's own setter takes numeric strings as numbers)
        before = np.copy(getattr(cam, name))
        with pytest.raises(ParameterError, match=name):
            setattr(cam, name, value)
        assert np.array_equal(np.copy(getattr(cam, name)), before)


@pytest.mark.parametrize("make", [
    lambda: setattr(PhysicalCamera(), "shutter", None),
    lambda: setattr(PhysicalCamera(), "shutter", [1 / 60]),
    lambda: PhysicalCamera(shutter=None),
    lambda: setattr(PhysicalCamera(), "model", ["phone"]),
    lambda: PhysicalCamera(fov_deg="wide"),
    lambda: PhysicalCamera(near="x"),
    lambda: setattr(PhysicalCamera(), "fov_deg", 0.5),  # a 2750 mm lens: beyond the 2000 mm ones
])
def test_bad_physical_camera_values_are_parameter_errors(make):
    """Wrong types and values out of reach are ParameterErrors naming the setting (before:
    TypeErrors, an unhashable-list error, or a field of view silently clipped to 0.688°)."""
    from prepass.errors import ParameterError

    with pytest.raises(ParameterError, match="shutter|model|fov_deg|near"):
        make()


def test_copies_and_assigned_vectors_are_independent():
    """A copy, a camera made from another, and a camera given an array do not share state: moving
    one moves no other (found in review: copy() and from_camera() shared position/target arrays
    and the models dict, and an assigned float64 array stayed the caller's)."""
    a = PhysicalCamera(position=(0, 2, 8), target=(0, 0, 0))
    b = a.copy()
    b.position += [1, 0, 0]
    b.models["mine"] = make_camera_model("mine")
    c = PhysicalCamera.from_camera(a, aperture=4)
    c.target[1] = 5.0
    assert a.position.tolist() == [0, 2, 8] and a.target.tolist() == [0, 0, 0]
    assert "mine" not in a.models
    p = np.array([1.0, 1.0, 1.0])
    d = Camera(position=p, target=(0, 0, 0))
    p[0] = 9.0
    assert d.position.tolist() == [1, 1, 1]


def test_the_near_plane_has_a_floor():
    """A near plane below 1e-9 m is refused (at 1e-30 lightprepass and deferred lost every light, at
    1e-38 the frame was black — reverse-Z depths leave float32); 1e-9 itself works."""
    from prepass.scene.camera import NEAR_MIN

    with pytest.raises(ParameterError, match="near"):
        Camera(near=1e-30)
    assert Camera(near=NEAR_MIN).near == NEAR_MIN


def test_look_settings_and_typos_on_an_existing_physical_camera():
    """Look settings given to a physical camera are applied and range-checked, one at a time too,
    and a name no camera has is refused (found in review: from_camera on a PhysicalCamera — and so
    with_camera — stored grain/tonemap/bloom as dead attributes, accepted grain=7 and `apperture`,
    and ``cam.bloom = 0.5`` left the look's bloom at 0)."""
    from prepass.api import with_camera

    phys = PhysicalCamera(model="full-frame 50mm f/1.8")
    cam = PhysicalCamera.from_camera(phys, grain=0.3, tonemap="hable", bloom=0.2)
    assert (cam.look.grain, cam.look.tonemap, cam.look.bloom, cam.look.vignette) == (0.3, "hable", 0.2, 0.5)
    assert phys.look.grain == 0.0, "the original keeps its look"
    cam.bloom = 0.5
    assert cam.look.bloom == cam.bloom == cam.settings()["bloom"] == 0.5
    for bad in ({"grain": 7.0}, {"apperture": 2.8}):
        with pytest.raises(ParameterError, match="grain|apperture"):
            PhysicalCamera.from_camera(phys, **bad)
    with pytest.raises(ParameterError, match="unknown camera setting 'apperture'"):
        phys.apperture = 2.8
    with pytest.raises(ParameterError, match="unknown camera setting 'fov'"):
        Camera().fov = 30
    s = Scene()
    s.camera = phys
    with_camera(s, grain=0.3, tonemap="reinhard")
    assert s.camera is phys and phys.settings()["grain"] == 0.3 and phys.look.tonemap == "reinhard"


@pytest.mark.parametrize("make", [
    lambda: PhysicalCamera(models={"x": "phone"}, model="x"),
    lambda: PhysicalCamera(models=["phone"]),
    lambda: PhysicalCamera(models=5),
    lambda: make_camera_model("y", base="x", models={"x": 3}),
])
def test_camera_models_argument_is_checked(make):
    """A models argument that is not a {name: CameraModel} dict is a ParameterError naming it (found
    in review: AttributeError, ValueError and TypeError from deep inside)."""
    with pytest.raises(ParameterError, match="camera models"):
        make()


@pytest.mark.parametrize("name", ["ev100", "aperture_diameter_mm", "view_matrix"])
def test_values_a_camera_derives_are_not_settings(name):
    """Assigning a read-only value or a method of a camera is a ParameterError (found in review:
    raw AttributeError, and `view_matrix = 3` replaced the method)."""
    cam = PhysicalCamera()
    with pytest.raises(ParameterError, match=f"camera {name} is not a setting"):
        setattr(cam, name, 3)
    assert callable(cam.view_matrix)


def test_a_choice_given_an_array_is_a_named_error():
    """An array for a string option is refused by name (found in review: numpy's "truth value of an
    array is ambiguous", and a one-element array passed as the string it holds)."""
    import numpy as np

    from prepass import Material
    from prepass.errors import ParameterError
    from prepass.passes.postfx.dof import DepthOfFieldOptions
    from prepass.passes.postfx.tonemap import ToneMapOptions
    from prepass.scene import PhysicalCamera
    from prepass.scene.materials import Texture

    for arr in (np.array(["aces", "hable"]), np.array(["aces"]), np.array([1.0, 2.0])):
        for make in (lambda: PhysicalCamera(tonemap=arr), lambda: ToneMapOptions(operator=arr).validate(),
                     lambda: DepthOfFieldOptions(model=arr).validate(), lambda: Material(model=arr),
                     lambda: Material(alpha_mode=arr), lambda: Texture(np.zeros((2, 2, 4), np.uint8), wrap_u=arr)):
            with pytest.raises(ParameterError, match="tonemap|model|alpha_mode|wrap_u"):
                make()


def test_a_camera_beyond_float32_range_is_refused_by_name():
    """Positions and targets stay inside the scene's float32 margin, and a huge up vector is only
    a direction (found in review: 1e200 was refused as "up parallel to the view", and a view from
    1e308 to −1e308 was accepted with a NaN matrix)."""
    import numpy as np

    from prepass.errors import ParameterError

    for kw in (dict(position=(1e200, 0, 0), target=(0, 0, 0)), dict(position=(0, 0, 1e160)),
               dict(position=(1e308, 0, 0), target=(-1e308, 0, 0)), dict(target=(0, 0, -3.1e38)),
               dict(position=(2.9e38, 2.9e38, 2.9e38))):  # each component inside, the length not
        with pytest.raises(ParameterError, match=r"camera (position|target) must lie within"):
            Camera(**kw)
    c = Camera(position=(1e30, 0, 0), target=(0, 0, 0), up=(0, 1e300, 0))
    assert np.isfinite(c.view_matrix()).all()
    np.testing.assert_allclose(c.view_matrix()[1, :3], (0, 1, 0))


def test_a_focus_inside_the_focal_length_is_refused_whatever_the_order():
    """A thin lens forms no image of a plane nearer than its focal length: focus_distance 0.05 m on
    a 200 mm lens had been taken and clamped to 1.001·f, a CoC of 57 m on a 24 mm sensor (review).
    Refused by the frame's check, once the lens is settled — refused at assignment it had depended
    on the order the settings came in (the next review): every order gives the same camera."""
    cam = PhysicalCamera(focal_length_mm=200, aperture=2.8, focus_distance=0.05)
    with pytest.raises(ParameterError, match=r"focus_distance 0\.05 m is inside the focal length 200 mm.*0\.2 m"):
        cam.check()
    cam.dof = False
    cam.check()  # no depth of field: the focus is never used
    for make in (lambda: PhysicalCamera(focal_length_mm=20, focus_distance=0.04),
                 lambda: PhysicalCamera(focus_distance=0.04, focal_length_mm=20),
                 lambda: PhysicalCamera(fov_deg=90, focus_distance=0.04),
                 lambda: PhysicalCamera.from_camera(Camera(fov_deg=90), focus_distance=0.04),
                 lambda: PhysicalCamera.from_camera(PhysicalCamera(model="phone", focus_distance=0.03),
                                                    model="full-frame 50mm f/1.8", focus_distance=2.0)):
        make().check()
    near = PhysicalCamera(position=(0, 0, 0.03), target=(0, 0, 0), focal_length_mm=50)
    near.check()  # a focus from the target's distance: as near as the lens focuses, not refused
    PhysicalCamera(focal_length_mm=50, focus_distance=0.04, physical=False).check()  # no DoF drawn: not refused
    # with_camera (the CLI's flags, Viewer.set) checks the whole camera before it changes it
    from prepass.api import with_camera

    s = Scene()
    s.camera = PhysicalCamera(focus_distance=0.2)
    with pytest.raises(ParameterError, match=r"focus_distance 0\.2 m is inside the focal length 300 mm"):
        with_camera(s, focal_length_mm=300)
    assert s.camera.focal_length_mm == 50 and s.camera.focus_distance == 0.2


@pytest.mark.parametrize("kelvin, source", [(2700, "blackbody"), (3200, "blackbody"), (5003, "daylight"),
                                            (6504, "daylight"), (7504, "daylight"), (12000, "daylight")])
def test_a_white_balance_neutralises_the_illuminant_it_names(kelvin, source):
    """A camera balanced for K turns a K white to display white: tungsten (a blackbody) at 2700 and
    3200 K, CIE daylight (D50, D65, D75, …) from 4500 K. The blackbody shifted by D65's offset from
    the locus at every temperature had left tungsten 5 % red and 10 % blue (found in review)."""
    from prepass.passes.postfx.color import RGB_TO_XYZ, daylight_uv, planck_uv, uv_to_xyz, white_balance_matrix

    uv = planck_uv(kelvin) if source == "blackbody" else daylight_uv(kelvin)
    white = np.linalg.inv(RGB_TO_XYZ) @ uv_to_xyz(uv)  # the illuminant's white in linear sRGB
    out = white_balance_matrix(kelvin) @ white
    assert np.abs(out / out[1] - 1.0).max() < 2e-3, out / out[1]
    if kelvin == 6504:
        assert np.abs(white_balance_matrix(6504) - np.eye(3)).max() < 1e-12
