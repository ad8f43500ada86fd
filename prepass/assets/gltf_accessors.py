"""glTF buffers, buffer views and accessors: parsed, bounds-checked, then decoded with numpy.

Part of the glTF loader (:mod:`prepass.assets.gltf`). The order is always
*check, then slice*: every ``count``/``byteOffset``/``byteStride`` is compared,
in Python integers (no overflow), with the buffer view and buffer lengths and
with :attr:`GltfLimits.accessor_bytes` before a single numpy array is made, so
no size written in a file can drive an allocation.

Decoding: :meth:`AccessorStore.raw` gives the stored components,
``(count, components)`` in the file's component type, with sparse substitution
applied (matrices are flattened column-major, column padding dropped);
:meth:`AccessorStore.floats` converts to float32, normalised integers mapped
per the glTF rules (``c / (2^b - 1)`` unsigned, ``max(c / (2^(b-1) - 1), -1)``
signed). Float data is checked for NaN/inf on first decode.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .gltf_json import Node

#: componentType -> (numpy dtype, byte size)
COMPONENTS = {
    5120: (np.dtype("<i1"), 1),  # BYTE
    5121: (np.dtype("<u1"), 1),  # UNSIGNED_BYTE
    5122: (np.dtype("<i2"), 2),  # SHORT
    5123: (np.dtype("<u2"), 2),  # UNSIGNED_SHORT
    5125: (np.dtype("<u4"), 4),  # UNSIGNED_INT
    5126: (np.dtype("<f4"), 4),  # FLOAT
}
COMPONENT_NAMES = {5120: "BYTE", 5121: "UNSIGNED_BYTE", 5122: "SHORT", 5123: "UNSIGNED_SHORT",
                   5125: "UNSIGNED_INT", 5126: "FLOAT"}
#: type -> (columns, rows)
TYPES = {"SCALAR": (1, 1), "VEC2": (1, 2), "VEC3": (1, 3), "VEC4": (1, 4),
         "MAT2": (2, 2), "MAT3": (3, 3), "MAT4": (4, 4)}
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963


def element_layout(component_type: int, type_: str) -> tuple[int, int]:
    """(element byte size, column byte stride) with glTF's 4-byte column padding for matrices."""
    cols, rows = TYPES[type_]
    csize = COMPONENTS[component_type][1]
    col = rows * csize
    if cols > 1:
        col = (col + 3) // 4 * 4
    return cols * col, col


@dataclass
class BufferDef:
    index: int
    path: str
    byte_length: int
    uri: str | None
    data: bytes | memoryview | None = None
    unavailable: str | None = None  # why data is None (remote URI, ...)


@dataclass
class ViewDef:
    index: int
    path: str
    buffer: int
    byte_offset: int
    byte_length: int
    byte_stride: int | None
    target: int | None
    accessor_users: int = 0
    role: str | None = None  # "vertex", "index" or "other" once used
    vertex_accessors: set = field(default_factory=set)
    warned: bool = False


@dataclass
class SparseDef:
    path: str
    count: int
    indices_view: int
    indices_offset: int
    indices_type: int
    values_view: int
    values_offset: int


@dataclass
class AccessorDef:
    index: int
    path: str
    view: int  # -1: all zeros (or sparse only)
    byte_offset: int
    component_type: int | None  # None: unknown (forward-compatible) value, not decodable
    type: str | None
    normalized: bool
    count: int
    min: tuple | None
    max: tuple | None
    sparse: SparseDef | None
    name: str

    @property
    def decodable(self) -> bool:
        return self.component_type is not None and self.type is not None

    @property
    def components(self) -> int:
        c, r = TYPES[self.type]
        return c * r


