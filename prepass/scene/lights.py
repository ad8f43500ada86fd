"""Lights in arrays: one structure-of-arrays per light type.

Units are physical (DESIGN §1): directional ``intensity`` is illuminance in
lux, point/spot ``intensity`` is luminous intensity in candela. ``direction``
is the direction light *travels* (from the light towards the scene).

Attenuation (the foundation issue's shading model, fixed here for every
renderer):
    point:  Att(d) = clamp(1 − (d/range)⁴, 0, 1)² / max(d², 1e−4)
    spot:   point Att × smoothstep(cos outer, cos inner, cos angle-to-axis)

Shadows (DESIGN §5, prepass/passes/shadows/): every light has a ``shadows``
flag (a bool column); point lights also a ``shadow_kind`` column (0 = cube map,
1 = dual-paraboloid map; ``shadow_kind="cube"|"paraboloid"`` when adding).
``shadow_options`` holds per-scene overrides of the shadow passes' options,
``{pass name: {option: value}}`` (e.g. ``{"csm": {"cascades": 3},
"shadow_atlas": {"atlas_size": 2048}}``; scene files set it from ``[render]``).

Adding lights is construction-time work; per frame the renderer packs each
array into one storage buffer with a single vectorised expression. The arrays may
also be written in place (``scene.lights.point["position"][3] = …``, as node-bound
lights are moved), so the renderer checks them every frame — their shapes and kinds and
a few vectorised comparisons on the packed rows (SceneData._pack_lights) — and where
they fail ``LightSet.validate`` refuses the bad value naming the light type, the column
and the light's index, instead of a NaN spreading over the frame.
"""

from __future__ import annotations

import numpy as np

from ..checks import real_array
from ..errors import ParameterError

MAX_SPOT_OUTER_DEG = 89.0  # spot volumes are cones; wider cones should be point lights
MAX_RANGE = 1e15  # m: a volume's vertices, position + range·p, stay far inside float32 (1e38 went dark)
#: point-light shadow kinds, by the index stored in ``point["shadow_kind"]``
SHADOW_KINDS = ("cube", "paraboloid")


def _rows(value, n_cols: int, name: str, count: int | None = None) -> np.ndarray:
    a = real_array(value, f"light {name}", copy=True)  # the caller's arrays stay theirs
    if a.ndim == 0:
        a = a.reshape(1, 1)
    elif a.ndim == 1:
        a = a.reshape(1, -1) if n_cols > 1 else a.reshape(-1, 1)
    if a.ndim != 2 or a.shape[1] != n_cols:
        raise ParameterError(f"light {name} must have {n_cols} component(s) per light, got shape {np.shape(value)}")
    if count is not None:
        if len(a) == 1 and count != 1:  # one value for every light (none: adding no lights)
            a = np.repeat(a, count, axis=0)
        elif len(a) != count:
            raise ParameterError(f"light {name} has {len(a)} rows, expected {count}")
    if not np.isfinite(a).all():
        raise ParameterError(f"light {name} must be finite")
    if (np.abs(a) > np.finfo(np.float32).max).any():
        raise ParameterError(f"light {name} must fit a 32-bit float (|x| ≤ 3.4e38: the GPU's numbers)")
    return a


def _unit(a: np.ndarray, name: str) -> np.ndarray:
    n = np.linalg.norm(a, axis=1, keepdims=True)
    if (n < 1e-12).any():
        raise ParameterError(f"light {name} must not be a zero vector")
    return a / n


#: the columns of each light type's arrays
COLUMNS = {
    "directional": ("direction", "color", "intensity", "shadows"),
    "point": ("position", "color", "intensity", "range", "shadows", "shadow_kind"),
    "spot": ("position", "direction", "color", "intensity", "range", "cos_inner", "cos_outer", "shadows"),
}
#: the columns of three components per light (the others have one)
VECTOR_COLUMNS = ("position", "direction", "color")


def spot_cones_ok(cos_outer, cos_inner) -> np.ndarray:
    """Per spot, whether its float32 cosines satisfy cos(MAX_SPOT_OUTER_DEG) ≤ cos outer < cos inner
    ≤ 1 — the GPU's numbers, which the cone's edge divides by the difference of."""
    lo = np.asarray(cos_outer, np.float64).astype(np.float32)
    hi = np.asarray(cos_inner, np.float64).astype(np.float32)
    return (lo >= np.float32(np.cos(np.radians(MAX_SPOT_OUTER_DEG)))) & (lo < hi) & (hi <= 1)


