"""Auto-exposure's pre-exposure (passes/postfx/exposure.py): the targets are written with the
exposure the last frame metered, and a first frame metered far from the camera's settings is drawn
again with what it metered — so what an auto-exposure camera shows no longer depends on its ISO,
shutter and aperture (before: a dim scene under sunny-16 settings flushed to 0 in the fp16 targets
and metered nothing, a black picture; at ISO 51200 the same scene was 1,600 ms of pixels short).

Oracles: the meter equals numpy's log-average of the radiance the frame returns (as
tests/gpu/test_postfx.py's meter test); the same EV at settings 15 EV apart; emission keeps its
unit (radiance e / the settings' exposure) at a pre-exposure that is not the settings'."""

from __future__ import annotations

import numpy as np
import pytest

from prepass import Material, Scene
from prepass.geometry import box, plane, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene.camera import PhysicalCamera, exposure_from_ev100

REC709 = np.array([0.2126, 0.7152, 0.0722])
MATTE = dict(specular=(0.0, 0.0, 0.0))
SIZE = (96, 64)
PATCH = 1.0  # cd/m²: the emissive patch's radiance (its emissive: this × the settings' exposure)


def camera(iso: float, compensation: float = 0.0) -> PhysicalCamera:
    cam = PhysicalCamera(position=(0, 1.2, 4), target=(0, 0.3, 0), fov_deg=40, aperture=16, shutter=1 / 125,
                         iso=iso, auto_exposure=True, exposure_compensation=compensation)
    cam.dof = cam.motion_blur = False
    return cam


def dim_scene(cam, intensity=0.3, patch=PATCH) -> Scene:
    """A floor, a ball and an emissive patch under one 0.3 cd point light: ~0.01 cd/m², EV100 ≈ −3,
    18 EV under the sunny-16 settings (EV100 15) of ``camera(100)``; an additive particle in the
    black sky."""
    s = Scene(ambient=(0, 0, 0), background=(0, 0, 0))
    s.camera = cam
    s.add(plane((8, 8)), Material(albedo=(0.5, 0.5, 0.5), **MATTE))
    s.add(uv_sphere(0.5, (24, 12)), Material(albedo=(0.8, 0.3, 0.2), specular=(0.2, 0.2, 0.2), power=32),
          position=(0.4, 0.5, 0))
    s.add(box((0.5, 0.5, 0.05)), Material(albedo=(0, 0, 0), **MATTE, emissive=(patch * s.exposure,) * 3),
          position=(-1.0, 0.4, 0.5))
    s.lights.add_points(position=[(1.0, 1.5, 1.0)], intensity=intensity, range=10.0)
    return s


def patch_pixel(res):
    """A pixel in the middle of the emissive patch: the brightest pixel of the emission alone."""
    return (31, 23)


def check_meter_matches_numpy(st, hdr):
    lum = hdr.astype(np.float64) @ REC709
    metered = lum > 1e-4
    log_avg = np.exp2(np.log2(lum[metered]).mean())
    assert st["count"] == metered.sum()
    assert st["average"] == pytest.approx(log_avg, rel=2e-4)
    return np.log2(log_avg * 100 / 12.5)


@pytest.mark.parametrize("renderer", ["lightprepass", "forward", "deferred"])
def test_a_dim_scene_meters_the_same_at_any_settings(gpu, renderer):
    got = {}
    for iso in (100, 51200, 1e6):  # EV100 15 (sunny 16), 6, −4 (near the scene)
        r = create_renderer(renderer, gpu=gpu)
        cam = camera(min(iso, 204800))
        if iso == 1e6:  # ISO 204800 at f/4, 1/8 s
            cam.aperture, cam.shutter = 4.0, 1 / 8
        s = dim_scene(cam)
        res = r.render(s, SIZE, ("hdr", "exposed"))
        st = r.frame.pass_named("exposure").state()
        ev = check_meter_matches_numpy(st, res["hdr"])
        assert st["ev100"] == pytest.approx(ev, abs=2e-4)  # a first frame jumps to its target
        assert -4.5 < ev < -1.5, ev
        # written with the exposure it metered when the settings are far from it (18 and 9 EV), once else
        assert res.stats["exposure_draws"] == (1 if iso == 1e6 else 2), iso
        # the last draw's pre-exposure (the first draw's target: fp16 had flushed part of its image)
        # is within the range that draws no more
        drawn = np.log2(1 / (1.2 * res.exposure))
        assert drawn - 6 <= st["target_ev100"] <= drawn + 10
        if iso != 1e6:
            assert abs(drawn - st["target_ev100"]) < 2.0
        # the emitter's radiance is e / the settings' exposure, whatever the pre-exposure
        y, x = patch_pixel(res)
        assert res["hdr"][y, x] == pytest.approx([PATCH] * 3, rel=2e-3)
        np.testing.assert_allclose(res["exposed"], np.minimum(res["hdr"] * exposure_from_ev100(st["ev100"]), 65504),
                                   rtol=3e-3, atol=1e-6)
        got[iso] = st, res
    # the same picture at settings 19 EV apart
    ref_st, ref = got[1e6]
    for iso in (100, 51200):
        st, res = got[iso]
        assert st["count"] == pytest.approx(ref_st["count"], abs=2)
        assert st["ev100"] == pytest.approx(ref_st["ev100"], abs=5e-3)
        np.testing.assert_allclose(res["exposed"], ref["exposed"], rtol=5e-3, atol=2e-5)


