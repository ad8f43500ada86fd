"""Scene files reach blended and masked materials, emission and particle systems: a file renders
exactly as the same scene built through the Python API."""

from __future__ import annotations

import numpy as np

from prepass.assets.scenefile import parse_scene_text
from prepass.geometry import box, plane
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene

TEXT = """
[render]
size = [96, 64]
ambient = [0.2, 0.2, 0.2]

[camera]
position = [0, 3, 4]
target = [0, 0, 0]

[[light]]
type = "directional"
direction = [0.2, -1, -0.3]
intensity = 3

[[object]]
shape = "plane"
size = [8, 8]

[[object]]
shape = "box"
size = [1, 1, 0.1]
position = [0, 1, 0]
material = { albedo = [0.2, 0.5, 0.9], alpha_mode = "blend", opacity = 0.4, emissive = [0.1, 0, 0] }

[[particles]]
positions = [[0, 0.5, 1], [1, 0.5, 1]]
color = [1, 0.8, 0.2]
size = 6
blend = "alpha"
"""


def test_a_scene_file_renders_as_the_api_scene(gpu):
    sf = parse_scene_text(TEXT)
    s = Scene(ambient=(0.2, 0.2, 0.2))
    s.camera = Camera(position=(0, 3, 4), target=(0, 0, 0))
    s.lights.add_directional((0.2, -1, -0.3), (1, 1, 1), 3.0)
    s.add(plane((8, 8)), Material())
    s.add(box((1, 1, 0.1)), Material(albedo=(0.2, 0.5, 0.9), alpha_mode="blend", opacity=0.4, emissive=(0.1, 0, 0)),
          position=(0, 1, 0))
    s.add_particles(positions=[[0, 0.5, 1], [1, 0.5, 1]], color=(1, 0.8, 0.2), size=6, blend="alpha")
    for name in ("lightprepass", "forward", "deferred"):
        a = create_renderer(name, gpu=gpu).render(sf.scene, sf.size, ("color",))["color"]
        b = create_renderer(name, gpu=gpu).render(s, sf.size, ("color",))["color"]
        assert np.array_equal(a, b), name
    plain = parse_scene_text(TEXT.replace('alpha_mode = "blend", opacity = 0.4, ', "").split("[[particles]]")[0])
    c = create_renderer("lightprepass", gpu=gpu).render(plain.scene, plain.size, ("color",))["color"]
    assert (np.abs(a.astype(int) - c.astype(int)) > 8).any()  # the pane is see-through, the sparks drawn


def test_a_radiance_npy_holds_blended_objects_and_particles(gpu, tmp_path):
    """``-o x.npy`` is the image's linear radiance — blended objects and particles included, before
    the camera's effects — so with no camera effects it is the EXR's exposed image / exposure
    (found in review: the .npy held the opaque frame only, 0.200 at a 25 % pane where 0.225 is
    right, and no particle)."""
    from prepass.api import render_to_file
    from prepass.assets.images import read_exr

    text = """[render]
size = [48, 36]
ambient = [0.5, 0.5, 0.5]
background = [0.2, 0.2, 0.2]
[camera]
position = [0, 4, 0.001]
target = [0, 0, 0]
fov_deg = 30
[[object]]
shape = "plane"
size = [4, 4]
[object.material]
albedo = [0.6, 0.6, 0.6]
specular = [0, 0, 0]
alpha_mode = "blend"
opacity = 0.25
[[particles]]
positions = [[1.0, 0, 0.0]]
size = 6
color = [1, 0, 0]
"""
    for renderer in ("lightprepass", "forward", "deferred"):
        sf = parse_scene_text(text)
        res = render_to_file(sf.scene, tmp_path / "a.npy", sf.size, renderer)
        render_to_file(sf.scene, tmp_path / "a.exr", sf.size, renderer)
        npy, exr = np.load(tmp_path / "a.npy"), read_exr(tmp_path / "a.exr")
        np.testing.assert_allclose(npy[18, 24], 0.25 * 0.5 * 0.6 + 0.75 * 0.2, rtol=2e-3)
        np.testing.assert_allclose(npy * res.exposure, exr, rtol=2e-3, atol=1e-4)
        assert npy[..., 0].max() > 1.0  # the particle


