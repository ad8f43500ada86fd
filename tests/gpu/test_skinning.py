"""GPU skinning (passes/skinning.py, shaders/passes/skinning.wgsl, scene/skin.py).

Oracles: the numpy mirror of linear blend skinning (``Mesh.posed``, scene/skin.py
skin_vertices_np) for the posed vertex buffer; and for the frames, the same scene with the
CPU-skinned vertices drawn as a rigid mesh — the same image in every renderer, within float32
rounding of the skinning (≤ 1/255 of the colour, depth within 1e-5).
"""

from __future__ import annotations

import numpy as np
import pytest

from prepass.errors import ParameterError, PrepassError
from prepass.geometry import plane, uv_sphere
from prepass.gpu.readback import read_buffer
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Mesh, Scene
from prepass.scene.mesh import VERTEX_FLOATS
from prepass.scene.skin import Skin

SIZE = (96, 72)


def rot_z(deg: float, pivot=(0.0, 0.0, 0.0)) -> np.ndarray:
    a = np.radians(deg)
    m = np.eye(4)
    m[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    p = np.asarray(pivot, np.float64)
    m[:3, 3] = p - m[:3, :3] @ p
    return m


def finger(name="finger", joints=2, scale=(0.3, 1.0, 0.3)) -> Mesh:
    """An elongated sphere (y in [-1, 1]) whose upper half follows joint ``joints - 1`` and lower
    half joint 0, blended smoothly across y in [-0.3, 0.3]."""
    m = uv_sphere(1.0, (24, 16))
    p = m.positions * np.asarray(scale, np.float32)
    n = m.normals / np.asarray(scale, np.float32)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    u = np.clip((p[:, 1] + 0.3) / 0.6, 0.0, 1.0)
    w1 = u * u * (3 - 2 * u)
    j = np.zeros((len(p), 4), np.int64)
    j[:, 1] = joints - 1
    w = np.c_[1.0 - w1, w1, np.zeros((len(p), 2))]
    w[:, 0] += 1e-6  # no row without weight
    return Mesh(p, n, m.uvs, m.tangents, m.indices, name=name, skin=Skin(j, w, joints, name=name))


def rigid_copy(mesh: Mesh) -> Mesh:
    pos, nrm, tan = mesh.posed()
    return Mesh(pos, nrm, mesh.uvs, tan, mesh.indices, name=mesh.name + "-rigid")


def scene_with(meshes, lights=True) -> Scene:
    s = Scene(ambient=(0.05, 0.05, 0.05), ev100=0.0)
    s.camera = Camera(position=(0.0, 0.5, 4.5), target=(0.0, 0.2, 0.0), fov_deg=45)
    s.add(plane((6, 6)), Material(albedo=(0.5, 0.5, 0.5)), position=(0.0, -1.05, 0.0))
    for i, m in enumerate(meshes):
        s.add(m, Material(albedo=(0.8, 0.3 + 0.2 * i, 0.2), specular=(0.5, 0.5, 0.5), power=40.0),
              position=(-1.0 + 2.0 * i, 0.0, 0.0))
    if lights:
        s.lights.add_directional((0.3, -1.0, -0.5), (1.0, 1.0, 1.0), 2.0, shadows=True)
        s.lights.add_points([(0.0, 1.5, 1.5)], [(1.0, 0.9, 0.7)], 3.0, 6.0)
    return s


def posed_pair():
    """Two skinned fingers of different palettes (2 and 3 joints) — one bent, one twisted — and
    their rigid copies."""
    a, b = finger("a"), finger("b", joints=3)
    a.set_pose([np.eye(4), rot_z(40.0)])
    tw = np.eye(4)
    tw[:3, :3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]  # 90° about y
    tw[:3, 3] = (0.2, 0.1, 0.0)
    b.set_pose([np.eye(4), np.eye(4), tw])
    return a, b


def test_the_vertex_buffer_holds_the_numpy_skinning(gpu):
    """After a frame, the skinned meshes' part of the vertex buffer equals Mesh.posed (positions to
    1e-5 of the mesh's size, unit normals and tangents to 1e-5, handedness exactly); uvs as
    uploaded. The skinned meshes come first whatever their place in the scene, and the grid of a
    dispatch wider than one row (dispatch_width) covers every vertex."""
    a, b = posed_pair()
    s = scene_with([a, b])  # the plane is the scene's first mesh
    for width in (None, 3):
        r = create_renderer("lightprepass", gpu)
        r.render(s, SIZE)  # creates the skin buffers
        r.data.skins.dispatch_width = width
        a.set_pose([np.eye(4), rot_z(41.0)])
        res = r.render(s, SIZE)
        assert res.stats["skinned_vertices"] == a.vertex_count + b.vertex_count
        buf = read_buffer(gpu.device, r.data.vertex_buffer).reshape(-1, VERTEX_FLOATS)
        first = 0
        for m in (a, b):
            i = s.meshes.index(m)
            assert r.data.mesh_ranges[i, 2] == first  # base vertex: skinned meshes first
            got = buf[first:first + m.vertex_count]
            pos, nrm, tan = m.posed()
            assert np.abs(got[:, 0:3] - pos).max() < 1e-5 * np.abs(pos).max()
            assert np.abs(got[:, 3:6] - nrm).max() < 1e-5
            assert np.abs(got[:, 8:11] - tan[:, :3]).max() < 1e-5
            assert np.array_equal(got[:, 11], tan[:, 3])
            assert np.array_equal(got[:, 6:8], m.uvs)
            first += m.vertex_count
        plane_at = int(r.data.mesh_ranges[s.meshes.index(s.meshes[0]), 2])
        assert plane_at == first


@pytest.mark.parametrize("renderer", ["lightprepass", "deferred", "forward"])
def test_a_skinned_frame_equals_the_cpu_skinned_mesh_drawn_rigid(gpu, renderer):
    """Every renderer, with a cascaded shadow map and a point light: the GPU-skinned fingers draw
    what their CPU-skinned rigid copies draw."""
    a, b = posed_pair()
    got = create_renderer(renderer, gpu).render(scene_with([a, b]), SIZE, outputs=("color", "hdr", "depth"))
    want = create_renderer(renderer, gpu).render(scene_with([rigid_copy(a), rigid_copy(b)]), SIZE,
                                                 outputs=("color", "hdr", "depth"))
    assert np.abs(got["color"].astype(int) - want["color"]).max() <= 1
    assert np.abs(got["depth"] - want["depth"]).max() < 1e-5
    covered = got["depth"] > 0
    assert np.abs(got["hdr"] - want["hdr"])[covered].max() < 0.01 * want["hdr"].max()
    assert (got["color"] != got["color"][0, 0]).any(axis=-1).mean() > 0.2  # something is drawn


def test_poses_change_frames_and_still_frames_record_nothing(gpu):
    """A pose change skins in that frame and the next (so the previous positions catch up), then
    nothing until the next change; the image follows the pose and equals a fresh renderer's."""
    a, b = posed_pair()
    s = scene_with([a, b], lights=False)
    r = create_renderer("lightprepass", gpu)
    ran = [("skinned_vertices" in r.render(s, SIZE).stats) for _ in range(3)]
    assert ran == [True, True, False]
    before = r.render(s, SIZE)["color"]
    a.set_pose([np.eye(4), rot_z(-50.0)])
    ran = [r.render(s, SIZE) for _ in range(3)]
    assert ["skinned_vertices" in x.stats for x in ran] == [True, True, False]
    assert np.abs(ran[0]["color"].astype(int) - before).max() > 20
    assert np.array_equal(ran[2]["color"], create_renderer("lightprepass", gpu).render(s, SIZE)["color"])


def test_culling_uses_the_bounds_of_the_pose(gpu):
    """A finger whose palette carries it from outside the view into it is drawn (its bounds are the
    pose's, not the bind pose's), and one carried out of the view is culled."""
    a = finger("a")
    far = np.eye(4)
    far[:3, 3] = (30.0, 0.0, 0.0)
    a.set_pose([far, far])
    s = scene_with([a], lights=False)
    r = create_renderer("lightprepass", gpu)
    res = r.render(s, SIZE)
    assert res.stats["instances"] == 1  # only the floor
    a.set_pose([np.eye(4), rot_z(30.0)])
    res = r.render(s, SIZE)
    assert res.stats["instances"] == 2
    want = create_renderer("lightprepass", gpu).render(scene_with([rigid_copy(a)], lights=False), SIZE)["color"]
    assert np.abs(res["color"].astype(int) - want).max() <= 1
    lo, hi = a.aabb
    pos = a.posed()[0]
    assert (pos >= lo).all() and (pos <= hi).all()


def test_motion_vectors_follow_the_skin(gpu):
    """A skinned finger moved 0.2 m along +X by its palette (its object still) has the velocity of
    a rigid finger moved 0.2 m by its transform — and once it stops, none (the previous positions
    caught up)."""
    def velocity(skinned: bool):
        a = finger("a")
        s = _motion_scene(a if skinned else rigid_copy(a))
        shift = np.eye(4)
        shift[:3, 3] = (0.2, 0.0, 0.0)
        if skinned:
            return velocity_of_a_change(gpu, s, lambda: a.set_pose([shift, shift]))
        return velocity_of_a_change(gpu, s, lambda: s.move([1], translations=[(-1.0 + 0.2, 0.0, 0.0)]))

    got, got_still = velocity(True)
    want, want_still = velocity(False)
    assert np.abs(want[..., 0]).max() > 1.0  # it moved by pixels
    assert np.abs(got - want).max() < 1e-2
    assert not got_still[..., :2].any() and not want_still[..., :2].any()


def test_a_skinned_mesh_can_change_its_bind_pose(gpu):
    """Mesh.set_vertices on a skinned mesh uploads its bind-pose records again: the frame equals a
    fresh renderer's."""
    a, b = posed_pair()
    s = scene_with([a, b], lights=False)
    r = create_renderer("lightprepass", gpu)
    r.render(s, SIZE)
    b.set_vertices(positions=b.positions * np.float32(0.6))
    got = r.render(s, SIZE)["color"]
    assert np.array_equal(got, create_renderer("lightprepass", gpu).render(s, SIZE)["color"])


def test_skin_errors_name_what_is_wrong():
    m = uv_sphere(1.0, (8, 6))
    v = m.vertex_count
    one = np.tile([1.0, 0.0, 0.0, 0.0], (v, 1))
    with pytest.raises(ParameterError, match=r"joints and weights must both be \(V, 4\)"):
        Skin(np.zeros((v, 3), int), one[:, :3])
    with pytest.raises(ParameterError, match="joints must be integers"):
        Skin(np.zeros((v, 4)), one)
    with pytest.raises(ParameterError, match="joint index 5 needs a palette of 6 joints, joint_count is 2"):
        Skin(np.full((v, 4), 5), one, 2)
    with pytest.raises(ParameterError, match="vertex 0 has no weight"):
        Skin(np.zeros((v, 4), int), np.zeros((v, 4)))
    with pytest.raises(ParameterError, match="weights must be finite and non-negative"):
        Skin(np.zeros((v, 4), int), -one)
    with pytest.raises(PrepassError, match="its skin has 3 rows of joints and weights, the mesh 61 vertices"):
        Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, skin=Skin(np.zeros((3, 4), int), one[:3]))
    with pytest.raises(PrepassError, match="has no skin: set_pose needs"):
        m.set_pose(np.eye(4)[None])
    skinned = Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, skin=Skin(np.zeros((v, 4), int), one, 2))
    with pytest.raises(ParameterError, match=r"the palette must be \(2, 4, 4\), got \(1, 4, 4\)"):
        skinned.set_pose(np.eye(4)[None])
    with pytest.raises(ParameterError, match="NaN or inf"):
        skinned.set_pose(np.full((2, 4, 4), np.nan))
    proj = np.tile(np.eye(4), (2, 1, 1))
    proj[1, 3, 2] = 1.0
    with pytest.raises(ParameterError, match="must be affine"):
        skinned.set_pose(proj)
    np.testing.assert_allclose(Skin(np.zeros((v, 4), int), one * 3).weights, one)  # rows normalised


