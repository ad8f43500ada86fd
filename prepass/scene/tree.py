"""SceneTree: the transform hierarchy, held in arrays (DESIGN §3).

What it owns
------------
Every node of the hierarchy as one row of a set of numpy arrays:

==============  ==================  ===============================================
array           shape / dtype       meaning
==============  ==================  ===============================================
``parents``     (N,) int32          parent row, ``-1`` for a root
``flags``       (N,) uint8          ``ALIVE`` (bit 0), ``MATRIX`` (bit 1: the local
                                    transform is a matrix, not TRS); bits 2–7 are
                                    unused
``depth``       (N,) int32          0 for roots, parent depth + 1 otherwise
translation     (N, 3) float64      local TRS (used when ``MATRIX`` is clear)
rotation        (N, 4) float64      unit quaternion **x, y, z, w** (normalised on set)
scale           (N, 3) float64      any finite value; zero (degenerate) is legal
``local``       (N, 4, 4) float64   local matrix (given, or composed T·R·S)
``world``       (N, 4, 4) float64   parent world @ local (column vectors, ``M @ v``)
==============  ==================  ===============================================

Update
------
``update()`` recomputes world matrices *level by level*: nodes are grouped by
depth and each level is one batched ``matmul``
(``world[level] = world[parent[level]] @ local[level]``; roots copy ``local``).
Dirty TRS nodes first get their local matrix composed (T·R·S, vectorised, in
blocks of 4096 nodes so temporaries stay cache-resident). Only nodes that
changed since the last update, or have a changed ancestor, are recomputed — a
static subtree costs nothing, and a static tree costs one flag test:

* few dirty nodes (≤ 1/32 of the tree): the changed set is grown from the
  dirty nodes through a CSR child table, one depth at a time, so the cost is
  proportional to the changed subtrees, not to the tree;
* many dirty nodes: a per-level boolean propagation
  (``changed[level] |= changed[parent[level]]``), then the same batched
  matmuls; when everything changed, levels that are contiguous index ranges
  are written through slices (no gathers).

``last_recomputed`` counts the world matrices the last update wrote and
``changed_nodes()`` lists them (for a SpatialGraph to refresh only those bounds).
The per-frame setters (``set_translations``/``set_rotations``/``set_scales``/
``set_matrices``) take index arrays or a ``slice``; a contiguous increasing
index range is detected and handled as a slice. ``world`` and ``get_world``
update first, so reads are always current.

Indices and removal
-------------------
Node indices are **stable**: ``remove`` frees the rows of a subtree onto a free
list (lowest index reused first) and never moves other nodes, so indices held
elsewhere stay valid (no remap); a freed row may be handed out again by a later
``add_nodes``. Removed rows hold the identity and are skipped by ``update``.
Storage grows geometrically (×2). ``reparent`` keeps each node's local
transform (its world matrix follows the new parent). ``add_nodes(...,
local_parents=True)`` adds a whole hierarchy (e.g. a glTF scene) in one call.

Errors
------
Every bad argument raises :class:`prepass.errors.ParameterError` before the
tree changes: unknown/removed indices, cycles (a node made its own ancestor),
non-finite translations/rotations/scales/matrices, a zero quaternion
(``|q| < 1e-12``), non-affine matrices (last row must be 0, 0, 0, 1), and TRS
setters on matrix nodes (use ``set_trs`` to turn them back into TRS nodes).
Zero scales are legal (a collapsed object); the normal-matrix code in
``prepass/frame/uniforms.py`` handles the singular matrices. Finite inputs whose
products overflow (world entries beyond float32 range, so they would become
inf on the GPU) make ``update()`` raise naming the nodes; the tree then stays
dirty until they are fixed.
"""

from __future__ import annotations

import numpy as np

from ..checks import real_array
from ..errors import ParameterError

ALIVE = np.uint8(1)
MATRIX = np.uint8(2)

#: world entries must stay inside float32 range (they are uploaded as float32, with room for the
#: products the renderer takes of them); loaders check against it before they add anything
WORLD_LIMIT = 3.0e38
#: nodes per block of the TRS composition (keeps temporaries cache-resident)
_BLOCK = 4096
#: below this fraction of dirty nodes the sparse (CSR) propagation is used
_SPARSE_FRACTION = 1.0 / 32.0


