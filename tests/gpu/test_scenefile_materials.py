"""Scene files reach PBR materials and textures (glTF's five slots, from image files, with their
samplers): a file renders exactly as the same scene built through the Python API, and a bad
texture is an error naming the key."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from prepass.assets.scenefile import load_scene_file, parse_scene_text
from prepass.errors import SceneFileError
from prepass.geometry import box, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene
from prepass.scene.materials import Texture


def _images(tmp_path):
    """Five small images, written as PNG (and the base colour also as JPEG: decoded as Pillow does)."""
    rng = np.random.default_rng(3)
    base = rng.integers(0, 256, (16, 16, 4), np.uint8)
    base[..., 3] = 255
    n = rng.normal(size=(16, 16, 3)) * [0.3, 0.3, 1.0] + [0, 0, 2.0]
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    normal = np.concatenate([np.round((n * 0.5 + 0.5) * 255).astype(np.uint8), np.full((16, 16, 1), 255, np.uint8)],
                            axis=-1)
    mr = rng.integers(0, 256, (8, 8, 3), np.uint8)
    occ = rng.integers(128, 256, (8, 8), np.uint8)
    emis = np.zeros((8, 8, 3), np.uint8)
    emis[2:5, 2:5] = (255, 120, 10)
    files = {"base.png": base, "normal.png": normal, "mr.png": mr, "occ.png": occ, "emis.png": emis}
    for name, img in files.items():
        Image.fromarray(img).save(tmp_path / name)
    return files


TEXT = """
[render]
size = [96, 64]
ambient = [0.3, 0.3, 0.3]

[camera]
position = [0, 1.5, 3.5]
target = [0, 0, 0]

[[light]]
type = "directional"
direction = [0.3, -1, -0.5]
intensity = 3

[[light]]
type = "point"
position = [1, 1.5, 1.5]
intensity = 20
range = 6

[[object]]
shape = "sphere"
position = [-0.7, 0, 0]
radius = 0.6
[object.material]
model = "pbr"
albedo = [0.9, 0.8, 0.7]
metallic = 0.6
roughness = 0.4
base_color_texture = "base.png"
metallic_roughness_texture = "mr.png"
normal_texture = "normal.png"
normal_scale = 0.8
occlusion_texture = "occ.png"
occlusion_strength = 0.7
emissive = [0.5, 0.5, 0.5]
emissive_texture = "emis.png"

[[object]]
shape = "box"
position = [0.8, 0, 0]
size = [0.9, 0.9, 0.9]
rotation_deg = [20, 30, 0]
material = { power = 64, specular = [0.3, 0.3, 0.3], base_color_texture = { path = "base.png", wrap_u = "clamp-to-edge", mag_filter = "nearest", mipmaps = false } }

