"""The scene system inside the renderers: tree transforms, frustum culling and the render queue."""

from __future__ import annotations

import numpy as np
import pytest

from prepass.geometry import box, plane, uv_sphere
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene


def many_cubes(n=2000, seed=0) -> Scene:
    rng = np.random.default_rng(seed)
    scene = Scene(ambient=(0.2, 0.2, 0.2), ev100=0.0)
    scene.camera = Camera(position=(0, 0, 10), target=(0, 0, 0), fov_deg=40)
    mesh = box((0.3, 0.3, 0.3))
    # a wide field: many cubes fall outside the view
    scene.add_instances(mesh, material=Material(albedo=(0.7, 0.5, 0.3)),
                        translations=np.c_[rng.uniform(-30, 30, n), rng.uniform(-15, 15, n), rng.uniform(-10, 5, n)],
                        rotations=rng.normal(size=(n, 4)))
    scene.lights.add_directional((0.3, -0.6, -1), (1, 1, 1), 3.0)
    return scene


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_culling_changes_nothing_but_the_work(gpu, name):
    scene = many_cubes()
    r = create_renderer(name, gpu)
    culled = r.render(scene, (160, 90), ("hdr",))
    visible = r.data.instance_count
    r.data.culling = False
    try:
        full = r.render(scene, (160, 90), ("hdr",))
    finally:
        r.data.culling = True
    assert visible < 0.5 * scene.object_count  # most cubes are out of view
    assert r.data.instance_count == scene.object_count
    assert np.array_equal(culled["hdr"], full["hdr"])


def test_draws_are_front_to_back_within_a_run(gpu):
    scene = many_cubes(500)
    r = create_renderer("lightprepass", gpu)
    r.render(scene, (64, 36))
    order = r.data.order
    view = scene.camera.view_matrix()
    depth = -(scene.world[order][:, :3, 3] @ view[2, :3] + view[2, 3])
    assert len(r.data.draw_list) == 1
    assert np.all(np.diff(depth) >= -0.05)  # quantized depth: front to back


def test_moving_objects_and_hierarchies(gpu):
    scene = Scene(ambient=(1, 1, 1), ev100=0.0)
    scene.camera = Camera(position=(0, 0, 6), target=(0, 0, 0), fov_deg=50)
    group = scene.add_node(translation=(-1.5, 0, 0))
    ball = uv_sphere(0.4, (16, 8))
    child = scene.add(ball, Material(albedo=(1, 0, 0)), position=(0, 0, 0), parent=group)
    r = create_renderer("lightprepass", gpu)

    def column_of_red():
        hdr = r.render(scene, (120, 60), ("hdr",))["hdr"]
        cols = np.flatnonzero((hdr[..., 0] > 0.5).any(0))
        return cols.mean()

    left = column_of_red()
    scene.tree.set_translations([group], [(1.5, 0, 0)])  # move the parent: the child follows
    right = column_of_red()
    assert left < 50 and right > 70
    scene.move([child], translations=[(-1.5, 0, 0)])  # child back to the centre, relative to its parent
    centre = column_of_red()
    assert abs(centre - 59.5) < 3
    with pytest.raises(ValueError):
        scene.world[0, 0, 3] = 5.0  # world matrices are derived: move objects through the tree


def test_cpu_stats_are_reported(gpu):
    scene = many_cubes(300)
    r = create_renderer("lightprepass", gpu)
    r.render(scene, (32, 18))
    cpu = r.data.cpu_ms
    assert cpu["objects"] == 300 and 0 < cpu["visible"] < 300
    assert all(cpu[k] >= 0 for k in ("transforms", "cull", "sort", "pack+upload"))


