"""The shadow-map cache of point and spot lights (DESIGN §5): one depth32float atlas, tiles of
several sizes, re-rendered only when something changed, under a per-frame budget.

Each frame (numpy, vectorised over lights; Python loops only over lights whose tile changes):

1. **Rank** every point/spot light with ``shadows``: lights whose range sphere is outside the
   view frustum score 0; the others score

       score = coverage · lum(colour)·intensity / (range/2)² / (1 + (distance/range)²)

   where ``coverage`` is the fraction of the screen the range sphere's silhouette covers
   (1 with the camera inside it) and ``distance`` is from the camera to the sphere (0 inside).
   Rank 0 is the highest score.
2. **Size** by rank: level ℓ (tile ``max_tile / 2^ℓ``) for ranks from ``rank_levels[ℓ−1]`` on,
   with **hysteresis**: a light keeps its current level while the ranks
   ⌊rank·(1 − h)⌋ … ⌈rank·(1 + h)⌉ would justify it. Then, in rank order, the visible lights
   whose smallest tiles still fit are admitted (the rest have no shadow this frame) and each gets
   the largest size up to that which still leaves every later admitted light its smallest tiles
   (so the atlas never over-commits).
3. **Allocate** tiles with a quadtree buddy allocator (power-of-two squares: a spot light one
   tile, a cube map six, a dual-paraboloid map two). When a tile does not fit, invisible lights
   lose theirs first, then the whole atlas is repacked largest first (always possible after
   step 2). Tiles a light loses are **evictions**.
4. **Invalidate**: a tile must be drawn when it is new, when its light moved or changed (position,
   direction, range, cone, kind), or when an object that moved, changed (mesh, alpha test), was
   added or was removed since the last frame overlaps the tile's frustum (its old or new bounding
   sphere, SceneData.moved_spheres: the SpatialGraph's sphere–plane test against the six planes of
   the tile, and its sphere test against the light's range sphere).
5. **Budget**: at most ``update_budget`` tiles (0: no limit) of visible lights are drawn, the
   longest waiting first — a tile that reads as lit (never drawn, or its light moved) counted
   ``READS_LIT_LEAD`` frames older — then by rank, so no tile waits for ever; the rest wait (a
   tile not drawn reads as lit, a stale one
   keeps its old map). Casters per tile come from the SpatialGraph: ``query_frustum`` (the tile's
   planes) ∩ ``query_sphere`` (the light's range), every redrawn tile in one ``query_frusta``.

Statistics land in ``RenderResult.stats["shadows"]``: ``tile_updates`` (tiles drawn),
``tile_reuses`` (tiles of visible lights used as they were), ``evictions``, ``lights`` (with a
tile), ``tiles`` (allocated), ``atlas_used`` (fraction of the atlas's area).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...checks import is_integer
from ...errors import ParameterError
from ...frame.base import RenderPass
from ...frame.uniforms import gpu_matrix
from ...scene.spatial import frustum_planes
from .csm import _bool, _float_in, _int_in, effective_options
from .projections import (
    NEAR_FRACTION, camera_frame, cube_face_matrices, hemisphere_planes, paraboloid_frame,
    paraboloid_min_cos, paraboloid_scale, perspective_planes, spheres_in_frusta, spot_matrix,
)
from .resources import (
    G_ATLAS, G_ATLAS_BIAS, G_BASES, KIND_CUBE, KIND_NONE, KIND_PARABOLOID, KIND_SPOT, LIGHT_RECORD_FLOATS,
    TILES_OF_KIND, Tile, TileRenderer,
)

REC709 = np.array([0.2126, 0.7152, 0.0722])
TILES_OF = TILES_OF_KIND
#: tiles per shadow kind code, as an array to index with arrays of codes
TILES_ARR = np.array([TILES_OF[k] for k in range(max(TILES_OF) + 1)], np.int64)


def tile_mask(codes: np.ndarray) -> np.ndarray:
    """(N, 6) bool: which of the six tile slots lights of shadow kind ``codes`` have."""
    return np.arange(6)[None, :] < TILES_ARR[codes][:, None]
#: point-light shadow kinds by name (LightSet stores the index)
DEFAULT_ATLAS = 4096


@dataclass
class AtlasOptions:
    enabled: bool = True  # shadows of point and spot lights with ``shadows``
    atlas_size: int = 0  # texels per side, a power of two 256–16384 (≤ the device limit); 0: min(4096, limit)
    max_tile: int = 0  # the largest tile (texels); 0: atlas_size / 8
    levels: int = 4  # tile sizes max_tile, max_tile/2, … (this many), 1–6
    rank_levels: tuple = (4, 16, 48)  # rank from which each next smaller size is used
    hysteresis: float = 0.25  # relative rank band within which a light keeps its size, 0–1
    update_budget: int = 0  # tiles drawn per frame at most; 0: no limit
    pcf_radius: int = 1  # PCF over (2r+1)² texels ((2r)² bilinear taps; 0: one), 0–3
    depth_bias: float = 1.0  # texels towards the light
    slope_bias: float = 1.5  # texels towards the light per unit tan(angle of incidence)
    normal_offset: float = 1.0  # texels along the normal
    cache: bool = True  # False: every tile of every visible light is drawn every frame
    rank_weights: tuple = field(default=(1.0, 1.0, 1.0))  # exponents of coverage, brightness, distance term

    def validate(self):
        _bool(self.enabled, "enabled")
        _bool(self.cache, "cache")
        if self.atlas_size != 0:
            _int_in(self.atlas_size, 256, 16384, "atlas_size")
            if self.atlas_size & (self.atlas_size - 1):
                raise ParameterError(f"atlas_size must be a power of two, got {self.atlas_size}")
        if self.max_tile != 0:
            _int_in(self.max_tile, 16, 16384, "max_tile")
            if self.max_tile & (self.max_tile - 1):
                raise ParameterError(f"max_tile must be a power of two, got {self.max_tile}")
            if self.atlas_size and self.max_tile > self.atlas_size:
                raise ParameterError(f"max_tile ({self.max_tile}) must not exceed atlas_size ({self.atlas_size})")
        _int_in(self.levels, 1, 6, "levels")
        _int_in(self.pcf_radius, 0, 3, "pcf_radius")
        _int_in(self.update_budget, 0, 1 << 20, "update_budget")
        _float_in(self.hysteresis, 0.0, 1.0, "hysteresis")
        if not isinstance(self.rank_levels, (tuple, list)) or not self.rank_levels:
            raise ParameterError(f"rank_levels must be a sequence of increasing positive integers, "
                                 f"got {self.rank_levels!r}")
        r = tuple(self.rank_levels)
        if any(not is_integer(x) or x < 1 for x in r) or \
                any(b <= a for a, b in zip(r, r[1:])):
            raise ParameterError(f"rank_levels must be increasing positive integers, got {self.rank_levels!r}")
        for k in ("depth_bias", "slope_bias", "normal_offset"):
            _float_in(getattr(self, k), 0.0, 16.0, k)
        w = self.rank_weights
        if not isinstance(w, (tuple, list)) or len(w) != 3 or any(
                isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) or not 0 <= x <= 4
                for x in w):
            raise ParameterError(f"rank_weights must be three exponents in [0, 4], got {self.rank_weights!r}")


# -- the allocator -------------------------------------------------------------------------------------
class TileAllocator:
    """Quadtree buddy allocator of power-of-two square tiles in a square atlas. Allocation takes the
    lowest (row, column) free block of the smallest sufficient size, splitting larger ones; a freed
    tile merges with its three buddies. Deterministic."""

    def __init__(self, size: int, min_size: int):
        self.size, self.min_size = int(size), int(min_size)
        self.free: dict[int, set] = {}
        s = self.size
        while s >= self.min_size:
            self.free[s] = set()
            s //= 2
        self.free[self.size].add((0, 0))
        self.used = 0  # texels allocated

    def alloc(self, s: int):
        """(x, y) of a new s × s tile, or None when none is free."""
        t = s
        while t <= self.size and not self.free[t]:
            t *= 2
        if t > self.size:
            return None
        y, x = min((yy, xx) for xx, yy in self.free[t])
        self.free[t].discard((x, y))
        while t > s:
            t //= 2
            self.free[t].update({(x + t, y), (x, y + t), (x + t, y + t)})
        self.used += s * s
        return x, y

    def release(self, x: int, y: int, s: int) -> None:
        self.used -= s * s
        while s < self.size:
            px, py = x - x % (2 * s), y - y % (2 * s)
            buddies = {(px, py), (px + s, py), (px, py + s), (px + s, py + s)} - {(x, y)}
            if not buddies <= self.free[s]:
                break
            self.free[s] -= buddies
            x, y, s = px, py, 2 * s
        self.free[s].add((x, y))


#: frames of waiting a tile that reads as lit (never drawn, or its light moved) is counted ahead of
#: a stale one in the update budget
READS_LIT_LEAD = 4


def cap_levels(rank: np.ndarray, rank_levels, levels: int) -> np.ndarray:
    """The level each rank asks for: the number of ``rank_levels`` thresholds ≤ rank (capped)."""
    return np.minimum(np.searchsorted(np.asarray(rank_levels), rank, side="right"), levels - 1)


def hysteresis_levels(rank: np.ndarray, current: np.ndarray, rank_levels, levels: int, h: float) -> np.ndarray:
    """``cap_levels`` except where the current level is justified by a rank within the band
    ⌊rank·(1 − h)⌋ … ⌈rank·(1 + h)⌉ (then the light keeps it)."""
    rank = np.asarray(rank)
    want = cap_levels(rank, rank_levels, levels)
    lo = cap_levels(np.floor(rank * (1.0 - h)).astype(np.int64), rank_levels, levels)
    hi = cap_levels(np.ceil(rank * (1.0 + h)).astype(np.int64), rank_levels, levels)
    keep = (current >= 0) & (current >= lo) & (current <= hi)
    return np.where(keep, current, want)


def fit_levels(preferred: np.ndarray, tiles: np.ndarray, sizes: np.ndarray, capacity: int) -> np.ndarray:
    """Levels for lights given in rank order: first, in that order, the lights whose smallest tiles
    still fit are admitted (the others get −1); then each admitted light gets the smallest level ≥
    ``preferred`` (the largest tiles) that leaves every later admitted light its smallest tiles,
    so the total never exceeds ``capacity`` texels."""
    area = sizes.astype(np.int64) ** 2
    tiles = np.asarray(tiles, np.int64)
    least = tiles * area[-1]
    preferred = np.asarray(preferred, np.int64)
    # the usual frame, with no Python per light: everyone fits at the preferred level — each light
    # then has its preferred tiles left with every later one's smallest (their sum is at most this)
    if len(preferred) and int((tiles * area[preferred]).sum()) <= capacity:
        return preferred.copy()
    out = np.full(len(preferred), -1, np.int64)
    admitted = np.zeros(len(preferred), bool)
    if int(least.sum()) <= capacity:
        admitted[:] = True
    else:
        total = 0
        for i in range(len(preferred)):  # one scalar step per light, in rank order
            if total + least[i] <= capacity:
                admitted[i] = True
                total += int(least[i])
    need = int(least[admitted].sum())
    remaining = int(capacity)
    for i in np.flatnonzero(admitted):
        need -= int(least[i])
        for lvl in range(int(preferred[i]), len(sizes)):
            a = int(tiles[i] * area[lvl])
            if a <= remaining - need:
                out[i] = lvl
                remaining -= a
                break
    return out


def rank_scores(pos, ranges, lum, view, proj, weights=(1.0, 1.0, 1.0)) -> np.ndarray:
    """Score of each light (see the module docstring); 0 for lights outside the view frustum."""
    pos = np.asarray(pos, np.float64).reshape(-1, 3)
    ranges = np.asarray(ranges, np.float64)
    planes = frustum_planes(proj @ view)
    visible = ((pos @ planes[:, :3].T + planes[:, 3]) + ranges[:, None] >= 0).all(axis=1)
    cam = np.linalg.inv(view)[:3, 3]
    d = np.linalg.norm(pos - cam, axis=1)
    inside = d <= ranges
    tan_a = np.tan(np.arcsin(np.clip(ranges / np.maximum(d, 1e-9), 0.0, 1.0 - 1e-9)))
    coverage = np.where(inside, 1.0, np.minimum(1.0, np.pi * tan_a ** 2 * proj[0, 0] * proj[1, 1] / 4.0))
    brightness = np.asarray(lum, np.float64) / (0.25 * ranges * ranges)
    far = np.maximum(d - ranges, 0.0) / ranges
    wc, wb, wd = (float(w) for w in weights)
    score = coverage ** wc * brightness ** wb / (1.0 + far * far) ** wd
    return np.where(visible, score, 0.0), visible


# -- per-light state -----------------------------------------------------------------------------------
class _Lights:
    """Cache state of one light type, one row per light of the LightSet (by index)."""

    SNAP = 10  # position, direction, range, cos outer, kind

    def __init__(self, kind: str):
        self.kind = kind
        self.n = 0
        self._alloc(0)

    def _alloc(self, n: int) -> None:
        self.code = np.zeros(n, np.int64)  # shadow kind of the current tiles (KIND_*)
        self.level = np.full(n, -1, np.int64)
        self.size = np.zeros(n, np.int64)
        self.tx = np.zeros((n, 6), np.int64)
        self.ty = np.zeros((n, 6), np.int64)
        self.valid = np.zeros((n, 6), bool)
        self.dirty = np.zeros((n, 6), bool)
        self.waiting = np.zeros((n, 6), np.int64)  # frames a tile has waited to be drawn (the budget)
        self.snap = np.full((n, self.SNAP), np.nan)
        self.rec = np.tile(np.eye(4), (n, 1, 1))
        self.mats = np.tile(np.eye(4), (n, 6, 1, 1))
        self.planes = np.zeros((n, 6, 6, 4))
        self.planes[..., 3] = 1.0
        self.near = np.zeros(n)
        self.tan = np.ones(n)
        self.hemi = np.zeros((n, 6))
        self.min_cos = np.full(n, -1.0)
        self.n = n

    def resize(self, n: int) -> None:
        if n == self.n:
            return
        old = {k: getattr(self, k) for k in ("code", "level", "size", "tx", "ty", "valid", "dirty", "waiting", "snap",
                                              "rec", "mats", "planes", "near", "tan", "hemi", "min_cos")}
        m = min(n, self.n)
        self._alloc(n)
        for k, v in old.items():
            getattr(self, k)[:m] = v[:m]


class AtlasCache:
    """Everything the cache keeps between frames (exposed as ``ShadowResources.atlas_cache``)."""

    def __init__(self, size: int, sizes: np.ndarray):
        self.size = int(size)
        self.sizes = np.asarray(sizes, np.int64)
        self.allocator = TileAllocator(self.size, int(self.sizes[-1]))
        self.lights = {"point": _Lights("point"), "spot": _Lights("spot")}
        self.last_updated: list = []  # (kind, light index, tile) drawn by the last frame
        self.rank: dict = {}  # kind → (LightSet indices, ranks) of the last frame

    def free_light(self, st: _Lights, i: int) -> int:
        """Release the tiles of light i; returns how many."""
        n = TILES_OF[int(st.code[i])] if st.level[i] >= 0 else 0
        for k in range(n):
            self.allocator.release(int(st.tx[i, k]), int(st.ty[i, k]), int(st.size[i]))
        st.level[i] = -1
        st.code[i] = KIND_NONE
        st.valid[i] = False
        st.dirty[i] = False
        # (the waiting count stays: a light moved to another size by its rank keeps its age —
        # reset, a light whose size kept changing was never drawn again under a budget)
        return n

    def free_all(self) -> int:
        """Release every light's tiles; returns how many (evictions)."""
        return sum(self.free_light(st, int(i)) for st in self.lights.values() for i in np.flatnonzero(st.level >= 0))

    def alloc_light(self, st: _Lights, i: int, code: int, level: int) -> bool:
        s = int(self.sizes[level])
        got = []
        for _ in range(TILES_OF[code]):
            xy = self.allocator.alloc(s)
            if xy is None:
                for x, y in got:
                    self.allocator.release(x, y, s)
                return False
            got.append(xy)
        for k, (x, y) in enumerate(got):
            st.tx[i, k], st.ty[i, k] = x, y
        st.level[i], st.code[i], st.size[i] = level, code, s
        st.valid[i] = False
        st.dirty[i] = True
        return True


