"""Texture helpers: decoding image files to RGBA8, CPU mip chains, and fitting images into the
device limit.

Levels are box-filtered down to 1×1 (each level half the previous, rounded down,
at least 1): 2×2 means, or at an odd side exact area averages over the fractional
boxes (every level keeps the mean), in float with straight alpha, from the level before (no 8-bit rounding piles up; Pillow's RGBA
resize premultiplies, which lost the colour of texels of low alpha). An sRGB
texture (base colour, emissive, a particle sprite) is filtered in linear light —
decoded, averaged, encoded again — as the GPU filters its level 0,
so a texture does not darken as it shrinks (averaging the stored bytes made a
black-and-white checker's level 1 sRGB 128: 0.216 where 0.5 is right); alpha and
the linear textures (normals, metallic-roughness, occlusion) average as stored.
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger("prepass.textures")

#: the formats image files are decoded from (glTF's PNG and JPEG, EXT_texture_webp's WebP)
IMAGE_FORMATS = ("PNG", "JPEG", "WEBP")
#: pixels an image may have before it is refused undecoded (GltfLimits.image_pixels' default)
IMAGE_PIXELS = 1 << 26


class ImageDecodeError(ValueError):
    """Why an image file's bytes give no RGBA8 image (the message says it, for the caller to place)."""