def velocity_of_a_change(gpu, scene, change):
    """The velocity of the frame after ``change()`` (a first frame rendered before it) and of the
    frame after that (nothing changed in between), float64, by a fresh lightprepass renderer."""
    r = create_renderer("lightprepass", gpu)
    r.render(scene, SIZE)
    change()
    moved = r.run_frame(scene, SIZE, ("motion.velocity",))[1]["motion.velocity"].astype(np.float64)
    still = r.run_frame(scene, SIZE, ("motion.velocity",))[1]["motion.velocity"].astype(np.float64)
    return moved, still


def _motion_scene(mesh):
    from prepass.scene.camera import PhysicalCamera

    s = scene_with([mesh], lights=False)
    cam = PhysicalCamera(position=(0.0, 0.5, 4.5), target=(0.0, 0.2, 0.0), fov_deg=45, aperture=16,
                         shutter=1 / 48, iso=100)
    cam.dof = False
    s.camera = cam
    return s


def test_a_new_bind_pose_moves_only_what_changed(gpu):
    """set_vertices on a posed skinned mesh (review): the posed vertices are not overwritten by the
    bind pose, so an unchanged shape has no motion, and the frame equals a fresh renderer's."""
    a = finger("a")
    a.set_pose([np.eye(4), rot_z(40.0)])
    s = _motion_scene(a)
    r = create_renderer("lightprepass", gpu)
    for _ in range(3):
        r.render(s, SIZE)
    a.set_vertices(positions=a.positions.copy())
    ctx, raw = r.run_frame(s, SIZE, ("motion.velocity", "output.color"))
    assert not raw["motion.velocity"][..., :2].any()
    assert np.array_equal(raw["output.color"], create_renderer("lightprepass", gpu).run_frame(
        s, SIZE, ("output.color",))[1]["output.color"])


