"""One rule for the numbers a user passes, everywhere in the public API (found by an API fuzzing
review, where functions disagreed): a real number is a Python or numpy number or a 0-d array; a
string ("0.5", which numpy would parse) and a bool (which numpy takes as 1) are refused with a
ParameterError naming the parameter — in arrays (lights, transforms, colours, camera vectors,
meshes, morphs) and in single values (camera settings, tone-map and bloom options, primitive sizes)."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.errors import ParameterError
from prepass.geometry import box, plane, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene
from prepass.scene.camera import PhysicalCamera
from prepass.scene.lights import LightSet
from prepass.scene.mesh import Mesh
from prepass.scene.morph import Morph


def _mesh(positions):
    return Mesh(positions, np.tile([0.0, 0.0, 1.0], (3, 1)), np.zeros((3, 2)), np.tile([1.0, 0, 0, 1], (3, 1)),
                np.arange(3, dtype=np.uint32))


REFUSED = {
    "Material albedo strings": (lambda: Material(albedo=("0.5", "0.5", "0.5")), "albedo"),
    "Material albedo bools": (lambda: Material(albedo=(True, False, False)), "albedo"),
    "Material emissive strings": (lambda: Material(emissive=("1", "0", "0")), "emissive"),
    "add position strings": (lambda: Scene().add(box(), position=("1", "0", "0")), "position"),
    "add scale string": (lambda: Scene().add(box(), scale="2"), "scale"),
    "Camera position strings": (lambda: Camera(position=("0", "2", "6")), "position"),
    "Camera fov string": (lambda: Camera(fov_deg="45"), "fov_deg"),
    "PhysicalCamera fov string": (lambda: PhysicalCamera(fov_deg="45"), "fov_deg"),
    "PhysicalCamera aperture string": (lambda: PhysicalCamera(aperture="2.8"), "aperture"),
    "PhysicalCamera aperture numpy bool": (lambda: PhysicalCamera(aperture=np.True_), "aperture"),
    "PhysicalCamera bloom string": (lambda: PhysicalCamera(bloom="0.2"), "bloom"),
    "light position strings": (lambda: Scene().lights.add_points(position=("0", "1", "1")), "position"),
    "mesh positions strings": (lambda: _mesh([["0", "0", "0"], ["1", "0", "0"], ["0", "1", "0"]]), "positions"),
    "morph weights strings": (lambda: Morph(np.zeros((1, 3, 3)), weights=["1"]), "weights"),
    "box 0-d size": (lambda: box(np.array(2.0)), "size"),
    "box nested size": (lambda: box((1, (2, 3), 1)), r"size\[1\] \(y\) must be a positive number"),
    "plane nested size": (lambda: plane((1, [2])), r"size\[1\] \(z\) must be a positive number"),
    "plane 0-d size": (lambda: plane(np.array(3.0)), "size"),
    "Camera near past float32": (lambda: Camera(near=1e300), "near"),
    "box size a set": (lambda: box({3.0, 1.0, 2.0}), "size must be 3 positive numbers"),
    "Camera fov signalling NaN": (lambda: Camera(fov_deg=__import__("decimal").Decimal("sNaN")), "fov_deg"),
    "box signalling NaN": (lambda: box((__import__("decimal").Decimal("sNaN"), 1, 1)), r"size\[0\]"),
}


@pytest.mark.parametrize("case", list(REFUSED))
def test_strings_bools_and_misshapen_numbers_are_refused_by_name(case):
    make, name = REFUSED[case]
    with pytest.raises(ParameterError, match=name):
        make()


def test_sizes_take_any_row_of_numbers():
    """A size is any one row of numbers — tuples, arrays, array.array, a pandas Series (an object
    with __array__ that is no Sequence: refused by one version of the check, found in review) — but
    not a set or a mapping, which have no order of their own."""
    import array

    class SeriesLike:
        def __init__(self, v):
            self.v = list(v)

        def __len__(self):
            return len(self.v)

        def __getitem__(self, i):
            return self.v[i]

        def __iter__(self):
            return iter(self.v)

        def __array__(self, dtype=None, copy=None):
            return np.asarray(self.v, dtype=dtype)

    want = box((1, 2, 3)).positions
    for size in ((1, 2, 3), np.array([1.0, 2.0, 3.0]), array.array("d", [1, 2, 3]), SeriesLike([1, 2, 3]),
                 [np.float32(1), np.int64(2), 3]):
        np.testing.assert_array_equal(box(size).positions, want)
    class Broken(SeriesLike):
        def __array__(self, dtype=None, copy=None):
            raise RuntimeError("the caller's own failure")

    # (refused before any conversion: an image passed by mistake, a huge range)
    for bad in ({1.0, 2.0, 3.0}, {1: 1, 2: 2, 3: 3}, np.ones((3, 1)), "123", range(10 ** 9), np.zeros((512, 512, 3)),
                Broken([1, 2, 3]), b"\x01\x02\x03", bytearray(b"\x01\x02\x03"), iter([1, 2, 3])):
        with pytest.raises(ParameterError, match="size must be 3 positive numbers"):
            box(bad)
    with pytest.raises(ParameterError, match=r"size\[1\] \(y\) must be a positive number, got masked"):
        box(np.ma.array([1.0, 2.0, 3.0], mask=[False, True, False]))  # not its hidden 2.0


def test_decimals_and_fractions_are_numbers():
    from decimal import Decimal
    from fractions import Fraction

    assert Material(albedo=(Decimal("0.5"), Fraction(1, 4), 1)).albedo == (0.5, 0.25, 1.0)
    np.testing.assert_array_equal(Camera(position=(Decimal("1"), 2, Fraction(3, 1))).position, [1, 2, 3])
    assert PhysicalCamera(aperture=Decimal("2.8")).aperture == 2.8
    from prepass.geometry import supershape
    from prepass.scene.particles import Particles

    assert len(supershape((Decimal(6), 1, 1, 3, 7, 8), segments=(8, 4)).positions) == \
        len(supershape((6, 1, 1, 3, 7, 8), segments=(8, 4)).positions)
    Particles(positions=[[Decimal("0.5"), 0, Fraction(1, 2)]], size=Decimal(2)).validate()


def test_zero_d_arrays_are_numbers_everywhere():
    """np.array(45.0) is a number wherever np.float32(45.0) is (a plain Camera had refused what a
    PhysicalCamera took)."""
    for value in (np.array(45.0), np.float32(45.0)):
        assert Camera(fov_deg=value).fov_deg == 45.0
        assert PhysicalCamera(fov_deg=value).fov_deg == pytest.approx(45.0)
    assert Camera(near=np.array(0.25)).near == 0.25
    assert len(uv_sphere(np.array(0.5)).positions) == len(uv_sphere(0.5).positions)


def test_option_values_take_zero_d_arrays_and_refuse_strings(gpu):
    r = create_renderer("lightprepass", gpu)
    r.update("bloom", strength=np.array(0.1))
    with pytest.raises(ParameterError, match="bloom strength must be a number"):
        r.update("bloom", strength="0.2")


def test_scene_lights_must_be_a_light_set():
    """scene.lights = "none" had been accepted and failed in the shadow pass with an AttributeError."""
    s = Scene()
    for bad in ("none", None, {"point": []}):
        with pytest.raises(ParameterError, match="scene lights must be a prepass LightSet"):
            s.lights = bad
    lights = LightSet()
    s.lights = lights
    assert s.lights is lights


def test_remove_takes_masks_and_slices_as_move_does():
    def fresh():
        s = Scene()
        s.add_instances(box(), translations=np.arange(12.0).reshape(4, 3))
        return s

    for sel, left in ((np.array([True, False, True, False]), [3.0, 9.0]), (slice(0, 2), [6.0, 9.0])):
        s = fresh()
        remap = s.remove(sel)
        assert s.object_count == 2
        np.testing.assert_array_equal(np.asarray(s.world)[:, 0, 3], left)
        assert (remap >= 0).sum() == 2
    with pytest.raises(ParameterError, match="mask needs 4 entries"):
        fresh().remove(np.array([True, False]))
    with pytest.raises(ParameterError, match="−1 marks a removed row"):
        fresh().remove([-1])
