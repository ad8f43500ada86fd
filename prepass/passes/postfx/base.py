"""The PostFX chain's machinery: a chain of passes whose inputs follow which of them are active.

Every camera effect is a full-screen pass in the frame list (DESIGN §1) with an options
dataclass. An effect that is off — its ``enabled`` option False, or None and the camera does not
ask for it — declares no reads and no writes and records nothing: it costs nothing, allocates no
target and takes no timestamp. The next active pass reads the HDR target of the last active pass
before it (or the renderer's HDR target). Which effects the camera asks for is decided once per
frame in ``prepare`` (the renderer calls it before uploading the scene); when that changes, the
renderer re-validates its frame.

Every pass reads HDR through ``hdr_sanitize`` (lib/postfx.wgsl): the renderers' fp16 targets can
hold inf where additive light blending overflowed, and nothing non-finite leaves the first pass.
"""

from __future__ import annotations

import dataclasses
import weakref

import numpy as np

from ...checks import real_or_none
from ...errors import ParameterError
from ...frame.base import RenderPass
from ...gpu.buffers import bind_entries
from ..common import bind_group_layout, pipeline_layout, render_pipeline

HDR_FORMAT = "rgba16float"

#: the depth target that goes with each renderer's HDR target
DEPTH_OF = {"material.hdr": "geometry.depth", "deferred.hdr": "geometry.depth", "forward.hdr": "forward.depth"}


def physical_camera(camera):
    """``camera`` if it is a PhysicalCamera (whatever its ``physical`` flag), else None."""
    from ...scene.camera import PhysicalCamera

    return camera if isinstance(camera, PhysicalCamera) else None


def check_range(name: str, value, lo, hi, allow_none: bool = False):
    if value is None and allow_none:
        return
    x = real_or_none(value)  # a 0-d array as a number; None for strings and bools
    if x is None:
        raise ParameterError(f"{name} must be a number, got {value!r}")
    if not (np.isfinite(x) and lo <= x <= hi):
        raise ParameterError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")


def check_enabled(value, name: str, who: str = "the camera decides") -> None:
    """``enabled`` of pass ``name`` is True, False or None (``who``: what decides at None)."""
    if value is not None and not isinstance(value, bool):
        raise ParameterError(f"{name} enabled must be true, false or None ({who}), got {value!r}")


#: the passes whose options a scene may override for its frames (``scene.postfx_options``, a
#: scene file's ``[passes.NAME]`` tables), over the renderer's own (``Renderer.update``)
SCENE_PASSES = ("exposure", "dof", "motion_blur", "bloom", "tonemap")


def check_postfx_options(overrides) -> dict:
    """``scene.postfx_options``: a dict {pass name: {option: value}} of the passes SCENE_PASSES."""
    if overrides is None:
        return {}
    if not isinstance(overrides, dict):
        raise ParameterError(f"scene.postfx_options must be a dict of {{pass name: {{option: value}}}} (passes "
                             f"{', '.join(SCENE_PASSES)}), got {type(overrides).__name__}")
    unknown = sorted((str(k) for k in overrides if k not in SCENE_PASSES))
    if unknown:
        raise ParameterError(f"scene.postfx_options names unknown pass(es) {', '.join(map(repr, unknown))}; the "
                             f"PostFX passes a scene sets options of are {', '.join(SCENE_PASSES)}")
    for k, v in overrides.items():
        if v is not None and not isinstance(v, dict):
            raise ParameterError(f"scene.postfx_options[{k!r}] must be a dict of options, got {type(v).__name__}")
    return overrides


def _frozen(value):
    """A comparable copy of an override value in Python types only (lists → tuples, numpy scalars →
    numbers, arrays → a tagged tuple of their bytes), so comparing two never goes through numpy
    (found in review: a numpy scalar against an array's tuple raised a bare ValueError)."""
    if isinstance(value, (list, tuple)):
        return ("seq", tuple(_frozen(v) for v in value))
    if isinstance(value, np.ndarray):
        return ("ndarray", value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, np.generic):
        return ("np", type(value).__name__, value.item())
    return ("py", type(value).__name__, value)


