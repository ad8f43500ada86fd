"""glTF container and JSON layer: limits, GLB chunks, JSON parsing, typed property reads.

Part of the glTF loader (:mod:`prepass.assets.gltf`). Everything here raises
:class:`~prepass.errors.GltfError` with the JSON Pointer of the problem and
nothing else: the GLB reader checks every length against the bytes actually
present before slicing, the JSON parser rejects a BOM, ``NaN``/``Infinity``
literals, over-deep nesting and over-long documents, and :class:`Node` reads
one property at a time with its type, range and reference checked.
"""

from __future__ import annotations

import json
import math
import struct
import types
import weakref
from dataclasses import dataclass

from ..errors import GltfError

#: the largest finite float32: the renderer's numbers are float32, so a JSON number beyond it is refused
F32_MAX = 3.4028234663852886e38

__all__ = ["GltfLimits", "DEFAULT_LIMITS", "Node", "Ctx", "parse_glb", "parse_json", "escape"]


@dataclass(frozen=True)
class GltfLimits:
    """Caps applied before anything is allocated (all documented in :mod:`prepass.assets.gltf`)."""

    #: size of the .gltf / .glb file itself
    file_bytes: int = 1 << 30
    #: size of the JSON document (the .gltf file, or the GLB JSON chunk)
    json_bytes: int = 64 << 20
    #: nesting depth of JSON objects/arrays (extras included)
    json_depth: int = 64
    #: one external or data-URI resource (a buffer or an image file)
    resource_bytes: int = 1 << 30
    #: all buffers of one asset together
    total_buffer_bytes: int = 2 << 30
    #: items in any one top-level array (nodes, meshes, accessors, materials, ...)
    array_items: int = 1_000_000
    #: primitives summed over all meshes
    primitives: int = 1_000_000
    #: depth of the node hierarchy (a root is depth 1)
    hierarchy_depth: int = 1024
    #: morph targets of one primitive
    morph_targets: int = 256
    #: decoded size of one accessor (count x components x 4 bytes), checked before it is read
    accessor_bytes: int = 256 << 20
    #: decoded size of all accessors without a bufferView together (zeros, sparse values over them):
    #: at most this, or 16 x the file's buffer bytes where that is more — data no buffer holds, so a
    #: few bytes of JSON cannot ask for gigabytes (found in review: 44 s and 3.4 GB from 1.4 KB);
    #: morph targets and attributes beside a POSITION with a bufferView have 16 x that
    zero_fill_bytes: int = 16 << 20
    #: vertex data all primitives decode together (count x components x 4 bytes of every attribute
    #: and morph target, counted per use, before anything is decoded): at most this, or 32 x the
    #: buffers' bytes where more — one accessor used by many primitives, or one target many times,
    #: decodes each time (found in review: a 256 KB file asking for 491 MB of morph targets, 26 s)
    vertex_bytes: int = 64 << 20
    #: pixels of one image (checked from the header, before decoding)
    image_pixels: int = 1 << 26


DEFAULT_LIMITS = GltfLimits()

GLB_MAGIC = 0x46546C67  # b"glTF"
CHUNK_JSON = 0x4E4F534A  # b"JSON"
CHUNK_BIN = 0x004E4942  # b"BIN\0"


def escape(token) -> str:
    """One JSON Pointer reference token (RFC 6901: ``~`` -> ``~0``, ``/`` -> ``~1``)."""
    return str(token).replace("~", "~0").replace("/", "~1")


