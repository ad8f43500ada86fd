"""glTF → Scene: turn a loaded :class:`~prepass.assets.gltf.GltfAsset` into scene objects.

``add_gltf(scene, asset, matrix)`` adds the asset's node hierarchy to the
scene's SceneTree (one node per glTF node, local matrices kept, roots under
``matrix``) and one object per primitive of every drawn node, attached to its
node — so animating a glTF node later moves its subtree;
converts materials (PBR metallic-roughness → ``Material(model="pbr")`` with its
textures, mapped onto Blinn-Phong as documented in scene/materials.py) and
returns the glTF cameras and KHR_lights_punctual lights in world space.
``scene_from_gltf(path)`` builds a whole renderable scene: the file's first
perspective camera and its lights, or — when it has none — a camera framing the
bounds and a default light rig. Of the camera, yfov and znear are used (clamped to
the renderer's ranges with a warning); the far plane is always at infinity
(reverse-Z), and the image's own aspect ratio is used, not ``aspectRatio``; an
orthographic camera is named in a warning and the model framed instead.

Skinned primitives keep their bind-pose vertices and a Skin (scene/skin.py):
posed here in the file's default pose, at any time of an animation by the
returned AnimationPlayer (assets/gltf_animation.py), which only sets their
joint palettes — the renderer skins them on the GPU (passes/skinning.py).
Primitives with morph targets become a Mesh of their node's own with a Morph
(scene/morph.py) at the node's weights (else the mesh's); the player animates
them through ``weights`` channels, and the renderer morphs them on the GPU.
alphaMode MASK becomes ``Material(alpha_mode="mask")`` (cutoff and base colour
alpha kept: cut-outs in every pass, shadows included), BLEND becomes
``alpha_mode="blend"`` (drawn over the opaque frame, back to front, casting no
shadow); ``doubleSided`` materials draw both faces (``Material.double_sided``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..scene import Camera, Material, Scene
from ..scene.camera import FOV_RANGE_DEG, NEAR_MIN
from ..scene.lights import MAX_RANGE, MAX_SPOT_OUTER_DEG
from ..scene.materials import Texture, TextureRef
from ..scene.mesh import Mesh
from ..scene.scene import node_frames

log = logging.getLogger("prepass.gltf")

#: neutral texels for fallback images, per material slot
_NEUTRAL = {"normal_texture": (128, 128, 255, 255)}


def _textures(asset):
    """One prepass Texture per glTF texture (shared by every material that uses it), made once per
    asset: every add_gltf of the asset shares them, so its copies share texture sets and draw
    instanced (found in review: 1,000 copies of a textured box made 1,000 GPU textures and draws).
    Entries are (texture, neutral): ``neutral`` is None, or for a missing image the asset's dict of
    neutral texels per slot that _ref fills."""
    cached = getattr(asset, "_prepass_textures", None)
    if cached is not None:
        return cached
    out = []
    neutral: dict = {}  # the asset's neutral texels per slot, shared like its textures
    for t in asset.textures:
        img = asset.images[t.image] if 0 <= t.image < len(asset.images) else None
        pixels = img.pixels if img is not None else np.full((1, 1, 4), 255, np.uint8)
        fallback = img is None or img.fallback
        out.append((Texture(pixels, wrap_u=t.wrap_s, wrap_v=t.wrap_t, mag_filter=t.mag_filter,
                            min_filter=t.min_filter, mipmaps=t.mipmap_filter is not None and not fallback,
                            mipmap_filter=t.mipmap_filter or "linear",
                            name=t.name or (img.name if img is not None else "texture")),
                    neutral if fallback else None))
    asset._prepass_textures = out
    return out


def _ref(textures, ref, slot):
    if ref is None:
        return None
    index, texcoord = ref
    if not (0 <= index < len(textures)):
        return None
    tex, neutral = textures[index]
    if neutral is not None:  # a missing image: a neutral texel for this slot instead of the loader's magenta,
        # one per asset and slot (a new one per copy split the copies' texture sets: no instancing)
        if slot not in neutral:
            neutral[slot] = Texture(np.array([[_NEUTRAL.get(slot, (255, 255, 255, 255))]], np.uint8),
                                    mipmaps=False, name=f"fallback-{slot}")
        tex = neutral[slot]
    # a set the loader does not load (2 and up, warned about) is drawn with set 0, not with set 1's
    # coordinates (another attribute)
    return TextureRef(tex, int(texcoord) if texcoord <= 1 else 0)


def _surface(m) -> dict:
    """What a glTF material says of its surface and coverage, lit or unlit: name, sides, alpha."""
    return dict(name=m.name or "material", double_sided=bool(m.double_sided),
                alpha_mode={"MASK": "mask", "BLEND": "blend"}.get(m.alpha_mode, "opaque"),
                alpha_cutoff=float(m.alpha_cutoff), opacity=float(np.clip(m.base_color_factor[3], 0, 1)))


def convert_material(m, textures) -> Material:
    if m.unlit:
        return _unlit_material(m, textures)
    emissive = np.clip(np.asarray(m.emissive_factor, np.float64) * m.emissive_strength, 0, None)
    return Material(
        albedo=tuple(np.clip(m.base_color_factor[:3], 0, 1)), model="pbr",
        metallic=float(np.clip(m.metallic_factor, 0, 1)), roughness=float(np.clip(m.roughness_factor, 0, 1)),
        emissive=tuple(emissive), normal_scale=float(m.normal_scale),
        occlusion_strength=float(np.clip(m.occlusion_strength, 0, 1)),
        base_color_texture=_ref(textures, m.base_color_texture, "base_color_texture"),
        metallic_roughness_texture=_ref(textures, m.metallic_roughness_texture, "metallic_roughness_texture"),
        normal_texture=_ref(textures, m.normal_texture, "normal_texture"),
        occlusion_texture=_ref(textures, m.occlusion_texture, "occlusion_texture"),
        emissive_texture=_ref(textures, m.emissive_texture, "emissive_texture"),
        **_surface(m),
    )


def _unlit_material(m, textures) -> Material:
    """KHR_materials_unlit: the base colour (factor × texture × COLOR_0) shown as it is, whatever
    the lights — as emission of that colour (relative to the exposure: 1 is exposed 1; the
    vertex colour multiplies it: ``emissive_vertex_color``) on a black surface without specular.
    The base texture stays for the alpha of masked and blended materials; the extension leaves the
    lit inputs (metallic-roughness, normal, occlusion, emissive) unused."""
    base = _ref(textures, m.base_color_texture, "base_color_texture")
    return Material(
        albedo=(0.0, 0.0, 0.0), specular=(0.0, 0.0, 0.0), emissive=tuple(np.clip(m.base_color_factor[:3], 0, 1)),
        base_color_texture=base, emissive_texture=base, emissive_vertex_color=True, **_surface(m),
    )


def add_gltf(scene: Scene, asset, matrix=None) -> dict:
    """Add the asset's default scene to ``scene``. Returns {"objects": indices, "cameras":
    [(GltfCamera, world matrix)], "lights": [(GltfLight, world matrix)], "camera_nodes" and
    "light_nodes": the SceneTree node of each (for Scene.bind_camera / add_gltf_lights), "nodes": the SceneTree
    node of each glTF node, "all_nodes": those and the node the skinned primitives hang on — every
    node the asset added (``scene.remove_nodes(added["all_nodes"])`` removes the asset) —,
    "player": an AnimationPlayer (assets/gltf_animation.py) that poses them — and the skinned
    primitives — at a time of one of the asset's animations}."""
    from .gltf_animation import AnimationPlayer

    try:
        base = np.eye(4) if matrix is None else np.asarray(matrix, np.float64)
    except (TypeError, ValueError, OverflowError):  # text, a ragged list
        raise ParameterError(f"add_gltf: matrix must be a finite 4×4 matrix of numbers, got {matrix!r}") from None
    if base.shape != (4, 4) or not np.isfinite(base).all():
        raise ParameterError(f"add_gltf: matrix must be a finite 4×4 matrix, got shape {base.shape}")
    world = asset.world_matrices()
    from .gltf import _fits_f32

    with np.errstate(all="ignore"):
        placed = base @ world if len(world) else world
    # (and the base itself: the node the skinned primitives hang on)
    fits = _fits_f32(placed) & _fits_f32(base[None])[0]
    if not fits.all():  # checked before anything is added: the scene stays as it was
        raise ParameterError(f"add_gltf: matrix times the world matrix of glTF node {int(np.argmin(fits))} overflows "
                             "float32 (the renderer works in float32): scale the asset down")
    # the hierarchy, in one batch: roots get base @ local
    parents = np.array([nd.parent for nd in asset.nodes], np.int64)
    local = np.array([nd.matrix for nd in asset.nodes], np.float64).reshape(-1, 4, 4)
    if len(local):
        local[parents < 0] = base @ local[parents < 0]
    nodes = scene.tree.add_nodes(parents, matrices=local, local_parents=True) if len(local) else []
    posed_root = None
    textures = _textures(asset)
    materials = [convert_material(m, textures) for m in asset.materials]
    default = Material(albedo=(1.0, 1.0, 1.0), model="pbr", metallic=1.0, roughness=1.0)  # the glTF default
    drawn = _drawn_nodes(asset)
    objects, cameras, lights, skinned, morphed, camera_nodes, light_nodes = [], [], [], [], [], [], []
    for n in drawn:  # construction-time: one object per node primitive
        node = asset.nodes[n]
        if node.mesh >= 0:
            for prim in asset.meshes[node.mesh]:
                mesh, attach = prim.mesh, int(nodes[n])
                if node.skin >= 0:  # skinned: posed by the joints' world matrices, the node transform ignored
                    if posed_root is None:
                        posed_root = scene.add_node(matrix=base)
                    mesh = _skinned_mesh(scene, asset, n, prim, nodes, posed_root, skinned)
                    attach = posed_root
                if prim.morph_positions is not None:  # morph targets: the node's own Mesh, its weights
                    mesh = _morphed_mesh(asset, n, prim, mesh, morphed)
                mat = materials[prim.material] if 0 <= prim.material < len(materials) else default
                objects.append(scene.add(mesh, mat, node=attach))
        if node.camera >= 0:
            cameras.append((asset.cameras[node.camera], base @ world[n]))
            camera_nodes.append(int(nodes[n]))
        if node.light >= 0:
            lights.append((asset.lights[node.light], base @ world[n]))
            light_nodes.append(int(nodes[n]))
    nodes = np.asarray(nodes, np.int64)
    player = AnimationPlayer(scene, asset, nodes, base, skinned, morphed)
    every = nodes if posed_root is None else np.append(nodes, np.int64(posed_root))
    return {"objects": np.asarray(objects, np.int64), "cameras": cameras, "lights": lights, "nodes": nodes,
            "camera_nodes": np.asarray(camera_nodes, np.int64), "light_nodes": np.asarray(light_nodes, np.int64),
            "all_nodes": every, "player": player}


