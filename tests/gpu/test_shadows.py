"""Shadows against a numpy ray-cast, cascade stability and selection, renderer equality with shadows
(DESIGN §5, §8).

Classification: a pixel's GPU lit fraction is the light buffer with shadows over the light buffer
without (one light, no ambient); shadowed where < ½. The oracle ray-casts the same analytic scene
(tests/gpu/test_shadows_raycast.py). Compared: covered pixels whose depth matches the oracle's,
facing the light (N·L > 0.15), receiving a non-negligible share of the light, inside the cascades
(CSM), and farther than two shadow texels (of the map actually read, at that point) from a shadow
edge.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from test_shadows_raycast import PRIMS, Prim, blocked, build_scene, camera_hits, edge_distance_ok  # noqa: E402

from prepass.passes.shadows import select_cascade_np  # noqa: E402
from prepass.renderers import create_renderer  # noqa: E402

SIZE = (256, 192)
DIRECTION = (0.35, -1.0, 0.55)
SPOT = dict(position=(-1.0, 4.5, -2.5), direction=(0.2, -1.0, 0.6), intensity=150.0, range=14.0,
            inner_angle_deg=35.0, outer_angle_deg=50.0)
POINT = dict(position=(-0.2, 2.6, -0.9), intensity=30.0, range=12.0)
#: map resolutions of the tests (small, so a texel is visible at this image size)
CSM_OPTIONS = dict(resolution=1024, cascades=3, max_distance=20.0)
ATLAS_OPTIONS = dict(atlas_size=2048)


def add_light(scene, case: str):
    if case == "csm":
        scene.lights.add_directional(DIRECTION, intensity=5.0, shadows=True)
        return ("directional", np.asarray(DIRECTION, np.float64))
    if case == "spot":
        scene.lights.add_spots(**SPOT, shadows=True)
        return ("point", np.asarray(SPOT["position"], np.float64))
    scene.lights.add_points(POINT["position"], intensity=POINT["intensity"], range=POINT["range"], shadows=True,
                            shadow_kind=case)
    return ("point", np.asarray(POINT["position"], np.float64))


def make_renderer(gpu, name="lightprepass"):
    r = create_renderer(name, gpu)
    r.update("csm", **CSM_OPTIONS)
    r.update("shadow_atlas", **ATLAS_OPTIONS)
    return r


def texel_sizes(renderer, case, points, view):
    """The world size of one texel of the map the shader reads at each point (NaN: no map)."""
    res = renderer.data.shadow_resources()
    if case == "csm":
        fits = res.cascade_fits
        spheres = np.array([[*(view[:3, :3] @ f.sphere_world + view[:3, 3]), f.select_radius ** 2] for f in fits])
        pv = points @ view[:3, :3].T + view[:3, 3]
        idx = select_cascade_np(pv, spheres)
        texel = np.array([f.texel for f in fits])[np.maximum(idx, 0)]
        return np.where(idx >= 0, texel, np.nan)
    kind = "spot" if case == "spot" else "point"
    st = res.atlas_cache.lights[kind]
    size, tan = float(st.size[0]), float(st.tan[0])
    pos = np.asarray(SPOT["position"] if case == "spot" else POINT["position"])
    v = points - pos
    if case == "spot":
        d = np.asarray(SPOT["direction"], np.float64)
        return 2 * tan * (v @ (d / np.linalg.norm(d))) / size
    if case == "cube":
        return 2 * tan * np.abs(v).max(axis=1) / size
    dist = np.linalg.norm(v, axis=1)
    cos = np.abs(v[:, 1]) / np.maximum(dist, 1e-9)
    return dist * (1 + cos) * 2 * tan / size


def classification(gpu, case, tessellation=1, renderer=None, prims=PRIMS):
    """(agreement on the compared pixels, number compared, number of shadowed ones among them, details)."""
    scene = build_scene(prims, tessellation=tessellation)
    light = add_light(scene, case)
    r = renderer or make_renderer(gpu)
    on = r.render(scene, SIZE, ("lightbuffer", "depth"))
    r.update("lights", shadow_maps=False)
    try:
        off = r.render(scene, SIZE, ("lightbuffer",))
    finally:
        r.update("lights", shadow_maps=True)
    lon = on["lightbuffer"][..., :3].sum(-1)
    loff = off["lightbuffer"][..., :3].sum(-1)
    p, n, which, depth = camera_hits(prims, scene.camera, SIZE)
    to_light = (-light[1] / np.linalg.norm(light[1]))[None, None] if light[0] == "directional" else light[1] - p
    to_light = to_light / np.linalg.norm(to_light, axis=-1, keepdims=True)
    n_dot_l = (n * to_light).sum(-1)
    gdepth = on["depth"]
    cand = ((which >= 0) & (gdepth > 0) & (np.abs(gdepth - depth) <= 1e-3 * np.maximum(depth, 1e-9))
            & (n_dot_l > 0.15) & (loff > 0.02 * np.percentile(loff[loff > 0], 99)))
    ys, xs = np.nonzero(cand)
    pts, ex = p[ys, xs], which[ys, xs]
    texel = texel_sizes(r, case, pts, scene.camera.view_matrix())
    keep = np.isfinite(texel)
    pts, ex, texel, ys, xs = pts[keep], ex[keep], texel[keep], ys[keep], xs[keep]
    ref = blocked(prims, pts, light, ex)
    far = edge_distance_ok(prims, pts, ex, light, texel, ref)
    gpu_shadowed = (lon / np.maximum(loff, 1e-30))[ys, xs] < 0.5
    agree = gpu_shadowed[far] == ref[far]
    shadowed = far & ref
    return float(agree.mean()), int(far.sum()), int(ref[far].sum()), dict(
        candidates=len(pts), near_edge=int((~far).sum()), all_agree=float((gpu_shadowed == ref).mean()),
        shadowed_agree=float(gpu_shadowed[shadowed].mean()) if shadowed.any() else 1.0,
        points=pts, receiver=ex, texel=texel, gpu=gpu_shadowed, ref=ref, far=far)


@pytest.mark.parametrize("case", ["csm", "spot", "cube", "paraboloid"])
def test_shadows_agree_with_a_ray_cast(gpu, case):
    # dual-paraboloid maps bend straight edges: the boxes are tessellated 8 × 8 per face for them
    agree, n, n_shadowed, info = classification(gpu, case, tessellation=8 if case == "paraboloid" else 1)
    print(f"{case}: {agree:.4%} of {n} pixels agree ({n_shadowed} shadowed); near edges {info['near_edge']}, "
          f"all candidates {info['all_agree']:.3%}")
    assert n > 0.25 * SIZE[0] * SIZE[1] and n_shadowed > 0.03 * n
    assert agree >= 0.99


#: two fins 2 cm thick standing on the floor (their shadows fall towards the camera)
FINS = (
    PRIMS[0],
    Prim("box", (-0.8, 0.6, -0.6), (1.6, 1.2, 0.02), (0.6, 0.6, 0.2)),
    Prim("box", (1.0, 0.5, 0.2), (0.02, 1.0, 1.4), (0.8, 0.3, 0.2)),
)


@pytest.mark.parametrize("case", ["csm", "spot", "cube", "paraboloid"])
def test_thin_casters_shadow_up_to_their_contact(gpu, case):
    """Casters thinner than the bias's reach still cast whole shadows, which reach to their contact
    with the floor but for a band the biases light: on the floor, every shadowed point farther than
    3 texels (of the map read there) from a fin's footprint is shadowed (CSM's band measured 1.3–2.3 cm
    at 0.9 cm texels: depth 1 + slope 1.5·tan θ + normal 1 texel; the others' none)."""
    agree, n, n_shadowed, info = classification(gpu, case, tessellation=8 if case == "paraboloid" else 1, prims=FINS)
    assert agree >= 0.99 and n_shadowed > 400, (agree, n_shadowed)
    p = info["points"]
    gap = np.full(len(p), np.inf)
    for fin in FINS[1:]:
        c, half = np.asarray(fin.centre), np.asarray(fin.size) / 2
        d = np.maximum(np.abs(p[:, [0, 2]] - c[[0, 2]]) - half[[0, 2]], 0.0)
        gap = np.minimum(gap, np.hypot(d[:, 0], d[:, 1]))
    floor_shadow = (info["receiver"] == 0) & info["ref"] & info["far"]
    beyond = floor_shadow & (gap > 3 * info["texel"])
    band = floor_shadow & ~info["gpu"]
    print(f"{case}: {floor_shadow.sum()} shadowed floor points, {band.sum()} lit, "
          f"the farthest {gap[band].max() / info['texel'][band].max() if band.any() else 0:.2f} texels from a fin")
    assert beyond.sum() > 300
    assert info["gpu"][beyond].mean() >= 0.99


