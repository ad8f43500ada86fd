"""Viewer input: orbit / pan / zoom / fly camera controls from rendercanvas pointer, wheel and key
events. Pure state and maths — no GPU, no window — so the tests drive it with synthetic events.

Convention: the camera orbits ``target`` at ``distance``; ``yaw`` turns about +Y (0: the camera on
+Z of the target), ``pitch`` lifts it (positive: above), clamped short of the poles so the view's up
stays +Y.

    left drag         orbit: yaw −= dx · rotate_speed, pitch += dy · rotate_speed (radians per pixel)
    right / shift drag  pan: the target moves with the image (the point under the cursor stays there)
    wheel             zoom: distance × zoom_step ** (dy / 100) (one notch of 100 = one step)
    W A S D / Q E     fly: the target (and the camera) move forward/left/back/right/down/up at
                      fly_speed × distance per second
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

PITCH_LIMIT = math.radians(89.0)
FLY_KEYS = {"w": (0, 0, -1), "s": (0, 0, 1), "a": (-1, 0, 0), "d": (1, 0, 0), "q": (0, -1, 0), "e": (0, 1, 0)}


#: the farthest the orbit camera zooms out (metres from its target)
MAX_DISTANCE = 1e12


@dataclass
class OrbitControls:
    target: np.ndarray
    distance: float
    yaw: float
    pitch: float
    rotate_speed: float = 0.005
    zoom_step: float = 1.1
    fly_speed: float = 0.5
    _drag: tuple | None = field(default=None, repr=False)  # (button, x, y) while a button is held
    _keys: set = field(default_factory=set, repr=False)
    #: a gesture moved the orbit since the camera last took it (apply): the viewer applies the
    #: controls only then, so a camera set by the file or by code stays as it is until the user moves it
    changed: bool = field(default=False, repr=False)

    @classmethod
    def from_camera(cls, camera) -> "OrbitControls":
        target = np.asarray(camera.target, np.float64)
        offset = np.asarray(camera.position, np.float64) - target
        distance = max(float(np.linalg.norm(offset)), 1e-6)
        pitch = math.asin(max(-1.0, min(1.0, offset[1] / distance)))
        yaw = math.atan2(offset[0], offset[2])
        return cls(target=target, distance=distance, yaw=yaw, pitch=max(-PITCH_LIMIT, min(PITCH_LIMIT, pitch)))

    # -- the camera ---------------------------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        cp = math.cos(self.pitch)
        return self.target + self.distance * np.array([cp * math.sin(self.yaw), math.sin(self.pitch),
                                                       cp * math.cos(self.yaw)])

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, up, back) of the view: back points from the target to the camera."""
        back = (self.position - self.target) / self.distance
        right = np.cross([0.0, 1.0, 0.0], back)
        right /= max(np.linalg.norm(right), 1e-12)
        return right, np.cross(back, right), back

    def apply(self, camera) -> None:
        camera.position = self.position
        camera.target = self.target.copy()
        camera.up = np.array([0.0, 1.0, 0.0])
        self.changed = False

    # -- gestures -----------------------------------------------------------------------------
    # (a gesture that moves nothing — a click without travel, a sideways wheel — is none: it left a
    # file's Z-up or straight-down camera turned to +Y up, found in review)
    def orbit(self, dx: float, dy: float) -> None:
        if not (dx or dy):
            return
        self.changed = True
        self.yaw -= dx * self.rotate_speed
        self.pitch = max(-PITCH_LIMIT, min(PITCH_LIMIT, self.pitch + dy * self.rotate_speed))

    def pan(self, dx: float, dy: float, fov_deg: float, height_px: float) -> None:
        """Move the target so the scene follows a drag of (dx, dy) pixels at the target's distance."""
        if not (dx or dy):
            return
        self.changed = True
        per_px = 2.0 * self.distance * math.tan(math.radians(fov_deg) / 2.0) / max(height_px, 1.0)
        right, up, _ = self.basis()
        self.target = self.target - right * dx * per_px + up * dy * per_px

    def zoom(self, wheel_dy: float) -> None:
        # bounded: beyond ~1e12 m float32 views degrade, and an infinite distance could never come back
        if not wheel_dy:
            return
        self.changed = True
        self.distance = min(max(self.distance * self.zoom_step ** (wheel_dy / 100.0), 1e-4), MAX_DISTANCE)

    def fly(self, dt: float) -> None:
        if not self._keys:
            return
        right, up, back = self.basis()
        d = np.zeros(3)
        for k in self._keys:
            x, y, z = FLY_KEYS[k]
            d += x * right + y * np.array([0.0, 1.0, 0.0]) + z * back
        if np.any(d) and dt > 0:
            self.target = self.target + d / np.linalg.norm(d) * self.fly_speed * self.distance * dt
            self.changed = True

    # -- rendercanvas events ------------------------------------------------------------------
    def handle(self, event: dict, fov_deg: float, height_px: float) -> bool:
        """Apply one event; True when it changed the camera or the keys held."""
        kind = event.get("event_type")
        if kind == "pointer_down":
            self._drag = (event.get("button", 1), event["x"], event["y"], "Shift" in event.get("modifiers", ()))
            return False
        if kind == "pointer_up":
            self._drag = None
            return False
        if kind == "pointer_move" and self._drag is not None:
            button, x0, y0, shift = self._drag
            dx, dy = event["x"] - x0, event["y"] - y0
            self._drag = (button, event["x"], event["y"], shift)
            if button == 2 or shift:
                self.pan(dx, dy, fov_deg, height_px)
            else:
                self.orbit(dx, dy)
            return bool(dx or dy)
        if kind == "wheel":
            self.zoom(event.get("dy", 0.0))
            return bool(event.get("dy", 0.0))
        if kind in ("key_down", "key_up"):
            key = str(event.get("key", "")).lower()
            if key in FLY_KEYS:
                (self._keys.add if kind == "key_down" else self._keys.discard)(key)
                return True
        return False
