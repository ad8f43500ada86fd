"""Cameras: the perspective ``Camera`` (view and reverse-Z projection matrices), the
``PhysicalCamera`` (aperture, shutter, ISO, focal length, focus → exposure and the PostFX
chain's settings), the camera models (``CAMERA_MODELS``) and exposure metering (``meter``).

Conventions (DESIGN §3): right-handed, +Y up, the camera looks down −Z in view
space; matrices are float64 numpy (the renderer uploads them as float32),
column-vector convention (``M @ v``).

Projection is an *infinite* reverse-Z perspective: a point at view depth
z (< 0) maps to NDC depth = near / (−z), so the near plane is at depth 1 and
infinity at depth 0. Depth tests use ``greater``; the depth buffer clears to 0.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np

from ..checks import is_choice, real_array, real_number, real_or_none
from ..errors import ParameterError
from .tree import WORLD_LIMIT

log = logging.getLogger("prepass.camera")

#: every camera's vertical field of view, degrees (a plain Camera's and a physical one's)
FOV_RANGE_DEG = (0.1, 179.0)
#: the smallest near plane (m): below ~1e-20 the reverse-Z depths and their inverses leave float32
#: (at 1e-30 the light volumes and the G-buffer reconstruction lose every light; at 1e-38 the frame is black)
NEAR_MIN = 1e-9


def _vec3(value, name) -> np.ndarray:
    try:
        a = real_array(value, name, copy=True).reshape(-1)  # the caller's array stays theirs
    except ParameterError:
        raise ParameterError(f"camera {name} must be three finite numbers, got {value!r}") from None
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ParameterError(f"camera {name} must be three finite numbers, got {value!r}")
    # the view matrix is uploaded as float32: its translation, −R·p, is as long as p
    m = float(np.abs(a).max())
    length = m * float(np.linalg.norm(a / m)) if m > 0 else 0.0  # (scaled: |a|² overflows past 1e154)
    if name != "up" and not length < WORLD_LIMIT:
        raise ParameterError(f"camera {name} must lie within {WORLD_LIMIT:g} m of the origin (the GPU's 32-bit "
                             f"floats, as the scene's objects), got {value!r}")
    return a


def look_at(position, target, up) -> np.ndarray:
    """World → view matrix (4×4 float64) for a camera at ``position`` looking at ``target``."""
    p, t, u = (np.asarray(x, dtype=np.float64) for x in (position, target, up))
    f = t - p
    u = u / max(float(np.abs(u).max()), 1e-300)  # scaled first: |up|² of 1e200 overflows (a direction only)
    fl = np.linalg.norm(f)
    if fl < 1e-12:
        raise ParameterError("camera target must differ from camera position")
    f = f / fl
    s = np.cross(f, u)
    sl = np.linalg.norm(s)
    if sl < 1e-9:
        raise ParameterError("camera up (default +Y) must not be parallel to the viewing direction (target − "
                             "position): give an up across it, e.g. up = [0, 0, -1] for a camera looking straight down")
    s = s / sl
    uu = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, uu, -f
    m[:3, 3] = -m[:3, :3] @ p
    return m


def perspective_reverse_z(fov_y_deg: float, aspect: float, near: float) -> np.ndarray:
    """Infinite reverse-Z projection (4×4 float64); depth = near / −z_view."""
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 3] = near  # z_clip = near
    m[3, 2] = -1.0  # w_clip = −z_view
    return m


@dataclass
class Camera:
    """A pinhole camera: ``position`` and ``target`` in metres, ``up`` (default +Y), the vertical
    field of view ``fov_deg`` and the ``near`` plane distance in metres (reverse-Z with no far
    plane). Every assignment is checked; an unknown attribute name is an error. See
    ``PhysicalCamera`` for aperture, shutter, ISO, focal length and focus distance."""

    position: np.ndarray = field(default_factory=lambda: np.array([0.0, 2.0, 8.0]))
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    fov_deg: float = 50.0  # vertical field of view
    near: float = 0.1

    def __post_init__(self):
        look_at(self.position, self.target, self.up)  # validates (each field was, by __setattr__)

    #: the public attributes a camera has besides its class's properties: assigning any other
    #: public name is a typo (``cam.fov = 30``), which would otherwise render as if never written
    _ATTRIBUTES = ("position", "target", "up", "fov_deg", "near")

    def __setattr__(self, name, value):
        # every assignment is checked, between frames too (the physical camera's settings are
        # properties with checks of their own; its fov_deg is one)
        if not name.startswith("_") and name not in self._ATTRIBUTES:
            attr = getattr(type(self), name, None)
            if attr is None:
                raise ParameterError(f"unknown camera setting {name!r}; settings: {', '.join(self.setting_names())}")
            if not (isinstance(attr, property) and attr.fset is not None):  # a method, or a value it derives
                raise ParameterError(f"camera {name} is not a setting (it is read from the settings); settings: "
                                     f"{', '.join(self.setting_names())}")
        if name in ("position", "target", "up"):
            value = _vec3(value, name)
        elif name == "near":
            x = real_number(value)  # a 0-d array as a number; NaN for strings and bools
            if not (NEAR_MIN <= x < WORLD_LIMIT):  # (1e300 had uploaded as inf: a black frame)
                raise ParameterError(f"camera near must be a number in [{NEAR_MIN:g}, {WORLD_LIMIT:g}) m, "
                                     f"got {value!r}")
            value = x
        elif name == "fov_deg" and not isinstance(getattr(type(self), "fov_deg", None), property):
            x = real_number(value)
            if not (FOV_RANGE_DEG[0] <= x <= FOV_RANGE_DEG[1]):
                raise ParameterError(f"camera fov_deg must be a number in [{FOV_RANGE_DEG[0]:g}, {FOV_RANGE_DEG[1]:g}], "
                                     f"got {value!r}")
            value = x
        super().__setattr__(name, value)

    @classmethod
    def setting_names(cls) -> tuple:
        """The names a camera of this class takes (as keyword arguments and attributes)."""
        return cls._ATTRIBUTES

    def check(self) -> None:
        """Check position, target and up again (the renderer does, every frame): they are numpy
        arrays, and one edited in place (``cam.position[1] = y``) bypasses the assignment's check —
        a NaN had been reported as a non-finite view-projection matrix or a light's view-space
        position, a position of 1e30 m had rendered black."""
        for name in ("position", "target", "up"):
            try:
                _vec3(getattr(self, name), name)
            except ParameterError as exc:
                raise ParameterError(f"{exc} (edited in place since it was set?)") from None
        look_at(self.position, self.target, self.up)

    def view_matrix(self) -> np.ndarray:
        return look_at(self.position, self.target, self.up)

    def fov_y_deg(self, aspect: float) -> float:
        """The vertical field of view of an image ``aspect`` (width / height) wide: ``fov_deg``
        (a physical camera's depends on the aspect through its sensor fit)."""
        return float(self.fov_deg)

    def projection_matrix(self, aspect: float) -> np.ndarray:
        return perspective_reverse_z(self.fov_y_deg(aspect), aspect, self.near)


# =============================================================================
# The physical camera (DESIGN §4): what a real camera exposes, and nothing else
# =============================================================================
#: Documented ranges (Filament's for the exposure triangle). Every setter checks them.
APERTURE_RANGE = (0.5, 64.0)  # f-number N
SHUTTER_RANGE = (1.0 / 25000.0, 60.0)  # seconds
ISO_RANGE = (10.0, 204800.0)
SENSOR_RANGE_MM = (1.0, 100.0)  # each side
FOCAL_RANGE_MM = (1.0, 2000.0)
FOCUS_RANGE_M = (0.01, 1.0e5)
EXPOSURE_COMPENSATION_RANGE = (-10.0, 10.0)  # EV
#: a scene's EV100 (Scene.ev100, scene files' [render] ev100): night sky to beyond direct sun
EV100_RANGE = (-10.0, 30.0)
WHITE_BALANCE_RANGE_K = (1000.0, 15000.0)
TINT_RANGE = (-1.0, 1.0)
FRAME_RATE_RANGE = (1.0, 1000.0)  # frames per second (motion blur: the time between frames)
ADAPTATION_RANGE = (0.0, 100.0)  # 1/s; 0 = never adapt after the first frame
TONEMAPS = ("aces", "reinhard", "hable", "linear")
#: How an image whose aspect is not the sensor's takes its part of the sensor: "crop" — the
#: largest rectangle of the image's aspect on the sensor, what a real camera records (a 16:9 frame
#: of a 3:2 sensor uses its whole width, a 1:1 frame its whole height); "vertical" — the image's
#: height spans the sensor's height (a wider image sees past the sensor's sides: what a plain
#: camera made physical uses, so its shot holds at every aspect); "horizontal" — its width spans
#: the sensor's width.
SENSOR_FITS = ("crop", "vertical", "horizontal")


def ev100_from_settings(aperture: float, shutter: float, iso: float) -> float:
    """EV100 = log2(N²/t · 100/S) (the exposure value the settings give at ISO 100)."""
    return float(np.log2(aperture * aperture / shutter * 100.0 / iso))


def meter(camera, ev100: float, fixed=()) -> None:
    """Set the exposure-triangle settings of ``camera`` (a PhysicalCamera) not named in ``fixed``
    so that its EV100 is ``ev100`` where the ranges allow — the ISO first, then the shutter, then
    the aperture (a camera's program mode): a plain camera made physical keeps the scene's
    exposure for the settings the user did not give."""
    target = float(ev100)
    for name in ("iso", "shutter", "aperture"):
        if name in fixed:
            continue
        n, t, iso = camera.aperture, camera.shutter, camera.iso
        k = 2.0 ** target
        if name == "iso":
            value, (lo, hi) = n * n * 100.0 / (t * k), ISO_RANGE
        elif name == "shutter":
            value, (lo, hi) = n * n * 100.0 / (iso * k), SHUTTER_RANGE
        else:
            value, (lo, hi) = float(np.sqrt(k * t * iso / 100.0)), APERTURE_RANGE
        setattr(camera, name, float(np.clip(value, lo, hi)))
        if abs(camera.ev100 - target) < 1e-9:
            return


def _check_fit(value) -> str:
    if not is_choice(value, SENSOR_FITS):
        raise ParameterError(f"camera sensor_fit must be one of {', '.join(map(repr, SENSOR_FITS))}, got {value!r}")
    return str(value)


def exposure_from_ev100(ev100: float) -> float:
    """Exposure scale 1/(1.2·2^EV100): Filament's convention (a saturation-based sensor, q = 0.65,
    K = 12.5 reflected-light meter; the 1.2 is 78/(100·0.65))."""
    return 1.0 / (1.2 * 2.0 ** ev100)


def parse_shutter(value) -> float:
    """A shutter time in seconds from a number or a ``"1/125"`` string."""
    if isinstance(value, str):
        text = value.strip()
        try:
            if "/" in text:
                num, den = text.split("/", 1)
                return float(num) / float(den)
            return float(text)
        except (ValueError, ZeroDivisionError):
            raise ParameterError(f"shutter must be seconds such as 0.008 or 1/125, got {value!r}") from None
    if isinstance(value, bool):
        raise ParameterError(f"shutter must be a number of seconds, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"shutter must be seconds such as 0.008 or \"1/125\", got {value!r}") from None


def _number(value, name: str, lo: float, hi: float, unit: str = "", why: str = "") -> float:
    x = real_or_none(value)  # None for a string or a bool ("2.8" had passed as f/2.8, True as f/1)
    if x is None:
        raise ParameterError(f"camera {name} must be a number, got {value!r}")
    if not np.isfinite(x) or not (lo <= x <= hi):
        raise ParameterError(f"camera {name} must be in [{lo:g}, {hi:g}]{unit}{why}, got {value!r}")
    return x


def _check_aperture(v) -> float:
    return _number(v, "aperture", *APERTURE_RANGE, why=" (an f-number: f/0.5 to f/64, Filament's range)")


def _check_shutter(v) -> float:
    t = parse_shutter(v)
    if not np.isfinite(t) or not (SHUTTER_RANGE[0] * (1 - 1e-9) <= t <= SHUTTER_RANGE[1]):
        raise ParameterError(f"camera shutter must be in [1/25000, 60] s (Filament's range), got {v!r}")
    return t


def _check_iso(v) -> float:
    return _number(v, "iso", *ISO_RANGE, why=" (Filament's range)")


def _check_sensor(v) -> tuple:
    try:
        w, h = (float(x) for x in v)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"camera sensor_mm must be [width, height] in mm, got {v!r}") from None
    for x in (w, h):
        if not np.isfinite(x) or not (SENSOR_RANGE_MM[0] <= x <= SENSOR_RANGE_MM[1]):
            raise ParameterError(f"camera sensor_mm sides must be in [{SENSOR_RANGE_MM[0]:g}, "
                                 f"{SENSOR_RANGE_MM[1]:g}] mm, got {v!r}")
    return (w, h)


