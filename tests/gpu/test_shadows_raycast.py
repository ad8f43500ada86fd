"""The numpy ray-cast oracle of the shadow tests (and of docs/shadows.md's error figures), with
tests of the oracle itself.

A scene is a list of analytic primitives — a finite plane facing +Y, axis-aligned boxes,
spheres — built both as prepass meshes and as exact shapes here. ``camera_hits`` casts one ray
per pixel centre (the same centres the renderers shade: u = (x + ½)/W, v = (y + ½)/H);
``blocked`` casts shadow rays from points towards a light and says whether any primitive other
than the receiver's own lies in between (the primitives are convex, so a receiver cannot shadow
its own lit side). ``edge_distance_ok`` marks the points whose classification is the same for
every point of two rings (1 and 2 texels, in the plane perpendicular to the light ray, texel =
the shadow map's texel size at the point): the points "farther than two shadow texels from a
shadow edge".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prepass.scene import Camera, Material, Scene
from prepass.scene.mesh import Mesh


@dataclass
class Prim:
    kind: str  # "plane" (centre, size = (sx, sz), facing +Y), "box" (centre, size), "sphere" (centre, radius)
    centre: tuple
    size: object
    albedo: tuple = (0.7, 0.7, 0.7)


def grid_box(size, n: int = 1, name: str = "grid_box") -> Mesh:
    """Axis-aligned box centred on the origin whose faces are n × n grids of quads (flat normals).
    Tessellation matters to dual-paraboloid maps, whose projection bends straight edges."""
    half = np.asarray(size, np.float64) * 0.5
    faces = [((1, 0, 0), (0, 0, -1), (0, 1, 0)), ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
             ((0, 1, 0), (1, 0, 0), (0, 0, -1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
             ((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (-1, 0, 0), (0, 1, 0))]
    pos, nrm, uvs, tan, idx = [], [], [], [], []
    g = np.linspace(-1.0, 1.0, n + 1)
    a, b = np.meshgrid(g, g, indexing="ij")
    for nn, uu, vv in faces:
        nn, uu, vv = (np.asarray(x, np.float64) for x in (nn, uu, vv))
        p = (nn * half)[None] + a.reshape(-1, 1) * (uu * half) + b.reshape(-1, 1) * (vv * half)
        base = sum(len(x) for x in pos)
        pos.append(p)
        nrm.append(np.tile(nn, (len(p), 1)))
        uvs.append(np.stack([(a.ravel() + 1) / 2, (b.ravel() + 1) / 2], 1))
        tan.append(np.tile(np.r_[uu, 1.0], (len(p), 1)))
        i = np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]
        q = np.stack([i, i + n + 1, i + n + 2, i, i + n + 2, i + 1], -1).reshape(-1) + base
        idx.append(q)
    return Mesh(np.concatenate(pos), np.concatenate(nrm), np.concatenate(uvs), np.concatenate(tan),
                np.concatenate(idx).astype(np.uint32), name=name)


def grid_plane(size, n: int = 1) -> Mesh:
    from prepass.geometry import plane

    if n == 1:
        return plane(size)
    sx, sz = size
    g = np.linspace(-0.5, 0.5, n + 1)
    a, b = np.meshgrid(g, g, indexing="ij")
    p = np.stack([a.ravel() * sx, np.zeros(a.size), -b.ravel() * sz], 1)
    i = np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]
    q = np.stack([i, i + n + 1, i + n + 2, i, i + n + 2, i + 1], -1).reshape(-1)
    return Mesh(p, np.tile([0.0, 1.0, 0.0], (len(p), 1)), np.stack([a.ravel() + 0.5, b.ravel() + 0.5], 1),
                np.tile([1.0, 0.0, 0.0, 1.0], (len(p), 1)), q.astype(np.uint32), name="grid_plane")


#: the test scene: a plane, three boxes (one a floating slab) and a sphere
PRIMS = (
    Prim("plane", (0.0, 0.0, 0.0), (12.0, 12.0)),
    Prim("box", (-1.3, 0.5, -0.2), (1.0, 1.0, 1.0), (0.8, 0.3, 0.2)),
    Prim("box", (1.3, 1.0, -1.0), (0.6, 2.0, 0.6), (0.2, 0.6, 0.3)),
    Prim("box", (0.0, 1.7, -0.6), (1.4, 0.15, 0.7), (0.6, 0.6, 0.2)),
    Prim("sphere", (0.4, 0.7, 1.0), 0.7, (0.3, 0.3, 0.8)),
)


def build_scene(prims=PRIMS, tessellation: int = 1, camera=None) -> Scene:
    """The prims as a prepass Scene (no lights, no ambient), boxes tessellated n × n per face."""
    from prepass.geometry import uv_sphere

    scene = Scene(ambient=(0.0, 0.0, 0.0), ev100=0.0)
    scene.camera = camera or Camera(position=(3.0, 4.5, 5.5), target=(0.0, 0.4, -0.2), fov_deg=50)
    for p in prims:
        mat = Material(p.albedo, (0.0, 0.0, 0.0), 8)
        if p.kind == "plane":
            scene.add(grid_plane(p.size, tessellation), mat, position=p.centre)
        elif p.kind == "box":
            scene.add(grid_box(p.size, tessellation), mat, position=p.centre)
        else:
            scene.add(uv_sphere(p.size, (128, 64)), mat, position=p.centre)
    return scene


# -- ray casting --------------------------------------------------------------------------------------
def _hit(prim: Prim, o: np.ndarray, d: np.ndarray):
    """(t of the nearest hit ≥ 1e-7 (inf: none; 0: o is inside), t_exit, normal) of rays o + t·d."""
    c = np.asarray(prim.centre, np.float64)
    n = len(o)
    inf = np.full(n, np.inf)
    if prim.kind == "plane":
        sx, sz = prim.size
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (c[1] - o[:, 1]) / d[:, 1]
        p = o + t[:, None] * d
        ok = (t > 1e-7) & (np.abs(p[:, 0] - c[0]) <= sx / 2) & (np.abs(p[:, 2] - c[2]) <= sz / 2)
        nrm = np.tile([0.0, 1.0, 0.0], (n, 1))
        nrm = np.where((d[:, 1] > 0)[:, None], -nrm, nrm)
        return np.where(ok, t, inf), np.where(ok, t, -inf), nrm
    if prim.kind == "box":
        half = np.asarray(prim.size, np.float64) / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t1 = (c - half - o) * inv
            t2 = (c + half - o) * inv
        t1 = np.nan_to_num(t1, nan=-np.inf)
        t2 = np.nan_to_num(t2, nan=np.inf)
        lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
        t_in, t_out = lo.max(axis=1), hi.min(axis=1)
        ok = (t_in <= t_out) & (t_out > 1e-7)
        axis = lo.argmax(axis=1)
        nrm = np.zeros((n, 3))
        nrm[np.arange(n), axis] = -np.sign(d[np.arange(n), axis])
        t = np.where(ok & (t_in > 1e-7), t_in, np.where(ok, 0.0, np.inf))  # 0: the origin is inside
        return t, np.where(ok, t_out, -np.inf), nrm
    r = float(prim.size)
    oc = o - c
    b = (oc * d).sum(1)
    cc = (oc * oc).sum(1) - r * r
    disc = b * b - cc
    ok = disc >= 0
    s = np.sqrt(np.where(ok, disc, 0.0))
    t0, t1 = -b - s, -b + s
    t = np.where(t0 > 1e-7, t0, np.where(t1 > 1e-7, 0.0, np.inf))
    t = np.where(ok, t, np.inf)
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    nrm = (p - c) / r
    return t, np.where(ok, t1, -np.inf), nrm


def camera_rays(camera, size):
    """World origins and unit directions of one ray per pixel centre, (H, W, 3) each."""
    w, h = size
    view = camera.view_matrix()
    proj = camera.projection_matrix(w / h)
    inv = np.linalg.inv(proj)
    x, y = np.meshgrid((np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h)
    ndc = np.stack([x * 2 - 1, 1 - y * 2, np.ones_like(x), np.ones_like(x)], -1)
    p = ndc @ inv.T
    dv = p[..., :3] / p[..., 3:4]
    dv /= np.linalg.norm(dv, axis=-1, keepdims=True)
    inv_view = np.linalg.inv(view)
    dw = dv @ inv_view[:3, :3].T
    o = np.broadcast_to(inv_view[:3, 3], dw.shape)
    return o, dw, view, proj


def camera_hits(prims, camera, size):
    """Per pixel: hit point (H, W, 3), normal, primitive index (−1: background), reverse-Z depth."""
    o, d, view, proj = camera_rays(camera, size)
    shape = d.shape[:2]
    o2, d2 = o.reshape(-1, 3), d.reshape(-1, 3)
    best = np.full(len(d2), np.inf)
    which = np.full(len(d2), -1)
    normal = np.zeros_like(d2)
    for k, prim in enumerate(prims):
        t, _, nrm = _hit(prim, o2, d2)
        closer = t < best
        best = np.where(closer, t, best)
        which = np.where(closer, k, which)
        normal = np.where(closer[:, None], nrm, normal)
    p = o2 + np.where(np.isfinite(best), best, 0.0)[:, None] * d2
    z = (np.c_[p, np.ones(len(p))] @ view.T)[:, 2]
    depth = np.where(which >= 0, proj[2, 3] / np.maximum(-z, 1e-12), 0.0)
    return p.reshape(*shape, 3), normal.reshape(*shape, 3), which.reshape(shape), depth.reshape(shape)


def blocked(prims, points, light, exclude):
    """bool (N,): a primitive other than ``exclude`` (N,) lies between each point and the light.
    ``light``: ("directional", direction of travel) or ("point", position)."""
    kind, v = light
    v = np.asarray(v, np.float64)
    if kind == "directional":
        d = np.broadcast_to(-v / np.linalg.norm(v), points.shape)
        tmax = np.full(len(points), np.inf)
    else:
        to = v - points
        tmax = np.linalg.norm(to, axis=1)
        d = to / np.maximum(tmax, 1e-12)[:, None]
    out = np.zeros(len(points), bool)
    for k, prim in enumerate(prims):
        t, t_exit, _ = _hit(prim, points, d)
        out |= (t < tmax) & (t_exit > 1e-7) & (exclude != k)
    return out


def perpendicular_basis(d):
    """Two unit vectors ⊥ each row of d (N, 3)."""
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    helper = np.where((np.abs(d[:, 1]) < 0.9)[:, None], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    a = np.cross(d, helper)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    return a, np.cross(d, a)


def edge_distance_ok(prims, points, exclude, light, texel, centre_class, rings=((1.0, 8), (2.0, 16))):
    """bool (N,): every point of the rings (radius in texels, samples) around each point, in the
    plane ⊥ to the light ray, has the point's classification ``centre_class``."""
    kind, v = light
    d = np.broadcast_to(np.asarray(v, np.float64), points.shape) if kind == "directional" else points - v
    a, b = perpendicular_basis(np.asarray(d, np.float64))
    ok = np.ones(len(points), bool)
    for radius, n in rings:
        for ang in np.arange(n) * 2 * np.pi / n:
            off = (np.cos(ang) * a + np.sin(ang) * b) * (radius * texel)[:, None]
            ok &= blocked(prims, points + off, light, exclude) == centre_class
    return ok


