"""Frame: an explicit, ordered list of passes (no graph compiler).

``Frame(passes)`` validates the list once — unique pass names, every read
written by an earlier pass, read formats matching the writer's — then each
``run`` allocates the transient targets from the texture pool, records each
pass into its own command encoder (so a wgpu error names the pass), appends
the requested readbacks and submits everything once.
"""

from __future__ import annotations

from dataclasses import dataclass, field


from ..errors import ParameterError, PrepassError
from ..gpu.errors import gpu_errors
from ..gpu.readback import encode_copy
from .resources import Target


class FrameValidationError(PrepassError):
    pass


@dataclass
class FrameContext:
    """Everything a pass needs while recording one frame."""

    gpu: object
    size: tuple[int, int]
    data: object  # renderer-specific per-frame GPU data (buffers, draws)
    textures: dict = field(default_factory=dict)
    views: dict = field(default_factory=dict)
    targets: dict = field(default_factory=dict)
    stats: dict = field(default_factory=lambda: {"draw_calls": 0, "passes": 0})
    timestamps: object = None  # gpu.timestamps.Timestamps when per-pass GPU timing is on
    current_pass: str = ""

    @property
    def device(self):
        return self.gpu.device

    def view(self, name: str):
        return self.views[name]

    def texture(self, name: str):
        return self.textures[name]

    def draw(self, n: int = 1) -> None:
        self.stats["draw_calls"] += n

    def begin_compute_pass(self, encoder, **desc):
        """``encoder.begin_compute_pass`` with this pass's timestamp writes when timing is on.

        The beginning timestamp of a frame pass whose first GPU pass is a compute pass is
        written by an empty compute pass of its own: on lavapipe (Mesa 22.3, wgpu-native 0.32)
        a compute pass carrying the beginning write silently loses its dispatches' effects."""
        if self.timestamps is not None:
            w = self.timestamps.writes_for(self.current_pass)
            if "beginning_of_pass_write_index" in w:
                encoder.begin_compute_pass(label=f"{self.current_pass} begin", timestamp_writes={
                    "query_set": w["query_set"], "beginning_of_pass_write_index": w["beginning_of_pass_write_index"]}
                ).end()
                w = {"query_set": w["query_set"], "end_of_pass_write_index": w["end_of_pass_write_index"]}
            desc["timestamp_writes"] = w
        return encoder.begin_compute_pass(**desc)

    def begin_render_pass(self, encoder, **desc):
        """``encoder.begin_render_pass`` plus, when timing is on, the timestamp writes that
        attribute this render pass to the frame pass being recorded."""
        if self.timestamps is not None:
            desc["timestamp_writes"] = self.timestamps.writes_for(self.current_pass)
        return encoder.begin_render_pass(**desc)


class Frame:
    def __init__(self, passes):
        self.passes = list(passes)
        self._validate()

    def _validate(self) -> None:
        names = [p.name for p in self.passes]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise FrameValidationError(f"duplicate pass names: {sorted(dup)}")
        written: dict[str, Target] = {}
        for p in self.passes:
            for tname, fmt in p.reads.items():
                if tname not in written:
                    raise FrameValidationError(f"pass {p.name!r} reads {tname!r} before any pass writes it")
                if fmt is not None and written[tname].format != fmt:
                    raise FrameValidationError(
                        f"pass {p.name!r} reads {tname!r} as {fmt} but it is written as {written[tname].format}"
                    )
            for t in p.writes:
                if t.name in written:
                    raise FrameValidationError(f"{t.name!r} is written twice (by an earlier pass and by {p.name!r})")
                written[t.name] = t
        self.targets = written

    def pass_named(self, name: str):
        for p in self.passes:
            if p.name == name:
                return p
        raise ParameterError(f"frame has no pass {name!r}; passes: {', '.join(p.name for p in self.passes)}")

    def update(self, pass_name: str, **options) -> None:
        """Set pass options, the same way from CLI, viewer and tests. Options may change what a
        pass writes (MSAA targets), so the frame is validated again."""
        p = self.pass_named(pass_name)
        before = p.options
        p.update(**options)
        try:
            self._validate()
        except BaseException:  # (any: a refused change is not applied)
            p.options = before
            self._validate()
            raise

    def run(self, gpu, size, data, readback: tuple = (), timestamps=None) -> tuple[FrameContext, dict]:
        import wgpu

        ctx = FrameContext(gpu=gpu, size=(int(size[0]), int(size[1])), data=data, targets=self.targets,
                           timestamps=timestamps)
        single = wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_SRC
        multi = wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.TEXTURE_BINDING  # no copies of MSAA
        try:
            for t in self.targets.values():
                usage = single if t.samples == 1 else multi
                if t.storage:
                    usage |= wgpu.TextureUsage.STORAGE_BINDING
                with gpu_errors(f"target {t.name!r} ({t.format}, {t.size(ctx.size)}, {t.samples} samples)"):
                    tex = gpu.pool.acquire(t.size(ctx.size), t.format, usage, t.samples, label=t.name)
                ctx.textures[t.name] = tex
                if not hasattr(tex, "_prepass_view"):  # one view per pooled texture: stable bind groups
                    tex._prepass_view = tex.create_view()
                ctx.views[t.name] = tex._prepass_view
        except BaseException:
            self._release(gpu, ctx)
            raise
        unknown = [r for r in readback if r not in self.targets]
        multisampled = [r for r in readback if r in self.targets and self.targets[r].samples > 1]
        if unknown or multisampled:
            self._release(gpu, ctx)
            if unknown:
                raise ParameterError(f"cannot read back {unknown}: the frame writes {sorted(self.targets)}")
            raise ParameterError(f"cannot read back multisampled {multisampled}")
        if timestamps is not None:
            timestamps.begin_frame([p.name for p in self.passes])
        try:
            # wgpu reports recording errors (a draw without a pipeline, a bad vertex buffer) only when
            # the encoder is finished, so each pass gets its own encoder, finished inside its own
            # gpu_errors scope: the error then names the pass. The frame is still one submit.
            buffers = []
            for p in self.passes:
                with gpu_errors(f"pass {p.name!r}", getattr(p, "shader", None)):
                    encoder = gpu.device.create_command_encoder(label=f"pass {p.name}")
                    ctx.current_pass = p.name
                    p.execute(ctx, encoder)
                    buffers.append(encoder.finish())
                ctx.stats["passes"] += 1
            with gpu_errors("frame readback"):
                encoder = gpu.device.create_command_encoder(label="frame readback")
                copies = {
                    name: encode_copy(gpu.device, encoder, ctx.textures[name], self.targets[name].format,
                                      self.targets[name].size(ctx.size), pool=gpu.pool)
                    for name in readback
                }
                if timestamps is not None:
                    timestamps.resolve(encoder)
                buffers.append(encoder.finish())
                gpu.device.queue.submit(buffers)
                arrays = {name: c.to_numpy() for name, c in copies.items()}
                if timestamps is not None:
                    ctx.stats["gpu_ms"] = timestamps.read()
        finally:
            self._release(gpu, ctx)
        return ctx, arrays

    @staticmethod
    def _release(gpu, ctx) -> None:
        """The frame's textures back to the pool (which then drops what recent frames did not use)."""
        for tex in ctx.textures.values():
            gpu.pool.release(tex)
        gpu.pool.end_frame()

