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


def viewer(sf=None, ui=False, size=SIZE, **kw):
    sf = sf or default_scene()
    canvas = RenderCanvas(size=size)
    return Viewer(sf, canvas=canvas, ui=ui, **kw), canvas


def test_a_frame_is_the_engines_picture(gpu):
    v, canvas = viewer()
    got = frame(canvas)
    want, _ = view_image(v.scene, SIZE)
    assert np.array_equal(got, want[..., :3].astype(np.int64))


WIDE = (480, 200)


def test_the_panel_draws_over_the_picture_only_where_it_is(gpu):
    """The panel is the window at (8, 8), 300 pixels wide: it changes pixels there and nowhere else."""
    v, canvas = viewer(ui=True, size=WIDE)
    frame(canvas)  # the panel sizes itself in its first frame
    got = frame(canvas)
    want, _ = view_image(v.scene, WIDE)
    differs = np.abs(got - want[..., :3]).max(-1) > 0
    assert differs[8:, 8:308].mean() > 0.5
    assert not differs[:8].any() and not differs[:, :8].any() and not differs[:, 308:].any()


def test_a_drag_on_the_panel_does_not_turn_the_camera(gpu):
    """The pointer over the panel (its hover state follows the pointer: a frame is drawn on each move)
    belongs to the panel; released over the panel, a drag that began on the scene ends."""
    v, canvas = viewer(ui=True, size=WIDE)
    frame(canvas)
    frame(canvas)
    yaw = v.controls.yaw
    ev = dict(button=1, modifiers=())
    send(canvas, {"event_type": "pointer_move", "x": 150, "y": 15, **ev})  # the panel's title bar
    frame(canvas)  # the panel now knows the pointer is over it
    send(canvas, {"event_type": "pointer_down", "x": 150, "y": 15, **ev},
         {"event_type": "pointer_move", "x": 180, "y": 25, **ev}, {"event_type": "pointer_up", "x": 180, "y": 25, **ev})
    frame(canvas)
    assert v.controls.yaw == yaw
    send(canvas, {"event_type": "pointer_move", "x": 400, "y": 100, **ev})
    frame(canvas)  # the panel lets go of the button, then of the pointer (imgui takes a frame for each)
    frame(canvas)
    send(canvas, {"event_type": "pointer_down", "x": 400, "y": 100, **ev},
         {"event_type": "pointer_move", "x": 420, "y": 100, **ev})
    assert v.controls.yaw == pytest.approx(yaw - 20 * 0.005)  # on the scene: it orbits
    send(canvas, {"event_type": "pointer_move", "x": 100, "y": 60, **ev},
         {"event_type": "pointer_up", "x": 100, "y": 60, **ev})  # released over the panel
    assert v.controls._drag is None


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
    right, up, _ = c.basis()
    moved = c.target - target
    per_px = 2 * c.distance * math.tan(math.radians(cam.fov_deg) / 2) / SIZE[1]
    assert np.allclose(moved, -right * 10 * per_px)
    send(canvas, {"event_type": "pointer_down", "x": 50, "y": 50, "button": 2, "modifiers": ()},
         {"event_type": "pointer_move", "x": 50, "y": 58, "button": 2, "modifiers": ()},
         {"event_type": "pointer_up", "x": 50, "y": 58, "button": 2, "modifiers": ()})
    assert np.allclose(c.target - target, -right * 10 * per_px + up * 8 * per_px)  # down the screen: up the world


def test_a_cropped_lens_pans_and_shows_the_pictures_field_of_view(gpu, monkeypatch):
    """With a full-frame lens cropped to a 16:9 window (sensor_fit "crop": 22.9° high, not the
    sensor's 27.0°) a right drag pans by the picture's field of view, and the panel's fov slider of
    a lens-only camera shows it (found by the mutation audit: either could have used fov_deg)."""
    from imgui_bundle import imgui

    from prepass.assets import parse_scene_text

    sf = parse_scene_text('[render]\nsize = [160, 90]\n[camera]\nposition = [0, 2, 6]\nfocal_length_mm = 50\n'
                          '[[object]]\nshape = "box"\n')
    cam = sf.scene.camera
    assert cam.sensor_fit == "crop" and cam.fov_y_deg(16 / 9) < cam.fov_deg - 3
    shown, real = [], imgui.slider_float

    def slider(name, value, *a, **k):
        if name == "fov":
            shown.append(value)
        return real(name, value, *a, **k)
    monkeypatch.setattr(imgui, "slider_float", slider)
    v, canvas = viewer(sf, ui=True, size=(480, 270))
    frame(canvas)
    assert shown and shown[-1] == pytest.approx(cam.fov_y_deg(16 / 9))
    v.controls.apply(v.scene.camera)
    c = v.controls
    target = c.target.copy()
    send(canvas, {"event_type": "pointer_down", "x": 400, "y": 200, "button": 2, "modifiers": ()},
         {"event_type": "pointer_move", "x": 410, "y": 200, "button": 2, "modifiers": ()},
         {"event_type": "pointer_up", "x": 410, "y": 200, "button": 2, "modifiers": ()})
    right, _, _ = c.basis()
    per_px = 2 * c.distance * math.tan(math.radians(cam.fov_y_deg(16 / 9)) / 2) / 270
    assert np.allclose(c.target - target, -right * 10 * per_px)


