"""glTF 2.0 loader (prepass.assets.gltf): the sample models load with the counts and bounds derived
independently from their JSON; every accessor feature decodes like a hand-written reference; bad
input is a GltfError naming the JSON path (fuzzing: test_gltf_fuzz.py)."""

from __future__ import annotations

import base64
import io
import json
import logging
import math
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from prepass.assets.gltf import (
    DEFAULT_MATERIAL,
    GltfLimits,
    load_gltf,
    normal_matrix,
    parse_gltf,
)
from prepass.errors import GltfError, PrepassError

MODELS = ["Box", "BoxTextured", "BoxAnimated", "RiggedSimple", "SimpleSkin", "Fox"]

#: (nodes, meshes, materials, vertices per primitive) -- read off the files by hand; the vertex
#: count of a primitive without NORMAL is 3 x triangles (glTF mandates flat normals: unwelded)
KNOWN = {
    "Box": (2, 1, 1, [24]),
    "BoxTextured": (3, 1, 1, [24]),
    "BoxAnimated": (4, 2, 2, [96, 224]),
    "RiggedSimple": (5, 1, 1, [96]),
    "SimpleSkin": (3, 1, 0, [24]),
    "Fox": (26, 1, 1, [1728]),
}


# ---------------------------------------------------------------------------------------------
# independent reference: JSON -> counts and bounds (own quaternion maths, recursive traversal)
# ---------------------------------------------------------------------------------------------


def _qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def _rotate(q, v):
    """q v q* by Hamilton products (a different route than the loader's matrix formula)."""
    n = math.sqrt(sum(c * c for c in q))
    q = tuple(c / n for c in q)
    conj = (-q[0], -q[1], -q[2], q[3])
    r = _qmul(_qmul(q, (v[0], v[1], v[2], 0.0)), conj)
    return r[:3]


def _ref_local(node) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    t = node.get("translation", [0.0, 0.0, 0.0])
    q = node.get("rotation", [0.0, 0.0, 0.0, 1.0])
    s = node.get("scale", [1.0, 1.0, 1.0])
    m = np.eye(4)
    for k in range(3):
        e = [0.0, 0.0, 0.0]
        e[k] = s[k]
        m[:3, k] = _rotate(q, e)
    m[:3, 3] = t
    return m


def _reference(doc) -> dict:
    nodes = doc.get("nodes", [])
    acc = doc["accessors"]
    verts = []
    for mesh in doc["meshes"]:
        for p in mesh["primitives"]:
            a = p["attributes"]
            if "NORMAL" in a or "indices" not in p:
                verts.append(acc[a["POSITION"]]["count"])
            else:
                verts.append(acc[p["indices"]]["count"] // 3 * 3)
    scene = doc["scenes"][doc.get("scene", 0)]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)

    def visit(i, parent):
        nonlocal lo, hi
        world = parent @ _ref_local(nodes[i])
        if "mesh" in nodes[i]:
            for p in doc["meshes"][nodes[i]["mesh"]]["primitives"]:
                pa = acc[p["attributes"]["POSITION"]]
                for x in (pa["min"][0], pa["max"][0]):
                    for y in (pa["min"][1], pa["max"][1]):
                        for z in (pa["min"][2], pa["max"][2]):
                            w = world @ np.array([x, y, z, 1.0])
                            lo, hi = np.minimum(lo, w[:3]), np.maximum(hi, w[:3])
        for c in nodes[i].get("children", []):
            visit(c, world)

    for r in scene["nodes"]:
        visit(r, np.eye(4))
    return {"nodes": len(nodes), "meshes": len(doc["meshes"]), "materials": len(doc.get("materials", [])),
            "verts": verts, "bounds": (lo, hi), "skinned": bool(doc.get("skins"))}


@pytest.fixture(scope="module")
def models(shared_assets):
    folder = shared_assets / "gltf"
    out = {}
    for name in MODELS:
        path = folder / f"{name}.gltf"
        if not path.is_file():
            pytest.skip(f"{path} is absent")
        out[name] = (json.loads(path.read_text()), load_gltf(path, max_texture_size=256))
    return out


@pytest.mark.parametrize("name", MODELS)
def test_sample_model_counts_and_bounds(models, name):
    doc, asset = models[name]
    ref = _reference(doc)
    counts = (len(asset.nodes), len(asset.meshes), len(asset.materials),
              [p.mesh.vertex_count for m in asset.meshes for p in m])
    assert counts == (ref["nodes"], ref["meshes"], ref["materials"], ref["verts"])
    assert counts == KNOWN[name]
    lo, hi = asset.bounds
    rlo, rhi = ref["bounds"]
    # skinned models: the default pose is the bind pose in these files, so skinning reproduces the
    # mesh node's placement up to float32 weights and inverse bind matrices
    tol = 1e-4 * float(np.abs(np.r_[rlo, rhi]).max()) if ref["skinned"] else 1e-6
    np.testing.assert_allclose(lo, rlo, atol=tol)
    np.testing.assert_allclose(hi, rhi, atol=tol)


@pytest.mark.parametrize("name", MODELS)
def test_sample_model_geometry_is_renderable(models, name):
    _, asset = models[name]
    for mesh in asset.meshes:
        for prim in mesh:
            m = prim.mesh
            m.validate_finite()
            np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)
            np.testing.assert_allclose(np.linalg.norm(m.tangents[:, :3], axis=1), 1.0, atol=1e-5)
            assert set(np.unique(m.tangents[:, 3])) <= {-1.0, 1.0}
            assert m.indices.max() < m.vertex_count
            assert m.indices.dtype == np.uint32


def test_sample_model_details(models):
    doc, box = models["Box"]
    assert box.materials[0].base_color_factor == pytest.approx((0.8, 0.0, 0.0, 1.0))
    assert box.meshes[0][0].material == 0
    assert box.scene_roots == [0] and box.nodes[1].parent == 0

    doc, tex = models["BoxTextured"]
    assert tex.materials[0].base_color_texture == (0, 0)
    t = tex.textures[0]
    assert (t.image, t.mag_filter, t.min_filter, t.mipmap_filter, t.wrap_s, t.wrap_t) == (
        0, "linear", "nearest", "linear", "repeat", "repeat")  # 9729 / 9986 / 10497
    from PIL import Image

    raw = base64.b64decode(doc["images"][0]["uri"].split(",", 1)[1])
    ref = np.array(Image.open(io.BytesIO(raw)).convert("RGBA"))
    np.testing.assert_array_equal(tex.images[0].pixels, ref)
    uv = tex.meshes[0][0].mesh.uvs
    assert uv.min() >= 0.0 and uv.max() <= 6.0

    _, fox = models["Fox"]
    assert fox.images[0].pixels.shape == (256, 256, 4)  # 1024^2 downscaled to max_texture_size
    assert fox.images[0].original_size == (1024, 1024)
    assert any("downscaled" in w for w in fox.warnings)
    assert [len(a.channels) for a in fox.animations] == [len(a["channels"]) for a in models["Fox"][0]["animations"]]
    assert fox.skins[0].joints.shape == (24,) and fox.skins[0].inverse_bind_matrices.shape == (24, 4, 4)
    prim = fox.meshes[0][0]
    assert prim.normals_generated and prim.joints.shape == (1728, 4)
    np.testing.assert_allclose(prim.weights.sum(axis=1), 1.0, atol=1e-5)

    _, anim = models["BoxAnimated"]
    assert len(anim.animations) == 2
    ch = anim.animations[0].channels[0]
    assert ch.path in ("rotation", "translation") and len(ch.times) >= 2


def test_warnings_use_the_prepass_logger(models, shared_assets, caplog):
    with caplog.at_level(logging.WARNING):
        asset = load_gltf(shared_assets / "gltf" / "Fox.gltf", max_texture_size=128)
    names = {r.name for r in caplog.records}
    assert names == {"prepass.gltf"}
    assert len(asset.warnings) >= 1


# ---------------------------------------------------------------------------------------------
# a small builder for synthetic files
# ---------------------------------------------------------------------------------------------

DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}


class Builder:
    def __init__(self):
        self.bin = bytearray()
        self.doc = {"asset": {"version": "2.0"}, "buffers": [], "bufferViews": [], "accessors": []}

    def view(self, raw: bytes, stride=None, target=None) -> int:
        while len(self.bin) % 4:
            self.bin.append(0)
        v = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(raw)}
        if stride:
            v["byteStride"] = stride
        if target:
            v["target"] = target
        self.bin += raw
        self.doc["bufferViews"].append(v)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, values, ctype, type_, *, normalized=False, bounds=False, view=None, offset=0, count=None,
                 vertex=False):
        arr = np.asarray(values)
        if view is None:
            elems = arr.astype(DTYPES[ctype]).reshape(len(arr), -1)
            raw = elems.tobytes()
            size = elems.shape[1] * elems.itemsize
            if vertex and size % 4:  # vertex attributes: each element padded to a 4-byte stride
                stride = size + (-size % 4)
                padded = np.zeros((len(arr), stride), np.uint8)
                padded[:, :size] = np.frombuffer(raw, np.uint8).reshape(len(arr), size)
                view = self.view(padded.tobytes(), stride=stride, target=34962)
            else:
                view = self.view(raw)
        a = {"bufferView": view, "componentType": ctype, "type": type_, "count": count or len(arr)}
        if offset:
            a["byteOffset"] = offset
        if normalized:
            a["normalized"] = True
        if bounds:
            flat = arr.reshape(len(arr), -1)
            a["min"] = flat.min(axis=0).tolist()
            a["max"] = flat.max(axis=0).tolist()
        self.doc["accessors"].append(a)
        return len(self.doc["accessors"]) - 1

    def mesh(self, attributes: dict, indices=None, mode=None, material=None, node=True):
        prim = {"attributes": attributes}
        if indices is not None:
            prim["indices"] = indices
        if mode is not None:
            prim["mode"] = mode
        if material is not None:
            prim["material"] = material
        self.doc.setdefault("meshes", []).append({"primitives": [prim]})
        if node:
            self.doc.setdefault("nodes", []).append({"mesh": len(self.doc["meshes"]) - 1})
            self.doc["scenes"] = [{"nodes": list(range(len(self.doc["nodes"])))}]
        return len(self.doc["meshes"]) - 1

    def finish(self):
        doc = json.loads(json.dumps(self.doc))
        while len(self.bin) % 4:
            self.bin.append(0)
        doc["buffers"] = [{"byteLength": len(self.bin),
                           "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(self.bin)).decode()}]
        return doc

    def glb(self) -> bytes:
        doc = json.loads(json.dumps(self.doc))
        while len(self.bin) % 4:
            self.bin.append(0)
        doc["buffers"] = [{"byteLength": len(self.bin)}]
        js = json.dumps(doc).encode()
        js += b" " * (-len(js) % 4)
        body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(self.bin), 0x004E4942) + self.bin
        return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


TRI = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)


