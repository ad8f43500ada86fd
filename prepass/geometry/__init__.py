"""Procedural geometry: every shape prepass can build as a Mesh.

* :mod:`.supershape` -- the superformula and welded supershape meshes (+ presets),
* :mod:`.primitives` -- UV sphere, icosphere, cone, box and plane,
* :mod:`.tangents` -- shared area-weighted normals and UV-derived tangent frames.

All generators return a :class:`~prepass.scene.mesh.Mesh` with float32
positions, unit normals, uvs and tangents (xyz + handedness ±1), uint32
indices, counter-clockwise front faces seen from outside, +Y up; bad
arguments raise :class:`~prepass.errors.ParameterError`. UV ``v`` grows
upwards (towards +Y, or along the face's up axis), in every generator.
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