def test_panel_settings_reach_the_picture(gpu):
    """The debug view, the renderer and the camera the panel sets are what the next frame shows; a
    view the renderer cannot show is refused with the ones it can, and changing renderer falls back
    to the final colour; deferred runs without MSAA."""
    from prepass.errors import ParameterError

    v, canvas = viewer()
    v.set(view="normals")
    assert np.array_equal(frame(canvas), view_image(v.scene, SIZE, view="normals")[0][..., :3])
    v.set(renderer="forward")
    assert v.view == "color"
    assert np.array_equal(frame(canvas), view_image(v.scene, SIZE, renderer="forward")[0][..., :3])
    with pytest.raises(ParameterError, match="the forward renderer cannot show 'normals'; it shows color, depth"):
        v.set(view="normals")
    with pytest.raises(ParameterError, match="view must be one of"):
        v.set(view="albedo")
    for bad in (2, True, 4.0):  # (True and 4.0 had passed set, though the constructor refuses them)
        with pytest.raises(ParameterError, match="msaa must be 1 or 4"):
            v.set(renderer="deferred", msaa=bad)
    assert v.renderer_name == "forward"  # nothing changed
    v.set(renderer="deferred", msaa=4)
    assert v.msaa == 1
    before = frame(canvas)
    v.set(aperture=4.0, shutter=1 / 60, iso=200)
    after = frame(canvas)
    assert v.scene.camera.physical and v.scene.camera.aperture == 4.0
    assert np.array_equal(after, view_image(v.scene, SIZE, renderer="deferred")[0][..., :3])
    assert np.abs(after - before).max() > 20  # another exposure


def test_ambient_occlusion_from_the_panel_reaches_the_picture(gpu):
    """ssao / ssao_radius set the scene's ambient occlusion (what the panel's checkbox and slider
    do): the picture darkens, the "ao" view shows it, a bad radius changes nothing."""
    from prepass.errors import ParameterError

    v, canvas = viewer()
    plain = frame(canvas)
    v.set(ssao=True)
    assert v.scene.ssao_options == {"enabled": True}
    lit = frame(canvas)
    assert (lit <= plain).all() and (lit < plain).any()
    assert np.array_equal(lit, view_image(v.scene, SIZE)[0][..., :3])
    v.set(view="ao", ssao_radius=1.0)
    assert "ao" in v.views() and v.scene.ssao_options["radius"] == 1.0
    assert np.array_equal(frame(canvas), view_image(v.scene, SIZE, view="ao")[0][..., :3])
    with pytest.raises(ParameterError, match="radius"):
        v.set(ssao_radius=-1.0, view="color")
    assert v.view == "ao" and v.scene.ssao_options["radius"] == 1.0  # nothing changed
    v.set(ssao=False, view="color")
    assert np.array_equal(frame(canvas), plain)


def test_a_picture_the_engine_refuses_is_reported_and_the_viewer_goes_on(gpu, monkeypatch):
    """An error making the picture is shown in the panel (the last picture stays) and the frame
    still draws; the next good picture clears it."""
    import prepass.api
    from prepass.errors import ParameterError

    v, canvas = viewer(ui=True, size=WIDE)
    frame(canvas)
    good = frame(canvas)

    def refuse(*a, **k):
        raise ParameterError("the engine refuses")

    real = prepass.api.view_image
    monkeypatch.setattr(prepass.api, "view_image", refuse)
    v.redraw_picture()
    frame(canvas)
    shown = frame(canvas)
    assert v.error == "ParameterError: the engine refuses"
    assert np.array_equal(shown[:, 308:], good[:, 308:])  # the last picture
    assert np.abs(shown[8:, 8:308] - good[8:, 8:308]).max() > 0  # the panel says so
    monkeypatch.setattr(prepass.api, "view_image", real)
    v.redraw_picture()
    frame(canvas)
    assert v.error == ""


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
    v.set(animation="Walk", time=0.0, playing=True)
    v.update(1.0)  # past the clip's 0.708 s: it wraps
    assert v.time == pytest.approx(1.0 % v.animations.duration("Walk"))
    # a time given past the end, or another clip, shows (and the slider stands at) the wrapped time
    v.set(playing=False, time=2.0)
    assert v.time == pytest.approx(2.0 % v.animations.duration("Walk"))
    survey = v.animations.duration("Survey")
    v.set(time=survey - 0.01, animation="Survey")
    v.set(animation="Walk")
    assert 0 <= v.time < v.animations.duration("Walk")
    v.set(playing=True)
    v.set(animation=None)  # the rest pose: nothing plays (found in review: it drew on for ever)
    assert v.playing is False


