"""`prepass render model.glb` and `shape = "gltf"` in scene files."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from prepass.cli import main
from prepass.errors import SceneFileError


def run(*args):
    return CliRunner().invoke(main, list(args))


def test_render_a_gltf_model_frames_it(tmp_path, shared_assets, gpu):
    out = tmp_path / "box.png"
    r = run("render", str(shared_assets / "gltf" / "BoxTextured.gltf"), "-o", str(out), "--size", "96x64")
    assert r.exit_code == 0, r.output
    img = np.asarray(Image.open(out))
    assert img.shape == (64, 96, 3)
    assert img.std() > 10  # the textured box is in the picture, not just background


def test_broken_gltf_exits_2_without_output(tmp_path):
    bad = tmp_path / "bad.gltf"
    bad.write_text('{"asset": {"version": "2.0"}, "nodes": [{"children": [0]}], "scenes": [{"nodes": [0]}]}')
    out = tmp_path / "x.png"
    r = run("render", str(bad), "-o", str(out))
    assert r.exit_code == 2, r.output
    assert "/nodes/0" in r.output and not out.exists()
    r = run("render", str(tmp_path / "missing.glb"), "-o", str(out))
    assert r.exit_code == 2 and "does not exist" in r.output


def test_scene_file_gltf_object(tmp_path, shared_assets):
    shutil.copy(shared_assets / "gltf" / "Box.gltf", tmp_path / "Box.gltf")
    text = '[[object]]\nshape = "gltf"\npath = "Box.gltf"\nposition = [2, 0, 0]\nscale = 2\n'
    path = tmp_path / "s.toml"
    path.write_text(text)
    from prepass.assets.scenefile import load_scene_file

    sf = load_scene_file(path)
    assert sf.scene.object_count == 1
    lo, hi = sf.scene.meshes[0].aabb
    w = sf.scene.world[0]
    corners = (w[:3, :3] @ np.array([lo, hi]).T).T + w[:3, 3]
    assert np.allclose(np.sort(corners[:, 0]), [1.0, 3.0])  # the unit box, ×2, centred at x = 2


@pytest.mark.parametrize("text, key, line", [
    ('[[object]]\nshape = "gltf"\n', "object[0].path", 1),
    ('[[object]]\nshape = "gltf"\npath = "nope.glb"\n', "object[0].path", 3),
    ('[[object]]\nshape = "gltf"\npath = "x.obj"\n', "object[0].path", 3),
    ('[[object]]\nshape = "gltf"\npath = "Box.gltf"\n[object.material]\npower = 3\n', "object[0].material", 4),
])
def test_scene_file_gltf_errors(tmp_path, text, key, line):
    (tmp_path / "Box.gltf").write_text("{}")
    p = tmp_path / "s.toml"
    p.write_text(text)
    from prepass.assets.scenefile import load_scene_file

    with pytest.raises(SceneFileError) as e:
        load_scene_file(p)
    assert key in str(e.value) and f":{line}:" in str(e.value), str(e.value)


def test_a_gltf_object_whose_transform_overflows_names_its_object(tmp_path, shared_assets):
    """The model's own transforms times the object's past float32 range: a SceneFileError at the
    object (found in review: a bare ParameterError naming no file, key or line)."""
    doc = json.loads((shared_assets / "gltf" / "Box.gltf").read_text())
    for node in doc["nodes"]:
        node.pop("matrix", None)
    doc["nodes"][-1]["scale"] = [1e30, 1e30, 1e30]  # fits: the file loads
    (tmp_path / "Big.gltf").write_text(json.dumps(doc))
    p = tmp_path / "s.toml"
    p.write_text('[[object]]\nshape = "gltf"\npath = "Big.gltf"\nscale = 1e10\n')
    from prepass.assets.scenefile import load_scene_file

    with pytest.raises(SceneFileError) as e:
        load_scene_file(p)
    assert str(e.value).startswith(f"{p}:4: object[0].scale: ") and "overflows float32" in str(e.value), str(e.value)
