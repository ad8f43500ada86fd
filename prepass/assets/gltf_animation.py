"""glTF animation playback: an asset's animations sampled at a time and applied to the scene nodes
``add_gltf`` made, skinned primitives re-posed from the animated joints.

``sample_channel(channel, t)`` evaluates one channel (glTF 2.0 §3.11 and Appendix C; ``ChannelPack``
samples all the channels of an animation that interpolate alike at once, the same way): ``STEP``
holds the keyframe at or before t; ``LINEAR`` interpolates — rotations by spherical linear
interpolation along the shorter arc, as the spec asks; ``CUBICSPLINE`` is the cubic Hermite spline
of the keyframes' values and in/out tangents (scaled by the keyframe interval), rotations then
normalised. Before the first keyframe a channel holds its first value, after the last its last.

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

from ..errors import ParameterError


def _slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions a → b (xyzw) at u, along the shorter arc."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    d = float(a @ b)
    if d < 0.0:
        b, d = -b, -d
    if d > 0.9995:  # nearly equal: normalised lerp (the slerp's limit)
        q = a + u * (b - a)
    else:
        theta = np.arccos(min(d, 1.0))
        q = (np.sin((1.0 - u) * theta) * a + np.sin(u * theta) * b) / np.sin(theta)
    return q / np.linalg.norm(q)


def sample_channel(channel, t: float) -> np.ndarray:
    """The value of a GltfChannel at time ``t`` (float64: 3 for translation/scale, 4 for a rotation,
    the morph target count for weights)."""
    times = np.asarray(channel.times, np.float64)
    values = np.asarray(channel.values, np.float64)
    cubic = channel.interpolation == "CUBICSPLINE"
    n = len(times)
    # (in-tangent, value, out-tangent) per keyframe for CUBICSPLINE; weights come flat: T per keyframe
    values = values.reshape(n, 3, -1) if cubic else values.reshape(n, -1)
    vals = values[:, 1] if cubic else values
    if t <= times[0] or n == 1:
        return vals[0].copy()
    if t >= times[-1]:
        return vals[-1].copy()
    k = int(np.searchsorted(times, t, side="right")) - 1  # times[k] <= t < times[k + 1]
    t0, t1 = times[k], times[k + 1]
    u = (t - t0) / (t1 - t0)
    rotation = channel.path == "rotation"
    if channel.interpolation == "STEP":
        return vals[k].copy()
    if not cubic:
        return _slerp(vals[k], vals[k + 1], u) if rotation else vals[k] + u * (vals[k + 1] - vals[k])
    dt = t1 - t0
    p0, m0 = values[k, 1], values[k, 2] * dt  # value and out-tangent of k
    p1, m1 = values[k + 1, 1], values[k + 1, 0] * dt  # value and in-tangent of k + 1
    u2, u3 = u * u, u * u * u
    q = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1
    return q / np.linalg.norm(q) if rotation else q


class ChannelPack:
    """The channels of one animation that sample alike — one interpolation, rotations or vectors —
    as padded arrays, sampled all at once (``sample``: what ``sample_channel`` gives each, in one
    pass of numpy instead of a Python call per channel). Keyframe times are padded with +inf, the
    values with each channel's last."""

    def __init__(self, channels: list):
        self.channels = channels
        self.nodes = np.array([c.node for c in channels], np.int64)
        self.rotation = channels[0].path == "rotation"
        self.interpolation = channels[0].interpolation
        cubic = self.interpolation == "CUBICSPLINE"
        n = np.array([len(c.times) for c in channels], np.int64)
        width = np.asarray(channels[0].values).size // (int(n[0]) * (3 if cubic else 1))  # 3, 4, or T weights
        kmax = int(n.max())
        self.n = n
        self.times = np.full((len(channels), kmax), np.inf)
        self.values = np.zeros((len(channels), kmax, 3, width) if cubic else (len(channels), kmax, width))
        for i, c in enumerate(channels):  # construction time, once per animation
            v = np.asarray(c.values, np.float64).reshape((n[i], 3, width) if cubic else (n[i], width))
            self.times[i, :n[i]] = c.times
            self.values[i, :n[i]] = v
            self.values[i, n[i]:] = v[-1]

    def sample(self, t: float) -> np.ndarray:
        """(C, 3 or 4) float64: every channel at time ``t``."""
        rows = np.arange(len(self.n))
        cubic = self.interpolation == "CUBICSPLINE"
        vals = self.values[:, :, 1] if cubic else self.values
        first, last = vals[:, 0], vals[rows, self.n - 1]
        k = np.clip((self.times <= t).sum(axis=1) - 1, 0, np.maximum(self.n - 2, 0))  # times[k] <= t < times[k+1]
        k1 = np.minimum(k + 1, self.n - 1)
        t0, t1 = self.times[rows, k], self.times[rows, k1]
        span = t1 - t0  # 0 for a single-keyframe channel (which takes its value below)
        u = np.where(span > 0, (t - t0) / np.where(span > 0, span, 1.0), 0.0)[:, None]
        a, b = vals[rows, k], vals[rows, k1]
        if self.interpolation == "STEP":
            out = a.copy()
        elif not cubic:
            out = _slerp_rows(a, b, u[:, 0]) if self.rotation else a + u * (b - a)
        else:
            dt = (t1 - t0)[:, None]
            p0, m0 = a, self.values[rows, k, 2] * dt  # value and out-tangent of k
            p1, m1 = b, self.values[rows, k1, 0] * dt  # value and in-tangent of k + 1
            u2, u3 = u * u, u * u * u
            out = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1
            if self.rotation:
                out = out / np.linalg.norm(out, axis=1, keepdims=True)
        before = (t <= self.times[:, 0]) | (self.n == 1)
        after = t >= self.times[rows, self.n - 1]
        out = np.where(after[:, None], last, out)
        return np.where(before[:, None], first, out)


