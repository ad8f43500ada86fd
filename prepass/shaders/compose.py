"""WGSL composition: ``#include "lib/x.wgsl"`` with a line map.

The only text processing (DESIGN §2):
- ``#include "path"`` (path relative to the shaders folder) pastes that file
  once per composed shader; later includes of the same file are dropped;
- ``defines`` (a small dict of variant constants) become ``const NAME = value;``
  lines at the top, so variants are explicit and part of the cache key.

Every line of the composed code maps back to (file, line), so a naga error at
``wgsl:57:3`` is reported as ``materials/blinn.wgsl:12:3: …``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import ShaderError

SHADER_ROOT = Path(__file__).parent
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')


@dataclass(frozen=True)
class Composed:
    name: str
    code: str
    line_map: tuple  # composed line i (0-based) -> (file, 1-based line)
    files: tuple  # every file that went in, in order

    def locate(self, composed_line: int) -> tuple[str, int]:
        """Original (file, line) of a 1-based composed line."""
        if 1 <= composed_line <= len(self.line_map):
            return self.line_map[composed_line - 1]
        return (self.name, composed_line)


def _format_define(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return f"{value}i"
    if isinstance(value, float):
        return f"{value!r}f" if "e" not in repr(value) else f"{value:.9e}f"
    raise ShaderError(f"define values must be bool, int or float, got {value!r}")


def compose(name: str, defines: dict | None = None, source: str | None = None, root: Path = SHADER_ROOT) -> Composed:
    """Compose shader ``name`` (a path under ``root``), or ``source`` text labelled ``name``."""
    out: list[str] = []
    line_map: list[tuple[str, int]] = []
    seen: list[str] = []

    for k, v in sorted((defines or {}).items()):
        if not re.fullmatch(r"[A-Z_][A-Z0-9_]*", k):
            raise ShaderError(f"define names must be UPPER_CASE identifiers, got {k!r}")
        out.append(f"const {k} = {_format_define(v)};")
        line_map.append(("<defines>", len(out)))

    def emit(rel: str, text: str, stack: tuple):
        seen.append(rel)
        for i, line in enumerate(text.splitlines(), start=1):
            m = _INCLUDE.match(line)
            if m:
                inc = m.group(1)
                if inc in stack:
                    raise ShaderError(f"{rel}:{i}: include cycle through {inc!r}", rel, i)
                if inc not in seen:
                    path = (root / inc).resolve()
                    if not path.is_file() or root.resolve() not in path.parents:
                        raise ShaderError(f"{rel}:{i}: included file {inc!r} not found under shaders/", rel, i)
                    emit(inc, path.read_text(), stack + (inc,))
                out.append("")  # keep one line for the include itself
                line_map.append((rel, i))
                continue
            out.append(line)
            line_map.append((rel, i))

    if source is None:
        path = root / name
        if not path.is_file():
            raise ShaderError(f"shader {name!r} not found under {root}")
        source = path.read_text()
    emit(name, source, (name,))
    return Composed(name, "\n".join(out) + "\n", tuple(line_map), tuple(seen))


def map_compile_error(composed: Composed, message: str) -> ShaderError:
    """Rewrite a naga message's ``wgsl:L:C`` positions into original file:line."""
    from ..gpu.errors import wgsl_error_position

    pos = wgsl_error_position(message)
    # the first line of naga's report that says what is wrong
    summary = next(
        (ln.strip() for ln in message.splitlines() if "error" in ln.lower() and "validation error" not in ln.lower()),
        message.strip().splitlines()[0] if message.strip() else "compile error",
    )

    def repl(m):
        f, ln = composed.locate(int(m.group(1)))
        return f"{f}:{ln}:{m.group(2)}"

    detail = re.sub(r"wgsl:(\d+):(\d+)", repl, message)
    if pos:
        f, ln = composed.locate(pos[0])
        return ShaderError(f"{f}:{ln}:{pos[1]}: {summary}\n{detail}", f, ln)
    return ShaderError(f"{composed.name}: {summary}\n{detail}", composed.name, None)


def shader_module(gpu, name: str, defines: dict | None = None, source: str | None = None):
    """Cached GPUShaderModule for a composed shader; compile errors → ShaderError with file:line."""
    import wgpu

    key = (name, tuple(sorted((defines or {}).items())), source)

    def create():
        composed = compose(name, defines, source)
        try:
            return gpu.device.create_shader_module(label=name, code=composed.code)
        except wgpu.GPUError as exc:
            raise map_compile_error(composed, str(exc)) from None

    return gpu.caches.shader_modules.get(key, create)


def list_shaders(root: Path = SHADER_ROOT) -> list[str]:
    """Every .wgsl file under lib/, passes/, materials/, postfx/ (relative names, sorted)."""
    names = []
    for folder in ("lib", "passes", "materials", "postfx"):
        d = root / folder
        if d.is_dir():
            names.extend(sorted(f"{folder}/{p.name}" for p in d.glob("*.wgsl")))
    return names
