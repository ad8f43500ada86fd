"""Scene: objects, lights and camera, held in numpy arrays (DESIGN §3).

Transforms live in a :class:`~prepass.scene.tree.SceneTree` (``scene.tree``):
every object is attached to one node (``object_nodes``); nodes may have
parents (glTF hierarchies, user groups). ``scene.world`` is the objects' world
matrices, recomputed level by level by the tree when something moved. Move
objects with ``scene.move(objects, translations=…, rotations=…, scales=…)`` or
``scene.set_matrices(objects, matrices)`` — bulk, from numpy arrays.

Objects are rows: ``mesh_id`` (index into ``meshes``), a node, a
packed material row (``material_rows``, see scene/materials.py: albedo,
specular, power, model, roughness, …; per-object overridable) and
``texset_ids`` (index into ``texture_sets``: the materials with a draw state of
their own — textures, ``double_sided`` or an alpha test; 0 is the untextured, single-sided, opaque
set). Nothing per frame loops over objects in Python: renderers
pack these arrays into one instance buffer and draw runs of equal
(texture set, mesh, mirrored) instanced.
"""

from __future__ import annotations

import dataclasses
import weakref

import numpy as np

from ..checks import is_integer, real_array, real_number
from ..errors import ParameterError
from .camera import EV100_RANGE, Camera
from .lights import LightSet
from .materials import MATERIAL_FLOATS, MAX_POWER, MIN_POWER, Material
from .mesh import Mesh
from .particles import Particles
from .tree import SceneTree


def euler_xyz_quaternion(rotation_deg) -> np.ndarray:
    """Quaternion (x, y, z, w) of the XYZ Euler rotation R = Rz·Ry·Rx (degrees), vectorised (…, 3)."""
    r = np.radians(np.asarray(rotation_deg, np.float64)) / 2
    cx, sx, cy, sy, cz, sz = np.cos(r[..., 0]), np.sin(r[..., 0]), np.cos(r[..., 1]), np.sin(r[..., 1]), \
        np.cos(r[..., 2]), np.sin(r[..., 2])
    # q = qz ⊗ qy ⊗ qx
    w = cz * cy * cx + sz * sy * sx
    x = cz * cy * sx - sz * sy * cx
    y = cz * sy * cx + sz * cy * sx
    z = sz * cy * cx - cz * sy * sx
    return np.stack([x, y, z, w], axis=-1)


def trs_matrix(position=(0, 0, 0), rotation_deg=(0, 0, 0), scale=1.0) -> np.ndarray:
    """4×4 matrix T·R·S; rotation is XYZ Euler in degrees applied X first (R = Rz·Ry·Rx)."""
    p = real_array(position, "position").reshape(3)
    rx, ry, rz = np.radians(real_array(rotation_deg, "rotation_deg").reshape(3))
    s = np.broadcast_to(real_array(scale, "scale"), (3,))
    if not (np.isfinite(p).all() and np.isfinite([rx, ry, rz]).all() and np.isfinite(s).all()):
        raise ParameterError("object position, rotation_deg and scale must be finite")
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = Rz @ Ry @ Rx @ np.diag(s)
    m[:3, 3] = p
    return m


#: the per-object numbers in ``material_rows`` (Material.packed's layout) that ``add`` takes and the
#: ``albedo`` / ``specular`` / ``power`` views expose: name → (columns, lowest, highest)
MATERIAL_COLUMNS = {"albedo": (slice(0, 3), 0.0, 1.0), "metallic": (slice(3, 4), 0.0, 1.0),
                    "specular": (slice(4, 7), 0.0, 1.0), "power": (slice(7, 8), MIN_POWER, MAX_POWER)}


