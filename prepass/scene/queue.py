"""RenderQueue (foundation form): objects sorted by mesh, runs drawn as instanced draws.

``build_draws(mesh_ids)`` returns the object order (a stable argsort by mesh)
and one (mesh_id, first_instance, instance_count) row per run of equal
meshes — computed with numpy, no per-object Python. The instance buffer is
written in this order so every run is a contiguous range of instances.
"""

from __future__ import annotations

import numpy as np


def build_draws(mesh_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mesh_ids = np.asarray(mesh_ids)
    order = np.argsort(mesh_ids, kind="stable")
    if len(order) == 0:
        return order, np.zeros((0, 3), np.int64)
    sorted_ids = mesh_ids[order]
    starts = np.flatnonzero(np.r_[True, sorted_ids[1:] != sorted_ids[:-1]])
    counts = np.diff(np.r_[starts, len(sorted_ids)])
    draws = np.stack([sorted_ids[starts], starts, counts], axis=1).astype(np.int64)
    return order, draws
