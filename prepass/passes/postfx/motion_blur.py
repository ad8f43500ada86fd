"""Motion blur (frame pass ``"motion_blur"``): per-pixel velocity, then a blur along it.

Velocity (pixels per frame) comes from drawing every object again with this frame's and the
previous frame's model matrices (``SceneData.motion``, in draw order; the pass turns
``SceneData.track_motion`` on) and view-projections; pixels no object covers get the camera's
motion alone. When no object moved since the previous frame (a static world, a moving camera) the
velocity of every pixel is the camera's alone, reprojected from the renderer's depth in one
full-screen pass instead of a second draw of the scene. ``RenderResult.stats["motion_velocity"]``
says which ran ("camera" | "drawn").

Under the renderer's MSAA (``msaa_pass``'s ``msaa`` option) both take a pixel's nearest sample —
the camera path from the renderer's multisampled depth (``msaa_depth``), the draw multisampled
into motion.velocity_msaa then resolved (``fs_resolve_ms``) — so a silhouette pixel, whose
resolved colour holds part of the surface in front, moves with that surface and counts as in
front of the pixels beside it.

The blur vector is velocity × shutter / frame time — the fraction of the motion the shutter sees
(a 180° shutter, 1/48 s at 24 fps, blurs half of it) — clamped to ``max_blur_px``. The blur is a
reconstruction after McGuire et al. 2012 (``postfx/motion_blur.wgsl``; docs/postfx-motion-blur.md):
the longest blur of every 16×16 tile and of the tiles within reach of it, then per pixel its own
blur without the surfaces in front of it, and over that the surfaces in front whose blur sweeps
across it — a moving object's blur spreads over a still background, and a still object in front
of a moving background stays sharp and does not smear into it. A pixel with nothing moving
within reach keeps its exact value, so a static scene is bit-identical to no motion blur.

The first frame a renderer draws (or the first after objects were added or removed) has no previous
frame: no motion, no blur; nor has a cut (another Scene, camera object, camera model or frame size).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...checks import is_integer
from ...errors import ParameterError
from ...frame.resources import Target
from ...frame.uniforms import gpu_matrix
from ...scene.lights import smoothstep
from ..common import (MESH_VERTEX_LAYOUT, PipelineVariants, draw_meshes, pipeline_layout, render_pipeline,
                      texture_set_layout, variant_cull, variant_front)
from .base import HDR_FORMAT, PostFXPass, check_enabled, check_range, physical_camera, stage_entries

VELOCITY_FORMAT = "rg16float"
PACK_FORMAT = "rgba32float"  # motion.pack: reverse-Z depth, blur length (px), blur vector (px)
TILE = 16  # px: the reconstruction's tiles (TILE in postfx/motion_blur.wgsl)
FRONT_SOFT = 0.02  # motion_in_front's soft depth range (FRONT_SOFT in postfx/motion_blur.wgsl)


def neighborhood_tiles(max_blur_px: float) -> int:
    """Tiles each side whose pixels a blur of at most ``max_blur_px`` (half of it each way) can
    reach from any pixel of a tile: floor((TILE − 1 + r)/TILE) ≤ ceil(r/TILE), r = max_blur_px/2."""
    return max(1, math.ceil(max_blur_px / 2.0 / TILE))


@dataclass
class MotionBlurOptions:
    enabled: bool | None = None  # None: on for a physical camera whose shutter blurs motion (not a pinhole)
    samples: int | None = None  # most taps along a line (one per pixel: a blur of L px takes about L + 2),
    #                             [4, 1024]; None: ⌈max_blur_px⌉ + 4 up to 132 — a tap per pixel for
    #                             every blur up to 128 px (longer blurs stride unless set higher)
    max_blur_px: float = 64.0  # longest blur in pixels, [1, 512]
    shutter: float | str | None = None  # seconds, [1/25000, 60] (or "1/48"); None: the camera's (else 1/48)
    frame_rate: float | None = None  # frames per second, [1, 1000]; None: the camera's (else 24)
    always_draw: bool = False  # draw every object for the velocity even when none moved (else: camera only)

    def taps(self) -> int:
        """The most taps along a line: ``samples``, or ⌈max_blur_px⌉ + 4 up to 132 (a line spans the
        longest blur + 1 px and takes 2·⌊e + ½⌋ + 1 ≤ 2e + 2 taps for a half-length of e px; the cap
        keeps a 512-px max_blur_px from costing 516 taps a line by default)."""
        return int(self.samples) if self.samples is not None else min(math.ceil(self.max_blur_px) + 4, 132)

    def validate(self):
        check_enabled(self.enabled, "motion_blur")
        if not isinstance(self.always_draw, bool):
            raise ParameterError(f"motion_blur always_draw must be true or false, got {self.always_draw!r}")
        if self.samples is not None and (not is_integer(self.samples)
                                         or not 4 <= self.samples <= 1024):
            raise ParameterError(f"motion_blur samples must be None or an integer in [4, 1024], got {self.samples!r}")
        check_range("motion_blur max_blur_px", self.max_blur_px, 1.0, 512.0)
        if isinstance(self.shutter, str):  # "1/48", as the camera and the CLI take it (found in review)
            from ...scene.camera import parse_shutter

            try:
                self.shutter = parse_shutter(self.shutter)
            except ParameterError as exc:
                raise ParameterError(f"motion_blur {exc}") from None
        check_range("motion_blur shutter", self.shutter, 1.0 / 25000.0, 60.0, allow_none=True)
        check_range("motion_blur frame_rate", self.frame_rate, 1.0, 1000.0, allow_none=True)


class MotionBlurPass(PostFXPass):
    name = "motion_blur"
    shader = "postfx/motion_blur.wgsl"
    Options = MotionBlurOptions
    output = "motion.hdr"

    def camera_enables(self, camera) -> bool:
        phys = physical_camera(camera)
        return phys is not None and phys.physical and phys.motion_blur

    def __init__(self, **options):
        super().__init__(**options)
        self._world = None
        self._poses = None  # (mesh, version) of the skinned meshes last frame
        self._before = None  # (_world, _poses) before this frame's prepare (frame_failed)
        self.objects_moved = True

    def prepare(self, scene, data) -> bool:
        self._before = (self._world, self._poses)  # every frame, drawn or not, active or not
        changed = super().prepare(scene, data)
        if self.active:
            data.track_motion = True
            world = np.asarray(scene.world)
            prev = self._world
            poses = [(id(m), m.version) for m in scene.meshes if m.deformed]
            # objects moved or a skinned mesh was posed (or objects were added/removed: SceneData
            # then reports no object motion, but the draw path handles that exactly too); the same
            # read-only array is the same matrices (Scene.world replaces it on a change)
            same = prev is world and not world.flags.writeable
            self.objects_moved = (prev is None or (not same and (prev.shape != world.shape
                                                                 or not np.array_equal(prev, world)))
                                  or poses != self._poses)
            # kept, not copied, where read-only: Scene.world's arrays are never edited
            self._world, self._poses = (world if not world.flags.writeable else world.copy()), poses
        else:
            self._world = self._poses = None
        return changed

    def frame_failed(self) -> None:
        """The frame did not run: the next one compares with the last frame that did."""
        if self._before is not None:
            self._world, self._poses = self._before

    @property
    def samples(self) -> int:
        """The renderer's MSAA sample count (1 without MSAA)."""
        return self.msaa_samples

    @property
    def velocity_depth(self) -> str:
        """The depth the velocity comes from: the renderer's multisampled one under MSAA."""
        return self.sample_depth

    def active_reads(self):
        return {self.source: HDR_FORMAT, self.depth: "depth32float", self.velocity_depth: "depth32float"}

    def active_writes(self):
        ms = ()
        if self.samples > 1:
            ms = (Target.of("motion.velocity_msaa", samples=self.samples),
                  Target.of("motion.depth_msaa", samples=self.samples))
        return (Target.of("motion.velocity"), Target.of("motion.pack"), Target.of("motion.depth"), *ms,
                Target.of("motion.tiles", scale=1.0 / TILE, ceil=True),
                Target.of("motion.neighbors", scale=1.0 / TILE, ceil=True), Target.of(self.output))

    def blur_scale(self) -> float:
        """Shutter time × frame rate: the fraction of a frame's motion the exposure sees."""
        o, phys = self.effective, physical_camera(self.camera)
        shutter = o.shutter if o.shutter is not None else (phys.shutter if phys else 1.0 / 48.0)
        rate = o.frame_rate if o.frame_rate is not None else (phys.frame_rate if phys else 24.0)
        return shutter * rate

    def pack(self, data, size) -> np.ndarray:
        vp, prev = np.asarray(data.view_proj, np.float64), np.asarray(data.prev_view_proj, np.float64)
        reproject = np.eye(4) if np.array_equal(vp, prev) else prev @ np.linalg.inv(vp)
        out = np.zeros(16 * 3 + 8, np.float32)
        out[0:16] = gpu_matrix(vp).ravel()
        out[16:32] = gpu_matrix(prev).ravel()
        out[32:48] = gpu_matrix(reproject).ravel()
        out[48:52] = (size[0], size[1], self.blur_scale(), self.effective.max_blur_px)
        out.view(np.uint32)[52] = self.effective.taps()
        skins = getattr(data, "skins", None)
        out.view(np.uint32)[53] = skins.count if skins is not None else 0  # skinned vertices (previous positions)
        out.view(np.uint32)[54] = neighborhood_tiles(self.effective.max_blur_px)
        return out

    def record(self, ctx, encoder) -> None:
        ubuf = self.uniform(ctx, "motion", self.pack(ctx.data, ctx.size))
        velocity, pack = ctx.view("motion.velocity"), ctx.view("motion.pack")
        if not (self.objects_moved or self.effective.always_draw):
            depth = self.velocity_depth
            ms = ctx.targets[depth].samples > 1  # under MSAA: the nearest of the samples
            name = "motion-camera-ms" if ms else "motion-camera"
            cam_bgl = self.layout(ctx, name, stage_entries(["uniform", "depth_ms" if ms else "depth"], [0, 11 if ms else 6]))
            pipe = self.fullscreen(ctx, name, self.shader, [cam_bgl], "fs_camera_ms" if ms else "fs_camera",
                                   [VELOCITY_FORMAT, PACK_FORMAT])
            self.draw_fullscreen(ctx, encoder, "motion velocity (camera)", pipe,
                                 [self.bind_group(ctx, cam_bgl, {0: ubuf, (11 if ms else 6): ctx.view(depth)})],
                                 [velocity, pack])
            ctx.stats["motion_velocity"] = "camera"
        else:
            # the occlusion test looked at pixel centres only: the multisampled draw takes every
            # object (as the multisampled material pass does)
            with ctx.data.direct_draws(self.samples > 1):
                self._draw_velocity(ctx, encoder, ubuf, self.samples)
            if self.samples > 1:
                self._resolve_velocity(ctx, encoder, ubuf)
            ctx.stats["motion_velocity"] = "drawn"

        tile_bgl = self.layout(ctx, "motion-tiles", stage_entries(["uniform", "float"], [0, 10]))
        pipe = self.fullscreen(ctx, "motion-tiles", self.shader, [tile_bgl], "fs_tile_max", ["rgba32float"])
        self.draw_fullscreen(ctx, encoder, "motion tile max", pipe,
                             [self.bind_group(ctx, tile_bgl, {0: ubuf, 10: pack})],
                             [ctx.view("motion.tiles")])
        near_bgl = self.layout(ctx, "motion-neighbors", stage_entries(["uniform", "float"], [0, 8]))
        pipe = self.fullscreen(ctx, "motion-neighbors", self.shader, [near_bgl], "fs_neighbor_max", ["rgba32float"])
        self.draw_fullscreen(ctx, encoder, "motion neighbour max", pipe,
                             [self.bind_group(ctx, near_bgl, {0: ubuf, 8: ctx.view("motion.tiles")})],
                             [ctx.view("motion.neighbors")])

        blur_bgl = self.layout(ctx, "motion-blur", stage_entries(["uniform", "float", "float", "float"], [0, 3, 9, 10]))
        pipe = self.fullscreen(ctx, "motion-blur", self.shader, [blur_bgl], "fs_blur", [HDR_FORMAT])
        bg = self.bind_group(ctx, blur_bgl, {0: ubuf, 3: ctx.view(self.source), 9: ctx.view("motion.neighbors"),
                                             10: pack})
        self.draw_fullscreen(ctx, encoder, "motion blur", pipe, [bg], [ctx.view(self.output)])

    def _no_skins(self, ctx):
        """A one-vector storage buffer for binding 7 when the scene has no skinned meshes."""
        import wgpu

        buf = self.__dict__.get("_empty_skins")
        if buf is None or getattr(buf, "_prepass_device", None) is not ctx.device:
            buf = ctx.device.create_buffer(label="motion-no-skins", size=16, usage=wgpu.BufferUsage.STORAGE)
            buf._prepass_device = ctx.device
            self._empty_skins = buf
        return buf

    def _draw_velocity(self, ctx, encoder, ubuf, samples: int = 1) -> None:
        """Every object again, with this and the previous frame's transforms, then the background
        (``samples`` > 1: multisampled, the velocity alone, for :meth:`_resolve_velocity`)."""
        gpu, data = ctx.gpu, ctx.data
        vel_bgl = self.layout(ctx, "motion-velocity", stage_entries(["uniform", "storage", "storage", "storage", "storage"],
                                                                   bindings=[0, 1, 2, 6, 7]))
        layout = pipeline_layout(gpu, "motion-velocity", [vel_bgl, texture_set_layout(gpu)])
        ms = "_ms" if samples > 1 else ""
        targets = [(VELOCITY_FORMAT, None)] if samples > 1 else [(VELOCITY_FORMAT, None), (PACK_FORMAT, None)]
        # by pipeline_variant: double-sided objects draw both faces, masked ones test alpha
        mesh_pipes = PipelineVariants(lambda v: render_pipeline(
            gpu, "motion-velocity-masked" if v & 4 else "motion-velocity", self.shader, layout,
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=targets, vs="vs_velocity",
            fs=("fs_velocity_masked" if v & 4 else "fs_velocity") + ms, cull=variant_cull(v),
            front_face=variant_front(v), samples=samples,
            depth={"format": "depth32float", "depth_write_enabled": True, "depth_compare": "greater"}))
        bg_pipe = render_pipeline(
            gpu, "motion-background", self.shader, pipeline_layout(gpu, "motion-background", [vel_bgl]),
            targets=targets, cull="none", vs="vs_background", fs="fs_background" + ms, samples=samples,
            depth={"format": "depth32float", "depth_write_enabled": False, "depth_compare": "equal"})
        colour = ("motion.velocity_msaa",) if samples > 1 else ("motion.velocity", "motion.pack")
        rp = ctx.begin_render_pass(
            encoder, label="motion velocity",
            color_attachments=[{"view": ctx.view(name), "load_op": "clear", "store_op": "store",
                                "clear_value": (0, 0, 0, 0)} for name in colour],
            depth_stencil_attachment={"view": ctx.view("motion.depth_msaa" if samples > 1 else "motion.depth"),
                                      "depth_load_op": "clear", "depth_store_op": "store", "depth_clear_value": 0.0})
        skins = getattr(data, "skins", None)
        previous = skins.previous if skins is not None and skins.count else self._no_skins(ctx)
        groups = {0: ubuf, 1: data.instances.buffer, 2: data.motion.buffer, 6: data.remap_buffer(), 7: previous}
        if data.instance_count:
            rp.set_bind_group(0, self.bind_group(ctx, vel_bgl, groups))
            draw_meshes(rp, data, ctx, pipelines=mesh_pipes)
        rp.set_pipeline(bg_pipe)
        rp.set_bind_group(0, self.bind_group(ctx, vel_bgl, groups))
        rp.draw(3, 1, 0, 0)
        ctx.draw()
        rp.end()

    def _resolve_velocity(self, ctx, encoder, ubuf) -> None:
        """The multisampled velocity draw's nearest sample per pixel into motion.velocity,
        motion.pack and motion.depth (fs_resolve_ms)."""
        bgl = self.layout(ctx, "motion-resolve", stage_entries(["uniform", "depth_ms", "float_ms"], [0, 11, 12]))
        pipe = render_pipeline(ctx.gpu, "motion-resolve", self.shader, pipeline_layout(ctx.gpu, "motion-resolve", [bgl]),
                               targets=[(VELOCITY_FORMAT, None), (PACK_FORMAT, None)], cull="none", fs="fs_resolve_ms",
                               depth={"format": "depth32float", "depth_write_enabled": True, "depth_compare": "always"})
        rp = ctx.begin_render_pass(
            encoder, label="motion velocity resolve",
            color_attachments=[{"view": ctx.view(name), "load_op": "clear", "store_op": "store",
                                "clear_value": (0, 0, 0, 0)} for name in ("motion.velocity", "motion.pack")],
            depth_stencil_attachment={"view": ctx.view("motion.depth"), "depth_load_op": "clear",
                                      "depth_store_op": "store", "depth_clear_value": 0.0})
        rp.set_pipeline(pipe)
        rp.set_bind_group(0, self.bind_group(ctx, bgl, {0: ubuf, 11: ctx.view("motion.depth_msaa"),
                                                        12: ctx.view("motion.velocity_msaa")}))
        rp.draw(3, 1, 0, 0)
        ctx.draw()
        rp.end()


