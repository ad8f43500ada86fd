"""Screen-space ambient occlusion (passes/ssao.py): GTAO from the depth buffer, the same in every
renderer, multiplying the ambient term only. Oracles: the numpy mirror of both draws on the
read-back depth; an unoccluded plane (visibility 1); the analytic cosine-weighted visibility of a
floor point beside a wall; ambient · albedo · ao on an ambient-only scene; bit-identity when off."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.assets.default_scene import default_scene
from prepass.errors import ParameterError
from prepass.geometry import plane
from prepass.passes.ssao import SSAOOptions, blur_np, gtao_np, pixel_positions_np, projection_terms
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene
from prepass.scene.lights import LightSet

RENDERERS = ("lightprepass", "deferred", "forward")
GREY = Material(albedo=(0.5, 0.5, 0.5), specular=(0.0, 0.0, 0.0), power=1)
#: r16float holds the AO: values near 1 are stored to 2⁻¹¹
F16 = 2.0 ** -11


def supershapes(ambient=(0.6, 0.7, 1.0)):
    s = default_scene().scene
    s.ambient = np.asarray(ambient, np.float64)
    return s


def numpy_ao(scene, depth, size, o: SSAOOptions) -> np.ndarray:
    proj = scene.camera.projection_matrix(size[0] / size[1])
    with np.errstate(all="ignore"):  # background pixels sit at the far clamp; they are 1 either way
        return blur_np(gtao_np(depth, proj, o), depth, proj, o)


@pytest.mark.parametrize("size, options", [
    ((160, 90), {}),
    ((97, 61), {"blur": False, "power": 2.0, "radius": 0.8}),
    ((120, 70), {"slices": 2, "steps": 3, "falloff": 0.0, "max_pixels": 20.0}),
    ((64, 48), {"slices": 7, "steps": 11, "falloff": 1.0, "power": 0.0}),
])
def test_the_gpu_matches_the_numpy_mirror(gpu, size, options):
    """fs_gtao + fs_blur against gtao_np + blur_np on the frame's own depth: within r16float storage —
    ssao.raw, ssao.blur and ssao.ao each one fp16 step (llvmpipe's stores truncate), the first raised to
    the power (a sample whose footprint sits exactly at a tolerance may tip either way: ≤ 0.1 %)."""
    s = supershapes()
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True, **options)
    res = r.render(s, size, ("ao", "depth"))
    ref = numpy_ao(s, res["depth"], size, SSAOOptions(enabled=True, **options))
    err = np.abs(res["ao"] - ref)
    bound = F16 * (2 + max(options.get("power", 1.0), 1.0)) + 1e-4
    assert (err > bound).mean() <= 0.001, err.max()
    assert abs(float((res["ao"] - ref).mean())) <= 1.5 * F16  # three truncating stores: a bias below 0
    if options.get("power", 1.0) > 0:
        assert res["ao"].min() < 0.95  # the scene's contacts are occluded: not a white image
    else:
        assert np.all(res["ao"] == 1.0)  # ao⁰: no occlusion
    assert np.all((res["ao"] >= 0) & (res["ao"] <= 1))


def _planar_scene(normal_tilt_deg):
    s = Scene(ambient=(1.0, 1.0, 1.0))
    s.camera = Camera(position=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), fov_deg=60)
    s.add(plane((40, 40)), GREY, rotation_deg=(90 - normal_tilt_deg[0], normal_tilt_deg[1], 0))
    return s


@pytest.mark.parametrize("tilt", [(0, 0), (45, 0), (0, 50), (30, 35)])
def test_an_unoccluded_plane_sees_its_whole_hemisphere(gpu, tilt):
    """A plane occludes nothing of itself: GTAO's slices, uniform around the view direction, with
    samples exactly in each slice (bilinear reverse-Z depth is exact on a plane), integrate the
    hemisphere to 1 — away from the frame's edge, where samples leave the screen."""
    s = _planar_scene(tilt)
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True, slices=16, steps=8, blur=False)
    ao = r.render(s, (128, 96), ("ao",))["ao"]
    inner = ao[8:-8, 8:-8]
    assert inner.min() >= 1 - 2 * F16 - 1e-3, inner.min()
    # the default 4 slices, blurred over the 4×4 rotations (64 directions): within 1.5 % where the view
    # grazes the plane (the integrand then varies fastest between slices), 0.2 % on average
    r.update("ssao", slices=4, steps=4, blur=True)
    ao = r.render(s, (128, 96), ("ao",))["ao"][8:-8, 8:-8]
    assert ao.min() >= 0.985 and ao.mean() >= 0.998, (ao.min(), ao.mean())


