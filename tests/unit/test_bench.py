"""``prepass bench`` (prepass/bench.py, prepass/peers): scene builders give the specified scenes,
the bytes estimate matches hand-computed values, the JSON records have exactly the stable keys
(one per renderer and count, plus peers), the plot is a PNG, scene files work and bad inputs exit
2 leaving no file. Everything runs in a short mode (tiny size, 2 frames, 1 warm-up); nothing here
asserts anything about times."""

from __future__ import annotations

import importlib.util
import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from click.testing import CliRunner

from prepass import bench as B
from prepass.cli import main
from prepass.errors import ParameterError
from prepass.renderers import RENDERERS

REPO = Path(__file__).resolve().parents[2]
SHORT = ["--size", "64x36", "--frames", "2", "--warmup", "1"]
HAVE_PYGFX = importlib.util.find_spec("pygfx") is not None

TINY_SCENE = """\
[render]
size = [48, 32]

[camera]
position = [0, 2, 5]
target = [0, 0.5, 0]

[[light]]
type = "directional"
direction = [-0.3, -1, -0.4]
intensity = 3

[[light]]
type = "point"
position = [1, 1.5, 1]
intensity = 20
range = 5

[[object]]
shape = "plane"
size = [10, 10]

[[object]]
shape = "box"
position = [0, 0.5, 0]
"""


def run_cli(args):
    return CliRunner().invoke(main, ["bench", *args], catch_exceptions=False)


def check_records(records, expected_pairs):
    assert isinstance(records, list)
    assert [(r["renderer"], r["n"]) for r in records] == expected_pairs
    for r in records:
        assert tuple(r) == B.RECORD_KEYS  # exactly the stable keys (+ "extra"), in order
        assert set(B.STABLE_KEYS) <= set(r)
        for k in ("median_ms", "min_ms", "max_ms", "cpu_ms"):
            assert isinstance(r[k], float) and math.isfinite(r[k]) and r[k] > 0, (k, r)
        assert r["min_ms"] <= r["median_ms"] <= r["max_ms"]
        assert r["frames"] == 2
        assert isinstance(r["adapter"], str) and r["adapter"].strip()
        assert r["peer"] in (None, "pygfx", "pyrender")
        assert isinstance(r["extra"], dict) and r["extra"]["error"] is None
        if r["peer"] is None and r["renderer"] == "lightprepass":
            path, cull = r["extra"]["light_path"], r["extra"]["tiled_cull"]
            assert (path, cull in ("subgroup", "separate")) == ("tiled", True) or (path, cull) == ("volumes", None)


def is_png(path: Path) -> bool:
    from PIL import Image

    if path.read_bytes()[:8] != b"\x89PNG\r\n\x1a\n":
        return False
    with Image.open(path) as im:
        im.verify()
    return True


# -- scene builders ------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 4, 64])
def test_lights_scene_is_the_specified_grid(n):
    from prepass.geometry import uv_sphere

    s = B.lights_scene(n)
    assert s.object_count == 100 and len(s.meshes) == 1
    mesh = s.meshes[0]
    ref = uv_sphere(radius=0.4, segments=(32, 16))
    assert mesh.vertex_count == ref.vertex_count and mesh.triangle_count == ref.triangle_count
    np.testing.assert_allclose(np.linalg.norm(mesh.positions, axis=1), 0.4, atol=1e-6)
    # a 10×10 grid one unit apart, centred, in the XY plane at z = 0, no rotation or scale
    np.testing.assert_allclose(s.world[:, :3, :3], np.broadcast_to(np.eye(3), (100, 3, 3)))
    t = s.world[:, :3, 3]
    np.testing.assert_allclose(t[:, 2], 0.0)
    for axis in (0, 1):
        np.testing.assert_allclose(np.unique(t[:, axis]), np.arange(10) - 4.5)
    np.testing.assert_allclose(t.mean(axis=0), 0.0, atol=1e-12)
    # the camera on +Z looks at the grid and frames it
    assert s.camera.position[2] > 0 and np.allclose(s.camera.position[:2], 0)
    proj = s.camera.projection_matrix(16 / 9)
    clip = proj @ s.camera.view_matrix() @ np.c_[t, np.ones(100)].T
    ndc = clip[:2] / clip[3]
    assert np.abs(ndc).max() < 1.0
    # n point lights of range 3 just in front of the grid, reproducible
    assert s.lights.counts == {"directional": 0, "point": n, "spot": 0}
    np.testing.assert_allclose(s.lights.point["range"], 3.0)
    p = s.lights.point["position"]
    assert ((p[:, 2] >= 0.5) & (p[:, 2] <= 1.0)).all() and (np.abs(p[:, :2]) <= 5.0).all()
    np.testing.assert_array_equal(p, B.lights_scene(n).lights.point["position"])


