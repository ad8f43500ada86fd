"""Packing scene state into GPU layouts, vectorised over objects and lights.

This is the one place numpy matrices are transposed for WGSL: numpy holds
column-vector matrices (``M @ v``) in row-major memory, WGSL reads matrices
column-major, so each 4×4 is written as ``M.T`` (its columns contiguous).
"""

from __future__ import annotations

import numpy as np

VIEW_FLOATS = 4 * 16 + 3 * 4  # 4 matrices + viewport, ambient, background
INSTANCE_FLOATS = 16 + 3 * 4 + 4 + 4  # model, normal matrix columns, albedo, specular+power
LIGHT_FLOATS = 12


def gpu_matrix(m: np.ndarray) -> np.ndarray:
    """float32 WGSL (column-major) layout of one matrix or a stack (…, 4, 4)."""
    return np.ascontiguousarray(np.swapaxes(np.asarray(m, dtype=np.float32), -1, -2))


def pack_view(view: np.ndarray, proj: np.ndarray, size, exposure: float, ambient, background, near: float) -> np.ndarray:
    w, h = size
    out = np.empty(VIEW_FLOATS, np.float32)
    out[0:16] = gpu_matrix(view).ravel()
    out[16:32] = gpu_matrix(proj).ravel()
    out[32:48] = gpu_matrix(proj @ view).ravel()
    out[48:64] = gpu_matrix(np.linalg.inv(proj)).ravel()
    out[64:68] = (w, h, 1.0 / w, 1.0 / h)
    out[68:71] = np.asarray(ambient) * exposure
    out[71] = exposure
    out[72:75] = np.asarray(background) * exposure
    out[75] = near
    return out


def normal_matrices(world: np.ndarray) -> np.ndarray:
    """(N, 3, 3) normal matrices: cofactor of each 3×3 (columns b×c, c×a, a×b for columns a, b, c),
    times sign(det). Equals the inverse-transpose up to a positive scale, and stays finite for
    singular (zero-scale) transforms, where the shader's safe_normalize takes over."""
    m = world[:, :3, :3]
    a, b, c = m[:, :, 0], m[:, :, 1], m[:, :, 2]
    cof = np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=2)
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    sign = np.where(det < 0, -1.0, 1.0)
    cof = cof * sign[:, None, None]
    # scale so the largest column is ~1 (keeps float32 well-conditioned for tiny/huge scales)
    mag = np.abs(cof).max(axis=(1, 2))
    return cof / np.where(mag > 0, mag, 1.0)[:, None, None]


def pack_instances(world, albedo, specular, power) -> np.ndarray:
    """(N, INSTANCE_FLOATS) float32 rows matching ``struct Instance`` in lib/instance.wgsl."""
    n = len(world)
    out = np.zeros((n, INSTANCE_FLOATS), np.float32)
    out[:, 0:16] = gpu_matrix(world).reshape(n, 16)
    nm = normal_matrices(np.asarray(world, np.float64))
    for col in range(3):  # 3 column writes, not a per-object loop
        out[:, 16 + 4 * col: 19 + 4 * col] = nm[:, :, col]
    out[:, 28:31] = albedo
    out[:, 32:35] = specular
    out[:, 35] = power
    return out


def pack_lights(group: dict, kind: str, view: np.ndarray, exposure: float) -> np.ndarray:
    """(N, 12) float32 rows matching ``struct Light`` in passes/light_common.wgsl, view space."""
    n = len(group["intensity"])
    out = np.zeros((n, LIGHT_FLOATS), np.float32)
    if n == 0:
        return out
    r3 = view[:3, :3]
    if "position" in group:
        out[:, 0:3] = group["position"] @ r3.T + view[:3, 3]
        out[:, 3] = group["range"]
    if "direction" in group:
        d = group["direction"] @ r3.T
        out[:, 4:7] = d / np.linalg.norm(d, axis=1, keepdims=True)
    out[:, 8:11] = group["color"] * (group["intensity"] * exposure)[:, None]
    if kind == "spot":
        out[:, 7] = group["cos_outer"]
        out[:, 11] = group["cos_inner"]
    return out


#: floats per instance: model (16) + normal matrix columns (12) + material row (16)
INSTANCE_ROW_FLOATS = 16 + 12 + 16


def pack_instance_rows(world, material_rows) -> np.ndarray:
    """(N, INSTANCE_ROW_FLOATS) float32 rows matching ``struct Instance`` in lib/instance.wgsl:
    the model matrix (column-major), the normal matrix columns (vec4 each) and the packed
    material row of scene/materials.py."""
    n = len(world)
    out = np.zeros((n, INSTANCE_ROW_FLOATS), np.float32)
    out[:, 0:16] = gpu_matrix(world).reshape(n, 16)
    nm = normal_matrices(np.asarray(world, np.float64))
    for col in range(3):  # 3 column writes, not a per-object loop
        out[:, 16 + 4 * col: 19 + 4 * col] = nm[:, :, col]
    out[:, 28:44] = material_rows
    return out
