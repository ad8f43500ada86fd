"""Perspective camera: view and reverse-Z projection matrices.

Conventions (DESIGN §3): right-handed, +Y up, the camera looks down −Z in view
space; matrices are float32 numpy, column-vector convention (``M @ v``).

Projection is an *infinite* reverse-Z perspective: a point at view depth
z (< 0) maps to NDC depth = near / (−z), so the near plane is at depth 1 and
infinity at depth 0. Depth tests use ``greater``; the depth buffer clears to 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError


def _vec3(value, name) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ParameterError(f"camera {name} must be three finite numbers, got {value!r}")
    return a


def look_at(position, target, up) -> np.ndarray:
    """World → view matrix (4×4 float64) for a camera at ``position`` looking at ``target``."""
    p, t, u = (np.asarray(x, dtype=np.float64) for x in (position, target, up))
    f = t - p
    fl = np.linalg.norm(f)
    if fl < 1e-12:
        raise ParameterError("camera target must differ from camera position")
    f = f / fl
    s = np.cross(f, u)
    sl = np.linalg.norm(s)
    if sl < 1e-9:
        raise ParameterError("camera up must not be parallel to the viewing direction (target − position)")
    s = s / sl
    uu = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, uu, -f
    m[:3, 3] = -m[:3, :3] @ p
    return m


def perspective_reverse_z(fov_y_deg: float, aspect: float, near: float) -> np.ndarray:
    """Infinite reverse-Z projection (4×4 float64); depth = near / −z_view."""
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 3] = near  # z_clip = near
    m[3, 2] = -1.0  # w_clip = −z_view
    return m


@dataclass
class Camera:
    position: np.ndarray = field(default_factory=lambda: np.array([0.0, 2.0, 8.0]))
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    fov_deg: float = 50.0  # vertical field of view
    near: float = 0.1

    def __post_init__(self):
        self.position = _vec3(self.position, "position")
        self.target = _vec3(self.target, "target")
        self.up = _vec3(self.up, "up")
        if not (0.1 <= float(self.fov_deg) <= 179.0):
            raise ParameterError(f"camera fov_deg must be in [0.1, 179], got {self.fov_deg!r}")
        if not (np.isfinite(self.near) and self.near > 0):
            raise ParameterError(f"camera near must be > 0, got {self.near!r}")
        look_at(self.position, self.target, self.up)  # validates

    def view_matrix(self) -> np.ndarray:
        return look_at(self.position, self.target, self.up)

    def projection_matrix(self, aspect: float) -> np.ndarray:
        return perspective_reverse_z(self.fov_deg, aspect, self.near)