def _load(doc, **kw):
    return parse_gltf(json.dumps(doc).encode(), **kw)


def _triangle(**mesh_kw) -> Builder:
    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
    b.mesh({"POSITION": pos}, **mesh_kw)
    return b


def _err(doc, **kw) -> GltfError:
    with pytest.raises(GltfError) as info:
        _load(doc, **kw) if isinstance(doc, dict) else parse_gltf(doc, **kw)
    assert info.value.json_path in str(info.value)
    return info.value


# ---------------------------------------------------------------------------------------------
# accessors: every component type, normalisation, stride, sparse
# ---------------------------------------------------------------------------------------------


def _dequant(raw, ctype):
    """The glTF normalisation formulas, written out per component type."""
    bits = {5120: 8, 5121: 8, 5122: 16, 5123: 16}[ctype]
    if ctype in (5120, 5122):
        return np.maximum(raw.astype(np.float64) / (2 ** (bits - 1) - 1), -1.0)
    return raw.astype(np.float64) / (2**bits - 1)


@pytest.mark.parametrize("ctype", [5120, 5121, 5122, 5123])
@pytest.mark.parametrize("normalized", [False, True])
def test_quantized_positions_every_integer_type(ctype, normalized):
    info = np.iinfo(DTYPES[ctype])
    raw = np.array([[info.min, 0, info.max], [info.max, info.min, 1], [1, info.max, info.min]],
                   dtype=DTYPES[ctype])
    b = Builder()
    b.doc["extensionsUsed"] = ["KHR_mesh_quantization"]
    b.doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    pos = b.accessor(raw, ctype, "VEC3", normalized=normalized, bounds=True, vertex=True)
    nrm = b.accessor(np.tile([0.0, 0.0, 1.0], (3, 1)), 5126, "VEC3")
    b.mesh({"POSITION": pos, "NORMAL": nrm})
    got = _load(b.finish()).meshes[0][0].mesh.positions
    want = _dequant(raw, ctype) if normalized else raw.astype(np.float64)
    np.testing.assert_allclose(got, want, rtol=1e-6)


@pytest.mark.parametrize("ctype,normalized", [(5126, False), (5121, True), (5123, True)])
def test_texcoords_and_colors(ctype, normalized):
    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
    if ctype == 5126:
        uv = np.array([[0.0, 0.5], [1.0, 0.25], [0.5, 1.0]], np.float32)
        col = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.25], [0.2, 0.4, 0.6]], np.float32)
    else:
        top = np.iinfo(DTYPES[ctype]).max
        uv = np.array([[0, top], [top // 2, 7], [top, 0]])
        col = np.array([[top, 0, 3], [1, top, 0], [0, 5, top]])
    a_uv = b.accessor(uv, ctype, "VEC2", normalized=normalized, vertex=True)
    a_col = b.accessor(col, ctype, "VEC3", normalized=normalized, vertex=True)
    b.mesh({"POSITION": pos, "TEXCOORD_0": a_uv, "TEXCOORD_1": a_uv, "COLOR_0": a_col})
    prim = _load(b.finish()).meshes[0][0]
    want_uv = uv if ctype == 5126 else _dequant(uv, ctype)
    want_col = col if ctype == 5126 else _dequant(col, ctype)
    np.testing.assert_allclose(prim.mesh.uvs, want_uv, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(prim.uv1, want_uv, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(prim.colors[:, :3], want_col, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(prim.colors[:, 3], 1.0)


@pytest.mark.parametrize("ctype", [5121, 5123, 5125])
def test_index_component_types_and_interleaved_stride(ctype):
    b = Builder()
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    inter = np.concatenate([quad, uv], axis=1).astype(np.float32)  # 20-byte stride
    v = b.view(inter.tobytes(), stride=20, target=34962)
    pos = b.accessor(quad, 5126, "VEC3", view=v, bounds=True)
    tex = b.accessor(uv, 5126, "VEC2", view=v, offset=12)
    b.doc["accessors"][tex]["count"] = 4
    idx = b.accessor(np.array([0, 1, 2, 0, 2, 3]), ctype, "SCALAR")
    nrm = b.accessor(np.tile([0.0, 0.0, 1.0], (4, 1)), 5126, "VEC3")
    b.mesh({"POSITION": pos, "TEXCOORD_0": tex, "NORMAL": nrm}, indices=idx)
    m = _load(b.finish()).meshes[0][0].mesh
    np.testing.assert_array_equal(m.positions, quad)
    np.testing.assert_array_equal(m.uvs, uv)
    np.testing.assert_array_equal(m.indices, [0, 1, 2, 0, 2, 3])


def test_sparse_accessor_over_a_buffer_view_and_over_zeros():
    b = Builder()
    base = np.arange(12, dtype=np.float32).reshape(4, 3)
    pos = b.accessor(base, 5126, "VEC3", bounds=True)
    iv = b.view(np.array([1, 3], "<u2").tobytes())
    vv = b.view(np.array([[9, 9, 9], [7, 7, 7]], "<f4").tobytes())
    sparse = {"count": 2, "indices": {"bufferView": iv, "componentType": 5123},
              "values": {"bufferView": vv}}
    b.doc["accessors"][pos]["sparse"] = sparse
    b.doc["accessors"][pos]["max"] = [9, 10, 11]
    zeros = {"componentType": 5126, "type": "VEC3", "count": 4, "sparse": sparse, "min": [0, 0, 0], "max": [9, 9, 9]}
    b.doc["accessors"].append(zeros)
    idx = b.accessor(np.array([0, 1, 2, 1, 2, 3]), 5123, "SCALAR")
    b.mesh({"POSITION": pos}, indices=idx)
    b.mesh({"POSITION": len(b.doc["accessors"]) - 2}, indices=idx)
    asset = _load(b.finish())
    want = base.copy()
    want[1], want[3] = 9, 7
    got = asset.meshes[0][0].mesh
    # no NORMAL: unwelded for flat normals, so compare through the indices
    np.testing.assert_array_equal(got.positions, want[[0, 1, 2, 1, 2, 3]])
    want0 = np.zeros((4, 3))
    want0[1], want0[3] = 9, 7
    np.testing.assert_array_equal(asset.meshes[1][0].mesh.positions, want0[[0, 1, 2, 1, 2, 3]])


def test_matrix_accessor_column_padding():
    # MAT2 of BYTE: each 2-byte column is padded to 4 bytes
    b = Builder()
    raw = bytes([1, 2, 0, 0, 3, 4, 0, 0, 5, 6, 0, 0, 7, 8, 0, 0])
    v = b.view(raw)
    b.doc["accessors"].append({"bufferView": v, "componentType": 5120, "type": "MAT2", "count": 2})
    from prepass.assets.gltf import _Loader
    from prepass.assets.gltf_json import DEFAULT_LIMITS

    loader = _Loader(None, None, DEFAULT_LIMITS, None)
    loader.run(json.dumps(b.finish()).encode(), False)
    np.testing.assert_array_equal(loader.store.raw(0), [[1, 2, 3, 4], [5, 6, 7, 8]])


# ---------------------------------------------------------------------------------------------
# primitives: modes, generated normals/tangents/indices
# ---------------------------------------------------------------------------------------------


def test_non_indexed_gets_indices_and_flat_normals():
    m = _load(_triangle().finish()).meshes[0][0]
    np.testing.assert_array_equal(m.mesh.indices, [0, 1, 2])
    np.testing.assert_allclose(m.mesh.normals, np.tile([0, 0, 1], (3, 1)), atol=1e-12)
    assert m.normals_generated and m.tangents_generated


def test_missing_normals_unweld_an_indexed_mesh():
    b = Builder()
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 1]], np.float32)  # two faces, not coplanar
    pos = b.accessor(quad, 5126, "VEC3", bounds=True)
    idx = b.accessor(np.array([0, 1, 2, 0, 2, 3]), 5123, "SCALAR")
    b.mesh({"POSITION": pos}, indices=idx)
    m = _load(b.finish()).meshes[0][0].mesh
    assert m.vertex_count == 6
    p = m.positions.astype(np.float64)
    for t in m.indices.reshape(-1, 3):
        face = np.cross(p[t[1]] - p[t[0]], p[t[2]] - p[t[0]])
        face /= np.linalg.norm(face)
        np.testing.assert_allclose(m.normals[t], np.tile(face, (3, 1)), atol=1e-6)


def test_tangents_from_file_and_generated():
    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
    nrm = b.accessor(np.tile([0.0, 0.0, 2.0], (3, 1)), 5126, "VEC3")  # non-unit: normalised + warning
    tan = b.accessor(np.array([[0, 1, 0, -1], [0, 1, 0, -1], [0, 1, 0, -0.5]], np.float32), 5126, "VEC4")
    uv = b.accessor(np.array([[0, 0], [1, 0], [0, 1]], np.float32), 5126, "VEC2")
    b.mesh({"POSITION": pos, "NORMAL": nrm, "TANGENT": tan})
    b.mesh({"POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv})
    asset = _load(b.finish())
    given, made = asset.meshes[0][0], asset.meshes[1][0]
    np.testing.assert_allclose(given.mesh.tangents, np.tile([0, 1, 0, -1], (3, 1)))
    np.testing.assert_allclose(given.mesh.normals, np.tile([0, 0, 1], (3, 1)))
    assert not given.tangents_generated and made.tangents_generated
    # +u = +x; v grows up the screen here (+y), so glTF's bitangent (towards decreasing v: −y)
    # is −(N × T): w = −1
    np.testing.assert_allclose(made.mesh.tangents, np.tile([1, 0, 0, -1], (3, 1)), atol=1e-6)
    assert any("NORMAL" in w for w in asset.warnings) and any("TANGENT" in w for w in asset.warnings)


def test_strips_fans_and_skipped_modes():
    b = Builder()
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 2, 0]], np.float32)
    pos = b.accessor(pts, 5126, "VEC3", bounds=True)
    nrm = b.accessor(np.tile([0.0, 0.0, 1.0], (5, 1)), 5126, "VEC3")
    b.mesh({"POSITION": pos, "NORMAL": nrm}, mode=5)
    b.mesh({"POSITION": pos, "NORMAL": nrm}, mode=6)
    b.mesh({"POSITION": pos, "NORMAL": nrm}, mode=0)
    b.mesh({"POSITION": pos, "NORMAL": nrm}, mode=1)
    asset = _load(b.finish())
    strip = asset.meshes[0][0].mesh.indices.reshape(-1, 3)
    np.testing.assert_array_equal(strip, [[0, 1, 2], [1, 3, 2], [2, 3, 4]])  # spec: {i, i+1+i%2, i+2-i%2}
    fan = asset.meshes[1][0].mesh.indices.reshape(-1, 3)
    np.testing.assert_array_equal(fan, [[1, 2, 0], [2, 3, 0], [3, 4, 0]])
    assert len(asset.meshes[2]) == 0 and len(asset.meshes[3]) == 0
    assert sum("not drawn" in w for w in asset.warnings) == 2


def test_degenerate_triangles_are_kept():
    b = Builder()
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    pos = b.accessor(pts, 5126, "VEC3", bounds=True)
    idx = b.accessor(np.array([0, 1, 2, 0, 0, 1]), 5123, "SCALAR")
    b.mesh({"POSITION": pos}, indices=idx)
    m = _load(b.finish()).meshes[0][0].mesh
    assert m.triangle_count == 2
    m.validate_finite()
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-6)


def test_zero_scale_is_legal_and_finite():
    b = _triangle()
    b.doc["nodes"] = [{"children": [1], "scale": [0.0, 1.0, 1.0]}, {"mesh": 0, "scale": [0.0, 0.0, 0.0]}]
    b.doc["scenes"] = [{"nodes": [0]}]
    asset = _load(b.finish())
    w = asset.world_matrices()
    assert np.isfinite(w).all()
    for m in w:
        nm = normal_matrix(m)
        assert np.isfinite(nm).all() and np.abs(nm).max() > 0
    assert np.isfinite(normal_matrix(np.diag([0.0, 1.0, 1.0, 1.0]))).all()
    np.testing.assert_allclose(normal_matrix(np.diag([2.0, 2.0, 2.0, 1.0])), np.eye(3))
    # a mirror keeps normals outward: the inverse-transpose's directions (not the bare cofactor's)
    rng = np.random.default_rng(3)
    for m in (np.diag([-1.0, 1.0, 1.0]), np.diag([-2.0, 0.5, 3.0]), rng.normal(size=(3, 3))):
        want = np.linalg.inv(m).T
        got = normal_matrix(m)
        np.testing.assert_allclose(got / np.abs(got).max(), want / np.abs(want).max(), atol=1e-12)
    lo, hi = asset.bounds
    assert np.isfinite(lo).all() and np.isfinite(hi).all()
    asset.meshes[0][0].mesh.validate_finite()


# ---------------------------------------------------------------------------------------------
# nodes, materials, cameras, lights, textures, images
# ---------------------------------------------------------------------------------------------


def test_hierarchy_trs_and_world_matrices():
    b = _triangle()
    s = math.sqrt(0.5)
    b.doc["nodes"] = [
        {"children": [1], "translation": [1, 2, 3], "rotation": [0, 0, s, s], "scale": [2, 2, 2]},
        {"mesh": 0, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 0, 0, 1]},
    ]
    b.doc["scenes"] = [{"nodes": [0]}]
    asset = _load(b.finish())
    ref0 = _ref_local(b.doc["nodes"][0])
    np.testing.assert_allclose(asset.nodes[0].matrix, ref0, atol=1e-12)
    np.testing.assert_allclose(asset.world_matrices()[1], ref0 @ _ref_local(b.doc["nodes"][1]), atol=1e-12)
    assert asset.nodes[1].parent == 0 and asset.nodes[0].parent == -1
    assert asset.nodes[1].translation is None and asset.nodes[0].rotation is not None