def test_a_skin_belongs_to_one_mesh_and_its_palette_reaches_the_frame(gpu):
    """Review: a Skin shared by two meshes is refused (its bounds would be the first mesh's); a
    palette set on the Skin itself bumps its mesh's version like Mesh.set_pose."""
    a = finger("a")
    with pytest.raises(PrepassError, match="skin 'a' already belongs to mesh 'a'; give each mesh its own Skin"):
        Mesh(a.positions - 10.0, a.normals, a.uvs, a.tangents, a.indices, name="b", skin=a.skin)
    s = scene_with([a], lights=False)
    r = create_renderer("lightprepass", gpu)
    before = r.render(s, SIZE)["color"]
    version = a.version
    a.skin.set_palette([np.eye(4), rot_z(-60.0)])
    assert a.version == version + 1
    got = r.render(s, SIZE)["color"]
    assert np.abs(got.astype(int) - before).max() > 20
    assert np.array_equal(got, create_renderer("lightprepass", gpu).render(s, SIZE)["color"])


def test_a_replaced_skin_redraws_bounds_and_shadows(gpu):
    """Review: mesh.skin replaced between frames — a new upload, so new culling bounds and shadow
    maps: the frame equals a fresh renderer's; a replacement of the wrong size is named."""
    a = finger("a")
    s = scene_with([a])
    r = create_renderer("lightprepass", gpu)
    r.render(s, SIZE)
    r.render(s, SIZE)
    a.skin = Skin(a.skin.joints, a.skin.weights, 2, name="new")
    a.set_pose([rot_z(90.0), rot_z(90.0)])
    got = r.render(s, SIZE)
    assert got.stats["shadows"]["cascade_updates"] > 0
    assert np.array_equal(got["color"], create_renderer("lightprepass", gpu).render(s, SIZE)["color"])
    a.skin = Skin(np.zeros((5, 4), int), np.tile([1.0, 0, 0, 0], (5, 1)))
    with pytest.raises(PrepassError, match="mesh 'a': its skin has 5 rows of joints and weights, the mesh 423 vertices"):
        r.render(s, SIZE)


