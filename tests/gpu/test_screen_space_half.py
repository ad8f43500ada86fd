"""SSAO and SSGI at half resolution (option ``resolution="half"``, passes/ssao.py, passes/ssgi.py).

Oracles: the numpy mirrors of every draw on the half grid (half_depth_np, gtao_np(step=2),
blur_np(step=2), upsample_np), within r16float/rgba16float storage; the analytic values the
full-resolution tests use (an unoccluded plane, a floor beside a glowing wall), with the bounds the
coarser grid needs; and the full-resolution result of the same frame.
"""

from __future__ import annotations

import numpy as np
import pytest

from prepass.assets.default_scene import default_scene
from prepass.errors import ParameterError
from prepass.passes.ssao import SSAOOptions, blur_np, gtao_np, half_depth_np, upsample_np
from prepass.passes.ssgi import SSGIOptions
from prepass.renderers import create_renderer

from .test_ssao_api import SCENE
from .test_ssgi import GLOW, floor_distances, glowing_wall

F16 = 2.0 ** -11
RENDERERS = ("lightprepass", "deferred", "forward")


def supershapes():
    s = default_scene().scene
    s.ambient = np.asarray((0.6, 0.7, 1.0), np.float64)
    return s


@pytest.mark.parametrize("size, options", [
    ((160, 90), {}),
    ((97, 61), {"blur": False, "power": 2.0, "radius": 0.8}),
    ((121, 70), {"slices": 2, "steps": 3, "falloff": 0.0, "max_pixels": 20.0}),
])
def test_every_half_resolution_draw_matches_its_numpy_mirror(gpu, size, options):
    """fs_half_depth exactly; fs_gtao on the half grid, the blur and fs_upsample within fp16 storage
    (each store one step; a sample whose footprint sits exactly at a tolerance may tip either way:
    ≤ 0.1 % of the pixels). Odd sizes: the half grid's last texel covers one column or row."""
    s = supershapes()
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True, resolution="half", **options)
    names = ("geometry.depth", "ssao.half_depth", "ssao.raw", "ssao.lowres", "ssao.ao")
    _, raw = r.run_frame(s, size, names)
    w, h = size
    assert raw["ssao.half_depth"].shape[:2] == ((h + 1) // 2, (w + 1) // 2)
    depth = raw["geometry.depth"]
    half = raw["ssao.half_depth"][..., 0] if raw["ssao.half_depth"].ndim == 3 else raw["ssao.half_depth"]
    assert np.array_equal(half, half_depth_np(depth))
    proj = s.camera.projection_matrix(w / h)
    o = SSAOOptions(enabled=True, resolution="half", **options)
    got_raw = raw["ssao.raw"].astype(np.float32)
    want_raw = gtao_np(half, proj, o, step=2, size=size)
    assert (np.abs(got_raw - want_raw) > 2 * F16 + 1e-4).mean() <= 0.001
    low = blur_np(got_raw, half, proj, o, step=2, size=size)  # from the GPU's own raw: one step at a time
    got_low = raw["ssao.lowres"].astype(np.float32)
    bound = F16 * (2 + max(options.get("power", 1.0), 1.0)) + 1e-4
    assert (np.abs(got_low - low) > bound).mean() <= 0.001
    ao = upsample_np(depth, half, got_low, proj)
    got = raw["ssao.ao"].astype(np.float32)
    assert got.shape == (h, w)
    assert (np.abs(got - ao) > 2 * F16).mean() <= 0.001, np.abs(got - ao).max()
    assert got.min() < 0.99 and np.all((got >= 0) & (got <= 1))


def test_half_resolution_is_close_to_full_resolution(gpu):
    """The supershapes at 320×180: half-resolution AO differs from full-resolution AO by ≤ 0.01 on
    average, ≤ 0.16 on 99 % of the pixels — at the contacts, which the coarser grid softens — and
    is not biased (mean difference ≤ 0.002)."""
    s = supershapes()
    out = {}
    for res in ("full", "half"):
        r = create_renderer("lightprepass", gpu=gpu)
        r.update("ssao", enabled=True, resolution=res)
        out[res] = r.render(s, (320, 180), ("ao",))["ao"]
    d = np.abs(out["half"] - out["full"])
    assert d.mean() <= 0.01 and np.quantile(d, 0.99) <= 0.16, (d.mean(), np.quantile(d, 0.99))
    assert abs(float((out["half"] - out["full"]).mean())) <= 0.002


def test_an_unoccluded_plane_stays_unoccluded_at_half_resolution(gpu):
    """Every texel of the half grid stands at its pixel's centre: a plane still integrates to 1."""
    from prepass.geometry import plane
    from prepass.scene import Camera, Material, Scene

    s = Scene(ambient=(1.0, 1.0, 1.0))
    s.camera = Camera(position=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), fov_deg=60)
    s.add(plane((40, 40)), Material(specular=(0, 0, 0), power=1), rotation_deg=(60, 35, 0))
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True, slices=16, steps=8, blur=False, resolution="half")
    ao = r.render(s, (129, 97), ("ao",))["ao"]
    assert ao[12:-12, 12:-12].min() >= 1 - 2 * F16 - 1e-3, ao[12:-12, 12:-12].min()


