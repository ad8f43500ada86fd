"""Transient GPU resource pool keyed by descriptor.

Frames ask for render targets by (size, format, usage, samples) and for readback
buffers by (bytes, usage); each is handed out once per frame and returned when the
frame is done, so steady-state rendering allocates nothing (a fresh 1280×720 readback
buffer cost ~2.4 ms a frame on lavapipe: the first touch of its pages). A descriptor
no frame asked for in the last ``KEEP_FRAMES`` frames (a window resized through many
sizes) has its free resources destroyed, so the pool's memory stays bounded by what
recent frames use.
"""

from __future__ import annotations

from collections import defaultdict


class TexturePool:
    KEEP_FRAMES = 8  # frames a descriptor's free textures are kept without being asked for

    def __init__(self, device):
        self.device = device
        self._free: dict[tuple, list] = defaultdict(list)
        self._last: dict[tuple, int] = {}  # descriptor → the frame that last asked for it
        self.frame = 0
        self.created = 0
        self.reused = 0
        self.destroyed = 0

    @staticmethod
    def key(size, fmt, usage, samples=1) -> tuple:
        return (int(size[0]), int(size[1]), str(fmt), int(usage), int(samples))

    def _take(self, k):
        """A free resource of descriptor ``k`` (marked asked for this frame), or None: make one."""
        self._last[k] = self.frame
        free = self._free[k]
        if free:
            self.reused += 1
            return free.pop()
        self.created += 1
        return None

    def acquire(self, size, fmt, usage, samples=1, label=""):
        k = self.key(size, fmt, usage, samples)
        tex = self._take(k)
        if tex is not None:
            return tex
        tex = self.device.create_texture(
            label=label or f"pool-{fmt}", size=(k[0], k[1], 1), format=fmt, usage=usage, sample_count=k[4]
        )
        tex._prepass_pool_key = k
        return tex

    def acquire_buffer(self, nbytes: int, usage, label=""):
        """A buffer of ``nbytes`` bytes and ``usage`` (unmapped), pooled like the textures."""
        k = ("buffer", int(nbytes), int(usage))
        buf = self._take(k)
        if buf is not None:
            return buf
        buf = self.device.create_buffer(label=label or "pool-buffer", size=k[1], usage=usage)
        buf._prepass_pool_key = k
        return buf

    def release(self, resource) -> None:
        """A texture or buffer from this pool back (a buffer unmapped)."""
        self._free[resource._prepass_pool_key].append(resource)

    def end_frame(self) -> None:
        """A frame is done (its textures released): destroy the free textures of descriptors no
        frame asked for in the last KEEP_FRAMES frames."""
        self.frame += 1
        for k in [k for k, f in self._last.items() if self.frame - f > self.KEEP_FRAMES]:
            for res in self._free.pop(k, []):
                res.destroy()
                self.destroyed += 1
            del self._last[k]

    def stats(self) -> dict:
        return {"created": self.created, "reused": self.reused, "destroyed": self.destroyed,
                "free": sum(len(v) for v in self._free.values())}

    def clear(self) -> None:
        for lst in self._free.values():
            for t in lst:
                t.destroy()
        self._free.clear()
        self._last.clear()