# -- tests of the oracle -----------------------------------------------------------------------------------
def test_box_and_sphere_hits_by_hand():
    o = np.array([[0.0, 5.0, 0.0], [0.0, 5.0, 0.0], [3.0, 0.3, 0.0]])
    d = np.array([[0.0, -1.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]])
    t, _, n = _hit(Prim("box", (0, 0.5, 0), (1, 1, 1)), o, d)
    assert np.allclose(t, [4.0, 4.0, 2.5]) and np.allclose(n[0], [0, 1, 0]) and np.allclose(n[2], [1, 0, 0])
    t, _, n = _hit(Prim("sphere", (0, 1, 0), 0.5), o, d)
    assert np.allclose(t[:2], 3.5) and np.isinf(t[2]) and np.allclose(n[0], [0, 1, 0])
    t1, _, _ = _hit(Prim("sphere", (0, 1, 0), 0.5), np.array([[3.0, 0.5, 0.0]]), np.array([[-1.0, 0.0, 0.0]]))
    assert np.allclose(t1, 3.0)  # tangent
    t, _, _ = _hit(Prim("plane", (0, 0, 0), (2, 2)), np.array([[0.5, 1, 0.5], [3, 1, 0]]), np.array([[0, -1, 0.0]] * 2))
    assert np.allclose(t[0], 1.0) and np.isinf(t[1])


