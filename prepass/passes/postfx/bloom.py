"""Bloom (frame pass ``"bloom"``): the light a real lens scatters around bright highlights.

1. prefilter: the exposed HDR image at half resolution, thresholded with a soft knee
   (lib/postfx.wgsl ``bloom_threshold``: only what exceeds ``threshold`` — exposed units, before the
   tone curve — blooms; ``knee`` softens the cut);
2. a chain of ``levels`` images, each half the size of the one before (odd sizes round up, so
   every texel covers a 2×2 block of the level before, or its last row or column: the levels stay
   registered with the image at every size);
3. every level blurred by a separable 9-tap Gaussian (σ = ``sigma`` texels of that level) whose
   taps are merged pairwise through bilinear filtering: 5 fetches per direction (``gaussian_taps``);
4. the levels summed from the coarsest up (bilinear upsampling) and added to the image:
   out = image + strength · (Σ levels)/levels.

With ``strength`` None the camera model's ``bloom`` is used; the pass is on when that is > 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...checks import is_integer
from ...errors import ParameterError
from ...frame.resources import Target
from .base import HDR_FORMAT, PostFXPass, check_enabled, check_range, physical_camera, stage_entries

MAX_LEVELS = 8
RADIUS = 4  # 9 taps


def discrete_gaussian(sigma: float, radius: int = RADIUS) -> np.ndarray:
    """The normalised discrete Gaussian kernel w_i ∝ exp(−i²/2σ²), i = −radius..radius (float64)."""
    i = np.arange(-radius, radius + 1, dtype=np.float64)
    w = np.exp(-i * i / (2.0 * sigma * sigma))
    return w / w.sum()


def gaussian_taps(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """(weights, offsets) of the 9-tap kernel as 5 bilinear fetches: the centre (offset 0) and,
    on each side, taps (1, 2) and (3, 4) merged: weight w₁+w₂ at offset (w₁·1 + w₂·2)/(w₁+w₂)."""
    w = discrete_gaussian(sigma)[RADIUS:]  # w0..w4
    weights = np.array([w[0], w[1] + w[2], w[3] + w[4]])
    offsets = np.array([0.0, (w[1] * 1 + w[2] * 2) / (w[1] + w[2]), (w[3] * 3 + w[4] * 4) / (w[3] + w[4])])
    return weights, offsets


@dataclass
class BloomOptions:
    enabled: bool | None = None  # None: on when the strength (or the camera model's bloom) is > 0
    strength: float | None = None  # [0, 4]; None: the camera model's bloom (else 0.04)
    threshold: float = 1.0  # exposed value where bloom starts (before the tone curve), [0, 1000]
    knee: float = 0.5  # soft knee half-width, [0, 100]
    sigma: float = 1.5  # Gaussian σ in texels of each level, [0.5, 2.5] (the 9 taps cover ±4)
    levels: int = 5  # half-resolution levels, [1, 8]

    def validate(self):
        check_enabled(self.enabled, "bloom")
        check_range("bloom strength", self.strength, 0.0, 4.0, allow_none=True)
        check_range("bloom threshold", self.threshold, 0.0, 1000.0)
        check_range("bloom knee", self.knee, 0.0, 100.0)
        check_range("bloom sigma", self.sigma, 0.5, 2.5)
        if not is_integer(self.levels) \
                or not 1 <= self.levels <= MAX_LEVELS:
            raise ParameterError(f"bloom levels must be an integer in [1, {MAX_LEVELS}], got {self.levels!r}")


def blur_pipelines(gpu, fmt: str):
    """(bind group layout, horizontal pipeline, vertical pipeline) of the merged-tap blur for ``fmt``."""
    from ..common import bind_group_layout, pipeline_layout, render_pipeline

    bgl = bind_group_layout(gpu, "bloom", stage_entries(["hdr", "sampler", "uniform", "hdr"]))
    layout = pipeline_layout(gpu, "bloom", [bgl])
    h, v = (render_pipeline(gpu, f"bloom-blur-{d}-{fmt}", BloomPass.shader, layout, targets=[(fmt, None)],
                            cull="none", fs=f"fs_blur_{d}") for d in "hv")
    return bgl, h, v


class BloomPass(PostFXPass):
    name = "bloom"
    shader = "postfx/bloom.wgsl"
    Options = BloomOptions
    output = "bloom.hdr"

    def strength(self) -> float:
        if self.effective.strength is not None:
            return self.effective.strength
        phys = physical_camera(self.camera)
        return phys.look.bloom if phys is not None else 0.04

    @property
    def active(self) -> bool:
        if self.effective.enabled is not None:
            return self.effective.enabled
        return self.strength() > 0.0 and (self.effective.strength is not None or physical_camera(self.camera) is not None)

    def active_writes(self):
        L = self.effective.levels
        out = []
        for k in range(1, L + 1):
            s = 0.5 ** k
            # ⌈half⌉ of the level before (ceil(n / 2ᵏ) = ⌈⌈n / 2ᵏ⁻¹⌉ / 2⌉): the shader's coarse_uv
            out += [Target.of(f"bloom.{t}{k}", s, ceil=True) for t in ("down", "tmp", "blur")]
            if k < L:
                out.append(Target.of(f"bloom.up{k}", s, ceil=True))
        return tuple(out) + (Target.of(self.output),)

    def pack(self) -> np.ndarray:
        o = self.effective
        w, off = gaussian_taps(o.sigma)
        p = np.zeros(12, np.float32)
        p[0:3], p[3] = w, self.strength() / o.levels
        p[4:7] = off
        p[8:10] = (o.threshold, o.knee)
        return p

    def record(self, ctx, encoder) -> None:
        L = self.effective.levels
        ubuf = self.uniform(ctx, "bloom", self.pack())
        sampler = self.linear_sampler(ctx)
        bgl, blur_h, blur_v = blur_pipelines(ctx.gpu, HDR_FORMAT)
        v = ctx.view

        def step(label, fs, src, dst, add=None, pipe=None):
            pipe = pipe or self.fullscreen(ctx, f"bloom-{fs}", self.shader, [bgl], fs, [HDR_FORMAT])
            bg = self.bind_group(ctx, bgl, [v(src), sampler, ubuf, v(add or src)])
            self.draw_fullscreen(ctx, encoder, label, pipe, [bg], [v(dst)])

        step("bloom prefilter", "fs_prefilter", self.source, "bloom.down1")
        for k in range(2, L + 1):
            step(f"bloom down {k}", "fs_downsample", f"bloom.down{k - 1}", f"bloom.down{k}")
        for k in range(1, L + 1):
            step(f"bloom blur h {k}", "fs_blur_h", f"bloom.down{k}", f"bloom.tmp{k}", pipe=blur_h)
            step(f"bloom blur v {k}", "fs_blur_v", f"bloom.tmp{k}", f"bloom.blur{k}", pipe=blur_v)
        coarser = f"bloom.blur{L}"
        for k in range(L - 1, 0, -1):
            step(f"bloom up {k}", "fs_upsample", f"bloom.blur{k}", f"bloom.up{k}", add=coarser)
            coarser = f"bloom.up{k}"
        step("bloom composite", "fs_composite", self.source, self.output, add=coarser)


def blur_image(gpu, image: np.ndarray, sigma: float, axis: int, fmt: str = "rgba32float") -> np.ndarray:
    """Run the merged-tap blur along ``axis`` (1 = x, 0 = y) on ``image`` (H, W, 4) float32 once
    (the pass's own pipeline and shader, outside a frame); returns the blurred (H, W, 4). The
    default rgba32float image needs the device feature float32-filterable; "rgba16float" works on
    every device."""
    import wgpu

    from ...gpu.readback import encode_copy

    if fmt not in ("rgba32float", "rgba16float"):
        raise ParameterError(f"blur_image fmt must be 'rgba32float' or 'rgba16float', got {fmt!r}")
    if fmt == "rgba32float" and "float32-filterable" not in gpu.features:
        raise ParameterError("blur_image of an rgba32float image needs the device feature float32-filterable, "
                             "which this device lacks: pass fmt='rgba16float'")

    img = np.ascontiguousarray(image, np.float32 if fmt == "rgba32float" else np.float16)
    h, w = img.shape[:2]
    dev = gpu.device
    usage = wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST | wgpu.TextureUsage.RENDER_ATTACHMENT \
        | wgpu.TextureUsage.COPY_SRC
    src = dev.create_texture(size=(w, h, 1), format=fmt, usage=usage)
    dst = dev.create_texture(size=(w, h, 1), format=fmt, usage=usage)
    dev.queue.write_texture({"texture": src}, img.tobytes(), {"bytes_per_row": w * img.itemsize * 4,
                                                               "rows_per_image": h}, (w, h, 1))
    bgl, blur_h, blur_v = blur_pipelines(gpu, fmt)
    wts, off = gaussian_taps(sigma)
    p = np.zeros(12, np.float32)
    p[0:3], p[4:7] = wts, off
    ubuf = dev.create_buffer_with_data(data=p, usage=wgpu.BufferUsage.UNIFORM)
    sampler = gpu.caches.sampler(mag_filter="linear", min_filter="linear", mipmap_filter="nearest",
                                 address_mode_u="clamp-to-edge", address_mode_v="clamp-to-edge")
    sv = src.create_view()
    bg = dev.create_bind_group(layout=bgl, entries=[
        {"binding": 0, "resource": sv}, {"binding": 1, "resource": sampler},
        {"binding": 2, "resource": {"buffer": ubuf, "offset": 0, "size": ubuf.size}}, {"binding": 3, "resource": sv}])
    enc = dev.create_command_encoder()
    rp = enc.begin_render_pass(color_attachments=[{"view": dst.create_view(), "load_op": "clear",
                                                   "store_op": "store", "clear_value": (0, 0, 0, 0)}])
    rp.set_pipeline(blur_h if axis == 1 else blur_v)
    rp.set_bind_group(0, bg)
    rp.draw(3, 1, 0, 0)
    rp.end()
    copy = encode_copy(dev, enc, dst, fmt, (w, h))
    dev.queue.submit([enc.finish()])
    out = copy.to_numpy().astype(np.float32)
    for t in (src, dst):
        t.destroy()
    ubuf.destroy()
    return out
