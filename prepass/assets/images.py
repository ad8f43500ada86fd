"""Image output: PNG (8-bit), .npy and OpenEXR (float HDR), written atomically, plus numpy views of
debug buffers.

Atomic: data goes to a temporary file in the destination folder, then
``os.replace`` moves it into place, so an error never leaves a half-written or
stale-looking output behind.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path

import numpy as np

from ..errors import ParameterError, PrepassError

FORMATS = (".png", ".npy", ".exr")

#: temporary files of atomic_path blocks still running: what an immediate exit removes (cli.run's
#: second Ctrl-C, which does not wait for the blocks' own cleanup)
PENDING: set[str] = set()


def remove_pending() -> None:
    """Remove the temporary files of unfinished atomic_path blocks (best effort)."""
    for tmp in list(PENDING):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        PENDING.discard(tmp)


@contextlib.contextmanager
def atomic_path(path, option: str = "output"):
    """Yield a temporary path beside ``path``; move it into place only if the block succeeds.

    An output that is a symbolic link is written through it (its target, a regular file or none
    yet, is replaced; the link stays), and an existing output keeps its permissions; a new one
    gets the usual 0666 & ~umask."""
    path = check_writable(path, option)  # (a link resolved to its target)
    try:  # a short name of its own: the output's name may already be as long as a name can be
        fd, tmp = tempfile.mkstemp(prefix=".prepass-", suffix=path.suffix, dir=path.parent)
    except OSError as exc:
        raise ParameterError(f"{option} {str(path)!r}: cannot write there ({exc.strerror})") from None
    os.close(fd)
    PENDING.add(tmp)
    try:
        mode = path.stat().st_mode & 0o7777
    except OSError:  # a new file
        _umask = os.umask(0)
        os.umask(_umask)
        mode = 0o666 & ~_umask
    try:
        os.chmod(tmp, mode)  # mkstemp makes 0600
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, (OSError, RuntimeError)) and not isinstance(exc, PrepassError):
            # a full disk, a quota, an I/O error: from the image library, numpy or the move (the
            # EXR bindings raise RuntimeError); the message names the output, not the temporary file
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc).replace(str(tmp), "…")
            if "requested and" in why:  # numpy's short write: "N requested and M written"
                why += ": is the disk full?"
            raise PrepassError(f"{option} {str(path)!r}: writing it failed ({why}); nothing was written") from None
        raise
    finally:
        PENDING.discard(tmp)


def check_writable(path, option: str = "output") -> Path:
    """``path`` as a Path, if a file can be written there: not a folder, in a folder that exists
    and may be written to (checked before any work, so a bad output never costs a render).
    ``option`` names it. A symbolic link comes back as its target's path (written through it),
    which must be a regular file or not exist yet — a link to a device or a pipe would have had it
    replaced by a file (found in review: /dev/null, as root)."""
    text = os.fspath(path) if isinstance(path, (str, os.PathLike)) else path
    if isinstance(text, str) and (text.endswith(("/", os.sep)) or os.path.basename(text) in (".", "..")):
        raise ParameterError(f"{option} {text!r} names a folder (it ends in a slash or a dot); give a file name")
    path = Path(path)
    if path.name.lower() in (*FORMATS, ".json"):  # a hidden file's name to Python, no extension
        raise ParameterError(f"{option} {str(path)!r} is only an extension; give the file a name, e.g. out{path.name}")
    try:
        max_name = os.pathconf(path.parent if str(path.parent) else ".", "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):  # no such folder (named below), or no pathconf
        max_name = 255
    if len(os.fsencode(path.name)) > max_name:
        raise ParameterError(f"{option} {str(path)[:60]!r}…: the file name is {len(os.fsencode(path.name))} bytes "
                             f"long, longer than the {max_name} this file system allows")
    try:
        path.is_dir(), path.parent.exists()
    except OSError as e:  # e.g. a folder name too long, a path too long
        raise ParameterError(f"{option} {str(path)[:60]!r}…: cannot be written ({e.strerror})") from None
    try:
        if path.is_symlink():
            link = path
            try:
                path = link.resolve()  # a loop raises (realpath would not)
            except RuntimeError:
                raise ParameterError(f"{option} {str(link)!r} is a symbolic link loop; give a file name") from None
            if path.exists() and not path.is_file():
                raise ParameterError(f"{option} {str(link)!r} is a link to {str(path)!r}, which is not a regular file; "
                                     "give a file name")
        elif path.exists() and not path.is_file() and not path.is_dir():
            raise ParameterError(f"{option} {str(path)!r} is not a regular file (a device or a pipe); give a file name")
    except OSError as e:  # a link loop, a path too long
        raise ParameterError(f"{option} {str(path)[:60]!r}: cannot be written ({e.strerror or e})") from None
    if path.is_dir():
        raise ParameterError(f"{option} {str(path)!r} is a folder; give a file name")
    parent = path.parent
    if not parent.exists():
        raise ParameterError(f"{option} folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise ParameterError(f"{option} {str(path)!r}: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ParameterError(f"{option} {str(path)!r}: the folder {str(parent)!r} is not writable")
    try:  # os.access says yes to root everywhere, /proc included: make (and remove) a file there
        fd, probe = tempfile.mkstemp(prefix=".prepass-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ParameterError(f"{option} {str(path)!r}: cannot write in the folder {str(parent)!r} (making a "
                             f"file there fails: {exc.strerror or exc}); choose another folder") from None
    # the move into place would replace an existing file regardless: one this user may not write is
    # kept, and one whose mode lets no one write (root, for whom os.access says yes: found in review)
    if path.exists() and (not os.access(path, os.W_OK) or not path.stat().st_mode & 0o222):
        raise ParameterError(f"{option} {str(path)!r} exists and is read-only; make it writable or give another name")
    return path


def check_output_path(path, option: str = "output") -> Path:
    if not isinstance(path, (str, os.PathLike)) or str(path) in ("", "."):
        raise ParameterError(f"{option} must be a file name (a str or a path) ending in {', '.join(FORMATS)}, "
                             f"got {path!r}")
    check_writable(os.fspath(path), option)  # a str: before Path() drops a trailing slash
    given = Path(path)  # as given: its extension names the format, and a link is written through
    if given.suffix.lower() not in FORMATS:  # when the file is (atomic_path)
        raise ParameterError(f"{option} {str(given)!r}: the extension must be one of {', '.join(FORMATS)}")
    return given


def write_png(path, image: np.ndarray) -> None:
    from PIL import Image

    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise ParameterError("write_png needs uint8 pixels")
    mode = {2: "L", 3: "RGB"}[img.ndim] if img.ndim == 2 else ("RGBA" if img.shape[2] == 4 else "RGB")
    if img.ndim == 3 and img.shape[2] == 4:
        img = img[..., :3]  # opaque renders: drop alpha
        mode = "RGB"
    with atomic_path(path) as tmp:
        Image.fromarray(img, mode=mode).save(tmp, format="PNG")


def write_exr(path, image: np.ndarray, channels: str | None = None) -> None:
    """An OpenEXR file (32-bit float, ZIP compression) through the ``OpenEXR`` package (the
    Academy Software Foundation's bindings). ``image`` is (H, W) — one channel, default ``"Y"`` —
    or (H, W, 3|4) — ``"RGB"``/``"RGBA"``; ``channels`` renames them (e.g. ``"Z"`` for depth)."""
    try:
        import OpenEXR
    except ImportError:  # pragma: no cover - a dependency of prepass
        raise ParameterError("writing .exr needs the OpenEXR package: pip install OpenEXR") from None
    img = np.ascontiguousarray(image, np.float32)
    if img.ndim == 2:
        name = channels or "Y"
        parts = {name: img}
    elif img.ndim == 3 and img.shape[2] in (3, 4):
        name = channels or ("RGB" if img.shape[2] == 3 else "RGBA")
        if len(name) != img.shape[2]:
            raise ParameterError(f"write_exr: {img.shape[2]} channels but names {name!r}")
        parts = {name: img} if name in ("RGB", "RGBA") else {c: np.ascontiguousarray(img[..., i])
                                                            for i, c in enumerate(name)}
    else:
        raise ParameterError(f"write_exr needs (H, W) or (H, W, 3|4) pixels, got shape {img.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    expected = dict(parts)  # the bindings turn the dict's arrays into their Channel objects
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, parts) as f:
            f.write(str(tmp))
        # the bindings do not report a failure of the last flush (found in review: a nearly full
        # disk left a truncated 4,096-byte file and no error), so the file is read back before
        # it replaces anything; ZIP is lossless, so the pixels must come back bit for bit
        try:
            with OpenEXR.File(str(tmp)) as f:
                back = _exr_channels({k: np.asarray(c.pixels) for k, c in f.channels().items()})
            want = _exr_channels(expected)
            intact = back.keys() == want.keys() and all(
                np.array_equal(back[k], v, equal_nan=True) for k, v in want.items()
            )
        except (OSError, RuntimeError, ValueError, KeyError):  # the bindings' ways to fail on a broken file
            intact = False
        if not intact:
            raise OSError(errno.EIO, "the written file does not read back: is the disk full?")


def _exr_channels(parts: dict) -> dict:
    """{single channel name: (H, W) pixels}: the bindings group R, G, B (and A) into one "RGB" /
    "RGBA" entry on reading whatever order they were written in (found in review: "BGR")."""
    out = {}
    for k, v in parts.items():
        if v.ndim == 3 and len(k) == v.shape[2]:
            out.update({c: v[..., i] for i, c in enumerate(k)})
        else:
            out[k] = v
    return out


def read_exr(path) -> np.ndarray:
    """The pixels of an EXR file as float32: (H, W) for one channel, else (H, W, C) with R, G, B, A
    first (those present) and the other channels after them by name (an RGBZ file: R, G, B, Z)."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        parts = _exr_channels({k: np.asarray(c.pixels, np.float32) for k, c in f.channels().items()})
    if len(parts) == 1:
        return next(iter(parts.values()))
    colour = ("R", "G", "B", "A")
    order = [c for c in colour if c in parts] + sorted(k for k in parts if k not in colour)
    return np.stack([parts[k] for k in order], axis=-1)


def write_npy(path, array: np.ndarray) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.asarray(array))


