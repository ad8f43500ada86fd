"""The high-level Python API: render a scene to numpy or to a file in one call."""

from __future__ import annotations

import threading

import numpy as np

from .assets.images import (
    check_output_path, depth_to_png, hdr_to_png, linear_depth, normals_to_png, write_exr, write_npy, write_png,
)
from .checks import is_choice
from .errors import ParameterError
from .renderers import create_renderer
from .renderers.base import check_scene
from .passes.material import check_msaa

VIEWS = ("color", "normals", "depth", "lightbuffer", "ao", "cascades", "shadowatlas")
#: debug views of the shadow system (prepass/passes/shadows/debug.py)
SHADOW_VIEWS = ("cascades", "shadowatlas")

_RENDERERS: dict = {}
_RENDERERS_LOCK = threading.Lock()


def get_renderer(name: str = "lightprepass", adapter: str | None = None, msaa: int = 1):
    """A cached renderer per (name, adapter, msaa): pipelines and buffers persist across frames.
    The adapter is keyed as chosen (None: PREPASS_ADAPTER or auto), so None and "auto" share one."""
    from .gpu.device import resolve_preference
    from .renderers import RENDERERS

    if not is_choice(name, tuple(RENDERERS)):  # checked before the cache key hashes them
        raise ParameterError(f"unknown renderer {name!r}; available: {', '.join(RENDERERS)}")
    key = (name, resolve_preference(adapter), check_msaa(msaa))
    with _RENDERERS_LOCK:  # two threads asking at once share one
        if key not in _RENDERERS:
            _RENDERERS[key] = create_renderer(name, adapter=key[1], msaa=msaa)
        return _RENDERERS[key]


_LAST: list = [None]  # the cached renderer the last call of this module drew with


def forget_renderer(renderer) -> None:
    """Drop ``renderer`` from get_renderer's cache (Renderer.close calls it: the next call for its
    key makes a new one)."""
    with _RENDERERS_LOCK:
        for key in [k for k, r in _RENDERERS.items() if r is renderer]:
            del _RENDERERS[key]
    # (_LAST may still name it: the next frame, by another renderer, is then a cut, as it should be;
    # the closed renderer holds no GPU objects)


def _drawing_with(name: str, adapter: str | None, msaa: int, draw):
    """``draw(renderer)`` with ``get_renderer``'s renderer, for a frame of ``render`` /
    ``render_to_file`` / ``view_image``: another renderer (or sample count) than the last drawn
    frame's makes the frame a cut (``Renderer.cut``), as the viewer's switch does — each cached
    renderer keeps its own last frame, so motion blur would otherwise blur against that one however
    old (found in review). A refused frame is no switch. (A frame drawn with ``get_renderer(…)``
    directly is not seen here: such callers cut themselves.)"""
    while True:
        r = get_renderer(name, adapter, msaa)
        with r.gpu.lock:  # the cut and the frame as one, where threads share the cached renderers
            if r.closed:
                # closed by another thread since it was fetched: fetch the cache's new one, with the
                # device's lock let go (get_renderer takes the cache's lock, then — making one with
                # MSAA — the device's: taken the other way round here, two threads had deadlocked)
                continue
            if _LAST[0] is not None and _LAST[0] is not r:
                r.cut()
            out = draw(r)
            _LAST[0] = r
            return out


def cut() -> None:
    """Make the next frame of ``render`` / ``render_to_file`` / ``view_image`` a cut, whichever
    renderer draws it: no motion blur against the previous call, auto-exposure metered afresh — as a
    new Scene object, camera object or frame size would. For frames of one scene drawn out of time
    order (a dataset of shuffled times: a jump in time would otherwise blur across the jump). A
    renderer of your own has ``Renderer.cut()``."""
    with _RENDERERS_LOCK:
        renderers = list(_RENDERERS.values())
    for r in renderers:
        r.cut()


def render(scene, size=(1280, 720), renderer: str = "lightprepass", outputs=("color",), adapter: str | None = None,
           msaa: int = 1):
    """Render ``scene`` with ``renderer`` (lightprepass | forward | deferred) and return a
    :class:`~prepass.renderers.RenderResult` with the requested arrays (a mapping: ``result["hdr"]``,
    ``"depth" in result``). Switching ``renderer`` or ``msaa`` between calls is a cut: that frame
    has no motion blur against the previous one and auto-exposure meters it afresh.

    The arrays (prepass/renderers/base.py lists them all): "color" (H, W, 4) uint8 sRGB; "hdr",
    "radiance" (H, W, 3) float32 cd/m²; "normals" (H, W, 3) view space, 0 where empty (lightprepass
    and deferred: forward has no G-buffer); "depth" (H, W) **reverse-Z as stored**, near / view
    depth, 0 = background — the view depth in metres is ``scene.camera.near / depth`` (the .npy
    and .exr files of ``render_to_file(view="depth")`` hold metres, inf = background);
    "lightbuffer" (lightprepass only); "ao" (with SSAO on); "exposed".

    Precision: the HDR targets are float16 and hold the *exposed* radiance (radiance ×
    exposure, exposure = 1/(1.2·2^EV100)), so "hdr" / "radiance" keep float16's ~3 significant
    digits down to an exposed value of 6·10⁻⁵ (float16's smallest normal number) and lose them
    below: at EV100 15 radiance under ~2 cd/m² is coarse, under ~2·10⁻³ cd/m² it is 0. Lower the
    EV100 (or the scene's exposure) for dim scenes whose HDR values you keep."""
    return _drawing_with(renderer, adapter, msaa, lambda r: r.render(scene, size, outputs))


