"""Motion blur's reconstruction (postfx/motion_blur.wgsl fs_tile_max, fs_neighbor_max, fs_blur):
the GPU against its numpy mirror (prepass/passes/postfx/motion_blur.py reconstruct_np) on frames
with object and camera motion over several depths, and two physical oracles —

* an object moving over a still background: every pixel of a row equals the shutter's time
  average, the object's profile with each of its pixels spread over its own blur (a box);
* a still object in front of a moving background: its pixels are unchanged and none of its colour
  is smeared onto the background beside it.

The camera pan (blur length from the second moment, energy) and the static scene (bit-identical
to no motion blur) are in tests/gpu/test_postfx.py."""

from __future__ import annotations

import numpy as np
import pytest

from prepass import Material, Scene
from prepass.geometry import box, plane
from prepass.passes.postfx.motion_blur import (TILE, MotionBlurOptions, blur_vectors_np, in_front_np, line_taps_np,
                                               neighborhood_tiles, neighbors_np, pack_np, reach_np, reconstruct_np,
                                               tiles_np)
from prepass.renderers import create_renderer
from prepass.scene.camera import PhysicalCamera
from prepass.shaders.harness import evaluate

MATTE = dict(specular=(0.0, 0.0, 0.0))
W, H = 128, 96


def camera(x=0.0, shutter=1 / 48):
    cam = PhysicalCamera(position=(x, 0, 0), target=(x, 0, -1), fov_deg=50, aperture=16, shutter=shutter, iso=100,
                         frame_rate=24)
    cam.dof = False
    return cam


def scene(wall=False, depth=0.4):
    """A red box 3 m in front of the camera (object 0; ``depth`` m deep), a green box behind it
    (object 1), and a blue-green wall 6 m away or the (infinitely far) black background: only the
    red box has any red."""
    s = Scene(ambient=(3000, 3000, 3000), background=(0, 0, 0))
    s.camera = camera()
    s.add(box((0.4, 0.4, depth)), Material(albedo=(1, 0.05, 0.05), **MATTE), position=(0, 0, -3))
    s.add(box((0.5, 0.3, 0.3)), Material(albedo=(0.0, 0.8, 0.2), **MATTE), position=(0.6, 0.7, -4.5))
    if wall:
        s.add(plane((20, 20)), Material(albedo=(0.0, 0.6, 0.3), **MATTE), position=(0, 0, -6),
              rotation_deg=(90, 0, 0))  # its +y normal turned to +z
    return s


def blurred_frame(r, s, step, reads=()):
    """Render s, run step(s) (moves), render again; the new frame's targets."""
    r.render(s, (W, H))
    step(s)
    mb = r.frame.pass_named("motion_blur")
    single = (mb.depth,) if r.frame.targets[mb.depth].samples == 1 else ()  # (forward's with MSAA is not)
    ctx, raw = r.run_frame(s, (W, H), ("motion.velocity", "motion.pack", "motion.hdr", "motion.depth", mb.source)
                           + single + tuple(reads))
    assert mb.active
    depth = raw["motion.depth"] if mb.objects_moved else raw[mb.depth]
    return raw, raw[mb.source], depth, mb.blur_scale()


@pytest.fixture
def renderer(gpu):
    return create_renderer("lightprepass", gpu=gpu)


def test_motion_weights_match_numpy(gpu):
    rng = np.random.default_rng(5)
    n = 2048
    depth = rng.uniform(0, 1, (n, 2)).astype(np.float32) ** 2
    depth[:64] = 0.0  # the background against itself and against surfaces
    depth[64:128, 0] = 0.0
    depth[128:192, 0] = depth[128:192, 1] * np.float32(1.03)  # 2.9 % nearer: inside the soft range
    got = evaluate("lib/postfx.wgsl", "vec4f(motion_in_front(a.x, a.y, 0.02), 0.0, 0.0, 0.0)", gpu=gpu, a=depth)[:, 0]
    assert np.abs(got - in_front_np(depth[:, 0], depth[:, 1])).max() < 1e-5
    assert np.all(got[:64] == 0.0) and np.all(got[64:128] == 0.0)  # the background is behind everything
    assert 0.0 < got[128:192].min() and got[128:192].max() < 1.0
    dr = np.column_stack([rng.uniform(0, 40, n), rng.uniform(0.5, 30, n)]).astype(np.float32)
    dr[:8] = [[0, 0.5], [1, 0.5], [0.5, 0.5], [7.0, 7.14], [8.0, 7.14], [0, 30], [30.6, 30], [29.4, 30]]
    got = evaluate("lib/postfx.wgsl", "vec4f(motion_reach(a.x, a.y), 0.0, 0.0, 0.0)", gpu=gpu, a=dr)[:, 0]
    assert np.abs(got - reach_np(dr[:, 0], dr[:, 1])).max() < 1e-6
    assert got[:8] == pytest.approx([1, 0, 0.5, 0.64, 0, 1, 0, 1], abs=1e-5)  # a still surface covers its own pixel


