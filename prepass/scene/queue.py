"""RenderQueue: what to draw and in which order — packed 64-bit sort keys (DESIGN §3).

What it owns
------------
One unsigned 64-bit key per visible item; sorting the keys (one ``argsort``)
gives the draw order, and every run of equal (pass, pipeline, mesh) in that
order becomes **one instanced draw** whose instances are the run's objects —
contiguous in the instance buffer, which is written in draw order with a single
upload. Nothing here loops over objects in Python.

Key layout (most significant bit first)::

     63    60 59                 44 43                    24 23                      0
    +--------+---------------------+------------------------+-------------------------+
    |  pass  |  pipeline/material  |          mesh          |     quantized depth     |
    | 4 bits |       16 bits       |        20 bits         |         24 bits         |
    +--------+---------------------+------------------------+-------------------------+
      0–15        0–65 535              0–1 048 575               0–16 777 215

Sorting by the key is sorting lexicographically by (pass, pipeline, mesh,
depth): passes run in order, state changes (pipelines/materials) are minimised,
and depth sits *below* mesh so the instances of one (pipeline, mesh) stay
contiguous — one draw — and are sorted by depth inside the run.

Depth quantisation (``quantize_depth``): the camera has no far plane (infinite
reverse-Z), so depth is not scaled into a range; instead the key takes the top
24 of the 31 magnitude bits of the float32 view distance (−z_view), i.e. its 8
exponent bits and 16 mantissa bits. That is monotonic over the whole float
range with a relative resolution of 2⁻¹⁶ (1.5e-5) at any distance. Items behind
the camera (distance ≤ 0) get 0. Opaque buckets sort **front to back**
(increasing distance: early depth rejection); ``back_to_front=True`` (for
blended passes) stores the complement (2²⁴ − 1 − q) so far items come first.
Items whose keys are equal (same bucket and depth quantum) come out in an
unspecified but deterministic order (``stable=True`` keeps input order).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

#: (shift, bits) of every key field, most significant first
FIELDS: dict[str, tuple[int, int]] = {
    "pass": (60, 4),
    "pipeline": (44, 16),
    "mesh": (24, 20),
    "depth": (0, 24),
}
PASS_SHIFT, PASS_BITS = FIELDS["pass"]
PIPELINE_SHIFT, PIPELINE_BITS = FIELDS["pipeline"]
MESH_SHIFT, MESH_BITS = FIELDS["mesh"]
DEPTH_SHIFT, DEPTH_BITS = FIELDS["depth"]
DEPTH_MAX = (1 << DEPTH_BITS) - 1
#: the bucket (pass, pipeline, mesh) of a key is ``key >> BUCKET_SHIFT``
BUCKET_SHIFT = MESH_SHIFT


def field_mask(name: str) -> np.uint64:
    """The bits of one key field, in place (e.g. ``field_mask('mesh')``)."""
    shift, bits = FIELDS[name]
    return np.uint64(((1 << bits) - 1) << shift)


def _field(values, name: str, n: int | None) -> np.ndarray:
    """Validate one integer field (scalar broadcast or array) → uint64."""
    shift, bits = FIELDS[name]
    a = np.asarray(values)
    if a.size and a.dtype != np.bool_ and not np.issubdtype(a.dtype, np.integer):
        raise ParameterError(f"{name} ids must be integers, got dtype {a.dtype}")
    if a.size:
        lo, hi = int(a.min()), int(a.max())
        if lo < 0 or hi >= (1 << bits):
            raise ParameterError(f"{name} ids must lie in [0, {(1 << bits) - 1}] ({bits} bits of the sort key), "
                                 f"got range [{lo}, {hi}]")
    a = a.astype(np.uint64)
    if n is not None and a.ndim == 0:
        a = np.full(n, a, np.uint64)
    return a


def pack_keys(pass_ids, pipeline_ids, mesh_ids, depth) -> np.ndarray:
    """uint64 keys from the four fields (each a scalar or an array; arrays must agree in
    length). ``depth`` is the quantized field (see ``quantize_depth``). Raises
    ParameterError naming the field when a value does not fit its bits."""
    lengths = {len(np.atleast_1d(v)) for v in (pass_ids, pipeline_ids, mesh_ids, depth) if np.ndim(v)}
    if len(lengths) > 1:
        raise ParameterError(f"key fields have different lengths {sorted(lengths)}")
    n = lengths.pop() if lengths else None
    key = _field(pass_ids, "pass", n) << np.uint64(PASS_SHIFT)
    key = key | (_field(pipeline_ids, "pipeline", n) << np.uint64(PIPELINE_SHIFT))
    key |= _field(mesh_ids, "mesh", n) << np.uint64(MESH_SHIFT)
    key |= _field(depth, "depth", n)
    return key


def unpack_keys(keys) -> dict[str, np.ndarray]:
    """The fields of packed keys: {'pass', 'pipeline', 'mesh', 'depth'} → int64 arrays."""
    k = np.asarray(keys, dtype=np.uint64)
    return {name: ((k >> np.uint64(shift)) & np.uint64((1 << bits) - 1)).astype(np.int64)
            for name, (shift, bits) in FIELDS.items()}


def quantize_depth(view_depth, back_to_front=False) -> np.ndarray:
    """24-bit depth field (uint64) from view distances (−z_view, > 0 in front of the camera):
    the top 24 magnitude bits of the float32 distance (monotonic, relative step 2⁻¹⁶);
    distances ≤ 0 → 0. ``back_to_front`` (bool or per-item bools) complements the field."""
    d = np.asarray(view_depth, dtype=np.float64)
    if d.size and not np.isfinite(d).all():
        raise ParameterError("view_depth must be finite")
    # clipped first: no overflow to inf; + 0.0 turns −0.0 (a distance of exactly zero, which clip
    # keeps) into +0.0, whose bits are 0 (−0.0's sign bit became 2²⁴, past the field: found in review)
    f = (np.clip(d, 0.0, 3.4e38) + 0.0).astype(np.float32)
    # (reshaped: ascontiguousarray makes a 0-d array 1-d, and a scalar came back as a 1-element array)
    q = (np.ascontiguousarray(f).view(np.uint32) >> np.uint32(7)).astype(np.uint64).reshape(f.shape)
    if np.ndim(back_to_front) == 0:
        if back_to_front:
            q = np.uint64(DEPTH_MAX) - q
    else:
        b = np.asarray(back_to_front, np.bool_)
        q = np.where(b, np.uint64(DEPTH_MAX) - q, q)
    return q


def view_depths(view, centres, soa: bool = False) -> np.ndarray:
    """Distance along the view direction (−z_view) of world points under the world → view
    matrix ``view`` (column vectors): ``centres`` (N, 3), or (3, N) rows x, y, z with ``soa=True``
    (e.g. ``SpatialGraph.world_centres``)."""
    v = np.asarray(view, np.float64)
    c = np.asarray(centres, np.float64)
    if soa:
        if c.ndim != 2 or c.shape[0] != 3:
            raise ParameterError(f"soa centres must have shape (3, N), got {c.shape}")
        x, y, z = c
    else:
        if c.ndim != 2 or c.shape[1] != 3:
            raise ParameterError(f"centres must have shape (N, 3), got {c.shape}")
        x, y, z = c[:, 0], c[:, 1], c[:, 2]
    d = x * -v[2, 0]
    d -= y * v[2, 1]
    d -= z * v[2, 2]
    d -= v[2, 3]
    return d


def _runs(bucket_sorted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(starts, counts) of the runs of equal values of a sorted array."""
    n = len(bucket_sorted)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    brk = np.empty(n, np.bool_)
    brk[0] = True
    np.not_equal(bucket_sorted[1:], bucket_sorted[:-1], out=brk[1:])
    starts = np.flatnonzero(brk)
    counts = np.diff(np.append(starts, n))
    return starts, counts


