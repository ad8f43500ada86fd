"""Morph targets on the GPU (scene/morph.py, passes/skinning.py, shaders/passes/skinning.wgsl).

Oracles: the numpy mirror (``Mesh.posed``: scene/morph.py morph_vertices_np, then skinning) for
the posed vertex buffer; the same scene with the CPU-deformed vertices drawn as a rigid mesh for
the frames (every renderer, ≤ 1/255); the velocity of the same displacement made by the object's
transform.
"""

from __future__ import annotations

import numpy as np
import pytest

from prepass.errors import ParameterError, PrepassError
from prepass.geometry import uv_sphere
from prepass.gpu.readback import read_buffer
from prepass.renderers import create_renderer
from prepass.scene import Mesh
from prepass.scene.mesh import VERTEX_FLOATS
from prepass.scene.morph import Morph
from prepass.scene.skin import Skin

from .test_skinning import SIZE, finger, rigid_copy, rot_z, scene_with


def blob(name="blob", skin=False) -> Mesh:
    """A sphere with two targets: 'stretch' (y × 1.6, normals following) and 'bulge' (a bump
    along +x); with ``skin``, the finger's skin as well."""
    m = finger(name) if skin else uv_sphere(0.6, (24, 16))
    p = m.positions.astype(np.float64)
    stretch = np.zeros_like(p)
    stretch[:, 1] = 0.6 * p[:, 1]
    bump = np.exp(-8.0 * ((p[:, 1]) ** 2 + (p[:, 2]) ** 2))[:, None] * np.array([0.5, 0.0, 0.0]) * (p[:, :1] > 0)
    n = m.normals.astype(np.float64)
    dn = np.zeros_like(n)
    dn[:, 1] = -0.3 * n[:, 1]  # a stretched sphere's normals lean towards the equator
    dt = np.zeros_like(n)
    dt[:, 2] = 0.1
    morph = Morph([stretch, bump], normals=[dn, np.zeros_like(n)], tangents=[dt, np.zeros_like(n)], name=name)
    own = Skin(m.skin.joints, m.skin.weights, m.skin.joint_count, name=name) if skin else None  # a skin is one mesh's
    return Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, name=name, skin=own, morph=morph)


def test_the_vertex_buffer_holds_the_numpy_morph(gpu):
    """A morphed mesh and a morphed and skinned one: their part of the vertex buffer equals
    Mesh.posed (positions to 1e-5 of the size, normals and tangents to 1e-5)."""
    a, b = blob("a"), blob("b", skin=True)
    a.set_morph_weights([0.7, 1.0])
    b.set_morph_weights([0.3, 0.5])
    b.set_pose([np.eye(4), rot_z(35.0)])
    s = scene_with([a, b])
    r = create_renderer("lightprepass", gpu)
    res = r.render(s, SIZE)
    assert res.stats["skinned_vertices"] == a.vertex_count + b.vertex_count
    buf = read_buffer(gpu.device, r.data.vertex_buffer).reshape(-1, VERTEX_FLOATS)
    first = 0
    for m in (a, b):
        got = buf[first:first + m.vertex_count]
        pos, nrm, tan = m.posed()
        assert np.abs(pos - m.positions).max() > 0.1  # it moved
        assert np.abs(got[:, 0:3] - pos).max() < 1e-5 * np.abs(pos).max()
        assert np.abs(got[:, 3:6] - nrm).max() < 1e-5
        assert np.abs(got[:, 8:11] - tan[:, :3]).max() < 1e-5
        assert np.array_equal(got[:, 11], tan[:, 3])
        first += m.vertex_count


@pytest.mark.parametrize("renderer", ["lightprepass", "deferred", "forward"])
def test_a_morphed_frame_equals_the_cpu_morphed_mesh_drawn_rigid(gpu, renderer):
    a, b = blob("a"), blob("b", skin=True)
    a.set_morph_weights([1.0, 0.6])
    b.set_morph_weights([0.5, 1.0])
    b.set_pose([np.eye(4), rot_z(-30.0)])
    got = create_renderer(renderer, gpu).render(scene_with([a, b]), SIZE, outputs=("color", "depth"))
    want = create_renderer(renderer, gpu).render(scene_with([rigid_copy(a), rigid_copy(b)]), SIZE,
                                                 outputs=("color", "depth"))
    assert np.abs(got["color"].astype(int) - want["color"]).max() <= 1
    assert np.abs(got["depth"] - want["depth"]).max() < 1e-5
    base = create_renderer(renderer, gpu).render(scene_with([blob("a"), blob("b", skin=True)]), SIZE)["color"]
    assert np.abs(got["color"].astype(int) - base).max() > 30  # the weights changed the picture