[[object]]
shape = "box"
position = [0, -0.8, 0]
size = [3, 0.2, 3]
material.base_color_texture = { path = "base.png", wrap_u = "repeat" }
"""


def test_a_scene_files_textured_materials_render_as_the_api_scene(gpu, tmp_path):
    files = _images(tmp_path)
    (tmp_path / "scene.toml").write_text(TEXT)
    sf = load_scene_file(tmp_path / "scene.toml")

    def tex(name, **kw):
        return Texture(np.asarray(Image.open(tmp_path / name).convert("RGBA")), **kw)
    assert np.array_equal(tex("base.png").image[..., :3], files["base.png"][..., :3])

    s = Scene(ambient=(0.3, 0.3, 0.3))
    s.camera = Camera(position=(0, 1.5, 3.5), target=(0, 0, 0))
    s.lights.add_directional((0.3, -1, -0.5), (1, 1, 1), 3.0)
    s.lights.add_points([(1, 1.5, 1.5)], (1, 1, 1), 20.0, 6.0)
    base = tex("base.png")
    s.add(uv_sphere(0.6, (32, 16)), Material(
        model="pbr", albedo=(0.9, 0.8, 0.7), metallic=0.6, roughness=0.4, base_color_texture=base,
        metallic_roughness_texture=tex("mr.png"), normal_texture=tex("normal.png"), normal_scale=0.8,
        occlusion_texture=tex("occ.png"), occlusion_strength=0.7, emissive=(0.5, 0.5, 0.5),
        emissive_texture=tex("emis.png")), position=(-0.7, 0, 0))
    s.add(box((0.9, 0.9, 0.9)), Material(power=64, specular=(0.3, 0.3, 0.3), base_color_texture=tex(
        "base.png", wrap_u="clamp-to-edge", mag_filter="nearest", mipmaps=False)), position=(0.8, 0, 0),
        rotation_deg=(20, 30, 0))
    s.add(box((3, 0.2, 3)), Material(base_color_texture=base), position=(0, -0.8, 0))
    for name in ("lightprepass", "forward", "deferred"):
        a = create_renderer(name, gpu=gpu).render(sf.scene, sf.size, ("hdr",))["hdr"]
        b = create_renderer(name, gpu=gpu).render(s, sf.size, ("hdr",))["hdr"]
        assert np.array_equal(a, b), name
    # the textures are drawn: without them the picture differs; one file and sampler is one texture
    plain = parse_scene_text("\n".join(line for line in TEXT.splitlines() if "texture" not in line
                                       or line.startswith("material =")).replace(
        'material = { power = 64, specular = [0.3, 0.3, 0.3], base_color_texture = { path = "base.png", '
        'wrap_u = "clamp-to-edge", mag_filter = "nearest", mipmaps = false } }', "material = { power = 64 }"))
    c = create_renderer("lightprepass", gpu=gpu).render(plain.scene, sf.size, ("hdr",))["hdr"]
    assert np.abs(a - c).max() > 0.05
    refs = [m.base_color_texture.texture for m in sf.scene.texture_sets if m is not None and m.base_color_texture]
    # base.png with the default sampler (written out or not: one texture), and with its own
    assert len({id(t) for t in refs}) == 2


@pytest.mark.parametrize("material, key, words", [
    ('base_color_texture = "nope.png"', "object[0].material.base_color_texture", "does not exist"),
    ('base_color_texture = "bad.png"', "object[0].material.base_color_texture", "cannot decode the image"),
    ('base_color_texture = "scene.toml"', "object[0].material.base_color_texture", "PNG, JPEG or WebP"),
    ('normal_texture = { path = "ok.png", wrap_u = "clamp" }', "object[0].material.normal_texture.wrap_u",
     "wrap_u must be one of repeat, mirror-repeat, clamp-to-edge, got 'clamp'"),
    ('normal_texture = { path = "ok.png", min_filter = "cubic" }', "object[0].material.normal_texture.min_filter",
     "min_filter must be one of linear, nearest, got 'cubic'"),
    ('normal_texture = { path = "ok.png", mipmaps = 1 }', "object[0].material.normal_texture.mipmaps",
     "true or false"),
    ('normal_texture = { file = "ok.png" }', "object[0].material.normal_texture.file", "unknown key"),
    ('occlusion_texture = 3', "object[0].material.occlusion_texture", "file name string"),
    ('model = "phong"', "object[0].material.model", "material model"),
    ('model = "pbr"\nroughness = 2', "object[0].material.roughness", "[0, 1]"),
    ('roughness = 0.2', "object[0].material.roughness", 'read only by model = "pbr" materials'),
    ('metallic_roughness_texture = "ok.png"', "object[0].material.metallic_roughness_texture",
     'read only by model = "pbr" materials'),
    ('power = 0.5', "object[0].material.power", "[1, 2048]"),
    ('base_color_texture = "dir.png"', "object[0].material.base_color_texture", "is a folder"),
    ('base_color_texture = "huge.png"', "object[0].material.base_color_texture",
     "exceeds the limit of 67108864 pixels (e.g. 8192x8192): downscale it"),
])
def test_a_bad_texture_or_material_key_names_its_key(tmp_path, material, key, words):
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
    # a PNG whose header claims 9000×9000 pixels: refused from the header, before any decoding
    import struct
    import zlib

    ihdr = struct.pack(">IIBBBBB", 9000, 9000, 8, 2, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    (tmp_path / "huge.png").write_bytes(b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk
                                        + struct.pack(">I", zlib.crc32(chunk))
                                        + struct.pack(">I", 0) + b"IEND" + struct.pack(">I", zlib.crc32(b"IEND")))
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "ok.png")
    (tmp_path / "dir.png").mkdir()
    path = tmp_path / "scene.toml"
    path.write_text(f'[[object]]\nshape = "box"\n[object.material]\n{material}\n')
    with pytest.raises(SceneFileError) as info:
        load_scene_file(path)
    assert info.value.key == key and words in str(info.value), str(info.value)


def test_file_suffixes_are_matched_without_case(tmp_path):
    """A texture "TEX.PNG" and a model "TRI.GLTF" load: suffixes are matched without case."""
    import base64
    import json

    Image.fromarray(np.full((4, 4, 3), 200, np.uint8)).save(tmp_path / "TEX.PNG", format="PNG")
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    (tmp_path / "TRI.GLTF").write_text(json.dumps({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(pos), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(pos).decode()}],
        "bufferViews": [{"buffer": 0, "byteLength": len(pos)}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0],
                       "max": [1, 1, 0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}], "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}]}))
    path = tmp_path / "scene.toml"
    path.write_text('[[object]]\nshape = "box"\nmaterial.base_color_texture = "TEX.PNG"\n'
                    '[[object]]\nshape = "gltf"\npath = "TRI.GLTF"\n')
    sf = load_scene_file(path)
    assert sf.scene.object_count == 2


def _lit_quad_gltf() -> dict:
    """A 4 m quad in the XZ plane facing +Y, and a node 1 m above it holding a red KHR point light."""
    import base64

    pos = np.array([[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2]], np.float32)
    nrm = np.tile(np.array([0, 1, 0], np.float32), (4, 1))
    idx = np.array([0, 2, 1, 0, 3, 2], np.uint16)
    data = pos.tobytes() + nrm.tobytes() + idx.tobytes()
    return {
        "asset": {"version": "2.0"}, "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "point", "color": [1.0, 0.2, 0.1], "intensity": 6.0, "range": 4.0}]}},
        "buffers": [{"byteLength": len(data), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(data).decode()}],
        "bufferViews": [{"buffer": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 48},
                        {"buffer": 0, "byteOffset": 96, "byteLength": 12}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-2, 0, -2],
                       "max": [2, 0, 2]},
                      {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
                      {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2}]}],
        "nodes": [{"mesh": 0, "children": [1]},
                  {"translation": [0.5, 1.0, 0.0], "extensions": {"KHR_lights_punctual": {"light": 0}}}],
        "scenes": [{"nodes": [0]}]}


def test_a_gltf_objects_lights_come_with_lights_true(gpu, tmp_path):
    """[[object]] shape = "gltf" with lights = true adds the file's KHR_lights_punctual lights where
    its nodes put them under the object's transform, as add_gltf_lights does from Python (the same
    image in all three renderers); without it (the default) they are ignored, as before."""
    import json

    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_scene import add_gltf, add_gltf_lights
    from prepass.scene import trs_matrix

    (tmp_path / "lit.gltf").write_text(json.dumps(_lit_quad_gltf()))
    text = """[render]
