"""The interactive viewer (``prepass view``): a window (rendercanvas) showing a scene rendered by the
engine, with orbit/pan/zoom/fly controls (viewer/input.py), an immediate-mode panel for the
renderer, debug views, the physical camera and glTF animation (viewer/ui.py), and the
init → update → render → quit lifecycle:

    viewer = Viewer(scene_file)        # init: the engine renderer, the canvas, the UI
    viewer.update(dt)                  # input and animation advance the scene
    viewer.render()                    # one frame: engine image → canvas, then the panel
    viewer.run()                       # the window's event loop (update + render per frame) until quit()

Each frame is the same picture ``prepass render`` writes (``api.view_image``: the final colour or a
viewable debug buffer), read back and drawn into the canvas by one full-screen pass — on a CPU
adapter the engine's frame costs far more than that copy. A canvas made elsewhere can be passed in
(the tests use rendercanvas's offscreen canvas: the same code, no window).
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import ParameterError

BLIT = """
@group(0) @binding(0) var t_image: texture_2d<f32>;
@group(0) @binding(1) var s_image: sampler;

struct Out {
    @builtin(position) clip: vec4f,
    @location(0) uv: vec2f,
};

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> Out {
    let xy = vec2f(f32((vi << 1u) & 2u), f32(vi & 2u));  // the full-screen triangle
    return Out(vec4f(xy * 2.0 - 1.0, 0.0, 1.0), vec2f(xy.x, 1.0 - xy.y));
}