def test_materials_textures_cameras_lights():
    b = _triangle(material=0)
    uv = b.accessor(np.array([[0, 0], [1, 0], [0, 1]], np.float32), 5126, "VEC2")
    b.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = uv
    b.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = uv
    b.doc["extensionsUsed"] = ["KHR_lights_punctual", "KHR_materials_emissive_strength"]
    png = io.BytesIO()
    from PIL import Image

    Image.fromarray(np.full((2, 3, 3), 200, np.uint8)).save(png, format="PNG")
    b.doc["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(png.getvalue()).decode()}]
    b.doc["samplers"] = [{"magFilter": 9728, "minFilter": 9729, "wrapS": 33071, "wrapT": 33648}]
    b.doc["textures"] = [{"source": 0, "sampler": 0}, {"source": 0}]
    b.doc["materials"] = [{
        "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.25, 1, 0.5], "baseColorTexture": {"index": 1},
                                 "metallicFactor": 0.25, "roughnessFactor": 0.75,
                                 "metallicRoughnessTexture": {"index": 0, "texCoord": 1}},
        "normalTexture": {"index": 0, "scale": 0.5}, "occlusionTexture": {"index": 1, "strength": 0.3},
        "emissiveFactor": [1, 0.5, 0], "emissiveTexture": {"index": 0},
        "alphaMode": "MASK", "alphaCutoff": 0.25, "doubleSided": True,
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}},
    }]
    b.doc["cameras"] = [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}},
                        {"type": "orthographic", "orthographic": {"xmag": 2, "ymag": 1, "znear": 0, "zfar": 9}}]
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "spot", "color": [1, 0.5, 0.25], "intensity": 20, "range": 9,
         "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.5}},
        {"type": "directional"}]}}
    b.doc["nodes"] += [{"camera": 0, "extensions": {"KHR_lights_punctual": {"light": 0}}}, {"camera": 1}]
    b.doc["scenes"] = [{"nodes": [0, 1, 2]}]
    asset = _load(b.finish())
    m = asset.materials[0]
    assert m.base_color_factor == (0.5, 0.25, 1.0, 0.5) and m.base_color_texture == (1, 0)
    assert (m.metallic_factor, m.roughness_factor, m.metallic_roughness_texture) == (0.25, 0.75, (0, 1))
    assert (m.normal_texture, m.normal_scale, m.occlusion_texture, m.occlusion_strength) == ((0, 0), 0.5, (1, 0), 0.3)
    assert (m.emissive_factor, m.emissive_texture, m.emissive_strength) == ((1.0, 0.5, 0.0), (0, 0), 4.0)
    assert (m.alpha_mode, m.alpha_cutoff, m.double_sided) == ("MASK", 0.25, True)
    assert DEFAULT_MATERIAL.base_color_factor == (1, 1, 1, 1) and DEFAULT_MATERIAL.metallic_factor == 1.0
    t0, t1 = asset.textures
    assert (t0.mag_filter, t0.min_filter, t0.mipmap_filter, t0.wrap_s, t0.wrap_t) == (
        "nearest", "linear", None, "clamp-to-edge", "mirror-repeat")
    assert (t1.sampler, t1.min_filter, t1.mipmap_filter, t1.wrap_s) == (-1, "linear", "linear", "repeat")
    assert asset.images[0].pixels.shape == (2, 3, 4) and not asset.images[0].fallback
    c0, c1 = asset.cameras
    assert (c0.type, c0.yfov, c0.znear, c0.zfar, c0.aspect) == ("perspective", 0.8, 0.1, None, None)
    assert (c1.type, c1.xmag, c1.ymag, c1.znear, c1.zfar) == ("orthographic", 2, 1, 0, 9)
    spot, sun = asset.lights
    assert (spot.type, spot.color, spot.intensity, spot.range) == ("spot", (1, 0.5, 0.25), 20, 9)
    assert (spot.inner_cone_angle, spot.outer_cone_angle) == (0.1, 0.5)
    assert (sun.type, sun.intensity, sun.range) == ("directional", 1.0, None)
    assert asset.nodes[1].light == 0 and asset.nodes[1].camera == 0 and asset.nodes[2].light == -1


def _png_bytes(shape=(8, 8)):
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.arange(np.prod(shape) * 3, dtype=np.uint8).reshape(*shape, 3)).save(buf, format="PNG")
    return buf.getvalue()