def _snapshot(group: dict, kind: str, codes: np.ndarray) -> np.ndarray:
    n = len(group["intensity"])
    s = np.zeros((n, _Lights.SNAP))
    s[:, 0:3] = group["position"]
    if kind == "spot":
        s[:, 3:6] = group["direction"]
        s[:, 7] = group["cos_outer"]
    s[:, 6] = group["range"]
    s[:, 8] = codes
    return s


class ShadowAtlasPass(RenderPass):
    """The shadow-map cache of point (cube / dual-paraboloid) and spot lights with ``shadows``."""

    name = "shadow_atlas"
    shader = "passes/shadow_depth.wgsl"
    Options = AtlasOptions
    reads: dict = {}
    writes: tuple = ()

    def __init__(self, **options):
        super().__init__(**options)
        self._renderer = None
        self._epoch = None
        self._config = None
        self.active = False  # this frame has point or spot lights with shadows (set by prepare)

    def prepare(self, scene, data) -> bool:
        """Whether this frame has point or spot lights with shadows (``active``); changes no targets."""
        opts = effective_options(self, scene.lights.shadow_options)
        self.active = bool(opts.enabled and scene.lights.shadowed("point", "spot"))
        return False

    # -- configuration ---------------------------------------------------------------------------
    @staticmethod
    def atlas_size(opts, gpu) -> int:
        limit = int(gpu.device.limits.get("max-texture-dimension-2d", 8192))
        if opts.atlas_size:
            if opts.atlas_size > limit:
                raise ParameterError(f"atlas_size {opts.atlas_size} exceeds this device's 2D texture limit {limit}")
            return int(opts.atlas_size)
        size = 1 << (min(DEFAULT_ATLAS, limit).bit_length() - 1)
        return size

    @staticmethod
    def tile_sizes(opts, size: int) -> np.ndarray:
        top = opts.max_tile or size // 8
        top = min(top, size)
        sizes = [top >> k for k in range(opts.levels) if (top >> k) >= 16]
        return np.asarray(sizes or [16], np.int64)

    def border(self, opts, size: int | None = None) -> float:
        """Texels of a tile beyond its nominal coverage (PCF taps, normal offset); on a tile of
        ``size`` at most a quarter of it (the coverage keeps half the tile: found in review, a
        border of half a 16-texel tile divided by zero and a larger one turned the field of view
        inside out). The lookup clamps its taps to the tile, so a clamped border repeats the
        coverage's edge texels there instead of reading a neighbour tile."""
        b = opts.pcf_radius + opts.normal_offset + 2.0
        return b if size is None else min(b, size / 4.0)

    def _light_matrices(self, st: _Lights, i: int, group: dict, opts) -> None:
        """Render/record matrices and frustum planes of light i for its current tile size."""
        code, size = int(st.code[i]), int(st.size[i])
        b = self.border(opts, size)
        pos = group["position"][i]
        rng = float(group["range"][i])
        st.hemi[i] = 0.0
        if code == KIND_SPOT:
            d = group["direction"][i]
            m, tan_half, near = spot_matrix(pos, d, float(group["cos_outer"][i]), rng, size, b)
            st.mats[i, 0] = st.rec[i] = m
            st.planes[i, 0] = perspective_planes(m, pos, d, rng)
            st.tan[i], st.near[i] = tan_half, near
        elif code == KIND_CUBE:
            st.mats[i, :6], st.planes[i, :6], tan_half, near = cube_face_matrices(pos, rng, size, b)
            st.rec[i] = camera_frame(pos, np.eye(3))
            st.tan[i], st.near[i] = tan_half, near
        elif code == KIND_PARABOLOID:
            frame = paraboloid_frame(pos)
            scale = paraboloid_scale(size, b)
            st.min_cos[i] = paraboloid_min_cos(scale)
            for h, sign in enumerate((1.0, -1.0)):
                st.mats[i, h] = frame
                st.hemi[i, h] = sign
                st.planes[i, h] = hemisphere_planes(pos, sign, rng, st.min_cos[i])
            st.rec[i] = frame
            st.tan[i], st.near[i] = scale, NEAR_FRACTION * rng

    # -- the frame ----------------------------------------------------------------------------------
    def execute(self, ctx, encoder) -> None:
        data = ctx.data
        opts = effective_options(self, data.shadow_options)
        stats = ctx.stats["shadows"] = data.shadow_stats
        scene = data.scene
        lights = scene.lights if scene is not None else None
        groups = {k: getattr(lights, k) for k in ("point", "spot")} if lights is not None else {}
        flags = {k: (g["shadows"] if opts.enabled and "shadows" in g else np.zeros(len(g["intensity"]), bool))
                 for k, g in groups.items()}
        n_shadowed = {k: int(np.count_nonzero(f)) for k, f in flags.items()}
        if not groups or not any(n_shadowed.values()):
            res = data.shadow_resources(create=False)  # nothing to draw: allocate nothing
            if res is not None and res.atlas_cache is not None:  # forget the tiles (nothing casts)
                stats["evictions"] += res.atlas_cache.free_all()
            return
        res = data.shadow_resources()
        size = self.atlas_size(opts, ctx.gpu)
        sizes = self.tile_sizes(opts, size)
        config = (size, tuple(sizes), self.border(opts))
        cache = res.atlas_cache
        if res.ensure_atlas(size) or cache is None or self._config != config or self._epoch != data.shadow_epoch:
            if cache is not None:  # every tile it held is lost: evictions (found in review: a resize counted 0)
                stats["evictions"] += cache.free_all()
            cache = res.atlas_cache = AtlasCache(size, sizes)
            self._config, self._epoch = config, data.shadow_epoch
        if self._renderer is None:
            self._renderer = TileRenderer(ctx.gpu, "shadow-atlas")

        # 1. lights: kinds, changes, and the lights that stopped casting
        evictions = 0
        want = {}
        for kind, g in groups.items():
            st = cache.lights[kind]
            n = len(g["intensity"])
            for i in range(n, st.n):  # fewer lights: the dropped rows' tiles go back to the allocator
                if st.level[i] >= 0:
                    evictions += cache.free_light(st, i)
            st.resize(n)
            if kind == "spot":
                code = np.where(flags[kind], KIND_SPOT, KIND_NONE)
            else:
                code = np.where(flags[kind], np.where(g["shadow_kind"] == 1, KIND_PARABOLOID, KIND_CUBE), KIND_NONE)
            want[kind] = code
            snap = _snapshot(g, kind, code)
            changed = ~np.all(snap == st.snap, axis=1)
            st.snap[:] = snap
            for i in np.flatnonzero(changed & (st.level >= 0)):
                if code[i] != st.code[i]:
                    evictions += cache.free_light(st, int(i))
                else:  # moved or reshaped: draw again (its old map no longer applies)
                    st.valid[i] = False
                    st.dirty[i] = True
                    self._light_matrices(st, int(i), g, opts)
        # 2. rank every shadowed light of both kinds together
        kinds, idx = [], []
        for kind in groups:
            sel = np.flatnonzero(flags[kind])
            kinds.append(np.full(len(sel), 0 if kind == "point" else 1))
            idx.append(sel)
        kinds, idx = np.concatenate(kinds), np.concatenate(idx)
        names = tuple(groups)
        pos = np.concatenate([groups[k]["position"][flags[k]] for k in names])
        rng = np.concatenate([groups[k]["range"][flags[k]] for k in names])
        lum = np.concatenate([(groups[k]["color"][flags[k]] @ REC709) * groups[k]["intensity"][flags[k]]
                              for k in names])
        score, visible = rank_scores(pos, rng, lum, data.view_matrix, data.proj_matrix, opts.rank_weights)
        order = np.lexsort((np.arange(len(score)), -score))  # best first, ties by position
        rank = np.empty(len(score), np.int64)
        rank[order] = np.arange(len(score))
        codes = np.concatenate([want[k][flags[k]] for k in names])
        ntiles = TILES_ARR[codes]
        current = np.concatenate([cache.lights[k].level[flags[k]] for k in names])
        pref = hysteresis_levels(rank, current, opts.rank_levels, len(sizes), opts.hysteresis)
        # 3. sizes that fit (visible lights, in rank order); invisible lights keep what they have
        vis_order = order[visible[order]]
        final = np.where(visible, -1, current)
        final[vis_order] = fit_levels(pref[vis_order], ntiles[vis_order], sizes, size * size)
        evictions += self._reallocate(cache, groups, names, kinds, idx, codes, final, visible, order, rank, opts)
        cache.rank = {k: (idx[kinds == j], rank[kinds == j]) for j, k in enumerate(names)}
        # 4. objects that moved since the last frame invalidate the tiles they overlap
        moved = data.moved_spheres()
        for kind in names:
            st = cache.lights[kind]
            live = np.flatnonzero(st.level >= 0)
            if not len(live):
                continue
            mask = tile_mask(st.code[live])
            if not opts.cache or moved is None:
                st.dirty[live] |= mask
            elif len(moved[1]):
                c, r = moved
                hit = spheres_in_frusta(st.planes[live].reshape(-1, 6, 4), c, r).reshape(len(live), 6, -1)
                g = groups[kind]
                reach = np.linalg.norm(c[None] - g["position"][live][:, None], axis=2) <= \
                    g["range"][live][:, None] + r[None]  # and the light's range sphere
                st.dirty[live] |= (hit & reach[:, None, :]).any(axis=2) & mask
        # 5. the budget: the longest waiting first — a tile that reads as lit with a head start —
        # then by rank; visible lights only (by rank alone, the same best-ranked tiles won every
        # frame under steady motion and the others were never drawn again; with the head start but
        # no age, a moving light's tiles beat a still light's stale ones for ever)
        cand = []
        for j, kind in enumerate(names):  # (vectorised: a static frame has no candidate to loop over)
            st = cache.lights[kind]
            sel = idx[(kinds == j) & visible]
            r = rank[(kinds == j) & visible]
            held = st.level[sel] >= 0
            sel, r = sel[held], r[held]
            want_tile = tile_mask(st.code[sel]) & (st.dirty[sel] | ~st.valid[sel])
            for row, k in zip(*np.nonzero(want_tile)):
                i = sel[row]
                # a tile that reads as lit (never drawn, or its light moved) starts READS_LIT_LEAD
                # frames ahead of a stale one, which still shadows nearly right
                age = int(st.waiting[i, k]) + (0 if st.valid[i, k] else READS_LIT_LEAD)
                cand.append((-age, int(r[row]), kind, int(i), int(k)))
        cand.sort()
        if getattr(data, "redrawing", False):  # the frame drawn again (auto-exposure): its tiles are drawn
            cand = []
        elif opts.update_budget:
            for _, _, kind, i, k in cand[opts.update_budget:]:
                cache.lights[kind].waiting[i, k] += 1
            cand = cand[: opts.update_budget]
        tiles, drawn = [], []
        for _, _, kind, i, k in cand:
            st = cache.lights[kind]
            s = int(st.size[i])
            tiles.append(Tile(res.atlas_view, (int(st.tx[i, k]), int(st.ty[i, k]), s, s), st.mats[i, k],
                              st.planes[i, k], float(st.hemi[i, k]), float(st.tan[i]), float(st.near[i]),
                              float(st.min_cos[i]), (groups[kind]["position"][i], float(groups[kind]["range"][i]))))
            st.valid[i, k] = True
            st.dirty[i, k] = False
            st.waiting[i, k] = 0
            drawn.append((kind, i, k))
        self._renderer.render(ctx, encoder, tiles, clear="tile")
        cache.last_updated = drawn
        # 6. records (packed order: the shadowed lights of each type first)
        self._write_records(data, res, cache, groups, flags, size, opts)
        reuses = 0
        for j, kind in enumerate(names):
            st = cache.lights[kind]
            sel = idx[(kinds == j) & visible]
            sel = sel[st.level[sel] >= 0]
            reuses += int((st.valid[sel] & tile_mask(st.code[sel])).sum())
        reuses -= len(drawn)
        stats["tile_updates"] += len(drawn)
        stats["tile_reuses"] += reuses
        stats["evictions"] += evictions
        stats["lights"] += int(sum((cache.lights[k].level[flags[k]] >= 0).sum() for k in names))
        stats["tiles"] += int(sum(TILES_ARR[cache.lights[k].code[cache.lights[k].level >= 0]].sum() for k in names))
        stats["atlas_used"] = cache.allocator.used / float(size * size)
        stats["atlas_size"] = size

    def _reallocate(self, cache, groups, names, kinds, idx, codes, final, visible, order, rank, opts) -> int:
        """Give every shadowed light the level ``final`` (−1: none); returns the tiles evicted."""
        evicted = 0
        todo = []
        level, code = np.empty(len(final), np.int64), np.empty(len(final), np.int64)
        for j, kind in enumerate(names):
            m = kinds == j
            level[m], code[m] = cache.lights[kind].level[idx[m]], cache.lights[kind].code[idx[m]]
        keep = (level == final) & ((final < 0) | (code == codes))  # (vectorised: most frames change nothing)
        for r in order[~keep[order]]:  # best first
            kind = names[kinds[r]]
            st, i = cache.lights[kind], int(idx[r])
            if st.level[i] >= 0:
                evicted += cache.free_light(st, i)
            if final[r] >= 0:
                todo.append(r)
        for kind in names:  # lights no longer shadowed (flag cleared): free
            st = cache.lights[kind]
            held = np.flatnonzero(st.level >= 0)
            for i in (held if not opts.enabled else held[~np.asarray(groups[kind]["shadows"])[held]]):
                evicted += cache.free_light(st, int(i))
        todo.sort(key=lambda r: (int(final[r]), int(rank[r])))  # largest tiles first
        for pos_, r in enumerate(todo):
            kind = names[kinds[r]]
            st, i = cache.lights[kind], int(idx[r])
            if cache.alloc_light(st, i, int(codes[r]), int(final[r])):
                self._light_matrices(st, i, groups[kind], opts)
                continue
            # no room: invisible lights give theirs up first, then repack everything
            for kk in names:
                s2 = cache.lights[kk]
                sel = idx[(kinds == names.index(kk)) & ~visible]
                for i2 in sel:
                    if s2.level[i2] >= 0:
                        evicted += cache.free_light(s2, int(i2))
            if cache.alloc_light(st, i, int(codes[r]), int(final[r])):
                self._light_matrices(st, i, groups[kind], opts)
                continue
            fresh = {(names[kinds[q]], int(idx[q])) for q in todo[:pos_]}
            evicted += self._repack(cache, groups, names, kinds, idx, codes, final, todo[pos_:], opts, fresh)
            break
        return evicted

    def _repack(self, cache, groups, names, kinds, idx, codes, final, pending, opts, fresh=frozenset()) -> int:
        """Free every tile and allocate all lights largest first (fits: ``fit_levels`` guarantees it);
        returns the tiles evicted — not those of the lights in ``fresh`` ((kind, index): given their
        tiles this frame, never drawn, and counted already when they lost their old ones)."""
        evicted = 0
        keep = []
        for kind in names:
            st = cache.lights[kind]
            for i in np.flatnonzero(st.level >= 0):
                keep.append((int(st.level[i]), kind, int(i), int(st.code[i])))
                n = cache.free_light(st, int(i))
                evicted += 0 if (kind, int(i)) in fresh else n
        for r in pending:
            keep.append((int(final[r]), names[kinds[r]], int(idx[r]), int(codes[r])))
        for lvl, kind, i, code in sorted(keep):
            st = cache.lights[kind]
            if cache.alloc_light(st, i, code, lvl):
                self._light_matrices(st, i, groups[kind], opts)
        return evicted

    def _write_records(self, data, res, cache, groups, flags, size, opts) -> None:
        inv_view = np.linalg.inv(data.view_matrix)
        rows, bases = [], {}
        for kind in ("point", "spot"):
            bases[kind] = sum(len(r) for r in rows)
            if kind not in groups:
                rows.append(np.zeros((0, LIGHT_RECORD_FLOATS), np.float32))
                continue
            st = cache.lights[kind]
            n_sh = int(np.count_nonzero(flags[kind]))
            li = data.light_order[kind][:n_sh]
            out = np.zeros((n_sh, LIGHT_RECORD_FLOATS), np.float32)
            if n_sh:
                has = st.level[li] >= 0
                out[:, 0:16] = gpu_matrix(st.rec[li] @ inv_view).reshape(n_sh, 16)
                out[:, 16] = np.where(has, st.code[li], KIND_NONE)
                out[:, 17] = st.near[li]
                out[:, 18] = st.tan[li]
                out[:, 19] = st.size[li]
                rect = np.zeros((n_sh, 6, 4))
                rect[..., 0] = st.tx[li] / size
                rect[..., 1] = st.ty[li] / size
                rect[..., 2] = rect[..., 3] = (st.size[li] / size)[:, None]
                rect *= (st.valid[li] & has[:, None])[..., None]
                out[:, 20:44] = rect.reshape(n_sh, 24)
            rows.append(out)
            data.set_shadowed(kind, n_sh)
        recs = np.concatenate(rows) if sum(len(r) for r in rows) else np.zeros((1, LIGHT_RECORD_FLOATS), np.float32)
        res.records.write(recs)
        g = res.globals
        g[G_ATLAS: G_ATLAS + 4] = (size, 1.0 / size, opts.pcf_radius, 0.0)
        g[G_ATLAS_BIAS: G_ATLAS_BIAS + 4] = (opts.depth_bias, opts.slope_bias, opts.normal_offset, 0.0)
        res.set_u32(G_BASES, (bases["point"], bases["spot"], 0, 0))
        res.write_globals()