def _slerp_rows(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``_slerp`` of each row of unit quaternions (N, 4) at (N,) u."""
    d = np.sum(a * b, axis=1)
    b = np.where((d < 0)[:, None], -b, b)
    d = np.abs(d)
    near = d > 0.9995
    theta = np.arccos(np.minimum(d, 1.0))
    with np.errstate(invalid="ignore", divide="ignore"):  # the near rows take the normalised lerp
        s = np.sin(theta)
        q = (np.sin((1.0 - u) * theta)[:, None] * a + np.sin(u * theta)[:, None] * b) / s[:, None]
    q = np.where(near[:, None], a + u[:, None] * (b - a), q)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def channel_packs(animation) -> list:
    """The ChannelPacks of an animation's channels with keyframes: one per path, interpolation and
    (for morph weights) target count."""
    groups: dict = {}
    for c in animation.channels:
        if c.path in ("translation", "rotation", "scale", "weights") and len(c.times):
            cubic = c.interpolation == "CUBICSPLINE"
            width = np.asarray(c.values).size // (len(c.times) * (3 if cubic else 1))
            groups.setdefault((c.path, c.interpolation, width), []).append(c)
    return [ChannelPack(g) for g in groups.values()]


def _quat_from_matrix(m: np.ndarray) -> np.ndarray:
    """xyzw unit quaternion of a rotation matrix (3×3, orthonormal)."""
    w = np.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2, m[2, 1] - m[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2, m[0, 2] - m[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2, m[1, 0] - m[0, 1])
    q = np.array([x, y, z, w])
    return q / np.linalg.norm(q)


def _trs(t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(N, 4, 4) T·R·S from (N, 3) translations, (N, 4) xyzw quaternions and (N, 3) scales."""
    x, y, z, w = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    r = np.empty((len(q), 3, 3))
    r[:, 0] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1)
    r[:, 1] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1)
    r[:, 2] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)
    m = np.zeros((len(q), 4, 4))
    m[:, :3, :3] = r * s[:, None, :]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m


