"""Materials: textures, the glTF metallic-roughness mapping and normal maps, against numpy."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.geometry import plane, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene
from prepass.scene.materials import Texture, TextureRef, pbr_to_blinn

SIZE = (96, 96)


def srgb_to_linear(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def facing_plane_scene(material: Material, ambient=(1.0, 1.0, 1.0)) -> Scene:
    """A 2×2 plane filling the view, seen straight on from +Y with −Z up (uv (0,0) at the top-left)."""
    scene = Scene(ambient=ambient, ev100=0.0)
    scene.camera = Camera(position=(0, 4, 0), target=(0, 0, 0), up=(0, 0, -1), fov_deg=30)
    scene.add(plane((2, 2)), material)
    return scene


@pytest.mark.parametrize("tangents", ["plane()'s", "computed"])
@pytest.mark.parametrize("renderer", ["lightprepass", "forward", "deferred"])
def test_a_normal_maps_green_tilts_up_the_image(gpu, renderer, tangents):
    """glTF's normal maps are OpenGL-style: +Y (green) points up the image — towards decreasing
    texture v, the bitangent (w · N × T) of glTF's frame. On the plane seen from above with −Z up,
    a texel (0, +0.5, 0.87) tilts the normal towards −Z: a light from that side gives N·L = 0.966
    instead of the flat 0.707 (before, built-in shapes and glTF meshes without TANGENT tilted it
    the other way: 0.259)."""
    n_ts = np.array([0.0, 0.5, np.sqrt(0.75)])
    img = np.full((2, 2, 4), 255, np.uint8)
    img[..., :3] = np.round((n_ts * 0.5 + 0.5) * 255).astype(np.uint8)
    n_ts = img[0, 0, :3] / 255.0 * 2 - 1
    mat = Material(albedo=(1.0, 1.0, 1.0), specular=(0, 0, 0), power=1.0,
                   normal_texture=Texture(img, mag_filter="nearest", min_filter="nearest", mipmaps=False))
    scene = facing_plane_scene(mat, ambient=(0, 0, 0))
    if tangents == "computed":  # as a glTF mesh without TANGENT gets them
        from prepass.geometry import compute_tangents
        from prepass.scene.mesh import Mesh

        m = scene.meshes[0]
        # glTF's layout spelled out: u along +x, v = 0 at the far (−Z) edge — the top of the view
        uv = np.stack([(m.positions[:, 0] + 1) / 2, (m.positions[:, 2] + 1) / 2], 1)
        m2 = Mesh(m.positions, m.normals, uv, compute_tangents(m.positions, m.normals, uv, m.indices), m.indices)
        scene = facing_plane_scene(mat, ambient=(0, 0, 0))
        scene.meshes[0] = m2
    ldir = np.array([0.0, -1.0, 1.0]) / np.sqrt(2)  # travels down and towards +Z: comes from −Z
    scene.lights.add_directional(ldir, (1, 1, 1), 1.0)
    got = create_renderer(renderer, gpu).render(scene, SIZE, ("hdr",))["hdr"][SIZE[1] // 2 - 10: SIZE[1] // 2 + 10,
                                                                          SIZE[0] // 2 - 10: SIZE[0] // 2 + 10, 0]
    n = n_ts / np.linalg.norm(n_ts)
    n_world = np.array([n[0], n[2], -n[1]])  # T = +X, B = −Z (up the image), N = +Y
    expected = float(n_world @ -ldir) / np.pi
    assert expected * np.pi > 0.95
    assert np.abs(got - expected).max() < 2e-3, (got.mean() * np.pi, expected * np.pi)


@pytest.mark.parametrize("shape", ["box", "uv_sphere", "icosphere", "cone", "supershape", "plane"])
def test_built_in_shapes_show_images_the_right_way_up(gpu, shape):
    """An image red in its top half and green in its bottom half, on each built-in shape seen
    upright (the plane from above, −Z up): red at the top of the screen, green at the bottom — uv
    (0, 0) is the image's top-left texel, as for glTF meshes (before: upside-down everywhere)."""
    from prepass.geometry import box, cone, icosphere, supershape_preset, uv_sphere

    img = np.zeros((8, 8, 4), np.uint8)
    img[..., 3] = 255
    img[:4, :, 0] = 255
    img[4:, :, 1] = 255
    tex = Texture(img, mag_filter="nearest", min_filter="nearest", mipmaps=False)
    mesh = {"box": lambda: box((2, 2, 2)), "uv_sphere": lambda: uv_sphere(1.0), "icosphere": lambda: icosphere(1.0, 3),
            "cone": lambda: cone(1.0, 2.0), "supershape": lambda: supershape_preset("sphere"),
            "plane": lambda: plane((2, 2))}[shape]()
    scene = Scene(ambient=(1, 1, 1), ev100=0.0)
    if shape == "plane":
        scene.camera = Camera(position=(0, 6, 0), target=(0, 0, 0), up=(0, 0, -1), fov_deg=40)
    else:
        scene.camera = Camera(position=(0, 0, 6), target=(0, 0, 0), fov_deg=40)
    scene.add(mesh, Material(albedo=(1, 1, 1), specular=(0, 0, 0), base_color_texture=tex),
              position=(0, -1, 0) if shape == "cone" else (0, 0, 0))
    hdr = create_renderer("lightprepass", gpu).render(scene, (64, 64), ("hdr",))["hdr"]
    column = hdr[:, 32]
    lit = np.flatnonzero(column.max(-1) > 0.1)
    top, bottom = column[lit[0] + 2], column[lit[-1] - 2]
    assert top[0] > 0.5 > top[1] and bottom[1] > 0.5 > bottom[0], (top, bottom)


