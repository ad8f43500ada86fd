"""Primitive meshes: UV sphere, icosphere, cone, box and plane.

This module owns the closed-form generators of the everyday shapes. Each
returns a :class:`~prepass.scene.mesh.Mesh` with exact (analytic) normals,
UVs, tangents (xyz + handedness ±1) and counter-clockwise triangles seen from
outside, +Y up. Bad parameters raise :class:`~prepass.errors.ParameterError`.

Spherical parametrisation (shared with :mod:`.supershape` so a sphere and the
"sphere" supershape map textures alike)::

    theta = -pi + 2 pi u,  phi = -pi/2 + pi v
    P = r (cos(theta) cos(phi), sin(phi), -sin(theta) cos(phi))

``u`` runs once around +Y (counter-clockwise seen from above, starting at -X),
``v`` grows from the lower pole (0) to the upper one (1) — in the parametrisation; the meshes carry
the image convention (``tangents.image_v``): texture v = 1 − v, 0 at the upper pole, so an image's
top row is at the top. ``dP/du x dP/dv`` points outward, so the tangent is along ``+u`` and the
bitangent up (towards decreasing texture v) with handedness ``+1``.

Seams: the primitives favour correct texturing over welding. The UV sphere and
cone duplicate their seam column (``u = 0`` and ``u = 1``), and the poles / the
apex get one vertex per segment (with the segment's mid ``u``). Because their
normals are analytic, duplicated vertices carry identical normals, so shading
is still smooth across the seam. The icosphere splits the vertices of the
triangles that straddle the seam; those get ``u`` slightly above 1 (sample
with a repeating address mode).
"""

from __future__ import annotations

import collections.abc
import math
import operator

import numpy as np

from ..checks import real_or_none
from ..errors import ParameterError
from ..scene.mesh import Mesh
from .tangents import compute_tangents, image_v, orthogonalize_tangents

__all__ = ["box", "cone", "icosphere", "plane", "uv_sphere"]

#: icosphere subdivision cap: level 9 already has 2.6 M vertices
MAX_SUBDIVISIONS = 9


# ---------------------------------------------------------------- validation
#: the largest size or radius a primitive takes: the supershapes' largest coordinate (MAX_RADIUS²),
#: so that squared lengths of positions fit float32 (a plane 1e20 wide had an infinite bounding
#: radius and failed only in the renderer's culling, with a message that named nothing: found in review)
MAX_SIZE = 1e18


def _positive(value, name: str) -> float:
    number = real_or_none(value)  # a 0-d array as a number; None for strings, bools, sequences
    if number is None:
        raise ParameterError(f"{name} must be a positive number, got {value!r}")
    value = number
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f"{name} must be positive and finite, got {value!r}")
    if value > MAX_SIZE:  # squared lengths of its positions (bounds, culling) must fit float32
        raise ParameterError(f"{name} must be at most {MAX_SIZE:g}, got {value!r}")
    return value


def _count(value, name: str, minimum: int, maximum: int | None = None) -> int:
    try:
        if isinstance(value, bool):
            raise TypeError
        n = operator.index(value)
    except TypeError:
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}") from None
    if n < minimum:
        raise ParameterError(f"{name} must be >= {minimum}, got {n}")
    if maximum is not None and n > maximum:
        raise ParameterError(f"{name} must be <= {maximum}, got {n}")
    return n


