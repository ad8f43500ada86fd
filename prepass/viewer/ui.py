"""Viewer UI: the immediate-mode panel (imgui-bundle) over the picture — renderer, MSAA, debug view,
the physical camera's controls and models, glTF animation, frame statistics. Every widget writes
the viewer's state (``Viewer.set``), which the next frame renders; nothing here touches the GPU."""

from __future__ import annotations

from ..errors import PrepassError
from ..renderers import RENDERERS


def _combo(imgui, label: str, options: list, current):
    index = options.index(current) if current in options else 0
    changed, index = imgui.combo(label, index, [str(o) for o in options])
    return changed, options[index]


def build(viewer) -> None:
    """The panel, built between imgui.new_frame() and imgui.render() (wgpu's ImguiRenderer calls it);
    a setting the viewer refuses is shown in the panel, not raised."""
    from ..errors import PrepassError

    set_ = viewer.set

    def safe_set(**kw):
        try:
            set_(**kw)
        except PrepassError as exc:
            viewer.error = str(exc)

    viewer_set = safe_set
    _build(viewer, viewer_set)


def _build(viewer, set_) -> None:
    from imgui_bundle import imgui

    imgui.set_next_window_pos((8, 8), imgui.Cond_.first_use_ever)
    w, h = viewer.canvas.get_logical_size()
    width = min(300.0, max(120.0, float(w) - 16.0))  # small windows too
    # the height follows what the panel holds (the physical camera's sliders, an animation, an
    # error), up to the window's (found in review: kept at its first frame's, the sliders that came
    # later were hidden below a scrollbar); past it, the panel scrolls
    imgui.set_next_window_size_constraints((width, 0.0), (width, max(float(h) - 16.0, 40.0)))
    imgui.begin("prepass", None, imgui.WindowFlags_.always_auto_resize)
    try:
        if viewer.error:  # first: in a panel taller than the window the bottom scrolls out of sight
            _error_text(imgui, viewer.error)  # (an error at the bottom had been out of sight, found in review)
            imgui.separator()
        _widgets(imgui, viewer, set_)
    except PrepassError as exc:  # e.g. the views of a renderer that cannot be made: say so, keep the panel
        viewer.error = str(exc)
        _error_text(imgui, viewer.error)
    finally:
        imgui.end()  # always: a begin without its end breaks every later frame's panel


def _error_text(imgui, text: str) -> None:
    imgui.push_text_wrap_pos(0.0)
    imgui.text_colored((1.0, 0.45, 0.35, 1.0), text)
    imgui.pop_text_wrap_pos()


def _clamp(v: float, lo: float, hi: float) -> float:
    """A slider's value held to its range (imgui's logarithmic sliders may overshoot it by rounding)."""
    return min(max(v, lo), hi)


