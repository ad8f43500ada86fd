"""Mirrored objects (a model matrix of negative determinant: an odd number of negative scales).

A mirror reverses the winding of an object's triangles on the screen, and cross(normal, tangent)
against its bitangent. The oracle: the same surface built the other way — the mesh mirrored in its
vertex data (x → −x, the triangles' winding reversed, tangent handedness w → −w, as an exporter
writes a mirrored copy) under the plain transform — must render the same in every renderer, for a
matte, a normal-mapped (the bitangent's sign shows), a double-sided (front_facing) and a blended
material, and under MSAA."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.geometry import uv_sphere
from prepass.renderers import create_renderer
from prepass.renderers.scene_data import mirrored_objects
from prepass.scene import Camera, Material, Scene
from prepass.scene.materials import Texture
from prepass.scene.mesh import Mesh

SIZE = (96, 72)
MIRROR = np.array([-1.0, 1.0, 1.0], np.float32)


def _normal_map() -> Texture:
    """Tangent-space normals tilted along u and along v (the bitangent), varying over the texture."""
    u, v = np.meshgrid(np.linspace(-0.5, 0.5, 8), np.linspace(-0.4, 0.4, 8))
    n = np.stack([u, v, np.ones_like(u)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    img = np.full((8, 8, 4), 255, np.uint8)
    img[..., :3] = np.round((n * 0.5 + 0.5) * 255).astype(np.uint8)
    return Texture(img, mag_filter="nearest", min_filter="nearest", mipmaps=False)


def _material(kind: str) -> Material:
    if kind == "normal-mapped":
        return Material(albedo=(0.8, 0.8, 0.8), specular=(0.3, 0.3, 0.3), power=24.0, normal_texture=_normal_map())
    if kind == "double-sided":
        return Material(albedo=(0.8, 0.3, 0.2), double_sided=True)
    if kind == "blended":
        return Material(albedo=(0.2, 0.5, 0.9), alpha_mode="blend", opacity=0.6)
    return Material(albedo=(0.8, 0.3, 0.2), specular=(0.4, 0.4, 0.4), power=32.0)


def _mirrored_mesh(m: Mesh) -> Mesh:
    """The mesh mirrored in x in its vertex data: what a mirroring transform makes of it."""
    tangents = m.tangents * np.r_[MIRROR, np.float32(-1.0)]
    return Mesh(m.positions * MIRROR, m.normals * MIRROR, m.uvs.copy(), tangents.astype(np.float32),
                m.indices.reshape(-1, 3)[:, ::-1].reshape(-1).copy(), name="mirrored")


def _scene(mesh, material, scale) -> Scene:
    s = Scene(ambient=(0.05, 0.05, 0.05), background=(0.0, 0.0, 0.0))
    s.camera = Camera(position=(0.5, 0.8, 3.0), target=(0, 0, 0), fov_deg=40)
    # a half sphere (the far side open), so a culled wrong side would show the inside
    s.add(mesh, material, rotation_deg=(10, 35, 0), scale=scale)
    s.lights.add_directional((-0.4, -0.5, -1.0), (1, 1, 1), 2.0)
    s.lights.add_points((1.2, 0.6, 1.2), (1.0, 0.8, 0.6), 4.0, range=6.0)
    return s


def _half_sphere() -> Mesh:
    m = uv_sphere(0.8, (32, 16))
    tri = m.indices.reshape(-1, 3)
    keep = m.positions[tri].mean(axis=1)[:, 0] > -0.2  # drop the −x side: open towards −x
    return Mesh(m.positions, m.normals, m.uvs, m.tangents, tri[keep].reshape(-1).copy(), name="half-sphere")


def test_mirrored_objects_from_the_model_matrix():
    world = np.tile(np.eye(4), (4, 1, 1))
    world[1, 0, 0] = -2.0  # one negative scale: a mirror
    world[2, 0, 0] = world[2, 1, 1] = -1.0  # two: a rotation by 180°
    world[3, :3, :3] = np.diag([1.0, 1.0, -0.5]) @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    assert mirrored_objects(world).tolist() == [0, 1, 0, 1]
    assert mirrored_objects(np.zeros((0, 4, 4))).tolist() == []


@pytest.mark.parametrize("kind", ["matte", "normal-mapped", "double-sided", "blended"])
@pytest.mark.parametrize("name, msaa", [("lightprepass", 1), ("forward", 1), ("deferred", 1), ("lightprepass", 4),
                                        ("forward", 4)])
def test_a_mirroring_transform_renders_as_the_mirrored_mesh(gpu, name, msaa, kind):
    mesh = _half_sphere()
    images = []
    for m, scale in ((mesh, tuple(MIRROR)), (_mirrored_mesh(mesh), (1.0, 1.0, 1.0))):
        r = create_renderer(name, gpu=gpu, msaa=msaa)
        target = "transparent.hdr" if kind == "blended" else r.SOURCES["hdr"]  # (blended: over the opaque image)
        _, raw = r.run_frame(_scene(m, _material(kind), scale), SIZE, (target,))
        images.append(raw[target][..., :3].astype(np.float64))
    a, b = images
    lit = b.max(axis=-1) > 1e-3
    assert lit.sum() > 0.15 * lit.size  # the object fills a good part of the frame
    # the same surface: only rounding differs (the normal matrix and the transform's order)
    assert np.abs(a - b).max() <= 2e-3 * b.max(), np.abs(a - b).max() / b.max()


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_a_mirroring_skin_palette_renders_as_the_mirrored_mesh(gpu, name):
    """A skin whose palette mirrors (an armature with a negative scale) reverses the winding as a
    mirroring model matrix does (before: its front faces were culled — the inside showed)."""
    from prepass.scene.skin import Skin

    mesh = _half_sphere()
    v = mesh.vertex_count
    weights = np.zeros((v, 4))
    weights[:, 0] = 1.0
    skinned = Mesh(mesh.positions, mesh.normals, mesh.uvs, mesh.tangents, mesh.indices, name="skinned",
                   skin=Skin(np.zeros((v, 4), np.int64), weights, 1))
    skinned.set_pose([np.diag([-1.0, 1.0, 1.0, 1.0])])
    assert skinned.skin.mirrored
    images = []
    for m in (skinned, _mirrored_mesh(mesh)):
        r = create_renderer(name, gpu=gpu)
        target = r.SOURCES["hdr"]
        _, raw = r.run_frame(_scene(m, _material("normal-mapped"), (1.0, 1.0, 1.0)), SIZE, (target,))
        images.append(raw[target][..., :3].astype(np.float64))
    a, b = images
    assert np.abs(a - b).max() <= 2e-3 * b.max(), np.abs(a - b).max() / b.max()
    skinned.set_pose([np.eye(4)])
    assert not skinned.skin.mirrored
