"""Vertex normals and tangent frames for triangle meshes.

This module owns the per-vertex shading frame every geometry generator in
``prepass.geometry`` hands to a :class:`~prepass.scene.mesh.Mesh`:

* :func:`compute_vertex_normals` -- area-weighted smooth normals of an indexed
  triangle list (degenerate triangles contribute nothing; vertices left with a
  zero normal get a fallback direction),
* :func:`compute_tangents` -- per-vertex tangents from the UV derivatives of the
  triangles (Lengyel's method), Gram-Schmidt orthogonalised against the normal,
  with the bitangent handedness in ``w``,
* :func:`orthogonalize_tangents` -- the last step of the above, for generators
  that already know a tangent direction analytically,
* :func:`any_orthogonal` -- a unit vector orthogonal to each given normal, the
  fallback for degenerate tangents,
* :func:`normalize_rows` -- overflow/underflow-safe row normalisation.

Conventions (shared with the Mesh): triangles are counter-clockwise seen from
the side the normal points to; ``tangent.w`` is ``+1`` or ``-1`` and the shader
reconstructs the bitangent as ``B = w * cross(N, T.xyz)``. T points along +u and
B towards *decreasing* v — up in the image, texture v being 0 at the image's top
row — which is glTF's frame (MikkTSpace's, as exporters write TANGENT) for its
OpenGL-style normal maps (+Y up): a standard, unmirrored layout has w = +1.

All maths is done in float64 and vectorised over vertices / triangles; results
are float64 arrays (the Mesh casts them to float32).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["any_orthogonal", "compute_tangents", "compute_vertex_normals", "image_v", "normalize_rows",
           "orthogonalize_tangents"]

def _as_array(value, name: str, cols: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ParameterError(f"{name} must be a numeric (V, {cols}) array ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ParameterError(f"{name} must have shape (V, {cols}), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ParameterError(f"{name} contains NaN or inf; pass finite values only")
    return arr


def _directions(value, name: str) -> np.ndarray:
    """(V, 3) finite directions; one (3,) vector is one row."""
    if np.ndim(value) == 1 and np.size(value) == 3:
        value = np.reshape(value, (1, 3))
    return _as_array(value, name, 3)


def _like_normals(value, name: str, normals: np.ndarray) -> np.ndarray:
    """Rough directions of the normals' shape (one (3,) vector for one normal), non-finite
    entries as 0 (they then fall back)."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be a numeric (V, 3) array") from None
    if a.shape == (3,):  # one direction for every normal
        a = np.broadcast_to(a, normals.shape)
    if a.shape != normals.shape:
        raise ParameterError(f"{name} must have the normals' shape {normals.shape}, got {a.shape}")
    return np.where(np.isfinite(a), a, 0.0)


def _as_triangles(indices, vertex_count: int) -> np.ndarray:
    try:
        idx = np.asarray(indices)
    except (TypeError, ValueError, OverflowError) as exc:  # pragma: no cover - numpy rarely refuses
        raise ParameterError(f"indices must be an integer array ({exc})") from None
    if idx.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if not np.issubdtype(idx.dtype, np.integer):
        raise ParameterError(f"indices must be integers, got dtype {idx.dtype}")
    if idx.size % 3:
        raise ParameterError(f"indices must hold whole triangles (a multiple of 3), got {idx.size}")
    idx = idx.reshape(-1, 3).astype(np.int64)
    if idx.min() < 0 or idx.max() >= vertex_count:
        raise ParameterError(
            f"indices must lie in [0, {vertex_count}) (the vertex count), got [{idx.min()}, {idx.max()}]"
        )
    return idx


