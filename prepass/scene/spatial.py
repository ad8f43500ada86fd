"""SpatialGraph: what is visible — world bounds, frustum culling and spatial queries (DESIGN §3).

What it owns
------------
Per object (one row each, in the caller's object order):

* the **local** bounds: a bounding sphere (centre (N, 3), radius (N,)) and an AABB
  (min/max (N, 3)), usually taken from ``Mesh.bounding_sphere`` / ``Mesh.aabb``
  (``append_meshes`` / ``from_meshes``);
* the **world** bounds derived from the objects' world matrices by ``update``
  (vectorised, in blocks of 4096 objects): sphere centre ``M·c`` and radius
  ``r × s`` with s ≥ the largest stretch of M's 3×3 (its spectral norm: ``stretch_bound``,
  exact where the columns are orthogonal — rotation and per-axis scale — and an upper
  bound under shear, e.g. a turned child of a non-uniformly scaled parent), so the
  sphere contains the transformed sphere under any affine map; and, when
  constructed with ``aabbs=True``, the world AABB by the ``|M|·extent`` trick
  (centre ``M·c``, half-extent ``|M₃ₓ₃|·e``: the exact box of the transformed
  local box). AABBs are off by default: culling and queries use the spheres, and
  the extra product costs ~0.5 ms per update at 10,000 objects;
* a bounding-volume hierarchy over the world spheres, used automatically for
  large counts (below).

World sphere centres are stored structure-of-arrays, (3, N) float64
(``world_centres``), so the culling loop runs over contiguous rows.

Culling
-------
``frustum_planes(view_proj)`` extracts the clip planes of a WebGPU projection
(clip-space depth in [0, w]) as rows (nx, ny, nz, d), normalised, with
``n·x + d ≥ 0`` inside: left, right, bottom, top, then the two depth planes.
For prepass's **infinite reverse-Z** camera the depth = 0 plane (infinity) is
degenerate (its normal is zero) and is dropped, so a camera gives **five**
planes — near, and no far plane: everything in front of the camera inside the
side planes is visible however far. Finite projections (spot-light frusta,
orthographic light views) keep both depth planes (six).

``cull(planes)`` / ``query_frustum(planes)`` return the indices (ascending) of
objects whose world sphere is not entirely outside any plane:
``n·c + d ≥ −r`` for every plane (conservative: a sphere near a frustum corner
may pass). ``query_sphere(centre, radius)`` returns the objects whose world
sphere intersects the given sphere (``|c − q| ≤ r + R``). ``cull`` records
``stats`` (objects, objects tested exactly, visible, BVH boxes tested, wall
time, method); the queries do not (they serve shadow caching: "which objects
are inside this light's frustum/sphere").

BVH
---
An implicit linear BVH: objects sorted by the 30-bit Morton code of their world
centres, cut into leaves of ``LEAF_SIZE`` consecutive objects, and a complete
binary tree of axis-aligned boxes over the leaves (level arrays, each built from
the one below with one ``minimum``/``maximum``). Boxes enclose the objects'
world spheres. A query walks it level by level (one vectorised step per level):
boxes outside a plane are dropped, boxes inside every plane accept their whole
object range, and only the objects of leaves that straddle a plane are tested
exactly — with the same arithmetic as the brute-force test, so the results are
identical (boxes are classified with a small conservative margin; anything near
the margin is decided by the exact per-object test). After ``update`` the BVH is
refitted (new boxes, same order) when next used, and rebuilt (re-sorted) when
refitting has loosened the boxes to more than ``REBUILD_GROWTH`` × their size
at the last build. A uniform grid was not chosen: the camera frustum has no far
plane, so its bounding box is unbounded and a grid cannot bound the cells to visit.

``accel="auto"`` (the default) picks per query, from the measured crossover of
this machine (``benchmarks/scene_cpu.py --crossover``; 2-core Xeon, numpy 2.4,
unit cubes on a field, best of 5, ms)::

    objects   wide frustum (85 % seen)    narrow (7 %)       sphere query (~0.3 %)
              brute   bvh  refit+bvh      brute   bvh        brute   bvh
     10,000   0.106  0.377   0.898        0.105  0.332       0.040  0.214
     30,000   0.287  0.635   1.516        0.286  0.512       0.106  0.264
    100,000   1.277  1.559   8.198        1.335  0.971       0.513  0.631
    300,000   6.287  4.299  36.592        6.423  2.047       2.133  0.580
  1,000,000  21.573 13.596  91.629       21.929  5.394       7.788  0.842

so: a **current** BVH (bounds unchanged since it was fitted — static scenes, or
after an explicit ``bvh()`` call) is used from ``BVH_MIN_OBJECTS`` = 100,000
objects, and ``cull`` fits one when no bound changed since the previous cull (a
static scene: fitted once, then current; the renderers update only the bounds of
objects whose tree nodes were recomputed, SceneTree.stamps); when the bounds changed since the last fit, the refit alone costs more
than a brute-force pass at every count measured, so one query never pays it
(``BVH_MIN_OBJECTS_MOVING`` = never). A caller that runs many queries per frame
on moving objects (shadow caching: one per light) calls ``bvh()`` once after
``update``; the queries then find it current.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .tree import _expand_ranges  # the same vectorised arange-concatenation the tree uses

#: objects per BVH leaf
LEAF_SIZE = 64
#: crossover (objects) from which a *current* BVH beats brute force (measured, see docstring)
BVH_MIN_OBJECTS = 100_000
#: crossover when the BVH must be refitted first (bounds changed since the last fit): never
BVH_MIN_OBJECTS_MOVING: int | None = None
#: query_frusta tests about this many (frustum, object) pairs at a time: its float64 temporaries stay
#: in cache (2·10⁶ pairs a chunk had made it 2× slower than one query per frustum at 10⁴ objects)
QUERY_PAIRS_PER_CHUNK = 65_536
#: above this many objects query_frusta runs one query per frustum (measured, 4–160 frusta: batched
#: takes 0.2–0.3× the time at 65 objects, 0.6–0.9× at 1,000; from 3,000 on 0.8–1.9×, neither ahead)
QUERY_BATCH_MAX_OBJECTS = 2_000
#: rebuild (re-sort) instead of refitting once the summed leaf extents grew by this factor
REBUILD_GROWTH = 2.0

_BLOCK = 4096  # objects per block of the world-bounds update
_TOL = 1e-9  # relative margin of the conservative box classification


def frustum_planes(view_proj) -> np.ndarray:
    """(P, 4) float64 normalised planes (nx, ny, nz, d), inside where n·x + d ≥ 0, of the
    clip volume −w ≤ x, y ≤ w, 0 ≤ z ≤ w of ``view_proj`` (column vectors, clip = VP @ x).

    Order: left, right, bottom, top, then the depth planes z ≥ 0 and z ≤ w. A depth
    plane whose normal vanishes is dropped — the z ≥ 0 plane (at infinity) of the infinite
    reverse-Z projection — so the prepass camera gives 5 planes and finite projections 6."""
    m = np.asarray(view_proj, dtype=np.float64)
    if m.shape != (4, 4) or not np.isfinite(m).all():
        raise ParameterError(f"view_proj must be a finite 4×4 matrix, got shape {np.shape(view_proj)}")
    r0, r1, r2, r3 = m
    raw = np.stack([r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2])
    norm = np.linalg.norm(raw[:, :3], axis=1)
    scale = max(float(norm.max()), 1e-300)
    keep = norm > 1e-12 * scale
    degenerate_reject = ~keep & (raw[:, 3] < 0)  # 0·x + d ≥ 0 never holds: reject everything
    planes = raw[keep] / norm[keep, None]
    if degenerate_reject.any():
        planes = np.vstack([planes, [[0.0, 0.0, 0.0, -1.0]]])
    if len(planes) < 4:
        raise ParameterError("view_proj is degenerate: fewer than 4 clip planes have a direction")
    return planes


def stack_planes(planes: list) -> np.ndarray:
    """(T, P, 4) from T frusta's (P_t, 4) planes, P the largest P_t: the shorter ones padded with
    (0, 0, 0, 1), a plane every point is inside (0 + 1 + r ≥ 0 keeps every sphere). Frusta of one
    kind can differ: frustum_planes drops a depth plane whose direction vanishes next to the others."""
    out = np.zeros((len(planes), max((len(p) for p in planes), default=6), 4))
    out[..., 3] = 1.0
    for t, p in enumerate(planes):
        out[t, :len(p)] = p
    return out


def _check_planes(planes) -> np.ndarray:
    p = np.asarray(planes, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 4 or not np.isfinite(p).all():
        raise ParameterError(f"planes must be a finite (P, 4) array of (nx, ny, nz, d), got {np.shape(planes)}")
    return p


@dataclass
class CullStats:
    """Statistics of the last ``cull``: ``tested`` objects given the exact sphere test,
    ``visible`` found, ``nodes`` BVH boxes tested (0 for brute force), wall ``time_ms``."""

    objects: int = 0
    tested: int = 0
    visible: int = 0
    nodes: int = 0
    time_ms: float = 0.0
    method: str = "brute"


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Spread the low 10 bits of each value so bit i lands at bit 3i (Morton interleave)."""
    v = v.astype(np.uint64) & np.uint64(0x3FF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x030000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x0300F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x030C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x09249249)
    return v