def test_blocked_by_hand():
    prims = (Prim("plane", (0, 0, 0), (10, 10)), Prim("box", (0, 1, 0), (1, 1, 1)))
    pts = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 1.5, 0.0]])
    exclude = np.array([0, 0, 1])
    assert blocked(prims, pts, ("directional", (0, -1, 0)), exclude).tolist() == [True, False, False]
    assert blocked(prims, pts, ("point", (0, 5, 0)), exclude).tolist() == [True, False, False]
    # a point inside another primitive is blocked by it
    assert blocked(prims, np.array([[0.0, 1.0, 0.0]]), ("directional", (0, -1, 0)), np.array([0])).tolist() == [True]


def test_camera_hits_match_the_renderer_depth(gpu):
    """The oracle's pixel rays are the renderer's: depth agrees to 1e-4 relative on interior pixels."""
    from prepass.renderers import create_renderer

    scene = build_scene()
    size = (160, 120)
    res = create_renderer("lightprepass", gpu).render(scene, size, ("depth",))
    _, _, which, depth = camera_hits(PRIMS, scene.camera, size)
    both = (which >= 0) & (res["depth"] > 0)
    rel = np.abs(res["depth"] - depth)[both] / depth[both]
    assert both.mean() > 0.5 and np.median(rel) < 1e-5 and (rel < 1e-3).mean() > 0.98
