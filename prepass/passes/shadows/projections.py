"""Shadow-map projections in numpy: the matrices the shadow passes render with, the planes of
each map's frustum (for the SpatialGraph), and numpy mirrors of the lookups of lib/shadows.wgsl
(cube faces, paraboloid projection) for the tests.

Every map stores "larger = nearer the light" (see lib/shadows.wgsl):

* spot lights and cube faces: a reverse-Z perspective, depth = near / z (z the distance along the
  map's axis); the field of view is widened so that a band of ``border`` texels lies outside the
  cone (spot) or the 90° face (cube), where PCF taps may land without leaving the tile;
* dual paraboloids: p = d.xy / (1 + d.z) for unit directions d of a hemisphere, the tile spanning
  p ∈ [−s, s] with s = 1 / (1 − 2·border/size) (> 1: the rim has a band of ``border`` texels of the
  other hemisphere), depth = near / distance;
* cascades: orthographic boxes (see csm.py).

All matrices are float64, column vectors (``M @ v``), world space; the passes multiply them by the
inverse view matrix each frame so the shaders work in view space.
"""

from __future__ import annotations

import numpy as np

#: cube faces (forward f, up u); right r = f × u. Index = lib/shadows.wgsl cube_face.
CUBE_FACES = (
    ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
)

#: the axis of every point light's dual-paraboloid frame: hemisphere 0 looks up (+Y), 1 down
PARABOLOID_AXIS = np.array([0.0, 1.0, 0.0])

#: near plane of point/spot shadow maps as a fraction of the light's range. The maps store near/z
#: (near/distance) in float32, whose relative precision does not depend on near, so it can be
#: small: casters and receivers nearer the light than this are clipped or read as lit (0.01 lost
#: every caster within 1 m of a light of range 100: found in review)
NEAR_FRACTION = 1e-4


def face_basis(face: int) -> np.ndarray:
    """(3, 3) rows r, u, f of cube face ``face``."""
    f, u = (np.asarray(x) for x in CUBE_FACES[face])
    return np.stack([np.cross(f, u), u, f])


def border_scale(size: int, border: float) -> float:
    """Factor widening a map whose edge must lie ``border`` texels outside its nominal coverage:
    1 / (1 − 2·border/size)."""
    return 1.0 / (1.0 - 2.0 * border / float(size))


def camera_frame(position, rows) -> np.ndarray:
    """World → frame matrix whose rows are the frame's x, y, z axes (origin at ``position``)."""
    m = np.eye(4)
    m[:3, :3] = rows
    m[:3, 3] = -np.asarray(rows) @ np.asarray(position, np.float64)
    return m


def look_basis(forward) -> np.ndarray:
    """Rows (right, up, −forward) of a right-handed camera looking along ``forward`` (up: +Y,
    or +Z when forward is within 0.1° of ±Y)."""
    f = np.asarray(forward, np.float64)
    f = f / np.linalg.norm(f)
    up = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.99999 else np.array([0.0, 0.0, 1.0])
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return np.stack([r, u, -f])


def perspective(tan_half: float, near: float) -> np.ndarray:
    """Square reverse-Z infinite perspective: x/(z·tan), y/(z·tan), depth near/z (z = −z_view)."""
    m = np.zeros((4, 4))
    m[0, 0] = m[1, 1] = 1.0 / tan_half
    m[2, 3] = near
    m[3, 2] = -1.0
    return m


def spot_matrix(position, direction, outer_cos: float, light_range: float, size: int, border: float):
    """(world → clip, tan of the half field of view, near) of a spot light's map."""
    outer = np.arccos(np.clip(outer_cos, -1.0, 1.0))
    tan_half = float(np.tan(min(outer, np.radians(85.0)))) * border_scale(size, border)
    near = NEAR_FRACTION * float(light_range)
    view = camera_frame(position, look_basis(direction))
    return perspective(tan_half, near) @ view, tan_half, near


def cube_face_matrix(position, face: int, light_range: float, size: int, border: float):
    """(world → clip, tan half fov, near) of cube face ``face`` of a point light's map."""
    b = face_basis(face)
    rows = np.stack([b[0], b[1], -b[2]])  # camera x = r, y = u, looks down −z = f
    tan_half = border_scale(size, border)
    near = NEAR_FRACTION * float(light_range)
    return perspective(tan_half, near) @ camera_frame(position, rows), tan_half, near


#: (6, 3, 3) rows of each cube face's camera: x = r, y = u, looking down −z = f (cube_face_matrix)
_CUBE_ROWS = np.stack([np.stack([b[0], b[1], -b[2]]) for b in (face_basis(f) for f in range(6))])


