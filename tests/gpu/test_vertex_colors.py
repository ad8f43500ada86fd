"""Vertex colours (Mesh.colors, glTF COLOR_0): they multiply the material's base colour and opacity
in every pass that shades or alpha-tests (materials/standard.wgsl, passes/shadow_depth.wgsl,
postfx/motion_blur.wgsl).

Oracles: a uniformly coloured mesh equals the uncoloured one with its colour folded into the
material (every renderer); a colour gradient on a plane facing the camera equals the analytic
linear interpolation; vertex alpha cuts a masked material's holes in the image and in its shadow
exactly as a texture's alpha would; meshes without colours stay bit-identical (checked against the
commit before them when they were added).
"""

from __future__ import annotations

import numpy as np
import pytest

from prepass.errors import PrepassError
from prepass.geometry import plane, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Mesh, Scene

RENDERERS = ("lightprepass", "deferred", "forward")
SIZE = (96, 72)


def coloured(mesh: Mesh, colors) -> Mesh:
    return Mesh(mesh.positions, mesh.normals, mesh.uvs, mesh.tangents, mesh.indices, name="coloured",
                colors=np.broadcast_to(np.asarray(colors, np.float32), (mesh.vertex_count, len(colors))))


def lit_scene(objects) -> Scene:
    s = Scene(ambient=(0.1, 0.1, 0.1), ev100=0.0)
    s.camera = Camera(position=(0.0, 1.0, 4.0), target=(0.0, 0.0, 0.0), fov_deg=45)
    s.add(plane((6, 6)), Material(albedo=(0.6, 0.6, 0.6)), position=(0.0, -0.7, 0.0))
    for mesh, mat, pos in objects:
        s.add(mesh, mat, position=pos)
    s.lights.add_directional((0.3, -1.0, -0.4), (1.0, 1.0, 1.0), 2.5, shadows=True)
    s.lights.add_points([(0.5, 1.0, 1.5)], [(1.0, 0.9, 0.8)], 4.0, 6.0)
    return s


@pytest.mark.parametrize("renderer", RENDERERS)
def test_a_uniform_colour_is_the_material_times_it(gpu, renderer):
    """Blinn and PBR spheres with a uniform vertex colour c draw what the same spheres draw with
    base colour × c: within 1/255 (the colour is interpolated, then multiplied). The Light Pre-Pass
    draws them again instead of resolving them in screen space (the resolve has no vertex colours)."""
    sphere = uv_sphere(0.6, (24, 16))
    c = (0.9, 0.4, 0.2)
    blinn, pbr = (0.8, 0.8, 0.7), (0.7, 0.9, 0.8)
    got = create_renderer(renderer, gpu).render(lit_scene([
        (coloured(sphere, c), Material(albedo=blinn, specular=(0.4, 0.4, 0.4), power=30.0), (-0.8, 0.0, 0.0)),
        (coloured(sphere, c), Material(albedo=pbr, model="pbr", metallic=0.2, roughness=0.4), (0.8, 0.0, 0.0))]),
        SIZE, ("color", "hdr"))
    want = create_renderer(renderer, gpu).render(lit_scene([
        (sphere, Material(albedo=tuple(np.multiply(blinn, c)), specular=(0.4, 0.4, 0.4), power=30.0), (-0.8, 0.0, 0.0)),
        (sphere, Material(albedo=tuple(np.multiply(pbr, c)), model="pbr", metallic=0.2, roughness=0.4),
         (0.8, 0.0, 0.0))]), SIZE, ("color", "hdr"))
    assert np.abs(got["color"].astype(int) - want["color"]).max() <= 1
    assert np.abs(got["hdr"] - want["hdr"]).max() <= 2e-3 * max(float(want["hdr"].max()), 1.0)
    if renderer == "lightprepass":
        assert got.stats["material_resolved"] == 1  # the floor only: the coloured spheres are drawn
        assert want.stats["material_resolved"] == 3