def parse_glb(data: bytes, limits: GltfLimits, file=None) -> tuple[bytes, bytes | None, list[str]]:
    """Split a GLB file into (JSON bytes, BIN chunk or None, warnings); every length is checked."""
    warnings: list[str] = []

    def fail(msg):
        raise GltfError(f"GLB: {msg}", "", file)

    if len(data) < 12:
        fail(f"unexpected end of header ({len(data)} bytes, the header has 12)")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC:
        fail(f"invalid magic 0x{magic:08x} (expected 0x{GLB_MAGIC:08x}, 'glTF')")
    if version != 2:
        fail(f"unsupported container version {version} (only 2)")
    if length < 20:
        fail(f"declared length {length} is too small (a header and one chunk header take 20 bytes)")
    if length > len(data):
        fail(f"declared length {length} exceeds the file size {len(data)}")
    if length < len(data):
        warnings.append(f"GLB: {len(data) - length} bytes after the declared end ({length}) ignored")
    json_chunk = None
    bin_chunk = None
    offset = 12
    index = 0
    while offset < length:
        if length - offset < 8:
            fail(f"unexpected end of chunk header at byte {offset}")
        clen, ctype = struct.unpack_from("<II", data, offset)
        start = offset + 8
        if clen > length - start:
            fail(f"chunk {index} (type 0x{ctype:08x}) length {clen} at byte {offset} runs past the end ({length})")
        if clen % 4:
            fail(f"chunk {index} (type 0x{ctype:08x}) length {clen} is not a multiple of 4")
        body = data[start : start + clen]
        if index == 0:
            if ctype != CHUNK_JSON:
                fail(f"the first chunk must be JSON, found type 0x{ctype:08x}")
            if clen == 0:
                fail("the JSON chunk is empty")
            json_chunk = body
        elif ctype == CHUNK_JSON:
            fail(f"chunk {index}: a second JSON chunk")
        elif ctype == CHUNK_BIN:
            if bin_chunk is not None:
                fail(f"chunk {index}: a second BIN chunk")
            if index != 1:
                fail(f"chunk {index}: the BIN chunk must be the second chunk")
            bin_chunk = body
        else:
            warnings.append(f"GLB: unknown chunk type 0x{ctype:08x} (chunk {index}) ignored")
        offset = start + clen
        index += 1
    assert json_chunk is not None  # length >= 20 guarantees one chunk was read
    return json_chunk, bin_chunk, warnings


def _reject_constant(name):
    raise ValueError(f"{name} is not valid JSON")


def _depth(doc, limit: int) -> int:
    """Nesting depth of a parsed JSON value, iteratively (no recursion)."""
    stack = [(doc, 1)]
    deepest = 0
    while stack:
        value, d = stack.pop()
        if d > deepest:
            deepest = d
            if deepest > limit:
                return deepest
        if isinstance(value, dict):
            stack.extend((v, d + 1) for v in value.values() if isinstance(v, (dict, list)))
        elif isinstance(value, list):
            stack.extend((v, d + 1) for v in value if isinstance(v, (dict, list)))
    return deepest


def parse_json(raw: bytes, limits: GltfLimits, file=None):
    """Parse a glTF JSON document (UTF-8, no BOM) into Python objects, with the limits applied."""
    if len(raw) > limits.json_bytes:
        raise GltfError(f"JSON is {len(raw)} bytes, over the limit of {limits.json_bytes}", "", file)
    if raw.startswith(b"\xef\xbb\xbf"):
        raise GltfError("invalid JSON: a byte order mark (BOM) at the start is not allowed", "", file)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise GltfError(f"invalid JSON: not UTF-8 ({exc.reason} at byte {exc.start})", "", file) from None
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except RecursionError:
        raise GltfError(f"invalid JSON: nested deeper than {limits.json_depth}", "", file) from None
    except ValueError as exc:  # JSONDecodeError, int digit limit, NaN literals
        raise GltfError(f"invalid JSON: {exc}", "", file) from None
    if not isinstance(doc, dict):
        raise GltfError(f"the document must be a JSON object, not {_kind(doc)}", "", file)
    if _depth(doc, limits.json_depth) > limits.json_depth:
        raise GltfError(f"JSON nested deeper than the limit of {limits.json_depth}", "", file)
    return doc