def _corner_scene():
    s = Scene(ambient=(1.0, 1.0, 1.0))
    s.camera = Camera(position=(0.0, 1.6, 2.5), target=(0.0, 0.2, -1.5), fov_deg=50)
    s.add(plane((20, 20)), GREY)  # the floor, y = 0
    s.add(plane((20, 20)), GREY, position=(0, 0, -2), rotation_deg=(90, 0, 0))  # a wall at z = −2 facing +z
    return s


def corner_visibility(d, radius):
    """Cosine-weighted visibility of a floor point d from an infinite wall, occluders within
    ``radius``: the wall hides the directions with −ω_z ≥ c = d/radius, whose projection onto the
    floor is a circular segment of the unit disc, area acos(c) − c·√(1 − c²), over π."""
    c = np.clip(d / radius, 0.0, 1.0)
    return 1.0 - (np.arccos(c) - c * np.sqrt(1.0 - c * c)) / np.pi


def _floor_beside_the_wall(gpu, s, size, slices, steps):
    """(ao, distance from the wall d, the floor's pixels with |x| < 1) of _corner_scene's floor, hard
    radius 1, unblurred."""
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True, radius=1.0, falloff=1.0, slices=slices, steps=steps, blur=False,
             max_pixels=1024.0)
    res = r.render(s, size, ("ao", "depth"))
    proj, view = s.camera.projection_matrix(size[0] / size[1]), s.camera.view_matrix()
    with np.errstate(all="ignore"):
        pv = pixel_positions_np(res["depth"], projection_terms(proj, size))
    pw = np.concatenate([pv, np.ones(pv.shape[:2] + (1,))], -1) @ np.linalg.inv(view).T
    floor = (res["depth"] > 0) & (np.abs(pw[..., 1]) < 1e-3) & (np.abs(pw[..., 0]) < 1.0)
    return res["ao"], pw[..., 2] + 2.0, floor


@pytest.mark.parametrize("slices, steps, bound", [(16, 32, 0.008), (16, 16, 0.015), (4, 4, 0.07)])
def test_a_floor_beside_a_wall_matches_the_analytic_visibility(gpu, slices, steps, bound):
    """GTAO is the cosine-weighted visibility (a horizon per slice): with a hard radius R it is
    1 − (acos c − c√(1 − c²))/π at distance d = c·R from a wall — 0.5 at the wall, 1 from R on. The
    discrete search (its last step short of R) leaves it a little bright, less with more steps."""
    ao, d, floor = _floor_beside_the_wall(gpu, _corner_scene(), (256, 192), slices, steps)
    floor &= d > 0.05
    assert floor.sum() > 10000
    res = {"ao": ao}
    expected = corner_visibility(d[floor], 1.0)
    err = res["ao"][floor] - expected
    assert np.abs(err).max() <= bound, np.abs(err).max()
    assert abs(err.mean()) <= bound / 4
    near = floor & (d < 0.2)
    assert res["ao"][near].mean() < 0.62  # occluded at the wall (0.5 at d = 0)