@pytest.mark.parametrize("n", [100, 1000])
def test_objects_scene_has_n_cubes_each_its_own_transform(n):
    s = B.objects_scene(n)
    assert s.object_count == n and len(s.meshes) == 1
    assert s.meshes[0].vertex_count == 24 and s.meshes[0].triangle_count == 12  # a box
    assert len(np.unique(s.world.reshape(n, -1).round(9), axis=0)) == n
    r = s.world[:, :3, :3]
    np.testing.assert_allclose(r @ r.transpose(0, 2, 1), np.broadcast_to(np.eye(3), (n, 3, 3)), atol=1e-9)
    assert s.lights.counts == {"directional": 1, "point": 0, "spot": 0}
    # in front of the camera
    view = s.camera.view_matrix()
    z = (view @ np.c_[s.world[:, :3, 3], np.ones(n)].T)[2]
    assert (z < -s.camera.near).all()


def test_empty_scene_and_unknown_names():
    s = B.bench_scene("empty", 0)
    assert s.object_count == 0 and len(s.lights) == 0
    with pytest.raises(ParameterError, match="unknown bench scene"):
        B.bench_scene("nope", 1)
    with pytest.raises(ParameterError, match="0..0"):
        B.bench_scene("empty", 2)
    assert B.parse_counts(None, "lights") == (1, 4, 16, 64, 256, 1024)
    assert B.parse_counts(None, "objects") == (100, 1000, 10000)
    assert B.parse_counts("1, 64,256", "lights") == (1, 64, 256)
    for bad in ("", "1,,2", "x", "1.5", "-1"):
        with pytest.raises(ParameterError):
            B.parse_counts(bad, "lights")


# -- bytes estimate ----------------------------------------------------------------------------
def one_light_scene(kind="directional", position=(0.0, 0.0, -10.0), light_range=1.0):
    from prepass.scene import Camera, Scene

    s = Scene(camera=Camera(position=(0, 0, 0), target=(0, 0, -1), fov_deg=90.0, near=0.1))
    if kind == "directional":
        s.lights.add_directional((0, -1, 0))
    else:
        s.lights.add_points(position, range=light_range)
    return s


def test_bytes_estimate_by_hand_one_directional_light():
    # 4×2 pixels, one directional light: it shades all 8 pixels.
    s, size, px = one_light_scene(), (4, 2), 8
    depth, normals, f16, rgba8 = 4, 8, 8, 4
    lpp = B.bytes_estimate("lightprepass", s, size)
    # geometry writes depth+normals, light buffer cleared, material writes HDR, output writes colour,
    # plus per light pixel the light buffer's write; reads: material depth+normals+light buffer, output HDR,
    # readback colour, per light pixel depth+normals+light buffer
    assert lpp["light_pixels"] == px
    assert lpp["written"] == px * (depth + normals + f16 + f16 + rgba8) + px * f16 == 320
    assert lpp["read"] == px * (depth + normals + f16 + f16 + rgba8) + px * (depth + normals + f16) == 416
    fwd = B.bytes_estimate("forward", s, size)
    assert fwd["written"] == px * (depth + f16 + rgba8) == 128  # lights: 0 target bytes
    assert fwd["read"] == px * (depth + f16 + rgba8) == 128
    dfr = B.bytes_estimate("deferred", s, size)
    # G-buffer: depth, normals, albedo, specular, emissive; the ambient pass reads depth, albedo and
    # emissive and writes HDR; per light pixel depth, normals, albedo, specular and the HDR's RMW
    assert dfr["written"] == px * (depth + normals + 3 * f16 + f16 + rgba8) + px * f16 == 448
    assert dfr["read"] == px * (depth + 2 * f16 + f16 + rgba8) + px * (depth + normals + f16 + f16 + f16) == 544
    # tiled light culling: the clear and the shade write the light buffer once each, the cull
    # and the shade read depth + normals; no per-light target traffic
    tiled = B.bytes_estimate("lightprepass/tiled", s, size)
    assert tiled["written"] == px * (depth + normals + f16 + f16 + f16 + rgba8) == 320
    assert tiled["read"] == px * (depth + normals + depth + normals + depth + normals + f16 + f16 + rgba8) == 448
    s.lights.add_points((0, 0, -5), range=2.0)  # more lights: the same traffic
    assert B.bytes_estimate("lightprepass/tiled", s, size)["read"] == tiled["read"]
    # but a shadowed light keeps its volume: its pixels' light-buffer blend and G-buffer reads
    # (found in review: left out)
    s.lights.set_shadows("directional", 0)
    shadowed = B.bytes_estimate("lightprepass/tiled", s, size)
    assert shadowed["written"] == tiled["written"] + px * f16
    assert shadowed["read"] == tiled["read"] + px * (depth + normals + f16)
    assert B.bytes_estimate("no-such-renderer", s, size) is None


