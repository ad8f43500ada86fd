"""The command line (prepass.cli): ``render`` writes the documented files, every bad input is
exit code 2 with a message naming the problem and leaves no file behind (old outputs stay
untouched), ``info`` describes the adapter and ``shaders`` lists and compiles every WGSL file.

Most cases run in-process through click's CliRunner (one shared device, fast); a few go
through ``python -m prepass`` in a subprocess to check the real entry point end to end."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from click.testing import CliRunner

from prepass.cli import main
from prepass.errors import ParameterError, PrepassError
from prepass.gpu.device import get_gpu
from prepass.shaders.compose import FEATURES

REPO = Path(__file__).resolve().parents[2]
SHADER_ROOT = REPO / "prepass" / "shaders"

W, H = 160, 90
SIZE = f"{W}x{H}"

TINY_SCENE = """\
[render]
size = [64, 48]
background = [0.2, 0.3, 0.5]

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


# -----------------------------------------------------------------------------
# helpers
# -----------------------------------------------------------------------------
def _env(**extra) -> dict:
    env = dict(os.environ)
    env.pop("PREPASS_ADAPTER", None)
    env.update(extra)
    return env


def run_module(*args, cwd, **env):
    """``python -m prepass ARGS`` in a subprocess."""
    return subprocess.run([sys.executable, "-m", "prepass", *map(str, args)], cwd=cwd, env=_env(**env),
                          capture_output=True, text=True, timeout=180)


def invoke(*args, env=None, cwd=None):
    """The CLI in-process; PREPASS_ADAPTER is cleared unless ``env`` sets it."""
    runner = CliRunner()
    env = {"PREPASS_ADAPTER": None, **(env or {})}
    if cwd is not None:
        old = os.getcwd()
        os.chdir(cwd)
    try:
        return runner.invoke(main, [str(a) for a in args], env=env, catch_exceptions=True)
    finally:
        if cwd is not None:
            os.chdir(old)


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def assert_ok(result):
    assert result.exit_code == 0, f"exit {result.exit_code}\n{result.output}\n{result.exception!r}"


def png_info(path: Path):
    from PIL import Image

    with Image.open(path) as im:
        im.load()
        return im.format, im.mode, im.size, np.asarray(im)


def scene_file(tmp_path: Path, text: str, name: str = "scene.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# -----------------------------------------------------------------------------
# render: the outputs
# -----------------------------------------------------------------------------
@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_render_png_subprocess(tmp_path):
    """End to end through ``python -m prepass``: a valid 160×90 RGB PNG with a real picture."""
    r = run_module("render", "-o", "out.png", "--size", SIZE, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    assert "wrote out.png" in r.stdout and f"{W}x{H}" in r.stdout
    fmt, mode, size, px = png_info(tmp_path / "out.png")
    assert (fmt, mode, size) == ("PNG", "RGB", (W, H))
    assert px.shape == (H, W, 3) and px.dtype == np.uint8
    assert px.std() > 1.0, "the default scene should not render as a flat image"
    assert listing(tmp_path) == ["out.png"], "a temporary file was left behind"


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
def test_render_output_has_normal_permissions(tmp_path):
    """The atomic write goes through mkstemp (mode 0600); the result must get the umask's mode."""
    r = invoke("render", "-o", tmp_path / "out.npy", "--size", "16x16")
    assert_ok(r)
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "out.npy").stat().st_mode & 0o777 == 0o666 & ~umask


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_render_color_npy_is_linear_radiance(tmp_path):
    r = invoke("render", "-o", tmp_path / "out.npy", "--size", SIZE)
    assert_ok(r)
    a = np.load(tmp_path / "out.npy")
    assert a.dtype == np.float32 and a.shape == (H, W, 3)
    assert np.isfinite(a).all() and (a >= 0).all()
    assert a.max() > 0
    assert listing(tmp_path) == ["out.npy"]


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
@pytest.mark.parametrize("view, npy_shape, png_mode", [
    ("color", (H, W, 3), "RGB"),
    ("normals", (H, W, 3), "RGB"),
    ("depth", (H, W), "L"),
    ("lightbuffer", (H, W, 4), "RGB"),
])
def test_render_output_views(tmp_path, view, npy_shape, png_mode):
    """--output VIEW to .png and .npy give the shapes documented in api.render_to_file."""
    r = invoke("render", "-o", tmp_path / "v.png", "--size", SIZE, "--output", view)
    assert_ok(r)
    fmt, mode, size, px = png_info(tmp_path / "v.png")
    assert (fmt, mode, size) == ("PNG", png_mode, (W, H))
    assert px.std() > 0.5, f"{view} PNG is flat"

    r = invoke("render", "-o", tmp_path / "v.npy", "--size", SIZE, "--output", view)
    assert_ok(r)
    a = np.load(tmp_path / "v.npy")
    assert a.dtype == np.float32 and a.shape == npy_shape
    assert not np.isnan(a).any()
    if view == "depth":
        # view depth along −Z in metres, inf = background
        assert (np.isinf(a) | (a > 0)).all()
        assert np.isfinite(a).any()
        assert (a[np.isinf(a)] > 0).all()
    else:
        assert np.isfinite(a).all()
    if view == "normals":
        n = np.linalg.norm(a, axis=-1)
        covered = n > 0
        assert covered.any()
        np.testing.assert_allclose(n[covered], 1.0, atol=2e-3)
    assert listing(tmp_path) == ["v.npy", "v.png"]


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_render_uses_scene_file_size_and_size_overrides_it(tmp_path):
    sf = scene_file(tmp_path, TINY_SCENE)
    assert_ok(invoke("render", sf, "-o", tmp_path / "a.png"))
    assert png_info(tmp_path / "a.png")[2] == (64, 48)
    assert_ok(invoke("render", sf, "-o", tmp_path / "b.npy", "--size", "33x17"))
    assert np.load(tmp_path / "b.npy").shape == (17, 33, 3)


# -----------------------------------------------------------------------------
# render: bad inputs → exit 2, a message naming the problem, no file at all
# -----------------------------------------------------------------------------
BAD_SCENES = {
    "unknown key": ("[render]\nsize = [64, 48]\nbogus_key = 1\n", ["bogus_key", ":3", "render.bogus_key"]),
    "bad value": ("[camera]\nposition = [0, 2, 8]\nfov_deg = 0\n", ["camera.fov_deg", ":3"]),
    "bad light value": ('[[light]]\ntype = "point"\nposition = [0, 1, 0]\nrange = 0\n', ["light[0].range", ":4"]),
    "toml syntax": ("[render]\nsize = [64, 48]\nev100 = = 2\n[camera]\n", ["TOML syntax error", ":3"]),
    "unknown renderer": ('[render]\nsize = [64, 48]\nrenderer = "raytracer"\n',
                         ["raytracer", ":3", "render.renderer", "lightprepass", "forward", "deferred"]),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
@pytest.mark.parametrize("ext", [".png", ".npy"])
def test_bad_scene_file_exits_2_without_output(tmp_path, case, ext):
    text, expected = BAD_SCENES[case]
    sf = scene_file(tmp_path, text, "bad.toml")
    before = listing(tmp_path)
    r = invoke("render", sf, "-o", tmp_path / f"out{ext}", "--size", "16x16")
    assert r.exit_code == 2, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)
    assert "prepass: error:" in r.stderr
    assert "bad.toml" in r.stderr
    for word in expected:
        assert word in r.stderr, f"{word!r} not in {r.stderr!r}"
    assert "Traceback" not in r.output
    assert listing(tmp_path) == before, "an output or temporary file was written"


BAD_OPTIONS = {
    "size zero": (["--size", "0x10"], "out.png", ["--size", "0x10"]),
    "size word": (["--size", "abc"], "out.png", ["--size", "abc"]),
    "size three parts": (["--size", "1x2x3"], "out.png", ["--size"]),
    "size too big": (["--size", "20000x10"], "out.png", ["--size"]),
    # found in review: int() had read these as numbers (320x18 for "32_0x18")
    "size with an underscore": (["--size", "32_0x18"], "out.png", ["--size", "32_0x18"]),
    "size with a sign": (["--size", "+32x18"], "out.png", ["--size"]),
    "size with spaces": (["--size", "32 x 18"], "out.png", ["--size"]),
    "size in full-width digits": (["--size", "３２x１８"], "out.png", ["--size"]),
    "unknown renderer": (["--renderer", "nope", "--size", "16x16"], "out.png", ["renderer", "nope"]),
    "unknown view": (["--output", "albedo"], "out.png", ["--output", "albedo"]),
    "msaa 2": (["--msaa", "2", "--size", "16x16"], "out.png", ["--msaa", "2"]),
    "unknown adapter": (["--adapter", "tpu"], "out.png", ["--adapter", "tpu"]),
    "jpg output": (["--size", "16x16"], "out.jpg", ["out.jpg", ".png", ".npy"]),
    "no extension": (["--size", "16x16"], "out", ["extension"]),
    "missing folder": (["--size", "16x16"], "nodir/out.png", ["nodir", "does not exist"]),
    "missing scene file": (["missing.toml", "--size", "16x16"], "out.png", ["missing.toml", "not found"]),
    "output is a folder": (["--size", "16x16"], "folder.png", ["folder.png", "folder"]),
    "output inside a file": (["--size", "16x16"], "file.png/out.png", ["file.png", "is a file, not a folder"]),
    # found in review: a raw "[Errno 36]" and exit 1
    "output name too long": (["--size", "16x16"], "a" * 300 + ".png", ["output", "file name is 304 bytes long"]),
    "output path too long": (["--size", "16x16"], ("b" * 200 + "/") * 30 + "x.png", ["output", "cannot be written"]),
}


@pytest.mark.parametrize("case", sorted(BAD_OPTIONS))
def test_bad_option_exits_2_without_output(tmp_path, case):
    args, out, expected = BAD_OPTIONS[case]
    if case == "output is a folder":
        (tmp_path / "folder.png").mkdir()
    if case == "output inside a file":
        (tmp_path / "file.png").write_bytes(b"")
    before = listing(tmp_path)
    r = invoke("render", "-o", out, *args, cwd=tmp_path)
    assert r.exit_code == 2, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)
    for word in expected:
        assert word in r.stderr, f"{word!r} not in {r.stderr!r}"
    assert "Traceback" not in r.output
    assert listing(tmp_path) == before, "an output or temporary file was written"
    if case == "missing folder":
        assert not (tmp_path / "nodir").exists()


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
@pytest.mark.parametrize("renderer, msaa", [
    ("lightprepass", "1"), ("lightprepass", "4"), ("forward", "1"), ("forward", "4"), ("deferred", "1"),
])
def test_render_with_each_renderer(tmp_path, renderer, msaa):
    """--renderer and --msaa: every renderer renders the default scene; MSAA where it has it."""
    out = tmp_path / f"{renderer}.png"
    r = invoke("render", "--renderer", renderer, "--msaa", msaa, "-o", out, "--size", "64x48")
    assert_ok(r)
    assert f"(64x48, color, {renderer})" in r.stdout
    fmt, mode, size, px = png_info(out)
    assert (fmt, mode, size) == ("PNG", "RGB", (64, 48))
    assert px.std() > 1.0, f"{renderer} rendered a flat image"
    assert listing(tmp_path) == [out.name]


