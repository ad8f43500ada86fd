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

from ..checks import is_choice
from ..errors import ParameterError
from ..passes.material import check_msaa
from ..scene.camera import NEAR_MIN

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


def _camera_pose(camera) -> tuple:
    return tuple(np.asarray(camera.position).tolist() + np.asarray(camera.target).tolist()
                 + np.asarray(camera.up).tolist())


def _fit(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``img`` (RGB or RGBA uint8) as an RGBA picture of exactly ``size``: as it is when it has that
    size, else scaled to fit inside it (aspect kept, box-filtered) on black."""
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    if img.shape[2] == 3:
        img = np.concatenate([img, np.full(img.shape[:2] + (1,), 255, np.uint8)], axis=2)
    w, h = size
    if img.shape[:2] == (h, w):
        return np.ascontiguousarray(img)
    from PIL import Image

    k = min(w / img.shape[1], h / img.shape[0])
    fw, fh = max(1, round(img.shape[1] * k)), max(1, round(img.shape[0] * k))
    small = np.asarray(Image.fromarray(img).resize((fw, fh), Image.BOX))
    out = np.zeros((h, w, 4), np.uint8)
    out[..., 3] = 255
    y0, x0 = (h - fh) // 2, (w - fw) // 2
    out[y0:y0 + fh, x0:x0 + fw] = small
    return out


def _window(size, title):
    """A desktop window (rendercanvas's auto backend: glfw, Qt, …), or a ParameterError that says
    what to do where there is no display."""
    import os
    import sys

    hint = "on a machine without a display use --screenshot PATH, or run under Xvfb (xvfb-run prepass view)"
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ParameterError(f"the viewer needs a display (DISPLAY / WAYLAND_DISPLAY is not set): {hint}")
    try:
        import glfw  # rendercanvas's desktop backend where it is installed: does it reach a display?
    except ImportError:
        glfw = None
    if glfw is not None and not glfw.init():  # (a stale DISPLAY had aborted the process, found in review)
        why = glfw.get_error()[1] if hasattr(glfw, "get_error") else None
        raise ParameterError(f"cannot open a window: GLFW cannot start ({why.decode() if isinstance(why, bytes) else why}); "
                             f"{hint}")
    try:
        from rendercanvas.auto import RenderCanvas

        return RenderCanvas(size=size, title=title)
    except Exception as exc:  # no GUI toolkit, or one that cannot open a window here
        raise ParameterError(f"cannot open a window ({type(exc).__name__}: {exc}); {hint}") from None


#: frames the viewer draws on after its state last changed while auto-exposure adapts
MAX_SETTLE_FRAMES = 240


class Viewer:
    def __init__(self, scene_file, renderer: str | None = None, size=None, adapter: str | None = None,
                 msaa: int | None = None, canvas=None, ui: bool = True, title: str = "prepass",
                 settle: bool = True):
        """Show ``scene_file`` (a SceneFile, or a Scene: the default size, renderer and MSAA) with
        ``renderer`` and ``msaa`` — default: the file's [render] renderer and msaa (found in review:
        the file's renderer had been dropped for lightprepass, which ``prepass view`` had not) —
        in ``canvas`` (default: a window) at ``size`` (default: the file's). ``settle=False``: a
        frame of an unchanged state shows the last picture even where the engine would draw
        another (auto-exposure adapting, motion blur coming to rest) — a screenshot then is
        ``prepass render``'s first frame."""
        from ..gpu import get_gpu
        from ..renderers import RENDERERS
        from ..scene.camera import CAMERA_MODELS
        from .input import OrbitControls

        from ..assets.scenefile import SceneFile
        from ..scene import Scene

        if isinstance(scene_file, Scene):  # a scene built in code: the default size and renderer
            scene_file = SceneFile(scene_file)
        if renderer is None:
            renderer = getattr(scene_file, "renderer", "lightprepass")
        if not isinstance(renderer, str) or renderer not in RENDERERS:
            raise ParameterError(f"renderer must be one of {', '.join(RENDERERS)}, got {renderer!r}")
        if msaa is None:  # the file's, where the renderer has MSAA (deferred: 1, as below)
            msaa = getattr(scene_file, "msaa", 1)
        if not isinstance(getattr(scene_file, "scene", None), Scene):
            raise ParameterError(f"the viewer shows a Scene or a SceneFile (prepass.load_scene_file), got "
                                 f"{type(scene_file).__name__}")
        if canvas is not None and not callable(getattr(canvas, "get_wgpu_context", None)):
            raise ParameterError(f"canvas must be a rendercanvas canvas (with get_wgpu_context), got "
                                 f"{type(canvas).__name__}")
        self.scene_file = scene_file
        self.scene = scene_file.scene
        self.settle = bool(settle)
        self.animations = getattr(scene_file, "animations", None)  # the clip list: the first animated object's
        # every animated glTF object of the file: each plays the chosen clip where it has it (as
        # `prepass render --animation` poses them), the first one's list is the panel's
        players = [p for p in (getattr(scene_file, "players", None) or []) if p is not None]
        self._players = ([self.animations] if self.animations is not None else []) + [
            p for p in players if p is not self.animations]
        self.camera_models = {**CAMERA_MODELS, **(getattr(scene_file, "camera_models", None) or {})}
        self.renderer_name, self.adapter = renderer, adapter
        check_msaa(msaa)
        self.msaa = 1 if renderer == "deferred" else int(msaa)  # deferred has no MSAA
        self._msaa_wanted = int(msaa)  # what a renderer with MSAA draws with again after deferred
        self.view = "color"
        self.animation, self.time, self.playing = None, 0.0, False  # None: the file's rest pose
        self.stats: dict = {}
        self.error = ""  # why the last picture could not be made (shown in the panel), or ""
        self._picture = None  # the last picture, redrawn only when what it shows changed
        self._key = None
        self._settling = False  # the last picture would change if drawn again (motion blur, auto-exposure)
        self._last_ev, self._settle_frames = None, 0  # auto-exposure's EV last frame; frames since a change
        self.gpu = get_gpu(adapter)  # None: PREPASS_ADAPTER or auto, as the engine's renderers choose
        if ui:  # before a window opens (wgpu's ImguiRenderer had raised a bare ModuleNotFoundError)
            try:
                import imgui_bundle  # noqa: F401
            except ImportError:
                raise ParameterError("the viewer's panel needs imgui-bundle: pip install 'prepass[viewer]' "
                                     "(or Viewer(..., ui=False))") from None
        if size is not None:
            from ..renderers.base import check_size

            size = check_size(size)  # (0 × 10 had been an X error that killed the process)
        if canvas is None:
            canvas = _window(tuple(size or scene_file.size), title)
        self.canvas = canvas
        self.context = canvas.get_wgpu_context()
        fmt = self.context.get_preferred_format(self.gpu.adapter)
        self.format = fmt.replace("-srgb", "")  # the engine's picture is sRGB-encoded already
        self.context.configure(device=self.gpu.device, format=self.format)
        self.controls = OrbitControls.from_camera(self.scene.camera)
        self._applied = _camera_pose(self.scene.camera)  # the camera as the controls last left it
        self._near_base()
        self._texture = self._uploaded = None  # the picture's texture and the picture it holds
        self._pipeline = self._bind_group = None
        self._last = None
        self._moving = False  # the last frame kept the viewer moving (playing, a key held)
        self._panel_frames = 0  # frames still to draw for the panel's input (a click: press, release)
        self.imgui = None
        if ui:
            from wgpu.utils.imgui import ImguiRenderer

            from . import ui as panel

            self.imgui = ImguiRenderer(self.gpu.device, canvas, self.format)
            self.imgui.set_gui(lambda: panel.build(self))
        canvas.add_event_handler(self._on_event, "pointer_down", "pointer_move", "pointer_up", "wheel",
                                 "key_down", "key_up")
        # before the panel's handlers (order −99), which stop the events over the panel: a drag ends
        # wherever the button is released, and the panel learns where the pointer is (its hover state
        # is made when a frame is drawn; without the engine's picture, a frame is cheap)
        canvas.add_event_handler(self._before_panel, "pointer_down", "pointer_up", "pointer_move", "wheel",
                                 "key_down", "key_up", order=-100)
        canvas.request_draw(self._frame)

    # -- state ----------------------------------------------------------------------------------
    @property
    def size(self) -> tuple[int, int]:
        w, h = self.canvas.get_physical_size()
        return max(int(w), 1), max(int(h), 1)

    def views(self, renderer: str | None = None, msaa: int | None = None) -> list[str]:
        """The views a renderer and MSAA setting (default: the current ones) can show (a multisampled
        buffer cannot be read back; forward has no G-buffer normals or light buffer, deferred no
        light buffer; the shadow views need lights with shadows in the scene)."""
        from ..api import VIEWS, get_renderer

        r = get_renderer(renderer or self.renderer_name, self.adapter, msaa or self.msaa)
        out = ["color"]
        for v in ("normals", "depth", "lightbuffer"):
            if v in r.SOURCES and r.frame.targets[r.SOURCES[v]].samples == 1:
                out.append(v)
        out.append("ao")  # every renderer computes it from its depth (single-sampled output)
        lights = self.scene.lights  # the shadow views need lights with shadows
        if "depth" in out and lights.shadowed("directional"):
            out.append("cascades")
        if lights.shadowed("point", "spot"):
            out.append("shadowatlas")
        return [v for v in VIEWS if v in out]

    def make_physical(self) -> None:
        """The panel's "physical camera" button: a plain camera, or a lens without the exposure
        triangle (a scene file's ``[camera]`` with lens keys only), becomes a physical camera at the
        same place and field of view (a lens keeps its lens) and the same exposure — the scene's
        ``ev100`` — at a 180° shutter (half the frame interval, film's and video's rule), the ISO
        then the aperture metered to it. Found in review: a plain camera had been given the first
        camera model (another lens and exposure), and a lens metered from ISO 100 had reached a
        16 s shutter that smeared every orbit."""
        from ..scene.camera import CameraModel, PhysicalCamera

        cam = self.scene.camera
        if isinstance(cam, PhysicalCamera) and cam.physical:
            return  # physical already: the sliders set it
        rate = cam.frame_rate if isinstance(cam, PhysicalCamera) else CameraModel(name="default").frame_rate
        self.set(shutter=1.0 / (2.0 * rate))

    def set(self, **changes) -> None:
        """Change what the next frame shows: renderer, msaa, view, animation, time, playing, or camera
        settings (camera_model, aperture, shutter, iso, focal_length_mm, focus_distance), or ambient
        occlusion (ssao: on/off, ssao_radius: metres; the scene's ssao_options), or indirect light
        (ssgi: on/off; the scene's ssgi_options), or the grid both run on (screen_space_resolution:
        "full" or "half"). Everything is checked
        before anything changes (ParameterError naming the setting)."""
        from ..api import VIEWS, with_camera
        from ..renderers import RENDERERS

        cam = {k: changes.pop(k) for k in ("camera_model", "aperture", "shutter", "iso", "focal_length_mm",
                                           "focus_distance") if k in changes}
        unknown = sorted(set(changes) - {"renderer", "msaa", "view", "animation", "time", "playing", "ssao",
                                         "ssao_radius", "ssgi", "screen_space_resolution"})
        if unknown:
            raise ParameterError(f"viewer setting {unknown[0]!r} is unknown")
        renderer = changes.get("renderer", self.renderer_name)
        if not isinstance(renderer, str) or renderer not in RENDERERS:
            raise ParameterError(f"renderer must be one of {', '.join(RENDERERS)}, got {renderer!r}")
        # (as the constructor: True and 4.0 had passed); the samples asked for last, also across a switch to
        # deferred, which has no MSAA (docs/renderers.md: found in a viewer journey, back from deferred at 1)
        wanted = check_msaa(changes["msaa"]) if "msaa" in changes else self._msaa_wanted
        msaa = 1 if renderer == "deferred" else wanted
        view = changes.get("view", self.view)
        if not is_choice(view, VIEWS):
            raise ParameterError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
        animation = self.animation
        if "animation" in changes:
            if self.animations is None:
                raise ParameterError("the scene has no animations (only glTF models do)")
            animation = None if changes["animation"] is None else self.animations.index(changes["animation"])
        t = self.time
        if "time" in changes:
            from ..scene.animation import seconds

            t = seconds(changes["time"])
        if animation is not None and ("time" in changes or "animation" in changes):
            # shown as posed: time mod the clip's duration (the end is the start again), so the
            # panel's slider never stands past the clip's end (another clip, or a time given)
            t = t % max(self.animations.duration(animation), 1e-6)
        for what in ("ssao", "ssgi"):
            if not isinstance(getattr(self.scene, f"{what}_options"), dict):
                raise ParameterError(f"scene.{what}_options must be a dict of {what} options, "
                                     f"got {getattr(self.scene, f'{what}_options')!r}")
        ssao = dict(self.scene.ssao_options)
        if "ssao" in changes:
            ssao["enabled"] = changes["ssao"]
        if "ssao_radius" in changes:
            ssao["radius"] = changes["ssao_radius"]
        ssgi = dict(self.scene.ssgi_options)
        if "screen_space_resolution" in changes:
            from ..passes.ssao import RESOLUTIONS

            grid = changes["screen_space_resolution"]
            if not isinstance(grid, str) or grid not in RESOLUTIONS:
                raise ParameterError(f"screen_space_resolution must be one of {', '.join(RESOLUTIONS)}, got {grid!r}")
            ssao["resolution"] = ssgi["resolution"] = grid
        if "ssao" in changes or "ssao_radius" in changes:
            from ..passes.ssao import SSAOOptions, scene_options

            scene_options(SSAOOptions(), ssao)
        if "playing" in changes and not isinstance(changes["playing"], (bool, np.bool_)):
            raise ParameterError(f"playing must be true or false, got {changes['playing']!r}")
        if changes.get("playing") and animation is None:
            raise ParameterError("playing needs an animation clip: set animation=… (only glTF models have them)")
        if "ssgi" in changes:
            if not isinstance(changes["ssgi"], (bool, np.bool_)):
                raise ParameterError(f"ssgi must be true or false, got {changes['ssgi']!r}")
            ssgi["enabled"] = bool(changes["ssgi"])
        shows = self.views(renderer, msaa)
        if view not in shows:
            if "view" in changes:
                raise ParameterError(f"the {renderer} renderer{' with MSAA 4' if msaa == 4 else ''} cannot show "
                                     f"{view!r}; it shows {', '.join(shows)}")
            view = "color"  # a renderer or MSAA change: back to the final colour
        if cam:  # last check: it changes the scene's camera only when it succeeds
            model = cam.pop("camera_model", None)
            with_camera(self.scene, model, self.camera_models, **cam)
        if (renderer, int(msaa)) != (self.renderer_name, self.msaa):
            from ..api import get_renderer

            get_renderer(renderer, self.adapter, int(msaa)).cut()  # it last drew an older frame
        self.renderer_name, self.msaa, self._msaa_wanted = renderer, int(msaa), int(wanted)
        self.view, self.animation, self.time = view, animation, float(t)
        self.scene.ssao_options, self.scene.ssgi_options = ssao, ssgi
        if "playing" in changes:
            self.playing = bool(changes["playing"])
        if self.animation is None:
            self.playing = False  # the rest pose (or no animations) has nothing to play
        self.canvas.request_draw()

    # -- lifecycle ------------------------------------------------------------------------------
    def update(self, dt: float) -> None:
        """Advance by ``dt`` seconds: flying keys, a playing animation, the camera from the controls."""
        if self.controls._keys:
            self._sync_controls()
        self.controls.fly(dt)
        if self.animations is not None and self.animation is not None and self.playing:
            self.time = (self.time + dt) % max(self.animations.duration(self.animation), 1e-6)
        self._pose_players()
        if self.controls.changed:  # a gesture moved the orbit (else the camera stays as the file or code set it)
            cam = self.scene.camera
            self.controls.apply(cam)
            self._applied = _camera_pose(cam)
            # the near plane shrinks with the orbit distance (a model framed with its near plane half way
            # to it was cut by it as the wheel zoomed in: found in a viewer journey); the projection is
            # reverse-Z to infinity, so a nearer plane costs little depth precision
            near0, d0 = self._near_from
            near = max(NEAR_MIN, near0 * min(1.0, self.controls.distance / d0))
            if near != cam.near:
                cam.near = near
            self._near_set = cam.near

    def _near_base(self) -> None:
        """The near plane the orbit distance scales from: the camera's, at the distance it has now."""
        cam = self.scene.camera
        self._near_from, self._near_set = (float(cam.near), self.controls.distance), cam.near

    def _pose_players(self) -> None:
        """Every animated object at the chosen clip and time — copies of the first object's file by
        the clip's index, other files by its name (wrapping at their own durations) — in one
        ``pose_players`` call per clip; an object without the clip, or every object when none is
        chosen, at rest. Objects already in that pose are left alone (no new frame)."""
        from ..assets.gltf_animation import pose_players

        if self.animations is None:
            return
        groups: dict = {}
        name = None if self.animation is None else self.animations.names[self.animation]
        for p in self._players:
            if name is None:
                k = None
            elif p.asset is self.animations.asset:
                k = self.animation
            else:
                k = p.names.index(name) if name in p.names else None
            if k is None:
                if p.current is not None:
                    p.rest()
            else:
                groups.setdefault(k, []).append(p)
        for k, ps in groups.items():
            pose_players(ps, k, self.time)

    def _state(self) -> tuple:
        """What the picture depends on that the viewer changes (the camera, its settings, the
        renderer, the view, the pose, the size)."""
        cam = self.scene.camera
        settings = tuple(repr(getattr(cam, k, None)) for k in ("fov_deg", "near", "physical", "aperture", "shutter",
                                                              "iso", "focal_length_mm", "focus_distance", "model",
                                                              "dof", "motion_blur"))
        return (tuple(cam.position), tuple(cam.target), tuple(cam.up), settings, self.renderer_name, self.msaa,
                self.view, self.animation, self.time, self.size, tuple(sorted(self.scene.ssao_options.items())),
                tuple(sorted(self.scene.ssgi_options.items())), repr(sorted(
                    (k, sorted(v.items())) for k, v in self.scene.postfx_options.items() if isinstance(v, dict))))

    def redraw_picture(self) -> None:
        """Make the next frame render the scene again (after editing the scene from code)."""
        self._key = None
        self.canvas.request_draw()

    def picture(self) -> np.ndarray:
        """The engine's picture of the current state at the canvas size (RGBA uint8): rendered
        again only when the state changed; a shadow atlas (another size) fitted inside, its aspect kept."""
        from ..api import view_image

        key = self._state()
        if key == self._key and self._picture is not None and not self._settling:
            return self._picture
        moved = key != self._key
        t0 = time.perf_counter()
        img, result = view_image(self.scene, self.size, self.renderer_name, self.view, self.adapter, self.msaa)
        self.stats = {"frame_ms": (time.perf_counter() - t0) * 1e3, "gpu_ms": result.stats.get("gpu_ms")}
        self._picture, self._key = _fit(np.asarray(img), self.size), key
        self._settling = self.settle and self._unsettled(moved)  # (settle=False: the picture stays)
        return self._picture

    def _unsettled(self, moved: bool) -> bool:
        """Whether the same state drawn again would give another picture: motion blur after a frame
        that moved (the next, still frame is sharp), or auto-exposure still adapting (found in
        review: the viewer kept a blurred, half-adapted frame once its state stopped changing)."""
        from ..api import get_renderer

        if self.view != "color":
            return False
        # what ran in the last frame, not what the camera asks for: a scene's pass options (its
        # [passes] tables) switch either on or off too (found in review)
        frame = get_renderer(self.renderer_name, self.adapter, self.msaa).frame
        if moved and frame.pass_named("motion_blur").active:
            return True
        ae = frame.pass_named("exposure")
        if ae.active:
            st = ae.last_state or ae.state()  # (read back after the frame already)
            last, self._last_ev = self._last_ev, st.get("ev100")
            self._settle_frames = 0 if moved else self._settle_frames + 1
            if ae.probing and self._settle_frames < MAX_SETTLE_FRAMES:
                return True  # it metered nothing: the next frame looks again (passes/postfx/exposure.py)
            # on towards the target while the exposure still moves (an adaptation speed of 0 never
            # does), at most MAX_SETTLE_FRAMES after the last change (a very slow one would take
            # thousands: found in review)
            return (bool(st.get("valid")) and abs(st["ev100"] - st["target_ev100"]) > 0.01
                    and (last is None or abs(st["ev100"] - last) > 1e-5)
                    and self._settle_frames < MAX_SETTLE_FRAMES)
        return False

    def render(self) -> None:
        """One frame into the canvas: the engine's picture, then the panel."""
        import wgpu

        limit = int(self.gpu.device.limits.get("max-texture-dimension-2d", 16384))
        if max(self.canvas.get_physical_size()) > limit:  # no surface or texture can be that large:
            self.error = (f"the window is larger than this device's largest surface ({limit} px a side); "
                          "make it smaller")  # wgpu-native aborted the process configuring one (review)
            return
        try:
            fresh = self._key != self._state() or self._settling or self._picture is None
            img = self.picture()
            if fresh:  # a new picture clears the last error; a redrawn panel keeps it on screen
                self.error = ""
        except Exception as exc:  # a setting the engine refuses: say so, keep the panel working
            self.error = f"{type(exc).__name__}: {exc}"
            img = self._picture if self._picture is not None else np.zeros(self.size[::-1] + (4,), np.uint8)
        h, w = img.shape[:2]
        dev = self.gpu.device
        if self._texture is None or self._texture.size[:2] != (w, h):
            self._texture = dev.create_texture(size=(w, h, 1), format="rgba8unorm",
                                               usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
            self._bind_group = None
            self._uploaded = None
        if img is not self._uploaded:  # a frame that only redraws the panel keeps the texture
            dev.queue.write_texture({"texture": self._texture}, img, {"bytes_per_row": 4 * w, "rows_per_image": h},
                                    (w, h, 1))
            self._uploaded = img
        if self._pipeline is None:
            module = dev.create_shader_module(code=BLIT)
            self._pipeline = dev.create_render_pipeline(
                layout="auto", vertex={"module": module, "entry_point": "vs_main"},
                fragment={"module": module, "entry_point": "fs_main", "targets": [{"format": self.format}]},
                primitive={"topology": "triangle-list"})
            self._sampler = dev.create_sampler(mag_filter="nearest", min_filter="nearest")  # texel = pixel
        if self._bind_group is None:
            self._bind_group = dev.create_bind_group(layout=self._pipeline.get_bind_group_layout(0), entries=[
                {"binding": 0, "resource": self._texture.create_view()}, {"binding": 1, "resource": self._sampler}])
        try:
            target = self.context.get_current_texture().create_view()
        except RuntimeError:  # closed during the frame (Ctrl-C stops the loop, found in review): no
            if self.canvas.get_closed():  # surface left to draw on, and nothing to report
                return
            raise
        enc = dev.create_command_encoder()
        rp = enc.begin_render_pass(color_attachments=[{
            "view": target, "load_op": "clear", "store_op": "store",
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
        # the time since the last frame — where that frame kept the viewer moving (playing, a key
        # held); after an idle spell (nothing drawn) 0: a key pressed or play started then moves
        # from this frame on, not by the whole pause (slow frames still move in real time)
        dt = 0.0 if self._last is None or not self._moving else min(now - self._last, 1.0)
        self._last = now
        self.update(dt)
        self.render()
        self._moving = bool(self.playing or self.controls._keys)
        if self._panel_frames:
            self._panel_frames -= 1
        if self._moving or self._settling or self._panel_frames:
            self.canvas.request_draw()  # keep drawing while something moves on its own, or settles

    def _sync_controls(self) -> None:
        """Orbit from where the camera is, where code (or a camera binding) moved it since the controls
        last placed it — not from where they had left it."""
        cam = self.scene.camera
        if _camera_pose(cam) != self._applied:
            keys, drag = self.controls._keys, self.controls._drag
            self.controls = type(self.controls).from_camera(cam)
            self.controls._keys, self.controls._drag = keys, drag
            self._applied = _camera_pose(cam)
            # (the near plane the viewer set stays its own: a zoom out still returns the file's; found in review)
        if cam.near != self._near_set:  # code set another near plane: the next zoom scales from it
            self._near_base()

    def _before_panel(self, event: dict) -> None:
        kind = event["event_type"]
        if kind in ("pointer_up", "key_up"):
            self.controls.handle(event, 1.0, 1.0)  # a drag ends, a fly key is let go — over the panel too
        if self.imgui is not None and (kind != "pointer_move" or self.controls._drag is None):
            # the panel sees an event only in a frame: its hover state follows the pointer, and a
            # click, a scroll or a key it takes acts at once — imgui takes one press or release a
            # frame, so a click needs the frames after it too (_frame draws them)
            if kind != "pointer_move":
                self._panel_frames = 3  # (press, release, and the frame a popup it opened first shows in)
            self.canvas.request_draw()

    def _on_event(self, event: dict) -> None:
        # events over the panel never arrive here: its handlers stop them (stop_propagation)
        cam = self.scene.camera
        self._sync_controls()
        w, h = self.canvas.get_logical_size()
        if self.controls.handle(event, cam.fov_y_deg(w / max(h, 1.0)), float(h)):
            self.canvas.request_draw()
        if event.get("event_type") == "key_down" and event.get("key") == "Escape":
            self.quit()

    def run(self) -> None:
        """The window's event loop, until the window closes or quit()."""
        from rendercanvas.auto import loop

        loop.run()

    def quit(self) -> None:
        self.canvas.close()
