"""Point-sprite particles (scene/particles.py, passes/particles.py): footprints in whole pixels from
OpenGL's point parameters, exact additive and "over" blending, the scene's depth, sprite textures,
renderer equality, and a frame without particles left as it was."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.errors import ParameterError
from prepass.geometry import plane
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Particles, Scene
from prepass.scene.materials import Texture
from prepass.scene.particles import point_size

W, H = 64, 48


def dark_scene(eye=(0.0, 0.0, 0.0)) -> Scene:
    """A camera at ``eye`` looking down −Z over a black background, nothing else."""
    s = Scene(ambient=(0.0, 0.0, 0.0), background=(0.0, 0.0, 0.0), ev100=0.0)
    e = np.asarray(eye, np.float64)
    s.camera = Camera(position=tuple(e), target=tuple(e + (0.0, 0.0, -1.0)), fov_deg=40.0)
    return s


def particle_image(renderer, scene) -> np.ndarray:
    _, raw = renderer.run_frame(scene, (W, H), ("particles.hdr",))
    return raw["particles.hdr"][..., :3].astype(np.float64)


def footprint(img: np.ndarray) -> tuple[int, int, tuple]:
    ys, xs = np.nonzero(img.max(-1) > 0)
    return xs.max() - xs.min() + 1, ys.max() - ys.min() + 1, (xs.min(), ys.min())


@pytest.mark.parametrize("kw,side,fade", [
    (dict(size=8.0), 8, 1.0),
    (dict(size=16.0), 16, 1.0),
    (dict(size=16.0, attenuation=(0.0, 0.0, 0.25)), 8, 1.0),  # 16·sqrt(1/(d²/4)) at d = 4: 8 px
    (dict(size=16.0, attenuation=(0.0, 1.0, 0.0)), 8, 1.0),  # 16·sqrt(1/d) at d = 4: 8 px (the linear term)
    (dict(size=16.0, attenuation=(1.0, 0.5, 0.0625)), 8, 1.0),  # 16·sqrt(1/(1 + 2 + 1)): all three terms
    (dict(size=100.0, size_max=6.0), 6, 1.0),
    (dict(size=2.0, fade_threshold=4.0), 4, 0.25),  # drawn at the threshold, alpha × (2/4)²
])
def test_a_point_covers_its_derived_size_in_whole_pixels(gpu, kw, side, fade):
    """A particle on the view axis (its centre on the image's central pixel corner) covers a
    side × side block of pixels centred there, each exactly colour · alpha · fade (additive over
    black; fp16 target)."""
    s = dark_scene()
    colour, alpha = np.array([0.75, 0.5, 0.25]), 0.8
    s.add_particles(positions=[[0.0, 0.0, -4.0]], color=colour, alpha=alpha, **kw)
    img = particle_image(create_renderer("lightprepass", gpu), s)
    w, h, (x0, y0) = footprint(img)
    assert (w, h) == (side, side) and (x0, y0) == (W // 2 - side // 2, H // 2 - side // 2)
    want = colour * alpha * fade
    block = img[y0:y0 + side, x0:x0 + side]
    assert np.abs(block - want).max() <= 1e-3 * want.max()  # fp16 storage
    drawn, f = point_size(kw["size"], 4.0, kw.get("attenuation", (1, 0, 0)), 0.0, kw.get("size_max", 4096.0),
                          kw.get("fade_threshold", 1.0))
    assert (drawn, f) == (side, fade)  # the numpy mirror says the same


def test_squares_are_whole_pixels_wherever_they_project(gpu):
    """Sizes that are not whole numbers are rounded, and the square snapped to the pixel grid (GL's
    non-antialiased points): a 16-pixel point attenuated by (0, 0, ¼) is 16/(½·d) pixels at eye
    distance d — the distance, not the depth: 7.43 → 7 at (1.6, 0, −4) (d = 4.31; the depth, 4, would
    give 8) — and covers exactly 7 × 7 pixels at 24 sub-pixel positions."""
    r = create_renderer("lightprepass", gpu)
    for k in range(24):
        dx, dy = (k % 6) * 0.0117, (k // 6) * 0.0131  # fractions of a pixel over the range
        s = dark_scene()
        s.add_particles(positions=[[1.6 + dx, dy, -4.0]], size=16.0, attenuation=(0.0, 0.0, 0.25))
        w, h, _ = footprint(particle_image(r, s))
        assert (w, h) == (7, 7), (k, w, h)
    drawn, _ = point_size(16.0, np.hypot(1.6, 4.0), (0.0, 0.0, 0.25))
    assert drawn == pytest.approx(7.43, abs=0.01)


def test_alpha_particles_composite_back_to_front_in_any_order(gpu):
    """Two overlapping "alpha" particles, red nearer than green, alpha ½ each, over black: the
    overlap is red·½ + ½·(green·½) whichever order they are given in, in one system or two; alone,
    each is its colour · ½."""
    r = create_renderer("lightprepass", gpu)
    red, green = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    eye = np.array([2.0, 1.0, 6.0])  # away from the origin: the sort measures from the eye
    pos = eye + np.array([[0.0, 0.0, -3.0], [0.3, 0.0, -4.0]])  # red nearer, green a little to the right
    images = []
    for order in ([0, 1], [1, 0]):
        s = dark_scene(eye)
        s.add_particles(positions=pos[order], color=np.stack([red, green])[order], size=20.0, alpha=0.5, blend="alpha")
        images.append(particle_image(r, s))
        s = dark_scene(eye)
        for i in order:
            s.add_particles(positions=pos[i:i + 1], color=[red, green][i], size=20.0, alpha=0.5, blend="alpha")
        images.append(particle_image(r, s))
    for img in images[1:]:
        assert np.array_equal(img, images[0])
    img = images[0]
    both = (img[..., 0] > 0) & (img[..., 1] > 0)
    assert both.sum() > 20
    assert np.abs(img[both] - (red * 0.5 + 0.5 * green * 0.5)).max() < 1e-3
    only_red = (img[..., 0] > 0) & (img[..., 1] == 0)
    assert only_red.any() and np.abs(img[only_red] - red * 0.5).max() < 1e-3


def test_additive_particles_add_and_hide_behind_the_scene(gpu):
    """Additive particles add colour · alpha to the image; behind an opaque plane covering the left
    half of the view they are hidden (the image there is the opaque render, exactly)."""
    s = dark_scene()
    s.ambient = np.array([0.5, 0.5, 0.5])
    wall = s.add(plane((2.0, 4.0)), Material(albedo=(0.5, 0.5, 0.5)), position=(-1.0, 0.0, -3.0),
                 rotation_deg=(90.0, 0.0, 0.0))
    r = create_renderer("lightprepass", gpu)
    _, raw = r.run_frame(s, (W, H), ("material.hdr",))  # pre-exposed, as the particles add to it
    opaque = raw["material.hdr"][..., :3].astype(np.float64)
    xs = np.linspace(-1.05, 1.05, 8)  # four behind the wall (x < 0), four beside it
    s.add_particles(positions=np.c_[xs, np.zeros(8), np.full(8, -4.0)], color=(0.2, 0.4, 0.6), size=4.0)
    img = particle_image(r, s)
    added = img - opaque
    left = np.arange(W) < W // 2 - 1  # the wall's half (its edge is the image's centre column)
    right = np.arange(W) >= W // 2
    assert np.abs(added[:, left]).max() == 0, "hidden behind the wall"
    lit = added[:, right].max(-1) > 0
    assert lit.sum() == 4 * 4 * 4  # the four particles right of the wall, 4 × 4 pixels each
    assert np.abs(added[:, right][lit] - [0.2, 0.4, 0.6]).max() < 1e-3
    assert wall == 0


def test_sprite_texture_covers_the_square_top_left_first(gpu):
    """A 2 × 2 sprite (sRGB) over a 16-pixel particle: its quadrants, texel (0, 0) at the top-left
    (gl_PointCoord), each colour × the texel's decoded colour (sRGB 128 is 0.216) × its alpha."""
    texels = np.array([[[255, 0, 0, 255], [0, 128, 0, 255]], [[0, 0, 255, 255], [255, 255, 255, 128]]], np.uint8)
    tex = Texture(texels, mag_filter="nearest", min_filter="nearest", mipmaps=False)
    s = dark_scene()
    s.add_particles(positions=[[0.0, 0.0, -4.0]], color=(1.0, 1.0, 1.0), size=16.0, texture=tex)
    img = particle_image(create_renderer("lightprepass", gpu), s)
    y0, x0 = H // 2 - 8, W // 2 - 8
    grey = ((128 / 255 + 0.055) / 1.055) ** 2.4  # sRGB 128 decoded: 0.216
    quads = {(0, 0): (1, 0, 0), (0, 1): (0, grey, 0), (1, 0): (0, 0, 1), (1, 1): (128 / 255,) * 3}
    for (qy, qx), want in quads.items():
        q = img[y0 + 8 * qy + 2: y0 + 8 * qy + 6, x0 + 8 * qx + 2: x0 + 8 * qx + 6]
        assert np.abs(q - np.asarray(want)).max() < 2e-3, ((qy, qx), q.reshape(-1, 3)[0])


@pytest.mark.parametrize("renderer,msaa", [("forward", 1), ("forward", 4), ("deferred", 1), ("lightprepass", 4)])
def test_the_renderers_draw_the_same_particles(gpu, renderer, msaa):
    """The particles add the same light in every renderer (their depth tests read each renderer's
    depth — multisampled with MSAA — and agree away from the wall's edge)."""
    def scene():
        s = dark_scene()
        s.ambient = np.array([0.5, 0.5, 0.5])
        s.add(plane((2.0, 4.0)), Material(albedo=(0.5, 0.5, 0.5)), position=(-1.0, 0.0, -3.0),
              rotation_deg=(90.0, 0.0, 0.0))
        rng = np.random.default_rng(4)
        s.add_particles(positions=np.c_[rng.uniform(-1.5, 1.5, (40, 2)), rng.uniform(-5, -2, 40)],
                        color=rng.uniform(0, 1, (40, 3)), size=rng.uniform(2, 9, 40), alpha=0.7)
        s.add_particles(positions=np.c_[rng.uniform(-1.5, 1.5, (20, 2)), rng.uniform(-5, -2, 20)],
                        color=(0.3, 0.6, 0.9), size=6.0, alpha=0.5, blend="alpha", attenuation=(0.0, 0.0, 0.1))
        return s

    def contribution(r):
        s = scene()
        _, raw = r.run_frame(s, (W, H), ("particles.hdr", r.SOURCES["hdr"]))
        return raw["particles.hdr"][..., :3].astype(np.float64), raw[r.SOURCES["hdr"]][..., :3].astype(np.float64)

    ref_p, ref_h = contribution(create_renderer("lightprepass", gpu))
    got_p, got_h = contribution(create_renderer(renderer, gpu, msaa=msaa))
    away = np.ones((H, W), bool)
    away[:, W // 2 - 2: W // 2 + 2] = False  # the wall's edge: MSAA and depth sample 0
    added_ref, added = ref_p - ref_h, got_p - got_h
    assert np.abs(added_ref).max() > 0.1
    err = np.abs(added - added_ref)[away].max()
    print(f"{renderer} msaa {msaa}: particle contribution differs by {err:.2e}")
    assert err < 4e-3  # fp16 targets, blends over images that differ by ≤ 1/255


def test_a_frame_without_particles_is_unchanged(gpu):
    """No particles: the pass is off (no target, no draw) and the image is the same bit for bit as
    with the pass switched off; an empty system counts as none."""
    s = dark_scene()
    s.ambient = np.array([0.5, 0.5, 0.5])
    s.add(plane((2.0, 2.0)), Material(), position=(0.0, 0.0, -3.0), rotation_deg=(90.0, 0.0, 0.0))
    s.add_particles(positions=np.zeros((0, 3)))
    r = create_renderer("lightprepass", gpu)
    a = r.render(s, (W, H), ("color",))
    assert not r.frame.pass_named("particles").active and "particles.hdr" not in r.frame.targets
    r.update("particles", enabled=False)
    b = r.render(s, (W, H), ("color",))
    assert np.array_equal(a["color"], b["color"])


def test_the_pass_on_without_particles_and_too_many_particles(gpu):
    """``enabled=True`` with no particles blits the image unchanged; more particles than one storage
    binding holds is a ParameterError saying so, and the next, smaller frame renders."""
    s = dark_scene()
    s.background = np.array([0.1, 0.2, 0.3])
    r = create_renderer("lightprepass", gpu)
    plain = r.render(s, (W, H), ("color",))["color"]
    r.update("particles", enabled=True)
    assert np.array_equal(r.render(s, (W, H), ("color",))["color"], plain)
    p = s.add_particles(positions=np.zeros((200, 3)) + (0.0, 0.0, -4.0))
    r.data.binding_limit = 32 * 100  # 100 particles of 32 bytes
    with pytest.raises(ParameterError, match=r"200 particles need a [\d,]+-byte storage buffer .* at most 64 particles"):
        r.render(s, (W, H))
    p.positions = p.positions[:50]
    assert r.render(s, (W, H)).stats["particles"] == 50


@pytest.mark.parametrize("kw,match", [
    (dict(positions=[[0, 0]]), r"positions must be an \(N, 3\) array, got shape \(1, 2\)"),
    (dict(positions=[[0, 0, np.nan]]), "positions must be finite"),
    (dict(positions=[[0, 0, 1e39]]), r"positions must be finite \(as float32\)"),
    (dict(positions=[[0, 0, 0]], color=(1e39, 0, 0)), r"every color must be in \[0, 65504\]"),
    (dict(positions=[[0, 0, 0]], color="red"), "color must be numbers"),
    (dict(positions=[[0, 0, 0]], size=-1.0), r"every size must be in \[0, 4096\]"),
    (dict(positions=[[0, 0, 0]], color=[[1, 1, 1], [1, 1, 1]]), r"color must be \(3,\) or \(1, 3\)"),
    (dict(positions=[[0, 0, 0]], alpha=2.0), r"every alpha must be in \[0, 1\]"),
    (dict(positions=[[0, 0, 0]], attenuation=(0, 0, 0)), "attenuation must be three numbers"),
    (dict(positions=[[0, 0, 0]], attenuation="abc"), "attenuation must be three numbers"),
    (dict(positions=[[0, 0, 0]], attenuation=(1, 0, "x")), "attenuation must be three numbers"),
    (dict(positions=[[0, 0, 0]], size_min=8.0, size_max=4.0), "size_min .8. must not exceed size_max .4."),
    (dict(positions=[[0, 0, 0]], blend="screen"), "blend must be one of additive, alpha, got 'screen'"),
    # strings and bools are refused, not converted; attenuation must fit float32 (found in review)
    (dict(positions=[[0, 0, 0]], size="4"), "size must be numbers"),
    (dict(positions=[[0, 0, 0]], size=True), "size must be numbers"),
    (dict(positions=[[0, 0, 0]], alpha="0.5"), "alpha must be numbers"),
    (dict(positions=[["0", "0", "0"]]), r"positions must be an \(N, 3\) array of numbers"),
    (dict(positions=[[0, 0, 0]], size_min="1"), r"size_min must be a number in \[0, 4096\], got '1'"),
    (dict(positions=[[0, 0, 0]], fade_threshold=True), "fade_threshold must be a number"),
    (dict(positions=[[0, 0, 0]], attenuation=(1e308, 1e308, 0)), "attenuation must be three numbers .* within float32"),
    (dict(positions=[[0, 0, 0]], name=5), "particles: name must be a string, got 5"),
])
def test_bad_particles_name_the_field(kw, match):
    with pytest.raises(ParameterError, match=match):
        Particles(**kw)


def test_add_particles_names_an_unknown_field():
    from prepass.scene import Scene

    scene = Scene()
    with pytest.raises(ParameterError, match="add_particles: unknown field.s. sizes; the fields are positions, color, size"):
        scene.add_particles(positions=[[0, 0, 0]], sizes=4.0)
    assert scene.particles == []


def test_grey_and_alpha_textures_widen_to_rgba():
    """(H, W, 2) is grey + alpha (PIL "LA"), not red + green (found in review)."""
    from prepass.scene.materials import Texture

    g = np.full((2, 3), 100, np.uint8)
    a = np.full((2, 3), 7, np.uint8)
    assert Texture(np.stack([g, a], -1)).image[0, 0].tolist() == [100, 100, 100, 7]
    assert Texture(g).image[0, 0].tolist() == [100, 100, 100, 255]
    assert Texture(g[..., None]).image[0, 0].tolist() == [100, 100, 100, 255]
    assert Texture(np.stack([g, a, g], -1)).image[0, 0].tolist() == [100, 7, 100, 255]


def test_no_particles_as_an_empty_list():
    assert Particles(positions=[]).count == 0 and Particles(positions=np.zeros((0, 3))).count == 0


def test_material_numbers_of_any_real_type():
    from fractions import Fraction

    from prepass.scene import Material

    assert Material(power=np.array(32.0)).power == 32.0
    assert Material(model="pbr", roughness=np.float32(0.5)).roughness == 0.5
    assert Material(opacity=Fraction(1, 2)).opacity == 0.5


@pytest.mark.parametrize("kw", [dict(metallic="x"), dict(roughness=None), dict(occlusion_strength=[1, 2]),
                                dict(power=None), dict(power="32"), dict(normal_scale="x"), dict(normal_scale=None),
                                dict(albedo="red"), dict(emissive="abc"), dict(opacity=True), dict(alpha_cutoff="0.5")])
def test_bad_material_fields_are_parameter_errors(kw):
    """Found in review: these raised ValueError / TypeError from inside, or were converted silently."""
    from prepass.scene import Material

    with pytest.raises(ParameterError, match=f"material {next(iter(kw))}"):
        Material(**kw)


def test_arrays_edited_between_frames_are_checked_when_drawn(gpu):
    """The arrays may be replaced between frames; a bad one is an error naming the system at the
    next render, not a wgpu failure."""
    s = dark_scene()
    p = s.add_particles(positions=[[0.0, 0.0, -4.0]], name="sparks")
    r = create_renderer("lightprepass", gpu)
    r.render(s, (W, H))
    p.positions = np.array([[0.0, 0.0, -4.0], [0.0, np.inf, -4.0]])
    with pytest.raises(ParameterError, match="particles 'sparks': positions must be finite"):
        r.render(s, (W, H))
    p.positions = np.array([[0.0, 0.0, -4.0], [0.5, 0.0, -4.0]])
    assert r.render(s, (W, H)).stats["particles"] == 2


@pytest.mark.parametrize("gap, soft, fade", [(0.25, 1.0, 0.25), (0.5, 1.0, 0.5), (1.5, 1.0, 1.0), (0.5, 0.0, 1.0)])
def test_soft_particles_fade_into_the_scene(gpu, gap, soft, fade):
    """A particle ``gap`` metres (view depth) in front of a black wall facing the camera: its square
    is colour · alpha · clamp(gap / soft_distance, 0, 1) (soft_distance 0: not soft); the fade is
    the same at every pixel (the sprite keeps its centre's depth, the wall is parallel to the image)."""
    s = dark_scene()
    s.add(plane((20, 20)), Material(albedo=(0, 0, 0), specular=(0, 0, 0), power=1), position=(0.0, 0.0, -4.0),
          rotation_deg=(90, 0, 0))
    colour, alpha = np.array([0.75, 0.5, 0.25]), 0.8
    s.particles.append(Particles(positions=[(0.0, 0.0, -4.0 + gap)], color=colour, alpha=alpha, size=8.0,
                                 soft_distance=soft))
    img = particle_image(create_renderer("lightprepass", gpu), s)
    inside = img.max(-1) > 0
    assert inside.sum() == 64
    np.testing.assert_allclose(img[inside], np.broadcast_to(colour * alpha * fade, (64, 3)), rtol=2e-3)


def test_soft_distance_in_scene_files_and_errors():
    from prepass.assets.scenefile import parse_scene_text
    from prepass.errors import SceneFileError

    sf = parse_scene_text('[[particles]]\npositions = [[0, 0, -2]]\nsoft_distance = 0.5\n')
    assert sf.scene.particles[0].soft_distance == 0.5
    with pytest.raises(SceneFileError, match="soft_distance"):
        parse_scene_text('[[particles]]\npositions = [[0, 0, -2]]\nsoft_distance = -1\n')
    with pytest.raises(ParameterError, match="soft_distance"):
        Particles(positions=[(0, 0, 0)], soft_distance=float("nan"))


@pytest.mark.parametrize("blend", ["additive", "alpha"])
def test_consecutive_systems_share_a_draw_with_their_own_parameters(gpu, blend):
    """Systems drawn one after another with one blend mode and sprite are one draw, each particle
    reading its own system's attenuation, size limits, fade and soft distance: the image equals
    the one drawn a system at a time (forced here by a distinct white sprite per system), with 1
    draw instead of 4."""
    from prepass.geometry import box

    def scene(sprites):
        s = dark_scene()
        s.add(box((40, 40, 0.1)), Material(albedo=(0, 0, 0), specular=(0, 0, 0), emissive=(0.1, 0.1, 0.1)),
              position=(0, 0, -6.5))
        params = [dict(size=6.0, attenuation=(1, 0, 0)), dict(size=12.0, attenuation=(0, 0, 0.1), size_max=9.0),
                  dict(size=3.0, fade_threshold=5.0), dict(size=8.0, soft_distance=1.0)]
        for k, kw in enumerate(params):
            tex = Texture(np.full((1, 1, 4), 255, np.uint8), mipmaps=False, mag_filter="nearest",
                          min_filter="nearest") if sprites else None
            s.add_particles(positions=[(-1.5 + k, 0.3 * k - 0.4, -6.0 + 0.01 * k), (0.2 * k, -0.8, -5.0)],
                            color=(0.5 + 0.1 * k, 0.3, 0.9 - 0.2 * k), alpha=0.7, blend=blend, texture=tex, **kw)
        return s

    r = create_renderer("forward", gpu)
    merged = r.render(scene(False), (W, H), ("exposed",))
    apart = create_renderer("forward", gpu).render(scene(True), (W, H), ("exposed",))
    assert np.array_equal(merged["exposed"], apart["exposed"])
    assert (merged["exposed"].max(-1) > 0.3).sum() > 20  # the sprites are there
    assert apart.stats["draw_calls"] - merged.stats["draw_calls"] == 3


@pytest.mark.parametrize("z", [1e36, 1e38, 3.4e38])
def test_a_constant_size_particle_is_drawn_however_far(gpu, z):
    """Positions are accepted to float32's largest; a 10 px particle straight ahead 1e38 m away
    covers its 10 × 10 pixels (found in review: nothing — the corners' ndc·w overflowed in clipping)."""
    r = create_renderer("lightprepass", gpu)
    s = dark_scene()
    s.add_particles(positions=[[0, 0, -z]], size=10.0)
    assert int((particle_image(r, s).max(-1) > 0).sum()) == 100


def test_particle_numbers_of_any_real_type(gpu):
    """Fractions (numbers numpy keeps as objects) are numbers as Material takes them (found in
    review: size, alpha, color and attenuation refused them as 'must be numbers')."""
    from fractions import Fraction

    r = create_renderer("lightprepass", gpu)
    a, b = dark_scene(), dark_scene()
    a.add_particles(positions=[[0, 0, -5]], size=Fraction(6, 1), alpha=Fraction(1, 2),
                    color=(Fraction(1, 2), 1, 1), attenuation=(Fraction(1), 0, 0))
    b.add_particles(positions=[[0, 0, -5]], size=6.0, alpha=0.5, color=(0.5, 1, 1), attenuation=(1.0, 0, 0))
    assert np.array_equal(particle_image(r, a), particle_image(r, b))
    with pytest.raises(ParameterError, match="size"):
        dark_scene().add_particles(positions=[[0, 0, -5]], size="6")


def test_a_sprite_assigned_again_is_drawn_anew_and_its_old_copies_go(gpu):
    """A particle sprite's Texture assigned between frames: the next frame shows the new image, as a
    fresh renderer does, and the renderer keeps one bind group for it (found in review: a generic
    cache kept up to 128 old versions' GPU copies alive — +190 MiB with a 512² sprite)."""
    r = create_renderer("lightprepass", gpu)
    tex = Texture(np.full((4, 4, 4), 255, np.uint8), mipmaps=False)
    s = dark_scene()
    s.add_particles(positions=[[0, 0, -5]], size=8.0, texture=tex)
    for value in (64, 128, 32, 200):
        img = np.full((4, 4, 4), 255, np.uint8)
        img[..., 0] = value
        tex.image = img
        got = particle_image(r, s)
        assert np.array_equal(got, particle_image(create_renderer("lightprepass", gpu), s))
    assert len(r.data.textures._sprite_groups) == 1


def test_something_else_in_the_particles_list_is_named(gpu):
    """scene.particles is a public list: an entry that is not a Particles system is a ParameterError
    naming it (found in review: AttributeError 'dict' object has no attribute 'validate')."""
    scene = Scene()
    scene.particles.append({"positions": [(0, 0, 0)]})
    with pytest.raises(ParameterError, match=r"scene.particles\[0\] must be a Particles system"):
        create_renderer("lightprepass", gpu).render(scene, (16, 16))
    for bad in (None, 3, Particles(positions=[(0, 0, 0)])):
        scene.particles = bad
        with pytest.raises(ParameterError, match="scene.particles must be a list"):
            create_renderer("lightprepass", gpu).render(scene, (16, 16))


def _added_light(gpu, name, msaa, scene):
    r = create_renderer(name, gpu, msaa=msaa)
    _, raw = r.run_frame(scene, (W, H), ("particles.hdr", r.SOURCES["hdr"]))
    return (raw["particles.hdr"][..., :3].astype(np.float64) - raw[r.SOURCES["hdr"]][..., :3]).max(-1)


@pytest.mark.parametrize("soft", [0.0, 4.0])
def test_particles_over_a_sloped_floor_under_msaa_add_what_they_add_at_1x(gpu, soft):
    """Particles half a metre over a floor seen from 1 m up (its depth slopes across every pixel):
    inside their squares forward at MSAA 4 adds what 1× adds — hard ones exactly, soft ones (fading by
    the gap to the floor) within 3 % — and lightprepass at MSAA 4 (a single-sampled depth) exactly.
    Each sample is tested and faded against its own depth (found in a particles journey: sample 0
    alone, off the pixel's centre, had faded soft particles 12 % off here and 18 % over a floor)."""
    def scene():
        s = Scene(ambient=(0.5,) * 3, background=(0, 0, 0), ev100=0.0)
        s.camera = Camera(position=(0, 1.0, 0), target=(0, 0, -6), fov_deg=40)
        s.add(plane((40, 40)), Material(albedo=(0.5, 0.5, 0.5)), position=(0, 0, -10))
        xs, zs = np.meshgrid(np.linspace(-1.5, 1.5, 6), np.linspace(-3, -5, 6))
        s.add_particles(positions=np.c_[xs.ravel(), np.full(xs.size, 0.5), zs.ravel()], color=(1, 0.6, 0.2),
                        size=6.0, alpha=1.0, soft_distance=soft)
        return s

    ref = _added_light(gpu, "forward", 1, scene())
    lit = ref > 1e-4
    inner = lit.copy()  # pixels whose 3 × 3 neighbourhood is lit at 1×: inside the squares
    pad = np.pad(lit, 1)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= pad[1 + dy:1 + dy + H, 1 + dx:1 + dx + W]
    assert inner.sum() > 200
    got = _added_light(gpu, "forward", 4, scene())
    rel = np.abs(got - ref)[inner] / ref[inner]
    assert rel.max() <= (0.0 if soft == 0 else 0.03), rel.max()
    assert np.array_equal(_added_light(gpu, "lightprepass", 4, scene()), ref)


def test_a_particle_behind_an_edge_under_msaa_shows_through_the_samples_the_edge_leaves(gpu):
    """A screen-filling additive particle behind a box's edge, forward at MSAA 4: every pixel adds the
    particle's light times the share of its samples the box leaves uncovered — the same wherever the
    particle lies behind the box, with values between none and all along the edge; soft, it fades by
    each sample's own gap (found in review: the mean of the samples' depths, no surface's depth at an
    edge, had shown a particle just behind the box through every edge pixel, cut one far behind on
    all of them, and drawn a full-strength rim round soft particles)."""
    from prepass.geometry import box

    def scene(z, soft=0.0):
        s = Scene(ambient=(0.2,) * 3, background=(0, 0, 0), ev100=0.0)
        s.camera = Camera(position=(0, 0, 0), target=(0, 0, -1), fov_deg=40)
        s.add(box((1.0, 1.0, 1.0)), Material(albedo=(0.5, 0.5, 0.5)), position=(0.3, 0.2, -3.5),
              rotation_deg=(0, 0, 17))
        s.add_particles(positions=[(0.0, 0.0, z)], color=(1, 1, 1), size=400.0, alpha=1.0, soft_distance=soft)
        return s

    near, far = (_added_light(gpu, "forward", 4, scene(z)) for z in (-4.1, -12.0))
    assert np.array_equal(near, far)
    part = (near > 0.05) & (near < 0.95)  # edge pixels: some samples covered
    assert part.sum() > 20 and ((near == 0) | (near == 1) | part).all()
    # soft, 0.3 m in front of the box's face (soft distance 1 m): each pixel mixes the face's fade, 0.3,
    # and the open background's, 1, by the share of its samples each covers
    soft = _added_light(gpu, "forward", 4, scene(-2.7, soft=1.0))
    assert np.abs(soft - (0.3 * (1 - near) + near)).max() <= 1e-3
