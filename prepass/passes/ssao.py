"""SSAOPass: screen-space ambient occlusion — ground-truth ambient occlusion (GTAO: Jimenez, Wu,
Pesce, Jarabo, "Practical Realtime Strategies for Accurate Indirect Occlusion", SIGGRAPH 2016)
from the depth buffer alone, so every renderer computes the same occlusion (docs/ssao.md).

The pass runs after the depth is written (lightprepass: the geometry pass; deferred: the
G-buffer; forward: its depth pre-pass) and before the first pass that shades ambient light;
those passes multiply the ambient term (ambient · material occlusion · albedo) by ``ssao.ao`` at
their pixel. Direct light is never occluded by it.

Full-screen draws: ``fs_normals`` → ``ssao.normals`` (rgba32float), every texel's depth normal once
(the method below; what the other draws read), then

1. ``fs_gtao`` → ``ssao.raw``: per pixel, the cosine-weighted visible fraction of the hemisphere
   around the surface normal (rebuilt from the depth buffer: the neighbour difference with the
   smaller depth step on each axis), found as GTAO finds it — in ``slices`` planes through the
   view direction, each searched for its two horizons with ``steps`` depth samples per side out to
   ``radius`` metres (projected to pixels, at most ``max_pixels``), then integrated analytically.
   Samples farther than the radius fade out between ``falloff`` · radius and the radius. The
   slices of a 4×4 block of pixels are rotated by the 16 offsets of a Bayer matrix, the steps
   offset by 1/8, 3/8, 5/8 or 7/8 of a step ((x + 2y) mod 4).
2. ``fs_blur`` → ``ssao.blur`` → ``ssao.ao``: the 5×5 tent [½, 1, 1, 1, ½]² — exactly one period of
   the 4×4 pattern — as an x and a y pass, each over the neighbours within ``DEPTH_TOLERANCE`` ·
   distance of the pixel's tangent plane, then raised to ``power`` (1: the physical value).

``gtao_np`` and ``blur_np`` are numpy mirrors of both steps (tests compare the GPU with them).

Off (the default: ``enabled=False``, and no scene override), the pass records nothing and
allocates nothing; the consumers then read a 1×1 white texture (``ao_view``), so their images are
bit-identical to a frame without the pass. Scene overrides: ``scene.ssao_options`` (a dict of these
options; scene files' ``[render] ssao*`` keys), applied over the pass's own options as the shadow
passes apply ``scene.lights.shadow_options``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..checks import real_number
from ..errors import ParameterError
from ..frame.base import RenderPass
from ..frame.resources import Target
from .postfx.base import FullscreenDraws, stage_entries

AO_FORMAT = "r16float"
#: neighbours farther from the pixel's tangent plane than this fraction of its distance are not blurred
#: in (a plane at any slope keeps all its neighbours; a depth step between surfaces loses them)
DEPTH_TOLERANCE = 0.02
#: passes/ssao_common.wgsl BLUR_GATHER_COS: the indirect light's blur and upsample keep to neighbours
#: whose depth normals face within acos(0.9) ≈ 26° of the pixel's
BLUR_GATHER_COS = 0.9
#: the 4×4 Bayer matrix: slice rotation offset (value / 16) of pixel (x, y) is BAYER[y % 4][x % 4]
BAYER = np.array([[0, 8, 2, 10], [12, 4, 14, 6], [3, 11, 1, 9], [15, 7, 13, 5]], np.int32)
#: the blur's 1D weights (offsets −2 … 2): one period of the 4×4 pattern, symmetric
TENT = np.array([0.5, 1.0, 1.0, 1.0, 0.5], np.float32)
#: the grids SSAO and SSGI run on: the frame's pixels, or one texel per 2×2 block (pixels per texel)
RESOLUTIONS = {"full": 1, "half": 2}


def _check_number(name, v, lo, hi, lo_open=False, integer=False, what="ssao"):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{what} {name} must be a number, got {v!r}")
    if not math.isfinite(real_number(v)) or v > hi or v < lo or (lo_open and v == lo):
        lo_txt = f"({lo:g}" if lo_open else f"[{lo:g}"
        raise ParameterError(f"{what} {name} must be in {lo_txt}, {hi:g}], got {v!r}")
    if integer and int(v) != v:
        raise ParameterError(f"{what} {name} must be an integer, got {v!r}")


@dataclass
class SSAOOptions:
    enabled: bool = False
    radius: float = 0.5       # metres (view space), (0, 1000]: how far occluders count
    falloff: float = 0.6      # [0, 1]: occluders fade out from falloff · radius to the radius (1: hard edge)
    power: float = 1.0        # [0, 8]: ao ** power (1: the physical value; > 1 darkens)
    slices: int = 4           # 1..16 planes through the view direction per pixel
    steps: int = 4            # 1..32 depth samples per side of each slice
    max_pixels: float = 128.0  # [1, 1024]: the search radius in pixels at most
    blur: bool = True         # the 5×5 plane-aware tent over the 4×4 pattern
    resolution: str = "full"  # "full", or "half": computed on every 2×2 block's first pixel, then upsampled

    def validate(self) -> None:
        validate_gtao(self, "ssao", "power")


def validate_gtao(o, what: str, scale: str) -> None:
    """Check (and normalise: bools, integral counts) the options SSAO and SSGI share, and their
    [0, 8] ``scale`` option (SSAO's power, SSGI's strength); ``what`` names the pass in errors."""
    for k in ("enabled", "blur"):
        if not isinstance(getattr(o, k), (bool, np.bool_)):
            raise ParameterError(f"{what} {k} must be true or false, got {getattr(o, k)!r}")
        setattr(o, k, bool(getattr(o, k)))
    _check_number("radius", o.radius, 0.0, 1000.0, lo_open=True, what=what)
    _check_number("falloff", o.falloff, 0.0, 1.0, what=what)
    _check_number(scale, getattr(o, scale), 0.0, 8.0, what=what)
    _check_number("slices", o.slices, 1, 16, integer=True, what=what)
    _check_number("steps", o.steps, 1, 32, integer=True, what=what)
    o.slices, o.steps = int(o.slices), int(o.steps)
    _check_number("max_pixels", o.max_pixels, 1.0, 1024.0, what=what)
    if not isinstance(o.resolution, str) or o.resolution not in RESOLUTIONS:
        raise ParameterError(f"{what} resolution must be one of {', '.join(RESOLUTIONS)}, got {o.resolution!r}")


def with_overrides(base, overrides, what: str):
    """The options ``base`` with a scene's overrides (``scene.ssao_options`` / ``ssgi_options``: a dict
    of option names), validated; ``what`` names the pass in errors."""
    if not isinstance(overrides, dict):
        raise ParameterError(f"scene.{what}_options must be a dict of {what} options, got {overrides!r}")
    if not overrides:
        return base
    fields = type(base).__dataclass_fields__
    unknown = sorted(set(overrides) - set(fields), key=repr)
    if unknown:
        raise ParameterError(f"scene {what} options: no option {unknown[0]!r}; options: {', '.join(fields)}")
    opts = replace(base, **overrides)
    opts.validate()
    return opts


def scene_options(base: SSAOOptions, overrides: dict | None) -> SSAOOptions:
    """``base`` with a scene's SSAO overrides (``scene.ssao_options``), validated."""
    return with_overrides(base, overrides, "ssao")