class PostFXChain:
    """The passes after a renderer's HDR target ``source``; ``depth`` names its depth target."""

    def __init__(self, source: str, depth: str | None, passes: list):
        self.source = source
        self.depth = depth
        # held weakly: each pass holds its chain (p.chain) and the renderer's frame holds the passes;
        # a chain holding them too was a reference cycle that kept a dropped renderer's passes and
        # GPU targets alive until Python's cycle collector ran
        self._passes = [weakref.ref(p) for p in passes]
        self.camera = None
        self.scene = None
        for p in passes:
            p.chain = self

    @property
    def passes(self) -> list:
        """The chain's passes, in order (those still alive)."""
        return [p for p in (r() for r in self._passes) if p is not None]

    def input_of(self, p) -> str:
        """The HDR target ``p`` reads: the output of the last active pass before it."""
        src = self.source
        for q in self.passes:
            if q is p:
                return src
            if q.output and q.active:
                src = q.output
        raise ValueError(f"{p!r} is not in this chain")

    @property
    def opaque(self) -> str:
        """The target with the renderer's opaque image: its own HDR target, after the chain's passes
        that light the scene (``lights_scene``: SSGI's indirect light) where they run."""
        first = next((p for p in self.passes if not p.lights_scene), None)
        return self.input_of(first) if first is not None else self.exposed

    @property
    def radiance(self) -> str:
        """The target with everything the scene draws — the opaque image with its indirect light,
        blended objects, particles — before the camera's effects: what the exposure pass reads."""
        first = next((p for p in self.passes if p.name == "exposure"), self.passes[-1])
        return self.input_of(first)

    @property
    def exposed(self) -> str:
        """The target the tone curve reads: the exposed HDR image after the optical effects."""
        return self.input_of(self.passes[-1])

    def signature(self) -> tuple:
        """What the frame's validation depends on: which passes run and, for a pass a scene sets options
        of, its targets (a scene's options may change them — bloom's levels — without changing which
        passes run; Renderer.update validates the frame itself)."""
        return tuple((p.active, tuple(p.writes) if p.scene_overrides else None) for p in self.passes)

    def prepare(self, scene, data) -> bool:
        """Take this frame's camera and the scene's pass options (``scene.postfx_options``); True
        when that changes which passes run (every pass of the chain calls this; the first call of a
        frame sees the change)."""
        overrides = check_postfx_options(getattr(scene, "postfx_options", None))
        # every pass's merged options checked before any pass takes its own: a refused frame leaves
        # them the last frame's (found in review: a bad override stayed on its pass and every later
        # Renderer.update raised it); copies, so the user's dicts stay theirs
        taken = {p: dict(overrides.get(p.name) or {}) for p in self.passes if p.name in SCENE_PASSES}
        for p, over in taken.items():
            p.merged(over)  # a bad override fails here, naming the pass and option
        for p, over in taken.items():
            p.scene_overrides = over
        self.scene, self.camera = scene, scene.camera
        sig = self.signature()
        changed = sig != self._sig
        self._sig = sig
        return changed

    _sig = None