def test_weights_change_frames_bounds_and_motion(gpu):
    """A weight change re-poses (that frame and the next, then nothing); a target that carries the
    mesh out of its base box is drawn (the bounds are the weights'); a target that translates the
    mesh by 0.2 m has the velocity of the same translation made by the transform, and none once
    the weights stop changing."""
    from .test_skinning import _motion_scene, velocity_of_a_change

    m = uv_sphere(0.6, (24, 16))
    far = np.zeros((1, m.vertex_count, 3))
    far[0, :, 0] = 30.0
    a = Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, name="a", morph=Morph(far, weights=[1.0]))
    lo, hi = a.aabb
    assert lo[0] >= 29.0 and (a.posed()[0] <= hi + 1e-4).all()
    s = scene_with([a], lights=False)
    r = create_renderer("lightprepass", gpu)
    assert r.render(s, SIZE).stats["instances"] == 1  # morphed out of the view: culled
    a.set_morph_weights([0.0])
    ran = [r.render(s, SIZE) for _ in range(3)]
    assert [x.stats["instances"] for x in ran] == [2, 2, 2]
    assert ["skinned_vertices" in x.stats for x in ran] == [True, True, False]

    shift = np.zeros((1, m.vertex_count, 3))
    shift[0, :, 0] = 0.2

    def velocity(morphed: bool):
        b = Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, name="b", morph=Morph(shift))
        sc = _motion_scene(b if morphed else Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices))
        if morphed:
            return velocity_of_a_change(gpu, sc, lambda: b.set_morph_weights([1.0]))
        return velocity_of_a_change(gpu, sc, lambda: sc.move([1], translations=[(-1.0 + 0.2, 0.0, 0.0)]))

    got, got_still = velocity(True)
    want, _ = velocity(False)
    assert np.abs(want[..., 0]).max() > 1.0
    assert np.abs(got - want).max() < 1e-2
    assert not got_still[..., :2].any()


def test_morph_errors_name_what_is_wrong():
    m = uv_sphere(1.0, (8, 6))
    v = m.vertex_count
    with pytest.raises(ParameterError, match=r"positions must be \(targets, vertices, 3\)"):
        Morph(np.zeros((v, 3)))
    with pytest.raises(ParameterError, match=r"normals must be \(2, 61, 3\)"):
        Morph(np.zeros((2, v, 3)), normals=np.zeros((1, v, 3)))
    with pytest.raises(ParameterError, match="NaN or inf"):
        Morph(np.full((1, v, 3), 1e39))
    with pytest.raises(ParameterError, match="2 weights needed, got 3"):
        Morph(np.zeros((2, v, 3)), weights=[0, 1, 0])
    with pytest.raises(ParameterError, match="weights must be finite"):
        Morph(np.zeros((2, v, 3)), weights=[0, np.inf])
    with pytest.raises(PrepassError, match="its morph targets have 3 vertices, the mesh 61"):
        Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, morph=Morph(np.zeros((1, 3, 3))))
    with pytest.raises(PrepassError, match="morph must be a prepass Morph"):
        Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, morph=np.zeros((1, v, 3)))
    with pytest.raises(PrepassError, match="has no morph targets: set_morph_weights needs"):
        m.set_morph_weights([1.0])
    a = Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, name="a", morph=Morph(np.zeros((1, v, 3))))
    with pytest.raises(PrepassError, match="already belongs to mesh 'a'"):
        Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, morph=a.morph)
    version = a.version
    a.morph.set_weights([0.5])
    assert a.version == version + 1


