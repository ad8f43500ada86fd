"""Scene files (prepass.assets.scenefile): the schema builds the right Scene, and every
mistake is a SceneFileError naming the file, the full key path and the line."""

from __future__ import annotations

import json
import re
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from prepass.assets.scenefile import RENDERERS, SceneFile, _Locator, load_scene_file, parse_scene_text
from prepass.errors import ParameterError, SceneFileError
from prepass.scene import trs_matrix

DATA = Path(__file__).parent / "data"


def _geometry_ready() -> bool:
    try:
        from prepass.geometry import PRESETS, box, plane, supershape, supershape_preset, uv_sphere  # noqa: F401
    except ImportError:
        return False
    return True


needs_geometry = pytest.mark.skipif(not _geometry_ready(), reason="prepass.geometry is not available yet")


def src(text: str) -> str:
    """Dedent; the first line of the literal (after the backslash) is line 1."""
    return textwrap.dedent(text)


# -----------------------------------------------------------------------------
# the full, valid file
# -----------------------------------------------------------------------------
@needs_geometry
def test_full_file_builds_expected_scene():
    sf = load_scene_file(DATA / "full_scene.toml")
    assert isinstance(sf, SceneFile)
    assert sf.path == str(DATA / "full_scene.toml")
    assert sf.size == (640, 360)
    assert sf.renderer == "forward"
    s = sf.scene

    # render
    np.testing.assert_allclose(s.ambient, [0.03, 0.02, 0.01])
    np.testing.assert_allclose(s.background, [0.1, 0.2, 0.3])
    assert s.ev100 == 3.5

    # camera
    cam = s.camera
    np.testing.assert_allclose(cam.position, [0, 3, 9])
    np.testing.assert_allclose(cam.target, [0, 0.5, 0])
    np.testing.assert_allclose(cam.up, [0, 1, 0])
    assert cam.fov_deg == 45 and cam.near == 0.05

    # lights, by type, in file order within each type
    assert s.lights.counts == {"directional": 2, "point": 1, "spot": 2}
    d = s.lights.directional
    np.testing.assert_allclose(d["direction"], [[0, -1, 0], [1, 0, 0]])
    np.testing.assert_allclose(d["color"], [[1.0, 0.9, 0.8], [1, 1, 1]])
    np.testing.assert_allclose(d["intensity"], [3, 1])
    p = s.lights.point
    np.testing.assert_allclose(p["position"], [[2, 1.5, 1]])
    np.testing.assert_allclose(p["intensity"], [40])
    np.testing.assert_allclose(p["range"], [6])
    sp = s.lights.spot
    np.testing.assert_allclose(sp["position"], [[0, 4, 0], [1, 4, 0]])
    np.testing.assert_allclose(sp["direction"], [[0, -1, 0], [0, -1, 0]])  # second: default direction
    np.testing.assert_allclose(sp["intensity"], [100, 1])
    np.testing.assert_allclose(sp["range"], [10, 10])
    np.testing.assert_allclose(sp["cos_inner"], np.cos(np.radians([10, 20])))
    np.testing.assert_allclose(sp["cos_outer"], np.cos(np.radians([25, 30])))

    # objects and mesh sharing: plane, star, star, custom supershape, sphere, sphere, box
    assert s.object_count == 7
    assert s.mesh_ids.tolist() == [0, 1, 1, 2, 3, 3, 4]
    assert len(s.meshes) == 5

    # materials (defaults where not given)
    np.testing.assert_allclose(
        s.albedo, [[0.8] * 3, [0.7, 0.2, 0.2], [0.8] * 3, [0.8] * 3, [0.8] * 3, [0.1, 0.1, 0.9], [0.8] * 3]
    )
    np.testing.assert_allclose(s.specular[3], [0.5, 0.5, 0.5])
    np.testing.assert_allclose(s.specular[0], [0.04] * 3)
    np.testing.assert_allclose(s.power, [32, 64, 32, 128, 32, 32, 32])

    # transforms
    np.testing.assert_allclose(s.world[1], trs_matrix((-2, 1, 0)), atol=1e-12)
    np.testing.assert_allclose(s.world[2], trs_matrix((2, 1, 0), (0, 90, 0), (1, 2, 1)), atol=1e-12)
    np.testing.assert_allclose(s.world[4], trs_matrix((0, 0.5, 3), scale=2), atol=1e-12)

    # shapes have the requested dimensions
    lo, hi = s.meshes[0].aabb  # plane 20 x 10 in XZ
    np.testing.assert_allclose(hi - lo, [20, 0, 10], atol=1e-5)
    lo, hi = s.meshes[4].aabb  # box 1 x 2 x 3, centred
    np.testing.assert_allclose(lo, [-0.5, -1, -1.5], atol=1e-5)
    np.testing.assert_allclose(hi, [0.5, 1, 1.5], atol=1e-5)
    _, r = s.meshes[3].bounding_sphere  # sphere radius 0.5
    assert r == pytest.approx(0.5, abs=1e-3)