def test_playing_an_animation_poses_every_object_that_has_it(gpu, shared_assets, tmp_path):
    """A scene file of two foxes and an animated box: Walk plays on both foxes, as `prepass render
    --animation Walk` poses them (before, only the first played), the box keeps its rest pose;
    the rest pose again puts every fox back."""
    from prepass.assets.scenefile import load_scene_file
    from unit.test_gltf_animation import two_foxes

    toml = two_foxes(shared_assets, tmp_path, SIZE)
    v, canvas = viewer(load_scene_file(str(toml)))
    rest = frame(canvas)
    v.set(animation="Walk", time=0.3)
    v.update(0.0)
    walking = frame(canvas)
    ref = load_scene_file(str(toml))
    ref.players[0].pose("Walk", 0.3)
    one = view_image(ref.scene, SIZE)[0][..., :3]
    ref.players[2].pose("Walk", 0.3)
    both = view_image(ref.scene, SIZE)[0][..., :3]
    assert np.array_equal(walking, both)
    assert np.abs(both.astype(int) - one).max() > 50  # the second fox walks too
    assert v.scene_file.players[1].current is None  # the box has no Walk: at rest
    v.set(animation=None)
    v.update(0.0)
    assert np.array_equal(frame(canvas), rest)
    assert all(p is None or p.current is None for p in v.scene_file.players)


def test_cli_view_screenshot_and_no_display(tmp_path, monkeypatch):
    from click.testing import CliRunner
    from PIL import Image

    from prepass.cli import main

    out = tmp_path / "viewer.png"
    res = CliRunner().invoke(main, ["view", "--size", "480x200", "--screenshot", str(out)])
    assert res.exit_code == 0, res.output
    img = np.asarray(Image.open(out)).astype(int)
    assert img.shape == (200, 480, 3)
    want, _ = view_image(default_scene().scene, WIDE)
    assert np.array_equal(img[:, 308:], want[:, 308:, :3])  # the picture beside the panel
    assert np.abs(img[8:, 8:308] - want[8:, 8:308, :3]).max() > 50  # the panel
    res = CliRunner().invoke(main, ["view", "--screenshot", str(tmp_path / "shot.npy")])
    assert res.exit_code == 2 and "give a .png path" in res.output and not (tmp_path / "shot.npy").exists()
    res = CliRunner().invoke(main, ["view", "--screenshot", ""])  # (had opened a window instead)
    assert res.exit_code == 2 and "give a .png path, got ''" in res.output
    # --pass: the scene's pass options, as `prepass render --pass` sets them
    res = CliRunner().invoke(main, ["view", "--size", "160x96", "--no-ui", "--screenshot", str(out), "--pass",
                                    "tonemap.operator=linear", "--pass", "tonemap.saturation=0.2"])
    assert res.exit_code == 0, res.output
    sf = default_scene((160, 96))
    sf.scene.postfx_options = {"tonemap": {"operator": "linear", "saturation": 0.2}}
    assert np.array_equal(np.asarray(Image.open(out)), view_image(sf.scene, (160, 96))[0][..., :3])
    res = CliRunner().invoke(main, ["view", "--no-ui", "--screenshot", str(out), "--pass", "tonemap.operator=x"])
    assert res.exit_code == 2 and "--pass tonemap.operator: tonemap operator must be one of" in res.output
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    res = CliRunner().invoke(main, ["view"])
    assert res.exit_code == 2 and "needs a display" in res.output and "--screenshot" in res.output


def test_a_panel_error_keeps_the_panel_working(gpu, monkeypatch):
    """An error while the panel is built (the views of a renderer that cannot be made) is shown and
    the panel goes on: its window is always ended (before: an unmatched begin broke every later
    frame's panel)."""
    from prepass.errors import ParameterError

    v, canvas = viewer(ui=True, size=WIDE)
    frame(canvas)
    real = v.views

    def refuse(*a, **k):
        raise ParameterError("no views today")

    monkeypatch.setattr(v, "views", refuse)
    frame(canvas)
    assert "no views today" in v.error
    shown = frame(canvas)
    # the panel shows it (red text where the widgets stopped): the panel area has reddish pixels
    panel = shown[8:100, 8:300]
    assert ((panel[..., 0] > 180) & (panel[..., 1] < 160)).sum() > 20
    monkeypatch.setattr(v, "views", real)
    v.error = ""
    for _ in range(2):
        again = frame(canvas)
    picture = np.asarray(v.picture())[..., :3].astype(np.int64)
    assert np.array_equal(again[:, 308:], picture[:, 308:])  # the picture beside the panel
    assert np.abs(again[8:100, 8:300] - picture[8:100, 8:300]).max() > 50  # and the panel over it


def test_flying_after_an_idle_spell_starts_from_the_key_press(gpu):
    """After the viewer sat idle (no frames drawn), a key pressed flies from the next frame on —
    not by the whole pause (before: 3 s idle flew 3.9 s on the first frame) — and then in real
    time, slow frames included (a fixed cap would slow it down)."""
    import time

    v, canvas = viewer()
    frame(canvas)
    before, distance = v.controls.target.copy(), v.controls.distance
    time.sleep(0.6)
    send(canvas, {"event_type": "key_down", "key": "w", "modifiers": ()})
    t0 = time.perf_counter()  # (the second frame's step is at most the time since before the first)
    frame(canvas)
    assert np.linalg.norm(v.controls.target - before) == 0.0  # the pause is not flown
    start = v.controls.target.copy()
    frame(canvas)
    elapsed = time.perf_counter() - t0
    moved = np.linalg.norm(v.controls.target - start)
    assert 0 < moved <= v.controls.fly_speed * distance * elapsed * 1.05


def _physical(model: str):
    from prepass.api import with_camera

    sf = default_scene()
    with_camera(sf.scene, model)
    return sf


