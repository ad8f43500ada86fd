"""The built-in default scene: supershapes on a ground plane at dusk, lit by a low sun,
about a hundred small coloured point lights and a few spot lights.

Everything is fixed by a seed, so the picture is reproducible. Units are
physical: the sun gives 15 lux (dusk), point lights are 12–45 cd with a 1.8–3 m
range, the spots 2,500 cd; EV100 = 4 exposes it.
"""

from __future__ import annotations

import numpy as np

from ..scene import Camera, Material, Scene
from .scenefile import SceneFile

SEED = 7
GRID = (7, 5)  # supershapes: columns × rows
SPACING = 2.6
N_POINT_LIGHTS = 100
N_SPOT_LIGHTS = 4


def _shape_params(rng, preset_names, presets):
    """Alternate presets with random variations of them (new m and exponents)."""
    name = preset_names[rng.integers(len(preset_names))]
    r1, r2 = presets[name]
    if rng.random() < 0.5:
        r1 = (float(rng.integers(2, 9)), 1.0, 1.0, float(rng.uniform(0.6, 6)), float(rng.uniform(0.6, 8)),
              float(rng.uniform(0.6, 8)))
    return name, tuple(r1), tuple(r2)


def default_scene(size=(1280, 720)) -> SceneFile:
    """The scene ``prepass render`` draws without a scene file: supershapes on a ground plane
    under a sun, 100 point lights and 4 spot lights, at ``size``."""
    from ..geometry import PRESETS, plane, supershape

    rng = np.random.default_rng(SEED)
    scene = Scene(ambient=(0.06, 0.07, 0.1), background=(0.6, 0.75, 1.1), ev100=4.0)
    scene.camera = Camera(position=(0.0, 5.0, 13.5), target=(0.0, 0.4, -1.5), fov_deg=52.0, near=0.1)

    ground = plane((400.0, 400.0), name="ground")
    scene.add(ground, Material(albedo=(0.42, 0.40, 0.37), specular=(0.05, 0.05, 0.05), power=16))

    names = [n for n in PRESETS if n != "sphere"]
    cols, rows = GRID
    xs = (np.arange(cols) - (cols - 1) / 2) * SPACING
    zs = (np.arange(rows) - (rows - 1) / 2) * SPACING - 1.0
    meshes = {}
    for z in zs:  # construction-time loop over ~35 shapes, not per frame
        for x in xs:
            name, r1, r2 = _shape_params(rng, names, PRESETS)
            key = (r1, r2)
            if key not in meshes:
                meshes[key] = supershape(r1, r2, segments=(64, 32), name=name)
            mesh = meshes[key]
            lo, hi = mesh.aabb
            extent = float(np.max(hi - lo))
            s = float(rng.uniform(1.3, 1.9)) / max(extent, 1e-6)
            hue = rng.random()
            albedo = np.clip(0.25 + 0.6 * np.abs(np.cos(2 * np.pi * (hue + np.array([0.0, 1 / 3, 2 / 3])))), 0, 1)
            metal = rng.random() < 0.35
            specular = albedo * 0.9 if metal else np.full(3, rng.uniform(0.04, 0.5))
            power = float(2 ** rng.uniform(3, 9))
            jitter = rng.uniform(-0.3, 0.3, 2)
            scene.add(
                mesh,
                Material(albedo=tuple(albedo * (0.5 if metal else 1.0)), specular=tuple(specular), power=power),
                position=(x + jitter[0], -lo[1] * s + 0.01, z + jitter[1]),
                rotation_deg=(0.0, float(rng.uniform(0, 360)), 0.0),
                scale=s,
            )

    # low evening sun from the left and behind
    scene.lights.add_directional(direction=(0.55, -0.45, 0.7), color=(1.0, 0.78, 0.55), intensity=15.0)

    # ~100 small coloured point lights hovering between the shapes
    n = N_POINT_LIGHTS
    pos = np.stack([
        rng.uniform(-cols * SPACING / 2, cols * SPACING / 2, n),
        rng.uniform(0.2, 1.2, n),
        rng.uniform(-rows * SPACING / 2 - 1, rows * SPACING / 2 - 1, n),
    ], axis=1)
    hue = rng.random(n)[:, None]
    colour = np.clip(np.abs(np.cos(2 * np.pi * (hue + np.array([0.0, 1 / 3, 2 / 3])))) ** 2, 0.02, 1)
    scene.lights.add_points(position=pos, color=colour, intensity=rng.uniform(12, 45, n),
                            range=rng.uniform(1.8, 3.0, n))

    # a few spot lights from above, pointing at the middle rows
    m = N_SPOT_LIGHTS
    sx = np.linspace(-6, 6, m)
    spos = np.stack([sx, np.full(m, 6.0), np.full(m, 3.0)], axis=1)
    target = np.stack([sx * 0.6, np.zeros(m), np.full(m, -1.0)], axis=1)
    scene.lights.add_spots(position=spos, direction=target - spos,
                           color=[(1, 0.9, 0.7), (0.7, 0.85, 1), (1, 0.7, 0.9), (0.8, 1, 0.75)][:m],
                           intensity=2500.0, range=14.0, inner_angle_deg=9.0, outer_angle_deg=13.0)
    return SceneFile(scene=scene, size=tuple(size), renderer="lightprepass", path=None)