class FullscreenDraws:
    """Full-screen-triangle draws for a RenderPass: cached bind groups (dropped when one of the pass's
    uniform buffers is reallocated), layouts, pipelines, and one draw per target set (the PostFX
    passes and the SSAO pass)."""

    def uniform(self, ctx, key: str, data: np.ndarray):
        """RenderPass.uniform; a new buffer drops this pass's cached bind groups."""
        before = self.__dict__.get("_uniforms", {}).get(key)
        buf = super().uniform(ctx, key, data)
        if buf is not before:
            self._cached_bind_groups().clear()
        return buf

    def _cached_bind_groups(self) -> dict:
        return self.__dict__.setdefault("_bind_groups", {})

    def bind_group(self, ctx, layout, resources):
        """Cached bind group: ``resources`` is a list (binding i = resources[i]) or a dict
        {binding: resource}; a resource is a texture view, a sampler or a buffer."""
        items = sorted(resources.items()) if isinstance(resources, dict) else list(enumerate(resources))
        key = (id(layout),) + tuple((k, id(r)) for k, r in items)
        cache = self._cached_bind_groups()
        bg = cache.get(key)
        if bg is None:
            if len(cache) > 128:
                cache.clear()
            bg = ctx.device.create_bind_group(layout=layout, entries=bind_entries(dict(items)))
            cache[key] = (bg, items)  # the key holds ids: keep the objects alive with it
            return bg
        return bg[0]

    def layout(self, ctx, name: str, entries: list):
        return bind_group_layout(ctx.gpu, name, entries)

    def fullscreen(self, ctx, name: str, shader: str, layouts: list, fs: str, targets, defines=None):
        """A cached full-screen-triangle pipeline (vs_main of ``shader``) writing ``targets``;
        ``defines`` select a shader variant (part of the cache key)."""
        return render_pipeline(ctx.gpu, name, shader, pipeline_layout(ctx.gpu, name, layouts),
                               targets=[(f, None) for f in targets], cull="none", vs="vs_main", fs=fs,
                               defines=defines)

    def draw_fullscreen(self, ctx, encoder, label: str, pipeline, bind_groups: list, views: list):
        rp = ctx.begin_render_pass(encoder, label=label, color_attachments=[
            {"view": v, "load_op": "clear", "store_op": "store", "clear_value": (0, 0, 0, 0)} for v in views])
        rp.set_pipeline(pipeline)
        for i, bg in enumerate(bind_groups):
            rp.set_bind_group(i, bg)
        rp.draw(3, 1, 0, 0)
        ctx.draw()
        rp.end()



