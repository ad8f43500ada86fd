"""Particles: point-sprite particle systems (DESIGN §6), drawn after the opaque frame.

A :class:`Particles` system is N points, each drawn as a camera-facing square of whole screen
pixels — an OpenGL point sprite, rasterised as GL rasterises a non-antialiased point (its size
rounded to whole pixels, the square snapped to the pixel grid) — with OpenGL's point parameters
(ARB_point_parameters, GL 1.4):

    derived = clamp(size · sqrt(1 / (a + b·d + c·d²)), size_min, size_max)

where d is the point's distance from the eye; a point whose derived size is below
``fade_threshold`` is drawn ``fade_threshold`` pixels wide with its alpha scaled by
(derived / fade_threshold)² (GL_POINT_FADE_THRESHOLD_SIZE). ``attenuation=(1, 0, 0)`` (the default)
keeps every point ``size`` pixels wide at any distance; ``(0, 0, 1)`` makes it shrink as 1/d, like
an object of fixed world size. :func:`point_size` is the numpy mirror of lib/particles.wgsl
``point_size``.

Colours are emitted radiance *relative to the exposure* (1 = exposed 1, like
``Material.emissive``): particles are light, not lit. ``blend="additive"`` adds colour·alpha (fire,
sparks: order does not matter); ``"alpha"`` composites over what is behind (smoke, dust),
back to front. An optional sprite ``texture`` (sRGB, its alpha multiplying the particle's) covers
each square, texel (0, 0) at its top-left (gl_PointCoord's upper-left origin). Particles are tested
against the scene's depth (hidden behind opaque objects) and write none. ``soft_distance`` (metres,
0: off) makes them *soft*: a sprite's alpha fades linearly to 0 as the scene behind it comes within
that view depth of the particle, so it does not cut a hard line where it meets a surface.

The arrays belong to the user and may be replaced or edited between frames (``p.positions = …``):
the renderer validates and uploads every system once per frame, all in one buffer — no
per-particle Python.
"""

from __future__ import annotations

from dataclasses import dataclass


import numpy as np

from ..checks import is_choice, real_array, real_number
from ..errors import ParameterError
from .materials import Texture

BLEND_MODES = ("additive", "alpha")
#: the largest colour: the HDR targets' largest finite value (fp16)
HDR_MAX = 65504.0
#: the largest point size in pixels (GL implementations allow at least 64; a square this large
#: costs what its pixels cost)
MAX_POINT_SIZE = 4096.0


def point_size(size, distance, attenuation=(1.0, 0.0, 0.0), size_min=0.0, size_max=MAX_POINT_SIZE,
               fade_threshold=1.0) -> tuple[np.ndarray, np.ndarray]:
    """(drawn size in pixels, alpha factor) of points of ``size`` pixels at eye ``distance``
    (numpy, float64; every argument broadcasts, ``attenuation`` along its last axis of 3) —
    OpenGL's point parameters, as lib/particles.wgsl ``point_size``."""
    size = np.asarray(size, np.float64)
    d = np.asarray(distance, np.float64)
    att = np.asarray(attenuation, np.float64)
    a, b, c = att[..., 0], att[..., 1], att[..., 2]
    threshold = np.asarray(fade_threshold, np.float64)
    derived = np.clip(size * np.sqrt(1.0 / np.maximum(a + b * d + c * d * d, 1e-30)), size_min, size_max)
    faded = derived < threshold
    drawn = np.where(faded, threshold, derived)
    fade = np.where(faded, (derived / np.maximum(threshold, 1e-30)) ** 2, 1.0)
    return drawn, fade


def _numbers(value) -> np.ndarray:
    """``value`` as a float64 array (checks.real_array: strings and bools refused, not converted;
    Fractions and Decimals read); a ValueError (ParameterError) unless it holds real numbers."""
    return real_array(value, "particles")


def _number(value, name: str, lo: float, hi: float) -> float:
    v = real_number(value)  # NaN for a string or a bool: not a number here
    if not (np.isfinite(v) and lo <= v <= hi):
        raise ParameterError(f"{name} must be a number in [{lo:g}, {hi:g}], got {value!r}")
    return v


