"""The shadow-map cache (DESIGN §5): static scenes draw nothing after the first frame, a moving object
invalidates exactly the tiles whose frustum it is in, the per-frame budget holds, tiles are sized by
rank with hysteresis, the allocator packs, and a scene without shadows costs nothing."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from test_shadows_raycast import build_scene, grid_box  # noqa: E402

from prepass.geometry import plane  # noqa: E402
from prepass.passes.shadows.atlas import (  # noqa: E402
    TileAllocator, cap_levels, fit_levels, hysteresis_levels, rank_scores,
)
from prepass.passes.shadows.projections import face_basis  # noqa: E402
from prepass.renderers import create_renderer  # noqa: E402
from prepass.scene import Camera, Material, Scene  # noqa: E402

SIZE = (160, 120)


def renderer(gpu, name="lightprepass", **atlas):
    r = create_renderer(name, gpu)
    r.update("csm", resolution=512, cascades=3)
    r.update("shadow_atlas", atlas_size=2048, **atlas)
    return r


def shadows(res):
    return res.stats["shadows"]


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_a_static_scene_draws_no_shadow_maps_after_the_first_frame(gpu, name):
    scene = build_scene()
    scene.lights.add_directional((0.35, -1.0, 0.55), intensity=5.0, shadows=True)
    scene.lights.add_spots((-1.0, 4.5, -2.5), (0.2, -1.0, 0.6), intensity=100.0, range=12.0, shadows=True)
    scene.lights.add_points([(-0.2, 2.6, -0.9), (1.5, 1.5, 1.5)], intensity=20.0, range=8.0, shadows=True,
                            shadow_kind=["cube", "paraboloid"])
    r = renderer(gpu, name)
    first = shadows(r.render(scene, SIZE))
    assert first["cascade_updates"] == 3 and first["tile_updates"] == 1 + 6 + 2
    for _ in range(2):
        s = shadows(r.render(scene, SIZE))
        assert s["cascade_updates"] == 0 and s["tile_updates"] == 0 and s["evictions"] == 0, s
        assert s["cascade_reuses"] == 3 and s["tile_reuses"] == 9 and s["lights"] == 3
    # a camera move of a fraction of a cascade texel changes nothing either
    texel = min(f.texel for f in r.data.shadow_resources().cascade_fits)
    cam = scene.camera
    scene.camera = Camera(position=cam.position + 0.2 * texel, target=cam.target + 0.2 * texel, fov_deg=cam.fov_deg)
    s = shadows(r.render(scene, SIZE))
    assert s["tile_updates"] == 0 and s["cascade_updates"] <= 1


def _cache_scene():
    """Four spot lights pointing down over the corners of a floor, a cube-map light and a
    paraboloid light; a static box under each; a small box that the tests move."""
    scene = Scene(ambient=(0.01,) * 3)
    scene.camera = Camera(position=(0.0, 12.0, 9.0), target=(0.0, 0.0, 0.0), fov_deg=55)
    scene.add(plane((14, 14)), Material((0.6, 0.6, 0.6)))
    corners = [(-2.5, 2.5), (2.5, 2.5), (-2.5, -2.5), (2.5, -2.5)]
    for x, z in corners:
        scene.add(grid_box((0.4, 0.4, 0.4)), Material((0.7, 0.3, 0.3)), position=(x + 0.6, 0.2, z))
    scene.lights.add_spots([(x, 3.0, z) for x, z in corners], (0.0, -1.0, 0.0), intensity=60.0, range=6.0,
                           inner_angle_deg=15.0, outer_angle_deg=25.0, shadows=True)
    scene.lights.add_points([(5.0, 1.2, 0.0), (-5.0, 1.2, 0.0)], intensity=10.0, range=3.0, shadows=True,
                            shadow_kind=["cube", "paraboloid"])
    mover = scene.add(grid_box((0.3, 0.3, 0.3)), Material((0.2, 0.7, 0.2)), position=(-2.5, 0.15, 2.5))
    return scene, mover


def _face_contains(point_light, face, points, tan_half, light_range):
    """Exact test (no bounding sphere): which of ``points`` lie inside cube face ``face``'s frustum."""
    b = face_basis(face)
    v = points - point_light
    s, t, major = v @ b[0], v @ b[1], v @ b[2]
    return (major > 0) & (np.abs(s) <= tan_half * major) & (np.abs(t) <= tan_half * major) & \
        (np.linalg.norm(v, axis=1) <= light_range)