@pytest.mark.parametrize("renderer", ["lightprepass", "forward", "deferred"])
def test_base_colour_texture_is_srgb_decoded_and_applied(gpu, renderer):
    checker = np.zeros((4, 4, 4), np.uint8)
    colours = np.array([[255, 64, 0, 255], [16, 128, 255, 255]], np.uint8)
    checker[:] = colours[(np.add.outer(np.arange(4), np.arange(4)) % 2)]
    tex = Texture(checker, mag_filter="nearest", min_filter="nearest", mipmaps=False)
    albedo = (0.5, 0.8, 1.0)
    scene = facing_plane_scene(Material(albedo=albedo, base_color_texture=tex))
    res = create_renderer(renderer, gpu).render(scene, SIZE, ("hdr",))
    hdr = res["hdr"]
    expected = np.asarray(albedo) * srgb_to_linear(colours[:, :3] / 255.0)  # ambient 1 × albedo × texel
    centre = hdr[SIZE[1] // 2 - 20: SIZE[1] // 2 + 20, SIZE[0] // 2 - 20: SIZE[0] // 2 + 20].reshape(-1, 3)
    d = np.abs(centre[:, None, :] - expected[None]).max(-1).min(-1)
    assert d.max() < 2e-3 * expected.max(), d.max()
    # both colours appear, in a checker pattern
    nearest = np.abs(centre[:, None, :] - expected[None]).max(-1).argmin(-1)
    assert 0.3 < nearest.mean() < 0.7


def test_pbr_material_equals_its_blinn_phong_mapping(gpu):
    base, metallic, roughness = np.array([0.9, 0.6, 0.2]), 0.7, 0.35
    albedo, specular, power = pbr_to_blinn(base, metallic, roughness)

    def scene_with(mat):
        s = Scene(ambient=(0.05, 0.05, 0.05), ev100=0.0)
        s.camera = Camera(position=(0, 0.5, 3.5), target=(0, 0, 0), fov_deg=40)
        s.add(uv_sphere(1.0, (64, 32)), mat)
        s.lights.add_directional((-0.3, -0.5, -1.0), (1, 1, 1), 3.0)
        s.lights.add_points((1.2, 1.0, 1.5), (1.0, 0.8, 0.6), 4.0, 5.0)
        return s

    pbr = Material(albedo=tuple(base), model="pbr", metallic=metallic, roughness=roughness)
    blinn = Material(albedo=tuple(albedo), specular=tuple(specular), power=float(power))
    for name in ("lightprepass", "forward"):
        r = create_renderer(name, gpu)
        a = r.render(scene_with(pbr), SIZE, ("hdr",))
        b = r.render(scene_with(blinn), SIZE, ("hdr",))
        err = np.abs(a["hdr"] - b["hdr"]).max() * a.exposure
        assert err < 1e-3, f"{name}: pbr vs mapped blinn differ by {err}"
        assert a["hdr"].max() > 0.1


def test_metallic_roughness_texture_drives_power_per_pixel(gpu):
    """Left texel rough (g=255), right texel smooth (g=26), metallic 0 / 1 in b: each half of the
    plane renders exactly like a plain material with that roughness and metalness."""
    mr = np.zeros((1, 2, 4), np.uint8)
    mr[..., 3] = 255
    mr[0, 0, 1], mr[0, 1, 1] = 255, 26  # roughness in G
    mr[0, 0, 2], mr[0, 1, 2] = 0, 255  # metallic in B
    tex = Texture(mr, mag_filter="nearest", min_filter="nearest", mipmaps=False)
    base = (0.8, 0.5, 0.3)

    def render(mat):
        scene = facing_plane_scene(mat, ambient=(0.02, 0.02, 0.02))
        scene.lights.add_directional((0.1, -1, 0.05), (1, 1, 1), 2.0)
        scene.lights.add_points((0.3, 0.6, 0.2), (1, 1, 1), 0.5, 3.0)
        return create_renderer("lightprepass", gpu).render(scene, SIZE, ("hdr",))["hdr"]

    textured = render(Material(albedo=base, model="pbr", metallic=1.0, roughness=1.0, metallic_roughness_texture=tex))
    rough = render(Material(albedo=base, model="pbr", metallic=0.0, roughness=1.0))
    smooth = render(Material(albedo=base, model="pbr", metallic=1.0, roughness=26 / 255))
    h, w = SIZE[1], SIZE[0]
    rows = slice(h // 2 - 25, h // 2 + 25)
    left, right = slice(w // 2 - 30, w // 2 - 3), slice(w // 2 + 3, w // 2 + 30)
    assert np.abs(textured[rows, left] - rough[rows, left]).max() < 2e-3 * rough.max()
    assert np.abs(textured[rows, right] - smooth[rows, right]).max() < 2e-3 * smooth.max()
    assert np.abs(rough[rows, right] - smooth[rows, right]).max() > 0.05 * smooth.max()  # the texture matters


def _tilted_normal_map(nx: float) -> np.ndarray:
    n = np.array([nx, 0.0, np.sqrt(1 - nx * nx)])
    img = np.zeros((2, 2, 4), np.uint8)
    img[..., :3] = np.round((n * 0.5 + 0.5) * 255).astype(np.uint8)
    img[..., 3] = 255
    return img, (img[0, 0, :3] / 255.0) * 2 - 1


@pytest.mark.parametrize("renderer", ["lightprepass", "forward", "deferred"])
def test_tangent_space_normal_map_tilts_the_normal(gpu, renderer):
    """A constant tangent-space normal on the plane: N·L of a light from the side follows the map.
    plane(): tangent = +X (u), bitangent from the handedness, normal +Y."""
    img, n_ts = _tilted_normal_map(0.5)
    mat = Material(albedo=(1.0, 1.0, 1.0), specular=(0, 0, 0), power=1.0,
                   normal_texture=Texture(img, mag_filter="nearest", min_filter="nearest", mipmaps=False))
    scene = facing_plane_scene(mat, ambient=(0, 0, 0))
    ldir = np.array([-1.0, -1.0, 0.0]) / np.sqrt(2)  # light travels towards −X, down
    scene.lights.add_directional(ldir, (1, 1, 1), 1.0)
    res = create_renderer(renderer, gpu).render(scene, SIZE, ("hdr",))
    n_world = n_ts / np.linalg.norm(n_ts)
    n_world = np.array([n_world[0], n_world[2], -n_world[1]])  # tangent X, normal Y, bitangent −Z
    expected = max(float(n_world @ -ldir), 0.0) / np.pi
    flat = max(float(np.array([0, 1, 0]) @ -ldir), 0.0) / np.pi
    got = res["hdr"][SIZE[1] // 2 - 10: SIZE[1] // 2 + 10, SIZE[0] // 2 - 10: SIZE[0] // 2 + 10, 0]
    assert abs(expected - flat) > 0.05  # the map matters
    assert np.abs(got - expected).max() < 2e-3, (got.mean(), expected, flat)


def test_emissive_and_occlusion(gpu):
    occ = np.full((1, 1, 4), 255, np.uint8)
    occ[..., 0] = 128
    mat = Material(albedo=(0.5, 0.5, 0.5), emissive=(0.25, 0.0, 0.0),
                   occlusion_texture=Texture(occ, mipmaps=False), occlusion_strength=1.0)
    scene = facing_plane_scene(mat, ambient=(1.0, 1.0, 1.0))
    for name in ("lightprepass", "forward", "deferred"):
        res = create_renderer(name, gpu).render(scene, SIZE, ("hdr",))
        px = res["hdr"][SIZE[1] // 2, SIZE[0] // 2]
        ambient = 0.5 * 128 / 255
        expected = np.array([ambient + 0.25 / res.exposure, ambient, ambient])
        assert np.abs(px - expected).max() < 2e-3 * expected.max(), (name, px, expected)


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_the_emissive_texture_is_srgb_and_multiplies_the_factor(gpu, name):
    """glTF: the emissive texture holds sRGB-encoded colour, multiplied by emissiveFactor (a mutation
    audit found no test that rendered one: reading it as linear had passed). No light, no ambient:
    hdr = srgb_to_linear(texel) × factor / exposure (the test module's own sRGB curve)."""
    texel = np.array([200, 120, 30], np.float64)
    img = np.zeros((1, 1, 4), np.uint8)
    img[..., :3], img[..., 3] = texel, 255
    factor = np.array([0.5, 1.0, 2.0])
    mat = Material(albedo=(0.0, 0.0, 0.0), specular=(0.0, 0.0, 0.0), emissive=tuple(factor),
                   emissive_texture=Texture(img, mipmaps=False))
    scene = facing_plane_scene(mat, ambient=(0.0, 0.0, 0.0))
    res = create_renderer(name, gpu).render(scene, SIZE, ("hdr",))
    expected = srgb_to_linear(texel / 255.0) * factor / res.exposure
    px = res["hdr"][SIZE[1] // 2 - 5: SIZE[1] // 2 + 5, SIZE[0] // 2 - 5: SIZE[0] // 2 + 5].reshape(-1, 3)
    # 3 % per channel: llvmpipe's sRGB decode (the rgba8unorm-srgb texture) is an approximation,
    # measured −1.9 % at 30/255, +0.45 % at 120/255, −0.2 % at 200/255 — the same in the base-colour
    # slot; read as linear, these texels would be 9×, 2.5× and 1.36× off
    np.testing.assert_allclose(px, np.broadcast_to(expected, px.shape), rtol=0.03)


def test_emissive_under_auto_exposure_is_radiance_of_the_settings_exposure(gpu):
    """docs/materials.md: emissive e is exposed e under a manual exposure; under auto-exposure it is
    radiance e / exposure(settings), metered like any light — an emitter alone on screen then
    shows at the meter's mid grey (1/9.6) at any ISO, and the settings scale its radiance (found
    in review: the ISO changing an emitter's brightness under auto-exposure was not documented)."""
    from prepass.scene import PhysicalCamera

    e = 0.6
    scene = facing_plane_scene(Material(albedo=(0.0, 0.0, 0.0), specular=(0.0, 0.0, 0.0), emissive=(e, e, e)),
                               ambient=(0.0, 0.0, 0.0))
    plain = scene.camera
    for iso in (100, 400):
        scene.camera = PhysicalCamera.from_camera(plain, aperture=2.0, shutter=1 / 100, iso=iso,
                                                  tonemap="linear", bloom=0.0, vignette=0.0, grain=0.0)
        r = create_renderer("lightprepass", gpu)
        manual = r.render(scene, SIZE, ("hdr", "exposed"))
        centre = (SIZE[1] // 2, SIZE[0] // 2)
        assert abs(manual["exposed"][centre][0] - e) < 2e-3 * e
        scene.camera.auto_exposure = True
        auto = create_renderer("lightprepass", gpu).render(scene, SIZE, ("hdr", "exposed"))
        # e / exposure(settings), whatever exposure the frame is written at (docs/postfx-exposure.md)
        assert manual.exposure == scene.exposure
        assert abs(auto["hdr"][centre][0] - e / scene.exposure) < 2e-3 * e / scene.exposure
        assert abs(auto["exposed"][centre][0] - 1 / 9.6) < 2e-3, (iso, auto["exposed"][centre])


def test_texture_sets_batch_draws(gpu):
    """Untextured materials of any colour share one draw per mesh; textured ones split by texture set."""
    scene = Scene()
    mesh = uv_sphere(0.3, (8, 4))
    for i in range(5):
        scene.add(mesh, Material(albedo=(0.1 * i, 0.2, 0.3)), position=(i, 0, -5))
    tex = Texture(np.full((2, 2, 4), 200, np.uint8))
    scene.add(mesh, Material(base_color_texture=tex), position=(0, 1, -5))
    scene.add(mesh, Material(base_color_texture=TextureRef(tex)), position=(1, 1, -5))
    r = create_renderer("lightprepass", gpu)
    r.render(scene, (32, 32))
    assert len(r.data.draw_list) == 2  # (untextured, sphere) and (textured, sphere)


def test_texture_larger_than_the_device_limit_is_downscaled(gpu, caplog):
    from prepass.assets.textures import fit_texture

    img = np.zeros((40, 100, 4), np.uint8)
    img[:, 50:] = 255
    with caplog.at_level("WARNING", logger="prepass.textures"):
        small = fit_texture(img, 25, "wide")
    assert small.shape == (10, 25, 4)
    assert "larger than the device limit" in caplog.text
    assert fit_texture(img, 100) is img
    # straight alpha, linear light for sRGB, sides rounded (found in review: Pillow's RGBA resize
    # premultiplied — alpha 0 turned (200, 100, 50) black —, stripes shrank to sRGB 127 where 188 is
    # their mean, and 4×16400 became 3×16384)
    clear = np.zeros((8, 40, 4), np.uint8)
    clear[..., :3] = (200, 100, 50)
    assert (fit_texture(clear, 20)[..., :3] == (200, 100, 50)).all()
    stripes = np.zeros((2, 64, 4), np.uint8)
    stripes[:, ::2, :3] = 255
    stripes[..., 3] = 255
    assert abs(float(fit_texture(stripes, 32, srgb=True)[..., 0].mean()) - 188) <= 2
    assert abs(float(fit_texture(stripes, 32)[..., 0].mean()) - 127.5) <= 2
    assert fit_texture(np.zeros((4, 1640, 4), np.uint8), 1638).shape == (4, 1638, 4)
    # on the GPU path: the device limit is what SceneData passes
    limit = int(gpu.device.limits["max-texture-dimension-2d"])
    assert limit >= 2048


def _underside_scene(material: Material, flipped: bool) -> Scene:
    """A 2×2 square seen from below (the camera at −Y looking up), lit from below by a directional
    and a point light. Its front face points up (+Y) unless ``flipped`` (turned over: front face
    down, the same positions)."""
    scene = Scene(ambient=(0.05, 0.05, 0.05), ev100=0.0)
    scene.camera = Camera(position=(0.3, -4, 0.5), target=(0, 0, 0), up=(0, 0, -1), fov_deg=40)
    scene.add(plane((2, 2)), material, rotation_deg=(180, 0, 0) if flipped else (0, 0, 0))
    scene.lights.add_directional((0.2, 1.0, 0.3), (1.0, 0.9, 0.8), 2.0)
    scene.lights.add_points((0.4, -1.2, -0.3), (0.6, 0.8, 1.0), 3.0, 3.0)
    return scene


@pytest.mark.parametrize("renderer, msaa, textured", [
    ("lightprepass", 1, False), ("lightprepass", 1, True), ("lightprepass", 4, False),
    ("forward", 1, False), ("forward", 4, True), ("deferred", 1, False)])
def test_double_sided_back_faces_shade_like_front_faces(gpu, renderer, msaa, textured):
    """``Material.double_sided`` (glTF doubleSided): back faces are drawn, shaded with the flipped
    normal — a square seen from behind equals the same square turned over (its front face towards
    the camera), in every renderer, with MSAA and textures; single-sided, its back is culled (the
    background). With point-light specular and a directional light, the light passes see the
    flipped normal too."""
    tex = Texture(np.array([[[200, 120, 60, 255], [60, 200, 120, 255]]], np.uint8), mag_filter="nearest",
                  min_filter="nearest", mipmaps=False) if textured else None

    def material(double_sided):
        return Material(albedo=(0.7, 0.6, 0.5), specular=(0.3, 0.3, 0.3), power=24, base_color_texture=tex,
                        double_sided=double_sided)

    r = create_renderer(renderer, gpu, msaa=msaa)
    back = r.render(_underside_scene(material(True), flipped=False), SIZE, ("hdr",))["hdr"]
    front = r.render(_underside_scene(material(False), flipped=True), SIZE, ("hdr",))["hdr"]
    culled = r.render(_underside_scene(material(False), flipped=False), SIZE, ("hdr",))["hdr"]
    assert np.array_equal(culled, np.broadcast_to(culled[0, 0], culled.shape))  # single-sided: background only
    covered = np.abs(front - culled).max(axis=-1) > 1e-4
    assert 0.3 < covered.mean() < 0.9
    assert np.array_equal(covered, np.abs(back - culled).max(axis=-1) > 1e-4)
    assert back[covered].max() > 0.05  # lit, not just ambient
    if textured:  # the turned-over square's texture coordinates run the other way along Z: compare means
        err = np.abs(back[covered].mean(0) - front[covered].mean(0)).max()
    else:  # the two squares' positions differ by the rotation's rounding
        err = np.abs(back - front).max()
    print(f"{renderer} msaa {msaa} textured {textured}: back vs front face {err:.2e} (max {front.max():.3f})")
    assert err <= 2e-3 * max(1.0, float(front.max()))


@pytest.mark.parametrize("renderer", ["lightprepass", "forward", "deferred"])
def test_double_sided_back_face_reverses_the_mapped_normal(gpu, renderer):
    """A double-sided plane with a tilted tangent-space normal map, seen from behind, is shaded with
    the reverse of the mapped normal (glTF: the back face's normal is the front's, reversed) — not
    the map applied to the reversed geometric normal, which would mirror the tilt. N·L of a light
    from below and the side follows −n_mapped."""
    img, n_ts = _tilted_normal_map(0.5)
    mat = Material(albedo=(1.0, 1.0, 1.0), specular=(0, 0, 0), power=1.0, double_sided=True,
                   normal_texture=Texture(img, mag_filter="nearest", min_filter="nearest", mipmaps=False))
    below = Camera(position=(0, -4, 0), target=(0, 0, 0), up=(0, 0, -1), fov_deg=30)
    n_front = n_ts / np.linalg.norm(n_ts)
    n_front = np.array([n_front[0], n_front[2], -n_front[1]])  # tangent X, normal Y, bitangent −Z
    n_back = -n_front
    got = {}
    for sign in (1.0, -1.0):  # light from below, from −X or from +X: the tilt decides which is brighter
        ldir = np.array([sign, 1.0, 0.0]) / np.sqrt(2)  # travel direction: up, towards ±X
        s = Scene(ambient=(0, 0, 0), ev100=0.0)
        s.camera = below
        s.add(plane((2, 2)), mat)
        s.lights.add_directional(ldir, (1, 1, 1), 1.0)
        res = create_renderer(renderer, gpu).render(s, SIZE, ("hdr",))
        got[sign] = res["hdr"][SIZE[1] // 2 - 10: SIZE[1] // 2 + 10, SIZE[0] // 2 - 10: SIZE[0] // 2 + 10, 0]
        expected = max(float(n_back @ -ldir), 0.0) / np.pi
        mirrored = max(float(np.array([n_front[0], -n_front[1], n_front[2]]) @ -ldir), 0.0) / np.pi
        assert abs(expected - mirrored) > 0.05  # the two readings differ here
        assert np.abs(got[sign] - expected).max() < 2e-3, (renderer, sign, got[sign].mean(), expected, mirrored)


def test_a_renderer_keeps_the_textures_of_live_scenes_only(gpu):
    """A renderer drawing scene after scene (a dataset) frees each dropped scene's GPU textures and
    texture sets with its Texture objects, and a new Texture that takes a freed one's id shows its
    own image (before: every Texture ever drawn stayed alive in the renderer's cache)."""
    import gc

    r = create_renderer("lightprepass", gpu)
    for i in range(12):
        colour = np.array([40 + 16 * i, 255 - 16 * i, (97 * i) % 256, 255], np.uint8)
        tex = Texture(np.broadcast_to(colour, (2, 2, 4)).copy(), mipmaps=False)
        scene = facing_plane_scene(Material(albedo=(1, 1, 1), base_color_texture=tex))
        hdr = r.render(scene, SIZE, ("hdr",))["hdr"]
        centre = hdr[SIZE[1] // 2, SIZE[0] // 2]
        np.testing.assert_allclose(centre, srgb_to_linear(colour[:3] / 255.0), atol=2e-3)
        del tex, scene, hdr
        gc.collect()
    # the last frame's material is still the renderer's (its texture sets): at most that texture
    # and the white one remain
    assert len({tid for tid, *_ in r.data.textures._textures}) <= 2
    assert len(r.data.textures._texset_groups) <= 2


@pytest.mark.parametrize("mipmap_filter", ["nearest", "linear"])
def test_the_mipmap_filter_is_the_textures(gpu, mipmap_filter):
    """Texture.mipmap_filter (glTF's *_MIPMAP_NEAREST / *_MIPMAP_LINEAR): a 1-texel checker seen at
    1.25 texels a pixel (LOD ≈ 0.3) with nearest texel filters keeps full contrast between the
    levels with "nearest" (level 0 only), and mixes in the grey level 1 with "linear" (before:
    every mip filter was linear)."""
    n = 112
    checker = ((np.add.outer(np.arange(n), np.arange(n)) % 2) * 255).astype(np.uint8)
    img = np.repeat(checker[..., None], 4, 2)
    img[..., 3] = 255
    tex = Texture(img, mag_filter="nearest", min_filter="nearest", mipmap_filter=mipmap_filter)
    scene = facing_plane_scene(Material(albedo=(1, 1, 1), specular=(0, 0, 0), base_color_texture=tex))
    c = create_renderer("forward", gpu).render(scene, SIZE, ("hdr",))["hdr"][30:66, 30:66, 0]
    if mipmap_filter == "nearest":
        assert c.min() < 1e-3 and c.max() > 0.999
    else:
        assert c.min() > 0.03 and c.max() < 0.9


def test_gltf_mipmap_filters_reach_the_texture():
    from prepass import Scene
    from prepass.assets.gltf_scene import add_gltf
    from tests.unit.test_gltf import _load, _png_bytes, _triangle
    import base64

    # NEAREST_MIPMAP_NEAREST, LINEAR_MIPMAP_NEAREST, NEAREST_MIPMAP_LINEAR, LINEAR_MIPMAP_LINEAR
    for min_filter, want in ((9984, "nearest"), (9985, "nearest"), (9986, "linear"), (9987, "linear")):
        b = _triangle(material=0)
        uv = b.accessor(np.array([[0, 0], [1, 0], [0, 1]], np.float32), 5126, "VEC2")
        b.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = uv
        b.doc["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(_png_bytes()).decode()}]
        b.doc["samplers"] = [{"minFilter": min_filter}]
        b.doc["textures"] = [{"source": 0, "sampler": 0}]
        b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
        scene = Scene()
        add_gltf(scene, _load(b.finish()))
        tex = scene.texture_sets[1].base_color_texture.texture
        assert tex.mipmaps and tex.mipmap_filter == want, (min_filter, tex.mipmap_filter)


def test_srgb_textures_keep_their_brightness_as_they_shrink(gpu):
    """An sRGB texture's mip levels are averaged in linear light: a 1-texel black-and-white checker
    seen at ~2.5 texels a pixel (levels 1–2) renders at its mean, 0.5 — as the GPU filters level 0
    (found in review: levels averaged in stored bytes, sRGB 128 = 0.216, made shrinking textures and
    particle sprites 57 % too dark). A linear texture's levels average as stored."""
    from prepass.assets.textures import mip_chain

    n = 224
    checker = ((np.add.outer(np.arange(n), np.arange(n)) % 2) * 255).astype(np.uint8)
    img = np.repeat(checker[..., None], 4, 2)
    img[..., 3] = 255
    levels = mip_chain(img, srgb=True)
    assert len(levels) == 8 and levels[1].shape == (112, 112, 4) and (levels[1][..., :3] == 188).all()  # sRGB(0.5)
    assert (mip_chain(img)[1][..., :3] == 128).all() and (levels[1][..., 3] == 255).all()
    tex = Texture(img, mipmap_filter="linear")
    scene = facing_plane_scene(Material(albedo=(1, 1, 1), specular=(0, 0, 0), base_color_texture=tex))
    c = create_renderer("forward", gpu).render(scene, SIZE, ("hdr",))["hdr"][30:66, 30:66]
    assert abs(c.mean() - 0.5) < 0.01 and c.std() < 0.02


def test_mip_levels_keep_straight_alpha_colours():
    """A texel's colour survives its alpha in every mip level, linear and sRGB (found in review:
    Pillow's RGBA resize premultiplied, so alpha 1/255 turned (200, 100, 50) into (255, 0, 0) and
    alpha 0 into black, and a normal map with data in alpha drifted)."""
    from prepass.assets.textures import mip_chain

    for alpha in (0, 1, 128, 255):
        img = np.zeros((8, 8, 4), np.uint8)
        img[..., :3], img[..., 3] = (200, 100, 50), alpha
        for srgb in (False, True):
            for level in mip_chain(img, srgb)[1:]:
                assert (level[..., :3] == (200, 100, 50)).all() and (level[..., 3] == alpha).all(), (alpha, srgb)


def test_editing_a_material_after_adding_it_changes_nothing_drawn(gpu):
    """The scene keeps a snapshot of a material's draw state (found in review: it kept the caller's
    object, so swapping its texture after scene.add turned the object blue, a later material with
    the original texture found the edited set and drew blue too, and an invalid edit failed deep in
    the renderer with a KeyError)."""
    red = Texture(np.array([[[255, 0, 0, 255]]], np.uint8), mipmaps=False)
    blue = Texture(np.array([[[0, 0, 255, 255]]], np.uint8), mipmaps=False)
    m = Material(albedo=(1, 1, 1), specular=(0, 0, 0), base_color_texture=red)
    scene = facing_plane_scene(m)
    r = create_renderer("lightprepass", gpu)
    before = r.render(scene, (16, 16), ("hdr",))["hdr"]
    m.base_color_texture = TextureRef(blue)
    m.alpha_mode, m.normal_map_kind = "blend", "bump"
    assert np.array_equal(r.render(scene, (16, 16), ("hdr",))["hdr"], before)
    other = facing_plane_scene(Material(albedo=(1, 1, 1), specular=(0, 0, 0), base_color_texture=red))
    scene.add(plane((2, 2)), Material(albedo=(1, 1, 1), specular=(0, 0, 0), base_color_texture=red),
              position=(0, 0.01, 0))
    assert len(scene.texture_sets) == 2, "the same texture finds the same set"
    got = r.render(scene, (16, 16), ("hdr",))["hdr"][8, 8, :3]
    assert got[0] > 10 * got[2], got  # red, not blue
    assert np.array_equal(r.render(other, (16, 16), ("hdr",))["hdr"], before)


@pytest.mark.parametrize("shape", [(5, 5), (7, 4), (3, 9), (1, 5), (13, 1)])
def test_odd_sized_mip_levels_keep_the_mean(shape):
    """A level of an odd side averages exact fractional boxes: every level's mean is level 0's (to
    8-bit rounding), and a level equals a numpy area average (found in review: Pillow's BOX resize
    gave whole texels full weight, and a 5×5 texture's levels lost 5.5 % of its mean)."""
    from prepass.assets.textures import mip_chain

    img = np.random.default_rng(3).integers(0, 256, shape + (4,), dtype=np.uint8)
    levels = mip_chain(img)
    mean = img.astype(np.float64).mean((0, 1))
    for lv in levels[1:]:
        assert np.abs(lv.astype(np.float64).mean((0, 1)) - mean).max() < 0.75  # of 255
    # numpy oracle for level 1: integrate the piecewise-constant image over each output box
    h, w = shape
    nh, nw = max(1, h // 2), max(1, w // 2)
    hi = np.kron(img.astype(np.float64), np.ones((nh, nw, 1)))  # (h·nh, w·nw): boxes align on this grid
    want = hi.reshape(nh, h, nw, w, 4).mean((1, 3))
    assert np.abs(levels[1].astype(np.float64) - want).max() <= 0.5 + 1e-9


def test_a_material_edited_before_it_is_added_is_checked_when_added():
    """scene.add checks the Material as it is then (found in review: a field edited after the
    constructor skipped its checks — normal_map_kind "bump" failed inside the renderer with a
    KeyError, an emissive past float32 drew inf and NaN)."""
    from prepass.errors import ParameterError

    for field, value in (("normal_map_kind", "bump"), ("emissive", (1e39, 0, 0)), ("alpha_mode", "blended"),
                         ("power", 0.0)):
        m = Material()
        setattr(m, field, value)
        with pytest.raises(ParameterError, match=field.split("_")[0]):
            Scene().add(plane((1, 1)), m)


def test_a_derivative_texture_from_encode_derivatives_shades_as_its_tangent_map(gpu):
    """normalmaps.tangent_to_derivative + encode_derivatives make the texture a derivative material
    reads: a tilted tangent-space map and its derivative texture light the plane alike (found in
    review: the docs said tangent_to_derivative 'converts' a map, but it returns raw slopes, which
    as a texture clamp to [0, 1] — decoded as slopes of −4)."""
    from prepass.assets.normalmaps import encode_derivatives, encode_normals, tangent_to_derivative

    n = np.full((2, 2, 3), [0.6, 0.0, 0.8])
    tangent = np.concatenate([encode_normals(n), np.full((2, 2, 1), 255, np.uint8)], -1)
    deriv = encode_derivatives(tangent_to_derivative(tangent))
    assert deriv.dtype == np.uint8 and deriv.shape == (2, 2, 4)
    out = []
    for img, kind in ((tangent, "tangent"), (deriv, "derivative")):
        m = Material(albedo=(1, 1, 1), specular=(0, 0, 0), normal_map_kind=kind,
                     normal_texture=TextureRef(Texture(img, mipmaps=False)))
        scene = facing_plane_scene(m, ambient=(0, 0, 0))
        scene.lights.add_directional((-1.0, -1.0, 0.0), intensity=3.0)
        out.append(create_renderer("forward", gpu).render(scene, (16, 16), ("hdr",))["hdr"][8, 8])
    assert out[0].max() > 0.1 and np.allclose(out[0], out[1], rtol=0.02), out


@pytest.mark.parametrize("tangent", [(0, 0, 0, 1), (1e-30, 0, 0, 1)])
def test_a_normal_map_on_a_mesh_without_tangents_keeps_the_geometric_normal(gpu, tangent):
    """A zero (or vanishing) tangent makes no frame for a normal map: the plane shades flat, N·L =
    cos 45° under a 45° light, however the camera is rolled (found in review: a view-space X axis
    stood in for the tangent, so the shading turned with the camera — 0.99, 0.57, 0.14)."""
    from prepass.scene import Mesh

    img = np.full((2, 2, 4), 255, np.uint8)
    img[..., :3] = np.round((np.array([0.6, 0.0, 0.8]) * 0.5 + 0.5) * 255)
    p = plane((2, 2))
    mesh = Mesh(p.positions, p.normals, p.uvs, np.tile(np.float32(tangent), (len(p.positions), 1)), p.indices)
    got = []
    for up in ((0, 0, -1), (1, 0, 0), (0, 0, 1)):
        scene = Scene(ambient=(0, 0, 0), ev100=0.0)
        scene.camera = Camera(position=(0, 4, 0), target=(0, 0, 0), up=up, fov_deg=30)
        scene.add(mesh, Material(albedo=(1, 1, 1), specular=(0, 0, 0), power=1.0,
                                 normal_texture=Texture(img, mipmaps=False)))
        scene.lights.add_directional(-np.array([1.0, 1.0, 0.0]) / 2 ** 0.5, intensity=1.0)
        got.append(create_renderer("forward", gpu).render(scene, (16, 16), ("hdr",))["hdr"][8, 8, 0] * np.pi)
    assert np.allclose(got, 2 ** -0.5, atol=2e-3), got


def test_a_texture_assigned_again_is_checked_and_uploaded_again(gpu):
    """A Texture's fields may be assigned after it is made: checked as the constructor checks them,
    and drawn anew by a renderer that had uploaded it (found in review: a bad wrap mode reached wgpu
    as a KeyError, an RGB image the mip chain as an IndexError, and a renderer kept showing the old
    image while a fresh one showed the new)."""
    from prepass.errors import ParameterError

    red = np.array([[[255, 0, 0, 255]]], np.uint8)
    tex = Texture(red, mipmaps=False)
    scene = facing_plane_scene(Material(albedo=(1, 1, 1), specular=(0, 0, 0), base_color_texture=tex))
    r = create_renderer("lightprepass", gpu)
    assert r.render(scene, (16, 16), ("hdr",))["hdr"][8, 8, 0] > 0.5
    for field, bad in (("wrap_u", "clamp"), ("min_filter", "cubic"), ("image", np.zeros((4, 4, 5), np.uint8)),
                       ("mipmaps", "yes"), ("colour", 1), ("image", [[1, 2], [3]]), ("mipmaps", np.array([1, 0])),
                       ("wrap_u", np.array(["repeat", "x"]))):  # (the last three: numpy's own errors, named too)
        with pytest.raises(ParameterError, match="texture"):
            setattr(tex, field, bad)
    assert tex.wrap_u == "repeat" and tex.image.shape == (1, 1, 4), "a refused assignment changes nothing"
    tex.image = np.array([[[0, 0, 255]]], np.uint8)  # RGB, widened as the constructor does
    for _ in range(3):
        tex.mag_filter = "nearest"
        r.render(scene, (16, 16))
    # one texture set in the scene, one bind group in the renderer: an old version's go with it (a
    # first version kept every one — 30 MiB a 2048² texture — and a later object split its set)
    scene.add(plane((2, 2)), Material(albedo=(1, 1, 1), specular=(0, 0, 0), base_color_texture=tex))
    assert len(scene.texture_sets) == 2 and list(scene.texset_ids) == [1, 1]
    blue = r.render(scene, (16, 16), ("hdr",))["hdr"][8, 8]
    assert len(r.data.textures._texset_groups) == 1
    assert blue[2] > 0.5 and blue[0] < 0.05, blue
    assert np.array_equal(blue, create_renderer("lightprepass", gpu).render(scene, (16, 16), ("hdr",))["hdr"][8, 8])


@pytest.mark.parametrize("s", [1e-6, 2e-7])
def test_a_plane_scaled_small_in_its_own_plane_keeps_its_normal(gpu, s):
    """plane((1, 1)) at scale (s, 1, s) is plane((s, s)): the normal matrix's column for its normal
    is s², which safe_normalize took for a zero vector, and the floor was lit as if it faced the
    camera (0.327 instead of 0.573 at s = 10⁻⁶, found in review). lib/instance.wgsl normal_matrix."""
    mat = Material(albedo=(0.6, 0.6, 0.6), specular=(0.0, 0.0, 0.0))
    want = 0.6 / np.pi * 3.0
    for name in ("lightprepass", "forward", "deferred"):
        scene = Scene(ambient=(0.0, 0.0, 0.0), ev100=0.0)
        scene.camera = Camera(position=(0, 4 * s, 2 * s), target=(0, 0, 0), fov_deg=40, near=1e-9)
        scene.add(plane((1, 1)), mat, scale=(s, 1.0, s))
        scene.lights.add_directional((0, -1, 0), (1, 1, 1), 3.0)
        hdr = create_renderer(name, gpu).render(scene, SIZE, ("hdr",))["hdr"]
        centre = hdr[SIZE[1] // 2 - 4: SIZE[1] // 2 + 4, SIZE[0] // 2 - 4: SIZE[0] // 2 + 4, 0]
        assert np.abs(centre - want).max() < 0.01 * want, (name, centre.mean(), want)