def test_a_gradient_is_interpolated_across_the_surface(gpu):
    """A plane facing the camera, red at x = −1 and green at x = +1, lit only by a white ambient
    light: every pixel's radiance is ambient × the colour interpolated linearly in x (perspective
    interpolation is linear on a plane parallel to the image)."""
    m = plane((2.0, 2.0))
    x = m.positions[:, 0]
    u = (x + 1.0) / 2.0
    cols = np.stack([1.0 - u, u, np.zeros_like(u), np.ones_like(u)], 1)
    s = Scene(ambient=(1.0, 1.0, 1.0), ev100=0.0, background=(0.0, 0.0, 1.0))
    s.camera = Camera(position=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), fov_deg=40)
    s.add(Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, colors=cols),
          Material(albedo=(1.0, 1.0, 1.0), specular=(0.0, 0.0, 0.0), power=1.0), rotation_deg=(90, 0, 0))
    size = (120, 90)
    hdr = create_renderer("forward", gpu).render(s, size, ("hdr",))["hdr"]
    # the pixel centres' x on the plane (z = 0): ndc · tan(fov/2) · distance · aspect
    ndc = (np.arange(size[0]) + 0.5) / size[0] * 2.0 - 1.0
    wx = ndc * np.tan(np.radians(20.0)) * 3.0 * size[0] / size[1]
    inside = np.abs(wx) < 0.95
    want_r = (1.0 - (wx + 1.0) / 2.0)[inside]
    rows = hdr[30:60][:, inside]
    assert np.abs(rows[..., 0] - want_r).max() < 2e-3
    assert np.abs(rows[..., 0] + rows[..., 1] - 1.0).max() < 2e-3 and np.abs(rows[..., 2]).max() < 1e-3


@pytest.mark.parametrize("renderer", RENDERERS)
def test_vertex_alpha_cuts_a_masked_material_and_its_shadow(gpu, renderer):
    """A masked quad whose vertex alpha is 0 on its left half (cutoff 0.5): the left half is a hole
    in the image and in its shadow — the same image as the quad cut by a texture with that alpha."""
    from prepass.scene.materials import Texture

    q = plane((1.6, 1.6))
    left = q.positions[:, 0] < 0
    cols = np.ones((q.vertex_count, 4), np.float32)
    cols[left, 3] = 0.0
    quad = Mesh(q.positions, q.normals, q.uvs, q.tangents, q.indices, colors=cols)
    tex = np.full((2, 2, 4), 255, np.uint8)
    tex[:, 0, 3] = 0  # the left texel column transparent
    masked = dict(alpha_mode="mask", alpha_cutoff=0.5, double_sided=True)
    got = create_renderer(renderer, gpu).render(lit_scene([(quad, Material(albedo=(0.9, 0.5, 0.1), **masked),
                                                            (0.0, 0.3, 0.0))]), SIZE)["color"]
    plain = create_renderer(renderer, gpu).render(lit_scene([(q, Material(albedo=(0.9, 0.5, 0.1), **masked),
                                                              (0.0, 0.3, 0.0))]), SIZE)["color"]
    cut = create_renderer(renderer, gpu).render(lit_scene([(q, Material(
        albedo=(0.9, 0.5, 0.1), base_color_texture=Texture(tex, mag_filter="nearest", min_filter="nearest",
                                                          mipmaps=False), **masked), (0.0, 0.3, 0.0))]),
        SIZE)["color"]
    assert np.abs(got.astype(int) - plain).max() > 50  # the hole (and its shadow) changed the picture
    diff = np.abs(got.astype(int) - cut).max(-1)
    assert (diff > 2).mean() < 0.01  # the same cut, up to the pixels on the dividing line


def test_gltf_color_0_reaches_the_mesh(gpu):
    """A glTF triangle with COLOR_0 (normalised unsigned bytes, RGB): the Mesh gets linear RGBA
    colours, and the frame equals the same triangle built in Python."""
    from prepass.assets.gltf_scene import add_gltf
    from tests.unit.test_gltf import _load, _triangle

    b = _triangle()
    col = b.accessor(np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8), 5121, "VEC3", normalized=True,
                     vertex=True)
    b.doc["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] = col
    b.doc["meshes"][0]["primitives"][0]["material"] = 0
    b.doc["materials"] = [{"pbrMetallicRoughness": {"metallicFactor": 0.0}, "doubleSided": True}]
    asset = _load(b.finish())
    mesh = asset.meshes[0][0].mesh
    np.testing.assert_allclose(mesh.colors, [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]])

    def frame(build):
        s = Scene(ambient=(1.0, 1.0, 1.0), ev100=0.0)
        s.camera = Camera(position=(0.4, 0.4, 2.0), target=(0.4, 0.4, 0.0), fov_deg=50)
        build(s)
        return create_renderer("lightprepass", gpu).render(s, SIZE)["color"]

    from prepass.assets.gltf_scene import convert_material

    got = frame(lambda s: add_gltf(s, asset))
    want = frame(lambda s: s.add(Mesh(mesh.positions, mesh.normals, mesh.uvs, mesh.tangents, mesh.indices,
                                      colors=mesh.colors), convert_material(asset.materials[0], [])))
    assert np.array_equal(got, want)
    assert (got[..., 0] > got[..., 1] + 30).any() and (got[..., 1] > got[..., 0] + 30).any()