def _skinned_mesh(scene: Scene, asset, node: int, prim, tree_nodes, attach: int, skinned: list) -> Mesh:
    """A skinned primitive's own Mesh: its bind-pose vertices with a Skin (JOINTS_0, WEIGHTS_0),
    bound to the scene tree (Scene.bind_skin): its palette is joint world · inverse bind with the
    joints' tree nodes, in the space of ``attach`` (the node its object hangs on), so moving the
    asset or a joint through the tree moves the skin; skinned on the GPU (scene/skin.py; recorded
    in ``skinned`` for the AnimationPlayer). Without JOINTS_0/WEIGHTS_0 its positions as they are
    (in the asset's base space), normals and tangents made from them."""
    from ..scene.skin import Skin

    m = prim.mesh
    if prim.joints is not None and prim.weights is not None and m.vertex_count:
        skin = asset.skins[asset.nodes[node].skin]
        mesh = Mesh(m.positions, m.normals, m.uvs, m.tangents, m.indices, name=m.name, uv1=m.uv1, colors=m.colors,
                    skin=Skin(prim.joints, prim.weights, len(skin.joints), name=skin.name or m.name))
        scene.bind_skin(mesh, np.asarray(tree_nodes, np.int64)[skin.joints], skin.inverse_bind_matrices, attach)
        skinned.append((node, prim, mesh))
        return mesh
    from ..geometry.tangents import compute_tangents, compute_vertex_normals

    nrm = compute_vertex_normals(m.positions, m.indices).astype(np.float32)
    return Mesh(m.positions, nrm, m.uvs, compute_tangents(m.positions, nrm, m.uvs, m.indices), m.indices,
                name=m.name, uv1=m.uv1, colors=m.colors)