def parse_buffer_view(node: Node, index: int, buffers: list[BufferDef]) -> ViewDef:
    buf = node.ref("buffer", len(buffers), "buffer", required=True)
    offset = node.int("byteOffset", 0, minimum=0)
    length = node.int("byteLength", required=True, minimum=1)
    stride = None
    if node.has("byteStride"):
        stride = node.int("byteStride", minimum=4, maximum=252)
        if stride % 4:
            raise node.err("byteStride", f"byteStride {stride} must be a multiple of 4")
    target = node.enum("target", (ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER), what="bufferView target")
    if offset + length > buffers[buf].byte_length:
        key = "byteLength" if offset < buffers[buf].byte_length else "byteOffset"
        raise node.err(key, f"byteOffset {offset} + byteLength {length} exceed buffer {buf}'s byteLength "
                            f"{buffers[buf].byte_length}")
    if stride is not None:
        if target == ELEMENT_ARRAY_BUFFER:
            raise node.err("byteStride", "only buffer views of vertex data may have byteStride (target is 34963)")
        if stride > length:
            raise node.err("byteStride", f"byteStride {stride} is larger than byteLength {length}")
    node.str("name", "")
    return ViewDef(index, node.path, buf, offset, length, stride, target)


def parse_accessor(node: Node, index: int, views: list[ViewDef], limits) -> AccessorDef:
    view = node.ref("bufferView", len(views), "bufferView")
    if node.has("byteOffset") and view < 0:
        raise node.err("byteOffset", "byteOffset needs a bufferView")
    offset = node.int("byteOffset", 0, minimum=0)
    ctype = node.enum("componentType", COMPONENTS, required=True, what="componentType")
    normalized = node.bool("normalized", False)
    count = node.int("count", required=True, minimum=1)
    type_ = node.enum("type", TYPES, required=True, kind="str", what="accessor type")
    name = node.str("name", "")
    if normalized and ctype in (5125, 5126):
        raise node.err("normalized", f"normalized must not be true for {COMPONENT_NAMES[ctype]} components")
    ncomp = None if type_ is None else TYPES[type_][0] * TYPES[type_][1]
    bounds = {}
    for key in ("min", "max"):
        if node.has(key):
            vals = node.numbers(key, ncomp) if ncomp else node.numbers(key, min_len=1, max_len=16)
            if ctype is not None and ctype != 5126 and any(v != int(v) for v in vals):
                raise node.err(key, f"{key} of an integer accessor must hold integers")
            bounds[key] = vals
    acc = AccessorDef(index, node.path, view, offset, ctype, type_, normalized, count,
                      bounds.get("min"), bounds.get("max"), None, name)
    sparse = node.obj("sparse")
    if acc.decodable:
        size, colstride = element_layout(ctype, type_)
        out_bytes = count * ncomp * 4
        if out_bytes > limits.accessor_bytes:
            raise node.err("count", f"count {count} x {ncomp} components decodes to {out_bytes} bytes, over the "
                                    f"limit of {limits.accessor_bytes}")
        csize = COMPONENTS[ctype][1]
        if view >= 0:
            bv = views[view]
            bv.accessor_users += 1
            if offset % csize:
                raise node.err("byteOffset", f"byteOffset {offset} is not a multiple of the component size {csize}")
            if (bv.byte_offset + offset) % csize:
                raise node.err(None, f"bufferView {view} byteOffset {bv.byte_offset} + accessor byteOffset {offset} "
                                     f"is not a multiple of the component size {csize}")
            if type_.startswith("MAT") and csize < 4 and offset % 4:
                raise node.err("byteOffset", "matrix columns must start on 4-byte boundaries")
            stride = bv.byte_stride or size
            if bv.byte_stride is not None and bv.byte_stride < size:
                raise node.err(None, f"bufferView {view} byteStride {bv.byte_stride} is smaller than the element "
                                     f"size {size}")
            if type_.startswith("MAT") and stride % 4 and csize < 4:
                raise node.err(None, "matrix columns must start on 4-byte boundaries (byteStride)")
            cols = TYPES[type_][0]
            last = (cols - 1) * colstride + TYPES[type_][1] * csize  # the last column needs no padding
            end = offset + stride * (count - 1) + last
            if end > bv.byte_length:
                key = "byteOffset" if offset + size > bv.byte_length else None
                raise node.err(key, f"{count} elements of {size} bytes (stride {stride}) from byteOffset {offset} "
                                    f"need {end} bytes; bufferView {view} has {bv.byte_length}")
    if sparse is not None:
        acc.sparse = _parse_sparse(sparse, acc, views)
    return acc


