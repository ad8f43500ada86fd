"""Auto-exposure (frame pass ``"exposure"``): meter the scene, adapt, rescale the HDR image.

The renderers write HDR pre-exposed (DESIGN §1): every light, the ambient and the background ×
the frame's pre-exposure. With auto-exposure on, a compute reduction meters the log-average
luminance L_avg of that image (in cd/m²: the pre-exposure divided back out; pixels darker than
``min_luminance`` are not metered), the target is the reflected-light meter's
EV100 = log2(L_avg·100/12.5) (Filament's K = 12.5), clamped to [min_ev100, max_ev100], and for
sequences the EV moves towards it as EV ← EV + (EV_target − EV)·(1 − e^(−Δt·speed)) — Δt the time
between frames (1/frame_rate of the camera), ``speed`` the camera's ``adaptation_speed``. The
image is then scaled by exposure(EV − compensation)/pre-exposure into ``exposure.hdr``, so every
later pass (bloom's threshold, the EXR output) sees the auto-exposed image.

**Pre-exposure** (Frostbite's, Filament's and Unreal's way; ``pre_exposure`` and ``after_frame``,
called by the renderer around each frame): the fp16 targets keep ~30 EV of range, so an image
pre-exposed with the camera's *settings* far off the scene loses its precision or flushes to 0
before the meter sees it (a 0.003 cd light under ISO 100 settings metered nothing). A frame that
follows another is therefore written at the exposure the last frame adapted to, within [target −
10, target + 6] EV of what it metered; the first frame of a shot (or after a cut, ``reset``) at the
settings' EV or ``seen_limit_ev``, whichever is lower (EV 8.45 at the defaults: there a pixel at
``min_luminance`` is still 4 × fp16's smallest value, so the meter sees every pixel it meters), and
when its meter lands more than 6 EV below or 10 EV above that — or meters nothing while it could
have missed something — it is drawn again with the exposure it metered (at the seen limit when it
metered nothing), at most three draws; it is written at most 24 EV below the limit (there a pixel
at min_luminance is stored at 4). A frame that follows another and meters nothing, or under half
the pixels the last one metered (the scene fell ~20 EV at once, below what fp16 keeps at that
exposure, perhaps all but its emitters), has the next one — a probe — written at the seen limit;
a probe that finds twice the pixels or more is drawn again as a first frame, jumping there. A first
frame or probe that meters nothing where it sees every metered pixel (at or below ``min_ev100``
without a seen limit) is black: it holds the EV, and the frames after it are written as a first
frame is (without a seen limit, at or below ``min_ev100``); the first of them that meters something
beyond a first frame's window is drawn again as one, jumping there. Emissive materials and particles keep their unit, the
settings' exposure (the view's emission scale, lib/view.wgsl).

The state (adapted EV100, this frame's average, the correction) lives on the GPU across frames;
``state()`` reads it back, ``reset()`` makes the next frame jump to its target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ParameterError
from ...frame.resources import Target
from .base import HDR_FORMAT, PostFXPass, check_enabled, check_range, physical_camera, stage_entries

TILE = 64  # pixels per workgroup side (16×16 invocations, 4×4 pixels each)
STATE_FIELDS = ("ev100", "valid", "average", "count", "correction", "target_ev100")
#: a first frame is drawn again when its meter's target is outside [pre − 6, pre + 10] EV of the
#: EV it was pre-exposed for: below, the image's mid grey is stored under 2⁻⁹ and its shadows in
#: fp16's subnormals; above, its highlights (6 EV over mid grey) near fp16's top
REDRAW_BELOW_EV, REDRAW_ABOVE_EV = 6.0, 10.0
#: draws of one first frame at most (the settings', then the meter's, once more if that was far too)
MAX_DRAWS = 3
#: the smallest positive fp16 value (a subnormal): a pre-exposed pixel below half of it is stored as 0
F16_TINY = 2.0 ** -24
#: the pre-exposure keeps a pixel at ``min_luminance`` this many times F16_TINY: the meter sees every
#: pixel it meters (a draw exposed for a brighter scene is blind to the dim ones it would meter)
SEEN_MARGIN = 4.0
#: a first frame is written at most this far below the seen limit: there a pixel at min_luminance
#: is stored at 4 (night settings far below a scene had clipped every pixel under min_luminance,
#: and the frame read as black, found in review)
SEEN_RANGE_EV = 24.0
#: a following frame that meters fewer than this fraction of the last frame's pixels has the next
#: written at the seen limit: it may have lost a part of the scene under fp16 (found in review:
#: after a 20 EV drop only a scene's emitters were metered, and the exposure never came down)
LOST_FRACTION = 0.5


@dataclass
class AutoExposureOptions:
    enabled: bool | None = None  # None: on when the camera has auto_exposure
    speed: float | None = None  # adaptation rate in 1/s, [0, 100]; None: the camera's adaptation_speed (else 2)
    frame_time: float | None = None  # s between frames, (0, 10]; None: 1/frame_rate of the camera (else 1/24)
    min_ev100: float = -6.0  # the meter's range
    max_ev100: float = 24.0
    min_luminance: float = 1e-4  # cd/m²: darker pixels (the empty sky of a night scene) are not metered

    def validate(self):
        check_enabled(self.enabled, "exposure")
        check_range("exposure speed", self.speed, 0.0, 100.0, allow_none=True)
        check_range("exposure frame_time", self.frame_time, 1e-6, 10.0, allow_none=True)
        check_range("exposure min_ev100", self.min_ev100, -20.0, 40.0)
        check_range("exposure max_ev100", self.max_ev100, -20.0, 40.0)
        check_range("exposure min_luminance", self.min_luminance, 0.0, 1e9)
        if self.min_ev100 > self.max_ev100:
            raise ParameterError(f"exposure min_ev100 {self.min_ev100:g} must not exceed max_ev100 {self.max_ev100:g}")


class AutoExposurePass(PostFXPass):
    name = "exposure"
    shader = "postfx/exposure.wgsl"
    Options = AutoExposureOptions
    output = "exposure.hdr"

    def __init__(self, **options):
        super().__init__(**options)
        self._state = None
        self._partials = None
        self._reset = True
        self._shot = None  # (scene, camera) of the last frame that metered, or None (the pass was off)
        self._before = None  # (_shot, _reset) before this frame's prepare (frame_failed)
        self._adapted_ev = None  # the EV100 the last frame that ran adapted to (its state, read back)
        self._probe = False  # the last frame lost the scene: the next is a probe at the seen limit
        self._draws = 0  # draws of this frame so far
        self._last_target = None  # the last frame's metered target EV100, None when it metered nothing
        self._black = False  # a first frame or probe written where it sees everything metered nothing
        # the frame being drawn is a probe / watches a black view
        self._drawing_probe = self._drawing_watch = False
        self.last_state = {}  # state() of the last frame, as read back after it
        self._drawn = None  # (pre-exposure, reset) of the last draw recorded

    def prepare(self, scene, data) -> bool:
        self._before = (self._shot, self._reset)  # frame_failed's rollback
        changed = super().prepare(scene, data)
        # a cut — another scene or camera — or auto-exposure switched back on: the first frame takes
        # the metered exposure at once instead of adapting from a shot that is not this one
        shot = (id(scene), id(scene.camera)) if self.active else None
        if self.active and shot != self._shot:
            self._reset = True
        self._shot = shot
        return changed

    def frame_failed(self) -> None:
        """The frame did not run: the next one compares its shot with the last frame that did (a
        refused frame with another camera had made the old camera's return a cut, found in review)."""
        if self._before is not None:
            self._shot, self._reset = self._before
        self._drawn = None
        self._drawing_probe = self._drawing_watch = False

    def camera_enables(self, camera) -> bool:
        phys = physical_camera(camera)
        return phys is not None and phys.auto_exposure

    def active_writes(self):
        return (Target.of(self.output),)

    def reset(self) -> None:
        """The next frame takes its metered exposure at once (no adaptation)."""
        self._reset = True

    # -- pre-exposure (the renderer calls these around each frame) ---------------------------------
    # EVs here are the exposure's own, without the compensation: a pre-exposure 1/(1.2·2^E) keeps
    # a scene metered at EV T with its mid grey stored at 0.104·2^(T − E), whatever the compensation
    # (which the correction applies: found in review, windows on the compensated scale had flushed
    # a scene's dark half at EC −5 and its frames alternated between two exposures)
    @staticmethod
    def _ev_of(exposure: float) -> float:
        """The EV100 whose exposure 1/(1.2·2^EV) is ``exposure``."""
        return float(np.log2(1.0 / (1.2 * exposure)))

    @staticmethod
    def _exposure_of(ev100: float) -> float:
        from ...scene.camera import exposure_from_ev100

        return exposure_from_ev100(ev100)

    def seen_limit_ev(self) -> float | None:
        """The highest EV100 a first frame is written at so that it holds every pixel the meter
        meters: min_luminance × its exposure at least SEEN_MARGIN × F16_TINY (EV 8.45 at the
        defaults); None when min_luminance is 0 (no exposure holds every pixel)."""
        o = self.effective
        if o.min_luminance <= 0:
            return None
        return self._ev_of(SEEN_MARGIN * F16_TINY / o.min_luminance)

    def _first_ev(self) -> float:
        """Where a first frame is written: the settings' EV, within [limit − SEEN_RANGE_EV, limit]
        of the seen limit (the settings' EV without one)."""
        ev, limit = self._ev_of(self.settings_exposure()), self.seen_limit_ev()
        return ev if limit is None else min(max(ev, limit - SEEN_RANGE_EV), limit)

    def _watch_ev(self) -> float:
        """Where a black view is watched, from this frame's options: as its first frame is written
        (within the seen limit: it sees every pixel the meter meters, and the picture stays);
        without a seen limit, where it was found black — the settings' EV or min_ev100, whichever
        is lower (found in review: watched at the settings' EV, a dim light that came on stayed
        flushed for good; fixed when found, an option changed meanwhile left it blind)."""
        ev = self._first_ev()
        return ev if self.seen_limit_ev() is not None else min(ev, float(self.effective.min_ev100))

    def _probe_ev(self) -> float:
        """Where a frame that looks for the scene again is written: the seen limit (it sees every
        pixel the meter meters, and clips only past 2.7·10⁷ cd/m² at the defaults); the meter's
        darkest, min_ev100, without one."""
        limit = self.seen_limit_ev()
        return float(self.effective.min_ev100) if limit is None else limit

    def settings_exposure(self) -> float:
        """The exposure of the camera's settings (the scene's, as SceneData takes it)."""
        scene = self.chain.scene if self.chain is not None else None
        return float(scene.exposure) if scene is not None else 1.0

    def pre_exposure(self, cut: bool) -> float | None:
        """The exposure this frame's targets are written with (only while active, else None): a
        first frame — ``cut`` (the renderer's: another size or model), a reset — at the settings'
        EV or seen_limit_ev, whichever is lower (so that its meter sees the whole scene, found by a
        user's journey: written at bright-day settings a dim floor flushed, only its emitters were
        metered), and at most SEEN_RANGE_EV below it; a probe — the last frame lost the scene — at
        ``_probe_ev``; while the view is black, at ``_watch_ev``; any other frame at
        the EV it adapted to, within [target − 10, target + 6] of what it last metered (its
        precision and its highlights kept while the camera adapts)."""
        self._draws = 0
        if not self.active:
            return None
        if cut or self._reset or self._adapted_ev is None:
            return self._exposure_of(self._first_ev())
        if self._probe:  # where it sees every metered pixel (after_frame: a jump if it finds them)
            self._drawing_probe = True
            return self._exposure_of(self._probe_ev())
        if self._black:  # watched where it was found black: the picture stays, a light is metered
            self._drawing_watch = True
            return self._exposure_of(self._watch_ev())
        ev = self._adapted_ev
        if self._last_target is not None:
            ev = min(max(ev, self._last_target - REDRAW_ABOVE_EV), self._last_target + REDRAW_BELOW_EV)
        return self._exposure_of(ev)

    @property
    def probing(self) -> bool:
        """The last frame, following another, metered nothing or under half the pixels the one
        before it metered: the next is a probe at the seen limit, to find the scene again (its
        picture may differ from the last one's)."""
        return self._probe and self.active

    def after_frame(self) -> float | None:
        """Read back the state of the frame just drawn (its adapted EV feeds the next frame's
        pre-exposure); for a first frame metered far from the exposure it was written with, or a
        probe that found what the last frame lost, the pre-exposure to draw it again with as a first
        frame (that draw jumps to its target), else None."""
        if not self.active or self._drawn is None:
            return None
        pre, reset = self._drawn
        self._drawn = None
        self._draws += 1
        before = self.last_state.get("count", 0.0)
        st = self.last_state = self.state()
        count = st["count"]
        self._adapted_ev = st["ev100"]
        self._last_target = st["target_ev100"] if count > 0 else None
        if not reset:
            was_probe, self._drawing_probe = self._drawing_probe, False
            was_watch, self._drawing_watch = self._drawing_watch, False
            if was_watch and count > 0:
                # a black view lit: where what it meters is beyond the window of a first frame, drawn
                # again as one at it (watched at the meter's darkest, a sun had clipped that frame:
                # found in review); else it adapts on (a pan back from an empty sky: no jump)
                self._black = False
                target, drawn_ev = st["target_ev100"], self._ev_of(pre)
                if not drawn_ev - REDRAW_BELOW_EV <= target <= drawn_ev + REDRAW_ABOVE_EV:
                    self._reset = True
                    return self._exposure_of(target)
                return None
            if count > 0:
                self._black = False
            if was_probe:
                self._probe = False
                if count == 0:  # nothing where it sees every metered pixel: black, watched
                    self._black = True
                elif count * LOST_FRACTION >= before:
                    # it found what the last frame lost (twice its pixels or more): the frame is drawn
                    # again as a first frame, jumping to it (a pan that only left the scene, its
                    # count as the last frame's, adapts on: found in review, a jump had popped it)
                    self._reset = True
                    return self._exposure_of(st["target_ev100"])
                return None
            # metered nothing, or under half the pixels the last frame metered: the scene may have
            # fallen under fp16 at this exposure (found in review: after a 20 EV drop only a scene's
            # emitters stayed metered, the exposure never came down) — the next frame is a probe;
            # not while the view is black (watched), nor without a seen limit, where a probe clips
            # (min_luminance 0: a pan had given a clipped frame)
            lost = count == 0 or (self.seen_limit_ev() is not None and count < LOST_FRACTION * before)
            self._probe = lost and not self._black
            return None
        self._probe = False
        drawn_ev = self._ev_of(pre)
        if count == 0:  # nothing metered: flushed to 0, or black
            limit = self.seen_limit_ev()
            if drawn_ev <= (float(self.effective.min_ev100) if limit is None
                            else max(float(self.effective.min_ev100), limit)) + 1e-6:
                # black: that draw saw every pixel the meter meters (it holds the settings' EV); the
                # frames after it are watched there (a viewer of a black view settles)
                self._black = True
                return None
            target = self._probe_ev()
        else:
            self._black = False
            target = st["target_ev100"]
            if drawn_ev - REDRAW_BELOW_EV <= target <= drawn_ev + REDRAW_ABOVE_EV:
                return None
        if self._draws >= MAX_DRAWS:
            return None
        self._reset = True
        return self._exposure_of(target)

    def state(self, gpu=None) -> dict:
        """The GPU state after the last frame: ev100, average (cd/m²), count, correction, …"""
        from ...gpu.readback import read_buffer

        if self._state is None:
            return {}
        dev = self._state._prepass_device
        vals = read_buffer(dev, self._state, np.float32)
        return {k: float(v) for k, v in zip(STATE_FIELDS, vals)}

    def timing(self) -> tuple[float, float]:
        """(Δt, speed) of this frame."""
        o, phys = self.effective, physical_camera(self.camera)
        dt = o.frame_time if o.frame_time is not None else (1.0 / phys.frame_rate if phys else 1.0 / 24.0)
        speed = o.speed if o.speed is not None else (phys.adaptation_speed if phys else 2.0)
        return dt, speed

    def record(self, ctx, encoder) -> None:
        import wgpu

        dev = ctx.device
        w, h = ctx.size
        tx, ty = (w + TILE - 1) // TILE, (h + TILE - 1) // TILE
        if self._state is None or self._state._prepass_device is not dev:
            self._state = dev.create_buffer(label="exposure-state", size=32, usage=wgpu.BufferUsage.STORAGE
                                            | wgpu.BufferUsage.COPY_SRC | wgpu.BufferUsage.COPY_DST)
            self._state._prepass_device = dev
            self._reset = True
        if self._partials is None or self._partials.size < 8 * tx * ty:
            self._partials = dev.create_buffer(label="exposure-partials", size=8 * tx * ty,
                                               usage=wgpu.BufferUsage.STORAGE)
        if getattr(ctx.data, "was_cut", False):  # the renderer's cut: another scene, camera, size or model
            self._reset = True
        o, phys = self.effective, physical_camera(self.camera)
        dt, speed = self.timing()
        pre = float(ctx.data.exposure)
        # the settings' EV100: what a first frame that meters nothing holds (the settings' exposure
        # is the pre-exposure over the emission scale, lib/view.wgsl)
        settings_ev = self._ev_of(pre / float(getattr(ctx.data, "emission_scale", 1.0))) + (
            phys.exposure_compensation if phys else 0.0)
        meter = np.zeros(16, np.float32)
        meter[0:4] = (pre, o.min_luminance, o.min_ev100, o.max_ev100)
        meter[4:8] = (dt, speed, phys.exposure_compensation if phys else 0.0, 1.0 if self._reset else 0.0)
        meter.view(np.uint32)[8:12] = (w, h, tx, tx * ty)
        meter[12] = settings_ev
        self._drawn = (pre, self._reset)
        self._reset = False
        ubuf = self.uniform(ctx, "meter", meter)

        cbgl = self.layout(ctx, "exposure-meter", stage_entries(["hdr", "uniform", "storage_rw", "storage_rw"]))
        from ..common import pipeline_layout

        layout = pipeline_layout(ctx.gpu, "exposure-meter", [cbgl])

        def compute(entry):
            from ...shaders.compose import shader_module

            return ctx.gpu.caches.pipelines.get(
                ("exposure", entry, id(layout)),
                lambda: dev.create_compute_pipeline(label=f"exposure-{entry}", layout=layout, compute={
                    "module": shader_module(ctx.gpu, self.shader), "entry_point": entry}))

        bg = self.bind_group(ctx, cbgl, [ctx.view(self.source), ubuf, self._partials, self._state])
        cp = self.begin_compute_pass(ctx, encoder, "exposure meter")
        cp.set_bind_group(0, bg)
        cp.set_pipeline(compute("cs_reduce"))
        cp.dispatch_workgroups(tx, ty, 1)
        cp.set_pipeline(compute("cs_adapt"))
        cp.dispatch_workgroups(1, 1, 1)
        cp.end()

        entries = stage_entries(["hdr", "uniform"])
        entries.append({**stage_entries(["storage"])[0], "binding": 4})
        abgl = self.layout(ctx, "exposure-apply", entries)
        pipe = self.fullscreen(ctx, "exposure-apply", self.shader, [abgl], "fs_apply", [HDR_FORMAT])
        abg = self.bind_group(ctx, abgl, {0: ctx.view(self.source), 1: ubuf, 4: self._state})
        self.draw_fullscreen(ctx, encoder, "exposure apply", pipe, [abg], [ctx.view(self.output)])
