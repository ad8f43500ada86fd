"""Keyframe animation, independent of any file format: channels sampled at a time, and the
transform maths a pose needs (DESIGN §7 scene/animation.py).

``sample_channel(channel, t)`` evaluates one channel — anything with ``times`` (K,), ``values``,
``interpolation`` ("STEP" | "LINEAR" | "CUBICSPLINE") and ``path`` ("translation" | "rotation" |
"scale" | "weights"), such as assets/gltf.py GltfChannel — by glTF 2.0 §3.11 and Appendix C:
``STEP`` holds the keyframe at or before t; ``LINEAR`` interpolates — rotations by spherical linear
interpolation along the shorter arc; ``CUBICSPLINE`` is the cubic Hermite spline of the keyframes'
values and in/out tangents (scaled by the keyframe interval), rotations then normalised. Before the
first keyframe a channel holds its first value, after the last its last. ``ChannelPack`` samples
all the channels that interpolate alike at once, the same way (``channel_packs`` groups an
animation's). ``trs_matrices`` composes T·R·S; ``seconds`` reads a time ("0.25", "1/24").
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError


#: a CUBICSPLINE rotation shorter than this is no direction: the nearer keyframe stands for it
CUBIC_ROTATION_MIN_NORM = 1e-6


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
    # glTF stores keyframe times as float32: a time that rounds to a keyframe's float32 is that
    # keyframe (frame k of a 24 fps clip, k/24, shows keyframe k, not k − 1 wherever float32(k/24) > k/24)
    on_key = np.flatnonzero(times.astype(np.float32) == np.float32(t))
    if on_key.size:
        t = float(times[on_key[-1]])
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
    if not rotation:
        return q
    norm = np.linalg.norm(q)
    if not norm > CUBIC_ROTATION_MIN_NORM:  # see ChannelPack.sample_times
        q, norm = (p0 if u < 0.5 else p1), np.linalg.norm(p0 if u < 0.5 else p1)
    return q / norm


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
        with np.errstate(over="ignore"):
            self.times32 = self.times.astype(np.float32)  # the padding stays inf

    def sample(self, t: float) -> np.ndarray:
        """(C, 3 or 4) float64: every channel at time ``t``."""
        return self.sample_times(np.array([t], np.float64))[0]

    def sample_times(self, times: np.ndarray) -> np.ndarray:
        """(T, C, 3 or 4) float64: every channel at each of the (T,) times (a crowd's poses at once)."""
        t = np.asarray(times, np.float64)[:, None]  # (T, 1) against (C,) channels
        # a time that rounds to a keyframe's float32 is that keyframe (as in sample_channel): (T, C)
        on_key = self.times32[None] == t.astype(np.float32)[..., None]
        last_hit = self.times.shape[1] - 1 - np.argmax(on_key[..., ::-1], axis=2)
        t = np.where(on_key.any(axis=2), self.times[np.arange(len(self.n))[None], last_hit], t)
        rows = np.arange(len(self.n))
        cubic = self.interpolation == "CUBICSPLINE"
        vals = self.values[:, :, 1] if cubic else self.values
        first, last = vals[:, 0], vals[rows, self.n - 1]
        # times[k] <= t < times[k+1], per time and channel
        k = np.clip((self.times[None] <= t[..., None]).sum(axis=2) - 1, 0, np.maximum(self.n - 2, 0))
        k1 = np.minimum(k + 1, self.n - 1)
        t0, t1 = self.times[rows, k], self.times[rows, k1]
        span = t1 - t0  # 0 for a single-keyframe channel (which takes its value below)
        u = np.where(span > 0, (t - t0) / np.where(span > 0, span, 1.0), 0.0)[..., None]
        a, b = vals[rows, k], vals[rows, k1]
        if self.interpolation == "STEP":
            out = a.copy()
        elif not cubic:
            if self.rotation:
                out = slerp_rows(a.reshape(-1, 4), b.reshape(-1, 4), u.reshape(-1)).reshape(a.shape)
            else:
                out = a + u * (b - a)
        else:
            dt = (t1 - t0)[..., None]
            p0, m0 = a, self.values[rows, k, 2] * dt  # value and out-tangent of k
            p1, m1 = b, self.values[rows, k1, 0] * dt  # value and in-tangent of k + 1
            u2, u3 = u * u, u * u * u
            out = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1
            if self.rotation:
                # the spline between two keys may pass through 0 (q and −q, the same rotation, with
                # zero tangents: a valid file): there the nearer key, which it interpolates
                norm = np.linalg.norm(out, axis=-1, keepdims=True)
                flat = ~(norm > CUBIC_ROTATION_MIN_NORM)
                if flat.any():
                    near = np.where(u < 0.5, p0, p1)
                    out = np.where(flat, near, out)
                    norm = np.where(flat, np.linalg.norm(near, axis=-1, keepdims=True), norm)
                out = out / norm
        before = (t <= self.times[:, 0]) | (self.n == 1)
        after = t >= self.times[rows, self.n - 1]
        out = np.where(after[..., None], last, out)
        return np.where(before[..., None], first, out)


def slerp_rows(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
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


def quat_from_matrix(m: np.ndarray) -> np.ndarray:
    """xyzw unit quaternion (w ≥ 0) of a rotation matrix (3×3, orthonormal). Shepperd's method:
    from the largest of w², x², y², z², the others by the off-diagonal sums and differences — exact
    at 180° too, where w = 0 and the signs of x, y, z come from m[i, j] + m[j, i] (found in review: a
    copysign of the differences, all 0 there, lost them: 180° about (1, −1, 0) came back about (1, 1, 0))."""
    m = np.asarray(m, np.float64)
    d = (m[0, 0] + m[1, 1] + m[2, 2], m[0, 0], m[1, 1], m[2, 2])
    k = int(np.argmax(d))
    if k == 0:
        s = np.sqrt(max(1.0 + d[0], 0.0)) * 2  # 4w
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif k == 1:
        s = np.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0)) * 2  # 4x
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif k == 2:
        s = np.sqrt(max(1.0 + m[1, 1] - m[0, 0] - m[2, 2], 0.0)) * 2  # 4y
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = np.sqrt(max(1.0 + m[2, 2] - m[0, 0] - m[1, 1], 0.0)) * 2  # 4z
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def trs_matrices(t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(N, 4, 4) T·R·S from (N, 3) translations, (N, 4) xyzw quaternions (normalised here) and
    (N, 3) scales: tree.compose_trs's arithmetic."""
    from .tree import compose_trs

    q = np.asarray(q, np.float64)
    return compose_trs(t, q / np.linalg.norm(q, axis=1, keepdims=True), s)


def seconds(value) -> float:
    """A time in seconds ≥ 0 from a number or a string ("0.25", "1/24"); ParameterError otherwise."""
    t = _seconds(value)
    if not np.isfinite(t) or t < 0:
        raise ParameterError(f"animation time must be a finite number of seconds ≥ 0, got {value!r}")
    return t


def _seconds(value) -> float:
    """A time in seconds from a number or a string ("0.25", "1/24"); NaN when it is neither (a bool
    or bytes too: True had been taken as 1 s)."""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    if isinstance(value, (bool, np.bool_, bytes, bytearray)):
        return float("nan")
    if isinstance(value, str) and "/" in value:
        num, _, den = value.partition("/")
        try:
            return float(num) / float(den)
        except (ValueError, ZeroDivisionError):
            return float("nan")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return float("nan")