def _check_tonemap(v) -> str:
    if not is_choice(v, TONEMAPS):
        raise ParameterError(f"tonemap must be one of {', '.join(map(repr, TONEMAPS))}, got {v!r}")
    return v


def _check_bool(v, name) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise ParameterError(f"camera {name} must be true or false, got {v!r}")
    return bool(v)


@dataclass(frozen=True)
class CameraLook:
    """The picture style a camera model bundles: the tone curve and the filters after the lens.

    tonemap     one of TONEMAPS: "aces" (Narkowicz's ACES fit), "reinhard" (extended, white 4),
                "hable" (Uncharted 2 filmic), "linear" (clamp)
    bloom       bloom strength, [0, 1]; 0 turns the bloom pass off
    vignette    amount of the lens's natural cos⁴ falloff, [0, 1]; 0 = none, 1 = the physical cos⁴
    grain       film grain amount, [0, 1], scaled by √(ISO/100); 0 = none
    saturation  [0, 4], 1 = unchanged;  contrast: [0.25, 4] around mid grey 0.18, 1 = unchanged
    """

    tonemap: str = "aces"
    bloom: float = 0.0
    vignette: float = 0.0
    grain: float = 0.0
    saturation: float = 1.0
    contrast: float = 1.0

    def __post_init__(self):
        _check_tonemap(self.tonemap)
        for name, lo, hi in (("bloom", 0, 1), ("vignette", 0, 1), ("grain", 0, 1), ("saturation", 0, 4),
                             ("contrast", 0.25, 4)):
            object.__setattr__(self, name, _number(getattr(self, name), name, lo, hi))


