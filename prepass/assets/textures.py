"""Texture helpers: CPU mip chains for RGBA8 images, and fitting images into the device limit.

Levels are box-filtered with Pillow down to 1×1 (each level half the previous,
rounded down, at least 1). Filtering happens on the stored 8-bit values, also
for sRGB textures (a small, documented darkening of high-contrast detail in
distant mips; a linear-space filter is a later refinement).
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger("prepass.textures")


def fit_texture(image: np.ndarray, max_size: int, name: str = "texture") -> np.ndarray:
    """``image`` downscaled (Lanczos, aspect kept) so neither side exceeds ``max_size`` — the device's
    max-texture-dimension-2d — with a warning; unchanged when it fits."""
    h, w = image.shape[:2]
    if max(h, w) <= max_size:
        return image
    from PIL import Image

    s = max_size / max(h, w)
    nw, nh = max(1, int(w * s)), max(1, int(h * s))
    log.warning("texture %r is %dx%d, larger than the device limit %d: downscaled to %dx%d",
                name, w, h, max_size, nw, nh)
    return np.ascontiguousarray(np.asarray(Image.fromarray(image, mode="RGBA").resize((nw, nh), Image.Resampling.LANCZOS)))


def mip_chain(image: np.ndarray) -> list[np.ndarray]:
    from PIL import Image

    levels = [np.ascontiguousarray(image)]
    h, w = image.shape[:2]
    img = Image.fromarray(image, mode="RGBA")
    while w > 1 or h > 1:
        w, h = max(1, w // 2), max(1, h // 2)
        img = img.resize((w, h), Image.Resampling.BOX)
        levels.append(np.ascontiguousarray(np.asarray(img)))
    return levels
