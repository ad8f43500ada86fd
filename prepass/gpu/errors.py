"""Turn wgpu errors into prepass exceptions that name the pass and the shader."""

from __future__ import annotations

import contextlib
import re

from ..errors import GPUError

_WGSL_POS = re.compile(r"wgsl:(\d+):(\d+)")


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


def wgsl_error_position(message: str) -> tuple[int, int] | None:
    """(line, column) of the first ``wgsl:L:C`` marker in a naga message, 1-based."""
    m = _WGSL_POS.search(message)
    return (int(m.group(1)), int(m.group(2))) if m else None