def _vector(value, name: str, length: int, labels: str) -> tuple[float, ...]:
    # anything that is one row of `length` entries (a tuple, an array, a pandas Series); a set or a
    # mapping has no order of its own (a set had been read in hash order, a dict as its keys)
    refused = ParameterError(f"{name} must be {length} positive numbers ({labels}), got {value!r}")
    if isinstance(value, (str, bytes, bytearray, collections.abc.Set, collections.abc.Mapping)) \
            or not hasattr(value, "__len__") and not hasattr(value, "__array__") \
            or (isinstance(value, np.ndarray) and value.ndim != 1):
        raise refused
    try:
        if not hasattr(value, "__len__"):  # an array-like offering only __array__
            value = np.asarray(value)
            if value.ndim != 1:
                raise refused
        if len(value) != length:  # before any conversion (an image passed by mistake is 10⁷ entries)
            raise refused
        if isinstance(value, np.ma.MaskedArray):  # a masked entry is no number (not its hidden data)
            value = [np.ma.masked if m else v for v, m in zip(value.data, np.ma.getmaskarray(value))]
        row = np.asarray(value, dtype=object)  # (nested entries stay entries)
    except ParameterError:
        raise
    except Exception:  # a len() or an __array__ of the caller's own that fails
        raise refused from None
    if row.ndim != 1 or len(row) != length:
        raise refused
    return tuple(_positive(v, f"{name}[{k}] ({labels.split(', ')[k]})") for k, v in enumerate(row))


#: the most vertices a generated mesh may have (16.7 M: ~1.2 GB of vertex data, beyond any device's
#: buffer limit already), so a typo in a segment count is an error, not an out-of-memory
MAX_VERTICES = 1 << 24


def check_vertex_count(count: int, what: str) -> None:
    if count > MAX_VERTICES:
        raise ParameterError(f"{what} would make {count:,} vertices; at most {MAX_VERTICES:,}: use fewer segments")


def _segments2(segments, name: str = "segments") -> tuple[int, int]:
    if isinstance(segments, (str, bytes)) or not hasattr(segments, "__len__") or len(segments) != 2:
        raise ParameterError(f"{name} must be a pair of integers (u, v), e.g. (32, 16); got {segments!r}")
    return _count(segments[0], f"{name} u (around)", 3), _count(segments[1], f"{name} v (pole to pole)", 2)


# ---------------------------------------------------------------- helpers
def _sphere_dir(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Unit direction of the shared spherical parametrisation (see module docstring)."""
    cp = np.cos(phi)
    return np.stack([np.cos(theta) * cp, np.sin(phi), -np.sin(theta) * cp], axis=-1)


def _sphere_frame(theta: np.ndarray, phi: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Tangent frames from the analytic derivatives of the spherical parametrisation.

    ``dP/dtheta ~ (-sin theta, 0, -cos theta)`` (the cos(phi) factor dropped, so it
    is defined at the poles too) and ``dP/dphi = (-sin phi cos theta, cos phi,
    sin phi sin theta)``.
    """
    t = np.stack([-np.sin(theta), np.zeros_like(theta), -np.cos(theta)], axis=-1)
    b = np.stack([-np.sin(phi) * np.cos(theta), np.cos(phi), np.sin(phi) * np.sin(theta)], axis=-1)
    return orthogonalize_tangents(normals, t, b)


def _grid_quads(rows: int, cols: int, start: int = 0) -> np.ndarray:
    """CCW triangles (a, b, c), (a, c, d) of a rows x cols vertex grid (row-major)."""
    j, i = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = start + j * cols + i
    b, c, d = a + 1, a + cols + 1, a + cols
    return np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])