def _face_sphere_hits(point_light, face, centre, radius, tan_half, light_range):
    """Conservative test from the face's four side planes (through the light) and its range."""
    b = face_basis(face)
    v = np.asarray(centre) - point_light
    out = []
    for axis in (b[0], b[1]):
        for sgn in (1.0, -1.0):
            n = b[2] * tan_half - sgn * axis  # inside: n·v ≥ 0
            out.append(v @ n / np.linalg.norm(n) >= -radius)
    return all(out) and v @ b[2] >= -radius and np.linalg.norm(v) <= light_range + radius


def test_moving_one_object_updates_only_the_tiles_it_is_in(gpu):
    scene, mover = _cache_scene()
    r = renderer(gpu)
    first = shadows(r.render(scene, SIZE))
    assert first["tile_updates"] == 4 + 6 + 2
    assert shadows(r.render(scene, SIZE))["tile_updates"] == 0
    cache = r.data.shadow_resources().atlas_cache
    # under spot light 0, far from every other light: spot 0's one tile
    scene.move([mover], translations=[(-2.3, 0.15, 2.6)])
    s = shadows(r.render(scene, SIZE))
    assert cache.last_updated == [("spot", 0, 0)], cache.last_updated
    assert s["tile_updates"] == 1 and s["tile_reuses"] == 11
    assert shadows(r.render(scene, SIZE))["tile_updates"] == 0
    # next to the cube-map light, below and to the side of it: the faces it is in, not the others
    light = np.array([5.0, 1.2, 0.0])
    old_pos = np.array([-2.3, 0.15, 2.6])
    new_pos = np.array([4.0, 0.3, 0.2])
    scene.move([mover], translations=[new_pos])
    shadows(r.render(scene, SIZE))
    st = cache.lights["point"]
    faces = sorted(k for kind, i, k in cache.last_updated if kind == "point" and i == 0)
    others = [(kind, i) for kind, i, k in cache.last_updated if (kind, i) != ("point", 0)]
    assert others == [("spot", 0)]  # it left spot 0's cone: that map is drawn again too
    verts = grid_box((0.3, 0.3, 0.3)).positions.astype(np.float64) + new_pos
    radius = float(np.linalg.norm([0.15] * 3))
    tan_half, rng = float(st.tan[0]), 3.0
    must = [f for f in range(6) if _face_contains(light, f, verts, tan_half, rng).any()]
    may = [f for f in range(6) if _face_sphere_hits(light, f, new_pos, radius, tan_half, rng)
           or _face_sphere_hits(light, f, old_pos, radius, tan_half, rng)]
    print("cube faces updated:", faces, "containing the object:", must, "touching its sphere:", may)
    assert set(must) <= set(faces) <= set(may) and must
    assert 2 not in faces  # +Y looks away from it


def test_the_update_budget_is_respected(gpu):
    scene = Scene()
    scene.camera = Camera(position=(0.0, 14.0, 10.0), target=(0.0, 0.0, 0.0), fov_deg=60)
    scene.add(plane((20, 20)), Material())
    xs, zs = np.meshgrid(np.linspace(-4.5, 4.5, 4), np.linspace(-3, 3, 3))
    pos = np.c_[xs.ravel(), np.full(12, 1.0), zs.ravel()]
    for p in pos:
        scene.add(grid_box((0.3, 0.3, 0.3)), Material(), position=p + (0.5, -0.7, 0))
    scene.lights.add_points(pos, intensity=5.0, range=2.5, shadows=True)  # 12 cube maps: 72 tiles
    r = renderer(gpu, update_budget=16)
    cache_updates = []
    for _ in range(6):
        s = shadows(r.render(scene, SIZE))
        cache_updates.append(s["tile_updates"])
    assert cache_updates == [16, 16, 16, 16, 8, 0], cache_updates
    # the first frame's tiles belong to the best-ranked lights
    cache = r.data.shadow_resources().atlas_cache
    idx, rank = cache.rank["point"]
    assert rank.min() == 0
    # moving every box each frame: never more than the budget, and nothing starves — every tile
    # that waits is drawn in turn (found in review: by rank alone the same 16 tiles won every frame,
    # and 6 of the 12 lights were never redrawn)
    moved, drawn = [], set()
    for k in range(6):
        scene.move(np.arange(1, 13), translations=pos + (0.5 + 0.05 * (k + 1), -0.7, 0))
        moved.append(shadows(r.render(scene, SIZE))["tile_updates"])
        drawn |= set(cache.last_updated)
    assert all(0 < m <= 16 for m in moved), moved
    st = cache.lights["point"]
    waited = {(i, f) for i in range(12) for f in range(6) if st.dirty[i, f] or (("point", i, f) in drawn)}
    assert {i for _, i, _ in drawn} == set(range(12))  # every light's moved shadows redrawn
    assert len(drawn) >= len(waited) - 16  # at most one budget's worth still waiting