@pytest.mark.usefixtures("gpu")  # the check needs the renderer, which needs a device
@pytest.mark.parametrize("ext", [".png", ".npy"])
def test_deferred_with_msaa_exits_2_without_output(tmp_path, ext):
    """Deferred has no MSAA: refused before anything is written (old outputs stay)."""
    out = tmp_path / f"out{ext}"
    r = invoke("render", "--renderer", "deferred", "--msaa", "4", "-o", out, "--size", "64x48")
    assert r.exit_code == 2, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)
    assert "prepass: error:" in r.stderr and "MSAA" in r.stderr and "deferred" in r.stderr
    assert "Traceback" not in r.output
    assert listing(tmp_path) == []
    out.write_bytes(OLD)
    r = invoke("render", "--renderer", "deferred", "--msaa", "4", "-o", out, "--size", "64x48")
    assert r.exit_code == 2 and out.read_bytes() == OLD
    assert listing(tmp_path) == [out.name]


@pytest.mark.usefixtures("gpu")
def test_a_scene_files_msaa_is_the_default_of_render_and_view(tmp_path):
    """[render] msaa = 4 renders as --msaa 4 does on the same file without it (bit-identical, and
    unlike 1×); --msaa 1 overrides it; --renderer deferred draws it at 1 and says so; a Viewer of
    the file starts with its renderer and samples."""
    body = """[render]
size = [64, 48]
{msaa}
[camera]
position = [2.0, 1.5, 3.0]
target = [0.0, 0.0, 0.0]
[[light]]
type = "directional"
direction = [-0.3, -1.0, -0.5]
intensity = 3.0
[[object]]
shape = "box"
rotation_deg = [0.0, 30.0, 0.0]
"""
    four, plain = tmp_path / "four.toml", tmp_path / "plain.toml"
    four.write_text(body.format(msaa="msaa = 4"))
    plain.write_text(body.format(msaa=""))
    outs = {}
    for name, args in (("file", [four]), ("flag", [plain, "--msaa", "4"]), ("one", [plain]),
                       ("override", [four, "--msaa", "1"])):
        outs[name] = tmp_path / f"{name}.png"
        assert_ok(invoke("render", *args, "-o", outs[name]))
    px = {k: png_info(v)[3].astype(int) for k, v in outs.items()}
    assert np.array_equal(px["file"], px["flag"]) and np.array_equal(px["override"], px["one"])
    assert np.abs(px["file"] - px["one"]).max() > 20  # the box's edges are resolved differently
    r = invoke("render", four, "--renderer", "deferred", "-o", tmp_path / "d.png")
    assert_ok(r)
    assert "the deferred renderer has no MSAA: the scene's [render] msaa = 4 is not used" in r.stderr
    r = invoke("render", four, "--renderer", "forward", "--output", "depth", "-o", tmp_path / "z.png")
    assert r.exit_code == 2 and "(the scene's [render] msaa = 4; --msaa 1 overrides it)" in r.stderr, r.output
    assert_ok(invoke("render", four, "--renderer", "forward", "--output", "depth", "--msaa", "1", "-o",
                     tmp_path / "z.png"))
    # a buffer the renderer has at no sample count: the views it reads at the file's 4, and no
    # suggestion that --msaa 1 would help (found in review: the list had been the 1× one)
    r = invoke("render", four, "--renderer", "forward", "--output", "normals", "-o", tmp_path / "n.png")
    assert r.exit_code == 2 and "its --output views with --msaa 4: color, ao, shadowatlas" in r.stderr, r.output
    assert "overrides it" not in r.stderr and not (tmp_path / "n.png").exists()
    pytest.importorskip("rendercanvas")
    from rendercanvas.offscreen import RenderCanvas

    from prepass.assets.scenefile import load_scene_file
    from prepass.viewer import Viewer

    sf = load_scene_file(str(four))
    sf.renderer = "forward"
    v = Viewer(sf, canvas=RenderCanvas(size=(64, 48)), ui=False)  # (found in review: the file's renderer dropped)
    assert (v.renderer_name, v.msaa) == ("forward", 4)
    assert Viewer(sf, msaa=1, canvas=RenderCanvas(size=(64, 48)), ui=False).msaa == 1


def test_bad_size_subprocess_exit_code(tmp_path):
    r = run_module("render", "-o", "out.png", "--size", "0x10", cwd=tmp_path)
    assert r.returncode == 2
    assert "--size" in r.stderr and "Traceback" not in r.stderr
    assert listing(tmp_path) == []


# -----------------------------------------------------------------------------
# atomicity: a failing render over an existing file leaves it untouched
# -----------------------------------------------------------------------------
OLD = b"previous output, must survive"