def test_the_ssgi_gather_on_the_half_grid_matches_the_numpy_mirror(gpu):
    """ssgi.raw on the half grid against gtao_np's gather with the half grid's depths and the lit
    image's pixels (2x, 2y); the upsampled irradiance against upsample_np."""
    s = default_scene().scene
    size = (161, 90)
    o = SSGIOptions(enabled=True, blur=False, radius=1.5, resolution="half")
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssgi", enabled=True, blur=False, radius=1.5, resolution="half")
    _, raw = r.run_frame(s, size, readback=("ssgi.raw", "ssgi.half_depth", "ssgi.lowres", "ssgi.gi",
                                            "geometry.depth", "material.hdr"))
    hdr = np.nan_to_num(raw["material.hdr"][..., :3].astype(np.float32), posinf=65504.0)
    half = raw["ssgi.half_depth"]
    assert np.array_equal(half, half_depth_np(raw["geometry.depth"]))
    proj = s.camera.projection_matrix(size[0] / size[1])
    vis, e = gtao_np(half, proj, o, radiance=hdr[::2, ::2], step=2, size=size)
    got = raw["ssgi.raw"].astype(np.float32)
    scale = max(float(e.max()), 1e-6)
    assert e.max() > 0.0 and (np.abs(got[..., :3] - e) / scale > 4e-3).mean() <= 2e-3
    assert (np.abs(got[..., 3] - vis) > 2e-3).mean() <= 2e-3
    low = raw["ssgi.lowres"].astype(np.float32)
    want = upsample_np(raw["geometry.depth"], half, low, proj, nothing=(0.0, 0.0, 0.0, 1.0), gather=True)
    gi = raw["ssgi.gi"].astype(np.float32)
    assert (np.abs(gi - want).max(-1) > 1e-3 * max(float(low.max()), 1.0)).mean() <= 1e-3


@pytest.mark.parametrize("name", RENDERERS)
def test_the_glowing_wall_bounce_at_half_resolution(gpu, name):
    """The analytic floor beside a glowing wall (tests/gpu/test_ssgi.py) with the default 4 slices ×
    4 steps and the blur, on the half grid: within 0.2 of L_e 0.1–0.2 m from the crease, where the
    search's first samples are 2 px apart (0.1 at full resolution), 0.08 farther, 0.006 on average."""
    s = glowing_wall()
    size = (256, 192)
    r = create_renderer(name, gpu=gpu)
    r.update("ssgi", enabled=True, radius=1.0, falloff=1.0, max_pixels=1024.0, resolution="half")
    res = r.render(s, size, ("exposed", "depth"))
    d, floor = floor_distances(s, res["depth"], size)
    c = np.clip(d[floor], 0.0, 1.0)
    glow = res["exposed"][4, 128]
    assert np.allclose(glow, GLOW, rtol=2e-3)
    expected = 0.8 / np.pi * glow[None, :] * (np.arccos(c) - c * np.sqrt(1.0 - c * c))[:, None]
    err = res["exposed"][floor] - expected
    assert np.abs(err).max() <= 0.2 * glow.max(), np.abs(err).max()
    assert np.abs(err[d[floor] >= 0.2]).max() <= 0.08 * glow.max()
    assert np.abs(err.mean(0)).max() <= 0.006


def test_forward_msaa_and_renderer_agreement_at_half_resolution(gpu):
    """The three renderers give the same AO at half resolution (the same depth); forward at MSAA 4
    reads its depth's sample 0 on the way to the half grid."""
    s = supershapes()
    ao = {}
    for name in RENDERERS:
        r = create_renderer(name, gpu=gpu)
        r.update("ssao", enabled=True, resolution="half")
        ao[name] = r.render(s, (96, 64), ("ao",))["ao"]
    assert np.array_equal(ao["lightprepass"], ao["deferred"]) and np.array_equal(ao["lightprepass"], ao["forward"])
    r = create_renderer("forward", gpu=gpu, msaa=4)
    r.update("ssao", enabled=True, resolution="half")
    r.update("ssgi", enabled=True, resolution="half")
    img = r.render(s, (96, 64), ("color",))["color"]
    assert img.std() > 10


def test_switching_resolution_revalidates_and_bad_values_are_named(gpu):
    s = supershapes()
    r = create_renderer("lightprepass", gpu=gpu)
    r.update("ssao", enabled=True)
    full = r.render(s, (64, 48), ("ao",))["ao"]
    s.ssao_options = {"resolution": "half"}  # through the scene's overrides: the frame is validated again
    assert r.render(s, (64, 48), ("ao",))["ao"].shape == full.shape
    assert r.frame.targets["ssao.raw"].scale == 0.5
    s.ssao_options = {}
    assert np.array_equal(r.render(s, (64, 48), ("ao",))["ao"], full)
    with pytest.raises(ParameterError, match="ssao resolution must be one of full, half, got 'quarter'"):
        r.update("ssao", resolution="quarter")
    with pytest.raises(ParameterError, match="ssgi resolution must be one of full, half, got 2"):
        r.update("ssgi", resolution=2)