def test_a_sequence_is_pre_exposed_with_the_last_frames_metering(gpu):
    """After the first frame the targets hold the image at the exposure the last frame adapted to;
    adaptation, the meter and the emission's unit are unchanged by it."""
    r = create_renderer("lightprepass", gpu=gpu)
    cam = camera(100, compensation=0.5)
    s = dim_scene(cam)
    glow = np.array([2.0, 1.0, 0.5])  # cd/m²
    s.add_particles(positions=[(0.0, 1.6, -2.0)], color=glow * s.exposure, size=5.0)
    ae = r.frame.pass_named("exposure")
    r.render(s, SIZE)
    ev1 = ae.state()["ev100"]
    s.lights.point["intensity"][:] *= 4  # 2 EV brighter: one 1/24 s frame at speed 2 adapts part of the way
    res = r.render(s, SIZE, ("hdr", "radiance", "exposed"))
    st = ae.state()
    assert res.stats["exposure_draws"] == 1
    # the adapted EV's own exposure: mid grey stored at 0.104 whatever the compensation (the correction
    # applies its +0.5 EV); not the settings' 2.6·10⁻⁵
    assert res.exposure == pytest.approx(exposure_from_ev100(ev1), rel=1e-9)
    assert s.exposure < 1e-4 < res.exposure
    ev = check_meter_matches_numpy(st, res["radiance"])  # the meter sees the particle too
    assert st["target_ev100"] == pytest.approx(ev, abs=2e-4)
    assert st["ev100"] == pytest.approx(ev1 + (ev - ev1) * (1 - np.exp(-2 / 24)), abs=2e-4)
    np.testing.assert_allclose(res["exposed"], np.minimum(res["radiance"] * exposure_from_ev100(st["ev100"] - 0.5),
                                                          65504), rtol=3e-3, atol=1e-6)  # (the final image: +0.5 EV)
    y, x = patch_pixel(res)
    assert res["hdr"][y, x] == pytest.approx([PATCH] * 3, rel=2e-3)
    # the particle: additive radiance colour / the settings' exposure at its centre, over the black sky
    sky = res["radiance"] - res["hdr"]
    py, px = np.unravel_index(np.argmax(sky[..., 0]), sky.shape[:2])
    assert sky[py, px] == pytest.approx(glow, rel=3e-3)


def _card(lux):
    cam = camera(100)
    s = Scene(ambient=(0, 0, 0), background=(0, 0, 0))
    s.camera = cam
    s.add(plane((40, 40)), Material(albedo=(0.18,) * 3, **MATTE), rotation_deg=(90, 0, 0))
    cam.position, cam.target = (0, 0, 3), (0, 0, 0)
    s.lights.add_directional(direction=(0, 0, -1), intensity=lux)
    return s


def _adapts(r, s, ev, target, frames=6):
    """``frames`` more frames of ``s``, each metering the whole card at ``target`` and adapting one
    1/24 s step from ``ev`` at speed 2."""
    ae = r.frame.pass_named("exposure")
    for _ in range(frames):
        r.render(s, SIZE)
        st = ae.state()
        assert st["count"] == SIZE[0] * SIZE[1] and not ae.probing
        assert st["target_ev100"] == pytest.approx(target, abs=2e-3)
        ev = ev + (st["target_ev100"] - ev) * (1 - np.exp(-2 / 24))
        assert st["ev100"] == pytest.approx(ev, abs=2e-3)