# =============================================================================================
# numpy mirror of the reconstruction (fs_tile_max, fs_neighbor_max, fs_blur): the tests' oracle
# =============================================================================================
def in_front_np(sample_depth, pixel_depth, soft=FRONT_SOFT):
    """lib/postfx.wgsl motion_in_front: 0 → 1 as a sample gets soft … 2·soft nearer than the pixel."""
    sample_depth = np.asarray(sample_depth, np.float64)
    rel = (sample_depth - pixel_depth) / np.maximum(sample_depth, 1e-30)
    return smoothstep(soft, 2.0 * soft, rel)


def reach_np(dist, r):
    """lib/postfx.wgsl motion_reach: the overlap of [−r, r] with the pixel [dist − ½, dist + ½]."""
    return np.clip(np.asarray(r) + 0.5 - dist, 0.0, 1.0)


def blur_vectors_np(velocity: np.ndarray, scale: float, max_blur: float) -> np.ndarray:
    """velocity (H, W, 2) px → blur vectors × scale, clamped to max_blur px (float32, as the GPU)."""
    b = np.asarray(velocity, np.float32)[..., :2] * np.float32(scale)
    length = np.sqrt((b * b).sum(-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where((length > max_blur)[..., None], b * (np.float32(max_blur) / length)[..., None], b)


def _argmax_first(l2: np.ndarray, axis: int) -> np.ndarray:
    """Index of the first largest entry along ``axis`` (a strict > scan from 0; NaN never wins)."""
    return np.argmax(np.nan_to_num(l2, nan=-1.0), axis=axis)


def tiles_np(blur: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """fs_tile_max: per TILE×TILE tile the longest blur vector (xy) and the largest reverse-Z (z)."""
    H, W = depth.shape
    th, tw = -(-H // TILE), -(-W // TILE)
    b = np.zeros((th * TILE, tw * TILE, 2), np.float32)
    d = np.zeros((th * TILE, tw * TILE), np.float32)
    b[:H, :W], d[:H, :W] = blur, depth
    b = b.reshape(th, TILE, tw, TILE, 2).transpose(0, 2, 1, 3, 4).reshape(th, tw, TILE * TILE, 2)
    d = d.reshape(th, TILE, tw, TILE).transpose(0, 2, 1, 3).reshape(th, tw, TILE * TILE)
    best = np.take_along_axis(b, _argmax_first((b * b).sum(-1), 2)[..., None, None], axis=2)[:, :, 0]
    return np.concatenate([best, d.max(axis=2)[..., None]], axis=-1)


def neighbors_np(tiles: np.ndarray, radius: int) -> np.ndarray:
    """fs_neighbor_max over the tiles within ``radius`` (rows, then columns, from −radius)."""
    th, tw, _ = tiles.shape
    pad = np.zeros((th + 2 * radius, tw + 2 * radius, 3), np.float32)
    l2 = np.full(pad.shape[:2], -1.0)
    pad[radius:radius + th, radius:radius + tw] = tiles
    l2[radius:radius + th, radius:radius + tw] = (tiles[..., :2] * tiles[..., :2]).sum(-1)
    offsets = [(dy, dx) for dy in range(2 * radius + 1) for dx in range(2 * radius + 1)]
    cand = np.stack([pad[dy:dy + th, dx:dx + tw] for dy, dx in offsets], axis=2)
    cand_l2 = np.stack([l2[dy:dy + th, dx:dx + tw] for dy, dx in offsets], axis=2)
    best = np.take_along_axis(cand[..., :2], _argmax_first(cand_l2, 2)[..., None, None], axis=2)[:, :, 0]
    return np.concatenate([best, cand[..., 2].max(axis=2)[..., None]], axis=-1)


def line_taps_np(direction: np.ndarray, half_length: np.ndarray, samples: int):
    """fs_blur's line_taps per pixel: (step (…, 2), extent, stride, count, length per tap)."""
    direction = np.asarray(direction, np.float32)
    major = np.maximum(np.abs(direction[..., 0]), np.abs(direction[..., 1]))
    with np.errstate(invalid="ignore", divide="ignore"):
        e = np.nan_to_num(half_length * major).astype(np.float32)
        stride = np.maximum(np.float32(1.0), np.ceil(2 * e / np.float32(samples - 2))).astype(np.float32)
        extent = (e / stride).astype(np.float32)
        count = np.floor(np.nan_to_num(extent, nan=-1.0) + 0.5).astype(np.int64)
        return (np.nan_to_num(direction / major[..., None]).astype(np.float32), extent, stride, count,
                (stride / major).astype(np.float32))


def pack_np(velocity: np.ndarray, depth: np.ndarray, scale: float, max_blur: float) -> np.ndarray:
    """motion.pack from a velocity and a depth: (H, W, 4) depth, |b|, b (b = blur_vectors_np)."""
    b = blur_vectors_np(velocity, scale, max_blur)
    return np.concatenate([np.asarray(depth, np.float32)[..., None], np.sqrt((b * b).sum(-1))[..., None], b], -1)


def reconstruct_np(hdr: np.ndarray, pack: np.ndarray, max_blur: float = 64.0, samples: int | None = None) -> np.ndarray:
    """fs_blur (and its tile passes) on read-back targets: hdr (H, W, ≥3) and motion.pack (H, W, 4:
    reverse-Z depth, blur length, blur vector in px — the GPU's, or pack_np's); ``max_blur`` sets
    the neighbourhood and the default tap count. Returns the blurred rgb (float64)."""
    samples = MotionBlurOptions(samples=samples, max_blur_px=max_blur).taps()
    color = np.nan_to_num(np.asarray(hdr, np.float64)[..., :3], nan=0.0, posinf=65504.0, neginf=0.0)
    color = np.clip(color, 0.0, 65504.0)
    pack = np.asarray(pack, np.float32)
    depth = pack[..., 0]
    H, W = depth.shape
    blur = pack[..., 2:4]
    neigh = neighbors_np(tiles_np(blur, depth), neighborhood_tiles(max_blur))
    ys, xs = np.mgrid[0:H, 0:W]
    nb = neigh[ys // TILE, xs // TILE]
    bn, nearest = nb[..., :2], nb[..., 2]
    len_n = np.sqrt((bn * bn).sum(-1))
    centre = np.stack([xs, ys], -1).astype(np.float32) + np.float32(0.5)
    d_x = depth.astype(np.float64)

    length = np.sqrt((blur * blur).sum(-1))
    moving = length >= 0.5
    live = len_n >= 0.5
    with np.errstate(invalid="ignore", divide="ignore"):
        own_dir = (blur / length[..., None]).astype(np.float32)
        dir_n = (bn / len_n[..., None]).astype(np.float32)
        one_line = ~moving | (np.abs((own_dir * dir_n).sum(-1)) > 0.999)
        half = np.where(one_line, np.float32(0.5) * len_n + np.float32(0.5), np.float32(0.5) * length).astype(np.float32)
        step, extent, stride, count, per_tap = line_taps_np(np.where(moving[..., None], own_dir, dir_n), half, samples)
        own_extent = np.where(moving, (np.float32(0.5) * length * extent / half).astype(np.float32), -1.0)
    foreground = nearest.astype(np.float64) * (1.0 - 0.5 * FRONT_SOFT) > d_x
    total, weight = np.zeros_like(color), np.zeros(depth.shape)
    alpha, front = np.zeros(depth.shape), np.zeros_like(color)

    def tap(step, stride, k):
        q = np.floor(centre + step * (np.float32(k) * stride)[..., None]).astype(np.int64)
        qy, qx = np.clip(q[..., 1], 0, H - 1), np.clip(q[..., 0], 0, W - 1)
        return qy, qx, in_front_np(depth[qy, qx], d_x), color[qy, qx]

    def front_weight(f, qy, qx, step, stride, per_tap):
        d = np.stack([qx + 0.5 - centre[..., 0], qy + 0.5 - centre[..., 1]], -1).astype(np.float64)
        b_q = blur[qy, qx].astype(np.float64)
        len_q = np.sqrt((b_q ** 2).sum(-1))
        with np.errstate(invalid="ignore", divide="ignore"):
            u = b_q / np.maximum(len_q, 1e-30)[..., None]
        moving = (len_q > 1.0) & np.isfinite(u).all(-1)
        r = np.where(moving, 0.5 * len_q, 0.5)
        dist = np.where(moving, np.abs((d * u).sum(-1)), np.hypot(d[..., 0], d[..., 1]))
        along = np.abs((step.astype(np.float64) * u).sum(-1)) * stride
        return f * np.where(moving, along, per_tap) * reach_np(dist, r) / (2.0 * r)

    count = np.where(foreground & one_line, count, np.floor(own_extent + 0.5).astype(np.int64))
    count = np.where(live, count, -1)
    for k in range(-int(count.max(initial=0)), int(count.max(initial=0)) + 1):
        on = abs(k) <= count
        qy, qx, f, cq = tap(step, stride, k)
        w = np.where(on, np.clip(own_extent - abs(k) + 0.5, 0.0, 1.0) * (1.0 - f), 0.0)
        total += w[..., None] * cq
        weight += w
        w = np.where(on & one_line, front_weight(f, qy, qx, step, stride, per_tap), 0.0)
        alpha += w
        front += w[..., None] * cq
    # the foreground layer on a line of its own where b_N points elsewhere than X's own blur
    with np.errstate(invalid="ignore", divide="ignore"):
        step, _, stride, count, per_tap = line_taps_np(dir_n, np.float32(0.5) * len_n + np.float32(0.5), samples)
    count = np.where(live & foreground & ~one_line, count, -1)
    for k in range(-int(count.max(initial=0)), int(count.max(initial=0)) + 1):
        on = abs(k) <= count
        qy, qx, f, cq = tap(step, stride, k)
        w = np.where(on, front_weight(f, qy, qx, step, stride, per_tap), 0.0)
        alpha += w
        front += w[..., None] * cq
    own = color.copy()
    use = weight > 0
    own[use] = np.clip(total[use] / weight[use][:, None], 0.0, 65504.0)
    a = np.minimum(alpha, 1.0)[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(alpha[..., None] > 0, a * (front / alpha[..., None]) + (1.0 - a) * own, own)
    out = np.clip(out, 0.0, 65504.0)
    return np.where(live[..., None], out, color)