def test_more_skin_errors_from_review():
    m = finger("m")
    big = np.tile(np.eye(4), (2, 1, 1))
    big[1, 0, 3] = 1e39  # finite in float64, infinite in float32
    with pytest.raises(ParameterError, match="beyond float32"):
        m.set_pose(big)
    p = uv_sphere(1.0, (8, 6))
    with pytest.raises(PrepassError, match="skin must be a prepass Skin"):
        Mesh(p.positions, p.normals, p.uvs, p.tangents, p.indices, skin=(np.zeros((61, 4)), np.ones((61, 4))))


def test_integration_review_fixes(gpu):
    """Integration review: colours that come with set_vertices reach a skinned and a morphed mesh (the
    deformation pass writes the whole vertex); an unchanged palette (a blend or pose repeated) bumps
    nothing, so the next frame skins nothing and redraws no shadow map; a frame that fails after its
    upload leaves nothing stale — the next frames equal a fresh renderer's, shadows included."""
    from prepass.errors import ParameterError

    from .test_morph import blob

    for mesh in (finger("f"), blob("b")):
        s = scene_with([mesh])
        r = create_renderer("lightprepass", gpu)
        r.render(s, SIZE)
        mesh.colors = np.tile([1.0, 0.1, 0.1, 1.0], (mesh.vertex_count, 1))
        mesh.set_vertices(positions=mesh.positions)
        assert np.array_equal(r.render(s, SIZE)["color"], create_renderer("lightprepass", gpu).render(s, SIZE)["color"])

    a, b = posed_pair()
    s = scene_with([a, b])
    r = create_renderer("lightprepass", gpu)
    for _ in range(3):
        r.render(s, SIZE)
    version = a.version
    a.set_pose(a.skin.palette.copy())  # the same palette
    assert a.version == version
    res = r.render(s, SIZE)
    assert "skinned_vertices" not in res.stats and res.stats["shadows"]["cascade_updates"] == 0

    for failures in (1, 2):
        r = create_renderer("lightprepass", gpu)
        r.render(s, SIZE)
        a.set_pose([np.eye(4), rot_z(10.0 * failures + 5.0)])
        for _ in range(failures):
            with pytest.raises(ParameterError):
                r.run_frame(s, SIZE, ("no-such-target",))
        got = r.render(s, SIZE)["color"]
        assert np.array_equal(got, create_renderer("lightprepass", gpu).render(s, SIZE)["color"]), failures


