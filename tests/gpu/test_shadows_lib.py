"""lib/shadows.wgsl against numpy (through the compute harness), and the shadow maths of
prepass/passes/shadows (splits, slice spheres, projections) against first principles."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.passes.shadows.csm import cascade_splits, light_rotation, select_cascade_np, slice_sphere
from prepass.passes.shadows.projections import (
    CUBE_FACES, cube_face_matrix, face_basis, paraboloid_frame, spheres_in_frusta, spot_matrix,
)
from prepass.shaders.harness import evaluate

LIB = "lib/shadows.wgsl"
N = 2048


def run(gpu, expr, **inputs):
    return evaluate(LIB, expr, gpu=gpu, **inputs).astype(np.float64)


def unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_cascade_select(gpu):
    rng = np.random.default_rng(1)
    spheres = np.array([[0.0, 0.0, -2.0, 1.5 ** 2], [0.0, 0.0, -5.0, 3.0 ** 2], [0.0, 0.5, -11.0, 6.0 ** 2],
                        [0.0, 0.0, -25.0, 12.0 ** 2]], np.float32)
    k = rng.integers(0, 4, N)  # points around each sphere, up to 1.3 radii from its centre
    p = (spheres[k, :3] + unit(rng, N) * (np.sqrt(spheres[k, 3]) * rng.uniform(0, 1.3, N))[:, None]).astype(np.float32)
    cols = {f"s{i}": np.tile(spheres[i], (N, 1)) for i in range(4)}
    for count in (1, 2, 4):
        got = run(gpu, f"vec4f(f32(cascade_select(p.xyz, array<vec4f, 4>(s0, s1, s2, s3), {count}u)), 0.0, 0.0, 0.0)",
                  p=p, **cols)[:, 0]
        # first sphere containing the point, −1 outside all: a loop written from the definition
        want = np.full(N, -1)
        for i in range(count - 1, -1, -1):
            inside = ((p.astype(np.float64) - spheres[i, :3]) ** 2).sum(1) < spheres[i, 3]
            want[inside] = i
        near = np.abs(np.sqrt(((p - spheres[:count, None, :3]) ** 2).sum(-1)) - np.sqrt(spheres[:count, 3:4])) < 1e-4
        assert np.array_equal(got[~near.any(0)], want[~near.any(0)])
        assert np.array_equal(select_cascade_np(p, spheres[:count]), want)
        assert len(np.unique(want)) == count + 1


def test_cascade_blend_weight(gpu):
    rng = np.random.default_rng(2)
    p = rng.uniform(-3, 3, (N, 3)).astype(np.float32)
    sphere = np.tile(np.float32([0.5, -0.2, 0.1, 4.0]), (N, 1))
    got = run(gpu, "vec4f(cascade_blend_weight(p.xyz, s, 2.0, 0.2), cascade_blend_weight(p.xyz, s, 2.0, 0.0), 0.0, "
                   "0.0)", p=p, s=sphere)
    r = np.linalg.norm(p - sphere[:, :3], axis=1)
    t = np.clip((r - 1.6) / 0.4, 0, 1)
    assert np.abs(got[:, 0] - t * t * (3 - 2 * t)).max() < 1e-5 and (got[:, 1] == 0).all()


def test_cube_face_and_coords(gpu):
    rng = np.random.default_rng(3)
    v = np.r_[unit(rng, N) * rng.uniform(0.1, 20, (N, 1)),
              [[1, 1, 0], [1, -1, 1], [0, 1, 1], [-2, 2, 2], [0, 0, -1], [-1, 0, 0]]].astype(np.float32)
    got = run(gpu, "vec4f(f32(cube_face(v.xyz)), 0.0, 0.0, 0.0)", v=v)[:, 0].astype(int)
    a = np.abs(v.astype(np.float64))
    axis = np.where((a[:, 0] >= a[:, 1]) & (a[:, 0] >= a[:, 2]), 0, np.where(a[:, 1] >= a[:, 2], 1, 2))
    want = 2 * axis + (v[np.arange(len(v)), axis] < 0)
    assert np.array_equal(got, want)
    coords = np.stack([run(gpu, f"vec4f(cube_face_coords(v.xyz, {f}u), 0.0)", v=v)[:, :3] for f in range(6)])
    for f, (fwd, up) in enumerate(CUBE_FACES):
        right = np.cross(fwd, up)  # the table's convention: right = forward × up
        want_c = np.stack([v @ right, v @ np.asarray(up), v @ np.asarray(fwd)], 1)
        assert np.abs(coords[f] - want_c).max() < 1e-5
    # on its own face a vector's major coordinate is its largest component, and |s|, |t| ≤ major
    own = coords[got, np.arange(len(v))]
    assert (own[:, 2] > 0).all() and (np.abs(own[:, :2]) <= own[:, 2:3] * (1 + 1e-6)).all()


def test_paraboloid_projection_and_inverse(gpu):
    rng = np.random.default_rng(4)
    d = unit(rng, N).astype(np.float32)
    for hemi in (1.0, -1.0):
        got = run(gpu, f"vec4f(paraboloid_project(d.xyz, {hemi}), 0.0)", d=d)[:, :3]
        c = hemi * d[:, 2].astype(np.float64)
        front = c > -0.5  # away from the opposite pole (where p grows without bound)
        want = d[:, :2] / (1 + c)[:, None]
        assert np.abs(got[front, :2] - want[front]).max() < 1e-5 and np.abs(got[:, 2] - c).max() < 1e-6
        # |p| = tan(θ/2), θ the angle to the hemisphere's axis
        theta = np.arccos(np.clip(c, -1, 1))
        assert np.abs(np.linalg.norm(got[front, :2], axis=1) - np.tan(theta[front] / 2)).max() < 2e-5
        back = run(gpu, f"vec4f(paraboloid_direction(p.xy, {hemi}), 0.0)", p=got[front, :2].astype(np.float32))
        assert np.abs(back[:, :3] - d[front]).max() < 1e-5


def test_shadow_offset_position_and_rect_uv(gpu):
    rng = np.random.default_rng(5)
    p = rng.uniform(-5, 5, (N, 3)).astype(np.float32)
    n = unit(rng, N).astype(np.float32)
    g = unit(rng, N).astype(np.float32)
    l = unit(rng, N).astype(np.float32)
    tb = np.c_[rng.uniform(1e-3, 0.1, N), rng.uniform(0, 3, (N, 3))].astype(np.float32)  # texel, bias xyz
    got = run(gpu, "vec4f(shadow_offset_position(p.xyz, n.xyz, g.xyz, l.xyz, tb.x, tb.yzw), 0.0)", p=p, n=n, g=g,
              l=l, tb=tb)
    c = np.clip(np.minimum((n * l).sum(1), (g * l).sum(1)), 0, 1)  # the steeper of the two normals
    tan = np.minimum(np.sqrt(1 - c * c) / np.maximum(c, 1e-4), 10.0)
    want = p + n * (tb[:, 3] * tb[:, 0])[:, None] + l * ((tb[:, 1] + tb[:, 2] * tan) * tb[:, 0])[:, None]
    assert np.abs(got[:, :3] - want).max() < 1e-5 * np.abs(want).max()
    ndc = rng.uniform(-1, 1, (N, 2)).astype(np.float32)
    rect = np.tile(np.float32([0.25, 0.5, 0.125, 0.125]), (N, 1))
    uv = run(gpu, "vec4f(shadow_rect_uv(ndc.xy, rect), 0.0, 0.0)", ndc=ndc, rect=rect)[:, :2]
    assert np.abs(uv - (rect[:, :2] + np.c_[(ndc[:, 0] + 1) / 2, (1 - ndc[:, 1]) / 2] * 0.125)).max() < 1e-6


def test_perspective_texel(gpu):
    """One texel of a perspective map at distance z: the frustum's width there, 2·z·tan(fov/2), over
    the tile's texels — the near plane's below it (a mutation audit had halved it unnoticed: the
    lookups' bias is measured in it)."""
    rng = np.random.default_rng(9)
    fov = rng.uniform(10, 170, N)
    a = np.c_[np.tan(np.radians(fov) / 2), rng.uniform(0.01, 50, N), rng.uniform(0.05, 1, N),
              rng.choice([64, 512, 2048], N)].astype(np.float32)  # tan, z, near, size
    got = run(gpu, "vec4f(perspective_texel(a.x, a.y, a.z, a.w), 0.0, 0.0, 0.0)", a=a)[:, 0]
    width = 2.0 * np.maximum(a[:, 1], a[:, 2]) * np.tan(np.radians(fov) / 2)
    np.testing.assert_allclose(got, width / a[:, 3], rtol=2e-6)


# -- the numpy side ---------------------------------------------------------------------------------------
def test_cascade_splits_practical_scheme():
    assert np.allclose(cascade_splits(0.1, 100.0, 4, 0.0), np.linspace(0.1, 100.0, 5))
    assert np.allclose(cascade_splits(0.1, 100.0, 4, 1.0), 0.1 * 1000.0 ** (np.arange(5) / 4))
    mid = cascade_splits(0.1, 100.0, 4, 0.5)
    assert np.allclose(mid, 0.5 * (np.linspace(0.1, 100, 5) + 0.1 * 1000.0 ** (np.arange(5) / 4)))


@pytest.mark.parametrize("d0,d1", [(0.1, 2.0), (2.0, 6.0), (6.0, 20.0), (20.0, 21.0)])
def test_slice_sphere_is_the_smallest_sphere_around_the_slice(d0, d1):
    tx, ty = np.tan(np.radians(35)) * 16 / 9, np.tan(np.radians(35))
    zc, r = slice_sphere(d0, d1, tx, ty)
    corners = np.array([[sx * d * tx, sy * d * ty, d] for d in (d0, d1) for sx in (-1, 1) for sy in (-1, 1)])
    dist = np.linalg.norm(corners - [0, 0, zc], axis=1)
    assert dist.max() <= r * (1 + 1e-12)
    # no sphere centred elsewhere on the axis is smaller (by symmetry the optimum lies on it)
    zs = np.linspace(0, d1 * 3, 20001)
    best = np.linalg.norm(corners[None] - np.stack([np.zeros_like(zs), np.zeros_like(zs), zs], 1)[:, None], axis=2)
    assert r <= best.max(axis=1).min() * (1 + 1e-6)


def test_light_rotation_depends_on_the_direction_only():
    for d in [(0.3, -1, 0.2), (0, -1, 0), (0.001, -1, 0), (1, 0, 0)]:
        r = light_rotation(d)
        assert np.allclose(r @ r.T, np.eye(3)) and np.isclose(np.linalg.det(r), 1.0)
        assert np.allclose(r[2], np.asarray(d) / np.linalg.norm(d))


def test_cube_face_matrices_agree_with_the_lookup():
    """Rendering a face with its matrix and looking it up with cube_face_coords give the same ndc and depth."""
    rng = np.random.default_rng(6)
    light = np.array([1.0, 2.0, -0.5])
    pts = light + unit(rng, 500) * rng.uniform(0.2, 5, (500, 1))
    for f in range(6):
        m, tan_half, near = cube_face_matrix(light, f, 6.0, 256, 3.0)
        clip = np.c_[pts, np.ones(500)] @ m.T
        b = face_basis(f)
        v = pts - light
        s, t, major = v @ b[0], v @ b[1], v @ b[2]
        ok = major > near
        assert np.allclose(clip[ok, 0] / clip[ok, 3], s[ok] / (major[ok] * tan_half))
        assert np.allclose(clip[ok, 1] / clip[ok, 3], t[ok] / (major[ok] * tan_half))
        assert np.allclose(clip[ok, 2] / clip[ok, 3], near / major[ok])
        assert np.isclose(tan_half, 1 / (1 - 2 * 3.0 / 256))


def test_spot_matrix_covers_the_cone_with_a_border():
    pos, d = np.array([0.0, 4.0, 0.0]), np.array([0.0, -1.0, 0.2])
    m, tan_half, near = spot_matrix(pos, d, np.cos(np.radians(30)), 10.0, 512, 3.0)
    # a point on the cone's edge lands 3 texels inside the tile's edge
    d = d / np.linalg.norm(d)
    perp = np.cross(d, [1.0, 0.0, 0.0])
    perp /= np.linalg.norm(perp)
    edge = pos + 5.0 * (np.cos(np.radians(30)) * d + np.sin(np.radians(30)) * perp)
    clip = m @ np.r_[edge, 1.0]
    ndc = np.abs(clip[:2] / clip[3]).max()
    assert np.isclose((1 - ndc) * 256, 3.0, atol=1e-6)


def test_spheres_in_frusta_is_the_spatial_graph_test():
    from prepass.scene.spatial import SpatialGraph

    rng = np.random.default_rng(7)
    c = rng.uniform(-6, 6, (400, 3))
    r = rng.uniform(0.05, 1.0, 400)
    g = SpatialGraph(c, r, accel="brute")
    m, _, _ = spot_matrix([0, 5, 0], [0.2, -1, 0.1], np.cos(np.radians(40)), 9.0, 256, 2.0)
    from prepass.passes.shadows.projections import perspective_planes, hemisphere_planes

    planes = np.stack([perspective_planes(m, [0, 5, 0], [0.2, -1, 0.1], 9.0),
                       hemisphere_planes([1, 1, 1], -1.0, 4.0, -0.1)])
    hits = spheres_in_frusta(planes, c, r)
    for k in range(2):
        assert np.array_equal(np.flatnonzero(hits[k]), g.query_frustum(planes[k]))


def test_paraboloid_frame_is_orthonormal_and_centred():
    f = paraboloid_frame([1.0, 2.0, 3.0])
    assert np.allclose(f[:3, :3] @ f[:3, :3].T, np.eye(3)) and np.allclose(f @ [1, 2, 3, 1], [0, 0, 0, 1])


# -- percentage-closer filtering on a real depth texture ------------------------------------------------
PCF_EXPR = ("vec4f(shadow_pcf(t_2d, s_cmp, a.xy, a.z, RECT.xy, RECT.xy + RECT.zw, TEXEL, i32(a.w)), "
            "shadow_pcf_layer(t_arr, s_cmp, a.xy, 1, a.z, TEXEL, i32(a.w)), 0.0, 0.0)")
PCF_SHADER = """
#include "lib/shadows.wgsl"
const RECT = vec4f(0.25, 0.125, 0.5, 0.625);
const TEXEL: f32 = 1.0 / 16.0;
@group(0) @binding(0) var t_2d: texture_depth_2d;
@group(0) @binding(1) var t_arr: texture_depth_2d_array;
@group(0) @binding(2) var s_cmp: sampler_comparison;
@group(0) @binding(3) var<storage, read> q: array<vec4f>;
@group(0) @binding(4) var<storage, read_write> o: array<vec4f>;
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) g: vec3u) {
    if (g.x >= arrayLength(&o)) { return; }
    let a = q[g.x];
    o[g.x] = EXPR;
}
"""
FILL_SHADER = """
@group(0) @binding(0) var<storage, read> values: array<f32>;
@vertex fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4f {
    return vec4f(f32((i << 1u) & 2u) * 2.0 - 1.0, f32(i & 2u) * 2.0 - 1.0, 0.0, 1.0);
}
@fragment fn fs(@builtin(position) p: vec4f) -> @builtin(frag_depth) f32 {
    return values[u32(p.y) * 16u + u32(p.x)];
}
"""


def _bilinear_compare(depth, c, ref):
    """The comparison sampler: bilinear weights of the four texels around c (clamp to edge), each
    texel contributing 1 where ref ≥ its depth."""
    h, w = depth.shape
    x, y = c[:, 0] * w - 0.5, c[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    out = np.zeros(len(c))
    for dx, wx in ((0, 1 - fx), (1, fx)):
        for dy, wy in ((0, 1 - fy), (1, fy)):
            i = np.clip(x0 + dx, 0, w - 1).astype(int)
            j = np.clip(y0 + dy, 0, h - 1).astype(int)
            out += wx * wy * (ref >= depth[j, i])
    return out


def _pcf_ref(depth, uv, ref, radius, lo, hi, texel):
    """(2r)² taps at half-texel offsets (one tap for r = 0), each clamped into the rect."""
    a, b = lo + 0.5 * texel, hi - 0.5 * texel
    offsets = [0.0] if radius == 0 else np.arange(-radius, radius) + 0.5
    total = np.zeros(len(uv))
    for yy in offsets:
        for xx in offsets:
            total += _bilinear_compare(depth, np.clip(uv + np.array([xx, yy]) * texel, a, b), ref)
    return total / len(offsets) ** 2


def test_pcf_matches_a_numpy_comparison_filter(gpu):
    import wgpu

    from prepass.gpu.readback import read_buffer
    from prepass.shaders.compose import shader_module

    dev = gpu.device
    rng = np.random.default_rng(8)
    depth = rng.uniform(0.0, 1.0, (3, 16, 16)).astype(np.float32)  # layer 0: the 2D texture; 1–2: the array
    usage = wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.TEXTURE_BINDING
    t2d = dev.create_texture(size=(16, 16, 1), format="depth32float", usage=usage)
    tarr = dev.create_texture(size=(16, 16, 2), format="depth32float", usage=usage)
    fill = dev.create_shader_module(code=FILL_SHADER)
    pipe = dev.create_render_pipeline(layout="auto", vertex={"module": fill, "entry_point": "vs"},
                                      fragment={"module": fill, "entry_point": "fs", "targets": []},
                                      primitive={"topology": "triangle-list"},
                                      depth_stencil={"format": "depth32float", "depth_write_enabled": True,
                                                     "depth_compare": "always"})
    enc = dev.create_command_encoder()
    bufs = []
    for k, view in enumerate([t2d.create_view(), tarr.create_view(dimension="2d", base_array_layer=0,
                                                                  array_layer_count=1),
                              tarr.create_view(dimension="2d", base_array_layer=1, array_layer_count=1)]):
        b = dev.create_buffer_with_data(data=depth[k if k == 0 else k], usage=wgpu.BufferUsage.STORAGE)
        bufs.append(b)
        bg = dev.create_bind_group(layout=pipe.get_bind_group_layout(0),
                                   entries=[{"binding": 0, "resource": {"buffer": b, "offset": 0, "size": b.size}}])
        rp = enc.begin_render_pass(color_attachments=[], depth_stencil_attachment={
            "view": view, "depth_load_op": "clear", "depth_store_op": "store", "depth_clear_value": 0.0})
        rp.set_pipeline(pipe)
        rp.set_bind_group(0, bg)
        rp.draw(3, 1, 0, 0)
        rp.end()
    dev.queue.submit([enc.finish()])
    n = 3000
    q = np.c_[rng.uniform(-0.1, 1.1, (n, 2)), rng.uniform(0, 1, n), rng.integers(0, 3, n)].astype(np.float32)
    src = PCF_SHADER.replace("EXPR", PCF_EXPR)
    module = shader_module(gpu, "<pcf test>", source=src)
    cp_pipe = dev.create_compute_pipeline(layout="auto", compute={"module": module, "entry_point": "main"})
    qb = dev.create_buffer_with_data(data=q, usage=wgpu.BufferUsage.STORAGE)
    ob = dev.create_buffer(size=n * 16, usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
    sampler = gpu.caches.sampler(compare="greater-equal", mag_filter="linear", min_filter="linear",
                                 address_mode_u="clamp-to-edge", address_mode_v="clamp-to-edge")
    bg = dev.create_bind_group(layout=cp_pipe.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": t2d.create_view()},
        {"binding": 1, "resource": tarr.create_view(dimension="2d-array")},
        {"binding": 2, "resource": sampler},
        {"binding": 3, "resource": {"buffer": qb, "offset": 0, "size": qb.size}},
        {"binding": 4, "resource": {"buffer": ob, "offset": 0, "size": ob.size}}])
    enc = dev.create_command_encoder()
    cp = enc.begin_compute_pass()
    cp.set_pipeline(cp_pipe)
    cp.set_bind_group(0, bg)
    cp.dispatch_workgroups((n + 63) // 64)
    cp.end()
    dev.queue.submit([enc.finish()])
    got = read_buffer(dev, ob).reshape(n, 4).astype(np.float64)
    uv, ref, radius = q[:, :2].astype(np.float64), q[:, 2].astype(np.float64), q[:, 3].astype(int)
    t = 1 / 16
    for r in range(3):
        sel = radius == r
        want2 = _pcf_ref(depth[0].astype(np.float64), uv[sel], ref[sel], r, np.array([0.25, 0.125]),
                         np.array([0.75, 0.75]), t)
        wanta = _pcf_ref(depth[2].astype(np.float64), uv[sel], ref[sel], r, np.zeros(2), np.ones(2), t)
        e2, ea = np.abs(got[sel, 0] - want2), np.abs(got[sel, 1] - wanta)
        print(f"radius {r}: max error {e2.max():.2e} (2D, rect), {ea.max():.2e} (array layer)")
        # the GPU's bilinear weights have finite sub-texel precision (8 bits on lavapipe)
        assert e2.max() < 1.5 / 256 and ea.max() < 1.5 / 256
        assert np.abs(got[sel, 0] - want2).mean() < 0.25 / 256
    # every tap stayed inside its rect: values outside it (rows/cols not in the rect) never count
    assert (got[:, 0] >= 0).all() and (got[:, 0] <= 1).all()


def test_cube_face_matrices_in_one_batch_equal_the_faces_one_by_one():
    """The batched cube map (the atlas's per-frame path for moving point lights: 0.6 → 0.025 ms a
    light) gives every face's matrix and frustum planes as cube_face_matrix / perspective_planes."""
    from prepass.passes.shadows.projections import (
        cube_face_matrices, cube_face_matrix, face_basis, perspective_planes,
    )

    rng = np.random.default_rng(11)
    for _ in range(20):
        pos, r = rng.normal(size=3) * 10, float(rng.uniform(0.1, 100))
        size, border = int(rng.choice([16, 64, 512])), float(rng.uniform(2, 6))
        mats, planes, tan_half, near = cube_face_matrices(pos, r, size, border)
        for f in range(6):
            m, t, n = cube_face_matrix(pos, f, r, size, border)
            np.testing.assert_allclose(mats[f], m, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(planes[f], perspective_planes(m, pos, face_basis(f)[2], r), rtol=1e-10,
                                       atol=1e-10)
            assert (t, n) == (tan_half, near)