def render_to_file(scene, path, size=(1280, 720), renderer: str = "lightprepass", view: str = "color",
                   adapter: str | None = None, msaa: int = 1):
    """Render and write ``path`` (.png: viewable 8-bit image; .npy / .exr: float data, see below).

    view = color:       PNG tone-mapped sRGB; NPY linear radiance (H, W, 3) float32 in cd/m² of everything
                        drawn (blended objects and particles too), before the camera's effects;
                        EXR the exposed HDR image (RGB) before colour grading and the tone curve
                        (after exposure, auto-exposure, depth of field, motion blur and bloom)
           normals:     PNG n·0.5+0.5, black where empty; NPY/EXR view-space normals (H, W, 3), 0 where
                        empty (lightprepass and deferred: forward has no G-buffer)
           depth:       PNG log-scaled distance, white at the image's own nearest pixel to dark grey at
                        its farthest, black = background (grey levels do not compare between images);
                        NPY/EXR (channel Z) view depth along −Z in metres (H, W), inf = background
           lightbuffer: PNG tone-mapped light rgb; NPY/EXR the light buffer (H, W, 4) with exposure divided out
                        (lightprepass only)
           ao:          PNG grey levels of the screen-space ambient occlusion (white: unoccluded); NPY/EXR (H, W)
                        in [0, 1] (computed for this view even where the scene does not ask for it)
           cascades:    PNG the image tinted by the cascade each pixel's shadow lookup selects; NPY/EXR the
                        cascade index (H, W), −1 outside every cascade
           shadowatlas: PNG the shadow-map cache after the frame, tiles outlined by kind (at most 2048²);
                        NPY/EXR the atlas as stored (S, S): near / distance, 0 = empty
    Nothing is written if anything fails. Each call renders a frame (auto-exposure, motion blur and
    the shadow cache advance): for several buffers of one frame use ``render(outputs=...)``.
    """
    check_scene(scene, "render_to_file")
    if not is_choice(view, VIEWS):
        raise ParameterError(f"output view must be one of {', '.join(VIEWS)}, got {view!r}")
    path = check_output_path(path)
    if view in SHADOW_VIEWS:
        return _shadow_view_to_file(scene, path, size, renderer, view, adapter, msaa)
    suffix = path.suffix.lower()
    data_file = suffix in (".npy", ".exr")
    colour_data = {".npy": "radiance", ".exr": "exposed"}.get(suffix, "color")
    wanted = {"color": colour_data, "normals": "normals", "depth": "depth", "lightbuffer": "lightbuffer",
              "ao": "ao"}[view]
    result = _render_view(scene, size, renderer, wanted, adapter, msaa)
    a = result[wanted]
    near = scene.camera.near
    if data_file:
        if view == "color" and suffix == ".npy":  # radiance, sanitised as the EXR's exposed image is:
            top = np.float32(65504.0 / result.exposure)  # no NaN, and past the fp16 target's range its top
            # in place (the result then holds what the file does): at 16384² each copy is 3 GB
            np.nan_to_num(a, copy=False, nan=0.0, posinf=top, neginf=0.0)
            np.clip(a, 0.0, top, out=a)
        data = (linear_depth(a, near) if view == "depth" else a).astype(np.float32, copy=False)
        if suffix == ".npy":
            write_npy(path, data)
        else:
            write_exr(path, data, "Z" if view == "depth" else None)
    else:
        write_png(path, _viewable(view, a, near, result.exposure))
    return result


def _render_view(scene, size, renderer, wanted: str, adapter, msaa):
    """render() of one output; the "ao" view turns the scene's ambient occlusion on for this frame."""
    opts = scene.ssao_options
    if wanted != "ao" or not isinstance(opts, dict) or opts.get("enabled"):  # (a non-dict: render names it)
        return render(scene, size, renderer, (wanted,), adapter, msaa)
    scene.ssao_options = {**opts, "enabled": True}
    try:
        return render(scene, size, renderer, (wanted,), adapter, msaa)
    finally:
        scene.ssao_options = opts  # the user's own dict again, not a copy (found in review)