def test_defaults_of_an_empty_file():
    sf = parse_scene_text("")
    assert sf.size == (1280, 720) and sf.renderer == "lightprepass" and sf.path == "<string>"
    assert sf.scene.object_count == 0 and len(sf.scene.lights) == 0
    assert RENDERERS == ("lightprepass", "forward", "deferred")


@needs_geometry
def test_identical_definitions_share_a_mesh_and_r2_defaults_to_r1():
    sf = parse_scene_text(src("""\
        [[object]]
        shape = "supershape"
        r1 = [4, 1, 1, 10, 10, 10]
        [[object]]
        shape = "supershape"
        r1 = [4, 1, 1, 10, 10, 10]
        r2 = [4, 1, 1, 10, 10, 10]
        [[object]]
        shape = "box"
        [[object]]
        shape = "box"
        size = [1, 1, 1]
        [[object]]
        shape = "box"
        size = [1, 1, 2]
        """))
    assert sf.scene.mesh_ids.tolist() == [0, 0, 1, 1, 2]


# -----------------------------------------------------------------------------
# bad inputs: (text, key path, line)
# -----------------------------------------------------------------------------
BAD = {
    "metallic on a blinn material": (src("""\
        [[object]]
        shape = "box"
        material = { power = 20, metallic = 0.5 }
        """), "object[0].material.metallic", 3),
    "power on a pbr material": (src("""\
        [[object]]
        shape = "box"
        [object.material]
        model = "pbr"
        power = 100
        """), "object[0].material.power", 5),
    "sensor fit unknown": (src("""\
        [camera]
        focal_length_mm = 35
        sensor_fit = "fill"
        """), "camera.sensor_fit", 3),
    "model sensor fit unknown": (src("""\
        [camera_model."wide"]
        sensor_fit = 1
        """), "camera_model.wide.sensor_fit", 2),
    "msaa 2": (src("""\
        [render]
        msaa = 2
        """), "render.msaa", 2),
    "msaa as a string": (src("""\
        [render]
        msaa = "4"
        """), "render.msaa", 2),
    "msaa with deferred": (src("""\
        [render]
        renderer = "deferred"
        msaa = 4
        """), "render.msaa", 3),
    "unknown top-level key": (src("""\
        # scene

        foo = 1
        [render]
        size = [10, 10]
        """), "foo", 3),
    "unknown key in render after others": (src("""\
        [render]
        size = [10, 10]
        foo = 1
        """), "render.foo", 3),
    "unknown top-level table": (src("""\
        [camera]
        near = 1

        [rendr]
        size = [10, 10]
        """), "rendr", 4),
    "unknown key in render": (src("""\
        [render]
        sizes = [10, 10]
        """), "render.sizes", 2),
    "unknown key in camera": (src("""\
        [camera]
        position = [0, 1, 5]
        fov = 40
        """), "camera.fov", 3),
    "key not valid for the light type": (src("""\
        [[light]]
        type = "point"
        position = [0, 1, 0]

        [[light]]
        type = "directional"
        range = 5
        """), "light[1].range", 7),
    "unknown key in light": (src("""\
        [[light]]
        type = "spot"
        position = [0, 1, 0]
        colour = [1, 1, 1]
        """), "light[0].colour", 4),
    "key not valid for the shape": (src("""\
        [[object]]
        shape = "box"
        radius = 2
        """), "object[0].radius", 3),
    "unknown key in material table": (src("""\
        [[object]]
        shape = "box"

        [[object]]
        shape = "plane"
        [object.material]
        albedo = [0.5, 0.5, 0.5]
        shininess = 3
        """), "object[1].material.shininess", 8),
    "wrong type (string for size)": (src("""\
        [render]
        size = "big"
        """), "render.size", 2),
    "float where an integer is required": (src("""\
        [render]
        size = [1280.0, 720]
        """), "render.size", 2),
    "bool as number": (src("""\
        [[light]]
        type = "directional"
        intensity = true
        """), "light[0].intensity", 3),
    "bool inside a vector": (src("""\
        [camera]
        target = [0, true, 0]
        """), "camera.target", 2),
    "wrong vector length": (src("""\
        [camera]
        position = [0, 1]
        """), "camera.position", 2),
    "size out of range": (src("""\
        [render]
        renderer = "deferred"
        size = [0, 720]
        """), "render.size", 3),
    "ev100 out of range": (src("""\
        [render]
        ev100 = 31
        """), "render.ev100", 2),
    "ev100 not finite": (src("""\
        [render]
        ev100 = nan
        """), "render.ev100", 2),
    "negative ambient": (src("""\
        [render]
        ambient = [0.1, -0.1, 0]
        """), "render.ambient", 2),
    "ambient beyond float32": (src("""\
        [render]
        ambient = [1e39, 0, 0]
        """), "render.ambient", 2),
    "radius beyond float32": (src("""\
        [[object]]
        shape = "sphere"
        radius = 1e300
        """), "object[0].radius", 3),
    "light intensity beyond float32": (src("""\
        [[light]]
        type = "directional"
        direction = [0, -1, 0]
        intensity = 1e39
        """), "light[0].intensity", 4),
    "position beyond float32": (src("""\
        [[object]]
        shape = "box"
        position = [1e300, 0, 0]
        """), "object[0].position", 3),
    "fov out of range": (src("""\
        [camera]
        fov_deg = 180
        """), "camera.fov_deg", 2),
    "fov below the lower end": (src("""\
        [camera]
        fov_deg = 0.09
        """), "camera.fov_deg", 2),
    "near not positive": (src("""\
        [camera]
        near = 0
        """), "camera.near", 2),
    "camera target equals position (Camera's ParameterError)": (src("""\
        [camera]
        position = [1, 2, 3]
        target = [1, 2, 3]
        """), "camera.target", 3),
    "light range out of range": (src("""\
        [[light]]
        type = "directional"
        [[light]]
        type = "directional"
        [[light]]
        type = "point"
        position = [0, 0, 0]
        range = 0
        """), "light[2].range", 8),
    "negative light colour": (src("""\
        [[light]]
        type = "point"
        position = [0, 0, 0]
        color = [1, -1, 1]
        """), "light[0].color", 4),
    "zero light direction": (src("""\
        [[light]]
        type = "directional"
        direction = [0, 0, 0]
        """), "light[0].direction", 3),
    "spot inner >= outer": (src("""\
        [[light]]
        type = "spot"
        position = [0, 3, 0]
        outer_angle_deg = 20
        inner_angle_deg = 20
        """), "light[0].inner_angle_deg", 5),
    "spot outer above 89": (src("""\
        [[light]]
        type = "spot"
        position = [0, 3, 0]
        outer_angle_deg = 90
        """), "light[0].outer_angle_deg", 4),
    "material power out of range": (src("""\
        [[object]]
        shape = "sphere"
        [object.material]
        power = 4096
        """), "object[0].material.power", 4),
    "double_sided not a boolean": (src("""\
        [[object]]
        shape = "sphere"
        [object.material]
        double_sided = 1
        """), "object[0].material.double_sided", 4),
    "albedo above 1 (inline table)": (src("""\
        [[object]]
        shape = "sphere"
        material = { albedo = [1.5, 0, 0] }
        """), "object[0].material.albedo", 3),
    "specular wrong length (dotted key)": (src("""\
        [[object]]
        shape = "sphere"
        material.specular = [0.5, 0.5]
        """), "object[0].material.specular", 3),
    "scale past the scene's limit": (src("""\
        [[object]]
        shape = "box"
        scale = [1, -1e39, 1]
        """), "object[0].scale", 3),
    "box size not positive": (src("""\
        [[object]]
        shape = "box"
        size = [1, 0, 1]
        """), "object[0].size", 3),
    "sphere segments too few": (src("""\
        [[object]]
        shape = "sphere"
        segments = [2, 8]
        """), "object[0].segments", 3),
    "multi-line array: error on the key's first line": (src("""\
        [[object]]
        shape = "supershape"
        r1 = [
            4, 1, 1,
            10, 10,
        ]
        """), "object[0].r1", 3),
    "missing light type": (src("""\
        [[light]]
        type = "directional"

        [[light]]
        color = [1, 1, 1]
        """), "light[1].type", 4),
    "bad light type": (src("""\
        [[light]]
        type = "area"
        """), "light[0].type", 2),
    "missing shape": (src("""\
        [[object]]
        shape = "box"
        [[object]]
        position = [0, 1, 0]
        """), "object[1].shape", 3),
    "missing position of a point light": (src("""\
        [[light]]
        type = "point"
        intensity = 10
        """), "light[0].position", 1),
    "missing r1 of a supershape": (src("""\
        [[object]]
        shape = "supershape"
        segments = [8, 4]
        """), "object[0].r1", 1),
    "bad renderer name": (src("""\
        [render]
        renderer = "raytracer"
        """), "render.renderer", 2),
    "preset exclusive with r1": (src("""\
        [[object]]
        shape = "supershape"
        preset = "star"
        r1 = [4, 1, 1, 1, 1, 1]
        """), "object[0].r1", 4),
    "light must be an array of tables": (src("""\
        light = 3
        """), "light", 1),
    "render must be a table": (src("""\
        render = 3
        """), "render", 1),
    # integers past float range are out of range, not an OverflowError (found in review)
    "huge integer number": (src("""\
        [[light]]
        type = "point"
        intensity = 1""" + "0" * 400 + """
        position = [0, 0, 0]
        """), "light[0].intensity", 3),
    "huge integer in a vector": ("[render]\nambient = [1" + "0" * 400 + ", 0, 0]\n", "render.ambient", 2),
    # an object's position and scale stay inside the scene tree's float32 margin (the frame had
    # refused them, naming no file or key)
    "object position past the world limit": (src("""\
        [[object]]
        shape = "box"
        position = [3.2e38, 0, 0]
        """), "object[0].position", 3),
    "object scale past the world limit": (src("""\
        [[object]]
        shape = "sphere"
        scale = [1, 3.1e38, 1]
        """), "object[0].scale", 3),
}