@pytest.mark.parametrize("ext", [".png", ".npy"])
@pytest.mark.parametrize("how", ["bad scene", "unknown renderer", "bad size"])
def test_failed_render_keeps_existing_output(tmp_path, ext, how):
    out = tmp_path / f"keep{ext}"
    out.write_bytes(OLD)
    sf = scene_file(tmp_path, BAD_SCENES["unknown key"][0], "bad.toml")
    args = {"bad scene": [sf, "--size", "16x16"], "unknown renderer": ["--renderer", "nope", "--size", "16x16"],
            "bad size": ["--size", "0x0"]}[how]
    before = listing(tmp_path)
    r = invoke("render", *args, "-o", out)
    assert r.exit_code == 2, r.output
    assert out.read_bytes() == OLD
    assert listing(tmp_path) == before


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_failed_write_keeps_existing_output(tmp_path, monkeypatch):
    """The encoder dies half-way through writing: the old file stays, no temp file is left,
    and the CLI reports it (exit 1, no traceback)."""
    from PIL import Image

    out = tmp_path / "keep.png"
    out.write_bytes(OLD)

    def broken_save(self, fp, *a, **k):
        with open(fp, "wb") as f:
            f.write(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Image.Image, "save", broken_save)
    r = invoke("render", "-o", out, "--size", "16x16")
    assert r.exit_code == 1, r.output
    assert f"output {str(out)!r}: writing it failed (No space left on device)" in r.stderr
    assert isinstance(r.exception, SystemExit)
    assert out.read_bytes() == OLD
    assert listing(tmp_path) == ["keep.png"]


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_failed_exr_and_npy_writes_name_the_output(tmp_path, monkeypatch):
    """The EXR bindings fail with RuntimeError (naming the temporary file) and numpy's short write
    with a bare "N requested and M written": both become an error naming the output, exit 1, no
    traceback, no file (found in review: the EXR failure was a traceback)."""
    import OpenEXR

    class BrokenFile:
        def __init__(self, *a, **k):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *a):
            return False

        def write(self, name):
            raise RuntimeError(f'Failed to write pixel data to image file "{name}". No space left on device.')

    monkeypatch.setattr(OpenEXR, "File", BrokenFile)
    r = invoke("render", "-o", tmp_path / "out.exr", "--size", "16x16")
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    assert f"output {str(tmp_path / 'out.exr')!r}: writing it failed" in r.stderr and ".prepass-" not in r.stderr
    monkeypatch.setattr(np, "save", lambda f, a: (_ for _ in ()).throw(OSError("43200 requested and 3040 written")))
    r = invoke("render", "-o", tmp_path / "out.npy", "--size", "16x16")
    assert r.exit_code == 1, r.output
    assert "43200 requested and 3040 written: is the disk full?" in r.stderr
    assert listing(tmp_path) == []


def test_a_read_only_output_is_kept(tmp_path):
    """The atomic move had replaced a read-only file, also through a link to it, and as root (found
    in review): a file whose mode lets no one write is refused."""
    out = tmp_path / "keep.png"
    out.write_bytes(b"OLD")
    out.chmod(0o444)
    (tmp_path / "link.png").symlink_to(out)
    try:
        for name in ("keep.png", "link.png"):
            r = invoke("render", "-o", tmp_path / name, "--size", "16x16")
            assert r.exit_code == 2 and "keep.png' exists and is read-only" in r.stderr, r.output
        assert out.read_bytes() == b"OLD" and listing(tmp_path) == ["keep.png", "link.png"]
    finally:
        out.chmod(0o644)


