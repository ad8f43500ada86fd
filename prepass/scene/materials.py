"""Materials: the parameters of the shading model, and the textures that modulate them.

Two models share one set of instance parameters, evaluated per pixel in
``lib/material.wgsl``:

``blinn`` (the foundation model, DESIGN §1)
    radiance = ambient·albedo + Σ E·max(N·L,0)·(albedo/π + specular·(n+8)/(8π)·max(N·H,0)^n)
``pbr`` (glTF metallic-roughness, mapped onto the same Blinn-Phong shading)
    base = base_color · base_color_texture;  metallic = metallic · mr_texture.b;
    roughness = roughness · mr_texture.g
    albedo = base·(1 − metallic);  specular = mix(0.04, base, metallic);
    power n = clamp(2/α² − 2, 1, 2048) with α = roughness² (the Blinn-Phong lobe whose
    normal-distribution matches GGX of the same α at normal incidence, Walter et al. 2007 / Karis)

Both may carry textures: base colour (sRGB), metallic-roughness (linear, B = metal, G = rough),
a normal map (tangent space, or partial-derivative — see lib/normals.wgsl), occlusion (R,
scales the ambient term) and emissive (sRGB). ``emissive`` is radiance *relative to the
exposure*: 1.0 is exposed 1.0 whatever the camera's exposure settings (documented choice: glTF
emissive values carry no physical unit).

Coverage: ``alpha_mode="opaque"`` (the default) draws every fragment; ``"mask"`` (glTF alphaMode
MASK, cut-outs such as foliage) discards the fragments whose alpha — ``opacity`` × the base colour
texture's alpha — is below ``alpha_cutoff``, in every pass that draws the object (depth, G-buffer,
material, forward, deferred, shadow maps, motion vectors), so holes show what is behind them, let
light through and cast no shadow; ``"blend"`` (glTF BLEND: glass, windows) leaves the opaque passes
and is drawn forward-lit over the finished opaque image, composited with that alpha, back to
front (passes/transparent.py).

A scene packs every object's material numbers into a row of ``Scene.material_rows`` (editable
in place), and objects whose material has a draw state of its own (textures, both faces, an
alpha test) index ``Scene.texture_sets`` through ``texset_ids``. Per frame the renderer gathers
the visible instances' rows — numpy fancy indexing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import is_choice, is_integer, real_array, real_number
from ..errors import ParameterError

MIN_POWER = 1.0
MAX_POWER = 2048.0
MODELS = {"blinn": 0, "pbr": 1}
WRAPS = ("repeat", "mirror-repeat", "clamp-to-edge")
FILTERS = ("linear", "nearest")
NORMAL_MAP_KINDS = {"tangent": 0, "derivative": 1}
ALPHA_MODES = ("opaque", "mask", "blend")

F32_MAX = float(np.finfo(np.float32).max)

#: packed floats per material (see lib/instance.wgsl struct Instance, fields after the matrices)
MATERIAL_FLOATS = 16


@dataclass(eq=False)
class Texture:
    """An RGBA8 image with its sampler. ``image``: (H, W, 4) uint8, row 0 at the top
    (glTF/PNG convention; uv (0,0) is the top-left texel); (H, W) or (H, W, 1) grey, (H, W, 2) grey
    and alpha, (H, W, 3) RGB are widened to RGBA.

    Every field may be assigned later (checked again, as here): a renderer uploads the texture
    again the next time it draws it (``version`` counts the assignments). An edit of the image
    array in place is not seen — assign the image (``tex.image = img``) to change it."""

    image: np.ndarray
    wrap_u: str = "repeat"
    wrap_v: str = "repeat"
    mag_filter: str = "linear"
    min_filter: str = "linear"
    mipmaps: bool = True
    mipmap_filter: str = "linear"  # between mip levels: "linear" (trilinear) or "nearest" (glTF's *_MIPMAP_NEAREST)
    name: str = "texture"

    def __post_init__(self):
        img = np.asarray(self.image)
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        if img.ndim != 3 or img.shape[2] not in (1, 2, 3, 4) or img.shape[0] < 1 or img.shape[1] < 1:
            raise ParameterError(f"texture {self.name!r}: image must be (H, W, C≤4), got shape {img.shape}")
        if img.dtype != np.uint8:
            if np.issubdtype(img.dtype, np.floating):
                # refused, not clipped: a 0–255 float image had turned white, NaN black (found in review)
                lo, hi = (float(img.min()), float(img.max())) if img.size else (0.0, 0.0)
                if not (lo >= 0.0 and hi <= 1.0):
                    hint = " (0–255 values? divide by 255, or pass uint8)" if 1.0 < hi <= 255.0 and lo >= 0 else ""
                    raise ParameterError(f"texture {self.name!r}: a float image must hold values in [0, 1], got "
                                         f"{lo:g} … {hi:g}{hint}")
                img = (img.astype(np.float64) * 255 + 0.5).astype(np.uint8)
            else:
                raise ParameterError(f"texture {self.name!r}: image must be uint8 or float in [0, 1]")
        if img.shape[2] < 4:  # grey → grey³; grey + alpha (PIL "LA") → grey³ + alpha; RGB → RGB + 255
            rgb = img if img.shape[2] == 3 else np.repeat(img[..., :1], 3, axis=2)
            alpha = img[..., 1:2] if img.shape[2] == 2 else np.full(img.shape[:2] + (1,), 255, np.uint8)
            img = np.concatenate([rgb, alpha], axis=2)
        object.__setattr__(self, "image", np.ascontiguousarray(img))  # (not through __setattr__: no recount)
        for k in ("wrap_u", "wrap_v"):
            if not is_choice(getattr(self, k), WRAPS):
                raise ParameterError(f"texture {self.name!r}: {k} must be one of {', '.join(WRAPS)}, "
                                     f"got {getattr(self, k)!r}")
        for k in ("mag_filter", "min_filter", "mipmap_filter"):
            if not is_choice(getattr(self, k), FILTERS):
                raise ParameterError(f"texture {self.name!r}: {k} must be one of {', '.join(FILTERS)}, "
                                     f"got {getattr(self, k)!r}")
        if self.mipmaps not in (True, False) or isinstance(self.mipmaps, str):
            raise ParameterError(f"texture {self.name!r}: mipmaps must be True or False, got {self.mipmaps!r}")
        object.__setattr__(self, "mipmaps", bool(self.mipmaps))
        object.__setattr__(self, "_ready", True)

    def __setattr__(self, name, value):
        # after construction: a field assigned is checked as the constructor checks it (a bad wrap mode
        # reached wgpu as a KeyError, a 3-channel image the mip chain as an IndexError: found in review)
        # and counted, so renderers upload the texture again
        if not getattr(self, "_ready", False) or name.startswith("_"):
            object.__setattr__(self, name, value)
            return
        if name not in self.__dataclass_fields__:
            raise ParameterError(f"texture {self.name!r} has no setting {name!r}")
        before = getattr(self, name)
        object.__setattr__(self, name, value)
        try:
            self.__post_init__()
        except ParameterError:
            object.__setattr__(self, name, before)
            raise
        except Exception as exc:  # numpy's own (a ragged image, an array of wrap modes): also refused
            object.__setattr__(self, name, before)
            raise ParameterError(f"texture {self.name!r}: {name} = {value!r} is not valid ({exc})") from None
        object.__setattr__(self, "_version", self.version + 1)

    @property
    def version(self) -> int:
        """How many times a field was assigned since construction (renderers re-upload on a change)."""
        return getattr(self, "_version", 0)


@dataclass(eq=False)
class TextureRef:
    texture: Texture
    texcoord: int = 0  # which UV set: 0 or 1

    def __setattr__(self, name, value):
        # checked at every assignment, as Texture's fields are (found in review: ref.texcoord = 5 after
        # construction reached scene.add, which then left a half-added object behind)
        if name == "texture" and not isinstance(value, Texture):
            raise ParameterError(f"a TextureRef's texture must be a Texture, got {type(value).__name__}")
        if name == "texcoord":
            if not is_integer(value) or value not in (0, 1):
                raise ParameterError(f"texture texcoord must be 0 or 1 (an integer), got {value!r}")
            value = int(value)
        object.__setattr__(self, name, value)


TEXTURE_SLOTS = ("base_color_texture", "metallic_roughness_texture", "normal_texture", "occlusion_texture",
                 "emissive_texture")


@dataclass(eq=False)
class Material:
    """A surface: ``model="blinn"`` (albedo, specular colour, power — the Light Pre-Pass's model)
    or ``"pbr"`` (albedo as base colour, metallic, roughness); emission, glTF-style textures
    (``TextureRef``s), a normal map, ``double_sided`` and alpha (``alpha_mode`` "opaque", "mask"
    with ``alpha_cutoff``, or "blend" with ``opacity``). Each field is checked; docs/materials.md
    describes them."""

    albedo: tuple = (0.8, 0.8, 0.8)  # blinn: linear diffuse reflectance; pbr: base colour
    specular: tuple = (0.04, 0.04, 0.04)  # blinn: linear specular colour
    power: float = 32.0  # blinn: exponent n in [1, 2048]
    model: str = "blinn"
    metallic: float = 0.0  # pbr
    roughness: float = 0.5  # pbr, perceptual roughness in [0, 1]
    emissive: tuple = (0.0, 0.0, 0.0)  # relative to the exposure (1 = exposed 1: docs/materials.md)
    normal_scale: float = 1.0
    normal_map_kind: str = "tangent"
    occlusion_strength: float = 1.0
    base_color_texture: TextureRef | None = None
    metallic_roughness_texture: TextureRef | None = None
    normal_texture: TextureRef | None = None
    occlusion_texture: TextureRef | None = None
    emissive_texture: TextureRef | None = None
    name: str = "material"
    double_sided: bool = False  # back faces drawn too, shaded with the flipped normal (glTF doubleSided)
    alpha_mode: str = "opaque"  # "mask": fragments with opacity · base alpha < alpha_cutoff vanish;
    #                             "blend": composited over the opaque frame with that alpha
    alpha_cutoff: float = 0.5  # mask only, ≥ 0 (above 1 nothing passes)
    opacity: float = 1.0  # the base colour's alpha factor (glTF baseColorFactor[3]), in [0, 1]
    #: the vertex colour multiplies the emission too (glTF KHR_materials_unlit: base × COLOR_0 shown
    #: as it is); else only the base colour, as glTF asks of lit materials
    emissive_vertex_color: bool = False

    def __post_init__(self):
        self.albedo = _colour(self.albedo, "albedo")
        self.specular = _colour(self.specular, "specular")
        p = real_number(self.power)
        if not (np.isfinite(p) and MIN_POWER <= p <= MAX_POWER):
            raise ParameterError(f"material power must be in [{MIN_POWER:g}, {MAX_POWER:g}], got {self.power!r}")
        self.power = p
        if not is_choice(self.model, MODELS):
            raise ParameterError(f"material model {self.model!r} is unknown; available: {', '.join(MODELS)}")
        for k in ("metallic", "roughness", "occlusion_strength"):
            v = real_number(getattr(self, k))
            if not (np.isfinite(v) and 0.0 <= v <= 1.0):
                raise ParameterError(f"material {k} must be a number in [0, 1], got {getattr(self, k)!r}")
            setattr(self, k, v)
        try:
            e = real_array(self.emissive, "material emissive").reshape(-1)
        except ParameterError:
            e = np.zeros(0)
        # both are packed as float32: beyond its range they would reach the shaders as inf (and an
        # inf emission times a black texel is NaN)
        if e.shape != (3,) or not np.isfinite(e).all() or (e < 0).any() or (e > F32_MAX).any():
            raise ParameterError(f"material emissive must be three numbers ≥ 0 that fit a 32-bit float "
                                 f"(≤ {F32_MAX:.4g}), got {self.emissive!r}")
        self.emissive = tuple(float(x) for x in e)
        if not abs(real_number(self.normal_scale)) <= F32_MAX:
            raise ParameterError(f"material normal_scale must be a finite number that fits a 32-bit float, "
                                 f"got {self.normal_scale!r}")
        self.normal_scale = real_number(self.normal_scale)
        if not is_choice(self.normal_map_kind, NORMAL_MAP_KINDS):
            raise ParameterError(f"material normal_map_kind must be one of {', '.join(NORMAL_MAP_KINDS)}, "
                                 f"got {self.normal_map_kind!r}")
        if not isinstance(self.emissive_vertex_color, (bool, np.bool_)):
            raise ParameterError(f"material emissive_vertex_color must be True or False, got {self.emissive_vertex_color!r}")
        self.emissive_vertex_color = bool(self.emissive_vertex_color)
        if not isinstance(self.double_sided, (bool, np.bool_)):
            raise ParameterError(f"material double_sided must be True or False, got {self.double_sided!r}")
        self.double_sided = bool(self.double_sided)
        if not is_choice(self.alpha_mode, ALPHA_MODES):
            raise ParameterError(f"material alpha_mode must be one of {', '.join(ALPHA_MODES)}, got {self.alpha_mode!r}")
        for k, hi, span in (("alpha_cutoff", np.inf, "≥ 0 (above 1 cuts every texel)"), ("opacity", 1.0, "in [0, 1]")):
            v = real_number(getattr(self, k))
            if not (np.isfinite(v) and 0.0 <= v <= hi):
                raise ParameterError(f"material {k} must be a number {span}, got {getattr(self, k)!r}")
            setattr(self, k, v)
        for slot in TEXTURE_SLOTS:
            v = getattr(self, slot)
            if isinstance(v, Texture):
                setattr(self, slot, TextureRef(v))
            elif v is not None and not isinstance(v, TextureRef):
                raise ParameterError(f"material {slot} must be a Texture or TextureRef, got {type(v).__name__}")

    def snapshot(self) -> "Material":
        """A copy that later edits of this material (or of its TextureRefs) do not reach: what a
        scene keeps of a material it was given. The Textures themselves are shared."""
        import copy

        m = copy.copy(self)
        for slot in TEXTURE_SLOTS:
            ref = getattr(self, slot)
            if ref is not None:
                setattr(m, slot, TextureRef(ref.texture, ref.texcoord))
        return m

    @property
    def textured(self) -> bool:
        return any(getattr(self, s) is not None for s in TEXTURE_SLOTS)

    @property
    def masked(self) -> bool:
        return self.alpha_mode == "mask"

    @property
    def blended(self) -> bool:
        return self.alpha_mode == "blend"

    @property
    def own_draw_state(self) -> bool:
        """Whether objects of this material need a texture set of their own (scene texture set ≠ 0):
        textures, both faces drawn (a pipeline without back-face culling), or an alpha test."""
        return self.textured or self.double_sided or self.alpha_mode != "opaque"

    def texture_key(self, versions: bool = True) -> tuple:
        """Identity of the texture set (materials with equal keys share one GPU bind group and
        one draw state: textures, normal-map kind, double-sidedness, the alpha test); with the
        textures' versions (``versions``) for what a renderer uploaded — without, a scene's set, whose
        textures may be assigned again."""
        alpha = (self.alpha_mode, self.opacity, self.alpha_cutoff if self.masked else None) \
            if self.alpha_mode != "opaque" else None
        return tuple(((id(r.texture), r.texcoord, r.texture.version) if versions else (id(r.texture), r.texcoord))
                     if r is not None else None
                     for r in (getattr(self, s) for s in TEXTURE_SLOTS)) + (self.normal_map_kind, self.double_sided,
                                                                            alpha)

    def packed(self) -> np.ndarray:
        """MATERIAL_FLOATS floats: albedo.rgb, metallic | specular.rgb, power |
        model, roughness, normal_scale, occlusion_strength | emissive.rgb, 1 if the vertex colour
        multiplies the emission (``emissive_vertex_color``) else 0."""
        out = np.zeros(MATERIAL_FLOATS, np.float32)
        out[0:3], out[3] = self.albedo, self.metallic
        out[4:7], out[7] = self.specular, self.power
        out[8:12] = (MODELS[self.model], self.roughness, self.normal_scale, self.occlusion_strength)
        out[12:15] = self.emissive
        out[15] = 1.0 if self.emissive_vertex_color else 0.0
        return out


def shaded_power(power):
    """The power every renderer shades with (lib/material.wgsl shading_inputs): the G-buffer's 12.4
    fixed point, 1/16 steps — for a Blinn-Phong material and a mapped PBR one alike."""
    return np.round(np.clip(np.asarray(power, np.float64), 0.0, 4095.9375) * 16.0) / 16.0


def pbr_to_blinn(base, metallic, roughness):
    """numpy mirror of the pbr mapping in lib/material.wgsl → (albedo, specular, power); the
    renderers then shade with ``shaded_power(power)`` (roughness 0.9: 1.0625, not 1.0483)."""
    base = np.asarray(base, np.float64)
    m = np.asarray(metallic, np.float64)[..., None]
    alpha = np.asarray(roughness, np.float64) ** 2
    albedo = base * (1 - m)
    specular = 0.04 * (1 - m) + base * m
    power = np.clip(2.0 / np.maximum(alpha * alpha, 1e-8) - 2.0, MIN_POWER, MAX_POWER)
    return albedo, specular, power


def _colour(value, name) -> tuple:
    try:
        a = real_array(value, name).reshape(-1)
    except ParameterError:
        a = np.zeros(0)
    if a.shape != (3,) or not np.isfinite(a).all() or (a < 0).any() or (a > 1).any():
        raise ParameterError(f"material {name} must be three numbers in [0, 1], got {value!r}")
    return tuple(float(x) for x in a)
