"""The scene system inside the renderers: tree transforms, frustum culling and the render queue."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.geometry import box, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene


def many_cubes(n=2000, seed=0) -> Scene:
    rng = np.random.default_rng(seed)
    scene = Scene(ambient=(0.2, 0.2, 0.2), ev100=0.0)
    scene.camera = Camera(position=(0, 0, 10), target=(0, 0, 0), fov_deg=40)
    mesh = box((0.3, 0.3, 0.3))
    # a wide field: many cubes fall outside the view
    scene.add_instances(mesh, material=Material(albedo=(0.7, 0.5, 0.3)),
                        translations=np.c_[rng.uniform(-30, 30, n), rng.uniform(-15, 15, n), rng.uniform(-10, 5, n)],
                        rotations=rng.normal(size=(n, 4)))
    scene.lights.add_directional((0.3, -0.6, -1), (1, 1, 1), 3.0)
    return scene


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_culling_changes_nothing_but_the_work(gpu, name):
    scene = many_cubes()
    r = create_renderer(name, gpu)
    culled = r.render(scene, (160, 90), ("hdr",))
    visible = r.data.instance_count
    r.data.culling = False
    try:
        full = r.render(scene, (160, 90), ("hdr",))
    finally:
        r.data.culling = True
    assert visible < 0.5 * scene.object_count  # most cubes are out of view
    assert r.data.instance_count == scene.object_count
    assert np.array_equal(culled["hdr"], full["hdr"])


def test_draws_are_front_to_back_within_a_run(gpu):
    scene = many_cubes(500)
    r = create_renderer("lightprepass", gpu)
    r.render(scene, (64, 36))
    order = r.data.order
    view = scene.camera.view_matrix()
    depth = -(scene.world[order][:, :3, 3] @ view[2, :3] + view[2, 3])
    assert len(r.data.draw_list) == 1
    assert np.all(np.diff(depth) >= -0.05)  # quantized depth: front to back


def test_moving_objects_and_hierarchies(gpu):
    scene = Scene(ambient=(1, 1, 1), ev100=0.0)
    scene.camera = Camera(position=(0, 0, 6), target=(0, 0, 0), fov_deg=50)
    group = scene.add_node(translation=(-1.5, 0, 0))
    ball = uv_sphere(0.4, (16, 8))
    child = scene.add(ball, Material(albedo=(1, 0, 0)), position=(0, 0, 0), parent=group)
    r = create_renderer("lightprepass", gpu)

    def column_of_red():
        hdr = r.render(scene, (120, 60), ("hdr",))["hdr"]
        cols = np.flatnonzero((hdr[..., 0] > 0.5).any(0))
        return cols.mean()

    left = column_of_red()
    scene.tree.set_translations([group], [(1.5, 0, 0)])  # move the parent: the child follows
    right = column_of_red()
    assert left < 50 and right > 70
    scene.move([child], translations=[(-1.5, 0, 0)])  # child back to the centre, relative to its parent
    centre = column_of_red()
    assert abs(centre - 59.5) < 3
    with pytest.raises(ValueError):
        scene.world[0, 0, 3] = 5.0  # world matrices are derived: move objects through the tree


def test_cpu_stats_are_reported(gpu):
    scene = many_cubes(300)
    r = create_renderer("lightprepass", gpu)
    r.render(scene, (32, 18))
    cpu = r.data.cpu_ms
    assert cpu["objects"] == 300 and 0 < cpu["visible"] < 300
    assert all(cpu[k] >= 0 for k in ("transforms", "cull", "sort", "pack+upload"))
