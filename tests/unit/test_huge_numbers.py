"""Numbers too large for a float (Python ints past 1.8e308) are out of range, not a crash: every
setter that checks a range names the parameter (found in review: ``OverflowError: int too large to
convert to float`` or numpy's ``TypeError`` from the range checks themselves)."""

from __future__ import annotations

import pytest

from prepass import Camera, Material, PhysicalCamera, Scene
from prepass.errors import ParameterError
from prepass.passes.ssao import SSAOOptions, with_overrides
from prepass.passes.postfx.base import check_range

BIG = 10**400

CASES = {
    "ssao radius": (lambda: SSAOOptions(radius=BIG).validate(), "radius"),
    "check_range": (lambda: check_range("bloom strength", BIG, 0.0, 4.0), "bloom strength"),
    "material power": (lambda: Material(power=BIG), "power"),
    "camera aperture": (lambda: setattr(PhysicalCamera(), "aperture", BIG), "aperture"),
    "camera near": (lambda: setattr(Camera(), "near", BIG), "near"),
    "camera fov": (lambda: setattr(Camera(), "fov_deg", BIG), "fov_deg"),
    "camera position": (lambda: Camera(position=(BIG, 0, 0)), "position"),
    "scene ev100": (lambda: setattr(Scene(), "ev100", BIG), "ev100"),
    "scene ambient": (lambda: setattr(Scene(), "ambient", (BIG, 0, 0)), "ambient"),
    "light intensity": (lambda: Scene().lights.add_points(position=[(0, 0, 0)], intensity=BIG), "intensity"),
    "light range": (lambda: Scene().lights.add_points(position=[(0, 0, 0)], range=-BIG), "range"),
    "light position": (lambda: Scene().lights.add_points(position=[("a", 0, 0)]), "position"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_number_past_float_range_is_a_named_error(case):
    make, name = CASES[case]
    with pytest.raises(ParameterError, match=name):
        make()


def test_overrides_with_keys_of_mixed_types_are_a_named_error():
    with pytest.raises(ParameterError, match="no option"):
        with_overrides(SSAOOptions(), {1: 2, "radiu": 1}, "ssao")