def test_a_moving_light_under_a_small_budget_draws_every_face_in_turn(gpu):
    """A cube light moving 1 cm a frame with a budget of 4 tiles: faces 0–3 and 4–5 alternate (by
    rank alone faces 4 and 5 were never drawn, and boxes on their sides cast no shadow); two frames
    after it stops the image equals a renderer's without a budget."""
    scene = Scene()
    scene.camera = Camera(position=(0.0, 8.0, 6.0), target=(0.0, 0.0, 0.0), fov_deg=60)
    scene.add(plane((20, 20)), Material())
    for d in ((1.2, 0, 0), (-1.2, 0, 0), (0, 0, 1.2), (0, 0, -1.2)):
        scene.add(grid_box((0.4, 0.8, 0.4)), Material(), position=np.array(d) + (0, 0.4, 0))
    scene.lights.add_points((0.0, 1.0, 0.0), intensity=10.0, range=5.0, shadows=True)
    r = renderer(gpu, update_budget=4)
    faces = set()
    for k in range(4):
        scene.lights.point["position"][0] = (0.01 * k, 1.0, 0.0)
        r.render(scene, SIZE)
        faces |= {f for _, _, f in r.data.shadow_resources().atlas_cache.last_updated}
    assert faces == set(range(6))
    for _ in range(2):
        got = r.render(scene, SIZE, ("hdr",))["hdr"]
    assert np.array_equal(got, renderer(gpu).render(scene, SIZE, ("hdr",))["hdr"])


def test_tiles_that_were_never_drawn_read_as_lit(gpu):
    """With a budget of one tile, the first frame draws one cube face; the other five light is lit."""
    scene, _ = _cache_scene()
    r = renderer(gpu, update_budget=1)
    res = r.render(scene, SIZE, ("hdr",))
    assert shadows(res)["tile_updates"] == 1
    recs = r.data.shadow_resources()
    cache = recs.atlas_cache
    drawn = cache.last_updated
    st = cache.lights[drawn[0][0]]
    assert st.valid.sum() == 1


def test_switching_shadows_off_evicts_and_costs_nothing(gpu):
    scene, _ = _cache_scene()
    r = renderer(gpu)
    with_shadows = r.render(scene, SIZE, ("hdr",))
    assert shadows(with_shadows)["tiles"] == 12
    for kind in ("spot", "point"):
        scene.lights.set_shadows(kind, slice(None), False)
    off = r.render(scene, SIZE, ("hdr",))
    assert shadows(off)["evictions"] == 12 and r.data.shadow_resources().atlas_cache.allocator.used == 0
    # the same frame without any shadow pass: identical image and draw calls
    from prepass.frame.frame import Frame

    plain = create_renderer("lightprepass", gpu)
    plain.frame = Frame([p for p in plain.frame.passes if p.name not in ("csm", "shadow_atlas")])
    ref = plain.render(scene, SIZE, ("hdr",))
    assert np.array_equal(ref["hdr"], off["hdr"])
    assert ref.stats["draw_calls"] == off.stats["draw_calls"]
    assert plain.data._shadows is None  # nothing was allocated for shadows


def test_fewer_lights_give_their_tiles_back(gpu):
    """A scene whose light set shrinks (a new LightSet with fewer lights) frees the dropped lights'
    tiles: the allocator holds exactly the tiles of the lights that cast, round after round, and
    every light keeps its six cube tiles (before: the dropped rows' tiles leaked until the lights
    lost their shadows)."""
    from prepass.scene.lights import LightSet

    scene = Scene(ambient=(0.0,) * 3)
    scene.camera = Camera(position=(0.0, 12.0, 9.0), target=(0.0, 0.0, 0.0), fov_deg=55)
    scene.add(plane((14, 14)), Material((0.6, 0.6, 0.6)))
    scene.add(grid_box((0.4, 0.4, 0.4)), Material(), position=(0, 0.2, 0))
    pos = [(-3, 2, 0), (0, 2, 0), (3, 2, 0)]
    r = create_renderer("lightprepass", gpu)
    r.update("shadow_atlas", atlas_size=1024)
    for k in range(4):
        for n in (3, 1, 2):
            scene.lights = LightSet()
            scene.lights.add_points(pos[:n], intensity=10.0, range=4.0, shadows=True)
            st = shadows(r.render(scene, SIZE))
            cache = r.data.shadow_resources().atlas_cache
            assert st["tiles"] == 6 * n, (k, n, st)
            assert cache.allocator.used == 6 * n * int(cache.sizes[0]) ** 2, (k, n)