def continuous_gtao_beside_the_wall(points, camera, size, radius, falloff, slices=64, samples=512):
    """An oracle of GTAO with its soft falloff that shares none of the pass's discretisation: for a
    floor point p (world, normal +y) beside the wall z = −2 (visible above the floor, y > 0),
    ``slices`` planes through p uniform around v, in each the wall's line found analytically and
    sampled densely (``samples`` points out to the radius in 3D, kept within the pass's screen
    extent radius·P11·H/2/(−z) of p's pixel); every point's horizon cosine faded towards the tangent
    plane's between falloff·radius and the radius (docs/ssao.md), the largest per side, then the
    cosine-weighted visible arc ∫ cos(θ − n)|sin θ| dθ between the two horizons by quadrature (not
    the pass's closed form), times |n_p|, averaged over the slices."""
    cam = np.asarray(camera.position, np.float64)
    view = camera.view_matrix()
    proj = camera.projection_matrix(size[0] / size[1])
    vp = proj @ view
    start, span = falloff * radius, max(radius - falloff * radius, 1e-6 * radius)
    n = np.array([0.0, 1.0, 0.0])
    out = np.empty(len(points))
    theta_q = np.linspace(0.0, 1.0, 257)
    for k, p in enumerate(points):
        v = cam - p
        v /= np.linalg.norm(v)
        depth = -(view @ np.r_[p, 1.0])[2]
        r_px = radius * proj[1, 1] * size[1] * 0.5 / depth
        clip = vp @ np.r_[p, 1.0]
        p_px = np.array([(clip[0] / clip[3] + 1) * 0.5 * size[0], (1 - clip[1] / clip[3]) * 0.5 * size[1]])
        b1 = np.cross([0.0, 1.0, 0.0], v)
        b1 /= np.linalg.norm(b1)
        b2 = np.cross(v, b1)
        total = 0.0
        for phi in np.pi * (np.arange(slices) + 0.5) / slices:
            o = np.cos(phi) * b1 + np.sin(phi) * b2
            axis = np.cross(o, v)
            n_p = n - axis * (n @ axis)
            n_len = np.linalg.norm(n_p)
            ang_n = np.arctan2(n_p @ o, n_p @ v)  # the normal's angle from v towards o
            horizon = {}
            for sgn in (1.0, -1.0):
                low = np.cos(ang_n + sgn * np.pi / 2)  # the tangent plane's horizon on this side
                a = sgn * radius * (np.arange(1, samples + 1) / samples)
                # q = p + a·o + b·v on the wall: q_z = −2
                b = (-2.0 - p[2] - a * o[2]) / v[2] if abs(v[2]) > 1e-9 else np.full_like(a, np.inf)
                q = p + a[:, None] * o + b[:, None] * v
                dist = np.hypot(a, b)
                cq = (np.c_[q, np.ones(len(q))] @ vp.T)
                q_px = np.c_[(cq[:, 0] / cq[:, 3] + 1) * 0.5 * size[0], (1 - cq[:, 1] / cq[:, 3]) * 0.5 * size[1]]
                seen = (q[:, 1] > 0) & (cq[:, 3] > 0) & np.isfinite(dist)
                seen &= np.linalg.norm(q_px - p_px, axis=1) <= r_px
                hc = b / np.maximum(dist, 1e-30)
                fade = np.clip((dist - start) / span, 0.0, 1.0)
                hc = hc + (low - hc) * fade
                horizon[sgn] = max(low, hc[seen].max()) if seen.any() else low
            t0, t1 = np.arccos(np.clip(horizon[1.0], -1, 1)), -np.arccos(np.clip(horizon[-1.0], -1, 1))
            t = t1 + (t0 - t1) * theta_q
            total += n_len * np.trapezoid(np.cos(t - ang_n) * np.abs(np.sin(t)), t)
        out[k] = total / slices
    return out


