"""Gielis supershapes: the superformula and the spherical-product mesh.

This module owns

* :func:`superformula` -- Gielis' polar radius ``r(phi)``, vectorised,
* :func:`supershape` -- the 3D spherical product of two superformulae as a
  closed :class:`~prepass.scene.mesh.Mesh` with smooth normals, UVs that wrap a
  texture exactly, and tangents,
* :data:`PRESETS` / :func:`supershape_preset` -- a few named parameter sets.

Parametrisation (Bourke's spherical product)::

    x = r1(theta) cos(theta) * r2(phi) cos(phi)
    y = r1(theta) sin(theta) * r2(phi) cos(phi)        theta in [-pi, pi]
    z = r2(phi) sin(phi)                               phi   in [-pi/2, pi/2]

then rotated so that the formula's z is the mesh's up axis:
``(x, y, z) -> (x, z, -y)`` (a proper rotation, -90 deg about X, so winding and
handedness are preserved).

Topology: theta is sampled at ``u`` columns ``theta_i = -pi + 2 pi i / u``;
column ``u`` (theta = +pi) is column 0 again. Normals and tangents are computed on
the welded grid -- the seam one shared ring of vertices, each pole (phi = ±pi/2) one
vertex -- so they are smooth everywhere: ring vertices take ``dP/dtheta x dP/dphi``
from central differences wrapping across the seam (second-order accurate, exact on
a sphere, provably outward where the radii are > 0), and each pole takes the
area-weighted normal of its triangle fan. The mesh then has the UV sphere's
texture layout: the seam column is duplicated (``u = 0`` and ``u = 1``) and each
pole has one vertex per column, at ``u = (i + 1/2) / u``. A copy has its
original's position and normal bit for bit (a seam copy its tangent too; a pole
copy's tangent follows its column, below), so the surface is closed
(every edge shared by two triangles once copies are identified) and shaded
without a seam, and an image texture wraps exactly. Vertex count:
``(u + 1)(v - 1) + 2u``; triangle count: ``2 u (v - 1)``.

UVs: ``u = (theta + pi) / 2 pi``, ``v = 1 − (phi + pi/2) / pi`` (the image convention: v = 0 at
the upper pole, growing downwards, as the UV sphere's). Tangents follow ``+u`` (dP/dtheta); a
pole vertex's is the mean of its triangle's two ring tangents, orthogonal to the pole's normal.

Robustness: ``r`` may be 0, huge or infinite (large exponents overflow, tiny
``n1`` blows up). :func:`superformula` is evaluated in log space so it stays
exact where a direct ``pow`` would over/underflow, and :func:`supershape`
clamps each radius to ``[0, MAX_RADIUS]`` (``+inf`` becomes the largest finite
radius of that curve, or 1 if it has none; NaN becomes 0), so positions fit
float32. Normals that come out zero-length (collapsed grid / triangles) fall
back to the area-weighted normal, then to the radial direction of the
parameter point, so no NaN or inf ever reaches the Mesh.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from ..checks import real_or_none
from ..errors import ParameterError
from ..scene.mesh import Mesh
from .primitives import check_vertex_count
from .tangents import compute_vertex_normals, image_v, normalize_rows, orthogonalize_tangents

__all__ = ["MAX_RADIUS", "PRESETS", "superformula", "supershape", "supershape_preset"]

#: largest radius a single superformula may contribute. Coordinates are then at
#: most ``MAX_RADIUS**2 = 1e18``, so even squared lengths of positions (bounding
#: spheres, shaders) stay inside float32 range (3.4e38).
MAX_RADIUS = 1e9

_PARAM_NAMES = ("m", "a", "b", "n1", "n2", "n3")


def _finite_real(value, name: str) -> float:
    number = real_or_none(value)  # (checks.py: the same numbers as everywhere; a Decimal had been refused)
    if number is None:
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    value = number
    if not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return value


def _check_formula_params(m, a, b, n1, n2, n3, prefix: str = "") -> tuple[float, ...]:
    """Validate one superformula parameter set; names read ``prefix + name``."""
    vals = [_finite_real(v, f"{prefix}{k}") for k, v in zip(_PARAM_NAMES, (m, a, b, n1, n2, n3))]
    for k, why in (("a", "it divides cos(m*phi/4)"), ("b", "it divides sin(m*phi/4)"), ("n1", "r = (...)^(-1/n1)")):
        if vals[_PARAM_NAMES.index(k)] == 0.0:
            raise ParameterError(f"{prefix}{k} must be non-zero ({why}); use e.g. {prefix}{k}=1")
    return tuple(vals)


def _check_shape(params, name: str) -> tuple[float, ...]:
    if isinstance(params, (str, bytes)) or not hasattr(params, "__len__"):
        raise ParameterError(f"{name} must be a 6-tuple (m, a, b, n1, n2, n3), got {params!r}")
    if len(params) != 6:
        raise ParameterError(
            f"{name} must be a 6-tuple (m, a, b, n1, n2, n3), got {len(params)} values: {tuple(params)!r}"
        )
    return _check_formula_params(*params, prefix=f"{name}.")


def _check_segments(segments) -> tuple[int, int]:
    try:
        su, sv = segments
        if isinstance(su, bool) or isinstance(sv, bool):
            raise TypeError
        su, sv = operator.index(su), operator.index(sv)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"segments must be a pair of integers (u, v), e.g. (64, 32); got {segments!r}") from None
    if su < 3:
        raise ParameterError(f"segments u (around) must be >= 3, got {su}")
    if sv < 2:
        raise ParameterError(f"segments v (pole to pole) must be >= 2, got {sv}")
    check_vertex_count((su + 1) * (sv - 1) + 2 * su, f"supershape segments {segments!r}")
    return su, sv


def superformula(phi, m, a, b, n1, n2, n3) -> np.ndarray:
    """Gielis' superformula ``r(phi) = (|cos(m phi/4)/a|^n2 + |sin(m phi/4)/b|^n3)^(-1/n1)``.

    Vectorised over ``phi`` (any array shape; float64 result of the same
    shape). Parameters must be finite with ``a``, ``b`` and ``n1`` non-zero
    (:class:`~prepass.errors.ParameterError` otherwise).

    Evaluated in log space: with ``L1 = n2 log|cos/a|`` and ``L2 = n3 log|sin/b|``,
    ``log r = -logsumexp(L1, L2) / n1``. This is exact where the direct form
    over/underflows (e.g. ``n = 1e4`` at ``|cos| < 1``), and its limits are the
    mathematical ones: the result may be ``0`` or ``+inf`` (never NaN for
    finite ``phi``); :func:`supershape` clamps those.
    """
    m, a, b, n1, n2, n3 = _check_formula_params(m, a, b, n1, n2, n3)
    try:
        phi = np.asarray(phi, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"phi must be a number or a numeric array, got {phi!r}") from None
    with np.errstate(all="ignore"):
        t = m * phi / 4.0
        l1 = _log_pow(np.abs(np.cos(t) / a), n2)
        l2 = _log_pow(np.abs(np.sin(t) / b), n3)
        # log(e^l1 + e^l2) = hi + log1p(e^(lo - hi)); keep ±inf when hi is infinite
        hi = np.maximum(l1, l2)
        lo = np.minimum(l1, l2)
        lse = np.where(np.isfinite(hi), hi + np.log1p(np.exp(lo - hi)), hi)
        return np.exp(-lse / n1)


def _log_pow(x: np.ndarray, n: float) -> np.ndarray:
    """``log(x ** n)`` for ``x >= 0`` (``-inf``/``+inf`` at ``x = 0``; ``x ** 0 == 1``)."""
    if n == 0.0:
        return np.zeros_like(x)
    return n * np.log(x)


def _sanitize_radii(r: np.ndarray) -> np.ndarray:
    """Clamp radii into ``[0, MAX_RADIUS]``: ``+inf`` -> largest finite radius, NaN -> 0."""
    r = np.array(r, dtype=np.float64)
    r[np.isnan(r) | (r < 0)] = 0.0
    finite = np.isfinite(r)
    if not finite.all():
        r[~finite] = min(float(r[finite].max()), MAX_RADIUS) if finite.any() else 1.0
    return np.minimum(r, MAX_RADIUS)


def _rotate_up(p: np.ndarray) -> np.ndarray:
    """Formula frame (z up) -> mesh frame (+Y up): (x, y, z) -> (x, z, -y)."""
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def _bands(n_bands: int, nu: int, i1: np.ndarray, start: int, cols: int) -> np.ndarray:
    """Triangles of the quads between consecutive rings (``cols`` vertices a ring, the first
    at ``start``; column ``i`` joins column ``i1[i]``), counter-clockwise from outside:
    dP/dtheta x dP/dphi points outward, so (a, b, c) and (a, c, d) with a = (theta_i, phi_j),
    b = (theta_i+1, phi_j), c = (theta_i+1, phi_j+1), d = (theta_i, phi_j+1)."""
    if n_bands <= 0:
        return np.empty((0, 3), np.int64)
    i = np.arange(nu)
    j = np.arange(n_bands)[:, None]
    a = start + j * cols + i
    b = start + j * cols + i1
    c = b + cols
    d = a + cols
    return np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])


def supershape(r1, r2=None, segments=(64, 32), name: str = "supershape") -> Mesh:
    """Spherical-product supershape mesh (see the module docstring).

    ``r1`` and ``r2`` are ``(m, a, b, n1, n2, n3)`` tuples for the longitude
    (theta) and latitude (phi) superformulae; ``r2`` defaults to ``r1``.
    ``segments = (u, v)``: ``u >= 3`` columns around, ``v >= 2`` bands from pole
    to pole. Triangles are counter-clockwise seen from outside.
    """
    p1 = _check_shape(r1, "r1")
    p2 = p1 if r2 is None else _check_shape(r2, "r2")
    nu, nv = _check_segments(segments)

    theta = -np.pi + 2.0 * np.pi * np.arange(nu) / nu  # (nu,), theta = +pi is column 0
    phi = -0.5 * np.pi + np.pi * np.arange(nv + 1) / nv  # (nv+1,), rows 0 and nv are poles
    rad1 = _sanitize_radii(superformula(theta, *p1))
    rad2 = _sanitize_radii(superformula(phi, *p2))

    # ---- positions (formula frame), interior rings j = 1 .. nv-1 -------------
    ct, st = np.cos(theta), np.sin(theta)
    ring_phi = phi[1:-1]
    rho = rad2[1:-1] * np.cos(ring_phi)  # r2(phi) cos(phi) > 0 on interior rings
    zr = rad2[1:-1] * np.sin(ring_phi)
    ring = np.empty((nv - 1, nu, 3))
    ring[..., 0] = rho[:, None] * (rad1 * ct)[None, :]
    ring[..., 1] = rho[:, None] * (rad1 * st)[None, :]
    ring[..., 2] = zr[:, None]
    # poles: cos(±pi/2) is exactly 0 in the maths, so x = y = 0, z = ±r2(±pi/2)
    south = np.array([0.0, 0.0, -rad2[0]])
    north = np.array([0.0, 0.0, rad2[-1]])
    pos_f = np.concatenate([south[None], ring.reshape(-1, 3), north[None]])
    positions = _rotate_up(pos_f)

    # ---- the welded grid: vertex 0 = south pole, 1 + (j-1)*nu + i = ring j column i, last = north.
    # Normals and tangents are computed on it (so they are continuous across the seam and the
    # poles); the mesh itself then gets the texture layout below.
    n_weld = len(positions)
    i = np.arange(nu)
    i1 = (i + 1) % nu  # welded seam: column nu wraps to column 0
    first = 1
    last_ring = 1 + (nv - 2) * nu
    north_id = n_weld - 1
    south_fan = np.stack([np.zeros(nu, np.int64), first + i1, first + i], axis=1)
    north_fan = np.stack([last_ring + i, last_ring + i1, np.full(nu, north_id)], axis=1)
    welded_tris = np.concatenate([south_fan, _bands(nv - 2, nu, i1, start=1, cols=nu), north_fan])

    # ---- grid derivatives: central differences, wrapping around the welded seam
    d_theta = np.roll(ring, -1, axis=1) - np.roll(ring, 1, axis=1)  # ~ 2h dP/dtheta
    above = np.concatenate([ring[1:], np.broadcast_to(north, (1, nu, 3))])
    below = np.concatenate([np.broadcast_to(south, (1, nu, 3)), ring[:-1]])
    d_phi = above - below  # ~ 2h dP/dphi

    # ---- normals ---------------------------------------------------------------
    # Ring vertices: N = dP/dtheta x dP/dphi from the central differences. With
    # P = (rho_j c_i, s_j), c_i = r1(theta_i)(cos, sin), rho = r2 cos(phi),
    # s = r2 sin(phi), one finds N . P = rho_j (c_i x dc_i)(rho_j ds_j - s_j drho_j),
    # a product of 2D cross products of polar points less than pi apart: > 0
    # whenever the radii are, so these normals always point outward. They are
    # second-order accurate and exact on a sphere. Poles (where dP/dtheta
    # vanishes) and any collapsed ring vertex use the area-weighted normal of
    # the welded triangles around them, and zero ones fall back to the radial
    # direction of the parameter point.
    radial_f = np.concatenate(
        [
            [[0.0, 0.0, -1.0]],
            np.stack(
                np.broadcast_arrays(
                    np.cos(ring_phi)[:, None] * ct[None, :],
                    np.cos(ring_phi)[:, None] * st[None, :],
                    np.sin(ring_phi)[:, None],
                ),
                axis=-1,
            ).reshape(-1, 3),
            [[0.0, 0.0, 1.0]],
        ]
    )
    normals = compute_vertex_normals(positions, welded_tris, fallback=_rotate_up(radial_f))
    grid_n, grid_bad = normalize_rows(_rotate_up(np.cross(d_theta, d_phi).reshape(-1, 3)))
    ring_ids = np.arange(1, n_weld - 1)
    use = ~grid_bad
    normals[ring_ids[use]] = grid_n[use]

    # ---- ring tangents: along dP/dtheta, handedness from dP/dphi, Gram-Schmidt ---
    ring_tangents = orthogonalize_tangents(
        normals[1:-1], _rotate_up(d_theta.reshape(-1, 3)), _rotate_up(d_phi.reshape(-1, 3))
    ).reshape(nv - 1, nu, 4)

    # ---- the mesh: the seam column duplicated, one pole vertex per column --------
    # Layout (the UV sphere's): nu south-pole vertices, then nv - 1 rings of nu + 1
    # vertices (column nu is column 0 again, at u = 1), then nu north-pole vertices at the
    # middle of their column (u = (i + 1/2) / nu). A copy has its original's position and
    # normal bit for bit (a seam copy its tangent too), so the surface is closed and smoothly
    # shaded across the seam while a texture wraps exactly.
    cols = nu + 1
    col = np.arange(cols) % nu
    ring_pos = positions[1:-1].reshape(nv - 1, nu, 3)[:, col]
    ring_nrm = normals[1:-1].reshape(nv - 1, nu, 3)[:, col]
    positions = np.concatenate([np.repeat(positions[:1], nu, 0), ring_pos.reshape(-1, 3), np.repeat(positions[-1:], nu, 0)])
    normals = np.concatenate([np.repeat(normals[:1], nu, 0), ring_nrm.reshape(-1, 3), np.repeat(normals[-1:], nu, 0)])
    # a pole vertex's tangent: the mean of the two ring tangents of its triangle, which
    # follow u there, made orthogonal to the pole's normal (same handedness)
    pole_t = []
    for pole_n, ring_t in ((normals[0], ring_tangents[0]), (normals[-1], ring_tangents[-1])):
        t_mean = ring_t[:, :3] + ring_t[(np.arange(nu) + 1) % nu, :3]
        pole_t.append(orthogonalize_tangents(
            np.broadcast_to(pole_n, (nu, 3)), t_mean, np.cross(pole_n, t_mean) * ring_t[:, 3:]
        ))
    tangents = np.concatenate([pole_t[0], ring_tangents[:, col].reshape(-1, 4), pole_t[1]])

    uv_ring = np.empty((nv - 1, cols, 2))
    uv_ring[..., 0] = (np.arange(cols) / nu)[None, :]
    uv_ring[..., 1] = ((ring_phi + 0.5 * np.pi) / np.pi)[:, None]
    pole_u = (np.arange(nu) + 0.5) / nu
    uvs = np.concatenate(
        [np.stack([pole_u, np.zeros(nu)], 1), uv_ring.reshape(-1, 2), np.stack([pole_u, np.ones(nu)], 1)]
    )
    uvs = image_v(uvs)  # texture v: 0 at the top (the image's first row)

    ring0 = nu  # first ring vertex
    last = nu + (nv - 2) * cols  # first vertex of the top ring
    top = nu + (nv - 1) * cols  # first north-pole vertex
    south = np.stack([i, ring0 + i + 1, ring0 + i], axis=1)
    north = np.stack([last + i, last + i + 1, top + i], axis=1)
    tris = np.concatenate([south, _bands(nv - 2, nu, i + 1, start=ring0, cols=cols), north])

    mesh = Mesh(positions, normals, uvs, tangents, tris.reshape(-1), name=name)
    mesh.validate_finite()
    return mesh


#: name -> (r1, r2), each ``(m, a, b, n1, n2, n3)``.
PRESETS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # m = 0: r = (1 + 0)^-1 = 1 everywhere -> the unit sphere
    "sphere": ((0, 1, 1, 1, 1, 1), (0, 1, 1, 1, 1, 1)),
    # m = 4 with n1 = n2 = n3 = n is the superellipse |x|^n + |y|^n = 1 in both
    # directions: a cube with rounded edges
    "rounded_cube": ((4, 1, 1, 10, 10, 10), (4, 1, 1, 10, 10, 10)),
    # the same with n = 2.5 and a squashed height (m = 4: semi-axes a, b)
    "pillow": ((4, 1, 1, 2.5, 2.5, 2.5), (4, 1, 0.45, 2.5, 2.5, 2.5)),
    # five rounded arms (r in [1, 2.4]) on a flat elliptic profile
    # (m = 4, n = 2 is the ellipse with semi-axes a = 1, b = 0.45)
    "star": ((5, 1, 1, 2, 7, 7), (4, 1, 0.45, 2, 2, 2)),
    # six petals (n2 != n3 makes them lopsided) on a flat elliptic profile
    "flower": ((6, 1, 1, 3, 7, 8), (4, 1, 0.5, 2, 2, 2)),
    # sharp spikes in both directions (small n1)
    "urchin": ((7, 1, 1, 0.2, 1.7, 1.7), (7, 1, 1, 0.2, 1.7, 1.7)),
    # octagonal girdle over a rhombic profile (m = 4, n = 1: |x| + |z| = 1).
    # Straight polygon edges need n2 / n1 = 16 / m^2 (second-order match of
    # r ~ |cos(m theta / 4)|^(-n2/n1) to 1 / cos(theta)); large n keeps corners sharp.
    "gem": ((8, 1, 1, 400, 100, 100), (4, 1, 1, 1, 1, 1)),
    # m = 1 / 2 with n1 = 0.5: a clam-like, asymmetric swelling
    "shell": ((1, 1, 1, 0.5, 1, 1), (2, 1, 1, 0.5, 1, 1)),
}


def supershape_preset(name: str, segments=(64, 32)) -> Mesh:
    """The supershape of a named entry of :data:`PRESETS` (the mesh is named after it)."""
    if not isinstance(name, str) or name not in PRESETS:
        raise ParameterError(f"name {name!r} is not a supershape preset; valid names: {', '.join(sorted(PRESETS))}")
    r1, r2 = PRESETS[name]
    return supershape(r1, r2, segments=segments, name=name)
