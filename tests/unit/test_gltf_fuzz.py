"""Fuzzing the glTF loader with hypothesis: random GLB headers and chunk lengths, and random accessor
/ buffer-view fields (count, byteOffset, componentType, type, byteStride, sparse counts, ...) on a small
valid file. Only two outcomes are allowed: success or a GltfError from one of the loader's checks (not
its internal-error safety net), and no load may allocate more than 48 MiB (tracemalloc)."""

from __future__ import annotations

import json
import struct
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

pytest.importorskip("hypothesis", reason="hypothesis is not installed (pip install -e .[test])")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from prepass.assets.gltf import GltfLimits, parse_gltf  # noqa: E402
from prepass.errors import GltfError  # noqa: E402

from .test_gltf import TRI, Builder  # noqa: E402

# ---------------------------------------------------------------------------------------------


FUZZ = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None)
SMALL = GltfLimits(accessor_bytes=1 << 20, resource_bytes=1 << 20, image_pixels=1 << 16)
U32 = st.one_of(st.integers(0, 64), st.integers(0, 2**32 - 1), st.sampled_from([0xFFFFFFFF, 0x7FFFFFFF, 0x80000000]))


def _base_glb() -> bytes:
    b = Builder()
    pos = b.accessor(TRI, 5126, "VEC3", bounds=True)
    idx = b.accessor(np.array([0, 1, 2]), 5123, "SCALAR")
    b.mesh({"POSITION": pos}, indices=idx)
    return b.glb()


BASE_GLB = _base_glb()


def _fuzz_load(data: bytes, glb=None):
    tracemalloc.start()
    try:
        try:
            parse_gltf(data, glb=glb, limits=SMALL)
        except GltfError as exc:
            assert isinstance(exc.json_path, str)
            assert "internal error" not in str(exc), str(exc)  # a check must have caught it first
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 48 << 20, f"{peak} bytes allocated"


@FUZZ
@given(magic=st.one_of(st.just(0x46546C67), U32), version=st.one_of(st.just(2), U32),
       length=st.one_of(st.just(None), U32), c0len=st.one_of(st.just(None), U32),
       c0type=st.one_of(st.just(None), U32), c1len=st.one_of(st.just(None), U32),
       c1type=st.one_of(st.just(None), U32), cut=st.one_of(st.just(None), st.integers(0, len(BASE_GLB))),
       tail=st.binary(max_size=24))
def test_fuzz_glb_headers(magic, version, length, c0len, c0type, c1len, c1type, cut, tail):
    data = bytearray(BASE_GLB)
    struct.pack_into("<II", data, 0, magic, version)
    if length is not None:
        struct.pack_into("<I", data, 8, length)
    j = struct.unpack_from("<I", data, 12)[0]
    if c0len is not None:
        struct.pack_into("<I", data, 12, c0len)
    if c0type is not None:
        struct.pack_into("<I", data, 16, c0type)
    if c1len is not None:
        struct.pack_into("<I", data, 20 + j, c1len)
    if c1type is not None:
        struct.pack_into("<I", data, 24 + j, c1type)
    data = bytes(data[:cut] if cut is not None else data) + tail
    _fuzz_load(data, glb=True)


# mostly plausible values (so the checks behind the first ones run too), some wild ones
INTS = st.one_of(st.integers(0, 40), st.integers(0, 12).map(lambda k: 4 * k),
                 st.sampled_from([-1, 2**31 - 1, 2**32, 2**53, 2**63]), st.integers(-(2**63), 2**64))
JUNK = st.one_of(st.none(), st.booleans(), st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=4),
                 st.lists(st.integers(-2, 4), max_size=3))
CTYPE = st.one_of(st.sampled_from([5120, 5121, 5122, 5123, 5125, 5126]), INTS)
ATYPE = st.one_of(st.sampled_from(["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"]), st.text(max_size=5))
BOUND = st.lists(st.one_of(st.integers(-5, 5), st.floats(-1e3, 1e3, width=32)), min_size=1, max_size=5)
SPARSE = st.fixed_dictionaries({
    "count": INTS,
    "indices": st.fixed_dictionaries({"bufferView": st.integers(0, 5)},
                                     optional={"byteOffset": INTS, "componentType": CTYPE}),
    "values": st.fixed_dictionaries({"bufferView": st.integers(0, 5)}, optional={"byteOffset": INTS}),
})
ACCESSOR = st.fixed_dictionaries({}, optional={
    "count": INTS, "byteOffset": INTS, "componentType": CTYPE, "type": ATYPE,
    "normalized": st.one_of(st.booleans(), JUNK), "bufferView": st.one_of(st.integers(-1, 5), INTS, JUNK),
    "sparse": st.one_of(SPARSE, JUNK), "min": BOUND, "max": BOUND,
})
VIEW = st.fixed_dictionaries({}, optional={"byteStride": INTS, "byteOffset": INTS, "byteLength": INTS,
                                           "target": st.one_of(st.sampled_from([34962, 34963]), INTS)})


def _base_doc() -> dict:
    b = Builder()
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    pos = b.accessor(quad, 5126, "VEC3", bounds=True)
    uv = b.accessor(quad[:, :2], 5126, "VEC2")
    idx = b.accessor(np.array([0, 1, 2, 0, 2, 3]), 5123, "SCALAR")
    iv = b.view(np.array([1, 3], "<u2").tobytes())
    vv = b.view(np.array([[0, 0, 9], [0, 0, 7]], "<f4").tobytes())
    b.doc["accessors"][pos]["sparse"] = {"count": 2, "indices": {"bufferView": iv, "componentType": 5123},
                                         "values": {"bufferView": vv}}
    b.doc["accessors"][pos]["max"] = [1, 1, 9]
    b.mesh({"POSITION": pos, "TEXCOORD_0": uv}, indices=idx)
    return b.finish()


BASE_DOC = _base_doc()
assert parse_gltf(json.dumps(BASE_DOC).encode()).meshes[0][0].mesh.vertex_count == 6


@FUZZ
@given(which=st.integers(0, 2), fields=ACCESSOR, view=st.integers(0, 4), vfields=st.one_of(st.just({}), VIEW),
       drop=st.lists(st.sampled_from(["count", "componentType", "type", "bufferView", "sparse"]), max_size=2))
def test_fuzz_accessor_fields(which, fields, view, vfields, drop):
    doc = json.loads(json.dumps(BASE_DOC))
    acc = doc["accessors"][which]
    acc.update(fields)
    for k in drop:
        acc.pop(k, None)
    doc["bufferViews"][view].update(vfields)
    _fuzz_load(json.dumps(doc).encode())
