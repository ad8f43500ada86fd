"""Packing scene state into GPU layouts, vectorised over objects and lights.

This is the one place numpy matrices are transposed for WGSL: numpy holds
column-vector matrices (``M @ v``) in row-major memory, WGSL reads matrices
column-major, so each 4×4 is written as ``M.T`` (its columns contiguous).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

F32_MAX = float(np.finfo(np.float32).max)

VIEW_FLOATS = 4 * 16 + 3 * 4  # 4 matrices + viewport, ambient, background
LIGHT_FLOATS = 12


def gpu_matrix(m: np.ndarray) -> np.ndarray:
    """float32 WGSL (column-major) layout of one matrix or a stack (…, 4, 4)."""
    return np.ascontiguousarray(np.swapaxes(np.asarray(m, dtype=np.float32), -1, -2))


def pack_view(view: np.ndarray, proj: np.ndarray, size, exposure: float, ambient, background, near: float,
              emission_scale: float = 1.0) -> np.ndarray:
    """The View uniform (lib/view.wgsl). ``exposure``: what the frame's targets are written with (the
    pre-exposure); ``emission_scale``: what emissive materials and particles, whose unit is the
    exposure of the camera's settings, are multiplied by to be written at that pre-exposure (1 but
    under auto-exposure, where the targets are pre-exposed with the last frame's metered exposure)."""
    w, h = size
    out = np.empty(VIEW_FLOATS, np.float32)
    out[0:16] = gpu_matrix(view).ravel()
    out[16:32] = gpu_matrix(proj).ravel()
    out[32:48] = gpu_matrix(proj @ view).ravel()
    out[48:64] = gpu_matrix(np.linalg.inv(proj)).ravel()
    out[64:68] = (w, h, 1.0 / w, 1.0 / h)
    # exposed radiances: beyond float32 (a huge ambient at a low EV) they are its largest value, not
    # inf (the fp16 targets saturate there anyway)
    out[68:71] = np.minimum(np.asarray(ambient) * exposure, F32_MAX)
    out[71] = emission_scale
    out[72:75] = np.minimum(np.asarray(background) * exposure, F32_MAX)
    out[75] = near
    return out


#: objects per block of the normal-matrix computation
_BLOCK = 4096


def _cofactor_rows(world: np.ndarray) -> np.ndarray:
    """(9, N) float64: row 3·col + i is component i of column ``col`` of the normal matrix
    (see ``normal_matrices``), computed on contiguous component rows (no per-object work)."""
    n = len(world)
    m = np.empty((9, n))
    m.reshape(3, 3, n)[...] = world[:, :3, :3].transpose(1, 2, 0)  # m[3i + j] = M[i, j], one copy
    a0, a1, a2, b0, b1, b2, c0, c1, c2 = m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]
    cof = np.empty((9, n))
    tmp = np.empty(n)
    # the products and differences of np.cross, in its order (bit-identical results)
    for o, (x0, x1, x2, y0, y1, y2) in enumerate(((b0, b1, b2, c0, c1, c2), (c0, c1, c2, a0, a1, a2),
                                                  (a0, a1, a2, b0, b1, b2))):
        r = cof[3 * o: 3 * o + 3]
        np.multiply(x1, y2, out=r[0])
        np.multiply(x2, y1, out=tmp)
        r[0] -= tmp
        np.multiply(x2, y0, out=r[1])
        np.multiply(x0, y2, out=tmp)
        r[1] -= tmp
        np.multiply(x0, y1, out=r[2])
        np.multiply(x1, y0, out=tmp)
        r[2] -= tmp
    det = a0 * cof[0]
    np.multiply(a1, cof[1], out=tmp)
    det += tmp
    np.multiply(a2, cof[2], out=tmp)
    det += tmp
    # scale so the largest entry is 1 (keeps float32 well-conditioned for tiny/huge scales),
    # with the sign of det folded in: cof·sign/mag
    mag = np.abs(cof).max(axis=0)
    mag[mag == 0] = 1.0
    np.negative(mag, out=mag, where=det < 0)
    cof /= mag
    return cof


def normal_matrices(world: np.ndarray) -> np.ndarray:
    """(N, 3, 3) normal matrices: cofactor of each 3×3 (columns b×c, c×a, a×b for columns a, b, c),
    times sign(det). Equals the inverse-transpose up to a positive scale, and stays finite for
    singular (zero-scale) transforms, where the shader's safe_normalize takes over."""
    world = np.asarray(world, np.float64)
    return np.ascontiguousarray(_cofactor_rows(world).reshape(3, 3, -1).transpose(2, 1, 0))