def _parse_sparse(node: Node, acc: AccessorDef, views: list[ViewDef]) -> SparseDef:
    count = node.int("count", required=True, minimum=1)
    if count > acc.count:
        raise node.err("count", f"sparse count {count} is larger than the accessor's count {acc.count}")
    ind = node.obj("indices", required=True)
    val = node.obj("values", required=True)
    iview = ind.ref("bufferView", len(views), "bufferView", required=True)
    ioff = ind.int("byteOffset", 0, minimum=0)
    itype = ind.enum("componentType", (5121, 5123, 5125), required=True, what="sparse indices componentType")
    if itype is None:
        raise ind.err("componentType", "sparse indices must be UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT")
    vview = val.ref("bufferView", len(views), "bufferView", required=True)
    voff = val.int("byteOffset", 0, minimum=0)
    for sub, v in ((ind, iview), (val, vview)):
        bv = views[v]
        if bv.byte_stride is not None:
            raise sub.err("bufferView", f"bufferView {v} has byteStride; sparse data must be tightly packed")
        if bv.target is not None:
            raise sub.err("bufferView", f"bufferView {v} of sparse data must not have a target")
    isize = COMPONENTS[itype][1]
    if ioff % isize or (views[iview].byte_offset + ioff) % isize:
        raise ind.err("byteOffset", f"sparse indices offset is not a multiple of {isize}")
    if ioff + count * isize > views[iview].byte_length:
        raise ind.err("byteOffset", f"{count} sparse indices of {isize} bytes from byteOffset {ioff} do not fit "
                                    f"bufferView {iview} ({views[iview].byte_length} bytes)")
    if acc.decodable:
        size, _ = element_layout(acc.component_type, acc.type)
        csize = COMPONENTS[acc.component_type][1]
        if voff % csize or (views[vview].byte_offset + voff) % csize:
            raise val.err("byteOffset", f"sparse values offset is not a multiple of {csize}")
        if voff + count * size > views[vview].byte_length:
            raise val.err("byteOffset", f"{count} sparse values of {size} bytes from byteOffset {voff} do not fit "
                                        f"bufferView {vview} ({views[vview].byte_length} bytes)")
    return SparseDef(node.path, count, iview, ioff, itype, vview, voff)