def _morphed_mesh(asset, node: int, prim, mesh: Mesh, morphed: list) -> Mesh:
    """A primitive with morph targets as a Mesh of the node's own (its weights are the node's),
    recorded in ``morph`` for the AnimationPlayer; ``mesh`` is the primitive's Mesh (the file's, or
    the skinned one made for this node, which is the node's already)."""
    from ..scene.morph import Morph
    from .gltf import node_morph_weights

    morph = Morph(prim.morph_positions, prim.morph_normals, prim.morph_tangents,
                  weights=node_morph_weights(asset, node), name=mesh.name)
    if mesh is prim.mesh:  # the file's Mesh may be drawn by other nodes: a copy of this node's
        mesh = Mesh(mesh.positions, mesh.normals, mesh.uvs, mesh.tangents, mesh.indices, name=mesh.name,
                    uv1=mesh.uv1, colors=mesh.colors, morph=morph)
    else:
        mesh.morph = morph
        mesh.check_deformers()
    morphed.append((node, mesh))
    return mesh


def _drawn_nodes(asset) -> list[int]:
    """Nodes of the default scene, depth first from its roots."""
    out, stack = [], list(reversed(asset.scene_roots))
    seen = set()
    while stack:
        n = stack.pop()
        if n in seen:
            continue
        seen.add(n)
        out.append(n)
        stack.extend(reversed(asset.nodes[n].children))
    return out