#: every setting a camera model holds (besides its name and description), in listing order
MODEL_SETTINGS = ("sensor_mm", "sensor_fit", "focal_length_mm", "aperture", "shutter", "iso", "frame_rate",
                  "white_balance_k",
                  "tint", "exposure_compensation", "auto_exposure", "dof", "motion_blur", "tonemap", "bloom",
                  "vignette", "grain", "saturation", "contrast")
LOOK_SETTINGS = ("tonemap", "bloom", "vignette", "grain", "saturation", "contrast")


@dataclass(frozen=True)
class CameraModel:
    """A named preset: sensor, lens, exposure triangle, frame rate, colour and look, switched as one.

    ``dof = False`` makes a pinhole (infinite depth of field), ``motion_blur = False`` an
    instantaneous shutter; ``white_balance_k = None`` leaves the colour untouched (D65 white) — with
    a ``tint``, it shifts the neutral 6504 K."""

    name: str
    description: str = ""
    sensor_mm: tuple = (36.0, 24.0)
    sensor_fit: str = "crop"  # one of SENSOR_FITS
    focal_length_mm: float = 50.0
    aperture: float = 16.0
    shutter: float = 1.0 / 125.0
    iso: float = 100.0
    frame_rate: float = 24.0
    white_balance_k: float | None = None
    tint: float = 0.0
    exposure_compensation: float = 0.0
    auto_exposure: bool = False
    dof: bool = True
    motion_blur: bool = True
    look: CameraLook = field(default_factory=CameraLook)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError(f"a camera model needs a non-empty name, got {self.name!r}")
        s = object.__setattr__
        s(self, "sensor_mm", _check_sensor(self.sensor_mm))
        s(self, "sensor_fit", _check_fit(self.sensor_fit))
        s(self, "focal_length_mm", _number(self.focal_length_mm, "focal_length_mm", *FOCAL_RANGE_MM, " mm"))
        s(self, "aperture", _check_aperture(self.aperture))
        s(self, "shutter", _check_shutter(self.shutter))
        s(self, "iso", _check_iso(self.iso))
        s(self, "frame_rate", _number(self.frame_rate, "frame_rate", *FRAME_RATE_RANGE, " fps"))
        if self.white_balance_k is not None:
            s(self, "white_balance_k", _number(self.white_balance_k, "white_balance_k", *WHITE_BALANCE_RANGE_K, " K"))
        s(self, "tint", _number(self.tint, "tint", *TINT_RANGE))
        s(self, "exposure_compensation",
          _number(self.exposure_compensation, "exposure_compensation", *EXPOSURE_COMPENSATION_RANGE, " EV"))
        for b in ("auto_exposure", "dof", "motion_blur"):
            s(self, b, _check_bool(getattr(self, b), b))
        if not isinstance(self.look, CameraLook):
            raise ParameterError(f"camera model look must be a CameraLook, got {self.look!r}")

    @property
    def ev100(self) -> float:
        return ev100_from_settings(self.aperture, self.shutter, self.iso)

    def settings(self) -> dict:
        """Every setting by name (look settings flattened), in MODEL_SETTINGS order."""
        out = {k: getattr(self, k) for k in MODEL_SETTINGS if k not in LOOK_SETTINGS}
        out.update({k: getattr(self.look, k) for k in LOOK_SETTINGS})
        return {k: out[k] for k in MODEL_SETTINGS}

    def derive(self, name: str, description: str | None = None, **settings) -> "CameraModel":
        """A new model: this one with ``settings`` changed (look settings may be given flat)."""
        unknown = [k for k in settings if k not in MODEL_SETTINGS]
        if unknown:
            raise ParameterError(f"unknown camera model setting(s) {unknown}; settings: {', '.join(MODEL_SETTINGS)}")
        look = {k: settings.pop(k) for k in list(settings) if k in LOOK_SETTINGS}
        if "shutter" in settings:
            settings["shutter"] = _check_shutter(settings["shutter"])
        return dataclasses.replace(self, name=name, description=self.description if description is None else description,
                                   look=dataclasses.replace(self.look, **look), **settings)