class AccessorStore:
    """Decodes accessors on demand (cached), after the structural checks of :func:`parse_accessor`."""

    def __init__(self, ctx, buffers: list[BufferDef], views: list[ViewDef], accessors: list[AccessorDef],
                 zero_fill_bytes: int | None = None):
        self.ctx = ctx
        self.buffers = buffers
        self.views = views
        self.accessors = accessors
        self._raw: dict[int, np.ndarray] = {}
        #: what accessors without a bufferView may decode in all (None: no bound; GltfLimits.zero_fill_bytes)
        self.zero_fill_budget = zero_fill_bytes
        #: accessors that share a buffer-backed POSITION's count (a primitive's attributes and morph
        #: targets; the loader fills it in): their zeros count against a budget 16 × larger, as sparse
        #: morph targets over zeros fan a few bytes of sparse data out to a target's dense offsets
        #: (one budget had refused 30 sparse targets of a 100,000-vertex mesh; none had let 8
        #: primitives sharing one POSITION decode 2.4 GB of 256 zero targets each: both found in review)
        self.tied: set[int] = set()
        self._zero_filled = {False: 0, True: 0}  # bytes decoded so far: untied, tied

    # -- usage rules (which kind of data a buffer view holds) -----------------------
    def use(self, index: int, role: str, path: str) -> AccessorDef:
        """Record that accessor ``index`` is used as ``role`` ("vertex", "index", "other") at ``path``."""
        acc = self.accessors[index]
        if not acc.decodable:
            raise self.ctx.error(path, f"accessor {index} has an unknown componentType or type")
        for v in self._views_of(acc):
            bv = self.views[v]
            if role == "vertex":
                if v == acc.view:
                    bv.vertex_accessors.add(index)
                if v == acc.view and bv.byte_stride is None and len(bv.vertex_accessors) == 2 and not bv.warned:
                    # glTF says byteStride MUST be defined here, but a tightly packed accessor is unambiguous
                    # on the CPU (stride = element size) and Khronos' own Box sample relies on it
                    bv.warned = True
                    self.ctx.warn(f"{path}: bufferView {v} holds several vertex accessors but no byteStride; read "
                                  f"as tightly packed")
                if v == acc.view:
                    stride = bv.byte_stride or element_layout(acc.component_type, acc.type)[0]
                    if (bv.byte_offset + acc.byte_offset) % 4 or stride % 4:
                        raise self.ctx.error(path, f"vertex attribute data must be 4-byte aligned (offset "
                                                   f"{bv.byte_offset + acc.byte_offset}, stride {stride})")
            elif bv.byte_stride is not None:
                # glTF allows byteStride on vertex data only; a stride equal to the element size is
                # still tightly packed (Khronos' Fox sample has such views), anything else is an error
                if v == acc.view:
                    size = element_layout(acc.component_type, acc.type)[0]
                elif v == acc.sparse.indices_view:
                    size = COMPONENTS[acc.sparse.indices_type][1]
                else:
                    size = element_layout(acc.component_type, acc.type)[0]
                if bv.byte_stride != size:
                    raise self.ctx.error(path, f"bufferView {v} has byteStride {bv.byte_stride}; only vertex "
                                               f"attributes may be strided")
                if not bv.warned:
                    bv.warned = True
                    self.ctx.warn(f"{path}: bufferView {v} has byteStride, which only vertex data may have (it "
                                  f"equals the element size, so it is ignored)")
            if v != acc.view:
                continue  # sparse index/value views carry no target
            want = {"vertex": ARRAY_BUFFER, "index": ELEMENT_ARRAY_BUFFER}.get(role)
            if bv.target is not None and want is not None and bv.target != want:
                raise self.ctx.error(path, f"bufferView {v} has target {bv.target}, but is used as {role} data")
            if bv.target is not None and want is None:
                raise self.ctx.error(path, f"bufferView {v} has target {bv.target}; {role} data needs none")
            if bv.role is not None and bv.role != role:
                raise self.ctx.error(path, f"bufferView {v} is used both as {bv.role} and as {role} data")
            bv.role = role
        return acc

    def _views_of(self, acc):
        out = [acc.view] if acc.view >= 0 else []
        if acc.sparse is not None:
            out += [acc.sparse.indices_view, acc.sparse.values_view]
        return out

    def available(self, index: int) -> bool:
        """True when the accessor has data to read: a known format and every buffer behind it
        loaded. An accessor without a bufferView reads as zeros (glTF 2.0, accessor.bufferView:
        "When undefined, the accessor MUST be initialized with zeros"), sparse values over them."""
        acc = self.accessors[index]
        if not acc.decodable:
            return False
        return all(self.buffers[self.views[v].buffer].data is not None for v in self._views_of(acc))

    def zero_filled(self, index: int) -> bool:
        """True for an accessor with neither bufferView nor sparse: all zeros. Where zeros cannot be
        valid data (animation times that must increase, affine inverse bind matrices) the loader
        takes it for a placeholder, as the glTF-Validator's own valid samples use it."""
        acc = self.accessors[index]
        return acc.view < 0 and acc.sparse is None

    # -- decoding ------------------------------------------------------------------
    def _view_bytes(self, v: int, path: str):
        bv = self.views[v]
        buf = self.buffers[bv.buffer]
        if buf.data is None:
            raise self.ctx.error(f"{buf.path}/uri" if buf.uri is not None else buf.path,
                                 f"buffer {bv.buffer} is needed but could not be loaded: {buf.unavailable}")
        return memoryview(buf.data)[bv.byte_offset : bv.byte_offset + bv.byte_length]

    def raw(self, index: int) -> np.ndarray:
        """(count, components) array in the stored component type (read-only, cached)."""
        hit = self._raw.get(index)
        if hit is not None:
            return hit
        acc = self.accessors[index]
        if not acc.decodable:
            raise self.ctx.error(acc.path, "accessor has an unknown componentType or type and cannot be read")
        dtype, csize = COMPONENTS[acc.component_type]
        cols, rows = TYPES[acc.type]
        size, colstride = element_layout(acc.component_type, acc.type)
        if acc.view >= 0:
            data = self._view_bytes(acc.view, acc.path)
            stride = self.views[acc.view].byte_stride or size
            arr = np.ndarray((acc.count, cols, rows), dtype=dtype, buffer=data, offset=acc.byte_offset,
                             strides=(stride, colstride, csize))
            out = np.array(arr.reshape(acc.count, cols * rows))  # copy, column padding dropped
        else:
            tied = index in self.tied
            self._zero_filled[tied] += acc.count * cols * rows * 4
            budget = None if self.zero_fill_budget is None else self.zero_fill_budget * (16 if tied else 1)
            if budget is not None and self._zero_filled[tied] > budget:
                what = "morph targets and attributes without a bufferView" if tied else \
                    "accessors without a bufferView"
                raise self.ctx.error(acc.path, f"{what} decode to {self._zero_filled[tied]} bytes in all (count "
                                               f"{acc.count} here), over the limit of {budget} for data no buffer "
                                               "holds (GltfLimits.zero_fill_bytes)")
            out = np.zeros((acc.count, cols * rows), dtype=dtype)
        if acc.sparse is not None:
            sp = acc.sparse
            idata = self._view_bytes(sp.indices_view, sp.path)
            idx = np.frombuffer(idata, dtype=COMPONENTS[sp.indices_type][0], count=sp.count,
                                offset=sp.indices_offset).astype(np.int64)
            if len(idx) and (idx.max() >= acc.count):
                bad = int(np.argmax(idx >= acc.count))
                raise self.ctx.error(f"{sp.path}/indices", f"sparse index {int(idx[bad])} (entry {bad}) is out of "
                                                           f"range (count {acc.count})")
            if len(idx) > 1 and not (np.diff(idx) > 0).all():
                bad = int(np.argmax(np.diff(idx) <= 0)) + 1
                raise self.ctx.error(f"{sp.path}/indices", f"sparse indices must strictly increase (entry {bad})")
            vdata = self._view_bytes(sp.values_view, sp.path)
            vals = np.ndarray((sp.count, cols, rows), dtype=dtype, buffer=vdata, offset=sp.values_offset,
                              strides=(size, colstride, csize))
            out[idx] = vals.reshape(sp.count, cols * rows)
        if acc.component_type == 5126 and not np.isfinite(out).all():
            bad = int(np.argmax(~np.isfinite(out).all(axis=1)))
            raise self.ctx.error(acc.path, f"element {bad} holds NaN or infinity")
        out.setflags(write=False)
        self._raw[index] = out
        self._check_bounds(acc, out)
        return out

    def _check_bounds(self, acc: AccessorDef, out: np.ndarray) -> None:
        for key, declared in (("min", acc.min), ("max", acc.max)):
            if declared is None or len(declared) != out.shape[1]:
                continue
            actual = out.min(axis=0) if key == "min" else out.max(axis=0)
            dec = np.asarray(declared, dtype=np.float64)
            if acc.component_type == 5126:
                dec = dec.astype(np.float32).astype(np.float64)  # compare at the stored precision
            if not np.array_equal(actual.astype(np.float64), dec):
                self.ctx.warn(f"{acc.path}/{key}: declared {list(declared)} differs from the data "
                              f"{actual.tolist()} (bounds are taken from the data)")

    def floats(self, index: int, rows=None) -> np.ndarray:
        """(count, components) float32, normalised integers mapped to [0, 1] / [-1, 1] — of the
        elements ``rows`` only (an index array; None: all), taken before the conversion."""
        acc = self.accessors[index]
        raw = self.raw(index)
        if rows is not None:
            raw = raw[rows]
        if acc.component_type == 5126:
            return raw.astype(np.float32)
        if not acc.normalized:
            return raw.astype(np.float32)
        bits = COMPONENTS[acc.component_type][1] * 8
        if acc.component_type in (5120, 5122):
            return np.maximum(raw.astype(np.float32) / float(2 ** (bits - 1) - 1), -1.0).astype(np.float32)
        return (raw.astype(np.float64) / float(2**bits - 1)).astype(np.float32)