def dense_cubes(n=3000, seed=2) -> Scene:
    """Cubes packed in a box in front of the camera (most hide others), some textured, with a
    point light; a plane behind them."""
    from prepass.geometry import plane
    from prepass.scene.materials import Texture

    rng = np.random.default_rng(seed)
    scene = Scene(ambient=(0.2, 0.2, 0.2), ev100=0.0)
    scene.camera = Camera(position=(0, 0, 9), target=(0, 0, 0), fov_deg=45)
    pos = np.c_[rng.uniform(-4, 4, n), rng.uniform(-2.5, 2.5, n), rng.uniform(-3, 3, n)]
    q = rng.normal(size=(n, 4))
    cube = box((0.3, 0.3, 0.3))
    scene.add_instances(cube, material=Material(albedo=(0.7, 0.5, 0.3)), translations=pos[: n - 200], rotations=q[: n - 200])
    tex = Texture(np.array([[[250, 30, 30, 255], [30, 250, 30, 255]]], np.uint8), mipmaps=False)
    scene.add_instances(uv_sphere(0.2, (10, 5)), material=Material(albedo=(0.9, 0.9, 0.9), base_color_texture=tex),
                        translations=pos[n - 200:])
    scene.add(plane((20, 20)), Material((0.5, 0.5, 0.5)), position=(0, 0, -4), rotation_deg=(90, 0, 0))
    scene.lights.add_directional((0.3, -0.6, -1), (1, 1, 1), 3.0)
    scene.lights.add_points((0.5, 0.5, 3.5), (1.0, 0.8, 0.6), 20.0, 6.0)
    return scene


@pytest.mark.parametrize("name, msaa", [("lightprepass", 1), ("lightprepass", 4), ("deferred", 1)])
def test_occlusion_culling_changes_nothing_but_the_work(gpu, name, msaa):
    """Two-phase GPU occlusion culling of the geometry pass: over frames where objects move and
    turn, where the camera jumps (last frame's visibility is then wrong) and where new objects
    appear, every image equals the one drawn without it — and most objects are culled. With MSAA
    the multisampled material pass draws everything (an object hidden at every pixel centre can
    still win samples); the odd size makes that matter."""
    from prepass.passes.occlusion import supported

    if not supported(gpu):
        pytest.skip(f"the adapter lacks indirect-first-instance: {gpu.describe()}")
    geo = "geometry" if name == "lightprepass" else "gbuffer"
    scene = dense_cubes()
    on, off = create_renderer(name, gpu, msaa=msaa), create_renderer(name, gpu, msaa=msaa)
    on.update(geo, occlusion=True)
    off.update(geo, occlusion=False)
    size = (192, 108) if msaa == 1 else (97, 61)
    rng = np.random.default_rng(5)
    n = scene.object_count - 1  # the plane stays
    base = scene.world[:n, :3, 3].copy()
    culled = []
    for frame in range(7):
        if frame == 3:  # the camera jumps to the other side
            scene.camera = Camera(position=(2, 1, -9), target=(0, 0, 0), fov_deg=45)
        if frame == 5:  # new objects in front of everything
            scene.add_instances(box((0.5, 0.5, 0.5)), material=Material(albedo=(0.2, 0.4, 0.9)),
                                translations=[(0, 0, 4.5), (1, 0.5, 4.0)])
        scene.move(np.arange(n), translations=base + rng.normal(0, 0.05, (n, 3)), rotations=rng.normal(size=(n, 4)))
        a = on.render(scene, size, ("hdr", "depth"))
        b = off.render(scene, size, ("hdr", "depth"))
        assert a.stats["occlusion"] and not b.stats["occlusion"]
        assert np.array_equal(a["depth"], b["depth"]), f"frame {frame}: depth differs"
        assert np.array_equal(a["hdr"], b["hdr"]), f"frame {frame}: image differs"
        counts = on.data.occlusion.read_counts().sum(0)
        culled.append(1.0 - counts.sum() / on.data.instance_count)
    print(f"{name} msaa {msaa}: fraction of frustum-visible objects culled per frame: {np.round(culled, 2)}")
    assert max(culled[1:3]) > 0.15  # the dense box hides much of itself (measured 0.36 at 192×108)