def test_bytes_estimate_adds_ssao_and_ssgi():
    """Where the scene turns them on, SSAO (gather, two blur passes, the ambient read) and SSGI (the
    shading pass's albedo, gather, blur, composite) add their per-pixel target traffic."""
    s, size, px = one_light_scene(), (4, 2), 8
    depth, f16, r16, f32x4 = 4, 8, 2, 16
    base = B.bytes_estimate("lightprepass", s, size)
    s.ssao_options = {"enabled": True}
    ao = B.bytes_estimate("lightprepass", s, size)
    assert ao["written"] - base["written"] == px * (f32x4 + 3 * r16)  # normals; raw, blur, ao
    # normals read depth; the gather depth + normals; each blur pass depth + normals + its input; the shading ao
    assert ao["read"] - base["read"] == px * (depth + (depth + f32x4) + 2 * (depth + f32x4 + r16) + r16)
    s.ssao_options = {"enabled": True, "blur": False}
    assert B.bytes_estimate("lightprepass", s, size)["written"] - base["written"] == px * (f32x4 + 2 * r16)
    s.ssao_options = {}
    s.ssgi_options = {"enabled": True}
    gi = B.bytes_estimate("lightprepass", s, size)
    assert gi["written"] - base["written"] == px * (f32x4 + 5 * f16)  # normals; albedo, raw, blur, gi, ssgi.hdr
    assert gi["read"] - base["read"] == px * (depth + (depth + f32x4 + f16) + 2 * (depth + f32x4 + f16)
                                              + (depth + 3 * f16))
    d0 = B.bytes_estimate("deferred", one_light_scene(), size)
    assert B.bytes_estimate("deferred", s, size)["written"] - d0["written"] == px * (f32x4 + 4 * f16)  # no albedo
    # half resolution: the half grid (a 5×3 frame: 3×2 texels) gets the depths (one pixel's each),
    # normals, raw, blur and the blurred result; the upsample reads depth, the half depths, normals and
    # result per pixel
    s.ssgi_options = {}
    s.ssao_options = {"enabled": True, "resolution": "half"}
    size, px, hx = (5, 3), 15, 6
    base = B.bytes_estimate("lightprepass", one_light_scene(), size)
    half = B.bytes_estimate("lightprepass", s, size)
    assert half["written"] - base["written"] == hx * (depth + f32x4 + 3 * r16) + px * r16
    assert half["read"] - base["read"] == (hx * (depth + depth + (depth + f32x4) + 2 * (depth + f32x4 + r16))
                                           + px * (depth + depth + f32x4 + r16) + px * r16)


def test_bytes_estimate_uses_the_target_table():
    from prepass.frame.resources import TARGETS
    from prepass.gpu.readback import FORMAT_INFO

    for steps in B.TRAFFIC.values():
        for step in steps:
            for t in step.reads + step.writes:
                fmt = TARGETS[t][0] if t in TARGETS else B.FALLBACK_FORMATS[t]
                assert B.target_bytes(t) == FORMAT_INFO[fmt][0]
    for name in RENDERERS:  # every available renderer is described
        assert name in B.TRAFFIC


def test_light_pixels_bounding_rectangle_by_hand():
    # fov 90°, 100×100 pixels: NDC = tan(angle). A sphere of radius R at distance 10 straight ahead
    # spans tan(asin(R/10)) = 0.5 when R = 10·sin(atan(0.5)): a 50×50 pixel rectangle.
    R = 10.0 * math.sin(math.atan(0.5))
    s = one_light_scene("point", (0.0, 0.0, -10.0), R)
    assert B.light_pixels(s, (100, 100), volume_scale=1.0).tolist() == [2500]
    # clipped to the viewport: the same sphere centred on the right edge keeps half its width
    x = 10.0 * math.tan(math.atan(1.0))  # at NDC x = 1 (angle 45°)
    s = one_light_scene("point", (x, 0.0, -10.0), R)
    (clipped,) = B.light_pixels(s, (100, 100), volume_scale=1.0)
    # its silhouette spans 45° ± asin(R/(10√2)) = 26.57°…63.43° across: NDC 0.5 to past the edge, 25 px
    # wide, and 50 px high
    assert clipped == 1250
    # a sphere across the near plane from in front (not wholly behind it) still counts
    (near,) = B.light_pixels(one_light_scene("point", (0.0, 0.0, -0.3), 0.25), (100, 100), volume_scale=1.0)
    assert near > 0
    # camera inside the light: the whole viewport; wholly behind the camera: nothing
    assert B.light_pixels(one_light_scene("point", (0, 0, -1), 3.0), (100, 100)).tolist() == [10000]
    assert B.light_pixels(one_light_scene("point", (0, 0, 10), 3.0), (100, 100)).tolist() == [0]
    # the real volume circumscribes the sphere: the default estimate is larger (an upper bound)
    s = one_light_scene("point", (0.0, 0.0, -10.0), R)
    assert B.light_pixels(s, (100, 100))[0] > 2500


def test_light_pixels_of_a_spot_are_those_of_the_sphere_around_its_cone():
    """A spot light's estimate is the sphere centred half-way along its axis around the cylinder
    enclosing its cone volume (24-sided: the polygon circumscribes the circle); no test had a spot
    light (found by mutations in review)."""
    from prepass.scene import Camera, Scene

    s = Scene(camera=Camera(position=(0, 0, 0), target=(0, 0, -1), fov_deg=90.0, near=0.1))
    s.lights.add_spots((1.0, 0.5, -5.0), (0, 0, -1), range=8.0, inner_angle_deg=10, outer_angle_deg=30)
    radius = math.hypot(4.0, 8.0 * math.tan(math.radians(30)) / math.cos(math.pi / 24))
    proj = s.camera.projection_matrix(1.0)
    want = B.sphere_screen_pixels(np.array([[1.0, 0.5, -9.0]]), np.array([radius]), proj, (100, 100))
    assert B.light_pixels(s, (100, 100)).tolist() == want.tolist()
    assert 0 < want[0] < 10000