def test_the_picture_settles_after_a_drag_with_motion_blur_and_auto_exposure(gpu):
    """Found in review: the viewer drew again only when its state changed, so after a drag the
    motion-blurred frame stayed, and auto-exposure froze half-adapted. Now it draws on until the
    picture would not change: the settled picture equals a fresh renderer's still frame, and the
    exposure reached its target."""
    from prepass.renderers import create_renderer

    for model in ("full-frame 50mm f/1.8", "phone"):
        sf = _physical(model)
        v, canvas = viewer(sf)
        frame(canvas)
        v.controls.orbit(30, 10)
        for _ in range(400):
            img = frame(canvas)
            if not v._settling:
                break
        assert not v._settling
        v.update(0.0)  # the camera as drawn
        fresh = create_renderer("lightprepass", gpu)
        if sf.scene.camera.auto_exposure:
            from prepass.api import get_renderer

            st = next(p for p in get_renderer("lightprepass", None, 1).frame.passes if p.name == "exposure").state()
            assert abs(st["ev100"] - st["target_ev100"]) <= 0.01
        else:
            want = fresh.render(v.scene, SIZE)["color"][..., :3].astype(np.int64)
            assert np.abs(img - want).max() <= 1


def test_the_picture_settles_with_auto_exposure_from_the_scenes_pass_options(gpu):
    """Auto-exposure switched on by the scene's pass options (not the camera): the viewer draws on
    until it reaches its target, as for a camera with auto_exposure (found in review: it went by
    the camera's flag and stopped after two frames, half-adapted)."""
    from prepass.api import get_renderer

    sf = _physical("full-frame 50mm f/1.8")
    assert not sf.scene.camera.auto_exposure
    sf.scene.postfx_options = {"exposure": {"enabled": True, "speed": 6.0}}
    v, canvas = viewer(sf)
    frame(canvas)
    v.controls.orbit(120, 30)
    frames = 0
    for frames in range(1, 400):
        frame(canvas)
        if not v._settling:
            break
    st = get_renderer("lightprepass", None, 1).frame.pass_named("exposure").state()
    assert frames > 3 and abs(st["ev100"] - st["target_ev100"]) <= 0.01


def test_switching_renderer_is_a_cut_and_a_panel_error_stays_shown(gpu):
    """After moving on one renderer, switching to another must not blur against that renderer's
    old frame (found in review: 192/255 off a still frame); an error set by the panel stays until a
    new picture is made (it was cleared by the next redraw of the panel)."""
    from prepass.renderers import create_renderer

    sf = _physical("full-frame 50mm f/1.8")
    v, canvas = viewer(sf)
    frame(canvas)  # lightprepass draws a frame here
    v.set(renderer="forward")
    v.controls.orbit(60, 0)
    for _ in range(5):
        frame(canvas)
    v.set(renderer="lightprepass")
    img = frame(canvas)
    v.update(0.0)
    want = create_renderer("lightprepass", gpu).render(v.scene, SIZE)["color"][..., :3].astype(np.int64)
    assert np.abs(img - want).max() <= 1
    while v._settling:
        frame(canvas)
    v.error = "ParameterError: a refused setting"  # as the panel sets it
    frame(canvas)
    frame(canvas)
    assert v.error == "ParameterError: a refused setting"


def test_zooming_out_stops_at_a_distance_the_camera_can_take(gpu):
    from prepass.viewer.input import MAX_DISTANCE

    v, canvas = viewer()
    for _ in range(2000):
        v.controls.zoom(100.0)
    assert v.controls.distance == MAX_DISTANCE
    frame(canvas)
    assert v.error == ""


def test_playing_must_be_a_bool(gpu):
    from prepass.errors import ParameterError

    v, canvas = viewer()
    with pytest.raises(ParameterError, match="playing must be true or false, got 'no'"):
        v.set(playing="no")
    assert v.playing is False


def test_auto_exposure_that_cannot_adapt_lets_the_viewer_rest(gpu):
    """adaptation_speed 0 never moves the exposure after the first frame: the viewer must not draw
    on for ever waiting for the target (found in review)."""
    sf = _physical("phone")
    sf.scene.camera.adaptation_speed = 0.0
    v, canvas = viewer(sf)
    frame(canvas)
    v.controls.orbit(30, 10)
    for _ in range(5):
        frame(canvas)
    assert not v._settling


def test_the_viewer_keeps_the_files_camera_and_code_edits_until_the_user_moves(gpu):
    """A Z-up camera looking straight down: the viewer's first frame is the file's picture (found in
    review: the orbit controls, applied every frame, forced +Y up and moved it); a camera set from
    code stays; an orbit drag then starts from where the camera is."""
    from prepass.assets.scenefile import parse_scene_text

    text = "[camera]\nposition = [0, 8, 0]\ntarget = [0, 0, 0]\nup = [0, 0, -1]\n[[object]]\nshape = \"box\"\n"
    want, _ = view_image(parse_scene_text(text).scene, SIZE)
    v, canvas = viewer(parse_scene_text(text))
    assert np.array_equal(frame(canvas), want[..., :3].astype(np.int64))
    v.scene.camera.position = (0.0, 20.0, 1.0)
    v.redraw_picture()
    frame(canvas)
    assert v.scene.camera.position.tolist() == [0.0, 20.0, 1.0]
    ev = dict(button=1, modifiers=())
    send(canvas, {"event_type": "pointer_down", "x": 80, "y": 50, **ev}, {"event_type": "pointer_move", "x": 90, "y": 50, **ev},
         {"event_type": "pointer_up", "x": 90, "y": 50, **ev})
    frame(canvas)
    assert abs(np.linalg.norm(v.scene.camera.position) - np.linalg.norm([0.0, 20.0, 1.0])) < 1e-9  # same orbit radius


