"""``prepass bench``: frame times of the renderers (and of peer engines) on fixed scenes.

Scenes (public builders, fixed seeds, see :func:`bench_scene`):

``lights``
    100 UV spheres (32×16 segments, radius 0.4) on a 10×10 grid one unit apart
    in the XY plane at z = 0, centred on the origin, seen from a camera on +Z
    that frames the grid; Blinn-Phong material; ``n`` point lights of range 3
    at random (fixed seed) just in front of the grid (x, y over the grid,
    z in [0.5, 1.0]). Default counts 1, 4, 16, 64, 256, 1024.
``objects``
    ``n`` small cubes (edge 0.25), each its own transform (random positions in
    a box in front of the camera, random rotations, fixed seed), one material,
    one directional light. Default counts 100, 1000, 10000.
``empty``
    The camera only (``n`` = 0): the cost of a frame with nothing in it.

Measurement: for each (renderer, n) the scene is built once (not timed), then
``warmup`` frames (default 2) are rendered and discarded and ``frames``
frames (default 7) are timed one by one. A frame is
``renderer.render(scene, size, outputs=("color",))``: upload, every pass and
the readback of the final image to numpy. The figures are the median and the
min–max of the wall-clock times (``time.perf_counter``) and the median Python
main-thread CPU time (``time.thread_time``). Per-pass GPU times come from the
renderer's ``stats["gpu_ms"]`` when the renderer supports timestamps and the
adapter has ``timestamp-query`` (median per pass over the timed frames).

Bytes of render targets written and read per frame are an ESTIMATE computed
from the target formats and the pass structure (:data:`TRAFFIC`), not a
measurement; see :func:`bytes_estimate` for the formula.

Peers (``--compare pygfx,pyrender``, extra ``prepass[peers]``) build the same
scene in another engine and time it the same way, readback included; see
:mod:`prepass.peers`.
"""

from __future__ import annotations

import functools
import json
import math
import re
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .checks import is_integer
from .errors import ParameterError

# -- constants ---------------------------------------------------------------------------------
DEFAULT_SIZE = (1280, 720)
DEFAULT_FRAMES = 7
DEFAULT_WARMUP = 2
SEED = 20240607

#: scene name → default counts (``n``)
SCENES: dict[str, tuple[int, ...]] = {
    "lights": (1, 4, 16, 64, 256, 1024),
    "objects": (100, 1000, 10000),
    "empty": (0,),
}
#: scene name → (min n, max n) accepted on the command line
N_LIMITS = {"lights": (0, 32768), "objects": (1, 1_000_000), "empty": (0, 0)}  # (lavapipe: scene_data.CPU_MAX_LIGHTS)

#: the keys of every JSON record, in order; "extra" holds everything else (null-safe)
STABLE_KEYS = ("scene", "renderer", "n", "median_ms", "min_ms", "max_ms", "cpu_ms", "frames", "adapter", "peer")
RECORD_KEYS = STABLE_KEYS + ("extra",)

# lights scene
GRID = 10
GRID_SPACING = 1.0
SPHERE_RADIUS = 0.4
SPHERE_SEGMENTS = (32, 16)
LIGHT_RANGE = 3.0
LIGHT_Z = (0.5, 1.0)
#: candela of each of n point lights: LIGHT_CD · n^LIGHT_CD_EXPONENT, so the image stays
#: sensibly exposed from 1 to 1024 lights (ev100 = 0, ACES tone curve)
LIGHT_CD = 2.4
LIGHT_CD_EXPONENT = -0.6
BENCH_MATERIAL = dict(albedo=(0.8, 0.8, 0.8), specular=(0.25, 0.25, 0.25), power=32.0)
LIGHTS_AMBIENT = (0.01, 0.01, 0.01)

# objects scene
CUBE_SIZE = 0.25
OBJECTS_VOLUME = ((-6.0, 6.0), (-3.3, 3.3), (-3.0, 3.0))  # x, y, z ranges (camera on +Z at distance 10)
OBJECTS_SUN_LUX = 2.5
OBJECTS_AMBIENT = (0.04, 0.04, 0.05)


# -- scenes ------------------------------------------------------------------------------------
def grid_positions() -> np.ndarray:
    """(100, 3) centres of the lights scene's spheres: a 10×10 grid, one unit apart, z = 0, centred."""
    c = (np.arange(GRID) - (GRID - 1) / 2.0) * GRID_SPACING
    x, y = np.meshgrid(c, c)
    return np.stack([x.ravel(), y.ravel(), np.zeros(GRID * GRID)], axis=1)


def _translations(p: np.ndarray, scale=1.0, rot: np.ndarray | None = None) -> np.ndarray:
    m = np.zeros((len(p), 4, 4))
    r = np.broadcast_to(np.eye(3), (len(p), 3, 3)) if rot is None else rot
    m[:, :3, :3] = r * scale
    m[:, :3, 3] = p
    m[:, 3, 3] = 1.0
    return m


def lights_scene(n: int, seed: int = SEED):
    """The ``lights`` scene with ``n`` point lights (see the module docstring)."""
    from .geometry import uv_sphere
    from .scene import Camera, Material, Scene

    n = _check_n("lights", n)
    half = (GRID - 1) / 2.0 * GRID_SPACING + SPHERE_RADIUS
    fov = 50.0
    # frame the grid vertically (the limiting axis at 16:9) with a 10 % margin
    dist = 1.1 * half / math.tan(math.radians(fov / 2.0))
    scene = Scene(ambient=LIGHTS_AMBIENT, camera=Camera(position=(0.0, 0.0, dist), target=(0.0, 0.0, 0.0),
                                                        fov_deg=fov, near=0.1))
    mesh = uv_sphere(radius=SPHERE_RADIUS, segments=SPHERE_SEGMENTS, name="bench-sphere")
    scene.add_instances(mesh, _translations(grid_positions()), Material(**BENCH_MATERIAL))
    if n:
        rng = np.random.default_rng(seed)
        pos = np.stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n), rng.uniform(*LIGHT_Z, n)], axis=1)
        color = 0.6 + 0.4 * rng.random((n, 3))
        scene.lights.add_points(pos, color=color, intensity=LIGHT_CD * n ** LIGHT_CD_EXPONENT, range=LIGHT_RANGE)
    return scene