def decode_image(raw: bytes, pixel_limit: int = IMAGE_PIXELS) -> np.ndarray:
    """(H, W, 4) uint8 RGBA from a PNG, JPEG or WebP file's bytes: 16-bit and float grey scaled
    (not clipped) to 8 bits, every other mode converted by Pillow; more than ``pixel_limit``
    pixels refused before decoding. ImageDecodeError says why an image cannot be decoded."""
    import io
    import re
    import warnings

    from PIL import Image, UnidentifiedImageError

    if not raw:
        raise ImageDecodeError("the image is empty (0 bytes)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            img = Image.open(io.BytesIO(raw), formats=IMAGE_FORMATS)
            w, h = img.size
            if w * h > pixel_limit or w < 1 or h < 1:
                side = int(pixel_limit ** 0.5)
                raise ImageDecodeError(f"image of {w}x{h} = {w * h} pixels exceeds the limit of {pixel_limit} pixels "
                                       f"(e.g. {side}x{side}): downscale it")
            img.load()
            if img.mode in ("I", "I;16", "I;16B", "I;16L", "F"):  # 16-bit / float grey: scale, not clip
                grey = np.asarray(img, dtype=np.float64)
                top = 1.0 if img.mode == "F" else 65535.0
                grey = np.clip(np.rint(grey / top * 255.0), 0, 255).astype(np.uint8)
                img = Image.fromarray(grey)
            pixels = np.array(img.convert("RGBA"), dtype=np.uint8)
    except ImageDecodeError:
        raise
    except Exception as exc:  # noqa: BLE001 - Pillow raises many types for broken data
        if isinstance(exc, UnidentifiedImageError):
            raise ImageDecodeError("cannot decode the image: it is not a PNG, JPEG or WebP image, or it is cut short "
                                   "inside its header") from None
        why = re.sub(r"<_io\.BytesIO object at 0x[0-9a-fA-F]+>", "the image data", str(exc))
        raise ImageDecodeError(f"cannot decode the image ({type(exc).__name__}: {why})") from None
    if pixels.ndim != 3 or pixels.shape[2] != 4:
        raise ImageDecodeError("the decoded image is not RGBA")
    return np.ascontiguousarray(pixels)


def fit_texture(image: np.ndarray, max_size: int, name: str = "texture", srgb: bool = False) -> np.ndarray:
    """``image`` downscaled by :func:`shrink_texture` so neither side exceeds ``max_size`` — the
    device's max-texture-dimension-2d — with a warning; unchanged when it fits."""
    h, w = image.shape[:2]
    if max(h, w) <= max_size:
        return image
    out = shrink_texture(image, max_size, srgb)
    log.warning("texture %r is %dx%d, larger than the device limit %d: downscaled to %dx%d",
                name, w, h, max_size, out.shape[1], out.shape[0])
    return out


def shrink_texture(image: np.ndarray, max_size: int, srgb: bool = False) -> np.ndarray:
    """An (H, W, 4) uint8 ``image`` downscaled (Lanczos, aspect kept, each side rounded) so
    neither side exceeds ``max_size``; unchanged when it fits. Filtered as the mip chain is:
    channel by channel in float with straight alpha (Pillow's RGBA resize premultiplies: a texel
    of alpha 0 lost its colour), the rgb of an sRGB texture in linear light (``srgb``: a
    black-and-white texture went 57 % too dark) — found in review. The glTF loader's
    ``max_texture_size`` and the renderer's device limit both shrink with it."""
    h, w = image.shape[:2]
    if max(h, w) <= max_size:
        return image
    from PIL import Image

    from .images import linear_to_srgb, to_uint8

    s = max_size / max(h, w)
    nw, nh = (min(max_size, max(1, int(round(n * s)))) for n in (w, h))
    out = np.empty((nh, nw, 4), np.uint8)
    for c in range(4):  # one float channel at a time: an oversized image is large
        chan = _SRGB_TO_LINEAR[image[..., c]] if srgb and c < 3 else image[..., c].astype(np.float32) * (1 / 255)
        small = np.asarray(Image.fromarray(np.ascontiguousarray(chan), mode="F").resize((nw, nh), Image.Resampling.LANCZOS))
        out[..., c] = to_uint8(linear_to_srgb(small) if srgb and c < 3 else small)  # (Lanczos overshoots: clipped)
    return out


#: sRGB byte → linear value
_SRGB_TO_LINEAR = np.where(np.arange(256) / 255.0 <= 0.04045, np.arange(256) / 255.0 / 12.92,
                           ((np.arange(256) / 255.0 + 0.055) / 1.055) ** 2.4).astype(np.float32)


def _area_resample(f: np.ndarray, m: int, axis: int) -> np.ndarray:
    """``f`` resampled to ``m`` texels along ``axis`` by area averaging: output j is the mean of
    the input over [j·s, (j + 1)·s), s = n/m, each input texel weighted by the part of it inside."""
    n = f.shape[axis]
    if n == m:
        return f
    s = n / m
    lo = np.arange(m) * s
    hi = lo + s
    k = int(np.ceil(s)) + 1  # the most input texels one box touches
    idx = np.floor(lo).astype(np.int64)[:, None] + np.arange(k)
    w = (np.clip(np.minimum(idx + 1, hi[:, None]) - np.maximum(idx, lo[:, None]), 0.0, None) / s).astype(np.float32)
    idx = np.minimum(idx, n - 1)  # (a texel past the end has weight 0)
    shape = [1] * f.ndim
    shape[axis] = m
    out = np.zeros(f.shape[:axis] + (m,) + f.shape[axis + 1:], np.float32)
    tmp = np.empty_like(out)
    for c in range(k):  # (in place: a 4095² level's temporaries are 130 MB each)
        np.take(f, idx[:, c], axis=axis, out=tmp)
        tmp *= w[:, c].reshape(shape)
        out += tmp
    return out


def mip_chain(image: np.ndarray, srgb: bool = False) -> list[np.ndarray]:
    """The (H, W, 4) uint8 ``image`` and its box-filtered levels down to 1×1; ``srgb``: its rgb
    is sRGB-encoded and filtered in linear light."""
    from .images import linear_to_srgb, to_uint8

    levels = [np.ascontiguousarray(image)]
    h, w = image.shape[:2]
    # in float, straight alpha (Pillow's RGBA resize premultiplies: a texel of alpha 0 lost its colour)
    if srgb:
        f = _SRGB_TO_LINEAR[np.ascontiguousarray(image)]  # (indexing the whole array: 8× faster than rgb alone)
        f[..., 3] = image[..., 3] * np.float32(1.0 / 255.0)
    else:
        f = image.astype(np.float32) * np.float32(1.0 / 255.0)
    while w > 1 or h > 1:
        nw, nh = max(1, w // 2), max(1, h // 2)
        if w % 2 == 0 and h % 2 == 0:  # the common case: 2×2 means
            f = (f[0::2, 0::2] + f[1::2, 0::2] + f[0::2, 1::2] + f[1::2, 1::2]) * np.float32(0.25)
        else:  # an odd side: exact area averages over fractional boxes (Pillow's BOX resize gives
            # the texels a box touches their whole weight: a 5×5 texture's levels lost 2–6 % of its mean)
            f = _area_resample(_area_resample(f, nh, 0), nw, 1)
        w, h = nw, nh
        enc = f
        if srgb:
            enc = f.copy()
            enc[..., :3] = linear_to_srgb(f[..., :3])
        levels.append(to_uint8(enc))
    return levels