def test_a_spots_sphere_holds_its_drawn_volume_and_touches_it():
    """Independently of the estimate's own formula: every vertex of the spot's drawn volume (the
    renderer's cone mesh, scaled by range·tan(outer) across and range along the axis as
    light_common.wgsl places it, at any roll about the axis) lies in the sphere the pixel estimate
    bounds, and the base polygon's corners lie on it (found by the session-17 mutation audit: the
    polygon factor, the centre's place along the axis and the half length were untested)."""
    from prepass.renderers.scene_data import cone_volume
    from prepass.scene.lights import LightSet

    mesh = cone_volume().astype(np.float64)
    for direction in ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.3, -0.4, -0.8)):
        for outer in (8.0, 30.0, 60.0):
            lights = LightSet()
            lights.add_spots((-1.0, 0.4, -9.0), direction, range=5.0, inner_angle_deg=outer / 2,
                             outer_angle_deg=outer)
            (centre,), (radius,) = B.spot_spheres(lights.spot)
            d = np.asarray(direction) / np.linalg.norm(direction)
            x = np.cross(d, [0.0, 1.0, 0.0] if abs(d[1]) < 0.9 else [1.0, 0.0, 0.0])
            x /= np.linalg.norm(x)
            y = np.cross(d, x)
            across = 5.0 * math.tan(math.radians(outer))
            for roll in np.linspace(0.0, 2.0 * np.pi / 24, 4):
                xr, yr = np.cos(roll) * x + np.sin(roll) * y, -np.sin(roll) * x + np.cos(roll) * y
                world = np.array([-1.0, 0.4, -9.0]) + (mesh * [across, across, 5.0]) @ np.stack([xr, yr, d])
                dist = np.linalg.norm(world - centre, axis=1)
                assert dist.max() <= radius * (1 + 1e-6) and dist.max() >= radius * (1 - 1e-6), (direction, outer)


# -- the command -------------------------------------------------------------------------------
def test_bench_json_and_plot(gpu, tmp_path):
    out = tmp_path / "bench.json"
    res = run_cli(["lights", "--n", "1,4", *SHORT, "--json", str(out)])
    assert res.exit_code == 0, res.output
    records = json.loads(out.read_text())
    names = list(RENDERERS)
    check_records(records, [(r, n) for n in (1, 4) for r in names])
    assert all(r["scene"] == "lights" and r["peer"] is None for r in records)
    assert all(r["extra"]["bytes_written"] > 0 and r["extra"]["bytes_read"] > 0 for r in records)
    assert records[0]["extra"]["lights"]["point"] == 1
    # --plot defaults to next to --json (when matplotlib is there; else the command says so)
    if B.have_matplotlib():
        assert is_png(out.with_suffix(".png"))
    else:
        assert "matplotlib is not installed" in res.output and not out.with_suffix(".png").exists()
    # the terminal table names the adapter and every renderer
    assert records[0]["adapter"] in res.output
    for r in names:
        assert r in res.output
    if "timestamp-query" in gpu.features:
        assert all(isinstance(r["extra"]["gpu_ms"], dict) for r in records)
    else:
        assert "n/a (adapter has no timestamp-query" in res.output


@pytest.mark.skipif(not HAVE_PYGFX, reason="pygfx is not installed (extra prepass[peers])")
def test_bench_compare_pygfx(gpu, tmp_path):
    out, plot = tmp_path / "peers.json", tmp_path / "peers.png"
    res = run_cli(["lights", "--n", "1,4", "--renderer", "lightprepass", *SHORT, "--compare", "pygfx",
                   "--json", str(out), "--plot", str(plot)])
    assert res.exit_code == 0, res.output
    records = json.loads(out.read_text())
    check_records(records, [("lightprepass", 1), ("pygfx", 1), ("lightprepass", 4), ("pygfx", 4)])
    assert [r["peer"] for r in records] == [None, "pygfx", None, "pygfx"]
    assert "ratio prepass/peer" in res.output
    for r in records[1::2]:  # a peer's frames too, in the order timed
        assert len(r["extra"]["frame_ms"]) == r["frames"] == 2
        assert r["median_ms"] == pytest.approx(statistics.median(r["extra"]["frame_ms"]), abs=1e-3)
    assert is_png(plot) if B.have_matplotlib() else not plot.exists()


@pytest.mark.skipif(not HAVE_PYGFX, reason="pygfx is not installed (extra prepass[peers])")
def test_the_pygfx_peer_frames_a_cropped_lens_as_prepass_does(gpu):
    """A physical camera cropped to the image (a full-frame lens at 16:9: 22.9° high) reaches pygfx
    as a plain camera of that vertical field of view does (found by the mutation audit: the peer
    could have taken fov_deg, the sensor's 27.0°)."""
    from prepass.peers import get_peer
    from prepass.scene import Camera, PhysicalCamera, Scene

    size = (160, 90)
    phys = Scene(camera=PhysicalCamera(position=(0, 1, 5), target=(0, 0, 0), model="full-frame 50mm f/1.8"))
    plain = Scene(camera=Camera(position=(0, 1, 5), target=(0, 0, 0), fov_deg=phys.camera.fov_y_deg(16 / 9)))
    assert phys.camera.fov_y_deg(16 / 9) < phys.camera.fov_deg - 3
    peer = get_peer("pygfx", dict(gpu.adapter.info))
    try:
        cams = [peer.build(s, size)[1] for s in (phys, plain)]
        assert cams[0].fov == pytest.approx(cams[1].fov)
        np.testing.assert_allclose(cams[0].projection_matrix, cams[1].projection_matrix, rtol=1e-6)
    finally:
        peer.close()


