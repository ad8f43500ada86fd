"""Masked materials (``Material(alpha_mode="mask")``, glTF alphaMode MASK): cut-out texels vanish in
every pass — what is behind shows through them, light passes through them, and they cast no
shadow. The oracle is geometric: the checker's cells are located on screen (and on the ground,
through the light) by numpy, and each pixel away from a cell edge must equal either the render
without the square (a hole) or the render with it opaque (a solid cell), as its cell says."""

from __future__ import annotations

import math

import warnings

import numpy as np
import pytest

from prepass.geometry import plane
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene
from prepass.scene.materials import Texture

from .test_shadows_raycast import grid_plane

SIZE = (160, 160)
CELLS = 4  # the alpha checker has CELLS × CELLS texels


def checker_texture(cells: int = CELLS) -> Texture:
    a = np.where(np.add.outer(np.arange(cells), np.arange(cells)) % 2 == 0, 255, 0).astype(np.uint8)
    img = np.zeros((cells, cells, 4), np.uint8)
    img[..., :3] = 230
    img[..., 3] = a
    return Texture(img, mag_filter="nearest", min_filter="nearest", mipmaps=False, name="alpha-checker")


def square_material(mode: str, **kw) -> Material:
    return Material(albedo=(0.9, 0.9, 0.9), specular=(0.2, 0.2, 0.2), power=16, base_color_texture=checker_texture(),
                    alpha_mode=mode, **kw)