def test_a_truncated_exr_is_refused_and_keeps_the_old_file(tmp_path, monkeypatch):
    """On a nearly full disk the EXR bindings' last flush fails silently: a 4,096-byte file that
    does not open, no error (found in review: it replaced a good file). write_exr reads its file
    back before the move."""
    import OpenEXR

    from prepass.assets.images import read_exr, write_exr

    out = tmp_path / "o.exr"
    good = np.linspace(0, 1, 64 * 48 * 3, dtype=np.float32).reshape(48, 64, 3)
    write_exr(out, good)
    old = out.read_bytes()

    class TruncatingFile(OpenEXR.File):
        def write(self, name):
            super().write(name)
            with open(name, "r+b") as f:
                f.truncate(min(4096, len(old) // 2))

    monkeypatch.setattr(OpenEXR, "File", TruncatingFile)
    with pytest.raises(PrepassError, match=r"writing it failed \(the written file does not read back: is the disk full\?\); nothing was written"):
        write_exr(out, good[::-1].copy())
    assert out.read_bytes() == old and listing(tmp_path) == ["o.exr"]
    monkeypatch.undo()
    np.testing.assert_array_equal(read_exr(out), good)
    # the bindings read R, G, B back as one "RGB" whatever order they were named in: not a broken
    # file (found in review: "BGR" and "RGBZ" were refused as a full disk)
    for names in ("BGR", "ABGR", "RGBZ", "XYZ"):
        write_exr(out, np.repeat(good[..., :1], len(names), axis=2), names)


@pytest.mark.parametrize("names, order", [("RGB", "RGB"), ("RGBA", "RGBA"), ("BGR", "RGB"), ("RGBZ", "RGBZ"),
                                          ("ZBGR", "RGBZ"), ("XYZ", "XYZ")])
def test_read_exr_returns_every_channel(tmp_path, names, order):
    """read_exr gives R, G, B, A first and the other channels after them (it had dropped the Z of
    an RGBZ file: the bindings group R, G, B as one entry)."""
    from prepass.assets.images import read_exr, write_exr

    img = np.stack([np.full((3, 5), i + 1.0, np.float32) for i in range(len(names))], axis=-1)
    write_exr(tmp_path / "o.exr", img, names)
    back = read_exr(tmp_path / "o.exr")
    assert back.shape == (3, 5, len(names))
    np.testing.assert_array_equal(back[0, 0], [names.index(c) + 1.0 for c in order])
    one = np.arange(15, dtype=np.float32).reshape(3, 5)
    write_exr(tmp_path / "z.exr", one, "Z")
    np.testing.assert_array_equal(read_exr(tmp_path / "z.exr"), one)


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_an_output_name_as_long_as_a_name_can_be(tmp_path):
    """A 250-character file name is valid; the temporary file beside it must not be longer (found in
    review: ".NAME.XXXXXXXX.png" passed the 255-byte limit, and the render was lost)."""
    out = tmp_path / ("a" * 246 + ".png")
    r = invoke("render", "-o", out, "--size", "16x16")
    assert_ok(r)
    assert listing(tmp_path) == [out.name]


def test_failed_gpu_render_keeps_existing_output(tmp_path, monkeypatch):
    """A GPU failure is exit code 1 and writes nothing."""
    import prepass.api
    from prepass.errors import GPUError

    def boom(*a, **k):
        raise GPUError("pass 'lights': Validation Error (simulated)")

    monkeypatch.setattr(prepass.api, "render", boom)
    out = tmp_path / "keep.npy"
    out.write_bytes(OLD)
    r = invoke("render", "-o", out, "--size", "16x16")
    assert r.exit_code == 1, r.output
    assert "pass 'lights'" in r.stderr
    assert out.read_bytes() == OLD
    assert listing(tmp_path) == ["keep.npy"]


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_successful_render_replaces_existing_output(tmp_path):
    out = tmp_path / "keep.npy"
    out.write_bytes(OLD)
    assert_ok(invoke("render", "-o", out, "--size", "16x16"))
    assert np.load(out).shape == (16, 16, 3)
    assert listing(tmp_path) == ["keep.npy"]


# -----------------------------------------------------------------------------
# info
# -----------------------------------------------------------------------------
def _check_info(text: str):
    for word in ("device:", "type:", "backend:", "driver:", "limits:", "max-texture-dimension-2d",
                 "features (adapter):", "features (enabled):", "wgpu-py:"):
        assert word in text, f"{word!r} missing from prepass info:\n{text}"
    if "subgroup" in get_gpu().features:  # the probed size the tiled light pass goes by
        assert f"subgroups: {get_gpu().subgroup_size} invocations" in text or "subgroups: a layout" in text
    assert "multi-draw: yes (probed)" in text or "multi-draw: no" in text


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_info_subprocess(tmp_path):
    r = run_module("info", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    _check_info(r.stdout)
    assert "prepass adapter (auto)" in r.stdout


def _needs_cpu_adapter():
    import wgpu

    if not any(a.info.get("adapter_type") == "CPU" for a in wgpu.gpu.enumerate_adapters_sync()):
        pytest.skip("no CPU adapter (lavapipe) on this machine: sudo apt-get install -y mesa-vulkan-drivers")


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_info_cpu_adapter():
    _needs_cpu_adapter()
    r = invoke("info", "--adapter", "cpu")
    assert_ok(r)
    _check_info(r.stdout)
    assert "prepass adapter (cpu)" in r.stdout
    assert "type:        CPU" in r.stdout


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_info_adapter_from_environment():
    _needs_cpu_adapter()
    r = invoke("info", env={"PREPASS_ADAPTER": "cpu"})
    assert_ok(r)
    assert "prepass adapter (cpu)" in r.stdout


def test_unknown_adapter_option_is_usage_error():
    r = invoke("info", "--adapter", "bogus")
    assert r.exit_code == 2
    assert "--adapter" in r.stderr and "bogus" in r.stderr


@pytest.mark.parametrize("command", [["info"], ["shaders"], ["render", "--size", "16x16", "-o", "x.png"]])
def test_bogus_adapter_environment_is_clear_error(tmp_path, command):
    r = run_module(*command, cwd=tmp_path, PREPASS_ADAPTER="bogus")
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    assert "PREPASS_ADAPTER" in r.stderr and "'bogus'" in r.stderr
    assert "auto, gpu, cpu" in r.stderr
    assert listing(tmp_path) == []


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_option_beats_bogus_environment():
    _needs_cpu_adapter()
    r = invoke("info", "--adapter", "cpu", env={"PREPASS_ADAPTER": "bogus"})
    assert_ok(r)


# -----------------------------------------------------------------------------
# shaders
# -----------------------------------------------------------------------------
def _wgsl_files() -> list[str]:
    """Every shader file but the include-only ones (compose.INCLUDE_ONLY: each is included by the
    shaders named there, which this list has)."""
    from prepass.shaders.compose import INCLUDE_ONLY

    names = []
    for folder in ("lib", "passes", "materials", "postfx"):
        names += [f"{folder}/{p.name}" for p in sorted((SHADER_ROOT / folder).glob("*.wgsl"))]
    assert names, "no shaders found"
    for inc, users in INCLUDE_ONLY.items():
        assert inc in names and set(users) <= set(names), inc
        assert all(f'#include "{inc}"' in (SHADER_ROOT / u).read_text() for u in users), inc
    return [n for n in names if n not in INCLUDE_ONLY]


def _variants():
    import importlib

    compose = importlib.import_module("prepass.shaders.compose")  # the package exports a compose() function
    table = getattr(compose, "VARIANTS", None)
    if table is None:
        pytest.fail("prepass.shaders.compose.VARIANTS is missing (the shaders command needs it)")
    return table


def _label(line: str) -> str | None:
    """The shader name of a listing line: ``{status:>14}  {name} [defines] … lines  includes …``."""
    rest = line[16:].split()
    return rest[0] if len(line) > 16 and line[14:16] == "  " and rest else None


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_shaders_lists_and_compiles_every_wgsl_file():
    variants = _variants()
    r = invoke("shaders")
    assert_ok(r)
    lines = r.stdout.splitlines()
    for name in _wgsl_files():
        mine = [ln for ln in lines if _label(ln) == name]
        assert mine, f"{name} not listed"
        needs = FEATURES.get(name)
        if needs and needs not in get_gpu().features:  # a shader the device cannot compile is skipped
            assert all(ln.split()[0] == "skipped" and repr(needs) in ln for ln in mine), mine
        else:
            assert all(ln.split()[0] == "ok" for ln in mine), mine
        assert len(mine) == len(variants.get(name, [{}])), (name, mine)
    for name, defs in variants.items():
        for d in defs:
            label = name + " " + ",".join(f"{k}={v}" for k, v in sorted(d.items()))
            assert any(label in ln for ln in lines), f"variant {label!r} not listed"
    n_variants = len(lines) - 1  # one line per variant, then the summary (with its count on success too)
    assert lines[-1] == f"{len(_wgsl_files())} shaders ({n_variants} variants), 0 variants failed"
    assert r.stderr == ""


@pytest.mark.usefixtures("gpu")
def test_shaders_skips_what_the_device_cannot_compile(monkeypatch):
    """A shader that needs a device feature (compose.FEATURES) is listed as skipped, naming the
    feature, on a device without it — not a failure (the renderer takes another path there)."""
    gpu = get_gpu()
    monkeypatch.setattr(gpu, "features", gpu.features - {"subgroup"})
    r = invoke("shaders")
    assert_ok(r)
    mine = [ln for ln in r.stdout.splitlines() if _label(ln) == "passes/light_tiled_subgroup.wgsl"]
    assert mine and all(ln.split()[0] == "skipped" and "'subgroup'" in ln for ln in mine), mine
    assert r.stdout.splitlines()[-1].endswith(" 0 variants failed")


def test_shaders_no_compile_lists_without_a_device():
    _variants()
    r = invoke("shaders", "--no-compile", env={"PREPASS_ADAPTER": "bogus"})
    assert_ok(r)
    listed = {_label(ln) for ln in r.stdout.splitlines()}
    assert set(_wgsl_files()) <= listed
    assert "listed" in r.stdout and " ok " not in r.stdout


# -----------------------------------------------------------------------------
# help and version
# -----------------------------------------------------------------------------
def test_module_help(tmp_path):
    r = run_module("--help", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for word in ("render", "info", "shaders"):
        assert word in r.stdout
    assert listing(tmp_path) == []


@pytest.mark.parametrize("command", ["render", "info", "shaders"])
def test_command_help(command):
    r = invoke(command, "--help")
    assert_ok(r)
    assert "Usage:" in r.stdout


def test_version():
    import prepass

    r = invoke("--version")
    assert_ok(r)
    assert prepass.__version__ in r.stdout


@pytest.mark.parametrize("args, message", [
    (["render", "--output", "shadowatlas", "-o", "a.png", "--size", "16x16"], "the scene has none"),
    (["render", "--output", "cascades", "-o", "a.png", "--size", "16x16"], "directional light with shadows"),
    (["view", "--screenshot", "shot.jpg", "--no-ui"], "--screenshot writes a PNG"),
    # the flags the user typed, refused before any work (found in review)
    (["render", "--renderer", "forward", "--output", "cascades", "--msaa", "4", "-o", "a.png"],
     "--output cascades needs --msaa 1 with renderer 'forward'"),
    (["render", "--renderer", "forward", "--output", "normals", "-o", "a.png"],
     "--output normals: renderer 'forward' has no normals buffer; its --output views: color, depth, ao, cascades"),
    (["render", "--renderer", "forward", "--msaa", "4", "--output", "normals", "-o", "a.png"],  # (review: the
     "its --output views with --msaa 4: color, ao, shadowatlas"),  # list had named depth and cascades)
    (["render", "--renderer", "deferred", "--output", "lightbuffer", "-o", "a.npy"],
     "--output lightbuffer: renderer 'deferred' has no lightbuffer buffer"),
    (["render", "-o", ""], "output must be a file name"),
    (["view", "--renderer", "deferred", "--msaa", "4", "--screenshot", "s.png", "--no-ui"],
     "--msaa 4: the deferred renderer has no MSAA"),
])
def test_views_that_cannot_show_anything_say_why(tmp_path, args, message):
    """The shadow views of a scene without shadowed lights (the default scene) and a non-PNG
    screenshot are refused with the reason (before: a 1×1 black PNG, the plain image, and a
    message offering .npy), exit 2, nothing written."""
    r = invoke(*args, cwd=tmp_path)
    assert r.exit_code == 2, r.output
    assert message in r.stderr
    assert listing(tmp_path) == []


def test_cameras_and_time_on_a_gltf_say_what_it_lacks(tmp_path):
    import json

    gltf = tmp_path / "tri.gltf"
    gltf.write_text(json.dumps(_triangle_gltf()))
    r = invoke("cameras", gltf)
    assert r.exit_code == 2 and "glTF files define no camera models" in r.stderr
    r = invoke("render", gltf, "--time", "0.3", "-o", tmp_path / "a.png", "--size", "16x16")
    assert r.exit_code == 2 and "has none" in r.stderr and "needs --animation" not in r.stderr


def _triangle_gltf() -> dict:
    import base64

    import numpy as np

    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    uri = "data:application/octet-stream;base64," + base64.b64encode(pos).decode()
    return {"asset": {"version": "2.0"}, "buffers": [{"byteLength": len(pos), "uri": uri}],
            "bufferViews": [{"buffer": 0, "byteLength": len(pos)}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                           "min": [0, 0, 0], "max": [1, 1, 0]}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}], "nodes": [{"mesh": 0}],
            "scenes": [{"nodes": [0]}]}


@pytest.mark.usefixtures("gpu")  # skipped, with the fix, where no adapter exists
def test_radiance_beyond_float32_is_saturated_not_inf(tmp_path):
    """An ambient (or light) the scene file accepts (within float32) times a large exposure passes
    float32: the exposed value saturates as the fp16 targets do, and the radiance .npy holds no inf
    (found in review: an overflow warning and 192 inf values)."""
    import warnings

    sf = scene_file(tmp_path, '[render]\nambient = [1e38, 1e38, 1e38]\nev100 = -10\n[[object]]\nshape = "box"\n'
                    '[[light]]\ntype = "point"\nposition = [0, 2, 2]\nintensity = 3e38\n', "amb.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = invoke("render", sf, "--size", "32x18", "-o", tmp_path / "amb.npy")
    assert_ok(r)
    a = np.load(tmp_path / "amb.npy")
    assert np.isfinite(a).all() and a.max() > 1.0


def test_output_is_checked_against_the_scene_files_renderer(tmp_path):
    """--output against a renderer the scene file names gets the --output views in its message, as
    --renderer does (found in review: the renderer's own message offered 'hdr', which --output
    refuses, and no shadow views)."""
    scene = tmp_path / "s.toml"
    scene.write_text('[render]\nrenderer = "forward"\nsize = [16, 16]\n')
    r = invoke("render", scene, "-o", tmp_path / "n.png", "--output", "normals")
    assert r.exit_code == 2
    assert "--output normals: renderer 'forward' has no normals buffer; its --output views: color, depth, ao, " \
           "cascades, shadowatlas" in r.output
    assert listing(tmp_path) == ["s.toml"]


def test_the_file_api_names_a_scene_file_passed_for_its_scene(tmp_path):
    """render_to_file / view_image given a SceneFile (or anything not a Scene) say so (found in
    review: AttributeError 'SceneFile' object has no attribute 'ssao_options')."""
    from prepass.api import render_to_file, view_image
    from prepass.assets.scenefile import parse_scene_text
    from prepass.errors import ParameterError

    sf = parse_scene_text("[render]\nsize = [8, 8]\n")
    for call in (lambda: render_to_file(sf, tmp_path / "a.png"), lambda: view_image(sf),
                 lambda: view_image(sf, view="cascades"), lambda: render_to_file("scene.toml", tmp_path / "b.png")):
        with pytest.raises(ParameterError, match="needs a prepass Scene, got (SceneFile .*pass its .scene|str)"):
            call()
    assert listing(tmp_path) == []


def test_the_cascade_view_of_lightprepass_takes_msaa_4(tmp_path):
    """lightprepass's depth stays single-sampled with --msaa 4 (only its material pass is
    multisampled): --output cascades works there and equals --msaa 1 (found in review: the CLI
    refused it for every renderer)."""
    scene = tmp_path / "s.toml"
    scene.write_text('[render]\nsize = [32, 24]\n\n[[light]]\ntype = "directional"\ndirection = [0.3, -1, -0.5]\n'
                     'shadows = true\n\n[[object]]\nshape = "plane"\nsize = [10, 10]\n')
    for msaa in ("1", "4"):
        assert_ok(invoke("render", scene, "--msaa", msaa, "--output", "cascades", "-o", tmp_path / f"c{msaa}.npy"))
    a, b = np.load(tmp_path / "c1.npy"), np.load(tmp_path / "c4.npy")
    assert (a >= 0).any() and np.array_equal(a, b)


def test_the_shaders_summary_counts_variants_that_failed(monkeypatch):
    """A failure is counted per variant and said so (found in review: "40 shaders, 60 failed")."""
    import importlib

    from prepass.errors import ShaderError

    compose = importlib.import_module("prepass.shaders.compose")  # (the package exports a compose() function)

    real = compose.compose

    def broken(name, defines=None):
        if name == "passes/light_tiled.wgsl":
            raise ShaderError("broken on purpose", name, 1)
        return real(name, defines)

    monkeypatch.setattr(compose, "compose", broken)
    r = invoke("shaders", "--no-compile")
    n = len(compose.VARIANTS.get("passes/light_tiled.wgsl", [{}]))
    assert r.exit_code == 1
    assert r.stdout.splitlines()[-1] == (f"{len(_wgsl_files())} shaders "
                                         f"({sum(len(compose.VARIANTS.get(f, [{}])) for f in _wgsl_files())} "
                                         f"variants), {n} variant{'s' if n != 1 else ''} failed"), r.stdout[-300:]


# -----------------------------------------------------------------------------
# hostile environments (found in review)
# -----------------------------------------------------------------------------
def test_a_scene_file_past_the_size_limit_is_refused_without_reading_it_all(tmp_path):
    """A scene file was read whole: /dev/zero or a misnamed dump took the machine's memory."""
    from prepass.assets.scenefile import MAX_FILE_BYTES, load_scene_file
    from prepass.errors import SceneFileError

    big = tmp_path / "huge.toml"
    with open(big, "wb") as f:  # sparse: no disk space
        f.truncate(MAX_FILE_BYTES + 10)
    for path in (big, "/dev/zero"):
        if not Path(path).exists():
            continue
        with pytest.raises(SceneFileError, match="over the limit of 67108864 bytes"):
            load_scene_file(path)


def test_a_symlink_loop_or_a_folder_as_a_gltf_path_is_named(tmp_path):
    """Path.resolve() raises RuntimeError on a loop (Python 3.11): it was a traceback."""
    loop = tmp_path / "loop.gltf"
    loop.symlink_to(loop)
    (tmp_path / "dir.gltf").mkdir()
    for name, words in (("loop.gltf", "cannot use the path"), ("dir.gltf", "is a folder")):
        p = scene_file(tmp_path, f'[[object]]\nshape = "gltf"\npath = "{name}"\n')
        r = invoke("render", p, "-o", tmp_path / "out.png")
        assert r.exit_code == 2 and words in r.output and "object[0].path" in r.output, r.output
    assert not (tmp_path / "out.png").exists()


def test_a_runtime_folder_that_cannot_be_made_is_no_error(tmp_path, monkeypatch):
    """The private XDG_RUNTIME_DIR only quiets a Mesa warning; a file of its name had made
    `info` and `shaders` a traceback."""
    import tempfile

    from prepass.gpu import device

    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path))
    (tmp_path / f"prepass-runtime-{os.getuid()}").write_text("in the way")
    device._quiet_mesa_env()
    assert "XDG_RUNTIME_DIR" not in os.environ


@pytest.mark.usefixtures("gpu")
def test_outputs_survive_a_full_or_closed_standard_output(tmp_path):
    """`render > /dev/full` was a traceback after the file was written; `bench --json` wrote the
    table first, so a full standard output lost the JSON and the plot."""
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full on this system")
    scene = scene_file(tmp_path, TINY_SCENE)
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "prepass", "render", str(scene), "-o", str(tmp_path / "a.png")],
                           env=_env(), stdout=full, stderr=subprocess.PIPE, text=True, timeout=180)
        assert r.returncode == 1 and "cannot write to standard output" in r.stderr and "Traceback" not in r.stderr
        assert (tmp_path / "a.png").stat().st_size > 0
        r = subprocess.run([sys.executable, "-m", "prepass", "bench", "empty", "--frames", "1", "--warmup", "0",
                            "--size", "32x24", "--renderer", "forward", "--json", str(tmp_path / "b.json")],
                           env=_env(), stdout=full, stderr=subprocess.PIPE, text=True, timeout=180)
        assert r.returncode == 1 and "cannot write to standard output" in r.stderr, r.stderr
        assert (tmp_path / "b.json").stat().st_size > 0


