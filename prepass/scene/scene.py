"""Scene: objects, lights and camera, held in numpy arrays (DESIGN §3).

Objects are rows: ``mesh_id`` (index into ``meshes``), a 4×4 world matrix, a
packed material row (``material_rows``, see scene/materials.py: albedo,
specular, power, model, roughness, …; per-object overridable) and
``texset_id`` (index into ``texture_sets``: the textured materials; 0 is the
untextured set). Nothing per frame loops over objects in Python: renderers
pack these arrays into one instance buffer and draw runs of equal
(texture set, mesh) instanced.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from .camera import Camera
from .lights import LightSet
from .materials import MATERIAL_FLOATS, Material
from .mesh import Mesh


def trs_matrix(position=(0, 0, 0), rotation_deg=(0, 0, 0), scale=1.0) -> np.ndarray:
    """4×4 matrix T·R·S; rotation is XYZ Euler in degrees applied X first (R = Rz·Ry·Rx)."""
    p = np.asarray(position, dtype=np.float64).reshape(3)
    rx, ry, rz = np.radians(np.asarray(rotation_deg, dtype=np.float64).reshape(3))
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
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


class Scene:
    def __init__(self, ambient=(0.0, 0.0, 0.0), background=(0.0, 0.0, 0.0), ev100: float = 0.0,
                 camera: Camera | None = None):
        self.ambient = _radiance(ambient, "ambient")
        self.background = _radiance(background, "background")
        if not np.isfinite(ev100):
            raise ParameterError("ev100 must be finite")
        self.ev100 = float(ev100)
        self.camera = camera or Camera()
        self.lights = LightSet()
        self.meshes: list[Mesh] = []
        self._mesh_index: dict[int, int] = {}
        self.mesh_ids = np.zeros(0, np.int32)
        self.world = np.zeros((0, 4, 4), np.float64)
        self.material_rows = np.zeros((0, MATERIAL_FLOATS), np.float32)
        self.texset_ids = np.zeros(0, np.int32)
        self.texture_sets: list[Material | None] = [None]  # 0: untextured
        self._texset_index: dict = {}

    # per-object material columns (views into material_rows)
    @property
    def albedo(self) -> np.ndarray:
        return self.material_rows[:, 0:3]

    @property
    def specular(self) -> np.ndarray:
        return self.material_rows[:, 4:7]

    @property
    def power(self) -> np.ndarray:
        return self.material_rows[:, 7]

    def texset_id(self, material: Material) -> int:
        if not material.textured:
            return 0
        key = material.texture_key()
        if key not in self._texset_index:
            self._texset_index[key] = len(self.texture_sets)
            self.texture_sets.append(material)
        return self._texset_index[key]

    @property
    def exposure(self) -> float:
        """Exposure scale 1/(1.2·2^EV100) (Filament's convention)."""
        return 1.0 / (1.2 * 2.0 ** self.ev100)

    @property
    def object_count(self) -> int:
        return len(self.mesh_ids)

    def mesh_id(self, mesh: Mesh) -> int:
        key = id(mesh)
        if key not in self._mesh_index:
            mesh.validate_finite()
            self._mesh_index[key] = len(self.meshes)
            self.meshes.append(mesh)
        return self._mesh_index[key]

    def add(self, mesh: Mesh, material: Material | None = None, position=(0, 0, 0), rotation_deg=(0, 0, 0),
            scale=1.0, matrix=None) -> int:
        """Add one object; returns its row index."""
        material = material or Material()
        world = trs_matrix(position, rotation_deg, scale) if matrix is None else np.asarray(matrix, np.float64)
        return self.add_instances(mesh, world[None], material)[0]

    def add_instances(self, mesh: Mesh, world: np.ndarray, material: Material | None = None,
                      albedo=None, specular=None, power=None) -> np.ndarray:
        """Add many objects of one mesh at once: ``world`` is (N, 4, 4). Returns their row indices."""
        world = np.asarray(world, dtype=np.float64).reshape(-1, 4, 4)
        if not np.isfinite(world).all():
            raise ParameterError("object world matrices must be finite")
        n = len(world)
        material = material or Material()
        rows = np.repeat(material.packed()[None], n, axis=0)
        for sl, v, width, name in ((slice(0, 3), albedo, 3, "albedo"), (slice(4, 7), specular, 3, "specular"),
                                   (slice(7, 8), power, 1, "power")):
            if v is not None:
                v = np.asarray(v, np.float64).reshape(-1, width) if width > 1 else np.asarray(v, np.float64).reshape(-1, 1)
                if len(v) not in (1, n) or not np.isfinite(v).all():
                    raise ParameterError(f"{name} must be finite with one row or {n} rows")
                rows[:, sl] = v
        if power is not None and not ((rows[:, 7] >= 1) & (rows[:, 7] <= 2048)).all():
            raise ParameterError("power must be in [1, 2048]")
        mid = self.mesh_id(mesh)
        start = self.object_count
        self.mesh_ids = np.concatenate([self.mesh_ids, np.full(n, mid, np.int32)])
        self.world = np.concatenate([self.world, world])
        self.material_rows = np.concatenate([self.material_rows, rows])
        self.texset_ids = np.concatenate([self.texset_ids, np.full(n, self.texset_id(material), np.int32)])
        return np.arange(start, start + n)


def _radiance(value, name):
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all() or (a < 0).any():
        raise ParameterError(f"{name} must be three non-negative numbers (radiance in cd/m²), got {value!r}")
    return a
