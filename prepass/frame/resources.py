"""The frame's named render targets: one table, name → (format, meaning).

Every transient texture of a frame is named ``"pass.field"``. The G-buffer
layout of all renderers lives here so passes, debug outputs and docs agree.
"""

from __future__ import annotations

from dataclasses import dataclass

#: name → (format, meaning)
TARGETS: dict[str, tuple[str, str]] = {
    "geometry.depth": ("depth32float", "reverse-Z depth: near/(−z_view); 1 at the near plane, 0 = background"),
    "geometry.normals": (
        "rgba16float",
        "rg = octahedral view-space normal in [−1,1]²; b = Blinn-Phong power (fp16, exact for integers ≤ 2048); a = 1 where covered",
    ),
    "lights.buffer": (
        "rgba16float",
        "additive: rgb = Σ E·N·L, a = Σ lum(E)·N·L·(N·H)^n; pre-exposed (× exposure)",
    ),
    "material.hdr": ("rgba16float", "pre-exposed outgoing radiance (background where nothing is drawn)"),
    "output.color": ("rgba8unorm", "tone-mapped, sRGB-encoded final image"),
}


@dataclass(frozen=True)
class Target:
    """A texture a pass writes: its name, format and size relative to the viewport."""

    name: str
    format: str
    scale: float = 1.0
    samples: int = 1

    @classmethod
    def of(cls, name: str, scale: float = 1.0, samples: int = 1) -> "Target":
        return cls(name, TARGETS[name][0], scale, samples)

    def size(self, viewport) -> tuple[int, int]:
        return (max(1, int(round(viewport[0] * self.scale))), max(1, int(round(viewport[1] * self.scale))))
