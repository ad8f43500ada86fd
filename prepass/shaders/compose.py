"""WGSL composition: ``#include "lib/x.wgsl"`` with a line map.

The only text processing (DESIGN §2):
- ``#include "path"`` (path relative to the shaders folder) pastes that file
  once per composed shader; later includes of the same file are dropped;
- ``defines`` (a small dict of variant constants) become ``const NAME = value;``
  lines at the top, so variants are explicit and part of the cache key.

Every line of the composed code maps back to (file, line), so a naga error at
``wgsl:57:3`` is reported as ``materials/standard.wgsl:12:3: …``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import ShaderError

SHADER_ROOT = Path(__file__).parent
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*(//.*)?$')  # (a trailing comment allowed)
_F32_MAX = 3.4028234663852886e38
_I32 = (-(2**31) + 1, 2**31 - 1)  # WGSL has no literal for −2³¹ (it is −(2147483648i))

#: The define sets each shader is built with (every variant the renderer uses);
#: a shader not listed needs no defines: ``[{}]``. ``prepass shaders`` and the
#: tests compile every entry.
VARIANTS: dict[str, list[dict]] = {
    "materials/standard.wgsl": [{"TEXTURED": t, "MASKED": m} for t in (False, True) for m in (False, True)],
    # operator 0..3 (aces, reinhard, hable, linear) × enabled-stage bits (0 = plain, 127 = every stage)
    "passes/output.wgsl": [{"TONE_OPERATOR": op, "TONE_FLAGS": f} for op in range(4) for f in (0, 127)],
    # the light types the tiled light pass sums (at least one)
    "passes/light_tiled.wgsl": [{"POINT_LIGHTS": bool(m & 1), "SPOT_LIGHTS": bool(m & 2), "DIRECTIONAL_LIGHTS": bool(m & 4),
                                 "SLOTS": 8} for m in range(1, 8)],
    "passes/light_tiled_common.wgsl": [{"SLOTS": 8}, {"SLOTS": 4}],
    # … and cs_shade's texels per invocation (8: full tiles, 4: tiles at most half covered)
    "passes/light_tiled_subgroup.wgsl": [{"POINT_LIGHTS": bool(m & 1), "SPOT_LIGHTS": bool(m & 2),
                                          "DIRECTIONAL_LIGHTS": bool(m & 4), "SLOTS": slots}
                                         for m in range(1, 8) for slots in (8, 4)],
    # ambient occlusion: fs_blur's axis (0 x, 1 y, 2 no blur)
    "passes/ssao.wgsl": [{"AXIS": a, "SLICES": 4, "STEPS": 4} for a in range(3)],
    "passes/ssao_msaa.wgsl": [{"AXIS": a, "SLICES": 4, "STEPS": 4} for a in range(3)],
    "passes/ssgi.wgsl": [{"AXIS": a, "SLICES": 4, "STEPS": 4} for a in range(3)],
    "passes/ssgi_msaa.wgsl": [{"AXIS": a, "SLICES": 4, "STEPS": 4} for a in range(3)],
    "passes/ssao_half.wgsl": [{"AXIS": a, "SLICES": 4, "STEPS": 4} for a in range(3)],
    "passes/ssgi_half.wgsl": [{"AXIS": a, "SLICES": 4, "STEPS": 4} for a in range(3)],
}

#: Files that are only ever included — they call a function their includers define — and compile as
#: part of those (``prepass shaders`` and the tests compile the includers).
INCLUDE_ONLY: dict[str, tuple[str, ...]] = {
    "passes/ssao_common.wgsl": ("passes/ssao.wgsl", "passes/ssao_msaa.wgsl", "passes/ssao_half.wgsl",
                                "passes/ssgi_common.wgsl"),
    "passes/ssgi_common.wgsl": ("passes/ssgi.wgsl", "passes/ssgi_msaa.wgsl", "passes/ssgi_half.wgsl"),
}


#: Shaders that need a device feature to compile (``prepass shaders`` skips them, saying so, on a
#: device without it; the renderer then takes the path that does not need them).
FEATURES: dict[str, str] = {
    "passes/light_tiled_subgroup.wgsl": "subgroup",
}


def variants(name: str) -> list[dict]:
    """The define dicts shader ``name`` is compiled with (``[{}]`` when it needs none)."""
    return [dict(d) for d in VARIANTS.get(name, [{}])]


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
    import numpy as np

    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, np.integer):
        value = int(value)
    elif isinstance(value, np.floating):
        value = float(value)
    if isinstance(value, int):
        if not _I32[0] <= value <= _I32[1]:
            raise ShaderError(f"int define values must fit in i32, got {value!r}")
        return f"{int(value)}i"  # int(): subclasses (IntEnum, …) repr differently
    if isinstance(value, float):
        if not abs(value) <= _F32_MAX:  # also rejects nan
            raise ShaderError(f"float define values must be finite f32, got {value!r}")
        value = float(value)  # np.float64 is a float whose repr is "np.float64(…)"
        return f"{value!r}f" if "e" not in repr(value) else f"{value:.9e}f"
    raise ShaderError(f"define values must be bool, int or float, got {value!r}")


def compose(name: str, defines: dict | None = None, source: str | None = None, root: Path = SHADER_ROOT) -> Composed:
    """Compose shader ``name`` (a path under ``root``), or ``source`` text labelled ``name``."""
    root = Path(root)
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
                path = (root / m.group(1)).resolve()
                if not path.is_file() or root.resolve() not in path.parents:
                    raise ShaderError(f"{rel}:{i}: included file {m.group(1)!r} not found under shaders/", rel, i)
                inc = path.relative_to(root.resolve()).as_posix()  # one name per file, however spelled
                if inc in stack:
                    raise ShaderError(f"{rel}:{i}: include cycle through {inc!r}", rel, i)
                if inc not in seen:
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


_GUTTER = re.compile(r"^\s*(\d+) │ (?:[│╭] )*")  # a numbered source line of naga's report
_CARET = re.compile(r"^\s*│ (?:│ )*[^^╰]*\^")  # a line underlining a span (not a multi-line span's end)


def _caret_position(message: str, first_line: int) -> tuple[int, int] | None:
    """(line, column) of the first underlined expression in a naga report, at or after ``first_line``.

    Validation errors put the *function* at the header position; the offending
    expression is the one underlined with ``^``."""
    last = None
    for text in message.splitlines():
        m = _GUTTER.match(text)
        if m:
            last = (int(m.group(1)), m.end())
            continue
        c = _CARET.match(text)
        if c and last and last[0] >= first_line:
            return last[0], c.end() - last[1]
    return None


def map_compile_error(composed: Composed, message: str) -> ShaderError:
    """Rewrite a naga message's ``wgsl:L:C`` positions into original file:line."""
    # naga names the source "wgsl" in parse errors and by the module label (our
    # ``name``) in validation errors
    where = re.compile(r"(?:(?<=\s)|^)(?:" + re.escape(composed.name) + r"|wgsl):(\d+):(\d+)", re.M)
    m = where.search(message)
    pos = (int(m.group(1)), int(m.group(2))) if m else None
    if pos and "validation error" in message.lower():
        pos = _caret_position(message, pos[0]) or pos
    # the first line of naga's report that says what is wrong (not its "Validation Error" header)
    summary = next(
        (ln.strip() for ln in message.splitlines() if "error" in ln.lower() and ln.strip().lower() != "validation error"),
        message.strip().splitlines()[0] if message.strip() else "compile error",
    )

    def repl(m):
        f, ln = composed.locate(int(m.group(1)))
        return f"{f}:{ln}:{m.group(2)}"

    detail = where.sub(repl, message)
    if pos:
        f, ln = composed.locate(pos[0])
        return ShaderError(f"{f}:{ln}:{pos[1]}: {summary}\n{detail}", f, ln)
    return ShaderError(f"{composed.name}: {summary}\n{detail}", composed.name, None)


