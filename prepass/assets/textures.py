"""Texture helpers: CPU mip chains for RGBA8 images.

Levels are box-filtered with Pillow down to 1×1 (each level half the previous,
rounded down, at least 1). Filtering happens on the stored 8-bit values, also
for sRGB textures (a small, documented darkening of high-contrast detail in
distant mips; a linear-space filter is a later refinement).
"""

from __future__ import annotations

import numpy as np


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
