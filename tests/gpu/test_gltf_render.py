"""glTF models render (DESIGN §6, issue 4): Box and BoxTextured with their colours checked."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.assets.gltf import load_gltf
from prepass.assets.gltf_scene import add_gltf, scene_from_gltf
from prepass.renderers import create_renderer
from prepass.scene import Camera, Scene
from prepass.scene.materials import pbr_to_blinn


def srgb_to_linear(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


@pytest.mark.parametrize("renderer", ["lightprepass", "forward", "deferred"])
def test_box_base_colour(gpu, shared_assets, renderer):
    """Box: base colour (0.8, 0, 0), glTF defaults metallic 1 and roughness 1 → no diffuse, specular
    colour = base, Blinn-Phong power 1. Under a headlight the +Z face is exactly
    E·N·L·base·(1+8)/(8π)·(N·H) per pixel (numpy, from the pixel rays)."""
    asset = load_gltf(shared_assets / "gltf" / "Box.gltf")
    m = asset.materials[0]
    base = np.asarray(m.base_color_factor[:3])
    albedo, spec, power = pbr_to_blinn(base, m.metallic_factor, m.roughness_factor)
    assert np.allclose(albedo, 0) and float(power) == 1.0
    scene = Scene(ambient=(0, 0, 0), ev100=0.0)
    add_gltf(scene, asset)
    cam = Camera(position=(0, 0, 3.0), target=(0, 0, 0), fov_deg=20)
    scene.camera = cam
    scene.lights.add_directional((0, 0, -1), (1, 1, 1), 2.0)
    size = (64, 64)
    res = create_renderer(renderer, gpu).render(scene, size, ("hdr",))
    # numpy: pixel rays hit the face z = 0.5
    w, h = size
    inv = np.linalg.inv(cam.projection_matrix(1.0) @ cam.view_matrix())
    ys, xs = np.mgrid[24:40, 24:40]
    ndc = np.stack([(xs + 0.5) / w * 2 - 1, 1 - (ys + 0.5) / h * 2, np.full(xs.shape, 0.5), np.ones(xs.shape)], -1)
    far = ndc @ inv.T
    d = far[..., :3] / far[..., 3:] - cam.position
    p = cam.position + d * ((0.5 - cam.position[2]) / d[..., 2])[..., None]
    v = cam.position - p
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    hv = v + np.array([0, 0, 1.0])
    nh = hv[..., 2] / np.linalg.norm(hv, axis=-1)
    expected = 2.0 * spec * (power + 8) / (8 * np.pi) * nh[..., None]
    got = res["hdr"][24:40, 24:40]
    assert np.abs(got - expected).max() < 2e-3 * expected.max(), (got.mean((0, 1)), expected.mean((0, 1)))


def test_box_textured_face_shows_the_texture(gpu, shared_assets):
    """BoxTextured's material is metallic (glTF default metallicFactor 1), so the face colour is the
    specular colour = the texture. Lit by a headlight, the face pixels are proportional to the
    linear texels of the image they sample; their mean colour matches the image's mean over the face."""
    asset = load_gltf(shared_assets / "gltf" / "BoxTextured.gltf")
    mat = asset.materials[0]
    assert mat.base_color_texture is not None
    scene = Scene(ambient=(0, 0, 0), ev100=0.0)
    add_gltf(scene, asset)
    scene.camera = Camera(position=(0, 0, 3.0), target=(0, 0, 0), fov_deg=18)
    scene.lights.add_directional((0, 0, -1), (1, 1, 1), 1.0)  # headlight: N·L = 1 on the +Z face
    res = create_renderer("lightprepass", gpu).render(scene, (96, 96), ("hdr",))
    face = res["hdr"][30:66, 30:66]  # well inside the face (the face spans ~ pixels 21..75)
    tex_index = mat.base_color_texture[0]
    img = asset.images[asset.textures[tex_index].image].pixels[..., :3] / 255.0
    lin = srgb_to_linear(img)
    # colour ratios (chroma) of the face vs the texture: they are the same image, so the mean chroma agrees
    face_mean = face.reshape(-1, 3).mean(0)
    tex_mean = lin.reshape(-1, 3).mean(0)
    assert np.allclose(face_mean / face_mean.sum(), tex_mean / tex_mean.sum(), atol=0.03), (face_mean, tex_mean)
    # and the face is textured, not flat: it holds both the logo's blue and its green
    chroma = face / np.maximum(face.sum(-1, keepdims=True), 1e-6)
    assert (chroma[..., 2] > 0.45).mean() > 0.05 and (chroma[..., 1] > 0.45).mean() > 0.05


