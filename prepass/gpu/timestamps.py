"""Per-pass GPU times through timestamp queries (adapters with the "timestamp-query" feature).

Each frame pass gets two query slots: the first render pass it begins writes the
beginning slot, every render pass it begins writes the end slot (so the last one
wins). After the frame the slots are resolved into a buffer in the frame's one
submission and read back.

Units: WebGPU defines timestamps in nanoseconds; wgpu-native passes Vulkan's
ticks through, which on lavapipe (and NVIDIA/AMD) is a 1 ns period. Adapters
with another period would scale these figures (documented in docs/benchmarks.md).
"""

from __future__ import annotations

import numpy as np


class TimestampsUnsupported(Exception):
    pass


class Timestamps:
    def __init__(self, gpu, max_passes: int = 32):
        import wgpu

        if "timestamp-query" not in gpu.features:
            raise TimestampsUnsupported(f"adapter {gpu.describe()} has no timestamp-query")
        self.device = gpu.device
        self.capacity = 2 * max_passes
        self.query_set = self.device.create_query_set(type="timestamp", count=self.capacity)
        self.resolve_buffer = self.device.create_buffer(
            size=8 * self.capacity, usage=wgpu.BufferUsage.QUERY_RESOLVE | wgpu.BufferUsage.COPY_SRC)
        self.read_buffer = None
        self.names: list[str] = []
        self.begun: set[str] = set()

    def begin_frame(self, pass_names) -> None:
        self.names = list(pass_names)[: self.capacity // 2]
        self.begun = set()

    def writes_for(self, pass_name: str) -> dict:
        i = self.names.index(pass_name)
        w = {"query_set": self.query_set, "end_of_pass_write_index": 2 * i + 1}
        if pass_name not in self.begun:
            w["beginning_of_pass_write_index"] = 2 * i
            self.begun.add(pass_name)
        return w

    def resolve(self, encoder) -> None:
        import wgpu

        n = 2 * len(self.names)
        if n == 0:
            return
        encoder.resolve_query_set(self.query_set, 0, n, self.resolve_buffer, 0)
        self.read_buffer = self.device.create_buffer(size=8 * n, usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)
        encoder.copy_buffer_to_buffer(self.resolve_buffer, 0, self.read_buffer, 0, 8 * n)

    def read(self) -> dict:
        """{pass name: GPU milliseconds} for the passes that began a render pass this frame."""
        if self.read_buffer is None:
            return {}
        self.read_buffer.map_sync("read")
        try:
            t = np.frombuffer(self.read_buffer.read_mapped(copy=True), dtype=np.uint64).astype(np.int64)
        finally:
            self.read_buffer.unmap()
            self.read_buffer.destroy()
            self.read_buffer = None
        out = {}
        for i, name in enumerate(self.names):
            if name in self.begun:
                out[name] = max(int(t[2 * i + 1] - t[2 * i]), 0) / 1e6
        return out