def test_the_soft_falloff_matches_a_continuous_oracle(gpu):
    """The default falloff (occluders fade out from falloff·radius to the radius) had only the numpy
    mirror, which shares the pass's formula and discretisation: here the GPU's 16 slices × 32 steps
    against continuous_gtao_beside_the_wall on the floor beside the wall. The oracle with a hard edge
    reproduces the analytic visibility (it is right), and the soft and hard values differ there by
    more than the bound (the test sees the falloff)."""
    s = _corner_scene()
    size = (256, 192)
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True, radius=1.0, falloff=0.4, slices=16, steps=32, blur=False, max_pixels=1024.0)
    res = r.render(s, size, ("ao", "depth"))
    proj, view = s.camera.projection_matrix(size[0] / size[1]), s.camera.view_matrix()
    with np.errstate(all="ignore"):
        pv = pixel_positions_np(res["depth"], projection_terms(proj, size))
    pw = (np.concatenate([pv, np.ones(pv.shape[:2] + (1,))], -1) @ np.linalg.inv(view).T)[..., :3]
    d = pw[..., 2] + 2.0
    floor = (res["depth"] > 0) & (np.abs(pw[..., 1]) < 1e-3) & (np.abs(pw[..., 0]) < 1.0) & (d > 0.05) & (d < 1.2)
    ys, xs = np.nonzero(floor)
    pick = np.arange(0, len(ys), max(len(ys) // 160, 1))  # ~160 pixels across the band
    ys, xs = ys[pick], xs[pick]
    points = pw[ys, xs]
    points[:, 1] = 0.0
    soft = continuous_gtao_beside_the_wall(points, s.camera, size, 1.0, 0.4)
    hard = continuous_gtao_beside_the_wall(points, s.camera, size, 1.0, 1.0)
    assert np.abs(hard - corner_visibility(d[ys, xs], 1.0)).max() <= 0.004
    err = res["ao"][ys, xs] - soft
    assert np.abs(err).max() <= 0.012, np.abs(err).max()
    assert abs(err.mean()) <= 0.004, err.mean()
    assert (soft - hard).max() >= 0.1  # the falloff's effect (0.20 at most) is many times the bound


@pytest.mark.parametrize("size", [(128, 97), (192, 144)])
def test_the_floor_row_beside_the_crease_keeps_the_floors_normal(gpu, size):
    """The depth normal takes the side that continues the pixel's plane: the floor row 1–3 cm from
    the wall (found in review: its normal taken across the crease, 73° off, AO 0.12–0.2 off the
    analytic value where every other floor pixel is within 0.008) matches as the rest of the floor."""
    s = _corner_scene()
    s.camera = Camera(position=(0.0, 1.2, 1.5), target=(0.0, 0.4, -2.0), fov_deg=60)  # the review's view
    ao, d, floor = _floor_beside_the_wall(gpu, s, size, 16, 32)
    floor &= d > 0.005
    assert (floor & (d < 0.03)).sum() > 20  # the row beside the crease is in
    err = np.abs(ao[floor] - corner_visibility(d[floor], 1.0))
    assert err.max() <= 0.012, err.max()


def test_the_renderers_share_the_occlusion_and_apply_it_to_ambient_only(gpu):
    """The same ssao.ao in every renderer; on an ambient-only scene each pixel's radiance is
    ambient · albedo · ao (the material's occlusion is 1), so the renderers agree to fp16."""
    s = supershapes(ambient=(2.0, 1.5, 1.0))
    s.lights = LightSet()  # ambient light only
    size = (160, 90)
    out = {}
    for name in RENDERERS:
        r = create_renderer(name, gpu=gpu)
        r.update("ssao", enabled=True)
        out[name] = r.render(s, size, ("ao", "hdr", "depth"))
    ao = out["forward"]["ao"]
    for name in RENDERERS:
        assert np.array_equal(out[name]["ao"], ao), name
    covered = out["forward"]["depth"] > 0
    lit = out["forward"]["hdr"][covered]
    # albedo = the radiance without AO / ambient: render once more with it off
    r = create_renderer("forward", gpu=gpu)
    plain = r.render(s, size, ("hdr",))["hdr"][covered]
    expected = plain * ao[covered][:, None]
    scale = max(1.0, float(np.abs(plain).max()))
    assert np.abs(lit - expected).max() <= 2e-3 * scale
    for name in ("lightprepass", "deferred"):
        assert np.abs(out[name]["hdr"] - out["forward"]["hdr"]).max() <= 2e-3 * scale, name
    assert (ao[covered] < 0.8).mean() > 0.01  # visibly occluded somewhere


def test_direct_light_is_not_occluded_and_off_is_bit_identical(gpu):
    """With no ambient light the image is the same with SSAO on or off; with ambient, off — never
    enabled, or enabled and turned off again — is bit-identical to a renderer without the pass."""
    dark = supershapes(ambient=(0.0, 0.0, 0.0))
    lit = supershapes()
    size = (128, 72)
    for name in RENDERERS:
        fresh = create_renderer(name, gpu=gpu)
        a = fresh.render(dark, size, ("hdr",))["hdr"]
        r = create_renderer(name, gpu=gpu)
        r.update("ssao", enabled=True)
        assert np.array_equal(r.render(dark, size, ("hdr",))["hdr"], a), name
        with_ao = r.render(lit, size, ("hdr",))["hdr"]
        r.update("ssao", enabled=False)
        off = r.render(lit, size, ("hdr",))["hdr"]
        assert np.array_equal(off, fresh.render(lit, size, ("hdr",))["hdr"]), name
        assert (with_ao < off - 1e-3).any(), name  # on, the ambient term darkens somewhere


def test_scene_overrides_turn_it_on_and_off(gpu):
    """scene.ssao_options (scene files' [render] ssao keys) override the pass's options for that
    scene; the frame follows when they switch it on or off."""
    s = supershapes()
    r = create_renderer("deferred", gpu=gpu)
    with pytest.raises(ParameterError, match="ssao"):
        r.render(s, (64, 36), ("ao",))
    s.ssao_options = {"enabled": True, "radius": 0.8}
    ao = r.render(s, (64, 36), ("ao",))["ao"]
    assert ao.min() < 0.95 and r.frame.pass_named("ssao").effective.radius == 0.8
    s.ssao_options = {}
    r.render(s, (64, 36), ("color",))
    assert "ssao.ao" not in r.frame.targets
    s.ssao_options = {"enabled": True, "slices": 0}
    with pytest.raises(ParameterError, match="slices"):
        r.render(s, (64, 36), ("color",))
    s.ssao_options = {"enabled": True, "radiu": 1.0}
    with pytest.raises(ParameterError, match="radiu"):
        r.render(s, (64, 36), ("color",))


@pytest.mark.parametrize("options, match", [
    ({"radius": 0.0}, "radius"), ({"radius": float("nan")}, "radius"), ({"falloff": 1.5}, "falloff"),
    ({"power": -1.0}, "power"), ({"slices": 2.5}, "slices"), ({"steps": 33}, "steps"),
    ({"max_pixels": 0.5}, "max_pixels"), ({"enabled": 1}, "enabled"), ({"blur": "yes"}, "blur"),
])
def test_bad_options_name_themselves(gpu, options, match):
    r = create_renderer("lightprepass", gpu=gpu)
    with pytest.raises(ParameterError, match=match):
        r.update("ssao", **options)


def test_forward_with_msaa_reads_sample_zero(gpu):
    """Forward with MSAA 4 computes AO from its multisampled depth (sample 0 of each texel): the same
    occlusion as at 1× away from silhouettes, and the ambient term darkened the same way."""
    s = supershapes()
    size = (128, 72)
    r = create_renderer("forward", gpu=gpu, msaa=4)
    r.update("ssao", enabled=True)
    ao4 = r.render(s, size, ("ao", "color"))["ao"]
    one = create_renderer("forward", gpu=gpu)
    one.update("ssao", enabled=True)
    ao1 = one.render(s, size, ("ao",))["ao"]
    assert np.isfinite(ao4).all()
    assert (np.abs(ao4 - ao1) > 0.05).mean() < 0.05
    assert abs(float(ao4.mean() - ao1.mean())) < 0.01


def test_empty_scene_and_tiny_frames(gpu):
    s = Scene(ambient=(1.0, 1.0, 1.0))
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True)
    assert np.all(r.render(s, (16, 9), ("ao",))["ao"] == 1.0)
    t = supershapes()
    for size in ((1, 1), (3, 2)):
        ao = r.render(t, size, ("ao",))["ao"]
        assert ao.shape == size[::-1] and np.all((ao >= 0) & (ao <= 1))


def test_a_feature_one_texel_wide_is_not_black(gpu):
    """A pole one texel wide has no covered neighbour across it: its normal on that axis faces the
    camera (the pixel's own depth stands in), so it is as unoccluded as a wide one — found in review:
    the background's far-away neighbour made it 0 (black ambient), or NaN on another driver."""
    from prepass.geometry import box

    s = Scene(ambient=(1.0, 1.0, 1.0), ev100=4.0)
    s.camera = Camera(position=(0, 1, 10), target=(0, 1, 0), fov_deg=50, near=0.1)
    s.add(box((0.04, 2, 0.04)), Material(), position=(-3, 1, 0))  # about a texel wide at 200×120
    s.add(box((0.4, 2, 0.4)), Material(), position=(3, 1, 0))
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True)
    res = r.render(s, (200, 120), ("ao", "depth"))
    covered = res["depth"] > 0
    assert np.isfinite(res["ao"]).all()
    assert res["ao"][covered].min() > 0.9, res["ao"][covered].min()
    ref = numpy_ao(s, res["depth"], (200, 120), SSAOOptions(enabled=True))
    assert np.isfinite(ref).all() and np.abs(ref - res["ao"]).max() <= 4 * F16
    for size in ((1, 64), (64, 1), (1, 1)):  # frames a texel wide: a plane filling them
        p = _planar_scene((0, 0))
        r.update("ssao", radius=5.0)
        ao = r.render(p, size, ("ao",))["ao"]
        assert np.isfinite(ao).all() and ao.min() > 0.9, (size, ao.min())
    r.update("ssao", radius=0.5)