def _pack_rows(out: np.ndarray, world, order, columns) -> None:
    """Fill ``out`` (N, F) float32: the model matrix (floats 0–15, column-major) and ``columns`` —
    (first float, width, values): per-object
    values (indexed like ``world``), anything that broadcasts to one row, or None for zeros — of
    objects ``order`` (or all, in order). Works in blocks of ``_BLOCK`` objects so every float64
    temporary stays small and cache-resident (no fresh pages per frame)."""
    n = len(out)
    world = np.asarray(world)
    if world.ndim != 3 or world.shape[1:] != (4, 4) or (order is None and len(world) != n):
        raise ParameterError(f"world must have shape ({n if order is None else 'N'}, 4, 4), got {world.shape}")
    n_src = len(world)
    if order is not None:
        order = np.asarray(order).reshape(-1)
        if len(order) != n:
            raise ParameterError(f"order has {len(order)} entries for {n} rows")
        if n and (not np.issubdtype(order.dtype, np.integer) or order.min() < 0 or order.max() >= n_src):
            raise ParameterError(f"order must hold integer object indices below {n_src}")
    cols = []
    for first, width, values in columns:
        v = None if values is None else np.asarray(values)
        per_object = v is not None and v.ndim == (1 if width == 1 else 2) and len(v) == n_src and n_src != 1
        cols.append((first, width, v, per_object))
    for s in range(0, n, _BLOCK):
        e = min(s + _BLOCK, n)
        sel = slice(s, e) if order is None else order[s:e]
        w = np.asarray(world[sel] if order is None else np.take(world, sel, axis=0), np.float64)
        o = out[s:e]
        k = e - s
        np.copyto(o[:, 0:16].reshape(k, 4, 4), w.transpose(0, 2, 1), casting="unsafe")
        for first, width, v, per_object in cols:
            dst = o[:, first] if width == 1 else o[:, first: first + width]
            if v is None:
                dst[...] = 0.0
            elif per_object:
                dst[...] = v[sel] if order is None else np.take(v, sel, axis=0)
            else:
                try:
                    dst[...] = v
                except ValueError as exc:
                    raise ParameterError(f"per-object data for floats {first}–{first + width - 1}: {exc}") from None


def _out_rows(out, n: int, floats: int) -> np.ndarray:
    if out is None:
        return np.empty((n, floats), np.float32)
    if out.dtype != np.float32 or out.shape[1:] != (floats,) or len(out) < n or not out.flags.c_contiguous:
        raise ParameterError(f"out must be a C-contiguous float32 array of at least ({n}, {floats})")
    return out[:n]


def pack_lights(group: dict, kind: str, view: np.ndarray, exposure: float, order=None) -> np.ndarray:
    """(N, 12) float32 rows matching ``struct Light`` in lib/lights.wgsl, view space.

    ``order``: optional light indices, the packed order (the renderers pack the lights with
    shadows first, so one instanced draw covers them: see renderers/scene_data.py)."""
    n = len(group["intensity"])
    out = np.zeros((n, LIGHT_FLOATS), np.float32)
    if n == 0:
        return out
    if order is not None:
        keys = ("position", "range", "direction", "color", "intensity", "cos_outer", "cos_inner")
        group = {k: np.asarray(group[k])[order] for k in keys if k in group}
    r3 = view[:3, :3]
    if "position" in group:
        out[:, 0:3] = group["position"] @ r3.T + view[:3, 3]
        out[:, 3] = group["range"]
    if "direction" in group:
        d = group["direction"] @ r3.T
        out[:, 4:7] = d / np.linalg.norm(d, axis=1, keepdims=True)
    out[:, 8:11] = np.minimum(group["color"] * (group["intensity"] * exposure)[:, None], F32_MAX)
    if kind == "spot":
        out[:, 7] = group["cos_outer"]
        out[:, 11] = group["cos_inner"]
    return out


def lights_rows_ok(rows: np.ndarray, kind: str) -> bool:
    """Whether packed light rows (``pack_lights``) are what the shaders can take: every value
    finite (a NaN position or intensity, a zero direction — normalised to NaN — or a value past
    float32 fails), radiance ≥ 0, a range in (0, MAX_RANGE] and a spot's float32 cosines
    cos(89°) ≤ cos outer < cos inner ≤ 1 (the cone's edge divides by their difference). Cheap
    enough for every frame; ``LightSet.validate`` says which light failed."""
    from ..scene.lights import MAX_RANGE, spot_cones_ok

    if not len(rows):
        return True
    ok = bool(np.isfinite(rows).all()) and bool((rows[:, 8:11] >= 0).all())
    if ok and kind != "directional":
        ok = bool(((rows[:, 3] > 0) & (rows[:, 3] <= MAX_RANGE)).all())
    if ok and kind == "spot":  # (cos outer in column 7, cos inner in 11)
        ok = bool(spot_cones_ok(rows[:, 7], rows[:, 11]).all())
    return ok


#: floats per instance: model (16) + material row (16); the normal matrix is derived in the vertex
#: stage (lib/instance.wgsl normal_matrix; numpy mirror ``normal_matrices``)
INSTANCE_ROW_FLOATS = 16 + 16


def pack_instance_rows(world, material_rows, out: np.ndarray | None = None,
                       order: np.ndarray | None = None) -> np.ndarray:
    """(N, INSTANCE_ROW_FLOATS) float32 rows matching ``struct Instance`` in lib/instance.wgsl:
    the model matrix (column-major) and the packed material row of scene/materials.py.

    ``order``: optional object indices — pack ``world[order]``, ``material_rows[order]`` without
    materialising the gathered arrays (N = len(order)). ``out``: optional preallocated
    (≥ N, INSTANCE_ROW_FLOATS) float32 array (first N rows written and returned)."""
    n = len(world) if order is None else len(order)
    o = _out_rows(out, n, INSTANCE_ROW_FLOATS)
    _pack_rows(o, world, order, ((16, 16, material_rows),))
    return o