def morton_codes(points: np.ndarray) -> np.ndarray:
    """30-bit Morton codes of (3, N) points, normalised over their bounding box."""
    lo = points.min(axis=1, keepdims=True)
    hi = points.max(axis=1, keepdims=True)
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.clip(((points - lo) / span * 1023.0), 0, 1023).astype(np.uint64)
    return (_spread_bits(q[0]) << np.uint64(2)) | (_spread_bits(q[1]) << np.uint64(1)) | _spread_bits(q[2])


def stretch_bound(m3: np.ndarray) -> np.ndarray:
    """(N,) upper bounds of the spectral norms of (N, 3, 3) matrices (the most they stretch a
    vector): √ of Gershgorin's bound on the largest eigenvalue of MᵀM — max over columns j of
    |mⱼ|² + Σₖ≠ⱼ |mⱼ·mₖ|. Exact (the largest column length) when the columns are orthogonal; with
    shear the column lengths alone fall short (a turned child of a (3, 1, 1)-scaled parent: 1.58
    for a stretch of 3) and a bounding sphere scaled by them loses visible parts."""
    m3 = np.asarray(m3, np.float64)
    sq = np.einsum("nij,nij->jn", m3, m3)  # the diagonal of MᵀM: squared column lengths
    d01 = np.abs(np.einsum("ni,ni->n", m3[:, :, 0], m3[:, :, 1]))  # and its off-diagonal
    d02 = np.abs(np.einsum("ni,ni->n", m3[:, :, 0], m3[:, :, 2]))
    d12 = np.abs(np.einsum("ni,ni->n", m3[:, :, 1], m3[:, :, 2]))
    bound = np.maximum(np.maximum(sq[0] + d01 + d02, sq[1] + d01 + d12), sq[2] + d02 + d12)
    return np.sqrt(bound, out=bound)


