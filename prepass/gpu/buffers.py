"""Typed, growable GPU buffers: one ``write`` (one queue upload) per kind of data per frame."""

from __future__ import annotations

import numpy as np


class DynamicBuffer:
    """A buffer that grows (power-of-two capacity) to fit what is written; ``version`` bumps on
    reallocation so callers know to rebuild bind groups."""

    MIN_SIZE = 256

    def __init__(self, device, usage, label: str):
        import wgpu

        self.device = device
        self.usage = usage | wgpu.BufferUsage.COPY_DST
        self.label = label
        self.buffer = None
        self.capacity = 0
        self.version = 0
        self.nbytes = 0

    @classmethod
    def capacity_for(cls, nbytes: int) -> int:
        """The size of the buffer that ``reserve(nbytes)`` allocates (the whole buffer is bound)."""
        cap = cls.MIN_SIZE
        while cap < nbytes:
            cap *= 2
        return cap

    def reserve(self, nbytes: int) -> None:
        """Make the buffer hold at least ``nbytes`` (contents are lost when it grows)."""
        if self.buffer is None or nbytes > self.capacity:
            cap = self.capacity_for(nbytes)
            if self.buffer is not None:
                self.buffer.destroy()
            self.buffer = self.device.create_buffer(label=self.label, size=cap, usage=self.usage)
            self.capacity = cap
            self.version += 1

    def write(self, data: np.ndarray) -> None:
        data = np.ascontiguousarray(data)
        nbytes = max(int(data.nbytes), 0)
        self.reserve(nbytes)
        if nbytes:
            self.device.queue.write_buffer(self.buffer, 0, data)
        self.nbytes = nbytes


def static_buffer(device, data: np.ndarray, usage, label: str):
    """A buffer created once with its contents (mesh vertices and indices)."""
    data = np.ascontiguousarray(data)
    size = max(int(data.nbytes), 4)
    size = (size + 3) // 4 * 4
    buf = device.create_buffer(label=label, size=size, usage=usage, mapped_at_creation=True)
    if data.nbytes:
        buf.write_mapped(data.tobytes() + b"\0" * (size - data.nbytes))
    buf.unmap()
    return buf


def bind_entries(resources) -> list[dict]:
    """Bind-group entries from ``{binding: resource}`` or a list (binding i = item i): a GPUBuffer
    is bound whole, anything else (a texture view, a sampler) as it is."""
    import wgpu

    items = sorted(resources.items()) if isinstance(resources, dict) else enumerate(resources)
    return [{"binding": k, "resource": {"buffer": r, "offset": 0, "size": r.size} if isinstance(r, wgpu.GPUBuffer) else r}
            for k, r in items]