def seconds(value) -> float:
    """A time in seconds ≥ 0 from a number or a string ("0.25", "1/24"); ParameterError otherwise."""
    t = _seconds(value)
    if not np.isfinite(t) or t < 0:
        raise ParameterError(f"animation time must be a finite number of seconds ≥ 0, got {value!r}")
    return t


def _seconds(value) -> float:
    """A time in seconds from a number or a string ("0.25", "1/24"); NaN when it is neither."""
    if isinstance(value, str) and "/" in value:
        num, _, den = value.partition("/")
        try:
            return float(num) / float(den)
        except (ValueError, ZeroDivisionError):
            return float("nan")
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


class AnimationPlayer:
    """Plays an asset's animations on the scene ``add_gltf`` built from it (``add_gltf(...)["player"]``)."""

    def __init__(self, scene, asset, tree_nodes: np.ndarray, base: np.ndarray, skinned: list, morphed=()):
        self.scene, self.asset = scene, asset
        self.tree_nodes = np.asarray(tree_nodes, np.int64)
        self.base = np.asarray(base, np.float64)
        self.skinned = skinned  # [(gltf node, GltfPrimitive, Mesh)]
        self.morphed = list(morphed)  # [(gltf node, Mesh with a Morph)]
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
            self._r[i] = nd.rotation if nd.rotation is not None else _quat_from_matrix(m[:3, :3] / np.where(scale > 0, scale, 1.0))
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
        raise ParameterError(f"animation {animation!r} is not in the asset; its animations: {have}")

    def duration(self, animation) -> float:
        """Seconds from 0 to the animation's last keyframe."""
        a = self.asset.animations[self.index(animation)]
        return max((float(c.times[-1]) for c in a.channels if len(c.times)), default=0.0)

    def pose(self, animation, time: float, loop: bool = True) -> None:
        """Pose the scene at ``time`` seconds of ``animation`` (wrapped around its duration when
        ``loop``): the animated nodes' locals, then every skinned primitive."""
        k, t = self._time_of(animation, time, loop)
        if (k, t) == (self.current, self.time):
            return  # already posed there: the meshes keep their versions (and the caches their work)
        tr, rot, sc, driven, weights = self._sample(k, t)
        local = self._rest.copy()
        local[driven] = _trs(tr[driven], rot[driven], sc[driven])
        self._apply(local, driven)
        self._morph(weights)
        self.current, self.time = k, t

    def pose_blend(self, poses, loop: bool = True) -> None:
        """Pose the scene with a weighted blend of several animations: ``poses`` is a sequence of
        (animation, time, weight), weights ≥ 0 with a positive sum (normalised). Per node, the
        translations and scales are the weighted means of each animation's (a node an animation does
        not drive takes its rest value there), the rotations the shortest-arc slerp of two, or for
        more the normalised weighted sum of quaternions turned into one hemisphere; morph weights
        are weighted means too. ``loop`` wraps each time around its animation's duration."""
        poses = list(poses) if not isinstance(poses, (str, bytes)) else None
        if not poses:
            raise ParameterError("pose_blend needs (animation, time, weight) entries, at least one")
        parts = []
        for entry in poses:
            if not isinstance(entry, (tuple, list)) or len(entry) != 3:
                raise ParameterError(f"pose_blend entries are (animation, time, weight), got {entry!r}")
            k, t = self._time_of(entry[0], entry[1], loop)
            w = entry[2]
            if isinstance(w, bool) or not isinstance(w, (int, float, np.integer, np.floating)) or not np.isfinite(w) \
                    or w < 0:
                raise ParameterError(f"pose_blend weight must be a finite number ≥ 0, got {w!r}")
            parts.append((k, t, float(w)))
        total = sum(w for _, _, w in parts)
        if total <= 0:
            raise ParameterError("pose_blend weights must not all be 0")
        samples = [(self._sample(k, t), w / total) for k, t, w in parts if w > 0]
        tr = sum(w * x[0] for x, w in samples)
        sc = sum(w * x[2] for x, w in samples)
        quats = [(x[1], w) for x, w in samples]
        if len(quats) == 1:
            rot = quats[0][0]
        elif len(quats) == 2:
            (qa, _), (qb, wb) = quats
            rot = _slerp_rows(qa, qb, np.full(len(qa), wb))
        else:
            q0 = quats[0][0]
            rot = sum(w * np.where((np.sum(q * q0, axis=1) < 0)[:, None], -q, q) for q, w in quats)
            rot = rot / np.linalg.norm(rot, axis=1, keepdims=True)
        driven = np.logical_or.reduce([x[3] for x, _ in samples])
        from .gltf_scene import default_morph_weights

        weights = {}
        for node, _mesh in self.morphed:
            if any(node in x[4] for x, _ in samples):
                rest = default_morph_weights(self.asset, node)
                weights[node] = sum(w * np.asarray(x[4].get(node, rest), np.float64) for x, w in samples)
        local = self._rest.copy()
        local[driven] = _trs(tr[driven], rot[driven], sc[driven])
        self._apply(local, driven)
        self._morph(weights)
        self.current = self.time = None  # a blend: the next pose() poses again

    def _time_of(self, animation, time, loop: bool) -> tuple[int, float]:
        """(animation index, seconds) with the time wrapped around the duration when ``loop``."""
        k = self.index(animation)
        t = seconds(time)
        length = self.duration(k)
        if loop and length > 0:
            t = t % length
        return k, t

    def _sample(self, k: int, t: float):
        """Every node's (translation, rotation, scale) — the animation's where it drives the node,
        the rest elsewhere —, which nodes it drives, and {gltf node: morph weights} at time ``t``."""
        tr, rot, sc = self._t.copy(), self._r.copy(), self._s.copy()
        driven = np.zeros(len(tr), bool)
        if k not in self._packs:
            self._packs[k] = channel_packs(self.asset.animations[k])
        weights = {}  # gltf node → its morph weights at t
        for pack in self._packs[k]:  # per kind of channel (a few), each all its channels at once
            path = pack.channels[0].path
            if path == "weights":
                weights.update(zip(pack.nodes.tolist(), pack.sample(t)))
                continue
            {"translation": tr, "rotation": rot, "scale": sc}[path][pack.nodes] = pack.sample(t)
            driven[pack.nodes] = True
        return tr, rot, sc, driven, weights

    def rest(self) -> None:
        """Back to the file's rest pose: the nodes a pose moved, every skinned primitive, and the
        morph weights."""
        self._apply(self._rest, np.zeros(len(self._rest), bool))
        self._morph({})
        self.current = self.time = None

    def _morph(self, weights: dict) -> None:
        """Set the morphed meshes' weights: ``weights`` for the nodes an animation drives, the rest
        weights for the others (a mesh whose weights do not change keeps its version)."""
        from .gltf_scene import default_morph_weights

        for node, mesh in self.morphed:  # per morphed primitive (few)
            w = weights.get(node)
            w = default_morph_weights(self.asset, node) if w is None else w
            if not np.array_equal(np.asarray(w, np.float32), mesh.morph.weights):
                mesh.set_morph_weights(w)

    def _apply(self, local: np.ndarray, driven: np.ndarray) -> None:
        """Set the locals of the ``driven`` nodes — and of those an earlier pose moved, back to rest:
        the tree and the skins see one pose — then skin with ``local``."""
        idx = np.flatnonzero(driven | self._posed)
        self._posed = driven
        if len(idx):
            m = local[idx].copy()
            roots = self.parents[idx] < 0
            m[roots] = self.base @ m[roots]
            self.scene.tree.set_matrices(self.tree_nodes[idx], m)
        self._skin(local)

    def _skin(self, local: np.ndarray) -> None:
        from .gltf import _world_matrices

        if not self.skinned:
            return
        world = _world_matrices(self.parents, local)  # glTF world: the skinned meshes hang under the base
        for node, _prim, mesh in self.skinned:  # per skinned primitive: its palette (J matrices)
            skin = self.asset.skins[self.asset.nodes[node].skin]
            mesh.set_pose(world[skin.joints] @ skin.inverse_bind_matrices)