@dataclass
class QueueStats:
    """Statistics of the last ``RenderQueue.build``: ``items`` sorted, ``draws`` emitted."""

    items: int = 0
    draws: int = 0
    time_ms: float = 0.0


class RenderQueue:
    """Builds sorted, instanced draw lists from packed keys (see the module docstring)."""

    def __init__(self):
        self.stats = QueueStats()
        self.keys = np.zeros(0, np.uint64)  # keys of the last build, in draw order
        self.draw_passes = np.zeros(0, np.int64)  # pass of each draw row of the last build

    def build(self, visible, pipeline_ids, mesh_ids, view_depth, pass_id=0, back_to_front=False,
              stable: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Sort the visible objects and group them into instanced draws.

        ``visible``: object indices (e.g. ``SpatialGraph.cull``), or None for all objects.
        ``pipeline_ids``, ``mesh_ids``, ``view_depth`` (−z_view, see ``view_depths``) and
        ``pass_id`` / ``back_to_front`` are **per object** (indexed by ``visible``) or scalars.

        Returns ``(order, draws)``: ``order`` — the object indices in draw order
        (``visible[argsort(keys)]``; write the instance buffer in this order) — and ``draws``,
        int64 rows (pipeline_id, mesh_id, first_instance, instance_count), one per run of equal
        (pass, pipeline, mesh), in key order (``draw_passes`` holds each row's pass)."""
        t0 = time.perf_counter()
        if visible is None:
            n_obj = max((len(a) for a in (pipeline_ids, mesh_ids, view_depth) if np.ndim(a)), default=0)
            vis = np.arange(n_obj)
        else:
            vis = np.asarray(visible)
            if vis.size and (vis.dtype == np.bool_ or not np.issubdtype(vis.dtype, np.integer)):
                raise ParameterError(f"visible must be integer object indices, got dtype {vis.dtype}")
            vis = vis.astype(np.int64, copy=False).reshape(-1)

        def per_item(a, name):
            a = np.asarray(a)
            if a.ndim == 0:
                return a
            if vis.size and (vis.min() < 0 or vis.max() >= len(a)):
                raise ParameterError(f"visible holds indices outside the {len(a)} entries of {name}")
            return a[vis]

        depth = quantize_depth(per_item(view_depth, "view_depth"), per_item(back_to_front, "back_to_front"))
        if depth.ndim == 0:
            depth = np.full(len(vis), depth, np.uint64)
        keys = pack_keys(per_item(pass_id, "pass_id"), per_item(pipeline_ids, "pipeline_ids"),
                         per_item(mesh_ids, "mesh_ids"), depth)
        if keys.ndim == 0:
            keys = np.full(len(vis), keys, np.uint64)
        o = np.argsort(keys, kind="stable" if stable else None)
        order = vis[o]
        ks = keys[o]
        bucket = ks >> np.uint64(BUCKET_SHIFT)
        starts, counts = _runs(bucket)
        b = bucket[starts]
        draws = np.empty((len(starts), 4), np.int64)
        draws[:, 0] = (b >> np.uint64(PIPELINE_SHIFT - MESH_SHIFT)) & np.uint64((1 << PIPELINE_BITS) - 1)
        draws[:, 1] = b & np.uint64((1 << MESH_BITS) - 1)
        draws[:, 2] = starts
        draws[:, 3] = counts
        self.keys = ks
        self.draw_passes = (b >> np.uint64(PASS_SHIFT - MESH_SHIFT)).astype(np.int64)
        self.stats = QueueStats(len(order), len(draws), (time.perf_counter() - t0) * 1e3)
        return order, draws


def build_draws(mesh_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Foundation API, on top of the keys: every object, sorted *stably* by ``mesh_ids``
    (any non-negative integers below 2³⁶: they fill the key's pipeline and mesh fields).
    Returns (order, rows) with rows (mesh_id, first_instance, instance_count), int64."""
    ids = np.asarray(mesh_ids).reshape(-1)
    n = len(ids)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros((0, 3), np.int64)
    if ids.dtype == np.bool_ or not np.issubdtype(ids.dtype, np.integer):
        raise ParameterError(f"mesh_ids must be integers, got dtype {ids.dtype}")
    lo, hi = int(ids.min()), int(ids.max())
    if lo < 0 or hi >= 1 << (PIPELINE_BITS + MESH_BITS):
        raise ParameterError(f"mesh_ids must lie in [0, 2**{PIPELINE_BITS + MESH_BITS}), got [{lo}, {hi}]")
    ids = ids.astype(np.int64)
    mesh_mask = (1 << MESH_BITS) - 1
    if n <= DEPTH_MAX + 1:
        # ties broken by the object index in the depth field: unique keys, so the (fast,
        # unstable) default sort gives exactly the stable order
        keys = pack_keys(0, ids >> MESH_BITS, ids & mesh_mask, np.arange(n, dtype=np.uint64))
        order = np.argsort(keys)
    else:
        keys = pack_keys(0, ids >> MESH_BITS, ids & mesh_mask, 0)
        order = np.argsort(keys, kind="stable")
    bucket = keys[order] >> np.uint64(BUCKET_SHIFT)
    starts, counts = _runs(bucket)
    rows = np.stack([bucket[starts].astype(np.int64), starts, counts], axis=1)
    return order, rows