def column_shape(key: str, n: int) -> tuple:
    """The shape of column ``key`` of ``n`` lights, as the adders make it."""
    return (n, 3) if key in VECTOR_COLUMNS else (n,)


class LightSet:
    """All lights of a scene, grouped by type, each group a dict of numpy arrays."""

    def __init__(self):
        self.directional = {
            "direction": np.zeros((0, 3)),
            "color": np.zeros((0, 3)),
            "intensity": np.zeros(0),
            "shadows": np.zeros(0, bool),
        }
        self.point = {
            "position": np.zeros((0, 3)),
            "color": np.zeros((0, 3)),
            "intensity": np.zeros(0),
            "range": np.zeros(0),
            "shadows": np.zeros(0, bool),
            "shadow_kind": np.zeros(0, np.int8),
        }
        self.spot = {
            "position": np.zeros((0, 3)),
            "direction": np.zeros((0, 3)),
            "color": np.zeros((0, 3)),
            "intensity": np.zeros(0),
            "range": np.zeros(0),
            "cos_inner": np.zeros(0),
            "cos_outer": np.zeros(0),
            "shadows": np.zeros(0, bool),
        }
        self.shadow_options: dict = {}

    # -- counts ---------------------------------------------------------------
    @property
    def counts(self) -> dict[str, int]:
        return {
            "directional": len(self.directional["intensity"]),
            "point": len(self.point["intensity"]),
            "spot": len(self.spot["intensity"]),
        }

    def __len__(self) -> int:
        return sum(self.counts.values())

    def validate(self) -> None:
        """Raise ParameterError naming the light type, column and first bad index where the arrays
        no longer hold what the adders would have accepted: a column of the wrong shape or dtype,
        or a value NaN, infinite, beyond float32, negative (colour, intensity), out of (0, MAX_RANGE]
        (range), a zero direction, or a spot cone whose float32 cosines are not cos(89°) ≤ cos outer
        < cos inner ≤ 1 (the shaders divide by their difference); a missing column, or one that is
        not a numpy array. The renderers call it where a frame's check of the packed rows fails."""
        for kind in ("directional", "point", "spot"):
            group = getattr(self, kind)
            missing = [k for k in COLUMNS[kind] if k not in group]
            if missing:
                raise ParameterError(f"scene.lights.{kind} has no {missing[0]!r} column (add lights with the adders)")
            n = len(np.atleast_1d(group["intensity"]))
            for key, value in group.items():
                where = f"scene.lights.{kind}[{key!r}]"
                if not isinstance(value, np.ndarray):
                    raise ParameterError(f"{where} must be a numpy array, got {type(value).__name__}")
                a = value
                want = column_shape(key, n)
                if a.shape != want:
                    raise ParameterError(f"{where} has shape {a.shape}, expected {want} ({n} {kind} lights, "
                                         "from the length of 'intensity'): add lights with add_"
                                         f"{'directional' if kind == 'directional' else kind + 's'}")
                if key == "shadows":
                    if a.dtype != bool:
                        raise ParameterError(f"{where} must be a bool array (use set_shadows), got {a.dtype}")
                    continue
                if key == "shadow_kind":
                    bad = np.flatnonzero((a < 0) | (a >= len(SHADOW_KINDS))) if a.dtype.kind in "iu" else [0]
                    if len(bad):
                        raise ParameterError(f"{where}[{int(bad[0]) if n else 0}] must be an index of "
                                             f"{SHADOW_KINDS} (use set_shadows(..., shadow_kind=...))")
                    continue
                if a.dtype.kind not in "iuf":
                    raise ParameterError(f"{where} must hold numbers, got dtype {a.dtype}")
                if not n:
                    continue
                rows = a.reshape(n, -1)
                with np.errstate(all="ignore"):
                    bad = ~(np.abs(rows) <= np.finfo(np.float32).max).all(axis=1)  # NaN, inf, > float32
                    if key in ("color", "intensity"):
                        bad |= (rows < 0).any(axis=1)
                    elif key == "range":  # (1e-50 is 0 in float32, the GPU's number)
                        bad |= (rows[:, 0].astype(np.float32) <= 0) | (rows[:, 0] > MAX_RANGE)
                    elif key == "direction":
                        bad |= ~(np.abs(rows) > 1e-30).any(axis=1)
                if bad.any():
                    i = int(np.flatnonzero(bad)[0])
                    rule = {"color": "finite (within float32) and ≥ 0", "intensity": "finite (within float32) and ≥ 0",
                            "range": f"in (0, {MAX_RANGE:g}] m", "direction": "a finite, non-zero vector"}
                    got = rows[i].tolist() if rows.shape[1] > 1 else rows[i, 0].item()
                    raise ParameterError(f"{where}[{i}] = {got!r}: it must be {rule.get(key, 'finite (within float32)')}")
            if kind == "spot" and n:
                bad = np.flatnonzero(~spot_cones_ok(group["cos_outer"], group["cos_inner"]))
                if len(bad):
                    i = int(bad[0])
                    lo, hi = (np.float32(group[k][i]) for k in ("cos_outer", "cos_inner"))
                    raise ParameterError(
                        f"scene.lights.spot: light {i} has cos_outer {float(lo)!r} and cos_inner {float(hi)!r}; "
                        f"they must satisfy cos({MAX_SPOT_OUTER_DEG:g}°) ≤ cos_outer < cos_inner ≤ 1 in float32")

    def shadowed(self, *kinds: str) -> bool:
        """Whether a light of one of ``kinds`` ("directional", "point", "spot"; default: every
        type) has shadows."""
        # (asarray: a list written in place is named by validate, at the frame's upload)
        kinds = kinds or ("directional", "point", "spot")
        return any(bool(np.asarray(getattr(self, k)["shadows"]).any()) for k in kinds)

    # -- bulk adders ------------------------------------------------------------
    @staticmethod
    def _append(group: dict, **cols):
        for k, v in cols.items():
            group[k] = np.concatenate([group[k], v.reshape(group[k].shape[:0] + (-1,) + group[k].shape[1:])])

    def add_directional(self, direction, color=(1, 1, 1), intensity=1.0, shadows=False) -> None:
        """Directional lights (``intensity`` in lux); ``shadows``: cascaded shadow maps (the first
        four directional lights with shadows get them)."""
        d = _unit(_rows(direction, 3, "direction"), "direction")
        n = len(d)
        c = _rows(color, 3, "color", n)
        i = _rows(intensity, 1, "intensity", n)[:, 0]
        _check_nonneg(c, "color")
        _check_nonneg(i, "intensity")
        self._append(self.directional, direction=d, color=c, intensity=i, shadows=_flags(shadows, n))

    def add_points(self, position, color=(1, 1, 1), intensity=1.0, range=10.0, shadows=False,
                   shadow_kind="cube") -> None:
        """Point lights (candela, range in metres); ``shadows`` per light (bool or sequence), with
        ``shadow_kind`` "cube" (six atlas tiles) or "paraboloid" (two), one or per light."""
        p = _rows(position, 3, "position")
        n = len(p)
        c = _rows(color, 3, "color", n)
        i = _rows(intensity, 1, "intensity", n)[:, 0]
        r = _rows(range, 1, "range", n)[:, 0]
        _check_nonneg(c, "color")
        _check_nonneg(i, "intensity")
        _check_range(r)
        self._append(self.point, position=p, color=c, intensity=i, range=r, shadows=_flags(shadows, n),
                     shadow_kind=_shadow_kinds(shadow_kind, n))

    def add_spots(
        self, position, direction, color=(1, 1, 1), intensity=1.0, range=10.0,
        inner_angle_deg=20.0, outer_angle_deg=30.0, shadows=False,
    ) -> None:
        p = _rows(position, 3, "position")
        n = len(p)
        d = _unit(_rows(direction, 3, "direction", n), "direction")
        c = _rows(color, 3, "color", n)
        i = _rows(intensity, 1, "intensity", n)[:, 0]
        r = _rows(range, 1, "range", n)[:, 0]
        inner = _rows(inner_angle_deg, 1, "inner_angle_deg", n)[:, 0]
        outer = _rows(outer_angle_deg, 1, "outer_angle_deg", n)[:, 0]
        _check_nonneg(c, "color")
        _check_nonneg(i, "intensity")
        _check_range(r)
        if ((outer <= 0) | (outer > MAX_SPOT_OUTER_DEG)).any():
            raise ParameterError(f"spot outer_angle_deg must be in (0, {MAX_SPOT_OUTER_DEG:g}]")
        if ((inner < 0) | (inner >= outer)).any():
            raise ParameterError("spot inner_angle_deg must be in [0, outer_angle_deg)")
        cos_inner, cos_outer = np.cos(np.radians(inner)), np.cos(np.radians(outer))
        same = np.flatnonzero(cos_inner.astype(np.float32) <= cos_outer.astype(np.float32))
        if len(same):  # the shaders divide by the difference of the float32 cosines
            k = int(same[0])
            raise ParameterError(
                f"spot inner_angle_deg {float(inner[k])!r} and outer_angle_deg {float(outer[k])!r} have the same cosine in float32 "
                "(the GPU's numbers, which the cone's edge divides by): widen the gap between them")
        self._append(
            self.spot, position=p, direction=d, color=c, intensity=i, range=r,
            cos_inner=cos_inner, cos_outer=cos_outer, shadows=_flags(shadows, n),
        )

    def set_shadows(self, kind: str, index, shadows=True, shadow_kind=None) -> None:
        """Switch shadows of lights ``index`` of type ``kind`` on or off (and, for point lights,
        set their ``shadow_kind``)."""
        if kind not in ("directional", "point", "spot"):
            raise ParameterError(f"light type must be directional, point or spot, got {kind!r}")
        group = getattr(self, kind)
        if isinstance(index, (bool, np.bool_)):  # (True had been read as an index: every light; False a ValueError)
            raise ParameterError(f"set_shadows: index must select {kind} lights (an index, indices, a slice or a "
                                 f"mask), got {index!r}; set_shadows(kind, slice(None), {index!r}) switches every one")
        try:
            idx = np.atleast_1d(np.arange(len(group["intensity"]))[index])
        except (IndexError, TypeError, ValueError):
            raise ParameterError(f"set_shadows: index {index!r} does not select {kind} lights "
                                 f"(there are {len(group['intensity'])})") from None
        flags = _flags(shadows, len(idx))  # everything checked before anything changes
        if shadow_kind is not None:
            if kind != "point":
                raise ParameterError("shadow_kind applies to point lights only")
            kinds = _shadow_kinds(shadow_kind, len(idx))
            group["shadow_kind"][idx] = kinds
        group["shadows"][idx] = flags