def check(exc: SceneFileError, path: str, key: str, line: int) -> None:
    assert exc.key == key, str(exc)
    assert exc.line == line, str(exc)
    assert str(exc).startswith(f"{path}:{line}: {key}: "), str(exc)


@pytest.mark.parametrize("text,key,line", list(BAD.values()), ids=list(BAD))
def test_bad_input_names_key_and_line(text, key, line):
    with pytest.raises(SceneFileError) as info:
        parse_scene_text(text, path="bad.toml")
    check(info.value, "bad.toml", key, line)


def test_the_file_takes_the_values_the_api_takes():
    """A scene file refused what the API accepts (found by a parity review): a mirroring or zero
    scale, an emissive past fp16's 65504, an alpha cutoff above 1. The file's object equals the
    API's: the same world matrix and material."""
    from prepass.geometry import box
    from prepass.scene import Material, Scene

    sf = parse_scene_text(src("""\
        [[object]]
        shape = "box"
        scale = [1, -1, 0]
        material.emissive = [1e5, 0, 0]
        material.alpha_mode = "mask"
        material.alpha_cutoff = 1.5
        """))
    api = Scene()
    api.add(box(), Material(emissive=(1e5, 0, 0), alpha_mode="mask", alpha_cutoff=1.5), scale=(1, -1, 0))
    np.testing.assert_array_equal(sf.scene.world, api.world)
    got = sf.scene.texture_sets[-1] if len(sf.scene.texture_sets) > 1 else None
    assert got is not None and (got.emissive, got.alpha_cutoff) == ((1e5, 0.0, 0.0), 1.5)


