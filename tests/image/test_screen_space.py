"""Golden of screen-space ambient occlusion and indirect light (docs/ssao.md, docs/ssgi.md): the docs'
corner scene — floor, wall, a red box, a green pillar, a yellow sphere, a shadowed sun — with SSAO and
SSGI on, and with SSAO alone (with SSGI on, whose radius covers SSAO's, SSAO changes that picture by
at most 3/255 on 0.005 % of its pixels — a shader returning no occlusion at all passed it, found by a
mutation in review). Their oracles are in tests/gpu/test_ssao.py and test_ssgi.py; these pin the pictures."""

from __future__ import annotations

from prepass.geometry import box, plane, uv_sphere
from prepass.renderers import LightPrePassRenderer
from prepass.scene import Camera, Material, Scene

from .goldens import compare_golden


def corner_scene() -> Scene:
    s = Scene(ambient=(0.05, 0.05, 0.06), background=(0.3, 0.35, 0.45), ev100=1.0)
    s.camera = Camera(position=(2.6, 2.0, 3.4), target=(0.0, 0.5, -0.5), fov_deg=45)
    white = Material(albedo=(0.75, 0.75, 0.75), specular=(0, 0, 0), power=1)
    s.add(plane((12, 12)), white)
    s.add(plane((12, 6)), white, position=(0, 3, -2), rotation_deg=(90, 0, 0))
    s.add(box((1, 1, 1)), Material(albedo=(0.9, 0.15, 0.1), specular=(0, 0, 0), power=1), position=(-0.8, 0.5, -1.2))
    s.add(box((0.5, 1.6, 0.5)), Material(albedo=(0.1, 0.7, 0.25), specular=(0, 0, 0), power=1),
          position=(0.6, 0.8, -1.6), rotation_deg=(0, 30, 0))
    s.add(uv_sphere(0.45), Material(albedo=(0.9, 0.8, 0.2), specular=(0.1, 0.1, 0.1), power=32), position=(0.7, 0.45, 0.2))
    s.lights.add_directional((-0.5, -0.8, -0.4), (1, 0.95, 0.9), 4.0, shadows=True)
    s.ssao_options = {"enabled": True, "radius": 0.6}
    s.ssgi_options = {"enabled": True, "radius": 1.0}
    return s


def test_ssao_and_ssgi_golden(gpu):
    res = LightPrePassRenderer(gpu).render(corner_scene(), (240, 160), ("color",))
    compare_golden(gpu, "ssao_ssgi_240x160", res["color"])


def test_ssao_golden(gpu):
    s = corner_scene()
    s.ssgi_options = {"enabled": False}
    res = LightPrePassRenderer(gpu).render(s, (240, 160), ("color",))
    compare_golden(gpu, "ssao_240x160", res["color"])
