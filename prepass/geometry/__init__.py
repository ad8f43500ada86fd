"""Procedural geometry: every shape prepass can build as a Mesh.

* :mod:`.supershape` -- the superformula and supershape meshes (+ presets),
* :mod:`.primitives` -- UV sphere, icosphere, cone, box and plane,
* :mod:`.tangents` -- shared area-weighted normals and UV-derived tangent frames.

All generators return a :class:`~prepass.scene.mesh.Mesh` with float32
positions, unit normals, uvs and tangents (xyz + handedness ±1), uint32
indices, counter-clockwise front faces seen from outside, +Y up; bad
arguments raise :class:`~prepass.errors.ParameterError`. UV ``v`` follows the
image convention in every generator: 0 at the top (towards +Y, or the face's up axis),
growing downwards, so an image's top row is at the top of a box face or sphere (glTF's
convention, and the samplers': uv (0, 0) is the top-left texel).
"""

from .primitives import box, cone, icosphere, plane, uv_sphere
from .supershape import MAX_RADIUS, PRESETS, superformula, supershape, supershape_preset
from .tangents import any_orthogonal, compute_tangents, compute_vertex_normals, orthogonalize_tangents

__all__ = [
    "MAX_RADIUS",
    "PRESETS",
    "any_orthogonal",
    "box",
    "compute_tangents",
    "compute_vertex_normals",
    "cone",
    "icosphere",
    "orthogonalize_tangents",
    "plane",
    "superformula",
    "supershape",
    "supershape_preset",
    "uv_sphere",
]
