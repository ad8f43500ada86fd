"""The viewer's camera controls (prepass/viewer/input.py): pure maths, no GPU, no window."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prepass.scene import Camera
from prepass.viewer.input import PITCH_LIMIT, OrbitControls


def test_from_camera_then_apply_keeps_the_camera():
    cam = Camera(position=(3.0, 2.0, -4.0), target=(0.5, 0.2, 0.1), fov_deg=40)
    c = OrbitControls.from_camera(cam)
    before = cam.position.copy()
    c.apply(cam)
    np.testing.assert_allclose(cam.position, before, atol=1e-12)
    np.testing.assert_allclose(cam.target, [0.5, 0.2, 0.1])


def test_orbit_pitch_is_clamped_and_zoom_scales():
    c = OrbitControls(target=np.zeros(3), distance=5.0, yaw=0.0, pitch=0.0)
    c.orbit(0.0, 1e6)
    assert c.pitch == PITCH_LIMIT
    c.orbit(100.0, 0.0)
    assert c.yaw == pytest.approx(-0.5)
    c.zoom(-200.0)
    assert c.distance == pytest.approx(5.0 / 1.1 ** 2)


def test_pan_follows_the_drag_and_fly_moves_forward():
    c = OrbitControls(target=np.zeros(3), distance=10.0, yaw=0.0, pitch=0.0)  # the camera on +Z
    c.pan(20.0, 0.0, fov_deg=90.0, height_px=200.0)  # 2·10·tan 45° / 200 = 0.1 m per pixel
    np.testing.assert_allclose(c.target, [-2.0, 0.0, 0.0], atol=1e-12)  # drag right: the scene follows
    c.handle({"event_type": "key_down", "key": "W"}, 90.0, 200.0)
    c.fly(0.5)  # half a second at 0.5 × distance per second, towards −Z
    np.testing.assert_allclose(c.target, [-2.0, 0.0, -2.5], atol=1e-12)
    c.handle({"event_type": "key_up", "key": "W"}, 90.0, 200.0)
    c.fly(1.0)
    np.testing.assert_allclose(c.target, [-2.0, 0.0, -2.5], atol=1e-12)
    assert math.isclose(np.linalg.norm(c.position - c.target), 10.0)


def test_q_and_e_fly_down_and_up():
    c = OrbitControls(target=np.zeros(3), distance=4.0, yaw=0.3, pitch=0.2)
    c.handle({"event_type": "key_down", "key": "e"}, 45.0, 100.0)
    c.fly(1.0)
    np.testing.assert_allclose(c.target, [0.0, 2.0, 0.0], atol=1e-12)
    c.handle({"event_type": "key_up", "key": "e"}, 45.0, 100.0)
    c.handle({"event_type": "key_down", "key": "q"}, 45.0, 100.0)
    c.fly(1.0)
    np.testing.assert_allclose(c.target, [0.0, 0.0, 0.0], atol=1e-12)


def test_a_gesture_that_moves_nothing_leaves_the_file_camera():
    """A click without travel or a sideways wheel is no gesture: it had turned a straight-down,
    X-up camera to +Y up (a 90° turn of the picture; found in review)."""
    c = OrbitControls.from_camera(Camera(position=(0.0, 8.0, 0.0), target=(0.0, 0.0, 0.0), up=(1.0, 0.0, 0.0)))
    events = [{"event_type": "pointer_down", "x": 10, "y": 10, "button": 1},
              {"event_type": "pointer_move", "x": 10, "y": 10},
              {"event_type": "pointer_up", "x": 10, "y": 10},
              {"event_type": "wheel", "dx": 50.0, "dy": 0.0}]
    assert not any(c.handle(e, 45.0, 100.0) for e in events)
    assert not c.changed
    assert c.handle({"event_type": "wheel", "dx": 0.0, "dy": 100.0}, 45.0, 100.0) and c.changed