def test_unknown_key_message_lists_allowed_keys():
    with pytest.raises(SceneFileError) as info:
        parse_scene_text(BAD["unknown key in render"][0])
    msg = str(info.value)
    for k in ("size", "renderer", "ambient", "background", "ev100"):
        assert k in msg
    with pytest.raises(SceneFileError) as info:
        parse_scene_text(BAD["key not valid for the light type"][0])
    assert "directional" in str(info.value) and "direction" in str(info.value)


def test_a_huge_array_is_not_echoed_whole():
    """A 100,000-entry ambient had been echoed back whole: a 300 KB one-line message (found in review)."""
    with pytest.raises(SceneFileError) as info:
        parse_scene_text("[render]\nambient = [" + ", ".join(["0"] * 100000) + "]\n")
    msg = str(info.value)
    assert len(msg) < 300 and "must have 3 numbers, got 100000: [0, 0, 0, 0, 0, 0, 0, 0, … (100000 entries)]" in msg
    for text in ('[render]\nrenderer = "' + "x" * 100000 + '"\n', '[render]\nev100 = "' + "x" * 100000 + '"\n'):
        with pytest.raises(SceneFileError) as info:
            parse_scene_text(text)
        assert len(str(info.value)) < 500 and "… (100000 characters)" in str(info.value)
    for text in ("[render]\n" + "k" * 100000 + " = 1\n", "[" + "t" * 100000 + "]\n"):  # a huge key or table name
        with pytest.raises(SceneFileError) as info:
            parse_scene_text(text)
        assert len(str(info.value)) < 1000 and "… (100000 characters)" in str(info.value)
    # and a key list is never cut (found in review: a first cap at 300 characters had cut the
    # allowed keys of [render], the one a typo meant among them)
    with pytest.raises(SceneFileError) as info:
        parse_scene_text("[render]\nssgi_strenght = 1\n")
    assert str(info.value).endswith("ssgi_steps, ssgi_strength")