class PostFXPass(FullscreenDraws, RenderPass):
    """A pass of the chain. Subclasses set ``name``, ``Options`` (with ``enabled``), ``output``
    (the HDR target they write, or "" for the end of the chain) and implement ``camera_enables``,
    ``active_reads``, ``active_writes`` and ``record``."""

    output: str = ""
    chain: PostFXChain | None = None
    lights_scene = False  # True: its output is part of the renderer's opaque image (the "hdr" output)
    #: passes that read a pixel's nearest sample under the renderer's MSAA (motion blur, depth of
    #: field): the pass whose ``msaa`` option is the renderer's sample count, and the multisampled
    #: depth target that goes with it (the renderer sets both where its ``depth`` is single-sampled)
    msaa_pass = None
    msaa_depth: str | None = None

    @property
    def msaa_samples(self) -> int:
        """The renderer's MSAA sample count as ``msaa_pass`` says (1 without one)."""
        m = getattr(self.msaa_pass.options, "msaa", 1) if self.msaa_pass is not None and self.msaa_depth else 1
        return int(m)

    @property
    def sample_depth(self) -> str:
        """The depth a pixel's nearest sample is read from: the multisampled one under MSAA."""
        return self.msaa_depth if self.msaa_samples > 1 else self.depth

    # -- options ------------------------------------------------------------------
    #: this frame's overrides from the scene (``scene.postfx_options[name]``, set by the chain)
    scene_overrides: dict = {}
    _effective = None  # (options, frozen overrides, effective options) of the last computation

    @property
    def effective(self):
        """The options this frame runs with: the renderer's (``options``, ``Renderer.update``)
        with the scene's overrides (checked when the frame was prepared). Where the renderer's
        options changed since and no longer go with the last scene's, the renderer's alone (the
        next frame of that scene is refused, naming its option; the renderer's change is not)."""
        if not self.scene_overrides:
            return self.options
        try:
            return self.merged(self.scene_overrides)
        except ParameterError:
            return self.options

    def merged(self, over: dict):
        """The renderer's options with the overrides ``over``, validated (a ParameterError names
        the pass and the option); the last result is kept while neither changes."""
        if not over:
            return self.options
        key = tuple(sorted((str(k), _frozen(v)) for k, v in over.items()))
        c = self._effective
        if c is not None and c[0] is self.options and c[1] == key:
            return c[2]
        names = [f.name for f in dataclasses.fields(self.options)]
        unknown = sorted(str(k) for k in over if k not in names)
        if unknown:
            raise ParameterError(f"scene.postfx_options[{self.name!r}]: no option {unknown[0]!r}; the options are "
                                 f"{', '.join(names)}")
        try:
            opts = dataclasses.replace(self.options, **over)
            opts.validate()
        except ParameterError as e:
            raise ParameterError(f"scene.postfx_options[{self.name!r}]: {e}") from None
        self._effective = (self.options, key, opts)
        return opts

    # -- activity -----------------------------------------------------------------
    def camera_enables(self, camera) -> bool:
        return False

    @property
    def active(self) -> bool:
        enabled = getattr(self.effective, "enabled", True)
        if enabled is not None:
            return bool(enabled)
        return self.camera_enables(self.chain.camera if self.chain else None)

    @property
    def camera(self):
        return self.chain.camera if self.chain else None

    @property
    def source(self) -> str:
        return self.chain.input_of(self)

    @property
    def depth(self) -> str | None:
        return self.chain.depth

    @property
    def reads(self):
        return self.active_reads() if self.active else {}

    @property
    def writes(self):
        return self.active_writes() if self.active else ()

    def active_reads(self) -> dict:
        return {self.source: HDR_FORMAT}

    def active_writes(self) -> tuple:
        return ()

    def prepare(self, scene, data) -> bool:
        return self.chain.prepare(scene, data) if self.chain else False

    def execute(self, ctx, encoder) -> None:
        if not self.active:
            return
        self.record(ctx, encoder)

    def record(self, ctx, encoder) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- GPU helpers (and FullscreenDraws') ---------------------------------------------
    def begin_compute_pass(self, ctx, encoder, label: str):
        return ctx.begin_compute_pass(encoder, label=label)

    def linear_sampler(self, ctx):
        return ctx.gpu.caches.sampler(mag_filter="linear", min_filter="linear", mipmap_filter="nearest",
                                      address_mode_u="clamp-to-edge", address_mode_v="clamp-to-edge")


def stage_entries(kinds, bindings=None) -> list:
    """Bind-group layout entries: "hdr" (filterable float texture), "float" (unfilterable),
    "float_ms" (multisampled), "depth", "depth_ms", "uniform", "sampler", "storage", "storage_rw" (compute only); binding i = kinds[i]
    unless ``bindings`` numbers them."""
    import wgpu

    vis = wgpu.ShaderStage.FRAGMENT | wgpu.ShaderStage.COMPUTE | wgpu.ShaderStage.VERTEX
    out = []
    for i, k in zip(bindings if bindings is not None else range(len(kinds)), kinds):
        if k in ("hdr", "float", "float_ms", "depth", "depth_ms"):
            sample = {"hdr": "float", "float": "unfilterable-float", "float_ms": "unfilterable-float", "depth": "depth",
                      "depth_ms": "depth"}[k]
            out.append({"binding": i, "visibility": vis,
                        "texture": {"sample_type": sample, "view_dimension": "2d", "multisampled": k.endswith("_ms")}})
        elif k == "uniform":
            out.append({"binding": i, "visibility": vis, "buffer": {"type": "uniform"}})
        elif k == "storage":
            out.append({"binding": i, "visibility": vis, "buffer": {"type": "read-only-storage"}})
        elif k == "storage_rw":
            out.append({"binding": i, "visibility": wgpu.ShaderStage.COMPUTE, "buffer": {"type": "storage"}})
        elif k == "sampler":
            out.append({"binding": i, "visibility": vis, "sampler": {"type": "filtering"}})
        else:  # pragma: no cover - programming error
            raise ValueError(k)
    return out