def test_distant_ground_is_unoccluded(gpu):
    """A floor seen at a grazing angle towards the horizon: its samples stay on the plane (linear
    between two covered texels at any slope) and the blur averages unclamped values — found in
    review: the far floor read 0.86–0.92."""
    s = Scene(ambient=(1.0, 1.0, 1.0))
    s.camera = Camera(position=(0, 3, 6), target=(0, 0, 0), fov_deg=50)
    s.add(plane((400, 400)), GREY)
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True)
    res = r.render(s, (320, 180), ("ao", "depth"))
    inner = res["ao"][6:-6, 6:-6][res["depth"][6:-6, 6:-6] > 0]
    assert inner.min() >= 0.97 and inner.mean() >= 0.997, (inner.min(), inner.mean())


def test_options_changed_behind_the_frames_back_are_caught(gpu):
    """The pass turned off through its own update (not Frame.update) must not leave the shading
    passes reading last frame's pooled ssao.ao: prepare() sees the frame was validated otherwise."""
    s = supershapes()
    r = create_renderer("lightprepass", gpu=gpu)
    off = r.render(s, (96, 54), ("hdr",))["hdr"]
    r.update("ssao", enabled=True)
    r.render(s, (96, 54), ("hdr",))
    r.frame.pass_named("ssao").update(enabled=False)
    assert np.array_equal(r.render(s, (96, 54), ("hdr",))["hdr"], off)
    r.frame.pass_named("ssao").update(enabled=True)
    assert r.render(s, (96, 54), ("ao",))["ao"].min() < 0.95