# -- numpy tone curve (mirrors lib/color.wgsl; used for debug-buffer PNGs) ------------------
def aces_fitted(x):
    x = np.maximum(np.asarray(x, np.float32), 0.0)
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


def linear_to_srgb(c):
    c = np.maximum(np.asarray(c, np.float32), 0.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def to_uint8(x) -> np.ndarray:
    return (np.clip(x, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def linear_depth(depth: np.ndarray, near: float) -> np.ndarray:
    """View distance along −Z (m) from reverse-Z depth; inf for the background (depth 0)."""
    with np.errstate(divide="ignore"):
        return np.where(depth > 0, near / np.maximum(depth, 1e-30), np.inf).astype(np.float32)


def depth_to_png(depth: np.ndarray, near: float) -> np.ndarray:
    """Log-scaled linear depth: white = nearest covered pixel, dark = farthest, black = background."""
    z = linear_depth(depth, near)
    covered = np.isfinite(z)
    out = np.zeros(depth.shape, np.float32)
    if covered.any():
        lz = np.log(z[covered])
        lo, hi = lz.min(), lz.max()
        out[covered] = 1.0 - 0.85 * (lz - lo) / max(hi - lo, 1e-6)
    return to_uint8(out)


def normals_to_png(normals: np.ndarray) -> np.ndarray:
    covered = np.any(normals != 0, axis=-1, keepdims=True)
    return to_uint8(np.where(covered, normals * 0.5 + 0.5, 0.0))


def hdr_to_png(exposed_rgb: np.ndarray) -> np.ndarray:
    return to_uint8(linear_to_srgb(aces_fitted(exposed_rgb)))