def test_scene_file_cli_and_viewer_reach_the_half_grid(gpu, tmp_path):
    """[render] ssao_resolution / ssgi_resolution, --ssao-resolution / --ssgi-resolution (each turns
    its pass on) and the viewer's screen_space_resolution (both passes) all reach the option; the
    CLI's image equals the API's."""
    from PIL import Image

    from prepass.api import view_image
    from prepass.assets.scenefile import parse_scene_text
    from prepass.errors import SceneFileError
    from tests.unit.test_cli import assert_ok, invoke

    text = SCENE  # tests/gpu/test_ssao_api.py's corner scene, 96 × 64
    sf = parse_scene_text(text.format(keys='ssao = true\nssao_resolution = "half"\nssgi_resolution = "half"'))
    assert sf.scene.ssao_options == {"enabled": True, "resolution": "half"}
    assert sf.scene.ssgi_options == {"resolution": "half"}
    with pytest.raises(SceneFileError, match=r"ssao_resolution.*must be one of 'full', 'half', got \"quarter\""):
        parse_scene_text(text.format(keys='ssao_resolution = "quarter"'))
    path = tmp_path / "s.toml"
    path.write_text(text.format(keys=""))
    out = tmp_path / "half.png"
    assert_ok(invoke("render", str(path), "--ssao-resolution", "half", "--ssgi-resolution", "half", "-o", str(out)))
    sf = parse_scene_text(text.format(keys=""))
    sf.scene.ssao_options = {"enabled": True, "resolution": "half"}
    sf.scene.ssgi_options = {"enabled": True, "resolution": "half"}
    want = view_image(sf.scene, (96, 64))[0][..., :3]
    assert np.array_equal(np.asarray(Image.open(out))[..., :3], want)
    bad = invoke("render", str(path), "--ssao-resolution", "quarter", "-o", str(tmp_path / "x.png"))
    assert bad.exit_code != 0 and "quarter" in bad.output

    from rendercanvas.offscreen import RenderCanvas

    pytest.importorskip("imgui_bundle")
    from prepass.viewer import Viewer

    sf = parse_scene_text(text.format(keys="ssao = true"))
    v = Viewer(sf, canvas=RenderCanvas(size=(96, 64)), ui=False)
    v.set(screen_space_resolution="half", ssgi=True)
    assert sf.scene.ssao_options == {"enabled": True, "resolution": "half"}
    assert sf.scene.ssgi_options == {"enabled": True, "resolution": "half"}
    img = np.asarray(v.canvas.draw())[..., :3]
    assert np.array_equal(img, view_image(sf.scene, (96, 64))[0][..., :3])
    with pytest.raises(ParameterError, match="screen_space_resolution must be one of full, half, got 'third'"):
        v.set(screen_space_resolution="third")


def test_review_fixes_for_the_half_grid(gpu, tmp_path):
    """Review: a non-string resolution is a named error everywhere; the half grid rounds up while
    bloom's and depth of field's halves keep rounding to nearest (their images unchanged); a search
    capped under 2 px still finds occlusion at half resolution (one texel); bench records say which
    grid ran."""
    from prepass.assets.scenefile import parse_scene_text
    from prepass.errors import SceneFileError
    from prepass.frame.resources import Target

    for bad in (["half"], {"a": 1}, 2):
        with pytest.raises(ParameterError, match="ssao resolution must be one of full, half"):
            SSAOOptions(resolution=bad).validate()
    with pytest.raises(SceneFileError, match="ssao_resolution"):
        parse_scene_text('[render]\nssao_resolution = ["half"]\n')
    assert Target.of("ssao.raw", 0.5, ceil=True).size((97, 61)) == (49, 31)
    assert Target.of("dof.half", 0.5).size((97, 61)) == (48, 30)  # as before the half grid existed
    s = supershapes()
    ao = {}
    for res in ("full", "half"):
        r = create_renderer("lightprepass", gpu=gpu)
        r.update("ssao", enabled=True, max_pixels=1.5, resolution=res)
        ao[res] = r.render(s, (128, 96), ("ao",))["ao"]
    assert ao["full"].min() < 0.9 and ao["half"].min() < 0.9
    from prepass.bench import run_bench

    toml = tmp_path / "half.toml"
    toml.write_text('[render]\nsize = [32, 24]\nssao = true\nssao_resolution = "half"\n\n'
                    '[[object]]\nshape = "box"\nsize = [1, 1, 1]\n')
    from prepass.assets.scenefile import load_scene_file

    rec = run_bench("half", scene_file=load_scene_file(toml), renderers=["lightprepass"], size=(32, 24), frames=1,
                    warmup=0, log=None)[0]
    assert rec["extra"]["ssao_resolution"] == "half" and rec["extra"]["ssgi_resolution"] is None