def test_loose_option_values(gpu):
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=np.bool_(True), slices=4.0)
    o = r.frame.pass_named("ssao").options
    assert o.enabled is True and o.slices == 4 and isinstance(o.slices, int)
    s = supershapes()
    with pytest.raises(ParameterError, match="ssao_options must be a dict"):  # (at the assignment)
        s.ssao_options = "on"
    s.ssao_options = {"radios": 1.0}
    with pytest.raises(ParameterError, match="no option 'radios'"):
        r.render(s, (32, 18))


@pytest.mark.parametrize("size", [(64, 64), (1, 64), (3, 64)])
def test_the_frames_edge_columns_are_occluded_like_the_others(gpu, size):
    """A floor and a wall seen front-on (every column alike): the crease's occlusion in the edge
    columns comes near the middle's, and matches the numpy mirror (found in review: a sample on the
    edge texel needed both texels around it on the screen — the edge columns read 0.90 where the
    middle read 0.65, and a one-texel-wide frame no occlusion at all)."""
    s = Scene(ambient=(1.0,) * 3, background=(0, 0, 0), ev100=0.0)
    s.camera = Camera(position=(0.0, 1.0, 1.0), target=(0.0, 0.2, -2.0), fov_deg=60)
    s.add(plane((40, 40)), GREY)
    s.add(plane((40, 40)), GREY, position=(0, 0, -2), rotation_deg=(90, 0, 0))
    o = dict(slices=16, steps=16, blur=False)
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True, **o)
    res = r.render(s, size, ("ao", "depth"))
    ref = numpy_ao(s, res["depth"], size, SSAOOptions(enabled=True, **o))
    assert np.abs(res["ao"] - ref).max() < 4 * F16
    crease = res["ao"].min(0)  # per column
    assert crease.max() < 0.9, crease  # every column, the edge ones too, sees the wall