def test_a_fly_key_let_go_over_the_panel_stops_flying(gpu):
    """W released while the panel holds the pointer (its title bar dragged): the controls still see
    the release (found in review: the panel stopped key_up and the camera flew on by itself)."""
    import time

    v, canvas = viewer(ui=True, size=WIDE)
    frame(canvas)
    frame(canvas)
    ev = dict(button=1, modifiers=())
    send(canvas, {"event_type": "pointer_move", "x": 400, "y": 100, **ev})
    frame(canvas)
    send(canvas, {"event_type": "key_down", "key": "w", "modifiers": ()})
    frame(canvas)
    assert v.controls._keys == {"w"}
    send(canvas, {"event_type": "pointer_move", "x": 150, "y": 15, **ev})
    frame(canvas)
    send(canvas, {"event_type": "pointer_down", "x": 150, "y": 15, **ev})
    frame(canvas)
    send(canvas, {"event_type": "key_up", "key": "w", "modifiers": ()})
    frame(canvas)
    send(canvas, {"event_type": "pointer_up", "x": 150, "y": 15, **ev})
    frame(canvas)
    assert v.controls._keys == set()
    target = v.controls.target.copy()
    time.sleep(0.05)
    frame(canvas)
    assert np.array_equal(v.controls.target, target)


def test_playing_needs_a_clip_and_the_constructor_checks_msaa(gpu):
    from prepass.errors import ParameterError

    v, _ = viewer()
    with pytest.raises(ParameterError, match="playing needs an animation clip"):
        v.set(playing=True)
    assert v.playing is False
    with pytest.raises(ParameterError, match="msaa must be 1 or 4"):
        viewer(msaa=2)


def _drag_slider_to_its_left_end(v, canvas, label, monkeypatch, right=False):
    """Drag the panel's slider ``label`` past its left (``right``: right) end with pointer events
    (imgui through rendercanvas); returns the errors the frames raised."""
    from imgui_bundle import imgui

    rects, real = {}, imgui.slider_float

    def slider(name, *a, **k):
        r = real(name, *a, **k)
        rects[name] = (imgui.get_item_rect_min(), imgui.get_item_rect_max())
        return r
    monkeypatch.setattr(imgui, "slider_float", slider)
    errors = []

    def draw():
        try:
            frame(canvas)
        except Exception as exc:  # what rendercanvas would print as a draw error
            errors.append(exc)
    for _ in range(3):
        draw()
    (x0, y0), (x1, y1) = rects[label]
    y, start = (y0 + y1) / 2, x0 + 0.6 * (x1 - x0)
    end = x1 + 20 if right else x0 - 20
    send(canvas, {"event_type": "pointer_move", "x": start, "y": y, "button": 0, "modifiers": ()})
    draw()
    send(canvas, {"event_type": "pointer_down", "x": start, "y": y, "button": 1, "modifiers": ()})
    draw()
    for x in np.linspace(start, end, 6):
        send(canvas, {"event_type": "pointer_move", "x": float(x), "y": y, "button": 1, "modifiers": ()})
        draw()
    send(canvas, {"event_type": "pointer_up", "x": end, "y": y, "button": 1, "modifiers": ()})
    draw()
    draw()
    return errors


def test_the_exposure_sliders_reach_the_cameras_whole_range(gpu, monkeypatch):
    """The shutter slider's left end is the slowest shutter the camera takes, 60 s (found in review:
    its 1/s value rounded to 0 there and every frame raised ZeroDivisionError, which hid the panel,
    and nothing slower than 1 s could be set); the focal slider reaches the phone's 6 mm lens and
    below (it stopped at 8)."""
    from prepass.scene.camera import FOCAL_RANGE_MM, SHUTTER_RANGE

    v, canvas = viewer(ui=True, size=(480, 420))
    v.set(camera_model="full-frame 50mm f/1.8")
    assert _drag_slider_to_its_left_end(v, canvas, "shutter 1/s", monkeypatch) == []
    assert v.scene.camera.shutter == pytest.approx(SHUTTER_RANGE[1]) and v.error == ""
    v.set(camera_model="phone")
    assert _drag_slider_to_its_left_end(v, canvas, "focal mm", monkeypatch) == []
    assert v.scene.camera.focal_length_mm == pytest.approx(FOCAL_RANGE_MM[0])