def objects_scene(n: int, seed: int = SEED):
    """The ``objects`` scene with ``n`` cubes, each its own transform (see the module docstring)."""
    from .geometry import box
    from .scene import Camera, Material, Scene

    n = _check_n("objects", n)
    scene = Scene(ambient=OBJECTS_AMBIENT, camera=Camera(position=(0.0, 0.0, 10.0), target=(0.0, 0.0, 0.0),
                                                         fov_deg=50.0, near=0.1))
    rng = np.random.default_rng(seed)
    pos = np.stack([rng.uniform(lo, hi, n) for lo, hi in OBJECTS_VOLUME], axis=1)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    # one material for all cubes, so peers can draw them as one instanced mesh; TRS nodes so
    # ``move_objects`` can turn them all every frame
    scene.add_instances(box(size=(CUBE_SIZE,) * 3, name="bench-cube"), material=Material(**BENCH_MATERIAL),
                        translations=pos, rotations=q)
    scene.bench_rotations = q
    scene.bench_axes = rng.normal(size=(n, 3))
    scene.bench_axes /= np.linalg.norm(scene.bench_axes, axis=1, keepdims=True)
    scene.lights.add_directional((-0.4, -0.7, -0.6), color=(1.0, 0.98, 0.95), intensity=OBJECTS_SUN_LUX)
    return scene


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (…, 4) quaternions stored x, y, z, w."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def move_objects(scene, frame: int) -> None:
    """Turn every cube of the ``objects`` scene about its own axis (all transforms change every
    frame): one vectorised quaternion product and one bulk tree update, no per-object Python."""
    angle = 0.05 * (frame + 1)
    half = angle / 2
    spin = np.concatenate([scene.bench_axes * np.sin(half), np.full((len(scene.bench_axes), 1), np.cos(half))], 1)
    scene.move(slice(None), rotations=quaternion_multiply(spin, scene.bench_rotations))


#: scenes whose objects can move every frame (``prepass bench objects --move``)
MOVERS = {"objects": move_objects}


def empty_scene(n: int = 0):
    """The ``empty`` scene: a camera, nothing else (``n`` must be 0)."""
    from .scene import Camera, Scene

    _check_n("empty", n)
    return Scene(camera=Camera(position=(0.0, 0.0, 10.0), target=(0.0, 0.0, 0.0)))


_BUILDERS = {"lights": lights_scene, "objects": objects_scene, "empty": empty_scene}


def bench_scene(name: str, n: int):
    """Build the named benchmark scene (``lights``, ``objects`` or ``empty``) with count ``n``."""
    if name not in _BUILDERS:
        raise ParameterError(f"unknown bench scene {name!r}; choose {', '.join(SCENES)} or a SCENE.toml file")
    return _BUILDERS[name](n)


def _check_n(name: str, n) -> int:
    if not is_integer(n):
        raise ParameterError(f"--n for scene {name!r} must be integers, got {n!r}")
    lo, hi = N_LIMITS[name]
    if not lo <= int(n) <= hi:
        raise ParameterError(f"--n for scene {name!r} must be in {lo}..{hi}, got {n}")
    return int(n)


def parse_counts(text: str | None, scene: str) -> tuple[int, ...]:
    """``"1,64,256"`` → (1, 64, 256), checked against the scene's limits; None → the scene's defaults."""
    if text is None:
        return SCENES[scene]
    parts = [p.strip() for p in str(text).split(",")]
    if not parts or any(not p for p in parts):
        raise ParameterError(f"--n must be a comma-separated list of integers such as 1,64,256, got {text!r}")
    if not all(re.fullmatch(r"[+-]?[0-9]+", p) for p in parts):  # (int() also takes 1_0 and full-width digits)
        raise ParameterError(f"--n must be a comma-separated list of integers such as 1,64,256, got {text!r}")
    counts = [int(p) for p in parts]
    for c in counts:
        _check_n(scene, c)
    return tuple(dict.fromkeys(counts))


def parse_names(text: str | None, available, what: str) -> tuple[str, ...]:
    if text is None:
        return tuple(available)
    names = [p.strip() for p in str(text).split(",")]
    if not names or any(not p for p in names):
        raise ParameterError(f"--{what} must be a comma-separated list of names, got {text!r}")
    for nm in names:
        if nm not in available:
            raise ParameterError(f"unknown {what} {nm!r}; available: {', '.join(available)}")
    return tuple(dict.fromkeys(names))


# -- bytes estimate ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Step:
    """One step of a frame for the traffic estimate.

    ``per = "frame"``: every pixel of the viewport once; ``per = "half"``: every texel of the half
    grid (⌈W/2⌉·⌈H/2⌉, SSAO/SSGI at half resolution); ``per = "light"``: the pixels each light
    covers (``"shadowed"``: each light with shadows) (directional: the whole viewport; point/spot: the clipped screen rectangle of the light
    volume's bounding sphere). ``reads`` / ``writes`` are target names (a read-modify-write lists
    the target in both).
    """

    name: str
    per: str
    reads: tuple = ()
    writes: tuple = ()


#: Per-renderer frame structure (msaa = 1) for :func:`bytes_estimate`. Update this table when a
#: renderer's passes change; formats come from frame.resources.TARGETS (FALLBACK_FORMATS only for a
#: target the table names before TARGETS lists it). A target a pass clears and then draws into
#: counts as written once per pixel; a light pixel's additive blend is a read plus a write.
TRAFFIC: dict[str, tuple[Step, ...]] = {
    "lightprepass": (
        Step("geometry", "frame", (), ("geometry.depth", "geometry.normals")),
        Step("lights clear", "frame", (), ("lights.buffer",)),
        Step("lights", "light", ("geometry.depth", "geometry.normals", "lights.buffer"), ("lights.buffer",)),
        Step("material", "frame", ("geometry.depth", "geometry.normals", "lights.buffer"), ("material.hdr",)),
        Step("output", "frame", ("material.hdr",), ("output.color",)),
        Step("readback", "frame", ("output.color",), ()),
    ),
    # lightprepass with tiled light culling (``light_path`` "tiled"): the light buffer is cleared,
    # the cull reads depth + normals (the tile's depth range and normal box), the shade reads depth
    # + normals and writes the light buffer once per pixel of the tiles with a surface (upper
    # bound: every tile has one); unshadowed lights add 0 target bytes (their records are
    # storage-buffer reads, like forward's); shadowed lights keep their volumes, drawn after
    "lightprepass/tiled": (
        Step("geometry", "frame", (), ("geometry.depth", "geometry.normals")),
        Step("lights clear", "frame", (), ("lights.buffer",)),
        Step("lights cull", "frame", ("geometry.depth", "geometry.normals"), ()),
        Step("lights shade", "frame", ("geometry.depth", "geometry.normals"), ("lights.buffer",)),
        Step("shadowed lights", "shadowed", ("geometry.depth", "geometry.normals", "lights.buffer"), ("lights.buffer",)),
        Step("material", "frame", ("geometry.depth", "geometry.normals", "lights.buffer"), ("material.hdr",)),
        Step("output", "frame", ("material.hdr",), ("output.color",)),
        Step("readback", "frame", ("output.color",), ()),
    ),
    # forward: the per-pixel light loop reads only the light storage buffers: 0 target bytes per light
    "forward": (
        Step("forward depth pre-pass", "frame", (), ("forward.depth",)),
        Step("forward", "frame", ("forward.depth",), ("forward.hdr",)),
        Step("output", "frame", ("forward.hdr",), ("output.color",)),
        Step("readback", "frame", ("output.color",), ()),
    ),
    "deferred": (
        Step("gbuffer", "frame", (), ("geometry.depth", "geometry.normals", "deferred.albedo", "deferred.specular",
                                      "deferred.emissive")),
        Step("shade ambient", "frame", ("geometry.depth", "deferred.albedo", "deferred.emissive"), ("deferred.hdr",)),
        Step("shade", "light", ("geometry.depth", "geometry.normals", "deferred.albedo", "deferred.specular",
                                "deferred.hdr"), ("deferred.hdr",)),
        Step("output", "frame", ("deferred.hdr",), ("output.color",)),
        Step("readback", "frame", ("output.color",), ()),
    ),
}