def shader_module(gpu, name: str, defines: dict | None = None, source: str | None = None,
                  root: Path = SHADER_ROOT):
    """Cached GPUShaderModule for a composed shader; compile errors → ShaderError with file:line."""
    import wgpu

    # a define's type is part of it (True == 1 == 1.0 in Python, not in WGSL: true, 1i, 1.0f)
    key = (name, tuple(sorted((k, type(v).__name__, v) for k, v in (defines or {}).items())), source)
    if Path(root) != SHADER_ROOT:
        key += (str(Path(root).resolve()),)

    def create():
        composed = compose(name, defines, source, Path(root))
        try:
            return gpu.device.create_shader_module(label=name, code=composed.code)
        except wgpu.GPUError as exc:
            raise map_compile_error(composed, str(exc)) from None

    return gpu.caches.shader_modules.get(key, create)


def list_shaders(root: Path = SHADER_ROOT) -> list[str]:
    """Every .wgsl file under lib/, passes/, materials/, postfx/ (relative names, sorted) but the
    INCLUDE_ONLY ones."""
    names = []
    for folder in ("lib", "passes", "materials", "postfx"):
        d = root / folder
        if d.is_dir():
            names.extend(sorted(f"{folder}/{p.name}" for p in d.glob("*.wgsl")
                                if f"{folder}/{p.name}" not in INCLUDE_ONLY))
    return names