def _finite(a: np.ndarray) -> bool:
    """All finite, by two reductions (NaN propagates through max/min), no temporaries."""
    return a.size == 0 or bool(np.isfinite(a.max()) and np.isfinite(a.min()))


class SpatialGraph:
    """World bounds, culling and queries over N objects; see the module docstring."""

    def __init__(self, centres=None, radii=None, aabb_min=None, aabb_max=None, *, accel: str = "auto",
                 aabbs: bool = False, capacity: int = 0):
        if accel not in ("auto", "brute", "bvh"):
            raise ParameterError(f"accel must be 'auto', 'brute' or 'bvh', got {accel!r}")
        self.accel = accel
        self._n = 0
        self._cap = 0
        self._grow(max(int(capacity), 16))
        self.stats = CullStats()
        self._version = 0  # bumps on every bounds change
        self._culled_version = -1  # the bounds' version at the last cull
        self._bvh = None
        self._aabbs = bool(aabbs)  # keep world AABBs (one more einsum per update)
        self._zero_centres = True  # every local sphere centre is the origin (skips a product)
        self._shared_centres = True  # every local AABB centre equals the sphere centre
        if centres is not None or radii is not None:
            self.append(centres, radii, aabb_min, aabb_max)

    # ------------------------------------------------------------------ storage
    def _grow(self, cap: int) -> None:
        n = self._n

        def g(name, shape, axis):
            new = np.zeros(shape, np.float64)
            old = getattr(self, name, None)
            if old is not None and n:
                if axis == 0:
                    new[:n] = old[:n]
                else:
                    new[:, :n] = old[:, :n]
            setattr(self, name, new)

        for name in ("_lc", "_la_c", "_la_e", "_wc", "_wa_c", "_wa_e"):  # (3, N) SoA rows
            g(name, (3, cap), 1)
        for name in ("_lr", "_wr"):
            g(name, (cap,), 0)
        self._cap = cap

    @property
    def count(self) -> int:
        return self._n

    def __len__(self) -> int:
        return self._n

    # ------------------------------------------------------------------ local bounds
    @staticmethod
    def _rows(values, n, width, name):
        v = np.asarray(values, np.float64)
        if v.shape == (width,) or (width == 1 and v.ndim == 0):
            v = np.broadcast_to(v.reshape(1, width) if width > 1 else v.reshape(1), (n, width) if width > 1 else (n,))
        want = (n, width) if width > 1 else (n,)
        if v.shape != want:
            raise ParameterError(f"{name} must have shape {want}, got {np.shape(values)}")
        if not np.isfinite(v).all():
            raise ParameterError(f"{name} must be finite")
        return v

    def append(self, centres, radii, aabb_min=None, aabb_max=None) -> np.ndarray:
        """Add objects with local sphere (centres (n, 3), radii (n,)) and optional local AABB
        (defaults to the sphere's box). Returns their indices. World bounds start at the local
        bounds (identity world) until ``update``."""
        r = np.asarray(radii, np.float64).reshape(-1)
        n = len(r)
        c = self._rows(centres, n, 3, "centres")
        r = self._rows(r, n, 1, "radii")
        if (r < 0).any():
            raise ParameterError("radii must be ≥ 0")
        if aabb_min is None and aabb_max is None:
            lo, hi = c - r[:, None], c + r[:, None]
        else:
            lo = self._rows(aabb_min, n, 3, "aabb_min")
            hi = self._rows(aabb_max, n, 3, "aabb_max")
            if (hi < lo).any():
                raise ParameterError("aabb_max must be ≥ aabb_min")
        if self._n + n > self._cap:
            cap = self._cap
            while cap < self._n + n:
                cap *= 2
            self._grow(cap)
        s = slice(self._n, self._n + n)
        self._lc[:, s] = c.T
        self._lr[s] = r
        self._la_c[:, s] = ((lo + hi) * 0.5).T
        self._la_e[:, s] = ((hi - lo) * 0.5).T
        self._wc[:, s] = c.T
        self._wr[s] = r
        self._wa_c[:, s] = self._la_c[:, s]
        self._wa_e[:, s] = self._la_e[:, s]
        self._n += n
        self._recheck_centres()
        self._changed()
        return np.arange(s.start, s.stop)

    def append_meshes(self, meshes, mesh_ids) -> np.ndarray:
        """Add one object per entry of ``mesh_ids`` (indices into ``meshes``), with the bounds of
        its mesh (``Mesh.bounding_sphere`` and ``Mesh.aabb``; one evaluation per distinct mesh)."""
        ids = np.asarray(mesh_ids).reshape(-1)
        if ids.size and (not np.issubdtype(ids.dtype, np.integer) or ids.min() < 0 or ids.max() >= len(meshes)):
            raise ParameterError(f"mesh_ids must be integer indices into the {len(meshes)} meshes")
        c = np.zeros((len(meshes), 3))
        r = np.zeros(len(meshes))
        lo = np.zeros((len(meshes), 3))
        hi = np.zeros((len(meshes), 3))
        for i, m in enumerate(meshes):  # per mesh (construction time), not per object
            c[i], r[i] = m.bounding_sphere
            lo[i], hi[i] = m.aabb
        return self.append(c[ids], r[ids], lo[ids], hi[ids])

    def set_local_bounds(self, idx, centres, radii, aabb_min, aabb_max) -> None:
        """Replace the local bounds of objects ``idx`` (a mesh that changed shape, e.g. re-posed
        by skinning); their world bounds follow at the next ``update``."""
        sel = np.asarray(idx).reshape(-1)
        if not sel.size:
            return
        if sel.dtype == np.bool_ or not np.issubdtype(sel.dtype, np.integer) \
                or sel.min() < 0 or sel.max() >= self.count:
            raise ParameterError(f"set_local_bounds: idx must be object indices in [0, {self.count}), got {idx!r}")
        n = len(sel)
        c = self._rows(centres, n, 3, "centres")
        r = self._rows(np.asarray(radii, np.float64).reshape(-1), n, 1, "radii")
        lo = self._rows(aabb_min, n, 3, "aabb_min")
        hi = self._rows(aabb_max, n, 3, "aabb_max")
        self._lc[:, sel] = c.T
        self._lr[sel] = r
        self._la_c[:, sel] = ((lo + hi) * 0.5).T
        self._la_e[:, sel] = ((hi - lo) * 0.5).T
        self._recheck_centres()
        self._changed()

    @classmethod
    def from_meshes(cls, meshes, mesh_ids, **kw) -> "SpatialGraph":
        g = cls(**kw)
        g.append_meshes(meshes, mesh_ids)
        return g

    def remove(self, indices) -> np.ndarray:
        """Remove objects, compacting the rest (order kept). Returns the remap old → new index
        (−1 for removed objects)."""
        idx = np.asarray(indices).reshape(-1)
        if idx.size and (not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 or idx.max() >= self._n):
            raise ParameterError(f"indices must be integer object indices below {self._n}")
        keep = np.ones(self._n, np.bool_)
        keep[idx] = False
        remap = np.full(self._n, -1, np.int64)
        kept = np.flatnonzero(keep)
        remap[kept] = np.arange(len(kept))
        m = len(kept)
        for a in (self._lc, self._la_c, self._la_e, self._wc, self._wa_c, self._wa_e):
            a[:, :m] = a[:, kept]
        for a in (self._lr, self._wr):
            a[:m] = a[kept]
        self._n = m
        self._recheck_centres()
        self._changed()
        return remap

    def _recheck_centres(self) -> None:
        n = self._n
        self._zero_centres = not self._lc[:, :n].any()
        self._shared_centres = bool(np.array_equal(self._lc[:, :n], self._la_c[:, :n]))

    def _changed(self) -> None:
        self._version += 1

    # ------------------------------------------------------------------ world bounds
    def update(self, world, idx=None) -> None:
        """Recompute world bounds from world matrices: ``world`` (N, 4, 4) for every object, or,
        with ``idx``, (len(idx), 4, 4) for just those objects (e.g. ``SceneTree.changed_nodes``).
        Raises ParameterError if a bound becomes NaN or inf (nothing non-finite is stored)."""
        w = np.asarray(world)
        if idx is None:
            n = self._n
            if w.shape != (n, 4, 4):
                raise ParameterError(f"world must have shape ({n}, 4, 4), got {w.shape}")
            sel = slice(0, n)
        else:
            sel = np.asarray(idx).reshape(-1)
            if sel.size and (not np.issubdtype(sel.dtype, np.integer) or sel.min() < 0 or sel.max() >= self._n):
                raise ParameterError(f"idx must be integer object indices below {self._n}")
            if w.shape != (len(sel), 4, 4):
                raise ParameterError(f"world must have shape ({len(sel)}, 4, 4) for {len(sel)} indices, "
                                     f"got {w.shape}")
        k = len(w)
        # Every block is computed and checked before any is stored, so a refused update changes
        # nothing (found in review: a NaN in the second block had left the first 4,096 rows moved
        # with the version not bumped, and a BVH fitted before missed 30 of 69 objects).
        blocks = []  # (each block's bounds are kept until all are checked: ~10 float64 an object)
        for s in range(0, k, _BLOCK):  # blocks: small temporaries while each is computed
            e = min(s + _BLOCK, k)
            rows = slice(sel.start + s, sel.start + e) if isinstance(sel, slice) else sel[s:e]
            blocks.append((rows, self._block_bounds(w[s:e], rows)))
        for rows, (cen, rad, acen, ext) in blocks:
            self._wc[:, rows] = cen
            self._wr[rows] = rad
            if self._aabbs:
                self._wa_c[:, rows] = acen
                self._wa_e[:, rows] = ext
        self._changed()

    def _block_bounds(self, w: np.ndarray, rows) -> tuple:
        """(sphere centres (3, k), radii (k,), box centres, box extents (3, k) or None) of one block
        of world matrices; ParameterError where any is not finite."""
        m3 = w[:, :3, :3]
        tr = np.swapaxes(w[:, :3, 3], 0, 1)  # (3, k)
        # sphere centre = M3·c + t (the product is skipped when every local centre is the origin)
        if self._zero_centres:
            cen = tr
        else:
            cen = np.einsum("nij,jn->in", m3, self._lc[:, rows])
            cen += tr
        rad = stretch_bound(m3)
        rad *= self._lr[rows]
        if self._aabbs:
            ext = np.einsum("nij,jn->in", np.abs(m3), self._la_e[:, rows])
            if self._shared_centres:
                acen = cen
            else:
                acen = np.einsum("nij,jn->in", m3, self._la_c[:, rows])
                acen += tr
            finite = _finite(cen) and _finite(rad) and _finite(ext) and _finite(acen)
        else:
            finite = _finite(cen) and _finite(rad)
        if not finite:
            raise ParameterError("world matrices must be finite (world bounds became NaN or inf)")
        return (cen, rad, acen, ext) if self._aabbs else (cen, rad, None, None)

    @property
    def world_centres(self) -> np.ndarray:
        """(3, N) view: world sphere centres, structure-of-arrays (rows x, y, z)."""
        return self._wc[:, : self._n]

    @property
    def world_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """(centres (N, 3) view, radii (N,)) of the world bounding spheres."""
        return self._wc[:, : self._n].T, self._wr[: self._n]

    @property
    def world_aabbs(self) -> tuple[np.ndarray, np.ndarray]:
        """(min (N, 3), max (N, 3)) world AABBs: centre M·c, half-extent |M₃ₓ₃|·e."""
        if not self._aabbs:
            raise ParameterError("this SpatialGraph was built with aabbs=False (world AABBs are not kept)")
        c, e = self._wa_c[:, : self._n], self._wa_e[:, : self._n]
        return (c - e).T, (c + e).T

    @property
    def local_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """(centres (N, 3), radii (N,)) of the local bounding spheres."""
        return self._lc[:, : self._n].T, self._lr[: self._n]

    @property
    def local_aabbs(self) -> tuple[np.ndarray, np.ndarray]:
        """(min (N, 3), max (N, 3)) local AABBs."""
        c, e = self._la_c[:, : self._n], self._la_e[:, : self._n]
        return (c - e).T, (c + e).T

    # ------------------------------------------------------------------ exact tests
    def _frustum_exact(self, planes: np.ndarray, sel=None) -> np.ndarray:
        """Boolean mask: sphere not entirely outside any plane (n·c + d + r ≥ 0 for all)."""
        n = self._n
        if sel is None:
            cx, cy, cz = self._wc[0, :n], self._wc[1, :n], self._wc[2, :n]
            r = self._wr[:n]
        else:
            cx, cy, cz = self._wc[0, sel], self._wc[1, sel], self._wc[2, sel]
            r = self._wr[sel]
        ok = np.ones(len(r), np.bool_)
        acc = np.empty(len(r))
        tmp = np.empty(len(r))
        for nx, ny, nz, d in planes:  # one vectorised pass per plane (≤ 6)
            np.multiply(cx, nx, out=acc)
            np.multiply(cy, ny, out=tmp)
            acc += tmp
            np.multiply(cz, nz, out=tmp)
            acc += tmp
            acc += d
            acc += r
            ok &= acc >= 0.0
        return ok

    def _sphere_exact(self, q: np.ndarray, radius: float, sel=None) -> np.ndarray:
        n = self._n
        if sel is None:
            cx, cy, cz, r = self._wc[0, :n], self._wc[1, :n], self._wc[2, :n], self._wr[:n]
        else:
            cx, cy, cz, r = self._wc[0, sel], self._wc[1, sel], self._wc[2, sel], self._wr[sel]
        dx = cx - q[0]
        d2 = dx * dx
        dx = cy - q[1]
        d2 += dx * dx
        dx = cz - q[2]
        d2 += dx * dx
        rr = r + radius
        return d2 <= rr * rr

    # ------------------------------------------------------------------ queries
    def _use_bvh(self, static: bool = False) -> bool:
        if self.accel == "brute" or self._n == 0:
            return False
        if self.accel == "bvh":
            return True
        current = self._bvh is not None and self._bvh.version == self._version and self._bvh.n == self._n
        limit = BVH_MIN_OBJECTS if current or static else BVH_MIN_OBJECTS_MOVING
        return limit is not None and self._n >= limit

    def _result(self, positions: np.ndarray) -> np.ndarray:
        """Object indices (ascending) of sorted BVH positions."""
        if positions.size == 0:
            return np.zeros(0, np.int64)
        objs = self._bvh.perm[positions]
        if len(objs) * 32 < self._n:
            return np.sort(objs)
        mask = np.zeros(self._n, np.bool_)
        mask[objs] = True
        return np.flatnonzero(mask)

    def query_frustum(self, planes) -> np.ndarray:
        """Indices (ascending) of objects whose world sphere is not entirely outside any plane."""
        return self._frustum(_check_planes(planes))[0]

    def cull(self, planes) -> np.ndarray:
        """``query_frustum`` that also records ``stats``."""
        t0 = time.perf_counter()
        static = self._culled_version == self._version  # no bound changed since the last cull
        self._culled_version = self._version
        vis, tested, nodes, method = self._frustum(_check_planes(planes), static)
        self.stats = CullStats(self._n, tested, len(vis), nodes, (time.perf_counter() - t0) * 1e3, method)
        return vis

    def _frustum(self, planes, static: bool = False):
        if self._use_bvh(static):
            bvh = self.bvh()
            pos, tested, nodes = bvh.frustum(planes, self)
            return self._result(pos), tested, nodes, "bvh"
        return np.flatnonzero(self._frustum_exact(planes)), self._n, 0, "brute"

    def query_sphere(self, centre, radius) -> np.ndarray:
        """Indices (ascending) of objects whose world sphere intersects the sphere (centre, radius)."""
        q = np.asarray(centre, np.float64).reshape(-1)
        if q.shape != (3,) or not np.isfinite(q).all():
            raise ParameterError(f"centre must be three finite numbers, got {centre!r}")
        from ..checks import real_number

        if not (np.isfinite(real_number(radius)) and radius >= 0):
            raise ParameterError(f"radius must be finite and ≥ 0, got {radius!r}")
        radius = float(radius)
        if self._use_bvh():
            pos = self.bvh().sphere(q, radius, self)
            return self._result(pos)
        return np.flatnonzero(self._sphere_exact(q, radius))

    def query_frusta(self, planes: list, reaches: list) -> tuple[np.ndarray, np.ndarray]:
        """``query_frustum`` of each frustum ``planes[t]`` ((P, 4); P may differ), intersected with
        ``query_sphere(*reaches[t])`` where that is not None — for T frusta at once (the shadow
        maps' casters: one frustum per redrawn tile). Returns (frustum index, object index) pairs,
        sorted by frustum then object: what the per-frustum queries give, concatenated. Without a
        BVH the tests run over the T × N pairs in chunks, the same float operations in the same
        order as the single queries (so the same answers); with one, or past QUERY_BATCH_MAX_OBJECTS
        objects, one query per frustum."""
        if len(planes) != len(reaches):
            raise ParameterError(f"query_frusta needs one reach (or None) per frustum: {len(planes)} frusta, "
                                 f"{len(reaches)} reaches")
        empty = np.zeros(0, np.int64)
        if not planes or self._n == 0:
            return empty, empty
        checked = [_check_planes(p) for p in planes]
        if self._use_bvh() or self._n > QUERY_BATCH_MAX_OBJECTS:
            lists = []
            for p, reach in zip(checked, reaches):
                objs = self._frustum(p)[0]
                if reach is not None and len(objs):
                    objs = np.intersect1d(objs, self.query_sphere(*reach), assume_unique=True)
                lists.append(objs)
            counts = np.array([len(x) for x in lists], np.int64)
            return np.repeat(np.arange(len(lists)), counts), (np.concatenate(lists) if counts.sum() else empty)
        n = self._n
        cx, cy, cz, r = self._wc[0, :n], self._wc[1, :n], self._wc[2, :n], self._wr[:n]
        stacked = stack_planes(checked)
        from ..checks import real_number

        has_reach = np.array([q is not None for q in reaches])
        sphere = np.zeros((len(checked), 4))
        for t in np.flatnonzero(has_reach):
            centre, radius = reaches[t]
            q = np.asarray(centre, np.float64).reshape(-1)
            if q.shape != (3,) or not np.isfinite(q).all() or not (np.isfinite(real_number(radius)) and radius >= 0):
                raise ParameterError(f"reach {t} must be a finite centre and a radius ≥ 0, got {reaches[t]!r}")
            sphere[t] = (*q, float(radius))
        tiles, objects = [], []
        step = max(1, QUERY_PAIRS_PER_CHUNK // n)  # frusta per chunk
        for t0 in range(0, len(checked), step):
            pl = stacked[t0:t0 + step]
            ok = np.ones((len(pl), n), np.bool_)
            for k in range(stacked.shape[1]):  # as _frustum_exact, per plane: ((cx·nx + cy·ny) + cz·nz) + d + r ≥ 0
                nx, ny, nz, d = (pl[:, k, j, None] for j in range(4))
                acc = cx * nx
                acc += cy * ny
                acc += cz * nz
                acc += d
                acc += r
                ok &= acc >= 0.0
            sp, reach = sphere[t0:t0 + step], has_reach[t0:t0 + step]
            if reach.any():  # as _sphere_exact: |c − q|² ≤ (r + radius)²
                dx = cx - sp[:, 0, None]
                d2 = dx * dx
                dx = cy - sp[:, 1, None]
                d2 += dx * dx
                dx = cz - sp[:, 2, None]
                d2 += dx * dx
                rr = r + sp[:, 3, None]
                ok &= (d2 <= rr * rr) | ~reach[:, None]
            t, o = np.nonzero(ok)  # row-major: by frustum, then by object
            tiles.append(t + t0)
            objects.append(o)
        return np.concatenate(tiles).astype(np.int64), np.concatenate(objects).astype(np.int64)

    # ------------------------------------------------------------------ BVH
    def bvh(self) -> "_BVH":
        """The BVH over the current world spheres (built, refitted or rebuilt as needed)."""
        if self._bvh is None or self._bvh.n != self._n:
            self._bvh = _BVH(self)
        elif self._bvh.version != self._version:
            if not self._bvh.refit(self):
                self._bvh = _BVH(self)
        return self._bvh


class _BVH:
    """Implicit LBVH over Morton-sorted objects; level k holds 2**k boxes (k = 0 … K)."""

    def __init__(self, g: SpatialGraph, leaf_size: int = LEAF_SIZE):
        n = g._n
        self.n = n
        self.leaf = leaf_size
        nleaf = max(1, -(-n // leaf_size))
        self.K = int(np.ceil(np.log2(nleaf))) if nleaf > 1 else 0
        self.L = 1 << self.K
        self.perm = np.argsort(morton_codes(g._wc[:, :n]), kind="stable") if n else np.zeros(0, np.int64)
        self.refit(g)
        self.built_extent = self.extent

    def refit(self, g: SpatialGraph) -> bool:
        """New boxes for the current spheres; False when the tree should be rebuilt instead."""
        n, B, L = self.n, self.leaf, self.L
        c = g._wc[:, self.perm]  # (3, n) sorted
        r = g._wr[self.perm]
        lo = np.full((3, L * B), np.inf)
        hi = np.full((3, L * B), -np.inf)
        np.subtract(c, r, out=lo[:, :n])
        np.add(c, r, out=hi[:, :n])
        lo = lo.reshape(3, L, B).min(axis=2)
        hi = hi.reshape(3, L, B).max(axis=2)
        self.lo, self.hi = [None] * (self.K + 1), [None] * (self.K + 1)
        self.lo[self.K], self.hi[self.K] = lo, hi
        for k in range(self.K - 1, -1, -1):
            lo = np.minimum(lo[:, 0::2], lo[:, 1::2])
            hi = np.maximum(hi[:, 0::2], hi[:, 1::2])
            self.lo[k], self.hi[k] = lo, hi
        ext = self.hi[self.K] - self.lo[self.K]
        self.extent = float(np.nansum(np.where(np.isfinite(ext), ext, 0.0)))
        self.version = g._version
        return not (hasattr(self, "built_extent") and self.extent > REBUILD_GROWTH * max(self.built_extent, 1e-300))

    def _leaf_positions(self, k: int, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(start, count) of the sorted object positions under level-k nodes."""
        span = self.leaf << (self.K - k)
        start = nodes * span
        end = np.minimum(start + span, self.n)
        return start, np.maximum(end - start, 0)

    def _walk(self, classify):
        """Generic level walk. ``classify(lo, hi) -> (outside, inside)`` boolean arrays."""
        accepted_s, accepted_c, partial = [], [], []
        frontier = np.zeros(1, np.int64)
        nodes = 0
        for k in range(self.K + 1):
            lo, hi = self.lo[k][:, frontier], self.hi[k][:, frontier]
            nonempty = (hi[0] >= lo[0])
            if not nonempty.all():
                frontier, lo, hi = frontier[nonempty], lo[:, nonempty], hi[:, nonempty]
            nodes += len(frontier)
            if frontier.size == 0:
                break
            outside, inside = classify(lo, hi)
            if inside.any():
                s, c = self._leaf_positions(k, frontier[inside])
                accepted_s.append(s)
                accepted_c.append(c)
            rest = frontier[~(outside | inside)]
            if k == self.K:
                partial.append(rest)
            else:
                frontier = np.concatenate([2 * rest, 2 * rest + 1]) if rest.size else rest
        acc = (_expand_ranges(np.concatenate(accepted_s), np.concatenate(accepted_c))
               if accepted_s else np.zeros(0, np.int64))
        if partial and partial[0].size:
            s, c = self._leaf_positions(self.K, partial[0])
            cand = _expand_ranges(s, c)
        else:
            cand = np.zeros(0, np.int64)
        return acc, cand, nodes

    def frustum(self, planes: np.ndarray, g: SpatialGraph):
        n_, d_ = planes[:, :3], planes[:, 3:4]
        an = np.abs(n_)

        def classify(lo, hi):
            c = (lo + hi) * 0.5
            e = (hi - lo) * 0.5
            s = n_ @ c + d_  # (P, F): signed distance of each box centre to each plane
            t = an @ e  # box half-size along each plane normal
            tol = _TOL * (an @ np.abs(c) + np.abs(d_) + t) + 1e-300
            outside = (s + t < -tol).any(axis=0)
            inside = (s - t > tol).all(axis=0)
            return outside, inside & ~outside

        acc, cand, nodes = self._walk(classify)
        tested = len(cand)
        if cand.size:
            cand = cand[g._frustum_exact(planes, self.perm[cand])]
        return np.concatenate([acc, cand]), tested, nodes

    def sphere(self, q: np.ndarray, radius: float, g: SpatialGraph):
        qc = q[:, None]
        r2 = radius * radius

        def classify(lo, hi):
            dl, dh = lo - qc, qc - hi  # (3, F)
            dn = np.maximum(np.maximum(dl, dh), 0.0)  # per-axis distance to the box (0 inside)
            near2 = (dn * dn).sum(axis=0)
            df = np.maximum(np.abs(dl), np.abs(dh))  # per-axis distance to the farthest corner
            far2 = (df * df).sum(axis=0)
            tol = _TOL * (far2 + r2) + 1e-300
            outside = near2 > r2 + tol
            inside = far2 < r2 - tol
            return outside, inside & ~outside

        acc, cand, _ = self._walk(classify)
        if cand.size:
            cand = cand[g._sphere_exact(q, radius, self.perm[cand])]
        return np.concatenate([acc, cand])
