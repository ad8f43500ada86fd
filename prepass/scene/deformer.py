"""Deformer: what a Skin and a Morph share — they belong to one Mesh, and a change to them bumps
that mesh's ``version`` (the renderer then writes their data again and deforms the mesh)."""

from __future__ import annotations

import weakref


class Deformer:
    """Base of scene/skin.py Skin and scene/morph.py Morph (``kind`` names it in errors)."""

    kind = "deformer"
    name = "deformer"
    _owner = None  # weakref to the Mesh it belongs to (Mesh.check_deformers attaches it)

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
