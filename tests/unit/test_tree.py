"""SceneTree (prepass.scene.tree): world matrices equal a naive recursive reference on large
random trees (TRS and matrix nodes mixed), dirty tracking recomputes exactly the changed
subtrees, remove/reparent keep other indices and catch cycles, bad input raises ParameterError,
and degenerate (zero-scale) transforms never become NaN downstream (instance packing)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from prepass.errors import ParameterError
from prepass.scene.tree import SceneTree, compose_trs, quaternions_to_matrices


# ----------------------------------------------------------------------------- naive reference
def _quat_matrix(q):
    """Rotation matrix of one quaternion (x, y, z, w), written out per element (independent of
    the vectorised code)."""
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _local(t, q, s):
    m = np.eye(4)
    m[:3, :3] = _quat_matrix(q) @ np.diag(s)
    m[:3, 3] = t
    return m


class Reference:
    """Per-node dicts and a recursive world computation: the obviously-correct model."""

    def __init__(self):
        self.parent, self.local = {}, {}

    def world(self, i, memo=None):
        memo = {} if memo is None else memo
        if i not in memo:
            p = self.parent[i]
            memo[i] = self.local[i] if p < 0 else self.world(p, memo) @ self.local[i]
        return memo[i]

    def all_worlds(self, nodes):
        memo = {}
        return np.array([self.world(int(i), memo) for i in nodes])


def _random_tree(rng, n, matrix_fraction=0.2, tree=None, ref=None):
    """n nodes, parents drawn among recent nodes so the depth is well above 6; about
    ``matrix_fraction`` of them matrix nodes (random affine)."""
    tree = tree or SceneTree(capacity=16)
    ref = ref or Reference()
    par = np.full(n, -1)
    for i in range(1, n):
        if rng.random() > 0.01:
            par[i] = rng.integers(max(0, i - 40), i)
    t = rng.uniform(-2, 2, (n, 3))
    q = rng.normal(size=(n, 4))
    s = rng.uniform(0.8, 1.25, (n, 3))
    nodes = tree.add_nodes(par, translations=t, rotations=q, scales=s, local_parents=True)
    for k in range(n):
        ref.parent[int(nodes[k])] = int(nodes[par[k]]) if par[k] >= 0 else -1
        ref.local[int(nodes[k])] = _local(t[k], q[k], s[k])
    mat = nodes[rng.random(n) < matrix_fraction]
    m = np.tile(np.eye(4), (len(mat), 1, 1))
    m[:, :3, :3] = rng.normal(scale=0.6, size=(len(mat), 3, 3))
    m[:, :3, 3] = rng.uniform(-2, 2, (len(mat), 3))
    tree.set_matrices(mat, m)
    for k, i in enumerate(mat):
        ref.local[int(i)] = m[k]
    return tree, ref, nodes


def _assert_worlds(tree, ref, nodes=None):
    nodes = np.flatnonzero(tree.alive) if nodes is None else nodes
    got = tree.get_world(nodes)
    want = ref.all_worlds(nodes)
    scale = np.abs(want).max(axis=(1, 2), keepdims=True) + 1.0
    np.testing.assert_array_less(np.abs(got - want) / scale, 1e-9)


@pytest.fixture(scope="module")
def big():
    rng = np.random.default_rng(1234)
    tree, ref, nodes = _random_tree(rng, 12_000)
    tree.update()
    return tree, ref, nodes


# ----------------------------------------------------------------------------- world matrices
def test_world_matrices_match_recursive_reference(big):
    tree, ref, nodes = big
    assert tree.count == 12_000 and tree.max_depth >= 6
    assert tree.is_matrix.sum() > 1000 and (~tree.is_matrix).sum() > 1000
    _assert_worlds(tree, ref, nodes)
    # levels: depth of every node is its parent's + 1
    d, p = tree.depth, tree.parents
    has = p >= 0
    assert (d[has] == d[p[has]] + 1).all() and (d[~has] == 0).all()


def test_second_batch_attaches_to_existing_nodes():
    rng = np.random.default_rng(5)
    tree, ref, nodes = _random_tree(rng, 500)
    parents = rng.choice(nodes, 300)
    t, q = rng.normal(size=(300, 3)), rng.normal(size=(300, 4))
    new = tree.add_nodes(parents, translations=t, rotations=q, scales=2.0)
    for k, i in enumerate(new):
        ref.parent[int(i)] = int(parents[k])
        ref.local[int(i)] = _local(t[k], q[k], (2.0, 2.0, 2.0))
    _assert_worlds(tree, ref)


def test_compose_trs_matches_reference():
    rng = np.random.default_rng(2)
    t, q, s = rng.normal(size=(50, 3)), rng.normal(size=(50, 4)), rng.normal(size=(50, 3))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    got = compose_trs(t, q, s)
    want = np.array([_local(*a) for a in zip(t, q, s)])
    np.testing.assert_allclose(got, want, atol=1e-12)
    r = quaternions_to_matrices(q)
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.tile(np.eye(3), (50, 1, 1)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    # 90° about z maps x to y
    h = math.sqrt(0.5)
    np.testing.assert_allclose(quaternions_to_matrices([[0, 0, h, h]])[0] @ [1, 0, 0], [0, 1, 0], atol=1e-12)


# ----------------------------------------------------------------------------- dirty tracking
def test_static_tree_costs_nothing(big):
    tree, _, _ = big
    tree.update()
    assert tree.update() == 0 and not tree.dirty


def test_one_change_recomputes_only_its_subtree(big):
    tree, ref, nodes = big
    rng = np.random.default_rng(7)
    # a node with a sizeable subtree
    cands = rng.choice(nodes, 200, replace=False)
    node = max(cands, key=lambda i: len(tree.subtree([i])))
    sub = tree.subtree([node])
    assert len(sub) > 1
    t = rng.normal(size=3)
    before = tree.world.copy()
    if tree.is_matrix[node]:
        m = ref.local[int(node)].copy()
        m[:3, 3] = t
        tree.set_matrices([node], m[None])
        ref.local[int(node)] = m
    else:
        tree.set_translations([node], t[None])
        ref.local[int(node)][:3, 3] = t
    assert tree.update() == len(sub) == tree.last_recomputed
    np.testing.assert_array_equal(np.sort(tree.changed_nodes()), sub)
    after = tree.world
    assert tree.update() == 0 == tree.last_recomputed and len(tree.changed_nodes()) == 0  # nothing since
    untouched = np.setdiff1d(np.flatnonzero(tree.alive), sub)
    np.testing.assert_array_equal(after[untouched], before[untouched])
    _assert_worlds(tree, ref, sub)


def test_many_changes_use_level_propagation(big):
    tree, ref, nodes = big
    rng = np.random.default_rng(8)
    trs = nodes[~tree.is_matrix[nodes]]
    pick = rng.choice(trs, 2000, replace=False)  # > 1/32 of the tree: dense path
    q = rng.normal(size=(len(pick), 4))
    tree.set_rotations(pick, q)
    for k, i in enumerate(pick):
        m = ref.local[int(i)]
        s = np.linalg.norm(m[:3, :3], axis=0)
        m[:3, :3] = _quat_matrix(q[k]) @ np.diag(s)
    expect = tree.subtree(pick)
    assert tree.update() == len(expect)
    np.testing.assert_array_equal(np.sort(tree.changed_nodes()), expect)
    _assert_worlds(tree, ref, nodes)


def test_sparse_path_with_nested_dirty_nodes():
    rng = np.random.default_rng(9)
    tree, ref, nodes = _random_tree(rng, 4000, matrix_fraction=0.0)
    tree.update()
    # a node and one of its descendants both dirty, plus an unrelated root-level node
    a = nodes[10]
    desc = tree.subtree([a])
    b = desc[-1]
    c = nodes[-1]
    for i, t in ((a, (1, 2, 3)), (b, (0, 1, 0)), (c, (5, 5, 5))):
        tree.set_translations([i], [t])
        ref.local[int(i)][:3, 3] = t
    expect = tree.subtree([a, b, c])
    assert tree.update() == len(expect)
    _assert_worlds(tree, ref)


def test_flat_scene_all_moving_fast_path():
    rng = np.random.default_rng(11)
    n = 9000  # several 4096-node blocks
    tree = SceneTree()
    nodes = tree.add_nodes(np.full(n, -1))
    for _ in range(2):
        t, q, s = rng.normal(size=(n, 3)), rng.normal(size=(n, 4)), rng.uniform(-2, 2, (n, 3))
        tree.set_translations(nodes, t)
        tree.set_rotations(nodes, q)
        tree.set_scales(nodes, s)
        assert tree.update() == n
        want = np.array([_local(*a) for a in zip(t[::97], q[::97], s[::97])])
        np.testing.assert_allclose(tree.world[::97], want, atol=1e-12)
    tree.set_translations(nodes, np.where(np.arange(n)[:, None] == 5000, 1e300, 0.0) * np.ones(3))
    with pytest.raises(ParameterError, match="5000"):
        tree.update()  # would overflow float32 on the GPU


def test_slices_and_ranges_are_bulk_selections():
    tree = SceneTree()
    nodes = tree.add_nodes(np.full(100, -1), translations=np.zeros((100, 3)))
    tree.set_translations(slice(10, 20), np.ones((10, 3)))
    tree.set_scales(nodes[20:30], 3.0)  # a contiguous range
    w = tree.world
    assert (w[10:20, :3, 3] == 1).all() and (w[:10, :3, 3] == 0).all()
    assert (w[20:30, 0, 0] == 3).all() and (w[30:, 0, 0] == 1).all()
    with pytest.raises(ParameterError):
        tree.set_translations(slice(0, 5), np.ones((4, 3)))


# ----------------------------------------------------------------------------- remove / reparent
def test_remove_subtree_keeps_other_indices():
    rng = np.random.default_rng(10)
    tree, ref, nodes = _random_tree(rng, 3000)
    tree.update()
    victim = nodes[5]
    sub = tree.subtree([victim])
    before = tree.world.copy()
    removed = tree.remove([victim])
    np.testing.assert_array_equal(removed, sub)
    assert tree.count == 3000 - len(sub)
    keep = np.setdiff1d(nodes, sub)
    assert tree.alive[keep].all() and not tree.alive[sub].any()
    np.testing.assert_array_equal(tree.get_world(keep), before[keep])
    with pytest.raises(ParameterError, match="not live"):
        tree.get_world([victim])
    with pytest.raises(ParameterError):
        tree.set_translations([sub[-1]], [[0, 0, 0]])
    # freed rows are reused, lowest first; the tree stays consistent
    new = tree.add_nodes(np.full(len(sub) + 2, keep[0]))
    np.testing.assert_array_equal(new[: len(sub)], sub)
    assert new[-1] == 3001
    for i in new:
        ref.parent[int(i)] = int(keep[0])
        ref.local[int(i)] = np.eye(4)
    for i in sub:
        if int(i) not in set(new.tolist()):
            ref.parent.pop(int(i))
    _assert_worlds(tree, ref)


def test_removing_dirty_nodes_then_updating():
    tree = SceneTree()
    a = tree.add_node()
    b = tree.add_node(a, translation=[1, 0, 0])
    tree.update()
    tree.set_translations([b], [[2, 0, 0]])
    tree.remove([b])
    assert tree.update() == 0
    tree.remove([a])
    assert tree.count == 0 and tree.update() == 0 and tree.world.shape == (2, 4, 4)


def test_reparent_and_cycles():
    tree = SceneTree()
    a, b, c, d = tree.add_nodes([-1, 0, 1, -1], local_parents=True,
                                translations=[[1, 0, 0], [0, 1, 0], [0, 0, 1], [5, 0, 0]])
    np.testing.assert_allclose(tree.get_world([c])[0][:3, 3], [1, 1, 1])
    tree.reparent([c], [d])
    np.testing.assert_allclose(tree.get_world([c])[0][:3, 3], [5, 0, 1])
    assert tree.depth[c] == 1
    parents = tree.parents.copy()
    # a is b's parent; d is c's parent: each of these would close a loop
    for nodes, new in (([a], [b]), ([a], [a]), ([a, d], [c, b])):
        with pytest.raises(ParameterError, match="cycle"):
            tree.reparent(nodes, new)
        np.testing.assert_array_equal(tree.parents, parents)
    tree.reparent([b], [-1])
    np.testing.assert_allclose(tree.get_world([b])[0][:3, 3], [0, 1, 0])
    with pytest.raises(ParameterError):
        tree.reparent([a], [99])


def test_batch_with_cycle_is_rejected_atomically():
    tree = SceneTree()
    tree.add_nodes([-1])
    with pytest.raises(ParameterError, match="cycle"):
        tree.add_nodes([1, 2, 0], local_parents=True)
    assert tree.count == 1 and tree.size == 1


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize("call", [
    lambda t: t.set_translations([0], [[np.nan, 0, 0]]),
    lambda t: t.set_translations([0], [[np.inf, 0, 0]]),
    lambda t: t.set_rotations([0], [[0, 0, 0, 0]]),
    lambda t: t.set_rotations([0], [[0, np.nan, 0, 1]]),
    lambda t: t.set_scales([0], [[1, np.inf, 1]]),
    lambda t: t.set_matrices([1], np.full((1, 4, 4), np.nan)),
    lambda t: t.set_matrices([1], np.ones((1, 4, 4))),  # not affine
    lambda t: t.set_translations([5], [[0, 0, 0]]),  # out of range
    lambda t: t.set_translations([-1], [[0, 0, 0]]),
    lambda t: t.set_translations([0.5], [[0, 0, 0]]),
    lambda t: t.set_translations([0], [[0, 0]]),  # shape
    lambda t: t.set_translations([1], [[0, 0, 0]]),  # matrix node
    lambda t: t.add_nodes([7]),
    lambda t: t.add_nodes([-2]),
    lambda t: t.add_nodes([-1], matrices=np.eye(4)[None], translations=[[0, 0, 0]]),
    lambda t: t.add_nodes([-1], rotations=[[0, 0, 0, 0]]),
])
def test_bad_input_raises_parameter_error(call):
    tree = SceneTree()
    tree.add_nodes([-1])
    tree.add_nodes([0], matrices=np.eye(4)[None])
    before = tree.world.copy()
    with pytest.raises(ParameterError):
        call(tree)
    np.testing.assert_array_equal(tree.world, before)


def test_set_trs_turns_matrix_nodes_back():
    tree = SceneTree()
    i = tree.add_node(matrix=np.diag([2.0, 2.0, 2.0, 1.0]))
    assert tree.is_matrix[i]
    tree.set_trs([i], translations=[[1, 2, 3]])
    assert not tree.is_matrix[i]
    np.testing.assert_allclose(tree.get_world([i])[0][:3, 3], [1, 2, 3])
    tree.set_translations([i], [[0, 0, 1]])


def test_capacity_grows_geometrically():
    tree = SceneTree(capacity=1)
    caps = set()
    for _ in range(40):
        tree.add_nodes(np.full(13, -1))
        caps.add(tree.capacity)
    assert tree.count == 520 and tree.capacity >= 520
    assert all(c & (c - 1) == 0 for c in caps)  # powers of two: doubled, not grown by the batch


# ----------------------------------------------------------------------------- degenerate transforms
def test_zero_scale_never_gives_nan_downstream():
    from prepass.frame.uniforms import normal_matrices, pack_instance_rows

    tree = SceneTree()
    root = tree.add_node(scale=0.0)
    kids = tree.add_nodes(np.full(3, root), translations=np.eye(3), scales=[[1, 0, 1], [0, 0, 0], [1, 1, 1]])
    flat = tree.add_node(scale=[1.0, 0.0, 1.0])
    w = tree.world
    assert np.isfinite(w).all()
    nodes = np.r_[root, kids, flat]
    assert np.isfinite(normal_matrices(w[nodes])).all()
    assert np.isfinite(pack_instance_rows(w, np.zeros((len(w), 16), np.float32), order=nodes)).all()


def test_overflowing_products_raise_instead_of_inf():
    tree = SceneTree()
    parent = -1
    for _ in range(3):
        parent = tree.add_node(parent, scale=1e15)
    with pytest.raises(ParameterError, match="overflow"):
        tree.update()
    assert tree.dirty  # stays dirty until fixed
    tree.set_scales(slice(None), 1.0)
    tree.update()
    assert np.isfinite(tree.world).all()


def test_packing_matches_inverse_transpose_and_gather():
    from prepass.frame.uniforms import normal_matrices, pack_instance_rows

    rng = np.random.default_rng(3)
    w = np.tile(np.eye(4), (9000, 1, 1))
    w[:, :3, :] = rng.normal(size=(9000, 3, 4))
    nm = normal_matrices(w)
    it = np.linalg.inv(w[:, :3, :3]).transpose(0, 2, 1)
    ratio = nm / it  # a positive scale per matrix
    np.testing.assert_allclose(ratio, np.broadcast_to(ratio[:, :1, :1], ratio.shape), rtol=1e-6)
    assert (ratio[:, 0, 0] > 0).all()
    mat = rng.random((9000, 16)).astype(np.float32)
    order = rng.permutation(9000)[:7000]
    out = np.full((8000, 32), np.nan, np.float32)
    got = pack_instance_rows(w, mat, out=out, order=order)
    np.testing.assert_array_equal(got, pack_instance_rows(w[order], mat[order]))
    assert np.shares_memory(got, out)
    with pytest.raises(ParameterError):
        pack_instance_rows(w, mat, order=[9000])
    with pytest.raises(ParameterError):
        pack_instance_rows(w, mat[:5])


def test_scene_move_keeps_the_parts_it_is_not_given():
    """Scene.move(rotations=…) turns objects in place: translations and scales stay (a bug once
    reset them to identity, which collapsed `prepass bench objects --move` onto the origin)."""
    from prepass.bench import objects_scene, move_objects
    from prepass.errors import ParameterError
    from prepass.geometry import box
    from prepass.scene import Scene

    scene = objects_scene(50)
    before = scene.world.copy()
    move_objects(scene, 0)
    after = scene.world
    np.testing.assert_allclose(after[:, :3, 3], before[:, :3, 3], atol=1e-12)  # positions kept
    assert not np.allclose(after[:, :3, :3], before[:, :3, :3])  # and they did turn
    s = Scene()
    s.add_instances(box(), translations=[(1, 2, 3), (4, 5, 6)], rotations=[(0, 0, 0.6, 0.8)] * 2)
    s.move([1], scales=[2.0])
    s.move([0], translations=[(7, 8, 9)])
    w = s.world
    np.testing.assert_allclose(w[1, :3, 3], (4, 5, 6))
    np.testing.assert_allclose(np.linalg.norm(w[1, :3, :3], axis=0), 2.0)  # scaled, rotation kept
    np.testing.assert_allclose(w[0, :3, 3], (7, 8, 9))
    np.testing.assert_allclose(w[0, :3, :3], w[1, :3, :3] / 2.0)  # rotation and scale of 0 kept
    before = s.world.copy()
    with pytest.raises(ParameterError):  # a bad part: nothing moves, not even the good parts
        s.move([0, 1], translations=[(5, 5, 5), (6, 6, 6)], rotations=np.zeros((2, 4)))
    np.testing.assert_array_equal(s.world, before)
    # any one part sets the count; the others broadcast
    q = np.tile([0.0, 0.0, 0.6, 0.8], (5, 1))
    assert len(s.add_instances(box(), rotations=q)) == 5
    ids = s.add_instances(box(), scales=np.full((4, 3), 2.0), translations=(1.0, 2.0, 3.0))
    assert len(ids) == 4 and np.allclose(s.world[ids, :3, 3], (1, 2, 3)) and np.allclose(s.world[ids, 0, 0], 2.0)
    assert len(s.add_instances(box(), scales=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])) == 6  # uniform, per object
    with pytest.raises(ParameterError, match="scales must have shape"):
        s.add_instances(box(), rotations=q, scales=np.ones((3, 3)))
    m = Scene()
    m.add_instances(box(), world=np.eye(4)[None])
    with pytest.raises(ParameterError, match=r"objects \[0\] were added with world matrices.*set_matrices"):
        m.move([0], translations=[(1, 0, 0)])


def test_remove_refuses_the_mark_of_a_removed_row():
    """move([-1]) moves the last object, but remove refuses negative indices: −1 is the mark its map
    gives removed rows, and an index kept and updated with that map must not remove the last object
    (found in review of a version that took them from the end)."""
    from prepass.errors import ParameterError
    from prepass.geometry import box
    from prepass.scene import Scene

    s = Scene()
    for x in range(4):
        s.add(box(), position=(x, 0, 0))
    s.move([-1], translations=[(9, 0, 0)])
    assert s.world[3, 0, 3] == 9
    kept = np.array([1, 2])
    kept = s.remove([1])[kept]  # another part of the program removed row 1
    assert kept.tolist() == [-1, 1]
    with pytest.raises(ParameterError, match=r"objects \[-1\] are not objects of this scene \(it has 3; −1 marks a removed row\)"):
        s.remove(kept)
    assert s.object_count == 3


def test_removing_objects_and_the_nodes_that_carry_them():
    """Scene.remove drops object rows (the later ones move down; the returned map says where), and
    their own nodes; Scene.remove_nodes drops a subtree with every object on it; SceneTree.remove
    alone refuses nodes that carry objects (before: they stayed drawn at the origin, and followed a
    later node that reused the row)."""
    from prepass.errors import ParameterError
    from prepass.geometry import box
    from prepass.scene import Material, Scene

    s = Scene()
    group = s.add_node(translation=(0, 5, 0))
    a = s.add(box(), Material(albedo=(1, 0, 0)), position=(1, 0, 0))
    b = s.add(box(), Material(albedo=(0, 1, 0)), position=(2, 0, 0), parent=group)
    assert b == 1
    c = s.add(box(), Material(albedo=(0, 0, 1)), position=(3, 0, 0))
    shared = s.add(box(), node=int(s.object_nodes[c]))  # a second object on c's node
    v0, nodes_before = s.objects_version, s.tree.count
    node_a, node_c = int(s.object_nodes[a]), int(s.object_nodes[c])
    with pytest.raises(ParameterError, match=r"objects \[0\].*remove_nodes"):
        s.tree.remove([node_a])
    assert s.tree.count == nodes_before and s.object_count == 4  # refused: nothing changed

    remap = s.remove([a, c])
    assert remap.tolist() == [-1, 0, -1, 1] and s.object_count == 2 and s.objects_version > v0
    assert not s.tree.alive[node_a] and s.tree.alive[node_c]  # c's node still carries `shared`
    assert np.allclose(s.world[:, :3, 3], [(2, 5, 0), (3, 0, 0)])
    assert np.allclose(s.material_rows[0, :3], (0, 1, 0))
    new = s.add(box(), position=(9, 9, 9))  # may reuse a freed node row: only the new object follows it
    assert np.allclose(s.world[:, :3, 3], [(2, 5, 0), (3, 0, 0), (9, 9, 9)])

    remap = s.remove_nodes([group])
    assert remap.tolist() == [-1, 0, 1] and s.object_count == 2
    assert np.allclose(s.world[:, :3, 3], [(3, 0, 0), (9, 9, 9)])
    assert not s.tree.alive[group]
    with pytest.raises(ParameterError, match="not objects of this scene"):
        s.remove([5])
    assert s.remove([]).tolist() == [0, 1]
    del shared, new


def test_scene_api_refuses_bad_values_with_the_parameter_named():
    """Found in review: these raised AttributeError / IndexError / TypeError from inside, or rendered
    NaN (ev100 = 200, an assigned NaN ambient)."""
    from prepass.geometry import box
    from prepass.scene import Camera, Material, Scene

    for bad in (1e6, -11, 200, "3", float("nan"), True):
        with pytest.raises(ParameterError, match=r"scene ev100 must be a number in \[-10, 30\]"):
            Scene(ev100=bad)
    s = Scene(ev100=np.float32(2.0))
    assert s.ev100 == 2.0
    for name in ("ambient", "background"):
        for bad in ((np.nan, 0, 0), (1, 2), "x", (-1, 0, 0)):
            with pytest.raises(ParameterError, match=f"{name} must be three non-negative numbers"):
                setattr(s, name, bad)
    with pytest.raises(ParameterError, match="scene ev100"):
        s.ev100 = 31
    with pytest.raises(ParameterError, match="scene camera must be a prepass Camera"):
        s.camera = None
    s.camera = Camera()
    with pytest.raises(ParameterError, match="objects need a prepass Mesh"):
        s.add("box", Material())
    with pytest.raises(ParameterError, match="material must be a prepass Material, got dict"):
        s.add(box(), {"albedo": (1, 0, 0)})
    assert s.object_count == 0 and s.tree.count == 0  # nothing half-added
    s.add(box())
    with pytest.raises(ParameterError, match=r"objects \[1000000\] are not objects of this scene \(it has 1\)"):
        s.move([10**6], translations=[(0, 0, 0)])
    with pytest.raises(ParameterError, match="not objects of this scene"):
        s.set_matrices([3], [np.eye(4)])
    s.move(slice(None), translations=[(1, 2, 3)])
    s.move(np.array([True]), scales=[(2, 2, 2)])
    np.testing.assert_allclose(s.world[0][:3, 3], (1, 2, 3))


def test_api_inputs_of_the_wrong_type_name_what_to_give(tmp_path):
    from prepass.api import render_to_file
    from prepass.assets.scenefile import parse_scene_text
    from prepass.renderers import RenderResult
    from prepass.scene import Scene

    for bad in (5, None, ""):
        with pytest.raises(ParameterError, match="output must be a file name"):
            render_to_file(Scene(), bad)
    for bad in (None, b"[render]\n"):
        with pytest.raises(ParameterError, match="parse_scene_text needs the scene file's text as a str"):
            parse_scene_text(bad)
    r = RenderResult((4, 4), 1.0, {"color": np.zeros((4, 4, 4), np.uint8)})
    with pytest.raises(KeyError, match=r"this result has no 'normals': it holds 'color' — ask for it with render"):
        r["normals"]
    # the arrays as a mapping (`in` had fallen back to r[0] and raised KeyError)
    assert "color" in r and "normals" not in r and 0 not in r
    assert list(r) == ["color"] == list(r.keys()) and [k for k, _ in r.items()] == ["color"]
    assert r.get("normals") is None and r.get("color") is r.arrays["color"]


def test_moving_no_objects_is_a_no_op():
    from prepass.geometry import box
    from prepass.scene import Scene

    s = Scene()
    s.add(box())
    s.move([], translations=np.zeros((0, 3)))
    s.set_matrices([], np.zeros((0, 4, 4)))
    np.testing.assert_allclose(s.world[0], np.eye(4))


def test_removing_an_object_with_its_child_object_frees_both_nodes():
    """Scene.remove frees the nodes it made where nothing else hangs on them — a parent removed in
    the same call as its child, or before it, included (found in review: each add-parent,
    add-child, remove-both round left the parent's node behind)."""
    from prepass.geometry import box
    from prepass.scene import Scene

    s = Scene()
    m = box((1, 1, 1))
    for _ in range(4):
        a = s.add(m, position=(0, 1, 0))
        b = s.add(m, position=(1, 0, 0), parent=int(s.object_nodes[a]))
        s.remove([a, b])
        assert s.object_count == 0 and int(s.tree.alive.sum()) == 0
    keep = s.add(m)
    child = s.add(m, parent=int(s.object_nodes[keep]))
    s.remove([keep])  # its node still carries the child's: it stays
    assert int(s.tree.alive.sum()) == 2 and s.object_count == 1 and child == 1
    s.remove([0])  # the child goes: the parent's node, kept for it, goes too (found in review: it stayed)
    assert s.object_count == 0 and int(s.tree.alive.sum()) == 0


def test_huge_quaternions_are_normalised_not_zeroed():
    """(1e200, 1e200, 0, 0) is the same rotation as (1, 1, 0, 0) (found in review: |q|² overflowed
    and the rotation became the zero quaternion, drawn as the identity)."""
    q = SceneTree._quats([(1e200, 1e200, 0, 0), (1, 1, 0, 0)], 2)
    np.testing.assert_allclose(q[0], q[1], atol=1e-15)
    np.testing.assert_allclose(q[0], [2 ** -0.5, 2 ** -0.5, 0, 0])


def test_scene_add_instances_checks_its_numbers_before_the_tree_changes():
    """A refused add_instances leaves no node behind, and albedo/specular/power are held to the
    ranges Material holds them to (found in review: 4,000 orphan nodes after four refused calls;
    albedo 1e300 and specular −5 accepted and drawn as inf / NaN pixels; raw numpy errors)."""
    from prepass.geometry import box
    from prepass.scene import Scene

    s = Scene()
    m = box((1, 1, 1))
    s.add(m)
    for kw in ({"albedo": [(1e300, 0.5, 0.5)]}, {"specular": [(-5, 0, 0)]}, {"albedo": "red"}, {"power": 0.5},
               {"albedo": [(0.5, 0.5, 0.5)] * 3}):
        with pytest.raises(ParameterError, match="albedo|specular|power"):
            s.add_instances(m, translations=np.zeros((1000, 3)), **kw)
    assert s.object_count == 1 and int(s.tree.alive.sum()) == 1
    ids = s.add_instances(m, translations=np.zeros((2, 3)), albedo=[(1, 0, 0)], power=[4, 8])
    assert s.power[ids].tolist() == [4, 8] and s.albedo[ids[1]].tolist() == [1, 0, 0]


def test_a_node_an_object_shares_is_freed_with_the_last_one():
    """Object A's node given to object B (node=): removing A keeps it for B, removing B then frees
    it (found in review: one node leaked per such pair)."""
    from prepass.geometry import box
    from prepass.scene import Scene

    s = Scene()
    m = box((1, 1, 1))
    for _ in range(3):
        a = s.add(m)
        s.add(m, node=int(s.object_nodes[a]))
        s.remove([0])
        assert int(s.tree.alive.sum()) == 1, "B still hangs on it"
        s.remove([0])
        assert int(s.tree.alive.sum()) == 0


@pytest.mark.parametrize("node", [1.7, True, "a", None])
def test_bind_skin_checks_its_node(node):
    """bind_skin's node is an integer node index (found in review: 1.7 and True bound node 1)."""
    from prepass.scene import Scene

    s = Scene()
    s.add_node()
    s.add_node()
    with pytest.raises(ParameterError, match="bind_skin: node must be an integer node index"):
        s.bind_skin(object(), [0], np.eye(4)[None], node)


def test_the_docs_geometry_is_reachable_from_the_package():
    import prepass

    assert prepass.geometry.box((1, 1, 1)).positions.shape[1] == 3


def test_remove_nodes_frees_a_parent_kept_for_the_child_it_removes():
    """A parent object removed first keeps its node for its child; remove_nodes(child) then frees
    both (found in review: the parent's node stayed until the next remove call)."""
    from prepass.geometry import box
    from prepass.scene import Scene

    s = Scene()
    m = box((1, 1, 1))
    p = s.add(m)
    s.add(m, parent=int(s.object_nodes[p]))
    s.remove([p])
    assert int(s.tree.alive.sum()) == 2
    s.remove_nodes([int(s.object_nodes[0])])
    assert s.object_count == 0 and int(s.tree.alive.sum()) == 0


def test_stamps_name_every_node_recomputed_since_a_version():
    """stamps > v: the nodes whose world matrix an update recomputed after version v, across any
    number of updates (changed_nodes() names only the last one's)."""
    t = SceneTree()
    root = t.add_nodes(np.full(1, -1))
    kids = t.add_nodes(np.repeat(root, 4))
    flat = t.add_nodes(np.full(100, -1))
    t.update()
    seen = t.version
    assert not (t.stamps > seen).any()
    t.set_translations(root, [(1.0, 0.0, 0.0)])
    t.update()
    t.set_translations(flat[:3], np.ones((3, 3)))
    t.update()
    assert sorted(np.flatnonzero(t.stamps > seen)) == sorted([*root, *kids, *flat[:3]])
    assert sorted(t.changed_nodes()) == sorted(flat[:3])  # the last update only
    t.update()  # nothing to do: nothing stamped
    assert sorted(np.flatnonzero(t.stamps > seen)) == sorted([*root, *kids, *flat[:3]])


def test_scene_add_takes_one_way_of_placing_an_object():
    """node=, matrix= and position/rotation_deg/scale are exclusive, in add and add_instances
    (found in review: add(position=…, node=n) silently put the object at the node, add(matrix=…,
    position=…) at the matrix); a part of zero rows adds no objects (it raised "must have shape
    (1, 3)")."""
    from prepass.geometry import box
    from prepass.scene import Scene

    s = Scene()
    m = box((1, 1, 1))
    n = s.add_node(translation=(5, 0, 0))
    for call in (lambda: s.add(m, position=(1, 2, 3), node=n), lambda: s.add(m, node=n, parent=n),
                 lambda: s.add(m, matrix=np.eye(4), rotation_deg=(0, 90, 0)),
                 lambda: s.add_instances(m, world=np.eye(4)[None], translations=(7, 7, 7)),
                 lambda: s.add_instances(m, nodes=[n], scales=(2, 2, 2)),
                 lambda: s.add_instances(m, nodes=[n], parent=n)):
        with pytest.raises(ParameterError, match="not both"):
            call()
    assert s.object_count == 0
    version = s.objects_version
    assert s.add_instances(m, translations=np.zeros((0, 3))).tolist() == []
    assert s.objects_version == version and not s.meshes  # nothing added: no cut, no mesh kept (review)
    with pytest.raises(ParameterError, match="parent"):
        s.add_instances(m, translations=np.zeros((0, 3)), parent=99)
    assert s.add_instances(m, rotations=np.zeros((0, 4)), scales=(2, 2, 2)).tolist() == []
    with pytest.raises(ParameterError, match="rotations"):
        s.add_instances(m, translations=np.zeros((0, 3)), rotations=np.zeros((5, 4)))
    for shape in ((0, 4, 4), (2, 4, 4), (3, 3)):  # one object's matrix (found in review: IndexError, two objects)
        with pytest.raises(ParameterError, match="object matrix must be 4×4"):
            s.add(m, matrix=np.zeros(shape))
    s.add(m, node=n)
    s.add(m, position=(1, 2, 3), scale=2)
    assert s.world[:, :3, 3].tolist() == [[5, 0, 0], [1, 2, 3]] and s.object_count == 2
    assert int(s.tree.alive.sum()) == 2


def test_bind_skin_takes_one_joint_node_per_joint_of_the_skin():
    """More joint nodes than the skin has joints is refused by name (found in review: it failed
    later with "the palette must be (2, 4, 4)")."""
    from prepass.scene import Scene
    from prepass.scene.mesh import Mesh
    from prepass.scene.skin import Skin

    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    mesh = Mesh(pos, np.tile([0, 0, 1], (3, 1)).astype(np.float32), np.zeros((3, 2), np.float32),
                np.tile([1, 0, 0, 1], (3, 1)).astype(np.float32), np.array([0, 1, 2], np.uint32),
                skin=Skin(np.zeros((3, 4), np.uint16), np.tile([1, 0, 0, 0], (3, 1)).astype(np.float32), 2))
    s = Scene()
    joints = [s.add_node() for _ in range(3)]
    node = s.add_node()
    with pytest.raises(ParameterError, match="3 joint nodes and 3 inverse bind matrices for a skin of 2 joints"):
        s.bind_skin(mesh, joints, np.tile(np.eye(4), (3, 1, 1)), node)
    s.bind_skin(mesh, joints[:2], np.tile(np.eye(4), (2, 1, 1)), node)


def _two_bone_box():
    """A 2 m box along x skinned to two joints, blended linearly between x = −1 and 1 (its positions
    and weights)."""
    from prepass.geometry import box
    from prepass.scene.mesh import Mesh
    from prepass.scene.skin import Skin

    bx = box((2.0, 0.4, 0.4))
    x = bx.positions[:, 0]
    weights = np.zeros((len(x), 4), np.float32)
    weights[:, 0] = 1 - np.clip((x + 1) / 2, 0, 1)
    weights[:, 1] = 1 - weights[:, 0]
    joints = np.zeros((len(x), 4), np.uint16)
    joints[:, 1] = 1
    return (Mesh(bx.positions, bx.normals, bx.uvs, bx.tangents, bx.indices, skin=Skin(joints, weights, 2)),
            bx.positions, weights)


@pytest.mark.parametrize("alone", [False, True])
@pytest.mark.parametrize("update_between", [False, True])
def test_binding_a_skin_again_replaces_its_binding(update_between, alone):
    """A second bind_skin of one mesh had added a second binding: moving a joint of the first
    moved the mesh again, undoing the new binding's pose (found in review)."""
    from prepass.scene import Scene

    mesh, other = _two_bone_box()[0], _two_bone_box()[0]
    s = Scene()
    j0, j1, k0, k1, n, o0, o1 = (s.add_node() for _ in range(7))
    s.add(mesh, node=n)
    ibm = np.tile(np.eye(4), (2, 1, 1))
    if not alone:  # another skin before it, which must keep following (alone: the diff review's
        s.bind_skin(other, [o0, o1], ibm, n)  # IndexError, every skin dropped then one bound)
    s.bind_skin(mesh, [j0, j1], ibm, n)
    if update_between:
        s.update_skins()
    s.bind_skin(mesh, [k0, k1], ibm, n)
    s.tree.set_translations([k1], [(0, 0, 1)])
    s.update_skins()
    assert mesh.posed()[0][:, 2].max() == pytest.approx(1.2)
    s.tree.set_translations([j1], [(0, 5, 0)])  # a joint of the replaced binding: nothing moves
    s.update_skins()
    assert mesh.posed()[0][:, 1].max() == pytest.approx(0.2) and mesh.posed()[0][:, 2].max() == pytest.approx(1.2)
    if not alone:
        s.tree.set_translations([o1], [(3, 0, 0)])
        s.update_skins()
        assert other.posed()[0][:, 0].max() == pytest.approx(4.0)
    assert len(s._skins) == (1 if alone else 2)


def test_skinned_bounds_in_one_batch_equal_each_mesh_s_own():
    """The renderer bounds re-posed skinned meshes (without morph targets) together; the boxes must
    be each mesh's own (Mesh.bounds), and hold the posed vertices."""
    from prepass.geometry import box, uv_sphere
    from prepass.renderers.scene_data import _mesh_bounds
    from prepass.scene.mesh import Mesh
    from prepass.scene.morph import Morph
    from prepass.scene.skin import Skin, skin_vertices_np

    rng = np.random.default_rng(3)
    meshes = []
    for k, base in enumerate([box((2.0, 0.4, 0.4)), uv_sphere(0.7, (12, 6)), box((1, 1, 1)), box((1, 2, 3))]):
        v = len(base.positions)
        joints = rng.integers(0, 3, (v, 4)).astype(np.uint16)
        weights = rng.uniform(0, 1, (v, 4)).astype(np.float32)
        if k == 2:  # one joint influences nothing: left out of the box
            joints[:] = np.minimum(joints, 1)
        morph = Morph(rng.normal(0, 0.1, (1, v, 3)), weights=[0.5]) if k == 3 else None
        mesh = Mesh(base.positions, base.normals, base.uvs, base.tangents, base.indices,
                    skin=Skin(joints, weights, 3), morph=morph)
        palette = np.tile(np.eye(4), (3, 1, 1))
        palette[:, :3, 3] = rng.normal(0, 2, (3, 3))
        palette[1, :3, :3] = np.diag([1.5, -0.5, 1.0])
        mesh.set_pose(palette)
        meshes.append(mesh)
    which = [0, 1, 2, 3]
    got = _mesh_bounds(meshes, which, np.array([3, 0, 1, 2, 0]))
    for f in range(4):
        want = np.array([meshes[i].bounds()[f] for i in (3, 0, 1, 2, 0)], np.float64)
        np.testing.assert_array_equal(got[f], want)
    for i in range(3):  # holds the posed vertices (no morph on these)
        m = meshes[i]
        pos = skin_vertices_np(m.positions, m.normals, m.tangents, m.skin.joints, m.skin.weights, m.skin.palette)[0]
        lo, hi = got[2][[1, 2, 3][i]], got[3][[1, 2, 3][i]]
        assert (pos >= lo - 1e-5).all() and (pos <= hi + 1e-5).all()


def test_a_refused_texture_ref_changes_neither_the_ref_nor_the_scene():
    """TextureRef fields are checked at assignment, texcoord as an integer (found in review:
    ref.texcoord = 5 was taken, then scene.add refused it after it had made the object's rows and
    node — a half-added object that changed later frames; an array texcoord gave "unhashable")."""
    from prepass.geometry import box
    from prepass.scene import Material, Scene
    from prepass.scene.materials import Texture, TextureRef

    tex = Texture(np.full((2, 2, 4), 255, np.uint8))
    ref = TextureRef(tex)
    for bad in (5, True, 1.0, np.array([1]), "1"):
        with pytest.raises(ParameterError, match="texcoord must be 0 or 1"):
            ref.texcoord = bad
        with pytest.raises(ParameterError, match="texcoord must be 0 or 1"):
            TextureRef(tex, bad)
    with pytest.raises(ParameterError, match="texture must be a Texture"):
        ref.texture = "brick.png"
    assert ref.texcoord == 0 and ref.texture is tex
    ref.texcoord = np.int64(1)
    assert ref.texcoord == 1 and type(ref.texcoord) is int
    # a material refused at its snapshot leaves the scene as it was
    s = Scene()
    m = box((1, 1, 1))
    material = Material(base_color_texture=ref)
    object.__setattr__(ref, "texcoord", 7)  # past the checks, as an edit numpy made in place might
    with pytest.raises(ParameterError):
        s.add(m, material)
    assert s.object_count == 0 and len(s.texture_sets) == 1 and not s._texset_index and int(s.tree.alive.sum()) == 0


def test_alive_at_reads_the_nodes_asked_for():
    t = SceneTree()
    a = t.add_nodes(np.full(4, -1))
    t.remove(a[1:2])
    assert t.alive_at(a).tolist() == [True, False, True, True] and t.alive_at(a).tolist() == t.alive[a].tolist()


def test_euler_angles_rotate_x_first_then_y_then_z():
    """rotation_deg is documented as XYZ Euler angles applied X first, R = Rz·Ry·Rx; tests used
    one axis at a time, where the order cannot show (found by a mutation in review). A hand-made
    Rz·Ry·Rx for three angles is the oracle of Scene.add's rotation and of trs_matrix (a scene
    file's glTF object)."""
    from prepass.geometry import box
    from prepass.scene import Scene, trs_matrix

    def axis(i, deg):
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        j, k = (i + 1) % 3, (i + 2) % 3
        m = np.eye(3)
        m[j, j], m[j, k], m[k, j], m[k, k] = c, -s, s, c
        return m

    angles = (30.0, 50.0, 70.0)
    want = axis(2, angles[2]) @ axis(1, angles[1]) @ axis(0, angles[0])
    assert not np.allclose(want, axis(0, angles[0]) @ axis(1, angles[1]) @ axis(2, angles[2]))  # order shows
    s = Scene()
    s.add(box((1, 1, 1)), position=(1, 2, 3), rotation_deg=angles, scale=2.0)
    m = np.asarray(s.world[0])
    assert np.allclose(m[:3, :3], want * 2.0, atol=1e-12) and np.allclose(m[:3, 3], (1, 2, 3))
    t = trs_matrix((1, 2, 3), angles, 2.0)
    assert np.allclose(t[:3, :3], want * 2.0, atol=1e-12)


def test_float_texture_images_outside_zero_to_one_are_refused():
    """The message said "uint8 or float in [0, 1]", but a 0–255 float image was clipped to white
    and NaN to black (found in review)."""
    from prepass.scene.materials import Texture

    with pytest.raises(ParameterError, match=r"float image must hold values in \[0, 1\], got 128 … 128 \(0–255"):
        Texture(np.full((4, 4, 3), 128.0))
    with pytest.raises(ParameterError, match=r"got nan … nan"):
        Texture(np.full((4, 4, 3), np.nan, np.float32))
    with pytest.raises(ParameterError, match=r"got -0.5 … 1"):
        Texture(np.r_[-0.5, 1.0].reshape(1, 2, 1))
    t = Texture(np.array([[[0.0, 0.5, 1.0, 1.0]]], np.float16))
    assert t.image.tolist() == [[[0, 128, 255, 255]]]


def test_a_bound_skin_poses_as_linear_blend_skinning_with_its_inverse_bind_matrices():
    """glTF skinning, written out here: v' = Σ_i w_i · world(node)⁻¹ · world(joint_i) · IBM_i · v,
    with inverse bind matrices that are no identity (every other test here used identities, for
    which the product's order does not matter: a mutation audit swapped world and IBM unnoticed),
    at bind time and after a joint moves, and with the mesh's node moved too."""
    from prepass.scene import Scene
    from prepass.scene.tree import compose_trs

    mesh, positions, weights = _two_bone_box()
    s = Scene()
    j0, j1, n = s.add_node(), s.add_node(), s.add_node()
    s.add(mesh, node=n)
    rng = np.random.default_rng(7)

    def trs():
        q = rng.normal(size=4)
        return compose_trs(rng.uniform(-2, 2, (1, 3)), (q / np.linalg.norm(q))[None], rng.uniform(0.5, 2, (1, 3)))[0]

    ibm = np.stack([trs(), trs()])
    s.tree.set_matrices([j0, j1, n], np.stack([trs(), trs(), trs()]))

    def expected():
        world = s.tree.world
        m = [np.linalg.inv(world[n]) @ world[j] @ ibm[i] for i, j in enumerate((j0, j1))]
        v = np.c_[positions.astype(np.float64), np.ones(len(positions))]
        out = sum(weights[:, i:i + 1].astype(np.float64) * (v @ m[i].T) for i in range(2))
        return out[:, :3]

    s.bind_skin(mesh, [j0, j1], ibm, n)
    np.testing.assert_allclose(mesh.posed()[0], expected(), atol=1e-4)
    s.tree.set_matrices([j1, n], np.stack([trs(), trs()]))
    s.update_skins()
    np.testing.assert_allclose(mesh.posed()[0], expected(), atol=1e-4)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_scene_guards_its_own_tree(how):
    """A copy of a Scene (copy.deepcopy, pickle) refuses to lose its objects' nodes from its tree
    as the original does — also once the original is gone (found in review: the weakly held guard
    had been shared with the copy, or could not be pickled)."""
    import copy
    import gc
    import pickle

    from prepass.errors import ParameterError
    from prepass.geometry import box
    from prepass.scene import Scene

    s = Scene()
    s.add(box())
    node = int(s.object_nodes[0])
    c = copy.deepcopy(s) if how == "deepcopy" else pickle.loads(pickle.dumps(s))
    del s
    gc.collect()
    with pytest.raises(ParameterError, match=r"objects \[0\].*remove_nodes"):
        c.tree.remove([node])
    assert c.tree.alive[node] and c.object_count == 1
    bare = copy.deepcopy(c.tree)  # a tree copied alone has no owner to ask
    assert bare.removal_guard is None and bare.remove([node]).tolist() == [node]


def test_a_refused_mesh_leaves_the_tree_as_it_was():
    """add / add_instances with a mesh whose numbers are not finite (a position past float32 became
    inf in the Mesh) refuse it before any node is made (found in a scene journey: each refused call
    had left its nodes behind, 3,000 orphans after three calls)."""
    from prepass.errors import ParameterError
    from prepass.geometry import box
    from prepass.scene import Mesh, Scene

    b = box()
    pos = np.array(b.positions, np.float64)
    pos[0, 0] = 1e39
    bad = Mesh(pos, b.normals, b.uvs, b.tangents, b.indices, name="bad")
    s = Scene()
    s.add(b)
    count, version = s.tree.count, s.objects_version
    for call in (lambda: s.add_instances(bad, translations=np.zeros((1000, 3))), lambda: s.add(bad),
                 lambda: s.add(bad, parent=int(s.object_nodes[0]))):
        with pytest.raises(ParameterError, match=r"mesh 'bad': positions contains NaN or inf"):
            call()
        assert s.tree.count == count and s.object_count == 1 and s.objects_version == version
    assert len(s.meshes) == 1


def test_mesh_edits_and_the_scenes_mesh_list_version_move_with_every_change():
    """The renderer skips its per-mesh checks while mesh_edits() and the scene's
    mesh_list_version stand still (renderers/scene_data.py, passes/skinning.py), so both must move
    with every change it would have seen: a mesh made, set_vertices, set_pose, set_morph_weights,
    a colours or positions assignment, a skin assigned; a new mesh in the scene (not a shared one),
    unused meshes dropped."""
    from prepass import Material, Scene
    from prepass.geometry import box
    from prepass.scene.mesh import Mesh, mesh_edits
    from prepass.scene.morph import Morph
    from prepass.scene.skin import Skin

    def moves(f):
        before = mesh_edits()
        f()
        return mesh_edits() != before

    base = box((1, 1, 1))
    v = len(base.positions)
    mesh = Mesh(base.positions, base.normals, base.uvs, base.tangents, base.indices,
                skin=Skin(np.zeros((v, 4), np.uint16), np.tile([1, 0, 0, 0], (v, 1)).astype(np.float32), 1),
                morph=Morph(np.zeros((1, v, 3), np.float32)))
    assert moves(lambda: box((1, 2, 3)))
    assert moves(lambda: mesh.set_vertices(positions=base.positions * 2))
    moved = np.eye(4)[None].copy()
    moved[0, :3, 3] = (1, 2, 3)
    assert moves(lambda: mesh.set_pose(moved))
    version = mesh.version
    assert not moves(lambda: mesh.set_pose(moved)) and mesh.version == version  # (the same pose: no change)
    assert moves(lambda: mesh.set_morph_weights([0.5]))
    assert moves(lambda: setattr(mesh, "colors", np.ones((v, 4), np.float32)))
    assert moves(lambda: setattr(mesh, "positions", base.positions))
    plain = box((1, 1, 1))
    assert moves(lambda: setattr(plain, "skin", None))
    assert not moves(lambda: plain.bounds())
    s = Scene()
    versions = [s.mesh_list_version]
    s.add(plain, Material())
    versions.append(s.mesh_list_version)
    s.add(plain, Material())  # shared: the same list
    versions.append(s.mesh_list_version)
    s.add(box((2, 2, 2)), Material())
    versions.append(s.mesh_list_version)
    assert versions[1] > versions[0] and versions[2] == versions[1] and versions[3] > versions[2]
    assert len(s.meshes) == 2
    s.remove([s.object_count - 1])  # the box's only object: its mesh leaves the list
    assert len(s.meshes) == 1 and s.mesh_list_version > versions[3]


def test_a_scene_pickled_before_the_mesh_list_version_existed_still_loads():
    """Scene.__setstate__ gives a state without mesh_list_version one (0): a Scene pickled by an
    older prepass renders (found in review: its first frame raised AttributeError)."""
    import pickle

    from prepass import Material, Scene
    from prepass.geometry import box

    s = Scene()
    s.add(box((1, 1, 1)), Material())
    state = pickle.loads(pickle.dumps(s)).__dict__.copy()
    del state["mesh_list_version"]
    old = Scene.__new__(Scene)
    old.__setstate__(state)
    assert old.mesh_list_version == 0 and len(old.meshes) == 1


def test_a_copied_skinned_mesh_owns_its_copied_skin_and_morph():
    """copy.deepcopy and pickle of a skinned, morphed Mesh (and so of a Scene holding it): the copy's
    Skin and Morph belong to the copy — posing the copy bumps the copy's version, not the
    original's — and pickling works (found in review: the deformers' weak reference to their owner
    made pickle fail, and a deep copy's skin posed the original mesh)."""
    import copy
    import pickle

    from prepass import Material, Scene
    from prepass.geometry import box
    from prepass.scene.mesh import Mesh
    from prepass.scene.morph import Morph
    from prepass.scene.skin import Skin

    base = box((1, 1, 1))
    v = len(base.positions)
    mesh = Mesh(base.positions, base.normals, base.uvs, base.tangents, base.indices,
                skin=Skin(np.zeros((v, 4), np.uint16), np.tile([1, 0, 0, 0], (v, 1)).astype(np.float32), 1),
                morph=Morph(np.zeros((1, v, 3), np.float32)))
    scene = Scene()
    scene.add(mesh, Material())
    pose = np.eye(4)[None].copy()
    pose[0, :3, 3] = (1, 2, 3)
    for copied in (copy.deepcopy(scene), pickle.loads(pickle.dumps(scene))):
        c = copied.meshes[0]
        assert c is not mesh and c.skin.owner is c and c.morph.owner is c and mesh.skin.owner is mesh
        before, original = c.version, mesh.version
        c.set_pose(pose)
        c.set_morph_weights([0.5])
        assert c.version == before + 2 and mesh.version == original