def test_a_scene_files_camera_look_renders_as_the_apis(gpu):
    """[camera] tonemap, bloom, vignette, grain, saturation and contrast (before, only a
    [camera_model] could set a look): the file's camera is the API's lens-only PhysicalCamera with
    that look, the same image in all three renderers; over a model, the keys given replace the
    model's own; a bad value names its key."""
    import pytest

    from prepass.errors import SceneFileError
    from prepass.scene import PhysicalCamera

    look = 'tonemap = "hable"\nbloom = 0.1\nvignette = 0.6\ngrain = 0.2\nsaturation = 1.4\ncontrast = 1.2\n'
    sf = parse_scene_text(TEXT.split("[[particles]]")[0].replace("[camera]\n", "[camera]\n" + look))
    s = parse_scene_text(TEXT.split("[[particles]]")[0]).scene
    s.camera = PhysicalCamera(position=(0, 3, 4), target=(0, 0, 0), fov_deg=50.0, physical=False, tonemap="hable",
                              bloom=0.1, vignette=0.6, grain=0.2, saturation=1.4, contrast=1.2)
    assert sf.scene.camera.look == s.camera.look and not sf.scene.camera.physical
    for name in ("lightprepass", "forward", "deferred"):
        a = create_renderer(name, gpu=gpu).render(sf.scene, sf.size, ("color",))["color"]
        b = create_renderer(name, gpu=gpu).render(s, sf.size, ("color",))["color"]
        assert np.array_equal(a, b), name
    plain = parse_scene_text(TEXT.split("[[particles]]")[0])
    c = create_renderer("deferred", gpu=gpu).render(plain.scene, plain.size, ("color",))["color"]
    assert np.abs(a.astype(int) - c).max() > 20  # the look is drawn
    # a look-only [camera] with the default look draws as no [camera] (as the schema says)
    same = parse_scene_text(TEXT.split("[[particles]]")[0].replace("[camera]\n", '[camera]\ntonemap = "aces"\n'))
    assert np.array_equal(create_renderer("deferred", gpu=gpu).render(same.scene, same.size, ("color",))["color"], c)
    phone = parse_scene_text('[camera]\nmodel = "phone"\ngrain = 0.3\n').scene.camera.look
    assert phone.grain == 0.3 and phone.tonemap == "reinhard"  # the model's curve, the file's grain
    with pytest.raises(SceneFileError, match=r"camera\.vignette: .*vignette must be in \[0, 1\]"):
        parse_scene_text("[camera]\nvignette = 1.5\n")


def test_a_scene_files_particle_sprite_texture(gpu, tmp_path):
    """[[particles]] texture: an image file beside the scene file (or a texture table) as the sprite,
    drawn as the API's Particles(texture=Texture(image, …)) draws it."""
    from PIL import Image

    from prepass.assets.scenefile import load_scene_file
    from prepass.errors import SceneFileError
    from prepass.scene.materials import Texture

    sprite = np.zeros((8, 8, 4), np.uint8)
    yy, xx = np.mgrid[0:8, 0:8]
    disc = (yy - 3.5) ** 2 + (xx - 3.5) ** 2 < 12
    sprite[disc] = (255, 200, 80, 255)
    Image.fromarray(sprite, "RGBA").save(tmp_path / "spark.png")
    text = TEXT.replace('blend = "alpha"', 'blend = "alpha"\nsize_max = 64\ntexture = { path = "spark.png", '
                                           'mag_filter = "nearest" }').replace("size = 6", "size = 24")
    (tmp_path / "s.toml").write_text(text)
    sf = load_scene_file(str(tmp_path / "s.toml"))
    tex = sf.scene.particles[0].texture
    assert isinstance(tex, Texture) and tex.mag_filter == "nearest"
    api = parse_scene_text(TEXT.replace("size = 6", "size = 24").replace('blend = "alpha"', 'blend = "alpha"\n'
                                                                                            'size_max = 64'))
    api.scene.particles[0].texture = Texture(sprite, mag_filter="nearest")
    solid = create_renderer("lightprepass", gpu=gpu).render(api.scene, sf.size, ("color",))["color"]
    for name in ("lightprepass", "forward", "deferred"):
        a = create_renderer(name, gpu=gpu).render(sf.scene, sf.size, ("color",))["color"]
        b = create_renderer(name, gpu=gpu).render(api.scene, sf.size, ("color",))["color"]
        assert np.array_equal(a, b), name
    plain = create_renderer("lightprepass", gpu=gpu).render(parse_scene_text(TEXT.replace("size = 6", "size = 24"))
                                                            .scene, sf.size, ("color",))["color"]
    assert np.array_equal(solid, a) and (np.abs(a.astype(int) - plain) > 8).any()  # round sprites, not squares
    (tmp_path / "bad.toml").write_text(TEXT.replace('blend = "alpha"', 'blend = "alpha"\ntexture = "nosuch.png"'))
    try:
        load_scene_file(str(tmp_path / "bad.toml"))
    except SceneFileError as e:
        assert e.key == "particles[0].texture" and "does not exist" in str(e)
    else:
        raise AssertionError("a missing sprite file was accepted")


