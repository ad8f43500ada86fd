"""The end of the PostFX chain: colour, tone curve and sRGB into ``output.color`` (rgba8unorm).

ToneMapPass (frame pass ``"tonemap"``; ``OutputPass`` is the same class) reads the exposed HDR
image — the renderer's pre-exposed HDR target, or the last active camera effect's — through
``hdr_sanitize`` and applies, all in linear HDR until the tone curve (passes/output.wgsl):

    ×2^exposure_compensation → lens vignette (cos⁴) → film grain (∝ √(ISO/100), seeded)
    → white balance (Bradford LMS via XYZ) → saturation → contrast → lift/gamma/gain (ASC CDL)
    → tone curve (ACES fitted | Reinhard extended | Hable filmic | linear clamp) → sRGB

Every stage that is neutral is skipped (a flag, not a multiply by one), so the default — no
physical camera, every option at its default — is exactly ACES fitted then sRGB, as the
foundation's output pass was. Options left at ``None`` come from the scene's camera (its model's
look, its white balance and ISO); a value overrides the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...checks import is_choice, is_integer
from ...errors import ParameterError
from ...frame.resources import Target
from .base import HDR_FORMAT, PostFXChain, PostFXPass, check_range, physical_camera, stage_entries
from .color import NEUTRAL_K

OPERATORS = {"aces": 0, "reinhard": 1, "hable": 2, "linear": 3}
#: bits of the uniform's flags.y: which stages run
F_EXPOSURE, F_WHITE_BALANCE, F_VIGNETTE, F_GRAIN, F_SATURATION, F_CONTRAST, F_LGG = (1 << i for i in range(7))
GRAIN_SCALE = 0.1  # amount = grain · √(ISO/100) · GRAIN_SCALE (the relative std is amount/√6)


def _vec3(name, v, lo, hi):
    try:
        a = np.asarray(v, np.float64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"tonemap {name} must be three numbers, got {v!r}") from None
    if a.shape != (3,) or not np.isfinite(a).all() or (a < lo).any() or (a > hi).any():
        raise ParameterError(f"tonemap {name} must be three numbers in [{lo:g}, {hi:g}], got {v!r}")
    return tuple(float(x) for x in a)


@dataclass
class ToneMapOptions:
    operator: str | None = None  # aces | reinhard | hable | linear; None: the camera look's (else aces)
    white: float = 4.0  # Reinhard extended: the exposed value that maps to white, [1, 1000]
    exposure_compensation: float = 0.0  # EV at the tone curve, [-10, 10] (the camera's own is in its exposure)
    white_balance_k: float | None = None  # K, [1000, 15000]; 6504 = neutral; None: the camera's (else none,
    #                                        or 6504 K where a tint is set)
    tint: float | None = None  # [-1, 1]; None: the camera's (else 0)
    saturation: float | None = None  # [0, 4]; None: the camera look's (else 1)
    contrast: float | None = None  # [0.25, 4] around mid grey; None: the camera look's (else 1)
    lift: tuple = (0.0, 0.0, 0.0)  # ASC CDL offset per channel, [-1, 1]
    gamma: tuple = (1.0, 1.0, 1.0)  # 1/power per channel, [0.1, 10]
    gain: tuple = (1.0, 1.0, 1.0)  # ASC CDL slope per channel, [0, 10]
    vignette: float | None = None  # [0, 1] of the lens's cos⁴ falloff; None: the camera look's (else 0)
    grain: float | None = None  # [0, 1], × √(ISO/100); None: the camera look's (else 0)
    grain_seed: int = 0  # grain pattern; change it per frame to animate the grain

    def validate(self):
        from ...scene.camera import TONEMAPS

        if self.operator is not None and not is_choice(self.operator, TONEMAPS):
            raise ParameterError(f"tonemap operator must be one of {', '.join(map(repr, TONEMAPS))} or None, "
                                 f"got {self.operator!r}")
        check_range("tonemap white", self.white, 1.0, 1000.0)
        check_range("tonemap exposure_compensation", self.exposure_compensation, -10.0, 10.0)
        check_range("tonemap white_balance_k", self.white_balance_k, 1000.0, 15000.0, allow_none=True)
        check_range("tonemap tint", self.tint, -1.0, 1.0, allow_none=True)
        check_range("tonemap saturation", self.saturation, 0.0, 4.0, allow_none=True)
        check_range("tonemap contrast", self.contrast, 0.25, 4.0, allow_none=True)
        check_range("tonemap vignette", self.vignette, 0.0, 1.0, allow_none=True)
        check_range("tonemap grain", self.grain, 0.0, 1.0, allow_none=True)
        self.lift = _vec3("lift", self.lift, -1.0, 1.0)
        self.gamma = _vec3("gamma", self.gamma, 0.1, 10.0)
        self.gain = _vec3("gain", self.gain, 0.0, 10.0)
        if not is_integer(self.grain_seed) \
                or not 0 <= self.grain_seed < 2**32:
            raise ParameterError(f"tonemap grain_seed must be an integer in [0, 2³²), got {self.grain_seed!r}")


class ToneMapPass(PostFXPass):
    name = "tonemap"
    shader = "passes/output.wgsl"
    Options = ToneMapOptions

    def __init__(self, source: str = "material.hdr", **options):
        super().__init__(**options)
        PostFXChain(source, None, [self])  # alone until output_chain puts it in a chain

    @property
    def active(self) -> bool:
        return True

    def active_writes(self):
        return (Target.of("output.color"),)

    def settings(self, size) -> dict:
        """This frame's effective settings: options, else the camera's, else neutral."""
        o, cam = self.effective, self.camera
        phys = physical_camera(cam)
        look = phys.look if phys is not None else None

        def pick(value, from_look, default):
            if value is not None:
                return value
            return getattr(look, from_look) if look is not None else default

        wb = o.white_balance_k if o.white_balance_k is not None else (phys.white_balance_k if phys else None)
        tint = o.tint if o.tint is not None else (phys.tint if phys else 0.0)
        if wb is None and tint:  # a tint alone shifts the neutral white (it had done nothing, silently)
            wb = NEUTRAL_K
        fov = float(cam.fov_y_deg(size[0] / size[1])) if cam is not None else 50.0
        tan_v = float(np.tan(np.radians(fov) / 2.0))
        return {
            "operator": pick(o.operator, "tonemap", "aces"),
            "white": o.white,
            "exposure_compensation": o.exposure_compensation,
            "white_balance_k": wb, "tint": tint if wb is not None else 0.0,
            "saturation": pick(o.saturation, "saturation", 1.0),
            "contrast": pick(o.contrast, "contrast", 1.0),
            "lift": o.lift, "gamma": o.gamma, "gain": o.gain,
            "vignette": pick(o.vignette, "vignette", 0.0),
            "grain": pick(o.grain, "grain", 0.0),
            "iso": phys.iso if phys is not None else 100.0,
            "grain_seed": int(o.grain_seed),
            "tan_half_fov": (tan_v * size[0] / size[1], tan_v),
        }

    def pack(self, size) -> np.ndarray:
        from .color import white_balance_gain

        s = self.settings(size)
        f = np.zeros(24, np.float32)
        flags = 0
        if s["exposure_compensation"] != 0.0:
            flags |= F_EXPOSURE
        if s["white_balance_k"] is not None:
            flags |= F_WHITE_BALANCE
            f[16:19] = white_balance_gain(s["white_balance_k"], s["tint"])
        if s["vignette"] > 0.0:
            flags |= F_VIGNETTE
        amount = s["grain"] * np.sqrt(s["iso"] / 100.0) * GRAIN_SCALE
        if amount > 0.0:
            flags |= F_GRAIN
        if s["saturation"] != 1.0:
            flags |= F_SATURATION
        if s["contrast"] != 1.0:
            flags |= F_CONTRAST
        if s["lift"] != (0.0, 0.0, 0.0) or s["gamma"] != (1.0, 1.0, 1.0) or s["gain"] != (1.0, 1.0, 1.0):
            flags |= F_LGG
        f[0:4] = (2.0 ** s["exposure_compensation"], s["white"], s["saturation"], s["contrast"])
        f[4:7], f[8:11], f[12:15] = s["lift"], s["gamma"], s["gain"]
        f[20:24] = (*s["tan_half_fov"], s["vignette"], amount)
        tail = np.zeros(4, np.uint32)
        tail[:3] = (OPERATORS[s["operator"]], flags, s["grain_seed"])
        return np.concatenate([f.view(np.uint32), tail])

    def record(self, ctx, encoder) -> None:
        bgl = self.layout(ctx, "tonemap", stage_entries(["hdr", "uniform"]))
        data = self.pack(ctx.size)
        # the operator and the enabled stages are compile-time constants of the pipeline: a uniform
        # branch per stage cost lavapipe ~10 ms per 1280×720 frame; a variant per grade costs nothing
        op, flags = int(data[-4]), int(data[-3])
        pipe = self.fullscreen(ctx, "tonemap", self.shader, [bgl], "fs_main", ["rgba8unorm"],
                               defines={"TONE_OPERATOR": op, "TONE_FLAGS": flags})
        ubuf = self.uniform(ctx, "tone", data)
        bg = self.bind_group(ctx, bgl, [ctx.view(self.source), ubuf])
        self.draw_fullscreen(ctx, encoder, self.name, pipe, [bg], [ctx.view("output.color")])


#: the foundation's name for the pass that writes output.color
OutputPass = ToneMapPass

__all__ = ["GRAIN_SCALE", "OPERATORS", "OutputPass", "ToneMapOptions", "ToneMapPass", "HDR_FORMAT"]
