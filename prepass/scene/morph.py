"""Morph: the morph targets (blend shapes) of one Mesh — what the GPU morphs with, and its numpy mirror.

A morphed Mesh keeps its base vertices and carries a ``Morph``: T targets, each a (V, 3) offset of
the positions and, optionally, of the normals and the tangents' xyz, and the T current weights
(glTF 2.0 §3.7.2.2). ``Mesh.set_morph_weights(w)`` replaces the weights; the renderer then morphs
the mesh in the frame's deformation dispatch (``passes/skinning.py``) — before skinning it, when
it has a Skin too — into the vertex buffer every pass draws from.

The maths (``morph_vertices_np``, mirrored by ``shaders/passes/skinning.wgsl``):

* position  p' = p + Σₜ wₜ · Δpₜ;
* normal    n' = normalize(n + Σₜ wₜ · Δnₜ);
* tangent   t' = (normalize(t.xyz + Σₜ wₜ · Δtₜ), t.w) — glTF's targets never move the handedness.

Bounds without morphing on the CPU (``Morph.offset_bounds``): per target and axis the smallest and
largest offset, so Σₜ of [min(wₜ·lo, wₜ·hi), max(wₜ·lo, wₜ·hi)] bounds every vertex's displacement
— per joint of a Skin when the mesh has one (``Skin.pose_bounds`` widens each joint's box by it).
"""

from __future__ import annotations

import numpy as np

from ..checks import real_array
from ..errors import ParameterError
from .deformer import Deformer, group_ranges

#: the most targets a Morph may have (glTF-Validator's practical limit; the loader caps them too)
MAX_TARGETS = 256


class Morph(Deformer):
    """Morph targets of one mesh: ``positions`` (T, V, 3) offsets; ``normals`` and ``tangents``
    (T, V, 3) offsets or None (no change); ``weights`` (T,) the current weights (default 0: the
    base shape). A Morph belongs to one Mesh (a new set of weights bumps that mesh's version)."""

    kind = "morph"

    def __init__(self, positions, normals=None, tangents=None, weights=None, name: str = "morph"):
        self.name = name
        p = real_array(positions, f"morph {name!r}: positions")
        if p.ndim != 3 or p.shape[2] != 3 or not 1 <= p.shape[0] <= MAX_TARGETS:
            raise ParameterError(f"morph {name!r}: positions must be (targets, vertices, 3) with 1..{MAX_TARGETS} "
                                 f"targets, got {p.shape}")
        self.positions = self._offsets(p, "positions")
        self.normals = None if normals is None else self._offsets(real_array(normals, f"morph {name!r}: normals"),
                                                                   "normals")
        self.tangents = None if tangents is None else self._offsets(real_array(tangents, f"morph {name!r}: tangents"),
                                                                     "tangents")
        self.weights = np.zeros(self.target_count, np.float32)
        self._range_cache = None  # (rows, groups, group count, (lo, hi)) of the last _ranges
        if weights is not None:
            self.set_weights(weights)

    def _offsets(self, a: np.ndarray, what: str) -> np.ndarray:
        if a.shape != getattr(self, "positions", a).shape:
            raise ParameterError(f"morph {self.name!r}: {what} must be {self.positions.shape}, got {a.shape}")
        with np.errstate(over="ignore"):
            finite = np.isfinite(a.astype(np.float32)).all()
        if not finite:
            raise ParameterError(f"morph {self.name!r}: {what} contain NaN or inf (or values beyond float32)")
        return np.ascontiguousarray(a, dtype=np.float32)

    @property
    def target_count(self) -> int:
        return self.positions.shape[0]

    @property
    def vertex_count(self) -> int:
        return self.positions.shape[1]

    def set_weights(self, weights) -> None:
        """Replace the weights: (targets,) finite numbers (glTF allows any, usually [0, 1]); the
        owning mesh's ``version`` bumps when they changed (as ``Mesh.set_morph_weights``)."""
        w = real_array(weights, f"morph {self.name!r}: weights").reshape(-1)
        if w.shape != (self.target_count,):
            raise ParameterError(f"morph {self.name!r}: {self.target_count} weights needed, got {w.shape[0]}")
        with np.errstate(over="ignore"):
            w32 = w.astype(np.float32)
        if not np.isfinite(w32).all():
            raise ParameterError(f"morph {self.name!r}: weights must be finite, got {w.tolist()}")
        in_place = isinstance(weights, np.ndarray) and np.shares_memory(weights, self.weights)
        if not in_place and np.array_equal(w32, self.weights):
            return  # the same weights: nothing to morph again (unless edited in place and handed back)
        self.weights = w32
        self.changed()

    def offset_bounds(self, rows=None, groups=None, group_count: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (G, 3): with the current weights, bounds of the displacement Σₜ wₜ·Δpₜ of every
        vertex in each group (``groups``: a group index per entry of ``rows``, vertex indices; default:
        all vertices, one group). The per-target ranges do not depend on the weights: they are made
        once per grouping (the arrays ``rows`` / ``groups`` themselves are the key) and kept."""
        lo_t, hi_t = self._ranges(rows, groups, group_count)
        w = self.weights.astype(np.float64)[:, None, None]
        a, b = w * lo_t, w * hi_t
        return np.minimum(a, b).sum(axis=0), np.maximum(a, b).sum(axis=0)

    def _ranges(self, rows, groups, group_count):
        """(T, G, 3) smallest and largest offset of each target over each group's vertices."""
        cache = self._range_cache
        if cache is not None and cache[0] is rows and cache[1] is groups and cache[2] == group_count:
            return cache[3]
        d = self.positions  # (T, V, 3)
        if rows is None:  # all vertices, one group
            lo_t, hi_t = group_ranges(d, np.zeros(self.vertex_count, np.int64), 1)
        else:
            lo_t, hi_t = group_ranges(d[:, rows], groups, group_count)
        # a group without vertices moves nothing
        lo_t, hi_t = np.where(np.isfinite(lo_t), lo_t, 0.0), np.where(np.isfinite(hi_t), hi_t, 0.0)
        self._range_cache = (rows, groups, group_count, (lo_t, hi_t))
        return lo_t, hi_t


def morph_vertices_np(positions, normals, tangents, morph: Morph, weights=None):
    """numpy mirror of the morph step: (positions (V, 3), normals (V, 3), tangents (V, 4)) float32
    of the base attributes moved by the targets at ``weights`` (default: the morph's); float64 sums."""
    w = np.asarray(morph.weights if weights is None else weights, np.float64)
    pos = np.asarray(positions, np.float64) + np.einsum("t,tvi->vi", w, morph.positions.astype(np.float64))
    nrm = np.asarray(normals, np.float64)
    if morph.normals is not None:
        nrm = nrm + np.einsum("t,tvi->vi", w, morph.normals.astype(np.float64))
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
    tan = np.array(tangents, np.float64)
    if morph.tangents is not None:
        tan[:, :3] += np.einsum("t,tvi->vi", w, morph.tangents.astype(np.float64))
    tan[:, :3] /= np.maximum(np.linalg.norm(tan[:, :3], axis=1, keepdims=True), 1e-30)
    return pos.astype(np.float32), nrm.astype(np.float32), tan.astype(np.float32)