def test_images_fallback_downscale_and_external_files(tmp_path):
    b = _triangle()
    (tmp_path / "ok.png").write_bytes(_png_bytes((8, 16)))
    (tmp_path / "bad.png").write_bytes(b"\x89PNG not really")
    b.doc["images"] = [{"uri": "ok.png"}, {"uri": "missing.png"}, {"uri": "bad.png"},
                       {"uri": "https://example.com/x.png"}, {"uri": "data:image/png;base64,@@@"}]
    b.doc["textures"] = [{"source": i} for i in range(5)]
    doc = b.finish()
    # the buffer as an external file too
    raw = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    (tmp_path / "data.bin").write_bytes(raw)
    doc["buffers"][0]["uri"] = "data.bin"
    path = tmp_path / "scene.gltf"
    path.write_text(json.dumps(doc))
    asset = load_gltf(path, max_texture_size=4)
    ok, *bad = asset.images
    assert ok.pixels.shape == (2, 4, 4) and ok.original_size == (16, 8) and not ok.fallback
    for img in bad:
        assert img.fallback and img.pixels.tolist() == [[[255, 0, 255, 255]]]
    assert sum("drawn without it" in w for w in asset.warnings) == 4
    assert any("downscaled" in w for w in asset.warnings)
    np.testing.assert_array_equal(asset.meshes[0][0].mesh.positions, TRI)


def test_max_texture_size_shrinks_like_the_renderer(tmp_path):
    """load_gltf's max_texture_size shrinks as the renderer's device limit does (textures.
    shrink_texture): straight alpha, and a base-colour or emissive image in linear light; a normal
    map's bytes are averaged as they are. Pillow's RGBA resize had blackened texels of alpha 0 and
    averaged sRGB bytes (stripes at sRGB 128 instead of 188; found in review)."""
    from PIL import Image

    from prepass.assets.textures import shrink_texture

    alpha = np.zeros((16, 16, 4), np.uint8)
    alpha[:, :8] = (255, 0, 0, 255)
    alpha[:, 8:] = (200, 100, 50, 0)
    stripes = np.zeros((16, 16, 4), np.uint8)
    stripes[..., 3] = 255
    stripes[:, ::2, :3] = 255
    b = _triangle()
    images = (alpha, stripes, stripes)
    for img in images:
        buf = io.BytesIO()
        Image.fromarray(img).save(buf, format="PNG")
        b.doc.setdefault("images", []).append({"uri": "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()})
    b.doc["textures"] = [{"source": i} for i in range(3)]
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}},
                           "emissiveTexture": {"index": 1}, "normalTexture": {"index": 2}}]
    path = tmp_path / "t.gltf"
    path.write_text(json.dumps(b.finish()))
    got = [im.pixels for im in load_gltf(path, max_texture_size=4).images]
    # (Lanczos rings by a step or two near the red half)
    assert np.abs(got[0][1, 3].astype(int) - (200, 100, 50, 0)).max() <= 2  # a transparent texel keeps its colour
    assert np.abs(got[1][1, 1].astype(int) - (188, 188, 188, 255)).max() <= 3  # sRGB: the mean in linear light
    assert np.abs(got[2][1, 1].astype(int) - (128, 128, 128, 255)).max() <= 3  # linear data: the mean of the bytes
    for img, small, srgb in zip(images, got, (True, True, False)):
        np.testing.assert_array_equal(small, shrink_texture(img, 4, srgb))


def test_glb_with_bin_chunk_and_embedded_image():
    b = _triangle()
    png = _png_bytes((4, 4))
    v = b.view(png)
    b.doc["images"] = [{"bufferView": v, "mimeType": "image/png"}]
    b.doc["textures"] = [{"source": 0}]
    data = b.glb()
    asset = parse_gltf(data)
    assert asset.images[0].pixels.shape == (4, 4, 4) and not asset.images[0].fallback
    np.testing.assert_array_equal(asset.meshes[0][0].mesh.positions, TRI)


def test_16_bit_grey_png_is_scaled_not_clipped():
    from PIL import Image

    b = _triangle()
    grey = (np.arange(16, dtype=np.uint16).reshape(4, 4) * 4369)  # 0 .. 65535
    buf = io.BytesIO()
    Image.fromarray(grey).save(buf, format="PNG")
    b.doc["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()}]
    px = _load(b.finish()).images[0].pixels
    np.testing.assert_array_equal(px[..., 0], np.rint(grey / 65535 * 255))
    np.testing.assert_array_equal(px[..., 3], 255)


def test_an_accessor_without_a_buffer_view_reads_as_zeros(monkeypatch):
    """glTF 2.0, accessor.bufferView: "When undefined, the accessor MUST be initialized with zeros"
    (found in review: a COLOR_0 without one was ignored — white — and an animation output without
    one dropped its channel). Where zeros cannot be valid data, as in the glTF-Validator's own
    valid samples, it stays a placeholder: inverse bind matrices (identity) and animation times of
    more than one keyframe (the channel dropped)."""
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    def zeros(type_, count):
        b.doc["accessors"].append({"componentType": 5126, "type": type_, "count": count})
        return len(b.doc["accessors"]) - 1

    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
    b.mesh({"POSITION": pos, "COLOR_0": zeros("VEC4", 3)})
    b.doc["nodes"][0]["translation"] = [5, 6, 7]
    t = b.accessor(np.array([0.0, 1.0]), 5126, "SCALAR", bounds=True)
    b.doc["animations"] = [{"samplers": [{"input": t, "output": zeros("VEC3", 2)}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]}]
    asset = _load(b.finish())
    assert asset.warnings == []
    np.testing.assert_array_equal(asset.meshes[0][0].colors, np.zeros((3, 4)))
    scene = Scene()
    out = add_gltf(scene, asset)
    out["player"].pose(0, 0.5)
    np.testing.assert_array_equal(scene.tree.world[out["nodes"][0]][:3, 3], [0, 0, 0])

    # all-zero positions or indices draw nothing: skipped before anything is decoded (a 1 KB file
    # of 5,000,000-vertex zero primitives had taken 105 s and 4.4 GB, found in review)
    b = Builder()
    b.view(bytes(4))  # a file needs a buffer
    for _ in range(8):
        b.mesh({"POSITION": zeros("VEC3", 5_000_000)})
        b.doc["accessors"][-1].update(min=[0, 0, 0], max=[0, 0, 0])
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
    b.mesh({"POSITION": pos}, indices=zeros("SCALAR", 3_000_000))
    b.doc["accessors"][-1]["componentType"] = 5125
    from prepass.assets import gltf_accessors

    decoded = []
    real_raw = gltf_accessors.AccessorStore.raw

    def raw(store, index):
        decoded.append(store.accessors[index].count)
        return real_raw(store, index)

    monkeypatch.setattr(gltf_accessors.AccessorStore, "raw", raw)
    asset = _load(b.finish())
    monkeypatch.undo()
    assert max(decoded) == 3  # the zeros were never decoded
    assert [len(m) for m in asset.meshes] == [0] * 9
    assert sum("no bufferView (all zeros: nothing to draw); skipped" in w for w in asset.warnings) == 9

    # but all-zero base positions with a morph target that holds the shape are kept (found in review)
    b = Builder()
    base = zeros("VEC3", 3)
    b.doc["accessors"][base].update(min=[0, 0, 0], max=[0, 0, 0])
    b.mesh({"POSITION": base})
    b.doc["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": b.accessor(TRI, 5126, "VEC3", bounds=True)}]
    b.doc["meshes"][0]["weights"] = [1.0]
    asset = _load(b.finish())
    assert len(asset.meshes[0]) == 1 and asset.warnings == []

    # nor are zeros with morph targets that offset only normals (nothing moves them apart)
    b = Builder()
    b.view(bytes(4))
    b.mesh({"POSITION": zeros("VEC3", 3), "NORMAL": zeros("VEC3", 3)})
    b.doc["accessors"][-2].update(min=[0, 0, 0], max=[0, 0, 0])
    b.doc["meshes"][0]["primitives"][0]["targets"] = [{"NORMAL": zeros("VEC3", 3)}]
    asset = _load(b.finish())
    assert len(asset.meshes[0]) == 0 and "nothing to draw" in asset.warnings[0]

    # sparse morph targets over zeros beside a POSITION with a bufferView are bounded by it: no
    # budget (30 targets of a 100,000-vertex mesh, each 1 % dense, decode to 36 MB from a 1.7 MB
    # buffer — one version of the budget had refused it, found in review)
    b = Builder()
    n = 100_000
    pos = b.accessor(np.random.default_rng(1).random((n, 3)), 5126, "VEC3", bounds=True)
    b.mesh({"POSITION": pos})
    targets = []
    for t in range(30):
        idx = np.arange(t, n, 100, dtype="<u4")
        iv, vv = b.view(idx.tobytes()), b.view(np.full((len(idx), 3), 0.01, "<f4").tobytes())
        b.doc["accessors"].append({"componentType": 5126, "type": "VEC3", "count": n, "min": [0, 0, 0],
                                   "max": [0.01] * 3, "sparse": {"count": len(idx), "indices": {
                                       "bufferView": iv, "componentType": 5125}, "values": {"bufferView": vv}}})
        targets.append({"POSITION": len(b.doc["accessors"]) - 1})
    b.doc["meshes"][-1]["primitives"][0]["targets"] = targets
    b.doc["meshes"][-1]["weights"] = [0.0] * 30
    asset = _load(b.finish())
    assert len(asset.meshes[0]) == 1 and asset.meshes[0][0].morph_positions.shape[0] == 30

    # but they are bounded too (16 × the plain budget): 8 primitives sharing one POSITION, each with
    # 256 zero targets, had decoded 2.4 GB from 1.8 MB (found in review)
    from prepass.assets.gltf_json import GltfLimits

    b = Builder()
    pos = b.accessor(np.random.default_rng(2).random((20_000, 3)), 5126, "VEC3", bounds=True)
    for _ in range(8):
        b.mesh({"POSITION": pos})
        b.doc["meshes"][-1]["primitives"][0]["targets"] = [{"POSITION": zeros("VEC3", 20_000)} for _ in range(256)]
        for t in b.doc["meshes"][-1]["primitives"][0]["targets"]:
            b.doc["accessors"][t["POSITION"]].update(min=[0, 0, 0], max=[0, 0, 0])
    err = _err(b.finish(), limits=GltfLimits(zero_fill_bytes=1 << 20, vertex_bytes=1 << 40))  # (that budget alone)
    assert "morph targets and attributes without a bufferView decode to" in str(err)

    # and vertex data is counted per use, before anything decodes: one sparse target listed 256 times
    # in each of 4 meshes had decoded 491 MB from a 256 KB file (26 s; found in review)
    b = Builder()
    pos = b.accessor(np.random.default_rng(3).random((20_000, 3)), 5126, "VEC3", bounds=True)
    iv, vv = b.view(np.array([0], "<u4").tobytes()), b.view(np.array([[1.0, 0, 0]], "<f4").tobytes())
    b.doc["accessors"].append({"componentType": 5126, "type": "VEC3", "count": 20_000, "min": [0, 0, 0],
                               "max": [1, 0, 0], "sparse": {"count": 1, "indices": {"bufferView": iv,
                                                                                    "componentType": 5125},
                                                            "values": {"bufferView": vv}}})
    target = len(b.doc["accessors"]) - 1
    for _ in range(4):
        b.mesh({"POSITION": pos})
        b.doc["meshes"][-1]["primitives"][0]["targets"] = [{"POSITION": target}] * 256
    decoded.clear()
    monkeypatch.setattr(gltf_accessors.AccessorStore, "raw", raw)
    err = _err(b.finish())
    monkeypatch.undo()
    assert "counted per use" in str(err) and "GltfLimits.vertex_bytes" in str(err) and decoded == []

    # sparse values over zeros count against GltfLimits.zero_fill_bytes with the plain zeros: 1.4 KB of
    # JSON asking for 4 × 5,000,000 positions (1 sparse entry each) had taken 44 s and 3.4 GB
    b = Builder()
    iv = b.view(np.array([0], "<u4").tobytes())
    vv = b.view(np.array([[1.0, 2.0, 3.0]], "<f4").tobytes())
    for _ in range(4):
        b.doc["accessors"].append({"componentType": 5126, "type": "VEC3", "count": 5_000_000, "min": [0, 0, 0],
                                   "max": [1, 2, 3], "sparse": {"count": 1, "indices": {"bufferView": iv,
                                                                                        "componentType": 5125},
                                                                "values": {"bufferView": vv}}})
        b.mesh({"POSITION": len(b.doc["accessors"]) - 1})
    doc = b.finish()
    assert "GltfLimits.vertex_bytes" in str(_err(doc))  # (the per-use vertex count refuses it first)
    err = _err(doc, limits=GltfLimits(vertex_bytes=1 << 40))  # and the zero-fill budget alone
    assert "accessors without a bufferView decode to" in str(err) and "GltfLimits.zero_fill_bytes" in str(err)

    # placeholders: times that cannot increase, matrices that are not affine
    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
    b.mesh({"POSITION": pos})
    v = b.accessor(np.zeros((2, 3)), 5126, "VEC3")
    t0 = zeros("SCALAR", 2)
    b.doc["accessors"][t0].update(min=[0], max=[0])
    b.doc["animations"] = [{"samplers": [{"input": t0, "output": v}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]}]
    asset = _load(b.finish())
    assert [a.channels for a in asset.animations] in ([], [[]])
    assert any("have no data; the channel is dropped" in w for w in asset.warnings), asset.warnings
    doc = _skinned()
    doc["accessors"].append({"componentType": 5126, "type": "MAT4", "count": 1})
    doc["skins"][0]["inverseBindMatrices"] = len(doc["accessors"]) - 1
    asset = _load(doc)
    np.testing.assert_array_equal(asset.skins[0].inverse_bind_matrices, np.eye(4)[None])
    assert any("identity matrices used" in w for w in asset.warnings), asset.warnings


