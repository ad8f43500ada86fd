"""glTF animation playback (assets/gltf_animation.py): channel sampling against the spec's formulas,
node posing through the SceneTree, skinned meshes re-posed from the tree's joint matrices, the
renderer uploading re-posed meshes, and the CLI's --animation/--time."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from prepass.assets.gltf_animation import sample_channel
from prepass.errors import ParameterError

from .test_gltf import _load, _triangle


def channel(path, interpolation, times, values):
    return SimpleNamespace(node=0, path=path, interpolation=interpolation, times=np.asarray(times, np.float64),
                           values=np.asarray(values, np.float64))


def quat_y(deg):
    h = np.radians(deg) / 2
    return np.array([0.0, np.sin(h), 0.0, np.cos(h)])


def test_step_and_linear_and_clamping():
    ch = channel("translation", "LINEAR", [1.0, 3.0], [[0, 0, 0], [2, 4, -2]])
    np.testing.assert_allclose(sample_channel(ch, 2.0), [1, 2, -1])
    np.testing.assert_allclose(sample_channel(ch, 2.5), [1.5, 3, -1.5])
    np.testing.assert_allclose(sample_channel(ch, 0.0), [0, 0, 0])  # before the first key: the first value
    np.testing.assert_allclose(sample_channel(ch, 9.0), [2, 4, -2])  # after the last: the last
    st = channel("scale", "STEP", [0.0, 1.0, 2.0], [[1, 1, 1], [2, 2, 2], [3, 3, 3]])
    np.testing.assert_allclose(sample_channel(st, 0.99), [1, 1, 1])
    np.testing.assert_allclose(sample_channel(st, 1.0), [2, 2, 2])
    np.testing.assert_allclose(sample_channel(st, 1.7), [2, 2, 2])


def test_linear_rotations_slerp_along_the_shorter_arc():
    ch = channel("rotation", "LINEAR", [0.0, 1.0], [quat_y(0), quat_y(90)])
    np.testing.assert_allclose(sample_channel(ch, 0.5), quat_y(45), atol=1e-12)
    np.testing.assert_allclose(sample_channel(ch, 0.25), quat_y(22.5), atol=1e-12)
    # the same end rotation given as −q: still the 90° path, not the 270° one
    flipped = channel("rotation", "LINEAR", [0.0, 1.0], [quat_y(0), -quat_y(90)])
    q = sample_channel(flipped, 0.5)
    assert abs(abs(q @ quat_y(45)) - 1.0) < 1e-12


def test_cubic_spline_is_the_hermite_curve():
    """glTF Appendix C: p(u) = (2u³−3u²+1)p0 + (u³−2u²+u)·Δt·b0 + (−2u³+3u²)p1 + (u³−u²)·Δt·a1,
    keyframes stored (in-tangent a, value p, out-tangent b)."""
    t0, t1 = 1.0, 3.0
    p0, b0 = np.array([0.0, 1.0, 2.0]), np.array([1.0, 0.0, -1.0])
    a1, p1 = np.array([0.5, 0.5, 0.5]), np.array([4.0, 3.0, 2.0])
    vals = [np.zeros(3), p0, b0, a1, p1, np.zeros(3)]
    ch = channel("translation", "CUBICSPLINE", [t0, t1], vals)
    for u in (0.0, 0.3, 0.5, 0.9):
        dt = t1 - t0
        want = ((2 * u**3 - 3 * u**2 + 1) * p0 + (u**3 - 2 * u**2 + u) * dt * b0 + (-2 * u**3 + 3 * u**2) * p1
                + (u**3 - u**2) * dt * a1)
        np.testing.assert_allclose(sample_channel(ch, t0 + u * dt), want, atol=1e-12)
    rot = channel("rotation", "CUBICSPLINE", [0.0, 1.0], [np.zeros(4), quat_y(0), np.zeros(4), np.zeros(4),
                                                          quat_y(60), np.zeros(4)])
    q = sample_channel(rot, 0.5)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12  # rotations come out unit length


def _animated_asset():
    """A triangle on node 1 under node 0; node 0 translates (0,0,0) → (2,0,0) over 2 s (LINEAR)."""
    b = _triangle()
    b.doc["nodes"] = [{"children": [1], "translation": [0, 0, 0]}, {"mesh": 0, "translation": [0, 1, 0]}]
    b.doc["scenes"] = [{"nodes": [0]}]
    t = b.accessor(np.array([[0.0], [2.0]], np.float32), 5126, "SCALAR", bounds=True)
    v = b.accessor(np.array([[0, 0, 0], [2, 0, 0]], np.float32), 5126, "VEC3")
    b.doc["animations"] = [{"name": "slide", "samplers": [{"input": t, "output": v, "interpolation": "LINEAR"}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]}]
    return _load(b.finish())


def test_the_player_poses_nodes_and_their_subtrees():
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    base = np.eye(4)
    base[:3, 3] = (0.0, 0.0, -5.0)
    scene = Scene()
    added = add_gltf(scene, _animated_asset(), matrix=base)
    player = added["player"]
    assert player.names == ["slide"] and player.duration("slide") == 2.0
    obj = int(added["objects"][0])
    player.pose("slide", 0.5)
    np.testing.assert_allclose(scene.world[obj][:3, 3], [0.5, 1.0, -5.0], atol=1e-12)  # base · T(t) · child
    player.pose(0, 2.5)  # wraps: 0.5 s
    np.testing.assert_allclose(scene.world[obj][:3, 3], [0.5, 1.0, -5.0], atol=1e-12)
    player.pose("slide", 2.5, loop=False)  # held at the end
    np.testing.assert_allclose(scene.world[obj][:3, 3], [2.0, 1.0, -5.0], atol=1e-12)
    with pytest.raises(ParameterError, match="animation 'jump' is not in the asset; its animations: 'slide'"):
        player.pose("jump", 0.0)
    for bad in (-1.0, float("nan"), "soon"):
        with pytest.raises(ParameterError, match="animation time must be a finite number of seconds"):
            player.pose("slide", bad)


def test_a_removed_asset_takes_its_objects_and_its_player_stops():
    """remove_nodes(added["all_nodes"]) removes the asset; its player then refuses to pose instead
    of moving whatever later reuses its tree rows (before: a box added afterwards slid along)."""
    from prepass.assets.gltf_scene import add_gltf
    from prepass.geometry import box
    from prepass.scene import Scene

    scene = Scene()
    added = add_gltf(scene, _animated_asset())
    scene.remove_nodes(added["all_nodes"])
    assert scene.object_count == 0
    other = scene.add(box(), position=(0, 0, 5))
    with pytest.raises(ParameterError, match="nodes were removed from the scene"):
        added["player"].pose("slide", 1.0)
    np.testing.assert_allclose(scene.world[other][:3, 3], (0, 0, 5))
    # the objects alone: the asset's nodes stay (remove frees only nodes it made for its objects), so
    # the player still poses them and remove_nodes still removes the whole asset afterwards
    added = add_gltf(scene, _animated_asset())
    scene.remove(added["objects"])
    assert scene.tree.alive[added["all_nodes"]].all()
    added["player"].pose("slide", 1.0)
    scene.remove_nodes(added["all_nodes"])
    with pytest.raises(ParameterError, match="nodes were removed"):
        added["player"].pose("slide", 1.5)


def test_removing_an_object_keeps_a_node_it_was_given_and_another_asset_intact():
    """Scene.remove frees only the nodes it made for the objects (found in review: removing one
    primitive of asset A freed its glTF node, a second asset B reused the row, and removing A then
    took part of B with it; a user's own node given with node= was freed the same way)."""
    from prepass.assets.gltf_scene import add_gltf
    from prepass.geometry import box
    from prepass.scene import Scene

    scene = Scene()
    a = add_gltf(scene, _animated_asset())
    scene.remove(a["objects"][:1])
    b = add_gltf(scene, _animated_asset())
    assert not np.isin(b["all_nodes"], a["all_nodes"]).any()
    scene.remove_nodes(a["all_nodes"])
    assert scene.tree.alive[b["all_nodes"]].all() and scene.object_count == len(b["objects"])
    b["player"].pose("slide", 0.5)
    arm = scene.add_node(translation=(1.0, 2.0, 3.0))
    obj = scene.add(box(), node=arm)
    own = scene.add(box(), position=(0, 0, 9))
    own_node = scene.object_nodes[own]
    scene.remove([obj, own])
    assert scene.tree.alive[arm] and not scene.tree.alive[own_node]
    np.testing.assert_allclose(scene.tree.world[arm][:3, 3], (1.0, 2.0, 3.0))


def test_skinned_meshes_follow_the_joints_of_the_tree(shared_assets):
    """Fox's Walk at 0.3 s: every vertex of the skinned mesh equals linear blend skinning with the
    joints' world matrices as the SceneTree computed them (the scene's own hierarchy, not the
    player's), and differs from the rest pose."""
    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    asset = load_gltf(shared_assets / "gltf" / "Fox.gltf", max_texture_size=64)
    scene = Scene()
    added = add_gltf(scene, asset)
    (node, prim, mesh), = added["player"].skinned
    rest = mesh.posed()[0].copy()
    version = mesh.version
    added["player"].pose("Walk", 0.3)
    assert mesh.version == version + 1
    posed, normals, _ = mesh.posed()
    skin = asset.skins[asset.nodes[node].skin]
    joints_world = scene.tree.world[added["nodes"][skin.joints]]
    mats = joints_world @ skin.inverse_bind_matrices
    blend = np.einsum("vk,vkij->vij", prim.weights.astype(np.float64), mats[prim.joints.astype(np.int64)])
    want = np.einsum("vij,vj->vi", blend, np.c_[prim.mesh.positions, np.ones(len(rest))])[:, :3]
    err = np.abs(posed - want).max() / np.abs(want).max()
    assert err < 1e-6, err
    assert np.abs(posed - rest).max() > 1.0  # the legs moved (the fox is ~100 units tall)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    lo, hi = mesh.aabb  # the pose's conservative box holds every skinned vertex
    assert (posed >= lo - 1e-3).all() and (posed <= hi + 1e-3).all()
    # the skinned primitive hangs on a node of its own, among all_nodes: removing those removes it
    assert scene.object_count == 1 and len(added["all_nodes"]) == len(added["nodes"]) + 1
    scene.remove_nodes(added["all_nodes"])
    assert scene.object_count == 0 and scene.tree.count == 0


def test_a_skin_follows_its_asset_moved_through_the_tree(shared_assets):
    """Moving an asset's root node (or reparenting it under a moved group) moves its skinned mesh
    with its rigid parts: the palette is remade from the joints' tree nodes (found in review: the
    skin stayed at the file's rest transforms, before and after a pose). Drawn vertices = the
    object's world · posed vertices = joint world · inverse bind · v."""
    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    asset = load_gltf(shared_assets / "gltf" / "RiggedSimple.gltf")
    scene = Scene()
    added = add_gltf(scene, asset)
    (node, prim, mesh), = added["player"].skinned
    obj = next(o for o in range(scene.object_count) if scene.meshes[scene.mesh_ids[o]] is mesh)
    skin = asset.skins[asset.nodes[node].skin]

    def drawn():
        p = mesh.posed()[0]
        w = scene.world[obj]
        return p @ w[:3, :3].T + w[:3, 3]

    def want():
        mats = scene.tree.world[added["nodes"][skin.joints]] @ skin.inverse_bind_matrices
        blend = np.einsum("vk,vkij->vij", prim.weights.astype(np.float64), mats[prim.joints.astype(np.int64)])
        return np.einsum("vij,vj->vi", blend, np.c_[prim.mesh.positions, np.ones(prim.mesh.vertex_count)])[:, :3]

    before = drawn()
    root = added["nodes"][asset.scene_roots[0]]
    m = np.eye(4)
    m[:3, 3] = (10.0, 0.0, -2.0)
    scene.tree.set_matrices([root], [m @ scene.tree.get_local([root])[0]])
    scene.update_skins()  # what every renderer frame does
    np.testing.assert_allclose(drawn() - before, np.broadcast_to((10.0, 0.0, -2.0), before.shape), atol=1e-4)
    added["player"].pose(0, 0.3)
    np.testing.assert_allclose(drawn(), want(), atol=1e-4)
    group = scene.add_node(translation=(0.0, 5.0, 0.0))
    scene.tree.reparent([root], [group])
    scene.update_skins()
    np.testing.assert_allclose(drawn(), want(), atol=1e-4)
    assert want()[:, 1].mean() > before[:, 1].mean() + 4.0
    version = mesh.version
    scene.update_skins()  # nothing moved: no new palette, no re-upload
    assert mesh.version == version
    second = add_gltf(scene, asset)  # two skins bound; the first asset removed, the second still follows
    (_, _, mesh2), = second["player"].skinned
    scene.remove_nodes(added["all_nodes"])
    scene.update_skins()  # a removed asset's skin is dropped, not an error
    assert [b[0] for b in scene._skins] == [mesh2]
    root2 = second["nodes"][asset.scene_roots[0]]
    rest2 = mesh2.posed()[0].copy()
    t = np.eye(4)
    t[2, 3] = 3.0
    scene.tree.set_matrices([root2], [t @ scene.tree.get_local([root2])[0]])
    scene.update_skins()
    np.testing.assert_allclose(mesh2.posed()[0] - rest2, np.broadcast_to((0.0, 0.0, 3.0), rest2.shape), atol=1e-4)
    scene.remove_nodes(second["all_nodes"])
    scene.update_skins()
    assert scene._skins == []


def test_a_reposed_mesh_is_uploaded_again(gpu, shared_assets):
    """The same renderer after a pose draws what a fresh renderer draws (the changed vertices
    re-uploaded, bounds and shadows refreshed), and not the rest pose."""
    from prepass.assets.gltf_scene import scene_from_gltf
    from prepass.renderers import create_renderer

    sf = scene_from_gltf(shared_assets / "gltf" / "Fox.gltf", (96, 64))
    r = create_renderer("lightprepass", gpu)
    rest = r.render(sf.scene, (96, 64))["color"]
    sf.animations.pose("Run", 0.4)
    posed = r.render(sf.scene, (96, 64))["color"]
    fresh = create_renderer("lightprepass", gpu).render(sf.scene, (96, 64))["color"]
    assert np.array_equal(posed, fresh)
    assert np.abs(posed.astype(int) - rest).max() > 50


def test_cli_renders_an_animation_frame(shared_assets, tmp_path):
    from click.testing import CliRunner

    from prepass.cli import main

    fox = str(shared_assets / "gltf" / "Fox.gltf")
    run = CliRunner().invoke
    rest, walk = tmp_path / "rest.png", tmp_path / "walk.png"
    assert run(main, ["render", fox, "--size", "96x64", "-o", str(rest)]).exit_code == 0
    res = run(main, ["render", fox, "--size", "96x64", "--animation", "Walk", "--time", "0.3", "-o", str(walk)])
    assert res.exit_code == 0, res.output
    from PIL import Image

    assert np.abs(np.asarray(Image.open(rest), int) - np.asarray(Image.open(walk))).max() > 50
    bad = run(main, ["render", fox, "--animation", "Jump", "-o", str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "'Survey', 'Walk', 'Run'" in bad.output
    bad = run(main, ["render", fox, "--animation", "7", "-o", str(tmp_path / "x.png")])  # the flag, and the indices
    assert bad.exit_code == 2 and "--animation: animation '7' is not in the asset" in bad.output
    assert "(or an index, 0 to 2)" in bad.output
    bad = run(main, ["render", fox, "--animation", "Walk", "--time", "-0.5", "-o", str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "--time: animation time must be" in bad.output
    bad = run(main, ["render", fox, "--animation", "Walk", "--blend", "Nosuch=0.5", "-o", str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "--blend: animation 'Nosuch' is not in the asset" in bad.output
    bad = run(main, ["render", fox, "--animation", "Walk", "--blend", "Run@abc=0.5", "-o", str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "--blend: animation time must be" in bad.output
    bad = run(main, ["render", fox, "--time", "1", "-o", str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "--time needs --animation" in bad.output
    bad = run(main, ["render", "--animation", "0", "-o", str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "the scene has no glTF object with animations" in bad.output
    # --blend: weight 0 is the --animation alone; a blend differs from both and equals the API's
    same, mixed = tmp_path / "same.png", tmp_path / "mixed.png"
    for out, spec in ((same, "Run@0.2=0"), (mixed, "Run@0.2=0.5")):
        res = run(main, ["render", fox, "--size", "96x64", "--animation", "Walk", "--time", "0.3", "--blend", spec,
                         "-o", str(out)])
        assert res.exit_code == 0, res.output
    img = {p: np.asarray(Image.open(p), int) for p in (walk, same, mixed)}
    assert np.array_equal(img[same], img[walk]) and np.abs(img[mixed] - img[walk]).max() > 20
    from prepass.api import view_image
    from prepass.assets.gltf_scene import scene_from_gltf

    sf = scene_from_gltf(fox, (96, 64))
    sf.animations.pose_blend([("Walk", 0.3, 0.5), ("Run", 0.2, 0.5)])
    assert np.array_equal(img[mixed][..., :3], view_image(sf.scene, (96, 64))[0][..., :3])
    for spec, msg in (("Run", "--blend must be NAME[@TIME]=WEIGHT"), ("Run=2", "--blend weight must be a number in")):
        bad = run(main, ["render", fox, "--animation", "Walk", "--blend", spec, "-o", str(tmp_path / "x.png")])
        assert bad.exit_code == 2 and msg in bad.output, bad.output
    for args, msg in ((["--blend", "Run=0.5"], "--blend needs --animation"),
                      (["--time", "abc"], "--time: animation time must be a finite number of seconds")):
        bad = run(main, ["render", fox, *args, "-o", str(tmp_path / "x.png")])
        assert bad.exit_code == 2 and msg in bad.output
        assert "byteStride" not in bad.output  # refused before the model loads (found in a CLI journey)
    assert not (tmp_path / "x.png").exists()


def test_cubic_spline_rotation_tangents_survive_loading():
    """The parser normalises a CUBICSPLINE rotation's keyframe values, not its tangents (zero
    tangents stay zero): the loaded channel samples the file's spline."""
    b = _triangle()
    b.doc["nodes"] = [{"mesh": 0}]
    b.doc["scenes"] = [{"nodes": [0]}]
    t = b.accessor(np.array([[0.0], [1.0]], np.float32), 5126, "SCALAR", bounds=True)
    keys = np.array([np.zeros(4), quat_y(0), np.zeros(4), np.zeros(4), quat_y(90), np.zeros(4)], np.float32)
    v = b.accessor(keys, 5126, "VEC4")
    b.doc["animations"] = [{"samplers": [{"input": t, "output": v, "interpolation": "CUBICSPLINE"}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}]}]
    asset = _load(b.finish())
    ch = asset.animations[0].channels[0]
    assert not asset.warnings
    np.testing.assert_array_equal(np.asarray(ch.values).reshape(2, 3, 4)[:, [0, 2]], 0.0)
    u = 0.75
    raw = (2 * u**3 - 3 * u**2 + 1) * quat_y(0) + (-2 * u**3 + 3 * u**2) * quat_y(90)
    np.testing.assert_allclose(sample_channel(ch, u), raw / np.linalg.norm(raw), atol=1e-6)


def test_switching_animations_returns_other_nodes_to_rest():
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    b = _triangle()
    b.doc["nodes"] = [{"mesh": 0}, {"mesh": 0, "translation": [5, 0, 0]}]
    b.doc["scenes"] = [{"nodes": [0, 1]}]
    t = b.accessor(np.array([[0.0], [1.0]], np.float32), 5126, "SCALAR", bounds=True)
    v = b.accessor(np.array([[0, 0, 0], [0, 3, 0]], np.float32), 5126, "VEC3")
    b.doc["animations"] = [
        {"name": "A", "samplers": [{"input": t, "output": v}],
         "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]},
        {"name": "B", "samplers": [{"input": t, "output": v}],
         "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}}]}]
    scene = Scene()
    added = add_gltf(scene, _load(b.finish()))
    a, bb = (int(o) for o in added["objects"])
    added["player"].pose("A", 0.5)
    np.testing.assert_allclose(scene.world[a][:3, 3], [0, 1.5, 0])
    added["player"].pose("B", 0.5)
    np.testing.assert_allclose(scene.world[a][:3, 3], [0, 0, 0])  # back at rest
    np.testing.assert_allclose(scene.world[bb][:3, 3], [0, 1.5, 0])  # B drives node 1's translation


def test_skinned_normals_use_the_inverse_transpose():
    """Under a non-uniform joint scale a normal stays perpendicular to the skinned surface; a mirror
    flips the tangent's handedness."""
    from prepass.geometry.tangents import compute_vertex_normals
    from prepass.scene.mesh import Mesh
    from prepass.scene.skin import Skin

    p = np.array([[0, 0, 0], [1, 0, 0], [0, 0, -1], [1, 1, -1]], np.float32)
    idx = np.array([0, 1, 3, 0, 3, 2], np.uint32)  # two triangles of a slanted quad
    n = compute_vertex_normals(p, idx)
    mesh = Mesh(p, n, np.zeros((4, 2)), np.tile([1.0, 0.0, 0.0, 1.0], (4, 1)), idx,
                skin=Skin(np.zeros((4, 4), np.uint16), np.tile([1.0, 0, 0, 0], (4, 1))))
    for m in (np.diag([1.0, 4.0, 1.0, 1.0]), np.diag([-1.0, 1.0, 1.0, 1.0])):
        mesh.set_pose(m[None])
        pos, nrm, tan = mesh.posed()
        want = compute_vertex_normals(pos, idx)
        if np.linalg.det(m[:3, :3]) < 0:
            want = -want  # the mirrored triangles wind the other way: their true normal is reversed
            assert (tan[:, 3] == -1.0).all()
        np.testing.assert_allclose(nrm, want, atol=1e-6)


def test_a_changed_mesh_refreshes_offsets_bounds_and_shadows(gpu):
    """Mesh.set_vertices on the second of two meshes (its vertices start past the first's): the same
    renderer draws what a fresh one does — the right bytes rewritten, the culling bounds refreshed
    (the mesh moves from outside the view into it) and the cached shadow map redrawn."""
    from prepass.geometry import box, plane
    from prepass.renderers import create_renderer
    from prepass.scene import Camera, Material, Scene

    s = Scene(ambient=(0.1, 0.1, 0.1), ev100=0.0)
    s.camera = Camera(position=(0, 5, 5), target=(0, 0, 0), fov_deg=40)
    s.add(plane((6, 6)), Material())
    cube = box((1.0, 1.0, 1.0))
    cube.set_vertices(positions=cube.positions + (20.0, 0.5, 0.0))  # far outside the view
    s.add(cube, Material(albedo=(0.8, 0.2, 0.2)))
    s.lights.add_directional((0.4, -1.0, -0.3), (1, 1, 1), 3.0, shadows=True)
    r = create_renderer("lightprepass", gpu)
    before = r.render(s, (96, 64))["color"]
    cube.set_vertices(positions=cube.positions - (20.0, 0.0, 0.0))  # into the middle of the view
    after = r.render(s, (96, 64))["color"]
    fresh = create_renderer("lightprepass", gpu).render(s, (96, 64))["color"]
    assert np.array_equal(after, fresh)
    assert np.abs(after.astype(int) - before).max() > 50


def test_posing_redraws_only_the_shadow_maps_the_model_touches(gpu, shared_assets):
    """A re-posed skinned mesh counts as a moved object (its old and new bounds), not as a new
    scene: a shadowed spot light on the fox redraws its map, one far away keeps its cached map, and
    the picture equals a fresh renderer's. Posing at the same time again changes nothing."""
    from prepass.assets.gltf_scene import scene_from_gltf
    from prepass.geometry import plane
    from prepass.renderers import create_renderer
    from prepass.scene import Material

    sf = scene_from_gltf(shared_assets / "gltf" / "Fox.gltf", (96, 64))
    s = sf.scene
    s.add(plane((2000, 2000)), Material())
    s.lights.add_spots([(0.0, 300.0, 100.0), (-250.0, 80.0, 0.0)], [(0.0, -1.0, -0.3), (0.0, -1.0, 0.0)],
                       (1, 1, 1), 4e5, [1000.0, 100.0], 15.0, 20.0, shadows=True)  # on the fox; beside it
    r = create_renderer("lightprepass", gpu)
    for _ in range(3):
        r.render(s, (96, 64))
    assert r.render(s, (96, 64)).stats["shadows"]["tile_updates"] == 0  # cached
    sf.animations.pose("Walk", 0.3)
    res = r.render(s, (96, 64))
    assert res.stats["shadows"]["tile_updates"] == 1 and res.stats["shadows"]["tile_reuses"] == 1
    fresh = create_renderer("lightprepass", gpu).render(s, (96, 64))["color"]
    assert np.array_equal(r.render(s, (96, 64))["color"], fresh)
    skinned = sf.animations.skinned[0][2]
    version = skinned.version
    sf.animations.pose("Walk", 0.3)
    assert skinned.version == version


#: a scene file's render size, camera and sun framing Fox.gltf (about 150 units tall) at the origin
def two_foxes(shared_assets, folder, size=(96, 64)):
    """A scene file of two foxes (Walk, Survey, Run) and an animated box between them (no Walk)."""
    fox = (shared_assets / "gltf" / "Fox.gltf").as_posix()
    box = (shared_assets / "gltf" / "BoxAnimated.gltf").as_posix()
    toml = folder / "foxes.toml"
    toml.write_text(FOX_VIEW.replace("size = [96, 64]", f"size = [{size[0]}, {size[1]}]") + f"""[[object]]
shape = "gltf"
path = "{fox}"
position = [-60.0, 0.0, 0.0]
[[object]]
shape = "gltf"
path = "{box}"
scale = 20.0
[[object]]
shape = "gltf"
path = "{fox}"
position = [60.0, 0.0, 0.0]
""")
    return toml


FOX_VIEW = """
[render]
size = [96, 64]
[camera]
position = [200.0, 150.0, 250.0]
target = [0.0, 40.0, 0.0]
[[light]]
type = "directional"
direction = [-0.3, -1.0, -0.5]
intensity = 3.0
"""


def test_a_scene_files_gltf_object_can_be_animated(shared_assets, tmp_path):
    """A TOML scene with a glTF object: `prepass render --animation` plays that object's clips (the
    first glTF object with animations), placed where the scene file puts it."""
    from click.testing import CliRunner
    from PIL import Image

    from prepass.assets.scenefile import load_scene_file
    from prepass.cli import main

    toml = tmp_path / "fox.toml"
    toml.write_text(FOX_VIEW + f"""[[object]]
shape = "box"
[[object]]
shape = "gltf"
path = "{(shared_assets / "gltf" / "Fox.gltf").as_posix()}"
position = [10.0, 0.0, 0.0]
""")
    sf = load_scene_file(str(toml))
    assert sf.animations is not None and sf.animations.names == ["Survey", "Walk", "Run"]
    run = CliRunner().invoke
    rest, walk = tmp_path / "rest.png", tmp_path / "walk.png"
    assert run(main, ["render", str(toml), "-o", str(rest)]).exit_code == 0
    res = run(main, ["render", str(toml), "--animation", "Walk", "--time", "0.3", "-o", str(walk)])
    assert res.exit_code == 0, res.output
    assert np.abs(np.asarray(Image.open(rest), int) - np.asarray(Image.open(walk))).max() > 50


def test_the_cli_poses_every_scene_file_object_that_has_the_animation(shared_assets, tmp_path, caplog):
    """`prepass render SCENE.toml --animation Walk --time 0.3` poses every glTF object with a 'Walk'
    (two foxes), says on stderr that the animated box without one keeps its rest pose, and draws
    what the API draws with each of those players posed there (found in review: only the file's
    first animated object could be posed). An animation no object has names every object's."""
    from click.testing import CliRunner
    from PIL import Image

    from prepass import render
    from prepass.assets.scenefile import load_scene_file
    from prepass.cli import main

    toml = two_foxes(shared_assets, tmp_path)
    run = CliRunner().invoke
    import logging

    with caplog.at_level(logging.WARNING, logger="prepass.gltf"):  # one file placed twice: loaded once
        load_scene_file(str(toml))
    assert len([r for r in caplog.records if "byteStride" in r.getMessage()]) == 4
    out = tmp_path / "walk.png"
    res = run(main, ["render", str(toml), "--animation", "Walk", "--time", "0.3", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "object[1] has no such animation; it keeps its rest pose" in res.stderr
    got = np.asarray(Image.open(out))

    sf = load_scene_file(str(toml))
    first = render(sf.scene, size=(96, 64))["color"]
    sf.players[0].pose("Walk", 0.3)
    one = render(sf.scene, size=(96, 64))["color"]
    sf.players[2].pose("Walk", 0.3)
    both = render(sf.scene, size=(96, 64))["color"]
    assert np.array_equal(got, both[..., :got.shape[-1]])
    # each fox's pose shows: the first moved the image, the second moved it again
    assert np.abs(first.astype(int) - one).max() > 50 and np.abs(one.astype(int) - both).max() > 50

    bad = run(main, ["render", str(toml), "--animation", "Jump", "-o", str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "no glTF object has an animation 'Jump'" in bad.stderr
    assert "object[0]: 'Survey', 'Walk', 'Run'; object[1]: " in bad.stderr
    bad = run(main, ["render", str(toml), "--animation", "Walk", "--blend", "Nosuch=0.5", "-o",
                     str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "--blend: object[0]: animation 'Nosuch' is not in the asset" in bad.stderr
    assert not (tmp_path / "x.png").exists()


def test_a_gltf_objects_positions_place_copies_each_with_its_player(shared_assets, tmp_path, monkeypatch):
    """[[object]] shape = "gltf" with ``positions``: one copy of the model at each point, each with
    its own player (SceneFile.player_objects names their [[object]]): the same tree, picture and
    `--animation` render as one table per copy; the CLI counts objects, not copies, in its notes and
    listings. Errors name the point."""
    from click.testing import CliRunner
    from PIL import Image

    from prepass.assets.scenefile import load_scene_file, parse_scene_text
    from prepass.cli import main
    from prepass.errors import SceneFileError

    fox = (shared_assets / "gltf" / "Fox.gltf").as_posix()
    box = (shared_assets / "gltf" / "BoxAnimated.gltf").as_posix()
    turn = "rotation_deg = [0.0, 30.0, 0.0]\nscale = 0.8\n"
    tail = f'[[object]]\nshape = "gltf"\npath = "{box}"\nscale = 20.0\n'
    copies, each = tmp_path / "copies.toml", tmp_path / "each.toml"
    copies.write_text(FOX_VIEW + f'[[object]]\nshape = "gltf"\npath = "{fox}"\n{turn}'
                      "positions = [[-60.0, 0.0, 0.0], [60.0, 0.0, 0.0]]\n" + tail)
    each.write_text(FOX_VIEW + "".join(f'[[object]]\nshape = "gltf"\npath = "{fox}"\n{turn}position = [{x}, 0.0, 0.0]\n'
                                       for x in (-60.0, 60.0)) + tail)
    a, b = load_scene_file(str(copies)), load_scene_file(str(each))
    assert a.player_objects == [0, 0, 1] and b.player_objects == [0, 1, 2]
    assert len({id(p) for p in a.players}) == 3 and a.animations is a.players[0]
    assert np.array_equal(a.scene.world, b.scene.world)
    run = CliRunner().invoke
    outs = {}
    for name, toml in (("copies", copies), ("each", each)):
        outs[name] = tmp_path / f"{name}.png"
        res = run(main, ["render", str(toml), "--animation", "Walk", "--time", "0.3", "-o", str(outs[name])])
        assert res.exit_code == 0, res.output
        box_index = 1 if name == "copies" else 2
        assert res.stderr.count("has no such animation") == 1, res.stderr  # once per object, not per copy
        assert f"object[{box_index}] has no such animation" in res.stderr
    walk = np.asarray(Image.open(outs["copies"]))
    assert np.array_equal(walk, np.asarray(Image.open(outs["each"])))
    res = run(main, ["render", str(copies), "-o", str(tmp_path / "rest.png")])
    assert res.exit_code == 0 and np.abs(np.asarray(Image.open(tmp_path / "rest.png"), int) - walk).max() > 50
    bad = run(main, ["render", str(copies), "--animation", "Jump", "-o", str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and bad.stderr.count("'Survey', 'Walk', 'Run'") == 1, bad.stderr
    assert "object[0]: 'Survey', 'Walk', 'Run'; object[1]: " in bad.stderr
    # one animated object placed twice is "the model" (one object), as a single model is worded
    solo = tmp_path / "solo.toml"
    solo.write_text(FOX_VIEW + f'[[object]]\nshape = "gltf"\npath = "{fox}"\npositions = [[0, 0, 0], [80, 0, 0]]\n')
    bad = run(main, ["render", str(solo), "--animation", "Jump", "-o", str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "--animation: animation 'Jump' is not in the asset" in bad.stderr, bad.stderr
    assert not (tmp_path / "x.png").exists()

    # lights = true: each copy adds its own lights, where its nodes put them (a mutation audit: untested)
    from unit.test_gltf import _triangle

    doc = _triangle().finish()
    doc["extensionsUsed"] = ["KHR_lights_punctual"]
    doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 10.0, "range": 5.0}]}}
    doc["nodes"].append({"translation": [0.0, 1.0, 0.0], "extensions": {"KHR_lights_punctual": {"light": 0}}})
    doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)
    (tmp_path / "lamp.gltf").write_text(json.dumps(doc))
    lamps = parse_scene_text(f'[[object]]\nshape = "gltf"\npath = "{(tmp_path / "lamp.gltf").as_posix()}"\n'
                             "lights = true\npositions = [[0, 0, 0], [4, 0, 0], [0, 0, -4]]\n")
    assert lamps.scene.lights.counts["point"] == 3
    np.testing.assert_allclose(lamps.scene.lights.point["position"], [(0, 1, 0), (4, 1, 0), (0, 1, -4)], atol=1e-6)

    head = f'[[object]]\nshape = "gltf"\npath = "{fox}"\n'
    with pytest.raises(SceneFileError, match=r"object\[0\]\.positions\[1\]: this point's placement times the world "
                                             r"matrix of glTF node \d+ overflows float32 .*bring the point nearer"):
        parse_scene_text(head + "scale = 1e36\npositions = [[0, 0, 0], [0, 2.99e38, 0]]\n")
    with pytest.raises(SceneFileError, match=r"object\[0\]\.positions: and 'position' are exclusive"):
        parse_scene_text(head + "position = [0, 0, 0]\npositions = [[0, 0, 0]]\n")
    monkeypatch.setattr("prepass.assets.scenefile.MAX_GLTF_COPIES", 2)
    with pytest.raises(SceneFileError, match=r"object\[0\]\.positions: places at most 2 copies of a glTF model, "
                                             r"got 3 points"):
        parse_scene_text(head + "positions = [[0, 0, 0], [1, 0, 0], [2, 0, 0]]\n")


@pytest.mark.parametrize("interpolation", ["STEP", "LINEAR", "CUBICSPLINE"])
@pytest.mark.parametrize("path", ["translation", "rotation", "scale"])
def test_channel_packs_sample_every_channel_as_sample_channel_does(interpolation, path):
    """ChannelPack (all the channels of one kind at once, what AnimationPlayer.pose uses) against
    sample_channel channel by channel: random keyframes of different counts (one channel with a
    single keyframe), times before, between, on and after them — within 1e-12."""
    from prepass.assets.gltf_animation import ChannelPack

    r = np.random.default_rng(7)
    width = 4 if path == "rotation" else 3
    chans = []
    for i, n in enumerate((1, 2, 5, 9)):
        times = np.cumsum(r.uniform(0.1, 1.0, n)) + r.uniform(0, 0.5)
        v = r.normal(size=(n * (3 if interpolation == "CUBICSPLINE" else 1), width))
        if path == "rotation":
            v /= np.linalg.norm(v, axis=1, keepdims=True)
        c = channel(path, interpolation, times, v)
        c.node = i
        chans.append(c)
    pack = ChannelPack(chans)
    assert list(pack.nodes) == [0, 1, 2, 3]
    ts = np.r_[0.0, np.concatenate([c.times for c in chans]), np.linspace(0, 10, 60), 50.0]
    for t in ts:
        want = np.stack([sample_channel(c, t) for c in chans])
        np.testing.assert_allclose(pack.sample(t), want, rtol=0, atol=1e-12)


def _two_animations_asset():
    """A triangle on node 0 (rest translation (0, 1, 0)); "x" moves it to (2, 1, 0) over 1 s,
    "turn" rotates it 0° → 90° about y over 1 s, "up" moves it to (0, 3, 0) (LINEAR)."""
    b = _triangle()
    b.doc["nodes"] = [{"mesh": 0, "translation": [0, 1, 0]}]
    t = b.accessor(np.array([[0.0], [1.0]], np.float32), 5126, "SCALAR", bounds=True)
    x = b.accessor(np.array([[0, 1, 0], [2, 1, 0]], np.float32), 5126, "VEC3")
    up = b.accessor(np.array([[0, 1, 0], [0, 3, 0]], np.float32), 5126, "VEC3")
    q = b.accessor(np.array([quat_y(0), quat_y(90)], np.float32), 5126, "VEC4")
    lin = "LINEAR"
    b.doc["animations"] = [
        {"name": "x", "samplers": [{"input": t, "output": x, "interpolation": lin}],
         "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]},
        {"name": "turn", "samplers": [{"input": t, "output": q, "interpolation": lin}],
         "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}]},
        {"name": "up", "samplers": [{"input": t, "output": up, "interpolation": lin}],
         "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]}]
    return _load(b.finish())


def test_pose_blend_weighs_translations_and_slerps_rotations():
    """pose_blend: one entry equals pose; translations are weighted means (a node an animation does
    not drive takes its rest value there); two rotations slerp; three are the normalised weighted
    sum; weights are normalised; bad entries are named."""
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    scene = Scene()
    added = add_gltf(scene, _two_animations_asset())
    player, obj = added["player"], int(added["objects"][0])
    player.pose("x", 0.5)
    single = scene.world[obj].copy()
    player.rest()
    player.pose_blend([("x", 0.5, 3.0)])
    np.testing.assert_allclose(scene.world[obj], single, atol=1e-12)
    player.pose_blend([("x", 1.0, 1.0), ("up", 1.0, 3.0)], loop=False)  # (2, 1, 0), (0, 3, 0): 1/4, 3/4
    np.testing.assert_allclose(scene.world[obj][:3, 3], [0.5, 2.5, 0.0], atol=1e-12)
    player.pose_blend([("x", 1.0, 0.5), ("turn", 1.0, 0.5)], loop=False)  # turn moves nothing: rest there
    np.testing.assert_allclose(scene.world[obj][:3, 3], [1.0, 1.0, 0.0], atol=1e-12)
    a = np.radians(45.0)  # x drives no rotation (rest: 0°); half of turn's 90°: 45° (slerp)
    np.testing.assert_allclose(scene.world[obj][:3, :3], [[np.cos(a), 0, np.sin(a)], [0, 1, 0],
                                                          [-np.sin(a), 0, np.cos(a)]], atol=1e-7)
    player.pose_blend([("turn", 1.0, 1.0), ("turn", 0.0, 1.0), ("x", 0.0, 2.0)], loop=False)  # 90°, 0°, 0°
    q = quat_y(90) * 0.25 + quat_y(0) * 0.75
    q /= np.linalg.norm(q)
    ang = 2 * np.arctan2(q[1], q[3])
    np.testing.assert_allclose(scene.world[obj][0, 2], np.sin(ang), atol=1e-7)
    player.pose("x", 0.5)  # a pose after a blend poses again
    np.testing.assert_allclose(scene.world[obj], single, atol=1e-12)
    for bad, match in (([], "at least one"), ([("x", 0.5)], r"\(animation, time, weight\)"),
                       ([("x", 0.5, -1.0)], "weight must be a finite number ≥ 0"),
                       ([("x", 0.5, 0.0)], "must not all be 0"), ([("jump", 0.5, 1.0)], "'jump' is not in the asset")):
        with pytest.raises(ParameterError, match=match):
            player.pose_blend(bad)


def test_pose_blend_of_fox_walk_and_run_skins_between_them(shared_assets):
    """Fox: a 50/50 blend of Walk and Run poses every joint between the two (the palette's joint
    translations are the means of the two poses' where a joint only translates by them)."""
    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    asset = load_gltf(shared_assets / "gltf" / "Fox.gltf", max_texture_size=64)
    scene = Scene()
    player = add_gltf(scene, asset)["player"]
    mesh = player.skinned[0][2]
    player.pose("Walk", 0.3)
    walk = mesh.posed()[0].copy()
    player.pose("Run", 0.2)
    run = mesh.posed()[0].copy()
    player.pose_blend([("Walk", 0.3, 0.5), ("Run", 0.2, 0.5)])
    mid = mesh.posed()[0]
    assert np.abs(mid - walk).max() > 1.0 and np.abs(mid - run).max() > 1.0
    # between them: closer to their mean than either is to it
    mean = 0.5 * (walk + run)
    assert np.abs(mid - mean).max() < 0.5 * np.abs(walk - run).max()


def test_blend_flag_names_with_an_at_sign():
    """--blend NAME[@TIME]=WEIGHT: a name containing "@" is taken whole when the model has it; else the
    last "@" starts the time."""
    from prepass.cli import _parse_blend

    names = ["Walk", "Fox@Run"]
    assert _parse_blend("Fox@Run=0.4", 0.3, names) == ("Fox@Run", 0.3, 0.4)
    assert _parse_blend("Fox@Run@0.2=0.4", 0.3, names) == ("Fox@Run", "0.2", 0.4)
    assert _parse_blend("Walk@1/24=1", 0.3, names) == ("Walk", "1/24", 1.0)
    assert _parse_blend("Walk=0", 0.3, names) == ("Walk", 0.3, 0.0)


def _crowd(asset, n, scene=None):
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    scene = scene or Scene()
    players = []
    for i in range(n):
        base = np.eye(4)
        base[:3, 3] = (3.0 * i, 0.0, -float(i))
        players.append(add_gltf(scene, asset, matrix=base)["player"])
    return scene, players


def _state(scene, players):
    """What posing leaves: the scene tree's world matrices and every skinned/morphed mesh's pose."""
    meshes = [m for p in players for _n, _pr, m in p.skinned] + [m for p in players for _n, m in p.morphed]
    return (scene.tree.world.copy(), [(m.skin.palette.copy() if m.skin is not None else None,
                                       None if m.morph is None else np.asarray(m.morph.weights).copy(), m.version)
                                      for m in meshes])


def _assert_same_state(a, b):
    np.testing.assert_array_equal(a[0], b[0])
    for (pa, wa, va), (pb, wb, vb) in zip(a[1], b[1]):
        if pa is not None:
            np.testing.assert_array_equal(pa, pb)
        if wa is not None:
            np.testing.assert_array_equal(wa, wb)
        assert va == vb


@pytest.mark.parametrize("model, animation", [("Fox.gltf", "Walk"), ("RiggedSimple.gltf", 0),
                                              ("BoxAnimated.gltf", 0)])
def test_pose_players_equals_posing_each_player(shared_assets, model, animation):
    """pose_players(players, animation, times) leaves the scene tree, the skins' palettes, the morph
    weights and the mesh versions exactly as players[i].pose(animation, times[i]) one by one —
    across several frames (nodes an earlier pose moved go back to rest), with a player already at its
    time, times past the end (looped and held) and after another animation."""
    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_animation import pose_players

    asset = load_gltf(shared_assets / "gltf" / model, max_texture_size=64)
    one_scene, one = _crowd(asset, 5)
    batch_scene, batch = _crowd(asset, 5)
    length = one[0].duration(animation)
    frames = [np.array([0.0, 0.1, 0.37, 1.3, 2.9]), np.array([0.0, 0.2, 0.5, length * 1.5, 0.9]), 0.25]
    for times in frames:
        for p, t in zip(one, np.broadcast_to(times, (5,))):
            p.pose(animation, float(t))
        pose_players(batch, animation, times)
        one_scene.tree.update(), batch_scene.tree.update()
        _assert_same_state(_state(one_scene, one), _state(batch_scene, batch))
    for p in one:
        p.pose(animation, length * 2.5, loop=False)
    pose_players(batch, animation, length * 2.5, loop=False)
    one_scene.tree.update(), batch_scene.tree.update()
    _assert_same_state(_state(one_scene, one), _state(batch_scene, batch))
    if len(one[0].names) > 1:  # (Fox: Survey, Walk, Run) another animation: the others' nodes back to rest
        for p in one:
            p.pose(1 - one[0].index(animation) % 2, 0.4)
        pose_players(batch, 1 - one[0].index(animation) % 2, [0.4] * 5)
        one_scene.tree.update(), batch_scene.tree.update()
        _assert_same_state(_state(one_scene, one), _state(batch_scene, batch))


def test_pose_players_groups_assets_and_scenes_and_names_bad_input():
    from prepass.assets.gltf_animation import pose_players
    from prepass.scene import Scene

    a, b = _animated_asset(), _animated_asset()
    scene = Scene()
    _, pa = _crowd(a, 2, scene)
    _, pb = _crowd(b, 2, scene)
    other, pc = _crowd(a, 1)
    pose_players(pa + pb + pc, "slide", [0.5, 1.0, 1.5, 0.25, 0.75])
    scene.tree.update(), other.tree.update()
    for p, t in zip(pa + pb + pc, [0.5, 1.0, 1.5, 0.25, 0.75]):
        assert (p.current, p.time) == (0, t)
    obj = [int(i) for i in scene.object_nodes]
    np.testing.assert_allclose(scene.tree.world[obj][:, 0, 3], [0.5, 4.0, 1.5, 3.25], atol=1e-12)  # base x + t
    with pytest.raises(ParameterError, match="2 players but 3 times"):
        pose_players(pa, "slide", [0.1, 0.2, 0.3])
    with pytest.raises(ParameterError, match="listed more than once"):
        pose_players([pa[0], pa[0]], "slide", [0.2, 0.5])
    with pytest.raises(ParameterError, match="needs AnimationPlayers"):
        pose_players([pa[0], "fox"], "slide", 0.0)
    with pytest.raises(ParameterError, match="animation 'jump' is not in the asset"):
        pose_players(pa, "jump", 0.0)
    with pytest.raises(ParameterError, match="animation time must be a finite number of seconds"):
        pose_players(pa, "slide", [0.1, float("nan")])


def test_add_gltf_refuses_a_placement_beyond_float32_and_leaves_the_scene_as_it_was():
    """add_gltf checks matrix · the asset's world matrices against float32 before it adds anything
    (found in review: the tree refused the update afterwards, and every later scene.world or render
    of the scene failed with it)."""
    from prepass.assets.gltf_scene import add_gltf
    from prepass.geometry import box
    from prepass.scene import Scene

    scene = Scene()
    scene.add(box(), position=(1, 2, 3))
    nodes = scene.tree.count
    with pytest.raises(ParameterError, match="overflows float32"):
        add_gltf(scene, _animated_asset(), matrix=np.diag([1e20, 1e20, 1e20, 1.0]) @ np.diag([1e20, 1e20, 1e20, 1.0]))
    for bad in (np.eye(3), np.full((4, 4), np.nan)):
        with pytest.raises(ParameterError, match="finite 4×4 matrix"):
            add_gltf(scene, _animated_asset(), matrix=bad)
    assert scene.tree.count == nodes and scene.object_count == 1
    np.testing.assert_allclose(scene.world[0][:3, 3], (1, 2, 3))


def test_a_skinned_asset_under_a_scale_zero_node_is_hidden_not_an_error(shared_assets, gpu):
    """A scale-0 placement (or group) hides a skinned asset: the palette's node is singular, and
    the skin takes the pseudo-inverse instead of failing every frame (found in review: LinAlgError).
    The renderer remakes moved skins before its passes prepare, so motion blur sees this frame's
    skin (found in review: one frame late)."""
    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_scene import add_gltf
    from prepass.renderers import LightPrePassRenderer
    from prepass.scene import Scene

    asset = load_gltf(shared_assets / "gltf" / "RiggedSimple.gltf")
    scene = Scene()
    added = add_gltf(scene, asset, matrix=np.diag([0.0, 0.0, 0.0, 1.0]))
    (_, _, mesh), = added["player"].skinned
    assert np.isfinite(mesh.skin.palette).all()
    added["player"].pose(0, 0.4)
    scene2 = Scene()
    added2 = add_gltf(scene2, asset)
    (_, _, mesh2), = added2["player"].skinned
    group = scene2.add_node()
    scene2.tree.reparent(added2["all_nodes"][scene2.tree.parents[added2["all_nodes"]] < 0], [group] * int(
        (scene2.tree.parents[added2["all_nodes"]] < 0).sum()))
    scene2.tree.set_matrices([group], [np.diag([0.0, 0.0, 0.0, 1.0])])
    r = LightPrePassRenderer(gpu)
    r.render(scene2, (32, 24))  # no error: hidden
    scene2.tree.set_matrices([group], [np.eye(4)])
    joint = added2["nodes"][asset.skins[0].joints[1]]
    m = scene2.tree.get_local([joint])[0].copy()
    m[:3, 3] += (0.0, 0.3, 0.0)
    scene2.tree.set_matrices([joint], [m])
    version = mesh2.version
    r.prepare(scene2)  # what a frame does first
    assert mesh2.version > version


def test_copies_of_an_asset_share_its_textures(shared_assets):
    """add_gltf of one asset N times gives one texture set (instanced draws), not N copies of its
    textures (found in review: 1,000 copies of BoxTextured made 1,000 GPU textures and draws)."""
    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_scene import add_gltf
    from prepass.scene import Scene

    asset = load_gltf(shared_assets / "gltf" / "BoxTextured.gltf")
    scene = Scene()
    for i in range(3):
        m = np.eye(4)
        m[0, 3] = 2.0 * i
        add_gltf(scene, asset, matrix=m)
    assert scene.object_count == 3 and len(scene.texture_sets) == 2 and (scene.texset_ids == 1).all()


@pytest.mark.parametrize("interpolation", ["STEP", "LINEAR"])
def test_a_frame_time_shows_its_keyframe(interpolation):
    """Keyframes at k/24 s stored as float32 (as glTF does): the frame time k/24 (float64, what
    ``seconds("k/24")`` gives) shows keyframe k in sample_channel and in ChannelPack (found in review:
    17 of 48 STEP frames showed keyframe k − 1, wherever float32(k/24) > k/24)."""
    from prepass.assets.gltf_animation import ChannelPack, seconds

    k = np.arange(48)
    times = (k / 24).astype(np.float32).astype(np.float64)
    values = np.stack([k, 2 * k, 3 * k], axis=1).astype(np.float64)
    c = channel("translation", interpolation, times, values)
    pack = ChannelPack([c])
    frames = np.array([seconds(f"{i}/24") for i in k])
    for i, t in zip(k, frames):
        np.testing.assert_array_equal(sample_channel(c, t), values[i])
    np.testing.assert_array_equal(pack.sample_times(frames)[:, 0], values)
    # between keyframes nothing changed: STEP holds, LINEAR interpolates
    mid = sample_channel(c, (10.5) / 24)
    np.testing.assert_allclose(mid, values[10] if interpolation == "STEP" else (values[10] + values[11]) / 2,
                               atol=1e-5)


def _rig_file(tmp_path, scale=None):
    """A root node (animated: translation (0,0,0) → (10,0,0) and a quarter turn about y over 1 s)
    with a triangle, a point light 2 m up, a spot light 3 m up looking down −Z, and a camera 5 m
    along +Z; ``scale`` on the light and camera nodes."""
    import json

    from .test_gltf import TRI

    b = _triangle()
    lights = [{"type": "point", "intensity": 5, "range": 20},
              {"type": "spot", "intensity": 5, "range": 20, "spot": {"outerConeAngle": 0.5}}]
    extra = {} if scale is None else {"scale": scale}
    b.doc["nodes"] = [{"children": [1, 2, 3, 4]}, {"mesh": 0},
                      {"translation": [0, 2, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}, **extra},
                      {"translation": [0, 3, 0], "extensions": {"KHR_lights_punctual": {"light": 1}}, **extra},
                      {"translation": [0, 0, 5], "camera": 0, **extra}]
    b.doc["scenes"] = [{"nodes": [0]}]
    b.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": lights}}
    b.doc["cameras"] = [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}]
    t = b.accessor(np.array([[0.0], [1.0]], np.float32), 5126, "SCALAR", bounds=True)
    move = b.accessor(np.array([[0, 0, 0], [10, 0, 0]], np.float32), 5126, "VEC3")
    turn = b.accessor(np.array([[0, 0, 0, 1], [0, np.sin(np.pi / 4), 0, np.cos(np.pi / 4)]], np.float32), 5126, "VEC4")
    b.doc["animations"] = [{"name": "go", "samplers": [{"input": t, "output": move}, {"input": t, "output": turn}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}},
                                         {"sampler": 1, "target": {"node": 0, "path": "rotation"}}]}]
    assert TRI.shape == (3, 3)
    path = tmp_path / "rig.gltf"
    path.write_text(json.dumps(b.finish()))
    return path


def test_lights_and_cameras_follow_their_animated_nodes(tmp_path):
    """glTF children follow their parents, lights and cameras too: after a pose of the root (moved
    10 m along x and turned 90° about y at t = 1) the point and spot lights and the camera sit where
    the root's world matrix puts them, and the spot and camera point along the turned −Z (found in
    review: they stayed at the rest pose). A camera moved by hand stays put while only other nodes
    animate."""
    from prepass.assets.gltf_scene import scene_from_gltf

    sf = scene_from_gltf(_rig_file(tmp_path), size=(64, 48))
    player, scene = sf.animations, sf.scene
    player.pose(0, 1.0, loop=False)
    # the root's world at t = 1: translate (10, 0, 0) · rotate 90° about y (x → −z, z → x)
    np.testing.assert_allclose(scene.lights.point["position"][0], (10, 2, 0), atol=1e-6)
    np.testing.assert_allclose(scene.lights.spot["position"][0], (10, 3, 0), atol=1e-6)
    np.testing.assert_allclose(scene.lights.spot["direction"][0], (-1, 0, 0), atol=1e-6)
    np.testing.assert_allclose(scene.camera.position, (15, 0, 0), atol=1e-6)
    np.testing.assert_allclose(scene.camera.target - scene.camera.position, (-1, 0, 0), atol=1e-6)
    player.pose(0, 0.0, loop=False)
    np.testing.assert_allclose(scene.camera.position, (0, 0, 5), atol=1e-6)
    np.testing.assert_allclose(scene.lights.spot["direction"][0], (0, 0, -1), atol=1e-6)
    # moved by hand: the camera stays while another node (the triangle's) moves
    scene.camera.position = (1.0, 1.0, 9.0)
    version = scene.tree.version
    shifted = np.eye(4)
    shifted[:3, 3] = (0, 1, 0)
    scene.tree.set_matrices(scene.object_nodes[:1], shifted[None])
    scene.update_bound()
    assert scene.tree.version != version
    np.testing.assert_allclose(scene.camera.position, (1, 1, 9))


@pytest.mark.parametrize("scale", [[1, 0, 1], [1, 1, 0], [0, 1, 1]])
def test_a_camera_or_light_on_a_flattened_node_still_points(tmp_path, scale):
    """A node scaled to zero along one axis (legal glTF): its camera and spot light keep their
    orientation — the scale is ignored, the flat axis rebuilt from the other two (found in review:
    scene_from_gltf failed with "camera up must not be parallel…" or "light direction must not be
    a zero vector")."""
    from prepass.assets.gltf_scene import scene_from_gltf

    scene = scene_from_gltf(_rig_file(tmp_path, scale), size=(64, 48)).scene
    np.testing.assert_allclose(scene.lights.spot["direction"][0], (0, 0, -1), atol=1e-9)
    np.testing.assert_allclose(scene.camera.target - scene.camera.position, (0, 0, -1), atol=1e-9)
    np.testing.assert_allclose(scene.camera.up, (0, 1, 0), atol=1e-9)


def test_channel_packs_pad_every_channel_with_its_last_value():
    """ChannelPack pads each shorter channel with its own last keyframe (as documented), not only
    the last channel (a misplaced line padded channel 0 with zeros; found in review)."""
    from prepass.assets.gltf_animation import ChannelPack

    short = channel("translation", "LINEAR", [0.0, 1.0], [[1, 1, 1], [2, 2, 2]])
    long = channel("translation", "LINEAR", [0.0, 1.0, 2.0, 3.0], np.arange(12.0).reshape(4, 3))
    long.node = 1
    pack = ChannelPack([short, long])
    np.testing.assert_array_equal(pack.values[0, 2:], [[2, 2, 2], [2, 2, 2]])
    np.testing.assert_array_equal(pack.sample(5.0), [[2, 2, 2], [9, 10, 11]])


def test_a_cubic_rotation_through_zero_takes_the_nearer_key():
    """q and −q (the same rotation) with zero tangents: the Hermite curve passes through the zero
    quaternion halfway (found in review: a NaN pose, then "matrices must be finite" from the CLI);
    there both samplers return the nearer keyframe, finite at every time."""
    from prepass.assets.gltf_animation import ChannelPack

    z = [0, 0, 0, 0]
    ch = channel("rotation", "CUBICSPLINE", [0.0, 1.0], [z, [0, 0, 0, 1], z, z, [0, 0, 0, -1], z])
    pack = ChannelPack([ch])
    for t, want in ((0.25, [0, 0, 0, 1]), (0.5, [0, 0, 0, -1]), (0.4999, [0, 0, 0, 1]), (0.75, [0, 0, 0, -1])):
        np.testing.assert_allclose(sample_channel(ch, t), want, atol=1e-12)
        np.testing.assert_allclose(pack.sample(t)[0], want, atol=1e-12)


def test_quat_from_matrix_inverts_rotations_at_every_angle():
    """Shepperd's method: 180° about an axis of two or more non-zero components comes back right
    (found in review: the copysign form returned 180° about (1, 1, 0) for (1, −1, 0))."""
    from prepass.scene.animation import quat_from_matrix, trs_matrices

    rng = np.random.default_rng(0)
    for axis in [(1, -1, 0), (1, -2, 3), (1, 0, 0), (0, 1, 0), (0, 0, 1), *rng.normal(size=(50, 3))]:
        a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
        for angle in (np.pi, np.pi - 1e-9, 0.0, 1e-8, 2.0, rng.uniform(0, 2 * np.pi)):
            k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
            r = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
            q = quat_from_matrix(r)
            assert q[3] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
            back = trs_matrices(np.zeros((1, 3)), q[None], np.ones((1, 3)))[0, :3, :3]
            np.testing.assert_allclose(back, r, atol=1e-12)


def test_pose_players_keeps_what_it_does_not_pose_and_refuses_as_a_whole(shared_assets):
    """pose_players poses each player as its own pose would: a node only another player's earlier
    clip moved stays where the hand put it on this one (found in review: reset to rest); a call
    with a removed asset's player anywhere in it poses no one, and such a player refuses even its
    current time (it had been posed in part, and the same time accepted)."""
    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_animation import pose_players
    from prepass.assets.gltf_scene import add_gltf
    from prepass.errors import ParameterError
    from prepass.scene import Scene

    box = load_gltf(shared_assets / "gltf" / "BoxAnimated.gltf")  # clip 0 turns node 2, clip 1 moves node 0

    def b_node_2(crowd):
        scene = Scene()
        a, b = add_gltf(scene, box)["player"], add_gltf(scene, box)["player"]
        a.pose(0, 1.0)
        m = np.eye(4)
        m[1, 3] = 3.0
        scene.tree.set_matrices([int(b.tree_nodes[2])], [m])  # b's node 2 moved by hand
        if crowd:
            pose_players([a, b], 1, 0.5)
        else:
            a.pose(1, 0.5)
            b.pose(1, 0.5)
        return scene.tree.get_world(b.tree_nodes)[2][:3, 3]

    np.testing.assert_allclose(b_node_2(True), b_node_2(False))
    fox = load_gltf(shared_assets / "gltf" / "Fox.gltf", max_texture_size=64)
    scene = Scene()
    live, gone = add_gltf(scene, fox), add_gltf(scene, fox)
    gone["player"].pose("Walk", 0.3)
    scene.remove_nodes(gone["all_nodes"])
    other = add_gltf(scene, load_gltf(shared_assets / "gltf" / "Fox.gltf", max_texture_size=64))  # another group
    before = scene.tree.get_world(other["player"].tree_nodes).copy()
    with pytest.raises(ParameterError, match="removed"):
        pose_players([other["player"], live["player"], gone["player"]], "Walk", 0.4)
    assert np.array_equal(scene.tree.get_world(other["player"].tree_nodes), before) and other["player"].time is None
    for call in (lambda: gone["player"].pose("Walk", 0.3), lambda: pose_players([gone["player"]], "Walk", 0.3)):
        with pytest.raises(ParameterError, match="removed"):
            call()


def test_blend_weights_and_arguments_are_checked(shared_assets):
    """pose_blend normalises by the largest weight first (weights near 1e308 overflowed their sum
    and zeroed the pose); bad arguments are named (found in review: TypeError, ValueError); loop is
    a bool and a time a number or a string of one (True had been 1 s, "false" looped)."""
    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_animation import pose_players
    from prepass.assets.gltf_scene import add_gltf
    from prepass.errors import ParameterError
    from prepass.scene import Scene

    fox = load_gltf(shared_assets / "gltf" / "Fox.gltf", max_texture_size=64)
    worlds = []
    for w in (1.0, 1e308):
        scene = Scene()
        player = add_gltf(scene, fox)["player"]
        player.pose_blend([("Walk", 0.3, w), ("Run", 0.2, w)])
        worlds.append(scene.world.copy())
    np.testing.assert_allclose(worlds[1], worlds[0], atol=1e-9)
    for call, what in ((lambda: player.pose_blend(None), "pose_blend needs"), (lambda: player.pose_blend(5), "pose_blend needs"),
                       (lambda: player.pose_blend([("Walk", 0.3, 10**400)]), "weight"),
                       (lambda: pose_players(None, "Walk", 0), "pose_players needs"),
                       (lambda: add_gltf(Scene(), fox, matrix="x"), "matrix"),
                       (lambda: add_gltf(Scene(), fox, matrix=[[1, 2], [3]]), "matrix"),
                       (lambda: player.pose("Walk", 0.3, loop="false"), "loop"),
                       (lambda: player.pose("Walk", True), "time"), (lambda: player.pose("Walk", b"0.5"), "time"),
                       (lambda: player.pose("Walk", np.array(True)), "time")):
        with pytest.raises(ParameterError, match=what):
            call()