@dataclass(eq=False)
class Particles:
    positions: np.ndarray  # (N, 3) world space
    color: object = (1.0, 1.0, 1.0)  # (3,) or (N, 3), in [0, 65504]: radiance relative to the exposure
    size: object = 4.0  # scalar or (N,), pixels (before attenuation), ≥ 0
    alpha: object = 1.0  # scalar or (N,), in [0, 1]
    attenuation: tuple = (1.0, 0.0, 0.0)  # (a, b, c): size · sqrt(1 / (a + b·d + c·d²))
    size_min: float = 0.0  # pixels
    size_max: float = MAX_POINT_SIZE  # pixels
    fade_threshold: float = 1.0  # pixels; smaller derived sizes fade (alpha × (size/threshold)²)
    blend: str = "additive"  # "additive" | "alpha"
    soft_distance: float = 0.0  # metres of view depth over which a sprite fades out into the scene (0: hard)
    texture: Texture | None = None  # sprite over each square (sRGB), None: solid squares
    name: str = "particles"

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Check every field (called when created and by the renderer every frame, as the arrays
        may have been replaced); raises ParameterError naming the system and the field."""
        if not isinstance(self.name, str):
            raise ParameterError(f"particles: name must be a string, got {self.name!r}")
        who = f"particles {self.name!r}"
        try:
            p = _numbers(self.positions)
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(f"{who}: positions must be an (N, 3) array of numbers") from None
        if p.size == 0:
            p = p.reshape(0, 3)  # no particles ([] as well as an empty (0, 3) array)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ParameterError(f"{who}: positions must be an (N, 3) array, got shape {p.shape}")
        if not (np.isfinite(p).all() and (np.abs(p) <= np.finfo(np.float32).max).all()):  # float32 on the GPU
            raise ParameterError(f"{who}: positions must be finite (as float32)")
        n = len(p)
        for name, width, lo, hi in (("color", 3, 0.0, HDR_MAX), ("size", 1, 0.0, MAX_POINT_SIZE), ("alpha", 1, 0.0, 1.0)):
            try:
                v = _numbers(getattr(self, name))
            except (TypeError, ValueError, OverflowError):
                raise ParameterError(f"{who}: {name} must be numbers, got {getattr(self, name)!r}") from None
            ok_shape = v.shape in (((width,), (n, width)) if width > 1 else ((), (n,)))
            if not ok_shape:
                want = f"({width},) or ({n}, {width})" if width > 1 else f"a number or ({n},)"
                raise ParameterError(f"{who}: {name} must be {want}, got shape {v.shape}")
            if not (np.isfinite(v).all() and (v >= lo).all() and (v <= hi).all()):
                raise ParameterError(f"{who}: every {name} must be in [{lo:g}, {hi:g}]")
        try:
            att = _numbers(self.attenuation)
        except (TypeError, ValueError, OverflowError):
            att = np.full(0, np.nan)  # the message below
        if att.shape != (3,) or not np.isfinite(att).all() or (att < 0).any() or not att.any() \
                or (att > np.finfo(np.float32).max).any():
            raise ParameterError(f"{who}: attenuation must be three numbers (a, b, c) ≥ 0 within float32, not all 0, "
                                 f"got {self.attenuation!r}")
        lo = _number(self.size_min, f"{who}: size_min", 0.0, MAX_POINT_SIZE)
        hi = _number(self.size_max, f"{who}: size_max", 0.0, MAX_POINT_SIZE)
        if lo > hi:
            raise ParameterError(f"{who}: size_min ({lo:g}) must not exceed size_max ({hi:g})")
        _number(self.fade_threshold, f"{who}: fade_threshold", 0.0, MAX_POINT_SIZE)
        _number(self.soft_distance, f"{who}: soft_distance", 0.0, 1e6)
        if not is_choice(self.blend, BLEND_MODES):
            raise ParameterError(f"{who}: blend must be one of {', '.join(BLEND_MODES)}, got {self.blend!r}")
        if self.texture is not None and not isinstance(self.texture, Texture):
            raise ParameterError(f"{who}: texture must be a prepass Texture or None, got {type(self.texture).__name__}")

    @property
    def count(self) -> int:
        return len(np.asarray(self.positions).reshape(-1, 3))

    def packed(self, order: np.ndarray | None = None) -> np.ndarray:
        """(N, 8) float32 rows for passes/particles.wgsl: position, size | colour, alpha (in ``order``)."""
        n = self.count
        out = np.empty((n, 8), np.float32)
        out[:, 0:3] = self.positions
        out[:, 3] = self.size
        out[:, 4:7] = self.color
        out[:, 7] = self.alpha
        return out if order is None else np.take(out, order, axis=0)  # (6× out[order] on 10⁶ rows)


_F32_MAX = float(np.finfo(np.float32).max)
_ARRAY_FIELDS = (("color", 3, 0.0, HDR_MAX), ("size", 1, 0.0, MAX_POINT_SIZE), ("alpha", 1, 0.0, 1.0))
_SCALARS = (("size_min", 0.0, MAX_POINT_SIZE), ("size_max", 0.0, MAX_POINT_SIZE),
            ("fade_threshold", 0.0, MAX_POINT_SIZE), ("soft_distance", 0.0, 1e6))


def _plain(x) -> bool:
    """A Python or numpy real number that is no bool."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def _plain_in(x, lo: float, hi: float) -> bool:
    return _plain(x) and lo <= float(x) <= hi  # (NaN compares False)