def test_sensor_fit_in_camera_and_camera_models():
    """[camera] sensor_fit and [camera_model] sensor_fit reach the camera; a lens given is cropped as
    a real camera by default, a field of view given (or none) is the image's at every aspect."""
    assert parse_scene_text("[camera]\nfocal_length_mm = 35\n").scene.camera.sensor_fit == "crop"
    assert parse_scene_text("[camera]\nfov_deg = 40\naperture = 2.8\n").scene.camera.sensor_fit == "vertical"
    assert parse_scene_text("[camera]\nwhite_balance_k = 5000\n").scene.camera.sensor_fit == "vertical"
    cam = parse_scene_text("[camera]\nfocal_length_mm = 35\nsensor_fit = \"horizontal\"\n").scene.camera
    assert cam.sensor_fit == "horizontal" and cam.frame_mm(2.0) == pytest.approx((36.0, 18.0))
    sf = parse_scene_text('[camera_model."tall"]\nsensor_fit = "vertical"\n[camera]\nmodel = "tall"\n')
    assert sf.camera_models["tall"].sensor_fit == "vertical" and sf.scene.camera.sensor_fit == "vertical"


def test_render_msaa_is_read_and_checked():
    """[render] msaa: 1 (default) or 4, for renderers with MSAA; the deferred one's 4 says why."""
    assert parse_scene_text("").msaa == 1
    assert parse_scene_text("[render]\nmsaa = 4\n").msaa == 4
    assert parse_scene_text("[render]\nrenderer = \"forward\"\nmsaa = 4\n").msaa == 4
    with pytest.raises(SceneFileError, match="deferred renderer has no MSAA"):
        parse_scene_text("[render]\nrenderer = \"deferred\"\nmsaa = 4\n")
    with pytest.raises(SceneFileError, match="must be 1 or 4"):
        parse_scene_text("[render]\nmsaa = 2\n")


def test_bad_renderer_message_lists_renderers():
    with pytest.raises(SceneFileError) as info:
        parse_scene_text(BAD["bad renderer name"][0])
    for name in RENDERERS:
        assert name in str(info.value)


@needs_geometry
def test_bad_preset_name():
    text = src("""\
        [[object]]
        shape = "sphere"

        [[object]]
        shape = "supershape"
        preset = "no_such_preset"
        """)
    with pytest.raises(SceneFileError) as info:
        parse_scene_text(text, path="p.toml")
    check(info.value, "p.toml", "object[1].preset", 6)
    assert "star" in str(info.value)  # lists the available presets


@needs_geometry
def test_geometry_parameter_error_is_attributed():
    text = src("""\
        [[object]]
        shape = "supershape"
        r1 = [4, 1, 1, 1, 1, 1]
        r2 = [4, 0, 1, 1, 1, 1]
        """)
    with pytest.raises(SceneFileError) as info:
        parse_scene_text(text, path="g.toml")
    check(info.value, "g.toml", "object[0].r2", 4)


def test_toml_syntax_error_has_its_line():
    text = src("""\
        [render]
        size = [10, 10]
        renderer = forward
        """)
    with pytest.raises(SceneFileError) as info:
        parse_scene_text(text, path="syn.toml")
    e = info.value
    assert e.line == 3 and str(e).startswith("syn.toml:3: ") and "TOML syntax error" in str(e)


def test_toml_duplicate_key_is_a_syntax_error():
    with pytest.raises(SceneFileError) as info:
        parse_scene_text("[camera]\nnear = 1\nnear = 2\n")
    assert info.value.line == 3