def test_a_scene_that_falls_dark_at_once_is_found_again(gpu):
    """A sunlit card dimmed 2²³ times between two frames: under the last frame's exposure it flushes
    to 0 and that frame meters nothing (held); the next is written at the meter's darkest exposure
    and meters the whole card, and every frame after is written within reach of what the last one
    metered: each meters the card at its target and adapts by exactly one step (found in review:
    written at the adapted EV, 20 EV over the scene, every other frame metered nothing and held,
    the others 1.3 EV off)."""
    r = create_renderer("lightprepass", gpu=gpu)
    s = _card(2e6)
    ae = r.frame.pass_named("exposure")
    r.render(s, SIZE)
    bright = ae.state()["ev100"]
    assert bright == pytest.approx(np.log2(0.18 * 2e6 / np.pi * 8), abs=2e-3)  # 19.8
    s.lights.directional["intensity"][:] = 2e6 / 2**23  # 0.014 cd/m²: 1.3·10⁻⁸ under the last exposure
    r.render(s, SIZE)
    assert ae.state()["count"] == 0 and ae.state()["ev100"] == pytest.approx(bright, abs=1e-4) and ae.probing
    res = r.render(s, SIZE)  # a first frame at the seen limit: it meters the card, then is drawn at it
    assert res.stats["exposure_draws"] == 2 and not ae.probing
    st = ae.state()
    assert st["count"] == SIZE[0] * SIZE[1] and st["target_ev100"] == pytest.approx(bright - 23, abs=2e-3)
    assert st["ev100"] == st["target_ev100"] and res.exposure == pytest.approx(exposure_from_ev100(st["ev100"]),
                                                                                rel=1e-3)
    _adapts(r, s, st["ev100"], bright - 23)


def test_a_scene_that_falls_out_of_sight_is_found_again(gpu):
    """A card at EV 23 dimmed 2³²·³ times to 2·10⁻⁴ cd/m² (below the meter's darkest target): the
    frame after meters nothing, the next, at the meter's darkest exposure, meters the card at the
    clamped target, and adaptation goes on instead of holding for good."""
    lux = 2**23 / 8 * np.pi / 0.18
    r = create_renderer("lightprepass", gpu=gpu)
    s = _card(lux)
    ae = r.frame.pass_named("exposure")
    r.render(s, SIZE)
    bright = ae.state()["ev100"]
    assert bright == pytest.approx(23.0, abs=2e-3)
    s.lights.directional["intensity"][:] = 2e-4 * np.pi / 0.18
    r.render(s, SIZE)
    assert ae.state()["count"] == 0 and ae.state()["ev100"] == pytest.approx(bright, abs=1e-4)  # held
    assert ae.probing
    res = r.render(s, SIZE)  # a first frame at the seen limit, then at the target it meters
    assert res.stats["exposure_draws"] == 2 and res.exposure == pytest.approx(exposure_from_ev100(-6.0))
    st = ae.state()
    assert st["count"] == SIZE[0] * SIZE[1] and st["target_ev100"] == pytest.approx(-6.0, abs=1e-4)  # (clamped)
    _adapts(r, s, st["ev100"], -6.0)


def test_a_black_first_frame_holds_the_settings(gpu):
    """A first frame that meters nothing holds the settings' EV: drawn once, as it was written where
    it sees every pixel the meter meters (at most seen_limit_ev) — at sunny-16 settings and at
    settings darker than the meter's darkest alike; with min_luminance 0 (no exposure holds every
    pixel) it is drawn again at the meter's darkest, and still holds."""
    for iso, draws in ((100, 1), (204800, 1), ("min_luminance 0", 2)):
        r = create_renderer("lightprepass", gpu=gpu)
        cam = camera(iso if iso != "min_luminance 0" else 100)
        if iso == 204800:
            cam.aperture, cam.shutter = 1.0, 30.0  # EV100 ≈ −15.9, below the meter's −6
        if iso == "min_luminance 0":
            r.update("exposure", min_luminance=0.0)
        s = dim_scene(cam, intensity=0.0, patch=0.0)
        res = r.render(s, SIZE)
        st = r.frame.pass_named("exposure").state()
        assert res.stats["exposure_draws"] == draws
        assert st["count"] == 0 and st["ev100"] == pytest.approx(cam.ev100, abs=1e-4)


def test_a_still_auto_exposed_scene_redraws_no_shadow_map(gpu):
    """The pre-exposure changing between frames rewrites the lights' exposed intensities, not their
    shadow maps: a static scene's second and third frames draw no tile and are the same picture."""
    r = create_renderer("lightprepass", gpu=gpu)
    s = dim_scene(camera(100))
    s.lights.point["shadows"][:] = True
    first = r.render(s, SIZE)
    assert first.stats["exposure_draws"] == 2  # (its stats are its last draw's: the maps were drawn by the first)
    second, third = r.render(s, SIZE), r.render(s, SIZE)
    assert second.stats["shadows"]["tile_updates"] == third.stats["shadows"]["tile_updates"] == 0
    assert np.array_equal(second["color"], third["color"])
    assert np.abs(first["color"].astype(int) - second["color"]).max() <= 1


def _moving(renderer, cam_iso, reset):
    """The velocity of a frame whose camera moved 0.3 m and whose skinned finger bent (motion blur
    on), after a first frame — that second frame a first frame of auto-exposure again when
    ``reset`` (the exposure pass reset: not a cut, so it keeps its motion)."""
    from .test_skinning import finger, rot_z

    cam = camera(cam_iso)
    cam.motion_blur = True
    s = dim_scene(cam)
    f = finger("f")
    s.add(f, Material(albedo=(0.7, 0.7, 0.7), **MATTE), position=(1.2, 0.6, 0.5))
    renderer.render(s, SIZE)
    cam.position = cam.position + np.array([0.3, 0.0, 0.0])
    f.set_pose([np.eye(4), rot_z(40.0)])
    if reset:
        renderer.frame.pass_named("exposure").reset()
    ctx, raw = renderer.run_frame(s, SIZE, ("motion.velocity",))
    return ctx.stats["exposure_draws"], raw["motion.velocity"].astype(np.float64)