@pytest.mark.parametrize("name", ["Box", "BoxTextured", "BoxAnimated", "Fox", "RiggedSimple"])
def test_sample_models_render_framed(gpu, shared_assets, name):
    sf = scene_from_gltf(shared_assets / "gltf" / f"{name}.gltf", (96, 72))
    res = create_renderer("lightprepass", gpu).render(sf.scene, (96, 72), ("color", "depth"))
    covered = res["depth"] > 0
    assert 0.03 < covered.mean() < 0.9, covered.mean()  # framed: visible and not clipped away
    assert not covered[0].all() and not covered[-1].all()  # background around it
    assert np.isfinite(res["color"]).all()


def test_gltf_hierarchy_lands_in_the_scene_tree(shared_assets):
    asset = load_gltf(shared_assets / "gltf" / "BoxAnimated.gltf")
    scene = Scene()
    base = np.eye(4)
    base[:3, 3] = (5, 0, 0)
    added = add_gltf(scene, asset, base)
    assert len(added["nodes"]) == len(asset.nodes)
    # object world matrices equal base @ the asset's own world matrices of their nodes
    expected = base @ asset.world_matrices()
    drawn = [i for i, nd in enumerate(asset.nodes) if nd.mesh >= 0]
    got = scene.world[added["objects"]]
    want = np.concatenate([np.repeat(expected[i][None], len(asset.meshes[asset.nodes[i].mesh]), 0) for i in drawn])
    assert np.allclose(got, want)
    # the tree keeps the parent links
    par = scene.tree.parents[added["nodes"]]
    for i, nd in enumerate(asset.nodes):
        assert par[i] == (-1 if nd.parent < 0 else added["nodes"][nd.parent])


def test_framing_camera_fits_the_bounds_tightly():
    from prepass.assets.gltf_scene import framing_camera

    lo, hi = np.array([-12.6, -0.1, -88.1]), np.array([12.6, 78.9, 66.6])
    aspect = 4 / 3
    cam = framing_camera(lo, hi, aspect, fov_deg=40.0, fill=0.85)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    clip = cam.projection_matrix(aspect) @ cam.view_matrix() @ np.c_[corners, np.ones(8)].T
    ndc = clip[:2] / clip[3]
    assert (clip[3] > 0).all()
    extent = np.abs(ndc).max()
    assert extent <= 0.85 + 1e-6 and extent > 0.84  # inside, and as close as allowed


@pytest.mark.parametrize("renderer", ["lightprepass", "forward", "deferred"])
def test_unlit_material_shows_its_base_colour_whatever_the_lights(gpu, renderer):
    """KHR_materials_unlit: a red unlit triangle shows the same red with no light and ambient at all
    as under a bright sun and a point light — the base colour relative to the exposure (1 = display
    white: the HDR value is 1 / exposure) — and nothing of green or blue."""
    import json

    from prepass.assets.gltf import parse_gltf
    from tests.unit.test_gltf import Builder

    b = Builder()
    pos = b.accessor(np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32), 5126, "VEC3", bounds=True, vertex=True)
    b.doc["extensionsUsed"] = b.doc["extensionsRequired"] = ["KHR_materials_unlit"]
    b.doc["materials"] = [{"extensions": {"KHR_materials_unlit": {}}, "pbrMetallicRoughness": {
        "baseColorFactor": [0.8, 0.0, 0.0, 1.0]}}]
    b.mesh({"POSITION": pos}, material=0)
    asset = parse_gltf(json.dumps(b.finish()).encode())
    images = []
    for lit in (False, True):
        s = Scene(ambient=(3.0, 3.0, 3.0) if lit else (0, 0, 0), ev100=0.0)
        s.camera = Camera(position=(0, 0, 3), target=(0, 0, 0), fov_deg=60)
        add_gltf(s, asset)
        if lit:
            s.lights.add_directional((0.2, -0.3, -1.0), (1, 1, 1), 20.0)
            s.lights.add_points((0.3, 0.2, 1.0), (1, 1, 1), 50.0, range=5.0)
        images.append(create_renderer(renderer, gpu).render(s, (64, 48), ("hdr",))["hdr"][20:28, 28:36, :3])
    dark, lit = images
    exposure = 1.0 / 1.2  # ev100 0: the saturation-based exposure 1 / (1.2 · 2^EV100)
    assert np.allclose(dark, lit, rtol=2e-3, atol=0)
    assert np.allclose(dark[..., 0], 0.8 / exposure, rtol=2e-3) and dark[..., 1:].max() == 0.0


