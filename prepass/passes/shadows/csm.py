"""Cascaded shadow maps for directional lights (DESIGN §5): stable under camera motion and rotation.

Splits (the *practical* scheme, Zhang et al. 2006): between the camera's near plane n and the
shadow distance f, cascade boundary i of N is

    d_i = λ · n·(f/n)^(i/N) + (1 − λ) · (n + (f − n)·i/N)

(λ = 1 logarithmic, λ = 0 uniform). Cascade i covers the view-frustum slice [d_i, d_{i+1}].

Fitting, so that nothing shimmers:

* each slice is enclosed by its **minimal bounding sphere** (centre on the view axis). Its radius
  depends only on the split distances and the field of view, never on the camera's orientation,
  so rotating the camera leaves every cascade's size — and so its texel size — unchanged;
* the orthographic light box of cascade i is a square of half-width H = R / (1 − 2k/res)
  around the sphere (k = PCF radius + normal offset + 4 texels of margin), in a light frame whose
  orientation depends only on the light direction; its centre is **snapped to whole texels**
  (texel = 2H / res) in that frame. Moving the camera moves the box in whole-texel steps, so the
  light-space texel grid stays where it is and a static caster rasterizes to the same texels;
* the depth range of every box is the extent along the light of the objects over the light's
  cascade squares (with hysteresis: it changes when an object leaves it, or when it is more than
  twice as deep as needed), so the stored depths do not depend on the camera either.

Selection (the shader, passes/shadow_lookup.wgsl): the first cascade whose sphere — centred on
the snapped centre, radius R + texel so that it still contains the slice — contains the pixel;
"lit" outside all of them. Optional blending across the outer ``blend`` fraction of a sphere.

Caching: a cascade is drawn again only when its box moved (a whole-texel step), its depth range
changed, or an object that moved, changed (mesh, alpha test), was added or was removed since the
last frame overlaps its box (SceneData.moved_spheres); ``cache=False`` draws every cascade every
frame.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from ...checks import is_integer, real_number
from ...errors import ParameterError
from ...frame.base import RenderPass
from ...frame.uniforms import gpu_matrix
from ...scene.spatial import frustum_planes, stack_planes
from .projections import spheres_in_frusta
from .resources import (
    CASCADE_FLOATS, G_CSM, G_CSM_BIAS, MAX_CASCADES, MAX_DIRECTIONAL, Tile, TileRenderer,
)


@dataclass
class CascadeOptions:
    enabled: bool = True  # draw cascades for directional lights with shadows (up to 4 lights)
    cascades: int = 4  # cascades per light, 1–4
    resolution: int = 2048  # texels per side of each cascade, 64–8192
    cascade_lambda: float = 0.75  # split scheme: 0 uniform … 1 logarithmic
    max_distance: float = 50.0  # shadow distance from the camera (m), > near
    blend: float = 0.1  # outer fraction of each cascade sphere blended into the next, 0 (off) … 0.5
    pcf_radius: int = 1  # PCF over (2r+1)² texels ((2r)² bilinear taps; 0: one), 0–3
    depth_bias: float = 1.0  # constant bias towards the light, texels, 0–16
    slope_bias: float = 1.5  # bias towards the light per unit tan(angle of incidence), texels, 0–16
    normal_offset: float = 1.0  # lookup moved along the surface normal, texels, 0–16
    cache: bool = True  # False: every cascade is drawn again every frame

    def validate(self):
        _bool(self.enabled, "enabled")
        _bool(self.cache, "cache")
        _int_in(self.cascades, 1, MAX_CASCADES, "cascades")
        _int_in(self.resolution, 64, 8192, "resolution")
        _int_in(self.pcf_radius, 0, 3, "pcf_radius")
        _float_in(self.cascade_lambda, 0.0, 1.0, "cascade_lambda")
        _float_in(self.blend, 0.0, 0.5, "blend")
        m = self.max_distance
        if isinstance(m, bool) or not isinstance(m, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(real_number(m)) and 0 < m <= MAX_SHADOW_DISTANCE):
            # (past ~1e14 m the cascades' orthographic scale underflows the clip planes)
            raise ParameterError(f"max_distance must be a number in (0, {MAX_SHADOW_DISTANCE:g}] (metres), got {m!r}")
        for k in ("depth_bias", "slope_bias", "normal_offset"):
            _float_in(getattr(self, k), 0.0, 16.0, k)


def _int_in(v, lo, hi, name):
    if not is_integer(v) or not lo <= v <= hi:
        raise ParameterError(f"{name} must be an integer in {lo}..{hi}, got {v!r}")


def _bool(v, name):
    if not isinstance(v, (bool, np.bool_)):
        raise ParameterError(f"{name} must be true or false, got {v!r}")


def _float_in(v, lo, hi, name):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (lo <= v <= hi):
        raise ParameterError(f"{name} must be in [{lo:g}, {hi:g}], got {v!r}")


#: the farthest the cascades reach (m)
MAX_SHADOW_DISTANCE = 1e9

#: the passes ``scene.lights.shadow_options`` may override
SHADOW_PASSES = ("csm", "shadow_atlas")


def effective_options(pass_, overrides):
    """The pass's options with a scene's overrides (``scene.lights.shadow_options``: {pass name: {…}})."""
    if overrides is not None and not isinstance(overrides, dict):
        raise ParameterError(f"scene.lights.shadow_options must be a dict of {{pass name: {{option: value}}}} "
                             f"(passes {', '.join(SHADOW_PASSES)}), got {type(overrides).__name__}")
    for k, v in (overrides or {}).items():
        if k in SHADOW_PASSES and v is not None and not isinstance(v, dict):
            raise ParameterError(f"scene.lights.shadow_options[{k!r}] must be a dict of options, got {type(v).__name__}")
    unknown = sorted(str(k) for k in (overrides or {}) if k not in SHADOW_PASSES)
    if unknown:
        raise ParameterError(f"shadow options name unknown passes {unknown}; the shadow passes are "
                             f"{', '.join(SHADOW_PASSES)}")
    over = (overrides or {}).get(pass_.name)
    if not over:
        return pass_.options
    names = [f.name for f in fields(pass_.options)]
    unknown = sorted(str(k) for k in over if k not in names)
    if unknown:  # (Python's own "unexpected keyword argument" named the dataclass, not the option)
        raise ParameterError(f"scene.lights.shadow_options[{pass_.name!r}]: unknown option(s) {', '.join(unknown)}; "
                             f"the options are {', '.join(names)}")
    opts = replace(pass_.options, **over)
    opts.validate()
    return opts


# -- the maths ----------------------------------------------------------------------------------------
def cascade_splits(near: float, far: float, count: int, lam: float) -> np.ndarray:
    """(count + 1,) split distances: the practical blend of logarithmic and uniform splits."""
    i = np.arange(count + 1) / count
    log = near * (far / near) ** i
    uni = near + (far - near) * i
    d = lam * log + (1.0 - lam) * uni
    d[0], d[-1] = near, far
    return d


def slice_sphere(d0: float, d1: float, tan_x: float, tan_y: float) -> tuple[float, float]:
    """Minimal sphere around the view-frustum slice between distances d0 < d1 along the view axis:
    (distance of its centre along the axis, radius). With k² = tan_x² + tan_y² the corners of the
    slice's faces lie at radii d·k; the centre where both rings are equidistant is
    z = (d0 + d1)(1 + k²)/2, clamped to d1 (then the far ring alone bounds the sphere)."""
    k2 = tan_x * tan_x + tan_y * tan_y
    z = 0.5 * (d0 + d1) * (1.0 + k2)
    if z >= d1:
        return d1, d1 * np.sqrt(k2)
    return z, float(np.sqrt((z - d0) ** 2 + d0 * d0 * k2))


def light_rotation(direction) -> np.ndarray:
    """(3, 3) rows x, y, z of the light frame of a directional light: z is the direction of
    travel; x, y are fixed by the direction alone (x ⊥ world up), so the frame never follows the
    camera."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.99 else np.array([0.0, 0.0, 1.0])
    x = np.cross(up, d)
    x /= np.linalg.norm(x)
    y = np.cross(d, x)
    return np.stack([x, y, d])