def test_an_existing_output_keeps_its_mode_and_a_symlinked_one_its_link(tmp_path):
    """Overwriting had made a 0600 output 0644 and replaced a symlink with a new file."""
    from prepass.assets.images import write_png

    img = np.zeros((4, 4, 3), np.uint8)
    private = tmp_path / "private.png"
    write_png(private, img)
    os.chmod(private, 0o600)
    write_png(private, img + 1)
    assert private.stat().st_mode & 0o777 == 0o600 and png_info(private)[3].max() == 1
    (tmp_path / "target").mkdir()
    real = tmp_path / "target" / "real.png"
    write_png(real, img)
    link = tmp_path / "link.png"
    link.symlink_to(real)
    write_png(link, img + 2)
    assert link.is_symlink() and png_info(real)[3].max() == 2
    assert listing(tmp_path / "target") == ["real.png"]


@pytest.mark.parametrize("out, words", [
    ("new.png/", "ends in a slash"),
    (".png", "is only an extension; give the file a name, e.g. out.png"),
])
def test_output_names_that_are_not_file_names_are_refused(tmp_path, out, words):
    r = invoke("render", "-o", out, "--size", "8x8", cwd=tmp_path)
    assert r.exit_code == 2 and words in r.output, r.output
    assert listing(tmp_path) == []