# ---------------------------------------------------------------- shapes
def uv_sphere(radius=1.0, segments=(32, 16), name: str = "uv_sphere") -> Mesh:
    """Latitude/longitude sphere of ``radius`` with ``segments = (u >= 3, v >= 2)``.

    The seam column is duplicated (``u = 0`` and ``u = 1``) and each pole has one
    vertex per column, so textures wrap exactly; normals are analytic.
    """
    r = _positive(radius, "radius")
    nu, nv = _segments2(segments)
    check_vertex_count(2 * nu + (nv - 1) * (nu + 1), f"uv_sphere segments {tuple(segments)!r}")
    # interior rings: (nv - 1) rows of nu + 1 vertices (seam duplicated)
    u = np.arange(nu + 1) / nu
    v = np.arange(1, nv) / nv
    uu, vv = np.meshgrid(u, v)
    # poles: nu vertices each, at the middle of their column
    pu = (np.arange(nu) + 0.5) / nu
    all_u = np.concatenate([pu, uu.reshape(-1), pu])
    all_v = np.concatenate([np.zeros(nu), vv.reshape(-1), np.ones(nu)])
    theta = -np.pi + 2.0 * np.pi * all_u
    phi = -0.5 * np.pi + np.pi * all_v
    normals = _sphere_dir(theta, phi)
    normals[:nu] = (0.0, -1.0, 0.0)  # exact poles (cos(±pi/2) is not exactly 0 in floats)
    normals[-nu:] = (0.0, 1.0, 0.0)
    positions = r * normals

    cols = nu + 1
    ring0 = nu  # first interior vertex
    last = nu + (nv - 2) * cols  # first vertex of the top interior ring
    top = nu + (nv - 1) * cols  # first north pole vertex
    i = np.arange(nu)
    south = np.stack([i, ring0 + i + 1, ring0 + i], axis=1)
    north = np.stack([last + i, last + i + 1, top + i], axis=1)
    tris = np.concatenate([south, _grid_quads(nv - 1, cols, start=ring0), north])
    tangents = _sphere_frame(theta, phi, normals)
    uvs = np.stack([all_u, all_v], axis=1)
    uvs = image_v(uvs)
    return Mesh(positions, normals, uvs, tangents, tris.reshape(-1), name=name)


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    t = (1.0 + math.sqrt(5.0)) / 2.0
    verts = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
         [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
         [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
        dtype=np.float64,
    )
    faces = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
         [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
         [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
         [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]],
        dtype=np.int64,
    )
    verts /= np.linalg.norm(verts, axis=1, keepdims=True)
    # make every face CCW from outside (face normal . centroid > 0)
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    flip = (np.cross(b - a, c - a) * (a + b + c)).sum(axis=1) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return verts, faces


def _subdivide(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle into 4 through its (shared, re-projected) edge midpoints."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    uniq, inv = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    mid = verts[uniq[:, 0]] + verts[uniq[:, 1]]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    f = len(faces)
    inv = inv.reshape(-1) + len(verts)
    ab, bc, ca = inv[:f], inv[f : 2 * f], inv[2 * f :]
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    new = np.concatenate(
        [np.stack(x, axis=1) for x in ((a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca))]
    )
    return np.concatenate([verts, mid]), new


def icosphere(radius=1.0, subdivisions=2, name: str = "icosphere") -> Mesh:
    """Geodesic sphere: an icosahedron split ``subdivisions`` times (0..9).

    Vertices = 10 * 4^s + 2 before UV seam splitting. UVs use the shared
    spherical mapping; vertices of triangles crossing the seam are duplicated
    with ``u + 1``, pole vertices are duplicated per triangle with the mean
    ``u`` of the triangle's other corners.
    """
    r = _positive(radius, "radius")
    levels = _count(subdivisions, "subdivisions", 0, MAX_SUBDIVISIONS)
    verts, faces = _icosahedron()
    for _ in range(levels):
        verts, faces = _subdivide(verts, faces)

    # per-vertex spherical coordinates: x = cos(th) cos(ph), z = -sin(th) cos(ph)
    theta = np.arctan2(-verts[:, 2], verts[:, 0])
    u_vert = (theta + np.pi) / (2.0 * np.pi)
    u_vert = np.where(u_vert >= 1.0 - 1e-12, 0.0, u_vert)  # seam (theta = ±pi) -> u = 0
    v_vert = (np.arcsin(np.clip(verts[:, 1], -1.0, 1.0)) + 0.5 * np.pi) / np.pi
    pole = np.abs(verts[:, 1]) > 1.0 - 1e-12

    # per-corner u: unwrap triangles that straddle the seam, give poles their neighbours' u
    cu = u_vert[faces]
    wrap = (cu.max(axis=1) - cu.min(axis=1)) > 0.5
    cu = np.where(wrap[:, None] & (cu < 0.5), cu + 1.0, cu)
    cpole = pole[faces]
    if cpole.any():
        others = np.where(cpole, 0.0, cu).sum(axis=1) / np.maximum((~cpole).sum(axis=1), 1)
        cu = np.where(cpole, others[:, None], cu)

    # one output vertex per distinct (source vertex, u)
    keys = np.stack([faces.reshape(-1).astype(np.float64), cu.reshape(-1)], axis=1)
    uniq, inv = np.unique(keys, axis=0, return_inverse=True)
    src = uniq[:, 0].astype(np.int64)
    out_u = uniq[:, 1]
    normals = verts[src]
    out_v = v_vert[src]
    th = -np.pi + 2.0 * np.pi * out_u
    ph = -0.5 * np.pi + np.pi * out_v
    tangents = _sphere_frame(th, ph, normals)
    uvs = np.stack([out_u, out_v], axis=1)
    uvs = image_v(uvs)
    return Mesh(r * normals, normals, uvs, tangents, inv.reshape(-1), name=name)


def cone(radius=1.0, height=1.0, segments=32, name: str = "cone") -> Mesh:
    """Cone with its base disc (capped, facing -Y) at y = 0 and its apex at y = height.

    Side: smooth analytic normals ``(h cos(theta), r, -h sin(theta)) / sqrt(h^2 + r^2)``
    (the slant-surface normal), duplicated seam column, one apex vertex per
    segment (normal at the segment's mid angle). UVs: side ``u`` around (as in
    the spheres), texture ``v`` 0 at the apex and 1 at the base (image convention); the cap uses the planar map
    ``(0.5 + x / 2r, 0.5 − z / 2r)``.
    """
    r = _positive(radius, "radius")
    h = _positive(height, "height")
    n = _count(segments, "segments", 3)
    check_vertex_count(3 * n + 2, f"cone segments {n}")

    slant = math.hypot(h, r)
    u_base = np.arange(n + 1) / n
    u_apex = (np.arange(n) + 0.5) / n
    th_base = -np.pi + 2.0 * np.pi * u_base
    th_apex = -np.pi + 2.0 * np.pi * u_apex
    zeros = np.zeros(n + 1)
    base = np.stack([r * np.cos(th_base), zeros, -r * np.sin(th_base)], axis=1)
    apex = np.tile([0.0, h, 0.0], (n, 1))

    def side_normal(th):
        return np.stack([h * np.cos(th), np.full_like(th, r), -h * np.sin(th)], axis=1) / slant

    def around(th):  # d(base ring)/d(theta) direction
        return np.stack([-np.sin(th), np.zeros_like(th), -np.cos(th)], axis=1)

    side_pos = np.concatenate([base, apex])
    side_nrm = np.concatenate([side_normal(th_base), side_normal(th_apex)])
    side_uv = np.concatenate([np.stack([u_base, zeros], 1), np.stack([u_apex, np.ones(n)], 1)])
    # bitangent (+v) runs from the base towards the apex
    ring_at = lambda th: np.stack([r * np.cos(th), np.zeros_like(th), -r * np.sin(th)], axis=1)  # noqa: E731
    side_bit = np.concatenate([apex[:1] - base, apex - ring_at(th_apex)])
    side_tan = orthogonalize_tangents(side_nrm, np.concatenate([around(th_base), around(th_apex)]), side_bit)
    i = np.arange(n)
    side_tris = np.stack([i, i + 1, n + 1 + i], axis=1)  # (base_i, base_i+1, apex_i): CCW from outside

    # cap: centre + n ring vertices, all facing -Y; (centre, ring_i+1, ring_i) is CCW seen from below
    th_cap = th_base[:n]
    cap_pos = np.concatenate([[[0.0, 0.0, 0.0]], base[:n]])
    cap_nrm = np.tile([0.0, -1.0, 0.0], (n + 1, 1))
    # (in the image convention already, texture v = 1 − the planar map's: the side's is flipped below)
    cap_uv = np.concatenate([[[0.5, 0.5]], np.stack([0.5 + 0.5 * np.cos(th_cap), 0.5 + 0.5 * np.sin(th_cap)], 1)])
    cap_tris_local = np.stack([np.zeros(n, np.int64), 1 + (i + 1) % n, 1 + i], axis=1)
    cap_tan = compute_tangents(cap_pos, cap_nrm, cap_uv, cap_tris_local)
    off = len(side_pos)

    positions = np.concatenate([side_pos, cap_pos])
    normals = np.concatenate([side_nrm, cap_nrm])
    uvs = np.concatenate([image_v(side_uv), cap_uv])
    tangents = np.concatenate([side_tan, cap_tan])
    tris = np.concatenate([side_tris, cap_tris_local + off])
    return Mesh(positions, normals, uvs, tangents, tris.reshape(-1), name=name)


def _quads(centres, normals, u_half, v_half) -> tuple[np.ndarray, ...]:
    """Flat quads (one per row): corners ``c ± U ± V`` with ``U x V`` along ``n``.

    Corner order (-U-V, +U-V, +U+V, -U+V) with uvs (0,0) (1,0) (1,1) (0,1) and
    triangles (0,1,2), (0,2,3): counter-clockwise seen from the ``n`` side.
    """
    s = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)
    pos = centres[:, None, :] + s[None, :, 0:1] * u_half[:, None, :] + s[None, :, 1:2] * v_half[:, None, :]
    k = len(centres)
    nrm = np.repeat(normals, 4, axis=0)
    uvs = np.tile((s + 1.0) * 0.5, (k, 1))
    tan = orthogonalize_tangents(nrm, np.repeat(u_half, 4, axis=0), np.repeat(v_half, 4, axis=0))
    base = 4 * np.arange(k)[:, None]
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3)
    return pos.reshape(-1, 3), nrm, uvs, tan, tris


