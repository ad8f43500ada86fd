"""Materials: the parameters of the shading model, stored per object in arrays.

The foundation shading model is Blinn-Phong in physical units (DESIGN §1):
radiance = ambient·albedo + Σ E·max(N·L,0)·(albedo/π + specular·(n+8)/(8π)·max(N·H,0)^n).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

#: specular powers are clamped to this range (stored exactly in fp16 for integers ≤ 2048)
MIN_POWER = 1.0
MAX_POWER = 2048.0


@dataclass
class Material:
    albedo: tuple = (0.8, 0.8, 0.8)  # linear diffuse reflectance, each in [0, 1]
    specular: tuple = (0.04, 0.04, 0.04)  # linear specular colour, each in [0, 1]
    power: float = 32.0  # Blinn-Phong exponent n, in [1, 2048]
    model: str = "blinn"

    def __post_init__(self):
        self.albedo = _colour(self.albedo, "albedo")
        self.specular = _colour(self.specular, "specular")
        p = float(self.power)
        if not (np.isfinite(p) and MIN_POWER <= p <= MAX_POWER):
            raise ParameterError(f"material power must be in [{MIN_POWER:g}, {MAX_POWER:g}], got {self.power!r}")
        self.power = p
        if self.model != "blinn":
            raise ParameterError(f"material model {self.model!r} is unknown; available: 'blinn'")


def _colour(value, name) -> tuple:
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all() or (a < 0).any() or (a > 1).any():
        raise ParameterError(f"material {name} must be three numbers in [0, 1], got {value!r}")
    return tuple(float(x) for x in a)