#: formats of targets the table may name before frame.resources.TARGETS lists them
FALLBACK_FORMATS: dict[str, str] = {}


def target_bytes(name: str) -> int:
    """Bytes per texel of a named target (format from TARGETS, else FALLBACK_FORMATS)."""
    from .frame.resources import TARGETS
    from .gpu.readback import FORMAT_INFO

    fmt = TARGETS[name][0] if name in TARGETS else FALLBACK_FORMATS[name]
    return FORMAT_INFO[fmt][0]


def _volume_scale() -> float:
    """Circumradius of the point-light volume mesh for a light of range 1 (it circumscribes the sphere)."""
    try:
        from .renderers.scene_data import sphere_volume

        return float(np.linalg.norm(sphere_volume(), axis=1).max())
    except Exception:  # pragma: no cover - a renderer refactor; stay an upper bound
        return 1.25


@functools.cache
def _cone_ring() -> float:
    """Circumradius of the spot-light volume's base polygon for a base circle of radius 1 (the
    renderer's cone mesh, made once)."""
    from .renderers.scene_data import cone_volume

    return float(np.hypot(*cone_volume()[:, :2].T).max())


def spot_spheres(spot: dict) -> tuple[np.ndarray, np.ndarray]:
    """(centres (N, 3), radii (N,)) of the spheres around spot lights' drawn volumes: centred
    half-way along the axis, through the corners of the volume's base polygon (which circumscribes
    the cone's base circle of radius range·tan(outer)) — the sphere around the cylinder that
    encloses the volume."""
    rng = np.asarray(spot["range"], np.float64)
    cos_outer = np.asarray(spot["cos_outer"], np.float64)
    tan_outer = np.sqrt(np.maximum(1.0 - cos_outer ** 2, 0.0)) / np.maximum(cos_outer, 1e-6)
    centre = np.asarray(spot["position"], np.float64) + np.asarray(spot["direction"], np.float64) * (rng[:, None] * 0.5)
    return centre, np.hypot(rng * 0.5, rng * tan_outer * _cone_ring())


def sphere_screen_pixels(centres_view: np.ndarray, radii: np.ndarray, proj: np.ndarray, size) -> np.ndarray:
    """Pixels of the screen rectangle bounding each sphere (view-space centres, camera looking down −Z),
    clipped to the viewport: an UPPER BOUND of the pixels the sphere covers.

    Per screen axis the sphere's silhouette spans the angles θc ± asin(r/d) around the eye; NDC is
    ``P[axis, axis]·tan(angle)``. A camera inside a sphere gives the whole viewport, a sphere wholly
    behind the near plane gives 0. The near-plane clip itself is ignored (that only over-counts).
    """
    c = np.asarray(centres_view, np.float64).reshape(-1, 3)
    r = np.asarray(radii, np.float64).reshape(-1)
    w, h = int(size[0]), int(size[1])
    near = proj[2, 3]  # infinite reverse-Z: z_clip = near
    depth = -c[:, 2]  # distance in front of the eye along the view axis
    spans = []
    for axis, extent in ((0, w), (1, h)):
        u = c[:, axis]
        d = np.hypot(u, depth)
        inside = d <= r
        theta = np.arctan2(u, depth)
        alpha = np.arcsin(np.clip(r / np.where(d > 0, d, 1.0), 0.0, 1.0))
        lo_a, hi_a = theta - alpha, theta + alpha
        f = proj[axis, axis]
        lo = np.where(lo_a <= -np.pi / 2, -np.inf, f * np.tan(np.clip(lo_a, -np.pi / 2 + 1e-9, np.pi / 2 - 1e-9)))
        hi = np.where(hi_a >= np.pi / 2, np.inf, f * np.tan(np.clip(hi_a, -np.pi / 2 + 1e-9, np.pi / 2 - 1e-9)))
        lo = np.where(inside, -np.inf, lo)
        hi = np.where(inside, np.inf, hi)
        p0 = np.clip((np.clip(lo, -1e9, 1e9) + 1.0) * 0.5 * extent, 0.0, extent)
        p1 = np.clip((np.clip(hi, -1e9, 1e9) + 1.0) * 0.5 * extent, 0.0, extent)
        p0 = np.floor(p0 + 1e-6)
        p1 = np.ceil(p1 - 1e-6)
        spans.append(np.maximum(p1 - p0, 0.0))
    out = spans[0] * spans[1]
    behind = depth + r <= near  # entirely behind the near plane
    camera_inside = np.linalg.norm(c, axis=1) <= r
    out = np.where(camera_inside, float(w * h), np.where(behind, 0.0, out))
    return out.astype(np.int64)


def light_pixels(scene, size, volume_scale: float | None = None) -> np.ndarray:
    """Estimated pixels each light of ``scene`` shades at ``size`` (directional, then point, then spot).

    Directional lights cover the viewport (W·H). Point lights: the clipped screen rectangle of a
    sphere of radius ``range × volume_scale`` (the drawn light volume circumscribes the sphere of
    the light's range). Spot lights: the same for the sphere, centred half-way along the axis, around
    the cylinder that encloses the cone (length ``range``, radius ``range·tan(outer)``).
    """
    w, h = int(size[0]), int(size[1])
    k = _volume_scale() if volume_scale is None else float(volume_scale)
    lights = scene.lights
    cam = scene.camera
    view = cam.view_matrix()
    proj = cam.projection_matrix(w / h)
    nd = lights.counts["directional"]
    parts = [np.full(nd, w * h, np.int64)]
    pt = lights.point
    if len(pt["range"]):
        cv = (view[:3, :3] @ pt["position"].T).T + view[:3, 3]
        parts.append(sphere_screen_pixels(cv, pt["range"] * k, proj, size))
    sp = lights.spot
    if len(sp["range"]):
        centre, radius = spot_spheres(sp)
        cv = (view[:3, :3] @ centre.T).T + view[:3, 3]
        parts.append(sphere_screen_pixels(cv, radius, proj, size))
    return np.concatenate(parts) if parts else np.zeros(0, np.int64)


