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


@pytest.mark.parametrize("make", [
    lambda: Scene().add(_box(), position=(BIG, 0, 0)),
    lambda: Scene().add(_box(), scale=BIG),
    lambda: Scene().add(_box(), rotation_deg=(BIG, 0, 0)),
    lambda: Scene().add_node(translation=(BIG, 0, 0)),
    lambda: _plane((BIG, 1)),
], ids=["position", "scale", "rotation_deg", "add_node", "plane size"])
def test_scene_and_geometry_setters_refuse_numbers_past_float_range(make):
    with pytest.raises(ParameterError):
        make()


def _box():
    from prepass.geometry import box

    return box((1, 1, 1))


def _plane(size):
    from prepass.geometry import plane

    return plane(size)


def test_bindings_validate_their_arguments_and_follow_one_light_set():
    """bind_lights / bind_camera name bad arguments (float or huge node indices, a distance ≤ 0 or
    not a number: found in review as raw errors or silently wrong cameras), and bindings belong to
    the LightSet they were made on: a replaced scene.lights is left alone (the new set's lights
    were moved to the old nodes)."""
    from prepass.scene.lights import LightSet

    s = Scene()
    node = s.add_node(translation=(5, 0, 0))
    s.lights.add_points(position=[(0, 0, 0)])
    for bad in ([0.9], ["x"]):
        with pytest.raises(ParameterError, match="bind_lights"):
            s.bind_lights("point", bad, [node])
    with pytest.raises(ParameterError, match="bind_lights nodes"):
        s.bind_lights("point", [0], [BIG])
    for distance in (0, -2, float("nan"), "far"):
        with pytest.raises(ParameterError, match="distance"):
            s.bind_camera(s.camera, node, distance)
    with pytest.raises(ParameterError, match="node"):
        s.bind_camera(s.camera, 3.5)
    s.bind_lights("point", [0], [node])
    s.update_bound()
    assert s.lights.point["position"][0].tolist() == [5, 0, 0]
    s.lights = LightSet()
    s.lights.add_points(position=[(9, 9, 9)])
    s.tree.set_translations([node], [(7, 0, 0)])
    s.update_bound()
    assert s.lights.point["position"][0].tolist() == [9, 9, 9]


@pytest.mark.parametrize("kw", [{"emissive": (1e39, 1e39, 1e39)}, {"normal_scale": 1e39}, {"normal_scale": -1e39}])
def test_material_numbers_must_fit_a_float32(kw):
    """Material numbers are packed as float32: beyond its range they reached the shaders as inf,
    and an inf emission times a black emissive texel rendered NaN pixels (found in review)."""
    with pytest.raises(ParameterError, match=next(iter(kw))):
        Material(**kw)
    assert Material(emissive=(3e38, 0, 0)).emissive[0] == 3e38


@pytest.mark.parametrize("option", ["directional", "point", "spot", "volumes", "shadow_maps"])
def test_the_lights_switches_take_booleans_only(option):
    """update("lights", point="false") was accepted and acted as True (found in review)."""
    from prepass.passes.light_accumulation import LightOptions

    with pytest.raises(ParameterError, match=f"lights {option} must be true or false"):
        LightOptions(**{option: "false"}).validate()
    LightOptions(**{option: False}).validate()


def test_adding_no_lights_adds_nothing():
    """Empty position arrays add no lights (found in review: "light color has 1 rows, expected 0")."""
    import numpy as np

    s = Scene()
    s.lights.add_points(np.zeros((0, 3)))
    s.lights.add_spots(np.zeros((0, 3)), np.zeros((0, 3)))
    s.lights.add_directional(np.zeros((0, 3)))
    assert s.lights.counts == {"directional": 0, "point": 0, "spot": 0}


def test_light_numbers_refuse_text_and_take_any_real():
    """Light fields are numbers: numpy would parse "3" (found in review: position ("0", "1", "2")
    and intensity "5" were accepted, where Material refuses text); Fractions and numpy scalars pass."""
    from fractions import Fraction

    import numpy as np

    s = Scene()
    for bad in (dict(position=("0", "1", "2")), dict(position=(0, 0, 0), intensity="5"),
                dict(position=(0, 0, 0), range=b"3"), dict(position=(None, 0, 0)), dict(position=(0, 0, 0j))):
        with pytest.raises(ParameterError, match=f"light {next(k for k in bad if k != 'position' or len(bad) == 1)}"):
            s.lights.add_points(**bad)
    with pytest.raises(ParameterError, match="light direction"):
        s.lights.add_directional(("0", "-1", "0"))
    s.lights.add_points((Fraction(1, 2), np.float32(1), 2), intensity=np.int64(3), range=Fraction(5, 2))
    assert s.lights.point["position"].tolist() == [[0.5, 1.0, 2.0]] and s.lights.point["range"].tolist() == [2.5]


@pytest.mark.parametrize("pass_name, option", [("lights", "tiled"), ("geometry", "occlusion"), ("material", "resolve")])
def test_on_off_auto_options_take_booleans_or_auto_only(pass_name, option):
    """1, 0.0, "yes" and arrays are refused by name; numpy's bools become Python's (found in review:
    a two-element array raised numpy's "truth value … ambiguous", np.array(["auto"]) passed, and
    occlusion=np.False_ acted as "auto" where the pass tests `is False`)."""
    import numpy as np

    from prepass.passes.geometry import GeometryOptions
    from prepass.passes.light_accumulation import LightOptions
    from prepass.passes.material import MaterialOptions

    cls = {"lights": LightOptions, "geometry": GeometryOptions, "material": MaterialOptions}[pass_name]
    for bad in (1, 0.0, "yes", np.array(["auto"]), np.array([True, False])):
        with pytest.raises(ParameterError, match=f'{pass_name} {option} must be true, false or "auto"'):
            cls(**{option: bad}).validate()
    for good, want in ((np.False_, False), (np.True_, True), ("auto", "auto")):
        o = cls(**{option: good})
        o.validate()
        assert getattr(o, option) is want or getattr(o, option) == want
        assert type(getattr(o, option)) in (bool, str)
    with pytest.raises(ParameterError, match="tiled_cull"):
        LightOptions(tiled_cull=np.array(["auto", "separate"])).validate()