@pytest.mark.parametrize("samples", [4, 5, 16, 48, 128])
def test_a_line_takes_at_most_samples_taps_and_spans_the_blur(samples):
    rng = np.random.default_rng(samples)
    angle = rng.uniform(0, 2 * np.pi, 4096)
    direction = np.column_stack([np.cos(angle), np.sin(angle)]).astype(np.float32)
    half = np.concatenate([rng.uniform(0, 300, 4000), np.arange(96) * 0.5]).astype(np.float32)
    step, extent, stride, count, per_tap = line_taps_np(direction, half, samples)
    assert (2 * count + 1 <= samples).all()
    major = np.abs(direction).max(axis=1)
    reach = (count + 0.5) * stride  # major-axis px the outermost taps' pixels cover
    assert (reach >= half * major - 1e-4).all()  # to the ends of the line
    assert np.allclose(np.abs(step).max(axis=1), 1.0) and np.allclose(per_tap, stride / major)
    assert (stride[half * major <= (samples - 2) / 2] == 1).all()  # one tap per pixel up to samples − 2 px


@pytest.mark.parametrize("max_blur", [1.0, 7.3, 64.0, 128.0, 512.0])
def test_the_default_takes_a_tap_per_pixel_for_every_blur_up_to_128_px(max_blur):
    taps = MotionBlurOptions(max_blur_px=max_blur).taps()
    assert taps == min(np.ceil(max_blur) + 4, 132)
    max_blur = min(max_blur, 128.0)
    angle = np.linspace(0, 2 * np.pi, 257)
    direction = np.column_stack([np.cos(angle), np.sin(angle)]).astype(np.float32)
    half = np.full(len(angle), max_blur / 2 + 0.5, np.float32)  # the longest line: the longest blur + 1 px
    _, _, stride, count, _ = line_taps_np(direction, half, taps)
    assert (stride == 1).all() and (2 * count + 1 <= taps).all()


def test_the_shutter_option_takes_a_fraction_string():
    """motion_blur's shutter takes "1/48" as the camera and the CLI do (found in review: refused)."""
    from prepass.errors import ParameterError

    o = MotionBlurOptions(shutter=" 1/48")
    o.validate()
    assert o.shutter == 1 / 48
    for bad, msg in (("1/0", "motion_blur shutter must be seconds"), ("1/100000", "motion_blur shutter")):
        with pytest.raises(ParameterError, match=msg):
            MotionBlurOptions(shutter=bad).validate()


@pytest.mark.parametrize("case", ["objects and camera", "camera only", "short taps", "long blur", "crossing"])
def test_reconstruction_equals_numpy(renderer, case):
    r = renderer
    wall = case != "short taps"
    s = scene(wall=wall)
    if case == "short taps":  # stride > 1: more pixels of blur than taps
        r.update("motion_blur", samples=4)
    if case == "long blur":
        r.update("motion_blur", max_blur_px=200.0)
        s.camera = camera(shutter=1 / 6)

    def step(s):
        s.camera.position = s.camera.position + (0.15, 0, 0)
        s.camera.target = s.camera.target + (0.15, 0, 0)
        if case == "crossing":  # the box falls across the wall's sideways motion: two lines of taps
            s.move([0, 2], translations=[(0.0, -0.5, -3), (-0.3, 0.0, -6)])
        elif case != "camera only":
            s.move([0, 1], translations=[(0.35, -0.05, -3), (0.3, 0.85, -4.5)])

    raw, src, depth, scale = blurred_frame(r, s, step)
    assert r.frame.pass_named("motion_blur").objects_moved == (case != "camera only")
    o = r.frame.pass_named("motion_blur").options
    want = reconstruct_np(src, raw["motion.pack"], o.max_blur_px, o.samples)
    got = raw["motion.hdr"][..., :3].astype(np.float64)
    assert np.abs(got - want).max() <= 2e-3 * max(1.0, want.max())
    assert not np.array_equal(got, src[..., :3].astype(np.float64)), "something blurred"


