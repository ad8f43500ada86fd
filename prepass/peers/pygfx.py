"""pygfx 0.17 as a benchmark peer: the same scene, rendered offscreen and read back.

Setup, chosen to give pygfx its fastest comparable form:

* ``rendercanvas.offscreen.OffscreenRenderCanvas(size=(W, H), pixel_ratio=1)``; every frame is
  ``canvas.draw()``, which renders and returns the image as a (H, W, 4) uint8 numpy array
  (the "bitmap" present path: render + copy + readback);
* ``WgpuRenderer(canvas, pixel_scale=1, ppaa="none", pixel_filter="nearest")``: no
  supersampling, no post-process anti-aliasing, a plain blit to the canvas;
* objects with the same mesh and material become ONE ``InstancedMesh`` (one draw call), like
  prepass's own instancing; ``MeshPhongMaterial`` with the same albedo (as ``color``), specular
  colour and shininess (= Blinn-Phong power), ``side="front"`` (back faces culled as in prepass);
* lights: ``PointLight(distance=range, decay=2)`` — pygfx's falloff with a cutoff distance is the
  same curve as prepass's, ``clamp(1 − (d/range)⁴)² / d²`` — ``SpotLight`` likewise,
  ``DirectionalLight``, ``AmbientLight`` (intensity π·ambient: pygfx divides irradiance by π);
  intensities are multiplied by the scene's exposure because pygfx has no exposure setting;
* the camera: ``PerspectiveCamera(fov', W/H)`` whose matrix is the inverse of prepass's view
  matrix; pygfx applies its fov to the mean of width and height, so
  ``tan(fov'/2) = tan(fov_y/2)·(1 + W/H)/2`` gives prepass's vertical field of view.

pygfx keeps every light of the scene in uniform buffers and a shadow-map texture array; on
lavapipe it fails to create ≥ 86 point lights ("Not enough memory left"); the benchmark records
that error for the count and goes on.
"""

from __future__ import annotations

import math

import numpy as np

from . import BasePeer


def _describe(info) -> str:
    return f"{info.get('device')} ({info.get('backend_type')}, {info.get('adapter_type')}, {info.get('description')})"


def _physical(gfx, rgb):
    """(pygfx Color from linear rgb clipped to [0, 1], scale that was divided out)."""
    c = np.asarray(rgb, np.float64)
    m = float(c.max()) if c.size else 0.0
    scale = m if m > 1.0 else 1.0
    c = np.clip(c / scale, 0.0, 1.0)
    return gfx.Color.from_physical(float(c[0]), float(c[1]), float(c[2])), scale