class SSAOPass(FullscreenDraws, RenderPass):
    """Ambient occlusion from the depth target ``depth`` (see the module docstring)."""

    name = "ssao"
    shader = "passes/ssao.wgsl"
    Options = SSAOOptions

    def __init__(self, depth: str = "geometry.depth", **options):
        self.scene_overrides: dict = {}
        self._validated = None  # (active, blur) when the frame last read what this pass writes
        super().__init__(**options)
        self.depth = depth

    @property
    def effective(self) -> SSAOOptions:
        return scene_options(self.options, self.scene_overrides)

    @property
    def active(self) -> bool:
        return self.effective.enabled

    @property
    def reads(self):
        return {self.depth: "depth32float"} if self.active else {}

    @property
    def writes(self):
        self._validated = target_shape(self.effective)  # the frame validates (and allocates) from this
        if not self.active:
            return ()
        return (*grid_targets("ssao", self.effective), Target.of("ssao.ao"))

    def prepare(self, scene, data) -> bool:
        """Take the scene's overrides; True when the frame must be validated again: the pass turned
        on or off, or its blur did (by them, or by its own options set without Frame.update)."""
        overrides = getattr(scene, "ssao_options", {})
        scene_options(self.options, overrides)  # a bad override fails here, naming the option
        self.scene_overrides = dict(overrides)
        return target_shape(self.effective) != self._validated

    def params(self, data, size, step: int = 1, ms: bool = False) -> np.ndarray:
        """The shader's SSAOParams (passes/ssao_common.wgsl) for the grid of ``step`` pixels per texel
        (``ms``: from a multisampled depth's sample 0)."""
        o = self.effective
        return pack_params(o, o.power, data.proj_matrix, size, step, MSAA4_SAMPLE0 if ms else (0.5, 0.5))

    def execute(self, ctx, encoder) -> None:
        if not self.active or "ssao.ao" not in ctx.targets:  # off (or on since the frame was validated)
            return
        gpu, data, o = ctx.gpu, ctx.data, self.effective
        ms = ctx.targets[self.depth].samples > 1
        step = RESOLUTIONS[o.resolution]
        full = self.uniform(ctx, "ssao", self.params(data, ctx.size, ms=ms))
        grid = self.uniform(ctx, "ssao-half", self.params(data, ctx.size, step, ms)) if step > 1 else full
        shader = "passes/ssao_msaa.wgsl" if ms else self.shader
        bgl = self.layout(ctx, f"ssao{'-ms' if ms else ''}", stage_entries(
            ["uniform", "depth_ms" if ms else "depth", "uniform", "float", "float", "float"], [0, 1, 2, 3, 8, 9]))
        half_bgl = self.layout(ctx, "ssao-half", stage_entries(["uniform", "float", "uniform", "float", "float"],
                                                                [0, 1, 2, 3, 8]))
        white = white_view(gpu)

        def draw(fs, axis, src, dst, half=False):
            name = f"ssao-{fs}{'-half' if half else '-ms' if ms else ''}"
            pipe = self.fullscreen(ctx, name, "passes/ssao_half.wgsl" if half else shader, [half_bgl if half else bgl],
                                   fs, [ctx.targets[dst].format], defines={"AXIS": axis, "SLICES": o.slices, "STEPS": o.steps})
            # bindings a draw does not read get the white stand-in (fs_normals writes the normals)
            normals = white if fs in ("fs_normals", "fs_half_depth") else ctx.view("ssao.normals")
            src_view = ctx.view(src) if src else white
            if half:
                bg = self.bind_group(ctx, half_bgl, {0: data.view_buffer, 1: ctx.view("ssao.half_depth"), 2: grid,
                                                     3: src_view, 8: normals})
            else:
                bg = self.bind_group(ctx, bgl, {
                    0: data.view_buffer, 1: ctx.view(self.depth), 2: full, 3: src_view, 8: normals,
                    9: ctx.view("ssao.half_depth") if fs == "fs_upsample" else white})
            self.draw_fullscreen(ctx, encoder, f"ssao {dst}", pipe, [bg], [ctx.view(dst)])

        half = step > 1
        if half:
            draw("fs_half_depth", 2, None, "ssao.half_depth")
        out = "ssao.lowres" if half else "ssao.ao"
        draw("fs_normals", 2, None, "ssao.normals", half)
        draw("fs_gtao", 2, None, "ssao.raw", half)
        if o.blur:  # the separable tent: x, then y and the power
            draw("fs_blur", 0, "ssao.raw", "ssao.blur", half)
            draw("fs_blur", 1, "ssao.blur", out, half)
        else:
            draw("fs_blur", 2, "ssao.raw", out, half)
        if half:
            draw("fs_upsample", 2, "ssao.lowres", "ssao.ao")


