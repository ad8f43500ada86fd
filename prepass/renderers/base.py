"""Renderer base: assembles a Frame, feeds it SceneData, returns numpy results.

A renderer owns its passes (so options persist across frames), the scene's
GPU data, and the readback of whichever outputs the caller asked for:

    color        (H, W, 4) uint8   tone-mapped sRGB
    hdr          (H, W, 3) float32 linear radiance in cd/m² of the opaque frame (exposure divided back
                 out; as stored: past fp16's range, 65504 exposed, inf)
    radiance     (H, W, 3) float32 the same with blended objects and particles drawn over it (before
                 the camera's effects: what a .npy file holds)
    normals      (H, W, 3) float32 view-space normals (0 where nothing was drawn)
    depth        (H, W)    float32 reverse-Z depth as stored (0 = background)
    lightbuffer  (H, W, 4) float32 light buffer, exposure divided out
    ao           (H, W)    float32 screen-space ambient occlusion (passes/ssao.py; needs the ssao pass on)
    exposed      (H, W, 3) float32 the exposed HDR image the tone curve reads (after exposure and the
                 optical effects of the PostFX chain, before colour and tone mapping; what .exr holds)

Threads: a frame (``render``, ``run_frame``, ``prepare``) and a change of a renderer's options hold
its device's lock (``GPU.lock``), so renderers used from several threads take turns instead of
destroying each other's buffers mid-frame (found in review: two threads on one renderer aborted the
process inside wgpu's submit).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ..checks import is_integer
from ..errors import ParameterError
from ..frame.frame import Frame
from ..frame.resources import LIGHT_BUFFER_SCALE
from ..gpu.device import get_gpu
from ..passes.material import check_msaa
from .scene_data import SceneData

#: what ``render`` returns: "color" (the final sRGB image), "hdr" (the renderer's own radiance — the
#: opaque frame with its screen-space indirect light, before transparent objects, particles and the
#: camera's effects), "radiance" (the scene's radiance: transparent objects and particles included,
#: before the camera's effects), "exposed" (what the tone curve reads: everything up to it, exposed),
#: and buffers
OUTPUTS = ("color", "hdr", "normals", "depth", "lightbuffer", "ao", "exposed", "radiance")
CHAIN_OUTPUTS = ("exposed", "radiance")  # read from wherever this frame's PostFX chain puts them
MAX_SIZE = 16384


def oct_decode_u16_np(q: np.ndarray) -> np.ndarray:
    """numpy mirror of lib/normals.wgsl oct_decode_u16: (…, 2) uint16 → (…, 3) unit vectors."""
    return oct_decode_np(np.asarray(q, np.float32) / 65535.0 * 2.0 - 1.0)


def oct_decode_np(e: np.ndarray) -> np.ndarray:
    """numpy mirror of lib/normals.wgsl oct_decode: (…, 2) → (…, 3) unit vectors."""
    e = np.asarray(e, np.float32)
    n = np.stack([e[..., 0], e[..., 1], 1.0 - np.abs(e[..., 0]) - np.abs(e[..., 1])], axis=-1)
    t = np.maximum(-n[..., 2], 0.0)
    n[..., 0] += np.where(n[..., 0] >= 0.0, -t, t)
    n[..., 1] += np.where(n[..., 1] >= 0.0, -t, t)
    ln = np.linalg.norm(n, axis=-1, keepdims=True)
    return n / np.where(ln > 0, ln, 1.0)


def _one_thread_at_a_time(method):
    """``method`` with the renderer's device lock held (the module docstring's "Threads"); a closed
    renderer (``Renderer.close``) refuses it."""
    @functools.wraps(method)
    def locked(self, *args, **kwargs):
        with self.gpu.lock:
            self._check_open()
            return method(self, *args, **kwargs)
    return locked


@dataclass
class RenderResult:
    size: tuple
    exposure: float
    arrays: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.arrays[name]
        except KeyError:
            have = ", ".join(repr(k) for k in self.arrays) or "none"
            raise KeyError(f"this result has no {name!r}: it holds {have} — ask for it with "
                           f"render(..., outputs=({name!r}, ...))") from None

    # the arrays as a read-only mapping: `"depth" in result`, `for name in result`, `result.keys()`
    # (without these, `in` fell back to result[0] and raised KeyError)
    def __contains__(self, name) -> bool:
        return name in self.arrays

    def __iter__(self):
        return iter(self.arrays)

    def keys(self):
        return self.arrays.keys()

    def items(self):
        return self.arrays.items()

    def get(self, name, default=None):
        return self.arrays.get(name, default)


class Renderer:
    """A renderer: its frame of passes, the scene data it uploads and its options.

    ``render(scene, size, outputs)`` draws one frame and returns a ``RenderResult`` (the arrays
    asked for, from ``OUTPUTS``; ``stats``); ``update(pass_name, **options)`` changes a pass's
    options between frames (docs/postfx.md, docs/shadows.md, docs/ssao.md name them);
    ``set_msaa(1 | 4)`` the sample count where the renderer has MSAA. Make one with
    ``prepass.create_renderer``; it keeps its pipelines and buffers from frame to frame until
    ``close()`` (or a ``with`` block around it) frees them."""

    name = "renderer"
    #: which frame target each output is read from
    SOURCES: dict = {}

    #: passes with an ``msaa`` option (empty: the renderer has no MSAA)
    MSAA_PASSES: tuple = ()

    closed = False  # set by close()

    def __init__(self, gpu=None, adapter: str | None = None, msaa: int = 1, timestamps: bool = False):
        self.gpu = gpu or get_gpu(adapter)
        self.data = SceneData(self.gpu)
        self.frame = Frame(self.build_passes())
        self._revalidate = False  # validate the frame at the next prepare (one raised part-way)
        self.msaa = 1
        msaa = check_msaa(msaa)  # (found in review: True and 1.0 passed as "1", unchecked)
        if msaa != 1:
            self.set_msaa(msaa)
        self.timestamps = None
        if timestamps:
            from ..gpu.timestamps import Timestamps, TimestampsUnsupported

            try:
                self.timestamps = Timestamps(self.gpu)
            except TimestampsUnsupported:
                self.timestamps = None  # stats then carry no "gpu_ms"

    def _check_open(self) -> None:
        if self.closed:
            raise ParameterError(f"this {self.name} renderer was closed (Renderer.close): make another with "
                                 "prepass.create_renderer")

    def close(self) -> None:
        """Free this renderer's GPU resources now — its passes' pipelines, targets and buffers, the
        scene data it uploaded, its timestamp queries — and its device's idle pooled render targets
        and readback buffers (none is in use while the device's lock is held; other renderers make
        theirs again at their next frame), instead of whenever Python collects them. Calling it
        again does nothing; a closed renderer's frames and option changes raise ParameterError.
        ``prepass.get_renderer``'s cached renderer, closed, leaves the cache (the next call makes
        a new one)."""
        import gc

        from .. import api

        # out of the cache first (its lock, not the device's): a prepass.render that meets it closed
        # fetches the new one at once instead of finding this one again
        api.forget_renderer(self)
        with self.gpu.lock:
            if self.closed:
                return
            self.closed = True
            self.frame = self.data = self.timestamps = None  # (their GPU objects go with the last reference)
            self.gpu.pool.clear()
        gc.collect()  # (what cycles hold)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @_one_thread_at_a_time
    def set_msaa(self, samples: int) -> None:
        """Samples per pixel (1 or 4) for the renderer's multisampled passes."""
        samples = check_msaa(samples)
        self._revalidate = True  # (as update)
        if not self.MSAA_PASSES:
            if samples != 1:
                raise ParameterError(
                    f"renderer {self.name!r} does not support MSAA (see docs/renderers.md for why); use msaa=1 "
                    "(--msaa 1 on the command line)")
            return
        # up: the writers first (a pass reading a multisampled target finds it written); down: the
        # readers first (the writers stop writing it after)
        for p in (self.MSAA_PASSES if samples >= self.msaa else reversed(self.MSAA_PASSES)):
            self.frame.update(p, msaa=samples)
        self.msaa = samples

    def build_passes(self) -> list:  # pragma: no cover - abstract
        raise NotImplementedError

    #: passes whose ``msaa`` is the renderer's (a lit pass and the depth it tests against): an
    #: ``msaa`` given to one of them is the renderer's sample count — set_msaa's, given to every pass
    #: of MSAA_PASSES (found in review: the transparent pass stayed single-sampled, its blended
    #: edges 94/255 off a renderer made with that MSAA)
    LINKED_MSAA: tuple = ()

    @_one_thread_at_a_time
    def update(self, pass_name: str, **options) -> None:
        """Change options of the pass ``pass_name`` (e.g. ``update("bloom", strength=0.1)``); a
        refused call (an unknown pass or option, a value out of range) changes nothing."""
        # the next prepare validates the frame whatever its passes report: the PostFX chain compares
        # this frame's passes with the last prepared frame's, not with the frame validated here (found
        # in review: a scene whose options matched the last scene's from before an update drew with
        # the update's targets, KeyError 'bloom.down4')
        self._revalidate = True
        if "msaa" in options and pass_name in self.LINKED_MSAA:
            msaa = options.pop("msaa")
            check_msaa(msaa, f"{pass_name} msaa")  # before anything changes (found in review)
            if options:  # the other options, checked and applied as one: a refused call changes nothing
                self.frame.update(pass_name, **options)
            self.set_msaa(msaa)
            return
        self.frame.update(pass_name, **options)

    def source_of(self, output: str) -> str:
        """The frame target ``output`` is read from ("exposed": wherever the PostFX chain's tone
        curve reads this frame)."""
        from ..passes.postfx import chain_of

        self._check_open()
        chain = chain_of(self.frame)
        if output in CHAIN_OUTPUTS:
            if chain is None:
                raise ParameterError(f"renderer {self.name!r} has no PostFX chain: no {output} output")
            return chain.exposed if output == "exposed" else chain.radiance
        if output == "hdr" and chain is not None:
            return chain.opaque  # the renderer's target, or the SSGI pass's when it adds indirect light
        return self.SOURCES[output]

    @_one_thread_at_a_time
    def prepare(self, scene) -> None:
        """Let passes see this frame's scene before it is uploaded (``pass.prepare(scene, data)``,
        e.g. the PostFX chain reading the camera); re-validate the frame when one says that what
        it reads or writes changed."""
        scene.camera.check()  # before anything reads it: its arrays may have been edited in place
        # first, for every frame (SceneData.update follows): skins moved through the tree bump their
        # meshes, which motion blur reads here
        scene.update_bound()
        changed, prepared = [], []
        try:
            for p in self.frame.passes:
                if getattr(p, "prepare", None):
                    prepared.append(p)
                    if p.prepare(scene, self.data):
                        changed.append(p.name)
            if changed or self._revalidate:
                self.frame.update(changed[0] if changed else self.frame.passes[0].name)
            self._revalidate = False
        except BaseException:  # undo what the passes prepared so far (not the others: their last
            for p in prepared:  # frame was drawn)
                if getattr(p, "frame_failed", None):
                    p.frame_failed()
            # a pass that reported a change before another raised has taken it in (the PostFX
            # chain's signature): the next prepare validates the frame whatever they report (found
            # in review: a camera model switched in a refused frame left its passes' targets
            # missing for good, KeyError 'dof.coc')
            self._revalidate = True
            raise

    @_one_thread_at_a_time
    def cut(self) -> None:
        """Make the next frame a cut — no motion blur against the last one, auto-exposure metered
        afresh — as another scene or camera would: for a caller that drew frames in between with
        another renderer (the viewer's renderer and MSAA switch)."""
        self.data.cut()
        self.frame.pass_named("exposure").reset()

    @_one_thread_at_a_time
    def run_frame(self, scene, size, readback: tuple = ()):
        """Prepare, upload and run one frame; (FrameContext, {target: raw array}) — any targets."""
        size = check_size(size)
        self.prepare(scene)
        return self._run(scene, size, tuple(readback))

    def _run(self, scene, size, readback: tuple, frame=None):
        """Upload ``scene`` and run the frame (after ``prepare``). A frame that raises — in its
        upload too (a bad light array, too many texture sets: a failed upload had left the shadow
        cache believing in a frame never drawn, an object's shadow stayed where it had been) —
        leaves the scene data and the passes that keep per-frame state (``frame_failed``) as if it
        had not happened. ``frame``: another Frame of this renderer's passes (a debug view's)."""
        try:
            # auto-exposure pre-exposes the targets with the last frame's metering, and draws a first
            # frame metered far from its settings again (passes/postfx/exposure.py) — a debug view's
            # frame too: it holds the same passes, the exposure pass among them
            meter = self._auto_exposure()
            pre = meter.pre_exposure(self.data.is_cut(scene, size)) if meter is not None else None
            self.data.update(scene, size, pre)
            run = frame if frame is not None else self.frame
            timestamps = self.timestamps if frame is None else None  # (a debug view's own passes: none)
            draws, stats = 0, None
            while True:
                ctx, arrays = run.run(self.gpu, size, self.data, readback=readback, timestamps=timestamps)
                draws += 1
                if stats is not None:  # a redraw: every draw's added (a third too)
                    ctx.stats = _redrawn_stats(stats, ctx.stats)
                stats = ctx.stats
                pre = meter.after_frame() if meter is not None else None
                if pre is None:
                    break
                self.data.re_expose(scene, pre)  # the same frame at another exposure
            if meter is not None:
                ctx.stats["exposure_draws"] = draws
            return ctx, arrays
        except BaseException:
            self.data.frame_failed()
            self._prepare_failed()
            self._revalidate = True  # (whatever failed, the next frame's targets are validated afresh)
            raise

    def _auto_exposure(self):
        """The frame's auto-exposure pass when it runs this frame (after ``prepare``), else None."""
        p = next((p for p in self.frame.passes if p.name == "exposure"), None)
        return p if p is not None and getattr(p, "active", False) else None

    def _prepare_failed(self) -> None:
        """Undo what ``prepare`` recorded in the passes (motion blur's previous objects): the frame
        it prepared is not drawn."""
        for p in self.frame.passes:
            if getattr(p, "frame_failed", None):
                p.frame_failed()

    def _check_readable(self, outputs) -> None:
        """Refuse outputs this prepared frame cannot read back: "ao" without ambient occlusion, a
        multisampled buffer (found in review: refused after ``prepare``, they had cost the next
        frame its object motion blur)."""
        if "ao" in outputs and "ssao.ao" not in self.frame.targets:
            raise ParameterError("output 'ao' needs ambient occlusion on: renderer.update(\"ssao\", enabled=True) "
                                 "(and no scene.ssao_options saying enabled=False), or [render] ssao = true in a "
                                 "scene file")
        msaa_only = [o for o in outputs if self.frame.targets[self.source_of(o)].samples > 1]
        if msaa_only:
            raise ParameterError(f"renderer {self.name!r} with msaa={self.msaa} cannot read back the multisampled "
                                 f"{', '.join(msaa_only)} buffer; render it with msaa=1")

    @_one_thread_at_a_time
    def render(self, scene, size=(1280, 720), outputs=("color",)) -> RenderResult:
        """Draw ``scene`` at ``size`` (width, height) and read back ``outputs`` (names from
        ``OUTPUTS``: "color" the tone-mapped sRGB8 image, "hdr" the radiance in cd/m² of the
        opaque surfaces (their screen-space bounce light included), "radiance" everything drawn,
        "exposed" what the tone curve reads, "depth", "normals", "lightbuffer", "ao"); a frame
        that raises changes no state of the renderer."""
        size = check_size(size)
        limit = int(self.gpu.device.limits.get("max-texture-dimension-2d", MAX_SIZE))
        if max(size) > limit:
            raise ParameterError(f"size {size[0]}x{size[1]} exceeds this adapter's largest texture ({limit} px a side); "
                                 f"render at most {limit}x{limit}")
        if isinstance(outputs, str):
            outputs = (outputs,)  # one name, not its letters
        if not isinstance(outputs, (tuple, list)) or not all(isinstance(o, str) for o in outputs):
            raise ParameterError(f"outputs must be output names (a str, or a tuple or list of them) from "
                                 f"{', '.join(OUTPUTS)}; got {outputs!r}")
        check_scene(scene, "render")
        bad = [o for o in outputs if o not in OUTPUTS]
        if bad:
            raise ParameterError(f"unknown output(s) {bad}; choose from {', '.join(OUTPUTS)}")
        missing = [o for o in outputs if o not in self.SOURCES and o not in CHAIN_OUTPUTS]
        if missing:
            raise ParameterError(f"renderer {self.name!r} has no {', '.join(missing)} buffer; "
                                 f"it provides {', '.join((*self.SOURCES, *CHAIN_OUTPUTS))}")
        self.prepare(scene)
        try:
            self._check_readable(outputs)
        except ParameterError:  # refused after prepare: the next frame still blurs against the last drawn
            self._prepare_failed()
            raise
        sources = sorted({self.source_of(o) for o in outputs})
        ctx, raw = self._run(scene, size, tuple(sources))
        exp = self.data.exposure
        arrays = {}
        for o in outputs:
            a = raw[self.source_of(o)]
            if o == "color":
                arrays[o] = a
            elif o in ("hdr", "radiance"):  # as stored (a NaN or inf here is the renderer's, for tests to see)
                x = a[..., :3].astype(np.float32)
                x /= np.float32(exp)  # in place: a 16384² frame's copy is 3 GB
                arrays[o] = x
            elif o == "exposed":  # as the tone curve reads it (hdr_sanitize)
                e = np.nan_to_num(a[..., :3].astype(np.float32), nan=0.0, posinf=65504.0, neginf=0.0)
                arrays[o] = np.clip(e, 0.0, 65504.0)
            elif o == "lightbuffer":  # as the resolve reads it: the buffer's scale and the exposure divided out
                arrays[o] = a.astype(np.float32) / np.float32(exp * LIGHT_BUFFER_SCALE)
            elif o in ("depth", "ao"):
                arrays[o] = a.astype(np.float32)
            elif o == "normals":
                n = oct_decode_u16_np(a[..., :2])
                arrays[o] = np.where(a[..., 3:4] > 0, n, 0.0).astype(np.float32)
        stats = dict(ctx.stats)
        stats["instances"] = self.data.instance_count + self.data.transparent_count  # opaque + blended drawn
        stats["lights"] = dict(self.data.light_counts)
        stats["scene_cpu_ms"] = dict(self.data.cpu_ms)  # transforms, cull, sort, pack+upload (+ counts)
        return RenderResult(size, exp, arrays, stats)


