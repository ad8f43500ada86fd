"""TextureCache: a renderer's GPU copies of prepass Textures and the bind groups that bind them.

A Texture is uploaded once per version (a field assigned uploads it again), with a CPU-built mip
chain, as sRGB or linear as its slot reads it; texture sets (a material's textures, samplers, UV sets,
normal-map kind, opacity and alpha cutoff) get one bind group each, and particle sprites one per
texture version. Entries live as long as their Texture: a finalizer drops its copies, and every
group that binds them, when the Texture is freed (before its id can name another one), so a renderer
that draws scene after scene holds the textures of the scenes still alive, not of every one it drew.
Texture-set groups are also bounded, least recently used first (``TEXSET_GROUPS_KEPT``): a set keyed
by its opacity and cutoff alone (no Texture, so no finalizer drops it) would otherwise stay for good —
a fade, or a new scene per frame with random opacities, grew it by a buffer and a bind group a frame
(found in review).
"""

from __future__ import annotations

import collections
import weakref

import numpy as np

from ..gpu.buffers import bind_entries
from ..scene.materials import TEXTURE_SLOTS

#: texture-set bind groups kept beyond those of the current scene's sets (least recently used go)
TEXSET_GROUPS_KEPT = 256


def _forget_texture(cache_ref, tid: int) -> None:
    """A Texture was freed: its TextureCache (if still alive) drops what it made of it."""
    cache = cache_ref()
    if cache is not None:
        cache.forget_texture(tid)