def test_a_redrawn_frame_keeps_its_motion(gpu):
    """A first frame that is not a cut (auto-exposure reset) drawn twice has the motion of the camera
    and of its skinned mesh that one draw has (found in review: the second draw's upload made the
    frame its own previous frame — velocity 0)."""
    draws, redrawn = _moving(create_renderer("lightprepass", gpu=gpu), 100, reset=True)
    assert draws == 2
    once, ref = _moving(create_renderer("lightprepass", gpu=gpu), 100, reset=False)
    assert once == 1  # (after the first frame: within reach, one draw)
    assert np.abs(ref[..., :2]).max() > 5.0
    np.testing.assert_allclose(redrawn[..., :2], ref[..., :2], atol=1e-3)


def test_a_redraw_that_raises_leaves_the_renderer_as_before(gpu, monkeypatch):
    """The frame raises in its second draw: the next frame is still the cut it would have been (found
    in review: the redraw's upload had recorded the failed frame as the last one drawn)."""
    r = create_renderer("lightprepass", gpu=gpu)
    r.render(dim_scene(camera(100)), SIZE)  # another scene first
    s = dim_scene(camera(100))
    real, calls = r.frame.run, []

    def run(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("the second draw fails")
        return real(*a, **kw)

    monkeypatch.setattr(r.frame, "run", run)
    with pytest.raises(RuntimeError, match="second draw"):
        r.render(s, SIZE)
    monkeypatch.setattr(r.frame, "run", real)
    assert r.data.is_cut(s, SIZE)
    res = r.render(s, SIZE, ("color",))
    assert r.data.was_cut and res.stats["exposure_draws"] == 2
    assert np.array_equal(res["color"], create_renderer("lightprepass", gpu=gpu).render(s, SIZE)["color"])


def test_the_cascade_view_is_pre_exposed_like_the_frame(gpu):
    """The cascade debug view draws the frame's passes, auto-exposure's among them: it is redrawn
    as the frame would be, and the frame after it meters as if it had been a frame (found in review:
    the view took the first frame's reset at the settings' exposure, the next frame metered nothing
    and showed black)."""
    from prepass.passes.shadows.debug import render_cascades

    s = dim_scene(camera(100))
    s.lights.add_directional(direction=(-0.3, -1.0, -0.4), intensity=0.02, shadows=True)
    alone = create_renderer("lightprepass", gpu=gpu)
    want = alone.render(s, SIZE)
    want_st = alone.frame.pass_named("exposure").state()
    r = create_renderer("lightprepass", gpu=gpu)
    view = render_cascades(r, s, SIZE)
    assert view["stats"]["exposure_draws"] == 2
    got = r.render(s, SIZE)
    st = r.frame.pass_named("exposure").state()
    assert st["count"] == want_st["count"] > 0 and st["ev100"] == pytest.approx(want_st["ev100"], abs=1e-3)
    assert np.abs(got["color"].astype(int) - want["color"]).max() <= 1


def test_a_redraw_draws_no_shadow_map_and_its_stats_are_the_frames(gpu, monkeypatch):
    """The second draw of a first frame draws no cascade and no atlas tile — also under an atlas
    budget, which then fills exactly as one draw fills it (found in review: the moved spheres handed
    over again redrew every map, and the budget drew and aged tiles twice); the frame's stats are
    its first draw's work with both draws' passes and draw calls."""
    from prepass.passes.shadows.resources import TileRenderer

    drawn = []
    real = TileRenderer.render

    def render(self, ctx, encoder, tiles, **kw):
        drawn.append(len(tiles))
        return real(self, ctx, encoder, tiles, **kw)

    monkeypatch.setattr(TileRenderer, "render", render)

    def scene_():
        s = dim_scene(camera(100))
        s.lights.add_directional(direction=(-0.3, -1.0, -0.4), intensity=0.02, shadows=True)
        s.lights.add_points(position=[(-1.0, 1.0, 1.0), (0.5, 1.2, -1.0)], intensity=0.2, range=6.0,
                            shadows=True)
        s.lights.point["shadows"][:] = True
        return s

    r = create_renderer("lightprepass", gpu=gpu)
    res = r.render(scene_(), SIZE)
    assert res.stats["exposure_draws"] == 2
    first, second = drawn[: len(drawn) // 2], drawn[len(drawn) // 2:]
    assert sum(first) > 0 and sum(second) == 0, drawn
    assert res.stats["shadows"]["tile_updates"] > 0  # the frame's maps, drawn by its first draw
    def near():
        n = scene_()
        n.camera.aperture, n.camera.shutter, n.camera.iso = 4.0, 1 / 8, 204800  # settings near it: one draw
        return n

    one = create_renderer("lightprepass", gpu=gpu)
    once = one.render(near(), SIZE)
    assert once.stats["exposure_draws"] == 1
    assert res.stats["passes"] == 2 * once.stats["passes"]  # both draws' (the second without shadow draws)
    assert once.stats["draw_calls"] < res.stats["draw_calls"] < 2 * once.stats["draw_calls"]
    assert res.stats["shadows"] == once.stats["shadows"]
    # under a budget: the tiles one draw leaves valid, no more
    for renderer, s in ((r, scene_()), (one, near())):  # new scenes: every map to draw again
        renderer.update("shadow_atlas", update_budget=4)
        renderer.cut()
        renderer.render(s, SIZE)
    caches = [x.data.shadow_resources().atlas_cache.lights["point"] for x in (r, one)]
    assert caches[0].valid.sum() == caches[1].valid.sum() == 4
    assert np.array_equal(caches[0].waiting, caches[1].waiting)


def test_a_black_view_settles_and_is_watched(gpu):
    """A view with nothing to meter: its first frame, written where it sees every metered pixel,
    holds the settings' EV, and the frames after it ask for nothing more (found in review: the
    viewer drew 240 identical frames of a black view) — they are written as a first frame is, so a
    weak light switched on later is metered at once, and that frame — its target beyond a first
    frame's window — is drawn again at it (a jump).
    With min_luminance 0, and with an option changed while black, too (found in review: the watch
    had been fixed when black was found, and an option changed meanwhile left it blind)."""
    r = create_renderer("lightprepass", gpu=gpu)
    s = dim_scene(camera(100), intensity=0.0, patch=0.0)
    ae = r.frame.pass_named("exposure")
    first = r.render(s, SIZE)
    assert first.stats["exposure_draws"] == 1 and not ae.probing
    for _ in range(2):
        res = r.render(s, SIZE)
        assert res.exposure == pytest.approx(exposure_from_ev100(ae.seen_limit_ev())) and not ae.probing
        assert ae.state()["count"] == 0 and ae.state()["ev100"] == pytest.approx(s.camera.ev100, abs=1e-4)
    s.lights.point["intensity"][:] = 0.3
    res = r.render(s, SIZE)
    st = ae.state()
    assert st["count"] > 3000 and st["target_ev100"] < 0 and st["ev100"] == st["target_ev100"]
    assert res.stats["exposure_draws"] == 2
    # an option changed while black: the watch follows it (min_luminance 10⁻⁷: a 2.5·10⁻⁶ cd/m² light)
    s.lights.point["intensity"][:] = 0.0
    r.render(s, SIZE)
    r.render(s, SIZE)
    r.update("exposure", min_luminance=1e-7)
    r.render(s, SIZE)
    s.lights.point["intensity"][:] = 0.3 / 2**12
    r.render(s, SIZE)
    assert ae.state()["count"] > 3000
    # without a seen limit (min_luminance 0) too: watched where it was found black, at min_ev100 (found in
    # review: watched at the settings' EV, a dim light stayed flushed for good)
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("exposure", min_luminance=0.0)
    s = dim_scene(camera(100), intensity=0.0, patch=0.0)
    ae = r.frame.pass_named("exposure")
    assert r.render(s, SIZE).stats["exposure_draws"] == 2  # the settings', then the meter's darkest
    r.render(s, SIZE)
    s.lights.point["intensity"][:] = 0.3 / 2**8
    r.render(s, SIZE)
    assert ae.state()["count"] > 3000
    # a sun on a black view watched at the meter's darkest: the frame is drawn again at what it meters,
    # not left clipped (found in review: EV 13.25 for 16.70, a flat picture)
    s.lights.point["intensity"][:] = 0.0
    r.render(s, SIZE)
    r.render(s, SIZE)
    s.lights.add_directional(direction=(0, -1, -0.3), intensity=1e5)
    res = r.render(s, SIZE, ("radiance", "exposed"))
    st = ae.state()
    assert res.stats["exposure_draws"] == 2 and st["ev100"] == st["target_ev100"] > 14
    assert res["radiance"].max() < 65504 / res.exposure  # not clipped


def test_a_frame_drawn_three_times_counts_every_draw(gpu):
    """Night settings (ISO 204800, f/1, 1 s: EV100 −11) on a 10⁶ lux sun: three draws, the first two
    far off; the frame's stats count all three draws' passes (found in review: the second was
    dropped)."""
    cam = camera(204800)
    cam.aperture, cam.shutter = 1.0, 1.0
    s = Scene(ambient=(0, 0, 0), background=(0, 0, 0))
    s.camera = cam
    s.add(plane((8, 8)), Material(albedo=(0.5, 0.5, 0.5), **MATTE))
    s.add(uv_sphere(0.5, (24, 12)), Material(albedo=(0.8, 0.3, 0.2)), position=(0.4, 0.5, 0))
    s.lights.add_directional(direction=(-0.3, -1, -0.4), intensity=1e6)
    r = create_renderer("lightprepass", gpu=gpu)
    res = r.render(s, SIZE)
    assert res.stats["exposure_draws"] == 3
    one = r.render(s, SIZE)
    assert one.stats["exposure_draws"] == 1 and res.stats["passes"] == 3 * one.stats["passes"]
    st = r.frame.pass_named("exposure").state()
    lum = 0.5 * 1e6 * 0.958 / np.pi  # the floor under the sun: N·L = 1/|(−0.3, −1, −0.4)|
    assert 15 < st["ev100"] < np.log2(lum * 8) + 0.5


def test_bright_emitters_in_a_dim_scene_meter_the_same_at_bright_settings(gpu):
    """A dim scene with emitters ~20 EV brighter than it (a 10⁴ cd/m² patch) under settings for a
    bright day (f/22, 1/500 s: EV100 17.9): the first draw is written at most at seen_limit_ev, so
    the meter sees the dim floor as well as the emitters and lands where settings near the scene
    land (found by a user's journey: written at the settings, the floor flushed to 0, only the
    emitters were metered — EV 14.1 instead of −3.6 — within 6 EV, so no redraw: a black picture)."""
    got = {}
    for name, (ap, sh, iso) in {"bright day": (22.0, 1 / 500, 100), "near": (4.0, 1 / 8, 204800)}.items():
        cam = camera(iso)
        cam.aperture, cam.shutter = ap, sh
        r = create_renderer("lightprepass", gpu=gpu)
        res = r.render(dim_scene(cam, patch=1e4), SIZE, ("exposed",))
        got[name] = r.frame.pass_named("exposure").state(), res
    (a, ra), (b, rb) = got["bright day"], got["near"]
    assert a["count"] == b["count"] > 3000
    # (the emitter saturates fp16 in both — 65504 over a pre-exposure 0.5 EV apart: 0.02 EV of metering)
    assert a["ev100"] == pytest.approx(b["ev100"], abs=0.03) and a["ev100"] < 0
    lit = np.ones(SIZE[::-1], bool)
    lit[24:40, 15:32] = False  # not the emitter
    np.testing.assert_allclose(ra["exposed"][lit], rb["exposed"][lit], rtol=0.025, atol=2e-5)


def test_a_daylight_sequence_keeps_its_highlights(gpu):
    """Only a first frame is held to the seen limit: a sunlit card (EV 15.5) with a 10⁸ cd/m² emitter
    under sunny-16 settings is written at EV 8.45 first (the emitter clipped at 65504 over that
    exposure, 2.7·10⁷ cd/m²), then at the EV it adapted to, where the emitter's radiance fits whole
    (found in review: every frame held at the limit had lost ~7 EV of highlights and bloom)."""
    r = create_renderer("lightprepass", gpu=gpu)
    s = _card(1e5)
    s.add(box((0.6, 0.6, 0.05)), Material(albedo=(0, 0, 0), **MATTE, emissive=(1e8 * s.exposure,) * 3),
          position=(0.0, 0.0, 0.1))
    ae = r.frame.pass_named("exposure")
    first = r.render(s, SIZE, ("hdr",))
    assert first.stats["exposure_draws"] == 1
    assert np.log2(1 / (1.2 * first.exposure)) == pytest.approx(ae.seen_limit_ev(), abs=1e-9)
    assert first["hdr"].max() == pytest.approx(65504 / first.exposure, rel=1e-3)  # clipped
    adapted = ae.state()["ev100"]
    assert adapted > np.log2(0.18 * 1e5 / np.pi * 8)  # the card's 15.5, and the emitter
    second = r.render(s, SIZE, ("hdr",))
    assert second.exposure == pytest.approx(exposure_from_ev100(adapted), rel=1e-9)
    assert second["hdr"].max() == pytest.approx(1e8, rel=2e-3)  # whole


def test_a_scene_that_falls_dark_around_its_emitters_is_found_again(gpu):
    """A sunlit card (EV 15) with a 10⁴ cd/m² emitter, the sun dimmed 2²⁰ times between frames: at
    the last exposure the card flushes and only the emitter is metered (a twentieth of the pixels);
    the next frame is written at the seen limit, meters the whole scene as a fresh first frame does,
    and the camera adapts down (found in review: only the emitter stayed metered, EV 15 → 15.7)."""
    def scene():
        s = _card(1e5)
        s.add(box((0.4, 0.4, 0.05)), Material(albedo=(0, 0, 0), **MATTE, emissive=(1e4 * s.exposure,) * 3),
              position=(0.0, 0.0, 0.1))
        return s

    r = create_renderer("lightprepass", gpu=gpu)
    s = scene()
    ae = r.frame.pass_named("exposure")
    r.render(s, SIZE)
    r.render(s, SIZE)
    bright = ae.state()["ev100"]
    s.lights.directional["intensity"][:] = 1e5 / 2**20
    fresh = create_renderer("lightprepass", gpu=gpu)
    dim = scene()
    dim.lights.directional["intensity"][:] = 1e5 / 2**20
    fresh.render(dim, SIZE)
    want = fresh.frame.pass_named("exposure").state()
    r.render(s, SIZE)
    assert 0 < ae.state()["count"] < want["count"] / 2 and ae.probing  # the emitter alone
    r.render(s, SIZE)
    st = ae.state()
    assert st["count"] == want["count"] and st["target_ev100"] == pytest.approx(want["target_ev100"], abs=0.05)
    evs = [st["ev100"]]
    for _ in range(4):
        r.render(s, SIZE)
        evs.append(ae.state()["ev100"])
        assert ae.state()["count"] == want["count"]
    # down from the bright EV to the dim scene's, and there it holds (within the settled band)
    assert evs[-1] <= evs[0] < bright - 15 and evs[-1] == pytest.approx(want["target_ev100"], abs=0.05)


def test_night_settings_on_a_bright_scene_with_a_high_meter_floor(gpu):
    """min_luminance 1 cd/m² and settings of EV100 −18.9 (f/0.5, 60 s, ISO 204800) on a sunlit card:
    the first draw is written at most 24 EV below the seen limit, so it meters the card (found in
    review: written at the settings, every pixel clipped under min_luminance and the frame was held
    black)."""
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("exposure", min_luminance=1.0)
    s = _card(1e5)
    s.camera.aperture, s.camera.shutter, s.camera.iso = 0.5, 60.0, 204800
    res = r.render(s, SIZE)
    st = r.frame.pass_named("exposure").state()
    assert st["count"] == SIZE[0] * SIZE[1] and st["ev100"] == pytest.approx(np.log2(0.18 * 1e5 / np.pi * 8), abs=2e-3)
    assert res.stats["exposure_draws"] == 2


def test_a_still_scene_settles_after_a_drop_at_negative_compensation(gpu):
    """A card half covered by a 1.6·10⁴ cd/m² emitter at −5 EV of compensation, the sun dimmed 2²²
    times: the frame after the drop meters the emitter alone, the next (a probe: a first frame at
    the seen limit) meters both and jumps there, and from then on the still scene's frames are one
    picture (found in review: windows on the compensated scale flushed the card every other frame,
    the exposure swung 0.5 EV and the picture 25 levels, for good)."""
    cam = camera(100, compensation=-5.0)
    s = Scene(ambient=(0, 0, 0), background=(0, 0, 0))
    s.camera = cam
    cam.position, cam.target = (0, 0, 3), (0, 0, 0)
    s.add(plane((40, 40)), Material(albedo=(0.18,) * 3, **MATTE), rotation_deg=(90, 0, 0))
    s.add(box((2.0, 1.6, 0.05)), Material(albedo=(0, 0, 0), **MATTE, emissive=(1.6e4 * s.exposure,) * 3),
          position=(0.0, 0.0, 0.1))
    s.lights.add_directional(direction=(0, 0, -1), intensity=1e5)
    r = create_renderer("lightprepass", gpu=gpu)
    ae = r.frame.pass_named("exposure")
    for _ in range(2):
        r.render(s, SIZE)
    s.lights.directional["intensity"][:] = 1e5 / 2**22
    r.render(s, SIZE)
    assert ae.probing
    r.render(s, SIZE)
    assert ae.state()["count"] == SIZE[0] * SIZE[1] and not ae.probing
    pictures = [r.render(s, SIZE)["color"] for _ in range(6)]
    assert ae.state()["count"] == SIZE[0] * SIZE[1]
    assert all(np.abs(p.astype(int) - pictures[-1]).max() <= 1 for p in pictures)


def _two_cards(lux):
    """A dark (albedo 0.05) and a bright (0.8) card side by side on a black sky, lit head on."""
    s = Scene(ambient=(0, 0, 0), background=(0, 0, 0))
    s.camera = camera(100)
    s.camera.position, s.camera.target = (0, 0, 3), (0, 0, 0)
    s.add(plane((2, 3)), Material(albedo=(0.05,) * 3, **MATTE), rotation_deg=(90, 0, 0), position=(-1, 0, 0))
    s.add(plane((2, 3)), Material(albedo=(0.8,) * 3, **MATTE), rotation_deg=(90, 0, 0), position=(1, 0, 0))
    s.lights.add_directional(direction=(0, 0, -1), intensity=lux)
    return s


def _look(s, x):
    s.camera.position, s.camera.target = (x, 0, 3), (x, 0, 0)


def test_a_pan_off_the_scene_adapts_without_a_jump(gpu):
    """A daylight pan that leaves the cards for the empty sky: the frame whose count halves makes the
    next a probe, which finds no more than it and so adapts on, one step a frame (found in review:
    probes were first frames, the exposure jumped 1.6 EV and the picture popped); into the sky, where
    nothing is metered, the exposure is held, not reset to the settings (it had come back 9 EV off)."""
    r = create_renderer("lightprepass", gpu=gpu)
    s = _two_cards(1e5)
    ae = r.frame.pass_named("exposure")
    for _ in range(30):
        r.render(s, SIZE)
    ev = ae.state()["ev100"]
    step = 1 - np.exp(-2 / 24)
    for x in (1.5, 2.5, 2.5, 2.5):
        _look(s, x)
        res = r.render(s, SIZE)
        st = ae.state()
        assert res.stats["exposure_draws"] == 1 and st["count"] > 0
        ev = ev + (st["target_ev100"] - ev) * step  # adapting, not jumping
        assert st["ev100"] == pytest.approx(ev, abs=2e-3)
    for _ in range(3):  # the sky alone: held
        _look(s, 8.0)
        r.render(s, SIZE)
        assert ae.state()["count"] == 0 and ae.state()["ev100"] == pytest.approx(ev, abs=1e-4)
    _look(s, 1.5)
    r.render(s, SIZE)
    st = ae.state()
    assert st["count"] > 0 and st["ev100"] == pytest.approx(ev + (st["target_ev100"] - ev) * step, abs=2e-3)


def test_a_black_view_is_watched_as_its_first_frame(gpu):
    """A scene lit below min_luminance but visible at night settings (ISO 204800, f/1, 1 s): its
    first frame meters nothing and holds the settings' EV; the frames after are written as it was,
    so the picture stays (found in review: written at the seen limit, they flushed it to black)."""
    r = create_renderer("lightprepass", gpu=gpu)
    s = _two_cards(2e-5 * np.pi / 0.8)  # the bright card at 2·10⁻⁵ cd/m²
    s.camera.aperture, s.camera.shutter, s.camera.iso = 1.0, 1.0, 204800
    first = r.render(s, SIZE)
    assert r.frame.pass_named("exposure").state()["count"] == 0 and first["color"][..., :3].max() > 40
    for _ in range(3):
        assert np.array_equal(r.render(s, SIZE)["color"], first["color"])


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_a_still_shot_settles_to_one_picture(gpu, name):
    """A still camera over a still scene under auto-exposure ("phone"): from the second frame on every
    frame is the same picture, its EV held within 2⁻¹⁰ of its target (found in a sequence journey:
    the target moved with the EV it was written at, and pixels flickered by 1/255 for good)."""
    from prepass.assets.default_scene import default_scene
    from prepass.scene import PhysicalCamera

    s = default_scene((96, 64)).scene
    s.camera = PhysicalCamera.from_camera(s.camera, model="phone")
    r = create_renderer(name, gpu=gpu)
    ae = r.frame.pass_named("exposure")
    frames = [r.render(s, (96, 64))["color"] for _ in range(30)]
    assert not np.array_equal(frames[0], frames[1])  # the first frame is written at the settings (documented)
    assert all(np.array_equal(frames[1], f) for f in frames[2:])
    st = ae.state()
    assert abs(st["ev100"] - st["target_ev100"]) <= 2.0 ** -10


def test_the_exposure_adapts_until_it_is_within_its_settled_band_of_the_target(gpu):
    """A settled card lit 2^0.05 times brighter: the EV steps towards the new target by the adaptation
    law while it is more than 2⁻¹⁰ EV away, then holds (the band that ends a still shot's flicker) —
    its frames against a numpy run of the same law with that band, to 2·10⁻⁵ EV."""
    r = create_renderer("lightprepass", gpu=gpu)
    s = _card(1e4)
    ae = r.frame.pass_named("exposure")
    for _ in range(3):
        r.render(s, SIZE)
    ev = ae.state()["ev100"]
    s.lights.directional["intensity"][:] = 1e4 * 2.0 ** 0.05
    k = 1 - np.exp(-2 / 24)
    held = 0
    for _ in range(80):
        r.render(s, SIZE)
        st = ae.state()
        gap = st["target_ev100"] - ev
        want = ev if abs(gap) <= 2.0 ** -10 else ev + gap * k
        assert st["ev100"] == pytest.approx(want, abs=2e-5)
        held += want == ev
        ev = st["ev100"]
    assert 20 < held < 80  # it adapted for a while, then held
    assert abs(ae.state()["target_ev100"] - ev) <= 2.0 ** -10 * 1.01