def test_missing_file_and_directory(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(SceneFileError) as info:
        load_scene_file(missing)
    assert str(missing) in str(info.value) and "not found" in str(info.value)
    with pytest.raises(SceneFileError) as info:
        load_scene_file(tmp_path)
    assert "directory" in str(info.value)


def test_input_python_or_the_system_refuses_is_a_scene_file_error(tmp_path):
    """A 5,000-digit integer, arrays nested 1,000 deep, a path the system refuses and a byte-order
    mark (found in review: ValueError, RecursionError, OSError and a TOML error at column 1)."""
    with pytest.raises(SceneFileError, match="too many digits") as info:
        parse_scene_text("[render]\n\n[[light]]\nintensity = 1" + "0" * 5000 + "\n", path="d.toml")
    assert info.value.line == 4
    for deep in ("[[particles]]\npositions = " + "[" * 1000 + "]" * 1000 + "\n",
                 "[[particles]]\npositions = " + "[" * 400 + "]" * 400 + "\n"):
        with pytest.raises(SceneFileError, match="nested too deeply|must have 3 numbers"):
            parse_scene_text(deep, path="deep.toml")
    for name in ("a" * 300 + ".glb", "a\x00b.glb"):
        with pytest.raises(SceneFileError, match="cannot use the path") as info:
            parse_scene_text(f'[[object]]\nshape = "gltf"\npath = {json.dumps(name)}\n', path=str(tmp_path / "s.toml"))
        assert info.value.key == "object[0].path" and info.value.line == 3
    for name in (tmp_path / ("a" * 300 + ".toml"), "a\x00b.toml"):
        with pytest.raises(SceneFileError):
            load_scene_file(name)
    with pytest.raises(ParameterError, match="path must be a str or a path"):
        parse_scene_text("", path=3)
    assert parse_scene_text("\ufeff[render]\nsize = [64, 48]\n").size == (64, 48)


def test_load_from_disk_reports_the_file_path(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[render]\nsize = [640, 480]\n\n[[light]]\ntype = "point"\n', encoding="utf-8")
    with pytest.raises(SceneFileError) as info:
        load_scene_file(str(f))
    check(info.value, str(f), "light[0].position", 4)


def test_invalid_utf8(tmp_path):
    f = tmp_path / "u.toml"
    f.write_bytes(b"[render]\nrenderer = \"\xff\"\n")
    with pytest.raises(SceneFileError) as info:
        load_scene_file(f)
    assert info.value.line == 2


# -----------------------------------------------------------------------------
# the locator on its own
# -----------------------------------------------------------------------------
def test_locator_skips_strings_comments_and_multiline_values():
    text = src('''\
        # key = 1  (a comment, not a key)
        [render]
        renderer = "a = [ not a bracket"
        size = [      # a multi-line array
          [1, 2],
          3,
        ]
        ambient = [0, 0, 0]
        note = """
        fake = 1
        [camera]
        """
        [[object]]
        shape = "box"
        [ object . material ]
        power = 2
        [[object]]
        "quoted.key" = 1
        ''')
    loc = _Locator(text)
    assert loc.line(("render",)) == 2
    assert loc.line(("render", "renderer")) == 3
    assert loc.line(("render", "size")) == 4
    assert loc.line(("render", "ambient")) == 8
    assert loc.line(("render", "note")) == 9
    assert ("render", "fake") not in loc.lines and ("camera",) not in loc.lines
    assert loc.line(("object", 0)) == 13
    assert loc.line(("object", 0, "material")) == 15
    assert loc.line(("object", 0, "material", "power")) == 16
    assert loc.line(("object", 0, "material", "albedo")) == 15  # missing: its table's header
    assert loc.line(("object", 1, "quoted.key")) == 18


@needs_geometry
def test_docstring_example_builds():
    import prepass.assets.scenefile as mod

    doc = mod.__doc__
    example = textwrap.dedent(doc.split("Example::", 1)[1].split('"""', 1)[0])
    sf = parse_scene_text(example)
    assert sf.scene.object_count == 2 and sf.scene.lights.counts == {"directional": 1, "point": 1, "spot": 0}


def test_material_double_sided():
    """``double_sided = true`` in [object.material]: the object's material draws both faces."""
    sf = parse_scene_text(src("""\
        [[object]]
        shape = "plane"
        [object.material]
        double_sided = true
        [[object]]
        shape = "box"
        """))
    one, two = (sf.scene.texture_sets[t] if t else None for t in sf.scene.texset_ids)
    assert one.double_sided and two is None  # the box: texture set 0 (untextured, single-sided)


# -- materials' emission and alpha, particle systems ---------------------------------------------------
_ALPHA_SCENE = """
[[object]]
shape = "box"
material = {{ {material} }}
{extra}
"""


def test_material_emission_and_alpha_keys():
    sf = parse_scene_text(_ALPHA_SCENE.format(
        material='albedo = [0.2, 0.5, 0.9], alpha_mode = "mask", alpha_cutoff = 0.3, opacity = 0.6, '
                 'emissive = [2, 0, 0.5]', extra=""))
    m = sf.scene.texture_sets[sf.scene.texset_ids[0]]
    assert (m.alpha_mode, m.alpha_cutoff, m.opacity, m.emissive) == ("mask", 0.3, 0.6, (2.0, 0.0, 0.5))
    sf = parse_scene_text(_ALPHA_SCENE.format(material='alpha_mode = "blend", opacity = 0.25', extra=""))
    assert sf.scene.alpha_sets("blend")[sf.scene.texset_ids].all()


@pytest.mark.parametrize("material, where", [
    ('alpha_mode = "glass"', "alpha_mode"), ("alpha_mode = 1", "alpha_mode"), ("opacity = 1.5", "opacity"),
    ("alpha_cutoff = -0.1", "alpha_cutoff"), ("emissive = [1, -1, 0]", "emissive"), ("emissive = [1, 2]", "emissive"),
])
def test_bad_material_alpha_keys_name_themselves(material, where):
    with pytest.raises(SceneFileError, match=where):
        parse_scene_text(_ALPHA_SCENE.format(material=material, extra=""))


def test_particle_systems():
    sf = parse_scene_text(_ALPHA_SCENE.format(material="", extra="""
[[particles]]
name = "sparks"
positions = [[0, 1, 0], [1, 2, 3]]
color = [1, 0.5, 0.2]
size = 8
alpha = 0.5
attenuation = [1, 0.1, 0.01]
size_min = 1
size_max = 64
fade_threshold = 2
blend = "alpha"

[[particles]]
positions = [[0, 0, 0]]
"""))
    a, b = sf.scene.particles
    assert a.name == "sparks" and a.positions.shape == (2, 3) and a.blend == "alpha"
    assert (a.color, a.size, a.alpha, a.attenuation) == ((1.0, 0.5, 0.2), 8.0, 0.5, (1.0, 0.1, 0.01))
    assert (a.size_min, a.size_max, a.fade_threshold) == (1.0, 64.0, 2.0)
    assert b.blend == "additive" and b.positions.shape == (1, 3)


@pytest.mark.parametrize("extra, where", [
    ("[[particles]]\nsize = 4", "positions"),
    ("[[particles]]\npositions = []", "positions"),
    ("[[particles]]\npositions = [[0, 0]]", "positions"),
    ("[[particles]]\npositions = [[0, 0, 0]]\nblend = \"add\"", "blend"),
    ("[[particles]]\npositions = [[0, 0, 0]]\nsize = -1", "size"),
    ("[[particles]]\npositions = [[0, 0, 0]]\nattenuation = [0, 0, 0]", "attenuation"),
    ("[[particles]]\npositions = [[0, 0, 0]]\nsizes = 3", "sizes"),
    ("[[particles]]\npositions = [[0, 0, 0]]\nsize_min = 9\nsize_max = 4", "particles"),
])
def test_bad_particles_name_themselves(extra, where):
    with pytest.raises(SceneFileError, match=where):
        parse_scene_text(_ALPHA_SCENE.format(material="", extra=extra))


@pytest.mark.parametrize("path", [None, 123, b"scene.toml"])
def test_load_scene_file_names_a_path_that_is_not_one(path):
    from prepass import load_scene_file
    from prepass.errors import ParameterError

    with pytest.raises(ParameterError, match="scene file path must be a str or a path"):
        load_scene_file(path)


def test_a_particle_systems_build_error_is_placed_at_its_key():
    """size_min above size_max is reported at size_min's line, as other cross-field errors are (found
    in review: at the [[particles]] header)."""
    with pytest.raises(SceneFileError) as e:
        parse_scene_text("[[particles]]\npositions = [[0, 0, 0]]\nsize = 8\nsize_min = 10\nsize_max = 5\n")
    assert (e.value.key, e.value.line) == ("particles[0].size_min", 4)


def test_the_field_of_view_range_is_the_cameras():
    """The scene file refused fov_deg = 0.1, which Camera takes and its message gave as the range."""
    from prepass.scene.camera import FOV_RANGE_DEG

    for fov in FOV_RANGE_DEG:
        assert parse_scene_text(f"[camera]\nfov_deg = {fov}\n").scene.camera.fov_deg == fov


def test_a_camera_looking_along_up_and_a_later_base_say_what_to_do():
    """Both messages named a key without the fix (review): a straight-down camera with the default
    up, and a model whose base is defined further down the file."""
    with pytest.raises(SceneFileError, match=r"camera\.up: camera up \(default \+Y\) must not be parallel.*"
                                             r"up = \[0, 0, -1\]"):
        parse_scene_text("[camera]\nposition = [0, 10, 0]\ntarget = [0, 0, 0]\n")
    with pytest.raises(SceneFileError, match=r"unknown camera model 'b' \(it is defined later in the file"):
        parse_scene_text('[camera_model.a]\nbase = "b"\n[camera_model.b]\niso = 200\n')


def test_a_focus_inside_the_lens_is_named_in_either_key_order():
    """The refusal at assignment had depended on the key order (review): both orders load, and a
    focus inside the focal length of a camera that draws depth of field names camera.focus_distance."""
    for text in ("[camera]\nfocus_distance = 0.04\nfocal_length_mm = 20\n",
                 "[camera]\nfocal_length_mm = 20\nfocus_distance = 0.04\n"):
        assert parse_scene_text(text).scene.camera.focus_distance == 0.04
    with pytest.raises(SceneFileError, match=r"camera\.focus_distance: camera focus_distance 0\.01 m is inside the "
                                             r"focal length 20 mm"):
        parse_scene_text("[camera]\nfocus_distance = 0.01\nfocal_length_mm = 20\naperture = 2.8\n")
    # a lens without the exposure triangle draws no depth of field: its focus is not refused
    assert parse_scene_text("[camera]\nfocus_distance = 0.01\nfocal_length_mm = 20\n").scene.camera.focus_distance == 0.01


@pytest.mark.parametrize("text, hint", [
    ("[object.material]\nalbedo = [1, 0, 0]\n", "[object.material] belongs to the [[object]] section before it: "
                                                 "add one above it"),
    ('[object]\nshape = "box"\n', "write [[object]], with two brackets"),
    ('[light]\ntype = "point"\n', "write [[light]], with two brackets"),
    # an [object] of its own with a sub-table: its brackets are what is wrong (found in review)
    ('[object]\nshape = "box"\n[object.material]\nalbedo = [1, 0, 0]\n', "write [[object]], with two brackets"),
    ('[object]\nshape = "box"\nmaterial = { albedo = [1, 0, 0] }\n', "write [[object]], with two brackets"),
])
def test_a_table_where_an_array_of_tables_belongs_says_how_to_write_it(text, hint):
    """(found in a CLI journey: an [object.material] with no [[object]] above it said only that
    object must be an array of tables)"""
    with pytest.raises(SceneFileError, match=re.escape(hint)) as e:
        parse_scene_text(text)
    assert e.value.line == 1


def test_a_camera_model_that_is_its_own_base_is_named_so():
    with pytest.raises(SceneFileError, match=r"unknown camera model 'a' \(a model cannot be its own base\)"):
        parse_scene_text('[camera_model.a]\nbase = "a"\n')


def test_every_animated_gltf_object_has_its_player(shared_assets, tmp_path):
    """Two animated glTF objects: SceneFile.players holds one player per [[object]] (None for the
    box), ``animations`` is the first; posing the second moves only its own nodes (only the first
    had been reachable, found in a parity review)."""
    model = (shared_assets / "gltf" / "BoxAnimated.gltf").as_posix()
    path = tmp_path / "two.toml"
    path.write_text(src(f"""\
        [[object]]
        shape = "gltf"
        path = "{model}"
        [[object]]
        shape = "box"
        [[object]]
        shape = "gltf"
        path = "{model}"
        position = [5, 0, 0]
        """))
    sf = load_scene_file(path)
    first, box, second = sf.players
    assert box is None and first is sf.animations and second is not None and second is not first
    before = np.array(sf.scene.world)
    second.pose(0, 1.3)
    after = np.array(sf.scene.world)
    moved = np.flatnonzero(np.abs(after - before).max(axis=(1, 2)) > 0)
    assert len(moved) > 0 and (after[moved, 0, 3] > 2.0).all()  # only objects of the second (x ≈ 5)