@pytest.mark.parametrize("camera_only", [False, True], ids=["velocity drawn", "camera-only velocity"])
def test_pack_tile_and_neighbourhood_maxima_equal_numpy(renderer, camera_only):
    s = scene(wall=True)

    def step(s):
        s.camera.position = s.camera.position + (0.1, 0.05, 0)
        if not camera_only:
            s.move([0], translations=[(0.5, 0, -3)])

    raw, src, depth, scale = blurred_frame(renderer, s, step, reads=("motion.pack", "motion.tiles", "motion.neighbors"))
    o = renderer.frame.pass_named("motion_blur").options
    want = pack_np(raw["motion.velocity"], depth, scale, o.max_blur_px)  # from the fp16 velocity
    pack = raw["motion.pack"]
    assert np.array_equal(pack[..., 0], depth)  # the depth the velocity was made from
    # the pack's blur is of the fp32 velocity: within fp16 rounding of the stored one's
    assert np.abs(pack[..., 1:4] - want[..., 1:4]).max() <= 2 ** -10 * max(1.0, want[..., 1].max())
    tiles = tiles_np(pack[..., 2:4], pack[..., 0])
    assert raw["motion.tiles"].shape[:2] == (-(-H // TILE), -(-W // TILE))
    assert np.array_equal(raw["motion.tiles"][..., :3], tiles)
    assert np.array_equal(raw["motion.neighbors"][..., :3],
                          neighbors_np(raw["motion.tiles"][..., :3], neighborhood_tiles(o.max_blur_px)))
    assert np.abs(raw["motion.tiles"][..., :2]).max() > 5.0, "the box moved"


def box_spread(src_row, blur_row):
    """The shutter's time average along a row: each pixel's radiance spread evenly over its own
    blur [x − L/2, x + L/2] (integrated over every pixel it passes), L = its horizontal blur."""
    out = np.zeros(len(src_row))
    edges = np.arange(len(src_row) + 1, dtype=np.float64)
    for x in np.nonzero(src_row)[0]:
        length = max(abs(float(blur_row[x])), 1.0)
        lo, hi = x + 0.5 - length / 2, x + 0.5 + length / 2
        out += src_row[x] * np.clip(np.minimum(edges[1:], hi) - np.maximum(edges[:-1], lo), 0, None) / length
    return out


@pytest.mark.parametrize("shutter, tolerance", [(1 / 48, 0.01), (1 / 10, 0.03)],
                         ids=["one tap per pixel", "strided"])
def test_a_moving_object_blurs_over_the_still_background(renderer, shutter, tolerance):
    """The camera stands still and the red box, a 1 cm slab facing the camera (no side faces
    moving at other speeds), moves 0.6 m to the right over the black background: its blur spreads
    beyond its silhouette, as the shutter's time average does — within 1 % of its radiance with a
    tap per pixel (an 11 px blur), within 3 % at 1/10 s (a 49 px blur: 48 samples take a tap every
    second pixel)."""
    renderer.update("motion_blur", max_blur_px=128.0, samples=48)  # (the default would take a tap per pixel)
    s = scene(depth=0.01)
    s.camera = camera(shutter=shutter)
    raw, src, depth, scale = blurred_frame(renderer, s, lambda s: s.move([0], translations=[(0.6, 0, -3)]))
    blur = blur_vectors_np(raw["motion.velocity"], scale, 128.0)
    length = abs(float(np.median(blur[H // 2, np.nonzero(src[H // 2, :, 0])[0], 0])))  # the front face's
    f_px = (H / 2) / np.tan(np.radians(25))
    assert length == pytest.approx(f_px * 0.6 / 2.995 * shutter * 24, rel=0.01)  # its motion × shutter × 24 fps
    worst = 0.0
    for row in range(H // 2 - 6, H // 2 + 6):  # rows through the box only (the green box is higher)
        s_row = src[row, :, 0].astype(np.float64)
        out = raw["motion.hdr"][row, :, 0].astype(np.float64)
        want = box_spread(s_row, blur[row, :, 0])
        assert out.sum() == pytest.approx(s_row.sum(), rel=tolerance)  # light moves, none is made
        worst = max(worst, np.abs(out - want).max() / s_row.max())
        right = np.nonzero(s_row)[0].max()
        assert out[right + 1:right + int(length / 4)].min() > 0.1 * s_row.max(), "the blur leaves the silhouette"
    assert worst < tolerance, worst


@pytest.mark.parametrize("rise, samples", [(0.0, 48), (0.2, 48), (0.35, 48), (0.0, 4), (0.2, 4)],
                         ids=["level", "slanted", "steep", "level strided", "slanted strided"])
def test_a_still_object_stays_sharp_over_a_moving_background(renderer, rise, samples):
    """The camera and the red box move 0.6 m to the right (and ``rise`` m up) together: the box
    stands still on the screen in front of the moving wall. Its pixels keep their values, and the
    wall beside it gets none of its red (the wall has none) — along a slanted blur too, and with
    the taps strided (``samples`` 4: a tap for every few pixels of the line)."""
    renderer.update("motion_blur", samples=samples)
    s = scene(wall=True)
    move = np.array([0.6, rise, 0.0])

    def step(s):
        s.camera.position = s.camera.position + move
        s.camera.target = s.camera.target + move
        s.move([0], translations=[(0.6, rise, -3)])

    raw, src, depth, scale = blurred_frame(renderer, s, step)
    red_box = (src[..., 0] > 10 * src[..., 1]) & (depth > 0)
    vel = raw["motion.velocity"].astype(np.float64)
    assert np.abs(vel[red_box]).max() < 0.05 and np.abs(vel[~red_box & (depth > 0)][:, 0]).min() > 8
    out = raw["motion.hdr"][..., :3]
    assert np.array_equal(out[red_box], src[red_box][:, :3])
    rows = slice(H // 2 - 6, H // 2 + 6)
    wall = ~red_box[rows] & (src[rows, :, 0] < 1e-3 * src[rows, :, 0].max())
    assert wall.sum() > 1000 and out[rows][..., 0][wall].max() == 0.0, "no red smeared onto the wall"


def test_a_falling_object_blurs_along_its_own_motion_over_a_sideways_one(renderer):
    """The wall slides 0.3 m to the left while the red box falls 0.5 m in front of it (the camera
    still): the box's blur spreads above and below its silhouette — along its own motion, the
    neighbourhood's longest — and none of it sideways along the wall's."""
    s = scene(wall=True)
    raw, src, depth, scale = blurred_frame(
        renderer, s, lambda s: s.move([0, 2], translations=[(0.0, -0.5, -3), (-0.3, 0.0, -6)]))
    vel = raw["motion.velocity"].astype(np.float64)
    red_box = (src[..., 0] > 10 * src[..., 1]) & (depth > 0)
    ys, xs = np.nonzero(red_box)
    assert np.median(vel[red_box][:, 1]) > 15 and np.median(np.abs(vel[~red_box & (depth > 0)][:, 0])) > 4
    out = raw["motion.hdr"][..., 0].astype(np.float64)
    box_red = float(np.median(src[red_box][:, 0]))
    cols = slice(xs.min() + 2, xs.max() - 1)
    below, above = out[ys.max() + 1:ys.max() + 3, cols], out[ys.min() - 2:ys.min(), cols]
    assert below.min() > 0.1 * box_red and above.min() > 0.1 * box_red, "blurred along its fall"
    rows = slice(ys.min() + 6, ys.max() - 5)  # beside it, away from its top and bottom blur
    beside = np.concatenate([out[rows, xs.min() - 8:xs.min() - 2], out[rows, xs.max() + 3:xs.max() + 9]], axis=1)
    assert beside.max() == 0.0, "none of it sideways along the wall's motion"


def test_an_edge_moving_along_itself_blurs_nothing_beside_it(renderer):
    """A long red bar slides along its own length in front of a wall that turns in its plane (the
    wall's blur direction sweeps 20–40° off the bar's across the frame): the rows just above the
    bar's top edge, which the bar never covers, get none of its red — whatever the angle between
    the two motions (no seam where the foreground taps change direction)."""
    W2 = 256
    s = Scene(ambient=(3000, 3000, 3000), background=(0, 0, 0))
    s.camera = camera(shutter=1 / 24)
    s.add(box((9, 0.4, 0.4)), Material(albedo=(1, 0.05, 0.05), **MATTE), position=(0, 0, -3))
    s.add(plane((60, 60)), Material(albedo=(0.0, 0.6, 0.3), **MATTE), position=(0, -8, -6), rotation_deg=(90, 0, 0))
    renderer.render(s, (W2, H))
    turn = np.radians(90) / 2, 0.022 / 2  # the wall's rotation about x, then 0.022 rad about z
    q = (np.sin(turn[0]) * np.cos(turn[1]), np.sin(turn[0]) * np.sin(turn[1]), np.cos(turn[0]) * np.sin(turn[1]),
         np.cos(turn[0]) * np.cos(turn[1]))
    s.move([0, 1], translations=[(0.5, 0, -3), (0, -8, -6)], rotations=[(0, 0, 0, 1), q])
    mb = renderer.frame.pass_named("motion_blur")
    ctx, raw = renderer.run_frame(s, (W2, H), ("motion.velocity", "motion.pack", "motion.hdr", "motion.depth", mb.source))
    src, out = raw[mb.source], raw["motion.hdr"][..., 0].astype(np.float64)
    vel = raw["motion.velocity"].astype(np.float64)
    bar = (src[..., 0] > 10 * src[..., 1]) & (raw["motion.depth"] > 0)
    top = np.nonzero(bar)[0].min()
    assert np.median(vel[bar][:, 0]) > 15 and np.abs(vel[bar][:, 1]).max() < 0.05  # along its length
    angle = np.degrees(np.abs(np.arctan2(vel[top - 2, :, 1], -vel[top - 2, :, 0])))
    assert angle.min() < 25 < angle.max(), "the wall's motion crosses the 25° of the old rule"
    assert out[top - 3:top].max() == 0.0, "no red above the edge"
    want = reconstruct_np(src, raw["motion.pack"], mb.options.max_blur_px, mb.options.samples)
    assert np.abs(raw["motion.hdr"][..., :3] - want).max() <= 2e-3 * max(1.0, want.max())


@pytest.mark.parametrize("name", ["lightprepass", "forward"])
def test_msaa_takes_the_camera_path_with_the_nearest_sample(gpu, name):
    """MSAA, only the camera moving: the velocity comes from the renderer's multisampled depth
    (forward's own, the Light Pre-Pass material pass's) in one full-screen pass (no second draw of
    the scene), the pixel's nearest sample — inside surfaces as the single-sampled renderer's
    (within 0.05 px), at silhouettes the depth in front."""
    def step(s):
        s.camera.position = s.camera.position + (0.2, 0.05, 0)
        s.camera.target = s.camera.target + (0.2, 0.05, 0)

    frames = {}
    for msaa in (1, 4):
        r = create_renderer(name, gpu=gpu, msaa=msaa)
        s = scene(wall=True)
        r.render(s, (W, H))
        step(s)
        ctx, raw = r.run_frame(s, (W, H), ("motion.velocity", "motion.pack"))
        assert ctx.stats["motion_velocity"] == "camera"
        frames[msaa] = raw
    d1 = frames[1]["motion.pack"][..., 0]
    flat = np.ones_like(d1, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            flat &= np.abs(np.roll(np.roll(d1, dy, 0), dx, 1) - d1) <= 1e-3 * np.maximum(d1, 1e-6)
    flat[[0, -1]] = False
    flat[:, [0, -1]] = False
    v1, v4 = (frames[m]["motion.velocity"].astype(np.float64) for m in (1, 4))
    assert flat.sum() > 0.8 * flat.size and np.abs(v4 - v1)[flat].max() < 0.05
    assert np.abs(v1[flat]).max() > 3.0  # (the camera did move)
    d4 = frames[4]["motion.pack"][..., 0]
    assert (d4 >= d1 * (1 - 1e-6)).all()  # the nearest sample: never behind the pixel centre's
    assert (d4 > d1 * 1.05).sum() > 10  # silhouettes take the surface in front


@pytest.mark.parametrize("name", ["lightprepass", "forward"])
def test_msaa_draws_the_velocity_per_sample_and_takes_the_nearest(gpu, name):
    """MSAA with objects moving: the velocity is drawn multisampled and a pixel takes its nearest
    sample's, so a silhouette pixel — whose resolved colour holds part of the surface in front —
    moves with that surface. The two physical oracles of the single-sampled tests hold at 4×:

    * the slab moving over the black background equals the shutter's time average of the 4×
      image within 1 % (before, its edge pixels kept the background's zero velocity: 23 % off);
    * the box standing still on the screen in front of the panning wall leaves none of its red
      beyond the pixels its edge covers (before: 62 pixels up to 5 % of its red)."""
    r = create_renderer(name, gpu=gpu, msaa=4)
    r.update("motion_blur", max_blur_px=128.0, samples=48)
    s = scene(depth=0.01)
    raw, src, depth, scale = blurred_frame(r, s, lambda s: s.move([0], translations=[(0.6, 0, -3)]),
                                           reads=("motion.pack",))
    assert r.frame.pass_named("motion_blur").objects_moved  # the drawn velocity
    assert np.array_equal(raw["motion.pack"][..., 0], raw["motion.depth"])  # the nearest sample's depth
    blur = blur_vectors_np(raw["motion.velocity"], scale, 128.0)
    edge = (src[..., 0] > 0) & (src[..., 0] < 0.9 * src[..., 0].max())  # partly covered silhouette pixels
    assert edge[H // 2 - 6:H // 2 + 6].sum() >= 12
    worst = 0.0
    for row in range(H // 2 - 6, H // 2 + 6):
        s_row = src[row, :, 0].astype(np.float64)
        out = raw["motion.hdr"][row, :, 0].astype(np.float64)
        assert out.sum() == pytest.approx(s_row.sum(), rel=0.01)
        worst = max(worst, np.abs(out - box_spread(s_row, blur[row, :, 0])).max() / s_row.max())
    assert worst < 0.01, worst

    r = create_renderer(name, gpu=gpu, msaa=4)
    s = scene(wall=True)
    move = np.array([0.6, 0.2, 0.0])

    def step(s):
        s.camera.position = s.camera.position + move
        s.camera.target = s.camera.target + move
        s.move([0], translations=[(0.6, 0.2, -3)])

    raw, src, depth, scale = blurred_frame(r, s, step)
    red = src[..., 0] > 1e-3 * src[..., 0].max()  # the box, its edge pixels included
    near = red.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near |= np.roll(np.roll(red, dy, 0), dx, 1)
    assert (~near).sum() > 0.8 * near.size
    assert raw["motion.hdr"][..., 0][~near].max() < 1e-3 * src[..., 0].max(), "no red smeared onto the wall"


@pytest.mark.parametrize("name, msaa, outputs", [("lightprepass", 1, ("ao",)), ("forward", 4, ("depth",))])
def test_a_render_refused_after_prepare_keeps_the_next_frames_motion_blur(gpu, name, msaa, outputs):
    """``outputs=("ao",)`` without SSAO, or a multisampled buffer, is refused after the passes
    prepared the frame: motion blur had kept that frame's objects as the last drawn, so the next
    frame drew a moved object sharp (480 pixels up to 104/255 off, found in review)."""
    from prepass import create_renderer
    from prepass.errors import ParameterError

    def frames(refuse: bool):
        s = _cine_default_scene()
        s.lights.set_shadows("directional", 0, False)
        r = create_renderer(name, gpu, msaa=msaa)
        p0 = np.asarray(s.world[17])[:3, 3].copy()
        r.render(s, (96, 72))
        s.move([17], translations=[p0 + (0.6, 0.0, 0.0)])
        if refuse:
            with pytest.raises(ParameterError):
                r.render(s, (96, 72), outputs)
        return r.render(s, (96, 72))["color"]

    assert np.array_equal(frames(True), frames(False))


def test_switching_renderer_through_the_api_is_a_cut(gpu):
    """prepass.render(..., renderer=…) keeps a renderer per name: after a frame with another one,
    lightprepass blurred against its own last frame, two frames of motion back (5345 pixels up to
    119/255 off, found in review). A switch is a cut, as the viewer's: the frame is drawn as a
    fresh renderer's first."""
    import prepass

    s = _cine_default_scene()

    def pan(k):
        s.camera.position = (0.15 * k, 5.0, 13.5)
        s.camera.target = (0.15 * k, 0.4, -1.5)

    for k, name in enumerate(("lightprepass", "forward", "lightprepass")):
        pan(k)
        got = prepass.render(s, (96, 72), renderer=name)["color"]
    want = create_renderer("lightprepass", gpu).render(s, (96, 72))["color"]
    assert np.array_equal(got, want)


def test_prepass_cut_makes_the_next_api_frame_sharp(gpu):
    """A jump in time blurs across the jump (found by a dataset review: shuffled times smeared);
    prepass.cut() before a frame draws it as a fresh renderer's first, and without it the frame
    blurs (so the cut is what makes the difference)."""
    import prepass

    s = _cine_default_scene()

    def pan(k):
        s.camera.position = (0.15 * k, 5.0, 13.5)
        s.camera.target = (0.15 * k, 0.4, -1.5)

    pan(0)
    prepass.render(s, (96, 72))
    pan(3)
    blurred = prepass.render(s, (96, 72))["color"]
    pan(0)
    prepass.render(s, (96, 72))
    pan(3)
    prepass.cut()
    sharp = prepass.render(s, (96, 72))["color"]
    want = create_renderer("lightprepass", gpu).render(s, (96, 72))["color"]
    assert np.array_equal(sharp, want)
    assert not np.array_equal(blurred, want)


def test_a_refused_api_frame_with_another_renderer_is_no_switch(gpu):
    """A refused prepass.render with another renderer had counted as a switch: the next frame of
    the first renderer was drawn as a cut, without its motion blur (2454 pixels up to 128/255 off,
    found in review)."""
    import prepass
    from prepass.errors import ParameterError

    scene = _cine_default_scene

    def pan(s, k):
        s.camera.position = (0.15 * k, 5.0, 13.5)
        s.camera.target = (0.15 * k, 0.4, -1.5)

    s, ref, r = scene(), scene(), create_renderer("lightprepass", gpu)
    for k in range(2):
        pan(s, k)
        pan(ref, k)
        if k == 1:
            with pytest.raises(ParameterError, match="no normals buffer"):
                prepass.render(s, (96, 72), renderer="forward", outputs=("normals",))
        got = prepass.render(s, (96, 72))["color"]
        want = r.render(ref, (96, 72))["color"]
    assert np.array_equal(got, want)


def test_a_static_scene_uploads_no_previous_matrices_and_copies_no_world(gpu):
    """With motion blur on, a static scene under a still camera had copied and compared every
    object's matrix and uploaded them again each frame (50,000 cubes: +9 ms a frame, found in
    review); Scene.world's read-only array is kept and the buffer written only when it or the draw
    order changed. A moved object is then blurred as by a fresh renderer's sequence."""

    build = _cine_default_scene
    s, r = build(), create_renderer("lightprepass", gpu)
    writes = []
    real = r.data.motion.write
    r.data.motion.write = lambda data: (writes.append(len(data)), real(data))[1]
    for _ in range(3):
        r.render(s, (64, 48))
    assert len(writes) == 1
    p0 = np.asarray(s.world[17])[:3, 3].copy()
    s.move([17], translations=[p0 + (0.6, 0.0, 0.0)])
    got = r.render(s, (64, 48))["color"]
    assert len(writes) == 1  # the previous matrices are still the last frame's: the buffer holds them
    again = r.render(s, (64, 48))["color"]
    assert len(writes) == 2  # now the moved ones are the previous
    ref, r2 = build(), create_renderer("lightprepass", gpu)
    r2.render(ref, (64, 48))
    ref.move([17], translations=[p0 + (0.6, 0.0, 0.0)])
    assert np.array_equal(got, r2.render(ref, (64, 48))["color"])
    assert np.array_equal(again, r2.render(ref, (64, 48))["color"])
    assert not np.array_equal(got, again)  # blurred, then still


def _cine_default_scene():
    """The default scene seen by the cine camera model, depth of field off: motion blur only."""
    from prepass.assets.default_scene import default_scene

    s = default_scene().scene
    s.camera = PhysicalCamera(position=(0.0, 5.0, 13.5), target=(0.0, 0.4, -1.5), model="super-35 cine 180° shutter")
    s.camera.dof = False
    return s