class TextureCache:
    def __init__(self, gpu):
        self.gpu = gpu
        self._textures = {}  # (id(Texture), srgb, version) → (GPUTexture, view)
        self._texture_ids: set[int] = set()  # the Textures _textures holds copies of (_drop_texture)
        self._sprite_groups = {}  # (layout, texture id, version, sampler) → (bind group, view, sampler)
        self._texture_finalizers = {}  # id(Texture) → weakref.finalize
        self._texset_groups = collections.OrderedDict()  # texture_key → (bind group, uniform buffer)
        self._texset_frame = {}  # this frame's texture set → bind group (each pass of the frame asks)
        self._white = None

    def new_frame(self) -> None:
        """A frame's texture sets are numbered afresh: forget which group each number had."""
        self._texset_frame = {}

    def gpu_texture(self, tex, srgb: bool):
        """GPU copy of a prepass Texture (uploaded once per version — a field assigned uploads it
        again — with a CPU-built mip chain)."""
        import wgpu

        key = (id(tex), srgb, tex.version)
        if key not in self._textures:
            self._drop_texture(id(tex), keep_version=tex.version)  # an earlier version's copies and groups
            from ..assets.textures import fit_texture, mip_chain

            image = fit_texture(tex.image, int(self.gpu.device.limits["max-texture-dimension-2d"]), tex.name, srgb)
            levels = mip_chain(image, srgb) if tex.mipmaps else [image]
            h, w = image.shape[:2]
            fmt = "rgba8unorm-srgb" if srgb else "rgba8unorm"
            gt = self.gpu.device.create_texture(
                label=tex.name, size=(w, h, 1), format=fmt, mip_level_count=len(levels),
                usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
            for lvl, img in enumerate(levels):
                lh, lw = img.shape[:2]
                self.gpu.device.queue.write_texture(
                    {"texture": gt, "mip_level": lvl, "origin": (0, 0, 0)}, np.ascontiguousarray(img),
                    {"offset": 0, "bytes_per_row": lw * 4, "rows_per_image": lh}, (lw, lh, 1))
            self._textures[key] = (gt, gt.create_view())
            self._texture_ids.add(key[0])
            if id(tex) not in self._texture_finalizers:
                self._texture_finalizers[id(tex)] = weakref.finalize(tex, _forget_texture, weakref.ref(self), id(tex))
        return self._textures[key][1]

    def forget_texture(self, tid: int) -> None:
        """Drop the GPU copies of the Texture with id ``tid`` and the texture sets that use it."""
        self._drop_texture(tid)
        self._texture_finalizers.pop(tid, None)

    def _drop_texture(self, tid: int, keep_version: int | None = None) -> None:
        """Drop the GPU copies of Texture ``tid`` and the texture-set and sprite bind groups that bind
        them — all, or those of versions other than ``keep_version`` (an assigned texture's older
        copies, which the groups would otherwise keep alive)."""
        if tid not in self._texture_ids:
            # no copies, so no group binds it: nothing to scan (a first upload; the scans below had
            # made a first frame of n textured materials O(n²): 3.7 s at 2,000, found in review)
            return

        def stale(version) -> bool:
            return keep_version is None or version != keep_version
        for key in [k for k in self._textures if k[0] == tid and stale(k[2])]:
            del self._textures[key]
        for key in [k for k in self._sprite_groups if k[1] == tid and stale(k[2])]:
            del self._sprite_groups[key]
        groups = [k for k in self._texset_groups if k is not None and any(
            e is not None and e[0] == tid and stale(e[2]) for e in k[:len(TEXTURE_SLOTS)])]
        for key in groups:
            del self._texset_groups[key]
        if groups:
            self._texset_frame = {}  # (this frame's set → bind group cache may hold one of them)
        if keep_version is None:
            self._texture_ids.discard(tid)

    def _white_view(self, srgb: bool):
        from ..scene.materials import Texture

        if self._white is None:
            self._white = Texture(np.full((1, 1, 4), 255, np.uint8), mipmaps=False, name="white")
        return self.gpu_texture(self._white, srgb)

    def sprite_view(self, tex):
        """The GPU view of a particle system's sprite texture (sRGB), white where it has none."""
        return self.gpu_texture(tex, True) if tex is not None else self._white_view(True)

    def sprite_bind_group(self, layout, tex, sampler):
        """The particle pass's group 1 for sprite ``tex`` (None: white) — one per texture version:
        an older version's goes when the texture is uploaded again, with its copy (_drop_texture; a
        generic cache of them kept up to 128 old copies alive, 1.4 MiB a 512² sprite each: found in
        review)."""
        key = (id(layout), id(tex) if tex is not None else None, tex.version if tex is not None else 0, id(sampler))
        entry = self._sprite_groups.get(key)
        if entry is None:
            view = self.sprite_view(tex)  # (uploads a new version, dropping the older groups)
            entry = self._sprite_groups[key] = (
                self.gpu.device.create_bind_group(layout=layout, entries=bind_entries([view, sampler])), view, sampler)
        return entry[0]

    def texture_set_bind_group(self, texture_sets: list, texset: int):
        """Bind group (group 1) of ``texture_sets[texset]`` (a Material, or None beyond the list: the
        set of untextured objects with vertex colours): 0 is the untextured set (white textures)."""
        bg = self._texset_frame.get(texset)  # (asked per draw run: the imports below come after)
        if bg is not None:
            return bg
        material = texture_sets[texset] if texset < len(texture_sets) else None
        key = material.texture_key() if material is not None else None
        if key in self._texset_groups:
            self._texset_groups.move_to_end(key)
            self._texset_frame[texset] = bg = self._texset_groups[key][0]
            return bg
        import wgpu

        from ..passes.common import texture_set_layout
        from ..scene.materials import NORMAL_MAP_KINDS

        srgb = {"base_color_texture": True, "emissive_texture": True}
        views, samplers, uv_sets = [], [], []
        for slot in TEXTURE_SLOTS:
            ref = getattr(material, slot) if material is not None else None
            if ref is None:
                views.append(self._white_view(srgb.get(slot, False)))
                samplers.append(self.gpu.caches.sampler(mag_filter="linear", min_filter="linear"))
                uv_sets.append(0)
                continue
            t = ref.texture
            views.append(self.gpu_texture(t, srgb.get(slot, False)))
            samplers.append(self.gpu.caches.sampler(
                address_mode_u=t.wrap_u, address_mode_v=t.wrap_v, mag_filter=t.mag_filter,
                min_filter=t.min_filter, mipmap_filter=t.mipmap_filter if t.mipmaps else "nearest"))
            uv_sets.append(ref.texcoord)
        kind = 0
        if material is not None and material.normal_texture is not None:
            kind = 1 + NORMAL_MAP_KINDS[material.normal_map_kind]
        # extra.zw: opacity and the alpha test's cutoff (float bits; cutoff 0 passes every fragment;
        # a blended material's opacity is its coverage in the transparent pass)
        opacity = material.opacity if material is not None and material.alpha_mode != "opaque" else 1.0
        cutoff = material.alpha_cutoff if material is not None and material.masked else 0.0
        # as float32: from 1 + 2⁻²³ on (float32's next number after 1) every texel is cut whatever the
        # number (2: no overflow warning for 1e300), and a positive cutoff stays positive (1e-46 had
        # become 0, keeping alpha-0 texels)
        cutoff = min(max(cutoff, float(np.finfo(np.float32).tiny)), 2.0) if cutoff > 0 else 0.0  # (GPUs flush subnormals)
        alpha = np.array([opacity, cutoff], np.float32).view(np.uint32)
        u = np.array(uv_sets[:4] + [uv_sets[4], kind, *alpha], np.uint32)
        buf = self.gpu.device.create_buffer_with_data(data=u, usage=wgpu.BufferUsage.UNIFORM)
        bg = self.gpu.device.create_bind_group(layout=texture_set_layout(self.gpu),
                                               entries=bind_entries([*views, *samplers, buf]))
        self._texset_groups[key] = (bg, buf)
        self._texset_frame[texset] = bg
        # a bound above the sets a frame can ask for: what this frame uses is at the end
        while len(self._texset_groups) > max(TEXSET_GROUPS_KEPT, 2 * len(texture_sets)):
            self._texset_groups.popitem(last=False)
        return bg