def test_last_review_fixes(gpu):
    """A palette or morph weights edited in place and handed back still reach the frame; a failed
    frame leaves no motion state behind — the retry's motion vectors equal those of the same frame
    drawn without the failure."""
    from prepass.errors import ParameterError

    from .test_morph import blob

    a = finger("a")
    s = scene_with([a])
    r = create_renderer("lightprepass", gpu)
    r.render(s, SIZE)
    a.skin.palette[1] = rot_z(50.0)
    a.set_pose(a.skin.palette)
    want = create_renderer("lightprepass", gpu).render(scene_with([rigid_copy(a)]), SIZE)["color"]
    assert np.abs(r.render(s, SIZE)["color"].astype(int) - want).max() <= 1
    b = blob("b")
    s = scene_with([b])
    r = create_renderer("lightprepass", gpu)
    r.render(s, SIZE)
    b.morph.weights[:] = (0.9, 0.5)
    b.set_morph_weights(b.morph.weights)
    assert np.array_equal(r.render(s, SIZE)["color"], create_renderer("lightprepass", gpu).render(s, SIZE)["color"])

    def velocity(fail: bool):
        m = finger("m")
        sc = _motion_scene(m)
        sc.add(uv_sphere(0.3, (12, 8)), position=(1.0, 0.0, 0.0))
        rr = create_renderer("lightprepass", gpu)
        rr.render(sc, SIZE)
        m.set_pose([np.eye(4), rot_z(30.0)])
        sc.move([2], translations=[(1.2, 0.0, 0.0)])
        if fail:
            with pytest.raises(ParameterError):
                rr.run_frame(sc, SIZE, ("no-such-target",))
        return rr.run_frame(sc, SIZE, ("motion.velocity",))[1]["motion.velocity"]

    got, want = velocity(True), velocity(False)
    assert np.abs(want).max() > 0.5 and np.array_equal(got, want)


@pytest.mark.parametrize("kind", ["skinned", "morphed"])
@pytest.mark.parametrize("how", ["camera", "cut"])
def test_a_cut_gives_deformed_meshes_no_motion(gpu, kind, how):
    """A pose changed across a cut (another camera object, or Renderer.cut()) is no motion: the
    velocities are 0 and the frame equals a fresh renderer's (found in review: the skin's previous
    positions kept the last shot's pose — 12 px of blur)."""
    from prepass.geometry import uv_sphere
    from prepass.scene import Mesh, PhysicalCamera
    from prepass.scene.morph import Morph

    def cam():
        c = PhysicalCamera(position=(0.0, 0.5, 4.5), target=(0.0, 0.2, 0.0), fov_deg=45, aperture=16,
                           shutter=1 / 48, iso=100)
        c.dof = False
        return c
    if kind == "skinned":
        mesh = finger("a")
    else:
        m = uv_sphere(0.6, (24, 16))
        shift = np.zeros((1, m.vertex_count, 3))
        shift[0, :, 0] = 0.3
        mesh = Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, name="m", morph=Morph(shift, weights=[0.0]))
    s = scene_with([mesh], lights=False)
    s.ambient = (3000, 3000, 3000)
    s.camera = cam()
    r = create_renderer("lightprepass", gpu)
    r.render(s, (96, 72))
    if kind == "skinned":
        mesh.set_pose([np.eye(4), rot_z(40.0)])
    else:
        mesh.set_morph_weights([1.0])
    if how == "camera":
        s.camera = cam()
    else:
        r.cut()
    _, raw = r.run_frame(s, (96, 72), ("motion.velocity", "motion.hdr"))
    want = create_renderer("lightprepass", gpu).run_frame(s, (96, 72), ("motion.hdr",))[1]
    assert np.abs(raw["motion.velocity"].astype(np.float64)).max() == 0.0
    assert np.array_equal(raw["motion.hdr"], want["motion.hdr"])