def test_a_lens_only_camera_keeps_its_exposure_when_made_physical(gpu):
    """A scene file's [camera] with lens keys only is exposed at the scene's ev100; giving it one
    exposure setting meters the others to that ev100, as for a plain camera (found in review: iso=100
    alone turned it on at f/16 1/125 s, EV 15 instead of 12, from the viewer's panel and from
    `prepass render --iso`), and the viewer's panel shows it the fov slider and the physical-camera
    button, not sliders for an exposure it does not use."""
    from prepass.api import with_camera
    from prepass.assets import parse_scene_text

    sf = parse_scene_text('[render]\nsize = [48, 32]\nev100 = 12\n[camera]\nposition = [0, 4, 9]\n'
                          'focal_length_mm = 35\n[[light]]\ntype = "directional"\ndirection = [0.5, -1, 0.3]\n'
                          'intensity = 30000\n[[object]]\nshape = "box"\n')
    cam = sf.scene.camera
    assert not cam.physical
    before = view_image(sf.scene, (48, 32))[0]
    with_camera(sf.scene, iso=100)
    assert sf.scene.camera is cam and cam.physical and cam.iso == 100
    assert cam.ev100 == pytest.approx(12.0) and cam.focal_length_mm == 35
    assert np.abs(view_image(sf.scene, (48, 32))[0].astype(int) - before).max() <= 1


def _press_button(v, canvas, label, monkeypatch):
    """Draw panel frames with the panel's button ``label`` pressed in one of them."""
    from imgui_bundle import imgui

    real, pressed = imgui.button, []

    def button(name, *a, **k):
        hit = real(name, *a, **k)
        if name == label and not pressed:
            pressed.append(name)
            return True
        return hit
    monkeypatch.setattr(imgui, "button", button)
    for _ in range(2):
        frame(canvas)
    assert pressed == [label]


@pytest.mark.parametrize("camera", ["plain", "lens"])
def test_the_physical_camera_button_keeps_the_shot(gpu, monkeypatch, camera):
    """The panel's "physical camera" button keeps the shot: the same place, field of view (a lens
    its lens) and exposure (the scene's ev100), at a 180° shutter — 1/48 s at 24 frames a second —
    with the ISO then the aperture metered to it (found in review: a plain camera had been given the
    first camera model, 27° instead of 52° and 1.6 EV off; a lens metered from ISO 100 had reached a
    16 s shutter that smeared every orbit). The picture of a still camera stays within 2/255."""
    from prepass.assets import parse_scene_text
    from prepass.scene.camera import PhysicalCamera

    lens = "focal_length_mm = 35\n" if camera == "lens" else "fov_deg = 52\n"
    sf = parse_scene_text('[render]\nsize = [96, 64]\nev100 = 4\n[camera]\nposition = [0, 4, 9]\n' + lens +
                          '[[light]]\ntype = "directional"\ndirection = [0.5, -1, 0.3]\nintensity = 30\n'
                          '[[object]]\nshape = "box"\n[[object]]\nshape = "plane"\nsize = [8, 8]\n'
                          'position = [0, -0.5, 0]\n')
    before_cam = sf.scene.camera
    fov, exposure = before_cam.fov_deg, sf.scene.exposure
    v, canvas = viewer(sf, ui=True, size=(480, 420))
    before = view_image(sf.scene, (96, 64))[0].astype(int)
    _press_button(v, canvas, "physical camera", monkeypatch)
    cam = v.scene.camera
    assert v.error == "" and isinstance(cam, PhysicalCamera) and cam.physical
    assert cam.fov_deg == pytest.approx(fov, abs=1e-9) and cam.model is None
    assert cam.shutter == pytest.approx(1 / 48) and cam.ev100 == pytest.approx(4.0)
    assert v.scene.exposure == pytest.approx(exposure)
    if camera == "lens":
        assert cam is before_cam and cam.focal_length_mm == 35
    assert np.abs(view_image(sf.scene, (96, 64))[0].astype(int) - before).max() <= 2


def test_a_lens_only_cameras_fov_slider_spans_its_lenses(gpu, monkeypatch):
    """The fov slider of a lens-only camera ends where its sensor's shortest lens does (found in
    review: it went to 179°, past the 170° a 1 mm lens gives on 24 mm, and every frame there showed
    an error instead of the rest of the panel)."""
    from prepass.assets import parse_scene_text
    from prepass.scene.camera import FOCAL_RANGE_MM

    sf = parse_scene_text('[render]\nsize = [64, 48]\nev100 = 12\n[camera]\nposition = [0, 4, 9]\n'
                          'focal_length_mm = 35\n[[object]]\nshape = "box"\n')
    v, canvas = viewer(sf, ui=True, size=(480, 420))
    assert _drag_slider_to_its_left_end(v, canvas, "fov", monkeypatch, right=True) == []
    assert v.error == "" and v.scene.camera.focal_length_mm == pytest.approx(FOCAL_RANGE_MM[0])


def test_the_viewer_takes_a_scene_and_checks_its_arguments(gpu, monkeypatch):
    """A Scene built in code opens as it is; a wrong scene, renderer or canvas is a ParameterError
    naming it (found in review: AttributeError / TypeError); a frame that only redraws the panel does
    not upload the picture again."""
    from prepass.errors import ParameterError

    sc = default_scene().scene
    v, canvas = viewer(sc)
    assert np.array_equal(frame(canvas), view_image(sc, SIZE)[0][..., :3])
    for kw, match in (({"sf": "x.toml"}, "a Scene or a SceneFile"), ({"renderer": ["x"]}, "renderer must be"),):
        with pytest.raises(ParameterError, match=match):
            viewer(**kw)
    with pytest.raises(ParameterError, match="canvas must be"):
        Viewer(sc, canvas="x")
    with pytest.raises(ParameterError, match="renderer must be"):
        v.set(renderer=["x"])
    uploads = []
    real = v.gpu.device.queue.write_texture
    monkeypatch.setattr(v.gpu.device.queue, "write_texture", lambda *a, **k: (uploads.append(1), real(*a, **k)))
    frame(canvas)
    frame(canvas)
    assert uploads == []
    v.set(view="depth")
    frame(canvas)
    assert uploads == [1]