def _flags(value, n: int) -> np.ndarray:
    a = np.asarray(value)
    if a.dtype != bool and not (np.issubdtype(a.dtype, np.number) and np.isin(a, (0, 1)).all()):
        raise ParameterError(f"light shadows must be true/false (one or per light), got {value!r}")
    a = a.astype(bool).reshape(-1)
    if len(a) == 1:
        return np.repeat(a, n)
    if len(a) != n:
        raise ParameterError(f"light shadows has {len(a)} values, expected 1 or {n}")
    return a


def _shadow_kinds(value, n: int) -> np.ndarray:
    vals = [value] if isinstance(value, (str, int, np.integer)) else list(np.asarray(value, object).reshape(-1))
    out = []
    for v in vals:
        if isinstance(v, str) and v in SHADOW_KINDS:
            out.append(SHADOW_KINDS.index(v))
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v < len(SHADOW_KINDS):
            out.append(int(v))
        else:
            raise ParameterError(f"shadow_kind must be one of {', '.join(map(repr, SHADOW_KINDS))}, got {v!r}")
    a = np.asarray(out, np.int8)
    if len(a) == 1:
        return np.repeat(a, n)
    if len(a) != n:
        raise ParameterError(f"shadow_kind has {len(a)} values, expected 1 or {n}")
    return a


def _check_range(r: np.ndarray) -> None:
    if ((r.astype(np.float32) <= 0) | (r > MAX_RANGE)).any():  # (1e-50: 0 in float32)
        raise ParameterError(f"light range must be in (0, {MAX_RANGE:g}] m (a light volume of a wider range "
                             "overflows the GPU's float32 clip coordinates)")


def _check_nonneg(a, name):
    if (np.asarray(a) < 0).any():
        raise ParameterError(f"light {name} must be ≥ 0")


# -- reference attenuation (numpy; the WGSL in lib/lighting.wgsl must match) -----
def attenuation_point(d, light_range):
    d = np.asarray(d, dtype=np.float64)
    x = np.clip(1.0 - (d / light_range) ** 4, 0.0, 1.0)
    return x * x / np.maximum(d * d, 1e-4)


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def attenuation_spot(d, light_range, cos_angle, cos_inner, cos_outer):
    return attenuation_point(d, light_range) * smoothstep(cos_outer, cos_inner, cos_angle)
