"""Shadow debug views (``prepass render --output cascades|shadowatlas``, DESIGN §6).

``cascades``
    The final image tinted by the cascade each pixel's shadow lookup selects (red, green, blue,
    yellow for cascades 0–3; untinted: outside every cascade sphere, i.e. lit by definition).
    It is drawn by :class:`CascadeDebugPass` with the shader's own cascade selection
    (passes/shadow_debug.wgsl), appended to the renderer's frame for that one frame. Data:
    the selected cascade per pixel (−1 outside all / background).
``shadowatlas``
    The shadow-map cache after the frame: the atlas's depth (log scale from its farthest caster,
    dark grey, to its nearest, white; black = empty) with each tile outlined by its light's kind (spot orange, cube-map face green,
    paraboloid hemisphere blue). Data: the atlas as stored (near / distance, 0 = empty).
"""

from __future__ import annotations

import numpy as np

from ...errors import ParameterError
from ...frame.base import RenderPass
from ...frame.frame import Frame
from ...frame.resources import Target
from ..common import pipeline_layout, render_pipeline, texture_entry, uniform_entry
from .projections import NEAR_FRACTION
from .resources import KIND_CUBE, KIND_PARABOLOID, KIND_SPOT, TILES_OF_KIND, empty_bind_group_layout, \
    shadow_bind_group_layout

DEBUG_VIEWS = ("cascades", "shadowatlas")
#: outline colours of atlas tiles by kind
KIND_COLOURS = {KIND_SPOT: (255, 150, 40), KIND_CUBE: (60, 220, 90), KIND_PARABOLOID: (70, 140, 255)}


class CascadeDebugPass(RenderPass):
    """Writes ``shadows.cascades``: ``output.color`` tinted by the selected cascade (see the module)."""

    name = "cascade_debug"
    shader = "passes/shadow_debug.wgsl"
    writes = (Target.of("shadows.cascades"),)

    def __init__(self, depth: str = "geometry.depth"):
        super().__init__()
        self.depth = depth
        self.reads = {depth: "depth32float", "output.color": "rgba8unorm"}

    def execute(self, ctx, encoder) -> None:
        import wgpu

        gpu, data = ctx.gpu, ctx.data
        f = wgpu.ShaderStage.FRAGMENT
        from ..common import bind_group_layout

        bgl = bind_group_layout(gpu, "cascade-debug", [uniform_entry(0, f), texture_entry(1, f, "depth"),
                                                      texture_entry(2, f, "float")])
        empty = empty_bind_group_layout(gpu)
        layout = pipeline_layout(gpu, "cascade-debug", [bgl, empty, empty, shadow_bind_group_layout(gpu)])
        pipe = render_pipeline(gpu, "cascade-debug", self.shader, layout, targets=[("rgba8unorm", None)], cull="none",
                               vs="vs_main", fs="fs_cascades")
        bg = gpu.device.create_bind_group(layout=bgl, entries=[
            {"binding": 0, "resource": {"buffer": data.view_buffer, "offset": 0, "size": data.view_buffer.size}},
            {"binding": 1, "resource": ctx.view(self.depth)},
            {"binding": 2, "resource": ctx.view("output.color")},
        ])
        res = data.shadow_resources()
        rp = ctx.begin_render_pass(encoder, label=self.name, color_attachments=[{
            "view": ctx.view("shadows.cascades"), "load_op": "clear", "store_op": "store",
            "clear_value": (0.0, 0.0, 0.0, 0.0)}])
        rp.set_pipeline(pipe)
        rp.set_bind_group(0, bg)
        rp.set_bind_group(1, res.empty_bind_group())
        rp.set_bind_group(2, res.empty_bind_group())
        rp.set_bind_group(3, res.bind_group())
        rp.draw(3, 1, 0, 0)
        ctx.draw()
        rp.end()


def render_cascades(renderer, scene, size) -> dict:
    """One frame of ``renderer`` with the cascade view appended: {"image": (H, W, 4) uint8,
    "index": (H, W) int cascade per pixel (−1: none), "result": stats}."""
    from ...renderers.base import check_size

    if "depth" not in renderer.SOURCES:
        raise ParameterError(f"renderer {renderer.name!r} has no depth buffer for the cascade view")
    depth = renderer.SOURCES["depth"]
    size = check_size(size)
    # before prepare, so a refusal leaves the renderer as it was (the sample counts change only
    # with set_msaa, which validates the frame: lightprepass's depth stays single-sampled)
    if renderer.frame.targets[depth].samples > 1:
        raise ParameterError("the cascade view needs msaa=1")
    renderer.prepare(scene)
    frame = Frame([*renderer.frame.passes, CascadeDebugPass(depth)])
    ctx, raw = renderer._run(scene, size, ("shadows.cascades",), frame=frame)
    img = raw["shadows.cascades"]
    index = np.rint(img[..., 3].astype(np.float64)).astype(np.int64) - 1
    out = img.copy()
    out[..., 3] = 255
    return {"image": out, "index": index, "stats": dict(ctx.stats)}