def test_the_clip_menu_chooses_by_position(gpu, tmp_path):
    """glTF animation names need not be unique: picking the second of two clips named "Move" plays
    the second (found in review: the menu mapped a name back to its first clip)."""
    import json

    from prepass.assets.gltf_scene import scene_from_gltf
    from prepass.viewer import ui
    from tests.unit.test_gltf import _triangle

    b = _triangle()
    times = b.accessor(np.array([0.0, 1.0], np.float32), 5126, "SCALAR", bounds=True)
    moves = [b.accessor(np.array([[0, 0, 0], d], np.float32), 5126, "VEC3") for d in ([1, 0, 0], [0, 5, 0])]
    b.doc["animations"] = [{"name": "Move", "samplers": [{"input": times, "output": out}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]} for out in moves]
    path = tmp_path / "dup.gltf"
    path.write_text(json.dumps(b.finish()))
    v = Viewer(scene_from_gltf(path), canvas=RenderCanvas(size=(64, 48)), ui=False)
    assert v.animations.names == ["Move", "Move"]

    class Panel:
        """imgui where every widget is left alone but the clip menu, whose third entry is picked."""

        def __getattr__(self, name):
            if name == "combo":
                return lambda label, idx, opts: (True, 2) if label == "clip" else (False, idx)
            if name in ("slider_float", "checkbox", "slider_int", "drag_float", "input_float"):
                return lambda label, value, *a, **k: (False, value)
            if name == "collapsing_header":
                return lambda *a, **k: True
            if name in ("button", "selectable", "radio_button"):
                return lambda *a, **k: False
            return Anything()

    class Anything:
        def __getattr__(self, n):
            return Anything()

        def __call__(self, *a, **k):
            return Anything()

        def __bool__(self):
            return False

        def __or__(self, other):
            return 0

        __ror__ = __or__

    ui._widgets(Panel(), v, v.set)
    assert v.animation == 1


def test_the_panel_grows_with_what_it_holds_up_to_the_window(gpu, monkeypatch):
    """After "physical camera" adds its sliders the panel grows to show them (found in review: it
    kept its first frame's height, the shutter and focus sliders below a scrollbar); in a window too
    short for them it stops at the window's height and scrolls."""
    from imgui_bundle import imgui

    visible, real = {}, imgui.slider_float

    def slider(name, *a, **k):
        r = real(name, *a, **k)
        visible[name] = imgui.is_item_visible()
        return r
    monkeypatch.setattr(imgui, "slider_float", slider)
    for size, shown in (((480, 420), True), ((480, 200), False)):
        v, canvas = viewer(default_scene(), ui=True, size=size)
        frame(canvas)
        v.make_physical()
        for _ in range(3):
            frame(canvas)
        assert visible["focus m"] is shown, size


def test_an_error_is_shown_at_the_top_of_a_panel_that_grew(gpu):
    """An error is drawn first, at the panel's top: at its bottom it had been out of sight after
    "physical camera" added its sliders (found in review), and a panel taller than the window
    still scrolls."""
    v, canvas = viewer(_physical("full-frame 50mm f/1.8"), ui=True, size=WIDE)
    for _ in range(3):
        frame(canvas)
    v.error = "camera aperture must be in [0.5, 64]"
    shown = frame(canvas)
    top = shown[8:48, 8:300]  # the panel's first rows
    assert ((top[..., 0] > 180) & (top[..., 1] < 160) & (top[..., 2] < 160)).sum() > 20


def test_a_frame_after_the_canvas_closed_draws_nothing_and_raises_nothing(gpu):
    """Ctrl-C stops the loop and closes the canvas during a frame: the frame had raised from
    get_current_texture ("Draw error" and a traceback, found in review)."""
    v, canvas = viewer()
    frame(canvas)
    canvas.close()
    v.render()  # no error


def test_a_canvas_past_the_largest_surface_is_not_drawn_and_says_why(gpu):
    """A first frame at 16400 px had created a texture that size and raised on every frame (the
    guard came after it, found in review); the frame is skipped and the panel's error says why."""
    limit = int(gpu.device.limits["max-texture-dimension-2d"])
    v, canvas = viewer(size=(limit + 16, 24))
    v.render()
    assert "larger than this device's largest surface" in v.error