@fragment
fn fs_main(in: Out) -> @location(0) vec4f {
    return textureSample(t_image, s_image, in.uv);
}
"""


def _window(size, title):
    """A desktop window (rendercanvas's auto backend: glfw, Qt, …), or a ParameterError that says
    what to do where there is no display."""
    import os
    import sys

    hint = "on a machine without a display use --screenshot PATH, or run under Xvfb (xvfb-run prepass view)"
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ParameterError(f"the viewer needs a display (DISPLAY / WAYLAND_DISPLAY is not set): {hint}")
    try:
        from rendercanvas.auto import RenderCanvas

        return RenderCanvas(size=size, title=title)
    except Exception as exc:  # no GUI toolkit, or one that cannot open a window here
        raise ParameterError(f"cannot open a window ({type(exc).__name__}: {exc}); {hint}") from None


class Viewer:
    def __init__(self, scene_file, renderer: str = "lightprepass", size=None, adapter: str | None = None,
                 msaa: int = 1, canvas=None, ui: bool = True, title: str = "prepass"):
        from ..gpu import get_gpu
        from ..renderers import RENDERERS
        from ..scene.camera import CAMERA_MODELS
        from .input import OrbitControls

        if renderer not in RENDERERS:
            raise ParameterError(f"renderer must be one of {', '.join(RENDERERS)}, got {renderer!r}")
        self.scene_file = scene_file
        self.scene = scene_file.scene
        self.animations = getattr(scene_file, "animations", None)
        self.camera_models = {**CAMERA_MODELS, **(getattr(scene_file, "camera_models", None) or {})}
        self.renderer_name, self.msaa, self.adapter = renderer, int(msaa), adapter
        self.view = "color"
        self.animation, self.time, self.playing = None, 0.0, False  # None: the file's rest pose
        self.stats: dict = {}
        self.gpu = get_gpu(adapter or "auto")
        if canvas is None:
            canvas = _window(tuple(size or scene_file.size), title)
        self.canvas = canvas
        self.context = canvas.get_wgpu_context()
        fmt = self.context.get_preferred_format(self.gpu.adapter)
        self.format = fmt.replace("-srgb", "")  # the engine's picture is sRGB-encoded already
        self.context.configure(device=self.gpu.device, format=self.format)
        self.controls = OrbitControls.from_camera(self.scene.camera)
        self._texture = None
        self._pipeline = self._bind_group = None
        self._last = None
        self.imgui = None
        if ui:
            from wgpu.utils.imgui import ImguiRenderer

            from . import ui as panel

            self.imgui = ImguiRenderer(self.gpu.device, canvas, self.format)
            self.imgui.set_gui(lambda: panel.build(self))
        canvas.add_event_handler(self._on_event, "pointer_down", "pointer_move", "pointer_up", "wheel",
                                 "key_down", "key_up")
        canvas.request_draw(self._frame)

    # -- state ----------------------------------------------------------------------------------
    @property
    def size(self) -> tuple[int, int]:
        w, h = self.canvas.get_physical_size()
        return max(int(w), 1), max(int(h), 1)

    def set(self, **changes) -> None:
        """Change what the next frame shows: renderer, msaa, view, animation, time, playing, or camera
        settings (camera_model, aperture, shutter, iso, focal_length_mm, focus_distance)."""
        from ..api import VIEWS, with_camera
        from ..renderers import RENDERERS

        cam = {k: changes.pop(k) for k in ("camera_model", "aperture", "shutter", "iso", "focal_length_mm",
                                           "focus_distance") if k in changes}
        for key, value in changes.items():
            if key == "renderer":
                if value not in RENDERERS:
                    raise ParameterError(f"renderer must be one of {', '.join(RENDERERS)}, got {value!r}")
                self.renderer_name = value
                if value == "deferred":
                    self.msaa = 1
            elif key == "msaa":
                if value not in (1, 4):
                    raise ParameterError(f"msaa must be 1 or 4, got {value!r}")
                self.msaa = int(value)
            elif key == "view":
                if value not in VIEWS:
                    raise ParameterError(f"view must be one of {', '.join(VIEWS)}, got {value!r}")
                self.view = value
            elif key == "animation":
                if self.animations is None:
                    raise ParameterError("the scene has no animations (only glTF models do)")
                self.animation = None if value is None else self.animations.index(value)
            elif key == "time":
                self.time = float(value)
            elif key == "playing":
                self.playing = bool(value)
            else:
                raise ParameterError(f"viewer setting {key!r} is unknown")
        if cam:
            model = cam.pop("camera_model", None)
            with_camera(self.scene, model, self.camera_models, **cam)
        self.canvas.request_draw()

    # -- lifecycle ------------------------------------------------------------------------------
    def update(self, dt: float) -> None:
        """Advance by ``dt`` seconds: flying keys, a playing animation, the camera from the controls."""
        self.controls.fly(dt)
        if self.animations is not None and self.animation is None and self.animations.current is not None:
            self.animations.rest()
        if self.animations is not None and self.animation is not None:
            if self.playing:
                self.time = (self.time + dt) % max(self.animations.duration(self.animation), 1e-6)
            if self.playing or (self.animation, self.time) != (self.animations.current, self.animations.time):
                self.animations.pose(self.animation, self.time)
        self.controls.apply(self.scene.camera)

    def picture(self) -> np.ndarray:
        """The engine's picture of the current state at the canvas size (RGBA or RGB uint8)."""
        from ..api import view_image

        t0 = time.perf_counter()
        img, result = view_image(self.scene, self.size, self.renderer_name, self.view, self.adapter, self.msaa)
        self.stats = {"frame_ms": (time.perf_counter() - t0) * 1e3, "gpu_ms": result.stats.get("gpu_ms")}
        return img

    def render(self) -> None:
        """One frame into the canvas: the engine's picture, then the panel."""
        import wgpu

        img = np.ascontiguousarray(self.picture())
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        if img.shape[2] == 3:
            img = np.concatenate([img, np.full(img.shape[:2] + (1,), 255, np.uint8)], axis=2)
        h, w = img.shape[:2]
        dev = self.gpu.device
        if self._texture is None or self._texture.size[:2] != (w, h):
            self._texture = dev.create_texture(size=(w, h, 1), format="rgba8unorm",
                                               usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
            self._bind_group = None
        dev.queue.write_texture({"texture": self._texture}, img, {"bytes_per_row": 4 * w, "rows_per_image": h},
                                (w, h, 1))
        if self._pipeline is None:
            module = dev.create_shader_module(code=BLIT)
            self._pipeline = dev.create_render_pipeline(
                layout="auto", vertex={"module": module, "entry_point": "vs_main"},
                fragment={"module": module, "entry_point": "fs_main", "targets": [{"format": self.format}]},
                primitive={"topology": "triangle-list"})
            # pictures at the canvas size map texel to pixel; the shadow atlas is scaled to fit
            self._sampler = dev.create_sampler(mag_filter="nearest", min_filter="linear")
        if self._bind_group is None:
            self._bind_group = dev.create_bind_group(layout=self._pipeline.get_bind_group_layout(0), entries=[
                {"binding": 0, "resource": self._texture.create_view()}, {"binding": 1, "resource": self._sampler}])
        enc = dev.create_command_encoder()
        rp = enc.begin_render_pass(color_attachments=[{
            "view": self.context.get_current_texture().create_view(), "load_op": "clear", "store_op": "store",
            "clear_value": (0, 0, 0, 1)}])
        rp.set_pipeline(self._pipeline)
        rp.set_bind_group(0, self._bind_group)
        rp.draw(3, 1, 0, 0)
        rp.end()
        dev.queue.submit([enc.finish()])
        if self.imgui is not None:
            self.imgui.render()

    def _frame(self) -> None:
        now = time.perf_counter()
        dt = 0.0 if self._last is None else now - self._last
        self._last = now
        self.update(dt)
        self.render()
        if self.playing or self.controls._keys:
            self.canvas.request_draw()  # keep drawing while something moves on its own

    def _on_event(self, event: dict) -> None:
        if event.get("stop_propagation"):  # the panel took it
            return
        cam = self.scene.camera
        if self.controls.handle(event, float(cam.fov_deg), self.size[1]):
            self.canvas.request_draw()
        if event.get("event_type") == "key_down" and event.get("key") == "Escape":
            self.quit()

    def run(self) -> None:
        """The window's event loop, until the window closes or quit()."""
        from rendercanvas.auto import loop

        loop.run()

    def quit(self) -> None:
        self.canvas.close()
