"""PostFX: the passes after a renderer's HDR target, up to ``output.color``.

``output_chain(source)`` returns the list of passes every renderer appends
after its HDR target ``source`` (today: the simple OutputPass).
"""

from __future__ import annotations

from ..output import OutputPass


def output_chain(source: str) -> list:
    return [OutputPass(source)]


__all__ = ["output_chain"]
