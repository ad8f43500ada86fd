"""Particles (frame pass ``"particles"``): the scene's point-sprite systems (scene/particles.py)
over the renderer's HDR image, before the PostFX chain (DESIGN §1: "[Particles, transparents]").

The pass leads the chain (after the transparent objects): on when the scene has particles (option
``enabled`` None), it writes ``particles.hdr`` — the HDR image blitted (and sanitised: no NaN or
inf goes further, as in every PostFX pass), then every system drawn over it, blended
(additive: one + one; alpha: premultiplied "over") — and the chain's later passes read that; off,
it costs nothing and the chain reads the renderer's image. Every frame the systems are validated
and uploaded in one storage buffer (numpy, no per-particle Python); systems are drawn back to front
by their centroid's distance, and the particles of an ``alpha`` system back to front by their own.
Particles are tested against the renderer's depth in the fragment shader (a multisampled depth
sample by sample, the shares averaged: an edge shows the particle through the samples it leaves
uncovered) and write none: the effects after them (depth of field, motion blur) treat a particle
pixel as what is behind it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..scene.particles import Particles, validate_systems
from ..frame.resources import Target
from ..gpu.buffers import DynamicBuffer
from .common import ADDITIVE, bind_group_layout, pipeline_layout, render_pipeline
from .postfx.base import HDR_FORMAT, PostFXPass, check_enabled, stage_entries

#: premultiplied "over": rgb = src + dst·(1 − src.a); the image's alpha is kept
OVER = {
    "color": {"operation": "add", "src_factor": "one", "dst_factor": "one-minus-src-alpha"},
    "alpha": {"operation": "add", "src_factor": "zero", "dst_factor": "one"},
}
KEEP_ALPHA_ADD = {"color": ADDITIVE["color"], "alpha": OVER["alpha"]}


def begin_over(pass_, ctx, encoder, target=None, samples=1, resolve=None, depth=None, source_ms=None):
    """The render pass of a pass that draws over the chain's image (particles, transparent objects):
    its target (the pass's output, or ``target`` with ``samples`` per pixel, resolved into
    ``resolve``) cleared, then the source image blitted into it, sanitised (passes/particles.wgsl
    fs_blit: into every sample; ``source_ms``, a multisampled image of the source, sample by
    sample: fs_blit_ms); ``depth``: a depth target bound read-only (the draws test against it).
    Returns the open render pass."""
    gpu = ctx.gpu
    ms = source_ms is not None
    name = "particles-blit-ms" if ms else "particles-blit"
    bgl = bind_group_layout(gpu, name, stage_entries(["float_ms" if ms else "float"], [6 if ms else 5]))
    depth_state = {"format": "depth32float", "depth_write_enabled": False, "depth_compare": "always"} \
        if depth is not None else None
    blit = render_pipeline(gpu, name, "passes/particles.wgsl", pipeline_layout(gpu, name, [bgl]),
                           targets=[(HDR_FORMAT, None)], cull="none", vs="vs_blit", fs="fs_blit_ms" if ms else "fs_blit",
                           samples=samples, depth=depth_state)
    color = {"view": ctx.view(target or pass_.output), "load_op": "clear", "store_op": "store",
             "clear_value": (0, 0, 0, 0)}
    if resolve is not None:
        color.update(resolve_target=ctx.view(resolve), store_op="discard")
    desc = {"label": pass_.name, "color_attachments": [color]}
    if depth is not None:
        desc["depth_stencil_attachment"] = {"view": ctx.view(depth), "depth_read_only": True}
    rp = ctx.begin_render_pass(encoder, **desc)
    rp.set_pipeline(blit)
    rp.set_bind_group(0, pass_.bind_group(ctx, bgl, {6: ctx.view(source_ms)} if ms else {5: ctx.view(pass_.source)}))
    rp.draw(3, 1, 0, 0)
    return rp


def _sampler(gpu, tex):
    """The sprite's sampler: the texture's own filters (clamped at the square's edges)."""
    if tex is None:
        return gpu.caches.sampler(mag_filter="nearest", min_filter="nearest")
    return gpu.caches.sampler(mag_filter=tex.mag_filter, min_filter=tex.min_filter,
                              mipmap_filter=tex.mipmap_filter if tex.mipmaps else "nearest")


def back_to_front_order(positions, eye) -> np.ndarray:
    """The order that draws ``positions`` (N, 3) farthest from ``eye`` first, equal distances in
    index order: a stable sort on descending squared distance — its float64 value rounded to
    float32 (a relative 6·10⁻⁸, 3 µm at 100 m; past 1.8·10¹⁹ m every distance is the same ∞) — as
    two stable 16-bit argsorts of the bits (numpy's radix sort; the bits of a non-negative float32
    sort as its value, inverted for descending). 10⁶ particles: ~45 ms, where a stable argsort of
    the float64 distances took 125 ms and their norms 32."""
    q = np.asarray(positions, np.float64) - np.asarray(eye, np.float64)
    with np.errstate(over="ignore"):
        d2 = np.einsum("ij,ij->i", q, q).astype(np.float32)
    key = ~d2.view(np.uint32)
    low = np.argsort((key & 0xFFFF).astype(np.uint16), kind="stable")
    return low[np.argsort((key[low] >> 16).astype(np.uint16), kind="stable")]


@dataclass
class ParticleOptions:
    enabled: bool | None = None  # None: on when the scene has particles

    def validate(self):
        check_enabled(self.enabled, "particles", "on when the scene has particles")


class ParticlePass(PostFXPass):
    name = "particles"
    shader = "passes/particles.wgsl"
    Options = ParticleOptions
    output = "particles.hdr"

    def __init__(self, **options):
        super().__init__(**options)
        self._systems: list = []
        self._buffers = None  # (particles, systems, owners): storage buffers rewritten every frame

    @property
    def active(self) -> bool:
        if self.options.enabled is not None:
            return bool(self.options.enabled)
        return bool(self._systems)

    def prepare(self, scene, data) -> bool:
        systems = getattr(scene, "particles", ())
        if not isinstance(systems, (list, tuple)):
            raise ParameterError(f"scene.particles must be a list of Particles systems (scene.add_particles adds "
                                 f"them), got {type(systems).__name__}")
        for i, p in enumerate(systems):  # before anything reads the arrays: they may have been replaced
            if not isinstance(p, Particles):
                raise ParameterError(f"scene.particles[{i}] must be a Particles system (made by scene.add_particles), "
                                     f"got {type(p).__name__}")
        validate_systems(systems)  # every system's validate, in one numpy pass per field
        self._systems = [p for p in systems if p.count]
        return super().prepare(scene, data)

    def active_reads(self) -> dict:
        return {self.source: HDR_FORMAT, self.depth: None}

    def active_writes(self) -> tuple:
        return (Target.of(self.output),)

    def _order(self, view: np.ndarray) -> tuple[list, np.ndarray, list]:
        """(systems back to front, the rows of every particle in draw order, (first, count) per system)."""
        if not self._systems:
            return [], np.zeros((0, 8), np.float32), []
        eye = -view[:3, :3].T @ view[:3, 3]  # the camera position (view = [R | t]: eye = −Rᵀt)
        back_to_front = [0]
        if len(self._systems) > 1:  # each system's centroid (column sums: (N, 3).mean(0) is ~20× slower)
            centroid = []
            for p in self._systems:
                q = np.asarray(p.positions)
                c = np.array([q[:, k].sum(dtype=np.float64) for k in range(3)]) / max(len(q), 1)
                centroid.append(np.linalg.norm(c - eye))
            back_to_front = np.argsort(centroid, kind="stable")[::-1]
        systems = [self._systems[i] for i in back_to_front]
        rows, spans, first = [], [], 0
        for p in systems:  # per system, not per particle
            order = None
            if p.blend == "alpha":
                order = back_to_front_order(p.positions, eye)
            rows.append(p.packed(order))
            spans.append((first, p.count))
            first += p.count
        return systems, np.concatenate(rows), spans

    def record(self, ctx, encoder) -> None:
        import wgpu

        gpu, data = ctx.gpu, ctx.data
        systems, rows, spans = self._order(data.view_matrix)
        ctx.stats["particles"] = len(rows)
        data.check_binding(len(rows), rows.itemsize * 8, "particles", "draw fewer particles per frame")
        if self._buffers is None or self._buffers[0].device is not gpu.device:
            self._buffers = tuple(DynamicBuffer(gpu.device, wgpu.BufferUsage.STORAGE, f"particles-{k}")
                                  for k in ("rows", "systems", "owners"))
        params = np.zeros((max(len(systems), 1), 8), np.float32)  # lib: System (attenuation, sizes)
        for i, p in enumerate(systems):
            params[i, 0:3] = p.attenuation
            params[i, 4:8] = (p.size_min, p.size_max, p.fade_threshold, p.soft_distance)
        owners = np.repeat(np.arange(len(systems), dtype=np.uint32), [c for _, c in spans]) if spans \
            else np.zeros(0, np.uint32)
        for b, a in zip(self._buffers, (rows, params, owners)):
            b.write(a if len(a) else np.zeros((1,) + a.shape[1:], a.dtype))  # (a binding is never empty)
        bufs = [b.buffer for b in self._buffers]
        ms = ctx.targets[self.depth].samples > 1
        depth_binding = 4 if ms else 3
        v = wgpu.ShaderStage.VERTEX | wgpu.ShaderStage.FRAGMENT
        bgl = bind_group_layout(gpu, f"particles{'-ms' if ms else ''}", [
            {"binding": 0, "visibility": v, "buffer": {"type": "uniform"}},
            {"binding": 1, "visibility": v, "buffer": {"type": "read-only-storage"}},
            {"binding": 2, "visibility": v, "buffer": {"type": "read-only-storage"}},
            {"binding": 7, "visibility": v, "buffer": {"type": "read-only-storage"}},
            *stage_entries(["depth_ms" if ms else "depth"], [depth_binding])])
        sprite_bgl = bind_group_layout(gpu, "particle-sprite", stage_entries(["hdr", "sampler"]))
        layout = pipeline_layout(gpu, f"particles{'-ms' if ms else ''}", [bgl, sprite_bgl])
        fs = "fs_main_ms" if ms else "fs_main"
        pipes = {mode: render_pipeline(gpu, f"particles-{mode}", self.shader, layout, targets=[(HDR_FORMAT, blend)],
                                       cull="none", vs="vs_main", fs=fs)
                 for mode, blend in (("additive", KEEP_ALPHA_ADD), ("alpha", OVER))}
        rp = begin_over(self, ctx, encoder)
        bg = ctx.device.create_bind_group(layout=bgl, entries=[
            {"binding": 0, "resource": {"buffer": data.view_buffer, "offset": 0, "size": data.view_buffer.size}},
            *({"binding": k, "resource": {"buffer": b, "offset": 0, "size": b.size}} for k, b in zip((1, 2, 7), bufs)),
            {"binding": depth_binding, "resource": ctx.view(self.depth)}])
        rp.set_bind_group(0, bg)
        # one draw per run of consecutive systems (back to front) with one blend mode and sprite: the
        # instances of a draw blend in their order, so the image is that of a draw per system
        draws, current = 0, None
        for _, run in itertools.groupby(zip(systems, spans), key=lambda e: (e[0].blend, id(e[0].texture))):
            run = list(run)  # consecutive systems, so their particles are one span of the buffer
            p, (first, _) = run[0]
            if pipes[p.blend] is not current:
                current = pipes[p.blend]
                rp.set_pipeline(current)
            rp.set_bind_group(1, data.sprite_bind_group(sprite_bgl, p.texture, _sampler(gpu, p.texture)))
            rp.draw(6, sum(count for _, (_, count) in run), 0, first)
            draws += 1
        ctx.draw(1 + draws)
        rp.end()
