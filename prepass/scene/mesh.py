"""Mesh: the CPU-side triangle mesh every shape becomes.

A Mesh owns float32 vertex attributes and uint32 indices (triangle list,
counter-clockwise front faces in a right-handed, +Y-up frame). It knows its
bounds (AABB and bounding sphere) and checks itself for NaN/inf before any of
it reaches a GPU buffer.

Its arrays are read-only once it is made (a copy is kept where the caller's own array would
otherwise be frozen): the renderer uploads a mesh when its ``version`` changes, so an edit in
place would be drawn by no frame (found in review: ``mesh.positions[:] *= 2`` had changed
nothing, silently). ``set_vertices`` — or assigning ``positions``, ``normals`` or ``tangents``,
which calls it — replaces vertices; assigning ``colors`` replaces the vertex colours; the UVs and
the indices belong to the mesh (make another for others).

A skinned mesh (``skin=Skin(joints, weights)``, scene/skin.py) keeps its vertices in the bind
pose; ``set_pose(palette)`` moves it (the renderer skins it on the GPU). A morphed mesh
(``morph=Morph(offsets)``, scene/morph.py) keeps its base shape; ``set_morph_weights(w)`` blends
its targets in (on the GPU, before skinning). ``posed()`` gives the deformed attributes on the
CPU, and the bounds are those of the current pose and weights.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np

from ..checks import real_array
from ..errors import ParameterError
from .morph import Morph, morph_vertices_np
from .skin import Skin, skin_vertices_np

#: interleaved GPU vertex layout: position(3) normal(3) uv(2) tangent(4) uv1(2) colour(4) = 18 floats
VERTEX_FLOATS = 18
VERTEX_STRIDE = VERTEX_FLOATS * 4

_EDITS = [0]  # meshes made, and attribute assignments to made meshes (every version bump is one)


def mesh_edits() -> int:
    """A count that changes whenever any Mesh is made or changed (set_vertices, set_pose,
    set_morph_weights, any attribute assigned): while it stands still — and a scene's mesh list
    too (Scene.mesh_list_version) — no mesh of it needs a look (renderers/scene_data.py skips its
    per-mesh checks)."""
    return _EDITS[0]


def mesh_list_state(scene) -> tuple:
    """(the scene's mesh list, its version, mesh_edits()): where two of them are the same —
    :func:`same_mesh_state` — no mesh of the list was made, changed, added or dropped between."""
    return scene.meshes, getattr(scene, "mesh_list_version", None), _EDITS[0]


def same_mesh_state(last: tuple | None, now: tuple) -> bool:
    """Two :func:`mesh_list_state` s the same (the list compared by identity: an id could be a
    freed list's)."""
    return last is not None and last[0] is now[0] and last[1:] == now[1:]


@dataclass(eq=False)
class Mesh:
    positions: np.ndarray  # (V, 3) float32
    normals: np.ndarray  # (V, 3) float32, unit length
    uvs: np.ndarray  # (V, 2) float32
    tangents: np.ndarray  # (V, 4) float32: xyz + handedness (±1)
    indices: np.ndarray  # (T*3,) uint32
    name: str = "mesh"
    uv1: np.ndarray | None = None  # (V, 2) float32 second UV set (glTF TEXCOORD_1); defaults to uvs
    #: (V, 4) float32 linear RGBA vertex colours in [0, 1] (glTF COLOR_0), multiplying the
    #: material's base colour and opacity; None: white
    colors: np.ndarray | None = None
    skin: Skin | None = None  # linear blend skinning (scene/skin.py): the vertices are the bind pose
    morph: Morph | None = None  # morph targets (scene/morph.py): the vertices are the base shape
    #: bumped by set_vertices, set_pose, set_morph_weights and a colours assignment: the renderer
    #: uploads the mesh (or its palette) again and refreshes its bounds
    version: int = field(default=0, init=False)
    #: bumped by set_vertices and a colours assignment (the vertex records changed, not just the pose)
    shape_version: int = field(default=0, init=False)

    def __post_init__(self):
        with np.errstate(over="ignore"):  # beyond float32: inf, which validate_finite names
            self._setup()
        object.__setattr__(self, "_ready", True)
        _EDITS[0] += 1

    def __setstate__(self, state: dict) -> None:
        # a copy (copy.deepcopy, pickle) takes its own copies of its skin and morph (they leave
        # their owner out of their state: Deformer.__getstate__)
        self.__dict__.update(state)
        for d in (self.__dict__.get("skin"), self.__dict__.get("morph")):
            if d is not None and d.owner is None:
                d._owner = weakref.ref(self)
        _EDITS[0] += 1

    def __setattr__(self, name, value):
        if not getattr(self, "_ready", False):
            object.__setattr__(self, name, value)
            return
        try:
            self._assign(name, value)
        finally:  # after the change is written (also for a refused one: a count of looks, not of changes)
            _EDITS[0] += 1

    def _assign(self, name, value):
        # after construction (the module docstring): vertices through set_vertices, colours counted
        # as a change, UVs and indices fixed
        if name in ("positions", "normals", "tangents"):
            self.set_vertices(**{name: value})
            return
        if name in ("uvs", "uv1", "indices"):
            raise ParameterError(f"mesh {self.name!r}: {name} are fixed once the mesh is made (the renderer "
                                 f"keeps its upload); make a new Mesh — set_vertices replaces positions, normals "
                                 f"and tangents")
        if name == "colors":  # checked now (a refused one changes nothing), drawn at the next upload
            before = self.colors
            object.__setattr__(self, name, value)
            try:
                self._check_colors()
            except BaseException:
                object.__setattr__(self, name, before)
                raise
            # the vertex records change, not only a pose: shape_version too, or a renderer that
            # drew the mesh skipped the upload (found in review: recoloured meshes kept their colours)
            object.__setattr__(self, "version", self.version + 1)
            object.__setattr__(self, "shape_version", self.shape_version + 1)
            return
        object.__setattr__(self, name, value)

    @staticmethod
    def _frozen(a: np.ndarray, given) -> np.ndarray:
        """``a`` read-only: copied first where it shares memory with an array of the caller's that
        is, or views, a writeable one (theirs to edit: a read-only view of a writeable array too,
        found in review); else frozen with the arrays it views (this mesh's own conversions, or
        another mesh's frozen arrays: shared, not copied)."""
        if isinstance(given, np.ndarray) and np.shares_memory(a, given):
            base = given
            while isinstance(base, np.ndarray) and not base.flags.writeable:
                base = base.base
            if isinstance(base, np.ndarray):  # writeable: the caller's
                return Mesh._frozen(a.copy(), None)
        view = a
        while isinstance(view, np.ndarray):
            view.flags.writeable = False
            view = view.base
        return a

    def _setup(self):
        self.positions = self._column("positions", self.positions, 3)
        n = len(self.positions)
        self.normals = self._column("normals", self.normals, 3)
        self.uvs = self._column("uvs", self.uvs, 2)
        self.tangents = self._column("tangents", self.tangents, 4)
        self.indices = self._index_array(self.indices)
        if self.uv1 is not None:
            self.uv1 = self._column("uv1", self.uv1, 2)
        self._check_colors()
        for attr in ("normals", "uvs", "tangents") + (("uv1",) if self.uv1 is not None else ()):
            if len(getattr(self, attr)) != n:
                raise ParameterError(
                    f"mesh {self.name!r}: {attr} has {len(getattr(self, attr))} rows, positions has {n}"
                )
        if len(self.indices) % 3:
            raise ParameterError(f"mesh {self.name!r}: index count {len(self.indices)} is not a multiple of 3")
        if len(self.indices) and int(self.indices.max()) >= n:
            raise ParameterError(f"mesh {self.name!r}: index {int(self.indices.max())} out of range (vertex count {n})")
        self.check_deformers()

    def _column(self, attr: str, value, width: int) -> np.ndarray:
        """A vertex attribute as (V, width) float32, from that shape or flat (V·width,). No other: a
        reshape had taken a transposed (width, V) array, which has as many numbers, and scrambled
        the mesh."""
        try:
            a = np.asarray(value)
            if a.dtype.kind not in "iuf":  # strings and bools refused, object arrays of numbers read
                a = real_array(value, f"mesh {self.name!r}: {attr}")
            a = np.ascontiguousarray(a, dtype=np.float32)
        except ParameterError:  # real_array's: strings, bools or other objects
            raise ParameterError(f"mesh {self.name!r}: {attr} must be a (V, {width}) array of numbers "
                                 "(not strings or bools)") from None
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"mesh {self.name!r}: {attr} must be a (V, {width}) array of numbers "
                                 f"({exc})") from None
        if a.size == 0:
            return self._frozen(a.reshape(0, width), value)
        if a.ndim == 1 and a.size % width == 0:  # flat rows (V·width,): one reading only
            return self._frozen(a.reshape(-1, width), value)
        if a.ndim != 2 or a.shape[1] != width:
            hint = " (transposed? pass the array's .T)" if a.ndim == 2 and a.shape[0] == width else ""
            raise ParameterError(f"mesh {self.name!r}: {attr} must be (V, {width}), one row per vertex, got "
                                 f"shape {a.shape}{hint}")
        return self._frozen(a, value)

    def _index_array(self, value) -> np.ndarray:
        """The indices as (T·3,) uint32 from any integer array of whole, non-negative numbers
        ((T, 3) rows too); a fraction or a negative index is named (a cast had truncated 0.7 to 0
        and wrapped −1 to 4294967295)."""
        try:
            a = np.asarray(value)
            if a.dtype.kind not in "iub":
                a = a.astype(np.float64)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"mesh {self.name!r}: indices must be whole numbers ({exc})") from None
        if a.size == 0 or (a.ndim == 2 and (a.shape[1] == 3 or 1 in a.shape)):  # rows, or one row or column
            a = a.reshape(-1)
        if a.ndim != 1:
            raise ParameterError(f"mesh {self.name!r}: indices must be (T·3,) or (T, 3), got shape {a.shape}")
        if a.dtype.kind == "f":
            bad = ~np.isfinite(a) | (a != np.round(a))
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise ParameterError(f"mesh {self.name!r}: index {k} is {float(a[k])!r}, not a whole number")
        if a.size and a.dtype.kind != "u" and (a < 0).any():
            k = int(np.flatnonzero(a < 0)[0])
            raise ParameterError(f"mesh {self.name!r}: index {k} is {int(a[k])}: indices must be ≥ 0")
        if a.size and a.max() > np.iinfo(np.uint32).max:
            raise ParameterError(f"mesh {self.name!r}: index {int(a.max())} is past uint32")
        return self._frozen(np.ascontiguousarray(a, dtype=np.uint32), value)

    def _check_colors(self) -> None:
        """``colors`` as the vertex layout needs them: (V, 4) float32, finite, in [0, 1] ((V, 3) gets
        alpha 1); checked at construction and again at upload (``colors`` may be set later)."""
        if self.colors is None:
            return
        try:
            c = np.asarray(self.colors, dtype=np.float32)
        except (TypeError, ValueError) as exc:  # strings, ragged lists (numpy's own error otherwise)
            raise ParameterError(f"mesh {self.name!r}: colors must be a (V, 3) or (V, 4) array of numbers ({exc})") \
                from None
        if c.ndim != 2 or c.shape[1] not in (3, 4):
            raise ParameterError(f"mesh {self.name!r}: colors must be (V, 3) or (V, 4), got {c.shape}")
        if len(c) != self.vertex_count:
            raise ParameterError(f"mesh {self.name!r}: colors has {len(c)} rows, positions has {self.vertex_count}")
        if c.shape[1] == 3:
            c = np.concatenate([c, np.ones((len(c), 1), np.float32)], axis=1)
        if not np.isfinite(c).all() or (c < 0).any() or (c > 1).any():
            raise ParameterError(f"mesh {self.name!r}: colors must be finite, in [0, 1]")
        if c is not self.colors or self.colors.flags.writeable:  # (the same colours: not a change)
            object.__setattr__(self, "colors", self._frozen(np.ascontiguousarray(c), self.colors))

    @property
    def deformed(self) -> bool:
        """Skinned or morphed: the renderer's deformation pass writes its vertices."""
        return self.skin is not None or self.morph is not None

    def check_deformers(self) -> None:
        """A skinned mesh's skin is a Skin with a row per vertex, and this mesh's alone; a morphed
        mesh's morph likewise (checked at construction, and by the renderer when it uploads the
        mesh: ``skin`` and ``morph`` may be replaced)."""
        for attr, cls, rows in (("morph", Morph, "morph targets have {} vertices"),
                                ("skin", Skin, "skin has {} rows of joints and weights")):
            d = getattr(self, attr)
            if d is None:
                continue
            if not isinstance(d, cls):
                raise ParameterError(f"mesh {self.name!r}: {attr} must be a prepass {cls.__name__} "
                                     f"(scene/{attr}.py), got {type(d).__name__}")
            if d.vertex_count != self.vertex_count:
                raise ParameterError(f"mesh {self.name!r}: its {rows.format(d.vertex_count)}, the mesh "
                                     f"{self.vertex_count} vertices")
            d.attach(self)

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def triangle_count(self) -> int:
        return len(self.indices) // 3

    def set_vertices(self, positions=None, normals=None, tangents=None) -> None:
        """Replace vertex attributes (same vertex count; e.g. a skinned mesh re-posed by
        assets/gltf_animation.py) and bump ``version``; indices and UVs stay."""
        n = self.vertex_count
        for name, value, width in (("positions", positions, 3), ("normals", normals, 3), ("tangents", tangents, 4)):
            if value is None:
                continue
            a = np.ascontiguousarray(value, dtype=np.float32)
            if a.shape != (n, width):
                raise ParameterError(f"mesh {self.name!r}: set_vertices {name} must be ({n}, {width}), got {a.shape}")
            object.__setattr__(self, name, self._frozen(a, value))
        if self.skin is not None:
            self.skin.rest_changed()  # its joint boxes came from the old bind pose
        self.version += 1
        self.shape_version += 1

    def set_pose(self, palette) -> None:
        """Pose a skinned mesh: its skin's palette, (joints, 4, 4) matrices joint world · inverse
        bind (bind space → object space); bumps ``version`` when the palette changed."""
        if self.skin is None:
            raise ParameterError(f"mesh {self.name!r} has no skin: set_pose needs Mesh(..., skin=Skin(joints, weights))")
        self.check_deformers()
        self.skin.set_palette(palette)  # bumps this mesh's version

    def set_morph_weights(self, weights) -> None:
        """The morph targets' weights, (targets,) finite numbers; bumps ``version`` when they changed."""
        if self.morph is None:
            raise ParameterError(f"mesh {self.name!r} has no morph targets: set_morph_weights needs "
                                 f"Mesh(..., morph=Morph(offsets))")
        self.check_deformers()
        self.morph.set_weights(weights)  # bumps this mesh's version

    def posed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions, normals, tangents) as drawn: morphed and skinned on the CPU with the current
        weights and palette (the numpy mirror of the GPU's deformation), or the mesh's own."""
        pos, nrm, tan = self.positions, self.normals, self.tangents
        if self.morph is not None:
            pos, nrm, tan = morph_vertices_np(pos, nrm, tan, self.morph)
        if self.skin is None:
            return pos, nrm, tan
        s = self.skin
        return skin_vertices_np(pos, nrm, tan, s.joints, s.weights, s.palette)

    def validate_finite(self) -> None:
        """Raise if any attribute holds NaN or inf (nothing non-finite may reach a buffer; colours
        are checked — range too — by _check_colors), or if a normal is the zero vector (the
        shaders would fall back to one facing the camera: a flat disc)."""
        self._check_colors()
        for attr in ("positions", "normals", "uvs", "tangents") + (("uv1",) if self.uv1 is not None else ()):
            if not np.isfinite(getattr(self, attr)).all():
                raise ParameterError(f"mesh {self.name!r}: {attr} contains NaN or inf (or values beyond float32)")
        zero = np.flatnonzero(~self.normals.any(axis=1))
        if len(zero):
            raise ParameterError(
                f"mesh {self.name!r}: {len(zero)} normals are zero vectors (the first at vertex {int(zero[0])}); give "
                "every vertex a unit normal — prepass.geometry.compute_vertex_normals(positions, indices) computes them")

    def interleaved(self) -> np.ndarray:
        """(V, 18) float32 array in the GPU vertex layout (see VERTEX_STRIDE)."""
        self.validate_finite()
        uv1 = self.uvs if self.uv1 is None else self.uv1
        colors = np.ones((self.vertex_count, 4), np.float32) if self.colors is None else self.colors
        return np.ascontiguousarray(
            np.concatenate([self.positions, self.normals, self.uvs, self.tangents, uv1, colors], axis=1),
            dtype=np.float32)

    @property
    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi); for a skinned or morphed mesh a box holding its current pose (Skin.pose_bounds,
        Morph.offset_bounds)."""
        if len(self.positions) == 0:
            z = np.zeros(3, np.float32)
            return z, z
        if self.skin is not None:
            return self.skin.pose_bounds(self.positions, self.morph)
        lo, hi = self.positions.min(axis=0), self.positions.max(axis=0)
        if self.morph is not None:
            dlo, dhi = self.morph.offset_bounds()
            return (lo + dlo[0]).astype(np.float32), (hi + dhi[0]).astype(np.float32)
        return lo, hi

    def bounds(self) -> tuple:
        """(sphere centre, sphere radius, AABB lo, AABB hi), the box evaluated once."""
        lo, hi = self.aabb
        return (*self._sphere(lo, hi), lo, hi)

    @property
    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre of the AABB and the radius that encloses every vertex (for a skinned or morphed
        mesh, the box's: its half diagonal)."""
        return self._sphere(*self.aabb)

    def _sphere(self, lo, hi) -> tuple[np.ndarray, float]:
        c = (lo + hi) * 0.5
        if self.deformed:
            return c, float(np.linalg.norm((hi - lo).astype(np.float64)) * 0.5)
        # in float64: a float32 square overflows past 1.8e19 (an infinite radius the culling refused)
        d = self.positions.astype(np.float64) - c
        r = float(np.sqrt((d * d).sum(axis=1).max())) if len(self.positions) else 0.0
        return c, r