def _viewable(view: str, a: np.ndarray, near: float, exposure: float) -> np.ndarray:
    """The 8-bit picture of a rendered buffer (what a PNG of ``view`` shows)."""
    if view == "color":
        return a
    if view == "ao":
        g = np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8)
        return np.concatenate([np.repeat(g[..., None], 3, -1), np.full(g.shape + (1,), 255, np.uint8)], -1)
    if view == "normals":
        return normals_to_png(a)
    if view == "depth":
        return depth_to_png(a, near)
    return hdr_to_png(a[..., :3] * exposure)


def view_image(scene, size=(1280, 720), renderer: str = "lightprepass", view: str = "color",
               adapter: str | None = None, msaa: int = 1) -> tuple[np.ndarray, object]:
    """(8-bit image, RenderResult) of ``view`` — the picture ``render_to_file`` writes to a PNG:
    the final colour, a buffer made viewable, or a shadow debug view (the atlas at its own size)."""
    check_scene(scene, "view_image")
    if not is_choice(view, VIEWS):
        raise ParameterError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    if view in SHADOW_VIEWS:
        from .passes.shadows.debug import render_debug_view
        from .renderers import RenderResult

        out = _drawing_with(renderer, adapter, msaa, lambda r: render_debug_view(r, scene, size, view))
        h, w = out["image"].shape[:2]
        return out["image"], RenderResult((w, h), out["exposure"], {view: out["data"]}, out["stats"])
    wanted = {"color": "color", "normals": "normals", "depth": "depth", "lightbuffer": "lightbuffer", "ao": "ao"}[view]
    result = _render_view(scene, size, renderer, wanted, adapter, msaa)
    return _viewable(view, result[wanted], scene.camera.near, result.exposure), result


def _shadow_view_to_file(scene, path, size, renderer, view, adapter, msaa):
    from .passes.shadows.debug import render_debug_view
    from .renderers import RenderResult

    out = _drawing_with(renderer, adapter, msaa, lambda r: render_debug_view(r, scene, size, view))
    suffix = path.suffix.lower()
    if suffix == ".npy":
        write_npy(path, out["data"])
    elif suffix == ".exr":
        write_exr(path, out["data"], "Z" if view == "shadowatlas" else "Y")
    else:
        write_png(path, out["image"])
    # the size of what was written: the PNG's picture (an atlas shown at most 2048²), or the data
    h, w = (out["image"] if suffix == ".png" else out["data"]).shape[:2]
    return RenderResult((w, h), out["exposure"], {view: out["data"]}, out["stats"])


def with_camera(scene, model: str | None = None, models: dict | None = None, **settings):
    """``scene`` with its camera made physical and changed — a physical camera in place (the same
    object: no cut for motion blur or auto-exposure), a plain one replaced — : ``model`` (a camera-model
    name) first, then ``settings`` (aperture, shutter — seconds or "1/125" —, iso, focus_distance, …; None values
    are ignored). A plain camera keeps its place and field of view unless a model or focal length
    replaces it, and — without a model — its exposure: the exposure settings not given are metered
    to the scene's ``ev100`` (ISO first, then shutter, then aperture: ``prepass.scene.camera.meter``).
    Returns the scene (changed in place)."""
    from .scene.camera import CAMERA_MODELS, PhysicalCamera, _check_models, meter

    settings = {k: v for k, v in settings.items() if v is not None}
    models = _check_models(models) if models is not None else {}
    if model is None and not settings:
        return scene
    cam = scene.camera
    if isinstance(cam, PhysicalCamera):
        # the changes on a copy first (a bad value leaves the camera as it was), then into the camera
        # itself: the same object, so motion blur and auto-exposure see the same shot, not a cut
        new = PhysicalCamera.from_camera(cam, model=model, models={**cam.models, **models}, **settings)
        if not cam.physical and model is None:
            # a lens without the exposure triangle (exposed at the scene's ev100) keeps that exposure
            # with the settings left free, as a plain camera does (found in review: iso=100 alone
            # turned it on at f/16 1/125 s ISO 100, EV 15 instead of the scene's 12)
            meter(new, scene.ev100, fixed=[k for k in ("aperture", "shutter", "iso") if k in settings])
        new.physical = True
        new.check()  # what only the whole camera shows (a focus inside the new lens), before it changes
        cam.__dict__.update(new.__dict__)
        return scene
    else:
        known = {**CAMERA_MODELS, **models}
        if model is not None and model not in known:
            raise ParameterError(f"unknown camera model {model!r}; models: {', '.join(map(repr, known))}")
        cam = PhysicalCamera.from_camera(cam, model=model, models=known, **settings)
        if model is None:  # keep the scene's exposure with the settings the user left free
            meter(cam, scene.ev100, fixed=[k for k in ("aperture", "shutter", "iso") if k in settings])
        cam.check()
    scene.camera = cam
    return scene
