"""glTF animation playback: an asset's animations sampled at a time and applied to the scene nodes
``add_gltf`` made, skinned primitives re-posed from the animated joints.

Channels are sampled by scene/animation.py (``sample_channel``, ``ChannelPack``: glTF 2.0 §3.11 and
Appendix C), which this module re-exports.

``AnimationPlayer.pose(animation, time)`` samples every channel of one animation (``pose_blend``:
several, weighted — translations and scales averaged, rotations slerped), composes the
animated nodes' local matrices (T·R·S, the parts no channel drives kept from the node), sets them
on the SceneTree in one call, and re-poses every skinned primitive: its Mesh's palette becomes
joint world matrix × inverse bind matrix (``Mesh.set_pose``; one (J, 4, 4) product per skinned
primitive, no per-vertex work), and the renderer skins it on the GPU (passes/skinning.py). Nodes an earlier pose (of another animation) moved return to rest.
``time`` wraps around the animation's duration when ``loop`` (the default: time mod duration, so
the end is the start again); ``loop=False`` holds the last keyframe.

Morph-target ``weights`` channels set the weights of the node's morphed meshes
(``Mesh.set_morph_weights``; the renderer morphs them on the GPU); nodes an animation does not
drive keep their rest weights (the node's, else the mesh's).
"""

from __future__ import annotations

import numpy as np

from ..checks import real_number
from ..errors import ParameterError
from ..scene.animation import (ChannelPack, channel_packs, quat_from_matrix, sample_channel, seconds, slerp_rows,
                               trs_matrices)

__all__ = ["AnimationPlayer", "ChannelPack", "channel_packs", "sample_channel", "seconds"]