def _screen_space_resolution(scene, what: str):
    """The resolution the scene's SSAO or SSGI (``what``) runs at, None where it is off."""
    from .passes.ssao import SSAOOptions, with_overrides
    from .passes.ssgi import SSGIOptions

    o = with_overrides((SSAOOptions if what == "ssao" else SSGIOptions)(), getattr(scene, f"{what}_options", {}), what)
    return o.resolution if o.enabled else None


def screen_space_steps(renderer: str, scene) -> tuple:
    """The traffic steps SSAO and SSGI add to ``renderer``'s frame where ``scene`` turns them on
    (``scene.ssao_options`` / ``ssgi_options``; the bench's renderers have their own options at the
    defaults). Each target a draw reads counts once per pixel, however many texels its samples
    touch (their neighbourhoods are what caches hold)."""
    from .passes.ssao import SSAOOptions, with_overrides
    from .passes.ssgi import ALBEDO_OF, SSGIOptions

    base = renderer.split("/")[0]
    hdr = {"lightprepass": "material.hdr", "deferred": "deferred.hdr", "forward": "forward.hdr"}.get(base)
    if hdr is None:
        return ()
    depth = "forward.depth" if base == "forward" else "geometry.depth"
    steps = []
    for what, options, raw, blur, out in (("ssao", SSAOOptions, "ssao.raw", "ssao.blur", "ssao.ao"),
                                          ("ssgi", SSGIOptions, "ssgi.raw", "ssgi.blur", "ssgi.gi")):
        o = with_overrides(options(), getattr(scene, f"{what}_options", {}), what)
        if not o.enabled:
            continue
        normals = f"{what}.normals"
        grid, src = ("frame", depth) if o.resolution == "full" else ("half", f"{what}.half_depth")
        result = out if o.resolution == "full" else f"{what}.lowres"
        if o.resolution == "half":  # the half grid's depths: every 2×2 block's first pixel
            steps.append(Step(f"{what} half depth", "half", (depth,), (src,)))
        steps.append(Step(f"{what} normals", grid, (src,), (normals,)))
        gather = (src, normals, hdr) if what == "ssgi" else (src, normals)
        steps.append(Step(f"{what} gather", grid, gather, (raw,)))
        if o.blur:
            steps += [Step(f"{what} blur x", grid, (src, normals, raw), (blur,)),
                      Step(f"{what} blur y", grid, (src, normals, blur), (result,))]
        else:
            steps.append(Step(f"{what} power", grid, (src, raw), (result,)))
        if o.resolution == "half":  # each pixel: its depth, and the half texels' around it
            steps.append(Step(f"{what} upsample", "frame", (depth, src, normals, result), (out,)))
        if what == "ssao":
            steps.append(Step("ambient occlusion read", "frame", ("ssao.ao",), ()))
        else:
            albedo = ALBEDO_OF[hdr]
            if base != "deferred":  # the shading pass writes its albedo for it
                steps.append(Step("albedo", "frame", (), (albedo,)))
            steps.append(Step("ssgi composite", "frame", (depth, hdr, albedo, out), ("ssgi.hdr",)))
    return tuple(steps)


