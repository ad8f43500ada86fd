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