def _numeric(a) -> bool:
    return isinstance(a, np.ndarray) and a.dtype.kind in "fiu"


def validate_systems(systems) -> None:
    """``Particles.validate`` of every system in ``systems``, their arrays checked in one numpy pass
    per field instead of a dozen small ones per system (found by profiling 200 systems of 50
    particles: 12 ms of a frame in validation, DESIGN's "no per-object work per frame"). Only the
    plainest forms — numeric arrays of the right shapes, plain numbers — are taken this way; any
    other form, and any value out of range, goes through each system's own ``validate``, which
    accepts exactly what it accepts and names the system and the field."""
    if not _all_plainly_valid(systems):
        for p in systems:
            p.validate()


def _all_plainly_valid(systems) -> bool:
    """Whether every system is valid by the fast checks (False: let ``validate`` decide)."""
    positions, fields = [], {name: [] for name, *_ in _ARRAY_FIELDS}
    for p in systems:
        q = p.positions
        if not (isinstance(p.name, str) and _numeric(q) and q.ndim == 2 and q.shape[1] == 3):
            return False
        n = len(q)
        positions.append(q.reshape(-1))
        for name, width, lo, hi in _ARRAY_FIELDS:
            v = getattr(p, name)
            if _numeric(v):
                if v.shape not in (((width,), (n, width)) if width > 1 else ((), (n,))):
                    return False
                fields[name].append(v.reshape(-1))
            elif width == 1:
                if not _plain_in(v, lo, hi):
                    return False
            elif not (isinstance(v, tuple) and len(v) == width and all(_plain_in(x, lo, hi) for x in v)):
                return False
        att = p.attenuation
        if not (isinstance(att, tuple) and len(att) == 3 and all(_plain_in(x, 0.0, _F32_MAX) for x in att)
                and any(float(x) > 0 for x in att)):
            return False
        if not all(_plain_in(getattr(p, name), lo, hi) for name, lo, hi in _SCALARS):
            return False
        if float(p.size_min) > float(p.size_max):
            return False
        if not (isinstance(p.blend, str) and p.blend in BLEND_MODES) or not (
                p.texture is None or isinstance(p.texture, Texture)):
            return False
    if positions:
        a = np.concatenate(positions)
        if a.size and not (np.isfinite(a).all() and np.abs(a).max() <= _F32_MAX):
            return False
    for name, width, lo, hi in _ARRAY_FIELDS:
        if fields[name]:
            a = np.concatenate(fields[name])
            if a.size and not (np.isfinite(a).all() and a.min() >= lo and a.max() <= hi):
                return False
    return True