def cube_face_matrices(position, light_range: float, size: int, border: float):
    """All six faces of a point light's cube map at once: ((6, 4, 4) world → clip, (6, 6, 4)
    frustum planes — the four sides, the near plane and a far plane at the range, as
    perspective_planes gives them —, tan of the half field of view, near). The same matrices and
    planes as cube_face_matrix / perspective_planes face by face, in one batch (a moving shadowed
    point light paid ~0.6 ms of scalar numpy a frame for them: found in review)."""
    c = np.asarray(position, np.float64)
    tan_half = border_scale(size, border)
    near = NEAR_FRACTION * float(light_range)
    view = np.zeros((6, 4, 4))
    view[:, :3, :3] = _CUBE_ROWS
    view[:, :3, 3] = -_CUBE_ROWS @ c
    view[:, 3, 3] = 1.0
    mats = perspective(tan_half, near) @ view
    r0, r1, r2, r3 = (mats[:, k] for k in range(4))
    # frustum_planes' left, right, bottom, top and z ≤ w (near); its z ≥ 0 plane vanishes (infinite far)
    raw = np.stack([r3 + r0, r3 - r0, r3 + r1, r3 - r1, r3 - r2], axis=1)  # (6, 5, 4)
    raw /= np.linalg.norm(raw[..., :3], axis=-1, keepdims=True)
    forward = -_CUBE_ROWS[:, 2]  # each face's axis f
    far = np.concatenate([-forward, (float(light_range) + forward @ c)[:, None]], axis=1)
    return mats, np.concatenate([raw, far[:, None]], axis=1), tan_half, near


def paraboloid_frame(position) -> np.ndarray:
    """World → light frame of a point light's dual-paraboloid map: z along PARABOLOID_AXIS."""
    z = PARABOLOID_AXIS
    x = np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    return camera_frame(position, np.stack([x, y, z]))


def paraboloid_scale(size: int, border: float) -> float:
    return border_scale(size, border)


def paraboloid_min_cos(scale: float) -> float:
    """Cosine to the axis of the directions at the rim |p| = s of a paraboloid tile, minus a
    margin: geometry below it is clipped when the hemisphere is drawn."""
    return (1.0 - scale * scale) / (1.0 + scale * scale) - 0.05


# -- frustum planes (rows nx, ny, nz, d; inside where n·x + d ≥ 0) -------------------------------------
def _far_plane(position, axis, distance) -> np.ndarray:
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    return np.r_[-a, distance + a @ np.asarray(position, np.float64)]


def perspective_planes(matrix, position, axis, light_range) -> np.ndarray:
    """(6, 4) planes of a spot/cube-face map: the four sides and near of ``matrix`` (a reverse-Z
    infinite perspective has no far plane) plus a far plane at the light's range."""
    from ...scene.spatial import frustum_planes

    p = frustum_planes(matrix)
    return np.vstack([p, _far_plane(position, axis, light_range)])[:6]


def hemisphere_planes(position, axis_sign: float, light_range: float, min_cos: float) -> np.ndarray:
    """(6, 4) planes bounding one hemisphere of a dual-paraboloid map: the hemisphere's plane
    (moved by the rim margin) and the five faces of the box of the light's range on that side."""
    c = np.asarray(position, np.float64)
    a = PARABOLOID_AXIS * axis_sign
    r = float(light_range)
    planes = [np.r_[a, -a @ c + (-min_cos) * r]]  # a·(x − c) ≥ min_cos·r (min_cos < 0)
    others = [np.array(v, np.float64) for v in np.eye(3) if abs(np.dot(v, a)) < 0.5]
    for v in others:
        planes.append(np.r_[v, -(v @ c) + r])
        planes.append(np.r_[-v, (v @ c) + r])
    planes.append(_far_plane(c, a, r))
    return np.array(planes)


def spheres_in_frusta(planes: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(T, M) bool: sphere m is not entirely outside any plane of frustum t — the test of
    ``SpatialGraph.query_frustum`` (n·c + d + r ≥ 0 for every plane), for T frusta at once.
    ``planes`` (T, P, 4) (pad with (0, 0, 0, 1) rows), ``centres`` (M, 3), ``radii`` (M,)."""
    planes = np.asarray(planes, np.float64)
    if planes.size == 0 or len(radii) == 0:
        return np.zeros((planes.shape[0] if planes.ndim == 3 else 0, len(radii)), bool)
    d = np.einsum("tpk,mk->tpm", planes[..., :3], np.asarray(centres, np.float64)) + planes[..., 3:4]
    return (d + np.asarray(radii, np.float64)[None, None, :] >= 0.0).all(axis=1)