size = [96, 64]
ambient = [0.02, 0.02, 0.02]
[camera]
position = [0, 3, 4]
target = [0, 0, 0]
[[object]]
shape = "gltf"
path = "lit.gltf"
position = [0.5, 0, 0]
rotation_deg = [0, 30, 0]
{lights}
"""
    for lights in ("lights = true", ""):
        (tmp_path / "s.toml").write_text(text.format(lights=lights))
        sf = load_scene_file(tmp_path / "s.toml")
        assert len(sf.scene.lights) == (1 if lights else 0)
        s = Scene(ambient=(0.02, 0.02, 0.02))
        s.camera = Camera(position=(0, 3, 4), target=(0, 0, 0))
        added = add_gltf(s, load_gltf(str(tmp_path / "lit.gltf")), trs_matrix((0.5, 0, 0), (0, 30, 0), 1.0))
        if lights:
            add_gltf_lights(s, added["lights"], added["light_nodes"])
        for name in ("lightprepass", "forward", "deferred"):
            a = create_renderer(name, gpu=gpu).render(sf.scene, sf.size, ("hdr",))["hdr"]
            b = create_renderer(name, gpu=gpu).render(s, sf.size, ("hdr",))["hdr"]
            assert np.array_equal(a, b), (name, lights)
        if lights:
            lit = a
    assert lit[..., 0].max() > 5 * max(a[..., 0].max(), 1e-3)  # the red light is there, and only with lights
    with pytest.raises(SceneFileError, match="must be true or false"):
        (tmp_path / "s.toml").write_text(text.format(lights="lights = 1"))
        load_scene_file(tmp_path / "s.toml")
