"""Golden-image comparison (DESIGN §8): lavapipe only; max abs diff ≤ 2/255 per channel with at
most 0.1 % of pixels over it. A failure writes the render and a ×16 magnified diff to
tests/_failures/; ``PREPASS_UPDATE_GOLDENS=1`` rewrites the goldens instead."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

GOLDEN_DIR = Path(__file__).parent / "golden"
FAIL_DIR = Path(__file__).resolve().parents[1] / "_failures"


def is_lavapipe(gpu) -> bool:
    i = gpu.adapter.info
    return i.get("adapter_type") == "CPU" and "llvmpipe" in str(i.get("device", "")).lower()


def compare_golden(gpu, name: str, image: np.ndarray, max_diff: int = 2, max_fraction: float = 0.001) -> None:
    image = np.asarray(image)[..., :3]
    path = GOLDEN_DIR / f"{name}.png"
    if os.environ.get("PREPASS_UPDATE_GOLDENS"):
        GOLDEN_DIR.mkdir(exist_ok=True)
        Image.fromarray(image).save(path)
        return
    if not is_lavapipe(gpu):
        pytest.skip(f"goldens compare only on lavapipe (adapter: {gpu.describe()})")
    if not path.exists():
        pytest.fail(f"golden {path} is missing; run with PREPASS_UPDATE_GOLDENS=1 to create it")
    golden = np.asarray(Image.open(path).convert("RGB"))
    assert golden.shape == image.shape, f"golden {golden.shape} vs render {image.shape}"
    diff = np.abs(golden.astype(np.int16) - image.astype(np.int16))
    over = (diff > max_diff).any(-1).mean()
    if over > max_fraction:
        FAIL_DIR.mkdir(exist_ok=True)
        Image.fromarray(image).save(FAIL_DIR / f"{name}.render.png")
        Image.fromarray(np.clip(diff * 16, 0, 255).astype(np.uint8)).save(FAIL_DIR / f"{name}.diff.png")
        pytest.fail(f"{name}: {over:.3%} of pixels differ by more than {max_diff}/255 (max {diff.max()}); "
                    f"see {FAIL_DIR}")