def make_camera_model(name: str, base: str | CameraModel | None = None, description: str | None = None,
                      models: dict | None = None, **settings) -> CameraModel:
    """Define a camera model, optionally starting from ``base`` (a model or the name of one in
    ``models``, default the built-ins); unspecified settings take the base's (else the defaults)."""
    models = CAMERA_MODELS if models is None else _check_models(models)
    if base is None:
        start = CameraModel(name=name)
    elif isinstance(base, CameraModel):
        start = base
    else:
        if base not in models:
            raise ParameterError(f"unknown base camera model {base!r}; models: {', '.join(map(repr, models))}")
        start = models[base]
    return start.derive(name, "" if description is None and base is None else description, **settings)


#: the built-in camera models (scene files may add more: ``[camera_model."name"]``)
CAMERA_MODELS: dict[str, CameraModel] = {m.name: m for m in (
    CameraModel(
        name="full-frame 50mm f/1.8",
        description="36×24 mm stills camera with a fast normal lens: shallow depth of field, ISO 400",
        sensor_mm=(36.0, 24.0), focal_length_mm=50.0, aperture=1.8, shutter=1 / 60, iso=400.0, frame_rate=24.0,
        look=CameraLook(tonemap="aces", bloom=0.04, vignette=0.5, grain=0.0)),
    CameraModel(
        name="super-35 cine 180° shutter",
        description="Super 35 cine camera, 35 mm f/2.8, 24 fps with a 180° shutter (1/48 s), ISO 800, "
                    "filmic curve and grain",
        sensor_mm=(24.89, 18.66), focal_length_mm=35.0, aperture=2.8, shutter=1 / 48, iso=800.0, frame_rate=24.0,
        white_balance_k=5600.0,
        look=CameraLook(tonemap="hable", bloom=0.06, vignette=0.35, grain=0.25, saturation=0.95, contrast=1.05)),
    CameraModel(
        name="phone",
        description="phone main camera: 1/1.7\" sensor, 6 mm f/1.8 (25 mm equivalent by the sensor height, "
                    "27 by the diagonal), auto-exposure, punchy colour",
        sensor_mm=(7.6, 5.7), focal_length_mm=6.0, aperture=1.8, shutter=1 / 60, iso=100.0, frame_rate=30.0,
        auto_exposure=True,
        look=CameraLook(tonemap="reinhard", bloom=0.02, vignette=0.15, grain=0.05, saturation=1.15, contrast=1.1)),
    CameraModel(
        name="pinhole",
        description="the ideal CG camera: 50 mm on full frame, sunny-16 exposure, no depth of field, no motion "
                    "blur, no filters",
        sensor_mm=(36.0, 24.0), focal_length_mm=50.0, aperture=16.0, shutter=1 / 125, iso=100.0, frame_rate=24.0,
        dof=False, motion_blur=False, look=CameraLook()),
)}