@pytest.mark.skipif(importlib.util.find_spec("pyrender") is None, reason="pyrender is not installed")
def test_bench_compare_pyrender_records_or_reports(gpu, tmp_path):
    """pyrender needs a headless GL (EGL/OSMesa): either it measures, or its record says why not."""
    out = tmp_path / "pyrender.json"
    res = run_cli(["lights", "--n", "16", "--renderer", "lightprepass", *SHORT, "--compare", "pyrender",
                   "--json", str(out)])
    assert res.exit_code == 0, res.output
    own, peer = json.loads(out.read_text())
    assert tuple(peer) == B.RECORD_KEYS and peer["peer"] == "pyrender" and peer["n"] == 16
    if peer["extra"]["error"] is None:
        check_records([own, peer], [("lightprepass", 16), ("pyrender", 16)])
        assert peer["extra"]["lights_used"]["point"] == 4  # pyrender shades at most 4 per type
    else:
        assert peer["median_ms"] is None and "FAILED" in res.output


def test_bench_peer_not_installed_exits_2(tmp_path, monkeypatch):
    import prepass.peers

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(prepass.peers, "peer_missing", lambda name: f"peer {name!r} is not installed: pip ...")
    res = run_cli(["--compare", "pygfx", "--json", "out.json"])
    assert res.exit_code == 2 and "is not installed" in res.output
    assert list(tmp_path.iterdir()) == []


def test_bench_scene_file(gpu, tmp_path):
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_SCENE)
    out = tmp_path / "tiny.json"
    res = run_cli([str(scene), "--renderer", "lightprepass", "--frames", "2", "--warmup", "1",
                   "--json", str(out), "--plot", str(tmp_path / "tiny.png")])
    assert res.exit_code == 0, res.output
    records = json.loads(out.read_text())
    check_records(records, [("lightprepass", 2)])  # n = the file's light count
    assert records[0]["scene"] == "tiny.toml"
    assert records[0]["extra"]["size"] == [48, 32]  # the file's [render] size
    assert (tmp_path / "tiny.png").exists() == B.have_matplotlib()  # a one-point plot is still a plot


def test_bench_pass_options_reach_every_timed_scene(gpu, tmp_path):
    """--pass NAME.OPTION=VALUE on the bench: over a built-in scene's passes (every count) and over a
    scene file's [passes.NAME] tables, recorded in each record's extra; checked as `render` checks it."""
    out = tmp_path / "b.json"
    res = run_cli(["lights", "--n", "1,4", "--renderer", "lightprepass", *SHORT, "--pass", "ssao.enabled=true",
                   "--pass", "ssao.resolution=half", "--json", str(out), "--plot", str(tmp_path / "b.png")])
    assert res.exit_code == 0, res.output
    assert "pass options: ssao.enabled=True, ssao.resolution='half'" in res.output
    records = json.loads(out.read_text())
    check_records(records, [("lightprepass", 1), ("lightprepass", 4)])
    for r in records:
        assert r["extra"]["ssao"] is True and r["extra"]["ssao_resolution"] == "half"
        assert r["extra"]["pass_options"] == {"ssao": {"enabled": True, "resolution": "half"}}
        if "timestamp-query" in gpu.features:  # (GPU times only where the adapter has timestamps)
            assert "ssao" in r["extra"]["gpu_ms"]
    assert records[0]["extra"]["pass_options"] is not records[1]["extra"]["pass_options"]
    plain = tmp_path / "plain.json"
    assert run_cli(["lights", "--n", "1", "--renderer", "lightprepass", *SHORT, "--json", str(plain), "--plot",
                    str(tmp_path / "p.png")]).exit_code == 0
    base = json.loads(plain.read_text())[0]["extra"]
    assert base["ssao"] is False and base["pass_options"] == {}
    if "timestamp-query" in gpu.features:
        assert "ssao" not in base["gpu_ms"]
    assert records[0]["extra"]["bytes_written"] > base["bytes_written"]  # the AO targets are counted
    # a scene file: over its own [passes.ssao] table, option by option
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_SCENE.replace("[camera]", "[passes.ssao]\nradius = 0.3\nresolution = \"full\"\n\n[camera]"))
    res = run_cli([str(scene), "--renderer", "lightprepass", "--frames", "2", "--warmup", "1", "--pass",
                   "ssao.enabled=true", "--json", str(out), "--plot", str(tmp_path / "b.png")])
    assert res.exit_code == 0, res.output
    extra = json.loads(out.read_text())[0]["extra"]
    assert extra["ssao"] is True and extra["ssao_resolution"] == "full"
    from prepass.assets.scenefile import load_scene_file

    sf = load_scene_file(str(scene))
    B.run_bench("tiny.toml", None, ["lightprepass"], (48, 32), 1, 0, log=None, scene_file=sf,
                pass_options={"ssao": {"enabled": True}})
    assert sf.scene.ssao_options == {"radius": 0.3, "resolution": "full", "enabled": True}
    from prepass.errors import ParameterError

    with pytest.raises(ParameterError, match=r"pass_options ssao\.radius: "):
        B.run_bench("lights", [1], ["lightprepass"], (16, 8), 1, 0, log=None, pass_options={"ssao": {"radius": -1}})


