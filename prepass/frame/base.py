"""RenderPass: the unit a Frame is made of.

A pass has a ``name``, declares the textures it ``reads`` (name → expected
format) and ``writes`` (Targets), holds an ``Options`` dataclass whose fields
document their ranges, and records its GPU work in ``execute(ctx, encoder)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..errors import ParameterError


@dataclass
class NoOptions:
    pass


class RenderPass:
    name: str = "pass"
    Options = NoOptions

    def __init__(self, **options):
        self.options = self.Options()
        if options:
            self.update(**options)

    # what this pass touches: overridden as class attributes or properties
    reads: dict = {}
    writes: tuple = ()

    def update(self, **options) -> None:
        fields = {f.name for f in dataclasses.fields(self.Options)}
        for k in options:
            if k not in fields:
                raise ParameterError(
                    f"pass {self.name!r} has no option {k!r}; options: {', '.join(sorted(fields)) or 'none'}"
                )
        new = dataclasses.replace(self.options, **options)
        validate = getattr(new, "validate", None)
        if validate:
            validate()
        self.options = new

    def uniform(self, ctx, key: str, data):
        """A uniform buffer of this pass (one per ``key``, kept across frames, reallocated when it
        is too small or the device changed), written with ``data`` now."""
        import numpy as np
        import wgpu

        data = np.ascontiguousarray(data)
        uniforms = self.__dict__.setdefault("_uniforms", {})
        buf = uniforms.get(key)
        if buf is None or buf.size < data.nbytes or getattr(buf, "_prepass_device", None) is not ctx.device:
            buf = ctx.device.create_buffer(label=f"{self.name}-{key}", size=max(16, (data.nbytes + 15) // 16 * 16),
                                           usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
            buf._prepass_device = ctx.device
            uniforms[key] = buf
        ctx.device.queue.write_buffer(buf, 0, data)
        return buf

    def execute(self, ctx, encoder) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name}>"
