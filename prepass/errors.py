"""The exception types prepass raises. Every error a user can cause is one of these."""

from __future__ import annotations


class PrepassError(Exception):
    """Base class of every error prepass raises on purpose."""


class NoAdapterError(PrepassError):
    """No WebGPU adapter could be found (no GPU driver and no lavapipe)."""


class GPUError(PrepassError):
    """A wgpu validation/out-of-memory error, named with the pass and shader involved."""


class ShaderError(PrepassError):
    """A WGSL file failed to compose or compile; the message names file:line."""

    def __init__(self, message: str, file: str | None = None, line: int | None = None):
        super().__init__(message)
        self.file = file
        self.line = line


class SceneFileError(PrepassError):
    """A scene file is malformed; names the file, the key and the line."""

    def __init__(self, message: str, path: str | None = None, key: str | None = None, line: int | None = None):
        where = str(path) if path else "<scene>"
        if line is not None:
            where += f":{line}"
        text = f"{where}: {key + ': ' if key else ''}{message}"
        super().__init__(text)
        self.path = path
        self.key = key
        self.line = line
        self.detail = message


class ParameterError(PrepassError, ValueError):
    """A bad argument to a public function (names the parameter and the fix)."""


class GltfError(PrepassError):
    """A glTF 2.0 file is malformed or exceeds a limit (see :mod:`prepass.assets.gltf`).

    ``json_path`` is the JSON Pointer (RFC 6901) of the offending value, e.g.
    ``"/accessors/3/count"`` or ``"/nodes/2/children/0"``; ``""`` (the whole
    document) for problems of the container itself (GLB header/chunks, JSON
    syntax, file size). The message names the file and the path.
    """

    def __init__(self, message: str, json_path: str = "", path=None):
        where = str(path) if path else "<gltf>"
        text = f"{where}: {json_path or '(document)'}: {message}"
        super().__init__(text)
        self.json_path = json_path
        self.path = path
        self.detail = message


def real_array(value, what: str):
    """``value`` as a float64 numpy array (a new one: the caller's stays theirs); a ParameterError
    naming ``what`` where it is not real numbers — strings and bools too, which numpy would parse
    ("3") or take as 1 (True) — or holds an int past float range. An object array of real numbers
    (Fractions, Decimals, big ints) is read element by element; anything else in it is NaN, which
    the callers' finiteness checks refuse. One rule for every array a user passes (lights,
    transforms, colours, camera vectors)."""
    import numpy as np

    try:
        a = np.asarray(value)
        if a.dtype.kind == "O":
            from .scene.materials import real_number

            a = np.vectorize(real_number, otypes=[np.float64])(a) if a.size else a.astype(np.float64)
        elif a.dtype.kind not in "iuf":
            raise TypeError
        return a.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{what} must be finite numbers, got {value!r}") from None