# ---------------------------------------------------------------------------------- helpers
def quaternions_to_matrices(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices from (N, 4) unit quaternions x, y, z, w (vectorised)."""
    q = np.asarray(q, np.float64).reshape(-1, 4)
    return compose_trs(np.zeros((len(q), 3)), q, np.ones((len(q), 3)))[:, :3, :3].copy()


def compose_trs(t: np.ndarray, q: np.ndarray, s: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(N, 4, 4) matrices T·R·S from translations (N, 3), unit quaternions (N, 4) x, y, z, w
    and scales (N, 3); vectorised over N (each entry is one numpy expression)."""
    n = len(t)
    m = np.empty((n, 4, 4)) if out is None else out
    x, y, z, w = np.asarray(q, np.float64).T
    x2, y2, z2 = x + x, y + y, z + z
    xx, yy, zz = x * x2, y * y2, z * z2
    xy, xz, yz = x * y2, x * z2, y * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    sx, sy, sz = np.asarray(s, np.float64).T
    np.multiply(1.0 - (yy + zz), sx, out=m[:, 0, 0])
    np.multiply(xy - wz, sy, out=m[:, 0, 1])
    np.multiply(xz + wy, sz, out=m[:, 0, 2])
    np.multiply(xy + wz, sx, out=m[:, 1, 0])
    np.multiply(1.0 - (xx + zz), sy, out=m[:, 1, 1])
    np.multiply(yz - wx, sz, out=m[:, 1, 2])
    np.multiply(xz - wy, sx, out=m[:, 2, 0])
    np.multiply(yz + wx, sy, out=m[:, 2, 1])
    np.multiply(1.0 - (xx + yy), sz, out=m[:, 2, 2])
    m[:, :3, 3] = t
    m[:, 3] = (0.0, 0.0, 0.0, 1.0)
    return m


def _expand_ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenation of arange(s, s + c) for each (s, c), vectorised."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    offs = np.cumsum(counts) - counts
    return np.repeat(starts - offs, counts) + np.arange(total)


def _depths(parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth of every node of a parent array (−1 = root) by pointer jumping, O(N log D).
    Returns (depth, bad) where ``bad`` marks nodes on or below a cycle."""
    n = len(parents)
    anc = parents.astype(np.int64)
    hops = (anc >= 0).astype(np.int64)
    rounds = max(1, int(np.ceil(np.log2(max(n, 2))))) + 1
    for _ in range(rounds):
        has = anc >= 0
        if not has.any():
            break
        a = np.where(has, anc, 0)
        hops = hops + np.where(has, hops[a], 0)
        anc = np.where(has, anc[a], -1)
    return hops, anc >= 0


class SceneTree:
    """Transform hierarchy in arrays; see the module docstring."""

    def __init__(self, capacity: int = 1024):
        cap = max(int(capacity), 1)
        self._size = 0  # rows handed out so far (high-water mark)
        self._count = 0  # live nodes
        self._alloc(cap)
        self._free = np.zeros(0, np.int64)  # sorted free rows below _size
        self._topology_dirty = True
        self._any_dirty = False
        self._levels: list[tuple[np.ndarray, np.ndarray, slice | None]] = []
        self._child_order = self._child_start = self._child_count = None
        self.last_recomputed = 0
        self._changed_parts: list[np.ndarray] = []
        #: bumps whenever an update recomputes world matrices or nodes are removed: a reader that
        #: saw this value has seen every world matrix and every removal since (Scene.update_skins)
        self.version = 0
        #: called with the indices ``remove`` is about to remove, before it changes anything; may
        #: raise to refuse (a Scene refuses nodes that carry objects: see Scene.remove_nodes)
        self.removal_guard = None

    def __getstate__(self) -> dict:
        # a copy is guarded by its own owner (Scene.__setstate__ installs one), not by this tree's
        state = dict(self.__dict__)
        state["removal_guard"] = None
        return state

    # ------------------------------------------------------------------ storage
    def _alloc(self, cap: int) -> None:
        old = getattr(self, "_parent", None)
        n = self._size

        def grow(arr, shape, dtype, fill):
            new = np.empty((cap,) + shape, dtype)
            new[...] = fill
            if old is not None:
                new[:n] = arr[:n]
            return new

        eye = np.eye(4)
        self._parent = grow(getattr(self, "_parent", None), (), np.int32, -1)
        self._flags = grow(getattr(self, "_flags", None), (), np.uint8, 0)
        self._depth = grow(getattr(self, "_depth", None), (), np.int32, 0)
        self._dirty = grow(getattr(self, "_dirty", None), (), np.bool_, False)
        self._t = grow(getattr(self, "_t", None), (3,), np.float64, 0.0)
        self._q = grow(getattr(self, "_q", None), (4,), np.float64, (0.0, 0.0, 0.0, 1.0))
        self._s = grow(getattr(self, "_s", None), (3,), np.float64, 1.0)
        self._local = grow(getattr(self, "_local", None), (4, 4), np.float64, eye)
        self._world = grow(getattr(self, "_world", None), (4, 4), np.float64, eye)
        self._generation = grow(getattr(self, "_generation", None), (), np.int64, 0)
        self._stamp = grow(getattr(self, "_stamp", None), (), np.int64, 0)
        self._capacity = cap

    def _take_rows(self, n: int) -> np.ndarray:
        nf = min(n, len(self._free))
        reused, self._free = self._free[:nf], self._free[nf:]
        fresh = np.arange(self._size, self._size + (n - nf), dtype=np.int64)
        if self._size + len(fresh) > self._capacity:
            cap = self._capacity
            while cap < self._size + len(fresh):
                cap *= 2
            self._alloc(cap)
        self._size += len(fresh)
        return np.concatenate([reused, fresh])

    # ------------------------------------------------------------------ properties
    @property
    def count(self) -> int:
        """Number of live nodes."""
        return self._count

    @property
    def size(self) -> int:
        """Number of rows in use or freed (valid indices are < size); arrays below have this length."""
        return self._size

    @property
    def capacity(self) -> int:
        return self._capacity

    @property
    def parents(self) -> np.ndarray:
        return self._ro(self._parent[: self._size])

    @property
    def generations(self) -> np.ndarray:
        """Per row, how many times a node in it was removed: (row, generation) names a node for
        good, where the row alone may be reused by a later node."""
        return self._ro(self._generation[: self._size])

    @property
    def stamps(self) -> np.ndarray:
        """Per row, the ``version`` at which an update last recomputed its world matrix: the nodes
        whose world matrix may have changed since a reader saw version v are ``stamps > v``, however
        many updates ran in between (renderers find a static scene's unchanged objects with it)."""
        return self._ro(self._stamp[: self._size])

    @property
    def flags(self) -> np.ndarray:
        return self._ro(self._flags[: self._size])

    @property
    def depth(self) -> np.ndarray:
        self._ensure_topology()
        return self._ro(self._depth[: self._size])

    @property
    def alive(self) -> np.ndarray:
        return (self._flags[: self._size] & ALIVE) != 0

    def alive_at(self, nodes) -> np.ndarray:
        """``alive[nodes]`` without the whole tree's mask (a crowd of players checks its nodes)."""
        return (self._flags[np.asarray(nodes, np.int64)] & ALIVE) != 0

    @property
    def is_matrix(self) -> np.ndarray:
        return (self._flags[: self._size] & MATRIX) != 0

    @property
    def translations(self) -> np.ndarray:
        return self._ro(self._t[: self._size])

    @property
    def rotations(self) -> np.ndarray:
        return self._ro(self._q[: self._size])

    @property
    def scales(self) -> np.ndarray:
        return self._ro(self._s[: self._size])

    @property
    def local(self) -> np.ndarray:
        """(size, 4, 4) local matrices (read-only view; current after ``update``)."""
        self.update()
        return self._ro(self._local[: self._size])

    @property
    def world(self) -> np.ndarray:
        """(size, 4, 4) world matrices, brought up to date first (read-only view; removed
        rows hold the identity)."""
        self.update()
        return self._ro(self._world[: self._size])

    @property
    def dirty(self) -> bool:
        return self._any_dirty

    @property
    def max_depth(self) -> int:
        self._ensure_topology()
        return len(self._levels) - 1

    @staticmethod
    def _ro(a: np.ndarray) -> np.ndarray:
        v = a.view()
        v.flags.writeable = False
        return v

    # ------------------------------------------------------------------ validation
    def _check_nodes(self, idx, name: str = "nodes") -> np.ndarray:
        """Validated int64 indices of live nodes (always an array)."""
        sel = self._select(idx, name)
        return np.arange(sel.start, sel.stop) if isinstance(sel, slice) else sel

    def _select(self, idx, name: str = "nodes", trs_only: str | None = None):
        """Validated selection of live nodes: a ``slice`` when ``idx`` is a slice or a contiguous
        increasing range (so bulk setters write without gathers/scatters), else int64 indices.
        ``trs_only``: name of the calling setter, which refuses matrix nodes."""
        if isinstance(idx, slice):
            start, stop, step = idx.indices(self._size)
            if step != 1:
                return self._select(np.arange(start, stop, step), name, trs_only)
            sel = slice(start, max(stop, start))
        else:
            a = np.asarray(idx)
            if a.dtype == np.bool_ or not (np.issubdtype(a.dtype, np.integer) or a.size == 0):
                raise ParameterError(f"{name} must be integer node indices, got dtype {a.dtype}")
            a = a.astype(np.int64, copy=False).reshape(-1)
            k = len(a)
            if k == 0:
                return a
            first, last = int(a[0]), int(a[-1])
            if (0 <= first and last < self._size and last - first + 1 == k
                    and (k == 1 or bool((a[1:] - a[:-1] == 1).all()))):
                sel = slice(first, last + 1)
            else:
                bad = (a < 0) | (a >= self._size)
                if bad.any():
                    raise ParameterError(f"{name}: {a[bad][:5].tolist()} are not nodes of this tree "
                                         f"(size {self._size})")
                sel = a
        f = self._flags[sel]
        dead = (f & ALIVE) == 0
        if dead.any():
            rows = np.arange(sel.start, sel.stop)[dead] if isinstance(sel, slice) else sel[dead]
            raise ParameterError(f"{name}: {rows[:5].tolist()} are not live nodes (removed)")
        if trs_only is not None:
            mat = (f & MATRIX) != 0
            if mat.any():
                rows = np.arange(sel.start, sel.stop)[mat] if isinstance(sel, slice) else sel[mat]
                raise ParameterError(f"{trs_only}: nodes {rows[:5].tolist()} are matrix nodes; use "
                                     "set_matrices, or set_trs to make them TRS nodes")
        return sel

    @staticmethod
    def _len(sel) -> int:
        return sel.stop - sel.start if isinstance(sel, slice) else len(sel)

    @staticmethod
    def _vectors(values, n: int, width: int, name: str, allow_scalar: bool = False) -> np.ndarray:
        """(n, width) float64 from (n, width) rows or one (width,) row; with ``allow_scalar``
        also a scalar or (n,)/(n, 1) per-node uniform values ((width,) wins when n == width)."""
        v = real_array(values, name)
        if v.shape == (n, width):
            pass
        elif v.shape == (width,):
            v = np.broadcast_to(v, (n, width))
        elif allow_scalar and v.ndim == 0:
            v = np.broadcast_to(v, (n, width))
        elif allow_scalar and v.shape in ((n,), (n, 1)):
            v = np.broadcast_to(v.reshape(n, 1), (n, width))
        else:
            raise ParameterError(f"{name} must have shape ({n}, {width}) or ({width},), "
                                 f"got {np.shape(values)}")
        fin = np.isfinite(v)
        if not fin.all():
            bad = np.flatnonzero(~fin.all(axis=1))[:5].tolist()
            raise ParameterError(f"{name} must be finite (rows {bad} hold NaN or inf)")
        return v

    @classmethod
    def _quats(cls, values, n: int) -> np.ndarray:
        q = cls._vectors(values, n, 4, "rotations")
        norm = np.sqrt(np.einsum("ij,ij->i", q, q))
        if (norm < 1e-12).any():
            bad = np.flatnonzero(norm < 1e-12)[:5].tolist()
            raise ParameterError(f"rotations: rows {bad} are zero quaternions (need |q| >= 1e-12; "
                                 "the identity is (0, 0, 0, 1) in x, y, z, w order)")
        big = ~(norm < 1e150)  # |q|² would overflow (inf: q / inf was 0, the identity): scaled first
        if big.any():
            top = np.abs(q[big]).max(axis=1, keepdims=True)
            qs = q[big] / top
            q = q.copy()
            q[big], norm = qs, norm.copy()
            norm[big] = np.sqrt(np.einsum("ij,ij->i", qs, qs))
        return q / norm[:, None]

    @staticmethod
    def _matrices(values, n: int) -> np.ndarray:
        m = real_array(values, "matrices")
        if m.shape == (4, 4):
            m = np.broadcast_to(m, (n, 4, 4))
        if m.shape != (n, 4, 4):
            raise ParameterError(f"matrices must have shape ({n}, 4, 4) or (4, 4), got {np.shape(values)}")
        fin = np.isfinite(m).all(axis=(1, 2))
        if not fin.all():
            raise ParameterError(f"matrices must be finite (rows {np.flatnonzero(~fin)[:5].tolist()} "
                                 "hold NaN or inf)")
        last = np.abs(m[:, 3, :] - (0.0, 0.0, 0.0, 1.0)).max(axis=1) if n else np.zeros(0)
        if (last > 1e-6).any():
            raise ParameterError(f"matrices must be affine (last row 0, 0, 0, 1); rows "
                                 f"{np.flatnonzero(last > 1e-6)[:5].tolist()} are not")
        m = m.copy()
        m[:, 3, :] = (0.0, 0.0, 0.0, 1.0)
        return m

    # ------------------------------------------------------------------ construction
    def add_node(self, parent: int = -1, translation=None, rotation=None, scale=None, matrix=None) -> int:
        """Add one node; returns its index (see ``add_nodes``)."""
        return int(self.add_nodes(
            [parent],
            translations=None if translation is None else [translation],
            rotations=None if rotation is None else [rotation],
            scales=None if scale is None else real_array(scale, "scale").reshape(1, -1),
            matrices=None if matrix is None else [matrix])[0])

    def add_nodes(self, parents, translations=None, rotations=None, scales=None, matrices=None, *,
                  local_parents: bool = False) -> np.ndarray:
        """Add ``len(parents)`` nodes; returns their indices (int64).

        ``parents``: −1 for a root, else a live node index — or, with ``local_parents=True``,
        an index *into this batch* (0 … n−1), so a whole hierarchy (a glTF scene) can be added
        in one call. ``matrices`` (n, 4, 4) makes the nodes matrix nodes and excludes
        ``translations``/``rotations``/``scales``; otherwise missing TRS parts default to
        the identity. Each of those may be one row (broadcast) or n rows; ``scales`` may
        also be scalars. Raises ParameterError (before any change) on bad input."""
        p = np.asarray(parents)
        if p.ndim == 0:
            p = p.reshape(1)
        if p.size and not np.issubdtype(p.dtype, np.integer):
            raise ParameterError(f"parents must be integer node indices, got dtype {p.dtype}")
        p = p.astype(np.int64).reshape(-1)
        n = len(p)
        if matrices is not None and not (translations is None and rotations is None and scales is None):
            raise ParameterError("give either matrices or translations/rotations/scales, not both")
        if matrices is not None:
            mats = self._matrices(matrices, n)
        else:
            t = self._vectors((0.0, 0.0, 0.0) if translations is None else translations, n, 3, "translations")
            q = self._quats((0.0, 0.0, 0.0, 1.0) if rotations is None else rotations, n)
            s = self._vectors(1.0 if scales is None else scales, n, 3, "scales", allow_scalar=True)
        if n == 0:
            return np.zeros(0, np.int64)
        if (p < -1).any():
            raise ParameterError(f"parents: {p[p < -1][:5].tolist()} are invalid (−1 is a root)")
        if local_parents:
            if (p >= n).any():
                raise ParameterError(f"parents: batch indices {p[p >= n][:5].tolist()} are out of range "
                                     f"(batch of {n})")
            _, cyc = _depths(p)
            if cyc.any():
                raise ParameterError(f"parents: nodes {np.flatnonzero(cyc)[:5].tolist()} of the batch "
                                     "form a cycle (a node would be its own ancestor)")
        else:
            ext = p[p >= 0]
            if ext.size:
                self._check_nodes(ext, "parents")
        rows = self._take_rows(n)
        par = np.where(p >= 0, rows[np.maximum(p, 0)], -1) if local_parents else p
        self._parent[rows] = par
        self._flags[rows] = ALIVE | (MATRIX if matrices is not None else 0)
        if matrices is not None:
            self._local[rows] = mats
            self._t[rows] = 0.0
            self._q[rows] = (0.0, 0.0, 0.0, 1.0)
            self._s[rows] = 1.0
        else:
            self._t[rows] = t
            self._q[rows] = q
            self._s[rows] = s
        self._dirty[rows] = True
        self._count += n
        self._any_dirty = True
        self._topology_dirty = True
        return rows

    def remove(self, nodes) -> np.ndarray:
        """Remove the given nodes and all their descendants; returns the removed indices
        (sorted). Other indices are unchanged; removed rows go to the free list."""
        idx = self._check_nodes(nodes)
        self._ensure_topology()
        sub = self._subtrees(idx)
        if self.removal_guard is not None:
            self.removal_guard(sub)
        self._flags[sub] = 0
        self._generation[sub] += 1  # a row handed out again is another node
        self._parent[sub] = -1
        self._dirty[sub] = False
        self._local[sub] = np.eye(4)
        self._world[sub] = np.eye(4)
        self._t[sub], self._q[sub], self._s[sub] = 0.0, (0.0, 0.0, 0.0, 1.0), 1.0
        self._free = np.union1d(self._free, sub).astype(np.int64)
        self._count -= len(sub)
        self._topology_dirty = True
        self.version += 1
        return sub

    def reparent(self, nodes, parents) -> None:
        """Give ``nodes`` new ``parents`` (−1 = make root), keeping their local transforms.
        Raises ParameterError, changing nothing, if that would create a cycle."""
        idx = self._check_nodes(nodes)
        p = np.asarray(parents)
        if p.size and not np.issubdtype(p.dtype, np.integer):
            raise ParameterError(f"parents must be integer node indices, got dtype {p.dtype}")
        p = np.broadcast_to(p.astype(np.int64).reshape(-1), idx.shape) if p.size in (1, len(idx)) else None
        if p is None:
            raise ParameterError(f"parents must be one index or {len(idx)} indices")
        if len(np.unique(idx)) != len(idx):
            raise ParameterError("nodes: each node may be reparented once per call")
        if (p < -1).any():
            raise ParameterError(f"parents: {p[p < -1][:5].tolist()} are invalid (−1 is a root)")
        self._check_nodes(p[p >= 0], "parents")
        old = self._parent[idx].copy()
        self._parent[idx] = p
        _, cyc = _depths(self._parent[: self._size])
        if cyc.any():
            self._parent[idx] = old
            involved = idx[cyc[idx]]
            raise ParameterError(f"reparent would create a cycle: nodes {involved[:5].tolist()} would "
                                 "become their own ancestors")
        self._dirty[idx] = True
        self._any_dirty = True
        self._topology_dirty = True

    # ------------------------------------------------------------------ setters (bulk)
    def _mark(self, sel) -> None:
        self._dirty[sel] = True
        self._any_dirty = True

    def set_translations(self, nodes, values) -> None:
        """``nodes``: indices (or a slice); ``values``: (k, 3) or one (3,) row."""
        sel = self._select(nodes, trs_only="set_translations")
        self._t[sel] = self._vectors(values, self._len(sel), 3, "translations")
        self._mark(sel)

    def set_rotations(self, nodes, values) -> None:
        """Quaternions x, y, z, w, (k, 4) or one (4,) row (normalised here; zero ones are rejected)."""
        sel = self._select(nodes, trs_only="set_rotations")
        self._q[sel] = self._quats(values, self._len(sel))
        self._mark(sel)

    def set_scales(self, nodes, values) -> None:
        """(k, 3), one (3,) row, a scalar, or (k,)/(k, 1) uniform scales; zero is legal."""
        sel = self._select(nodes, trs_only="set_scales")
        self._s[sel] = self._vectors(values, self._len(sel), 3, "scales", allow_scalar=True)
        self._mark(sel)

    def set_parts(self, nodes, translations=None, rotations=None, scales=None) -> None:
        """Set the given TRS parts of TRS nodes and keep the others; every part is checked before
        anything changes."""
        sel = self._select(nodes, trs_only="set_parts")
        n = self._len(sel)
        t = None if translations is None else self._vectors(translations, n, 3, "translations")
        q = None if rotations is None else self._quats(rotations, n)
        s = None if scales is None else self._vectors(scales, n, 3, "scales", allow_scalar=True)
        for arr, v in ((self._t, t), (self._q, q), (self._s, s)):
            if v is not None:
                arr[sel] = v
        self._mark(sel)

    def set_trs(self, nodes, translations=None, rotations=None, scales=None) -> None:
        """Set full TRS (missing parts = identity) and make the nodes TRS nodes."""
        sel = self._select(nodes)
        n = self._len(sel)
        t = self._vectors((0.0, 0.0, 0.0) if translations is None else translations, n, 3, "translations")
        q = self._quats((0.0, 0.0, 0.0, 1.0) if rotations is None else rotations, n)
        s = self._vectors(1.0 if scales is None else scales, n, 3, "scales", allow_scalar=True)
        self._t[sel], self._q[sel], self._s[sel] = t, q, s
        self._flags[sel] &= ~MATRIX
        self._mark(sel)

    def set_matrices(self, nodes, values) -> None:
        """Set local matrices ((k, 4, 4) or one (4, 4); affine, finite); the nodes become matrix nodes."""
        sel = self._select(nodes)
        self._local[sel] = self._matrices(values, self._len(sel))
        self._flags[sel] |= MATRIX
        self._mark(sel)

    # ------------------------------------------------------------------ queries
    def get_world(self, nodes) -> np.ndarray:
        """(k, 4, 4) copy of the world matrices of ``nodes`` (indices or a slice; updates first)."""
        sel = self._select(nodes)
        self.update()
        return self._world[sel].copy()

    def get_local(self, nodes) -> np.ndarray:
        sel = self._select(nodes)
        self.update()
        return self._local[sel].copy()

    def children(self, node: int) -> np.ndarray:
        """Direct children of one node (sorted)."""
        i = int(self._check_nodes([node])[0])
        self._ensure_topology()
        s, c = self._child_start[i], self._child_count[i]
        return np.sort(self._child_order[s: s + c])

    def subtree(self, nodes) -> np.ndarray:
        """The given nodes and all their descendants (sorted, unique)."""
        idx = self._check_nodes(nodes)
        self._ensure_topology()
        return self._subtrees(idx)

    def changed_nodes(self) -> np.ndarray:
        """Indices whose world matrix the last ``update()`` recomputed (unsorted, unique)."""
        parts = [np.arange(p.start, p.stop) if isinstance(p, slice) else p for p in self._changed_parts]
        if not parts:
            return np.zeros(0, np.int64)
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    # ------------------------------------------------------------------ topology
    def _ensure_topology(self) -> None:
        if not self._topology_dirty:
            return
        n = self._size
        alive = (self._flags[:n] & ALIVE) != 0
        depth, _ = _depths(self._parent[:n])  # cycles are prevented at set time
        depth = np.where(alive, depth, -1)
        self._depth[:n] = np.maximum(depth, 0)
        live = np.flatnonzero(alive)
        d = depth[live]
        order = live[np.argsort(d, kind="stable")]
        ds = depth[order]
        nlev = int(ds[-1]) + 1 if len(ds) else 0
        bounds = np.searchsorted(ds, np.arange(nlev + 1))
        self._levels = []
        for lev in range(nlev):
            idx = order[bounds[lev]: bounds[lev + 1]]
            contiguous = slice(int(idx[0]), int(idx[-1]) + 1) if idx[-1] - idx[0] + 1 == len(idx) else None
            self._levels.append((idx, self._parent[idx].astype(np.int64), contiguous))
        # CSR child table (children grouped by parent)
        has_parent = live[self._parent[live] >= 0]
        par = self._parent[has_parent].astype(np.int64)
        o = np.argsort(par, kind="stable")
        self._child_order = has_parent[o]
        self._child_count = np.bincount(par, minlength=n).astype(np.int64)
        self._child_start = np.cumsum(self._child_count) - self._child_count
        self._topology_dirty = False

    def _children_of(self, nodes: np.ndarray) -> np.ndarray:
        return self._child_order[_expand_ranges(self._child_start[nodes], self._child_count[nodes])]

    def _subtrees(self, idx: np.ndarray) -> np.ndarray:
        parts, cur = [], np.unique(idx)
        while cur.size:
            parts.append(cur)
            cur = self._children_of(cur)
        return np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64)

    # ------------------------------------------------------------------ update
    def update(self) -> int:
        """Recompute the world matrices of changed nodes and their descendants; returns how
        many were recomputed (also ``last_recomputed``; ``changed_nodes()`` lists them — none after
        an update with nothing to do)."""
        if not self._any_dirty:
            self._changed_parts = []
            self.last_recomputed = 0
            return 0
        self._ensure_topology()
        n = self._size
        dirty = self._dirty[:n]
        nd = int(np.count_nonzero(dirty))
        self._changed_parts = []
        if nd == 0:  # e.g. the dirty nodes were removed
            self._any_dirty = False
            self.last_recomputed = 0
            return 0
        if nd == self._count:  # everything changed: slices, no gathers
            dirty_idx = None
        else:
            dirty_idx = np.flatnonzero(dirty)
        if dirty_idx is None and self._flat_trs():
            total = self._update_flat()  # fused compose + world + check, block by block
        else:
            self._compose_locals(dirty_idx)
            if dirty_idx is not None and nd <= self._count * _SPARSE_FRACTION:
                total = self._update_sparse(dirty_idx)
            else:
                total = self._update_levels(dirty_idx is None)
        self._dirty[:n] = False
        self._any_dirty = False
        self.last_recomputed = total
        self.version += 1
        for part in self._changed_parts:
            self._stamp[part] = self.version
        return total

    def _flat_trs(self) -> bool:
        """Every row live, a root, and TRS (a flat scene of moving objects)."""
        n = self._size
        return (self._count == n and len(self._levels) == 1 and self._levels[0][2] == slice(0, n)
                and not (self._flags[:n] & MATRIX).any())

    def _update_flat(self) -> int:
        """Everything dirty in a flat TRS tree: compose, copy to world and check block by block
        while the block is in cache (one pass over memory instead of three)."""
        n = self._size
        for s in range(0, n, _BLOCK):
            e = min(s + _BLOCK, n)
            compose_trs(self._t[s:e], self._q[s:e], self._s[s:e], out=self._local[s:e])
            self._write_level(slice(s, e), None)
        self._changed_parts.append(slice(0, n))
        return n

    def _compose_locals(self, dirty_idx: np.ndarray | None) -> None:
        n = self._size
        if dirty_idx is None and self._count == n and not (self._flags[:n] & MATRIX).any():
            for s in range(0, n, _BLOCK):  # blocks: small, cache-resident temporaries
                e = min(s + _BLOCK, n)
                compose_trs(self._t[s:e], self._q[s:e], self._s[s:e], out=self._local[s:e])
            return
        if dirty_idx is None:
            dirty_idx = np.flatnonzero(self._dirty[:n])
        trs = dirty_idx[(self._flags[dirty_idx] & MATRIX) == 0]
        for s in range(0, len(trs), _BLOCK):
            b = trs[s: s + _BLOCK]
            self._local[b] = compose_trs(self._t[b], self._q[b], self._s[b])

    def _write_level(self, sel, par) -> None:
        """world[sel] = world[par] @ local[sel] (par None: roots, world = local), then check
        that every entry is finite and inside float32 range."""
        if isinstance(sel, slice):
            if par is None:
                self._world[sel] = self._local[sel]
            else:
                np.matmul(self._world[par], self._local[sel], out=self._world[sel])
            block = self._world[sel]
        else:
            block = self._local[sel] if par is None else np.matmul(self._world[par], self._local[sel])
            self._world[sel] = block
        if block.size and not (block.max() < WORLD_LIMIT and block.min() > -WORLD_LIMIT):  # NaN fails too
            bad = ~(np.abs(block.reshape(len(block), 16)) < WORLD_LIMIT).all(axis=1)
            rows = (np.arange(sel.start, sel.stop) if isinstance(sel, slice) else sel)[bad]
            raise ParameterError(f"world matrices of nodes {rows[:5].tolist()} overflow float32 range "
                                 "(scales/translations multiply along the hierarchy); fix their "
                                 "transforms or an ancestor's")

    def _update_levels(self, all_dirty: bool) -> int:
        n = self._size
        total = 0
        changed = None if all_dirty else self._dirty[:n].copy()
        for lev, (idx, par, contiguous) in enumerate(self._levels):
            if all_dirty:
                sel, p = (contiguous if contiguous is not None else idx), par
                k = len(idx)
            else:
                c = changed[idx]
                if lev:
                    c |= changed[par]
                    changed[idx] = c
                k = int(np.count_nonzero(c))
                if k == 0:
                    continue
                if k == len(idx):
                    sel, p = (contiguous if contiguous is not None else idx), par
                else:
                    sel, p = idx[c], par[c]
            self._write_level(sel, p if lev else None)
            self._changed_parts.append(sel)
            total += k
        return total

    def _update_sparse(self, dirty_idx: np.ndarray) -> int:
        depth = self._depth[dirty_idx]
        o = np.argsort(depth, kind="stable")
        dsorted, dnodes = depth[o], dirty_idx[o]
        levels_present = np.unique(dsorted)
        starts = np.searchsorted(dsorted, levels_present)
        ends = np.searchsorted(dsorted, levels_present, side="right")
        by_level = {int(lv): dnodes[s:e] for lv, s, e in zip(levels_present, starts, ends)}
        mark = np.zeros(self._size, np.bool_)
        total, cur = 0, np.zeros(0, np.int64)
        lev = int(levels_present[0])
        nlev = len(self._levels)
        while lev < nlev:
            kids = self._children_of(cur) if cur.size else cur
            new = by_level.get(lev)
            if new is not None:
                if kids.size:
                    mark[kids] = True
                    new = new[~mark[new]]
                    mark[kids] = False
                cur = np.concatenate([kids, new]) if kids.size else new
            else:
                cur = kids
            if cur.size == 0:
                nxt = levels_present[levels_present > lev]
                if nxt.size == 0:
                    break
                lev = int(nxt[0])
                continue
            par = self._parent[cur].astype(np.int64)
            self._write_level(cur, par if lev else None)
            self._changed_parts.append(cur)
            total += len(cur)
            lev += 1
        return total