class AnimationPlayer:
    """Plays an asset's animations on the scene ``add_gltf`` built from it (``add_gltf(...)["player"]``)."""

    def __init__(self, scene, asset, tree_nodes: np.ndarray, base: np.ndarray, skinned: list, morphed=()):
        self.scene, self.asset = scene, asset
        self.tree_nodes = np.asarray(tree_nodes, np.int64)
        self._generations = scene.tree.generations[self.tree_nodes].copy()  # its nodes, not later ones
        self.base = np.asarray(base, np.float64)
        self.skinned = skinned  # [(gltf node, GltfPrimitive, Mesh)]
        self.morphed = list(morphed)  # [(gltf node, Mesh with a Morph)]
        from .gltf import node_morph_weights

        self._rest_weights = {node: node_morph_weights(asset, node) for node, _ in self.morphed}
        self.parents = asset.parents()
        nodes = asset.nodes
        self._t = np.zeros((len(nodes), 3))
        self._r = np.tile([0.0, 0.0, 0.0, 1.0], (len(nodes), 1))
        self._s = np.ones((len(nodes), 3))
        for i, nd in enumerate(nodes):  # construction time: each node's rest TRS
            m = np.asarray(nd.matrix, np.float64)
            self._t[i] = nd.translation if nd.translation is not None else m[:3, 3]
            scale = np.linalg.norm(m[:3, :3], axis=0)
            self._s[i] = nd.scale if nd.scale is not None else scale
            self._r[i] = nd.rotation if nd.rotation is not None else quat_from_matrix(m[:3, :3] / np.where(scale > 0, scale, 1.0))
        self._rest = asset.local_matrices().astype(np.float64)  # (N, 4, 4) the nodes' rest locals
        self.time = None
        self.current = None
        self._posed = np.zeros(len(nodes), bool)  # nodes an earlier pose moved off their rest
        self._packs: dict = {}  # animation index → its ChannelPacks (made on its first pose)

    @property
    def names(self) -> list[str]:
        """The animations' names (unnamed ones as "animation N")."""
        return [a.name or f"animation {i}" for i, a in enumerate(self.asset.animations)]

    def index(self, animation) -> int:
        """The index of ``animation`` (an index or a name); ParameterError listing them otherwise."""
        names = self.names
        if isinstance(animation, (int, np.integer)) and not isinstance(animation, bool) and 0 <= animation < len(names):
            return int(animation)
        if isinstance(animation, str) and animation in names:
            return names.index(animation)
        if isinstance(animation, str) and animation.isascii() and animation.isdecimal() and int(animation) < len(names):
            return int(animation)
        have = ", ".join(repr(n) for n in names) if names else "none"
        by_index = f" (or an index, 0 to {len(names) - 1})" if names else ""
        raise ParameterError(f"animation {animation!r} is not in the asset; its animations: {have}{by_index}")

    def duration(self, animation) -> float:
        """Seconds from 0 to the animation's last keyframe."""
        a = self.asset.animations[self.index(animation)]
        return max((float(c.times[-1]) for c in a.channels if len(c.times)), default=0.0)

    def pose(self, animation, time: float, loop: bool = True) -> None:
        """Pose the scene at ``time`` seconds of ``animation`` (wrapped around its duration when
        ``loop``): the animated nodes' locals, then every skinned primitive."""
        k, t = self._time_of(animation, time, loop)
        _check_alive(self)  # (before the same-time return: a removed asset's player refuses every pose)
        if (k, t) == (self.current, self.time):
            return  # already posed there: the meshes keep their versions (and the caches their work)
        _pose_group([self], k, np.array([t], np.float64))

    def pose_blend(self, poses, loop: bool = True) -> None:
        """Pose the scene with a weighted blend of several animations: ``poses`` is a sequence of
        (animation, time, weight), weights ≥ 0 with a positive sum (normalised). Per node, the
        translations and scales are the weighted means of each animation's (a node an animation does
        not drive takes its rest value there), the rotations the shortest-arc slerp of two, or for
        more the normalised weighted sum of quaternions turned into one hemisphere; morph weights
        are weighted means too. ``loop`` wraps each time around its animation's duration."""
        try:
            poses = list(poses) if not isinstance(poses, (str, bytes)) else None
        except TypeError:
            poses = None
        if not poses:
            raise ParameterError("pose_blend needs a sequence of (animation, time, weight) entries, at least one")
        parts = []
        for entry in poses:
            if not isinstance(entry, (tuple, list)) or len(entry) != 3:
                raise ParameterError(f"pose_blend entries are (animation, time, weight), got {entry!r}")
            k, t = self._time_of(entry[0], entry[1], loop)
            w = real_number(entry[2])  # (NaN for anything but a real; an int past float range: inf)
            if not (np.isfinite(w) and w >= 0):
                raise ParameterError(f"pose_blend weight must be a finite number ≥ 0, got {entry[2]!r}")
            parts.append((k, t, w))
        top = max(w for _, _, w in parts)
        if top <= 0:
            raise ParameterError("pose_blend weights must not all be 0")
        # normalised by the largest first: the sum of weights near 1e308 overflowed and zeroed the pose
        total = sum(w / top for _, _, w in parts)
        samples = [(self._sample(k, t), (w / top) / total) for k, t, w in parts if w > 0]
        tr = sum(w * x[0] for x, w in samples)
        sc = sum(w * x[2] for x, w in samples)
        quats = [(x[1], w) for x, w in samples]
        if len(quats) == 1:
            rot = quats[0][0]
        elif len(quats) == 2:
            (qa, _), (qb, wb) = quats
            rot = slerp_rows(qa, qb, np.full(len(qa), wb))
        else:
            q0 = quats[0][0]
            rot = sum(w * np.where((np.sum(q * q0, axis=1) < 0)[:, None], -q, q) for q, w in quats)
            rot = rot / np.linalg.norm(rot, axis=1, keepdims=True)
        driven = np.logical_or.reduce([x[3] for x, _ in samples])
        weights = {node: sum(w * np.asarray(x[4].get(node, rest), np.float64) for x, w in samples)
                   for node, rest in self._rest_weights.items() if any(node in x[4] for x, _ in samples)}
        self._pose_with(tr, rot, sc, driven, weights)
        self.current = self.time = None  # a blend: the next pose() poses again

    def _pose_with(self, tr, rot, sc, driven, weights: dict) -> None:
        """Pose the scene with per-node T, R, S (those of the ``driven`` nodes applied) and morph
        ``weights`` ({gltf node: weights}; the rest weights for the others)."""
        _check_alive(self)
        _pose_trs([self], tr[None], rot[None], sc[None], driven, {n: np.asarray(w)[None] for n, w in weights.items()})

    def _time_of(self, animation, time, loop: bool) -> tuple[int, float]:
        """(animation index, seconds) with the time wrapped around the duration when ``loop``."""
        if not isinstance(loop, (bool, np.bool_)):  # "false" would loop
            raise ParameterError(f"animation loop must be true or false, got {loop!r}")
        k = self.index(animation)
        t = seconds(time)
        length = self.duration(k)
        if loop and length > 0:
            t = t % length
        return k, t

    def _sample(self, k: int, t: float):
        """Every node's (translation, rotation, scale) at time ``t`` — the animation's where it drives
        the node, the rest elsewhere —, which nodes it drives, and {gltf node: morph weights}."""
        tr, rot, sc, driven, weights = self._sample_times(k, np.array([t], np.float64))
        return tr[0], rot[0], sc[0], driven, {node: w[0] for node, w in weights.items()}

    def _sample_times(self, k: int, times: np.ndarray):
        """_sample at each of (P,) ``times`` at once: (P, N, 3 | 4 | 3) T, R, S, the (N,) driven
        nodes, {gltf node: (P, targets) morph weights}."""
        if k not in self._packs:
            self._packs[k] = channel_packs(self.asset.animations[k])
        count = len(times)
        tr = np.repeat(self._t[None], count, 0)
        rot = np.repeat(self._r[None], count, 0)
        sc = np.repeat(self._s[None], count, 0)
        driven = np.zeros(len(self._t), bool)
        weights = {}
        for pack in self._packs[k]:  # per kind of channel (a few), each all its channels at once
            values = pack.sample_times(times)  # (P, C, w)
            path = pack.channels[0].path
            if path == "weights":
                weights.update((node, values[:, c]) for c, node in enumerate(pack.nodes.tolist()))
                continue
            {"translation": tr, "rotation": rot, "scale": sc}[path][:, pack.nodes] = values
            driven[pack.nodes] = True
        return tr, rot, sc, driven, weights

    def rest(self) -> None:
        """Back to the file's rest pose: the nodes a pose moved, every skinned primitive, and the
        morph weights."""
        self._pose_with(self._t, self._r, self._s, np.zeros(len(self._rest), bool), {})
        self.current = self.time = None

    def _morph(self, weights: dict) -> None:
        """Set the morphed meshes' weights: ``weights`` for the nodes an animation drives, the rest
        weights for the others (Morph.set_weights leaves a mesh whose weights do not change alone)."""
        for node, mesh in self.morphed:  # per morphed primitive (few)
            mesh.set_morph_weights(weights.get(node, self._rest_weights[node]))


