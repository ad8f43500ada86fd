"""Shadows (DESIGN §5): cascaded shadow maps for directional lights, a shadow-map cache (atlas) for
point and spot lights, cube and dual-paraboloid maps for point lights. See docs/shadows.md.

Two frame passes, before the geometry pass of every renderer:

    csm           CascadedShadowPass  — options: CascadeOptions (cascades, resolution, λ, …)
    shadow_atlas  ShadowAtlasPass     — options: AtlasOptions (atlas size, tile sizes, budget, …)

Both draw into persistent textures (:class:`~.resources.ShadowResources`) and leave per-light
records that the light passes, deferred shading and forward read through
passes/shadow_lookup.wgsl. ``frame.update("csm", cascades=2)`` sets options for a renderer;
``scene.lights.shadow_options = {"csm": {...}, "shadow_atlas": {...}}`` overrides them for one
scene (scene files: ``[render]`` keys). A scene without shadowed lights costs nothing: the passes
record no GPU work and the light passes draw exactly as without shadows.
"""

from .atlas import AtlasOptions, ShadowAtlasPass, TileAllocator
from .csm import CascadedShadowPass, CascadeOptions, cascade_splits, fit_cascades, select_cascade_np, slice_sphere
from .resources import ShadowResources


def shadow_passes() -> list:
    """The shadow passes every renderer's frame starts with."""
    return [CascadedShadowPass(), ShadowAtlasPass()]


__all__ = ["AtlasOptions", "CascadeOptions", "CascadedShadowPass", "ShadowAtlasPass", "ShadowResources",
           "TileAllocator", "cascade_splits", "fit_cascades", "select_cascade_np", "shadow_passes", "slice_sphere"]
