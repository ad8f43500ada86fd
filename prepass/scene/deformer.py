"""Deformer: what a Skin and a Morph share — they belong to one Mesh, and a change to them bumps
that mesh's ``version`` (the renderer then writes their data again and deforms the mesh)."""

from __future__ import annotations

import weakref

import numpy as np


class Deformer:
    """Base of scene/skin.py Skin and scene/morph.py Morph (``kind`` names it in errors)."""

    kind = "deformer"
    name = "deformer"
    _owner = None  # weakref to the Mesh it belongs to (Mesh.check_deformers attaches it)

    def __getstate__(self) -> dict:
        # a copy (copy.deepcopy, pickle) belongs to no mesh until its mesh takes it again
        # (Mesh.__setstate__): the weak reference to the original's owner neither pickles nor is
        # the copy's (found in review: a deep-copied skin posed the original mesh)
        state = self.__dict__.copy()
        state.pop("_owner", None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    @property
    def owner(self):
        """The Mesh this belongs to (None before one is made with it)."""
        return self._owner() if self._owner is not None else None

    def attach(self, mesh) -> None:
        """Make ``mesh`` the owner (a PrepassError if another mesh has it: its data is that mesh's)."""
        from ..errors import PrepassError

        owner = self.owner
        if owner is not None and owner is not mesh:
            raise PrepassError(f"mesh {mesh.name!r}: {self.kind} {self.name!r} already belongs to mesh "
                               f"{owner.name!r}; give each mesh its own {type(self).__name__}")
        if owner is None:
            self._owner = weakref.ref(mesh)
            self.attached()

    def attached(self) -> None:
        """Called when a mesh takes this deformer (a subclass drops what it kept of another shape)."""

    def changed(self) -> None:
        """The owner's version bumps: the renderer writes this deformer's data again."""
        owner = self.owner
        if owner is not None:
            owner.version += 1


def group_ranges(values: np.ndarray, groups: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and largest value of each group of rows: ``values`` (..., N, k), ``groups`` (N,)
    in [0, count) → (lo, hi), each (..., count, k), ±inf for a group with no row (the rows sorted by
    group once, then one reduceat per bound). Skin's joint boxes and Morph's offset ranges."""
    values = np.asarray(values, np.float64)
    gid = np.asarray(groups, np.int64)
    shape = values.shape[:-2] + (count, values.shape[-1])
    lo, hi = np.full(shape, np.inf), np.full(shape, -np.inf)
    if len(gid):
        order = np.argsort(gid, kind="stable")
        gid, values = gid[order], values[..., order, :]
        starts = np.flatnonzero(np.r_[True, gid[1:] != gid[:-1]])
        lo[..., gid[starts], :] = np.minimum.reduceat(values, starts, axis=-2)
        hi[..., gid[starts], :] = np.maximum.reduceat(values, starts, axis=-2)
    return lo, hi