def test_primitives_sharing_a_vertex_set_keep_the_vertices_they_use():
    """One vertex set, a primitive per material each indexing its own part (a common exporter
    layout): each primitive's mesh holds the vertices its triangles use, in their places (the loader
    had rebuilt the whole set for every primitive: 20 s for 1,000 primitives of 20,000 vertices, and
    counting that per use refused the file; found in review). A primitive to be unwelded for flat
    normals is counted by its triangle corners (3 vertices, 64 targets and 1.5 M indices had reached
    21 GB)."""
    from prepass.assets.gltf_json import GltfLimits

    b = Builder()
    grid = np.random.default_rng(4).random((4000, 3))
    pos = b.accessor(grid, 5126, "VEC3", bounds=True)
    nrm = b.accessor(np.tile([0.0, 0.0, 1.0], (4000, 1)), 5126, "VEC3")
    prims = []
    for k in range(400):
        tri = np.array([10 * k, 10 * k + 3, 10 * k + 7], np.uint32)
        prims.append({"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": b.accessor(tri, 5125, "SCALAR")})
    b.doc["meshes"] = [{"primitives": prims}]
    b.doc["nodes"] = [{"mesh": 0}]
    b.doc["scenes"] = [{"nodes": [0]}]
    asset = _load(b.finish(), limits=GltfLimits(vertex_bytes=1 << 20, zero_fill_bytes=1 << 20))
    assert len(asset.meshes[0]) == 400
    for k in (0, 123, 399):
        m = asset.meshes[0][k].mesh
        np.testing.assert_allclose(m.positions[m.indices.reshape(-1, 3)][0], grid[[10 * k, 10 * k + 3, 10 * k + 7]],
                                   rtol=1e-6)
        assert len(m.positions) == 3

    # a shared accessor converts only the rows a primitive keeps: one sparse 10⁶-vertex POSITION
    # listed as 64 targets of a 3-index primitive had been converted whole per use (1.5 GB)
    b = Builder()
    iv, vv = b.view(np.array([0, 1, 2], "<u4").tobytes()), b.view(TRI.astype("<f4").tobytes())
    b.doc["accessors"].append({"componentType": 5126, "type": "VEC3", "count": 1_000_000, "min": [0, 0, 0],
                               "max": [1, 1, 0], "sparse": {"count": 3, "indices": {"bufferView": iv,
                                                                                    "componentType": 5125},
                                                            "values": {"bufferView": vv}}})
    big = len(b.doc["accessors"]) - 1
    b.mesh({"POSITION": big}, indices=b.accessor(np.array([0, 1, 2], np.uint32), 5125, "SCALAR"))
    b.doc["meshes"][-1]["primitives"][0]["targets"] = [{"POSITION": big}] * 64
    prim = _load(b.finish()).meshes[0][0]
    assert len(prim.mesh.positions) == 3 and prim.morph_positions.shape == (64, 3, 3)
    np.testing.assert_array_equal(prim.mesh.positions, TRI)

    # primitives with no triangle (two indices) are skipped rather than keeping the whole set, and
    # points sharing it are not counted (found in the next review: 200 such primitives had kept 4 M
    # vertices, and 24 POINTS primitives of 100,000 points had been refused)
    b = Builder()
    pos = b.accessor(grid, 5126, "VEC3", bounds=True)
    two = b.accessor(np.array([0, 1], np.uint32), 5125, "SCALAR")
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pos}, "indices": two} for _ in range(200)]
                       + [{"attributes": {"POSITION": pos}, "mode": 0} for _ in range(200)]}]
    b.doc["nodes"] = [{"mesh": 0}]
    b.doc["scenes"] = [{"nodes": [0]}]
    asset = _load(b.finish(), limits=GltfLimits(vertex_bytes=1 << 20))
    assert len(asset.meshes[0]) == 0
    assert any("no triangles; skipped" in w for w in asset.warnings)  # (the loader caps its warnings)

    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
    idx = b.accessor(np.tile([0, 1, 2], 500_000).astype(np.uint8), 5121, "SCALAR")
    b.mesh({"POSITION": pos}, indices=idx)
    b.doc["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": b.accessor(TRI, 5126, "VEC3", bounds=True)}
                                                      for _ in range(64)]
    err = _err(b.finish())
    assert "counted per use" in str(err) and "GltfLimits.vertex_bytes" in str(err)


@pytest.mark.parametrize("negative", [False, True])
def test_influences_are_counted_per_vertex_and_checked_on_every_vertex(negative):
    """A primitive without NORMAL is unwelded (a vertex per triangle corner): the "more than 4
    influences" warning still counts the file's vertices it draws, each once (it had said 6 of 6 for
    4), and a negative weight is refused on every vertex of the accessor, drawn or not (the spec's
    rule; a version that converted only the drawn rows had let it pass; both found in review)."""
    b = Builder()
    pos = b.accessor(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 5, 5]], np.float32), 5126, "VEC3",
                     bounds=True)
    j = np.zeros((5, 4), np.uint8)
    w0, w1 = np.full((5, 4), 0.15, np.float32), np.full((5, 4), 0.1, np.float32)
    if negative:
        w0[4, 0] = -0.5  # vertex 4 is not drawn
    attrs = {"POSITION": pos, "JOINTS_0": b.accessor(j, 5121, "VEC4", vertex=True),
             "JOINTS_1": b.accessor(j, 5121, "VEC4", vertex=True), "WEIGHTS_0": b.accessor(w0, 5126, "VEC4"),
             "WEIGHTS_1": b.accessor(w1, 5126, "VEC4")}
    b.mesh(attrs, indices=b.accessor(np.array([0, 1, 2, 0, 2, 3]), 5123, "SCALAR"))
    if negative:
        assert "joint weights must not be negative" in str(_err(b.finish()))
        return
    asset = _load(b.finish())
    assert any("4 of 4 vertices have more than 4 joint influences" in w for w in asset.warnings), asset.warnings


def _skinned(ibm_stride=None):
    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
    nrm = b.accessor(np.tile([0.0, 0.0, 1.0], (3, 1)), 5126, "VEC3")
    joints = b.accessor(np.zeros((3, 4)), 5121, "VEC4")
    weights = b.accessor(np.tile([1.0, 0, 0, 0], (3, 1)), 5126, "VEC4")
    b.mesh({"POSITION": pos, "NORMAL": nrm, "JOINTS_0": joints, "WEIGHTS_0": weights}, node=False)
    ibm = np.eye(4)
    ibm[0, 3] = -1.0  # bind pose: the joint at x = 1
    v = b.view(ibm.T.astype("<f4").tobytes() + bytes(128), stride=ibm_stride)
    b.accessor(ibm.T.reshape(1, 16), 5126, "MAT4", view=v)
    b.doc["skins"] = [{"joints": [1], "inverseBindMatrices": len(b.doc["accessors"]) - 1}]
    b.doc["nodes"] = [{"mesh": 0, "skin": 0, "translation": [100, 0, 0]}, {"translation": [6, 0, 0]}]
    b.doc["scenes"] = [{"nodes": [0, 1]}]
    return b.finish()


