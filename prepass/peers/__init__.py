"""Peer engines for ``prepass bench --compare``: the same benchmark scene built in another engine
and timed the same way (warm-up, then timed frames, readback of the final image included).

* ``pygfx`` — pygfx 0.17 on wgpu (extra ``prepass[peers]``), see :mod:`prepass.peers.pygfx`;
* ``pyrender`` — pyrender on OpenGL through headless EGL (or OSMesa), see :mod:`prepass.peers.pyrender`.

A peer that fails on a scene (pygfx cannot create ≥ 86 point lights on lavapipe, for example)
yields a record with null times and ``extra.error`` set; the benchmark goes on.
"""

from __future__ import annotations

import importlib.util

from ..errors import ParameterError

#: the peers that can follow moving objects (``bench --move``: ``sync``)
MOVING_PEERS = ("pygfx",)

#: peer name → (python module it needs, pip hint)
PEERS = {
    "pygfx": ("pygfx", "pip install 'prepass[peers]'  (pygfx==0.17.0)"),
    "pyrender": ("pyrender", "pip install pyrender  (and a headless GL: EGL from libegl1/libegl-mesa0, or libosmesa6)"),
}


def peer_missing(name: str) -> str | None:
    """None when the peer's package is importable, else why not (with the install hint)."""
    module, hint = PEERS[name]
    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        found = False
    return None if found else f"peer {name!r} needs the {module!r} package, which is not installed: {hint}"


def parse_peers(text: str | None) -> tuple[str, ...]:
    """``"pygfx,pyrender"`` → names, checked: unknown or not installed → ParameterError."""
    if text is None:
        return ()
    names = [p.strip() for p in str(text).split(",")]  # (an empty --compare "" is refused below)
    if any(not p for p in names):
        raise ParameterError(f"--compare must be a comma-separated list of peers ({', '.join(PEERS)}), got {text!r}")
    for nm in names:
        if nm not in PEERS:
            raise ParameterError(f"unknown peer {nm!r} for --compare; available: {', '.join(PEERS)}")
        why = peer_missing(nm)
        if why:
            raise ParameterError(why)
    return tuple(dict.fromkeys(names))


def get_peer(name: str, adapter_info: dict | None = None):
    """A peer object with ``measure(scene_label, n, scene, size, frames, warmup) -> record`` and
    ``close()``. The engine itself is imported on the first measurement."""
    parse_peers(name)
    if name == "pygfx":
        from .pygfx import PygfxPeer

        return PygfxPeer(adapter_info)
    from .pyrender import PyrenderPeer

    return PyrenderPeer(adapter_info)


def unsupported_features(scene) -> list[str]:
    """What ``scene`` uses that the peers do not build (they draw the meshes with their albedo,
    specular and power, and the lights): textures, shadows, screen-space AO / GI, blended or masked
    materials, particles. A ratio against a peer on such a scene compares different work."""
    out = []
    sets = [m for m in scene.texture_sets[1:] if m is not None]
    if any(m.textured for m in sets):
        out.append("textures")
    if any(m.alpha_mode != "opaque" for m in sets):
        out.append("alpha-masked or blended materials")
    if scene.lights.shadowed():
        out.append("shadows")
    if scene.ssao_options.get("enabled"):
        out.append("ssao")
    if scene.ssgi_options.get("enabled"):
        out.append("ssgi")
    if scene.particles:
        out.append("particles")
    return out


class BasePeer:
    name = "peer"

    def __init__(self, adapter_info: dict | None = None):
        self.adapter_info = adapter_info or {}
        self.adapter = "unknown"

    def frame_function(self, scene, size):  # pragma: no cover - abstract
        """Build ``scene`` in the engine; return a callable that renders and reads back one frame."""
        raise NotImplementedError

    def notes(self, scene) -> dict:
        return {"unsupported": unsupported_features(scene)}

    def sync(self, scene) -> None:
        """Copy the prepass scene's current object transforms into the engine (moving objects)."""
        raise NotImplementedError(f"{self.name}: moving objects are not supported by this peer")

    def measure(self, scene_label: str, n: int, scene, size, frames: int, warmup: int, mover=None) -> dict:
        from ..bench import make_record, time_frames

        extra = {"size": [int(size[0]), int(size[1])], "warmup": warmup, "objects": int(scene.object_count),
                 "lights": dict(scene.lights.counts), "error": None}
        try:
            extra.update(self.notes(scene))
            frame = self.frame_function(scene, size)
            if mover is not None:
                step = frame

                def frame():
                    mover()
                    self.sync(scene)
                    return step()

            wall, cpu, _ = time_frames(frame, frames, warmup)
            extra["frame_ms"] = [round(w * 1e3, 3) for w in wall]  # in the order timed, as prepass's records
        except Exception as exc:  # a peer failing must not end the benchmark: record it
            msg = " ".join(str(exc).split())
            extra["error"] = f"{type(exc).__name__}: {msg}"[:500]
            wall, cpu = [], []
        return make_record(scene_label, self.name, n, wall, cpu, frames, self.adapter, self.name, extra)

    def close(self) -> None:
        pass


__all__ = ["MOVING_PEERS", "PEERS", "BasePeer", "get_peer", "parse_peers", "peer_missing", "unsupported_features"]
