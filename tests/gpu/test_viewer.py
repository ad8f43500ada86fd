"""The interactive viewer (prepass/viewer), driven headless through rendercanvas's offscreen canvas:
its frame is the engine's picture pixel for pixel, the panel draws over it, synthetic pointer and
wheel events move the camera as the controls' maths says, the panel's settings (renderer, debug
view, glTF animation) reach the picture, and `prepass view --screenshot` works without a display."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("imgui_bundle", reason="the viewer's panel needs imgui-bundle (the test and viewer extras)")

from rendercanvas.offscreen import RenderCanvas  # noqa: E402

from prepass.api import view_image  # noqa: E402
from prepass.assets.default_scene import default_scene  # noqa: E402
from prepass.viewer import Viewer  # noqa: E402

SIZE = (160, 96)


def frame(canvas) -> np.ndarray:
    canvas.request_draw()
    return np.asarray(canvas.draw())[..., :3].astype(np.int64)


def send(canvas, *events):
    """Submit pointer/wheel events and let the canvas dispatch them (the event loop's step)."""
    for e in events:
        canvas.submit_event(e)
    canvas._process_events()


def viewer(sf=None, ui=False, **kw):
    sf = sf or default_scene()
    canvas = RenderCanvas(size=SIZE)
    return Viewer(sf, canvas=canvas, ui=ui, **kw), canvas


def test_a_frame_is_the_engines_picture(gpu):
    v, canvas = viewer()
    got = frame(canvas)
    want, _ = view_image(v.scene, SIZE)
    assert np.array_equal(got, want[..., :3].astype(np.int64))


def test_the_panel_draws_over_the_picture_only_where_it_is(gpu):
    v, canvas = viewer(ui=True)
    frame(canvas)  # the panel sizes itself in its first frame
    got = frame(canvas)
    want, _ = view_image(v.scene, SIZE)
    differs = np.abs(got - want[..., :3]).max(-1) > 0
    ys, xs = np.nonzero(differs)
    assert differs.mean() > 0.1
    assert xs.min() >= 8 and ys.min() >= 8  # the panel starts at (8, 8) …
    assert not differs[:, xs.max() + 1:].any() and not differs[ys.max() + 1:].any()  # … and ends somewhere


def test_drags_and_the_wheel_move_the_camera(gpu):
    """A left drag of (40, −20) px orbits by (−40, −20) × 0.005 rad (yaw, pitch) at the same distance
    around the same target; a wheel notch of 100 multiplies the distance by 1.1; a right drag pans
    the target; the frame changes."""
    v, canvas = viewer()
    before = frame(canvas)
    c = v.controls
    yaw, pitch, dist, target = c.yaw, c.pitch, c.distance, c.target.copy()
    send(canvas, {"event_type": "pointer_down", "x": 50, "y": 50, "button": 1, "modifiers": ()},
         {"event_type": "pointer_move", "x": 70, "y": 40, "button": 1, "modifiers": ()},
         {"event_type": "pointer_move", "x": 90, "y": 30, "button": 1, "modifiers": ()},
         {"event_type": "pointer_up", "x": 90, "y": 30, "button": 1, "modifiers": ()})
    after = frame(canvas)
    assert c.yaw == pytest.approx(yaw - 40 * 0.005) and c.pitch == pytest.approx(pitch - 20 * 0.005)
    cam = v.scene.camera
    assert np.linalg.norm(cam.position - cam.target) == pytest.approx(dist)
    assert np.allclose(cam.target, target)
    assert np.abs(after - before).max() > 50
    send(canvas, {"event_type": "wheel", "dx": 0.0, "dy": 100.0, "x": 10, "y": 10, "modifiers": ()})
    frame(canvas)
    assert np.linalg.norm(cam.position - cam.target) == pytest.approx(dist * 1.1)
    send(canvas, {"event_type": "pointer_down", "x": 50, "y": 50, "button": 2, "modifiers": ()},
         {"event_type": "pointer_move", "x": 60, "y": 50, "button": 2, "modifiers": ()},
         {"event_type": "pointer_up", "x": 60, "y": 50, "button": 2, "modifiers": ()})
    frame(canvas)
    right = c.basis()[0]
    moved = c.target - target
    per_px = 2 * c.distance * math.tan(math.radians(cam.fov_deg) / 2) / SIZE[1]
    assert np.allclose(moved, -right * 10 * per_px)


def test_panel_settings_reach_the_picture(gpu):
    """The debug view and the renderer the panel sets are what the next frame shows."""
    v, canvas = viewer()
    v.set(view="normals")
    assert np.array_equal(frame(canvas), view_image(v.scene, SIZE, view="normals")[0][..., :3])
    v.set(view="color", renderer="forward")
    assert np.array_equal(frame(canvas), view_image(v.scene, SIZE, renderer="forward")[0][..., :3])
    v.set(aperture=4.0, shutter=1 / 60, iso=200)
    assert v.scene.camera.physical and v.scene.camera.aperture == 4.0
    from prepass.errors import ParameterError

    with pytest.raises(ParameterError, match="view must be one of"):
        v.set(view="albedo")


def test_playing_an_animation_poses_the_model(gpu, shared_assets):
    """A glTF model opens at rest; playing Walk for 0.3 s shows what `prepass render --animation Walk
    --time 0.3` shows; choosing the rest pose again shows the rest."""
    from prepass.assets.gltf_scene import scene_from_gltf

    sf = scene_from_gltf(shared_assets / "gltf" / "Fox.gltf", SIZE)
    v, canvas = viewer(sf)
    rest = frame(canvas)
    v.set(animation="Walk", playing=True)
    v.update(0.3)
    v.set(playing=False)
    walking = frame(canvas)
    ref = scene_from_gltf(shared_assets / "gltf" / "Fox.gltf", SIZE)
    ref.animations.pose("Walk", v.time)
    assert v.time == pytest.approx(0.3, abs=0.05)
    assert np.array_equal(walking, view_image(ref.scene, SIZE)[0][..., :3])
    assert np.abs(walking - rest).max() > 50
    v.set(animation=None)
    assert np.array_equal(frame(canvas), rest)


def test_cli_view_screenshot_and_no_display(tmp_path, monkeypatch):
    from click.testing import CliRunner
    from PIL import Image

    from prepass.cli import main

    out = tmp_path / "viewer.png"
    res = CliRunner().invoke(main, ["view", "--size", "200x120", "--screenshot", str(out)])
    assert res.exit_code == 0, res.output
    img = np.asarray(Image.open(out))
    assert img.shape == (120, 200, 3)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    res = CliRunner().invoke(main, ["view"])
    assert res.exit_code == 2 and "needs a display" in res.output and "--screenshot" in res.output