@pytest.mark.parametrize("name, geo", [("lightprepass", "geometry"), ("deferred", "gbuffer")])
def test_occlusion_draws_runs_of_one_pipeline_in_one_multi_draw(gpu, name, geo, monkeypatch):
    """With the culler's records (phase-major: a phase's runs are consecutive) a span of runs with
    one pipeline and texture set is one multi_draw_indexed_indirect per phase where the device has
    it (GPU.multi_draw, probed): 60 distinct meshes draw in a few calls instead of one per mesh and
    phase, and the frames equal those of one indirect draw per record and of no culling at all."""
    from prepass.passes.occlusion import supported
    from prepass.scene.materials import Texture

    if not supported(gpu):
        pytest.skip(f"the adapter lacks indirect-first-instance: {gpu.describe()}")
    if not gpu.multi_draw:
        pytest.skip(f"the device has no multi-draw: {gpu.describe()}")
    scene = dense_cubes(400)
    rng = np.random.default_rng(2)
    tex = Texture(np.array([[[250, 30, 30, 255], [30, 250, 30, 255]]], np.uint8), mipmaps=False)
    for i in range(60):  # 60 meshes, two texture sets
        mat = Material(albedo=(0.3, 0.6, 0.8)) if i % 3 else Material(albedo=(1, 1, 1), base_color_texture=tex)
        scene.add(box(tuple(rng.uniform(0.1, 0.4, 3))), mat, position=tuple(rng.uniform(-3, 3, 3)))
    images = {}
    for multi in (True, False, None):
        r = create_renderer(name, gpu)
        r.update(geo, occlusion=multi is not None, occlusion_min_objects=0)
        monkeypatch.setattr(gpu, "_multi_draw", bool(multi))
        for _ in range(2):  # the second frame's phase 1 holds last frame's visible objects
            res = r.render(scene, (160, 90), ("hdr", "depth"))
        images[multi] = (res["hdr"], res["depth"], res.stats["draw_calls"], res.stats["occlusion"])
    monkeypatch.setattr(gpu, "_multi_draw", True)
    assert images[True][3] and images[False][3] and not images[None][3]
    for k in (0, 1):
        assert np.array_equal(images[True][k], images[False][k])
        assert np.array_equal(images[True][k], images[None][k])
    assert images[True][2] + 100 < images[False][2]  # ≥ 60 meshes × 2 phases drawn one by one


@pytest.mark.parametrize("name, msaa", [("lightprepass", 1), ("lightprepass", 4), ("forward", 1), ("forward", 4),
                                        ("deferred", 1)])
def test_direct_draws_of_one_pipeline_are_one_multi_draw(gpu, name, msaa, monkeypatch):
    """Without occlusion culling every run's draw is a record of SceneData.direct_args (opaque then
    transparent runs, written once a frame) and a span of runs with one pipeline and texture set is
    one multi_draw_indexed_indirect where the device has it: in run order, so the frames are those
    of one direct draw per run — untextured, textured, masked, blended and mirrored objects, at 1×
    and 4× — in far fewer calls."""
    from prepass.passes.occlusion import supported
    from prepass.scene.materials import Texture

    if not supported(gpu) or not gpu.multi_draw:
        pytest.skip(f"the device lacks indirect-first-instance or multi-draw: {gpu.describe()}")
    scene = Scene(ambient=(0.2, 0.2, 0.2), background=(0.1, 0.1, 0.2))
    scene.camera = Camera(position=(0, 2, 9), target=(0, 0, 0), fov_deg=50)
    scene.lights.add_directional((0.3, -0.6, -1), (1, 1, 1), 3.0)
    rng = np.random.default_rng(4)
    tex = Texture(np.array([[[250, 30, 30, 255], [30, 250, 30, 90]]], np.uint8), mipmaps=False)
    mats = [Material(albedo=(0.3, 0.6, 0.8)), Material(albedo=(1, 1, 1), base_color_texture=tex),
            Material(albedo=(1, 1, 1), base_color_texture=tex, alpha_mode="mask", alpha_cutoff=0.5),
            Material(albedo=(0.9, 0.4, 0.2), alpha_mode="blend", opacity=0.5)]
    for i in range(80):
        scale = (-1.0, 1.0, 1.0) if i % 7 == 0 else (1.0, 1.0, 1.0)  # some mirrored
        scene.add(box(tuple(rng.uniform(0.2, 0.6, 3))), mats[i % 4], position=tuple(rng.uniform(-3, 3, 3)),
                  scale=scale)
    got = {}
    for multi in (True, False):
        monkeypatch.setattr(gpu, "_multi_draw", multi)
        r = create_renderer(name, gpu, msaa=msaa)
        res = r.render(scene, (128, 72), ("hdr",) if msaa > 1 else ("hdr", "depth"))
        got[multi] = res
    monkeypatch.setattr(gpu, "_multi_draw", True)
    assert not got[True].stats.get("occlusion")
    assert np.array_equal(got[True]["hdr"], got[False]["hdr"])
    if msaa == 1:
        assert np.array_equal(got[True]["depth"], got[False]["depth"])
    assert got[True].stats["draw_calls"] + 60 < got[False].stats["draw_calls"]