def test_colour_errors_name_the_mesh():
    m = uv_sphere(1.0, (8, 6))
    for bad, match in ((np.ones((m.vertex_count, 2)), r"colors must be \(V, 3\) or \(V, 4\)"),
                       (np.full((m.vertex_count, 4), 1.5), r"colors must be finite, in \[0, 1\]"),
                       (np.ones((3, 4)), "colors has 3 rows, positions has 61")):
        with pytest.raises(PrepassError, match=match):
            Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, colors=bad)
    rgb = Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, colors=np.full((m.vertex_count, 3), 0.5))
    assert rgb.colors.shape == (m.vertex_count, 4) and (rgb.colors[:, 3] == 1).all()


def test_review_fixes_for_vertex_colours(gpu):
    """Review: a vertex alpha equal to the cutoff is kept, as glTF asks (also below 0.5, where the
    former colour − 1 encoding lost the equality); colours set after construction are checked and
    padded at upload; colours that arrive with set_vertices reach the Light Pre-Pass too (it stops
    resolving that mesh in screen space); an unnamed glTF mesh is not named after an attribute."""
    q = plane((1.6, 1.6))
    for v in [1 / 255, 0.15, 0.2, *np.linspace(0.02, 0.98, 13)]:
        quad = Mesh(q.positions, q.normals, q.uvs, q.tangents, q.indices,
                    colors=np.tile([1.0, 1.0, 1.0, v], (q.vertex_count, 1)))
        mat = Material(albedo=(0.9, 0.5, 0.1), alpha_mode="mask", alpha_cutoff=v, double_sided=True)
        for name in ("forward", "lightprepass", "deferred"):
            img = create_renderer(name, gpu).render(lit_scene([(quad, mat, (0.0, 0.3, 0.0))]), SIZE)
            solid = create_renderer(name, gpu).render(lit_scene([(q, Material(albedo=(0.9, 0.5, 0.1), double_sided=True),
                                                                  (0.0, 0.3, 0.0))]), SIZE)
            assert np.abs(img["color"].astype(int) - solid["color"]).max() <= 1, (v, name)

    s = uv_sphere(0.6, (24, 16))
    late = Mesh(s.positions, s.normals, s.uvs, s.tangents, s.indices)
    late.colors = np.tile([0.9, 0.4, 0.2], (late.vertex_count, 1))  # RGB, set after construction
    scene = lit_scene([(late, Material(), (0.0, 0.0, 0.0))])
    got = create_renderer("lightprepass", gpu).render(scene, SIZE)["color"]
    want = create_renderer("lightprepass", gpu).render(lit_scene([(coloured(s, (0.9, 0.4, 0.2)), Material(),
                                                                   (0.0, 0.0, 0.0))]), SIZE)["color"]
    assert np.array_equal(got, want)
    kept = late.colors
    with pytest.raises(PrepassError, match=r"colors must be finite, in \[0, 1\]"):  # refused as assigned,
        late.colors = np.full((late.vertex_count, 4), np.nan)                      # the colours kept
    assert late.colors is kept
    # recoloured after a renderer drew it: that renderer draws the new colours (found in review: the
    # upload saw only a new pose, and kept the old ones)
    r = create_renderer("lightprepass", gpu)
    r.render(scene, SIZE)
    late.colors = np.tile([0.1, 0.3, 0.9], (late.vertex_count, 1))
    assert not late.colors.flags.writeable
    again = r.render(scene, SIZE)["color"]
    assert np.array_equal(again, create_renderer("lightprepass", gpu).render(scene, SIZE)["color"])
    assert np.abs(again.astype(int) - got).max() > 50

    plain = Mesh(s.positions, s.normals, s.uvs, s.tangents, s.indices)
    scene = lit_scene([(plain, Material(), (0.0, 0.0, 0.0))])
    r = create_renderer("lightprepass", gpu)
    r.render(scene, SIZE)
    plain.colors = np.tile([0.2, 0.9, 0.3, 1.0], (plain.vertex_count, 1))
    plain.set_vertices(positions=plain.positions)
    res = r.render(scene, SIZE)
    assert res.stats["material_resolved"] == 1  # the floor only
    assert np.array_equal(res["color"], create_renderer("lightprepass", gpu).render(scene, SIZE)["color"])

    from tests.unit.test_gltf import _load, _triangle

    b = _triangle()
    b.doc["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] = b.accessor(
        np.ones((3, 4), np.float32), 5126, "VEC4")
    assert _load(b.finish()).meshes[0][0].mesh.name != "COLOR_0"
