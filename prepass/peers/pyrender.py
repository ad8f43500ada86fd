"""pyrender (OpenGL) as a benchmark peer, headless through EGL (or OSMesa).

``PYOPENGL_PLATFORM`` is set to ``egl`` unless the environment already chose a platform
(``osmesa`` works where libosmesa6 is installed); it must be set before OpenGL is imported, so
this module sets it on the first measurement. Every frame is ``OffscreenRenderer.render(scene)``,
which draws and reads back the colour *and* the depth buffer (pyrender always reads both).

The same scene as far as pyrender allows — read the figures with these differences in mind:

* pyrender shades with AT MOST 4 LIGHTS PER TYPE (``pyrender.constants.MAX_N_LIGHTS``): with more,
  it sorts the lights by distance to each mesh node (in Python) and uses the 4 nearest; the
  record's ``extra.lights_used`` says how many it shaded;
* point lights ignore ``range`` (pure 1/d² falloff); materials are metallic-roughness PBR
  (``baseColorFactor`` = albedo, metallic 0, roughness = (2/(power+2))^¼, the usual Blinn-Phong
  mapping), not Blinn-Phong;
* its offscreen framebuffer is 4× multisampled (fixed in pyrender), then resolved;
* objects with the same mesh and material become one instanced mesh (``poses``), its fastest form.
"""

from __future__ import annotations

import math
import os

import numpy as np

from . import BasePeer

MAX_LIGHTS_PER_TYPE = 4


def _gl_pose_looking(direction) -> np.ndarray:
    """A pose whose −Z axis is ``direction`` (pyrender lights shine along their −Z)."""
    from ..scene.camera import look_at

    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    return np.linalg.inv(look_at(np.zeros(3), d, up))


class PyrenderPeer(BasePeer):
    name = "pyrender"

    def __init__(self, adapter_info: dict | None = None):
        super().__init__(adapter_info)
        self._pr = None
        self._renderer = None
        self._size = None

    def _setup(self, size) -> None:
        if self._pr is None:
            os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
            import pyrender

            self._pr = pyrender
        if self._size != tuple(size):
            if self._renderer is not None:
                self._renderer.delete()
            self._renderer = self._pr.OffscreenRenderer(int(size[0]), int(size[1]))
            self._size = tuple(size)
            try:
                from OpenGL import GL

                v = GL.glGetString(GL.GL_RENDERER)
                ver = GL.glGetString(GL.GL_VERSION)
                self.adapter = (f"{v.decode() if v else '?'} (OpenGL {ver.decode() if ver else '?'}, "
                                f"{os.environ.get('PYOPENGL_PLATFORM')})")
            except Exception:  # pragma: no cover
                self.adapter = f"OpenGL ({os.environ.get('PYOPENGL_PLATFORM')})"

    def notes(self, scene) -> dict:
        c = scene.lights.counts
        return {**super().notes(scene), "lights_used": {k: min(v, MAX_LIGHTS_PER_TYPE) for k, v in c.items()},
                "note": "pyrender shades at most 4 lights per type; 4x MSAA; depth read back too"}

    def build(self, scene, size):
        self._setup(size)
        pr = self._pr
        exp = scene.exposure
        ps = pr.Scene(ambient_light=np.clip(np.asarray(scene.ambient) * exp, 0, None).tolist(),
                      bg_color=np.r_[np.clip(np.asarray(scene.background) * exp, 0, 1), 1.0].tolist())
        if scene.object_count:
            keys = np.concatenate([scene.mesh_ids[:, None].astype(np.float64), scene.albedo, scene.specular,
                                   scene.power[:, None]], axis=1)
            uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
            inverse = inverse.reshape(-1)
            for gi, key in enumerate(uniq):
                rows = np.flatnonzero(inverse == gi)
                m = scene.meshes[int(key[0])]
                mat = pr.MetallicRoughnessMaterial(
                    baseColorFactor=[float(key[1]), float(key[2]), float(key[3]), 1.0], metallicFactor=0.0,
                    roughnessFactor=float((2.0 / (key[7] + 2.0)) ** 0.25))
                pos, nrm, _ = m.posed()  # a skinned mesh as drawn (skinned here on the CPU)
                prim = pr.Primitive(positions=pos, normals=nrm, texcoord_0=m.uvs,
                                    indices=m.indices.reshape(-1, 3), material=mat,
                                    poses=scene.world[rows] if len(rows) > 1 else None)
                node_pose = scene.world[rows[0]] if len(rows) == 1 else np.eye(4)
                ps.add(pr.Mesh([prim]), pose=node_pose)
        L = scene.lights
        d = L.directional
        for i in range(len(d["intensity"])):
            ps.add(pr.DirectionalLight(color=d["color"][i], intensity=float(d["intensity"][i]) * exp),
                   pose=_gl_pose_looking(d["direction"][i]))
        p = L.point
        for i in range(len(p["intensity"])):
            pose = np.eye(4)
            pose[:3, 3] = p["position"][i]
            ps.add(pr.PointLight(color=p["color"][i], intensity=float(p["intensity"][i]) * exp,
                                 range=float(p["range"][i])), pose=pose)
        sp = L.spot
        for i in range(len(sp["intensity"])):
            pose = _gl_pose_looking(sp["direction"][i])
            pose[:3, 3] = sp["position"][i]
            ps.add(pr.SpotLight(color=sp["color"][i], intensity=float(sp["intensity"][i]) * exp,
                                range=float(sp["range"][i]), innerConeAngle=math.acos(float(sp["cos_inner"][i])),
                                outerConeAngle=math.acos(float(sp["cos_outer"][i]))), pose=pose)
        cam = scene.camera
        ps.add(pr.PerspectiveCamera(yfov=math.radians(cam.fov_y_deg(size[0] / size[1])), znear=float(cam.near),
                                    aspectRatio=size[0] / size[1]), pose=np.linalg.inv(cam.view_matrix()))
        return ps

    def frame_function(self, scene, size):
        ps = self.build(scene, size)
        r = self._renderer

        def frame():
            color, _depth = r.render(ps)
            return color

        return frame

    def close(self) -> None:
        if self._renderer is not None:
            try:
                self._renderer.delete()
            except Exception:  # pragma: no cover
                pass
        self._renderer = None
        self._size = None