def test_skinned_bounds_use_the_default_pose_and_ignore_the_mesh_node():
    asset = _load(_skinned())
    lo, hi = asset.bounds  # joint moved from x=1 to x=6: every vertex shifts by +5
    np.testing.assert_allclose(lo, [5, 0, 0], atol=1e-6)
    np.testing.assert_allclose(hi, [6, 1, 0], atol=1e-6)
    assert any("ignored" in w for w in asset.warnings)  # the skinned node's own transform


def test_byte_stride_on_non_vertex_data():
    assert _load(_skinned(ibm_stride=64)).skins[0].inverse_bind_matrices.shape == (1, 4, 4)  # = element size
    err = _err(_skinned(ibm_stride=128))
    assert err.json_path == "/skins/0/inverseBindMatrices"


# ---------------------------------------------------------------------------------------------
# bad input: typed errors with JSON paths
# ---------------------------------------------------------------------------------------------


def _with(mutate):
    b = _triangle()
    b.doc["nodes"] = [{"children": [1]}, {"mesh": 0}]
    b.doc["scenes"] = [{"nodes": [0]}]
    doc = b.finish()
    mutate(doc)
    return doc


@pytest.mark.parametrize("mutate,path", [
    (lambda d: d["nodes"][1].update(children=[0]), "/nodes/0"),  # loop 0 -> 1 -> 0
    (lambda d: d["nodes"].append({"children": [1]}), "/nodes/2/children/0"),  # two parents
    (lambda d: d["nodes"][0].update(children=[5]), "/nodes/0/children/0"),
    (lambda d: d["nodes"][0].update(children=[0]), "/nodes/0/children/0"),
    (lambda d: d["scenes"][0].update(nodes=[1]), "/scenes/0/nodes/0"),
    (lambda d: d["nodes"][1].update(mesh=3), "/nodes/1/mesh"),
    (lambda d: d["accessors"][0].update(count=2**62), "/accessors/0/count"),
    (lambda d: d["accessors"][0].update(byteOffset=2**62), "/accessors/0/byteOffset"),
    (lambda d: d["bufferViews"][0].update(byteOffset=2**63), "/bufferViews/0/byteOffset"),
    (lambda d: d["bufferViews"][0].update(byteLength=10**30), "/bufferViews/0/byteLength"),
    (lambda d: d["accessors"][0].update(componentType=5125), "/meshes/0/primitives/0/attributes/POSITION"),
    (lambda d: d["accessors"][0].update(normalized=True), "/accessors/0/normalized"),
    (lambda d: d["accessors"][0].pop("min"), "/meshes/0/primitives/0/attributes/POSITION"),
    (lambda d: d["nodes"][0].update(matrix=["INF"] + [0] * 15), "/nodes/0/matrix/0"),
    (lambda d: d["nodes"][0].update(translation=[0, "-INF", 0]), "/nodes/0/translation/1"),
    (lambda d: d["nodes"][0].update(rotation=[0, 0, 0, 0]), "/nodes/0/rotation"),
    (lambda d: d["nodes"][0].update(matrix=[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1], scale=[1, 1, 1]),
     "/nodes/0/matrix"),
    # world matrices beyond float32 (each local fits: 1e20 · 1e20), and numbers beyond it
    (lambda d: d["nodes"][0].update(scale=[1e20] * 3) or d["nodes"][1].update(scale=[1e20] * 3), "/nodes/1"),
    (lambda d: d["nodes"][0].update(scale=[1e300] * 3), "/nodes/0/scale/0"),
    (lambda d: d["nodes"][1].update(translation=[1e39, 0, 0]), "/nodes/1/translation/0"),
    (lambda d: d.update(materials=[{"extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 1e39}}}],
                        extensionsUsed=["KHR_materials_emissive_strength"]),
     "/materials/0/extensions/KHR_materials_emissive_strength/emissiveStrength"),
    (lambda d: d.update(asset={"version": "1.0"}), "/asset/version"),
    (lambda d: d.pop("asset"), ""),
    (lambda d: d.update(meshes=[]), "/meshes"),
    (lambda d: d["meshes"][0]["primitives"][0].update(material=0), "/meshes/0/primitives/0/material"),
    (lambda d: d.update(extensionsUsed=["EXT_x"], extensionsRequired=["EXT_x"]), "/extensionsRequired/0"),
    (lambda d: d["buffers"][0].update(byteLength=9999), "/buffers/0/byteLength"),
    (lambda d: d["buffers"][0].update(uri="data:application/octet-stream;base64,!!"), "/buffers/0/uri"),
    (lambda d: d["buffers"][0].update(uri="nowhere.bin"), "/buffers/0/uri"),
])
def test_bad_input_names_the_json_path(mutate, path):
    text = json.dumps(_with(mutate)).replace('"INF"', "1e400").replace('"-INF"', "-1e999")  # overflow to inf
    err = _err(text.encode(), base_dir=Path("/nonexistent-prepass-dir"))
    assert err.json_path == path, str(err)


def test_non_finite_float_data_is_an_error():
    b = Builder()
    pos = b.accessor(np.array([[0, 0, 0], [1, np.nan, 0], [0, 1, 0]], np.float32), 5126, "VEC3")
    b.doc["accessors"][pos].update(min=[0, 0, 0], max=[1, 1, 0])
    b.mesh({"POSITION": pos})
    assert _err(b.finish()).json_path == "/accessors/0"
    b = _triangle()
    b.accessor(np.array([[np.inf]], np.float32), 5126, "SCALAR")  # unused: still checked
    assert _err(b.finish()).json_path == "/accessors/1"


def test_index_out_of_range_and_primitive_restart():
    for values, ctype in (([0, 1, 3], 5123), ([0, 1, 255], 5121)):
        b = Builder()
        pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
        idx = b.accessor(np.array(values), ctype, "SCALAR")
        b.mesh({"POSITION": pos}, indices=idx)
        assert _err(b.finish()).json_path == "/meshes/0/primitives/0/indices"


@pytest.mark.parametrize("data,what", [
    (b"", "end of header"),
    (b"glTF", "end of header"),
    (b"glTX" + struct.pack("<II", 2, 28) + b"\0" * 16, "magic"),
    (b"glTF" + struct.pack("<II", 1, 28) + b"\0" * 16, "version"),
    (b"glTF" + struct.pack("<II", 2, 12), "too small"),
    (b"glTF" + struct.pack("<II", 2, 99) + struct.pack("<II", 4, 0x4E4F534A) + b"{}  ", "exceeds"),
    (b"glTF" + struct.pack("<II", 2, 24) + struct.pack("<II", 400, 0x4E4F534A) + b"{}  ", "runs past"),
    (b"glTF" + struct.pack("<II", 2, 24) + struct.pack("<II", 4, 0x004E4942) + b"\0" * 4, "first chunk"),
    (b"glTF" + struct.pack("<II", 2, 23) + struct.pack("<II", 3, 0x4E4F534A) + b"{} ", "multiple of 4"),
    (b"glTF" + struct.pack("<II", 2, 30) + struct.pack("<II", 4, 0x4E4F534A) + b"{}  " + b"\0" * 6, "chunk header"),
])
def test_glb_container_errors(data, what):
    err = _err(data, glb=True)
    assert err.json_path == "" and what in str(err)


def test_truncated_glb_is_an_error_at_every_length():
    data = _triangle().glb()
    for n in range(len(data)):
        with pytest.raises(GltfError):
            parse_gltf(data[:n], glb=True)
    assert parse_gltf(data).meshes[0][0].mesh.vertex_count == 3


def test_limits_are_enforced(tmp_path):
    doc = _triangle().finish()
    doc["nodes"] = [{"children": [i + 1]} for i in range(20)] + [{"mesh": 0}]
    doc["scenes"] = [{"nodes": [0]}]
    assert _err(doc, limits=GltfLimits(hierarchy_depth=10)).json_path.startswith("/nodes/")
    assert _err(doc, limits=GltfLimits(array_items=5)).json_path == "/nodes"
    assert _err(doc, limits=GltfLimits(json_bytes=100)).json_path == ""
    nested = {"asset": {"version": "2.0"}, "extras": [[[[[[[[[[1]]]]]]]]]]}
    assert _err(nested, limits=GltfLimits(json_depth=8)).json_path == ""
    big = _with(lambda d: d["accessors"][0].pop("bufferView") or d["accessors"][0].update(
        count=10**9, sparse={"count": 1, "indices": {"bufferView": 0, "componentType": 5121},
                             "values": {"bufferView": 0}}))
    assert "limit" in str(_err(big))
    deep = "[" * 100000 + "]" * 100000
    assert _err(('{"asset": {"version": "2.0"}, "extras": ' + deep + "}").encode()).json_path == ""
    path = tmp_path / "x.gltf"
    path.write_text(json.dumps(doc))
    assert "limit" in str(pytest.raises(GltfError, load_gltf, path, limits=GltfLimits(file_bytes=10)).value)


def test_json_syntax_errors():
    for raw in (b"", b"\xef\xbb\xbf{}", b"{", b"[]", b'{"asset": NaN}', b"\xff\xfe", b"1" * 5000):
        assert _err(raw, glb=False).json_path == ""
    assert issubclass(GltfError, PrepassError)


def test_missing_file():
    with pytest.raises(GltfError):
        load_gltf("/nonexistent/prepass/file.glb")


def test_double_sided_materials_draw_both_faces(caplog):
    """glTF doubleSided becomes Material.double_sided (both faces drawn, no warning); alphaMode
    BLEND becomes alpha_mode "blend" (the transparent pass), also without a warning."""
    from prepass.assets.gltf_scene import convert_material

    b = _triangle(material=0)
    b.doc["materials"] = [{"doubleSided": True, "alphaMode": "BLEND"}, {}]
    asset = _load(b.finish())
    with caplog.at_level(logging.WARNING, logger="prepass.gltf"):
        two, one = (convert_material(m, []) for m in asset.materials)
    assert two.double_sided and not one.double_sided
    messages = [r.getMessage() for r in caplog.records]
    assert not messages
    assert two.own_draw_state and not one.own_draw_state  # its own texture set: a pipeline without culling
    assert (two.alpha_mode, one.alpha_mode) == ("blend", "opaque")


def test_unlit_materials_emit_their_base_colour():
    """KHR_materials_unlit: the base colour (factor, and texture — also kept for the alpha) becomes
    the emission of a black surface without specular, so no light changes it (the GPU side is in
    tests/gpu/test_gltf_render.py); the lit inputs are left unused."""
    from prepass.assets.gltf_scene import convert_material
    from prepass.scene.materials import Texture

    b = _triangle(material=0)
    b.doc["extensionsUsed"] = b.doc["extensionsRequired"] = ["KHR_materials_unlit"]
    b.doc["materials"] = [{"extensions": {"KHR_materials_unlit": {}}, "alphaMode": "MASK", "pbrMetallicRoughness": {
        "baseColorFactor": [0.9, 0.3, 0.1, 0.7], "metallicFactor": 1.0}, "emissiveFactor": [1.0, 1.0, 1.0]}]
    asset = _load(b.finish())
    assert asset.materials[0].unlit
    asset.materials[0].base_color_texture = (0, 0)  # texture 0 of the list below
    tex = Texture(np.full((1, 1, 4), 255, np.uint8))
    m = convert_material(asset.materials[0], [(tex, None)])  # (texture, neutral texels or None)
    assert m.model == "blinn" and m.albedo == (0.0, 0.0, 0.0) and m.specular == (0.0, 0.0, 0.0)
    assert np.allclose(m.emissive, (0.9, 0.3, 0.1))
    assert m.emissive_texture.texture is tex and m.base_color_texture.texture is tex
    assert m.emissive_vertex_color  # COLOR_0 multiplies the unlit colour
    assert (m.alpha_mode, m.opacity) == ("mask", pytest.approx(0.7))


def test_alpha_mask_materials_keep_their_cutoff_and_alpha(caplog):
    """glTF alphaMode MASK becomes Material(alpha_mode="mask") with alphaCutoff (default 0.5; above
    1 kept: it cuts every texel) and baseColorFactor's alpha as the opacity — no warning; such a
    material has a draw state of its own (the alpha-tested pipelines)."""
    from prepass.assets.gltf_scene import convert_material

    b = _triangle(material=0)
    b.doc["materials"] = [{"alphaMode": "MASK", "alphaCutoff": 0.3, "pbrMetallicRoughness": {
        "baseColorFactor": [1.0, 0.5, 0.25, 0.6]}}, {"alphaMode": "MASK"}, {"alphaMode": "MASK", "alphaCutoff": 2.0}]
    asset = _load(b.finish())
    with caplog.at_level(logging.WARNING, logger="prepass.gltf"):
        got = [convert_material(m, []) for m in asset.materials]
    assert not caplog.records
    assert [(m.alpha_mode, m.alpha_cutoff, m.opacity) for m in got] == [("mask", 0.3, 0.6), ("mask", 0.5, 1.0),
                                                                         ("mask", 2.0, 1.0)]
    assert all(m.own_draw_state for m in got)
    assert len({m.texture_key() for m in got}) == 3  # different tests: different texture sets


def test_a_second_influence_set_is_skinned_too():
    """JOINTS_1 / WEIGHTS_1 count (glTF sums over every set): half on joint 0 (still), half on
    joint 1 (2 m along x) moves every vertex 1 m — not 0 (the first set alone, renormalised). A
    vertex with more than 4 influences keeps its 4 strongest, renormalised, with a warning naming
    the attribute."""
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True, vertex=True)
    j0 = b.accessor(np.zeros((3, 4)), 5121, "VEC4", vertex=True)
    w0 = b.accessor(np.tile([0.5, 0, 0, 0], (3, 1)), 5126, "VEC4", vertex=True)
    j1 = b.accessor(np.tile([1, 0, 0, 0], (3, 1)), 5121, "VEC4", vertex=True)
    w1 = b.accessor(np.tile([0.5, 0, 0, 0], (3, 1)), 5126, "VEC4", vertex=True)
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pos, "JOINTS_0": j0, "WEIGHTS_0": w0,
                                                         "JOINTS_1": j1, "WEIGHTS_1": w1}}]}]
    b.doc["nodes"] = [{"mesh": 0, "skin": 0}, {"children": [2, 3]}, {}, {"translation": [2, 0, 0]}]
    b.doc["skins"] = [{"joints": [2, 3]}]  # no inverseBindMatrices: identity
    b.doc["scenes"] = [{"nodes": [0, 1]}]
    asset = _load(b.finish())
    assert not asset.warnings
    s = Scene()
    add_gltf(s, asset)
    assert np.allclose(s.meshes[0].posed()[0], TRI + (1.0, 0.0, 0.0))

    # five influences on vertex 0 (joints 0–4 of 5, the weakest 0.04), four on the others
    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True, vertex=True)
    j0 = b.accessor(np.tile([0, 1, 2, 3], (3, 1)), 5121, "VEC4", vertex=True)
    w0 = b.accessor(np.array([[0.3, 0.3, 0.2, 0.16], [0.25] * 4, [0.25] * 4]), 5126, "VEC4", vertex=True)
    j1 = b.accessor(np.tile([4, 0, 0, 0], (3, 1)), 5121, "VEC4", vertex=True)
    w1 = b.accessor(np.array([[0.04, 0, 0, 0], [0] * 4, [0] * 4]), 5126, "VEC4", vertex=True)
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pos, "JOINTS_0": j0, "WEIGHTS_0": w0,
                                                         "JOINTS_1": j1, "WEIGHTS_1": w1}}]}]
    b.doc["nodes"] = [{"mesh": 0, "skin": 0}, {"children": [2, 3, 4, 5, 6]}, {}, {}, {}, {}, {}]
    b.doc["skins"] = [{"joints": [2, 3, 4, 5, 6]}]
    b.doc["scenes"] = [{"nodes": [0, 1]}]
    asset = _load(b.finish())
    assert any("JOINTS_1" in w and "1 of 3 vertices" in w for w in asset.warnings), asset.warnings
    assert not any("do not sum to 1" in w for w in asset.warnings), asset.warnings  # they do, over both sets
    prim = asset.meshes[0][0]
    assert prim.joints[0].tolist() == [0, 1, 2, 3]
    assert np.allclose(prim.weights[0], np.array([0.3, 0.3, 0.2, 0.16]) / 0.96)


