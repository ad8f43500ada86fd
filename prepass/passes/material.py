"""MaterialPass: Light Pre-Pass stage 3 — opaque geometry again, each material resolving the light buffer.

1× (default): depth compare ``equal`` against ``geometry.depth`` (read-only, no
write); the vertex transform is the same function as the geometry pass
(lib/instance.wgsl, ``@invariant`` position), so exactly the visible surface
shades once.

MSAA (``msaa=4``): the light buffer stays single-sampled; the material pass
runs multisampled with its own multisampled depth pre-pass (depth-only, then
shading with ``equal``) and resolves into ``material.hdr``. A fragment reads the
light buffer at its pixel where the pixel's centre shows its own object
(geometry.normals' slot tag), so interior pixels equal the 1× render; elsewhere
(silhouettes, edges between objects) it takes the light of the nearest pixel of
its own object (the 4 neighbours, then the diagonals; its own pixel's if none).

Screen-space resolve (``resolve``, default "auto" = at 1× whenever the frame has untextured
instances and at most 65,534 of them): the untextured variant of the resolve needs nothing
interpolated — only the instance's constants and the light buffer at the pixel — so instead of
drawing that geometry again, one full-screen triangle (depth 0, test ``less``: exactly the
covered pixels) runs ``fs_resolve``, which reads the slot of the instance that won the pixel
from ``geometry.normals``' alpha (slot + 1, written by ``fs_geometry``) and evaluates the same
function. Slots of textured instances (the render queue sorts them after every untextured one)
are discarded there and drawn as geometry with depth ``equal`` afterwards. Same values as the
geometry path (tests/gpu/test_lightprepass.py), at the cost of one full-screen pass instead of
the untextured triangles again — on a CPU rasteriser most of a geometry pass is triangle setup.

Writes pre-exposed radiance into ``material.hdr``, cleared to the background.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import is_integer, switch
from ..errors import ParameterError
from ..frame.base import RenderPass
from ..frame.resources import Target
from .ssgi import ScreenSpaceLinks
from .ssao import ao_reads, ao_view
from .common import (
    MATERIAL_SHADER, MESH_VERTEX_LAYOUT, depth_prepass, draw_meshes, material_pipelines, mesh_bind_group_layout,
    pipeline_layout, render_pipeline, texture_entry, texture_set_layout, uniform_entry,
)

MSAA_CHOICES = (1, 4)


def check_msaa(value, what: str = "msaa") -> int:
    """A sample count (1 or 4, an integer, not a bool) as an int; a ParameterError naming ``what``."""
    if not is_integer(value) or value not in MSAA_CHOICES:
        raise ParameterError(f"{what} must be 1 or 4 (an integer), got {value!r}")
    return int(value)
DEPTH_EQUAL = {"format": "depth32float", "depth_write_enabled": False, "depth_compare": "equal"}
FULLSCREEN_TEST = {"format": "depth32float", "depth_write_enabled": False, "depth_compare": "less"}
MAX_RESOLVE_SLOTS = 65534  # slot + 1 must fit the 16-bit alpha of geometry.normals


@dataclass
class MSAAOptions:
    msaa: int = 1  # samples per pixel: 1 or 4

    def validate(self):
        check_msaa(self.msaa)


@dataclass
class MaterialOptions(MSAAOptions):
    # untextured instances resolved in screen space (True/"auto": when possible; False: always
    # draw the geometry again, the classic Light Pre-Pass material pass)
    resolve: bool | str = "auto"

    def validate(self):
        super().validate()
        self.resolve = switch(self.resolve, "material resolve")


def untextured_slots(data) -> int:
    """How many instance slots, from slot 0, belong to untextured runs: the render queue sorts by
    texture set, so they come first (0 if a frame ever breaks that, or has more slots than the
    resolve can name)."""
    texsets = data.draw_rows[:, 0]
    textured = np.flatnonzero(texsets != 0)
    k = int(textured[0]) if len(textured) else len(texsets)
    if k == 0 or data.draw_rows[0, 2] != 0 or (texsets[k:] == 0).any():
        return 0
    if data.instance_count > MAX_RESOLVE_SLOTS:
        return 0
    return int(data.draw_rows[k - 1, 2] + data.draw_rows[k - 1, 3])


class MaterialPass(ScreenSpaceLinks, RenderPass):
    name = "material"
    shader = MATERIAL_SHADER
    Options = MaterialOptions
    keep_samples = False  # True: material.hdr_msaa is stored, not only resolved (the transparent pass reads it)

    @property
    def reads(self):
        return {"geometry.depth": "depth32float", "geometry.normals": "rgba16uint", "lights.buffer": "rgba16float",
                **ao_reads(self.ssao)}

    def resolve_slots(self, data) -> int:
        """Untextured slots this frame resolves in screen space (0: none, all drawn as geometry)."""
        if self.options.resolve is False or self.options.msaa != 1:
            return 0
        return untextured_slots(data)

    @property
    def writes(self):
        s = self.options.msaa
        if s == 1:
            return (Target.of("material.hdr"), *self.albedo_targets("material.albedo", s))
        return (Target.of("material.hdr"), Target.of("material.hdr_msaa", samples=s),
                Target.of("material.depth_msaa", samples=s), *self.albedo_targets("material.albedo", s))

    def execute(self, ctx, encoder) -> None:
        s = self.options.msaa
        # the occlusion test looked at pixel centres only, and an object hidden at every centre can
        # still win some of a pixel's samples: the multisampled pass draws everything
        with ctx.data.direct_draws(s != 1):
            self._execute(ctx, encoder, s)

    def _execute(self, ctx, encoder, s: int) -> None:
        import wgpu

        gpu, data = ctx.gpu, ctx.data
        f = wgpu.ShaderStage.FRAGMENT
        # multisampled: the G-buffer's instance slots too, for fragments whose pixel centre shows
        # another surface (lpp_light_ms: the light of a neighbouring pixel of their own object)
        ms = s > 1
        entries = [texture_entry(2, f, "unfilterable-float"), texture_entry(10, f, "unfilterable-float")]
        if ms:
            entries.append(texture_entry(3, f, "uint"))
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances-light-ms" if ms else "mesh-view-instances-light", entries)
        albedo = self.albedo()
        targets = [("rgba16float", None)] * (2 if albedo else 1)
        pipes = material_pipelines(
            gpu, "material-albedo" if albedo else "material",
            pipeline_layout(gpu, "material-ms" if ms else "material", [bgl, texture_set_layout(gpu)]),
            vertex_buffers=[MESH_VERTEX_LAYOUT], targets=targets, depth=DEPTH_EQUAL,
            samples=s, fs=("fs_lpp_albedo" if albedo else "fs_lpp") + ("_ms" if ms else ""),
        )
        if s == 1:
            depth_view = ctx.view("geometry.depth")
            colour = {"view": ctx.view("material.hdr")}
        else:
            depth_view = ctx.view("material.depth_msaa")
            depth_prepass(gpu, ctx, encoder, depth_view, s, "material depth pre-pass")
            colour = {"view": ctx.view("material.hdr_msaa"), "resolve_target": ctx.view("material.hdr")}
        bg = data.background_exposed
        colour.update(load_op="clear", store_op="store" if s == 1 or self.keep_samples else "discard",
                      clear_value=(float(bg[0]), float(bg[1]), float(bg[2]), 1.0))
        attachments = [colour]
        if albedo:
            attachments.append(self.albedo_attachment(ctx, "material.albedo", s))
        rp = ctx.begin_render_pass(encoder, label=self.name, color_attachments=attachments,
                                   depth_stencil_attachment={"view": depth_view, "depth_read_only": True})
        resolved = self.resolve_slots(data) if data.instance_count else 0
        ctx.stats["material_resolved"] = resolved
        if resolved:
            self._resolve(ctx, rp, resolved, albedo)
        if data.instance_count > resolved:
            first = int(np.searchsorted(data.draw_rows[:, 2], resolved))  # the runs past the resolved slots
            extra = {2: ctx.view("lights.buffer"), 10: ao_view(ctx, self.ssao)}
            if ms:
                extra[3] = ctx.view("geometry.normals")
            rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl, extra=extra))
            draw_meshes(rp, data, ctx, pipelines=pipes, rows=(first, len(data.draw_rows)))
        rp.end()

    def _resolve(self, ctx, rp, slots: int, albedo: bool = False) -> None:
        """One full-screen fs_resolve draw for instance slots [0, slots)."""
        import wgpu

        gpu, data = ctx.gpu, ctx.data
        f = wgpu.ShaderStage.FRAGMENT
        bgl = mesh_bind_group_layout(gpu, "mesh-view-instances-resolve", [
            texture_entry(2, f, "unfilterable-float"), texture_entry(3, f, "uint"), uniform_entry(4, f),
            texture_entry(10, f, "unfilterable-float")])
        pipe = render_pipeline(gpu, "material-resolve", MATERIAL_SHADER, pipeline_layout(gpu, "material-resolve", [bgl]),
                               targets=[("rgba16float", None)] * (2 if albedo else 1), cull="none",
                               depth=FULLSCREEN_TEST, vs="vs_fullscreen",
                               fs="fs_resolve_albedo" if albedo else "fs_resolve",
                               defines={"TEXTURED": False, "MASKED": False})
        u = self.uniform(ctx, "resolve", np.array([slots, 0, 0, 0], np.uint32))
        rp.set_pipeline(pipe)
        rp.set_bind_group(0, data.mesh_bind_group(gpu, bgl, extra={
            2: ctx.view("lights.buffer"), 3: ctx.view("geometry.normals"), 4: u, 10: ao_view(ctx, self.ssao)}))
        rp.draw(3, 1, 0, 0)
        ctx.draw()