@pytest.mark.parametrize("yaw", [50.0, -50.0])
def test_a_pole_two_texels_wide_keeps_its_own_normal(gpu, yaw):
    """A pole 2 px wide before a wall sloping in depth: both sides of each pole texel cross an
    edge, so the side is chosen by the step (found in review: by the second difference alone one
    texel took the wall behind as its neighbour, 88° off, and read AO 0.85–0.96 where nothing is
    within the radius). Its front face reads 1."""
    from prepass.geometry import box

    size = (128, 96)
    m_per_px = 2 * 3.675 * np.tan(np.radians(30)) / size[1]
    out = []
    for pole in (False, True):
        s = Scene(ambient=(1, 1, 1))
        s.camera = Camera(position=(0, 0, 3), target=(0, 0, 0), fov_deg=60)
        s.add(plane((40, 40)), Material(), position=(0, 0, -1), rotation_deg=(90, yaw, 0))
        if pole:
            s.add(box((2 * m_per_px * 0.97, 1.5, 0.05)), Material(), position=(0, 0, -0.7))
        r = create_renderer("lightprepass", gpu=gpu)
        r.update("ssao", enabled=True, radius=0.21, falloff=1.0)
        out.append(r.render(s, size, ("ao", "depth")))
    mid = size[1] // 2
    cols = np.nonzero(np.abs(out[1]["depth"] - out[0]["depth"])[mid] > 1e-6)[0]
    assert len(cols) == 2
    assert out[1]["ao"][mid - 15:mid + 15][:, cols].min() > 0.999


def test_the_depth_normal_keeps_a_two_texel_pole_beside_a_sloped_wall():
    """passes/ssao.py depth_normals_np — the GPU's fs_normals to the bit (tests/gpu/test_ssao.py) —
    on the depth row the review found (a pole two texels wide touching a wall that slopes in depth,
    whose line passes within a tenth of a step of the pole's first texel): that texel keeps the
    pole's plane (its x difference along the pole, step 0), not the wall's; the floor-beside-a-crease
    choice still takes the plane that continues."""
    from prepass.passes.ssao import depth_normals_np, pixel_positions_np, projection_terms
    from prepass.scene.camera import perspective_reverse_z

    wall = 0.0277236 - 0.0005734 * np.arange(11)
    row = wall.copy()
    row[4:6] = 0.0254777  # the pole: constant depth (it faces the camera)
    depth = np.tile(row.astype(np.float32), (7, 1))
    size = (11, 7)
    proj = perspective_reverse_z(60.0, size[0] / size[1], 0.1)
    terms = projection_terms(proj, size)
    n = depth_normals_np(pixel_positions_np(depth, terms), depth > 0, terms, depth=depth)
    assert abs(n[3, 4, 0]) < 1e-3 and abs(n[3, 5, 0]) < 1e-3, n[3, 3:7]
    # a crease: texel 5 is the last of a flat run (its left continues the plane), the right side slopes
    crease = np.where(np.arange(11) <= 5, 0.03, 0.03 - 0.004 * (np.arange(11) - 5)).astype(np.float32)
    depth = np.tile(crease, (7, 1))
    n = depth_normals_np(pixel_positions_np(depth, terms), depth > 0, terms, depth=depth)
    assert abs(n[3, 5, 0]) < 1e-3, n[3, 5]


@pytest.mark.parametrize("size", [(64, 48), (256, 192)])
def test_a_wall_at_micro_scale_is_unoccluded(gpu, size):
    """A wall 10⁻⁸ m in front of a camera with near 10⁻⁹ m (NEAR_MIN allows it): the depth normal's
    cross product of two pixel steps underflowed float32 and was NaN, and every pixel's ambient
    went black with SSAO or SSGI on (found in review). lib/view.wgsl cross_direction."""
    s = Scene(ambient=(1.0, 1.0, 1.0))
    s.camera = Camera(position=(0, 0, 0), target=(0, 0, -1), fov_deg=60, near=1e-9)
    s.add(plane((4e-8, 4e-8)), GREY, position=(0, 0, -1e-8), rotation_deg=(90, 0, 0))
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True)
    ao = r.render(s, size, ("ao",))["ao"]
    assert np.isfinite(ao).all() and ao[4:-4, 4:-4].min() > 0.98, ao.min()