def test_occlusion_grids_in_rows_change_nothing(gpu):
    """The per-slot occlusion dispatches lay their workgroups out in rows of the device's
    per-dimension limit (65535 workgroups of 64 slots: 4.2 million visible objects in one row):
    with rows forced to 3 workgroups wide (some 2,800 visible slots: 15 rows) the frames and the
    culled counts equal the one-row dispatch's."""
    from prepass.passes.occlusion import supported

    if not supported(gpu):
        pytest.skip(f"the adapter lacks indirect-first-instance: {gpu.describe()}")
    scene = dense_cubes()
    got = []
    for width in (None, 3):
        r = create_renderer("lightprepass", gpu)
        r.update("geometry", occlusion=True)
        frames = []
        for frame in range(3):  # frame 0 draws last frame's (no) visible set, then the culls run
            res = r.render(scene, (192, 108), ("hdr",))
            frames.append((res["hdr"], r.data.occlusion.read_counts().copy()))
            r.data.occlusion.dispatch_width = width
        got.append(frames)
    assert -(-r.data.instance_count // 64) > 3 * 5  # the forced grid has more than 5 rows
    for (a, ca), (b, cb) in zip(*got):
        assert np.array_equal(a, b) and np.array_equal(ca, cb)
    assert got[1][-1][1].sum() < scene.object_count  # something was culled


def test_occlusion_options_and_fallbacks(gpu, monkeypatch):
    from prepass.errors import ParameterError
    from prepass.passes import occlusion
    from prepass.passes.occlusion import pyramid_levels

    # the pyramid: level 0 halves rounding up, then halving rounding down to 1×1, packed
    lv = pyramid_levels((1280, 720))
    assert lv[0] == (0, 640, 360) and lv[1] == (640 * 360, 320, 180) and lv[-1][1:] == (1, 1)
    assert [x[1:] for x in lv[3:6]] == [(80, 45), (40, 22), (20, 11)]
    assert pyramid_levels((1, 1)) == [(0, 1, 1)]
    scene = dense_cubes(600)
    r = create_renderer("lightprepass", gpu)
    assert not r.render(scene, (64, 36)).stats["occlusion"]  # auto: below occlusion_min_objects
    r.update("geometry", occlusion_min_objects=500)
    assert r.render(scene, (64, 36)).stats["occlusion"] == occlusion.supported(gpu)
    monkeypatch.setattr(occlusion, "FEATURE", "no-such-feature")  # an adapter without it: direct draws
    assert not r.render(scene, (64, 36)).stats["occlusion"]
    for bad in ({"occlusion": "sometimes"}, {"occlusion_min_objects": -3}):
        with pytest.raises(ParameterError, match="geometry occlusion"):
            r.update("geometry", **bad)


def test_occlusion_culling_with_motion_vectors(gpu):
    """The velocity pass of motion blur draws the frame's meshes again: through the occlusion
    culler's lists when it culled. Moving cubes under a physical camera: the velocity target and the
    blurred image equal those drawn without culling."""
    from prepass.passes.occlusion import supported
    from prepass.scene import PhysicalCamera

    if not supported(gpu):
        pytest.skip(f"the adapter lacks indirect-first-instance: {gpu.describe()}")
    scene = dense_cubes(2500)
    scene.camera = PhysicalCamera(position=(0, 0, 9), target=(0, 0, 0), fov_deg=45, aperture=16, shutter=1 / 8,
                                  iso=100)
    scene.camera.dof = False
    on, off = create_renderer("lightprepass", gpu), create_renderer("lightprepass", gpu)
    for r in (on, off):
        r.update("motion_blur", always_draw=True)
    on.update("geometry", occlusion=True)
    off.update("geometry", occlusion=False)
    n = scene.object_count - 1
    base = scene.world[:n, :3, 3].copy()
    size = (160, 90)
    for frame in range(3):
        scene.move(np.arange(n), translations=base + (0.05 * frame, 0.0, 0.0))
        a = on.run_frame(scene, size, ("motion.velocity", "output.color"))[1]
        b = off.run_frame(scene, size, ("motion.velocity", "output.color"))[1]
        assert on.frame.pass_named("motion_blur").active
        assert np.array_equal(a["motion.velocity"], b["motion.velocity"]), f"frame {frame}"
        assert np.array_equal(a["output.color"], b["output.color"]), f"frame {frame}"
    assert np.abs(a["motion.velocity"]).max() > 0.5  # the cubes do move on screen


def test_a_scene_beyond_the_storage_binding_limit_gets_a_clear_error(gpu):
    """More visible objects (or lights) than one storage binding holds: a ParameterError that says
    how many fit, raised before anything is drawn — not a wgpu validation error from a bind group.
    The device's real limit (128 MiB here, 1,048,576 objects) is lowered to 4 KiB for the test."""
    from prepass.errors import ParameterError

    scene = many_cubes(2000)
    r = create_renderer("lightprepass", gpu)
    r.data.binding_limit = 4096  # 32 instance records of 128 bytes
    with pytest.raises(ParameterError, match=r"visible objects need a [\d,]+-byte storage buffer .* at most 32 visible objects per frame fit"):
        r.render(scene, (160, 90))
    r.data.binding_limit = 1 << 20  # 8192 objects fit, but 100,000 point lights (48 bytes each) do not
    scene.lights.add_points(np.zeros((100_000, 3)) + (0, 0, -50), range=0.1)
    with pytest.raises(ParameterError, match=r"100,000 point lights need a 8,388,608-byte storage buffer .* at most 21,845 point lights"):
        r.render(scene, (160, 90))
    r.data.binding_limit = 1 << 27  # the limit back: the same scene renders — on a GPU (a CPU
    if gpu.is_cpu:  # adapter draws at most CPU_MAX_LIGHTS, and says so: test_renderers.py)
        with pytest.raises(ParameterError, match="100,001 lights: on this CPU adapter"):
            r.render(scene, (160, 90))
        scene.lights.point = {k: v[:10_000] for k, v in scene.lights.point.items()}
    assert r.render(scene, (160, 90), ("color",))["color"].shape == (90, 160, 4)
    # with a shadowed light every object (not only the visible ones) has a world matrix for the
    # shadow casters: 2,000 × 64 bytes do not fit 64 KiB, though the ~200 visible objects do
    shadowed = many_cubes(2000)
    shadowed.lights.add_directional((0.3, -0.6, -1), (1, 1, 1), 3.0, shadows=True)
    r.data.binding_limit = 1 << 16
    with pytest.raises(ParameterError, match=r"2,000 objects in a scene with shadows need .* at most 1,024 objects"):
        r.render(shadowed, (160, 90))


@pytest.mark.parametrize("name", ["lightprepass", "forward", "deferred"])
def test_removing_and_adding_objects_between_frames(gpu, name):
    """A renderer that drew a scene draws it right after objects were removed and others added —
    the same count again, so nothing keyed on the count alone can be trusted: every frame equals
    a fresh renderer's, the cached shadow maps (a spot light's, a sun's cascades) included."""
    scene = Scene(ambient=(0.1, 0.1, 0.1), ev100=0.0)
    scene.camera = Camera(position=(0, 3, 7), target=(0, 0, 0), fov_deg=45)
    slab = box((8, 0.2, 8))
    scene.add(slab, Material(albedo=(0.8, 0.8, 0.8)), position=(0, -0.1, 0))
    ball = uv_sphere(0.5, (16, 8))
    left = scene.add(ball, Material(albedo=(1, 0.2, 0.2)), position=(-1.5, 0.5, 0))
    scene.add(ball, Material(albedo=(0.2, 1, 0.2)), position=(1.5, 0.5, 0))
    scene.lights.add_directional((0.3, -1, -0.4), (1, 1, 1), 2.0, shadows=True)
    scene.lights.add_spots((0, 4, 2), (0, -1, -0.3), (1, 1, 1), 40.0, range=10.0, outer_angle_deg=50,
                           shadows=True)
    r = create_renderer(name, gpu)
    size = (96, 64)
    r.render(scene, size)
    scene.remove([left])
    # the last row now holds another mesh (the slab's, stood up): other bounds, other shadows
    scene.add(slab, Material(albedo=(0.2, 0.2, 1)), position=(0, 1.0, 1.5), rotation_deg=(90, 0, 0), scale=0.15)
    assert scene.object_count == 3 and len(scene.meshes) == 2
    got = r.render(scene, size, ("hdr",))["hdr"]
    want = create_renderer(name, gpu).render(scene, size, ("hdr",))["hdr"]
    assert np.array_equal(got, want)


@pytest.mark.parametrize("name", ["lightprepass", "forward"])
def test_removed_objects_take_their_meshes_and_texture_sets_with_them(gpu, name):
    """A scene that keeps adding objects of new meshes and textures and removing old ones holds —
    and its renderer uploads — only what its objects use (before: every mesh and textured material
    ever added stayed in scene.meshes / texture_sets, and each new mesh re-uploaded all of them).
    Each frame equals a fresh renderer's."""
    from prepass.scene.materials import Texture

    scene = Scene(ambient=(1, 1, 1), ev100=0.0)
    scene.camera = Camera(position=(0, 0, 6), target=(0, 0, 0), fov_deg=45)
    keep = scene.add(box((1, 1, 1)), Material(albedo=(0.5, 0.5, 0.5)), position=(-1.5, 0, 0))
    r = create_renderer(name, gpu)
    size = (64, 48)
    last = None
    for i in range(6):
        if last is not None:
            scene.remove([last])
        colour = np.array([40 * i, 255 - 40 * i, 128, 255], np.uint8)
        tex = Texture(np.broadcast_to(colour, (2, 2, 4)).copy(), mipmaps=False)
        last = scene.add(uv_sphere(0.5 + 0.05 * i, (12, 6)), Material(base_color_texture=tex), position=(1, 0, 0))
        assert len(scene.meshes) == 2 and len(scene.texture_sets) == 2
        got = r.render(scene, size, ("hdr",))["hdr"]
        assert np.array_equal(got, create_renderer(name, gpu).render(scene, size, ("hdr",))["hdr"])
    scene.remove([last])
    assert len(scene.meshes) == 1 and scene.texture_sets == [None] and keep == 0
    assert np.array_equal(r.render(scene, size, ("hdr",))["hdr"],
                          create_renderer(name, gpu).render(scene, size, ("hdr",))["hdr"])


def test_the_occlusion_cullers_bind_groups_stay_bounded(gpu):
    """A renderer drawn rarely beside another on the same GPU gets new pooled depth views each time
    (the pool drops idle sizes): its occlusion culler's cached bind groups stay bounded (before:
    five more per frame, each holding a destroyed texture)."""
    from prepass.passes.occlusion import supported

    if not supported(gpu):
        pytest.skip(f"the adapter lacks indirect-first-instance: {gpu.describe()}")
    a, b = create_renderer("lightprepass", gpu), create_renderer("lightprepass", gpu)
    b.update("geometry", occlusion=True)
    scene = many_cubes(200)
    for i in range(150):
        a.render(scene, (16, 12))
        if i % 10 == 0:
            b.render(scene, (40, 30))
    assert b.data.occlusion_culler()._groups and len(b.data.occlusion_culler()._groups) <= 66


def test_a_sheared_object_at_the_frames_edge_is_not_culled(gpu):
    """A 45°-turned sphere under a (3, 1, 1)-scaled parent, just left of the view, pokes into it:
    its bounding sphere holds it under the shear, so culling draws it (found in review: the radius
    from the longest column was 1.118 for a farthest point 1.5 away, and the 6 visible pixels were
    lost in all three renderers)."""
    scene = Scene(ambient=(1, 1, 1), ev100=0.0)
    scene.camera = Camera(position=(0, 0, 10), target=(0, 0, 0), fov_deg=40)
    half_w = 10 * np.tan(np.radians(20)) * (96 / 64)
    parent = scene.add_node(translation=(-half_w - 1.3, 0, 0), scale=(3.0, 1.0, 1.0))
    scene.add(uv_sphere(0.5, (32, 16)), Material(albedo=(1, 0, 0)), rotation_deg=(0, 0, 45), parent=parent)
    for name in ("forward", "deferred", "lightprepass"):
        r = create_renderer(name, gpu)
        culled = r.render(scene, (96, 64), ("hdr",))["hdr"]
        r.data.culling = False
        full = r.render(scene, (96, 64), ("hdr",))["hdr"]
        assert (full.sum(-1) > 0).sum() > 0 and np.array_equal(culled, full), name


def test_a_static_scene_updates_no_bounds_and_keeps_its_bvh_current(gpu, monkeypatch):
    """Objects whose tree nodes were not recomputed since the last frame (SceneTree.stamps) keep
    their world bounds: a static scene updates none, so its BVH stays current and culls (found in
    review: every frame refitted every bound, 100,000 static objects cost 26 ms of Python a frame,
    and the documented static-scene BVH never ran). Frames after moves — also two tree updates
    between frames, and a re-posed mesh — equal a fresh renderer's, bounds and picture alike."""
    import prepass.scene.spatial as spatial

    monkeypatch.setattr(spatial, "BVH_MIN_OBJECTS", 500)  # the crossover, scaled down to the test
    scene = many_cubes(3000)
    r = create_renderer("lightprepass", gpu)
    size = (96, 64)
    r.render(scene, size, ("hdr",))
    version = r.data.spatial._version
    r.render(scene, size, ("hdr",))
    assert r.data.spatial._version == version  # no bounds changed
    assert r.data.spatial.stats.method == "bvh"
    assert scene.world is scene.world  # the scene gathers its world matrices once per change
    world = scene.world
    helper = scene.add_node(translation=(0.0, 0.0, 0.0))  # a node without objects moves (a light's):
    scene.tree.set_translations([helper], [(1.0, 2.0, 3.0)])
    assert scene.world is world  # the same array (found in review: every object copied)

    def check():
        got = r.render(scene, size, ("hdr",))
        fresh = create_renderer("lightprepass", gpu)
        want = fresh.render(scene, size, ("hdr",))
        for a, b in zip(r.data.spatial.world_spheres, fresh.data.spatial.world_spheres):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(r.data._mirrored, fresh.data._mirrored)
        assert np.array_equal(got["hdr"], want["hdr"])
        assert r.data.instance_count == fresh.data.instance_count

    rng = np.random.default_rng(1)
    ids = rng.choice(scene.object_count, 20, replace=False)
    scene.move(ids, translations=rng.uniform(-2, 2, (20, 3)))
    check()
    scene.move(ids[:5], scales=np.full((5, 3), 3.0))
    _ = scene.world  # an update between frames: the next frame must still see the first edit
    scene.move(ids[5:8], scales=np.array([[-1.0, 1.0, 1.0]] * 3))  # mirrored now
    check()
    parent = scene.add_node(translation=(0.0, 0.0, 0.0))
    scene.tree.reparent(scene.object_nodes[ids[10:12]], parent)
    _ = scene.world
    scene.tree.set_translations([parent], [(1.0, 0.5, 0.0)])  # moves its new children
    check()


def test_objects_scaled_to_nothing_are_not_drawn(gpu):
    """An object whose world bounding sphere has radius 0 (scale 0: how glTF animations hide a part)
    draws no pixel, so the renderer leaves it out of the frame's instances and draws; one flattened
    along one axis (scale (1, 0, 1)) still shows its faces. The image equals the one without the
    hidden objects."""
    s = Scene(ambient=(0.3, 0.3, 0.3))
    s.camera = Camera(position=(0, 3, 6), target=(0, 0, 0), fov_deg=50)
    s.lights.add_directional((0.3, -1, -0.5), (1, 1, 1), 3.0, shadows=True)
    s.lights.add_points([(0, 2, 1)], intensity=5.0, range=6.0, shadows=True)
    s.add(plane((8, 8)), Material(albedo=(0.5, 0.5, 0.5)), position=(0, -0.5, 0))
    s.add(box((1, 1, 1)), Material(albedo=(0.8, 0.3, 0.2)), position=(-1, 0, 0))
    s.add(box((1, 1, 1)), Material(albedo=(0.2, 0.8, 0.3)), position=(1, 0, 0), scale=(1, 0, 1))
    r = create_renderer("lightprepass", gpu)
    first = r.render(s, (96, 54), ("hdr",))  # (the first frame draws every shadow map)
    want, drawn = first["hdr"], first.stats["draw_calls"]
    s.add_instances(box((1, 1, 1)), material=Material(albedo=(0.2, 0.3, 0.9)), translations=[(0, 0, 0)] * 50,
                    scales=[(0, 0, 0)] * 50)
    got = r.render(s, (96, 54), ("hdr",))["hdr"]
    assert r.data.instance_count == 3
    assert np.array_equal(got, want)
    r2 = create_renderer("lightprepass", gpu)  # every shadow map drawn afresh, the hidden objects there
    assert r2.render(s, (96, 54)).stats["draw_calls"] == drawn  # no view draw, no caster draw of them


def test_shadow_map_draws_of_one_pipeline_are_one_multi_draw(gpu, monkeypatch):
    """The shadow maps' casters of a tile (a cascade, a spot tile, a cube face, a paraboloid half)
    with one pipeline and texture set are one multi_draw_indexed_indirect where the device has it:
    the maps, and so the frames, equal those of one draw per caster run — 40 distinct meshes,
    masked and opaque, under a shadowed sun, spot and cube and paraboloid point lights — in far fewer
    calls."""
    from prepass.passes.occlusion import supported
    from prepass.scene.materials import Texture

    if not supported(gpu) or not gpu.multi_draw:
        pytest.skip(f"the device lacks indirect-first-instance or multi-draw: {gpu.describe()}")
    scene = Scene(ambient=(0.1, 0.1, 0.1))
    scene.camera = Camera(position=(0, 5, 9), target=(0, 0, 0), fov_deg=55)
    scene.add(plane((14, 14)), Material(albedo=(0.6, 0.6, 0.6)), position=(0, -0.01, 0))
    rng = np.random.default_rng(6)
    tex = Texture(np.array([[[250, 250, 250, 255], [30, 30, 30, 40]]], np.uint8), mipmaps=False)
    mats = [Material(albedo=(0.7, 0.5, 0.3)), Material(albedo=(1, 1, 1), base_color_texture=tex, alpha_mode="mask",
                                                       alpha_cutoff=0.5)]
    for i in range(40):
        scene.add(box(tuple(rng.uniform(0.2, 0.7, 3))), mats[i % 2],
                  position=(rng.uniform(-4, 4), rng.uniform(0.2, 1.5), rng.uniform(-4, 4)))
    scene.lights.add_directional((0.4, -1, -0.3), (1, 1, 1), 3.0, shadows=True)
    scene.lights.add_spots([(0, 4, 3)], [(0, -1, -0.6)], intensity=20.0, range=10.0, shadows=True)
    scene.lights.add_points([(2, 2.5, 0), (-2, 2.5, 0)], intensity=8.0, range=8.0, shadows=True,
                            shadow_kind=["cube", "paraboloid"])
    got = {}
    for multi in (True, False):
        monkeypatch.setattr(gpu, "_multi_draw", multi)
        res = create_renderer("lightprepass", gpu).render(scene, (128, 72), ("hdr",))
        got[multi] = res
    monkeypatch.setattr(gpu, "_multi_draw", True)
    assert np.array_equal(got[True]["hdr"], got[False]["hdr"])
    assert got[True].stats["draw_calls"] + 100 < got[False].stats["draw_calls"]