def atlas_image(renderer, max_size: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """(RGBA picture ≤ ``max_size``², raw atlas (S, S) float32) of the renderer's shadow atlas as the
    last frame left it (see the module docstring)."""
    res = renderer.data.shadow_resources()
    atlas = res.read_atlas()
    s = atlas.shape[0]
    step = max(1, -(-s // max_size))
    small = atlas[: s // step * step, : s // step * step].reshape(s // step, step, s // step, step).max(axis=(1, 3))
    # log scale over the depths the atlas holds (near / distance: at most 1 at the near plane, at
    # least NEAR_FRACTION at the light's range), stretched from the farthest to the nearest caster —
    # a fixed floor of 2e-3, from before the near plane was 1e-4 of the range, showed every tile black
    held = small[small > 0]
    lo = np.log(max(float(held.min()), NEAR_FRACTION)) if held.size else np.log(NEAR_FRACTION)
    hi = np.log(float(held.max())) if held.size else 0.0
    v = np.where(small > 0, (np.log(np.maximum(small, 1e-30)) - lo) / max(hi - lo, 1e-6), 0.0)
    grey = (np.clip(v, 0.0, 1.0) * 235 + np.where(small > 0, 20, 0)).astype(np.uint8)
    img = np.stack([grey, grey, grey, np.full_like(grey, 255)], axis=-1)
    cache = res.atlas_cache
    if cache is not None and cache.size == s:
        for st in cache.lights.values():
            for i in np.flatnonzero(st.level >= 0):
                colour = KIND_COLOURS.get(int(st.code[i]), (255, 255, 255))
                for k in range(TILES_OF_KIND[int(st.code[i])]):
                    x0, y0 = int(st.tx[i, k]) // step, int(st.ty[i, k]) // step
                    w = max(int(st.size[i]) // step, 1)
                    for sl in ((slice(y0, y0 + w), x0), (slice(y0, y0 + w), x0 + w - 1),
                               (y0, slice(x0, x0 + w)), (y0 + w - 1, slice(x0, x0 + w))):
                        img[sl[0], sl[1], :3] = colour
    return img, atlas


def render_debug_view(renderer, scene, size, view: str) -> dict:
    """{"image": RGBA uint8 picture, "data": float32 array, "stats", "exposure": the frame's
    pre-exposure} of debug view ``view`` (DEBUG_VIEWS): the frame and the read of its maps as one,
    under the device's lock (renderers/base.py "Threads")."""
    with renderer.gpu.lock:
        return _debug_view(renderer, scene, size, view)


def _debug_view(renderer, scene, size, view: str) -> dict:
    lights = scene.lights
    if view == "cascades" and not lights.shadowed("directional"):
        raise ParameterError("the cascades view shows the cascades of a directional light with shadows; the scene "
                             "has none (scene.lights.set_shadows(\"directional\", 0), or shadows = true on a "
                             "scene file's directional [[light]], as in examples/shadows.toml)")
    if view == "shadowatlas" and not lights.shadowed("point", "spot"):
        raise ParameterError("the shadowatlas view shows the shadow maps of point and spot lights with shadows; the "
                             "scene has none (scene.lights.set_shadows(\"point\" or \"spot\", index), or shadows "
                             "= true on a scene file's point or spot [[light]], as in examples/shadows.toml)")
    from .csm import effective_options

    pass_name = {"cascades": "csm", "shadowatlas": "shadow_atlas"}.get(view)
    if pass_name is not None and not effective_options(renderer.frame.pass_named(pass_name),
                                                       lights.shadow_options).enabled:
        raise ParameterError(f"the {view} view shows the {pass_name} pass's maps, which are switched off for this "
                             f"scene (its [render] shadows = false, scene.lights.shadow_options, or "
                             f"renderer.update(\"{pass_name}\", enabled=False))")
    if view == "cascades":
        out = render_cascades(renderer, scene, size)
        return {"image": out["image"], "data": out["index"].astype(np.float32), "stats": out["stats"],
                "exposure": renderer.data.exposure}
    if view == "shadowatlas":
        result = renderer.render(scene, size, ("color",))
        img, atlas = atlas_image(renderer)
        return {"image": img, "data": atlas, "stats": result.stats, "exposure": result.exposure}
    raise ParameterError(f"unknown shadow debug view {view!r}; choose {', '.join(DEBUG_VIEWS)}")