def grid_targets(prefix: str, o) -> tuple:
    """The targets of an SSAO or SSGI pass (``prefix``) on its grid, before its full-resolution output:
    normals, raw, the blur's intermediate — and at half resolution the half grid's depths and its
    blurred result, all half size."""
    scale = 1.0 / RESOLUTIONS[o.resolution]

    def of(name):  # ⌈W/2⌉ × ⌈H/2⌉ at half resolution: a texel for every 2×2 block
        return Target.of(f"{prefix}.{name}", scale, ceil=True)

    blur = (of("blur"),) if o.blur else ()
    grid = (of("normals"), of("raw"), *blur)
    if scale == 1.0:
        return grid
    return (of("half_depth"), *grid, of("lowres"))


def target_shape(o) -> tuple:
    """What decides an SSAO or SSGI pass's targets: on or off, the blur's intermediate target, the grid."""
    return (o.enabled, o.enabled and o.blur, o.enabled and o.resolution)


#: where a multisampled depth's sample 0 lies in its pixel (WebGPU's standard 4× pattern)
MSAA4_SAMPLE0 = (0.375, 0.125)


def pack_params(o, power: float, proj: np.ndarray, size, step: int = 1, sample_at=(0.5, 0.5)) -> np.ndarray:
    """SSAOParams (passes/ssao_common.wgsl) of options ``o`` (SSAOOptions or SSGIOptions: radius,
    falloff, slices, steps, max_pixels); ``power``: the AO exponent, or SSGI's strength; ``step``: the
    grid's pixels per texel (1, or 2 for the half grid: texels per unit and the radius cap halve);
    ``sample_at``: where in its pixel the depth was taken (MSAA4_SAMPLE0 for a multisampled one)."""
    out = np.zeros(20, np.float32)
    t = projection_terms(proj, size)
    out[0:3] = t[0:3]  # 1/P00, 1/P11, near
    out[3], out[11] = sample_at
    out[4:6] = t[4:6] / step  # grid texels per unit of x/(−z), y/(−z)
    out[6:10] = (o.radius, o.falloff, power, max(o.max_pixels / step, 1.0))  # at least one texel of the grid
    out[10] = DEPTH_TOLERANCE
    out[14:16] = (np.cos(np.pi / o.slices), np.sin(np.pi / o.slices))
    out[16:20] = (-(-size[0] // step), -(-size[1] // step), step, 0.0)  # the grid: ⌈size / step⌉ texels
    u = out.view(np.uint32)
    u[12], u[13] = int(o.slices), int(o.steps)
    return out


def white_view(gpu):
    """A 1×1 AO texture holding 1 (no occlusion): what the consumers bind when the pass is off."""
    caches = gpu.caches
    view = getattr(caches, "_white_ao", None)
    if view is None:
        import wgpu

        tex = gpu.device.create_texture(label="ssao-white", size=(1, 1, 1), format=AO_FORMAT,
                                        usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
        one = np.array([0x3C00], np.uint16)  # 1.0 in binary16
        gpu.device.queue.write_texture({"texture": tex}, one.tobytes(), {"bytes_per_row": 2}, (1, 1, 1))
        view = caches._white_ao = tex.create_view()
    return view


def ao_view(ctx, ssao):
    """The AO texture a shading pass binds: ``ssao.ao`` when the SSAO pass ``ssao`` (None: the
    renderer has none) computes it this frame, else 1×1 white."""
    on = ssao is not None and ssao.active and "ssao.ao" in ctx.targets
    return ctx.view("ssao.ao") if on else white_view(ctx.gpu)


def ao_reads(ssao) -> dict:
    """What a shading pass reads of the SSAO pass ``ssao`` (None: the renderer has none)."""
    return {"ssao.ao": AO_FORMAT} if ssao is not None and ssao.active else {}


# -- numpy mirrors (the tests' oracle) -----------------------------------------------------------------
def projection_terms(proj: np.ndarray, size) -> np.ndarray:
    """The shader's view of the camera: (1/P00, 1/P11, near, 0) of the symmetric infinite reverse-Z
    projection (scene/camera.py perspective_reverse_z), and (P00·W/2, P11·H/2) — (6,) float32."""
    proj = np.asarray(proj, np.float64)
    if proj[0, 2] or proj[1, 2] or proj[3, 2] != -1.0 or proj[2, 2]:
        raise ParameterError("ssao needs the symmetric infinite reverse-Z projection of prepass's cameras")
    return np.array([1.0 / proj[0, 0], 1.0 / proj[1, 1], proj[2, 3], 0.0,
                     proj[0, 0] * size[0] * 0.5, proj[1, 1] * size[1] * 0.5], np.float32)


def positions_np(q: np.ndarray, d: np.ndarray, size, terms: np.ndarray, step: int = 1) -> np.ndarray:
    """(…, 3) view positions at grid positions q (…, 2) with reverse-Z depths d (…,): the pixel
    position f = step·q − (step − 1)/2 on the frame of ``size`` pixels, z = −near / d,
    x = ndc_x · (−z) / P00, y = ndc_y · (−z) / P11 (fs_gtao's position_at)."""
    w, h = size
    f32 = np.float32
    zl = terms[2] / np.maximum(d.astype(f32), f32(1e-30))  # −z
    f = q * f32(step) - f32(0.5 * (step - 1))
    x = (f[..., 0] * f32(2.0 / w) - 1) * zl * terms[0]
    y = (1 - f[..., 1] * f32(2.0 / h)) * zl * terms[1]
    return np.stack([x, y, -zl], -1).astype(f32)


def pixel_positions_np(depth: np.ndarray, terms: np.ndarray, step: int = 1, size=None) -> np.ndarray:
    """(H, W, 3) view positions of every texel centre of the grid ``depth`` (``step`` pixels per
    texel of a frame of ``size`` pixels; default: the grid is the frame)."""
    h, w = depth.shape
    q = np.stack(np.meshgrid(np.arange(w, dtype=np.float32) + 0.5, np.arange(h, dtype=np.float32) + 0.5), -1)
    return positions_np(q, depth, size or (w, h), terms, step)


def depth_normals_np(pos: np.ndarray, covered: np.ndarray, terms: np.ndarray, step: int = 1, size=None,
                     depth: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) unit view-space normals from positions: on each axis the neighbour difference with the
    smaller |Δz|, unless one side clearly continues the pixel's plane — its second difference of the
    reverse-Z ``depth`` under half the other side's and a sixteenth of its own step, both sides with two
    neighbours on a surface (a missing or background neighbour loses; with neither, the axis faces
    the camera), turned towards the camera (fs_gtao's depth_normal; ``terms``: projection_terms;
    ``step``, ``size``: the grid's pixels per texel and the frame, as pixel_positions_np; ``depth``
    None: the smaller |Δz| everywhere)."""
    h, w = covered.shape
    fw, fh = size or (w, h)
    d = np.where(covered, depth, 0).astype(np.float32) if depth is not None else None

    def shifted(a, k, axis):
        """a[i + k] along axis, 0 past the grid's edge."""
        out = np.zeros_like(a)
        n = a.shape[axis]
        src = [slice(None)] * a.ndim
        dst = [slice(None)] * a.ndim
        src[axis] = slice(max(k, 0), n + min(k, 0))
        dst[axis] = slice(max(-k, 0), n - max(k, 0))
        out[tuple(dst)] = a[tuple(src)]
        return out

    def diff(axis):
        fwd = np.roll(pos, -1, axis) - pos
        bwd = pos - np.roll(pos, 1, axis)
        n = covered.shape[axis]
        idx = np.arange(n)
        last, first = (idx == n - 1), (idx == 0)
        if axis == 0:
            last, first = last[:, None], first[:, None]
        ok_f = np.roll(covered, -1, axis) & ~np.broadcast_to(last, covered.shape)
        ok_b = np.roll(covered, 1, axis) & ~np.broadcast_to(first, covered.shape)
        by_step = np.abs(fwd[..., 2]) <= np.abs(bwd[..., 2])
        if d is not None:  # the side that continues the plane (fs_gtao's axis_difference, its f32 arithmetic)
            df, db, df2, db2 = (shifted(d, k, axis) for k in (1, -1, 2, -2))
            ef = np.abs((df2 - df) - (df - d))
            eb = np.abs((db - db2) - (d - db))
            planar = np.minimum(np.minimum(df, db), np.minimum(df2, db2)) > 0
            half, share = np.float32(0.5), np.float32(0.0625)
            plane_f = planar & (ef < half * eb) & (ef <= share * np.abs(df - d))
            plane_b = planar & (eb < half * ef) & (eb <= share * np.abs(d - db))
            by_step = plane_f | (~plane_b & by_step)
        use_f = ok_f & (~ok_b | by_step)
        # neither neighbour: the pixel's own depth one texel along the axis (that axis faces the camera)
        own = np.zeros_like(pos)
        if axis == 1:
            own[..., 0] = -pos[..., 2] * terms[0] * np.float32(2.0 * step / fw)
        else:
            own[..., 1] = pos[..., 2] * terms[1] * np.float32(2.0 * step / fh)
        return np.where(use_f[..., None], fwd, np.where((ok_b | ok_f)[..., None], bwd, own))

    with np.errstate(all="ignore"):  # background pixels sit at the far clamp: their normals are unused
        dx, dy = diff(1), diff(0)  # +x right, +y down the screen
        n = np.cross(dy, dx)
        ln = np.linalg.norm(n, axis=-1, keepdims=True)
        n = n / np.where(ln > 0, ln, 1)
    flip = np.sum(n * -pos, axis=-1) < 0
    return np.where(flip[..., None], -n, n).astype(np.float32)


def screen_direction_np(p, t, proj_scale):
    """(N, 2) unit screen direction (pixels; x right, y down) of view-space direction t at point p:
    the projection's derivative. proj_scale = (P00·W/2, P11·H/2) of the symmetric projection."""
    z = -p[:, 2:3]  # > 0
    dx = (t[:, 0:1] * z + p[:, 0:1] * t[:, 2:3]) * proj_scale[0]
    dy = -(t[:, 1:2] * z + p[:, 1:2] * t[:, 2:3]) * proj_scale[1]
    d = np.concatenate([dx, dy], -1)
    return (d / np.linalg.norm(d, axis=-1, keepdims=True)).astype(np.float32)


def sample_depth_np(depth, xs, ys, d2, side, k):
    """fs_gtao's depth sample k ≥ 1 whole texels along the major axis of screen direction ``side`` · d2
    from pixel (xs, ys): the line crosses that texel column (or row) at a fractional position on the
    minor axis, where the depth is linear between the 2 texels around it — reverse-Z depth is affine
    in screen space on a plane, so a plane's samples lie exactly on it and in the slice — or, where
    one of them is the background or off the screen, the nearer texel's. Returns ((N, 2) screen
    position, (N,) depth, (N,) valid: the column or row on the screen and a surface at the texel the
    depth comes from)."""
    h, w = depth.shape
    major_x = np.abs(d2[:, 0]) >= np.abs(d2[:, 1])
    dmaj = np.where(major_x, d2[:, 0], d2[:, 1])
    dmin = np.where(major_x, d2[:, 1], d2[:, 0])
    t = k / np.abs(dmaj)  # distance along the line to the k-th texel centre of the major axis
    step_maj = (side * np.sign(dmaj) * k).astype(np.int64)
    off_min = (side * t * dmin).astype(np.float32)
    cmaj = np.where(major_x, xs, ys) + step_maj
    cmin = np.where(major_x, ys, xs).astype(np.float32) + off_min  # minor coordinate of the texel grid
    i0 = np.floor(cmin).astype(np.int64)
    f = (cmin - i0).astype(np.float32)
    n_maj = np.where(major_x, w, h)
    valid = (cmaj >= 0) & (cmaj < n_maj)

    def at(imin):  # 0 off the screen, as the background
        x = np.where(major_x, cmaj, imin)
        y = np.where(major_x, imin, cmaj)
        inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
        return np.where(inside, depth[np.clip(y, 0, h - 1), np.clip(x, 0, w - 1)], 0).astype(np.float32)

    d0, d1 = at(i0), at(i0 + 1)
    lo = np.minimum(d0, d1)
    smooth = lo > 0
    near1 = f >= 0.5
    d = np.where(smooth, d0 + (d1 - d0) * f, np.where(near1, d1, d0))
    qmin = np.where(smooth, cmin, np.where(near1, i0 + 1, i0).astype(np.float32)) + np.float32(0.5)
    qmaj = cmaj.astype(np.float32) + np.float32(0.5)
    q = np.stack([np.where(major_x, qmaj, qmin), np.where(major_x, qmin, qmaj)], -1)
    return q, d, valid & (d > 0)


def arc_integral_np(c, side, ang_n):
    """F(θ) = ¼(−cos(2θ − n) + cos n + 2θ sin n) at θ = side·acos(c): the cosine-weighted arc of a
    slice from v to that horizon (fs_gtao's arc_integral, here from the angles)."""
    t = side * np.arccos(np.clip(c, -1, 1))
    return 0.25 * (-np.cos(2 * t - ang_n) + np.cos(ang_n) + 2 * t * np.sin(ang_n))


def gtao_np(depth: np.ndarray, proj: np.ndarray, o, radiance: np.ndarray | None = None, step: int = 1, size=None):
    """numpy mirror of fs_gtao: (H, W) float32 raw visibility, 1 on the background; with ``radiance``
    ((H, W, 3): the lit image, passes/ssgi.py's gather) also the (H, W, 3) gathered irradiance.
    ``depth`` is the grid's: the frame's, or with ``step`` 2 the half grid's (half_depth_np) of a
    frame of ``size`` pixels (``radiance`` then the half grid's too: radiance[::2, ::2])."""
    with np.errstate(all="ignore"):  # the background's positions sit at the far clamp; never used
        return _gtao_np(np.asarray(depth, np.float32), proj, o, radiance, step, size)


def _gtao_np(depth, proj, o, radiance=None, step=1, size=None):
    h, w = depth.shape
    size = size or (w, h)
    terms = projection_terms(proj, size)
    scale = terms[4:6] / np.float32(step)  # grid texels per unit of x/(−z), y/(−z) (pack_params)
    covered = depth > 0
    pos = pixel_positions_np(depth, terms, step, size)
    nrm = depth_normals_np(pos, covered, terms, step, size, depth)
    ys, xs = np.nonzero(covered)
    p, n = pos[ys, xs], nrm[ys, xs]
    v = -p / np.linalg.norm(p, axis=-1, keepdims=True)
    r_px = np.minimum(np.float32(o.radius) * scale[1] / -p[:, 2], np.float32(max(o.max_pixels / step, 1.0)))
    rot = BAYER[ys % 4, xs % 4].astype(np.float32) / 16
    jitter = (((xs + 2 * ys) % 4).astype(np.float32) + 0.5) * np.float32(0.25)
    total = np.zeros(len(ys), np.float32)
    light = np.zeros((len(ys), 3), np.float32)
    start = np.float32(o.falloff * o.radius)
    span = np.float32(max(o.radius - start, 1e-6 * o.radius))
    # slices uniform in angle around v: ortho = cos φ·b1 + sin φ·b2 (⊥ v), marched along its screen image
    b1 = np.stack([v[:, 2], np.zeros_like(v[:, 0]), -v[:, 0]], -1)  # (0, 1, 0) × v
    b1 /= np.linalg.norm(b1, axis=-1, keepdims=True)
    b2 = np.cross(v, b1)
    for i in range(o.slices):
        phi = np.float32(np.pi) * (i + rot) / o.slices
        ortho = np.cos(phi)[:, None] * b1 + np.sin(phi)[:, None] * b2
        d2 = screen_direction_np(p, ortho, scale)
        axis = np.cross(ortho, v)
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        n_proj = n - axis * np.sum(n * axis, -1, keepdims=True)
        n_len = np.linalg.norm(n_proj, axis=-1)
        cos_n = np.clip(np.sum(n_proj * v, -1) / np.maximum(n_len, 1e-30), -1, 1)
        ang_n = np.where(np.sum(ortho * n_proj, -1) >= 0, 1, -1) * np.arccos(cos_n)
        major = np.maximum(np.abs(d2[:, 0]), np.abs(d2[:, 1]))
        vis = np.zeros(len(ys), np.float32)
        for side in (1.0, -1.0):
            low = np.cos(ang_n + side * np.float32(np.pi / 2))  # fs_gtao: −side · sin n
            best = low.copy()
            arc = arc_integral_np(low, side, ang_n)
            for j in range(o.steps):
                s = 1 + (j + jitter) / o.steps * np.maximum(r_px - 1, 0)
                k = np.maximum(np.round(s * major), 1)
                q, dq, ok = sample_depth_np(depth, xs, ys, d2, side, k)
                delta = positions_np(q, dq, size, terms, step) - p
                dist = np.linalg.norm(delta, axis=-1)
                hc = np.sum(delta * v, -1) / np.maximum(dist, 1e-30)
                fade = np.clip((dist - start) / span, 0, 1)
                hc = hc + (low - hc) * fade
                if radiance is not None:  # the arc this sample newly hides is lit by it, if it faces p
                    raised = arc_integral_np(np.maximum(best, hc), side, ang_n)
                    tx = np.clip(np.floor(q[:, 0]).astype(np.int64), 0, w - 1)
                    ty = np.clip(np.floor(q[:, 1]).astype(np.int64), 0, h - 1)
                    facing = np.sum(nrm[ty, tx] * (p - pos[ty, tx]), -1) > 0
                    gain = np.where(ok & facing, n_len * np.maximum(arc - raised, 0), 0)
                    light += gain[:, None] * radiance[ty, tx]
                    arc = np.where(ok, np.minimum(arc, raised), arc)
                best = np.where(ok, np.maximum(best, hc), best)
            vis += arc_integral_np(best, side, ang_n)  # + side: towards ortho; − side: negative angles
        total += n_len * vis
    out = np.ones((h, w), np.float32)
    small = r_px * np.float32(step) < 1  # the radius under one pixel: nothing is searched (fs_gtao)
    out[ys, xs] = np.where(small, 1, np.maximum(total / o.slices, 0))  # unclamped above 1, as fs_gtao
    if radiance is None:
        return out
    gathered = np.zeros((h, w, 3), np.float32)
    gathered[ys, xs] = np.where(small[:, None], 0, light * np.float32(np.pi / o.slices))
    return out, gathered


def blur_np(raw: np.ndarray, depth: np.ndarray, proj: np.ndarray, o: SSAOOptions, step: int = 1,
            size=None) -> np.ndarray:
    """numpy mirror of fs_blur's x then y pass: (H, W) float32 ssao.ao (1 on the background); on the
    grid of ``depth`` (``step``, ``size``: as gtao_np)."""
    with np.errstate(all="ignore"):  # the background's positions sit at the far clamp; never used
        return _blur_np(raw, np.asarray(depth, np.float32), proj, o, step, size)


def _blur_np(raw, depth, proj, o, step=1, size=None):
    h, w = depth.shape
    covered = depth > 0
    size = size or (w, h)
    terms = projection_terms(proj, size)
    pos = pixel_positions_np(depth, terms, step, size)
    nrm = depth_normals_np(pos, covered, terms, step, size, depth)
    out = raw.astype(np.float32)
    if o.blur:
        for axis in (1, 0):  # x, then y (each stored as r16float between them on the GPU)
            acc = np.zeros((h, w), np.float32)
            wsum = np.zeros((h, w), np.float32)
            yy, xx = np.mgrid[0:h, 0:w]
            for k in range(-2, 3):
                qy, qx = (yy, xx + k) if axis == 1 else (yy + k, xx)
                inside = (qx >= 0) & (qx < w) & (qy >= 0) & (qy < h)
                qyc, qxc = np.clip(qy, 0, h - 1), np.clip(qx, 0, w - 1)
                off_plane = np.abs(np.sum(nrm * (pos[qyc, qxc] - pos), -1))
                ok = inside & covered[qyc, qxc] & (off_plane <= DEPTH_TOLERANCE * -pos[..., 2])
                wt = TENT[k + 2] * ok
                acc += wt * out[qyc, qxc]
                wsum += wt
            out = np.where(covered, acc / np.maximum(wsum, 1e-30), 1).astype(np.float32)
            if axis == 1:
                out = out.astype(np.float16).astype(np.float32)
    out = np.power(np.clip(out, 0, 1), np.float32(o.power))
    return np.where(covered, out, 1).astype(np.float32)


def half_depth_np(depth: np.ndarray) -> np.ndarray:
    """numpy mirror of fs_half_depth: the half grid's depths, pixel (2x, 2y)'s at texel (x, y)."""
    return np.asarray(depth, np.float32)[::2, ::2]


def upsample_np(depth: np.ndarray, half: np.ndarray, values: np.ndarray, proj: np.ndarray,
                nothing=1.0, gather: bool = False) -> np.ndarray:
    """numpy mirror of fs_upsample: (H, W[, C]) the half grid's ``values`` (h, w[, C]; blurred) at every
    pixel of the frame whose depth is ``depth``: the mean of the half texels around the pixel (its own,
    or the 2 or 4 halfway around an odd pixel) within DEPTH_TOLERANCE × distance of whose tangent
    plane (the half grid's depth normals) the pixel lies — with ``gather`` (SSGI), also facing within
    acos(BLUR_GATHER_COS) of the pixel's depth normal — else the nearest plane's (of those facing
    alike, if any); ``nothing`` where no texel has a surface or the pixel none."""
    with np.errstate(all="ignore"):
        depth = np.asarray(depth, np.float32)
        half = np.asarray(half, np.float32)
        h, w = depth.shape
        terms = projection_terms(proj, (w, h))
        pos = pixel_positions_np(depth, terms)
        hpos = pixel_positions_np(half, terms, 2, (w, h))
        hnrm = depth_normals_np(hpos, half > 0, terms, 2, (w, h), half)
        own = depth_normals_np(pos, depth > 0, terms, depth=depth) if gather else None
        vals = np.asarray(values, np.float32)
        vals = vals[..., None] if vals.ndim == 2 else vals
        yy, xx = np.mgrid[0:h, 0:w]
        tol = np.float32(DEPTH_TOLERANCE) * -pos[..., 2]
        acc = np.zeros((h, w, vals.shape[-1]), np.float32)
        count = np.zeros((h, w), np.float32)
        best = np.broadcast_to(np.asarray(nothing, np.float32), (h, w, vals.shape[-1])).copy()
        best_d = np.full((h, w), np.float32(3.4e38))
        best_alike = np.zeros((h, w), bool)
        for j in (0, 1):
            for i in (0, 1):
                use = ((xx & 1) >= i) & ((yy & 1) >= j)  # the second texel only for an odd coordinate
                hy = np.minimum(yy // 2 + j, half.shape[0] - 1)
                hx = np.minimum(xx // 2 + i, half.shape[1] - 1)
                ok = use & (half[hy, hx] > 0)
                d = np.abs(np.sum(hnrm[hy, hx] * (pos - hpos[hy, hx]), -1))
                alike = np.sum(own * hnrm[hy, hx], -1) >= np.float32(BLUR_GATHER_COS) if gather else np.ones_like(ok)
                near = ok & (d <= tol) & alike
                acc += np.where(near[..., None], vals[hy, hx], 0)
                count += near
                closer = ok & ((alike & ~best_alike) | ((alike == best_alike) & (d < best_d)))
                best = np.where(closer[..., None], vals[hy, hx], best)
                best_d = np.where(closer, d, best_d)
                best_alike = np.where(closer, alike, best_alike)
        out = np.where((count > 0)[..., None], acc / np.maximum(count, 1)[..., None], best)
        out = np.where((depth > 0)[..., None], out, np.asarray(nothing, np.float32))
    return out[..., 0] if np.ndim(values) == 2 else out
