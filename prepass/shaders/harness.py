"""A tiny compute harness: evaluate WGSL library functions on numpy arrays.

    evaluate('lib/normals.wgsl', 'vec4f(oct_encode(a.xyz), 0.0, 0.0)', a=normals)

Each named input is an (N, k≤4) float32 array (padded with zeros; all inputs
interleaved in one storage buffer, so any number of them binds) visible in the
expression as a ``vec4f`` of that name; the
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
    # the inputs interleaved in one buffer (element i of input k at i·n + k), so any number of them
    # takes two storage buffers (WebGPU's default limit is 8 per stage: found in review, 8 inputs
    # had failed inside wgpu); rows past one dispatch dimension (65535 workgroups) go in y
    n = len(names)
    lines = [f'#include "{inc}"' for inc in includes]
    lines.append("@group(0) @binding(0) var<storage, read> harness_in: array<vec4f>;")
    lines.append("@group(0) @binding(1) var<storage, read_write> harness_out: array<vec4f>;")
    lines.append(prelude or "")
    lines.append(f"@compute @workgroup_size({WORKGROUP})")
    lines.append("fn harness_main(@builtin(global_invocation_id) gid: vec3u, "
                 "@builtin(num_workgroups) groups: vec3u) {")
    lines.append(f"    let i = gid.x + gid.y * groups.x * {WORKGROUP}u;")
    lines.append("    if (i >= arrayLength(&harness_out)) { return; }")
    for k, name in enumerate(names):
        lines.append(f"    let {name} = harness_in[i * {n}u + {k}u];")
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
    packed = np.stack(arrays, axis=1).reshape(-1, 4) if count else np.zeros((1, 4), np.float32)
    limit = int(dev.limits.get("max-storage-buffer-binding-size", 1 << 27))
    if packed.nbytes > limit:
        raise ParameterError(f"evaluate's {len(names)} inputs of {count} rows are {packed.nbytes} bytes, more than "
                             f"this device binds at once ({limit}): evaluate fewer rows per call")
    inp = dev.create_buffer_with_data(data=packed, usage=wgpu.BufferUsage.STORAGE)
    out = dev.create_buffer(size=max(count, 1) * 16, usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
    entries = [{"binding": i, "resource": {"buffer": b, "offset": 0, "size": b.size}} for i, b in enumerate((inp, out))]
    bg = dev.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=entries)
    enc = dev.create_command_encoder()
    cp = enc.begin_compute_pass()
    cp.set_pipeline(pipeline)
    cp.set_bind_group(0, bg)
    groups = max((count + WORKGROUP - 1) // WORKGROUP, 1)
    x = min(groups, 65535)  # (the default max-compute-workgroups-per-dimension)
    cp.dispatch_workgroups(x, (groups + x - 1) // x)
    cp.end()
    dev.queue.submit([enc.finish()])
    result = read_buffer(dev, out, np.float32).reshape(-1, 4)[:count]
    for b in (inp, out):
        b.destroy()
    return result
