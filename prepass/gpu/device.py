"""Adapter choice and the shared device.

Preference order (``--adapter`` / ``PREPASS_ADAPTER``):
    auto — a hardware adapter (discrete, then integrated GPU) if one exists,
           otherwise the CPU adapter (Mesa's lavapipe on Linux);
    gpu  — hardware only; an error if there is none;
    cpu  — the CPU adapter only.
OpenGL/OpenGLES adapters are never chosen: wgpu's GL backend cannot translate the passes' WGSL
(``textureLoad`` from a depth texture has no GLSL form), so a machine with only Mesa's GL
llvmpipe gets the lavapipe message, and ``scripts/setup.sh`` installs lavapipe there.

The device is created once per preference and cached (``get_gpu``).
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
from dataclasses import dataclass, field

from ..errors import NoAdapterError, ParameterError

ADAPTER_CHOICES = ("auto", "gpu", "cpu")
_HW_TYPES = ("DiscreteGPU", "IntegratedGPU")
_GL_BACKENDS = ("OpenGL", "OpenGLES")

LAVAPIPE_FIX = (
    "No WebGPU adapter found. prepass needs a GPU driver with Vulkan/Metal/D3D12, or Mesa's "
    "CPU rasterizer lavapipe. On Debian/Ubuntu install it with:\n"
    "    sudo apt-get install -y mesa-vulkan-drivers\n"
    "then run `prepass info` to check."
)


def _quiet_mesa_env() -> None:
    # Mesa's WSI prints "XDG_RUNTIME_DIR is invalid" on headless machines; give it a private dir.
    if not os.environ.get("XDG_RUNTIME_DIR") or not os.path.isdir(os.environ["XDG_RUNTIME_DIR"]):
        d = os.path.join(tempfile.gettempdir(), f"prepass-runtime-{os.getuid() if hasattr(os, 'getuid') else 0}")
        try:
            os.makedirs(d, mode=0o700, exist_ok=True)
        except OSError:  # a file of that name, a read-only temp folder: only a warning is at stake
            return
        os.environ["XDG_RUNTIME_DIR"] = d


def resolve_preference(preference: str | None) -> str:
    """``preference`` (None: $PREPASS_ADAPTER, else "auto") checked: one of ADAPTER_CHOICES."""
    if preference is not None and not isinstance(preference, str):  # (an int had failed on .strip())
        raise ParameterError(f"adapter must be one of {', '.join(ADAPTER_CHOICES)} (a string; None for "
                             f"$PREPASS_ADAPTER or auto), got {preference!r}")
    given = preference if preference is not None else os.environ.get("PREPASS_ADAPTER") or "auto"
    pref = given.strip().lower()
    if pref not in ADAPTER_CHOICES:  # ("" too: it had meant auto without a word)
        raise ParameterError(f"adapter must be one of {', '.join(ADAPTER_CHOICES)} (from --adapter or PREPASS_ADAPTER), "
                             f"got {given!r}")
    return pref


def _hidden_drivers() -> str:
    """A note when the Vulkan loader is told where to look (its ICD variables): the drivers installed
    may be hidden by them, and then installing lavapipe again would not help (found in a journey)."""
    set_ = [f"{k}={os.environ[k]}" for k in ("VK_ICD_FILENAMES", "VK_DRIVER_FILES", "VK_ADD_DRIVER_FILES")
            if os.environ.get(k)]
    if not set_:
        return ""
    return (f"\nNote: {' and '.join(set_)} tells the Vulkan loader which drivers to load; the ones installed "
            "(lavapipe's lvp_icd.*.json among them) may be hidden by it: unset it, or point it at them.")


def _rank(adapter) -> tuple:
    info = adapter.info
    hw = info.get("adapter_type") in _HW_TYPES
    discrete = info.get("adapter_type") == "DiscreteGPU"
    return (0 if hw else 1, 0 if discrete else 1)


def _describe(adapter) -> str:
    info = adapter.info
    return f"{info.get('device') or 'unnamed'} ({info.get('adapter_type', '?')}, {info.get('backend_type', '?')})"


def choose_adapter(preference: str | None = None):
    """Return the wgpu adapter that ``preference`` selects, or raise NoAdapterError."""
    _quiet_mesa_env()
    import wgpu

    pref = resolve_preference(preference)
    try:
        adapters = list(wgpu.gpu.enumerate_adapters_sync())
    except Exception as exc:  # the native library may fail to load on exotic systems
        raise NoAdapterError(f"{LAVAPIPE_FIX}\n(wgpu could not enumerate adapters: {exc}){_hidden_drivers()}") from None
    if not adapters:
        raise NoAdapterError(LAVAPIPE_FIX + _hidden_drivers())
    gl = [a for a in adapters if a.info.get("backend_type") in _GL_BACKENDS]
    adapters = [a for a in adapters if a not in gl]
    if not adapters:
        raise NoAdapterError(LAVAPIPE_FIX.replace("No WebGPU adapter found.", "No WebGPU adapter that prepass can "
                                                  "use: only OpenGL ones.", 1)
                             + f"\n(the OpenGL adapters, which prepass cannot use — wgpu's GL backend cannot "
                               f"translate its shaders: {', '.join(_describe(a) for a in gl)}){_hidden_drivers()}")
    where = "--adapter/PREPASS_ADAPTER"
    if pref == "gpu":
        hardware = [a for a in adapters if a.info.get("adapter_type") in _HW_TYPES]
        if not hardware:
            refused = [a for a in gl if a.info.get("adapter_type") in _HW_TYPES]
            raise NoAdapterError(f"{where} gpu: no hardware adapter found (there are: "
                                 f"{', '.join(_describe(a) for a in adapters)}"
                                 + (f"; and OpenGL ones, which prepass cannot use: {', '.join(map(_describe, refused))}"
                                    if refused else "") + "); use auto or cpu" + _hidden_drivers())
        adapters = hardware
    elif pref == "cpu":
        cpu = [a for a in adapters if a.info.get("adapter_type") == "CPU"]
        if not cpu:
            raise NoAdapterError(f"{where} cpu: no CPU adapter found (there are: "
                                 f"{', '.join(_describe(a) for a in adapters)}); Mesa's CPU rasterizer lavapipe "
                                 f"is one: sudo apt-get install -y mesa-vulkan-drivers{_hidden_drivers()}")
        adapters = cpu
    return sorted(adapters, key=_rank)[0]


_WANTED_FEATURES = ("timestamp-query", "float32-filterable", "indirect-first-instance", "subgroup")


@dataclass
class GPU:
    """The adapter, the device and everything cached against them."""

    adapter: object
    device: object
    preference: str
    features: frozenset = field(default_factory=frozenset)
    #: held for a whole frame by Renderer.render (and by its option changes): the renderers of one
    #: device share its caches, texture pool and per-scene GPU data, so threads take turns on it
    lock: object = field(default_factory=threading.RLock, repr=False, compare=False)

    @property
    def info(self) -> dict:
        return dict(self.adapter.info)

    @property
    def is_cpu(self) -> bool:
        return self.adapter.info.get("adapter_type") == "CPU"

    def describe(self) -> str:
        i = self.adapter.info
        return f"{i.get('device')} ({i.get('backend_type')}, {i.get('adapter_type')}, {i.get('description')})"

    @property
    def subgroup_size(self) -> int | None:
        """The subgroup size compute shaders get on this device where the tiled light pass's
        subgroup form can rely on it, else None. None without the "subgroup" feature, and None
        where a probe dispatch with that pass's layout (workgroups of 32, subgroup_id ·
        subgroup_size + subgroup_invocation_id a permutation of 0..31, every aligned 8 of them in
        one subgroup, at least 8 per subgroup) finds the layout broken. wgpu-py 0.32 reports no
        subgroup limits, so this is measured once per device, on a trivial pipeline: a driver that
        picks the width per pipeline could differ for another (passes/light_accumulation.py uses it
        by default only on CPU adapters)."""
        if "subgroup" not in self.features:
            return None
        if not hasattr(self, "_subgroup_size"):
            self._subgroup_size = _probe_subgroup_layout(self.device)
        return self._subgroup_size

    @property
    def multi_draw(self) -> bool:
        """Whether render passes can draw consecutive indexed indirect records, each with its own
        first instance, in one call (wgpu-native's multi_draw_indexed_indirect; wgpu-py 0.32's
        docstring asks for a "multi-draw-indirect" feature that wgpu-native no longer lists): the
        "indirect-first-instance" feature, and a probe once per device — a multi-draw of two
        records into a 2×1 target, the second from instance 1, each of which must draw its pixel.
        The mesh and shadow-map draws draw each run alone where it is False."""
        if not hasattr(self, "_multi_draw"):
            self._multi_draw = "indirect-first-instance" in self.features and _probe_multi_draw(self.device)
        return self._multi_draw

    @property
    def caches(self):
        if not hasattr(self, "_caches"):
            from .caches import GPUCaches

            self._caches = GPUCaches(self.device)
        return self._caches

    @property
    def pool(self):
        if not hasattr(self, "_pool"):
            from .pool import TexturePool

            self._pool = TexturePool(self.device)
        return self._pool


_SUBGROUP_PROBE = """
struct Probe {
    smallest: atomic<u32>,  // the smallest subgroup_size seen
    broken: atomic<u32>,    // 1 where the layout the tiled light pass assumes does not hold
    seen: array<atomic<u32>, 64>,  // per workgroup: a bit per index it produced
};
@group(0) @binding(0) var<storage, read_write> probe: Probe;