def _redrawn_stats(first: dict, redraw: dict) -> dict:
    """The stats of a frame drawn again (auto-exposure's redraw): the first draw's — its shadow maps,
    skinned vertices, culling, paths — with the draws' GPU time, passes and draw calls added up."""
    out = dict(first)
    for k in ("draw_calls", "passes"):
        out[k] = first.get(k, 0) + redraw.get(k, 0)
    if "gpu_ms" in redraw:
        ms = dict(first.get("gpu_ms", {}))
        for name, t in redraw["gpu_ms"].items():
            ms[name] = ms.get(name, 0.0) + t
        out["gpu_ms"] = ms
    return out


def check_scene(scene, what: str) -> None:
    """``scene`` must be a prepass Scene (a SceneFile, what load_scene_file returns, holds one)."""
    from ..scene import Scene

    if not isinstance(scene, Scene):
        hint = " (a SceneFile holds one: pass its .scene)" if hasattr(scene, "scene") else ""
        raise ParameterError(f"{what} needs a prepass Scene, got {type(scene).__name__}{hint}")


def check_size(size) -> tuple[int, int]:
    try:
        w, h = size
    except Exception:
        raise ParameterError(f"size must be (width, height), got {size!r}") from None
    if any(not is_integer(x) for x in (w, h)):
        raise ParameterError(f"size must be two integers (width, height), got {size!r}")
    w, h = int(w), int(h)
    if not (1 <= w <= MAX_SIZE and 1 <= h <= MAX_SIZE):
        raise ParameterError(f"size must be within 1..{MAX_SIZE} in each dimension, got {w}x{h}")
    return w, h