def top_camera(height: float, half_width: float) -> Camera:
    """A camera at (0, height, 0) looking straight down (image up = −Z) whose view spans
    [−half_width, half_width] on the ground plane y = 0."""
    fov = 2.0 * math.degrees(math.atan(half_width / height))
    return Camera(position=(0.0, height, 0.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov_deg=fov)


def pixel_ground(cam_height: float, half_width: float, y: float) -> tuple[np.ndarray, np.ndarray]:
    """World (x, z) of every pixel centre's ray at height ``y`` for :func:`top_camera` (square frame)."""
    w, h = SIZE
    nx = (np.arange(w) + 0.5) / w * 2 - 1
    ny = 1 - (np.arange(h) + 0.5) / h * 2
    scale = half_width / cam_height * (cam_height - y)
    x = np.broadcast_to(nx[None, :] * scale, (h, w))
    z = np.broadcast_to(-ny[:, None] * scale, (h, w))
    return x, z


def cells(x: np.ndarray, z: np.ndarray, centre: tuple, margin: float):
    """The checker cell parity at points (x, z) of the square (half size 1 around ``centre``), and
    whether each point is inside it at least ``margin`` (in cells) from a cell edge. Parity does not
    depend on which way u and v run over the square (flipping one inverts every cell alike)."""
    u = (x - centre[0] + 1.0) / 2.0 * CELLS
    v = (z - centre[1] + 1.0) / 2.0 * CELLS
    inside = (u > 0) & (u < CELLS) & (v > 0) & (v < CELLS)
    fu, fv = u - np.floor(u), v - np.floor(v)
    clear = inside & (np.minimum(fu, 1 - fu) > margin) & (np.minimum(fv, 1 - fv) > margin)
    parity = (np.floor(u) + np.floor(v)).astype(np.int64) % 2
    return parity, inside, clear


def classify(got, hole, solid, expect_hole, where, tol):
    """Fraction of ``where`` pixels matching their expectation (either checker phase: the better)."""
    near_hole = np.abs(got - hole).max(-1) <= tol
    near_solid = np.abs(got - solid).max(-1) <= tol
    best = 0.0
    for phase in (0, 1):
        want_hole = expect_hole == phase
        ok = np.where(want_hole, near_hole & ~near_solid, near_solid & ~near_hole)[where]
        best = max(best, float(ok.mean()))
    return best


def coverage_scene(mode: str | None) -> Scene:
    s = Scene(ambient=(1.0, 1.0, 1.0), ev100=0.0)
    s.camera = top_camera(4.0, 1.6)
    s.add(plane((6, 6)), Material(albedo=(0.1, 0.3, 0.8)), position=(0.0, 0.0, 0.0))
    if mode is not None:
        s.add(plane((2, 2)), square_material(mode), position=(0.0, 1.0, 0.0))
    s.lights.add_points((0.8, 2.5, 0.6), (1.0, 0.9, 0.8), 6.0, 8.0)
    return s


@pytest.mark.parametrize("renderer,msaa", [("lightprepass", 1), ("lightprepass", 4), ("forward", 1),
                                           ("forward", 4), ("deferred", 1)])
def test_masked_texels_show_what_is_behind(gpu, renderer, msaa):
    """A masked square over a blue floor: every pixel of a cut-out cell equals the floor without the
    square, every pixel of a solid cell equals the square drawn opaque — in each renderer (their
    depth pre-passes, G-buffers, light passes and material passes all test the same texel)."""
    r = create_renderer(renderer, gpu, msaa=msaa)
    got = {m: r.render(coverage_scene(m), SIZE, ("hdr",))["hdr"] for m in ("mask", None, "opaque")}
    x, z = pixel_ground(4.0, 1.6, 1.0)
    parity, inside, clear = cells(x, z, (0.0, 0.0), margin=0.08)
    assert clear.mean() > 0.3
    assert np.abs(got[None] - got["opaque"]).max(-1)[clear].min() > 1e-3  # the two readings differ
    tol = 1e-5 * max(1.0, float(got["opaque"].max()))
    agree = classify(got["mask"], got[None], got["opaque"], parity, clear, tol)
    holes = (np.abs(got["mask"] - got[None]).max(-1) <= tol)[clear].mean()
    print(f"{renderer} msaa {msaa}: {agree:.2%} of {clear.sum()} cell pixels as expected, {holes:.0%} holes")
    assert agree == 1.0
    assert 0.35 < holes < 0.65
    # outside the square the mask changes nothing
    assert np.abs(got["mask"] - got[None])[~inside].max() <= tol


def test_alpha_cutoff_and_opacity(gpu):
    """The test is opacity × texture alpha ≥ alpha_cutoff: opacity 0.4 with cutoff 0.5 cuts every
    texel (the floor only); cutoff 0 keeps every texel, even the transparent ones (the opaque
    square's image)."""
    r = create_renderer("lightprepass", gpu)
    floor = r.render(coverage_scene(None), SIZE, ("hdr",))["hdr"]
    opaque = r.render(coverage_scene("opaque"), SIZE, ("hdr",))["hdr"]
    def masked(**kw):
        s = coverage_scene(None)
        s.add(plane((2, 2)), square_material("mask", **kw), position=(0.0, 1.0, 0.0))
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # (1e300 had warned of an overflow in the float32 cast)
            return r.render(s, SIZE, ("hdr",))["hdr"]

    # past float32 every texel is cut; under its smallest number the alpha-0 texels still are
    # (found in review: 1e-46 had become 0 and kept them)
    for kw, want in (({"opacity": 0.4}, floor), ({"alpha_cutoff": 0.0}, opaque), ({"alpha_cutoff": 1e300}, floor),
                     ({"alpha_cutoff": 1e-46}, masked(alpha_cutoff=1e-3))):
        img = masked(**kw)
        assert np.abs(img - want).max() <= 1e-5 * max(1.0, float(opaque.max())), kw
    assert np.abs(masked(alpha_cutoff=1e-46) - opaque).max() > 0.01  # (the case above is not trivial)


# shadows: the square at (−1.5, 1, 0), its shadow on the floor to its right
SQUARE = (-1.5, 0.0)
LIGHTS = {
    "directional": dict(direction=(2.0, -1.0, 0.0)),
    "spot": dict(position=(-3.5, 2.0, 0.0), direction=(1.0, -1.0, 0.0)),
    "cube": dict(position=(-3.5, 2.0, 0.0)),
    "paraboloid": dict(position=(-3.5, 2.0, 0.0)),
}


def shadow_scene(kind: str, mode: str | None) -> Scene:
    s = Scene(ambient=(0.02, 0.02, 0.02), ev100=0.0)
    s.camera = top_camera(8.0, 3.2)
    # dual-paraboloid maps bend straight edges: the paraboloid case tessellates the floor and square
    n = 16 if kind == "paraboloid" else 1
    s.add(grid_plane((8, 8), 4 * n), Material(albedo=(0.8, 0.8, 0.8), specular=(0.0, 0.0, 0.0), power=1))
    if mode is not None:
        square = grid_plane((2, 2), n)
        s.add(square, square_material(mode), position=(SQUARE[0], 1.0, SQUARE[1]))
        if mode == "mask":  # the same mesh, a second masked texture set that cuts every texel: it
            # must cast nothing, so each masked run needs its own set bound
            s.add(square, square_material("mask", alpha_cutoff=2.0), position=(SQUARE[0], 1.5, SQUARE[1] + 0.5))
    lit = LIGHTS[kind]
    if kind == "directional":
        s.lights.add_directional(lit["direction"], (1, 1, 1), 3.0, shadows=True)
    elif kind == "spot":
        s.lights.add_spots(lit["position"], lit["direction"], (1, 1, 1), 60.0, 12.0, 50.0, 70.0, shadows=True)
    else:
        s.lights.add_points(lit["position"], (1, 1, 1), 60.0, 12.0, shadows=True, shadow_kind=kind)
    return s


def shadow_source(kind: str, gx: np.ndarray, gz: np.ndarray):
    """Where the ray from floor point (gx, 0, gz) towards the light crosses the square's plane y = 1."""
    if kind == "directional":
        d = np.asarray(LIGHTS[kind]["direction"], np.float64)
        t = 1.0 / -d[1]  # back along the light's travel from y = 0 to y = 1
        return gx - d[0] * t, gz - d[2] * t
    p = np.asarray(LIGHTS[kind]["position"], np.float64)
    t = 1.0 / p[1]  # the fraction of the way from the floor point to the light
    return gx + (p[0] - gx) * t, gz + (p[2] - gz) * t


@pytest.mark.parametrize("kind", ["directional", "spot", "cube", "paraboloid"])
def test_masked_casters_let_light_through_their_holes(gpu, kind):
    """The masked square's shadow on the floor is its checker: floor pixels whose ray to the light
    passes a cut-out cell are lit as without the square, the others shadowed as by the opaque
    square (cascades, spot and cube maps: vs_depth_masked; dual paraboloids: the masked
    fs_paraboloid). Pixels within 0.3 of a cell of an edge (the filtered shadow's penumbra,
    wider where the light grazes the floor) are not judged."""
    r = create_renderer("lightprepass", gpu)
    got = {m: r.render(shadow_scene(kind, m), SIZE, ("hdr",))["hdr"] for m in ("mask", None, "opaque")}
    gx, gz = pixel_ground(8.0, 3.2, 0.0)
    qx, qz = shadow_source(kind, gx, gz)
    parity, _, clear = cells(qx, qz, SQUARE, margin=0.3)
    sx, sz = pixel_ground(8.0, 3.2, 1.0)
    _, seen_square, _ = cells(sx, sz, SQUARE, margin=0.0)
    judged = clear & ~seen_square  # floor pixels in the square's shadow region, not behind the square
    assert judged.sum() > 200
    shade = np.abs(got[None] - got["opaque"]).max(-1)
    assert shade[judged].min() > 0.02  # the opaque square shadows every judged pixel
    tol = 0.05 * shade[judged].min()
    agree = classify(got["mask"], got[None], got["opaque"], parity, judged, tol)
    print(f"{kind}: {agree:.2%} of {judged.sum()} floor pixels lit or shadowed as their cell says")
    assert agree > 0.99


def test_masked_holes_keep_the_velocity_of_what_is_behind(gpu):
    """Motion vectors: the masked square moves 0.2 m along +X over a static floor (static camera).
    Its solid cells have its velocity (f·0.2/3 px to the right: the square is 3 m from the camera),
    its holes the floor's — zero."""
    from prepass.scene.camera import PhysicalCamera

    top = top_camera(4.0, 1.6)
    cam = PhysicalCamera(position=(0.0, 4.0, 0.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0),
                         fov_deg=top.fov_deg, aperture=16, shutter=1 / 48, iso=100)
    cam.dof = False
    s = Scene(ambient=(3000.0, 3000.0, 3000.0), background=(0, 0, 0))
    s.camera = cam
    s.add(plane((6, 6)), Material(albedo=(0.1, 0.3, 0.8)))
    square = s.add(plane((2, 2)), square_material("mask"), position=(0.0, 1.0, 0.0))
    r = create_renderer("lightprepass", gpu)
    r.render(s, SIZE)
    s.move([square], translations=[(0.2, 1.0, 0.0)])
    _, raw = r.run_frame(s, SIZE, ("motion.velocity",))
    vel = raw["motion.velocity"].astype(np.float64)
    x, z = pixel_ground(4.0, 1.6, 1.0)
    parity, _, clear = cells(x, z, (0.2, 0.0), margin=0.08)
    f_px = (SIZE[1] / 2) / math.tan(math.radians(top.fov_deg / 2))
    speed = f_px * 0.2 / 3.0
    moving = np.abs(vel[..., 0] - speed) < 0.02 * speed
    still = ~vel[..., :2].any(-1)
    assert (moving | still)[clear].all()
    for phase in (0, 1):  # the holes are the cells of one parity
        if (still[clear] == (parity[clear] == phase)).all():
            break
    else:
        raise AssertionError("the still pixels are not the checker's holes")
    assert 0.35 < still[clear].mean() < 0.65


@pytest.mark.parametrize("kw,match", [
    ({"alpha_mode": "glass"}, "alpha_mode must be one of opaque, mask, blend, got 'glass'"),
    ({"alpha_cutoff": -0.1}, "alpha_cutoff must be a number ≥ 0"),
    ({"alpha_cutoff": "half"}, "alpha_cutoff must be a number ≥ 0"),
    ({"opacity": 1.5}, r"opacity must be a number in \[0, 1\], got 1.5"),
    ({"opacity": float("nan")}, "opacity must be a number in"),
])
def test_bad_alpha_parameters_name_the_field(kw, match):
    from prepass.errors import ParameterError

    with pytest.raises(ParameterError, match=match):
        Material(**kw)


def test_masked_materials_get_a_draw_state_of_their_own():
    """An alpha test needs its own texture set (the masked pipelines, the cutoff in its uniform); an
    opaque material's cutoff and opacity do not split texture sets."""
    tex = checker_texture()
    a, b = Material(base_color_texture=tex), Material(base_color_texture=tex, opacity=0.3, alpha_cutoff=0.9)
    assert a.texture_key() == b.texture_key() and not a.masked
    m = Material(alpha_mode="mask")
    assert m.masked and m.own_draw_state and not m.textured
    assert Material(base_color_texture=tex, alpha_mode="mask").texture_key() != a.texture_key()
    assert (Material(alpha_mode="mask", alpha_cutoff=0.2).texture_key()
            != Material(alpha_mode="mask", alpha_cutoff=0.3).texture_key())


def test_changing_a_masked_material_redraws_cached_shadow_maps(gpu):
    """Cached shadow maps (the csm and atlas caches) depend on the alpha tests too: raising a masked
    material's cutoff above 1 after a frame removes the square and its shadow, exactly as a fresh
    renderer draws the changed scene."""
    for kind in ("directional", "cube"):
        s = shadow_scene(kind, "mask")
        r = create_renderer("lightprepass", gpu)
        r.render(s, SIZE)
        for m in s.texture_sets[1:]:
            m.alpha_cutoff = 2.0
        cached = r.render(s, SIZE, ("hdr",))["hdr"]
        fresh = create_renderer("lightprepass", gpu).render(s, SIZE, ("hdr",))["hdr"]
        assert np.abs(cached - fresh).max() == 0, kind