def test_an_output_folder_where_no_file_can_be_made_is_refused_before_the_render(tmp_path):
    """os.access says yes to root in /proc: the error came only after the render."""
    from prepass.assets.images import check_writable
    from prepass.errors import ParameterError

    if not Path("/proc/self").is_dir():
        pytest.skip("no /proc on this system")
    with pytest.raises(ParameterError, match=r"cannot write in the folder '/proc' \(making a file there fails: "
                                             r".*\); choose another folder"):
        check_writable("/proc/x.png")


def test_the_plot_beside_json_is_named_as_such(tmp_path):
    (tmp_path / "r.png").mkdir()
    r = invoke("bench", "empty", "--json", tmp_path / "r.json", "--frames", "1")
    assert r.exit_code == 2 and "the plot beside --json" in r.output and "--plot" not in r.output.split("--json")[0]


def python_snippet(code: str, *args) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh Python with this checkout on its path (signals, exit codes)."""
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], env=_env(), capture_output=True, text=True,
                          timeout=60, cwd=REPO)


def test_sigterm_while_an_output_is_written_leaves_no_temporary_file(tmp_path):
    """SIGTERM's default action ran no cleanup: a hidden .prepass-XXXX.png stayed beside the
    output (found in review); the command turns it into an exit, status 128 + 15."""
    code = ("import os, signal, sys, time\n"
            "from prepass.cli import exit_on_signals\n"
            "from prepass.assets.images import atomic_path\n"
            "exit_on_signals()\n"
            "with atomic_path(sys.argv[1]) as tmp:\n"
            "    open(tmp, 'w').write('partial')\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "    time.sleep(30)\n")
    r = python_snippet(code, tmp_path / "out.png")
    assert r.returncode == 143, r.stderr
    assert listing(tmp_path) == []


def test_an_output_linked_to_a_pipe_is_refused_and_the_pipe_kept(tmp_path):
    """Writing through a link replaced its target whatever it was: a link to /dev/null, as root,
    would have made /dev/null a PNG (found in review)."""
    from prepass.assets.images import check_writable
    from prepass.errors import ParameterError

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    (tmp_path / "out.png").symlink_to(fifo)
    with pytest.raises(ParameterError, match="not a regular file"):
        check_writable(tmp_path / "out.png")
    with pytest.raises(ParameterError, match="not a regular file"):
        check_writable(fifo)
    assert Path(fifo).is_fifo()


@pytest.mark.parametrize("out, words", [("x.png/.", "names a folder"), ("sub/..", "names a folder")])
def test_output_names_ending_in_a_dot_are_refused(tmp_path, out, words):
    (tmp_path / "sub").mkdir()
    r = invoke("render", "-o", out, "--size", "8x8", cwd=tmp_path)
    assert r.exit_code == 2 and words in r.output, r.output


def test_bench_json_named_only_by_its_extension_is_refused(tmp_path):
    r = invoke("bench", "empty", "--json", tmp_path / ".png", "--frames", "1")
    assert r.exit_code == 2 and "is only an extension" in r.output
    assert listing(tmp_path) == []


def test_ignored_hangup_and_terminate_stay_ignored(tmp_path):
    """`nohup prepass …` died on SIGHUP once the command installed its handlers (found in review)."""
    code = ("import os, signal, sys\n"
            "signal.signal(signal.SIGHUP, signal.SIG_IGN)\n"
            "from prepass.cli import exit_on_signals\n"
            "exit_on_signals()\n"
            "os.kill(os.getpid(), signal.SIGHUP)\n"
            "print('still here')\n")
    r = python_snippet(code)
    assert r.returncode == 0 and "still here" in r.stdout, r.stderr


@pytest.mark.usefixtures("gpu")
def test_bench_prints_its_table_when_its_file_cannot_be_written(tmp_path, monkeypatch):
    """The files are written before the table is printed; a file failing then had lost every
    measurement (found in review): the table goes to standard error with the error."""
    import prepass.bench as B

    def fails(records, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(B, "write_json", fails)
    r = invoke("bench", "empty", "--frames", "1", "--warmup", "0", "--size", "16x16", "--renderer", "forward",
               "--json", tmp_path / "b.json")
    assert r.exit_code == 1 and "No space left" in r.stderr and "median ms" in r.stderr, r.output


def test_a_gltf_argument_that_is_a_folder_is_named(tmp_path):
    (tmp_path / "model.gltf").mkdir()
    r = invoke("bench", tmp_path / "model.gltf", "--frames", "1")  # (render's argument: click names it)
    assert r.exit_code == 2 and "is a folder" in r.output, r.output


@pytest.mark.usefixtures("gpu")
@pytest.mark.parametrize("flags, render_keys, same_as", [
    (["--no-ssao"], "ssao = true\n", ""),
    (["--no-ssgi"], "ssgi = true\n", ""),
    (["--ssgi-radius", "0.4"], "", "ssgi = true\nssgi_radius = 0.4\n"),
    (["--ssao-radius", "0.3"], "ssao_radius = 0.9\n", "ssao = true\nssao_radius = 0.3\n"),
])
def test_screen_space_flags_override_the_scene_file(tmp_path, flags, render_keys, same_as):
    """--no-ssao / --no-ssgi switch a scene file's effect off, --ssgi-radius / --ssao-radius set
    the radius and switch it on: each picture equals the scene file that says so (no test had
    used them; found by mutations in review)."""
    base = TINY_SCENE.replace("background = [0.2, 0.3, 0.5]\n", "background = [0.2, 0.3, 0.5]\nambient = [0.5, 0.5, 0.5]\n")
    a = scene_file(tmp_path, base.replace("[render]\n", "[render]\n" + render_keys), "a.toml")
    b = scene_file(tmp_path, base.replace("[render]\n", "[render]\n" + same_as), "b.toml")
    c = scene_file(tmp_path, base.replace("[render]\n", "[render]\n" + render_keys), "c.toml")
    assert_ok(invoke("render", a, "-o", tmp_path / "a.png", *flags))
    assert_ok(invoke("render", b, "-o", tmp_path / "b.png"))
    assert_ok(invoke("render", c, "-o", tmp_path / "c.png"))
    got, want, plain = (png_info(tmp_path / f"{n}.png")[3] for n in "abc")
    assert np.array_equal(got, want)
    assert not np.array_equal(got, plain)  # the flag changed the picture


def test_outputs_through_links_keep_the_given_name(tmp_path):
    """A link's target decides nothing but where the bytes go: `latest.png -> frame-0042` is a PNG
    (it had been refused as "a file of another type"), bench's default plot goes beside the
    --json name given (it had gone beside the link's target), and a link loop is refused."""
    from prepass.assets.images import check_output_path, write_png
    from prepass.bench import check_output
    from prepass.errors import ParameterError

    (tmp_path / "latest.png").symlink_to(tmp_path / "frame-0042")
    p = check_output_path(tmp_path / "latest.png")
    assert p == tmp_path / "latest.png"
    write_png(p, np.zeros((2, 2, 3), np.uint8))
    assert (tmp_path / "latest.png").is_symlink() and png_info(tmp_path / "frame-0042")[0] == "PNG"
    (tmp_path / "store").mkdir()
    (tmp_path / "results.json").symlink_to(tmp_path / "store" / "abc.json")
    assert check_output(tmp_path / "results.json", None, "--json") == tmp_path / "results.json"
    (tmp_path / "loop.png").symlink_to(tmp_path / "loop.png")
    with pytest.raises(ParameterError, match="loop"):
        check_output_path(tmp_path / "loop.png")


def test_ctrl_c_exits_130_with_no_traceback_and_no_output(tmp_path):
    """click's handler said "Aborted!" and exited 1; a shell reports an interrupted command as
    128 + SIGINT, which scripts test for."""
    code = ("import os, signal, sys, time\n"
            "import prepass.cli as cli\n"
            "def interrupted(*args, **kwargs):\n"
            "    os.kill(os.getpid(), signal.SIGINT)\n"
            "    time.sleep(30)\n"
            "cli.load_scene = interrupted\n"
            "sys.argv = ['prepass', 'render', '-o', sys.argv[1], '--size', '8x8']\n"
            "cli.run()\n")
    r = python_snippet(code, tmp_path / "out.png")
    assert r.returncode == 130, r.stderr
    assert "Aborted!" in r.stderr and "Traceback" not in r.stderr
    assert listing(tmp_path) == []


def test_a_second_ctrl_c_exits_at_once_and_removes_the_temporary_file(tmp_path):
    """A second Ctrl-C while the first one's cleanup still runs exits at once with 130, "Aborted!" and
    no traceback (it had been a KeyboardInterrupt wherever it landed: caught, as here, or a traceback
    inside click's own abort handling), and the output's temporary file, whose cleanup it cuts
    short, is removed."""
    code = ("import os, signal, sys, time, contextlib\n"
            "import PIL.Image\n"
            "import prepass.cli as cli\n"
            "def save(self, fp, *a, **k):\n"
            "    assert os.path.exists(fp)  # inside atomic_path: its temporary file\n"
            "    try:\n"
            "        os.kill(os.getpid(), signal.SIGINT)\n"
            "        time.sleep(30)\n"
            "    except KeyboardInterrupt:  # a long cleanup that a KeyboardInterrupt does not stop;\n"
            "        with contextlib.suppress(KeyboardInterrupt):  # the user presses Ctrl-C again\n"
            "            os.kill(os.getpid(), signal.SIGINT)\n"
            "        time.sleep(30)\n"
            "PIL.Image.Image.save = save\n"
            "sys.argv = ['prepass', 'render', '-o', sys.argv[1], '--size', '8x8']\n"
            "cli.run()\n")
    t0 = time.monotonic()
    r = python_snippet(code, tmp_path / "out.png")
    assert r.returncode == 130, r.stderr
    assert time.monotonic() - t0 < 25, "the second Ctrl-C waited for the cleanup"
    assert "Aborted!" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert listing(tmp_path) == []


@pytest.mark.parametrize("args", [["--version"], ["--help"], ["render", "--help"]])
def test_clicks_own_output_to_a_full_disk_is_one_line(args):
    """`prepass --version > /dev/full` was click's traceback (its own echo, not _echo)."""
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full on this system")
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-c", "from prepass.cli import run; run()", *args], env=_env(),
                           stdout=full, stderr=subprocess.PIPE, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 1
    assert r.stderr.strip() == "prepass: error: cannot write to standard output (No space left on device)", r.stderr


def test_an_os_error_that_is_not_standard_output_keeps_its_traceback():
    """run() had turned any OSError into "cannot write to standard output" (review)."""
    code = ("import sys, prepass.cli as cli, prepass.gpu.device as dev\n"
            "def boom(*a, **k):\n"
            "    raise PermissionError(13, 'Permission denied', '/dev/dri/x')\n"
            "dev.get_gpu = boom\n"
            "sys.argv = ['prepass', 'info']\n"
            "cli.run()\n")
    r = python_snippet(code)
    assert r.returncode == 1 and "PermissionError" in r.stderr and "standard output" not in r.stderr, r.stderr


def _animated_gltf(names) -> dict:
    """_triangle_gltf with one animation per name: the node moves 1 m along x over 1 s (each
    animation the same motion), times and translations in their own buffer views."""
    import base64

    g = _triangle_gltf()
    pos = base64.b64decode(g["buffers"][0]["uri"].split(",", 1)[1])
    times = np.array([0.0, 1.0], np.float32).tobytes()
    moves = np.array([[0, 0, 0], [1, 0, 0]], np.float32).tobytes()
    data = pos + times + moves
    g["buffers"] = [{"byteLength": len(data),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}]
    g["bufferViews"] = [{"buffer": 0, "byteLength": len(pos)},
                        {"buffer": 0, "byteOffset": len(pos), "byteLength": len(times)},
                        {"buffer": 0, "byteOffset": len(pos) + len(times), "byteLength": len(moves)}]
    g["accessors"] += [{"bufferView": 1, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0],
                        "max": [1.0]},
                       {"bufferView": 2, "componentType": 5126, "count": 2, "type": "VEC3"}]
    g["animations"] = [{"name": n, "samplers": [{"input": 1, "output": 2}],
                        "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]} for n in names]
    return g


def test_animation_flags_over_several_objects_check_each(tmp_path):
    """Two animated models in a scene file, both with 'Walk', only the first with 'Run' and
    'Jump@2': --blend Run names the object without it; a name with '@' only a later object has
    parses whole; a lone .gltf's own message for a name it lacks; nothing is written on error."""
    import json

    for name, anims in (("a.gltf", ["Walk", "Run"]), ("b.gltf", ["Walk", "Jump@2"])):
        (tmp_path / name).write_text(json.dumps(_animated_gltf(anims)))
    toml = tmp_path / "two.toml"
    toml.write_text('[camera]\nposition = [0.5, 0.5, 4]\ntarget = [0.5, 0.5, 0]\n[[object]]\nshape = "box"\n'
                    'size = [0.1, 0.1, 0.1]\n[[object]]\nshape = "gltf"\npath = "a.gltf"\n'
                    '[[object]]\nshape = "gltf"\npath = "b.gltf"\n')
    out = tmp_path / "o.png"
    r = invoke("render", toml, "--size", "32x18", "--animation", "Walk", "--blend", "Run=0.5", "-o", out)
    assert r.exit_code == 2 and "--blend: object[2]: animation 'Run' is not in the asset" in r.stderr, r.output
    r = invoke("render", toml, "--size", "32x18", "--animation", "Walk", "--blend", "Jump@2=0.5", "-o", out)
    assert r.exit_code == 2 and "--blend: object[1]: animation 'Jump@2' is not in the asset" in r.stderr, r.output
    assert not out.exists()
    r = invoke("render", tmp_path / "a.gltf", "--size", "32x18", "--animation", "Nosuch", "-o", out)
    assert r.exit_code == 2 and "--animation: animation 'Nosuch' is not in the asset" in r.stderr, r.output
    assert "(or an index, 0 to 1)" in r.stderr and not out.exists()
    assert_ok(invoke("render", toml, "--size", "32x18", "--animation", "Walk", "--time", "0.5", "-o", out))


@pytest.mark.usefixtures("gpu")
def test_a_refused_output_at_flagged_samples_does_not_blame_the_file(tmp_path):
    """--msaa 4 given on the command line: a refused --output says --msaa 1, not that the scene
    file's [render] msaa set the samples (it did not)."""
    sf = scene_file(tmp_path, '[render]\nrenderer = "forward"\n[[object]]\nshape = "box"\n', "f.toml")
    r = invoke("render", sf, "--msaa", "4", "--output", "depth", "-o", tmp_path / "d.png")
    assert r.exit_code == 2 and "--output depth needs --msaa 1" in r.stderr, r.output
    assert "[render] msaa" not in r.stderr


@pytest.mark.usefixtures("gpu")
def test_a_nearly_black_image_says_how_to_expose_it(tmp_path):
    """The pinhole model (sunny 16) on the built-in scene writes a nearly black image: a note on
    stderr gives the exposure and the flags that raise it (found by a newcomer's journey: a black
    PNG, no word); the default exposure gets no note."""
    r = invoke("render", "--camera-model", "pinhole", "--size", "64x36", "-o", tmp_path / "pin.png")
    assert_ok(r)
    assert "note: the image is nearly black" in r.stderr and "EV100 15.0" in r.stderr and "--iso" in r.stderr
    r = invoke("render", "--size", "64x36", "-o", tmp_path / "ok.png")
    assert_ok(r)
    assert "nearly black" not in r.stderr
    # the exposure as the frame has it: a compensation is part of it, and named (found in review: the
    # note had printed the settings' EV100 and advised adding the compensation that darkened it)
    body = ('[[light]]\ntype = "directional"\ndirection = [0, -1, -0.3]\nintensity = 10\n'
            '[[object]]\nshape = "sphere"\n[camera]\nposition = [0, 2, 6]\n')
    sf = scene_file(tmp_path, body + 'aperture = 2.8\nshutter = "1/60"\niso = 400\nexposure_compensation = -8\n',
                    "comp.toml")
    r = invoke("render", sf, "--size", "64x36", "-o", tmp_path / "comp.png")
    assert_ok(r)
    assert "exposed at EV 14.9" in r.stderr and "-8 EV of exposure_compensation" in r.stderr
    assert "less negative compensation" in r.stderr
    sf = scene_file(tmp_path, '[render]\nev100 = 12\n' + body + 'focal_length_mm = 35\nexposure_compensation = -3\n',
                    "lens.toml")
    r = invoke("render", sf, "--size", "64x36", "-o", tmp_path / "lens.png")
    assert_ok(r)
    assert "exposed at EV 15.0: [render] ev100 = 12, -3 EV of exposure_compensation" in r.stderr
    # auto-exposure switched on by a [passes.exposure] table (the camera has none): the note says the
    # meter found no light, not how to raise the settings it does not use
    sf = scene_file(tmp_path, '[[object]]\nshape = "sphere"\n[camera]\nposition = [0, 2, 6]\naperture = 2.8\n'
                    '[passes.exposure]\nenabled = true\n', "dark.toml")
    r = invoke("render", sf, "--size", "64x36", "-o", tmp_path / "dark.png")
    assert_ok(r)
    assert "auto-exposure meters the scene and finds almost no light in view" in r.stderr, r.stderr


def test_a_scene_argument_that_is_no_scene_file_says_what_scene_takes(tmp_path):
    """An image passed as SCENE: its error says SCENE is a .toml scene file or a glTF model (it had
    read only 'not valid UTF-8 text')."""
    (tmp_path / "tex.png").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    r = invoke("render", tmp_path / "tex.png", "-o", tmp_path / "x.png")
    assert r.exit_code == 2 and "SCENE is a .toml scene file or a .gltf/.glb model" in r.stderr, r.output
    assert not (tmp_path / "x.png").exists()


@pytest.mark.usefixtures("gpu")
def test_deferred_msaa_from_python_names_the_keyword():
    """From Python the refusal names msaa=1 (it had named only the CLI flag)."""
    import prepass

    with pytest.raises(ParameterError, match=r"use msaa=1 \(--msaa 1 on the command line\)"):
        prepass.render(prepass.default_scene().scene, (32, 18), renderer="deferred", msaa=4)


def test_a_pass_flag_for_a_pass_that_is_off_says_so(tmp_path):
    """`--pass dof.…` on a scene whose camera has no depth of field (the default scene's) renders,
    and says on stderr that the pass is off, so its options changed nothing (found in a journey: it
    had been taken without a word); a pass that ran says nothing."""
    out = tmp_path / "a.png"
    res = CliRunner().invoke(main, ["render", "--size", "64x36", "-o", str(out), "--pass", "dof.adaptive_radius=true"])
    assert res.exit_code == 0, res.output
    assert "note: --pass dof.…: the dof pass is off for this scene" in res.output
    res = CliRunner().invoke(main, ["render", "--size", "64x36", "-o", str(out), "--pass", "tonemap.operator=hable"])
    assert res.exit_code == 0 and "is off for this scene" not in res.output, res.output


def test_pass_flags_set_the_scenes_pass_options(tmp_path):
    """`--pass NAME.OPTION=VALUE` sets any option of the scene's passes over the file's [passes] tables:
    the PNG equals the API's render of the scene with those options; bad ones name the flag and write
    nothing."""
    from PIL import Image

    from prepass import render
    from prepass.assets.default_scene import default_scene

    out = tmp_path / "a.png"
    flags = ["--pass", "bloom.threshold=0.2", "--pass", "bloom.strength=0.5", "--pass", "tonemap.operator=hable",
             "--pass", "tonemap.gain=[1.3, 1.0, 0.8]", "--pass", "csm.depth_bias=3"]
    res = CliRunner().invoke(main, ["render", "--size", "96x64", "-o", str(out), *flags])
    assert res.exit_code == 0, res.output
    sf = default_scene((96, 64))
    sf.scene.postfx_options = {"bloom": {"threshold": 0.2, "strength": 0.5},
                               "tonemap": {"operator": "hable", "gain": (1.3, 1.0, 0.8)}}
    sf.scene.lights.shadow_options = {"csm": {"depth_bias": 3}}
    want = render(sf.scene, (96, 64))["color"]
    assert np.array_equal(np.asarray(Image.open(out)), want[..., :3])
    assert np.abs(render(default_scene((96, 64)).scene, (96, 64))["color"].astype(int) - want).max() > 20

    # over a scene file's own: the flag wins for its option, the file's others stay
    toml = tmp_path / "s.toml"
    toml.write_text('[render]\nsize = [96, 64]\n[[light]]\ntype = "directional"\ndirection = [0.0, -1.0, -0.3]\n'
                    'intensity = 40.0\n[[object]]\nshape = "sphere"\n[passes.bloom]\nthreshold = 5.0\nstrength = 0.5\n')
    res = CliRunner().invoke(main, ["render", str(toml), "-o", str(out), "--pass", "bloom.threshold=0.1"])
    assert res.exit_code == 0, res.output
    from prepass.assets.scenefile import load_scene_file

    sf = load_scene_file(str(toml))
    assert sf.scene.postfx_options == {"bloom": {"threshold": 5.0, "strength": 0.5}}
    sf.scene.postfx_options = {"bloom": {"threshold": 0.1, "strength": 0.5}}
    assert np.array_equal(np.asarray(Image.open(out)), render(sf.scene, (96, 64))["color"][..., :3])

    bad = tmp_path / "bad.png"
    for flag, message in (("bloom.threshold=-1", "--pass bloom.threshold: bloom threshold must be in [0, 1000]"),
                          ("bloom", "--pass 'bloom': give NAME.OPTION=VALUE"),
                          ("blom.x=1", "--pass blom: unknown key 'blom' in the passes; allowed keys: bloom, csm"),
                          ("bloom.thresh=1", "unknown key 'thresh' in the bloom pass's options; allowed keys: enabled"),
                          ("tonemap.gain=[1, 2]", "--pass tonemap.gain: tonemap gain must be three numbers"),
                          ("dof.msaa=4", "--pass dof.msaa: unknown key 'msaa'"),
                          ("ssao.resolution=quarter", "--pass ssao.resolution: ssao resolution must be one of"),
                          ("tonemap.gain=1.1,1,0.9", "--pass tonemap.gain: '1.1,1,0.9' is not an array: write it in "
                                                     "brackets, --pass 'tonemap.gain=[1.1,1,0.9]'"),
                          ("bloom.strength=0.1,0.2", "--pass bloom.strength: bloom strength must be a number"),
                          ("dof.enabled=None", "--pass dof.enabled: dof enabled must be true, false or None (the "
                                               "camera decides), got 'None' — None is given by leaving the option out"),
                          ("tonemap.operator=none", "one of 'aces', 'reinhard', 'hable', 'linear' or None, got 'none' — "
                                                    "None is given by leaving the option out"),
                          ("csm.resolution=None", "--pass csm.resolution: resolution must be an integer in 64..8192")):
        res = CliRunner().invoke(main, ["render", "--size", "32x32", "-o", str(bad), "--pass", flag])
        assert res.exit_code == 2 and message in res.stderr, (flag, res.stderr)
        assert not bad.exists()
    res = CliRunner().invoke(main, ["render", "--size", "32x32", "-o", str(bad), "--pass", "bloom.knee=0.1",
                                    "--pass", "bloom.knee=0.2"])
    assert res.exit_code == 2 and "--pass bloom.knee is given twice" in res.stderr