def margin_texels(opts) -> float:
    """Texels between a cascade's selection sphere and the edge of its map."""
    return opts.pcf_radius + opts.normal_offset + 4.0


@dataclass
class CascadeFit:
    """One cascade of one light (world space, float64)."""

    light: int  # index among the directional lights with cascades (packed order)
    cascade: int
    slot: int  # index into ShadowGlobals.cascades: light · MAX_CASCADES + cascade
    layer: int  # texture layer: light · cascades + cascade
    rotation: np.ndarray  # (3, 3) light frame rows
    centre: np.ndarray  # snapped centre in the light frame (x, y on the texel grid; z unsnapped)
    grid: np.ndarray  # the snapped centre in whole texels (x, y), integers
    radius: float  # slice sphere radius R
    half_width: float  # H: the map spans centre ± H
    texel: float  # 2H / resolution
    z_range: tuple  # (z_near, z_far) along the light, metres
    matrix: np.ndarray  # world → light clip (orthographic)
    sphere_world: np.ndarray  # selection sphere centre (world)
    select_radius: float  # R + texel
    split: tuple  # (d_i, d_{i+1})


def fit_cascades(view: np.ndarray, proj: np.ndarray, direction, opts, z_range, light: int = 0) -> list:
    """The cascades of one directional light for camera ``view``/``proj`` (see the module docstring)."""
    inv_view = np.linalg.inv(view)
    cam = inv_view[:3, 3]
    forward = -inv_view[:3, 2]
    forward = forward / np.linalg.norm(forward)
    tan_x, tan_y = 1.0 / proj[0, 0], 1.0 / proj[1, 1]
    near = float(proj[2, 3])
    far = max(float(opts.max_distance), near * 1.001)
    splits = cascade_splits(near, far, opts.cascades, opts.cascade_lambda)
    rot = light_rotation(direction)
    z0, z1 = z_range
    res = opts.resolution
    k = margin_texels(opts)
    fits = []
    for i in range(opts.cascades):
        zc, radius = slice_sphere(splits[i], splits[i + 1], tan_x, tan_y)
        half = radius / (1.0 - 2.0 * k / res)
        texel = 2.0 * half / res
        c_l = rot @ (cam + forward * zc)
        grid = np.round(c_l[:2] / texel)
        centre = np.array([grid[0] * texel, grid[1] * texel, c_l[2]])
        m = np.eye(4)
        m[:3, :3] = rot
        ortho = np.zeros((4, 4))
        ortho[0, 0] = ortho[1, 1] = 1.0 / half
        ortho[0, 3] = -centre[0] / half
        ortho[1, 3] = -centre[1] / half
        ortho[2, 2] = -1.0 / (z1 - z0)  # depth = (z1 − z)/(z1 − z0): 1 nearest the light
        ortho[2, 3] = z1 / (z1 - z0)
        ortho[3, 3] = 1.0
        fits.append(CascadeFit(light, i, light * MAX_CASCADES + i, light * opts.cascades + i, rot, centre,
                               grid.astype(np.int64), radius, half, texel, (z0, z1), ortho @ m, rot.T @ centre,
                               radius + texel, (float(splits[i]), float(splits[i + 1]))))
    return fits