@pytest.mark.parametrize("renderer", ["lightprepass", "forward", "deferred"])
def test_unlit_material_takes_the_vertex_colour(gpu, renderer):
    """KHR_materials_unlit's colour is baseColorFactor × texture × COLOR_0: a white unlit triangle
    with green vertex colours shows green (before the vertex colour reached the emission: white)."""
    import json

    from prepass.assets.gltf import parse_gltf
    from tests.unit.test_gltf import Builder

    b = Builder()
    pos = b.accessor(np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32), 5126, "VEC3", bounds=True, vertex=True)
    col = b.accessor(np.tile([0.0, 1.0, 0.0, 1.0], (3, 1)).astype(np.float32), 5126, "VEC4", vertex=True)
    b.doc["extensionsUsed"] = b.doc["extensionsRequired"] = ["KHR_materials_unlit"]
    b.doc["materials"] = [{"extensions": {"KHR_materials_unlit": {}}}]
    b.mesh({"POSITION": pos, "COLOR_0": col}, material=0)
    s = Scene(ambient=(0, 0, 0), ev100=0.0)
    s.camera = Camera(position=(0, 0, 3), target=(0, 0, 0), fov_deg=60)
    add_gltf(s, parse_gltf(json.dumps(b.finish()).encode()))
    px = create_renderer(renderer, gpu).render(s, (64, 48), ("hdr",))["hdr"][20:28, 28:36, :3]
    assert np.allclose(px[..., 1], 1.2, rtol=2e-3) and px[..., [0, 2]].max() == 0.0


def test_a_dropped_model_and_scene_are_freed_without_the_cycle_collector(gpu, shared_assets):
    """Loading a glTF file, building a Scene from it and rendering it leaves no reference cycle: with
    the cycle collector off, the asset is freed when dropped, and the scene when the renderer draws
    another (found by a dataset journey: RSS grew 185 → 456 MB over 80 loads until gc.collect —
    the loader's warning sink and the tree's removal guard were bound methods of their owners, and a
    PostFX chain held the passes that hold it)."""
    import gc
    import logging
    import weakref

    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_scene import scene_from_gltf
    from prepass.renderers import create_renderer

    fox, box = (str(shared_assets / "gltf" / n) for n in ("Fox.gltf", "BoxTextured.gltf"))
    logging.getLogger("prepass.gltf").disabled = True
    gc.collect()
    gc.disable()
    try:
        asset = load_gltf(fox)
        dead = weakref.ref(asset)
        del asset
        assert dead() is None
        with create_renderer("lightprepass", gpu=gpu) as r:
            sf = scene_from_gltf(fox, (48, 32))
            scene, mesh = weakref.ref(sf.scene), weakref.ref(sf.scene.meshes[0])
            r.render(sf.scene, (48, 32))
            del sf
            r.render(scene_from_gltf(box, (48, 32)).scene, (48, 32))
            assert scene() is None and mesh() is None
        # a renderer dropped without close(): its passes and their chain go with it
        for name in ("lightprepass", "forward", "deferred"):
            r = create_renderer(name, gpu=gpu)
            r.render(scene_from_gltf(box, (48, 32)).scene, (48, 32))
            passes = [weakref.ref(p) for p in r.frame.passes]
            del r
            assert all(p() is None for p in passes), name
    finally:
        gc.enable()
        logging.getLogger("prepass.gltf").disabled = False


def test_a_posed_fox_scene_pickles_and_its_deep_copy_poses_alone(gpu, shared_assets):
    """A Scene with the skinned Fox pickles and deep-copies to the same picture, and a deep copy of
    (scene, player) poses on its own: the copy's skins belong to the copy's meshes (before, pickle
    failed on the skins' weak reference to their mesh, and a deep copy's pose bumped the original's
    meshes)."""
    import copy
    import pickle

    s = Scene()
    player = add_gltf(s, load_gltf(shared_assets / "gltf" / "Fox.gltf"))["player"]
    s.camera = Camera(position=(0, 60, 250), target=(0, 40, 0), fov_deg=40)
    s.lights.add_directional((-0.3, -1, -0.2), intensity=3.0)
    player.pose("Walk", 0.3)

    def picture(scene):
        return create_renderer("lightprepass", gpu).render(scene, (96, 54), ("hdr",))["hdr"]

    want = picture(s)
    assert want.max() > 0
    assert np.array_equal(picture(pickle.loads(pickle.dumps(s))), want)
    s2, player2 = copy.deepcopy((s, player))
    assert np.array_equal(picture(s2), want)
    player2.pose("Walk", 0.7)
    assert not np.array_equal(picture(s2), want)
    assert np.array_equal(picture(s), want)  # the original keeps its pose