def add_gltf_lights(scene: Scene, lights, nodes=None) -> int:
    """KHR_lights_punctual → scene lights (same units: lux, candela); they point down their node's −Z
    (its scale ignored: a node flattened along one axis still points; one without any orientation
    points down −Z). With ``nodes`` (add_gltf's "light_nodes") each light follows its tree node:
    animating or moving the node moves the light (Scene.bind_lights)."""
    count = 0
    for i, (light, m) in enumerate(lights):
        pos, fwd, _up, oriented = node_frames(m)
        pos, d = pos[0], (fwd[0] if oriented[0] else np.array([0.0, 0.0, -1.0]))
        colour = np.clip(light.color, 0, None)
        if light.type not in ("directional", "point", "spot"):
            continue
        kind = light.type
        if kind == "directional":
            scene.lights.add_directional(d, colour, light.intensity)
        else:
            rng = light.range if light.range and light.range > 0 else _infinite_range(light.intensity)
            if rng > MAX_RANGE:
                log.warning("a glTF %s light's range %.4g m is past the renderer's %g m; clamped", kind, rng, MAX_RANGE)
                rng = MAX_RANGE
            if kind == "point":
                scene.lights.add_points(pos, colour, light.intensity, rng)
            else:
                outer_deg = float(np.degrees(light.outer_cone_angle))
                outer = min(outer_deg, MAX_SPOT_OUTER_DEG)
                if outer < outer_deg:
                    log.warning("a glTF spot light's outerConeAngle %.4g° is wider than the renderer's %g°; "
                                "narrowed", outer_deg, MAX_SPOT_OUTER_DEG)
                inner = min(np.degrees(light.inner_cone_angle), outer * 0.999)
                inner, outer = _float32_cone(inner, outer)
                scene.lights.add_spots(pos, d, colour, light.intensity, rng, inner, outer)
        if nodes is not None:
            scene.bind_lights(kind, [len(getattr(scene.lights, kind)["intensity"]) - 1], [int(nodes[i])])
        count += 1
    return count


#: the narrowest spot cone drawn (degrees): cos 0.03° is the first float32 number below 1 by a margin
MIN_SPOT_OUTER_DEG = 0.03


def _float32_cone(inner: float, outer: float) -> tuple[float, float]:
    """A glTF cone the renderer can draw: the shaders divide by the difference of the float32
    cosines of its angles (add_spots refuses them equal), so a cone too narrow for them to differ
    gets an inner angle of 0, and one narrower than MIN_SPOT_OUTER_DEG that width (found in review:
    a valid file with a 0.0002 rad cone could not be loaded)."""
    def same(a, b):
        return np.float32(np.cos(np.radians(a))) <= np.float32(np.cos(np.radians(b)))
    if not same(inner, outer):
        return inner, outer
    if outer < MIN_SPOT_OUTER_DEG:
        log.warning("a glTF spot light's outerConeAngle %.4g° is narrower than the renderer can draw; widened to %g°",
                    outer, MIN_SPOT_OUTER_DEG)
        outer = MIN_SPOT_OUTER_DEG
    if same(inner, outer):
        log.warning("a glTF spot light's cone angles %.6g° and %.6g° have one float32 cosine; its inner angle is "
                    "made 0", inner, outer)
        inner = 0.0
    return inner, outer


def _infinite_range(intensity: float, cutoff: float = 1e-4) -> float:
    """glTF lights without a range fall off as 1/d² forever; ours need a finite range: the distance
    where intensity/d² drops to ``cutoff`` (lux), at least 10 m (docs/scene.md). The range window
    dims a light well inside its range (12 % at half of it), so the cutoff is ten times below the
    illuminance that should still be right: where intensity/d² is 10⁻³ lux the window takes 2 %
    (at 10⁻³ lux itself it had taken all of it, and 30 % at 2.5·10⁻³: found in review)."""
    return float(max(10.0, np.sqrt(max(intensity, 0.0) / cutoff)))