def test_zooming_in_brings_the_near_plane_along(gpu, shared_assets):
    """The wheel zooming towards a glTF model (framed with its near plane half way to it) scales the
    near plane with the orbit distance, so the model stays whole until the camera reaches it (found
    in a viewer journey: it was cut from 5 notches on); zooming back out returns the framed near
    plane, and a near plane set by code is the one the next zoom scales."""
    from prepass.assets.gltf_scene import scene_from_gltf
    from prepass.renderers import create_renderer

    sf = scene_from_gltf(str(shared_assets / "gltf" / "Fox.gltf"), SIZE)
    v, canvas = viewer(sf)
    cam = v.scene.camera
    near0, d0 = cam.near, v.controls.distance
    assert near0 > 0.25 * d0  # (the framing's near plane: the case that clipped)
    frame(canvas)
    for _ in range(8):  # 8 notches in: distance × 1.1⁻⁸
        send(canvas, {"event_type": "wheel", "dx": 0.0, "dy": -100.0, "x": 10, "y": 10, "modifiers": ()})
    img = frame(canvas)
    d = v.controls.distance
    assert d == pytest.approx(d0 * 1.1 ** -8) and cam.near == pytest.approx(near0 * d / d0)
    want = create_renderer("lightprepass", gpu).render(v.scene, SIZE)["color"][..., :3].astype(np.int64)
    assert np.abs(img - want).max() <= 1
    # the fox whole: as many fox pixels as the same view drawn with a near plane 100× nearer
    cam.near = near0 * d / d0 / 100
    close = create_renderer("lightprepass", gpu).render(v.scene, SIZE)["color"][..., :3].astype(np.int64)
    assert np.abs(img - close).max() <= 1
    cam.near = v._near_set  # (back to the plane the viewer set)
    for _ in range(12):  # out past the framed distance: the framed near plane, no further
        send(canvas, {"event_type": "wheel", "dx": 0.0, "dy": 100.0, "x": 10, "y": 10, "modifiers": ()})
    frame(canvas)
    assert v.controls.distance > d0 and cam.near == near0
    for _ in range(8):  # in again, then the camera moved by code (a bound node, a script): out again
        send(canvas, {"event_type": "wheel", "dx": 0.0, "dy": -100.0, "x": 10, "y": 10, "modifiers": ()})
    frame(canvas)
    assert cam.near < near0
    cam.position = cam.position + np.array([1.0, 0.0, 0.0])
    for _ in range(20):  # (found in review: the viewer's own shrunken plane had become the base)
        send(canvas, {"event_type": "wheel", "dx": 0.0, "dy": 100.0, "x": 10, "y": 10, "modifiers": ()})
    frame(canvas)
    assert cam.near == near0
    cam.near = 1.0  # code sets one: the next zoom scales from it at the distance it has
    d1 = v.controls.distance
    send(canvas, {"event_type": "wheel", "dx": 0.0, "dy": -100.0, "x": 10, "y": 10, "modifiers": ()})
    frame(canvas)
    assert cam.near == pytest.approx(1.0 / 1.1) and v.controls.distance == pytest.approx(d1 / 1.1)


def test_back_from_deferred_the_renderer_draws_with_the_msaa_asked_for(gpu):
    """forward at MSAA 4 → deferred (no MSAA: 1) → forward draws at 4 again (found in a viewer
    journey: it stayed at 1); an MSAA set while deferred shows is the one the next renderer takes."""
    v, canvas = viewer(renderer="forward", msaa=4)
    first = frame(canvas)
    v.set(renderer="deferred")
    assert v.msaa == 1
    frame(canvas)
    v.set(renderer="forward")
    assert v.msaa == 4 and np.array_equal(frame(canvas), first)
    v.set(renderer="deferred")
    v.set(msaa=1)
    v.set(renderer="lightprepass")
    assert v.msaa == 1


def test_the_screenshot_is_renders_first_frame_under_auto_exposure(gpu, tmp_path):
    """`prepass view --screenshot` of an auto-exposure camera equals `prepass render`'s picture (found
    in a viewer journey: its second draw, for the panel, had adapted one step further)."""
    from click.testing import CliRunner
    from PIL import Image

    from prepass.cli import main

    import shutil
    from pathlib import Path

    examples = Path(__file__).resolve().parents[2] / "examples"
    shutil.copy(examples / "checker.png", tmp_path)
    text = (examples / "shadows.toml").read_text()
    toml = tmp_path / "phone.toml"
    toml.write_text(text.replace("size = [1280, 720]", "size = [128, 72]").replace(
        'model = "full-frame 50mm f/1.8"', 'model = "phone"', 1))  # (auto-exposure)
    assert 'model = "phone"' in toml.read_text()
    run = CliRunner().invoke
    for args in (["render", str(toml), "-o", str(tmp_path / "r.png")],
                 ["view", str(toml), "--no-ui", "--screenshot", str(tmp_path / "v.png")]):
        res = run(main, args)
        assert res.exit_code == 0, res.output
    a, b = (np.asarray(Image.open(tmp_path / n))[..., :3] for n in ("r.png", "v.png"))
    assert np.array_equal(a, b)
    v, canvas = viewer(load_toml(toml))  # the window goes on settling: its next frames adapt on
    first = frame(canvas)
    later = [frame(canvas) for _ in range(3)]
    assert any(np.abs(f - first).max() > 0 for f in later)
    # settle=False: the same state shows the same picture, and the viewer asks for no more frames
    # (found in review: it had asked for one after every frame, for good)
    v, canvas = viewer(load_toml(toml), settle=False)
    asked = []
    canvas.request_draw = lambda *a, **k: asked.append(1)
    canvas.draw()
    shots = [np.asarray(canvas.draw())[..., :3].copy() for _ in range(3)]
    assert all(np.array_equal(shots[0], x) for x in shots) and asked == []


def load_toml(path):
    from prepass.assets.scenefile import load_scene_file

    return load_scene_file(str(path))