def _camera_file(tmp_path, caplog, camera: dict, name: str):
    """scene_from_gltf of a triangle with ``camera`` on a node 3 m along +Z, warnings captured."""
    from prepass.assets.gltf_scene import scene_from_gltf

    b = _triangle()
    b.doc["cameras"] = [camera]
    b.doc["nodes"].append({"camera": 0, "translation": [0, 0, 3]})
    b.doc["scenes"] = [{"nodes": [0, 1]}]
    path = tmp_path / name
    path.write_text(json.dumps(b.finish()))
    with caplog.at_level(logging.WARNING, logger="prepass.gltf"):
        return scene_from_gltf(path)


@pytest.mark.parametrize("yfov, want", [(3.13, 179.0), (0.001, 0.1)])
def test_a_camera_field_of_view_beyond_the_renderers_range_is_clamped(tmp_path, caplog, yfov, want):
    """Any yfov in (0, π) is valid glTF; the Camera takes [0.1°, 179°]: clamped, with a warning
    naming the file and the JSON path (before: an error without either)."""
    sf = _camera_file(tmp_path, caplog, {"type": "perspective", "perspective": {"yfov": yfov, "znear": 0.1}},
                      "cam.gltf")
    assert sf.scene.camera.fov_deg == want
    assert any("/cameras/0/perspective/yfov" in r.getMessage() and "cam.gltf" in r.getMessage()
               for r in caplog.records)


def test_an_orthographic_camera_is_named_and_the_model_framed(tmp_path, caplog):
    """An orthographic camera is not drawn (the renderer's cameras are perspective): the model is
    framed as without a camera, and a warning says why (before: silently); a znear below the
    renderer's 1e-9 m is clamped with a warning naming the JSON path."""
    sf = _camera_file(tmp_path, caplog, {"type": "orthographic",
                                         "orthographic": {"xmag": 2, "ymag": 1, "znear": 0.1, "zfar": 9}}, "ortho.gltf")
    assert not np.allclose(sf.scene.camera.position, (0, 0, 3))  # framed, not the file's
    assert any("orthographic" in r.getMessage() and "ortho.gltf" in r.getMessage() for r in caplog.records)
    caplog.clear()
    sf = _camera_file(tmp_path, caplog, {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 1e-12}},
                      "tiny.gltf")
    assert sf.scene.camera.near == 1e-9
    assert any("/cameras/0/perspective/znear" in r.getMessage() for r in caplog.records)


