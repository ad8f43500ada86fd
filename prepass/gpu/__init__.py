"""GPU layer: adapter choice, device, caches, texture pool, readback, errors, timestamps."""

from .caches import GPUCaches, NamedCache
from .device import ADAPTER_CHOICES, GPU, adapter_report, choose_adapter, get_gpu, resolve_preference
from .errors import gpu_errors
from .pool import TexturePool
from .readback import Readback, encode_copy, read_buffer

__all__ = [
    "ADAPTER_CHOICES", "GPU", "GPUCaches", "NamedCache", "Readback", "TexturePool", "adapter_report",
    "choose_adapter", "encode_copy", "get_gpu", "gpu_errors", "read_buffer", "resolve_preference",
]