# -- cascades: stability and selection ----------------------------------------------------------------
def _fits(renderer, scene, size=SIZE):
    renderer.render(scene, size, ("color",))
    res = renderer.data.shadow_resources()
    return list(res.cascade_fits), res.read_cascades()


def _grid_origin(fit):
    """Light-frame x, y of the map corner at NDC (−1, +1), in texels (texel row 0, column 0)."""
    inv = np.linalg.inv(fit.matrix)
    corner = inv @ np.array([-1.0, 1.0, 0.5, 1.0])
    return (fit.rotation @ (corner[:3] / corner[3]))[:2] / fit.texel


def test_cascades_are_stable_under_camera_motion_and_rotation(gpu):
    """Sub-texel camera moves and camera rotations leave every cascade's texel grid where it was:
    the radius, texel size, light frame and depth range are identical, the grid origin moves by
    whole texels only, and the maps are the same texels shifted by that whole number."""
    from prepass.scene import Camera

    r = make_renderer(gpu)
    scene = build_scene()
    add_light(scene, "csm")
    base, maps0 = _fits(r, scene)
    texel0 = min(f.texel for f in base)
    cam = scene.camera
    moves = {
        "sub-texel": Camera(position=cam.position + np.array([0.37, -0.21, 0.13]) * texel0,
                            target=cam.target + np.array([0.37, -0.21, 0.13]) * texel0, fov_deg=cam.fov_deg),
        "several texels": Camera(position=cam.position + np.array([0.9, 0.0, -0.6]),
                                 target=cam.target + np.array([0.9, 0.0, -0.6]), fov_deg=cam.fov_deg),
        "rotated": Camera(position=cam.position, target=cam.target + np.array([1.2, -0.3, 0.4]), fov_deg=cam.fov_deg),
    }
    for what, camera in moves.items():
        scene.camera = camera
        fits, maps = _fits(r, scene)
        for a, b in zip(base, fits):
            assert (a.radius, a.half_width, a.texel, a.z_range) == (b.radius, b.half_width, b.texel, b.z_range), what
            assert np.array_equal(a.rotation, b.rotation)
            ga, gb = _grid_origin(a), _grid_origin(b)
            shift = gb - ga
            assert np.allclose(shift, np.round(shift), atol=1e-4), (what, shift)
            assert np.array_equal(np.round(shift), b.grid - a.grid)
            if what == "sub-texel":
                assert np.array_equal(a.matrix, b.matrix) or np.abs(b.grid - a.grid).max() == 1
            # the maps: texel (row, col) of b is texel (row − dy, col + dx)… of a, shifted by whole texels
            dx, dy = (int(v) for v in (b.grid - a.grid))
            res = maps.shape[1]
            m0, m1 = maps0[a.layer], maps[b.layer]
            # light-frame +x is +column, +y is −row
            ra = slice(max(0, -dy), res + min(0, -dy)), slice(max(0, dx), res + min(0, dx))
            rb = slice(max(0, dy), res + min(0, dy)), slice(max(0, -dx), res + min(0, -dx))
            pa, pb = m0[ra], m1[rb]
            assert pa.shape == pb.shape and pa.size > 0.25 * res * res, (what, dx, dy)
            same = np.abs(pa - pb) <= 1e-6
            print(f"{what} cascade {a.cascade}: shift ({dx}, {dy}) texels, {same.mean():.5%} of "
                  f"{pa.size} overlapping texels equal")
            assert same.mean() >= 0.999, (what, a.cascade, same.mean())
    scene.camera = cam


