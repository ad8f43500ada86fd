"""GPU infrastructure: readback row alignment, caches and the texture pool, Frame validation and
options, wgpu errors named with their pass, adapter choice, and pipelines that do not depend on
the number of lights."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from prepass.errors import GPUError, NoAdapterError, ParameterError
from prepass.frame import Frame, FrameValidationError, RenderPass, Target
from prepass.gpu import NamedCache, choose_adapter, encode_copy, resolve_preference
from prepass.gpu.readback import FORMAT_INFO, padded_bytes_per_row, strip_rows

WIDTHS = (1, 3, 33, 65, 257)
ROWS = 5


def _misses(gpu) -> dict:
    return {k: v["misses"] for k, v in gpu.caches.stats().items()}


def _entries(gpu) -> dict:
    return {k: v["entries"] for k, v in gpu.caches.stats().items()}


# =============================================================================
# readback: WebGPU's 256-byte row alignment
# =============================================================================
def test_padded_bytes_per_row():
    assert padded_bytes_per_row(1, 4) == 256
    assert padded_bytes_per_row(64, 4) == 256
    assert padded_bytes_per_row(65, 4) == 512
    assert padded_bytes_per_row(257, 8) == 2304
    assert padded_bytes_per_row(32, 8) == 256


def test_strip_rows_drops_padding():
    rows = np.arange(3 * 256, dtype=np.uint32).astype(np.uint8).reshape(3, 256)
    out = strip_rows(rows.ravel(), width=3, height=3, bytes_per_texel=4, bytes_per_row=256)
    assert out.shape == (3, 12)
    np.testing.assert_array_equal(out, rows[:, :12])


def _known(fmt: str, w: int, h: int, seed: int) -> np.ndarray:
    """Distinct, finite content of the right dtype; special floats included for the float formats."""
    rng = np.random.default_rng(seed)
    _, dtype, ch = FORMAT_INFO[fmt]
    shape = (h, w, ch) if ch > 1 else (h, w)
    if dtype == np.uint8:
        return rng.integers(0, 256, shape, dtype=np.uint8)
    a = rng.uniform(-1000.0, 1000.0, shape).astype(dtype)
    flat = a.reshape(-1)
    specials = np.array([0.0, -0.0, np.inf, -np.inf, 1.0, 65504.0], dtype)[: flat.size]
    flat[: specials.size] = specials
    return a


def _bits(a: np.ndarray) -> np.ndarray:
    return a.view({1: np.uint8, 2: np.uint16, 4: np.uint32}[a.dtype.itemsize])


def _read(gpu, tex, fmt, size) -> np.ndarray:
    dev = gpu.device
    enc = dev.create_command_encoder()
    rb = encode_copy(dev, enc, tex, fmt, size)
    dev.queue.submit([enc.finish()])
    return rb.to_numpy()


@pytest.mark.parametrize("width", WIDTHS)
@pytest.mark.parametrize("fmt", ["rgba8unorm", "rgba16float", "r32float"])
def test_readback_of_written_texture_is_exact(gpu, fmt, width):
    import wgpu

    dev = gpu.device
    bpt = FORMAT_INFO[fmt][0]
    data = _known(fmt, width, ROWS, seed=width)
    tex = dev.create_texture(size=(width, ROWS, 1), format=fmt,
                             usage=wgpu.TextureUsage.COPY_DST | wgpu.TextureUsage.COPY_SRC)
    # write_texture has no row alignment rule: rows are tightly packed here
    dev.queue.write_texture({"texture": tex, "mip_level": 0, "origin": (0, 0, 0)}, np.ascontiguousarray(data),
                            {"offset": 0, "bytes_per_row": width * bpt, "rows_per_image": ROWS}, (width, ROWS, 1))
    out = _read(gpu, tex, fmt, (width, ROWS))
    tex.destroy()
    assert out.dtype == data.dtype and out.shape == data.shape
    np.testing.assert_array_equal(_bits(out), _bits(data))


def test_readback_in_row_bands_where_the_image_passes_the_buffer_limit(gpu):
    """An image larger than the device's max-buffer-size is read back in row bands (a 16384²
    rgba16float frame is 2 GiB, one byte past wgpu's limit: .npy/.exr at the documented maximum
    size failed, found in review): here a device that allows 3 rows a buffer, 37 × 29 texels."""
    import wgpu

    from prepass.gpu.readback import Readback

    dev = gpu.device
    fmt, width, rows = "rgba16float", 37, 29
    data = _known(fmt, width, rows, seed=5)
    tex = dev.create_texture(size=(width, rows, 1), format=fmt,
                             usage=wgpu.TextureUsage.COPY_DST | wgpu.TextureUsage.COPY_SRC)
    dev.queue.write_texture({"texture": tex, "mip_level": 0, "origin": (0, 0, 0)}, np.ascontiguousarray(data),
                            {"offset": 0, "bytes_per_row": width * 8, "rows_per_image": rows}, (width, rows, 1))

    class Limited:  # the device, with a small buffer limit
        limits = {**dev.limits, "max-buffer-size": 3 * padded_bytes_per_row(width, 8) + 100}

        def __getattr__(self, name):
            return getattr(dev, name)

    enc = dev.create_command_encoder()
    rb = Readback(Limited(), tex, fmt, (width, rows)).encode(enc)
    dev.queue.submit([enc.finish()])
    assert len(rb.bands) == 10 and rb.bands[-1] == (27, 2)
    out = rb.to_numpy()
    tex.destroy()
    np.testing.assert_array_equal(_bits(out), _bits(data))


_DEPTH_PIPELINES: dict = {}
_DEPTH_PATTERN = """
@vertex fn vs_main(@builtin(vertex_index) i: u32) -> @builtin(position) vec4f {
    let p = vec2f(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4f(p * 2.0 - 1.0, 0.5, 1.0);
}
@fragment fn fs_main(@builtin(position) pos: vec4f) -> @builtin(frag_depth) f32 {
    // a different, exactly representable depth per pixel
    return (floor(pos.x) + floor(pos.y) * 1024.0 + 1.0) / 1048576.0;
}
"""


@pytest.mark.parametrize("width", WIDTHS)
def test_readback_of_rendered_depth_is_exact(gpu, width):
    """depth32float cannot be written by the queue: render a per-pixel pattern into it instead."""
    import wgpu

    dev = gpu.device
    if dev not in _DEPTH_PIPELINES:  # kept out of gpu.caches so cache counts stay the renderer's
        module = dev.create_shader_module(code=_DEPTH_PATTERN)
        _DEPTH_PIPELINES[dev] = dev.create_render_pipeline(
            layout="auto",
            vertex={"module": module, "entry_point": "vs_main", "buffers": []},
            primitive={"topology": "triangle-list", "cull_mode": "none"},
            depth_stencil={"format": "depth32float", "depth_write_enabled": True, "depth_compare": "always"},
            multisample={"count": 1, "mask": 0xFFFFFFFF, "alpha_to_coverage_enabled": False},
            fragment={"module": module, "entry_point": "fs_main", "targets": []},
        )
    pipe = _DEPTH_PIPELINES[dev]
    tex = dev.create_texture(size=(width, ROWS, 1), format="depth32float",
                             usage=wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC)
    enc = dev.create_command_encoder()
    rp = enc.begin_render_pass(color_attachments=[], depth_stencil_attachment={
        "view": tex.create_view(), "depth_load_op": "clear", "depth_store_op": "store", "depth_clear_value": 0.0})
    rp.set_pipeline(pipe)
    rp.draw(3, 1, 0, 0)
    rp.end()
    rb = encode_copy(dev, enc, tex, "depth32float", (width, ROWS))
    dev.queue.submit([enc.finish()])
    out = rb.to_numpy()
    tex.destroy()
    y, x = np.mgrid[0:ROWS, 0:width]
    expected = ((x + y * 1024 + 1) / 1048576.0).astype(np.float32)
    assert out.dtype == np.float32 and out.shape == (ROWS, width)
    np.testing.assert_array_equal(out, expected)


CLEAR = {  # format → (clear value, expected texel)
    "rgba8unorm": ((51 / 255, 0.0, 1.0, 204 / 255), np.array([51, 0, 255, 204], np.uint8)),
    "rgba16float": ((0.25, -2.0, 1024.0, 0.5), np.array([0.25, -2.0, 1024.0, 0.5], np.float16)),
    "r32float": ((3.140625, 0.0, 0.0, 0.0), np.float32(3.140625)),
    "depth32float": (0.375, np.float32(0.375)),
}


class _ClearPass(RenderPass):
    name = "clear"

    def __init__(self, fmt):
        super().__init__()
        self.fmt = fmt
        self.writes = (Target("clear.target", fmt),)

    def execute(self, ctx, encoder):
        value = CLEAR[self.fmt][0]
        view = ctx.view("clear.target")
        if self.fmt.startswith("depth"):
            rp = encoder.begin_render_pass(color_attachments=[], depth_stencil_attachment={
                "view": view, "depth_load_op": "clear", "depth_store_op": "store", "depth_clear_value": value})
        else:
            rp = encoder.begin_render_pass(color_attachments=[{
                "view": view, "load_op": "clear", "store_op": "store", "clear_value": value}])
        rp.end()


@pytest.mark.parametrize("width", WIDTHS)
@pytest.mark.parametrize("fmt", sorted(CLEAR))
def test_frame_readback_of_cleared_target(gpu, fmt, width):
    """Through Frame.run: a pooled target of odd width, cleared, read back exactly."""
    frame = Frame([_ClearPass(fmt)])
    _, arrays = frame.run(gpu, (width, ROWS), None, readback=("clear.target",))
    out = arrays["clear.target"]
    expected = CLEAR[fmt][1]
    shape = (ROWS, width) + ((4,) if np.ndim(expected) else ())
    assert out.shape == shape and out.dtype == np.asarray(expected).dtype
    np.testing.assert_array_equal(out, np.broadcast_to(expected, shape))


def test_readback_rejects_unknown_format(gpu):
    with pytest.raises(ValueError, match="bgra8unorm-srgb"):
        encode_copy(gpu.device, None, None, "bgra8unorm-srgb", (4, 4))


def test_frame_readback_of_unknown_target_is_parameter_error(gpu):
    frame = Frame([_ClearPass("r32float")])
    with pytest.raises(ParameterError, match="nope"):
        frame.run(gpu, (4, 4), None, readback=("nope",))


# =============================================================================
# caches and the texture pool
# =============================================================================
def test_named_cache_counts_hits_and_misses():
    cache = NamedCache("things")
    made = []

    def make(v):
        def create():
            made.append(v)
            return object()
        return create

    a = cache.get(("a", 1), make("a"))
    assert cache.get(("a", 1), make("a again")) is a
    b = cache.get(("b", 1), make("b"))
    assert b is not a
    assert cache.get(("a", 1), make("a third")) is a
    assert made == ["a", "b"]
    assert (cache.hits, cache.misses, len(cache)) == (2, 2, 2)
    assert cache.stats() == {"entries": 2, "hits": 2, "misses": 2}
    assert ("a", 1) in cache and ("c", 1) not in cache
    cache.clear()
    assert len(cache) == 0
    cache.get(("a", 1), make("a after clear"))
    assert cache.misses == 3


def test_named_cache_failed_create_is_not_stored():
    cache = NamedCache("x")

    def bad():
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        cache.get("k", bad)
    assert "k" not in cache
    assert cache.get("k", lambda: 5) == 5


def _small_scene(n_points: int = 3, n_spots: int = 2, n_directional: int = 1):
    from prepass.geometry import box, plane
    from prepass.scene import Camera, Material, Scene

    scene = Scene(ambient=(0.02, 0.02, 0.03), background=(0.1, 0.2, 0.4), ev100=0.0)
    scene.camera = Camera(position=(0.0, 3.0, 6.0), target=(0.0, 0.5, 0.0))
    scene.add(plane((12.0, 12.0)), Material(albedo=(0.5, 0.5, 0.5)))
    b = box((1.0, 1.0, 1.0))
    scene.add(b, Material(albedo=(0.8, 0.2, 0.2), power=64), position=(-1.0, 0.5, 0.0))
    scene.add(b, Material(albedo=(0.2, 0.8, 0.2)), position=(1.0, 0.5, 0.0))
    if n_directional:
        scene.lights.add_directional(direction=np.tile([-0.3, -1.0, -0.4], (n_directional, 1)), intensity=2.0)
    if n_points:
        rng = np.random.default_rng(n_points)
        pos = np.stack([rng.uniform(-4, 4, n_points), rng.uniform(0.2, 2, n_points), rng.uniform(-4, 4, n_points)], 1)
        scene.lights.add_points(position=pos, color=rng.uniform(0.2, 1, (n_points, 3)), intensity=10.0, range=3.0)
    if n_spots:
        sx = np.linspace(-2, 2, n_spots)
        scene.lights.add_spots(position=np.stack([sx, np.full(n_spots, 4.0), np.zeros(n_spots)], 1),
                               direction=(0.0, -1.0, 0.0), intensity=200.0, range=8.0)
    return scene


ALL_OUTPUTS = ("color", "hdr", "normals", "depth", "lightbuffer")


def test_second_render_creates_no_gpu_objects(gpu):
    from prepass.renderers import create_renderer

    r = create_renderer("lightprepass", gpu=gpu)
    scene = _small_scene()
    first = r.render(scene, (64, 48), ALL_OUTPUTS)
    misses, entries = _misses(gpu), _entries(gpu)
    pool = gpu.pool.stats()
    hits = gpu.caches.pipelines.hits

    second = r.render(scene, (64, 48), ALL_OUTPUTS)
    assert _misses(gpu) == misses, "the second frame created shader modules, layouts or pipelines"
    assert _entries(gpu) == entries
    assert gpu.caches.pipelines.hits > hits, "the second frame did not go through the pipeline cache"
    after = gpu.pool.stats()
    assert after["created"] == pool["created"], "the texture pool allocated new targets"
    assert after["reused"] >= pool["reused"] + len(r.frame.targets)
    # every target back (less what the pool dropped as idle: other tests' sizes)
    assert after["free"] == pool["free"] - (after["destroyed"] - pool["destroyed"]), "pooled targets were not returned"
    for name in ALL_OUTPUTS:  # same scene, same pixels
        np.testing.assert_array_equal(second[name], first[name])
    assert first.stats["draw_calls"] == second.stats["draw_calls"] > 0


def test_pool_reuses_by_descriptor(gpu):
    import wgpu

    from prepass.gpu import TexturePool

    pool = TexturePool(gpu.device)
    usage = wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.TEXTURE_BINDING
    a = pool.acquire((16, 8), "rgba16float", usage)
    b = pool.acquire((16, 8), "rgba16float", usage)
    assert a is not b
    pool.release(a)
    assert pool.acquire((16, 8), "rgba16float", usage) is a
    c = pool.acquire((16, 9), "rgba16float", usage)  # other size: new
    d = pool.acquire((16, 8), "r32float", usage)  # other format: new
    assert pool.stats() == {"created": 4, "reused": 1, "destroyed": 0, "free": 0}
    for t in (a, b, c, d):
        pool.release(t)
    assert pool.stats()["free"] == 4
    pool.clear()
    assert pool.stats()["free"] == 0


def test_pool_reuses_readback_buffers(gpu):
    """Readback buffers are pooled by (bytes, usage) like targets: a frame's copy takes one, reading
    gives it back unmapped, the next read of the same size takes the same buffer and reads the new
    pixels (not the old ones)."""
    import wgpu

    from prepass.gpu import TexturePool
    from prepass.gpu.readback import encode_copy

    pool = TexturePool(gpu.device)
    usage = wgpu.TextureUsage.COPY_DST | wgpu.TextureUsage.COPY_SRC
    tex = gpu.device.create_texture(size=(40, 3, 1), format="rgba8unorm", usage=usage)
    seen = []
    for value in (7, 200):
        img = np.full((3, 40, 4), value, np.uint8)
        gpu.device.queue.write_texture({"texture": tex}, img.tobytes(), {"bytes_per_row": 160, "rows_per_image": 3},
                                       (40, 3, 1))
        enc = gpu.device.create_command_encoder()
        copy = encode_copy(gpu.device, enc, tex, "rgba8unorm", (40, 3), pool=pool)
        seen.append(copy.buffers[0])
        gpu.device.queue.submit([enc.finish()])
        np.testing.assert_array_equal(copy.to_numpy(), img)
        assert seen[-1].map_state == "unmapped"
        pool.end_frame()
    assert seen[0] is seen[1]
    assert pool.stats() == {"created": 1, "reused": 1, "destroyed": 0, "free": 1}
    for _ in range(TexturePool.KEEP_FRAMES + 1):  # idle buffers go as idle textures do
        pool.end_frame()
    assert pool.stats()["destroyed"] == 1 and pool.stats()["free"] == 0
    tex.destroy()


# =============================================================================
# Frame validation and options
# =============================================================================
def _pass(name, reads=None, writes=()):
    cls = type(f"P_{name}", (RenderPass,), {"name": name, "reads": dict(reads or {}), "writes": tuple(writes),
                                             "execute": lambda self, ctx, enc: None})
    return cls()


def test_frame_read_before_any_write():
    with pytest.raises(FrameValidationError) as e:
        Frame([_pass("a", reads={"x.color": "rgba8unorm"})])
    assert "'a'" in str(e.value) and "'x.color'" in str(e.value) and "before any pass writes it" in str(e.value)


def test_frame_read_before_the_later_write():
    with pytest.raises(FrameValidationError, match=r"pass 'reader' reads 'w\.color' before"):
        Frame([_pass("reader", reads={"w.color": "rgba8unorm"}),
               _pass("writer", writes=[Target("w.color", "rgba8unorm")])])


def test_frame_format_mismatch():
    with pytest.raises(FrameValidationError) as e:
        Frame([_pass("writer", writes=[Target("w.color", "rgba8unorm")]),
               _pass("reader", reads={"w.color": "rgba16float"})])
    msg = str(e.value)
    assert "'reader'" in msg and "'w.color'" in msg and "rgba16float" in msg and "rgba8unorm" in msg


def test_frame_read_with_any_format():
    frame = Frame([_pass("writer", writes=[Target("w.color", "rgba8unorm")]), _pass("reader", reads={"w.color": None})])
    assert set(frame.targets) == {"w.color"}


def test_frame_duplicate_pass_names():
    with pytest.raises(FrameValidationError) as e:
        Frame([_pass("same", writes=[Target("a.x", "r32float")]), _pass("other"),
               _pass("same", writes=[Target("b.x", "r32float")])])
    assert "duplicate pass names" in str(e.value) and "'same'" in str(e.value)


def test_frame_target_written_twice():
    with pytest.raises(FrameValidationError) as e:
        Frame([_pass("first", writes=[Target("t.x", "r32float")]),
               _pass("second", writes=[Target("t.x", "r32float")])])
    msg = str(e.value)
    assert "'t.x'" in msg and "written twice" in msg and "'second'" in msg


def test_frame_validation_error_is_a_prepass_error():
    from prepass.errors import PrepassError

    assert issubclass(FrameValidationError, PrepassError)


def _lpp_frame():
    from prepass.passes import GeometryPass, LightAccumulationPass, MaterialPass
    from prepass.passes.postfx import output_chain
    from prepass.passes.shadows import shadow_passes
    from prepass.passes.skinning import SkinningPass
    from prepass.passes.ssao import SSAOPass

    ssao, material = SSAOPass(), MaterialPass()
    chain = output_chain("material.hdr")
    material.ssao, material.ssgi = ssao, chain[0]
    return Frame([SkinningPass(), *shadow_passes(), GeometryPass(), ssao, LightAccumulationPass(), material, *chain])


#: the PostFX chain every renderer ends with (prepass.passes.postfx.CHAIN, led by screen-space indirect light,
#: transparent objects and particles); those are off by default or without them, the effects without a
#: physical camera: they add no targets
CHAIN = ["ssgi", "transparent", "particles", "exposure", "dof", "motion_blur", "bloom", "tonemap"]
#: the shadow passes every renderer starts with (prepass.passes.shadows); their maps are persistent
#: textures, not frame targets
SHADOWS = ["csm", "shadow_atlas"]


#: renderer → (its passes, the targets its frame writes without MSAA); TARGETS holds every
#: renderer's targets, so each frame uses a subset of it
RENDERER_FRAMES = {
    "lightprepass": (["skinning", *SHADOWS, "geometry", "ssao", "lights", "material", *CHAIN],
                     {"geometry.depth", "geometry.normals", "lights.buffer", "material.hdr", "output.color"}),
    "forward": (["skinning", *SHADOWS, "forward_depth", "ssao", "forward", *CHAIN], {"forward.depth", "forward.hdr", "output.color"}),
    "deferred": (["skinning", *SHADOWS, "gbuffer", "ssao", "shade", *CHAIN],
                 {"geometry.depth", "geometry.normals", "deferred.albedo", "deferred.specular", "deferred.emissive",
                  "deferred.hdr", "output.color"}),
}


def _check_frame_targets(frame, expected: set, multisampled: set = frozenset()):
    """The frame writes exactly ``expected``, formats from TARGETS, 4× samples just for ``multisampled``."""
    from prepass.frame import TARGETS

    expected = set(expected) | set(multisampled)
    assert set(frame.targets) == expected, sorted(set(frame.targets) ^ expected)
    assert set(frame.targets) <= set(TARGETS)
    for name, t in frame.targets.items():
        assert t.name == name
        assert t.format == TARGETS[name][0], name
        assert t.samples == (4 if name in multisampled else 1), name
        assert t.scale == 1.0, name


def test_lightprepass_frame_is_valid():
    frame = _lpp_frame()
    passes, targets = RENDERER_FRAMES["lightprepass"]
    assert [p.name for p in frame.passes] == passes
    _check_frame_targets(frame, targets)
    assert frame.targets["geometry.normals"].format == "rgba16uint"
    # MSAA adds the material pass's multisampled colour and depth; the G-buffer and light buffer stay 1×
    frame.update("material", msaa=4)
    _check_frame_targets(frame, targets, multisampled={"material.hdr_msaa", "material.depth_msaa"})
    frame.update("material", msaa=1)
    _check_frame_targets(frame, targets)


@pytest.mark.parametrize("name", sorted(RENDERER_FRAMES))
def test_renderer_frames_use_their_subset_of_targets(gpu, name):
    from prepass.renderers import RENDERERS, create_renderer

    assert set(RENDERER_FRAMES) == set(RENDERERS)
    renderer = create_renderer(name, gpu=gpu)
    passes, targets = RENDERER_FRAMES[name]
    assert [p.name for p in renderer.frame.passes] == passes
    _check_frame_targets(renderer.frame, targets)
    # every output the renderer offers is read from a single-sampled target of its own frame ("ao" once the
    # SSAO pass is on: then it adds its two targets, and the pass that shades ambient light reads ssao.ao)
    assert set(renderer.SOURCES.values()) - {"ssao.ao"} <= targets
    renderer.update("ssao", enabled=True)
    _check_frame_targets(renderer.frame, targets | {"ssao.normals", "ssao.raw", "ssao.blur", "ssao.ao"})
    assert set(renderer.SOURCES.values()) <= set(renderer.frame.targets)
    for source in renderer.SOURCES.values():
        assert renderer.frame.targets[source].samples == 1
    shading = {"lightprepass": "material", "forward": "forward", "deferred": "shade"}[name]
    assert "ssao.ao" in renderer.frame.pass_named(shading).reads
    renderer.update("ssao", enabled=False)
    assert "ssao.ao" not in renderer.frame.pass_named(shading).reads
    # screen-space indirect light: its four targets, and the albedo the renderer keeps for it
    renderer.update("ssgi", enabled=True)
    albedo = {"lightprepass": {"material.albedo"}, "forward": {"forward.albedo"}, "deferred": set()}[name]
    _check_frame_targets(renderer.frame, targets | {"ssgi.normals", "ssgi.raw", "ssgi.blur", "ssgi.gi", "ssgi.hdr"}
                         | albedo)
    renderer.update("ssgi", enabled=False)
    _check_frame_targets(renderer.frame, targets)
    if name == "deferred":
        with pytest.raises(ParameterError, match="MSAA"):
            renderer.set_msaa(4)
        _check_frame_targets(renderer.frame, targets)  # a refused MSAA changes nothing
    else:
        renderer.set_msaa(4)
        # lightprepass: only the material pass; forward: its colour and its depth pre-pass (resolved into
        # forward.hdr, so depth is the one output it cannot read back with MSAA)
        multi = {"lightprepass": {"material.hdr_msaa", "material.depth_msaa"},
                 "forward": {"forward.hdr_msaa", "forward.depth"}}[name]
        _check_frame_targets(renderer.frame, targets, multisampled=multi)
        renderer.set_msaa(1)
        _check_frame_targets(renderer.frame, targets)


def test_frame_update_options():
    frame = _lpp_frame()
    lights = frame.pass_named("lights")
    assert lights.options.volumes is True
    frame.update("lights", volumes=False)
    assert lights.options.volumes is False
    frame.update("lights", point=False, spot=False)
    assert (lights.options.volumes, lights.options.point, lights.options.spot) == (False, False, False)


def test_frame_update_unknown_option_names_it():
    frame = _lpp_frame()
    before = frame.pass_named("lights").options
    with pytest.raises(ParameterError) as e:
        frame.update("lights", volumes=False, shadows=True)
    msg = str(e.value)
    assert "'shadows'" in msg and "'lights'" in msg and "volumes" in msg
    assert frame.pass_named("lights").options == before, "a rejected update must change nothing"


def test_frame_update_unknown_pass_names_it():
    frame = _lpp_frame()
    with pytest.raises(ParameterError) as e:
        frame.update("lens_flare", strength=1.0)
    assert "'lens_flare'" in str(e.value) and "lights" in str(e.value)


def test_pass_options_at_construction():
    from prepass.passes import LightAccumulationPass

    assert LightAccumulationPass(volumes=False).options.volumes is False
    with pytest.raises(ParameterError, match="'volume'"):
        LightAccumulationPass(volume=False)


def test_renderer_update_volumes_off_renders(gpu):
    """Reference mode (point/spot lights as full-screen passes) gives the same light buffer."""
    from prepass.renderers import create_renderer

    r = create_renderer("lightprepass", gpu=gpu)
    scene = _small_scene(n_points=4, n_spots=2)
    on = r.render(scene, (64, 48), ("lightbuffer",))["lightbuffer"]
    r.update("lights", volumes=False)
    off = r.render(scene, (64, 48), ("lightbuffer",))["lightbuffer"]
    with pytest.raises(ParameterError, match="'bogus'"):
        r.update("lights", bogus=1)
    assert np.isfinite(off).all()
    np.testing.assert_allclose(off, on, rtol=2e-2, atol=2e-3)


# =============================================================================
# wgpu errors → prepass.GPUError naming the pass
# =============================================================================
class _Target(RenderPass):
    name = "good"
    writes = (Target("t.color", "rgba8unorm"),)

    def begin(self, ctx, encoder):
        return encoder.begin_render_pass(color_attachments=[{
            "view": ctx.view("t.color"), "load_op": "clear", "store_op": "store", "clear_value": (0, 0, 0, 1)}])

    def execute(self, ctx, encoder):
        self.begin(ctx, encoder).end()


class _NoPipeline(_Target):
    name = "no-pipeline"
    writes = ()
    reads = {"t.color": "rgba8unorm"}

    def begin(self, ctx, encoder):
        return encoder.begin_render_pass(color_attachments=[{
            "view": ctx.view("t.color"), "load_op": "load", "store_op": "store"}])

    def execute(self, ctx, encoder):
        rp = self.begin(ctx, encoder)
        rp.draw(3, 1, 0, 0)  # no set_pipeline: invalid, reported when the encoder is finished
        rp.end()


class _WrongVertexBuffer(_NoPipeline):
    name = "wrong-vertex-buffer"

    def execute(self, ctx, encoder):
        import wgpu

        buf = ctx.device.create_buffer(size=64, usage=wgpu.BufferUsage.UNIFORM)
        rp = self.begin(ctx, encoder)
        rp.set_vertex_buffer(0, buf)  # not a VERTEX buffer
        rp.end()


class _SmallUniform(_NoPipeline):
    name = "small-uniform"
    shader = "passes/imaginary.wgsl"

    def execute(self, ctx, encoder):
        import wgpu

        dev = ctx.device
        bgl = dev.create_bind_group_layout(entries=[{
            "binding": 0, "visibility": wgpu.ShaderStage.FRAGMENT,
            "buffer": {"type": "uniform", "min_binding_size": 256}}])
        buf = dev.create_buffer(size=16, usage=wgpu.BufferUsage.UNIFORM)
        dev.create_bind_group(layout=bgl, entries=[{"binding": 0, "resource": {"buffer": buf, "offset": 0, "size": 16}}])


@pytest.mark.parametrize("bad, detail", [
    (_NoPipeline, "pipeline must be set"),
    (_WrongVertexBuffer, "vertex"),
    (_SmallUniform, "256"),
])
def test_wgpu_error_names_the_pass(gpu, bad, detail):
    frame = Frame([_Target(), bad()])
    Frame([_Target()]).run(gpu, (8, 8), None)  # a pooled t.color is now free
    pool = gpu.pool.stats()
    with pytest.raises(GPUError) as e:
        frame.run(gpu, (8, 8), None, readback=("t.color",))
    msg = str(e.value)
    assert msg.startswith(f"pass {bad.name!r}"), msg
    assert "'good'" not in msg, "the error was blamed on the wrong pass"
    assert "frame readback" not in msg
    assert detail in msg.lower(), msg
    if getattr(bad, "shader", None):
        assert f"(shader {bad.shader})" in msg
    after = gpu.pool.stats()
    assert after["free"] == pool["free"] - (after["destroyed"] - pool["destroyed"]), \
        "the failed frame did not return its targets"
    assert gpu.pool.stats()["created"] == pool["created"]

    # the device survives: the next frame works
    _, arrays = Frame([_Target()]).run(gpu, (8, 8), None, readback=("t.color",))
    np.testing.assert_array_equal(arrays["t.color"], np.broadcast_to(np.array([0, 0, 0, 255], np.uint8), (8, 8, 4)))


def test_gpu_errors_context_manager():
    import wgpu

    from prepass.gpu import gpu_errors

    with pytest.raises(GPUError, match=r"^pass 'x' \(shader s\.wgsl\): bad thing$"):
        with gpu_errors("pass 'x'", "s.wgsl"):
            raise wgpu.GPUValidationError("bad thing")
    with pytest.raises(KeyError):  # other exceptions pass through untouched
        with gpu_errors("pass 'x'"):
            raise KeyError("k")


# =============================================================================
# adapter choice
# =============================================================================
class _FakeAdapter:
    def __init__(self, adapter_type, backend="Vulkan", device="fake"):
        self.info = {"adapter_type": adapter_type, "backend_type": backend, "device": device,
                     "description": "fake driver", "vendor": "fake", "vendor_id": 0}
        self.features = set()


@pytest.fixture
def fake_adapters(monkeypatch):
    import wgpu

    def install(adapters):
        if isinstance(adapters, Exception):
            def enum():
                raise adapters
        else:
            def enum():
                return list(adapters)
        monkeypatch.setattr(wgpu.gpu, "enumerate_adapters_sync", enum)

    monkeypatch.delenv("PREPASS_ADAPTER", raising=False)
    return install


def test_choose_cpu_adapter(gpu):
    import wgpu

    if not any(a.info.get("adapter_type") == "CPU" for a in wgpu.gpu.enumerate_adapters_sync()):
        pytest.skip("no CPU adapter (lavapipe) on this machine: sudo apt-get install -y mesa-vulkan-drivers")
    a = choose_adapter("cpu")
    assert a.info["adapter_type"] == "CPU"


def test_resolve_preference(monkeypatch):
    monkeypatch.delenv("PREPASS_ADAPTER", raising=False)
    assert resolve_preference(None) == "auto"
    assert resolve_preference(" CPU ") == "cpu"
    monkeypatch.setenv("PREPASS_ADAPTER", "gpu")
    assert resolve_preference(None) == "gpu"
    assert resolve_preference("cpu") == "cpu"  # the argument wins over the environment


def test_resolve_preference_bogus(monkeypatch):
    monkeypatch.delenv("PREPASS_ADAPTER", raising=False)
    with pytest.raises(ParameterError) as e:
        resolve_preference("bogus")
    assert "'bogus'" in str(e.value) and "auto, gpu, cpu" in str(e.value)
    monkeypatch.setenv("PREPASS_ADAPTER", "bogus")
    with pytest.raises(ParameterError, match="PREPASS_ADAPTER"):
        resolve_preference(None)


@pytest.mark.parametrize("pref", ["auto", "cpu", "gpu", None])
def test_no_adapters_names_the_fix(fake_adapters, pref):
    fake_adapters([])
    with pytest.raises(NoAdapterError) as e:
        choose_adapter(pref)
    assert "mesa-vulkan-drivers" in str(e.value)


def test_no_hardware_adapter_for_gpu(fake_adapters):
    fake_adapters([_FakeAdapter("CPU")])
    with pytest.raises(NoAdapterError, match="no hardware adapter") as e:
        choose_adapter("gpu")
    assert "PREPASS_ADAPTER" in str(e.value) and "(CPU, Vulkan)" in str(e.value)  # where it came from, what there is
    fake_adapters([_FakeAdapter("IntegratedGPU")])
    with pytest.raises(NoAdapterError, match="no CPU adapter found") as e:
        choose_adapter("cpu")
    assert "mesa-vulkan-drivers" in str(e.value) and "No WebGPU adapter found" not in str(e.value)


def test_enumeration_failure_names_the_fix(fake_adapters):
    fake_adapters(RuntimeError("libwgpu_native.so: cannot open shared object file"))
    with pytest.raises(NoAdapterError) as e:
        choose_adapter("auto")
    assert "mesa-vulkan-drivers" in str(e.value) and "cannot open shared object" in str(e.value)


def test_auto_prefers_hardware(fake_adapters):
    cpu, hw = _FakeAdapter("CPU", device="lavapipe"), _FakeAdapter("IntegratedGPU", device="igpu")
    fake_adapters([cpu, hw])
    assert choose_adapter("auto") is hw
    assert choose_adapter("gpu") is hw
    assert choose_adapter("cpu") is cpu
    fake_adapters([hw, cpu])
    assert choose_adapter("auto") is hw


def test_auto_ranking(fake_adapters):
    cpu = _FakeAdapter("CPU")
    igpu = _FakeAdapter("IntegratedGPU")
    dgpu_vk = _FakeAdapter("DiscreteGPU", backend="Vulkan")
    fake_adapters([cpu, igpu, dgpu_vk])
    assert choose_adapter("auto") is dgpu_vk
    fake_adapters([cpu, igpu])
    assert choose_adapter("auto") is igpu


def test_opengl_adapters_are_never_chosen(fake_adapters):
    # wgpu's GL backend cannot translate the passes' WGSL (found on a fresh Debian machine with
    # Mesa's GL llvmpipe and no lavapipe: the first render failed inside a pipeline's creation)
    cpu, igpu = _FakeAdapter("CPU"), _FakeAdapter("IntegratedGPU")
    dgpu_gl, cpu_gl = _FakeAdapter("DiscreteGPU", backend="OpenGL"), _FakeAdapter("CPU", backend="OpenGL", device="llvmpipe")
    fake_adapters([dgpu_gl, cpu_gl, igpu, cpu])
    assert choose_adapter("auto") is igpu
    assert choose_adapter("gpu") is igpu
    assert choose_adapter("cpu") is cpu
    fake_adapters([dgpu_gl, cpu_gl])
    for pref in ("auto", "gpu", "cpu"):
        with pytest.raises(NoAdapterError) as e:
            choose_adapter(pref)
        msg = str(e.value)
        assert "mesa-vulkan-drivers" in msg and "No WebGPU adapter that prepass can use: only OpenGL ones." in msg
        assert "llvmpipe (CPU, OpenGL)" in msg and "fake (DiscreteGPU, OpenGL)" in msg


@pytest.mark.parametrize("variable", ["VK_ICD_FILENAMES", "VK_DRIVER_FILES"])
def test_a_vulkan_driver_variable_is_named_when_no_adapter_is_found(fake_adapters, monkeypatch, variable):
    """The Vulkan loader's driver variables can hide the installed drivers: the no-adapter message
    names the one that is set (found in a journey: it only said to install lavapipe, installed)."""
    for k in ("VK_ICD_FILENAMES", "VK_DRIVER_FILES", "VK_ADD_DRIVER_FILES"):
        monkeypatch.delenv(k, raising=False)
    # none at all, only OpenGL ones, and none of the kind asked for (a variable pointing at one driver
    # hides the others: found in review, --adapter cpu and gpu had said only to install lavapipe)
    for adapters, pref in (([], "auto"), ([_FakeAdapter("CPU", backend="OpenGL")], "auto"),
                           ([_FakeAdapter("DiscreteGPU")], "cpu"), ([_FakeAdapter("CPU")], "gpu")):
        fake_adapters(adapters)
        with pytest.raises(NoAdapterError) as e:
            choose_adapter(pref)
        assert "tells the Vulkan loader" not in str(e.value)
        monkeypatch.setenv(variable, "/nonexistent.json")
        with pytest.raises(NoAdapterError) as e:
            choose_adapter(pref)
        assert f"{variable}=/nonexistent.json tells the Vulkan loader which drivers to load" in str(e.value)
        monkeypatch.delenv(variable)


@pytest.mark.parametrize("bad", [3, 0, "", b"cpu", True])
def test_an_adapter_that_is_no_name_is_refused(monkeypatch, bad):
    monkeypatch.delenv("PREPASS_ADAPTER", raising=False)
    with pytest.raises(ParameterError, match=r"adapter must be one of auto, gpu, cpu"):
        resolve_preference(bad)


# =============================================================================
# the number of lights never changes the pipelines
# =============================================================================
def test_light_count_changes_create_no_pipelines(gpu):
    from prepass.renderers import create_renderer

    r = create_renderer("lightprepass", gpu=gpu)
    size = (64, 48)
    # each light path compiles its pipelines the first time a frame takes it (volumes below
    # tiled_min_lights point + spot lights, tiled culling from there): warm both, then no count
    # creates anything
    warm = r.render(_small_scene(n_points=100, n_spots=2, n_directional=1), size, ("color", "lightbuffer"))
    assert warm.stats["light_path"] == "tiled"
    first = r.render(_small_scene(n_points=1, n_spots=2, n_directional=1), size, ("color", "lightbuffer"))
    assert first.stats["lights"] == {"directional": 1, "point": 1, "spot": 2}
    assert first.stats["light_path"] == "volumes"
    misses, modules = _misses(gpu), len(gpu.caches.shader_modules)
    created = gpu.pool.stats()["created"]
    previous = first["lightbuffer"]
    for n_points in (300, 7, 0, 7, 2000):
        res = r.render(_small_scene(n_points=n_points, n_spots=2, n_directional=1), size, ("color", "lightbuffer"))
        assert res.stats["lights"]["point"] == n_points
        assert _misses(gpu) == misses, f"{n_points} point lights created a shader module or pipeline"
        assert len(gpu.caches.shader_modules) == modules
        assert gpu.pool.stats()["created"] == created
        lb = res["lightbuffer"]
        assert np.isfinite(lb).all()
        if n_points == 300:
            assert lb[..., :3].sum() > previous[..., :3].sum(), "300 point lights should add light"
        previous = lb


def test_the_pool_drops_sizes_recent_frames_did_not_ask_for(gpu):
    """A window resized through many sizes: every frame a new one. The pool destroys the free
    textures of descriptors no frame asked for in its last KEEP_FRAMES frames, so it holds what
    recent frames use, not every size ever rendered (before: 2,200 free textures after 400 sizes)."""
    from prepass.geometry import uv_sphere
    from prepass.renderers import create_renderer
    from prepass.scene import Camera, Material, Scene

    s = Scene(ambient=(0.1, 0.1, 0.1))
    s.camera = Camera(position=(0, 0, 4), target=(0, 0, 0))
    s.add(uv_sphere(1.0, (12, 6)), Material())
    r = create_renderer("lightprepass", gpu)
    pool = gpu.pool
    before = pool.stats()
    for i in range(40):
        r.render(s, (40 + i, 30))
    after = pool.stats()
    per_frame = len(r.frame.targets)
    assert after["destroyed"] - before["destroyed"] >= (40 - pool.KEEP_FRAMES - 1) * per_frame
    assert after["free"] <= (pool.KEEP_FRAMES + 1) * per_frame + before["free"]
    # a size used every frame keeps its textures: nothing new is created for it
    r.render(s, (64, 48))
    created = pool.stats()["created"]
    for _ in range(3):
        r.render(s, (64, 48))
    assert pool.stats()["created"] == created


def test_a_depth_image_past_the_buffer_limit_is_a_clear_error(gpu):
    """Depth images cannot be copied in parts (WebGPU): one larger than the device's largest buffer
    is a ParameterError naming its size (found in review: banding it failed inside wgpu)."""
    import wgpu

    from prepass.errors import ParameterError
    from prepass.gpu.readback import Readback

    dev = gpu.device
    tex = dev.create_texture(size=(37, 29, 1), format="depth32float",
                             usage=wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC)

    class Limited:
        limits = {**dev.limits, "max-buffer-size": 3 * padded_bytes_per_row(37, 4)}

        def __getattr__(self, name):
            return getattr(dev, name)

    with pytest.raises(ParameterError, match="37×29 depth32float"):
        Readback(Limited(), tex, "depth32float", (37, 29))
    assert len(Readback(dev, tex, "depth32float", (37, 29)).bands) == 1
    tex.destroy()


def test_gpu_preference_names_refused_opengl_gpus(fake_adapters):
    fake_adapters([_FakeAdapter("CPU"), _FakeAdapter("DiscreteGPU", backend="OpenGL", device="old gpu")])
    with pytest.raises(NoAdapterError, match=r"OpenGL ones, which prepass cannot use: old gpu \(DiscreteGPU, OpenGL\)"):
        choose_adapter("gpu")


_THREADS = '''
import threading, numpy as np, prepass
from prepass.geometry import box, plane

def scene(seed):
    rng = np.random.default_rng(seed)
    s = prepass.Scene(ambient=(0.05, 0.05, 0.06))
    s.camera = prepass.Camera(position=(0, 3, 7), target=(0, 0.5, 0))
    s.add(plane((12, 12)), prepass.Material(albedo=(0.5, 0.5, 0.5)))
    for i in range(4):
        s.add(box((1, 1, 1)), prepass.Material(albedo=tuple(rng.uniform(0.2, 0.9, 3))),
              position=(rng.uniform(-3, 3), 0.5, rng.uniform(-3, 2)))
    s.lights.add_directional(direction=(-0.3, -1, -0.5), intensity=3.0, shadows=True)
    s.lights.add_points(position=rng.uniform(-2, 2, (3, 3)) + (0, 2, 0), intensity=20.0, range=4.0)
    return s

scenes = [scene(i) for i in range(2)]
refs = [prepass.create_renderer().render(s, (96, 64))["color"] for s in scenes]
shared = prepass.create_renderer()
bad = []

def work(i):
    for k in range(6):
        for draw in (lambda: shared.render(scenes[i], (96, 64)), lambda: prepass.render(scenes[i], size=(96, 64)),
                     lambda: {"color": shared.run_frame(scenes[i], (96, 64), ("output.color",))[1]["output.color"]}):
            try:
                if not np.array_equal(draw()["color"], refs[i]):
                    bad.append((i, k, "wrong image"))
            except Exception as exc:
                bad.append((i, k, repr(exc)[:200]))

threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
[t.start() for t in threads]
[t.join() for t in threads]
print("bad", bad)
'''


def test_threads_sharing_a_renderer_take_turns(gpu):
    """Two threads rendering their own scenes with one renderer (render and run_frame, and through
    prepass.render's cached one) get the images a fresh renderer draws. Each thread's scene replaced the other's GPU
    buffers mid-frame, and wgpu aborted the process in its submit (found in review); frames now hold
    the device's lock. In a subprocess: the failure this guards against kills the interpreter."""
    import subprocess

    r = subprocess.run([sys.executable, "-c", _THREADS], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "bad []", r.stdout[-2000:]


_NO_FEATURES = '''
import sys, numpy as np
import prepass.gpu.device as device
device._WANTED_FEATURES = ()  # a device without timestamp-query, float32-filterable, indirect-first-instance, subgroup
import prepass
from prepass.errors import ParameterError
from prepass.passes.postfx.bloom import blur_image
scene = prepass.default_scene().scene
out = {}
for name in ("lightprepass", "forward", "deferred"):
    r = prepass.create_renderer(name, timestamps=True)
    res = r.render(scene, (160, 90), ("color", "hdr"))
    assert "gpu_ms" not in res.stats, res.stats
    out[name] = res["color"]
r = prepass.create_renderer("lightprepass")
r.update("geometry", occlusion=True)
res = r.render(scene, (160, 90))
assert res.stats["occlusion"] is False
out["occlusion"] = res["color"]
try:
    blur_image(r.gpu, np.zeros((8, 8, 4), np.float32), 1.0, 1)
    raise SystemExit("blur_image without float32-filterable did not refuse")
except ParameterError as exc:
    assert "float32-filterable" in str(exc)
np.savez(sys.argv[1], **out)
'''


def test_a_device_without_the_optional_features_draws_the_same_images(gpu, tmp_path):
    """Without timestamp-query, float32-filterable, indirect-first-instance and subgroup (lavapipe
    has them all, so their fallbacks ran only in review): the three renderers and occlusion culling
    (off there) draw the default scene bit-identically to this device, timestamps are left out of
    the stats, and a helper that needs a feature names it. In a subprocess: the device is cached."""
    import subprocess

    import prepass
    from prepass.renderers import create_renderer

    r = subprocess.run([sys.executable, "-c", _NO_FEATURES, str(tmp_path / "x.npz")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    got = np.load(tmp_path / "x.npz")
    scene = prepass.default_scene().scene
    for name in ("lightprepass", "forward", "deferred"):
        np.testing.assert_array_equal(got[name], create_renderer(name, gpu).render(scene, (160, 90))["color"], name)
    np.testing.assert_array_equal(got["occlusion"], got["lightprepass"])


def test_close_frees_a_renderers_gpu_objects_now(gpu):
    """Renderer.close() frees its textures and buffers at once (counted: the live wgpu textures and
    buffers fall back to what they were before it was made, another renderer's pooled ones aside);
    a closed renderer refuses frames and option changes by name; closing twice is nothing; a `with`
    block closes; prepass.get_renderer's closed renderer leaves the cache and the API draws on with
    a new one, the same picture."""
    import gc

    import wgpu

    import prepass
    from prepass.api import get_renderer
    from prepass.assets.default_scene import default_scene
    from prepass.errors import ParameterError
    from prepass.renderers import create_renderer

    def live():
        gc.collect()
        return sum(isinstance(o, (wgpu.GPUTexture, wgpu.GPUBuffer)) for o in gc.get_objects())

    scene = default_scene().scene
    other = create_renderer("lightprepass", gpu=gpu)
    other.render(scene, (64, 48))
    before = live()
    with create_renderer("lightprepass", gpu=gpu) as r:
        r.render(scene, (96, 64), ("color", "depth"))
        assert live() > before + 10  # its scene data, shadow maps, targets
    assert r.closed and live() <= before
    r.close()
    for call in (lambda: r.render(scene, (96, 64)), lambda: r.update("bloom", strength=0.1), r.cut):
        with pytest.raises(ParameterError, match="renderer was closed"):
            call()
    assert np.array_equal(other.render(scene, (64, 48))["color"], create_renderer(
        "lightprepass", gpu=gpu).render(scene, (64, 48))["color"])  # the pool's targets made again
    first = prepass.render(scene, (64, 48))["color"]
    cached = get_renderer()
    cached.close()
    assert get_renderer() is not cached
    assert np.array_equal(prepass.render(scene, (64, 48))["color"], first)


_CLOSE_RACE = '''
import threading
import numpy as np
import prepass
scene = prepass.default_scene().scene
want = prepass.render(scene, (64, 48))["color"]
errors, frames, stop = [], [0], threading.Event()
def draw():
    while not stop.is_set():
        try:
            got = prepass.render(scene, (64, 48))["color"]
            if not np.array_equal(got, want):
                errors.append("a different image")
            frames[0] += 1
        except Exception as exc:
            errors.append(f"{type(exc).__name__}: {exc}")
t = threading.Thread(target=draw)
t.start()
for _ in range(12):
    prepass.get_renderer().close()
stop.set()
t.join()
print("errors", errors[:3], "frames", frames[0] > 0)
'''


_CLOSE_DEADLOCK = '''
import os, threading, time
import prepass
scene = prepass.default_scene().scene
prepass.render(scene, (64, 48), msaa=4)
r = prepass.get_renderer("lightprepass", None, 4)
done = {}
def a():
    prepass.render(scene, (64, 48), msaa=4)
    done["a"] = True
def b():
    prepass.get_renderer("lightprepass", None, 4)
    done["b"] = True
with r.gpu.lock:  # another thread's frame on the device, say
    ta = threading.Thread(target=a, daemon=True)
    ta.start()
    time.sleep(0.5)  # A holds the cached renderer and waits for the device's lock
    r.close()
    tb = threading.Thread(target=b, daemon=True)
    tb.start()
    time.sleep(0.5)  # B makes the new MSAA renderer under the cache's lock and waits for the device's
ta.join(60)
tb.join(60)
print("done", sorted(done))
os._exit(0)
'''


def test_a_closed_renderer_refetched_under_contention_does_not_deadlock(gpu):
    """The sequence that had deadlocked prepass.render (found in review): a call waiting for the
    device's lock with a renderer another thread closes, while a third makes the cache's new MSAA
    renderer (cache lock, then device lock); both finish. In a subprocess, with a time limit."""
    import subprocess

    r = subprocess.run([sys.executable, "-c", _CLOSE_DEADLOCK], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "done ['a', 'b']", r.stdout[-2000:]


def test_prepass_render_draws_on_while_another_thread_closes_its_renderer(gpu):
    """prepass.render from one thread while another closes the cached renderer again and again:
    every call draws (with the cache's new renderer), the same picture (found in review: a call that
    had taken the renderer before the close raised 'renderer was closed'). In a subprocess."""
    import subprocess

    r = subprocess.run([sys.executable, "-c", _CLOSE_RACE], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "errors [] frames True", r.stdout[-2000:]
