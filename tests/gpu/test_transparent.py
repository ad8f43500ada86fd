"""Blended materials (``Material(alpha_mode="blend")``, glTF alphaMode BLEND; passes/transparent.py):
out of every opaque pass, drawn forward-lit over the finished opaque image, back to front. The
oracle is the "over" operator on renders of the same scene: with the pane, each pixel it covers is
α · (the pane drawn opaque) + (1 − α) · (the scene without it)."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.geometry import plane
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene

SIZE = (96, 72)
FLOOR = Material(albedo=(0.6, 0.6, 0.6), specular=(0.0, 0.0, 0.0), power=1)


def pane(mode: str, colour=(0.2, 0.5, 0.9), opacity=0.4) -> Material:
    return Material(albedo=colour, specular=(0.0, 0.0, 0.0), power=1, alpha_mode=mode, opacity=opacity)


def scene(panes=(), shadows=False) -> Scene:
    """A floor seen from above at an angle, lit by a point light and a (shadowed) directional one;
    ``panes``: (material, height, x offset) squares 1.6 m wide over it."""
    s = Scene(ambient=(0.2, 0.2, 0.2), ev100=0.0)
    s.camera = Camera(position=(0.0, 4.0, 2.0), target=(0.0, 0.0, 0.0), fov_deg=45)
    s.add(plane((8, 8)), FLOOR)
    for material, height, dx in panes:
        s.add(plane((1.6, 1.6)), material, position=(dx, height, 0.0))
    s.lights.add_points([(1.0, 2.0, 1.0)], (1.0, 0.9, 0.8), 8.0, 8.0)
    s.lights.add_directional((0.3, -1.0, -0.2), (1, 1, 1), 2.0, shadows=shadows)
    return s


def exposed(renderer, s, target=None) -> np.ndarray:
    """The image the PostFX chain starts from (pre-exposed HDR after transparent objects)."""
    res = renderer.render(s, SIZE, ("exposed",))
    return res["exposed"].astype(np.float64)


@pytest.mark.parametrize("renderer,msaa,case", [
    ("lightprepass", 1, "plain"), ("lightprepass", 4, "plain"), ("forward", 1, "plain"), ("forward", 4, "plain"),
    ("deferred", 1, "plain"), ("lightprepass", 1, "occlusion culling"), ("deferred", 1, "occlusion culling"),
    ("lightprepass", 1, "shadowed light"), ("deferred", 1, "shadowed light"), ("lightprepass", 1, "texture alpha")])
def test_a_blended_pane_composites_over_the_scene(gpu, renderer, msaa, case):
    """α · opaque pane + (1 − α) · the scene without it, on every pixel the pane covers (α = 0.4;
    the opaque pane from the forward renderer: its lighting is the transparent pass's); elsewhere the
    image is the scene's, unchanged. Also with occlusion culling on (the pass draws through the
    identity slot table, not the culler's lists), with the directional light shadowed (the pane is
    lit with its shadow lookup in every renderer), and with α from opacity 0.8 × a texture's alpha
    of 128/255."""
    r = create_renderer(renderer, gpu, msaa=msaa)
    if case == "occlusion culling":
        r.update("geometry" if renderer == "lightprepass" else "gbuffer", occlusion=True)
    shadows = case == "shadowed light"
    mat, alpha = pane("blend"), 0.4
    if case == "texture alpha":
        from prepass.scene.materials import Texture

        img = np.full((2, 2, 4), 255, np.uint8)
        img[..., 3] = 128
        mat = Material(albedo=(0.2, 0.5, 0.9), specular=(0.0, 0.0, 0.0), power=1, alpha_mode="blend", opacity=0.8,
                       base_color_texture=Texture(img, mipmaps=False))
        alpha = 0.8 * 128 / 255
    without = exposed(r, scene(shadows=shadows))
    for _ in range(2):  # the second frame: the occlusion culler's lists from the first
        with_pane = exposed(r, scene([(mat, 0.8, 0.0)], shadows=shadows))
    f = create_renderer("forward", gpu)
    opaque = exposed(f, scene([(pane("opaque"), 0.8, 0.0)], shadows=shadows))
    ref_without = exposed(f, scene(shadows=shadows))
    # the pane's pixels (from unshadowed renders: with shadows the opaque pane's shadow differs too)
    covered = np.abs(exposed(f, scene([(pane("opaque"), 0.8, 0.0)])) - exposed(f, scene())).max(-1) > 1e-3
    inner = _erode(_erode(covered)) if shadows else _erode(covered)  # shadowed: clear of the self-shadowed rim
    assert 0.1 < inner.mean() < 0.6
    want = alpha * opaque + (1 - alpha) * without
    err = np.abs(with_pane - want)[inner].max() / want[inner].max()
    print(f"{renderer} msaa {msaa} {case}: over-composite error {err:.2e} (relative to the brightest)")
    assert err < 4e-3  # fp16 targets; lightprepass's and deferred's opaque floor within 1/255 of forward's
    # (multisampled: the pane's antialiased edge reaches the diagonal neighbours of its corners too)
    outside = ~covered & ~(_dilate(_dilate(covered)) if msaa > 1 else _dilate(covered))
    assert np.abs(with_pane - without)[outside].max() <= 1e-6 * without.max()  # no shadow of its own
    del ref_without


@pytest.mark.parametrize("renderer", ["lightprepass", "forward"])
def test_msaa_antialiases_the_blended_edges(gpu, renderer):
    """With 4 samples the pane is drawn multisampled against the renderer's multisampled depth:
    inside it the image is the single-sampled one; along its edges pixels are partly covered —
    between the pane's value and the floor's — where the single-sampled image has only the two."""
    img = {}
    for msaa in (1, 4):
        r = create_renderer(renderer, gpu, msaa=msaa)
        assert r.frame.pass_named("transparent").options.msaa == msaa
        img[msaa] = (exposed(r, scene()), exposed(r, scene([(pane("blend", opacity=0.9), 0.8, 0.0)])))
    (floor1, pane1), (floor4, pane4) = img[1], img[4]
    assert np.abs(floor4 - floor1).max() <= 1e-6 * floor1.max()  # no blended object: the floor alike
    covered = np.abs(pane1 - floor1).max(-1) > 1e-3  # the single-sampled pane
    inner = _erode(_erode(covered))
    assert inner.sum() > 300 and np.abs(pane4 - pane1)[inner].max() <= 1e-6 * pane1.max(), "inside: 1×"
    contrast = np.median(np.abs(pane1 - floor1).max(-1)[inner])
    band = _dilate(covered) & ~_erode(covered)
    toward_pane = np.abs(pane4 - floor4).max(-1)
    from_1x = np.abs(pane4 - pane1).max(-1)
    # partial: moved part of the way, on 1×-covered edge pixels (toward the floor) and on the
    # pixels just outside (toward the pane)
    partial = band & (toward_pane > 0.15 * contrast) & (from_1x > 0.15 * contrast)
    assert partial.sum() >= 20, partial.sum()
    assert not (band & (toward_pane > 0.15 * contrast) & (np.abs(pane1 - floor1).max(-1) < 1e-3)
                & (from_1x < 0.15 * contrast)).any()  # (a consistency check of the two masks)


def _erode(m):
    out = m.copy()
    out[1:] &= m[:-1]
    out[:-1] &= m[1:]
    out[:, 1:] &= m[:, :-1]
    out[:, :-1] &= m[:, 1:]
    return out


def _dilate(m):
    return ~_erode(~m)


def test_panes_composite_back_to_front_whatever_their_order(gpu):
    """Two overlapping panes at different heights (the near one partly over the far one): the image
    is the same whichever is added first — the pass sorts them back to front — and their overlap is
    α·near + (1 − α)·(α·far + (1 − α)·floor)."""
    r = create_renderer("lightprepass", gpu)
    near = (pane("blend", (0.9, 0.2, 0.1), 0.5), 1.2, 0.5)
    far = (pane("blend", (0.1, 0.3, 0.9), 0.5), 0.6, -0.3)
    a = exposed(r, scene([near, far]))
    b = exposed(r, scene([far, near]))
    assert np.array_equal(a, b)
    f = create_renderer("forward", gpu)
    floor = exposed(f, scene())
    near_op = exposed(f, scene([((pane("opaque", (0.9, 0.2, 0.1))), 1.2, 0.5)]))
    far_op = exposed(f, scene([((pane("opaque", (0.1, 0.3, 0.9))), 0.6, -0.3)]))
    both = _erode(_erode((np.abs(near_op - floor).max(-1) > 1e-3) & (np.abs(far_op - floor).max(-1) > 1e-3)))
    assert both.sum() > 30
    want = 0.5 * near_op + 0.5 * (0.5 * far_op + 0.5 * floor)
    assert np.abs(a - want)[both].max() < 4e-3 * want[both].max()


def test_blended_objects_leave_the_opaque_passes(gpu):
    """A blended pane writes no depth (the renderer's depth equals the scene's without it), casts no
    shadow (the floor beside it, in the opaque pane's shadow, is as without the pane) and hides
    behind opaque objects."""
    r = create_renderer("lightprepass", gpu)
    s_without, s_with = scene(shadows=True), scene([(pane("blend"), 0.8, 0.0)], shadows=True)
    d0 = r.render(s_without, SIZE, ("depth",))["depth"]
    d1 = r.render(s_with, SIZE, ("depth",))["depth"]
    assert np.array_equal(d0, d1)
    without, with_pane = exposed(r, s_without), exposed(r, s_with)
    opaque = exposed(r, scene([(pane("opaque"), 0.8, 0.0)], shadows=True))
    seen = np.abs(opaque - without).max(-1) > 1e-3  # the opaque pane and its shadow
    pane_px = _dilate(np.abs(with_pane - without).max(-1) > 1e-6)  # where the blended pane shows
    shadow_only = seen & ~pane_px
    assert shadow_only.sum() > 50  # the opaque pane's shadow, off the pane
    assert np.abs(with_pane - without)[shadow_only].max() == 0
    # under an opaque lid above it, the pane is hidden: the image is the lid's
    lid = (Material(albedo=(0.3, 0.3, 0.3)), 2.0, 0.0)
    lid_only = exposed(r, scene([lid]))
    lid_over_pane = exposed(r, scene([lid, (pane("blend"), 0.8, 0.0)]))
    lid_px = np.abs(lid_only - without).max(-1) > 1e-3
    assert np.abs(lid_over_pane - lid_only)[_erode(lid_px)].max() == 0


def test_no_blended_objects_no_pass(gpu):
    r = create_renderer("lightprepass", gpu)
    s = scene([(pane("mask"), 0.8, 0.0)])
    a = r.render(s, SIZE, ("color",))
    assert not r.frame.pass_named("transparent").active and "transparent.hdr" not in r.frame.targets
    r.update("transparent", enabled=False)
    assert np.array_equal(a["color"], r.render(s, SIZE, ("color",))["color"])


def test_a_moving_blended_object_keeps_the_cached_shadow_maps(gpu):
    """Blended objects cast no shadow, so moving one redraws no cached shadow map (an opaque one
    moving there redraws the cascades and the spot tile it touches)."""
    def run(mode):
        s = scene([(pane(mode), 0.8, 0.0)], shadows=True)
        s.lights.add_spots((0.0, 3.0, 0.0), (0.0, -1.0, 0.0), (1, 1, 1), 20.0, 6.0, 20.0, 35.0, shadows=True)
        r = create_renderer("lightprepass", gpu)
        r.render(s, SIZE)
        r.render(s, SIZE)
        s.move([1], translations=[(0.3, 0.8, 0.0)])
        st = r.render(s, SIZE).stats["shadows"]
        return st["cascade_updates"] + st["tile_updates"]

    assert run("blend") == 0
    assert run("opaque") > 0


@pytest.mark.parametrize("renderer", ["lightprepass", "forward"])
def test_msaa_switches_back_and_forth_with_blended_objects(gpu, renderer):
    """set_msaa 1 → 4 → 1 → 4 on one renderer that has drawn blended objects: each frame equals a
    fresh renderer's at that sample count; the transparent pass's own option, or the opaque pass's,
    changed alone leaves it single-sampled (no multisampled target is declared for nothing)."""
    s = scene([(pane("blend", opacity=0.6), 0.8, 0.0)])
    fresh = {m: exposed(create_renderer(renderer, gpu, msaa=m), s) for m in (1, 4)}
    r = create_renderer(renderer, gpu)
    for m in (1, 4, 1, 4):
        r.set_msaa(m)
        assert np.array_equal(exposed(r, s), fresh[m]), m
        assert ("transparent.hdr_msaa" in r.frame.targets) == (m == 4)
    opaque = "material" if renderer == "lightprepass" else "forward_depth"
    r.update(opaque, msaa=1)  # the transparent pass at 4, the renderer's depth at 1
    if renderer == "forward":
        r.update("forward", msaa=1)
    assert np.array_equal(exposed(r, s), fresh[1]) and "transparent.hdr_msaa" not in r.frame.targets
    r2 = create_renderer(renderer, gpu)
    r2.update("transparent", msaa=4)  # alone: nothing to test per sample against
    assert np.array_equal(exposed(r2, s), fresh[1]) and "transparent.hdr_msaa" not in r2.frame.targets
    d = create_renderer("deferred", gpu)
    d.update("transparent", msaa=4)
    assert "transparent.hdr_msaa" not in (exposed(d, s) is not None and d.frame.targets)


@pytest.mark.parametrize("renderer", ["lightprepass", "forward"])
@pytest.mark.parametrize("msaa", [1, 4])
def test_a_fully_opaque_blended_pane_equals_the_opaque_pane_under_msaa_too(gpu, renderer, msaa):
    """A blue pane of opacity 1 drawn blended over a red floor, an opaque green square in front of
    it: the image equals the same pane drawn opaque, pixel for pixel — with MSAA too, where the
    opaque image is blitted sample by sample, so no red from behind the pane shows through the
    antialiased edges of the square in front of it."""

    def lit(colour, mode="opaque"):
        return Material(albedo=colour, specular=(0, 0, 0), power=1, alpha_mode=mode, opacity=1.0)

    def square_scene(mode):
        s = Scene(ambient=(0.5, 0.5, 0.5), ev100=0.0)
        s.camera = Camera(position=(0.0, 4.0, 2.0), target=(0.0, 0.0, 0.0), fov_deg=45)
        s.add(plane((8, 8)), lit((1, 0, 0)))
        s.add(plane((2.4, 2.4)), lit((0, 0, 1), mode), position=(0, 0.6, 0))
        s.add(plane((1.0, 1.0)), lit((0, 1, 0)), position=(0.3, 1.2, 0.2))
        return s

    r = create_renderer(renderer, gpu, msaa=msaa)
    blended = exposed(r, square_scene("blend"))
    assert r.frame.pass_named("transparent").active
    if msaa > 1:
        assert r.frame.pass_named("transparent").samples_source.endswith("hdr_msaa")
    opaque = exposed(create_renderer(renderer, gpu, msaa=msaa), square_scene("opaque"))
    assert np.abs(blended - opaque).max() <= 1e-6 * opaque.max()


@pytest.mark.parametrize("renderer, pass_name", [("lightprepass", "material"), ("forward", "forward"),
                                                 ("forward", "forward_depth")])
def test_a_linked_msaa_update_draws_the_blended_objects_multisampled_too(gpu, renderer, pass_name):
    """update(lit pass, msaa=4) is the renderer's sample count, for the transparent pass as well: the
    frame equals a renderer made with MSAA 4 (found in review: blended edges 94/255 off, transparent
    left at 1), and back down equals MSAA 1."""
    s = scene([(pane("blend", opacity=0.9), 0.8, 0.0)])
    r = create_renderer(renderer, gpu)
    r.update(pass_name, msaa=4)
    assert r.msaa == 4 and r.frame.pass_named("transparent").options.msaa == 4
    assert np.array_equal(exposed(r, s), exposed(create_renderer(renderer, gpu, msaa=4), s))
    r.update(pass_name, msaa=1)
    assert r.frame.pass_named("transparent").options.msaa == 1
    assert np.array_equal(exposed(r, s), exposed(create_renderer(renderer, gpu), s))


def test_texture_set_groups_of_many_opacities_stay_bounded(gpu, monkeypatch):
    """A bind group and a uniform buffer per distinct opacity (an untextured set has no Texture
    whose finalizer drops it) had grown without end: a fade, or a new scene per frame (found in
    review). The renderer keeps the least recently used ones up to a bound; one evicted and made
    again draws as before."""
    from prepass.geometry import box, plane
    from prepass.renderers import create_renderer, textures
    from prepass.scene import Camera, Material, Scene

    monkeypatch.setattr(textures, "TEXSET_GROUPS_KEPT", 6)

    def scene(opacity):
        s = Scene(ambient=(0.2, 0.2, 0.2))
        s.camera = Camera(position=(0, 1, 4), target=(0, 0.5, 0))
        s.add(plane((6, 6)), Material(albedo=(0.6, 0.6, 0.6)))
        s.add(box((1, 1, 0.05)), Material(albedo=(0.9, 0.2, 0.2), alpha_mode="blend", opacity=opacity),
              position=(0, 0.6, 0))
        s.lights.add_directional((0, -1, -0.3), intensity=2.0)
        return s

    r = create_renderer("lightprepass", gpu)
    first = r.render(scene(0.05), (24, 16))["color"].copy()
    for i in range(20):
        r.render(scene(0.1 + 0.04 * i), (24, 16))
        assert len(r.data.textures._texset_groups) <= 6
    assert np.array_equal(r.render(scene(0.05), (24, 16))["color"], first)