def _widgets(imgui, viewer, set_) -> None:
    from ..scene.camera import (APERTURE_RANGE, FOCAL_RANGE_MM, FOCUS_RANGE_M, FOV_RANGE_DEG, ISO_RANGE, SHUTTER_RANGE,
                                PhysicalCamera, fov_from_focal_length)

    changed, name = _combo(imgui, "renderer", list(RENDERERS), viewer.renderer_name)
    if changed:
        set_(renderer=name)
    if viewer.renderer_name != "deferred":
        changed, msaa = _combo(imgui, "MSAA", [1, 4], viewer.msaa)
        if changed:
            set_(msaa=msaa)
    changed, view = _combo(imgui, "view", viewer.views(), viewer.view)
    if changed:
        set_(view=view)
    ssao = viewer.scene.ssao_options
    changed, on = imgui.checkbox("ambient occlusion", bool(ssao.get("enabled", False)))
    if changed:
        set_(ssao=on)
    if ssao.get("enabled"):
        changed, radius = imgui.slider_float("AO radius m", float(ssao.get("radius", 0.5)), 0.05, 5.0, "%.2f",
                                             imgui.SliderFlags_.logarithmic)
        if changed:
            set_(ssao_radius=radius)
    changed, on = imgui.checkbox("indirect light", bool(viewer.scene.ssgi_options.get("enabled", False)))
    if changed:
        set_(ssgi=on)
    on = [o for o in (ssao, viewer.scene.ssgi_options) if o.get("enabled")]
    if on:  # checked when a pass that is on runs at half resolution; a click sets both
        half = any(o.get("resolution") == "half" for o in on)
        changed, half = imgui.checkbox("half resolution (AO, indirect)", half)
        if changed:
            set_(screen_space_resolution="half" if half else "full")

    cam = viewer.scene.camera
    if imgui.collapsing_header("camera", imgui.TreeNodeFlags_.default_open):
        if isinstance(cam, PhysicalCamera) and cam.physical:
            models = list(cam.models)  # (a "(none)" entry had been offered and ignored, found in review)
            shown = cam.model if cam.model in models else None
            changed, model = _combo(imgui, "model", models if shown else ["(settings of its own)", *models],
                                    shown or "(settings of its own)")
            if changed and model in models:
                set_(camera_model=model)
            # the camera's whole ranges (a narrower slider could not reach a model's own values, the
            # phone's 6 mm lens), logarithmic, not rounded to the shown digits: the shutter slider's
            # 1/s rounded to "%.0f" reached 0 below ½ and divided by it (found in review)
            log = imgui.SliderFlags_.logarithmic | imgui.SliderFlags_.no_round_to_format
            for label, attr, (lo, hi), fmt in (("aperture f/", "aperture", APERTURE_RANGE, "%.1f"),
                                               ("ISO", "iso", ISO_RANGE, "%.0f"),
                                               ("focal mm", "focal_length_mm", FOCAL_RANGE_MM, "%.1f")):
                changed, v = imgui.slider_float(label, float(getattr(cam, attr)), lo, hi, fmt, log)
                if changed:
                    set_(**{attr: _clamp(v, lo, hi)})
            lo, hi = SHUTTER_RANGE
            changed, inv = imgui.slider_float("shutter 1/s", 1.0 / float(cam.shutter), 1.0 / hi, 1.0 / lo, "%.4g", log)
            if changed:
                set_(shutter=1.0 / _clamp(inv, 1.0 / hi, 1.0 / lo))
            focus = cam.focus_distance if cam.focus_distance is not None else viewer.controls.distance
            lo, hi = max(FOCUS_RANGE_M[0], cam.focal_length_mm * 1.001e-3), FOCUS_RANGE_M[1]  # beyond the lens
            changed, v = imgui.slider_float("focus m", float(focus), lo, hi, "%.2f", log)
            if changed:
                set_(focus_distance=_clamp(v, lo, hi))
        else:
            # a plain camera, or a lens without the exposure triangle (a scene file's [camera] with
            # lens keys only): its field of view; the button makes it physical
            lo, hi = FOV_RANGE_DEG
            if isinstance(cam, PhysicalCamera):  # the lenses in range on its sensor
                h = cam.sensor_mm[1]
                lo, hi = max(lo, fov_from_focal_length(FOCAL_RANGE_MM[1], h)), min(hi, fov_from_focal_length(FOCAL_RANGE_MM[0], h))
            # the picture's vertical field of view (a lens cropped to the window's aspect shows what it
            # frames there; setting it makes the fit vertical, so the picture keeps that value)
            w, h = viewer.canvas.get_logical_size()
            # (within the slider's range: a lens at the end of the range, cropped, frames a little past it)
            shown = _clamp(cam.fov_y_deg(w / max(h, 1.0)), lo, hi)
            changed, fov = imgui.slider_float("fov", shown, lo, hi, "%.1f°", imgui.SliderFlags_.no_round_to_format)
            if changed:
                cam.fov_deg = _clamp(fov, lo, hi)
                viewer.canvas.request_draw()  # (the other widgets go through set, which asks for it)
            if imgui.button("physical camera"):  # the same shot, now with the exposure triangle
                try:
                    viewer.make_physical()
                except PrepassError as exc:
                    viewer.error = str(exc)

    player = viewer.animations
    if player is not None and player.names and imgui.collapsing_header("animation", imgui.TreeNodeFlags_.default_open):
        # by position, not by name: glTF's animation names need not be unique (found in review: the
        # second of two clips named alike could not be chosen)
        clips = ["(rest pose)", *player.names]
        current = 0 if viewer.animation is None else viewer.animation + 1
        changed, index = imgui.combo("clip", current, clips)
        if changed:
            set_(animation=None if index == 0 else index - 1)
        if viewer.animation is not None:
            changed, t = imgui.slider_float("time s", float(viewer.time), 0.0,
                                            max(player.duration(viewer.animation), 1e-3))
            if changed:
                set_(time=t)
            changed, playing = imgui.checkbox("play", viewer.playing)
            if changed:
                set_(playing=playing)

    s = viewer.stats
    imgui.separator()
    imgui.text(f"{s.get('frame_ms', 0.0):.1f} ms a frame ({viewer.size[0]}×{viewer.size[1]})")
    for name, ms in (s.get("gpu_ms") or {}).items():
        imgui.text(f"  {name}: {ms:.2f} ms")
    imgui.push_text_wrap_pos(0.0)
    imgui.text_disabled("drag: orbit · right/shift drag: pan · wheel: zoom · WASD QE: fly · Esc: quit")
    imgui.pop_text_wrap_pos()