class PygfxPeer(BasePeer):
    name = "pygfx"

    def __init__(self, adapter_info: dict | None = None):
        super().__init__(adapter_info)
        self._canvas = None
        self._renderer = None
        self._size = None
        self._gfx = None

    # -- engine --------------------------------------------------------------------------------
    def _setup(self, size) -> None:
        if self._gfx is None:
            from ..gpu.device import _quiet_mesa_env

            _quiet_mesa_env()
            import pygfx as gfx
            import wgpu

            self._gfx = gfx
            want = self.adapter_info
            if want:  # use the same adapter as prepass (pygfx would otherwise pick "high-performance")
                try:
                    for a in wgpu.gpu.enumerate_adapters_sync():
                        i = a.info
                        if (i.get("device"), i.get("backend_type")) == (want.get("device"), want.get("backend_type")):
                            gfx.renderers.wgpu.select_adapter(a)
                            break
                except Exception:  # already initialised, or no match: keep pygfx's own choice
                    pass
        gfx = self._gfx
        if self._size != tuple(size):
            from rendercanvas.offscreen import OffscreenRenderCanvas

            self._canvas = OffscreenRenderCanvas(size=(int(size[0]), int(size[1])), pixel_ratio=1.0)
            self._renderer = gfx.WgpuRenderer(self._canvas, pixel_scale=1, ppaa="none", pixel_filter="nearest",
                                              show_fps=False, enable_events=False)
            self._size = tuple(size)
            self.adapter = _describe(gfx.renderers.wgpu.get_shared().adapter.info)

    def build(self, scene, size):
        """(pygfx Scene, camera) equivalent to the prepass ``scene``."""
        self._setup(size)
        gfx = self._gfx
        root = gfx.Scene()
        self._objects = []  # (pygfx object, prepass object rows) for sync()
        exp = scene.exposure
        if scene.object_count:
            keys = np.concatenate([scene.mesh_ids[:, None].astype(np.float64), scene.albedo, scene.specular,
                                   scene.power[:, None]], axis=1)
            uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
            inverse = inverse.reshape(-1)
            geoms = {}
            for gi, key in enumerate(uniq):
                rows = np.flatnonzero(inverse == gi)
                mid = int(key[0])
                if mid not in geoms:
                    m = scene.meshes[mid]
                    pos, nrm, _ = m.posed()  # a skinned mesh as drawn (skinned here on the CPU)
                    geoms[mid] = gfx.Geometry(indices=m.indices.reshape(-1, 3).astype(np.int32),
                                              positions=pos.astype(np.float32),
                                              normals=nrm.astype(np.float32),
                                              texcoords=m.uvs.astype(np.float32))
                color, _ = _physical(gfx, key[1:4])
                spec, _ = _physical(gfx, key[4:7])
                mat = gfx.MeshPhongMaterial(color=color, specular=spec, shininess=float(key[7]), side="front")
                if len(rows) == 1:
                    ob = gfx.Mesh(geoms[mid], mat)
                    ob.local.matrix = scene.world[rows[0]]
                    self._objects.append((ob, rows))
                else:
                    ob = gfx.InstancedMesh(geoms[mid], mat, len(rows))
                    ob.instance_buffer.data["matrix"][:] = scene.world[rows].transpose(0, 2, 1).astype(np.float32)
                    ob.instance_buffer.update_full()
                    self._objects.append((ob, rows))
                root.add(ob)
        amb = np.asarray(scene.ambient, np.float64) * exp * math.pi
        if amb.max() > 0:
            c, s = _physical(gfx, amb)
            root.add(gfx.AmbientLight(c, s))
        else:
            root.add(gfx.AmbientLight("#000000", 0.0))
        bg = np.clip(np.asarray(scene.background, np.float64) * exp, 0.0, 1.0)
        if bg.max() > 0:
            root.add(gfx.Background.from_color(gfx.Color.from_physical(*map(float, bg))))
        L = scene.lights
        d = L.directional
        for i in range(len(d["intensity"])):
            c, s = _physical(gfx, d["color"][i])
            light = gfx.DirectionalLight(c, float(d["intensity"][i]) * exp * s)
            light.local.position = tuple(-d["direction"][i])
            light.target.local.position = (0.0, 0.0, 0.0)
            root.add(light)
        p = L.point
        for i in range(len(p["intensity"])):
            c, s = _physical(gfx, p["color"][i])
            light = gfx.PointLight(c, float(p["intensity"][i]) * exp * s, distance=float(p["range"][i]), decay=2.0)
            light.local.position = tuple(map(float, p["position"][i]))
            root.add(light)
        sp = L.spot
        for i in range(len(sp["intensity"])):
            c, s = _physical(gfx, sp["color"][i])
            outer = math.acos(float(sp["cos_outer"][i]))
            inner = math.acos(float(sp["cos_inner"][i]))
            light = gfx.SpotLight(c, float(sp["intensity"][i]) * exp * s, distance=float(sp["range"][i]), decay=2.0,
                                  angle=outer, penumbra=max(0.0, min(1.0, 1.0 - inner / outer)))
            light.local.position = tuple(map(float, sp["position"][i]))
            light.target.local.position = tuple(map(float, sp["position"][i] + sp["direction"][i]))
            root.add(light)
        cam_src = scene.camera
        aspect = size[0] / size[1]
        # pygfx applies fov to the mean of width and height: tan(fov'/2) = tan(fov_y/2)·(1 + aspect)/2
        tan_y = math.tan(math.radians(cam_src.fov_y_deg(aspect)) / 2.0)
        fov = 2.0 * math.degrees(math.atan(tan_y * (1.0 + aspect) / 2.0))
        cam = gfx.PerspectiveCamera(min(fov, 179.0), aspect, maintain_aspect=True,
                                    depth_range=(float(cam_src.near), 10000.0))
        cam.local.matrix = np.linalg.inv(cam_src.view_matrix())
        return root, cam

    def sync(self, scene) -> None:
        """Moving objects in pygfx's fastest form: one array write per InstancedMesh."""
        world = scene.world
        for ob, rows in self._objects:
            if len(rows) == 1 and not hasattr(ob, "instance_buffer"):
                ob.local.matrix = world[rows[0]]
            else:
                ob.instance_buffer.data["matrix"][:] = world[rows].transpose(0, 2, 1).astype(np.float32)
                ob.instance_buffer.update_full()

    def frame_function(self, scene, size):
        root, cam = self.build(scene, size)
        errors: list[BaseException] = []

        def draw():
            try:
                self._renderer.render(root, cam)
            except Exception as exc:  # rendercanvas would only log it and present the old image
                errors.append(exc)

        self._canvas.request_draw(draw)

        def frame():
            img = self._canvas.draw()
            if errors:
                raise errors[0]
            if img is None or img.shape[:2] != (size[1], size[0]):
                raise RuntimeError(f"pygfx returned no {size[0]}x{size[1]} image (got "
                                   f"{None if img is None else img.shape})")
            return img

        return frame

    def close(self) -> None:
        if self._canvas is not None:
            try:
                self._canvas.close()
            except Exception:  # pragma: no cover
                pass
        self._canvas = self._renderer = None
        self._size = None