class Scene:
    """Objects, lights, camera and the frame's radiometry, in arrays (see the module docstring).

    ``Scene(ambient=(r, g, b), background=(r, g, b), ev100=0.0, camera=None)``: ambient and
    background radiance in cd/m², the exposure value at ISO 100 (a PhysicalCamera with exposure
    settings has its own), the camera (default ``Camera()``). Add objects with
    ``add`` / ``add_instances`` (and glTF assets with ``prepass.assets.gltf_scene.add_gltf``),
    lights with ``scene.lights.add_directional`` / ``add_points`` / ``add_spots``, particles with
    ``add_particles``; move objects with ``move`` / ``set_matrices``, remove them with ``remove``."""

    def __init__(self, ambient=(0.0, 0.0, 0.0), background=(0.0, 0.0, 0.0), ev100: float = 0.0,
                 camera: Camera | None = None):
        self.ambient = ambient
        self.background = background
        self.ev100 = ev100
        self.camera = camera or Camera()
        self.lights = LightSet()
        self.meshes: list[Mesh] = []
        self._mesh_index: dict[int, int] = {}
        #: bumped whenever the mesh list changes (a mesh added, the unused ones dropped): with
        #: scene.mesh.mesh_edits() it tells the renderer's per-frame mesh checks that nothing moved
        self.mesh_list_version = 0
        self.mesh_ids = np.zeros(0, np.int32)
        self.tree = SceneTree()
        self.tree.removal_guard = _removal_guard(weakref.ref(self))
        #: bumps whenever objects are added or removed (renderers: new bounds and shadow maps, and
        #: no object motion against the previous frame's rows)
        self.objects_version = 0
        self.object_nodes = np.zeros(0, np.int64)
        #: per object, a number no other object of this scene ever had (increasing in row order):
        #: renderers match the objects of two frames with it (the shadow cache: an added or removed
        #: object invalidates only the maps it touches)
        self.object_uids = _readonly(np.zeros(0, np.int64))
        self._next_uid = 0
        self._world_cache = None  # (tree, object_nodes, (tree version, objects_version), world)
        #: per object: whether its node was made for it (add / add_instances without ``nodes``);
        #: remove frees only such nodes — one given with ``node=`` belongs to whoever made it
        self.object_owns_node = np.zeros(0, bool)
        self.material_rows = np.zeros((0, MATERIAL_FLOATS), np.float32)
        self.texset_ids = np.zeros(0, np.int32)
        self.texture_sets: list[Material | None] = [None]  # 0: untextured
        self._texset_index: dict = {}
        self.particles: list[Particles] = []  # point-sprite systems, drawn after the opaque frame
        # skins driven by the tree (bind_skin): their meshes, inverse binds and palette sizes, and
        # one array of their nodes (each skin's joints, then the node its objects hang on) with the
        # generations and world matrices those nodes had when the palettes were last made
        self._skins: list[tuple] = []
        self._skin_nodes = np.zeros(0, np.int64)
        self._skin_starts = np.zeros(0, np.int64)  # where each skin's nodes begin
        self._skin_generations = np.zeros(0, np.int64)
        self._skin_world = np.zeros((0, 4, 4))
        self._skin_tree_version = -1  # the tree's version the palettes were last checked at
        self._skin_pending: list[tuple] = []  # skins bound since (nodes, generations, world)
        self._skinned_ids: set[int] = set()  # id() of the meshes in _skins (they hold them alive)
        # lights and cameras that follow tree nodes (bind_lights / bind_camera): per light type
        # (light indices, nodes, the nodes' generations); (camera, node, generation, target
        # distance, the node's world matrix it last followed) or None
        self._light_binds: dict = {}
        self._bound_lights = None  # the LightSet the bindings are rows of
        self._camera_bind = None
        self._bound_tree_version = -1
        # nodes the scene made for removed objects, kept while other nodes hang on them (remove
        # frees them once those are gone), with their generations
        self._kept_nodes = np.zeros(0, np.int64)
        self._kept_generations = np.zeros(0, np.int64)
        #: overrides of the "ssao" pass's options for this scene (passes/ssao.py SSAOOptions), e.g.
        #: {"enabled": True, "radius": 0.5}; scene files' [render] ssao* keys fill it
        self.ssao_options: dict = {}
        #: overrides of the "ssgi" pass's options (passes/ssgi.py SSGIOptions): one bounce of indirect light
        self.ssgi_options: dict = {}
        #: overrides of the PostFX passes' options for this scene's frames, {pass name: {option: value}}
        #: for "exposure", "dof", "motion_blur", "bloom" and "tonemap" (their Options dataclasses), over
        #: the renderer's (Renderer.update); scene files' [passes.NAME] tables fill it
        self.postfx_options: dict = {}

    def __setstate__(self, state: dict) -> None:
        # a copy (copy.deepcopy, pickle) guards its own tree: the tree leaves its guard out of its state
        self.__dict__.update(state)
        self.__dict__.setdefault("mesh_list_version", 0)  # (a Scene pickled before it existed)
        self.tree.removal_guard = _removal_guard(weakref.ref(self))

    def __setattr__(self, name, value):
        # the frame-wide settings are checked on every assignment, between frames too
        if name in ("ambient", "background"):
            value = _radiance(value, name)
        elif name == "ev100":
            lo, hi = EV100_RANGE
            x = real_number(value)
            if not lo <= x <= hi:  # (NaN: not a number)
                raise ParameterError(f"scene ev100 must be a number in [{lo:g}, {hi:g}] (the exposure "
                                     f"1/(1.2·2^ev100)), got {value!r}")
            value = x
        elif name == "camera" and not isinstance(value, Camera):
            raise ParameterError(f"scene camera must be a prepass Camera (or PhysicalCamera), got {type(value).__name__}")
        elif name == "lights" and not isinstance(value, LightSet):  # (found in review: a string had
            raise ParameterError(f"scene lights must be a prepass LightSet, got {type(value).__name__}")  # failed in a pass)
        elif name in ("ssao_options", "ssgi_options", "postfx_options"):
            # None: none, {} (as postfx_options and lights.shadow_options have taken it); anything else not
            # a dict is refused here (their contents are checked by the passes, at the next frame)
            if value is None:
                value = {}
            elif not isinstance(value, dict):
                what = "{pass name: {option: value}}" if name == "postfx_options" else "{option: value}"
                raise ParameterError(f"scene {name} must be a dict {what} ({{}} or None: none), got "
                                     f"{type(value).__name__}")
        object.__setattr__(self, name, value)

    def add_particles(self, particles: Particles | None = None, **fields) -> Particles:
        """Add a point-sprite particle system (scene/particles.py): a :class:`Particles`, or its
        fields (``positions``, ``color``, ``size``, ``alpha``, ``attenuation``, ``blend``, …).
        Returns it; edit its arrays between frames to animate it."""
        if particles is None:
            names = [f.name for f in dataclasses.fields(Particles)]
            unknown = sorted(set(fields) - set(names))
            if unknown:
                raise ParameterError(f"add_particles: unknown field(s) {', '.join(unknown)}; "
                                     f"the fields are {', '.join(names)}")
            particles = Particles(**fields)
        elif fields:
            raise ParameterError("add_particles: give a Particles or its fields, not both")
        elif not isinstance(particles, Particles):
            raise ParameterError(f"add_particles needs a Particles, got {type(particles).__name__}")
        self.particles.append(particles)
        return particles

    # -- transforms -----------------------------------------------------------------------
    @property
    def world(self) -> np.ndarray:
        """(N, 4, 4) world matrices of the objects (read-only: move objects with ``move`` or
        ``set_matrices``; the tree recomputes only what changed). The same array until a world
        matrix or the object set changes: a static scene gathers nothing per frame."""
        tree_world = self.tree.world  # brings the tree up to date (its version bumps if anything moved)
        versions = (self.tree.version, self.objects_version)
        cached = self._world_cache
        same_objects = cached is not None and cached[0] is self.tree and cached[1] is self.object_nodes
        if same_objects and cached[2] == versions:
            return cached[3]
        # the same objects: the rows whose nodes were recomputed since — none (only nodes without
        # objects moved: a light's, a camera's) keeps the array; a few, a copy with them gathered
        # again (a copy, not an edit: a renderer keeps the last frame's array to compare with)
        changed = np.flatnonzero(self.tree.stamps[self.object_nodes] > cached[2][0]) if same_objects else None
        if changed is not None and not len(changed):
            w = cached[3]
        elif changed is not None and len(changed) * 4 < len(self.object_nodes):
            w = cached[3].copy()
            w[changed] = tree_world[self.object_nodes[changed]]
        else:
            w = tree_world[self.object_nodes]
        w.flags.writeable = False
        self._world_cache = (self.tree, self.object_nodes, versions, w)
        return w

    def bind_skin(self, mesh: Mesh, joint_nodes, inverse_bind_matrices, node: int) -> None:
        """Drive the palette of a skinned ``mesh`` from the tree: joint i is tree node
        ``joint_nodes[i]`` and its palette matrix world(node)⁻¹ · world(joint i) · inverse bind i,
        ``node`` being the node the mesh's objects hang on — so the vertices land at
        world(joint) · inverse bind · v (glTF's skinning: the mesh's own node does not move it).
        :meth:`update_skins` (every renderer frame, and an AnimationPlayer's pose) remakes a
        palette when any of those world matrices changed: moving, reparenting or animating the
        joints (or an ancestor) moves the skin. Binding a mesh again replaces its binding."""
        if isinstance(node, (bool, np.bool_)) or not isinstance(node, (int, np.integer)):
            raise ParameterError(f"bind_skin: node must be an integer node index, got {node!r}")
        node = int(self.tree._check_nodes([node], "bind_skin node")[0])
        joints = self.tree._check_nodes(joint_nodes, "bind_skin joint_nodes")
        try:
            ibm = np.asarray(inverse_bind_matrices, np.float64).reshape(-1, 4, 4)
        except (TypeError, ValueError, OverflowError):
            raise ParameterError("bind_skin: inverse_bind_matrices must be (J, 4, 4) numbers") from None
        if mesh.skin is None:
            raise ParameterError(f"bind_skin: mesh {mesh.name!r} has no skin")
        if len(joints) != len(ibm) or len(joints) != mesh.skin.joint_count:
            raise ParameterError(f"bind_skin: {len(joints)} joint nodes and {len(ibm)} inverse bind matrices for a "
                                 f"skin of {mesh.skin.joint_count} joints (one of each per joint)")
        if not np.isfinite(ibm).all():
            raise ParameterError("bind_skin: the inverse bind matrices must be finite")
        nodes = np.append(joints, np.int64(node))
        world = self.tree.world[nodes]
        if id(mesh) in self._skinned_ids:  # bound again: the new binding replaces the old one
            self._merge_pending_skins()
            self._drop_skins(np.array([b[0] is mesh for b in self._skins]))
        mesh.set_pose(_inverses(world[-1:])[0] @ world[:-1] @ ibm)  # its palette now
        self._skins.append((mesh, ibm, len(nodes)))
        self._skinned_ids.add(id(mesh))
        # appended in batches at the next update_skins (many assets added at once stay linear)
        self._skin_pending.append((nodes, self.tree.generations[nodes], world))

    def _merge_pending_skins(self) -> None:
        pend, self._skin_pending = self._skin_pending, []
        counts = [len(n) for n, _, _ in pend]
        self._skin_starts = np.concatenate([self._skin_starts, len(self._skin_nodes)
                                            + np.cumsum([0] + counts[:-1], dtype=np.int64)])
        self._skin_nodes = np.concatenate([self._skin_nodes, *(n for n, _, _ in pend)])
        self._skin_generations = np.concatenate([self._skin_generations, *(g for _, g, _ in pend)])
        self._skin_world = np.concatenate([self._skin_world, *(w for _, _, w in pend)])

    def _drop_skins(self, dead: np.ndarray) -> None:
        """Forget the (merged) skins where ``dead`` is true: they stop following the tree."""
        keep = np.repeat(~dead, [k for _, _, k in self._skins])
        self._skins = [b for b, d in zip(self._skins, dead) if not d]
        self._skinned_ids = {id(b[0]) for b in self._skins}
        self._skin_nodes, self._skin_generations = self._skin_nodes[keep], self._skin_generations[keep]
        self._skin_world = self._skin_world[keep]
        # (no skins: no starts — cumsum([0]) would be one start, which the next merge doubled; found in review)
        self._skin_starts = (np.cumsum([0] + [k for _, _, k in self._skins[:-1]]).astype(np.int64) if self._skins
                             else np.zeros(0, np.int64))

    def update_skins(self) -> None:
        """Remake the palettes of the skins bound to the tree (bind_skin) whose joints or node
        moved since their last palette; a skin whose nodes were removed is dropped."""
        if self._skin_pending:
            self._merge_pending_skins()
        if not self._skins:
            return
        tree = self.tree
        tree.update()
        if tree.version == self._skin_tree_version:
            return  # no world matrix recomputed and nothing removed since the last call
        self._skin_tree_version = tree.version
        nodes = self._skin_nodes
        gone = ~tree.alive[nodes] | (tree.generations[nodes] != self._skin_generations)
        if gone.any():  # removed nodes: their skins stop following (their meshes keep the last pose)
            self._drop_skins(np.logical_or.reduceat(gone, self._skin_starts))
            if not self._skins:
                return
            nodes = self._skin_nodes
        world = tree.world[nodes]
        moved = ~(world == self._skin_world).all(axis=(1, 2))  # NaN: never made
        if not moved.any():
            return
        ends = np.append(self._skin_starts[1:], len(nodes))
        changed = np.flatnonzero(np.logical_or.reduceat(moved, self._skin_starts))  # the skins that moved
        for i, inv in zip(changed, _inverses(world[ends[changed] - 1])):
            mesh, ibm, _ = self._skins[i]
            mesh.set_pose(inv @ world[self._skin_starts[i]:ends[i] - 1] @ ibm)
        self._skin_world = world

    def bind_lights(self, kind: str, indices, nodes) -> None:
        """Lights ``indices`` of type ``kind`` follow tree ``nodes``: a point or spot light sits at
        its node's origin, a spot or directional light points down its node's −Z (the node's scale
        ignored, as glTF's KHR_lights_punctual says), from :meth:`update_bound` on — every renderer
        frame and every AnimationPlayer pose. A removed node's light stays where it was."""
        if kind not in ("directional", "point", "spot"):
            raise ParameterError(f"bind_lights: light type must be directional, point or spot, got {kind!r}")
        idx = np.asarray(indices).reshape(-1)
        count = len(getattr(self.lights, kind)["intensity"])
        if idx.dtype == np.bool_ or not (np.issubdtype(idx.dtype, np.integer) or idx.size == 0):
            raise ParameterError(f"bind_lights: indices must be integer {kind} light indices, got {indices!r}")
        idx = idx.astype(np.int64)
        nodes = self.tree._check_nodes(nodes, "bind_lights nodes")
        if len(idx) != len(nodes) or ((idx < 0) | (idx >= count)).any():
            raise ParameterError(f"bind_lights: {len(idx)} {kind} light indices (of {count}) for {len(nodes)} nodes")
        if self.lights is not self._bound_lights:  # bindings are to one LightSet's rows
            self._light_binds, self._bound_lights = {}, self.lights
        old = self._light_binds.get(kind, (np.zeros(0, np.int64),) * 3)
        keep = ~np.isin(old[0], idx)  # a light bound again follows its new node
        self._light_binds[kind] = (np.concatenate([old[0][keep], idx]), np.concatenate([old[1][keep], nodes]),
                                   np.concatenate([old[2][keep], self.tree.generations[nodes]]))
        self._bound_tree_version = -1

    def bind_camera(self, camera: Camera | None, node: int, distance: float | None = None) -> None:
        """``camera`` follows tree ``node`` while it is the scene's camera: at its origin, looking
        down its −Z with its +Y up (scale ignored: glTF cameras), its target ``distance`` ahead
        (default: as far as it is now). ``bind_camera(None, -1)`` ends it."""
        if camera is None:
            self._camera_bind = None
            return
        if not isinstance(camera, Camera):
            raise ParameterError(f"bind_camera needs a Camera, got {type(camera).__name__}")
        if isinstance(node, (bool, np.bool_)) or not isinstance(node, (int, np.integer)):
            raise ParameterError(f"bind_camera: node must be an integer node index, got {node!r}")
        node = int(self.tree._check_nodes([node], "bind_camera node")[0])
        d = float(np.linalg.norm(camera.target - camera.position)) if distance is None else real_number(distance)
        if not (np.isfinite(d) and d > 0):
            raise ParameterError(f"bind_camera: distance (of the target ahead of the camera) must be a number > 0, "
                                 f"got {distance!r}")
        # (the node's world matrix when the camera last followed it: it moves the camera only when
        # the node itself moved, so a camera moved by hand stays while other nodes animate)
        self._camera_bind = (camera, int(node), int(self.tree.generations[node]), d, None)
        self._bound_tree_version = -1

    def update_bound(self) -> None:
        """Bring everything that follows the tree up to date: skins (update_skins), and the lights
        and camera bound to nodes (bind_lights, bind_camera). Cheap when the tree did not change."""
        self.update_skins()
        if self._light_binds and self.lights is not self._bound_lights:
            self._light_binds = {}  # the scene's lights were replaced: their rows are others
        if not self._light_binds and self._camera_bind is None:
            return
        tree = self.tree
        tree.update()
        if tree.version == self._bound_tree_version:
            return
        self._bound_tree_version = tree.version
        for kind, (idx, nodes, gens) in list(self._light_binds.items()):
            group = getattr(self.lights, kind)
            ok = tree.alive[nodes] & (tree.generations[nodes] == gens) & (idx < len(group["intensity"]))
            if not ok.all():
                idx, nodes, gens = idx[ok], nodes[ok], gens[ok]
                self._light_binds[kind] = (idx, nodes, gens)
            pos, fwd, _up, oriented = node_frames(tree.world[nodes])
            # written into copies (the arrays may be the caller's, even read-only)
            if kind != "directional":
                group["position"] = np.array(group["position"], np.float64)
                group["position"][idx] = pos
            if kind != "point":
                group["direction"] = np.array(group["direction"], np.float64)
                group["direction"][idx[oriented]] = fwd[oriented]
        if self._camera_bind is not None:
            cam, node, gen, dist, seen = self._camera_bind
            world = tree.world[node]
            if not (tree.alive[node] and tree.generations[node] == gen):
                self._camera_bind = None
            elif self.camera is cam and (seen is None or not np.array_equal(world, seen)):
                self._camera_bind = (cam, node, gen, dist, world.copy())
                pos, fwd, up, oriented = node_frames(world)
                if oriented[0]:
                    cam.position, cam.target, cam.up = pos[0], pos[0] + fwd[0] * dist, up[0]
                else:
                    shift = pos[0] - cam.position
                    cam.position, cam.target = pos[0], cam.target + shift

    def add_node(self, parent: int = -1, matrix=None, translation=None, rotation=None, scale=None) -> int:
        """A transform node without geometry (a group, a glTF node); objects can be attached to it."""
        return self.tree.add_node(parent, translation=translation, rotation=rotation, scale=scale, matrix=matrix)

    def move(self, objects, translations=None, rotations=None, scales=None) -> None:
        """Set the local translation (N, 3), rotation (quaternions x, y, z, w, (N, 4)) and/or scale of
        objects created with position/rotation/scale (TRS nodes); the parts not given are kept, and
        nothing changes when any part is invalid."""
        nodes = self.object_nodes[self._object_rows(objects)]
        matrix = np.atleast_1d(self.tree.is_matrix[nodes])
        if matrix.any():
            bad = np.atleast_1d(np.arange(self.object_count)[objects])[matrix]
            raise ParameterError(f"scene.move: objects {bad[:8].tolist()} were added with world matrices; "
                                 "move them with scene.set_matrices")
        self.tree.set_parts(nodes, translations, rotations, scales)

    def set_matrices(self, objects, matrices) -> None:
        """Set the local matrices (N, 4, 4) of objects created from matrices."""
        self.tree.set_matrices(self.object_nodes[self._object_rows(objects)], matrices)

    # per-object material columns (views into material_rows: MATERIAL_COLUMNS)
    @property
    def albedo(self) -> np.ndarray:
        return self.material_rows[:, MATERIAL_COLUMNS["albedo"][0]]

    @property
    def specular(self) -> np.ndarray:
        return self.material_rows[:, MATERIAL_COLUMNS["specular"][0]]

    @property
    def power(self) -> np.ndarray:
        return self.material_rows[:, MATERIAL_COLUMNS["power"][0].start]

    def check_materials(self) -> None:
        """Every object's albedo, metallic, specular and power in range (MATERIAL_COLUMNS), as
        ``add`` checks them: the ``albedo`` / ``specular`` / ``power`` views are written in place,
        past those checks — a NaN had gone into the images and an HDR dataset unremarked (found in
        review). The renderers call it first in a frame, as they check the lights, so a refused
        frame changes nothing; four reductions, ~0.012 µs an object. The message names the first
        bad object and column."""
        rows = self.material_rows
        if not len(rows):
            return
        a, p = rows[:, 0:7], rows[:, 7]  # (albedo, metallic and specular all in [0, 1])
        if a.min() >= 0.0 and a.max() <= 1.0 and p.min() >= MIN_POWER and p.max() <= MAX_POWER:
            return  # (NaN fails every comparison)
        for name, (cols, lo, hi) in MATERIAL_COLUMNS.items():
            v = rows[:, cols]
            bad = np.flatnonzero(~((v >= lo) & (v <= hi)).all(axis=1))
            if len(bad):
                k = int(bad[0])
                where = f"scene.material_rows[{k}, {cols.start}] (metallic)" if name == "metallic" else \
                    f"scene.{name}[{k}]"
                value = v[k]
                shown = value.tolist() if len(value) > 1 else float(value[0])
                raise ParameterError(f"{where} is {shown}: it must be in [{lo:g}, {hi:g}] "
                                     "(written in place since the object was added?)")

    def alpha_sets(self, mode: str) -> np.ndarray:
        """Per texture set (bool): whether its material's ``alpha_mode`` is ``mode`` ("mask" or
        "blend"); index it with ``texset_ids`` for the objects."""
        return np.array([m is not None and m.alpha_mode == mode for m in self.texture_sets], bool)

    def _texset_of(self, material: Material) -> tuple:
        """(index, None) of a set the scene has, or (the index it will get, (key, snapshot)) of a new
        one — changing nothing (add_instances adds it once the objects are made)."""
        if not material.own_draw_state:
            return 0, None
        key = material.texture_key(versions=False)
        index = self._texset_index.get(key)
        if index is not None:
            return index, None
        # a snapshot: the set is read every frame (textures, alpha, normal-map kind), and an edit of
        # the caller's material must neither change it nor break the key it is found by
        return len(self.texture_sets), (key, material.snapshot())

    def _add_texset(self, new) -> None:
        if new is not None:
            self._texset_index[new[0]] = len(self.texture_sets)
            self.texture_sets.append(new[1])

    @property
    def exposure(self) -> float:
        """Exposure scale 1/(1.2·2^EV100) (Filament's convention): EV100 from the camera when it is
        a physical one (aperture, shutter, ISO and compensation), else ``ev100``."""
        from .camera import camera_exposure

        return camera_exposure(self.camera, self.ev100)

    @property
    def object_count(self) -> int:
        return len(self.mesh_ids)

    def mesh_id(self, mesh: Mesh) -> int:
        _check_mesh(mesh)
        if id(mesh) not in self._mesh_index:
            mesh.validate_finite()
        return self._register_mesh(mesh)

    def _register_mesh(self, mesh: Mesh) -> int:
        """The index of ``mesh`` (checked already) in ``meshes``, appended there if new."""
        key = id(mesh)
        if key not in self._mesh_index:
            self._mesh_index[key] = len(self.meshes)
            self.meshes.append(mesh)
            self.mesh_list_version += 1
        return self._mesh_index[key]

    def add(self, mesh: Mesh, material: Material | None = None, position=None, rotation_deg=None,
            scale=None, matrix=None, parent: int = -1, node: int | None = None) -> int:
        """Add one object; returns its row index. Its transform is a new tree node (TRS from
        position / rotation_deg / scale — default the origin, no rotation, scale 1 — or ``matrix``)
        under ``parent``, or the existing ``node``: one of the three ways, not a mix."""
        p = r = sc = None
        if position is not None:
            p = real_array(position, "object position").reshape(-1)
        if rotation_deg is not None:
            r = real_array(rotation_deg, "object rotation_deg").reshape(-1)
        if scale is not None:
            sc = real_array(scale, "object scale")
            sc = np.broadcast_to(sc, (3,)) if sc.ndim == 0 else sc.reshape(-1)
        if any(a is not None and a.shape != (3,) for a in (p, r, sc)):
            raise ParameterError("object position and rotation_deg need 3 numbers; scale 1 or 3")
        if not all(a is None or np.isfinite(a).all() for a in (p, r, sc)):
            raise ParameterError("object position, rotation_deg and scale must be finite")
        if matrix is not None:
            matrix = real_array(matrix, "object matrix")
            if matrix.shape != (4, 4):  # one object (add_instances takes (N, 4, 4))
                raise ParameterError(f"object matrix must be 4×4, got shape {matrix.shape}")
        # add_instances refuses a mix of the three ways
        return int(self.add_instances(
            mesh, None if matrix is None else matrix[None], material,
            translations=None if p is None else p[None], rotations=None if r is None else euler_xyz_quaternion(r)[None],
            scales=None if sc is None else sc[None], parent=parent, nodes=None if node is None else [node])[0])

    def add_instances(self, mesh: Mesh, world: np.ndarray | None = None, material: Material | None = None,
                      albedo=None, specular=None, power=None, *, translations=None, rotations=None, scales=None,
                      parent: int = -1, nodes=None) -> np.ndarray:
        """Add many objects of one mesh at once — with world (local) matrices ``world`` (N, 4, 4), or
        with ``translations`` (N, 3) / ``rotations`` (N, 4 quaternions) / ``scales``, each a new node
        under ``parent``; or attached to existing ``nodes``. Returns their row indices."""
        if material is not None and not isinstance(material, Material):
            raise ParameterError(f"material must be a prepass Material, got {type(material).__name__}")
        _check_mesh(mesh)  # before any node is made — its numbers too, where the scene does not hold it yet
        if id(mesh) not in self._mesh_index:  # (a refused mesh had left its nodes behind: found in a journey)
            mesh.validate_finite()
        trs = [k for k, v in (("translations", translations), ("rotations", rotations), ("scales", scales))
               if v is not None]
        # one way of placing the objects (a mix had dropped one silently, found in review); scene.add's
        # position / rotation_deg / scale arrive as translations / rotations / scales, its node and
        # matrix as nodes and world
        if nodes is not None and (trs or world is not None or not _is_root(parent)):
            raise ParameterError(f"scene.add / add_instances: give either existing nodes (node= / nodes=, which have "
                                 f"their transforms) or a transform and parent, not both (got nodes and "
                                 f"{', '.join(trs or ['a matrix or parent'])})")
        if world is not None and trs:
            raise ParameterError(f"scene.add / add_instances: give either matrices (matrix= / world=) or "
                                 f"position/rotation/scale, not both (got a matrix and {', '.join(trs)})")
        if nodes is not None:
            new_nodes = self.tree._check_nodes(nodes, "nodes")  # integer indices of live nodes
            n = len(new_nodes)
        elif world is not None:
            world = real_array(world, "object world matrices")
            if world.shape[-2:] != (4, 4):
                raise ParameterError(f"object world matrices must be (N, 4, 4), got shape {world.shape}")
            world = world.reshape(-1, 4, 4)
            if not np.isfinite(world).all():
                raise ParameterError("object world matrices must be finite")
            n = len(world)
        else:
            # as many objects as the longest of the parts given (the others broadcast one row); none
            # given: one object at the origin; a part of zero rows: none (an empty selection)
            counts = [_row_count(v, w) for v, w in ((translations, 3), (rotations, 4), (scales, 3)) if v is not None]
            n = 0 if 0 in counts else max(counts, default=1)
        # checked again as it is now (a field edited after the Material was made skipped its checks: an
        # invalid normal_map_kind failed in the renderer, an emissive past float32 drew inf — found in
        # review); a copy, which the scene keeps (_texset_of)
        material = dataclasses.replace(material) if material is not None else Material()
        rows = np.repeat(material.packed()[None], n, axis=0)
        # the per-object numbers, checked as Material checks them — before the tree changes (a refused
        # call left its nodes behind: found in review)
        for name, v in (("albedo", albedo), ("specular", specular), ("power", power)):
            sl, lo, hi = MATERIAL_COLUMNS[name]
            width = sl.stop - sl.start
            if v is not None:
                try:
                    v = np.asarray(v, np.float64).reshape(-1, width)
                except (TypeError, ValueError, OverflowError):
                    raise ParameterError(f"{name} must be numbers, {width} per object, got {v!r}") from None
                if len(v) not in (1, n) or not (np.isfinite(v).all() and (v >= lo).all() and (v <= hi).all()):
                    raise ParameterError(f"{name} must be numbers in [{lo:g}, {hi:g}], {width} per object, with one "
                                         f"row or {n} rows")
                rows[:, sl] = v
        texset, new_set = self._texset_of(material)  # (may refuse the material: before the tree changes)
        if nodes is None:
            if world is not None:
                new_nodes = self.tree.add_nodes(np.full(n, parent), matrices=world)
            else:
                new_nodes = self.tree.add_nodes(np.full(n, parent), translations=translations, rotations=rotations,
                                                scales=scales)
        if n == 0:  # nothing to add (an empty selection): no new version, no mesh kept for no object
            if nodes is None and not _is_root(parent):
                self.tree._check_nodes([parent], "parent")
            return np.zeros(0, np.int64)
        mid = self._register_mesh(mesh)  # (checked above, before its nodes were made)
        start = self.object_count
        self.mesh_ids = np.concatenate([self.mesh_ids, np.full(n, mid, np.int32)])
        self.object_nodes = np.concatenate([self.object_nodes, new_nodes])
        self.object_uids = _readonly(np.concatenate([self.object_uids, np.arange(self._next_uid, self._next_uid + n)]))
        self._next_uid += n
        self.object_owns_node = np.concatenate([self.object_owns_node, np.full(n, nodes is None)])
        self.material_rows = np.concatenate([self.material_rows, rows])
        self._add_texset(new_set)
        self.texset_ids = np.concatenate([self.texset_ids, np.full(n, texset, np.int32)])
        self.objects_version += 1
        return np.arange(start, start + n)

    # -- removal --------------------------------------------------------------------------
    def remove(self, objects) -> np.ndarray:
        """Remove objects (row indices ≥ 0, a slice or a mask); the rows after them move down. The nodes the scene made
        for them (``add`` / ``add_instances`` without ``node(s)=``) go too where nothing else hangs on
        them (no other object, no child node); others stay as transforms — a node given with
        ``node=`` (a glTF asset's, your own) is never freed here. Meshes and texture sets no object
        uses any more leave ``scene.meshes`` / ``texture_sets`` (the others renumbered). Returns, for
        every old row, its new index (−1: removed) — to update indices you keep."""
        idx = self._object_indices(objects)
        nodes = self.object_nodes[idx[self.object_owns_node[idx]]]
        remap = self._drop_objects(idx)
        # with the nodes kept earlier only for their children (a parent removed before its child)
        kept = self._kept_nodes[self.tree.alive[self._kept_nodes]
                                & (self.tree.generations[self._kept_nodes] == self._kept_generations)]
        nodes = np.unique(np.concatenate([nodes, kept]))
        shared = nodes[np.isin(nodes, self.object_nodes)]  # another object hangs on it (given node=): later
        nodes = nodes[~np.isin(nodes, self.object_nodes)]  # nodes no other object uses
        free = nodes
        if len(free):
            # and without children, other than nodes freed with them (a parent removed with its child)
            alive = np.flatnonzero(self.tree.alive)
            while len(free):
                kept_children = alive[~np.isin(alive, free)]
                ok = ~np.isin(free, self.tree.parents[kept_children])
                if ok.all():
                    break
                free = free[ok]
        held = np.concatenate([nodes[~np.isin(nodes, free)], shared])  # the scene's, kept for children or objects
        self._kept_nodes, self._kept_generations = held, self.tree.generations[held].copy()
        if len(free):
            self.tree.remove(free)
        return remap

    def remove_nodes(self, nodes) -> np.ndarray:
        """Remove tree nodes with their descendants (SceneTree.remove) and every object attached to
        any of them. Returns, for every old object row, its new index (−1: removed)."""
        sub = self.tree.subtree(nodes)
        remap = self._drop_objects(np.flatnonzero(np.isin(self.object_nodes, sub)))
        self.tree.remove(sub)
        self.remove(np.zeros(0, np.int64))  # the scene's nodes kept only for a child removed here go too
        return remap

    def _object_rows(self, objects):
        """``objects`` (an index, indices, a slice or a mask) checked against the object count."""
        if isinstance(objects, slice):
            return objects
        idx = np.asarray(objects)
        if idx.size == 0:
            return idx.astype(np.int64)
        if idx.dtype == np.bool_:
            if idx.shape != (self.object_count,):
                raise ParameterError(f"an object mask needs {self.object_count} entries, got shape {idx.shape}")
            return idx
        if not np.issubdtype(idx.dtype, np.integer):
            raise ParameterError(f"objects must be integer object indices, got dtype {idx.dtype}")
        if idx.min() < -self.object_count or idx.max() >= self.object_count:
            bad = idx[(idx < -self.object_count) | (idx >= self.object_count)].reshape(-1)
            raise ParameterError(f"objects {bad[:5].tolist()} are not objects of this scene "
                                 f"(it has {self.object_count})")
        return idx

    def _object_indices(self, objects) -> np.ndarray:
        """``remove``'s objects as sorted unique rows: indices ≥ 0, a slice or a mask (as ``move``
        takes them, found in review: a mask and a slice had been refused as "dtype bool / object")."""
        n = self.object_count
        if isinstance(objects, slice):
            return np.arange(n)[objects]
        idx = np.asarray(objects)
        if idx.dtype == np.bool_ and idx.size:
            if idx.shape != (n,):
                raise ParameterError(f"an object mask needs {n} entries, got shape {idx.shape}")
            return np.flatnonzero(idx)
        idx = idx.reshape(-1)
        if idx.size and not np.issubdtype(idx.dtype, np.integer):
            raise ParameterError(f"objects must be integer object indices (≥ 0), a slice or a mask, got {objects!r}")
        idx = idx.astype(np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            # (negative indices too, though move takes them from the end: −1 is the removed rows'
            # mark in the map remove returns, and a kept index updated with it must not remove the
            # last object — found in review when remove had taken them from the end)
            bad = idx[(idx < 0) | (idx >= n)]
            raise ParameterError(f"objects {bad[:5].tolist()} are not objects of this scene "
                                 f"(it has {n}{'; −1 marks a removed row' if (bad < 0).any() else ''})")
        return np.unique(idx)

    def _drop_objects(self, idx: np.ndarray) -> np.ndarray:
        keep = np.ones(self.object_count, bool)
        keep[idx] = False
        remap = np.full(self.object_count, -1, np.int64)
        remap[keep] = np.arange(int(keep.sum()))
        if len(idx):
            self.mesh_ids = self.mesh_ids[keep]
            self.object_nodes = self.object_nodes[keep]
            self.object_uids = _readonly(self.object_uids[keep])
            self.object_owns_node = self.object_owns_node[keep]
            self.material_rows = self.material_rows[keep]
            self.texset_ids = self.texset_ids[keep]
            self._forget_unused()
            self.objects_version += 1
        return remap

    def _forget_unused(self) -> None:
        """Drop the meshes and texture sets no object uses any more (and renumber the others): a
        scene that adds and removes objects of new meshes or textures keeps — and the renderer
        uploads — only what it draws."""
        used = np.zeros(len(self.meshes), bool)
        used[self.mesh_ids] = True
        if not used.all():
            self.mesh_ids = (np.cumsum(used) - 1)[self.mesh_ids].astype(np.int32)
            self.meshes = [m for m, u in zip(self.meshes, used) if u]
            self._mesh_index = {id(m): i for i, m in enumerate(self.meshes)}
            self.mesh_list_version += 1
        used = np.zeros(len(self.texture_sets), bool)
        used[0] = True  # the untextured set
        used[self.texset_ids] = True
        if not used.all():
            self.texset_ids = (np.cumsum(used) - 1)[self.texset_ids].astype(np.int32)
            self.texture_sets = [m for m, u in zip(self.texture_sets, used) if u]
            self._texset_index = {m.texture_key(versions=False): i for i, m in enumerate(self.texture_sets)
                                  if m is not None}

    def _refuse_removing_carriers(self, nodes: np.ndarray) -> None:
        """SceneTree.removal_guard: nodes carrying objects go through remove / remove_nodes, so
        no object is left on a removed (or later reused) node."""
        carried = np.flatnonzero(np.isin(self.object_nodes, nodes))
        if len(carried):
            raise ParameterError(f"nodes carrying objects {carried[:5].tolist()}{' …' if len(carried) > 5 else ''} "
                                 "cannot be removed from the tree alone: use scene.remove_nodes(nodes), which "
                                 "removes their objects too, or scene.remove(objects) first")


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _removal_guard(scene_ref):
    """The tree's removal guard of a Scene, through a weak reference: the tree holding the
    Scene's bound method was a reference cycle (Scene → tree → method → Scene) that kept each
    dropped scene's meshes and textures alive until Python's cycle collector ran."""
    def guard(nodes: np.ndarray) -> None:
        scene = scene_ref()
        if scene is not None:
            scene._refuse_removing_carriers(nodes)
    return guard


def _is_root(parent) -> bool:
    """``parent`` left at its default (−1, no parent)."""
    return is_integer(parent) and parent == -1


def _row_count(values, width: int) -> int:
    """Rows of an add_instances part: a scalar or one (width,) row counts once; else its length
    (the tree checks the shapes)."""
    v = np.asarray(values)
    if v.ndim == 0 or v.shape == (width,):
        return 1
    return len(v)


def node_frames(world: np.ndarray) -> tuple:
    """Positions, forward (−Z) and up (+Y) unit directions of (N, 4, 4) world matrices with their
    scale ignored (glTF's cameras and lights), and whether each has an orientation at all. An axis
    scaled to zero is rebuilt from the other two (z = x × y, y = z × x), so a node flattened along
    one axis still points; with two or three axes at zero it does not (``oriented`` False)."""
    world = np.asarray(world, np.float64).reshape(-1, 4, 4)
    c = world[:, :3, :3]
    with np.errstate(all="ignore"):
        n = np.linalg.norm(c, axis=1)  # (N, 3) column lengths
        tiny = ~(n > 1e-12 * np.maximum(n.max(axis=1, keepdims=True), 1e-300))
        z = np.where(tiny[:, 2:3], np.cross(c[:, :, 0], c[:, :, 1]), c[:, :, 2])
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        y = np.where(tiny[:, 1:2], np.cross(z, c[:, :, 0]), c[:, :, 1])
        y -= np.sum(y * z, axis=1, keepdims=True) * z  # up ⟂ forward (a sheared node)
        y /= np.linalg.norm(y, axis=1, keepdims=True)
        oriented = (tiny.sum(axis=1) <= 1) & np.isfinite(z).all(axis=1) & np.isfinite(y).all(axis=1)
    return world[:, :3, 3].copy(), -z, y, oriented


def _inverses(m: np.ndarray) -> np.ndarray:
    """(N, 4, 4) inverses in one batch; the pseudo-inverses where one is singular (a scale-0 node
    hides what hangs on it: any finite palette then draws the same squashed points)."""
    try:
        return np.linalg.inv(m)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(m)


def _check_mesh(mesh) -> None:
    if not isinstance(mesh, Mesh):
        raise ParameterError(f"objects need a prepass Mesh (prepass.geometry.box(), uv_sphere(), a glTF "
                             f"primitive's mesh, or Mesh(positions, …)), got {type(mesh).__name__}")


def _radiance(value, name):
    try:
        a = real_array(value, name).reshape(-1)
    except ParameterError:
        a = np.zeros(0)
    if a.shape != (3,) or not np.isfinite(a).all() or (a < 0).any() or (a > np.finfo(np.float32).max).any():
        raise ParameterError(f"{name} must be three non-negative numbers (radiance in cd/m², within float32), "
                             f"got {value!r}")
    return a
