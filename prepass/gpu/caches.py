"""Named GPU object caches with hit/miss counts.

Creating shader modules and pipelines is slow (milliseconds to hundreds of
milliseconds on lavapipe), so every one is created once per key and reused.
Keys are plain hashable tuples that include every variant input (defines,
formats, sample count).
"""

from __future__ import annotations

from typing import Callable


class NamedCache:
    def __init__(self, name: str):
        self.name = name
        self._items: dict = {}
        self.hits = 0
        self.misses = 0

    def get(self, key, create: Callable[[], object]):
        try:
            value = self._items[key]
        except KeyError:
            self.misses += 1
            value = self._items[key] = create()
            return value
        self.hits += 1
        return value

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key) -> bool:
        return key in self._items

    def stats(self) -> dict:
        return {"entries": len(self._items), "hits": self.hits, "misses": self.misses}

    def clear(self) -> None:
        self._items.clear()


class GPUCaches:
    """Shader modules, bind-group layouts, pipeline layouts, pipelines and samplers."""

    NAMES = ("shader_modules", "bind_group_layouts", "pipeline_layouts", "pipelines", "samplers")

    def __init__(self, device):
        self.device = device
        for n in self.NAMES:
            setattr(self, n, NamedCache(n))

    def stats(self) -> dict:
        return {n: getattr(self, n).stats() for n in self.NAMES}

    def sampler(self, **desc):
        key = tuple(sorted(desc.items()))
        return self.samplers.get(key, lambda: self.device.create_sampler(**desc))