@compute @workgroup_size(32, 1, 1)
fn main(@builtin(workgroup_id) wg: vec3u, @builtin(subgroup_id) sg: u32, @builtin(subgroup_size) size: u32,
        @builtin(subgroup_invocation_id) lane: u32) {
    atomicMin(&probe.smallest, size);
    let index = sg * size + lane;
    // the 8 lanes of a tile: lane − lane % 8 … + 7, holding indices index − index % 8 … + 7
    let x1 = subgroupShuffleXor(index, 1u);  // in uniform control flow: every lane is active here
    let x2 = subgroupShuffleXor(index, 2u);
    let x4 = subgroupShuffleXor(index, 4u);
    let ok = (index < 32u) & (lane % 8u == index % 8u) & (x1 == (index ^ 1u)) & (x2 == (index ^ 2u))
        & (x4 == (index ^ 4u));
    if (!ok) {
        atomicOr(&probe.broken, 1u);
    }
    atomicOr(&probe.seen[wg.x], 1u << min(index, 31u));
}
"""


def _probe_subgroup_layout(device) -> int | None:
    """The smallest subgroup size of a probe dispatch with the tiled light pass's layout, or None
    where that layout does not hold (see GPU.subgroup_size)."""
    import numpy as np
    import wgpu

    from .readback import read_buffer

    init = np.zeros(2 + 64, np.uint32)
    init[0] = 0xFFFFFFFF
    buf = device.create_buffer_with_data(data=init, usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
    pipe = device.create_compute_pipeline(layout="auto", compute={
        "module": device.create_shader_module(code=_SUBGROUP_PROBE), "entry_point": "main"})
    group = device.create_bind_group(layout=pipe.get_bind_group_layout(0),
                                     entries=[{"binding": 0, "resource": {"buffer": buf}}])
    enc = device.create_command_encoder()
    cp = enc.begin_compute_pass()
    cp.set_pipeline(pipe)
    cp.set_bind_group(0, group)
    cp.dispatch_workgroups(64, 1, 1)
    cp.end()
    device.queue.submit([enc.finish()])
    out = read_buffer(device, buf, np.uint32)
    buf.destroy()
    smallest, broken, seen = int(out[0]), int(out[1]), out[2:]
    if broken or smallest < 8 or not (seen == 0xFFFFFFFF).all():
        return None
    return smallest


_MULTI_DRAW_PROBE = """
@vertex fn vs(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> @builtin(position) vec4f {
    // a triangle over pixel ii of a 2×1 target
    let x = -1.0 + f32(ii) + select(0.0, 1.0, vi == 1u);
    return vec4f(x, select(-1.0, 3.0, vi == 2u), 0.5, 1.0);
}
@fragment fn fs() -> @location(0) vec4f { return vec4f(1.0); }
"""


def _probe_multi_draw(device) -> bool:
    """True where a multi-draw of two indexed indirect records draws both (see GPU.multi_draw)."""
    import numpy as np
    import wgpu

    try:
        from wgpu.backends.wgpu_native.extras import multi_draw_indexed_indirect

        module = device.create_shader_module(code=_MULTI_DRAW_PROBE)
        pipe = device.create_render_pipeline(
            layout="auto", vertex={"module": module, "entry_point": "vs"},
            fragment={"module": module, "entry_point": "fs", "targets": [{"format": "rgba8unorm"}]},
            primitive={"topology": "triangle-list"})
        index = device.create_buffer_with_data(data=np.arange(3, dtype=np.uint32), usage=wgpu.BufferUsage.INDEX)
        # two records (index count, instances, first index, base vertex, first instance) after a blank one
        args = device.create_buffer_with_data(data=np.array([[0, 0, 0, 0, 0], [3, 1, 0, 0, 0], [3, 1, 0, 0, 1]],
                                                            np.uint32), usage=wgpu.BufferUsage.INDIRECT)
        target = device.create_texture(size=(2, 1, 1), format="rgba8unorm",
                                       usage=wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC)
        enc = device.create_command_encoder()
        rp = enc.begin_render_pass(color_attachments=[{"view": target.create_view(), "load_op": "clear",
                                                       "store_op": "store", "clear_value": (0, 0, 0, 0)}])
        rp.set_pipeline(pipe)
        rp.set_index_buffer(index, "uint32")
        multi_draw_indexed_indirect(rp, args, offset=20, count=2)
        rp.end()
        device.queue.submit([enc.finish()])  # (a validation error raises here or draws nothing)
        out = np.frombuffer(device.queue.read_texture({"texture": target}, {"bytes_per_row": 256}, (2, 1, 1)),
                            np.uint8)
        return bool(out[0] == 255 and out[4] == 255)
    except Exception:  # an older wgpu-py, a backend without it, a validation error: one call a record
        return False


_GPUS: dict[str, GPU] = {}


def get_gpu(preference: str | None = None) -> GPU:
    """The cached GPU for ``preference`` (auto|gpu|cpu; default from PREPASS_ADAPTER or auto)."""
    pref = resolve_preference(preference)
    with _GPUS_LOCK:  # two threads asking at once get one device
        return _get_gpu(pref)


_GPUS_LOCK = threading.Lock()


def _get_gpu(pref: str) -> GPU:
    if pref not in _GPUS:
        adapter = choose_adapter(pref)
        feats = [f for f in _WANTED_FEATURES if f in adapter.features]
        try:
            device = adapter.request_device_sync(required_features=feats, label=f"prepass-{pref}")
        except Exception as exc:
            raise NoAdapterError(f"could not create a device on {adapter.info.get('device')}: {exc}") from None
        _GPUS[pref] = GPU(adapter, device, pref, frozenset(feats))
    return _GPUS[pref]


def adapter_report(gpu: GPU) -> str:
    """Human-readable adapter, backend, driver, limits and features (``prepass info``)."""
    import wgpu

    i = gpu.adapter.info
    lines = [
        f"prepass adapter ({gpu.preference})",
        f"  device:      {i.get('device')}",
        f"  vendor:      {i.get('vendor')} (id {i.get('vendor_id')})",
        f"  type:        {i.get('adapter_type')}",
        f"  backend:     {i.get('backend_type')}",
        f"  driver:      {i.get('description')}",
        f"  wgpu-py:     {wgpu.__version__}",
        f"  python:      {sys.version.split()[0]}",
        "  limits:",
    ]
    for k, v in sorted(gpu.device.limits.items()):
        lines.append(f"    {k}: {v}")
    lines.append("  features (adapter): " + ", ".join(sorted(gpu.adapter.features)))
    lines.append("  features (enabled): " + (", ".join(sorted(gpu.features)) or "none"))
    if "subgroup" in gpu.features:
        size = gpu.subgroup_size
        lines.append("  subgroups: " + (f"{size} invocations (probed; the tiled light pass can use them)" if size
                                        else "a layout the tiled light pass cannot use (probed): it culls separately"))
    lines.append("  multi-draw: " + ("yes (probed): runs of one pipeline are one indirect call" if gpu.multi_draw
                                     else "no: one draw call per run" + ("" if "indirect-first-instance" in gpu.features
                                                                         else " (no indirect-first-instance)")))
    others = []
    try:
        for a in wgpu.gpu.enumerate_adapters_sync():
            ai = a.info
            others.append(f"    {ai.get('device')} — {ai.get('adapter_type')}, {ai.get('backend_type')}")
    except Exception:
        pass
    if others:
        lines.append("  all adapters:")
        lines.extend(others)
    return "\n".join(lines)