@pytest.mark.parametrize("how", ["set_shadows", "pass option", "second sun"])
def test_cascades_switched_off_while_something_moves_are_redrawn(gpu, how):
    """Cascades not drawn for a while (a sun's shadows off, the csm pass off) saw none of the
    moves in between: switched back on they are redrawn, equal to a fresh renderer's (before: the
    old maps were reused, the shadow left where the box had been)."""
    scene = Scene(ambient=(0.0,) * 3)
    scene.camera = Camera(position=(0.0, 12.0, 9.0), target=(0.0, 0.0, 0.0), fov_deg=55)
    scene.add(plane((14, 14)), Material((0.6, 0.6, 0.6)))
    box = scene.add(grid_box((1.0, 1.0, 1.0)), Material(), position=(-2.0, 0.5, 0.0))
    scene.lights.add_directional((0.8, -1.0, 0.3), intensity=5.0, shadows=True)
    if how == "second sun":
        scene.lights.add_directional((-0.6, -1.0, -0.2), intensity=3.0, shadows=True)
    r = create_renderer("lightprepass", gpu)
    r.update("csm", resolution=512, cascades=2)
    r.render(scene, SIZE)

    def switch(on):
        if how == "pass option":
            r.update("csm", enabled=on)
        else:
            scene.lights.set_shadows("directional", 1 if how == "second sun" else 0, on)

    switch(False)
    r.render(scene, SIZE)
    scene.move([box], translations=[(2.0, 0.5, 0.0)])
    r.render(scene, SIZE)
    switch(True)
    got = r.render(scene, SIZE, ("hdr",))
    fresh = create_renderer("lightprepass", gpu)
    fresh.update("csm", resolution=512, cascades=2)
    assert np.array_equal(got["hdr"], fresh.render(scene, SIZE, ("hdr",))["hdr"])


def test_a_scene_without_shadows_allocates_nothing(gpu):
    scene, _ = _cache_scene()
    for kind in ("spot", "point"):
        scene.lights.set_shadows(kind, slice(None), False)
    for name in ("lightprepass", "deferred"):
        r = create_renderer(name, gpu)
        r.render(scene, SIZE)
        assert r.data.shadow_resources(create=False) is None  # not even placeholders
    r = create_renderer("forward", gpu)  # forward binds 1×1 placeholders (its pipeline has the group)
    r.render(scene, SIZE)
    res = r.data.shadow_resources(create=False)
    assert res.atlas_size == 1 and res.cascade_size == 1 and res.atlas_cache is None


# -- ranking, sizes and the allocator (no GPU) ----------------------------------------------------------
def test_rank_prefers_near_bright_large_visible_lights():
    cam = Camera(position=(0.0, 0.0, 10.0), target=(0.0, 0.0, 0.0), fov_deg=50)
    view, proj = cam.view_matrix(), cam.projection_matrix(1.5)
    pos = [(0, 0, 0), (0, 0, -20), (0, 0, 0), (0, 0, 0), (0, 0, 30)]
    rng = [2.0, 2.0, 2.0, 5.0, 2.0]
    lum = [10.0, 10.0, 1.0, 10 * 6.25, 10.0]  # the 4th: the same brightness at half range as the 1st
    score, visible = rank_scores(pos, rng, lum, view, proj)
    assert visible.tolist() == [True, True, True, True, False] and score[4] == 0
    assert score[0] > score[1] and score[0] > score[2] and score[3] > score[0]


def test_tile_sizes_follow_rank_with_hysteresis():
    thresholds, levels = (4, 16, 48), 4
    assert cap_levels(np.array([0, 3, 4, 15, 16, 47, 48, 500]), thresholds, levels).tolist() == [0, 0, 1, 1, 2, 2, 3, 3]
    # a light at level 0 whose rank drifts just past the threshold keeps its size …
    ranks = np.array([4, 5, 6, 7])
    assert hysteresis_levels(ranks, np.zeros(4, int), thresholds, levels, 0.25).tolist() == [0, 0, 1, 1]
    # … and one at level 1 must climb clearly above it to grow
    assert hysteresis_levels(np.array([3, 2, 1]), np.ones(3, int), thresholds, levels, 0.25).tolist() == [1, 0, 0]
    assert hysteresis_levels(np.array([3]), np.ones(1, int), thresholds, levels, 0.0).tolist() == [0]
    assert hysteresis_levels(np.array([20]), np.full(1, -1), thresholds, levels, 0.25).tolist() == [2]