def normalize_rows(v, eps: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Unit rows of the (N, 3) array ``v`` and a mask of the rows that were zero.

    A row counts as zero when its largest absolute component is ``<= eps`` or
    when it holds NaN/inf; such rows come back as zero vectors, flagged in the
    mask. Each row is divided by its largest component before its length is
    taken, so the squared length can neither overflow nor underflow.
    """
    v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
    with np.errstate(all="ignore"):
        scale = np.abs(v).max(axis=1)
        bad = ~(scale > eps) | ~np.isfinite(v).all(axis=1)
        w = np.where(bad[:, None], 0.0, v) / np.where(bad, 1.0, scale)[:, None]
        length = np.sqrt((w * w).sum(axis=1))  # in [1, sqrt(3)] for good rows
        out = w / np.where(bad, 1.0, length)[:, None]
    return out, bad


def _accumulate(values: np.ndarray, tris: np.ndarray, vertex_count: int) -> np.ndarray:
    """Sum the per-triangle rows ``values`` (T, 3) onto the triangles' three corners."""
    corners = tris.reshape(-1)
    rep = np.repeat(values, 3, axis=0)
    return np.stack(
        [np.bincount(corners, weights=rep[:, k], minlength=vertex_count) for k in range(3)], axis=1
    )


def any_orthogonal(normals) -> np.ndarray:
    """A unit vector orthogonal to each row of ``normals`` (V, 3).

    Crosses each normal with the coordinate axis it is least aligned with, so
    the result is well conditioned. Zero normals get ``+X``.
    """
    n = _directions(normals, "normals")
    axis = np.zeros_like(n)
    axis[np.arange(len(n)), np.argmin(np.abs(n), axis=1)] = 1.0
    t, bad = normalize_rows(np.cross(n, axis))
    t[bad] = (1.0, 0.0, 0.0)
    return t


def compute_vertex_normals(positions, indices, fallback=None) -> np.ndarray:
    """Area-weighted vertex normals (V, 3) of an indexed, CCW triangle list.

    For each triangle ``(a, b, c)`` the face normal ``(b - a) x (c - a)`` has a
    length of twice the triangle's area, so summing it onto the corners weights
    every face by its area; degenerate (zero-area) triangles add nothing.

    Vertices whose summed normal is zero (unused, or surrounded only by
    degenerate / cancelling triangles) get ``fallback[i]`` if given (a (V, 3)
    array, normalised here), else the direction from the centre of the mesh's
    bounding box to the vertex, else ``+Y``.
    """
    pos = _as_array(positions, "positions", 3)
    tris = _as_triangles(indices, len(pos))
    v_count = len(pos)
    # Work on a copy scaled to unit size: cross products of very large or very
    # small coordinates can then neither overflow nor underflow. Directions
    # are scale invariant, so nothing is lost.
    lo, hi = (pos.min(axis=0), pos.max(axis=0)) if v_count else (np.zeros(3), np.zeros(3))
    centre = 0.5 * (lo + hi)
    extent = float(np.abs(pos - centre).max()) if v_count else 0.0
    p = (pos - centre) / extent if extent > 0 else pos - centre

    summed = np.zeros((v_count, 3))
    if len(tris):
        a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
        face = np.cross(b - a, c - a)  # |face| = 2 * area
        summed = _accumulate(face, tris, v_count)
    normals, bad = normalize_rows(summed)

    if bad.any():
        if fallback is not None:
            fb = _as_array(fallback, "fallback", 3)
            if len(fb) != v_count:
                raise ParameterError(f"fallback must have one row per vertex ({v_count}), got {len(fb)}")
            fb_unit, fb_bad = normalize_rows(fb[bad])
        else:
            fb_unit, fb_bad = normalize_rows(p[bad])  # radial from the bbox centre
        fb_unit[fb_bad] = (0.0, 1.0, 0.0)
        normals[bad] = fb_unit
    return normals


def orthogonalize_tangents(normals, tangents, bitangents=None) -> np.ndarray:
    """(V, 4) tangent frames from rough tangent directions.

    Gram-Schmidt: ``T' = normalize(T - N (N . T))``. Rows where ``T'`` vanishes
    (tangent zero or parallel to the normal) get :func:`any_orthogonal`.
    ``w`` (handedness) is the sign of ``dot(cross(N, T'), B)`` for the given
    bitangent directions ``B`` (the direction of *decreasing* texture ``v``: up in
    the image, see the module's conventions); ``+1`` where that is zero or no
    bitangents are given.
    """
    n, _ = normalize_rows(_directions(normals, "normals"))
    t = _like_normals(tangents, "tangents", n)
    t_scaled, t_zero = normalize_rows(t)
    t_ortho = t_scaled - n * (n * t_scaled).sum(axis=1, keepdims=True)
    t_unit, bad = normalize_rows(t_ortho)
    bad |= t_zero
    if bad.any():
        t_unit[bad] = any_orthogonal(n[bad])
    w = np.ones(len(n))
    if bitangents is not None:
        b_unit, _ = normalize_rows(_like_normals(bitangents, "bitangents", n))
        side = (np.cross(n, t_unit) * b_unit).sum(axis=1)
        w = np.where(side < 0.0, -1.0, 1.0)
    return np.concatenate([t_unit, w[:, None]], axis=1)


def compute_tangents(positions, normals, uvs, indices) -> np.ndarray:
    """Per-vertex tangents (V, 4): xyz along +u, w = handedness (±1).

    Per triangle with edges ``e1 = p1 - p0``, ``e2 = p2 - p0`` and UV deltas
    ``(du1, dv1)``, ``(du2, dv2)``, the surface derivatives solve

        [e1]   [du1 dv1] [dP/du]
        [e2] = [du2 dv2] [dP/dv]

    i.e. ``dP/du = (dv2 e1 - dv1 e2) / det`` and ``dP/dv = (du1 e2 - du2 e1) / det``
    with ``det = du1 dv2 - du2 dv1``. We accumulate ``|det|`` times these (so each
    triangle is weighted by its 3D size, not by its inverse UV area) onto
    the corners, then Gram-Schmidt against the normal (:func:`orthogonalize_tangents`).
    Triangles with degenerate UVs (``det ~ 0``) are skipped; vertices that end up
    with no tangent get one orthogonal to their normal.
    """
    pos = _as_array(positions, "positions", 3)
    nrm = _as_array(normals, "normals", 3)
    uv = _as_array(uvs, "uvs", 2)
    v_count = len(pos)
    if len(nrm) != v_count or len(uv) != v_count:
        raise ParameterError(
            f"positions, normals and uvs must have the same row count, got {v_count}, {len(nrm)}, {len(uv)}"
        )
    tris = _as_triangles(indices, v_count)
    if len(tris) == 0:
        return orthogonalize_tangents(nrm, np.zeros((v_count, 3)))
    extent = float(np.abs(pos).max()) or 1.0
    p = pos / extent  # scale-free, as in compute_vertex_normals
    p0, p1, p2 = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
    t0, t1, t2 = uv[tris[:, 0]], uv[tris[:, 1]], uv[tris[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    d1, d2 = t1 - t0, t2 - t0
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    # relative threshold: UV deltas are compared with their own magnitude
    uv_scale = np.maximum(np.abs(d1).max(axis=1), np.abs(d2).max(axis=1))
    ok = np.abs(det) > 1e-12 * np.maximum(uv_scale * uv_scale, 1e-300)
    sgn = np.where(ok, np.sign(det), 0.0)[:, None]
    sdir = (d2[:, 1:2] * e1 - d1[:, 1:2] * e2) * sgn  # ~ dP/du
    tdir = (d1[:, 0:1] * e2 - d2[:, 0:1] * e1) * sgn  # ~ dP/dv
    tan = _accumulate(sdir, tris, v_count)
    bit = _accumulate(tdir, tris, v_count)
    return orthogonalize_tangents(nrm, tan, -bit)  # B towards decreasing v (glTF's frame)


def image_v(uvs: np.ndarray) -> np.ndarray:
    """UVs of a generator parametrised with ``v`` growing upwards, in the image convention
    (texture v = 0 at the image's top row, growing downwards — glTF's, and the samplers'):
    v' = 1 − v. A frame whose bitangent was given along the parameter's +v (up) needs no change:
    that is the direction of decreasing v', the bitangent's direction (module conventions)."""
    uvs = np.array(uvs, np.float64, copy=True)
    uvs[:, 1] = 1.0 - uvs[:, 1]
    return uvs