def bytes_estimate(renderer: str, scene, size, volume_scale: float | None = None) -> dict | None:
    """ESTIMATED bytes of render targets written and read in one frame of ``renderer``.

    Formula, for W×H pixels, L = Σ over lights of the pixels each light covers (:func:`light_pixels`:
    W·H per directional light, the clipped bounding rectangle of each point/spot light volume — an
    upper bound) and B(t) = bytes per texel of target t (frame.resources.TARGETS / FORMAT_INFO)::

        written = Σ_steps  P(step) · Σ_{t ∈ writes} B(t)
        read    = Σ_steps  P(step) · Σ_{t ∈ reads}  B(t)
        P(step) = W·H for per-frame steps, ⌈W/2⌉·⌈H/2⌉ for steps on the half grid, L for per-light steps

    With today's formats (depth32float 4 B, normals rgba16uint 8 B, rgba16float 8 B, rgba8unorm 4 B)
    that is, per frame:

    * lightprepass, light volumes: written = W·H·(4+8 + 8 + 8 + 4) + L·8 = 32·W·H + 8·L,
      read = W·H·(4+8+8 + 8 + 4) + L·(4+8+8) = 32·W·H + 20·L
      (geometry writes depth + normals; the light buffer is cleared; material reads depth, normals
      (the instance slot of its screen-space resolve) and the light buffer and writes HDR; output reads HDR and writes colour; the readback reads colour; each
      light pixel reads depth and normals and read-modify-writes the rgba16f light buffer)
    * lightprepass, tiled culling (``renderer="lightprepass/tiled"``, what the bench uses when
      the frame's ``light_path`` is "tiled"): written = W·H·(4+8 + 8 + 8 + 8 + 4) = 40·W·H,
      read = W·H·(4+8 + 4+8 + 4+8+8 + 8 + 4) = 56·W·H, independent of L (the cull and the shade each
      read depth and normals; the shade sums every light of a pixel in registers and stores once)
    * deferred: written = W·H·(4+8+8+8+8 + 8 + 4) + L·8 = 48·W·H + 8·L,
      read = W·H·(4+8+8 + 8 + 4) + L·(4+8+8+8 + 8) = 32·W·H + 36·L
      (G-buffer: depth, normals, albedo, specular, emissive; the ambient composition reads depth,
      albedo and emissive and writes the HDR target; each light pixel reads depth, normals, albedo
      and specular and read-modify-writes the rgba16f HDR target)
    * forward: written = W·H·(4 + 8 + 4) = 16·W·H, read = W·H·(4 + 8 + 4) = 16·W·H; lights add
      0 target bytes (the light loop reads storage buffers only)

    SSAO and SSGI, where the scene turns them on, add :func:`screen_space_steps`.

    Ignored: overdraw, depth-test rejection inside a light's rectangle, MSAA, caches, compression,
    storage/vertex/uniform buffers. Returns None for a renderer the table does not describe.
    """
    steps = TRAFFIC.get(renderer)
    if steps is None:
        return None
    steps = steps + screen_space_steps(renderer, scene)
    w, h = int(size[0]), int(size[1])
    lp = light_pixels(scene, size, volume_scale)
    total_light = int(lp.sum())
    lights = scene.lights
    shadowed = np.concatenate([lights.directional["shadows"], lights.point["shadows"], lights.spot["shadows"]])
    written = read = 0
    per_step = {}
    for s in steps:
        px = {"frame": w * h, "half": -(-w // 2) * -(-h // 2),
              "shadowed": int(lp[shadowed].sum())}.get(s.per, total_light)
        sw = px * sum(target_bytes(t) for t in s.writes)
        sr = px * sum(target_bytes(t) for t in s.reads)
        written += sw
        read += sr
        acc = per_step.setdefault(s.name, [0, 0])
        acc[0] += sw
        acc[1] += sr
    return {"written": int(written), "read": int(read), "light_pixels": total_light,
            "steps": {k: {"written": int(v[0]), "read": int(v[1])} for k, v in per_step.items()}}


# -- timing ------------------------------------------------------------------------------------
def time_frames(frame, frames: int, warmup: int):
    """Call ``frame()`` ``warmup`` times untimed, then ``frames`` times timed.

    Returns (wall seconds list, thread-CPU seconds list, list of frame() results).
    """
    for _ in range(warmup):
        frame()
    wall, cpu, results = [], [], []
    for _ in range(frames):
        t0, c0 = time.perf_counter(), time.thread_time()
        res = frame()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        results.append(res)
    return wall, cpu, results


def time_rounds(frames_fns, frames: int, warmup: int):
    """``time_frames`` for several frame functions at once, interleaved: ``warmup`` untimed rounds,
    then ``frames`` timed rounds, each calling every function once, in order.

    Returns one (wall seconds list, thread-CPU seconds list, results list) per function.
    """
    for _ in range(warmup):
        for frame in frames_fns:
            frame()
    out = [([], [], []) for _ in frames_fns]
    for _ in range(frames):
        for frame, (wall, cpu, results) in zip(frames_fns, out):
            t0, c0 = time.perf_counter(), time.thread_time()
            res = frame()
            wall.append(time.perf_counter() - t0)
            cpu.append(time.thread_time() - c0)
            results.append(res)
    return out


def make_record(scene: str, renderer: str, n: int, wall, cpu, frames: int, adapter: str, peer, extra) -> dict:
    ok = bool(wall)
    return {
        "scene": scene,
        "renderer": renderer,
        "n": int(n),
        "median_ms": statistics.median(wall) * 1e3 if ok else None,
        "min_ms": min(wall) * 1e3 if ok else None,
        "max_ms": max(wall) * 1e3 if ok else None,
        "cpu_ms": statistics.median(cpu) * 1e3 if ok else None,
        "frames": int(frames) if ok else 0,  # timed frames (none where the measurement failed)
        "adapter": adapter,
        "peer": peer,
        "extra": extra,
    }


def make_renderer(name: str, gpu, timestamps: bool = True):
    """The renderer ``name`` on ``gpu``; ``timestamps``: per-pass GPU timestamp queries (used
    where the adapter has them)."""
    from .renderers import create_renderer

    return create_renderer(name, gpu=gpu, timestamps=timestamps)


def _shadow_stats(stats_list) -> dict | None:
    """The shadow cache's work over the timed frames (stats["shadows"]): updates (maps drawn:
    cascades + atlas tiles), reuses and evictions summed over the frames, and the last frame's
    lights with shadow tiles, tiles allocated and atlas occupancy. None without shadow passes."""
    per = [s.get("shadows") for s in stats_list]
    if not per or any(p is None for p in per):
        return None
    out = {k: int(sum(p.get(k, 0) for p in per)) for k in
           ("cascade_updates", "cascade_reuses", "tile_updates", "tile_reuses", "evictions")}
    out["updates"] = out["cascade_updates"] + out["tile_updates"]
    out["reuses"] = out["cascade_reuses"] + out["tile_reuses"]
    last = per[-1]
    out.update(lights=int(last.get("lights", 0)), tiles=int(last.get("tiles", 0)),
               atlas_used=float(last.get("atlas_used", 0.0)), frames=len(per))
    return out


def _median_gpu_ms(stats_list) -> dict | None:
    per = [s.get("gpu_ms") for s in stats_list]
    if not per or any(not p for p in per):
        return None
    names = list(dict.fromkeys(k for p in per for k in p))  # every pass any frame reported (0 where absent)
    return {k: statistics.median(p.get(k, 0.0) for p in per) for k in names}


@dataclass
class Job:
    """One scene instance to time: its label, count and the prepass Scene."""

    scene: str
    n: int
    build: object  # () -> Scene
    size: tuple


def _with_options(scene, pass_options):
    """``scene`` with the checked ``pass_options`` over its own (none: as it is)."""
    if pass_options:
        from .assets.scenefile import apply_pass_options

        apply_pass_options(scene, pass_options)
    return scene


def run_bench(scene: str = "lights", counts=None, renderers=None, size=DEFAULT_SIZE, frames: int = DEFAULT_FRAMES,
              warmup: int = DEFAULT_WARMUP, compare=(), adapter: str | None = None, log=print,
              scene_file=None, move: bool = False, interleave: bool = False, pass_options=None) -> list[dict]:
    """Run the benchmark; returns the JSON records (see :data:`RECORD_KEYS`).

    ``scene`` is a name of :data:`SCENES`; ``scene_file`` (a loaded SceneFile) times that scene
    instead, labelled ``scene`` (n = its light count). ``compare`` names peers of
    :mod:`prepass.peers`. ``log`` receives progress lines (None: silent). ``move``: every object's
    transform changes every frame (scenes in :data:`MOVERS`); the per-stage scene-system CPU time
    (transforms, cull, sort, pack+upload, plus the move itself) goes to ``extra["scene_cpu_ms"]``.
    ``interleave``: prepass's own measurements are timed in rounds — each round renders one frame
    of every (count, renderer) pair in turn, each pair with its own renderer — so a slow stretch
    of a shared machine slows every pair alike and their ratios hold (``extra["interleaved"]``;
    peers are still timed one after the other). ``pass_options``: {pass: {option: value}} put on
    every timed scene over its own (``scenefile.check_pass_options``, ``apply_pass_options``: what
    the CLI's ``--pass`` gives); the peers draw their own passes and take none.
    """
    from . import renderers as _renderers
    from .gpu.device import get_gpu

    RENDERERS = _renderers.RENDERERS

    log = log or (lambda *a, **k: None)
    renderers = tuple(renderers) if renderers else tuple(RENDERERS)
    for r in renderers:
        parse_names(r, tuple(RENDERERS), "renderer")
    if move and (scene_file is not None or scene not in MOVERS):
        only = ", ".join(MOVERS)
        raise ParameterError(f"--move works only with the scene{'s' if len(MOVERS) > 1 else ''} {only}, not {scene!r}")
    if frames < 1 or warmup < 0:
        raise ParameterError(f"frames must be ≥ 1 and warm-up ≥ 0, got {frames} and {warmup}")
    size = (int(size[0]), int(size[1]))
    if pass_options:
        from .assets.scenefile import check_pass_options

        pass_options = check_pass_options(pass_options, "pass_options")
    if scene_file is not None:
        sc = _with_options(scene_file.scene, pass_options)
        jobs = [Job(scene, len(sc.lights), lambda sc=sc: sc, size)]
        if getattr(scene_file, "msaa", 1) != 1:  # (the traffic estimate describes single-sampled frames)
            log(f"note: the bench draws 1 sample per pixel; the file's [render] msaa = {scene_file.msaa} is not used")
    else:
        counts = SCENES[scene] if counts is None else tuple(counts)
        for c in counts:
            _check_n(scene, c)
        jobs = [Job(scene, c, lambda c=c: _with_options(bench_scene(scene, c), pass_options), size) for c in counts]
    from .peers import MOVING_PEERS, get_peer, parse_peers

    compare = parse_peers(",".join(compare)) if compare else ()  # ParameterError when unknown / not installed
    still = [p for p in compare if p not in MOVING_PEERS]
    if move and still:
        raise ParameterError(f"--move: {', '.join(still)} cannot move objects from frame to frame (only "
                             f"{', '.join(MOVING_PEERS)} can): leave {'it' if len(still) == 1 else 'them'} out of --compare")

    gpu = get_gpu(adapter)
    adapter_str = gpu.describe()
    peers = [get_peer(p, dict(gpu.adapter.info)) for p in compare]
    log(f"adapter: {adapter_str}")
    ts = "timestamp-query" in gpu.features
    log(f"size {size[0]}x{size[1]}, {frames} timed frames after {warmup} warm-up, readback included"
        f"{'' if ts else '; adapter has no timestamp-query'}"
        f"{'; interleaved: one frame of every count and renderer per round' if interleave else ''}")
    if frames < 5 or warmup < 1:
        log("note: " + "; ".join(
            ([f"{frames} timed frame{'s' if frames != 1 else ''}: a median of fewer than 5 is noisy (use --frames 5 "
              "or more)"] if frames < 5 else [])
            + (["no warm-up frame: the first timed frame compiles the pipelines (use --warmup 1 or more)"]
               if warmup < 1 else [])))
    if pass_options:
        log("pass options: " + ", ".join(f"{p}.{o}={v!r}" for p, opts in pass_options.items() for o, v in opts.items())
            + (" (prepass only: the peers draw their own passes)" if peers else ""))
    # frames are timed uninstrumented; the per-pass GPU times come from as many frames of a twin
    # renderer with timestamp queries, rendered after them (on lavapipe the queries add 4–13 ms to a
    # frame, an observer effect the peers do not pay)
    twins = {}

    def instrumented(rname):
        if ts and rname not in twins:
            twins[rname] = make_renderer(rname, gpu, timestamps=True)
        return twins.get(rname)

    def measurement(job, sc, rname, plain):
        """One (count, renderer) pair: its frame function and the per-stage CPU times it records."""
        stage_ms = []
        counter = iter(range(10 ** 9))

        def make_frame(r, record_stages):
            if not move:
                return lambda: r.render(sc, size, ("color",))

            def frame():
                t0 = time.thread_time()
                MOVERS[scene](sc, next(counter))
                moved = (time.thread_time() - t0) * 1e3
                res = r.render(sc, size, ("color",))
                if record_stages:
                    stage_ms.append(dict(r.data.cpu_ms, move=moved))
                return res
            return frame
        return make_frame(plain, True), make_frame, stage_ms

    def record(job, sc, rname, timed, make_frame, stage_ms):
        wall, cpu, results = timed
        stats = [res.stats for res in results]
        gpu_stats = stats
        twin = instrumented(rname)
        if twin is not None:
            gpu_stats = [res.stats for res in time_frames(make_frame(twin, False), frames, warmup)[2]]
        light_path = stats[-1].get("light_path")
        est = bytes_estimate(f"{rname}/tiled" if light_path == "tiled" else rname, sc, size)
        extra = {
            "size": list(size),
            "warmup": warmup,
            "gpu_ms": _median_gpu_ms(gpu_stats),
            "bytes_written": est["written"] if est else None,
            "bytes_read": est["read"] if est else None,
            "light_pixels": est["light_pixels"] if est else None,
            "light_path": light_path,
            "ssao": bool((getattr(sc, "ssao_options", None) or {}).get("enabled", False)),
            "ssgi": bool((getattr(sc, "ssgi_options", None) or {}).get("enabled", False)),
            # the grid each ran on ("full" / "half"), None where off
            **{f"{w}_resolution": _screen_space_resolution(sc, w) for w in ("ssao", "ssgi")},
            "tiled_cull": stats[-1].get("tiled_cull") if light_path == "tiled" else None,
            "draw_calls": stats[-1].get("draw_calls"),
            "passes": stats[-1].get("passes"),
            "objects": int(sc.object_count),
            "lights": dict(sc.lights.counts),
            "shadows": _shadow_stats(stats),
            "interleaved": interleave,
            # given to the bench (--pass), over the scene's own (each record its own copy)
            "pass_options": {k: dict(v) for k, v in (pass_options or {}).items()},
            "frame_ms": [round(w * 1e3, 3) for w in wall],  # in the order timed (round by round when interleaved)
            "error": None,
        }
        if move and stage_ms:
            timed_stages = stage_ms[-frames:]
            keys = ("move", "transforms", "cull", "sort", "pack+upload")
            med = {k: statistics.median(s[k] for s in timed_stages) for k in keys}
            med["total"] = statistics.median(sum(s[k] for k in keys) for s in timed_stages)
            extra["scene_cpu_ms"] = med
        rec = make_record(job.scene, rname, job.n, wall, cpu, frames, adapter_str, None, extra)
        log(_progress(rec))
        return rec

    def time_peers(job, sc):
        out = []
        for peer in peers:
            counter = iter(range(10 ** 9))
            mover = (lambda sc=sc, counter=counter: MOVERS[scene](sc, next(counter))) if move else None
            rec = peer.measure(job.scene, job.n, sc, size, frames, warmup, mover=mover)
            out.append(rec)
            log(_progress(rec))
        return out

    records: list[dict] = []
    if interleave:
        # every pair its own renderer (caches and targets stay its own), all of them timed round by round
        pairs = []
        for job in jobs:
            sc = job.build()
            for rname in renderers:
                pairs.append((job, sc, rname) + measurement(job, sc, rname, make_renderer(rname, gpu, timestamps=False)))
        timed = time_rounds([p[3] for p in pairs], frames, warmup)
        records += [record(job, sc, rname, t, make_frame, stages)
                    for (job, sc, rname, _, make_frame, stages), t in zip(pairs, timed)]
        for job in jobs:  # the peers after, one measurement after the other, on a scene of their own
            records += time_peers(job, job.build())
    else:
        plain = {}
        for job in jobs:
            sc = job.build()
            for rname in renderers:
                if rname not in plain:
                    plain[rname] = make_renderer(rname, gpu, timestamps=False)
                frame, make_frame, stages = measurement(job, sc, rname, plain[rname])
                records.append(record(job, sc, rname, time_frames(frame, frames, warmup), make_frame, stages))
            records += time_peers(job, sc)
    for peer in peers:
        peer.close()
    return records


def _progress(rec) -> str:
    who = rec["renderer"] + (" (peer)" if rec["peer"] else "")
    if rec["median_ms"] is None:
        return f"  {rec['scene']} n={rec['n']} {who}: FAILED: {(rec['extra'] or {}).get('error')}"
    return f"  {rec['scene']} n={rec['n']} {who}: {rec['median_ms']:.1f} ms"


# -- output ------------------------------------------------------------------------------------
def _fmt(x, spec=".1f", none="—") -> str:
    return none if x is None else format(x, spec)


def _bytes(x: int) -> str:
    for unit, scale in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if x >= scale:
            return f"{x / scale:.3g}{unit}"
    return f"{x}"


def format_table(records: list[dict]) -> str:
    """The terminal table: times, CPU, GPU per pass, bytes estimate and ratios prepass/peer."""
    lines = []
    mine = [r for r in records if r["peer"] is None]
    if mine:  # (also on stderr with the progress; the table alone must say what it ran on)
        lines.append(f"adapter: {mine[0]['adapter']}")
    hdr = (f"{'scene':<10} {'renderer':<13} {'n':>6} {'median ms':>10} {'min–max ms':>17} {'cpu ms':>8} "
           f"{'GPU ms':>8} {'est. bytes w/r':>15}")
    lines.append(hdr)
    lines.append("-" * len(hdr))
    for r in records:
        ex = r.get("extra") or {}
        gpu = ex.get("gpu_ms")
        gpu_s = _fmt(sum(gpu.values())) if gpu else ("n/a" if r["peer"] is None else "—")
        bw, br = ex.get("bytes_written"), ex.get("bytes_read")
        mb = f"{_bytes(bw)}/{_bytes(br)}" if bw is not None and br is not None else "—"
        if r["median_ms"] is None:
            mm = "FAILED"
            lines.append(f"{r['scene']:<10} {r['renderer']:<13} {r['n']:>6} {mm:>10}  {str(ex.get('error'))[:70]}")
            continue
        rng = f"{r['min_ms']:.1f}–{r['max_ms']:.1f}"
        lines.append(f"{r['scene']:<10} {r['renderer']:<13} {r['n']:>6} {r['median_ms']:>10.1f} {rng:>17} "
                     f"{r['cpu_ms']:>8.1f} {gpu_s:>8} {mb:>15}")
    own = [r for r in records if r["peer"] is None]
    if own:
        lines.append("")
        if all((r.get("extra") or {}).get("gpu_ms") is None for r in own):
            lines.append("GPU ms per pass: n/a (adapter has no timestamp-query, or the renderer has no timestamps)")
        else:
            lines.append("GPU ms per pass (median):")
            for r in own:
                g = (r.get("extra") or {}).get("gpu_ms")
                body = ", ".join(f"{k} {v:.2f}" for k, v in g.items()) if g else "n/a (adapter has no timestamp-query)"
                path = (r.get("extra") or {}).get("light_path")
                lines.append(f"  {r['scene']} {r['renderer']} n={r['n']}: {body}" + (f" (lights: {path})" if path else ""))
    shadowed = [r for r in own if ((r.get("extra") or {}).get("shadows") or {}).get("updates", 0)
                + ((r.get("extra") or {}).get("shadows") or {}).get("reuses", 0) > 0]
    if shadowed:
        lines.append("")
        lines.append("shadow maps over the timed frames (updates: maps drawn; reuses: maps used as cached):")
        for r in shadowed:
            sh = r["extra"]["shadows"]
            lines.append(f"  {r['scene']} {r['renderer']} n={r['n']}: {sh['updates']} updates ({sh['cascade_updates']} "
                         f"cascades, {sh['tile_updates']} tiles), {sh['reuses']} reuses, {sh['evictions']} evictions; "
                         f"{sh['lights']} lights in {sh['tiles']} tiles, atlas {sh['atlas_used']:.0%} used")
    moving = [r for r in own if (r.get("extra") or {}).get("scene_cpu_ms")]
    if moving:
        lines.append("")
        lines.append("scene-system CPU ms per frame, every object moving (median):")
        for r in moving:
            c = r["extra"]["scene_cpu_ms"]
            body = ", ".join(f"{k} {c[k]:.2f}" for k in ("move", "transforms", "cull", "sort", "pack+upload"))
            lines.append(f"  {r['scene']} {r['renderer']} n={r['n']}: {body}; total {c['total']:.2f}")
    scaling = scaling_lines(own)
    if scaling:
        lines.append("")
        lines += scaling
    peers = [r for r in records if r["peer"] is not None]
    if peers:
        lines.append("")
        for name in dict.fromkeys(r["peer"] for r in peers):
            ad = next((r["adapter"] for r in peers if r["peer"] == name), "?")
            lines.append(f"peer {name}: {ad}")
        lines.append("ratio prepass/peer (median frame time; < 1 means prepass is faster):")
        for p in peers:
            mine = [r for r in own if r["scene"] == p["scene"] and r["n"] == p["n"]]
            if p["median_ms"] is None:
                lines.append(f"  {p['scene']} n={p['n']} vs {p['peer']}: peer failed")
                continue
            body = ", ".join(f"{m['renderer']} {m['median_ms'] / p['median_ms']:.2f}×" for m in mine
                             if m["median_ms"] is not None)
            dropped = list((p.get("extra") or {}).get("unsupported") or [])
            used, full = (p.get("extra") or {}).get("lights_used"), (p.get("extra") or {}).get("lights")
            if used and full and sum(used.values()) < sum(full.values()):  # pyrender's 4 lights per type
                dropped.append(f"{sum(full.values()) - sum(used.values())} of the {sum(full.values())} lights")
            caveat = f" (the peer drew it without {', '.join(dropped)}: not the same work)" if dropped else ""
            lines.append(f"  {p['scene']} n={p['n']} vs {p['peer']}: {body}{caveat}")
    return "\n".join(lines)


def scaling_lines(records: list[dict]) -> list[str]:
    """For interleaved measurements: each renderer's frame time at every count against its first
    count — the ratio of the medians, of the minimums, and the median of the per-round ratios
    (frame i of one count over frame i of the other, rendered in the same round)."""
    inter = [r for r in records if (r.get("extra") or {}).get("interleaved") and r["median_ms"] is not None]
    out = []
    for (scene, rname) in dict.fromkeys((r["scene"], r["renderer"]) for r in inter):
        mine = [r for r in inter if r["scene"] == scene and r["renderer"] == rname]
        ref = mine[0]
        for r in mine[1:]:
            pairs = list(zip(r["extra"]["frame_ms"], ref["extra"]["frame_ms"]))
            if len(r["extra"]["frame_ms"]) != len(ref["extra"]["frame_ms"]) or not all(b > 0 for _a, b in pairs):
                continue  # not rounds of one run
            rounds = [a / b for a, b in pairs]
            out.append(f"  {scene} {rname} n={r['n']} vs n={ref['n']}: medians {r['median_ms'] / ref['median_ms']:.2f}×, "
                       f"minimums {r['min_ms'] / ref['min_ms']:.2f}×, per round {statistics.median(rounds):.2f}×")
    return ["scaling, interleaved rounds (frame time against the first count):"] + out if out else []


def check_output(path, suffix: str | None, option: str) -> Path | None:
    """Validate an output path before any work: right extension, an existing folder, not a folder."""
    from .assets.images import check_writable

    if path is None:
        return None
    check_writable(str(path), option)  # a str: before Path() drops a trailing slash
    p = Path(path)  # as given (a link is written through when the file is: atomic_path)
    if suffix and p.suffix.lower() != suffix:
        raise ParameterError(f"{option} {str(p)!r}: the file name must end in {suffix}")
    return p


def write_json(records: list[dict], path) -> None:
    """The records as JSON, written whole or not at all (a temporary file moved into place)."""
    from .assets.images import atomic_path

    text = json.dumps(records, indent=2, allow_nan=False) + "\n"
    with atomic_path(path, "--json") as tmp:
        Path(tmp).write_text(text)


def have_matplotlib() -> bool:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def write_plot(records: list[dict], path, title: str | None = None) -> bool:
    """Frame time (median, min–max bars) vs n, log–log, one line per renderer and peer. Returns
    False (and writes nothing) when matplotlib is missing or no record has n > 0. Records with n = 0
    (which log axes cannot show) or no time are left out."""
    if not have_matplotlib() or not any(r["n"] > 0 for r in records):
        return False
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    series: dict[str, list] = {}
    for r in records:
        if r["median_ms"] is None or r["n"] <= 0:
            continue
        label = r["renderer"] if r["peer"] is None else f"{r['peer']} (peer)"
        series.setdefault(label, []).append(r)
    for label in list(series):  # say so where a peer shaded fewer lights than the scene has
        rs = series[label]
        used = [((r.get("extra") or {}).get("lights_used"), (r.get("extra") or {}).get("lights")) for r in rs]
        caps = {max(u.values()) for u, full in used if u and full and u != full}
        if caps:
            series[f"{label}, shades ≤ {max(caps)} lights/type"] = series.pop(label)
    scenes = sorted({r["scene"] for r in records})
    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    for label, rs in series.items():
        rs = sorted(rs, key=lambda r: r["n"])
        x = [r["n"] for r in rs]
        y = [r["median_ms"] for r in rs]
        err = [[r["median_ms"] - r["min_ms"] for r in rs], [r["max_ms"] - r["median_ms"] for r in rs]]
        ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=label,
                    linestyle="--" if rs[0]["peer"] else "-")
    failed = [r for r in records if r["median_ms"] is None and r["n"] > 0]
    for r in failed:
        ax.annotate(f"{r['renderer']} failed", xy=(r["n"], 0.0), xycoords=("data", "axes fraction"),
                    xytext=(0, 4), textcoords="offset points", fontsize=7, rotation=90, ha="center", va="bottom",
                    color="0.35")
    if series:
        from matplotlib.ticker import FuncFormatter, NullFormatter

        ax.set_xscale("log")
        ax.set_yscale("log")
        xs = sorted({r["n"] for rs in series.values() for r in rs})
        ax.set_xticks(xs)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        lo, hi = ax.get_ylim()
        narrow = hi < 10 * lo  # less than a decade: label every minor tick (else no label might show)
        ax.yaxis.set_minor_formatter(FuncFormatter(
            lambda v, _: f"{v:g}" if narrow or f"{v:.0e}"[0] in "25" else ""))
    xl = {"lights": "point lights", "objects": "objects (cubes)"}
    ax.set_xlabel(xl.get(scenes[0], "n (lights)") if len(scenes) == 1 else "n")
    ax.set_ylabel("frame time, ms (median, min–max)")
    adapters = sorted({r["adapter"] for r in records if r["peer"] is None})
    size = next(((r.get("extra") or {}).get("size") for r in records if (r.get("extra") or {}).get("size")), None)
    ax.set_title(title or (f"prepass bench {', '.join(scenes)}" + (f" {size[0]}x{size[1]}" if size else "")
                           + (f"\n{adapters[0]}" if adapters else "")), fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    if series:
        ax.legend(fontsize=8)
    fig.tight_layout()
    from .assets.images import atomic_path

    try:
        with atomic_path(Path(path), "--plot") as tmp:  # a full disk names the plot, and leaves nothing behind
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
    return True


__all__ = [
    "DEFAULT_FRAMES", "DEFAULT_SIZE", "DEFAULT_WARMUP", "FALLBACK_FORMATS", "RECORD_KEYS", "SCENES", "STABLE_KEYS",
    "TRAFFIC", "Step", "bench_scene", "bytes_estimate", "empty_scene", "format_table", "light_pixels",
    "lights_scene", "make_renderer", "objects_scene", "parse_counts", "run_bench", "sphere_screen_pixels",
    "scaling_lines", "time_frames", "time_rounds", "write_json", "write_plot",
]