def _morph_asset(node_weights=None, mesh_weights=None, nodes=1):
    """A triangle with two morph targets (POSITION offsets; the second with NORMAL offsets), drawn by
    ``nodes`` nodes, and an animation "grow" driving node 0's weights (0, 0) → (1, 0.5) over 1 s."""
    from tests.unit.test_gltf import TRI, _load, _triangle

    b = _triangle()
    nrm = b.accessor(np.tile([0.0, 0.0, 1.0], (3, 1)).astype(np.float32), 5126, "VEC3")
    b.doc["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = nrm
    d1 = b.accessor(np.array([[0, 0, 0], [0.5, 0, 0], [0, 0, 0]], np.float32), 5126, "VEC3", bounds=True)
    d2 = b.accessor(np.array([[0, 0, 0], [0, 0, 0], [0, 0.8, 0.2]], np.float32), 5126, "VEC3", bounds=True)
    n2 = b.accessor(np.array([[0, 0, 0], [0, 0, 0], [0.3, 0, 0]], np.float32), 5126, "VEC3")
    b.doc["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": d1}, {"POSITION": d2, "NORMAL": n2}]
    if mesh_weights is not None:
        b.doc["meshes"][0]["weights"] = mesh_weights
    b.doc["nodes"] = [{"mesh": 0, "translation": [0, 0, 0]} for _ in range(nodes)]
    if node_weights is not None:
        b.doc["nodes"][0]["weights"] = node_weights
    b.doc["scenes"] = [{"nodes": list(range(nodes))}]
    t = b.accessor(np.array([[0.0], [1.0]], np.float32), 5126, "SCALAR", bounds=True)
    v = b.accessor(np.array([[0.0], [0.0], [1.0], [0.5]], np.float32), 5126, "SCALAR")
    b.doc["animations"] = [{"name": "grow", "samplers": [{"input": t, "output": v, "interpolation": "LINEAR"}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]
    assert TRI.shape == (3, 3)
    return _load(b.finish())


def test_gltf_morph_targets_load_default_weights_and_animate(gpu):
    """glTF morph targets (glTF 2.0 §3.7.2.2): the loader decodes the offsets (positions and the
    file's normals), the node's weights (else the mesh's) are the rest weights, a node drawing a
    shared mesh gets a Mesh of its own, a "weights" channel sets them at any time (LINEAR), and
    the frames equal the CPU-morphed mesh drawn rigid."""
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    asset = _morph_asset(node_weights=[0.0, 1.0], mesh_weights=[1.0, 0.0], nodes=2)
    prim = asset.meshes[0][0]
    assert prim.morph_positions.shape == (2, 3, 3) and prim.morph_normals.shape == (2, 3, 3)
    np.testing.assert_allclose(prim.morph_positions[0, 1], [0.5, 0, 0])
    scene = Scene()
    added = add_gltf(scene, asset)
    player = added["player"]
    (n0, m0), (n1, m1) = player.morphed
    assert (n0, n1) == (0, 1) and m0 is not m1
    np.testing.assert_allclose(m0.morph.weights, [0.0, 1.0])  # the node's
    np.testing.assert_allclose(m1.morph.weights, [1.0, 0.0])  # the mesh's
    player.pose("grow", 0.5)
    np.testing.assert_allclose(m0.morph.weights, [0.5, 0.25])
    np.testing.assert_allclose(m1.morph.weights, [1.0, 0.0])  # not driven: at rest
    pos = m0.posed()[0]
    np.testing.assert_allclose(pos, [[0, 0, 0], [1.25, 0, 0], [0, 1.2, 0.05]], atol=1e-6)
    v = m1.version
    player.pose("grow", 0.75)
    assert m1.version == v  # an undriven mesh keeps its version (nothing to redraw)
    player.rest()
    np.testing.assert_allclose(m0.morph.weights, [0.0, 1.0])


def test_gltf_morphed_frame_equals_the_cpu_morph(gpu):
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Camera, Scene

    def frame(rigid: bool, t=0.8):
        scene = Scene(ambient=(0.3, 0.3, 0.3), ev100=0.0)
        scene.camera = Camera(position=(0.5, 0.5, 3.0), target=(0.5, 0.5, 0.0), fov_deg=45)
        scene.lights.add_directional((0.2, -0.3, -1.0), (1, 1, 1), 2.0)
        added = add_gltf(scene, _morph_asset())
        added["player"].pose("grow", t)
        if rigid:
            for i, m in enumerate(scene.meshes):
                if m.morph is not None:
                    scene.meshes[i] = rigid_copy(m)
        return create_renderer("lightprepass", gpu).render(scene, SIZE)["color"]

    got, want = frame(False), frame(True)
    assert np.abs(got.astype(int) - want).max() <= 1
    assert (got[..., :3] > 40).any()
    assert (np.abs(got.astype(int) - frame(False, 0.0)) > 40).any()  # the weights moved the triangle


def test_review_fixes_for_morph_targets(gpu, caplog):
    """Review: the per-target offset ranges are made once (weights only re-weigh them) and equal a
    brute-force bound; too many (vertex, target) pairs for one storage binding are a named error; a
    glTF primitive without NORMAL gets normal offsets that make each target's flat normals its own;
    the asset's bounds (the default camera's framing) include its morph weights; targets of other
    attributes are named in a warning and make no morph."""
    import logging

    from prepass.errors import ParameterError
    from tests.unit.test_gltf import _load, _triangle

    a = blob("a", skin=True)
    a.set_morph_weights([0.5, -0.7])
    lo, hi = a.aabb
    cache = a.morph._range_cache
    a.set_morph_weights([1.0, 0.3])
    lo2, hi2 = a.aabb
    assert a.morph._range_cache is cache  # the same ranges, re-weighed
    pos = a.posed()[0]
    assert (pos >= lo2 - 1e-5).all() and (pos <= hi2 + 1e-5).all() and not np.allclose(lo, lo2)

    m = uv_sphere(0.6, (24, 16))
    many = Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, morph=Morph(np.zeros((8, m.vertex_count, 3))))
    s = scene_with([many], lights=False)
    r = create_renderer("lightprepass", gpu)
    r.data.binding_limit = 131072  # holds the records (96 B a vertex), not 8 targets' offsets (384 B)
    with pytest.raises(ParameterError, match=r"\(morphed vertex, morph target\) pairs"):
        r.render(s, SIZE)

    b = _triangle()  # no NORMAL: flat normals generated; the target lifts vertex 2 out of the plane
    d = b.accessor(np.array([[0, 0, 0], [0, 0, 0], [0, 0, 1.0]], np.float32), 5126, "VEC3", bounds=True)
    b.doc["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": d}]
    b.doc["meshes"][0]["weights"] = [1.0]
    asset = _load(b.finish())
    prim = asset.meshes[0][0]
    from prepass.assets.gltf_scene import add_gltf
    from prepass.geometry.tangents import compute_vertex_normals
    from prepass.scene import Scene

    sc = Scene()
    mesh = add_gltf(sc, asset)["player"].morphed[0][1]
    p, n, _ = mesh.posed()
    want = compute_vertex_normals(p.astype(np.float64), mesh.indices.reshape(-1, 3))
    np.testing.assert_allclose(n, want, atol=1e-6)
    assert prim.morph_normals is not None and np.abs(n - mesh.normals).max() > 0.3
    lo, hi = asset.bounds
    assert hi[2] >= 1.0 - 1e-6  # the framing sees the morphed shape

    b = _triangle()
    uv = b.accessor(np.zeros((3, 2), np.float32), 5126, "VEC2")
    duv = b.accessor(np.ones((3, 2), np.float32), 5126, "VEC2")
    b.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = uv
    b.doc["meshes"][0]["primitives"][0]["targets"] = [{"TEXCOORD_0": duv}]
    with caplog.at_level(logging.WARNING, logger="prepass.gltf"):
        asset = _load(b.finish())
    assert "morph targets of TEXCOORD_0 are not applied" in caplog.text
    assert asset.meshes[0][0].morph_positions is None


