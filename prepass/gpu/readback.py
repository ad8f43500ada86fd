"""GPU → numpy readback that handles WebGPU's 256-byte row alignment.

``encode_copy`` records a texture→buffer copy into an existing command encoder
(so readback rides in the frame's one submission); after submit,
``Readback.to_numpy()`` maps the buffer and strips the row padding. Given a
``pool`` (gpu/pool.py), the mappable buffers come from it and go back after
reading, so a frame's readback allocates nothing in steady state.
"""

from __future__ import annotations

import numpy as np

#: format → (bytes per texel, numpy dtype, channels)
FORMAT_INFO = {
    "rgba8unorm": (4, np.uint8, 4),
    "rgba8unorm-srgb": (4, np.uint8, 4),
    "bgra8unorm": (4, np.uint8, 4),
    "r32float": (4, np.float32, 1),
    "rg32float": (8, np.float32, 2),
    "rgba16float": (8, np.float16, 4),
    "rgba16uint": (8, np.uint16, 4),
    "rg16float": (4, np.float16, 2),
    "r16float": (2, np.float16, 1),
    "rgba32float": (16, np.float32, 4),
    "depth32float": (4, np.float32, 1),
}

ROW_ALIGN = 256


def padded_bytes_per_row(width: int, bytes_per_texel: int) -> int:
    raw = width * bytes_per_texel
    return (raw + ROW_ALIGN - 1) // ROW_ALIGN * ROW_ALIGN


def strip_rows(data: np.ndarray, width: int, height: int, bytes_per_texel: int, bytes_per_row: int) -> np.ndarray:
    """Take a flat uint8 buffer of ``height`` padded rows; return (height, width*bpt) bytes."""
    rows = np.frombuffer(data, dtype=np.uint8, count=bytes_per_row * height).reshape(height, bytes_per_row)
    return rows[:, : width * bytes_per_texel]


class Readback:
    """A texture's copy into mappable buffers: one, or row bands where the padded image is larger
    than the device's ``max-buffer-size`` (a 16384² rgba16float image is 2 GiB, one byte past
    wgpu's 2³¹ − 1). Depth formats copy whole (WebGPU allows no partial copy of one): past the
    limit they are an error naming the size."""

    def __init__(self, device, texture, fmt: str, size, pool=None):
        import wgpu

        if fmt not in FORMAT_INFO:
            raise ValueError(f"readback of format {fmt!r} is not supported")
        self.device = device
        self.fmt = fmt
        self.width, self.height = int(size[0]), int(size[1])
        self.bpt, self.dtype, self.channels = FORMAT_INFO[fmt]
        self.bytes_per_row = padded_bytes_per_row(self.width, self.bpt)
        limit = int(device.limits.get("max-buffer-size", 1 << 28))
        rows = max(1, min(self.height, limit // self.bytes_per_row))
        if fmt.startswith("depth") and rows < self.height:
            from ..errors import ParameterError

            raise ParameterError(f"a {self.width}×{self.height} {fmt} image is {self.bytes_per_row * self.height} bytes, "
                                 f"more than this device's largest buffer ({limit}) and a depth image cannot be "
                                 "read back in parts: render a smaller size for this output")
        self.bands = [(y, min(rows, self.height - y)) for y in range(0, self.height, rows)]  # (first row, rows)
        usage = wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ
        self.pool = pool
        if pool is None:
            self.buffers = [device.create_buffer(label=f"readback-{fmt}", size=self.bytes_per_row * n, usage=usage)
                            for _, n in self.bands]
        else:
            self.buffers = [pool.acquire_buffer(self.bytes_per_row * n, usage, label=f"readback-{fmt}")
                            for _, n in self.bands]
        self.texture = texture

    def encode(self, encoder) -> "Readback":
        aspect = "depth-only" if self.fmt.startswith("depth") else "all"
        for (y, n), buf in zip(self.bands, self.buffers):
            encoder.copy_texture_to_buffer(
                {"texture": self.texture, "mip_level": 0, "origin": (0, y, 0), "aspect": aspect},
                {"buffer": buf, "offset": 0, "bytes_per_row": self.bytes_per_row, "rows_per_image": n},
                (self.width, n, 1),
            )
        return self

    def to_numpy(self) -> np.ndarray:
        """(H, W, C) array (C omitted for single-channel formats), dtype of the format."""
        out = np.empty((self.height, self.width * self.bpt), np.uint8)
        for (y, n), buf in zip(self.bands, self.buffers):
            buf.map_sync("read")
            try:
                raw = np.frombuffer(buf.read_mapped(copy=False), dtype=np.uint8)
                out[y:y + n] = strip_rows(raw, self.width, n, self.bpt, self.bytes_per_row)
            finally:
                buf.unmap()
            if self.pool is None:
                buf.destroy()
            else:  # read and unmapped: the next frame's copy may write it
                self.pool.release(buf)
        arr = out.view(self.dtype).reshape(self.height, self.width, self.channels)
        return arr[..., 0] if self.channels == 1 else arr


def encode_copy(device, encoder, texture, fmt: str, size, pool=None) -> Readback:
    return Readback(device, texture, fmt, size, pool).encode(encoder)


def read_buffer(device, buffer, dtype=np.float32) -> np.ndarray:
    """Copy a storage buffer into a mappable one and return it as a flat numpy array."""
    import wgpu

    staging = device.create_buffer(size=buffer.size, usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)
    enc = device.create_command_encoder()
    enc.copy_buffer_to_buffer(buffer, 0, staging, 0, buffer.size)
    device.queue.submit([enc.finish()])
    staging.map_sync("read")
    try:
        data = np.frombuffer(staging.read_mapped(copy=True), dtype=dtype).copy()
    finally:
        staging.unmap()
        staging.destroy()
    return data