def _kind(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return "null"


class Ctx:
    """What every reader needs: the file name (for messages), the limits and the warning sink."""

    def __init__(self, file, limits: GltfLimits, warn):
        self.file = file
        self.limits = limits
        # the loader's own method, held weakly: loader → its nodes → ctx → loader was a reference
        # cycle that kept every loaded file's bytes alive until Python's cycle collector ran
        self._warn = weakref.WeakMethod(warn) if isinstance(warn, types.MethodType) else (lambda: warn)

    def warn(self, msg: str) -> None:
        sink = self._warn()
        if sink is not None:  # (none once the loader is gone: nothing is loading)
            sink(msg)

    def error(self, path: str, msg: str) -> GltfError:
        return GltfError(msg, path, self.file)


_MISSING = object()


class Node:
    """A JSON object at a JSON Pointer, read one checked property at a time."""

    __slots__ = ("data", "path", "ctx")

    def __init__(self, data, path: str, ctx: Ctx):
        if not isinstance(data, dict):
            raise ctx.error(path, f"must be an object, not {_kind(data)}")
        self.data = data
        self.path = path
        self.ctx = ctx

    def sub(self, key) -> str:
        return f"{self.path}/{escape(key)}"

    def err(self, key, msg) -> GltfError:
        return self.ctx.error(self.sub(key) if key is not None else self.path, msg)

    def has(self, key) -> bool:
        return key in self.data

    def _get(self, key, required):
        value = self.data.get(key, _MISSING)
        if value is _MISSING:
            if required:
                raise self.ctx.error(self.path, f"property {key!r} must be defined")
            return _MISSING
        return value

    # -- scalars ---------------------------------------------------------------
    def int(self, key, default=None, *, required=False, minimum=None, maximum=None):
        value = self._get(key, required)
        if value is _MISSING:
            return default
        if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
            value = int(value)  # 1.0 is an integer in JSON's data model (the validator agrees)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.err(key, f"must be an integer, not {_kind(value)}")
        if minimum is not None and value < minimum:
            raise self.err(key, f"value {value} is below the minimum {minimum}")
        if maximum is not None and value > maximum:
            raise self.err(key, f"value {value} is above the maximum {maximum}")
        return value

    def num(self, key, default=None, *, required=False, minimum=None, maximum=None, exclusive_minimum=None):
        value = self._get(key, required)
        if value is _MISSING:
            return default
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.err(key, f"must be a number, not {_kind(value)}")
        try:
            value = float(value)
        except OverflowError:
            raise self.err(key, "number out of range") from None
        if not math.isfinite(value):
            raise self.err(key, f"must be finite, got {value}")
        if abs(value) > F32_MAX:
            raise self.err(key, f"value {value:g} does not fit in float32 (|x| ≤ 3.4e38), which the renderer works in")
        if minimum is not None and value < minimum:
            raise self.err(key, f"value {value} is below the minimum {minimum}")
        if maximum is not None and value > maximum:
            raise self.err(key, f"value {value} is above the maximum {maximum}")
        if exclusive_minimum is not None and value <= exclusive_minimum:
            raise self.err(key, f"value {value} must be greater than {exclusive_minimum}")
        return value

    def str(self, key, default=None, *, required=False):
        value = self._get(key, required)
        if value is _MISSING:
            return default
        if not isinstance(value, str):
            raise self.err(key, f"must be a string, not {_kind(value)}")
        return value

    def bool(self, key, default=False):
        value = self._get(key, False)
        if value is _MISSING:
            return default
        if not isinstance(value, bool):
            raise self.err(key, f"must be a boolean, not {_kind(value)}")
        return value

    def enum(self, key, allowed, default=None, *, required=False, kind="int", what=None):
        """An enumerated value; an unknown one is a warning (glTF keeps enums open) and gives None."""
        value = self.int(key, _MISSING, required=required) if kind == "int" else self.str(key, _MISSING, required=required)
        if value is _MISSING:
            return default
        if value not in allowed:
            self.ctx.warn(f"{self.sub(key)}: unknown value {value!r}{' (' + what + ')' if what else ''}")
            return None
        return value

    def ref(self, key, count: int, what: str, *, required=False, default=-1):
        """An index into a top-level array of ``count`` items; -1 when absent."""
        value = self.int(key, _MISSING, required=required)
        if value is _MISSING:
            return default
        if not 0 <= value < count:
            raise self.err(key, f"unresolved reference: {what} {value} (there are {count})")
        return value

    # -- containers ------------------------------------------------------------
    def obj(self, key, *, required=False):
        value = self._get(key, required)
        if value is _MISSING:
            return None
        return Node(value, self.sub(key), self.ctx)

    def arr(self, key, *, required=False, min_items=1, max_items=None):
        value = self._get(key, required)
        if value is _MISSING:
            return None
        if not isinstance(value, list):
            raise self.err(key, f"must be an array, not {_kind(value)}")
        if len(value) < min_items:
            raise self.err(key, f"must have at least {min_items} item(s), has {len(value)}")
        cap = self.ctx.limits.array_items if max_items is None else max_items
        if len(value) > cap:
            raise self.err(key, f"has {len(value)} items, over the limit of {cap}")
        return value

    def objects(self, key, *, required=False):
        """An array of objects as Nodes (each item checked to be an object)."""
        items = self.arr(key, required=required)
        if items is None:
            return []
        base = self.sub(key)
        return [Node(v, f"{base}/{i}", self.ctx) for i, v in enumerate(items)]

    def refs(self, key, count: int, what: str, *, required=False, unique=True, min_items=1):
        items = self.arr(key, required=required, min_items=min_items)
        if items is None:
            return None
        out = []
        seen = set()
        base = self.sub(key)
        for i, v in enumerate(items):
            if isinstance(v, float) and v.is_integer():
                v = int(v)
            if isinstance(v, bool) or not isinstance(v, int):
                raise self.ctx.error(f"{base}/{i}", f"must be an integer index, not {_kind(v)}")
            if not 0 <= v < count:
                raise self.ctx.error(f"{base}/{i}", f"unresolved reference: {what} {v} (there are {count})")
            if unique and v in seen:
                raise self.ctx.error(f"{base}/{i}", f"duplicate {what} {v}")
            seen.add(v)
            out.append(v)
        return out

    def numbers(self, key, length=None, default=None, *, required=False, minimum=None, maximum=None,
                min_len=None, max_len=None):
        """A fixed- (``length``) or bounded-length array of finite numbers, as a tuple of floats."""
        items = self.arr(key, required=required, min_items=0)
        if items is None:
            return default
        n = len(items)
        if length is not None and n != length:
            raise self.err(key, f"must have {length} numbers, has {n}")
        if (min_len is not None and n < min_len) or (max_len is not None and n > max_len):
            raise self.err(key, f"must have {min_len}..{max_len} numbers, has {n}")
        try:  # fast path: plain finite numbers in range
            if all(type(v) is float or type(v) is int for v in items):
                out = [float(v) for v in items]
                if all(math.isfinite(f) and abs(f) <= F32_MAX for f in out) \
                        and (minimum is None or min(out, default=minimum) >= minimum) \
                        and (maximum is None or max(out, default=maximum) <= maximum):
                    return tuple(out)
        except OverflowError:
            pass
        base = self.sub(key)
        out = []
        for i, v in enumerate(items):
            p = f"{base}/{i}"
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise self.ctx.error(p, f"must be a number, not {_kind(v)}")
            try:
                f = float(v)
            except OverflowError:
                raise self.ctx.error(p, "number out of range") from None
            if not math.isfinite(f):
                raise self.ctx.error(p, f"must be finite, got {f}")
            if abs(f) > F32_MAX:
                raise self.ctx.error(p, f"value {f:g} does not fit in float32 (|x| ≤ 3.4e38), which the renderer works in")
            if minimum is not None and f < minimum:
                raise self.ctx.error(p, f"value {f} is below the minimum {minimum}")
            if maximum is not None and f > maximum:
                raise self.ctx.error(p, f"value {f} is above the maximum {maximum}")
            out.append(f)
        return tuple(out)

    def extensions(self) -> dict:
        """The ``extensions`` object (checked: an object of objects), or {}."""
        ext = self.obj("extensions")
        if ext is None:
            return {}
        out = {}
        for name, value in ext.data.items():
            out[name] = Node(value, ext.sub(name), self.ctx)
        return out