def framing_camera(lo, hi, aspect: float, fov_deg: float = 40.0, fill: float = 0.85) -> Camera:
    """A camera looking at the bounds' centre from the front-right-above, as close as it can be
    with all eight corners of the AABB inside ``fill`` of the view (bisection on the distance,
    starting from the bounding sphere's distance, which always fits)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    half = np.radians(fov_deg) / 2
    half_h = np.arctan(np.tan(half) * aspect)
    direction = np.array([0.55, 0.4, 1.0])
    direction /= np.linalg.norm(direction)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])

    def fits(dist):
        cam = Camera(position=centre + direction * dist, target=centre, fov_deg=fov_deg, near=1e-6)
        v = (cam.view_matrix() @ np.c_[corners, np.ones(8)].T)[:3]
        if (v[2] >= -1e-9).any():
            return False
        x = v[0] / -v[2] / (np.tan(half) * aspect)
        y = v[1] / -v[2] / np.tan(half)
        return bool((np.abs(x) <= fill).all() and (np.abs(y) <= fill).all())

    far = radius / np.sin(min(half, half_h)) / fill
    near_d = 1e-3 * far
    for _ in range(40):
        mid = 0.5 * (near_d + far)
        if fits(mid):
            far = mid
        else:
            near_d = mid
    dist = far
    near = max(dist - radius, dist * 1e-3) * 0.5 if dist > radius else dist * 1e-3
    return Camera(position=centre + direction * dist, target=centre, fov_deg=fov_deg, near=max(near, NEAR_MIN))


def scene_from_gltf(path, size=(1280, 720), max_texture_size: int | None = None):
    """A renderable SceneFile for a .gltf/.glb file (its camera and lights, or defaults)."""
    from .gltf import load_gltf
    from .scenefile import SceneFile

    asset = load_gltf(path, max_texture_size=max_texture_size)
    scene = Scene(ambient=(0.03, 0.03, 0.035), background=(0.18, 0.2, 0.24), ev100=1.0)
    added = add_gltf(scene, asset)
    aspect = size[0] / size[1]
    lo, hi = asset.bounds if asset.bounds is not None else (np.full(3, -1.0), np.full(3, 1.0))
    cam = next(((c, m, node) for (c, m), node in zip(added["cameras"], added["camera_nodes"])
                if c.type == "perspective"), None)
    if cam is None and added["cameras"]:
        log.warning("%s: the file's cameras are orthographic, which the renderer does not draw (its cameras "
                    "are perspective); framing the model instead", path)
    if cam is not None:
        c, m, cam_node = cam
        # the node's frame with its scale ignored (glTF 2.0 §3.10.1); none at all: down −Z
        pos, fwd, up, oriented = node_frames(m)
        pos, fwd, up = (pos[0], fwd[0], up[0]) if oriented[0] else (pos[0], np.array([0.0, 0, -1]), np.array([0.0, 1, 0]))
        fov = float(np.degrees(c.yfov))
        lo_fov, hi_fov = FOV_RANGE_DEG  # the Camera's range (glTF allows any yfov in (0, π))
        if not lo_fov <= fov <= hi_fov:
            index = next(i for i, x in enumerate(asset.cameras) if x is c)
            log.warning("%s: /cameras/%d/perspective/yfov: %.6g° is outside the renderer's [%g°, %g°]; clamped",
                        path, index, fov, lo_fov, hi_fov)
            fov = min(max(fov, lo_fov), hi_fov)
        near = float(c.znear) if c.znear and c.znear > 0 else 0.01
        if near < NEAR_MIN:
            index = next(i for i, x in enumerate(asset.cameras) if x is c)
            log.warning("%s: /cameras/%d/perspective/znear: %.6g m is below the renderer's %g m; clamped",
                        path, index, near, NEAR_MIN)
            near = NEAR_MIN
        scene.camera = Camera(position=pos, target=pos + fwd, up=up, fov_deg=fov, near=near)
        scene.bind_camera(scene.camera, cam_node)  # an animated camera node moves it
    else:
        scene.camera = framing_camera(lo, hi, aspect)
    if add_gltf_lights(scene, added["lights"], added["light_nodes"]) == 0:
        # default rig: a key light (4 lux) from the camera side, a fill from the other side
        view_dir = scene.camera.target - scene.camera.position
        scene.lights.add_directional(view_dir + np.array([-0.4, -0.8, 0.0]) * np.linalg.norm(view_dir),
                                     (1.0, 0.97, 0.92), 4.0)
        scene.lights.add_directional((0.6, -0.3, 0.5), (0.6, 0.7, 0.9), 1.0)
    return SceneFile(scene=scene, size=tuple(size), renderer="lightprepass", path=str(Path(path)),
                     animations=added["player"], players=[added["player"]])