#: TEXT's render settings, light and floor, the camera further back
POINTS = TEXT[:TEXT.index('[[object]]\nshape = "box"')].replace("position = [0, 3, 4]", "position = [0, 3, 6]")


def test_an_objects_positions_place_instances(gpu):
    """[[object]] positions: one object at each point (the same shape, material, rotation and scale),
    drawn as the same objects written one table each and as Scene.add_instances."""
    box_t = 'shape = "box"\nsize = [0.5, 0.3, 0.4]\nrotation_deg = [0, 30, 10]\nscale = [1, 2, 1]\n' \
            'material = { albedo = [0.8, 0.3, 0.2] }\n'
    pts = [(-1.5, 0.3, 0.0), (0.0, 0.3, -1.0), (1.5, 0.3, 0.5)]
    many = parse_scene_text(POINTS + "[[object]]\n" + box_t + f"positions = {[list(p) for p in pts]}\n")
    one_each = parse_scene_text(POINTS + "".join(f"[[object]]\n{box_t}position = {list(p)}\n" for p in pts))
    assert many.scene.object_count == one_each.scene.object_count == 4
    api = Scene(ambient=(0.2, 0.2, 0.2))
    api.camera = Camera(position=(0, 3, 6), target=(0, 0, 0))
    api.lights.add_directional((0.2, -1, -0.3), (1, 1, 1), 3.0)
    api.add(plane((8, 8)), Material())
    from prepass.scene.scene import euler_xyz_quaternion

    api.add_instances(box((0.5, 0.3, 0.4)), material=Material(albedo=(0.8, 0.3, 0.2)), translations=pts,
                      rotations=euler_xyz_quaternion(np.array([0.0, 30.0, 10.0])), scales=(1.0, 2.0, 1.0))
    for name in ("lightprepass", "forward"):
        a = create_renderer(name, gpu=gpu).render(many.scene, (96, 64))["color"]
        assert np.array_equal(a, create_renderer(name, gpu=gpu).render(one_each.scene, (96, 64))["color"]), name
        assert np.array_equal(a, create_renderer(name, gpu=gpu).render(api, (96, 64))["color"]), name
    from prepass.errors import SceneFileError

    for extra, key, message in (
            ("positions = [[0, 0, 0]]\nposition = [1, 0, 0]\n", "object[1].positions", "'position' are exclusive"),
            ("positions = []\n", "object[1].positions", "non-empty list"),
            ("positions = [[0, 0, 0], [1, 2]]\n", "object[1].positions[1]", "must have 3 numbers"),
            ("positions = [[0, 0, 0], [1, true, 2]]\n", "object[1].positions[1]", "contains a boolean true"),
            ("positions = [[0, 0, 0], [1, 'a', 2]]\n", "object[1].positions[1]", 'contains a string "a"'),
            ("positions = [[0, 0, 1e300]]\n", "object[1].positions[0]", "fit a 32-bit float"),
            ("positions = 3\n", "object[1].positions", "non-empty list of [x, y, z] points"),
    ):
        try:
            parse_scene_text(POINTS + "[[object]]\n" + box_t + extra)
        except SceneFileError as e:
            assert e.key == key and message in str(e), (extra, str(e))
        else:
            raise AssertionError(f"accepted {extra!r}")
