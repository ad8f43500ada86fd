"""A tiny compute harness: evaluate WGSL library functions on numpy arrays.

    evaluate('lib/normals.wgsl', 'vec4f(oct_encode(a.xyz), 0.0, 0.0)', a=normals)

Each named input is an (N, k≤4) float32 array bound as ``array<vec4f>`` (padded
with zeros) and visible in the expression as a ``vec4f`` of that name; the
expression must produce a ``vec4f`` per element. The result is (N, 4) float32.
Used by the tests to hold every ``lib/`` function to its numpy reference, and
available to users checking their own functions.
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import ParameterError
from .compose import shader_module

_NAME = re.compile(r"[a-z][a-z0-9_]*")
WORKGROUP = 64


def _source(includes, names, expr, prelude) -> str:
    lines = [f'#include "{inc}"' for inc in includes]
    for i, n in enumerate(names):
        lines.append(f"@group(0) @binding({i}) var<storage, read> in_{n}: array<vec4f>;")
    lines.append(f"@group(0) @binding({len(names)}) var<storage, read_write> harness_out: array<vec4f>;")
    lines.append(prelude or "")
    lines.append(f"@compute @workgroup_size({WORKGROUP})")
    lines.append("fn harness_main(@builtin(global_invocation_id) gid: vec3u) {")
    lines.append("    let i = gid.x;")
    lines.append("    if (i >= arrayLength(&harness_out)) { return; }")
    for n in names:
        lines.append(f"    let {n} = in_{n}[i];")
    lines.append(f"    harness_out[i] = {expr};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def evaluate(includes, expr: str, gpu=None, prelude: str = "", **inputs) -> np.ndarray:
    """Run ``expr`` for every row of the inputs on the GPU; return (N, 4) float32."""
    import wgpu

    from ..gpu.device import get_gpu
    from ..gpu.readback import read_buffer

    gpu = gpu or get_gpu()
    includes = [includes] if isinstance(includes, str) else list(includes)
    if not inputs:
        raise ParameterError("evaluate needs at least one input array")
    names = sorted(inputs)
    for n in names:
        if not _NAME.fullmatch(n):
            raise ParameterError(f"input name {n!r} must be a lower-case identifier")
    arrays = []
    count = None
    for n in names:
        a = np.asarray(inputs[n], np.float32)
        a = a.reshape(-1, 1) if a.ndim == 1 else a
        if a.ndim != 2 or a.shape[1] > 4:
            raise ParameterError(f"input {n!r} must be (N,) or (N, k≤4), got {a.shape}")
        if count is None:
            count = len(a)
        elif len(a) != count:
            raise ParameterError(f"input {n!r} has {len(a)} rows, expected {count}")
        padded = np.zeros((len(a), 4), np.float32)
        padded[:, : a.shape[1]] = a
        arrays.append(padded)
    src = _source(includes, names, expr, prelude)
    module = shader_module(gpu, f"<harness:{','.join(includes)}>", source=src)
    dev = gpu.device
    pipeline = dev.create_compute_pipeline(layout="auto", compute={"module": module, "entry_point": "harness_main"})
    bufs = [dev.create_buffer_with_data(data=a, usage=wgpu.BufferUsage.STORAGE) for a in arrays]
    out = dev.create_buffer(size=max(count, 1) * 16, usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
    entries = [{"binding": i, "resource": {"buffer": b, "offset": 0, "size": b.size}} for i, b in enumerate(bufs)]
    entries.append({"binding": len(bufs), "resource": {"buffer": out, "offset": 0, "size": out.size}})
    bg = dev.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=entries)
    enc = dev.create_command_encoder()
    cp = enc.begin_compute_pass()
    cp.set_pipeline(pipeline)
    cp.set_bind_group(0, bg)
    cp.dispatch_workgroups((count + WORKGROUP - 1) // WORKGROUP)
    cp.end()
    dev.queue.submit([enc.finish()])
    result = read_buffer(dev, out, np.float32).reshape(-1, 4)[:count]
    for b in bufs + [out]:
        b.destroy()
    return result