def box(size=(1.0, 1.0, 1.0), name: str = "box") -> Mesh:
    """Axis-aligned box centred on the origin: 6 flat faces, 24 vertices.

    Each face has its own 4 vertices (flat normals) and the full [0, 1]^2 UV
    square in the image convention: texture ``v`` 0 at the top of the side faces, growing downwards;
    on top it grows towards +Z, on the bottom towards −Z.
    """
    half = np.array(_vector(size, "size", 3, "x, y, z")) * 0.5
    # (normal, u axis, v axis) with u x v = normal
    faces = np.array(
        [
            [[1, 0, 0], [0, 0, -1], [0, 1, 0]],
            [[-1, 0, 0], [0, 0, 1], [0, 1, 0]],
            [[0, 1, 0], [1, 0, 0], [0, 0, -1]],
            [[0, -1, 0], [1, 0, 0], [0, 0, 1]],
            [[0, 0, 1], [1, 0, 0], [0, 1, 0]],
            [[0, 0, -1], [-1, 0, 0], [0, 1, 0]],
        ],
        dtype=np.float64,
    )
    n, u, v = faces[:, 0], faces[:, 1], faces[:, 2]
    pos, nrm, uvs, tan, tris = _quads(n * half, n, u * half, v * half)
    uvs = image_v(uvs)
    return Mesh(pos, nrm, uvs, tan, tris.reshape(-1), name=name)


def plane(size=(1.0, 1.0), name: str = "plane") -> Mesh:
    """Quad in the XZ plane through the origin, facing +Y, ``size = (x, z)``.

    ``u`` runs along +X and texture ``v`` along +Z (0 at the far edge, −Z: the image's top row for
    a camera on +Z); the tangent is +X with handedness +1 (the bitangent −Z, towards decreasing v).
    """
    sx, sz = _vector(size, "size", 2, "x, z")
    pos, nrm, uvs, tan, tris = _quads(
        np.zeros((1, 3)),
        np.array([[0.0, 1.0, 0.0]]),
        np.array([[sx * 0.5, 0.0, 0.0]]),
        np.array([[0.0, 0.0, -sz * 0.5]]),
    )
    uvs = image_v(uvs)
    return Mesh(pos, nrm, uvs, tan, tris.reshape(-1), name=name)
