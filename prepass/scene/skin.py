"""Skin: linear blend skinning data of one Mesh — what the GPU skins with, and its numpy mirror.

A skinned Mesh keeps its vertices in the bind pose (the space its joints' inverse bind matrices
map to) and carries a ``Skin``: per vertex four joint indices and four weights (rows sum to 1),
and the *palette* — one 4×4 matrix per joint, joint world · inverse bind, i.e. bind space → the
space the mesh's object is drawn in. ``Mesh.set_pose(palette)`` replaces the palette; the
renderer then skins every such mesh in one compute dispatch per frame
(``passes/skinning.py``, ``shaders/passes/skinning.wgsl``) into the vertex buffer every pass
draws from, so the geometry, shadow, forward, velocity and occlusion passes draw a skinned mesh
exactly like a rigid one, and a mesh skinned once serves every shadow map of the frame.

The maths (``skin_vertices_np``, mirrored by ``shaders/lib/skinning.wgsl``): with
B = Σₖ wₖ · palette[jₖ] (the blended matrix of the vertex),

* position  p' = B · (p, 1);
* normal    n' = normalize(cof(B₃ₓ₃) · n · sign(det B₃ₓ₃)) — the cofactor is the inverse
  transpose up to a positive scale: right under non-uniform scale and mirroring, finite for a
  singular blend (as ``lib/instance.wgsl normal_matrix``);
* tangent   t' = (normalize(B₃ₓ₃ · t.xyz), t.w · sign(det B₃ₓ₃)) — tangents lie in the surface,
  and a mirror flips the bitangent.

Bounds without skinning on the CPU (``Skin.pose_bounds``): a skinned vertex is a convex
combination of the points palette[jₖ] · p, each inside the box of palette[jₖ] applied to the
bind-pose box of the vertices joint jₖ influences (weight > 0). So the box of those transformed
joint boxes holds the posed mesh — 8 corners per joint, no per-vertex work per pose. It is
conservative (a joint's box is transformed whole); culling and the shadow cache use it.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from .deformer import Deformer, group_ranges

#: influences per vertex (glTF's JOINTS_0 / WEIGHTS_0)
INFLUENCES = 4


class Skin(Deformer):
    """Joint indices, weights and the current palette of one skinned mesh.

    ``joints``: (V, 4) integer indices into the palette; ``weights``: (V, 4) non-negative,
    each row with a positive sum (normalised here to 1); ``joint_count``: the palette's length
    (default: the largest index + 1). The palette starts as identities (the bind pose). A Skin
    belongs to one Mesh (its joint boxes are that mesh's; a new palette bumps that mesh's version)."""

    kind = "skin"

    def __init__(self, joints, weights, joint_count: int | None = None, name: str = "skin"):
        self.name = name
        j = np.asarray(joints)
        w = np.asarray(weights, dtype=np.float64)
        if j.ndim != 2 or j.shape[1] != INFLUENCES or w.shape != j.shape:
            raise ParameterError(f"skin {name!r}: joints and weights must both be (V, {INFLUENCES}); "
                                 f"got {j.shape} and {w.shape}")
        if len(j) and not np.issubdtype(j.dtype, np.integer):
            raise ParameterError(f"skin {name!r}: joints must be integers, got {j.dtype}")
        if len(j) and int(j.min()) < 0:
            raise ParameterError(f"skin {name!r}: joint index {int(j.min())} is negative")
        top = int(j.max()) + 1 if len(j) else 0
        joint_count = top if joint_count is None else int(joint_count)
        if joint_count < max(top, 1):
            raise ParameterError(f"skin {name!r}: joint index {top - 1} needs a palette of {top} joints, "
                                 f"joint_count is {joint_count}" if top else
                                 f"skin {name!r}: joint_count must be at least 1, got {joint_count}")
        if not np.isfinite(w).all() or (w < 0).any():
            raise ParameterError(f"skin {name!r}: weights must be finite and non-negative")
        total = w.sum(axis=1)
        if (total <= 0).any():
            raise ParameterError(f"skin {name!r}: vertex {int(np.flatnonzero(total <= 0)[0])} has no weight "
                                 f"(every row of weights needs a positive sum)")
        self.joints = np.ascontiguousarray(j, dtype=np.uint32)
        self.weights = np.ascontiguousarray(w / total[:, None], dtype=np.float32)
        self.joint_count = joint_count
        self.palette = np.tile(np.eye(4, dtype=np.float32), (joint_count, 1, 1))
        self._boxes = None
        self._corners = None  # (used joint indices, their boxes' corners): used_corners
        self.mirrored = False  # the palette mirrors the mesh (see set_palette)
        # each joint's share of the weights: which sign of the palette's determinant the mesh takes
        self._mass = np.bincount(self.joints.reshape(-1).astype(np.int64), self.weights.reshape(-1).astype(np.float64),
                                 minlength=joint_count)

    def attached(self) -> None:
        self.rest_changed()  # the joint boxes are the owner's vertices'

    @property
    def vertex_count(self) -> int:
        return len(self.joints)

    def set_palette(self, palette) -> None:
        """Replace the palette: (joint_count, 4, 4) affine matrices, finite in float32; the owning
        mesh's ``version`` bumps when it changed (as ``Mesh.set_pose``)."""
        m = np.asarray(palette, dtype=np.float64)
        if m.shape != (self.joint_count, 4, 4):
            raise ParameterError(f"skin {self.name!r}: the palette must be ({self.joint_count}, 4, 4), got {m.shape}")
        with np.errstate(over="ignore"):
            p = m.astype(np.float32)
        if not np.isfinite(p).all():
            raise ParameterError(f"skin {self.name!r}: the palette contains NaN or inf (or values beyond float32)")
        if np.abs(m[:, 3] - (0.0, 0.0, 0.0, 1.0)).max() > 1e-6:
            raise ParameterError(f"skin {self.name!r}: palette matrices must be affine (last row 0, 0, 0, 1)")
        # the same pose: nothing to skin again, no shadow map to redraw — unless the caller edited the
        # stored palette in place and hands it back (equal to itself, but new to the GPU)
        in_place = isinstance(palette, np.ndarray) and np.shares_memory(palette, self.palette)
        if not in_place and np.array_equal(p, self.palette):
            return
        self.palette = p
        # a palette of negative determinant mirrors the skinned vertices and reverses their winding:
        # the mesh draws with clockwise front faces where the joints holding most of its weight do
        # (one side per mesh: a skin mixing mirrored and unmirrored joints is drawn by the majority)
        det = np.linalg.det(m[:, :3, :3])
        self.mirrored = bool(self._mass[det < 0].sum() > self._mass[det >= 0].sum())
        self.changed()  # the renderer writes the palettes again and skins

    def rest_changed(self) -> None:
        """The mesh's bind-pose vertices changed (Mesh.set_vertices): its joint boxes are made again."""
        self._boxes = None
        self._corners = None

    def joint_boxes(self, positions: np.ndarray) -> tuple:
        """(used (J,) bool, lo (J, 3), hi (J, 3), vertex rows, their joints): per joint, the
        bind-pose box of the vertices it influences with a positive weight, and those
        (vertex, joint) pairs (computed once per skin)."""
        if self._boxes is None:
            pos = np.asarray(positions, np.float64)
            keep = self.weights > 0
            rows = np.repeat(np.arange(len(pos)), INFLUENCES).reshape(-1, INFLUENCES)[keep]
            which = self.joints[keep].astype(np.int64)
            lo, hi = group_ranges(pos[rows], which, self.joint_count)
            used = np.isfinite(lo[:, 0])
            self._boxes = (used, lo, hi, rows, which)
        return self._boxes

    def used_corners(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(indices of the joints that influence a vertex, (U, 8, 3) the corners of their bind-pose
        boxes) — what pose_bounds moves through the palette, made once per skin."""
        if self._corners is None:
            used, lo, hi, _, _ = self.joint_boxes(positions)
            idx = np.flatnonzero(used)
            self._corners = (idx, np.where(_CORNER_BITS, hi[idx][:, None, :], lo[idx][:, None, :]))
        return self._corners

    def pose_bounds(self, positions: np.ndarray, morph=None) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) float32: a box holding the mesh skinned with the current palette (``morph``:
        the mesh's Morph, whose current displacement widens each joint's box first)."""
        used, lo, hi, rows, which = self.joint_boxes(positions)
        if not used.any():
            z = np.zeros(3, np.float32)
            return z, z
        if morph is None:
            idx, corners = self.used_corners(positions)
        else:
            dlo, dhi = morph.offset_bounds(rows, which, self.joint_count)
            idx = np.flatnonzero(used)
            corners = np.where(_CORNER_BITS, (hi + dhi)[idx][:, None, :], (lo + dlo)[idx][:, None, :])  # (U, 8, 3)
        lo, hi = posed_boxes([(self.palette[idx], corners)])
        return lo[0], hi[0]


def posed_boxes(batch: list) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) float32 (K, 3): the boxes of K posed skins, each given as (the palette matrices of its
    used joints (U, 4, 4), those joints' bind-pose box corners (U, 8, 3)) — the corners through the
    matrices in one matmul, min/max per skin. (Skin.pose_bounds, and the renderer for every re-posed
    mesh at once: one where and one matmul, ~4× cheaper than eight wheres and an einsum.)"""
    c = np.concatenate([b[1] for b in batch])  # (ΣU, 8, 3)
    mat = np.concatenate([b[0] for b in batch]).astype(np.float64)
    pts = c @ np.swapaxes(mat[:, :3, :3], 1, 2) + mat[:, None, :3, 3]  # (ΣU, 8, 3)
    starts = np.concatenate([[0], np.cumsum([len(b[0]) for b in batch])[:-1]])
    lo = np.minimum.reduceat(pts.min(axis=1), starts, axis=0)
    hi = np.maximum.reduceat(pts.max(axis=1), starts, axis=0)
    return lo.astype(np.float32), hi.astype(np.float32)


#: the eight corners of a box as (lo/hi per axis) choices, in np.ndindex(2, 2, 2) order
_CORNER_BITS = np.array(list(np.ndindex(2, 2, 2)), bool)[None]


def skin_vertices_np(positions, normals, tangents, joints, weights, palette):
    """numpy mirror of linear blend skinning (``shaders/lib/skinning.wgsl``): (positions (V, 3),
    normals (V, 3), tangents (V, 4)) float32 from bind-pose attributes, (V, 4) joints and weights
    and the (J, 4, 4) palette; computed in float64."""
    blend = np.einsum("vk,vkij->vij", np.asarray(weights, np.float64),
                      np.asarray(palette, np.float64)[np.asarray(joints, np.int64)])  # (V, 4, 4)
    lin = blend[:, :3, :3]
    pos = np.einsum("vij,vj->vi", lin, np.asarray(positions, np.float64)) + blend[:, :3, 3]
    a, b, c = lin[:, :, 0], lin[:, :, 1], lin[:, :, 2]
    det = np.einsum("vi,vi->v", a, np.cross(b, c))
    sign = np.where(det < 0, -1.0, 1.0)
    cof = np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=1) * sign[:, None, None]
    n = np.einsum("vji,vj->vi", cof, np.asarray(normals, np.float64))
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    tangents = np.asarray(tangents, np.float64)
    tx = np.einsum("vij,vj->vi", lin, tangents[:, :3])
    tx /= np.maximum(np.linalg.norm(tx, axis=1, keepdims=True), 1e-30)
    tan = np.c_[tx, tangents[:, 3] * sign]
    return pos.astype(np.float32), n.astype(np.float32), tan.astype(np.float32)