def focal_length_from_fov(fov_deg: float, sensor_height_mm: float) -> float:
    return sensor_height_mm / 2.0 / np.tan(np.radians(fov_deg) / 2.0)


def fov_from_focal_length(focal_length_mm: float, sensor_height_mm: float) -> float:
    return float(np.degrees(2.0 * np.arctan(sensor_height_mm / 2.0 / focal_length_mm)))


def _check_models(models) -> dict:
    """A {name: CameraModel} dict of camera models, checked."""
    if not isinstance(models, dict):
        raise ParameterError(f"camera models must be a dict of {{name: CameraModel}}, got {type(models).__name__}")
    for name, m in models.items():
        if not isinstance(name, str) or not isinstance(m, CameraModel):
            raise ParameterError(f"camera models must map names to CameraModel objects; {name!r} maps to {m!r}")
    return dict(models)


def _look_setting(name: str) -> property:
    """A PhysicalCamera property for one CameraLook setting: reads it, assigns a new look."""
    return property(lambda s: getattr(s._look, name),
                    lambda s, v: setattr(s, "_look", dataclasses.replace(s._look, **{name: v})),
                    doc=f"the look's {name} (CameraLook)")


class PhysicalCamera(Camera):
    """A camera with the controls of a real one (DESIGN §4). Lengths of the lens in mm, distances
    in metres, the shutter in seconds.

    Settings (validated on every assignment; ranges in the module constants):
        sensor_mm (w, h)        sensor size; the vertical field of view is 2·atan(h / 2f) at the
                                sensor's aspect
        sensor_fit              how an image of another aspect takes its part of the sensor
                                (SENSOR_FITS): "crop" (default, a real camera's: the largest
                                rectangle of its aspect), "vertical", "horizontal"
        focal_length_mm         the lens; ``fov_deg`` reads (and writes) the same thing (writing
                                it makes the fit "vertical": the image's field of view)
        aperture                f-number N, f/0.5–f/64
        shutter                 seconds, 1/25000–60 (a "1/125" string works too)
        iso                     10–204800
        focus_distance          metres; None = the distance to ``target``
        exposure_compensation   EV added to the exposure (+1 = twice as bright)
        white_balance_k, tint   the illuminant the camera neutralises (K, 1000–15000) and its
                                green(+)/magenta(−) offset in [−1, 1]; None = no white balance
                                (a tint alone then shifts the neutral 6504 K)
        frame_rate              frames per second: the time between frames for motion blur
        auto_exposure           meter the scene (log-average luminance) instead of the triangle;
                                ``adaptation_speed`` (1/s) eases sequences towards it
        dof, motion_blur        whether the lens blurs out of focus / the shutter blurs motion
        look                    CameraLook: tone curve, bloom, vignette, grain, saturation, contrast
        physical                True: exposure from aperture/shutter/iso (EV100 = log2(N²/t·100/S));
                                False: only a lens — exposure from the scene's ev100, no depth of
                                field, no motion blur (a scene file's [camera] without any of
                                aperture, shutter, iso, model or auto_exposure)
        model                   name of a camera model in ``models``; assigning one switches every
                                setting the model holds (between frames too); settings changed later
                                override it until the next switch
    """

    _SETTINGS = ("sensor_mm", "sensor_fit", "focal_length_mm", "aperture", "shutter", "iso", "focus_distance",
                 "exposure_compensation", "white_balance_k", "tint", "frame_rate", "auto_exposure",
                 "adaptation_speed", "dof", "motion_blur", "look", "physical")

    @classmethod
    def setting_names(cls) -> tuple:
        return cls._SETTINGS + LOOK_SETTINGS + ("model", "models") + cls._ATTRIBUTES

    def __init__(self, position=(0.0, 2.0, 8.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_deg=None,
                 near: float = 0.1, model: str | None = None, models: dict | None = None, **settings):
        unknown = [k for k in settings if k not in self._SETTINGS and k not in LOOK_SETTINGS]
        if unknown:
            raise ParameterError(f"unknown camera setting(s) {unknown}; settings: "
                                 f"{', '.join(self._SETTINGS + LOOK_SETTINGS)}")
        self.position, self.target, self.up = position, target, up  # checked by Camera.__setattr__
        self.near = near
        look_at(self.position, self.target, self.up)  # validates
        self.models = dict(CAMERA_MODELS) if models is None else models
        self._model = None
        self._focus_distance = None
        self.adaptation_speed = 2.0
        self.physical = True
        if model is not None:
            self.model = model  # validates the name
        else:
            self._apply(CameraModel(name="default"))
        look = {k: settings.pop(k) for k in list(settings) if k in LOOK_SETTINGS}
        if look:
            self.look = dataclasses.replace(settings.pop("look", self.look), **look)
        focal_given = "focal_length_mm" in settings
        for k in ("sensor_mm",) + tuple(k for k in settings if k != "sensor_mm"):
            if k in settings:
                setattr(self, k, settings[k])
        if fov_deg is not None:
            fov = _number(fov_deg, "fov_deg", *FOV_RANGE_DEG, "°")
            if focal_given:
                implied = fov_from_focal_length(self.focal_length_mm, self.sensor_mm[1])
                if abs(implied - fov) > 0.01:
                    raise ParameterError(
                        f"camera fov_deg {fov:g} disagrees with focal_length_mm {self.focal_length_mm:g} on a "
                        f"{self.sensor_mm[1]:g} mm high sensor (which gives {implied:.3f}°); give one of them")
            else:
                self.fov_deg = fov  # (the image's field of view at every aspect: "vertical" fit)
                if "sensor_fit" in settings:  # unless a fit is given with it
                    self.sensor_fit = settings["sensor_fit"]

    # -- construction helpers ----------------------------------------------------
    @classmethod
    def from_camera(cls, camera: Camera, **settings) -> "PhysicalCamera":
        """A physical camera at ``camera``'s place, keeping its field of view unless a focal length,
        a field of view or a model is given (kept at every image aspect: its ``sensor_fit`` is then
        "vertical", unless given); ``models`` (a {name: CameraModel} dict, e.g. a scene file's
        merged with the built-in ones) are the models ``model`` is looked up in."""
        if isinstance(camera, PhysicalCamera):
            unknown = [k for k in settings if k not in cls.setting_names()]
            if unknown:
                raise ParameterError(f"unknown camera setting(s) {unknown}; settings: {', '.join(cls.setting_names())}")
            cam = camera.copy()
            models = settings.pop("models", None)
            if models is not None:
                cam.models = models
            model = settings.pop("model", None)
            if model is not None:
                cam.model = model
            # the look as a whole before its parts, the sensor before what its size converts, a fit
            # after a field of view (which makes it "vertical")
            first = [k for k in ("look", "sensor_mm") if k in settings]
            last = [k for k in ("sensor_fit",) if k in settings]
            for k in first + [k for k in settings if k not in first + last] + last:
                setattr(cam, k, settings[k])
            return cam
        kw = dict(position=camera.position, target=camera.target, up=camera.up, near=camera.near)
        model = settings.pop("model", None)
        models = settings.pop("models", None)
        cam = cls(model=model, models=models, **kw, **{k: v for k, v in settings.items() if k != "focal_length_mm"})
        if "focal_length_mm" in settings:
            cam.focal_length_mm = settings["focal_length_mm"]
        elif model is None and "fov_deg" not in settings:  # (a field of view given is taken: found in review)
            cam._take_fov(float(camera.fov_deg), "sensor_mm" not in settings)
            # the shot kept at every aspect, as the plain camera framed it (unless a fit is given)
            cam._sensor_fit = settings.get("sensor_fit", "vertical")
        return cam

    def copy(self) -> "PhysicalCamera":
        """An independent copy (its own position, target, up and models)."""
        import copy

        cam = copy.copy(self)
        for k in ("position", "target", "up"):
            setattr(cam, k, getattr(self, k))  # _vec3 copies
        cam.models = dict(self.models)
        return cam

    def _apply(self, m: CameraModel) -> None:
        self._sensor_mm, self._sensor_fit = m.sensor_mm, m.sensor_fit
        self._focal_length_mm = m.focal_length_mm
        self._aperture, self._shutter, self._iso = m.aperture, m.shutter, m.iso
        self._frame_rate = m.frame_rate
        self._white_balance_k, self._tint = m.white_balance_k, m.tint
        self._exposure_compensation = m.exposure_compensation
        self.auto_exposure, self.dof, self.motion_blur = m.auto_exposure, m.dof, m.motion_blur
        self.look = m.look

    # -- the model ----------------------------------------------------------------
    @property
    def model(self) -> str | None:
        return self._model

    @model.setter
    def model(self, name) -> None:
        if not isinstance(name, str) or name not in self.models:
            raise ParameterError(f"unknown camera model {name!r}; models: {', '.join(map(repr, self.models))}")
        self._apply(self.models[name])
        self._model = name

    # -- validated settings ----------------------------------------------------------
    sensor_mm = property(lambda s: s._sensor_mm, lambda s, v: setattr(s, "_sensor_mm", _check_sensor(v)))
    sensor_fit = property(lambda s: s._sensor_fit, lambda s, v: setattr(s, "_sensor_fit", _check_fit(v)))
    aperture = property(lambda s: s._aperture, lambda s, v: setattr(s, "_aperture", _check_aperture(v)))
    shutter = property(lambda s: s._shutter, lambda s, v: setattr(s, "_shutter", _check_shutter(v)))
    iso = property(lambda s: s._iso, lambda s, v: setattr(s, "_iso", _check_iso(v)))
    frame_rate = property(lambda s: s._frame_rate, lambda s, v: setattr(
        s, "_frame_rate", _number(v, "frame_rate", *FRAME_RATE_RANGE, " fps")))
    auto_exposure = property(lambda s: s._auto_exposure, lambda s, v: setattr(
        s, "_auto_exposure", _check_bool(v, "auto_exposure")))
    dof = property(lambda s: s._dof, lambda s, v: setattr(s, "_dof", _check_bool(v, "dof")))
    motion_blur = property(lambda s: s._motion_blur, lambda s, v: setattr(
        s, "_motion_blur", _check_bool(v, "motion_blur")))
    physical = property(lambda s: s._physical, lambda s, v: setattr(s, "_physical", _check_bool(v, "physical")))
    adaptation_speed = property(lambda s: s._adaptation_speed, lambda s, v: setattr(
        s, "_adaptation_speed", _number(v, "adaptation_speed", *ADAPTATION_RANGE, " 1/s")))

    @property
    def look(self) -> CameraLook:
        return self._look

    @look.setter
    def look(self, v) -> None:
        if not isinstance(v, CameraLook):
            raise ParameterError(f"camera look must be a CameraLook, got {v!r}")
        self._look = v

    # the look's settings one at a time (``cam.bloom = 0.2``: a new CameraLook, range-checked)
    tonemap, bloom, vignette, grain, saturation, contrast = map(_look_setting, LOOK_SETTINGS)

    @property
    def models(self) -> dict:
        """The {name: CameraModel} dict ``model`` is looked up in."""
        return self._models

    @models.setter
    def models(self, v) -> None:
        self._models = _check_models(v)

    tint = property(lambda s: s._tint, lambda s, v: setattr(s, "_tint", _number(v, "tint", *TINT_RANGE)))
    exposure_compensation = property(lambda s: s._exposure_compensation, lambda s, v: setattr(
        s, "_exposure_compensation",
        _number(v, "exposure_compensation", *EXPOSURE_COMPENSATION_RANGE, " EV")))

    @property
    def focal_length_mm(self) -> float:
        return self._focal_length_mm

    @focal_length_mm.setter
    def focal_length_mm(self, v) -> None:
        self._focal_length_mm = _number(v, "focal_length_mm", *FOCAL_RANGE_MM, " mm")

    @property
    def fov_deg(self) -> float:
        """Vertical field of view of an image of the sensor's own aspect: 2·atan(h / 2f), from the
        focal length and the sensor height (at another aspect: ``fov_y_deg``). Assigning it sets
        the lens that gives it and makes ``sensor_fit`` "vertical": a field of view given is the
        image's at every aspect (as a plain camera's)."""
        return fov_from_focal_length(self._focal_length_mm, self._sensor_mm[1])

    def frame_mm(self, aspect: float | None = None) -> tuple[float, float]:
        """The sensor area (width, height) in mm an image ``aspect`` (width / height; None: the
        sensor's own) wide records, per ``sensor_fit`` (SENSOR_FITS)."""
        w, h = self._sensor_mm
        if aspect is None:
            return float(w), float(h)
        aspect = float(aspect)
        fit = self._sensor_fit
        if fit == "crop":
            fit = "horizontal" if aspect > w / h else "vertical"
        return (float(h * aspect), float(h)) if fit == "vertical" else (float(w), float(w / aspect))

    def fov_y_deg(self, aspect: float) -> float:
        """The vertical field of view of an image ``aspect`` wide: 2·atan(h' / 2f), h' the height
        of the sensor area it records (``frame_mm``)."""
        return fov_from_focal_length(self._focal_length_mm, self.frame_mm(aspect)[1])

    def _take_fov(self, fov: float, may_resize_sensor: bool) -> None:
        """A plain camera's field of view carried over: where no lens in range gives it on this
        sensor (wider than ~170° or narrower than ~0.7° on a 24 mm high one), the sensor is scaled,
        its aspect kept, so one does; where no sensor in range helps either (beyond ~176.6° on a 3:2
        sensor, whose width reaches 100 mm first), the nearest field of view that can be, with a
        warning."""
        h = self._sensor_mm[1]
        f = focal_length_from_fov(fov, h)
        if FOCAL_RANGE_MM[0] <= f <= FOCAL_RANGE_MM[1] or not may_resize_sensor:
            self.fov_deg = fov
            return
        k = float(np.clip(f, *FOCAL_RANGE_MM)) / f  # the sensor's scale for a lens at the range's end
        w2, h2 = self._sensor_mm[0] * k, h * k
        lo, hi = SENSOR_RANGE_MM
        if max(w2, h2) > hi or min(w2, h2) < lo:
            k = min(hi / max(self._sensor_mm), k) if k > 1 else max(lo / min(self._sensor_mm), k)
            w2, h2 = self._sensor_mm[0] * k, h * k
        self._sensor_mm = (float(w2), float(h2))
        f2 = float(np.clip(focal_length_from_fov(fov, h2), *FOCAL_RANGE_MM))
        got = fov_from_focal_length(f2, h2)
        if abs(got - fov) > 1e-6:
            log.warning(
                "a %.4g° field of view has no lens and sensor in range; the physical camera takes %.4g°", fov, got)
        self._focal_length_mm = f2

    @fov_deg.setter
    def fov_deg(self, v) -> None:
        fov = _number(v, "fov_deg", *FOV_RANGE_DEG, "°")
        f = focal_length_from_fov(fov, self._sensor_mm[1])
        if FOCAL_RANGE_MM[0] * (1 - 1e-9) <= f <= FOCAL_RANGE_MM[1] * (1 + 1e-9):  # (rounding at the ends)
            f = float(np.clip(f, *FOCAL_RANGE_MM))
        if not FOCAL_RANGE_MM[0] <= f <= FOCAL_RANGE_MM[1]:
            lo, hi = (fov_from_focal_length(x, self._sensor_mm[1]) for x in FOCAL_RANGE_MM[::-1])
            raise ParameterError(f"camera fov_deg {v!r} needs a {f:.4g} mm lens on the {self._sensor_mm[1]:g} mm high "
                                 f"sensor (lenses: {FOCAL_RANGE_MM[0]:g}–{FOCAL_RANGE_MM[1]:g} mm): give one in "
                                 f"[{lo:.3g}, {hi:.3g}]°, or another sensor_mm")
        self.focal_length_mm = f
        self._sensor_fit = "vertical"

    @property
    def white_balance_k(self):
        return self._white_balance_k

    @white_balance_k.setter
    def white_balance_k(self, v) -> None:
        self._white_balance_k = None if v is None else _number(v, "white_balance_k", *WHITE_BALANCE_RANGE_K, " K")

    @property
    def focus_distance(self) -> float:
        """Metres to the plane in focus (the distance to ``target`` unless set)."""
        if self._focus_distance is not None:
            return self._focus_distance
        return float(np.clip(np.linalg.norm(self.target - self.position), *FOCUS_RANGE_M))

    @focus_distance.setter
    def focus_distance(self, v) -> None:
        # (a focus inside the focal length is refused by check(), once the lens is settled: here it
        # would depend on the order the settings are given, found in review)
        self._focus_distance = None if v is None else _number(v, "focus_distance", *FOCUS_RANGE_M, " m")

    # -- exposure ------------------------------------------------------------------
    @property
    def ev100(self) -> float:
        """EV100 = log2(N²/t · 100/S) of the current settings."""
        return ev100_from_settings(self._aperture, self._shutter, self._iso)

    def exposure_scale(self, scene_ev100: float = 0.0) -> float:
        """The frame's exposure: 1/(1.2·2^(EV100 − compensation)), EV100 from the settings
        (``physical``) or the scene's ``ev100`` (a lens-only camera)."""
        ev = self.ev100 if self.physical else float(scene_ev100)
        return exposure_from_ev100(ev - self._exposure_compensation)

    # -- optics ----------------------------------------------------------------------
    @property
    def aperture_diameter_mm(self) -> float:
        return self._focal_length_mm / self._aperture

    def check(self) -> None:
        """Camera.check, and where the frame has depth of field (``dof`` and ``physical``), a set
        focus distance beyond the focal length: a thin lens forms no image of a plane at or inside
        it (1/f = 1/S + 1/S', S > f). Checked
        here, each frame, so the order the settings are given in does not matter. A focus taken
        from the target's distance is not refused: nearer than the lens can focus, it focuses as
        near as it can (1.001·f) and the frame is blurred, as a real lens is."""
        super().check()
        f, focus = self._focal_length_mm, self._focus_distance
        if self._dof and self._physical and focus is not None and focus * 1000.0 <= f:  # (the DoF pass's test)
            raise ParameterError(f"camera focus_distance {focus:g} m is inside the focal length {f:g} mm: a lens "
                                 f"focuses only beyond it; give more than {f / 1000.0:g} m")

    def coc_mm(self, distance_m) -> np.ndarray:
        """Signed circle-of-confusion diameter on the sensor (mm) of points at ``distance_m``
        (along the view axis; inf allowed): (f/N)·f/(S−f)·(1 − S/d), negative in front of the
        focus plane (thin lens; f, S, d in mm)."""
        f = self._focal_length_mm
        s = max(self.focus_distance * 1000.0, f * 1.001)
        d = np.asarray(distance_m, np.float64) * 1000.0
        with np.errstate(divide="ignore"):
            return (f / self._aperture) * f / (s - f) * (1.0 - s / d)

    def coc_px(self, distance_m, image_height_px: int, max_px: float | None = None,
               aspect: float | None = None) -> np.ndarray:
        """Signed CoC in pixels: the height of the sensor area an image ``aspect`` wide records
        (``frame_mm``; None: the whole sensor height) spans ``image_height_px``; clamped to ±max_px."""
        c = self.coc_mm(distance_m) / self.frame_mm(aspect)[1] * float(image_height_px)
        return c if max_px is None else np.clip(c, -max_px, max_px)

    def hyperfocal_distance(self, coc_mm: float) -> float:
        """Metres: focused here, everything from half of it to infinity is within ``coc_mm``."""
        f = self._focal_length_mm
        return (f * f / (self._aperture * coc_mm) + f) / 1000.0

    def settings(self) -> dict:
        out = {k: getattr(self, k) for k in MODEL_SETTINGS if k not in LOOK_SETTINGS}
        out.update({k: getattr(self.look, k) for k in LOOK_SETTINGS})
        out.update(focus_distance=self.focus_distance, physical=self.physical, model=self.model)
        return out

    def __repr__(self) -> str:
        return (f"PhysicalCamera(model={self.model!r}, position={self.position.tolist()}, "
                f"target={self.target.tolist()}, {self.focal_length_mm:g} mm f/{self.aperture:g} "
                f"{shutter_text(self.shutter)} ISO {self.iso:g}, focus {self.focus_distance:g} m)")

    __eq__ = object.__eq__
    __hash__ = object.__hash__


def shutter_text(t: float) -> str:
    """1/125 s style for fast shutters, seconds otherwise."""
    if t < 0.5:
        return f"1/{1.0 / t:.4g} s"
    return f"{t:g} s"


def camera_exposure(camera, scene_ev100: float) -> float:
    """The exposure a scene with ``camera`` renders at: the camera's when it has one (physical
    cameras), else 1/(1.2·2^ev100)."""
    scale = getattr(camera, "exposure_scale", None)
    return float(scale(scene_ev100)) if scale is not None else exposure_from_ev100(scene_ev100)
