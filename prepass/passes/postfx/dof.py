"""Depth of field (frame pass ``"dof"``): a circle of confusion per pixel, then a gather blur that
keeps the near and far fields apart (postfx/dof_coc.wgsl, postfx/dof.wgsl).

Two models of the CoC (signed diameter in pixels, negative in front of the focus plane, clamped
to ±``max_coc_px``):

``physical`` — the thin lens of the scene's PhysicalCamera:
    coc = (f/N)·f/(S − f)·(1 − S/d)  mm on the sensor,  × image height / frame height  → px
    (the frame: the sensor area the image records, PhysicalCamera.frame_mm, per its sensor_fit)
    f focal length, N f-number, S focus distance, d the pixel's distance along the view axis
    (d = ∞ for the background: coc = (f/N)·f/(S − f)).
``simple`` — the diary's artist model: blur = R·|z − z_focus| (R in 1/m, the fraction of
    ``max_coc_px`` per metre), zero inside the zone [focus_near, focus_far] that is in focus
    (both default to the focus distance), saturating at ``max_coc_px``. Works with any camera.

The blur runs at half resolution: downsample (near-first), gather over a golden-angle disk of
``samples`` taps (scatter-as-gather: a sample counts where its own disk reaches the pixel), then a
full-resolution composite in which every pixel within ½ px of focus keeps its exact colour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...checks import is_choice, is_integer
from ...errors import ParameterError
from ...frame.resources import Target
from .base import HDR_FORMAT, PostFXPass, check_enabled, check_range, physical_camera, stage_entries

MODELS = ("physical", "simple")


@dataclass
class DepthOfFieldOptions:
    enabled: bool | None = None  # None: on for a physical camera whose lens has depth of field (not a pinhole)
    model: str = "physical"  # physical (thin lens of the camera) | simple (blur = R·|z − z_focus|)
    max_coc_px: float = 32.0  # largest CoC diameter in output pixels, [1, 128]
    samples: int = 32  # gather taps, [8, 128]
    rate: float = 0.5  # simple model R in 1/m (fraction of max_coc_px per metre out of the focus zone), [0, 100]
    focus_near: float | None = None  # simple model: the zone in focus (m); None: the camera's focus distance
    focus_far: float | None = None
    #: the gather's disk is the frame's widest blur (+½ half-res px) instead of max_coc_px/4: a small
    #: blur gets every tap, not the innermost few (a near edge's ramp follows the CoC at every stop),
    #: exact in energy; for stills — the disk follows the frame's content, so in an animation a wide
    #: blur entering the frame changes how small blurs elsewhere look (docs/postfx-dof.md)
    adaptive_radius: bool = False

    def validate(self):
        check_enabled(self.enabled, "dof")
        if not is_choice(self.model, MODELS):
            raise ParameterError(f"dof model must be one of {', '.join(map(repr, MODELS))}, got {self.model!r}")
        check_range("dof max_coc_px", self.max_coc_px, 1.0, 128.0)
        if not is_integer(self.samples) \
                or not 8 <= self.samples <= 128:
            raise ParameterError(f"dof samples must be an integer in [8, 128], got {self.samples!r}")
        check_range("dof rate", self.rate, 0.0, 100.0)
        check_range("dof focus_near", self.focus_near, 0.0, 1e5, allow_none=True)
        check_range("dof focus_far", self.focus_far, 0.0, 1e5, allow_none=True)
        if not isinstance(self.adaptive_radius, (bool, np.bool_)):
            raise ParameterError(f"dof adaptive_radius must be true or false, got {self.adaptive_radius!r}")
        if self.focus_near is not None and self.focus_far is not None and self.focus_near > self.focus_far:
            raise ParameterError(f"dof focus_near {self.focus_near:g} must not exceed focus_far {self.focus_far:g}")


def tap_radii(taps: int, radius: float, crosses: bool = False) -> np.ndarray:
    """numpy mirror of postfx/dof.wgsl's tap radii (whole taps, weights tap_parts): the pairs
    (default), pair k at radius·√((2k + ½)/taps); or the crosses (adaptive_radius) over their
    samples, quad k at radius·√((4k + 2)/taps) (the first at radius·√(½/taps)), a last partial quad
    of m = taps mod 4 taps' share at radius·√((4k + m/2)/taps)."""
    if not crosses:
        return np.asarray(radius, np.float64)[..., None] * np.sqrt((2 * (np.arange(taps) // 2) + 0.5) / taps)
    k = np.arange(4 * -(-taps // 4)) // 4
    mid = np.where(k == taps // 4, 4 * k + 0.5 * (taps % 4), 4 * k + 2.0)
    mid = np.where(k == 0, 0.5, mid)  # (taps ≥ 8: the first quad is whole)
    return np.asarray(radius, np.float64)[..., None] * np.sqrt(mid / taps)


def tap_parts(taps: int, crosses: bool = False) -> np.ndarray:
    """The weights of tap_radii's taps: 1 each, or in crosses the last partial quad's (taps mod 4)/4
    (postfx/dof.wgsl gather_tap)."""
    if not crosses:
        return np.ones(taps)
    k = np.arange(4 * -(-taps // 4)) // 4
    return np.where(k == taps // 4, (taps % 4) / 4.0, 1.0)


MIN_GATHER = 1.0  # postfx/dof.wgsl: the smallest gather radius (half-res px)


def gather_radius(kernel_radius: float, reach) -> np.ndarray:
    """numpy mirror of postfx/dof.wgsl gather_radius: the gather's disk radius (half-res px) in a
    frame whose widest blur radius is ``reach`` — reach + ½ within [min(1, R), R], R the kernel
    radius max_coc_px/4."""
    return np.clip(np.asarray(reach, np.float64) + 0.5, min(MIN_GATHER, kernel_radius), kernel_radius)


def spread_coverage(taps: int, radius: float, h, crosses: bool = False) -> np.ndarray:
    """numpy mirror of postfx/dof.wgsl spread_coverage: the near-field coverage fs_gather gives a
    pixel inside a uniform near field of blur radius ``h`` (half-resolution pixels) gathered over a
    disk of ``radius`` (max_coc_px/4, or with adaptive_radius — ``crosses`` — gather_radius of the
    frame's reach) — the taps' Σ part·clamp(h − rᵢ + ½, 0, 1)/max(h², ¼) · radius²/taps plus the centre's min(¼/max(h², ¼), 1). The
    downsample divides a near block's spread coverage by it, so a uniform near field covers its
    pixels exactly at every blur and a near object spreads the light it has."""
    h = np.asarray(h, np.float64)
    radius = np.asarray(radius, np.float64)
    r = tap_radii(taps, radius, crosses)
    inv = 1.0 / np.maximum(h * h, 0.25)
    taps_part = (np.clip(h[..., None] - r + 0.5, 0.0, 1.0) * tap_parts(taps, crosses)).sum(axis=-1) \
        * inv * radius * radius / taps
    return taps_part + np.minimum(0.25 * inv, 1.0)


def focus_distance_of(camera) -> float:
    phys = physical_camera(camera)
    if phys is not None:
        return phys.focus_distance
    if camera is None:
        return 10.0
    return float(max(np.linalg.norm(np.asarray(camera.target) - np.asarray(camera.position)), 1e-3))


class DepthOfFieldPass(PostFXPass):
    name = "dof"
    shader = "postfx/dof.wgsl"
    Options = DepthOfFieldOptions
    output = "dof.hdr"

    def camera_enables(self, camera) -> bool:
        phys = physical_camera(camera)
        return phys is not None and phys.physical and phys.dof

    @property
    def coc_depth(self) -> str:
        """The depth the CoC comes from: under MSAA the renderer's multisampled one, whose nearest
        sample a silhouette pixel takes (its colour holds the surface in front)."""
        return self.sample_depth

    def active_reads(self):
        return {self.source: HDR_FORMAT, self.depth: "depth32float", self.coc_depth: "depth32float"}

    def active_writes(self):
        # the half grid rounds up: half pixel i is the block of pixels 2i, 2i + 1 (the last one partial
        # at an odd size), which the composite samples at frag/2 half pixels
        half = [Target.of(n, 0.5, ceil=True) for n in ("dof.half", "dof.far", "dof.near", "dof.behind")]
        # 16 × 16 pixels a tile (⌈w/16⌉ across), then the frame's widest in one texel (scale 0: 1 × 1)
        tiles = [Target.of("dof.tiles", 1.0 / 16.0, ceil=True), Target.of("dof.reach", 0.0)]
        return (Target.of("dof.coc"), *half, *tiles, Target.of(self.output))

    def params(self, size) -> np.ndarray:
        """The DofParams uniform of this frame (16 floats)."""
        o, cam = self.effective, self.camera
        phys = physical_camera(cam)
        if o.model == "physical" and phys is None:
            raise ParameterError("dof model 'physical' needs a PhysicalCamera (aperture, focal length, sensor); "
                                 "give the scene one or use model='simple'")
        near = float(cam.near) if cam is not None else 0.1
        focus = focus_distance_of(cam)
        p = np.zeros(16, np.float32)
        if phys is not None:
            f = phys.focal_length_mm
            focus = max(focus, f * 1.001 / 1000.0)
            p[0:4] = (near, focus, phys.aperture_diameter_mm, f)
            p[4] = size[1] / phys.frame_mm(size[0] / size[1])[1]  # px per mm: the sensor area the image records
        else:
            p[0:4] = (near, focus, 0.0, 50.0)
        p[5] = o.max_coc_px
        p[6] = 1.0 if o.model == "simple" else 0.0
        p[7] = o.rate
        # a side not given is the focus distance, and never crosses the other: focus_far = 5 m with
        # the focus at 10 m is the zone [5, 5] (not the inverted [10, 5], where nothing was in focus)
        p[8] = o.focus_near if o.focus_near is not None else (min(focus, o.focus_far) if o.focus_far is not None
                                                              else focus)
        p[9] = o.focus_far if o.focus_far is not None else max(focus, p[8])
        p[10] = o.samples
        p[11] = o.max_coc_px / 4.0  # kernel radius in half-resolution pixels (the CoC is a diameter)
        p[12] = 1.0 if o.adaptive_radius else 0.0
        return p

    def coc_numpy(self, depth: np.ndarray, size) -> np.ndarray:
        """numpy float64 mirror of the CoC map (for tests and the docs)."""
        p = self.params(size).astype(np.float64)
        depth = np.asarray(depth, np.float64)
        near, focus, aperture_mm, focal = p[0:4]
        max_px = p[5]
        if p[6] > 0.5:
            with np.errstate(divide="ignore"):
                z = np.where(depth > 0, near / np.maximum(depth, 1e-30), np.inf)
            outside = np.where(z < p[8], z - p[8], np.where(z > p[9], z - p[9], 0.0))
            c = np.clip(p[7] * outside, -1.0, 1.0) * max_px
            return np.where(depth > 0, c, max_px if p[7] > 0 else 0.0)
        s_mm = focus * 1000.0
        return np.clip(aperture_mm * focal / (s_mm - focal) * (1.0 - focus * depth / near) * p[4], -max_px, max_px)

    def record(self, ctx, encoder) -> None:
        ubuf = self.uniform(ctx, "dof", self.params(ctx.size))
        depth = self.coc_depth
        ms = ctx.targets[depth].samples > 1
        sampler = self.linear_sampler(ctx)

        coc_bgl = self.layout(ctx, f"dof-coc{'-ms' if ms else ''}", stage_entries(["depth_ms" if ms else "depth",
                                                                                   "uniform"]))
        coc_shader = "postfx/dof_coc_msaa.wgsl" if ms else "postfx/dof_coc.wgsl"
        pipe = self.fullscreen(ctx, f"dof-coc{'-ms' if ms else ''}", coc_shader, [coc_bgl], "fs_coc", ["r32float"])
        self.draw_fullscreen(ctx, encoder, "dof coc", pipe,
                             [self.bind_group(ctx, coc_bgl, [ctx.view(depth), ubuf])], [ctx.view("dof.coc")])

        # adaptive_radius: the gather's radius from the widest blur of each tile, then of the frame
        # (the downsample's coverage and the gather both read it; without it they read nothing there)
        o_adaptive = self.effective.adaptive_radius
        for entry, bindings, src, dst in (("fs_tile_max", [1, 5], "dof.coc", "dof.tiles"),
                                          ("fs_reach", [0, 5], "dof.tiles", "dof.reach"))[:2 if o_adaptive else 0]:
            tile_bgl = self.layout(ctx, f"dof-{entry[3:]}", stage_entries(["float", "uniform"], bindings))
            pipe = self.fullscreen(ctx, f"dof-{entry[3:]}", self.shader, [tile_bgl], entry, ["r32float"])
            self.draw_fullscreen(ctx, encoder, f"dof {entry[3:].replace('_', ' ')}", pipe,
                                 [self.bind_group(ctx, tile_bgl, {bindings[0]: ctx.view(src), 5: ubuf})],
                                 [ctx.view(dst)])

        down_bgl = self.layout(ctx, "dof-down", stage_entries(["hdr", "float", "uniform", "float"], [0, 1, 5, 7]))
        pipe = self.fullscreen(ctx, "dof-down", self.shader, [down_bgl], "fs_downsample", ["rgba32float"])
        self.draw_fullscreen(ctx, encoder, "dof downsample", pipe,
                             [self.bind_group(ctx, down_bgl, {0: ctx.view(self.source), 1: ctx.view("dof.coc"),
                                                              5: ubuf, 7: ctx.view("dof.reach")})],
                             [ctx.view("dof.half")])

        gather_bgl = self.layout(ctx, "dof-gather", stage_entries(["float", "uniform", "float"], [0, 5, 7]))
        pipe = self.fullscreen(ctx, "dof-gather", self.shader, [gather_bgl], "fs_gather", [HDR_FORMAT] * 3)
        bg = self.bind_group(ctx, gather_bgl, {0: ctx.view("dof.half"), 5: ubuf, 7: ctx.view("dof.reach")})
        self.draw_fullscreen(ctx, encoder, "dof gather", pipe, [bg],
                             [ctx.view("dof.far"), ctx.view("dof.near"), ctx.view("dof.behind")])

        comp_bgl = self.layout(ctx, "dof-composite",
                               stage_entries(["hdr", "float", "hdr", "hdr", "sampler", "uniform", "hdr"]))
        pipe = self.fullscreen(ctx, "dof-composite", self.shader, [comp_bgl], "fs_composite", [HDR_FORMAT])
        bg = self.bind_group(ctx, comp_bgl, [ctx.view(self.source), ctx.view("dof.coc"), ctx.view("dof.far"),
                                             ctx.view("dof.near"), sampler, ubuf, ctx.view("dof.behind")])
        self.draw_fullscreen(ctx, encoder, "dof composite", pipe, [bg], [ctx.view(self.output)])