def test_a_peer_that_shaded_fewer_lights_is_not_the_same_work():
    """pyrender's ratio line says how many of the scene's lights it left out (found by a bench
    journey: only the plot said so), as it says what else a peer did not draw."""
    own = B.make_record("lights", "lightprepass", 16, [0.02], [0.001], 1, "a", None, {})
    peer = B.make_record("lights", "pyrender", 16, [0.03], [0.001], 1, "a", "pyrender",
                         {"lights": {"directional": 0, "point": 16, "spot": 0},
                          "lights_used": {"directional": 0, "point": 4, "spot": 0}, "unsupported": []})
    assert "(the peer drew it without 12 of the 16 lights: not the same work)" in B.format_table([own, peer])
    peer["extra"]["lights_used"]["point"] = 15
    assert "(the peer drew it without 1 of the 16 lights" in B.format_table([own, peer])
    peer["extra"]["lights_used"]["point"] = 16
    assert "not the same work" not in B.format_table([own, peer])


def test_bench_says_when_its_figures_are_few_or_cold_and_when_nothing_can_be_plotted(gpu, tmp_path):
    """Under 5 timed frames or without a warm-up frame the bench runs and says why its figures are
    weak; a run whose every count is 0 writes no plot (log axes) and says so, one with some leaves
    them out and says so (found by a bench journey: a blank plot was written)."""
    out = tmp_path / "e.json"
    res = run_cli(["empty", "--renderer", "lightprepass", "--size", "32x18", "--frames", "2", "--warmup", "0",
                   "--json", str(out)])
    assert res.exit_code == 0, res.output
    assert "note: 2 timed frames: a median of fewer than 5 is noisy (use --frames 5 or more); no warm-up frame: " \
           "the first timed frame compiles the pipelines" in res.output
    assert out.exists() and not out.with_suffix(".png").exists()
    if B.have_matplotlib():
        assert f"no plot: every measurement has n = 0, which log axes cannot show ({out.with_suffix('.png')} is " \
               "not written)" in res.output
    res = run_cli(["lights", "--n", "0,1", "--renderer", "lightprepass", *SHORT, "--json", str(out)])
    assert res.exit_code == 0 and "no warm-up frame" not in res.output
    if B.have_matplotlib():
        assert "the plot leaves out n = 0" in res.output and is_png(out.with_suffix(".png"))
    res = run_cli(["lights", "--n", "1", "--renderer", "lightprepass", "--size", "32x18", "--frames", "5"])
    assert res.exit_code == 0 and "note:" not in res.output
    # each condition alone, at its edge (a mutation audit)
    res = run_cli(["lights", "--n", "1", "--renderer", "lightprepass", "--size", "32x18", "--frames", "5",
                   "--warmup", "0"])
    assert "note: no warm-up frame: the first timed frame compiles" in res.output and "a median of" not in res.output
    res = run_cli(["lights", "--n", "1", "--renderer", "lightprepass", "--size", "32x18", "--frames", "4"])
    assert "note: 4 timed frames: a median of fewer than 5 is noisy" in res.output and "warm-up frame" not in res.output


def test_bench_move_refuses_a_peer_that_cannot_move_before_it_runs(tmp_path, monkeypatch):
    import prepass.peers

    monkeypatch.setattr(prepass.peers, "peer_missing", lambda name: None)  # (installed or not: refused first)
    monkeypatch.chdir(tmp_path)
    res = run_cli(["objects", "--move", "--n", "10", "--compare", "pygfx,pyrender", "--json", "out.json"])
    assert res.exit_code == 2 and "--move: pyrender cannot move objects from frame to frame (only pygfx can): " \
                                  "leave it out of --compare" in res.output
    assert list(tmp_path.iterdir()) == []