def select_cascade_np(p_view: np.ndarray, spheres_view: np.ndarray) -> np.ndarray:
    """numpy evaluation of the shader's cascade selection: index of the first sphere (centre xyz,
    radius² w; view space) with |p − c|² < r², −1 outside all. ``p_view`` (…, 3)."""
    p = np.asarray(p_view, np.float64)
    out = np.full(p.shape[:-1], -1, np.int64)
    for i in range(len(spheres_view) - 1, -1, -1):  # earlier spheres win
        c = spheres_view[i]
        inside = ((p - c[:3]) ** 2).sum(-1) < c[3]
        out = np.where(inside, i, out)
    return out


class CascadedShadowPass(RenderPass):
    """Cascaded shadow maps of the directional lights with ``shadows`` (the first four)."""

    name = "csm"
    shader = "passes/shadow_depth.wgsl"
    Options = CascadeOptions
    reads: dict = {}
    writes: tuple = ()

    def __init__(self, **options):
        super().__init__(**options)
        self._keys: dict = {}  # layer → fit key of what the layer holds
        self._renderer = None
        self._z: dict = {}  # light → (z0, z1) with hysteresis
        self._epoch = None
        self.last_updated: list = []  # layers drawn by the last frame
        self.active = False  # this frame has cascades to draw or read (set by prepare)

    def prepare(self, scene, data) -> bool:
        """Whether this frame has directional lights with shadows (``active``); changes no targets."""
        opts = effective_options(self, scene.lights.shadow_options)
        active = bool(opts.enabled and scene.lights.shadowed("directional"))
        near = float(scene.camera.near)
        if active and opts.max_distance <= near:  # (found in review: no shadows, four cascades drawn)
            raise ParameterError(f"csm max_distance ({opts.max_distance:g} m) must be beyond the camera's near plane "
                                 f"({near:g} m): no pixel would be in a cascade; set a larger one (renderer.update(\"csm\", "
                                 f"max_distance=…), scene.lights.shadow_options, or a scene file's [render] shadow_distance)")
        self.active = active
        if not self.active:
            self._keys.clear()  # a frame without cascades sees no moves: redraw them all when they return
        return False

    def _z_range(self, light: int, rot: np.ndarray, data, squares: list) -> tuple:
        """The light-space depth range of the light's cascades: the extent along the light of the
        objects whose spheres reach a cascade's square (``squares``: fits, their xy centre and
        half width) — only those can cast or take a shadow there. Of every object, a 1 m sphere on the
        horizon stretched it to 6·10⁵ m and the floor shadowed itself (found in review). Kept while
        the new range lies inside it and it is at most twice as deep (a moving object does not
        redraw every frame)."""
        scene = data.scene
        lo = hi = None
        if scene.object_count:
            centres, radii = data.spatial.world_spheres
            lc = centres @ rot.T  # light space
            near = np.zeros(len(radii), bool)
            for f in squares:
                near |= (np.abs(lc[:, 0] - f.centre[0]) <= f.half_width + radii) & \
                        (np.abs(lc[:, 1] - f.centre[1]) <= f.half_width + radii)
            if near.any():
                z, r = lc[near, 2], radii[near]
                lo, hi = float((z - r).min()), float((z + r).max())
        if lo is None:  # nothing there: a range around the cascades
            last = squares[-1]
            lo, hi = float(last.centre[2] - last.half_width), float(last.centre[2] + last.half_width)
        old = self._z.get(light)
        if old is not None and old[0] <= lo and hi <= old[1] and (old[1] - old[0]) <= 2.0 * (hi - lo) + 1e-6:
            return old
        # (and at least a few float64 steps: 10²⁰ m from the origin, centre ± radius rounded to one
        # value and the depth scale divided by zero, found in review)
        pad = 0.05 * (hi - lo) + 0.05 + 8.0 * float(np.spacing(max(abs(lo), abs(hi))))
        new = (lo - pad, hi + pad)
        self._z[light] = new
        return new

    def execute(self, ctx, encoder) -> None:
        data = ctx.data
        opts = effective_options(self, data.shadow_options)
        lights = data.scene.lights.directional if data.scene is not None else None
        flags = lights.get("shadows") if lights is not None else None
        n = 0
        if opts.enabled and flags is not None and len(flags):
            n = min(int(np.count_nonzero(flags)), MAX_DIRECTIONAL)
        stats = ctx.stats["shadows"] = data.shadow_stats
        if n == 0:
            self._keys.clear()  # (as in prepare)
            res = data.shadow_resources(create=False)  # nothing to draw: allocate nothing
            if res is not None:
                res.set_u32(G_CSM, (0, 0, 0, 0))
                res.cascade_fits = []
                res.write_globals()
            return
        res = data.shadow_resources()
        order = data.light_order["directional"][:n]
        if self._epoch != data.shadow_epoch:  # another scene (objects added or removed: moved_spheres)
            self._keys.clear()
            self._z.clear()
            self._epoch = data.shadow_epoch
        if res.ensure_cascades(opts.resolution, n * opts.cascades):
            self._keys.clear()
        if self._renderer is None:
            self._renderer = TileRenderer(ctx.gpu, "csm")
        view, inv_view = data.view_matrix, np.linalg.inv(data.view_matrix)
        fits = []
        for j in range(n):
            d = lights["direction"][order[j]]
            squares = fit_cascades(view, data.proj_matrix, d, opts, (-1.0, 1.0), light=j)  # (xy: z-free)
            z = self._z_range(j, light_rotation(d), data, squares)
            fits.extend(fit_cascades(view, data.proj_matrix, d, opts, z, light=j))
        res.cascade_fits = fits
        # a layer this frame does not use (a light that stopped casting, fewer cascades) sees no
        # moves from now on: its key goes, so it is redrawn when it is used again
        used = {f.layer for f in fits}
        for layer in [k for k in self._keys if k not in used]:
            del self._keys[layer]
        # padded: a cascade whose depth range dwarfs its width loses its depth planes (found in
        # review: a 10¹⁸ m sphere with cascade_lambda 1 had mixed 5 and 6 planes, and np.stack raised)
        planes = stack_planes([frustum_planes(f.matrix) for f in fits])
        moved = data.moved_spheres()
        hit = spheres_in_frusta(planes, *moved).any(axis=1) if moved is not None else np.ones(len(fits), bool)
        tiles, updated = [], []
        for f, p, h in zip(fits, planes, hit):
            key = (f.light, f.cascade, f.grid.tobytes(), f.half_width, f.z_range, f.rotation.tobytes(),
                   opts.resolution)
            redraw = getattr(data, "redrawing", False)  # the frame drawn again (auto-exposure): drawn
            if (not opts.cache and not redraw) or h or self._keys.get(f.layer) != key:
                tiles.append(Tile(res.layer_views[f.layer], (0, 0, opts.resolution, opts.resolution), f.matrix, p))
                self._keys[f.layer] = key
                updated.append(f.layer)
        self._renderer.render(ctx, encoder, tiles, clear="view")
        self.last_updated = updated
        # the uniform: view-space matrices and spheres
        g = res.globals
        g[:G_CSM] = 0.0
        for f in fits:
            o = f.slot * CASCADE_FLOATS
            g[o: o + 16] = gpu_matrix(f.matrix @ inv_view).ravel()
            c = view[:3, :3] @ f.sphere_world + view[:3, 3]
            g[o + 16: o + 20] = (*c, f.select_radius ** 2)
            g[o + 20: o + 24] = (f.texel, f.layer, f.select_radius, 1.0 / opts.resolution)
        res.set_u32(G_CSM, (opts.cascades, n, opts.pcf_radius, opts.resolution))
        g[G_CSM_BIAS: G_CSM_BIAS + 4] = (opts.depth_bias, opts.slope_bias, opts.normal_offset, opts.blend)
        res.write_globals()
        data.set_shadowed("directional", n)
        stats["cascade_updates"] += len(updated)
        stats["cascade_reuses"] += len(fits) - len(updated)