def test_a_gltf_light_without_a_range_follows_the_inverse_square_where_it_gives_a_millilux():
    """A range-less glTF light (infinite in glTF) had been given the range where I/d² reaches 10⁻³ lux,
    and the range window took 63 % of its light at 0.8 of that distance and all of it there (found
    in review); the window now costs at most 2 % wherever it gives 10⁻³ lux."""
    from types import SimpleNamespace

    from prepass.assets.gltf_scene import add_gltf_lights
    from prepass.scene import Scene

    for intensity in (0.05, 1.0, 100.0):
        s = Scene()
        add_gltf_lights(s, [(SimpleNamespace(type="point", color=(1, 1, 1), intensity=intensity, range=None), np.eye(4))])
        r = float(s.lights.point["range"][0])
        d = np.sqrt(intensity / 1e-3)  # where it gives 10⁻³ lux
        window = np.clip(1 - (np.minimum(d, r) / r) ** 4, 0, 1) ** 2  # lib/lighting.wgsl attenuation_point
        assert window >= 0.98 and r == max(10.0, np.sqrt(intensity / 1e-4))


def test_a_gltf_light_range_past_the_renderers_limit_is_clamped(caplog):
    """A glTF light without a range gets one from its intensity (1e30 cd: 1e17 m), and a file may
    give any range: past the renderer's 1e15 m both are clamped with a warning, not refused."""
    from types import SimpleNamespace

    from prepass.assets.gltf_scene import add_gltf_lights
    from prepass.scene import Scene

    s = Scene()
    with caplog.at_level(logging.WARNING, logger="prepass.gltf"):
        add_gltf_lights(s, [(SimpleNamespace(type="point", color=(1, 1, 1), intensity=1e30, range=None), np.eye(4)),
                            (SimpleNamespace(type="spot", color=(1, 1, 1), intensity=1.0, range=1e20,
                                             inner_cone_angle=0.1, outer_cone_angle=0.5), np.eye(4))])
    assert s.lights.point["range"].tolist() == [1e15] and s.lights.spot["range"].tolist() == [1e15]
    assert sum("clamped" in r.getMessage() for r in caplog.records) == 2


def test_a_texture_on_a_uv_set_that_is_not_loaded_uses_the_first_set():
    """texCoord 2 is warned about and drawn with TEXCOORD_0 (found in review: it silently took
    TEXCOORD_1's coordinates, another attribute's)."""
    b = _triangle(material=0)
    uv = b.accessor(np.array([[0, 0], [1, 0], [0, 1]], np.float32), 5126, "VEC2")
    b.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = uv
    b.doc["images"] = [{"uri": "data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8"
                                "z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg=="}]
    b.doc["textures"] = [{"source": 0}]
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "texCoord": 2}}}]
    asset = _load(b.finish())
    assert any("TEXCOORD_2 is not loaded" in w and "TEXCOORD_0" in w for w in asset.warnings)
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    scene = Scene()
    add_gltf(scene, asset)
    assert scene.texture_sets[1].base_color_texture.texcoord == 0


def test_copies_of_an_asset_with_a_missing_image_share_its_texture_set():
    """A missing image's neutral texel is made once per asset and slot: 50 copies share one
    texture set and draw instanced (found in review: a new texel per copy made 50 sets)."""
    b = _triangle(material=0)
    uv = b.accessor(np.array([[0, 0], [1, 0], [0, 1]], np.float32), 5126, "VEC2")
    b.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = uv
    b.doc["images"] = [{"uri": "missing.png"}]
    b.doc["textures"] = [{"source": 0}]
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}},
                           "normalTexture": {"index": 0}}]
    asset = _load(b.finish())
    assert asset.images[0].fallback
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    scene = Scene()
    for _ in range(50):
        add_gltf(scene, asset)
    assert scene.object_count == 50 and len(scene.texture_sets) == 2 and (scene.texset_ids == 1).all()
    ts = scene.texture_sets[1]
    assert ts.base_color_texture.texture.image.tolist() == [[[255, 255, 255, 255]]]  # neutral per slot
    assert ts.normal_texture.texture.image.tolist() == [[[128, 128, 255, 255]]]


def test_skinned_positions_are_at_the_rest_morph_weights():
    """gltf.skinned_positions gives the default pose a renderer draws: at the node's (else the
    mesh's) rest morph weights, then moved by the node (found in review: the weights were left out,
    1 m off the drawn pose)."""
    from prepass.assets.gltf import skinned_positions

    b = _triangle()
    target = b.accessor(np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1]], np.float32), 5126, "VEC3", bounds=True)
    b.doc["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": target}]
    b.doc["meshes"][0]["weights"] = [0.5]
    b.doc["nodes"][0]["translation"] = [2.0, 0.0, 0.0]
    asset = _load(b.finish())
    (got,) = skinned_positions(asset, 0)
    np.testing.assert_allclose(got, TRI + (2.0, 0.0, 0.5), atol=1e-6)
    b.doc["nodes"][0]["weights"] = [1.0]  # the node's weights win over the mesh's
    (got,) = skinned_positions(_load(b.finish()), 0)
    np.testing.assert_allclose(got, TRI + (2.0, 0.0, 1.0), atol=1e-6)


def test_a_spot_cone_too_narrow_for_float32_is_widened_not_refused(tmp_path):
    """A valid file's 0.0002 rad cone (cosines one float32 number) was refused by add_spots
    (found in review): the loader widens it to MIN_SPOT_OUTER_DEG, and a pair of angles whose
    cosines coincide gets an inner angle of 0."""
    import json

    from prepass.assets.gltf_scene import MIN_SPOT_OUTER_DEG, scene_from_gltf

    for outer, inner in ((0.0002, 0.0), (0.2, 0.19999)):
        g = {"asset": {"version": "2.0"}, "extensionsUsed": ["KHR_lights_punctual"],
             "extensions": {"KHR_lights_punctual": {"lights": [
                 {"type": "spot", "spot": {"innerConeAngle": inner, "outerConeAngle": outer}, "intensity": 50}]}},
             "nodes": [{"extensions": {"KHR_lights_punctual": {"light": 0}}}], "scenes": [{"nodes": [0]}], "scene": 0}
        p = tmp_path / f"spot_{outer}.gltf"
        p.write_text(json.dumps(g))
        spot = scene_from_gltf(str(p), (64, 48)).scene.lights.spot
        lo, hi = np.float32(spot["cos_outer"][0]), np.float32(spot["cos_inner"][0])
        assert lo < hi
        if outer == 0.0002:
            assert np.isclose(np.degrees(np.arccos(spot["cos_outer"][0])), MIN_SPOT_OUTER_DEG)
        else:
            assert np.isclose(np.arccos(spot["cos_outer"][0]), 0.2)  # distinct cosines: kept


def test_float32_cone_keeps_the_cosines_apart():
    from prepass.assets.gltf_scene import MIN_SPOT_OUTER_DEG, _float32_cone

    assert _float32_cone(10.0, 20.0) == (10.0, 20.0)
    assert _float32_cone(10.0, 10.000001) == (0.0, 10.000001)  # one float32 cosine: inner 0
    assert _float32_cone(0.0, 0.0115) == (0.0, MIN_SPOT_OUTER_DEG)


def test_a_ctx_takes_any_warning_sink():
    """gltf_json.Ctx holds a bound method's owner weakly (no reference cycle with the loader) and any
    other callable as it is: a built-in method, a function (found in review: print and list.append
    were refused with a TypeError)."""
    from prepass.assets.gltf_json import Ctx
    from prepass.assets.gltf import DEFAULT_LIMITS

    got = []
    Ctx("f.gltf", DEFAULT_LIMITS, got.append).warn("a")
    Ctx("f.gltf", DEFAULT_LIMITS, lambda m: got.append(m.upper())).warn("b")

    class Sink:
        def warn(self, msg):
            got.append(msg + "!")

    sink = Sink()
    Ctx("f.gltf", DEFAULT_LIMITS, sink.warn).warn("c")
    assert got == ["a", "B", "c!"]


def test_buffer_data_past_byte_length_is_not_the_buffers(tmp_path):
    """A buffer's data may run past its byteLength — one .bin shared by buffers of different lengths,
    as Khronos' SimpleMaterial sample has it, or a data URI with trailing bytes: the buffer is its first
    byteLength bytes (found in a glTF journey: refused); data shorter than byteLength is an error."""
    import base64

    from prepass.assets.gltf import load_gltf

    doc = _triangle().finish()
    raw = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    n = len(raw)
    (tmp_path / "shared.bin").write_bytes(raw + b"\x7f" * 36)  # 36 bytes of something else after it
    doc["buffers"] = [{"byteLength": n, "uri": "shared.bin"}, {"byteLength": n + 36, "uri": "shared.bin"}]
    (tmp_path / "t.gltf").write_text(json.dumps(doc))
    reads = []
    real = Path.read_bytes

    def counted(self):
        reads.append(self.name)
        return real(self)

    import unittest.mock

    with unittest.mock.patch.object(Path, "read_bytes", counted):
        asset = load_gltf(tmp_path / "t.gltf")
    np.testing.assert_array_equal(asset.meshes[0][0].mesh.positions, TRI)
    assert reads.count("shared.bin") == 1  # read once for both buffers (found in review: once per buffer)
    doc["buffers"] = [{"byteLength": n, "uri": "data:application/octet-stream;base64,"
                       + base64.b64encode(raw + b"\0\0\0\0").decode()}]
    np.testing.assert_array_equal(_load(doc).meshes[0][0].mesh.positions, TRI)
    doc["buffers"] = [{"byteLength": n + 1, "uri": "data:application/octet-stream;base64,"
                       + base64.b64encode(raw).decode()}]
    err = _err(doc)
    assert err.json_path == "/buffers/0/byteLength" and f"byteLength {n + 1} is more than the data holds ({n} " \
                                                        "bytes)" in str(err)


def test_a_non_indexed_primitive_counts_vertices_in_its_warning(caplog):
    import logging

    b = Builder()
    pos = b.accessor(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32), 5126, "VEC3", bounds=True)
    b.mesh({"POSITION": pos})
    with caplog.at_level(logging.WARNING, logger="prepass.gltf"):
        _load(b.finish())
    assert any("4 vertices (no indices) is not a multiple of 3; the last 1 are dropped" in r.getMessage()
               for r in caplog.records)