def pose_players(players, animation, times, loop: bool = True) -> None:
    """Pose a crowd at once: ``players[i]`` at ``times[i]`` seconds of ``animation`` (a name or an
    index; ``times`` a sequence, or one time for all), as ``players[i].pose(animation, times[i],
    loop)`` would — the same matrices, palettes and morph weights — in a few numpy passes per
    asset (channel sampling, TRS, world matrices, palettes for every player at once) and one
    scene-tree update per scene, instead of a dozen numpy calls per player. Players of different
    assets or scenes are posed in groups; a player already at that time is left alone."""
    try:
        players = list(players) if not isinstance(players, AnimationPlayer) else [players]
    except TypeError:
        raise ParameterError(f"pose_players needs a sequence of AnimationPlayers, got {type(players).__name__}") from None
    for p in players:
        if not isinstance(p, AnimationPlayer):
            raise ParameterError(f"pose_players needs AnimationPlayers (add_gltf(...)['player']), got {type(p).__name__}")
    if np.ndim(times) == 0:
        times = [times] * len(players)
    times = list(times)
    if len(times) != len(players):
        raise ParameterError(f"pose_players: {len(players)} players but {len(times)} times")
    if len({id(p) for p in players}) != len(players):
        raise ParameterError("pose_players: a player is listed more than once (it can take one pose per call)")
    for p in players:  # every player checked before any is posed (a refused call changes nothing)
        _check_alive(p)
    groups: dict = {}
    for p, t in zip(players, times):
        k, t = p._time_of(animation, t, loop)  # validates the animation and the time
        if (k, t) != (p.current, p.time):
            groups.setdefault((id(p.asset), id(p.scene)), []).append((p, k, t))
    for group in groups.values():
        _pose_group([g[0] for g in group], group[0][1], np.array([g[2] for g in group], np.float64))


def _check_alive(p) -> None:
    tree = p.scene.tree
    if not (np.array_equal(tree.generations[p.tree_nodes], p._generations) and tree.alive_at(p.tree_nodes).all()):
        raise ParameterError("the animation's nodes were removed from the scene (scene.remove / remove_nodes): "
                             "add the asset again to play it")


def _pose_group(players: list, k: int, times: np.ndarray) -> None:
    """pose_players for players of one asset in one scene at (P,) ``times`` of animation ``k``."""
    _pose_trs(players, *players[0]._sample_times(k, times))
    for p, t in zip(players, times):
        p.current, p.time = k, float(t)


def _pose_trs(players: list, tr, rot, sc, driven, weights: dict) -> None:
    """Pose players of one asset in one scene with per-player, per-node (P, N, ·) T, R, S — those of
    the (N,) ``driven`` nodes applied, the rest locals elsewhere — and morph ``weights`` ({gltf
    node: (P, targets)}; the rest weights for the others): the scene tree (the driven nodes, and
    those an earlier pose moved, back to rest) in one update, the skins' palettes, the morphs."""
    p0, count = players[0], len(players)  # (their nodes checked by pose, pose_players and _pose_with)
    local = np.repeat(p0._rest[None], count, 0)  # (P, N, 4, 4)
    n = int(driven.sum())
    local[:, driven] = trs_matrices(tr[:, driven].reshape(-1, 3), rot[:, driven].reshape(-1, 4),
                                    sc[:, driven].reshape(-1, 3)).reshape(count, n, 4, 4)
    # per player, the driven nodes and those its own earlier pose moved (back to rest) — not another
    # player's: a node moved by hand on one copy kept while another copy is posed (found in review)
    pi, ni = np.nonzero(driven[None] | np.stack([p._posed for p in players]))
    if len(pi):
        m = local[pi, ni]
        roots = p0.parents[ni] < 0
        m[roots] = np.stack([p.base for p in players])[pi[roots]] @ m[roots]
        nodes = np.stack([p.tree_nodes for p in players])[pi, ni]
        p0.scene.tree.set_matrices(nodes, m)
    # the skins follow their joints' tree nodes (Scene.bind_skin), lights and cameras theirs
    p0.scene.update_bound()
    for i, p in enumerate(players):
        p._posed = driven
        p._morph({node: w[i] for node, w in weights.items()})
