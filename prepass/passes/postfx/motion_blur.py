"""Motion blur (frame pass ``"motion_blur"``): per-pixel velocity, then a blur along it.

Velocity (pixels per frame) comes from drawing every object again with this frame's and the
previous frame's model matrices (``SceneData.motion``, in draw order; the pass turns
``SceneData.track_motion`` on) and view-projections; pixels no object covers get the camera's
motion alone. When no object moved since the previous frame (a static world, a moving camera) the
velocity of every pixel is the camera's alone, reprojected from the renderer's depth in one
full-screen pass instead of a second draw of the scene.

The blur length is velocity × shutter / frame time — the fraction of the motion the shutter sees
(a 180° shutter, 1/48 s at 24 fps, blurs half of it) — clamped to ``max_blur_px``, averaged over
taps centred on the pixel (at most 1 px apart, at most ``samples``). A pixel that moves less than ½ px keeps its
exact value, so a static scene is bit-identical to no motion blur.

The first frame a renderer draws (or the first after objects were added or removed) has no
previous frame: no motion, no blur.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ParameterError
from ...frame.resources import Target
from ...frame.uniforms import gpu_matrix
from ..common import (MESH_VERTEX_LAYOUT, PipelineVariants, draw_meshes, pipeline_layout, render_pipeline,
                      texture_set_layout, variant_cull)
from .base import HDR_FORMAT, PostFXPass, check_enabled, check_range, physical_camera, stage_entries

VELOCITY_FORMAT = "rg16float"


@dataclass
class MotionBlurOptions:
    enabled: bool | None = None  # None: on for a physical camera whose shutter blurs motion (not a pinhole)
    samples: int = 32  # most taps along a blur (a blur of L px takes ⌈L⌉, at least 2), [4, 64]
    max_blur_px: float = 64.0  # longest blur in pixels, [1, 512]
    shutter: float | None = None  # seconds, [1/25000, 60]; None: the camera's (else 1/48)
    frame_rate: float | None = None  # frames per second, [1, 1000]; None: the camera's (else 24)
    always_draw: bool = False  # draw every object for the velocity even when none moved (else: camera only)

    def validate(self):
        check_enabled(self.enabled)
        if not isinstance(self.always_draw, bool):
            raise ParameterError(f"motion_blur always_draw must be true or false, got {self.always_draw!r}")
        if isinstance(self.samples, bool) or not isinstance(self.samples, (int, np.integer)) \
                or not 4 <= self.samples <= 64:
            raise ParameterError(f"motion_blur samples must be an integer in [4, 64], got {self.samples!r}")
        check_range("motion_blur max_blur_px", self.max_blur_px, 1.0, 512.0)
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
        changed = super().prepare(scene, data)
        if self.active:
            data.track_motion = True
            world = np.asarray(scene.world)
            prev = self._world
            poses = [(id(m), m.version) for m in scene.meshes if m.deformed]
            # objects moved or a skinned mesh was posed (or objects were added/removed: SceneData
            # then reports no object motion, but the draw path handles that exactly too)
            self.objects_moved = (prev is None or prev.shape != world.shape or not np.array_equal(prev, world)
                                  or poses != self._poses)
            self._before = (self._world, self._poses)
            self._world, self._poses = world.copy(), poses
        else:
            self._world = self._poses = None
        return changed

    def frame_failed(self) -> None:
        """The frame did not run: the next one compares with the last frame that did."""
        if self._before is not None:
            self._world, self._poses = self._before

    def active_reads(self):
        return {self.source: HDR_FORMAT, self.depth: "depth32float"}

    def active_writes(self):
        return (Target.of("motion.velocity"), Target.of("motion.depth"), Target.of(self.output))

    def blur_scale(self) -> float:
        """Shutter time × frame rate: the fraction of a frame's motion the exposure sees."""
        o, phys = self.options, physical_camera(self.camera)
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
        out[48:52] = (size[0], size[1], self.blur_scale(), self.options.max_blur_px)
        out.view(np.uint32)[52] = self.options.samples
        skins = getattr(data, "skins", None)
        out.view(np.uint32)[53] = skins.count if skins is not None else 0  # skinned vertices (previous positions)
        return out

    def record(self, ctx, encoder) -> None:
        ubuf = self.uniform(ctx, "motion", self.pack(ctx.data, ctx.size))
        if not (self.objects_moved or self.options.always_draw) and ctx.targets[self.depth].samples == 1:
            cam_bgl = self.layout(ctx, "motion-camera", stage_entries(["uniform", "depth"], [0, 6]))
            pipe = self.fullscreen(ctx, "motion-camera", self.shader, [cam_bgl], "fs_camera", [VELOCITY_FORMAT])
            self.draw_fullscreen(ctx, encoder, "motion velocity (camera)", pipe,
                                 [self.bind_group(ctx, cam_bgl, {0: ubuf, 6: ctx.view(self.depth)})],
                                 [ctx.view("motion.velocity")])
        else:
            self._draw_velocity(ctx, encoder, ubuf)

        blur_bgl = self.layout(ctx, "motion-blur", stage_entries(["uniform", "hdr", "float", "sampler"], [0, 3, 4, 5]))
        pipe = self.fullscreen(ctx, "motion-blur", self.shader, [blur_bgl], "fs_blur", [HDR_FORMAT])
        bg = self.bind_group(ctx, blur_bgl, {0: ubuf, 3: ctx.view(self.source), 4: ctx.view("motion.velocity"),
                                             5: self.linear_sampler(ctx)})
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

    def _draw_velocity(self, ctx, encoder, ubuf) -> None:
        """Every object again, with this and the previous frame's transforms, then the background."""
        gpu, data = ctx.gpu, ctx.data
        vel_bgl = self.layout(ctx, "motion-velocity", stage_entries(["uniform", "storage", "storage", "storage", "storage"],
                                                                   bindings=[0, 1, 2, 6, 7]))
        layout = pipeline_layout(gpu, "motion-velocity", [vel_bgl, texture_set_layout(gpu)])
        # by pipeline_variant: double-sided objects draw both faces, masked ones test alpha
        mesh_pipes = PipelineVariants(lambda v: render_pipeline(
            gpu, "motion-velocity-masked" if v & 4 else "motion-velocity", self.shader, layout,
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=[(VELOCITY_FORMAT, None)], vs="vs_velocity",
            fs="fs_velocity_masked" if v & 4 else "fs_velocity", cull=variant_cull(v),
            depth={"format": "depth32float", "depth_write_enabled": True, "depth_compare": "greater"}))
        bg_pipe = render_pipeline(
            gpu, "motion-background", self.shader, pipeline_layout(gpu, "motion-background", [vel_bgl]),
            targets=[(VELOCITY_FORMAT, None)], cull="none",
            vs="vs_background", fs="fs_background",
            depth={"format": "depth32float", "depth_write_enabled": False, "depth_compare": "equal"})
        rp = ctx.begin_render_pass(
            encoder, label="motion velocity",
            color_attachments=[{"view": ctx.view("motion.velocity"), "load_op": "clear", "store_op": "store",
                                "clear_value": (0, 0, 0, 0)}],
            depth_stencil_attachment={"view": ctx.view("motion.depth"), "depth_load_op": "clear",
                                      "depth_store_op": "store", "depth_clear_value": 0.0})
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