def test_cascade_selection_matches_numpy(gpu):
    """The shader's selection (the `cascades` debug view: the same function the lookups use) equals
    a numpy evaluation of the sphere tests on the positions rebuilt from the depth buffer."""
    from prepass.passes.shadows.debug import render_cascades

    from prepass.scene import Camera

    r = make_renderer(gpu)
    r.update("csm", cascades=4, max_distance=4.0, cascade_lambda=0.8)
    # a low camera: the floor runs from 1 m in front of it to beyond the shadow distance
    scene = build_scene(camera=Camera(position=(0.3, 0.9, 4.5), target=(0.0, -0.3, 0.0), fov_deg=60))
    add_light(scene, "csm")
    out = render_cascades(r, scene, SIZE)
    depth = r.render(scene, SIZE, ("depth",))["depth"]
    view = scene.camera.view_matrix()
    proj = scene.camera.projection_matrix(SIZE[0] / SIZE[1])
    w, h = SIZE
    x, y = np.meshgrid((np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h)
    ndc = np.stack([x * 2 - 1, 1 - y * 2, np.maximum(depth, 1e-9), np.ones_like(x)], -1) @ np.linalg.inv(proj).T
    pv = ndc[..., :3] / ndc[..., 3:4]
    fits = r.data.shadow_resources().cascade_fits
    spheres = np.array([[*(view[:3, :3] @ f.sphere_world + view[:3, 3]), f.select_radius ** 2] for f in fits])
    want = np.where(depth > 0, select_cascade_np(pv, spheres), -1)
    got = out["index"]
    # float32 (GPU) vs float64 (numpy): pixels within 1e-5 of a sphere's surface may differ
    d = np.sqrt(((pv[..., None, :] - spheres[:, :3]) ** 2).sum(-1)) - np.sqrt(spheres[:, 3])
    borderline = (np.abs(d) < 1e-5 * np.sqrt(spheres[:, 3])).any(-1)
    print("cascades used:", np.unique(got, return_counts=True), "borderline pixels:", int(borderline.sum()))
    assert len(np.unique(want[want >= 0])) >= 3  # the view spans several cascades and the outside
    assert (depth > 0).mean() > 0.5
    assert (want == -1).sum() > (depth == 0).sum()  # some covered pixels lie beyond every cascade
    assert np.array_equal(got[~borderline], want[~borderline])


def test_the_last_cascade_fades_out_over_its_blend_band(gpu):
    """Under a roof that shadows the whole floor, the floor's lit fraction is 0 inside the cascades,
    1 beyond them and, across the outer blend band of the last cascade, the band's smoothstep weight
    written out here from the fit (its sphere and radius, the blend fraction): the lookup's fade to
    the shadow distance (a mutation audit found nothing testing it: no fade had passed)."""
    from prepass.scene import Camera

    r = make_renderer(gpu)
    r.update("csm", cascades=3, max_distance=12.0, blend=0.2)
    prims = (Prim("plane", (0.0, 0.0, 0.0), (400.0, 400.0)), Prim("box", (0.0, 4.0, 0.0), (400.0, 0.2, 400.0)))
    scene = build_scene(prims, camera=Camera(position=(0.0, 1.2, 0.0), target=(0.0, 0.4, -10.0), fov_deg=60))
    scene.lights.add_directional((0.2, -1.0, -0.3), intensity=5.0, shadows=True)
    on = r.render(scene, SIZE, ("lightbuffer",))
    r.update("lights", shadow_maps=False)
    try:
        off = r.render(scene, SIZE, ("lightbuffer",))
    finally:
        r.update("lights", shadow_maps=True)
    lit = on["lightbuffer"][..., :3].sum(-1) / np.maximum(off["lightbuffer"][..., :3].sum(-1), 1e-30)
    p, _, which, _ = camera_hits(prims, scene.camera, SIZE)
    floor = which == 0
    fits = r.data.shadow_resources().cascade_fits
    last = fits[-1]
    dist = np.linalg.norm(p - last.sphere_world, axis=-1)
    R = last.select_radius
    t = np.clip((dist - R * 0.8) / (R * 0.2), 0.0, 1.0)
    w = t * t * (3.0 - 2.0 * t)  # smoothstep(0.8 R, R, |p − centre|)
    spheres = [(f.sphere_world, f.select_radius) for f in fits]
    inside = [np.linalg.norm(p - c, axis=-1) < rad for c, rad in spheres]
    only_last = floor & inside[-1] & ~np.any(inside[:-1], axis=0)
    band = only_last & (w > 0.05) & (w < 0.95)
    print(f"{band.sum()} floor pixels in the last cascade's band, lit {lit[band].min():.3f}–{lit[band].max():.3f}")
    assert band.sum() > 200
    assert np.abs(lit[band] - w[band]).max() < 0.03
    assert (lit[floor & ~np.any(inside, axis=0)] > 0.999).all()  # beyond every cascade: lit
    assert (lit[only_last & (w == 0.0)] < 0.01).all()  # inside, before the band: shadowed


# -- the three renderers agree with shadows on ------------------------------------------------------------
ONE_STEP = 1.0 / 255.0


def _shadow_lights(scene, n_extra=0):
    scene.lights.add_directional((0.4, -0.8, -0.5), (1.0, 0.9, 0.8), 6.0, shadows=True)
    scene.lights.add_spots((-2.0, 3.5, 2.5), (0.5, -1.0, -0.6), (1.0, 0.5, 0.3), 60.0, 8.0, 15.0, 35.0, shadows=True)
    scene.lights.add_points([(1.0, 1.5, 1.8), (-1.5, 1.2, -0.5)], [(0.3, 0.6, 1.0), (1.0, 0.8, 0.5)], 12.0, 4.0,
                            shadows=True, shadow_kind=["cube", "paraboloid"])
    if n_extra:  # lights without shadows, interleaved with the shadowed ones in the LightSet
        rng = np.random.default_rng(3)
        scene.lights.add_points(np.c_[rng.uniform(-3, 3, n_extra), rng.uniform(0.4, 1.5, n_extra),
                                      rng.uniform(-2, 2, n_extra)], (0.8, 0.8, 1.0), 2.0, 3.0)
        scene.lights.add_spots((2.0, 3.0, 1.0), (-0.3, -1.0, -0.2), (0.6, 1.0, 0.6), 30.0, 7.0, 10.0, 25.0,
                               shadows=True)
    return scene


def test_renderers_agree_with_shadows(gpu):
    """lightprepass and deferred equal forward (the ground truth) with every kind of shadow on: the
    same maps and the same lookup scale Att in all three. Diffuse-only (so the Light Pre-Pass's
    multi-light specular approximation does not enter): ≤ 1/255 on all but 0.1 % of pixels, as
    without shadows (fp16 light-buffer sums), and the shadows are really there."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_renderers import SIZE as RSIZE, max_err, shapes_scene

    scene = _shadow_lights(shapes_scene(diffuse_only=True), n_extra=6)
    out = {}
    for name in ("forward", "lightprepass", "deferred"):
        r = create_renderer(name, gpu)
        res = r.render(scene, RSIZE, ("hdr",))
        out[name] = res["hdr"] * res.exposure
        assert res.stats["shadows"]["cascade_updates"] == 4 and res.stats["shadows"]["tile_updates"] == 1 + 1 + 6 + 2
    r = create_renderer("forward", gpu)
    r.update("csm", enabled=False)
    r.update("shadow_atlas", enabled=False)
    unshadowed = r.render(scene, RSIZE, ("hdr",))
    darker = (unshadowed["hdr"] * unshadowed.exposure - out["forward"]).max(-1) > 0.05
    assert darker.mean() > 0.02  # some of the image is in some light's shadow
    for name in ("lightprepass", "deferred"):
        e = np.abs(out[name] - out["forward"]) / np.maximum(1.0, np.abs(out["forward"]))
        print(f"{name} vs forward with shadows: max {e.max() * 255:.3f}/255, "
              f"{(e > ONE_STEP).any(-1).mean():.4%} of pixels over 1/255")
        assert (e > ONE_STEP).any(-1).mean() <= 0.001 and max_err(out[name], out["forward"]) <= 1.5 * ONE_STEP


@pytest.mark.parametrize("kind", ["directional", "spot", "cube", "paraboloid"])
def test_renderers_agree_with_one_shadowed_light(gpu, kind):
    """One shadowed light with specular: the Light Pre-Pass is exact for one light, so ≤ 1/255."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_renderers import SIZE as RSIZE, max_err, shapes_scene

    scene = shapes_scene()
    if kind == "directional":
        scene.lights.add_directional((0.4, -0.8, -0.5), (1.0, 0.9, 0.8), 8.0, shadows=True)
    elif kind == "spot":
        scene.lights.add_spots((-2.0, 3.5, 2.5), (0.5, -1.0, -0.6), (1.0, 0.5, 0.3), 60.0, 8.0, 15.0, 35.0,
                               shadows=True)
    else:
        scene.lights.add_points((1.0, 1.5, 1.8), (0.3, 0.6, 1.0), 12.0, 4.0, shadows=True, shadow_kind=kind)
    hdr = {}
    for name in ("forward", "lightprepass", "deferred"):
        res = create_renderer(name, gpu).render(scene, RSIZE, ("hdr",))
        hdr[name] = res["hdr"] * res.exposure
    for name in ("lightprepass", "deferred"):
        err = max_err(hdr[name], hdr["forward"])
        print(f"{name} vs forward, one shadowed {kind} light: {err * 255:.3f}/255")
        assert err <= ONE_STEP


def test_a_spot_cone_wider_than_its_map_casts_no_streaks(gpu):
    """A spot of outer angle 89° is mapped at 85°: the floor it lights beyond the map (85.7–88°
    off its axis, behind a box at the map's edge) reads as unshadowed — the ray-cast finds the
    box's shadow ending at x = 23.8 m — not the clamped edge texel (before: all of it shadowed)."""
    from prepass.geometry import plane
    from prepass.scene import Camera, Material, Scene
    from test_shadows_raycast import grid_box

    size = (320, 120)
    scene = Scene(ambient=(0,) * 3)
    scene.add(plane((300, 30)), Material())
    scene.add(grid_box((1.0, 1.0, 1.0)), Material(), position=(11.4, 0.5, 0.0))
    scene.camera = Camera(position=(40.0, 25.0, 30.0), target=(45.0, 0.0, 0.0), fov_deg=80)
    scene.lights.add_spots((0.0, 2.0, 0.0), (0.0, -1.0, 0.0), intensity=20000.0, range=60.0, inner_angle_deg=80.0,
                           outer_angle_deg=89.0, shadows=True)
    r = create_renderer("lightprepass", gpu)
    on = r.render(scene, size, ("lightbuffer", "depth"))
    r.update("lights", shadow_maps=False)
    off = r.render(scene, size, ("lightbuffer",))
    lit_on, lit_off = on["lightbuffer"][..., :3].sum(-1), off["lightbuffer"][..., :3].sum(-1)
    view, proj = scene.camera.view_matrix(), scene.camera.projection_matrix(size[0] / size[1])
    d = on["depth"]
    h, w = d.shape
    x, y = np.meshgrid((np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h)
    clip = np.stack([x * 2 - 1, 1 - y * 2, np.maximum(d, 1e-9), np.ones_like(x)], -1) @ np.linalg.inv(proj @ view).T
    p = clip[..., :3] / clip[..., 3:]
    floor = (d > 0) & (np.abs(p[..., 1]) < 1e-2) & (lit_off > 0)
    band = floor & (p[..., 0] > 26.0) & (np.abs(p[..., 2]) < 0.4)  # behind the box, beyond its true shadow
    assert band.sum() >= 30
    assert np.degrees(np.arctan2(np.hypot(p[..., 0], p[..., 2]), 2.0))[band].min() > 85.0  # outside the map
    assert (lit_on[band] >= 0.5 * lit_off[band]).all()
    near = floor & (p[..., 0] > 12.5) & (p[..., 0] < 22.0) & (np.abs(p[..., 2]) < 0.3)  # inside the true shadow
    assert near.sum() >= 5 and (lit_on[near] < 0.5 * lit_off[near]).all()


# -- found in review (tenth session): each against geometry that decides the answer ---------------
def _lit_ratio(gpu, scene, size=(160, 120), **atlas):
    """(lit fraction per pixel with shadows on / off, mask of the lit pixels) of ``scene``."""
    from prepass.renderers import create_renderer

    r = create_renderer("lightprepass", gpu)
    r.update("shadow_atlas", **atlas)
    on = r.render(scene, size, ("lightbuffer",))["lightbuffer"][..., :3].sum(-1)
    r.update("lights", shadow_maps=False)
    off = r.render(scene, size, ("lightbuffer",))["lightbuffer"][..., :3].sum(-1)
    m = off > 1e-3 * off.max()
    return on / np.where(m, off, 1.0), m


@pytest.mark.parametrize("kind", ["cube", "paraboloid"])
def test_a_floor_just_under_a_point_light_shadows_nothing_above_it(gpu, kind):
    """A 2-triangle floor 0.15 m under the light and a ceiling 3 m above it, nothing between: the
    ceiling is lit. (The paraboloid map drew the floor's rim-to-rim triangles across the upper
    hemisphere's disc at the corners' distance: 99.9 % of the ceiling shadowed.)"""
    from prepass.geometry import box, plane
    from prepass.scene import Camera, Material, Scene

    s = Scene(ambient=(0, 0, 0))
    s.camera = Camera(position=(3.0, 1.0, 3.0), target=(0.0, 3.1, 0.0), fov_deg=70)
    s.add(plane((4.0, 4.0)), Material((0.7, 0.7, 0.7)))
    s.add(box((8.0, 0.1, 8.0)), Material((0.7, 0.7, 0.7)), position=(0.0, 3.2, 0.0))
    s.lights.add_points((0.0, 0.15, 0.0), intensity=30.0, range=10.0, shadows=True, shadow_kind=kind)
    ratio, m = _lit_ratio(gpu, s, atlas_size=2048)
    assert (ratio[m] < 0.5).mean() < 0.001


@pytest.mark.parametrize("kind", ["spot", "cube", "paraboloid"])
def test_a_caster_near_a_long_range_light_still_casts(gpu, kind):
    """A slab 0.5 m under a light of range 200 shadows the floor under it (the maps' near plane was
    1 % of the range: 2 m, and the slab cast nothing)."""
    from prepass.geometry import box, plane
    from prepass.scene import Camera, Material, Scene

    s = Scene(ambient=(0, 0, 0))
    s.camera = Camera(position=(0.0, 6.0, 4.0), target=(0.0, 0.0, 0.0), fov_deg=50)
    s.add(plane((10.0, 10.0)), Material((0.7, 0.7, 0.7)))
    s.add(box((0.6, 0.05, 0.6)), Material((0.7, 0.7, 0.7)), position=(0.0, 2.5, 0.0))
    if kind == "spot":
        s.lights.add_spots((0.0, 3.0, 0.0), (0.0, -1.0, 0.0), intensity=1.2e4, range=200.0, inner_angle_deg=30,
                           outer_angle_deg=45, shadows=True)
    else:
        s.lights.add_points((0.0, 3.0, 0.0), intensity=1.2e4, range=200.0, shadows=True, shadow_kind=kind)
    ratio, _ = _lit_ratio(gpu, s, atlas_size=2048)
    vp = s.camera.projection_matrix(160 / 120) @ s.camera.view_matrix()
    c = vp @ np.array([0.2, 0.0, 0.2, 1.0])  # inside the slab's shadow (its footprint is ±0.36 m there)
    x, y = c[:2] / c[3]
    assert ratio[int((1 - y) / 2 * 120), int((x + 1) / 2 * 160)] < 0.05


@pytest.mark.parametrize("pcf, offset", [(1, 1.0), (3, 3.0), (3, 5.0)])
def test_small_atlas_tiles_with_wide_filters_shadow_nothing_they_should_not(gpu, pcf, offset):
    """16-texel tiles with a tile border (PCF radius + normal offset + 2 texels) of half the tile or
    more: the frame divided by zero, or turned the field of view inside out and shadowed every
    receiver. The border is now at most a quarter of the tile; a floor nothing casts on is lit."""
    from prepass.geometry import plane
    from prepass.scene import Camera, Material, Scene

    s = Scene(ambient=(0, 0, 0))
    s.camera = Camera(position=(0.0, 6.0, 4.0), target=(0.0, 0.0, 0.0), fov_deg=50)
    s.add(plane((10.0, 10.0)), Material((0.7, 0.7, 0.7)))
    s.lights.add_spots((0.0, 3.0, 0.0), (0.0, -1.0, 0.0), intensity=30.0, range=10.0, shadows=True)
    ratio, m = _lit_ratio(gpu, s, atlas_size=256, max_tile=16, pcf_radius=pcf, normal_offset=offset)
    assert (ratio[m] < 0.5).mean() == 0.0


@pytest.mark.parametrize("renderer, msaa", [("lightprepass", 1), ("forward", 1), ("deferred", 1), ("forward", 4),
                                            ("lightprepass", 4)])
@pytest.mark.parametrize("case, elevation, tilt", [("csm", 6.0, -60.0), ("csm", 10.0, -40.0), ("cube", 10.0, -40.0),
                                                   ("spot", 10.0, -40.0)])
def test_a_normal_map_tilted_towards_a_grazing_light_keeps_the_slope_bias(gpu, renderer, msaa, case, elevation, tilt):
    """A bare floor, nothing above it, lit at a grazing angle, its normal map tilted towards the
    light: every pixel is lit (shadows on ÷ off = 1). The slope bias follows the facet (rebuilt from
    the depth buffer, or the forward pass's depth pre-pass — with MSAA each sample 0 where it lies in
    its pixel), not the mapped normal alone (found in review: the tilted normal took the bias away —
    acne over 12–62 % of the floor, lit fraction down to 0.59, in all three renderers; then with MSAA
    4 in forward, sample 0's depth placed at the pixel centre tilted the facet 25–29°)."""
    from prepass.geometry import plane
    from prepass.scene import Camera, Material, Scene
    from prepass.scene.materials import Texture, TextureRef

    a = np.radians(tilt)
    img = np.full((4, 4, 4), 255, np.uint8)
    img[..., :3] = np.round((np.array([np.sin(a), 0.0, np.cos(a)]) * 0.5 + 0.5) * 255)
    e = np.radians(elevation)
    d = (np.cos(e), -np.sin(e), 0.0)

    def scene(shadows):
        s = Scene(ambient=(0.0,) * 3)
        s.camera = Camera(position=(0.0, 3.0, 6.0), target=(0.0, 0.0, 0.0), fov_deg=60)
        s.add(plane((20, 20)), Material((0.6, 0.6, 0.6), (0, 0, 0), 8,
                                        normal_texture=TextureRef(Texture(img, mipmaps=False))))
        if case == "csm":
            s.lights.add_directional(d, intensity=5.0, shadows=shadows)
        elif case == "cube":
            s.lights.add_points((-6.0, 6.0 * np.tan(e), 0.0), intensity=400.0, range=30.0, shadows=shadows)
        else:  # a spot at the cube's light, aimed at the middle of the floor
            s.lights.add_spots((-6.0, 6.0 * np.tan(e), 0.0), (6.0, -6.0 * np.tan(e), 0.0), intensity=400.0,
                               range=30.0, inner_angle_deg=50.0, outer_angle_deg=70.0, shadows=shadows)
        return s
    r = create_renderer(renderer, gpu, msaa=msaa)
    out = "hdr" if msaa == 1 else "radiance"
    on, off = (r.render(scene(sh), (128, 96), (out,))[out].sum(-1) for sh in (True, False))
    m = off > 0.02 * off.max()
    ratio = on[m] / off[m]
    assert m.mean() > 0.3 and ratio.min() > 0.99, (ratio.min(), (ratio < 0.9).mean())


@pytest.mark.parametrize("renderer", ["forward", "lightprepass"])
def test_multisampled_renderers_shadow_as_single_sampled_ones(gpu, renderer):
    """MSAA 4 with a shadowed light (the forward pass reads its multisampled depth pre-pass for the
    facet normals): the picture equals the 1× one away from edges."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_renderers import SIZE as RSIZE, shapes_scene

    scene = shapes_scene()
    scene.lights.add_directional((0.4, -0.8, -0.5), (1.0, 0.9, 0.8), 8.0, shadows=True)
    a, b = (create_renderer(renderer, gpu, msaa=m).render(scene, RSIZE)["color"][..., :3].astype(int) for m in (1, 4))
    assert (np.abs(a - b).max(-1) > 2).mean() < 0.05