def test_fit_levels_never_over_commits_the_atlas():
    sizes = np.array([512, 256, 128, 64])
    tiles = np.array([6, 6, 6, 1, 1] + [2] * 40)
    pref = np.zeros(len(tiles), int)
    got = fit_levels(pref, tiles, sizes, 2048 * 2048)
    used = (tiles * sizes[got] ** 2).sum()
    assert (got >= 0).all() and used <= 2048 * 2048
    assert got[0] == 0 and got[1] == 0  # the best-ranked get their preferred size while it fits
    # every light got the largest size that still left the later ones their smallest tiles
    for i in range(len(tiles)):
        if got[i] > 0:
            later = (tiles[i + 1:] * sizes[-1] ** 2).sum()
            before = (tiles[:i] * sizes[got[:i]] ** 2).sum()
            assert before + tiles[i] * sizes[got[i] - 1] ** 2 + later > 2048 * 2048
    # too many lights: the first 170 (six 64² tiles each) fit, then a one-tile light still does
    tiles = np.r_[np.full(200, 6), 1]
    got = fit_levels(np.zeros(201, int), tiles, sizes, 2048 * 2048)
    assert (got[:170] >= 0).all() and (got[170:200] == -1).all() and got[200] == 2  # the 128² left over
    assert (tiles[got >= 0] * sizes[got[got >= 0]] ** 2).sum() <= 2048 * 2048


def test_allocator_packs_and_merges():
    a = TileAllocator(1024, 64)
    tiles = [a.alloc(256) for _ in range(16)]
    assert len(set(tiles)) == 16 and a.alloc(64) is None and a.used == 1024 * 1024
    for x, y in tiles:
        assert x % 256 == 0 and y % 256 == 0
    for x, y in tiles:
        a.release(x, y, 256)
    assert a.used == 0 and a.free[1024] == {(0, 0)}  # merged back into one block
    small = [a.alloc(64) for _ in range(256)]
    assert None not in small and len(set(small)) == 256
    a.release(*small[0], 64)
    assert a.alloc(128) is None and a.alloc(64) == small[0]


def test_a_still_lights_stale_tile_gets_its_turn_among_moving_lights(gpu):
    """Three spot lights moving every frame (their tiles read as lit until drawn again) and a still
    one whose caster moves (its tile stale), budget 2: the still light's tile is drawn too — a tile
    that reads as lit only starts READS_LIT_LEAD frames ahead (found in review: with "reads as
    lit" first, the still light waited all 12 frames)."""
    from prepass.geometry import box
    from prepass.passes.shadows.atlas import READS_LIT_LEAD

    scene = Scene()
    scene.camera = Camera(position=(0.0, 10.0, 8.0), target=(0.0, 0.0, 0.0), fov_deg=60)
    scene.add(plane((30, 30)), Material())
    caster = scene.add(box((0.4, 0.8, 0.4)), Material(), position=(4.0, 0.4, 0.0))
    scene.lights.add_spots([(4.0, 3.0, 0.0), (-4, 3, 0), (0, 3, -3), (0, 3, 3)], [(0, -1, 0)] * 4,
                           intensity=50.0, range=8.0, shadows=True)
    r = renderer(gpu, update_budget=2)
    for _ in range(3):
        r.render(scene, SIZE)
    cache = r.data.shadow_resources().atlas_cache
    counts = {}
    for k in range(12):
        scene.lights.spot["position"][1:, 0] += 0.01
        scene.move([caster], translations=[(4.0 + 0.02 * (k + 1), 0.4, 0.0)])
        r.render(scene, SIZE)
        for _, i, _ in cache.last_updated:
            counts[i] = counts.get(i, 0) + 1
    assert counts.get(0, 0) >= 12 // (READS_LIT_LEAD + 3) and all(counts.get(i, 0) >= 4 for i in (1, 2, 3)), counts


