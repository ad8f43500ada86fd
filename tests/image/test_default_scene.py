"""The built-in default scene: what `prepass render` draws with no scene file."""

from __future__ import annotations

import numpy as np

from prepass import default_scene
from prepass.renderers import LightPrePassRenderer

from .goldens import compare_golden


def test_default_scene_content():
    sf = default_scene()
    counts = sf.scene.lights.counts
    assert counts["directional"] == 1 and 90 <= counts["point"] <= 120 and 1 <= counts["spot"] <= 8
    assert 25 <= sf.scene.object_count - 1 <= 60  # a few dozen supershapes + the ground
    assert sf.size == (1280, 720) and sf.renderer == "lightprepass"


def test_default_scene_renders_and_is_not_flat(gpu):
    sf = default_scene()
    res = LightPrePassRenderer(gpu).render(sf.scene, sf.size, ("color", "hdr"))
    img = res["color"][..., :3].astype(np.float32) / 255
    assert img.shape == (720, 1280, 3)
    assert np.isfinite(res["hdr"]).all()
    assert 0.08 < img.mean() < 0.7, img.mean()  # well exposed: neither black nor blown out
    assert img.std() > 0.08  # contrast
    assert (img.reshape(-1, 3) > 0.98).all(-1).mean() < 0.05  # not clipped to white
    q = (img * 31).astype(int)
    assert len(np.unique(q[..., 0] * 1024 + q[..., 1] * 32 + q[..., 2])) > 1500  # many colours: lights and materials
    # the point lights are coloured: strong hue spread on the ground
    sat = img.max(-1) - img.min(-1)
    assert (sat > 0.3).mean() > 0.05
    assert res.stats["draw_calls"] <= 2 + len(sf.scene.meshes) * 2 + 3  # instanced: per mesh, per light type


def test_default_scene_golden(gpu):
    sf = default_scene()
    res = LightPrePassRenderer(gpu).render(sf.scene, (320, 180), ("color",))
    compare_golden(gpu, "default_320x180", res["color"])