def test_pose_blend_mixes_morph_weights():
    """pose_blend: morph weights are the weighted means of each animation's (rest weights where an
    animation does not drive the node)."""
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    asset = _morph_asset(node_weights=[0.0, 1.0])
    player = add_gltf(Scene(), asset)["player"]
    (_, m0), = player.morphed
    player.pose_blend([("grow", 1.0, 1.0), ("grow", 0.0, 3.0)], loop=False)  # (1, 0.5) and (0, 0)
    np.testing.assert_allclose(m0.morph.weights, [0.25, 0.125], atol=1e-7)


def test_gltf_morph_targets_of_positions_only_get_a_tangent_offset_each():
    """A primitive with NORMAL, no TANGENT and several POSITION-only targets (Blender without
    shape-key normals): every target gets its generated tangent offsets, and the asset adds to a
    scene (found in review: only the first target got them, and add_gltf failed with "tangents must
    be (2, 3, 3), got (1, 3, 3)")."""
    from prepass import Scene
    from prepass.assets.gltf_scene import add_gltf
    from prepass.geometry.tangents import compute_tangents
    from tests.unit.test_gltf import _load, _triangle

    b = _triangle()
    prim = b.doc["meshes"][0]["primitives"][0]
    prim["attributes"]["NORMAL"] = b.accessor(np.tile([0.0, 0.0, 1.0], (3, 1)).astype(np.float32), 5126, "VEC3")
    prim["attributes"]["TEXCOORD_0"] = b.accessor(np.array([[0, 0], [1, 0], [0, 1]], np.float32), 5126, "VEC2")
    offsets = [np.array([[0, 0, 0], [0.5, 0.4, 0], [0, 0, 0]], np.float32),
               np.array([[0, 0, 0], [0.2, -0.6, 0], [0, 0.3, 0]], np.float32)]
    prim["targets"] = [{"POSITION": b.accessor(d, 5126, "VEC3", bounds=True)} for d in offsets]
    asset = _load(b.finish())
    p = asset.meshes[0][0]
    assert p.morph_tangents is not None and p.morph_tangents.shape == (2, 3, 3)
    m = p.mesh
    base = compute_tangents(m.positions, m.normals, m.uvs, m.indices)[:, :3]
    for t in range(2):
        want = compute_tangents(m.positions + p.morph_positions[t], m.normals, m.uvs, m.indices)[:, :3] - base
        assert np.abs(want).max() > 0.01  # the target turns the tangents
        np.testing.assert_allclose(p.morph_tangents[t], want, atol=1e-6)
    add_gltf(Scene(), asset)
