"""Turn wgpu errors into prepass exceptions that name the pass and the shader."""

from __future__ import annotations

import contextlib

from ..errors import GPUError


@contextlib.contextmanager
def gpu_errors(pass_name: str, shader: str | None = None):
    """Re-raise any wgpu.GPUError inside the block as prepass.GPUError."""
    import wgpu

    try:
        yield
    except wgpu.GPUError as exc:
        where = pass_name + (f" (shader {shader})" if shader else "")
        msg = str(exc).strip()
        raise GPUError(f"{where}: {msg}") from None
