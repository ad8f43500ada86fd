"""LightSet: its adders' checks and ``validate``, the per-frame check of arrays written in place."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.errors import ParameterError
from prepass.frame.uniforms import lights_rows_ok, pack_lights
from prepass.scene.lights import LightSet


def _lights() -> LightSet:
    s = LightSet()
    s.add_points([(0, 1, 0), (1, 1, 0), (2, 1, 0)], intensity=5.0, range=4.0, shadows=[False, True, False])
    s.add_spots((0, 3, 0), (0, -1, 0), inner_angle_deg=10, outer_angle_deg=20)
    s.add_directional((0, -1, 0))
    return s


def test_what_the_adders_make_validates_and_packs_into_valid_rows():
    s = _lights()
    s.validate()
    for kind in ("directional", "point", "spot"):
        assert lights_rows_ok(pack_lights(getattr(s, kind), kind, np.eye(4), 1.0), kind)
    LightSet().validate()  # no lights at all


@pytest.mark.parametrize("kind, key, i, value, words", [
    ("point", "intensity", 2, -1.0, "point['intensity'][2] = -1.0: it must be finite (within float32) and ≥ 0"),
    ("point", "position", 0, (0, np.inf, 0), "point['position'][0] = [0.0, inf, 0.0]"),
    ("point", "position", 1, (0, 1e39, 0), "within float32"),
    ("point", "range", 0, 2e15, "range'][0] = 2000000000000000.0: it must be in (0, 1e+15] m"),
    ("point", "shadow_kind", 1, 7, "must be an index of ('cube', 'paraboloid')"),
    ("spot", "direction", 0, (0, 0, 0), "a finite, non-zero vector"),
    ("spot", "cos_inner", 0, 1.5, "cos_inner ≤ 1"),
    ("spot", "cos_outer", 0, 0.0, "cos(89°) ≤ cos_outer"),
    ("directional", "color", 0, (np.nan, 1, 1), "directional['color'][0]"),
])
def test_validate_names_the_light_the_column_and_the_index(kind, key, i, value, words):
    s = _lights()
    getattr(s, kind)[key][i] = value
    with pytest.raises(ParameterError) as e:
        s.validate()
    assert words in str(e.value)


def test_validate_refuses_columns_of_the_wrong_shape_or_type():
    s = _lights()
    s.point["range"] = np.ones(2)
    with pytest.raises(ParameterError, match=r"point\['range'\] has shape \(2,\), expected \(3,\)"):
        s.validate()
    s = _lights()
    s.spot["position"] = np.array([["a", "b", "c"]])
    with pytest.raises(ParameterError, match="must hold numbers"):
        s.validate()
    s = _lights()
    s.point["shadows"] = np.zeros(3, int)
    with pytest.raises(ParameterError, match="bool array"):
        s.validate()


def test_packed_rows_fail_where_validate_would():
    s = _lights()
    rows = pack_lights(s.spot, "spot", np.eye(4), 1.0)
    for col, value in ((0, np.nan), (3, 0.0), (8, -1.0), (7, rows[0, 11])):
        bad = rows.copy()
        bad[0, col] = value
        assert not lights_rows_ok(bad, "spot"), col


def test_a_spot_whose_float32_cosines_are_equal_is_refused():
    """inner 10°, outer 10.000001° passed the check in degrees, but their cosines are one float32
    number, and the cone's edge divides by their difference (found in review)."""
    s = LightSet()
    with pytest.raises(ParameterError, match="same cosine in float32"):
        s.add_spots((0, 0, 0), (0, -1, 0), inner_angle_deg=10.0, outer_angle_deg=10.000001)
    s.add_spots((0, 0, 0), (0, -1, 0), inner_angle_deg=10.0, outer_angle_deg=10.001)
    s.validate()


def test_validate_refuses_missing_columns_and_lists():
    s = _lights()
    del s.spot["cos_outer"]
    with pytest.raises(ParameterError, match="scene.lights.spot has no 'cos_outer' column"):
        s.validate()
    s = _lights()
    s.point["shadows"] = [False, True, False]
    assert s.shadowed("point")  # (read as an array where a pass asks)
    with pytest.raises(ParameterError, match=r"point\['shadows'\] must be a numpy array, got list"):
        s.validate()


def test_a_range_that_is_zero_in_float32_is_refused():
    s = LightSet()
    with pytest.raises(ParameterError, match="range must be in"):
        s.add_points((0, 0, 0), range=1e-50)
    s = _lights()
    s.point["range"][0] = 1e-50
    with pytest.raises(ParameterError, match=r"range'\]\[0\] = 1e-50: it must be in"):
        s.validate()