def test_bench_empty_scene_entry_point(gpu, tmp_path):
    """The installed entry point, end to end (python -m prepass), on the empty scene."""
    out = tmp_path / "empty.json"
    proc = subprocess.run([sys.executable, "-m", "prepass", "bench", "empty", "--renderer", "lightprepass",
                           "--size", "32x18", "--frames", "2", "--warmup", "1", "--json", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    records = json.loads(out.read_text())
    check_records(records, [("lightprepass", 0)])
    assert "adapter:" in proc.stderr


@pytest.mark.parametrize("args, message", [
    (["--n", "1,x"], "--n must be"),
    (["--n", "-4"], "--n for scene 'lights'"),
    (["objects", "--n", "0"], "--n for scene 'objects'"),
    (["empty", "--n", "1"], "--n for scene 'empty'"),
    (["--size", "64"], "WIDTHxHEIGHT"),
    (["--size", "0x36"], "1..16384"),
    (["--frames", "0"], "--frames"),
    (["no-such-scene"], "unknown bench scene"),
    (["/"], "scene '/' is a folder; give a SCENE.toml or glTF file in it"),
    (["missing.toml"], "missing.toml"),
    (["--renderer", "lightprepass,bogus"], "unknown renderer 'bogus'"),
    (["--compare", "bogus"], "unknown peer 'bogus'"),
    (["--compare", ""], "--compare must be a comma-separated list of peers"),
    (["--plot", "plot.jpg"], "must end in .png"),
    (["--json", "no/such/dir/x.json"], "does not exist"),
    (["--json", "b.png", "--plot", "b.png"], "--json b.png: that names a picture"),
    (["--json", "b.png"], "--json b.png: that names a picture; give the JSON its own path (e.g. b.json"),
    (["--json", "b.json", "--plot", "b.json"], "must end in .png"),
    (["--n", "1_0"], "--n must be a comma-separated list of integers such as 1,64,256, got '1_0'"),
    (["--n", "１"], "--n must be"),
    (["--pass", "ssao.enabld=true"], "--pass ssao.enabld: unknown key 'enabld' in the ssao pass's options"),
    (["--pass", "bloom"], "--pass 'bloom': give NAME.OPTION=VALUE"),
])
def test_bench_bad_input_exits_2_and_writes_nothing(tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    res = run_cli([*args, "--json", "out.json"] if "--json" not in args else args)
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert list(tmp_path.iterdir()) == []


def test_bench_n_on_a_scene_file_exits_2(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(TINY_SCENE)
    res = run_cli(["s.toml", "--n", "4", "--json", "out.json"])
    assert res.exit_code == 2 and "--n does not apply" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_table_and_plot_tolerate_a_failed_peer(tmp_path):
    pytest.importorskip("matplotlib")
    ok = B.make_record("lights", "lightprepass", 128, [0.01, 0.02], [0.001, 0.002], 2, "adapter", None,
                       {"gpu_ms": None, "bytes_written": 10, "bytes_read": 20, "size": [64, 36], "error": None})
    failed = B.make_record("lights", "pygfx", 128, [], [], 2, "adapter", "pygfx", {"error": "GPUValidationError: x"})
    assert tuple(failed) == B.RECORD_KEYS and failed["median_ms"] is None
    text = B.format_table([ok, failed])
    assert "FAILED" in text and "peer failed" in text and "n/a" in text
    assert text.splitlines()[0] == "adapter: adapter"  # the table says what prepass ran on
    assert ok["frames"] == 2 and failed["frames"] == 0  # no frame was timed where it failed
    json.dumps([ok, failed], allow_nan=False)
    assert B.write_plot([ok, failed], tmp_path / "p.png") and is_png(tmp_path / "p.png")


def test_time_rounds_interleaves_every_frame_function():
    """--interleave's timing: warm-up rounds, then timed rounds, each calling every function once in
    order; each function gets its own timings and results."""
    calls = []
    fns = [lambda k=k: calls.append(k) or k for k in "abc"]
    out = B.time_rounds(fns, frames=2, warmup=1)
    assert "".join(calls) == "abc" * 3
    assert [res for _w, _c, res in out] == [["a", "a"], ["b", "b"], ["c", "c"]]
    assert all(len(w) == 2 and len(c) == 2 and min(w) >= 0 for w, c, _r in out)


def test_scaling_lines_by_hand():
    """The ratios printed for interleaved measurements: medians, minimums and the median of the
    per-round ratios against the first count."""
    def rec(n, ms):
        return B.make_record("lights", "lightprepass", n, [m / 1e3 for m in ms], [0.001] * len(ms), len(ms), "a",
                             None, {"interleaved": True, "frame_ms": ms, "error": None})
    lines = B.scaling_lines([rec(1, [10.0, 20.0, 40.0]), rec(256, [15.0, 30.0, 100.0])])
    # medians 30/20, minimums 15/10, rounds 1.5, 1.5, 2.5 → 1.5
    assert lines[1] == "  lights lightprepass n=256 vs n=1: medians 1.50×, minimums 1.50×, per round 1.50×"
    sequential = rec(256, [15.0])
    sequential["extra"]["interleaved"] = False
    assert B.scaling_lines([rec(1, [10.0]), sequential]) == []


def test_bench_interleave(gpu, tmp_path):
    """prepass bench --interleave: the same records, timed round by round, each (count, renderer)
    pair with its own renderer, and the scaling ratios printed."""
    out = tmp_path / "inter.json"
    res = run_cli(["lights", "--n", "1,16", "--renderer", "lightprepass", *SHORT, "--interleave", "--json", str(out)])
    assert res.exit_code == 0, res.output
    records = json.loads(out.read_text())
    check_records(records, [("lightprepass", 1), ("lightprepass", 16)])
    assert [r["extra"]["light_path"] for r in records] == ["volumes", "tiled"]
    for r in records:
        assert r["extra"]["interleaved"] is True and len(r["extra"]["frame_ms"]) == 2
        assert r["median_ms"] == pytest.approx(statistics.median(r["extra"]["frame_ms"]), abs=1e-3)
    assert "scaling, interleaved rounds" in res.output and "lights lightprepass n=16 vs n=1: medians" in res.output


def test_bench_times_a_gltf_model(gpu, shared_assets, tmp_path):
    """`prepass bench Fox.gltf` times the model as `prepass render` frames it (it used to read the
    file as TOML)."""
    from click.testing import CliRunner

    from prepass.cli import main

    out = tmp_path / "fox.json"
    res = CliRunner().invoke(main, ["bench", str(shared_assets / "gltf" / "Fox.gltf"), "--renderer", "lightprepass",
                                    "--size", "48x32", "--frames", "1", "--warmup", "0", "--json", str(out)])
    assert res.exit_code == 0, res.output
    (rec,) = json.loads(out.read_text())
    assert rec["scene"] == "Fox.gltf" and rec["renderer"] == "lightprepass" and rec["median_ms"] > 0


def test_peers_say_what_a_scene_uses_that_they_do_not_build():
    """A scene with textures, shadows or screen-space effects is not the same work for a peer (which
    draws meshes and lights): its record's extra.unsupported says what it dropped, and the table's
    ratio line says so (before: a 5.25× 'ratio' against pygfx drawing it flat and unshadowed)."""
    from prepass.peers import unsupported_features
    from prepass.scene.materials import Texture

    s = B.lights_scene(4)
    assert unsupported_features(s) == []
    s.lights.set_shadows("point", 0, True)
    s.ssao_options = {"enabled": True}
    from prepass import Material
    from prepass.geometry import box

    s.add(box(), Material(base_color_texture=Texture(np.full((2, 2, 4), 255, np.uint8))))
    assert unsupported_features(s) == ["textures", "shadows", "ssao"]
    rec = B.make_record("lights", "pygfx", 4, [0.01], [0.001], 1, "gpu", "pygfx", {"unsupported": ["shadows"]})
    own = B.make_record("lights", "lightprepass", 4, [0.02], [0.001], 1, "gpu", None, {})
    assert "without shadows: not the same work" in B.format_table([own, rec])


def test_gpu_ms_medians_keep_passes_that_appear_later():
    """A pass reported only from the second frame on (a shadow map drawn when something moved) is
    in the medians (0 where a frame lacks it; before: dropped with the first frame's names)."""
    got = B._median_gpu_ms([{"gpu_ms": {"geometry": 1.0}}, {"gpu_ms": {"geometry": 1.0, "csm": 5.0}},
                            {"gpu_ms": {"geometry": 1.0, "csm": 5.0}}])
    assert got == {"geometry": 1.0, "csm": 5.0}


def test_the_plot_labels_its_time_axis_within_a_decade(tmp_path):
    """Frame times within one decade still get labelled ticks (before: none at all)."""
    if not B.have_matplotlib():
        pytest.skip("matplotlib is not installed (pip install 'prepass[bench]')")
    import matplotlib

    matplotlib.use("Agg")
    recs = [B.make_record("lights", "lightprepass", 4, [0.025, 0.039], [0.001] * 2, 2, "gpu", None, {})]
    fig_path = tmp_path / "p.png"
    captured = {}
    import matplotlib.pyplot as plt

    real = plt.Figure.savefig

    def grab(self, *a, **k):
        self.canvas.draw()
        ax = self.axes[0]
        captured["labels"] = [t.get_text() for t in ax.get_yticklabels(minor=True) + ax.get_yticklabels()
                              if t.get_text()]
        return real(self, *a, **k)

    plt.Figure.savefig = grab
    try:
        assert B.write_plot(recs, fig_path)
    finally:
        plt.Figure.savefig = real
    assert captured["labels"], "no y tick label"


def test_quaternion_multiply_is_the_hamilton_product():
    from prepass.bench import quaternion_multiply

    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(5, 4)), rng.normal(size=(5, 4))

    def ham(p, q):  # (x, y, z, w) by the definition: (pw qw − pv·qv, pw qv + qw pv + pv × qv)
        pv, pw, qv, qw = p[:3], p[3], q[:3], q[3]
        return np.r_[pw * qv + qw * pv + np.cross(pv, qv), pw * qw - pv @ qv]

    assert np.allclose(quaternion_multiply(a, b), [ham(p, q) for p, q in zip(a, b)])


@pytest.mark.usefixtures("gpu")
def test_bench_move_turns_the_cubes_and_records_the_scene_cpu(tmp_path):
    """`bench objects --move` turns every cube each frame and records the scene's Python cost
    (no test had used it; found by a mutation in review)."""
    from prepass.bench import move_objects, objects_scene

    s = objects_scene(100)
    before = np.asarray(s.world).copy()
    move_objects(s, 0)
    after = np.asarray(s.world)
    assert (np.abs(after[:, :3, :3] - before[:, :3, :3]).max(axis=(1, 2)) > 1e-3).all()  # every cube turned
    assert np.allclose(after[:, :3, 3], before[:, :3, 3])  # about its own centre
    out = tmp_path / "m.json"
    res = run_cli(["objects", "--n", "100", "--renderer", "forward", "--size", "32x24", "--frames", "2",
                   "--warmup", "1", "--move", "--json", str(out)])
    assert res.exit_code == 0, res.output
    rec = json.loads(out.read_text())[0]
    cpu = rec["extra"]["scene_cpu_ms"]
    assert cpu["move"] > 0 and cpu["transforms"] > 0 and cpu["total"] >= cpu["move"]