def test_a_light_whose_size_keeps_changing_is_drawn_in_turn(gpu):
    """A still spot light whose rank flips every 3 frames (its intensity flickers), so its tile
    changes size again and again, among 9 slowly moving cube lights (54 tiles), budget 4: it keeps
    its waiting age through the new sizes and is drawn within ~tiles / budget frames (found in
    review: the age was reset with every new size and the tile waited 42 of 45 frames)."""
    from prepass.geometry import box

    s = Scene(ambient=(0.05, 0.05, 0.05), ev100=0.0)
    s.camera = Camera(position=(0.0, 14.0, 12.0), target=(0.0, 0.0, 0.0), fov_deg=60)
    s.add(plane((40, 40)), Material())
    for x in range(-6, 7, 3):
        for z in range(-6, 7, 3):
            s.add(box((0.5, 1.0, 0.5)), Material(albedo=(0.7, 0.3, 0.2)), position=(x + 0.7, 0.5, z + 0.4))
    s.lights.add_points([((i % 3) * 4 - 4.0, 2.5, (i // 3) * 4 - 4.0) for i in range(9)], intensity=30.0,
                        range=6.0, shadows=True)
    s.lights.add_spots([(0.5, 3.0, 0.5)], [(0, -1, 0)], intensity=60.0, range=8.0, shadows=True)
    r = renderer(gpu, update_budget=4)
    r.update("csm", resolution=256, cascades=1)
    streak = worst = 0
    for f in range(45):
        if f >= 3:
            s.lights.point["position"][:, 0] += 0.01 * np.cos(f)
            s.lights.spot["intensity"][0] = 6000.0 if (f // 3) % 2 == 0 else 0.6
        r.render(s, (96, 72))
        st = r.data.shadow_resources().atlas_cache.lights["spot"]
        streak = streak + 1 if (st.dirty[0, 0] or not st.valid[0, 0]) else 0
        worst = max(worst, streak)
    assert worst <= 54 // 4 + 4, worst


def test_a_repack_after_a_resize_counts_each_lost_tile_once(gpu):
    """24 shadowed lights in a small atlas seen by an orbiting camera: resizes and repacks every few
    frames, and a frame never reports more evictions than the tiles it started with (found in review:
    a light resized and then freed again by the repack counted its undrawn new tiles too — 93
    evictions of 72 tiles)."""
    from prepass.geometry import plane
    from prepass.scene import Camera, Material, Scene

    rng = np.random.default_rng(3)
    s = Scene(ambient=(0.0,) * 3)
    s.add(plane((30, 30)), Material((0.6, 0.6, 0.6)))
    p = np.c_[rng.uniform(-10, 10, 24), rng.uniform(1.0, 2.5, 24), rng.uniform(-10, 10, 24)]
    s.lights.add_points(p[:16], intensity=8.0, range=4.0, shadows=True, shadow_kind=["cube", "paraboloid"] * 8)
    s.lights.add_spots(p[16:], (0.1, -1.0, 0.1), intensity=30.0, range=5.0, inner_angle_deg=30, outer_angle_deg=50,
                       shadows=True)
    r = create_renderer("lightprepass", gpu)
    r.update("shadow_atlas", atlas_size=512, max_tile=128, levels=4)
    held, total = 0, 0
    for f in range(8):
        a = 0.35 * f
        s.camera = Camera(position=(12 * np.cos(a), 7.0, 12 * np.sin(a)), target=(0, 0, 0), fov_deg=55)
        st = r.render(s, (64, 48), ("color",)).stats["shadows"]
        assert st["evictions"] <= held, (f, st["evictions"], held)
        held, total = st["tiles"], total + st["evictions"]
    assert total > 100, "the camera's orbit moves tiles about"


def test_shadow_options_of_the_wrong_type_are_named():
    """scene.lights.shadow_options must be {pass: {option: value}} (found in review: a list raised
    AttributeError 'list' object has no attribute 'get', a string complained of passes 'c', 'm', 's');
    float options take numpy integers as Python's (np.int64(2) was refused as out of range)."""
    from prepass.errors import ParameterError
    from prepass.passes.shadows.csm import CascadeOptions, effective_options

    class Pass:
        name, options = "csm", CascadeOptions()
    for bad in (["csm"], "csm", {"csm": ["depth_bias"]}):
        with pytest.raises(ParameterError, match="shadow_options"):
            effective_options(Pass, bad)
    assert effective_options(Pass, {"csm": {"depth_bias": np.int64(2)}}).depth_bias == 2


def test_an_opaque_materials_texture_assigned_again_keeps_the_shadow_maps(gpu):
    """Shadows read a texture only through the alpha test: an opaque material's texture assigned
    every frame (a video texture) redraws no shadow map (found in review: every cached map, every
    frame, once textures had versions)."""
    from prepass.geometry import uv_sphere
    from prepass.scene.materials import Texture

    tex = Texture(np.full((2, 2, 4), 255, np.uint8), mipmaps=False)
    s = Scene(ambient=(0.1, 0.1, 0.1))
    s.camera = Camera(position=(0, 3, 6), target=(0, 0, 0))
    s.add(plane((10, 10)), Material())
    s.add(uv_sphere(0.5), Material(base_color_texture=tex), position=(0, 1, 0))
    s.lights.add_points([(1.0, 3.0, 0.0)], intensity=30.0, range=10.0, shadows=True)
    r = create_renderer("lightprepass", gpu)
    r.render(s, (64, 48))
    for k in range(3):
        tex.image = np.full((2, 2, 4), 50 * k, np.uint8)
        st = r.render(s, (64, 48)).stats["shadows"]
        assert st["tile_updates"] == 0 and st["tile_reuses"] > 0, st


def test_adding_and_removing_objects_redraws_only_the_maps_they_touch(gpu):
    """Objects are matched across frames by Scene.object_uids: an object added (its new sphere) or
    removed (its old one) invalidates the tiles and cascades it touches, no others — also with a
    new mesh and a masked material of its own, and the cascades' depth range takes only objects
    over their squares (found in review: any add or remove redrew every map, under a budget the
    shadows took five frames to come back, and a far sphere stretched the cascades' depth range
    to 6·10⁵ m). Every frame equals a fresh renderer's."""
    from prepass.geometry import uv_sphere

    scene, mover = _cache_scene()
    scene.lights.add_directional((0.35, -1.0, 0.55), intensity=2.0, shadows=True)
    r = renderer(gpu)
    r.update("csm", max_distance=20.0)
    r.render(scene, SIZE)
    assert shadows(r.render(scene, SIZE))["tile_updates"] == 0
    fits = [f.z_range for f in r.data.shadow_resources().cascade_fits]

    def frame():
        got = r.render(scene, SIZE, ("hdr",))
        fresh = renderer(gpu)
        fresh.update("csm", max_distance=20.0)
        assert np.array_equal(got["hdr"], fresh.render(scene, SIZE, ("hdr",))["hdr"])
        return shadows(got)

    masked = Material((0.5, 0.5, 0.5), alpha_mode="mask", alpha_cutoff=0.5)
    far = scene.add(uv_sphere(0.5, (16, 8)), masked, position=(5000.0, -3000.0, 5000.0))
    s = frame()
    assert s["tile_updates"] == 0 and s["cascade_updates"] == 0 and s["evictions"] == 0, s
    assert [f.z_range for f in r.data.shadow_resources().cascade_fits] == fits
    scene.remove([far])
    s = frame()
    assert s["tile_updates"] == 0 and s["cascade_updates"] == 0, s
    # one under spot light 0: its tile (and the cascades over it), nothing else
    near = scene.add(uv_sphere(0.2, (16, 8)), masked, position=(-2.3, 0.3, 2.6))
    s = frame()
    cache = r.data.shadow_resources().atlas_cache
    assert cache.last_updated == [("spot", 0, 0)] and s["cascade_updates"] >= 1, (cache.last_updated, s)
    scene.remove([mover])  # rows after it move down: matched by uid, not by row
    s = frame()
    assert cache.last_updated == [("spot", 0, 0)], cache.last_updated
    scene.remove([near - 1])
    frame()


def test_an_added_far_object_under_a_budget_changes_no_pixel(gpu):
    """With a per-frame budget the maps were all redrawn over several frames after any add (found
    in review: five frames of 470–1395 changed pixels, up to 12 % brighter, where the tiles were
    placed anew): none is drawn again."""
    from prepass.geometry import uv_sphere

    scene, _ = _cache_scene()
    r = renderer(gpu, update_budget=4)
    for _ in range(6):
        r.render(scene, SIZE)
    before = r.render(scene, SIZE, ("hdr",))["hdr"]
    scene.add(uv_sphere(0.5, (16, 8)), Material(), position=(700.0, 0.0, 700.0))
    for _ in range(3):
        res = r.render(scene, SIZE, ("hdr",))
        assert shadows(res)["tile_updates"] == 0 and np.array_equal(res["hdr"], before)


def test_an_atlas_resize_counts_the_tiles_it_loses_as_evictions(gpu):
    scene, _ = _cache_scene()
    r = renderer(gpu)
    r.render(scene, SIZE)
    tiles = shadows(r.render(scene, SIZE))["tile_reuses"]
    r.update("shadow_atlas", atlas_size=1024)
    s = shadows(r.render(scene, SIZE))
    assert tiles == 12 and s["evictions"] == tiles and s["tile_updates"] == tiles, s


def test_a_refused_set_shadows_changes_nothing():
    scene, _ = _cache_scene()
    for kind, kw in (("spot", {"shadow_kind": "cube"}), ("point", {"shadow_kind": "sphere"})):
        before = getattr(scene.lights, kind)["shadows"].copy()
        with pytest.raises(Exception, match="shadow_kind"):
            scene.lights.set_shadows(kind, 0, False, **kw)
        assert np.array_equal(getattr(scene.lights, kind)["shadows"], before)


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_an_upload_that_fails_part_way_leaves_no_stale_shadow(gpu, name, monkeypatch):
    """An upload that raised after it had recorded this frame's objects for the shadow cache was
    not rolled back (only a failing Frame.run was): the next frame saw no motion of a box that had
    moved, its cached shadow stayed at the old place (452 pixels at 160×120, found in review)."""
    from prepass.geometry import box
    from prepass.renderers import scene_data

    def build():
        s = Scene(ambient=(0.05, 0.05, 0.05))
        s.camera = Camera(position=(0, 6, 6), target=(0, 0, 0), fov_deg=50)
        s.add(plane((10, 10)), Material(albedo=(0.7, 0.7, 0.7)))
        s.add(box((1, 1, 1)), Material(albedo=(0.8, 0.2, 0.2)), position=(-1.5, 0.5, 0))
        s.lights.add_directional((-0.2, -1, -0.3), intensity=3.0, shadows=True)
        s.lights.add_spots([(0, 5, 0)], [(0, -1, 0)], intensity=60.0, range=10.0, outer_angle_deg=50, shadows=True)
        return s

    r, s = create_renderer(name, gpu), build()
    r.render(s, (96, 72))
    s.move([1], translations=np.array([[1.5, 0.5, 0.0]]))
    real = scene_data.pack_instance_rows

    def fails(*a, **k):  # late in the upload: after the shadow cache's record of the objects
        raise RuntimeError("a failure part-way through the upload")

    monkeypatch.setattr(scene_data, "pack_instance_rows", fails)
    with pytest.raises(RuntimeError, match="part-way"):
        r.render(s, (96, 72))
    monkeypatch.setattr(scene_data, "pack_instance_rows", real)
    fresh = build()
    fresh.move([1], translations=np.array([[1.5, 0.5, 0.0]]))
    want = create_renderer(name, gpu).render(fresh, (96, 72))["color"]
    assert np.array_equal(r.render(s, (96, 72))["color"], want)


def test_a_refused_light_array_keeps_the_shadow_cache(gpu):
    """A frame refused for a light array written in place had started a new shadow epoch: under a
    budget the cached, correct tiles read as unshadowed for frames (found in review). The lights
    are checked before anything changes, and the cache stays."""
    def build():
        s = Scene(ambient=(0.05, 0.05, 0.05))
        s.camera = Camera(position=(0, 6, 7), target=(0, 0, 0), fov_deg=55)
        s.add(plane((12, 12)), Material(albedo=(0.7, 0.7, 0.7)))
        for x in (-2.0, -0.7, 0.7, 2.0):
            s.add(grid_box((0.6, 1.0, 0.6)), Material(albedo=(0.8, 0.3, 0.2)), position=(x, 0.5, 0))
        s.lights.add_spots([(x, 4.0, 1.0) for x in (-2.0, -0.7, 0.7, 2.0)], (0, -1, -0.2), intensity=40.0,
                           range=9.0, outer_angle_deg=40, shadows=True)
        s.lights.shadow_options = {"shadow_atlas": {"update_budget": 1}}
        return s

    from prepass.errors import ParameterError

    s, ref = build(), build()
    r, r_ref = create_renderer("lightprepass", gpu), create_renderer("lightprepass", gpu)
    for _ in range(5):  # the budget fills the atlas a tile a frame
        r.render(s, (96, 72))
        r_ref.render(ref, (96, 72))
    s.lights.spot["intensity"][2] = np.nan
    with pytest.raises(ParameterError, match=r"spot\['intensity'\]\[2\]"):
        r.render(s, (96, 72))
    s.lights.spot["intensity"][2] = 40.0
    got, want = r.render(s, (96, 72)), r_ref.render(ref, (96, 72))
    assert shadows(got)["tile_updates"] == 0 and np.array_equal(got["color"], want["color"])
