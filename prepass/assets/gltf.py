"""glTF 2.0 loader: ``.gltf`` / ``.glb`` -> a renderer-neutral :class:`GltfAsset`.

``load_gltf(path, max_texture_size=None)`` reads the file (JSON or GLB; buffers
and images embedded in the GLB, as ``data:`` URIs, or as files beside it),
checks it, and returns plain numpy data. Nothing here touches the GPU; the
scene layer turns a :class:`GltfAsset` into a Scene.

Data model (all indices are into the lists of the same asset; -1 = none)
-----------------------------------------------------------------------
``GltfAsset``
    path: Path | None
    version: str, generator: str, copyright: str, extensions_used: list[str]
    nodes: list[GltfNode]
    scenes: list[GltfScene]; default_scene: int (``scene``, else 0 if any scene, else -1)
    scene_roots: list[int]       the default scene's root nodes (no scene at all:
                                 every parentless node, with a warning)
    meshes: list[GltfMesh]       GltfMesh is a ``list`` of GltfPrimitive with ``.name``
                                 and ``.weights`` (tuple of morph weights or ())
    materials: list[GltfMaterial]   (a primitive with material -1 uses
                                 ``DEFAULT_MATERIAL``, the glTF default)
    textures: list[GltfTexture]
    images: list[GltfImage]
    cameras: list[GltfCamera]
    lights: list[GltfLight]      (KHR_lights_punctual)
    skins: list[GltfSkin]
    animations: list[GltfAnimation]
    bounds: (lo, hi) float64 (3,) world AABB of the default scene, or None if it
            draws nothing (see "Bounds")
    warnings: list[str]          also logged on the ``"prepass.gltf"`` logger
    world_matrices() -> (N, 4, 4) float64, computed level by level (cached);
    parents() -> (N,) int64; local_matrices() -> (N, 4, 4); material(i) -> GltfMaterial
    (DEFAULT_MATERIAL for -1)

``GltfScene``: name: str, nodes: list[int] (root nodes).

``GltfNode``: name: str, parent: int (-1 root), children: tuple[int, ...],
    matrix: (4, 4) float64 local transform, row-major, acting on column vectors
    (``T @ R @ S`` from TRS, or the transposed column-major ``matrix``),
    translation (3,) / rotation (4,) xyzw unit / scale (3,): float64 arrays, or
    None when the node gives ``matrix``, mesh, camera, light, skin: int,
    weights: tuple[float, ...] (morph weights, () when absent).

``GltfPrimitive``: mesh: prepass Mesh (float32 positions (V,3), normals (V,3) unit,
    uvs (V,2) = TEXCOORD_0 or zeros, tangents (V,4) xyz unit + w = ±1,
    uint32 triangle-list indices; ``Mesh.uv1`` is set too when the Mesh has it),
    uv1: (V,2) float32 TEXCOORD_1 or None, colors: (V,4) float32 RGBA COLOR_0
    (RGB gets alpha 1; clamped to [0,1]) or None, joints: (V,4) uint16 JOINTS_0 (with
    JOINTS_1 … the 4 strongest of each vertex) or None, weights: (V,4) float32 WEIGHTS_0 (the
    same; rows sum to 1) or None, material: int,
    mode: int (4, 5 or 6 as in the file), index: int (primitive index in the
    file's mesh), normals_generated / tangents_generated: bool, morph_positions /
    morph_normals / morph_tangents: (T,V,3) float32 morph target offsets or None.

``GltfMaterial`` (PBR metallic-roughness): name, base_color_factor (4 floats,
    linear RGBA), base_color_texture, metallic_factor, roughness_factor,
    metallic_roughness_texture (B = metal, G = roughness), normal_texture,
    normal_scale, occlusion_texture (R), occlusion_strength, emissive_factor (3),
    emissive_texture, emissive_strength (KHR_materials_emissive_strength, 1.0),
    alpha_mode ("OPAQUE" | "MASK" | "BLEND"), alpha_cutoff, double_sided, unlit
    (KHR_materials_unlit). Each texture ref is ``(texture index, texCoord set)``
    or None. Colour textures (base colour, emissive) hold sRGB texels.

``GltfTexture``: image (-1 when the texture has no source: use a fallback),
    sampler (-1 = default), mag_filter / min_filter ("nearest" | "linear"),
    mipmap_filter ("nearest" | "linear" | None = no mipmaps), wrap_s / wrap_t
    ("repeat" | "mirror-repeat" | "clamp-to-edge") -- WebGPU names. Undefined
    filters mean linear, linear, linear (trilinear); undefined wraps, repeat.

``GltfImage``: name, pixels (H, W, 4) uint8 RGBA (decoded eagerly with Pillow,
    rows top to bottom = glTF UV v from 0 to 1, so no flip is needed),
    mime_type, fallback: bool, original_size (w, h).

``GltfCamera``: name, type ("perspective" | "orthographic" | "unknown"), yfov,
    aspect (None = viewport), znear, zfar (None = infinite), xmag, ymag.

``GltfLight``: name, type ("directional" | "point" | "spot" | "unknown"),
    color (3,), intensity (candela for point/spot, lux for directional), range
    (None = infinite), inner_cone_angle, outer_cone_angle (radians). Lights and
    cameras point down their node's -Z.

``GltfSkin``: name, joints (J,) int32 node indices, inverse_bind_matrices
    (J, 4, 4) float64 row-major (identity when absent), skeleton (-1).

``GltfAnimation``: name, channels: list[GltfChannel(node, path ("translation" |
    "rotation" | "scale" | "weights"), interpolation ("LINEAR" | "STEP" |
    "CUBICSPLINE"), times (K,) float32, values (K or 3K, C) float32)].

Geometry rules
--------------
* POSITION is dequantised to float32 (KHR_mesh_quantization normalised and
  integer data included); the node matrices carry any dequantisation scale.
* NORMAL absent: glTF mandates *flat* normals, so an indexed primitive is
  unwelded (every triangle gets its own three vertices, V becomes 3T) and the
  normals come from :func:`~prepass.geometry.tangents.compute_vertex_normals`;
  the file's TANGENT is then ignored, as the specification says.
* NORMAL present: rows are normalised (a warning if some were not unit); zero
  rows get the smooth normal of the surrounding faces.
* TANGENT absent (or ignored): :func:`~prepass.geometry.tangents.compute_tangents`
  from the UV set of the material's normal texture (else TEXCOORD_0).
* Non-indexed primitives get ``arange`` indices. TRIANGLE_STRIP (5) and
  TRIANGLE_FAN (6) are converted to lists; POINTS/LINES (0-3) are skipped with
  a warning (the GltfMesh then has fewer primitives; ``index`` keeps the file's
  number), as is a primitive with no triangle at all; a TRIANGLES count that is not
  a multiple of 3 loses the tail. A primitive with NORMAL keeps the vertices its
  triangles use (primitives sharing one vertex set each keep their part, in the
  Mesh's own numbering).
* Degenerate triangles are kept (legal). Morph targets are decoded into the
  primitive's ``morph_positions`` / ``morph_normals`` / ``morph_tangents``
  (offsets of the file's own attributes only: generated normals and tangents get
  none) and applied on the GPU (assets/gltf_scene.py, scene/morph.py).
* Zero scale is legal and kept; the normals of a Mesh are always unit and finite,
  and :func:`normal_matrix` gives a finite normal matrix for any finite matrix
  (the renderer must still guard ``normalize`` of a zero vector).

Bounds
------
World AABB of the default scene: for every drawn node the 8 corners of each
primitive's local AABB are transformed by the node's world matrix. For a node
with a skin, glTF ignores the node's own transform; its primitives are skinned
in the default pose (linear blend with JOINTS_n / WEIGHTS_n, joint world
matrix @ inverse bind matrix) and the AABB of the skinned vertices is used.

Fallbacks and warnings
----------------------
* An image that is missing, not fetchable (a remote ``http:`` URI, a malformed
  data URI or one of another media type than PNG / JPEG / WebP), over
  :attr:`GltfLimits.image_pixels`, or undecodable becomes a 1x1
  **magenta** (255, 0, 255, 255) image with ``fallback=True`` and a warning; the
  renderer may swap in a neutral texel per slot (white for colour / occlusion /
  metallic-roughness, (128, 128, 255) for normal maps).
* An image larger than ``max_texture_size`` (pass the device's
  ``max_texture_dimension_2d``) is downscaled (Lanczos, aspect kept, as the renderer's
  device limit does: straight alpha, base colour and emissive images in linear light) with a warning.
* Fixed with a warning, never an error: declared accessor min/max that disagree
  with the data (bounds always come from the data); non-unit normals / tangents
  and tangent w not ±1; COLOR_0 outside [0,1] (clamped); non-unit node or
  animation quaternions (normalised); WEIGHTS_0 rows not summing to 1
  (renormalised); vertices with more than 4 joint influences over JOINTS_0, JOINTS_1, …
  (the 4 strongest kept, renormalised); unknown enum values (glTF keeps enums open: the thing using
  them is skipped or takes the default); extensions that are used but not
  supported (ignored) and extension objects where they do not belong; a
  bufferView shared by several vertex accessors without byteStride (read as
  tightly packed; Khronos' Box sample does this); byteStride on non-vertex data
  when it equals the element size (Khronos' Fox sample does this; any other
  stride there is an error).
* Placeholders hold no data and are skipped with a warning: a buffer without a
  ``uri`` outside a GLB (and one with a non-relative URI, which is never fetched).
  A primitive whose POSITION or indices read such a buffer is skipped; a placeholder
  inverse-bind-matrix accessor means identity matrices; an animation channel reading
  one is dropped. An accessor without a bufferView reads as zeros, with its sparse
  values over them, as the specification says — except where zeros cannot be valid
  data, which the glTF-Validator's own samples use as placeholders: inverse bind
  matrices (identity used) and animation times of more than one keyframe (dropped).
  A primitive whose indices, or whose positions (without morph targets or a skin),
  are all zeros draws nothing and is skipped undecoded.

Errors
------
Everything else that breaks the glTF 2.0 specification (structure, types,
ranges, references, layout and alignment, node loops and shared children,
skins, animations, GLB framing) raises :class:`~prepass.errors.GltfError` with
the JSON Pointer of the problem in ``json_path``; NaN / infinity in any float
accessor, matrix or TRS and any non-finite world matrix are errors too. No other
exception type escapes :func:`load_gltf` (an internal failure is wrapped).

Limits (:class:`GltfLimits`, checked before anything is allocated)
------------------------------------------------------------------
file 1 GiB; JSON 64 MiB and nesting depth 64; one buffer or image resource
1 GiB, all buffers 2 GiB; 1,000,000 items in any top-level array (nodes,
meshes, accessors, ...); 1,000,000 primitives in all; node hierarchy depth
1024; 256 morph targets per primitive; 256 MiB decoded per accessor (count x
components x 4 bytes: this also bounds an accessor with no bufferView), and
16 MiB — or 16 x the buffers' bytes, where more — for all accessors without a
bufferView together (data no buffer holds), 16 x that for the morph targets and
attributes beside a POSITION with a bufferView; 64 MiB — or 32 x the buffers'
bytes — of vertex data over all primitives, counted per use; 2^26
pixels per image (from the image header, before decoding). Every count x
stride is checked against its buffer view and buffer. Pass ``limits=GltfLimits(...)``
to change them.

Functions
---------
``load_gltf(path, *, max_texture_size=None, limits=None)``; ``parse_gltf(data, *,
base_dir=None, glb=None, file=None, max_texture_size=None, limits=None)`` (bytes;
external URIs resolve against ``base_dir``); ``skinned_positions(asset, node)``
(default-pose positions of each primitive of a node, world space);
``normal_matrix(m)``; ``trs_matrix(t, r, s)``.

Supported extensions: KHR_lights_punctual, KHR_mesh_quantization,
KHR_materials_emissive_strength, KHR_materials_unlit, EXT_texture_webp. Others
are ignored with a warning; listing one in ``extensionsRequired`` is an error.
"""

from __future__ import annotations

import base64
import binascii
import logging
import math
import re
import urllib.parse
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..checks import is_integer
from ..errors import GltfError, PrepassError
from ..geometry.tangents import any_orthogonal, compute_tangents, compute_vertex_normals, normalize_rows
from ..scene.mesh import Mesh
from .gltf_accessors import (
    COMPONENT_NAMES,
    AccessorDef,
    AccessorStore,
    TYPES,
    BufferDef,
    parse_accessor,
    parse_buffer_view,
)
from .gltf_json import DEFAULT_LIMITS, Ctx, GltfLimits, Node, escape, parse_glb, parse_json
from .textures import ImageDecodeError, decode_image, shrink_texture

__all__ = [
    "DEFAULT_MATERIAL",
    "GltfAnimation",
    "GltfAsset",
    "GltfCamera",
    "GltfChannel",
    "GltfImage",
    "GltfLight",
    "GltfLimits",
    "GltfMaterial",
    "GltfMesh",
    "GltfNode",
    "GltfPrimitive",
    "GltfScene",
    "GltfSkin",
    "GltfTexture",
    "SUPPORTED_EXTENSIONS",
    "load_gltf",
    "normal_matrix",
    "parse_gltf",
    "skinned_positions",
    "trs_matrix",
]

log = logging.getLogger("prepass.gltf")

SUPPORTED_EXTENSIONS = frozenset({
    "KHR_lights_punctual",
    "KHR_mesh_quantization",
    "KHR_materials_emissive_strength",
    "KHR_materials_unlit",
    "EXT_texture_webp",
})
MAX_WARNINGS = 200
FALLBACK_RGBA = (255, 0, 255, 255)

# ---------------------------------------------------------------------------------------------
# data model
# ---------------------------------------------------------------------------------------------

TextureRef = tuple  # (texture index, texCoord set)


@dataclass
class GltfNode:
    name: str
    parent: int
    children: tuple
    matrix: np.ndarray
    translation: np.ndarray | None = None
    rotation: np.ndarray | None = None
    scale: np.ndarray | None = None
    mesh: int = -1
    camera: int = -1
    light: int = -1
    skin: int = -1
    weights: tuple = ()


@dataclass
class GltfScene:
    name: str
    nodes: list


@dataclass(eq=False)
class GltfPrimitive:
    mesh: Mesh
    material: int = -1
    uv1: np.ndarray | None = None
    colors: np.ndarray | None = None
    joints: np.ndarray | None = None
    weights: np.ndarray | None = None
    mode: int = 4
    index: int = 0
    normals_generated: bool = False
    tangents_generated: bool = False
    # morph targets: (T, V, 3) float32 offsets of the positions (always, when the primitive has
    # targets), of the normals and the tangents (where the targets and the file's own attributes
    # have them), in the Mesh's vertex order
    morph_positions: np.ndarray | None = None
    morph_normals: np.ndarray | None = None
    morph_tangents: np.ndarray | None = None


class GltfMesh(list):
    """The primitives of one glTF mesh (a list), with the mesh's ``name`` and morph ``weights``."""

    def __init__(self, primitives=(), name: str = "", weights: tuple = ()):
        super().__init__(primitives)
        self.name = name
        self.weights = weights

    def __repr__(self):
        return f"GltfMesh(name={self.name!r}, primitives={len(self)})"


@dataclass
class GltfMaterial:
    name: str = ""
    base_color_factor: tuple = (1.0, 1.0, 1.0, 1.0)
    base_color_texture: TextureRef | None = None
    metallic_factor: float = 1.0
    roughness_factor: float = 1.0
    metallic_roughness_texture: TextureRef | None = None
    normal_texture: TextureRef | None = None
    normal_scale: float = 1.0
    occlusion_texture: TextureRef | None = None
    occlusion_strength: float = 1.0
    emissive_factor: tuple = (0.0, 0.0, 0.0)
    emissive_texture: TextureRef | None = None
    emissive_strength: float = 1.0
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    unlit: bool = False

    def texture_refs(self) -> dict:
        """{slot name: (texture, texCoord)} for the slots that have a texture."""
        slots = ("base_color_texture", "metallic_roughness_texture", "normal_texture", "occlusion_texture",
                 "emissive_texture")
        return {s: getattr(self, s) for s in slots if getattr(self, s) is not None}


#: the material of primitives with ``material == -1`` (glTF's default material)
DEFAULT_MATERIAL = GltfMaterial(name="default")


@dataclass
class GltfTexture:
    image: int = -1
    sampler: int = -1
    mag_filter: str = "linear"
    min_filter: str = "linear"
    mipmap_filter: str | None = "linear"
    wrap_s: str = "repeat"
    wrap_t: str = "repeat"
    name: str = ""


@dataclass(eq=False)
class GltfImage:
    name: str
    pixels: np.ndarray
    mime_type: str | None = None
    fallback: bool = False
    original_size: tuple = (1, 1)


@dataclass
class GltfCamera:
    name: str
    type: str
    yfov: float | None = None
    aspect: float | None = None
    znear: float = 0.0
    zfar: float | None = None
    xmag: float | None = None
    ymag: float | None = None


@dataclass
class GltfLight:
    name: str
    type: str
    color: tuple = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    range: float | None = None
    inner_cone_angle: float = 0.0
    outer_cone_angle: float = math.pi / 4


@dataclass(eq=False)
class GltfSkin:
    name: str
    joints: np.ndarray
    inverse_bind_matrices: np.ndarray
    skeleton: int = -1


@dataclass(eq=False)
class GltfChannel:
    node: int
    path: str
    interpolation: str
    times: np.ndarray
    values: np.ndarray


@dataclass(eq=False)
class GltfAnimation:
    name: str
    channels: list


@dataclass(eq=False)
class GltfAsset:
    path: Path | None = None
    version: str = "2.0"
    generator: str = ""
    copyright: str = ""
    extensions_used: list = field(default_factory=list)
    nodes: list = field(default_factory=list)
    scenes: list = field(default_factory=list)
    default_scene: int = -1
    scene_roots: list = field(default_factory=list)
    meshes: list = field(default_factory=list)
    materials: list = field(default_factory=list)
    textures: list = field(default_factory=list)
    images: list = field(default_factory=list)
    cameras: list = field(default_factory=list)
    lights: list = field(default_factory=list)
    skins: list = field(default_factory=list)
    animations: list = field(default_factory=list)
    bounds: tuple | None = None
    warnings: list = field(default_factory=list)
    _world: np.ndarray | None = field(default=None, repr=False)

    def parents(self) -> np.ndarray:
        """(N,) int64 parent index per node (-1 for roots)."""
        return np.array([n.parent for n in self.nodes], dtype=np.int64)

    def local_matrices(self) -> np.ndarray:
        """(N, 4, 4) float64 local matrices."""
        if not self.nodes:
            return np.zeros((0, 4, 4))
        return np.stack([n.matrix for n in self.nodes])

    def world_matrices(self) -> np.ndarray:
        """(N, 4, 4) float64 world matrices (cached; computed once at load)."""
        if self._world is None:
            self._world = _world_matrices(self.parents(), self.local_matrices())
        return self._world

    def material(self, index: int) -> GltfMaterial:
        return DEFAULT_MATERIAL if index < 0 else self.materials[index]


# ---------------------------------------------------------------------------------------------
# maths helpers
# ---------------------------------------------------------------------------------------------


def trs_matrix(t, r, s) -> np.ndarray:
    """4x4 ``T @ R @ S`` (row-major, column vectors) from translation, xyzw quaternion, scale."""
    from ..scene.tree import compose_trs

    return compose_trs(np.asarray(t, np.float64)[None], np.asarray(r, np.float64)[None],
                       np.asarray(s, np.float64)[None])[0]


def _trs_matrices(nodes: list) -> None:
    """Set ``matrix`` (and numpy translation/rotation/scale) of every TRS node, vectorised."""
    from ..scene.tree import compose_trs

    idx = [i for i, n in enumerate(nodes) if n.matrix is None]
    if not idx:
        return
    t = np.array([nodes[i].translation for i in idx], dtype=np.float64)
    q = np.array([nodes[i].rotation for i in idx], dtype=np.float64)
    q /= np.sqrt((q * q).sum(axis=1))[:, None]
    s = np.array([nodes[i].scale for i in idx], dtype=np.float64)
    mats = compose_trs(t, q, s)
    for k, i in enumerate(idx):
        n = nodes[i]
        n.matrix, n.translation, n.rotation, n.scale = mats[k], t[k], q[k], s[k]


def normal_matrix(m) -> np.ndarray:
    """(3, 3) finite normal matrix of a finite 4x4 (or 3x3) matrix, singular ones included.

    The cofactor matrix of the upper 3x3 (``det(A) * inverse(A).T``, defined for
    every A), scaled by its largest entry; flips with ``sign(det)`` so mirrored
    transforms keep outward normals. All zero (e.g. scale (0, 0, 0), or zero in two
    axes) gives the identity: any direction is as good as another for a point.
    """
    a = np.asarray(m, dtype=np.float64)[:3, :3]
    cof = np.cross(a[:, [1, 2, 0]].T, a[:, [2, 0, 1]].T).T  # columns: a1 x a2, a2 x a0, a0 x a1
    peak = np.abs(cof).max()
    if not np.isfinite(peak) or peak == 0.0:
        return np.eye(3)
    det = float(a[:, 0] @ cof[:, 0])  # a0 · (a1 × a2)
    return cof / (-peak if det < 0 else peak)


def _fits_f32(m: np.ndarray) -> np.ndarray:
    """Per (…, 4, 4) matrix: every entry finite and within the scene tree's float32 limit
    (SceneTree WORLD_LIMIT, which refuses a world matrix beyond it)."""
    from ..scene.tree import WORLD_LIMIT

    if not len(m):
        return np.ones(0, bool)
    with np.errstate(invalid="ignore"):
        return (np.abs(m) < WORLD_LIMIT).reshape(len(m), -1).all(axis=1)


def _world_matrices(parents: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World matrices level by level (batched matmul); parents must form a forest. ``local`` is
    (N, 4, 4), or (..., N, 4, 4) for several poses of the same nodes at once."""
    n = len(parents)
    world = np.array(local, dtype=np.float64, copy=True)
    if n == 0:
        return world
    depth = np.zeros(n, dtype=np.int64)
    # depth by repeated parent lookup, vectorised: at most hierarchy_depth rounds
    cur = parents.copy()
    alive = cur >= 0
    while alive.any():
        depth[alive] += 1
        cur[alive] = parents[cur[alive]]
        alive = cur >= 0
    order = np.argsort(depth, kind="stable")
    levels = np.split(order, np.searchsorted(depth[order], np.arange(1, int(depth.max()) + 1)))
    with np.errstate(all="ignore"):  # overflow is detected (non-finite) by the caller
        for idx in levels[1:]:
            world[..., idx, :, :] = world[..., parents[idx], :, :] @ local[..., idx, :, :]
    return world


# ---------------------------------------------------------------------------------------------
# entry points
# ---------------------------------------------------------------------------------------------


def load_gltf(path, *, max_texture_size: int | None = None, limits: GltfLimits | None = None) -> GltfAsset:
    """Load a ``.gltf`` or ``.glb`` file (see the module docstring for the data model and rules)."""
    limits = limits or DEFAULT_LIMITS
    p = Path(path)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise GltfError(f"cannot read the file: {exc.strerror or exc}", "", p) from None
    if not p.is_file():
        raise GltfError("not a file", "", p)
    if size > limits.file_bytes:
        raise GltfError(f"the file is {size} bytes, over the limit of {limits.file_bytes}", "", p)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise GltfError(f"cannot read the file: {exc.strerror or exc}", "", p) from None
    glb = p.suffix.lower() == ".glb" or data[:4] == b"glTF"
    return parse_gltf(data, base_dir=p.parent, glb=glb, file=p, max_texture_size=max_texture_size, limits=limits)


def parse_gltf(data: bytes, *, base_dir=None, glb: bool | None = None, file=None,
               max_texture_size: int | None = None, limits: GltfLimits | None = None) -> GltfAsset:
    """Load glTF from bytes; external URIs resolve against ``base_dir`` (None: not loaded)."""
    limits = limits or DEFAULT_LIMITS
    if max_texture_size is not None and (not is_integer(max_texture_size)
                                         or max_texture_size < 1):
        raise GltfError(f"max_texture_size must be a positive integer, got {max_texture_size!r}", "", file)
    if glb is None:
        glb = bytes(data[:4]) == b"glTF"
    loader = _Loader(file, base_dir, limits, max_texture_size)
    try:
        return loader.run(bytes(data), glb)
    except GltfError:
        raise
    except PrepassError as exc:  # e.g. a Mesh consistency check: keep it typed, name where we were
        raise GltfError(str(exc), loader.where, file) from None
    except (MemoryError, RecursionError) as exc:
        raise GltfError(f"{type(exc).__name__} while loading (the file exceeds what can be held)", loader.where,
                        file) from None
    except Exception as exc:  # noqa: BLE001 - the contract: only typed errors leave the loader
        raise GltfError(f"internal error while loading ({type(exc).__name__}: {exc})", loader.where, file) from exc


# ---------------------------------------------------------------------------------------------
# the loader
# ---------------------------------------------------------------------------------------------

_ATTR_RE = re.compile(r"^(POSITION|NORMAL|TANGENT|(TEXCOORD|COLOR|JOINTS|WEIGHTS)_(0|[1-9][0-9]*)|_.*)$")
_TARGET_RE = re.compile(r"^(POSITION|NORMAL|TANGENT|(TEXCOORD|COLOR)_(0|[1-9][0-9]*)|_.*)$")
_VERSION_RE = re.compile(r"^[0-9]+\.[0-9]+$")
_SCHEME_RE = re.compile(r"^([A-Za-z][A-Za-z0-9+.\-]*):")

F, B, UB, S, US, UI = 5126, 5120, 5121, 5122, 5123, 5125

MAG = {9728: "nearest", 9729: "linear"}
MIN = {9728: ("nearest", None), 9729: ("linear", None), 9984: ("nearest", "nearest"), 9985: ("linear", "nearest"),
       9986: ("nearest", "linear"), 9987: ("linear", "linear")}
WRAP = {33071: "clamp-to-edge", 33648: "mirror-repeat", 10497: "repeat"}
#: where the extension objects of the supported extensions may appear (host JSON pointer)
_EXTENSION_HOSTS = {
    "KHR_lights_punctual": r"^(|/nodes/\d+)$",
    "KHR_materials_emissive_strength": r"^/materials/\d+$",
    "KHR_materials_unlit": r"^/materials/\d+$",
    "EXT_texture_webp": r"^/textures/\d+$",
    "KHR_mesh_quantization": r"(?!)",  # defines no extension objects: never matches
}
ROOT_ARRAYS = ("accessors", "animations", "buffers", "bufferViews", "cameras", "images", "materials", "meshes",
               "nodes", "samplers", "scenes", "skins", "textures")


class _Loader:
    def __init__(self, file, base_dir, limits: GltfLimits, max_texture_size):
        self.file = file
        self.base_dir = Path(base_dir) if base_dir is not None else None
        self.limits = limits
        self.max_texture_size = max_texture_size
        self.warnings: list[str] = []
        self._dropped = 0
        self._total_bytes = 0  # of the buffers loaded (the budgets scale with it)
        self.ctx = Ctx(file, limits, self.warn)
        self.where = ""
        self._files: dict = {}  # external files read in this load, by resolved path

    def warn(self, msg: str) -> None:
        if len(self.warnings) < MAX_WARNINGS:
            self.warnings.append(msg)
            log.warning("%s: %s", self.file or "<gltf>", msg)
        else:
            self._dropped += 1

    def error(self, path, msg) -> GltfError:
        return GltfError(msg, path, self.file)

    # -- top level -------------------------------------------------------------------------
    def run(self, data: bytes, glb: bool) -> GltfAsset:
        if len(data) > self.limits.file_bytes:
            raise self.error("", f"the file is {len(data)} bytes, over the limit of {self.limits.file_bytes}")
        self.bin = None
        self._glb = glb
        if glb:
            raw, self.bin, notes = parse_glb(data, self.limits, self.file)
            for n in notes:
                self.warn(n)
        else:
            raw = data
        doc = parse_json(raw, self.limits, self.file)
        root = Node(doc, "", self.ctx)
        self.root = root
        asset = GltfAsset(path=Path(self.file) if self.file is not None else None)
        self.asset = asset
        self._asset_info(root, asset)
        self._extensions(root, doc)
        arrays = {}
        for key in ROOT_ARRAYS:
            arrays[key] = root.objects(key)
        self.arrays = arrays
        total_prims = 0
        for m in arrays["meshes"]:
            prims = m.arr("primitives", required=False, min_items=0)
            total_prims += len(prims) if prims else 0
        if total_prims > self.limits.primitives:
            raise self.error("/meshes", f"{total_prims} primitives in all, over the limit of {self.limits.primitives}")

        self.buffers = [self._buffer(n, i) for i, n in enumerate(arrays["buffers"])]
        self.views = [parse_buffer_view(n, i, self.buffers) for i, n in enumerate(arrays["bufferViews"])]
        self.accs: list[AccessorDef] = [parse_accessor(n, i, self.views, self.limits)
                                        for i, n in enumerate(arrays["accessors"])]
        self.store = AccessorStore(self.ctx, self.buffers, self.views, self.accs,
                                   max(self.limits.zero_fill_bytes, 16 * self._total_bytes))
        self.samplers = [self._sampler(n) for n in arrays["samplers"]]
        image_defs = [self._image_def(n, i) for i, n in enumerate(arrays["images"])]
        asset.textures = [self._texture(n) for n in arrays["textures"]]
        asset.materials = [self._material(n) for n in arrays["materials"]]
        asset.cameras = [self._camera(n) for n in arrays["cameras"]]
        asset.lights = self._lights(root)
        mesh_defs = [self._mesh_def(n, i) for i, n in enumerate(arrays["meshes"])]
        self.mesh_defs = mesh_defs
        # a primitive's attributes and morph targets have its POSITION's count (checked above): where
        # that has a bufferView, their zeros get the larger zero-fill budget (gltf_accessors.py)
        self._check_vertex_bytes(mesh_defs)
        self.store.tied = {i for d in mesh_defs for p in d["prims"]
                           if "POSITION" in p["attrs"] and self.accs[p["attrs"]["POSITION"]].view >= 0
                           for i in _vertex_accessors(p)}
        asset.nodes = [self._node(n, i) for i, n in enumerate(arrays["nodes"])]
        _trs_matrices(asset.nodes)
        self._hierarchy(arrays["nodes"], asset.nodes)
        asset.scenes = [self._scene(n, asset.nodes) for n in arrays["scenes"]]
        asset.default_scene = root.ref("scene", len(asset.scenes), "scene")
        self._default_scene(asset)
        skin_defs = [self._skin_def(n, i) for i, n in enumerate(arrays["skins"])]
        self._skin_checks(asset, skin_defs)
        anim_defs = [self._animation_def(n, i) for i, n in enumerate(arrays["animations"])]

        # -- data ------------------------------------------------------------------------
        asset.skins = [self._skin_data(d) for d in skin_defs]
        asset.meshes = [self._mesh_data(d) for d in mesh_defs]
        self._joint_checks(asset)
        asset.animations = [self._animation_data(d) for d in anim_defs]
        for acc in self.accs:  # every remaining readable accessor is checked too (NaN/inf, bounds)
            self.where = acc.path  # (zeros need no check: an unused one is not decoded at all)
            if self.store.available(acc.index) and not self.store.zero_filled(acc.index):
                self.store.raw(acc.index)
        # images a colour slot samples are sRGB (shrunk in linear light under max_texture_size)
        srgb = {asset.textures[ref[0]].image for m in asset.materials
                for ref in (m.base_color_texture, m.emissive_texture) if ref is not None}
        asset.images = [self._image_data(d, i in srgb) for i, d in enumerate(image_defs)]
        self.where = ""
        world = _world_matrices(asset.parents(), asset.local_matrices())
        fits = _fits_f32(world)
        if not fits.all():
            raise self.error(f"/nodes/{int(np.argmin(fits))}",
                             "the world matrix overflows float32 at this node (the renderer works in float32)")
        for k, skin in enumerate(asset.skins):  # the rest palettes (joint world · inverse bind) too
            fits = _fits_f32(world[skin.joints] @ skin.inverse_bind_matrices)
            if len(fits) and not fits.all():
                raise self.error(f"/skins/{k}", f"joint {skin.joints[int(np.argmin(fits))]}'s world matrix times "
                                 "its inverse bind matrix overflows float32 (the renderer works in float32)")
        asset._world = world
        asset.bounds = self._bounds(asset)
        if self._dropped:
            self.warnings.append(f"... and {self._dropped} more warnings")
        asset.warnings = self.warnings
        return asset

    def _asset_info(self, root: Node, asset: GltfAsset) -> None:
        info = root.obj("asset", required=True)
        version = info.str("version", required=True)
        if not _VERSION_RE.match(version):
            raise info.err("version", f"version {version!r} is not of the form MAJOR.MINOR")
        major, minor = (int(x) for x in version.split("."))
        if major != 2:
            raise info.err("version", f"glTF {version} is not supported (only 2.x)")
        if minor > 0:
            self.warn(f"/asset/version: glTF {version} is newer than 2.0; loaded as 2.0")
        if info.has("minVersion"):
            mv = info.str("minVersion")
            if not _VERSION_RE.match(mv):
                raise info.err("minVersion", f"minVersion {mv!r} is not of the form MAJOR.MINOR")
            mmaj, mmin = (int(x) for x in mv.split("."))
            if (mmaj, mmin) > (major, minor):
                raise info.err("minVersion", f"minVersion {mv} is greater than version {version}")
            if (mmaj, mmin) > (2, 0):
                self.warn(f"/asset/minVersion: the file asks for a glTF {mv} loader; loaded with 2.0 rules")
        asset.version = version
        asset.generator = info.str("generator", "")
        asset.copyright = info.str("copyright", "")

    def _extensions(self, root: Node, doc: dict) -> None:
        used = root.arr("extensionsUsed") or []
        required = root.arr("extensionsRequired") or []
        for key, items in (("extensionsUsed", used), ("extensionsRequired", required)):
            seen = set()
            for i, name in enumerate(items):
                if not isinstance(name, str):
                    raise self.error(f"/{key}/{i}", "extension names must be strings")
                if name in seen:
                    raise self.error(f"/{key}/{i}", f"duplicate extension {name!r}")
                seen.add(name)
        for i, name in enumerate(required):
            if name not in used:
                raise self.error(f"/extensionsRequired/{i}", f"{name!r} is required but not in extensionsUsed")
            if name not in SUPPORTED_EXTENSIONS:
                raise self.error(f"/extensionsRequired/{i}", f"the required extension {name!r} is not supported")
        self.used = set(used)
        for name in used:
            if name not in SUPPORTED_EXTENSIONS:
                self.warn(f"/extensionsUsed: extension {name!r} is not supported and is ignored")
        self.asset.extensions_used = list(used)
        # every `extensions` object (outside extras) must be an object of objects, declared in extensionsUsed
        stack = [(doc, "")]
        while stack:
            value, path = stack.pop()
            if isinstance(value, dict):
                for k, v in value.items():
                    if k == "extras":
                        continue
                    if k == "extensions":
                        p = f"{path}/extensions"
                        if not isinstance(v, dict):
                            raise self.error(p, "extensions must be an object")
                        for name, ext in v.items():
                            ep = f"{p}/{escape(name)}"
                            if not isinstance(ext, dict):
                                raise self.error(ep, "an extension must be an object")
                            if name not in self.used:
                                raise self.error(ep, f"extension {name!r} is not declared in extensionsUsed")
                            host = _EXTENSION_HOSTS.get(name)
                            if host is not None and not re.match(host, path):
                                self.warn(f"{ep}: {name} does not belong on this object; ignored")
                            stack.append((ext, ep))
                    elif isinstance(v, dict) or (isinstance(v, list) and v and (
                            isinstance(v[0], (dict, list)) or isinstance(v[-1], (dict, list)))):
                        stack.append((v, f"{path}/{escape(k)}"))  # (arrays of plain values are skipped)
            elif isinstance(value, list):
                stack.extend((v, f"{path}/{i}") for i, v in enumerate(value) if isinstance(v, (dict, list)))

    # -- resources ---------------------------------------------------------------------------
    def _resolve_uri(self, uri: str, path: str, kind: str):
        """(bytes, media type or None) for a URI, or raise _Unavailable(reason)."""
        if uri.startswith("data:"):
            head, sep, payload = uri[5:].partition(",")
            if not sep:
                raise _Unavailable("malformed data URI (no ',')", "invalid")
            parts = head.split(";")
            media = parts[0].strip().lower() or None
            params = parts[1:]
            is_b64 = bool(params) and params[-1].strip().lower() == "base64"
            if is_b64:
                params = params[:-1]
            if media is not None and not re.match(r"^[a-z0-9!#$&^_.+\-]+/[a-z0-9!#$&^_.+\-]+$", media):
                raise _Unavailable(f"malformed data URI media type {media!r}", "invalid")
            if any("=" not in q or not q.split("=", 1)[0].strip() for q in params):
                raise _Unavailable("malformed data URI parameters", "invalid")
            if is_b64:
                if len(payload) * 3 // 4 > self.limits.resource_bytes:
                    raise _Unavailable(f"data URI over the limit of {self.limits.resource_bytes} bytes", "invalid")
                try:
                    data = base64.b64decode(payload, validate=True)
                except (binascii.Error, ValueError) as exc:
                    raise _Unavailable(f"malformed base64 in data URI ({exc})", "invalid") from None
            else:
                data = urllib.parse.unquote_to_bytes(payload)
            return data, media
        m = _SCHEME_RE.match(uri)
        if m or uri.startswith(("/", "\\")) or uri.startswith("//") or uri == "" or uri.startswith(":"):
            if uri.startswith(":") or uri == "":
                raise _Unavailable(f"invalid URI {uri!r}", "invalid")
            raise _Unavailable(f"URI {uri[:80]!r} is not relative: only data: URIs and paths relative to the "
                               f"asset's folder are loaded", "remote")
        if self.base_dir is None:
            raise _Unavailable(f"external file {uri!r} (no base folder given)", "io")
        rel = urllib.parse.unquote(uri.split("#", 1)[0].split("?", 1)[0])
        if "\x00" in rel:
            raise _Unavailable("invalid URI (NUL character)", "invalid")
        full = self.base_dir / rel
        try:
            size = full.stat().st_size
            if not full.is_file():
                raise _Unavailable(f"{rel!r} is not a file", "io")
            if size > self.limits.resource_bytes:
                raise _Unavailable(f"{rel!r} is {size} bytes, over the limit of {self.limits.resource_bytes}", "limit")
            # read once per load: buffers may share a file, each its own part of it (30 buffers of 36 bytes
            # over one 300 MB file had read it 30 times: found in review)
            key = full.resolve()
            if key not in self._files:
                self._files[key] = full.read_bytes()
            return self._files[key], None
        except OSError as exc:
            raise _Unavailable(f"cannot read {rel!r}: {exc.strerror or exc}", "io") from None

    def _buffer(self, node: Node, index: int) -> BufferDef:
        length = node.int("byteLength", required=True, minimum=1)
        uri = node.str("uri")
        node.str("name", "")
        buf = BufferDef(index, node.path, length, uri)
        if uri is None:
            if index == 0 and self.bin is not None:
                data = self.bin
                if len(data) < length:
                    raise node.err("byteLength", f"byteLength {length} is larger than the GLB BIN chunk ({len(data)})")
                if len(data) - length > 3:
                    self.warn(f"{node.path}: the GLB BIN chunk ({len(data)} bytes) is larger than byteLength {length}")
                buf.data = memoryview(data)[:length]
            elif index == 0 and self.bin is None and self._is_glb_file():
                raise node.err(None, "the buffer refers to the GLB BIN chunk, but the file has none")
            else:
                buf.unavailable = "the buffer has no uri (a placeholder)"
                return buf
        else:
            try:
                data, media = self._resolve_uri(uri, node.sub("uri"), "buffer")
            except _Unavailable as why:
                if why.kind == "remote":
                    buf.unavailable = str(why)
                    self.warn(f"{node.path}/uri: {why}; the buffer is not loaded")
                    return buf
                raise node.err("uri", str(why)) from None
            if media is not None and media not in ("application/octet-stream", "application/gltf-buffer"):
                raise node.err("uri", f"a buffer data URI must be application/octet-stream or "
                                      f"application/gltf-buffer, not {media!r}")
            if uri.startswith("data:") and self._is_glb_file():
                self.warn(f"{node.path}/uri: a data URI in a GLB (the BIN chunk is the usual place)")
            if len(data) < length:
                raise node.err("byteLength", f"byteLength {length} is more than the data holds ({len(data)} bytes)")
            # data past byteLength is not the buffer's (one .bin may hold several buffers of different
            # lengths, as Khronos' SimpleMaterial sample does: it had been refused, found in a journey)
            buf.data = memoryview(data)[:length] if len(data) > length else data
        self._total_bytes += length
        if self._total_bytes > self.limits.total_buffer_bytes:
            raise node.err(None, f"buffers total {self._total_bytes} bytes, over the limit of "
                                 f"{self.limits.total_buffer_bytes}")
        return buf

    def _is_glb_file(self) -> bool:
        return self.bin is not None or getattr(self, "_glb", False)

    # -- samplers, images, textures, materials ------------------------------------------------
    def _sampler(self, node: Node) -> dict:
        mag = node.enum("magFilter", MAG, what="magFilter")
        mn = node.enum("minFilter", MIN, what="minFilter")
        ws = node.enum("wrapS", WRAP, 10497, what="wrapS")
        wt = node.enum("wrapT", WRAP, 10497, what="wrapT")
        node.str("name", "")
        min_f, mip_f = MIN[mn] if mn is not None else ("linear", "linear")
        return {"mag_filter": MAG.get(mag, "linear"), "min_filter": min_f, "mipmap_filter": mip_f,
                "wrap_s": WRAP[ws if ws is not None else 10497], "wrap_t": WRAP[wt if wt is not None else 10497]}

    def _image_def(self, node: Node, index: int) -> dict:
        has_uri, has_view = node.has("uri"), node.has("bufferView")
        if has_uri == has_view:
            raise node.err(None, "an image must have exactly one of 'uri' and 'bufferView'")
        mime = node.enum("mimeType", ("image/png", "image/jpeg", "image/webp"), kind="str", what="image mimeType")
        if node.has("mimeType") and mime is None:
            mime = node.str("mimeType")
        if mime == "image/webp" and "EXT_texture_webp" not in self.used:
            raise node.err("mimeType", "image/webp needs the EXT_texture_webp extension declared")
        d = {"index": index, "path": node.path, "name": node.str("name", ""), "mime": mime, "uri": None, "view": -1}
        if has_view:
            d["view"] = node.ref("bufferView", len(self.views), "bufferView", required=True)
            if not node.has("mimeType"):
                raise node.err("bufferView", "an image in a bufferView needs a mimeType")
            bv = self.views[d["view"]]
            if bv.byte_stride is not None:
                raise node.err("bufferView", f"bufferView {d['view']} of an image must not have byteStride")
            if bv.target is not None:
                raise node.err("bufferView", f"bufferView {d['view']} of an image must not have a target")
            if bv.role not in (None, "other"):
                raise node.err("bufferView", f"bufferView {d['view']} is also used as {bv.role} data")
            bv.role = "other"
        else:
            uri = node.str("uri")
            d["uri"] = uri
            if uri.startswith("data:"):
                media = uri[5:].partition(",")[0].split(";")[0].strip().lower()
                allowed = {"image/png", "image/jpeg"} | ({"image/webp"} if "EXT_texture_webp" in self.used else set())
                if "," in uri and mime is not None and media in allowed and media != mime:
                    raise node.err("uri", f"the data URI says {media!r} but mimeType is {mime!r}")
                d["data_media"] = media if "," in uri else None
                d["allowed_media"] = allowed
        return d

    def _texture(self, node: Node) -> GltfTexture:
        tex = GltfTexture(name=node.str("name", ""))
        tex.sampler = node.ref("sampler", len(self.samplers), "sampler")
        tex.image = node.ref("source", len(self.arrays["images"]), "image")
        ext = node.extensions()
        if "EXT_texture_webp" in ext:
            webp = ext["EXT_texture_webp"].ref("source", len(self.arrays["images"]), "image")
            if webp >= 0:
                tex.image = webp  # Pillow decodes WebP, so the extension's source is preferred
        if tex.sampler >= 0:
            for k, v in self.samplers[tex.sampler].items():
                setattr(tex, k, v)
        return tex

    def _texinfo(self, node: Node | None, key: str):
        info = node.obj(key) if node is not None else None
        if info is None:
            return None, info
        index = info.ref("index", len(self.asset.textures), "texture", required=True)
        tc = info.int("texCoord", 0, minimum=0)
        if tc > 1:  # (gltf_scene draws it with set 0, not set 1: that holds other coordinates)
            self.warn(f"{info.path}/texCoord: TEXCOORD_{tc} is not loaded (only sets 0 and 1); the texture "
                      f"is drawn with TEXCOORD_0")
        for name in info.extensions():
            if name not in SUPPORTED_EXTENSIONS:
                self.warn(f"{info.path}/extensions/{name}: ignored")
        return (index, tc), info

    def _material(self, node: Node) -> GltfMaterial:
        m = GltfMaterial(name=node.str("name", ""))
        pbr = node.obj("pbrMetallicRoughness")
        if pbr is not None:
            m.base_color_factor = pbr.numbers("baseColorFactor", 4, m.base_color_factor, minimum=0.0, maximum=1.0)
            m.base_color_texture, _ = self._texinfo(pbr, "baseColorTexture")
            m.metallic_factor = pbr.num("metallicFactor", 1.0, minimum=0.0, maximum=1.0)
            m.roughness_factor = pbr.num("roughnessFactor", 1.0, minimum=0.0, maximum=1.0)
            m.metallic_roughness_texture, _ = self._texinfo(pbr, "metallicRoughnessTexture")
        m.normal_texture, info = self._texinfo(node, "normalTexture")
        if info is not None:
            m.normal_scale = info.num("scale", 1.0)
        m.occlusion_texture, info = self._texinfo(node, "occlusionTexture")
        if info is not None:
            m.occlusion_strength = info.num("strength", 1.0, minimum=0.0, maximum=1.0)
        m.emissive_texture, _ = self._texinfo(node, "emissiveTexture")
        m.emissive_factor = node.numbers("emissiveFactor", 3, m.emissive_factor, minimum=0.0, maximum=1.0)
        mode = node.enum("alphaMode", ("OPAQUE", "MASK", "BLEND"), "OPAQUE", kind="str", what="alphaMode")
        m.alpha_mode = mode or "OPAQUE"
        m.alpha_cutoff = node.num("alphaCutoff", 0.5, minimum=0.0)
        if node.has("alphaCutoff") and m.alpha_mode != "MASK":
            self.warn(f"{node.path}/alphaCutoff: only used with alphaMode MASK")
        m.double_sided = node.bool("doubleSided", False)
        ext = node.extensions()
        if "KHR_materials_emissive_strength" in ext:
            m.emissive_strength = ext["KHR_materials_emissive_strength"].num("emissiveStrength", 1.0, minimum=0.0)
        if "KHR_materials_unlit" in ext:
            m.unlit = True
        return m

    def _camera(self, node: Node) -> GltfCamera:
        name = node.str("name", "")
        has_p, has_o = node.has("perspective"), node.has("orthographic")
        if has_p and has_o:
            raise node.err(None, "a camera must not have both 'perspective' and 'orthographic'")
        ctype = node.enum("type", ("perspective", "orthographic"), required=True, kind="str", what="camera type")
        if ctype is None:
            return GltfCamera(name, "unknown")
        sub = node.obj(ctype, required=True)
        if ctype == "perspective":
            cam = GltfCamera(name, ctype)
            cam.yfov = sub.num("yfov", required=True, exclusive_minimum=0.0)
            if cam.yfov >= math.pi:
                self.warn(f"{sub.path}/yfov: {cam.yfov} rad is not less than pi")
            cam.aspect = sub.num("aspectRatio", None, exclusive_minimum=0.0)
            cam.znear = sub.num("znear", required=True, exclusive_minimum=0.0)
            cam.zfar = sub.num("zfar", None, exclusive_minimum=0.0)
            if cam.zfar is not None and cam.zfar <= cam.znear:
                raise sub.err("zfar", f"zfar {cam.zfar} must be greater than znear {cam.znear}")
            return cam
        cam = GltfCamera(name, ctype)
        cam.xmag = sub.num("xmag", required=True)
        cam.ymag = sub.num("ymag", required=True)
        cam.znear = sub.num("znear", required=True, minimum=0.0)
        cam.zfar = sub.num("zfar", required=True, exclusive_minimum=0.0)
        for k in ("xmag", "ymag"):
            if getattr(cam, k) == 0.0:
                raise sub.err(k, f"{k} must not be zero")
        if cam.zfar <= cam.znear:
            raise sub.err("zfar", f"zfar {cam.zfar} must be greater than znear {cam.znear}")
        return cam

    def _lights(self, root: Node) -> list:
        ext = root.extensions().get("KHR_lights_punctual")
        if ext is None:
            return []
        out = []
        for node in ext.objects("lights", required=True):
            name = node.str("name", "")
            ltype = node.enum("type", ("directional", "point", "spot"), required=True, kind="str", what="light type")
            light = GltfLight(name, ltype or "unknown")
            light.color = node.numbers("color", 3, (1.0, 1.0, 1.0), minimum=0.0, maximum=1.0)
            light.intensity = node.num("intensity", 1.0, minimum=0.0)
            light.range = node.num("range", None, exclusive_minimum=0.0)
            if light.range is not None and ltype == "directional":
                self.warn(f"{node.path}/range: ignored for a directional light")
                light.range = None
            spot = node.obj("spot", required=(ltype == "spot"))
            if spot is not None:
                if ltype != "spot":
                    self.warn(f"{node.path}/spot: ignored for a {ltype} light")
                else:
                    light.inner_cone_angle = spot.num("innerConeAngle", 0.0, minimum=0.0, maximum=math.pi / 2)
                    light.outer_cone_angle = spot.num("outerConeAngle", math.pi / 4, exclusive_minimum=0.0,
                                                      maximum=math.pi / 2)
                    if light.inner_cone_angle >= light.outer_cone_angle:
                        raise spot.err("outerConeAngle", f"outerConeAngle {light.outer_cone_angle} must be greater "
                                                         f"than innerConeAngle {light.inner_cone_angle}")
            out.append(light)
        return out

    # -- meshes (structure) -------------------------------------------------------------------
    def _fmt_error(self, acc: AccessorDef, path: str, want: str) -> GltfError:
        norm = " normalized" if acc.normalized else ""
        return self.error(path, f"accessor {acc.index} is {acc.type} {COMPONENT_NAMES.get(acc.component_type)}{norm};"
                                f" expected {want}")

    def _check_format(self, semantic: str, acc: AccessorDef, path: str, target: bool = False) -> None:
        q = "KHR_mesh_quantization" in self.used
        t, c, n = acc.type, acc.component_type, acc.normalized
        base = semantic.split("_")[0] if not semantic.startswith("_") else "_"
        if base == "_":
            if c == UI:
                raise self.error(path, "custom attributes must not use UNSIGNED_INT components")
            return
        if target:
            if base in ("POSITION", "NORMAL", "TANGENT"):
                ok = t == "VEC3" and (c == F or (q and c in (B, S) and (n or base == "POSITION")))
                want = "VEC3 FLOAT" + (" (or BYTE/SHORT with KHR_mesh_quantization)" if q else "")
            elif base == "TEXCOORD":
                ok = t == "VEC2" and (c == F or (c in (B, UB, S, US) and n))
                want = "VEC2 FLOAT or normalized integers"
            else:  # COLOR
                ok = t in ("VEC3", "VEC4") and (c == F or (c in (B, UB, S, US) and n))
                want = "VEC3/VEC4 FLOAT or normalized integers"
        elif base == "POSITION":
            ok = t == "VEC3" and (c == F or (q and c in (B, UB, S, US)))
            want = "VEC3 FLOAT" + (" or integers (KHR_mesh_quantization)" if q else "")
        elif base in ("NORMAL", "TANGENT"):
            vec = "VEC3" if base == "NORMAL" else "VEC4"
            ok = t == vec and (c == F or (q and c in (B, S) and n))
            want = f"{vec} FLOAT" + (" or normalized BYTE/SHORT (KHR_mesh_quantization)" if q else "")
        elif base == "TEXCOORD":
            ok = t == "VEC2" and (c == F or (c in (UB, US) and n) or (q and c in (B, UB, S, US)))
            want = "VEC2 FLOAT or normalized UNSIGNED_BYTE/UNSIGNED_SHORT"
        elif base == "COLOR":
            ok = t in ("VEC3", "VEC4") and (c == F or (c in (UB, US) and n))
            want = "VEC3/VEC4 FLOAT or normalized UNSIGNED_BYTE/UNSIGNED_SHORT"
        elif base == "JOINTS":
            ok = t == "VEC4" and c in (UB, US) and not n
            want = "VEC4 UNSIGNED_BYTE/UNSIGNED_SHORT"
        else:  # WEIGHTS
            ok = t == "VEC4" and (c == F or (c in (UB, US) and n))
            want = "VEC4 FLOAT or normalized UNSIGNED_BYTE/UNSIGNED_SHORT"
        if not ok:
            raise self._fmt_error(acc, path, want)

    def _attribute_set(self, attrs: Node, regex, accessors, target=False) -> dict:
        out = {}
        if not attrs.data:
            raise attrs.err(None, "must define at least one attribute")
        for name in attrs.data:
            p = attrs.sub(name)
            if not regex.match(name):
                raise self.error(p, f"invalid attribute semantic {name!r}")
            idx = attrs.ref(name, len(accessors), "accessor", required=True)
            acc = self.store.use(idx, "vertex", p)
            self._check_format(name, acc, p, target)
            out[name] = idx
        counts = {}
        for name, idx in out.items():
            counts.setdefault(self.accs[idx].count, name)
        if len(counts) > 1:
            first = next(iter(out))
            for name, idx in out.items():
                if self.accs[idx].count != self.accs[out[first]].count:
                    raise self.error(attrs.sub(name), f"accessor count {self.accs[idx].count} differs from "
                                                      f"{first}'s {self.accs[out[first]].count}")
        return out

    def _mesh_def(self, node: Node, index: int) -> dict:
        prims = []
        ntargets = None
        for pn in node.objects("primitives", required=True):
            attrs_node = pn.obj("attributes", required=True)
            attrs = self._attribute_set(attrs_node, _ATTR_RE, self.accs)
            for base in ("TEXCOORD", "COLOR", "JOINTS", "WEIGHTS"):
                sets = sorted(int(k.split("_")[1]) for k in attrs if k.startswith(base + "_"))
                if sets != list(range(len(sets))):
                    raise self.error(attrs_node.path, f"{base}_n sets must be numbered 0..n-1 without gaps, got {sets}")
            joints = {k.split("_")[1] for k in attrs if k.startswith("JOINTS_")}
            wsets = {k.split("_")[1] for k in attrs if k.startswith("WEIGHTS_")}
            if joints != wsets:
                raise self.error(attrs_node.path, "every JOINTS_n needs a WEIGHTS_n and vice versa")
            for k in joints:
                if self.accs[attrs[f"JOINTS_{k}"]].count != self.accs[attrs[f"WEIGHTS_{k}"]].count:
                    raise self.error(attrs_node.sub(f"WEIGHTS_{k}"), "JOINTS and WEIGHTS counts differ")
            if "POSITION" in attrs:
                pacc = self.accs[attrs["POSITION"]]
                if pacc.min is None or pacc.max is None:
                    raise self.error(attrs_node.sub("POSITION"), "a POSITION accessor must define min and max")
            indices = pn.ref("indices", len(self.accs), "accessor")
            if indices >= 0:
                acc = self.store.use(indices, "index", pn.sub("indices"))
                if acc.type != "SCALAR" or acc.component_type not in (UB, US, UI) or acc.normalized:
                    raise self._fmt_error(acc, pn.sub("indices"), "SCALAR UNSIGNED_BYTE/UNSIGNED_SHORT/UNSIGNED_INT")
            material = pn.ref("material", len(self.asset.materials), "material")
            mode = pn.enum("mode", range(7), 4, what="primitive mode")
            targets = []
            tlist = pn.objects("targets")
            if len(tlist) > self.limits.morph_targets:
                raise pn.err("targets", f"{len(tlist)} morph targets, over the limit of {self.limits.morph_targets}")
            for tn in tlist:
                t = self._attribute_set(tn, _TARGET_RE, self.accs, target=True)
                for name, idx in t.items():
                    if name not in attrs:
                        raise self.error(tn.sub(name), f"morph target attribute {name} has no base attribute")
                    if self.accs[idx].count != self.accs[attrs[name]].count:
                        raise self.error(tn.sub(name), f"morph target accessor count {self.accs[idx].count} differs "
                                                       f"from the base {self.accs[attrs[name]].count}")
                    if name == "POSITION" and (self.accs[idx].min is None or self.accs[idx].max is None):
                        raise self.error(tn.sub(name), "a POSITION accessor must define min and max")
                targets.append(t)
            if ntargets is None:
                ntargets = len(targets)
            elif ntargets != len(targets):
                raise pn.err("targets" if tlist else None, "all primitives of a mesh must have the same number of "
                                                           "morph targets")
            if material >= 0:
                mat = self.asset.materials[material]
                for slot, ref in mat.texture_refs().items():
                    if ref[1] <= 1 and f"TEXCOORD_{ref[1]}" not in attrs:
                        raise pn.err("material", f"material {material}'s {slot} uses TEXCOORD_{ref[1]}, which the "
                                                 f"primitive lacks")
            for name in pn.extensions():
                if name not in SUPPORTED_EXTENSIONS:
                    self.warn(f"{pn.path}/extensions/{name}: ignored")
            prims.append({"path": pn.path, "attrs": attrs, "indices": indices, "material": material, "mode": mode,
                          "targets": targets})
        weights = node.numbers("weights", None, ())
        if weights and len(weights) != (ntargets or 0):
            raise node.err("weights", f"{len(weights)} weights for {ntargets or 0} morph targets")
        return {"path": node.path, "name": node.str("name", ""), "prims": prims, "weights": weights,
                "ntargets": ntargets or 0}

    # -- nodes, scenes ------------------------------------------------------------------------
    def _node(self, node: Node, index: int) -> GltfNode:
        n_nodes = len(self.arrays["nodes"])
        name = node.str("name", "")
        children = node.refs("children", n_nodes, "node") or []
        mesh = node.ref("mesh", len(self.mesh_defs), "mesh")
        camera = node.ref("camera", len(self.asset.cameras), "camera")
        skin = node.ref("skin", len(self.arrays["skins"]), "skin")
        if skin >= 0 and mesh < 0:
            raise node.err("skin", "a node with a skin needs a mesh")
        weights = node.numbers("weights", None, ())
        if node.has("weights"):
            if mesh < 0:
                raise node.err("weights", "a node with weights needs a mesh")
            if len(weights) != self.mesh_defs[mesh]["ntargets"]:
                raise node.err("weights", f"{len(weights)} weights for {self.mesh_defs[mesh]['ntargets']} morph "
                                          f"targets")
        trs_keys = [k for k in ("translation", "rotation", "scale") if node.has(k)]
        out = GltfNode(name, -1, tuple(children), None, mesh=mesh, camera=camera, skin=skin,
                       weights=tuple(weights))
        if node.has("matrix"):
            if trs_keys:
                raise node.err("matrix", f"a node must not have both matrix and {'/'.join(trs_keys)}")
            vals = node.numbers("matrix", 16)
            m = np.array(vals, dtype=np.float64).reshape(4, 4).T  # column-major in the file
            if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
                raise node.err("matrix", f"the matrix's last row {m[3].tolist()} is not (0, 0, 0, 1): it is not a "
                                         f"TRS transform")
            a = m[:3, :3]
            g = a.T @ a
            d = np.sqrt(np.maximum(np.diag(g), 0.0))
            off = np.abs(g - np.diag(np.diag(g)))
            if (off > 1e-3 * np.outer(d, d) + 1e-300).any():
                raise node.err("matrix", "the matrix has shear: it does not decompose into translation, rotation, "
                                         "scale")
            out.matrix = m
        else:  # TRS: matrices are made for all nodes at once in _trs_matrices
            t = node.numbers("translation", 3, (0.0, 0.0, 0.0))
            r = node.numbers("rotation", 4, (0.0, 0.0, 0.0, 1.0), minimum=-1.0, maximum=1.0)
            s = node.numbers("scale", 3, (1.0, 1.0, 1.0))
            length = math.sqrt(sum(c * c for c in r))
            if length < 1e-6:
                raise node.err("rotation", "the rotation quaternion has zero length")
            if abs(length - 1.0) > 1e-5:
                self.warn(f"{node.path}/rotation: quaternion length {length:.6g} is not 1; normalised")
            out.translation, out.rotation, out.scale = t, r, s
        ext = node.extensions()
        lp = ext.get("KHR_lights_punctual")
        if lp is not None:
            if "KHR_lights_punctual" not in self.root.extensions():
                raise lp.err(None, "the node refers to a light, but the root has no KHR_lights_punctual lights")
            out.light = lp.ref("light", len(self.asset.lights), "light", required=True)
        return out

    def _hierarchy(self, node_defs, nodes: list) -> None:
        n = len(nodes)
        parents = np.full(n, -1, dtype=np.int64)
        for i, nd in enumerate(nodes):
            for j, c in enumerate(nd.children):
                if c == i:
                    raise self.error(f"/nodes/{i}/children/{j}", "a node cannot be its own child (node loop)")
                if parents[c] >= 0:
                    raise self.error(f"/nodes/{i}/children/{j}", f"node {c} is already a child of node {parents[c]}")
                parents[c] = i
        # loops: with one parent per node, a cycle is a parent chain that never reaches -1
        state = np.zeros(n, dtype=np.int8)  # 0 unknown, 1 on the current chain, 2 done
        depth = np.zeros(n, dtype=np.int64)
        for start in range(n):
            if state[start]:
                continue
            chain = []
            v = start
            while v >= 0 and state[v] == 0:
                state[v] = 1
                chain.append(v)
                v = int(parents[v])
            if v >= 0 and state[v] == 1:
                raise self.error(f"/nodes/{v}", "the node is part of a node loop")
            d = 0 if v < 0 else int(depth[v])
            for u in reversed(chain):
                d += 1
                depth[u] = d
                state[u] = 2
                if d > self.limits.hierarchy_depth:
                    raise self.error(f"/nodes/{u}", f"the node hierarchy is deeper than the limit of "
                                                    f"{self.limits.hierarchy_depth}")
        for i, nd in enumerate(nodes):
            nd.parent = int(parents[i])
        self.node_depth = depth
        # tree root of every node (for the scene and skin checks)
        roots = np.arange(n)
        order = np.argsort(depth, kind="stable")
        for i in order:
            if parents[i] >= 0:
                roots[i] = roots[parents[i]]
        self.tree_root = roots

    def _scene(self, node: Node, nodes: list) -> GltfScene:
        refs = node.refs("nodes", len(nodes), "node") or []
        for j, r in enumerate(refs):
            if nodes[r].parent >= 0:
                raise self.error(f"{node.sub('nodes')}/{j}", f"node {r} is not a root (its parent is node "
                                                             f"{nodes[r].parent})")
        return GltfScene(node.str("name", ""), refs)

    def _default_scene(self, asset: GltfAsset) -> None:
        if asset.default_scene < 0 and asset.scenes:
            asset.default_scene = 0
        if asset.default_scene >= 0:
            asset.scene_roots = list(asset.scenes[asset.default_scene].nodes)
        else:
            asset.scene_roots = [i for i, nd in enumerate(asset.nodes) if nd.parent < 0]
            if asset.nodes:
                self.warn("the file has no scene: every root node is shown")

    # -- skins ------------------------------------------------------------------------------
    def _all_zeros(self, p: dict) -> bool:
        """Primitive ``p`` draws nothing: its indices, or its positions where no morph target with
        POSITION or skin can move them apart, are all zeros (no bufferView, no sparse)."""
        if p["indices"] >= 0 and self.store.zero_filled(p["indices"]):
            return True
        return self.store.zero_filled(p["attrs"]["POSITION"]) and not _movable(p["attrs"], p["targets"])

    def _check_vertex_bytes(self, mesh_defs: list) -> None:
        """The vertex data the primitives will keep, counted per use (an accessor listed as many
        targets, or shared by many primitives, is decoded for each; a primitive keeps the vertices
        its triangles use) against GltfLimits.vertex_bytes, before anything is decoded."""
        limit = max(self.limits.vertex_bytes, 32 * self._total_bytes)
        total = 0
        for d in mesh_defs:
            for p in d["prims"]:
                if "POSITION" not in p["attrs"] or p["mode"] < 4 or self._all_zeros(p):  # skipped undecoded
                    continue  # (no POSITION, points and lines, all zeros)
                # the vertices it keeps: those its triangles use, at most its index count — or, to
                # be unwelded for flat normals (no NORMAL), one per triangle corner (found in review:
                # 3 vertices, 64 targets and 1.5 M indices had reached 21 GB)
                v = self.accs[p["attrs"]["POSITION"]].count
                n = self.accs[p["indices"]].count if p["indices"] >= 0 else v
                corners = 3 * (n // 3) if p["mode"] == 4 else 3 * max(n - 2, 0)  # (no triangle: skipped)
                kept = corners if "NORMAL" not in p["attrs"] else min(v, corners)
                for idx in _vertex_accessors(p):
                    acc = self.accs[idx]
                    if acc.decodable:
                        cols, rows = TYPES[acc.type]
                        total += kept * cols * rows * 4
                if total > limit:
                    raise self.error(p["path"], f"the primitives' vertex data (attributes and morph targets, "
                                                f"counted per use) reaches {total} bytes here, over the limit of "
                                                f"{limit} (GltfLimits.vertex_bytes)")

    def _skin_def(self, node: Node, index: int) -> dict:
        joints = node.refs("joints", len(self.asset.nodes), "node", required=True)
        skeleton = node.ref("skeleton", len(self.asset.nodes), "node")
        ibm = node.ref("inverseBindMatrices", len(self.accs), "accessor")
        if ibm >= 0:
            p = node.sub("inverseBindMatrices")
            acc = self.store.use(ibm, "other", p)
            if acc.type != "MAT4" or acc.component_type != F:
                raise self._fmt_error(acc, p, "MAT4 FLOAT")
            if acc.count < len(joints):
                raise self.error(p, f"{acc.count} inverse bind matrices for {len(joints)} joints")
        roots = {int(self.tree_root[j]) for j in joints}
        if len(roots) > 1:
            raise node.err("joints", "the joints do not share a common root")
        if skeleton >= 0:
            for j in joints:
                v = j
                while v >= 0 and v != skeleton:
                    v = self.asset.nodes[v].parent
                if v != skeleton:
                    raise node.err("skeleton", f"node {skeleton} is not an ancestor of joint {j}")
        return {"path": node.path, "name": node.str("name", ""), "joints": joints, "skeleton": skeleton, "ibm": ibm}

    def _skin_checks(self, asset: GltfAsset, skin_defs: list) -> None:
        scene_roots = [set(s.nodes) for s in asset.scenes]
        for i, nd in enumerate(asset.nodes):
            if nd.mesh < 0:
                continue
            md = self.mesh_defs[nd.mesh]
            if nd.skin >= 0:
                for p in md["prims"]:
                    if "JOINTS_0" not in p["attrs"] or "WEIGHTS_0" not in p["attrs"]:
                        raise self.error(f"/nodes/{i}", f"the node has a skin, but mesh {nd.mesh} lacks JOINTS_0/"
                                                        f"WEIGHTS_0")
                joints = skin_defs[nd.skin]["joints"]
                for roots in scene_roots:
                    if int(self.tree_root[i]) in roots and any(int(self.tree_root[j]) not in roots for j in joints):
                        raise self.error(f"/nodes/{i}", f"skin {nd.skin}'s joints are not in the scene of this node")
                if nd.translation is not None and (np.any(nd.translation) or not np.array_equal(
                        nd.rotation, [0, 0, 0, 1]) or not np.array_equal(nd.scale, [1, 1, 1])):
                    self.warn(f"/nodes/{i}: the transform of a skinned mesh's node is ignored")
            elif any("JOINTS_0" in p["attrs"] for p in md["prims"]):
                self.warn(f"/nodes/{i}: mesh {nd.mesh} is skinned but the node has no skin; drawn unskinned")

    def _skin_data(self, d: dict) -> GltfSkin:
        n = len(d["joints"])
        ibm_data = d["ibm"] >= 0 and self.store.available(d["ibm"]) and not self.store.zero_filled(d["ibm"])
        if d["ibm"] >= 0 and not ibm_data:
            self.warn(f"{d['path']}/inverseBindMatrices: accessor {d['ibm']} has no data; identity matrices used")
        if ibm_data:
            self.where = self.accs[d["ibm"]].path
            raw = self.store.raw(d["ibm"])[:n].astype(np.float64)
            ibm = raw.reshape(n, 4, 4).transpose(0, 2, 1)  # column-major -> row-major
            bad = ~np.all(np.abs(ibm[:, 3, :] - [0.0, 0.0, 0.0, 1.0]) <= 1e-6, axis=1)
            if bad.any():
                raise self.error(f"{d['path']}/inverseBindMatrices", f"inverse bind matrix {int(np.argmax(bad))} is "
                                                                     f"not affine (last row not 0, 0, 0, 1)")
        else:
            ibm = np.tile(np.eye(4), (n, 1, 1))
        return GltfSkin(d["name"], np.asarray(d["joints"], dtype=np.int32), ibm, d["skeleton"])

    def _joint_checks(self, asset: GltfAsset) -> None:
        """JOINTS_n must index the joints of every skin the mesh is drawn with."""
        for nd in asset.nodes:
            if nd.mesh < 0 or nd.skin < 0:
                continue
            nj = len(asset.skins[nd.skin].joints)
            for p in self.mesh_defs[nd.mesh]["prims"]:
                for name, idx in p["attrs"].items():
                    if name.startswith("JOINTS_") and self.store.available(idx):
                        j = self.store.raw(idx)
                        if len(j) and int(j.max()) >= nj:
                            raise self.error(f"{p['path']}/attributes/{name}", f"joint index {int(j.max())} is out "
                                                                              f"of range (skin {nd.skin} has {nj})")

    # -- animations ---------------------------------------------------------------------------
    def _animation_def(self, node: Node, index: int) -> dict:
        samplers = []
        for sn in node.objects("samplers", required=True):
            inp = sn.ref("input", len(self.accs), "accessor", required=True)
            out = sn.ref("output", len(self.accs), "accessor", required=True)
            interp = sn.enum("interpolation", ("LINEAR", "STEP", "CUBICSPLINE"), "LINEAR", kind="str",
                             what="interpolation")
            acc = self.store.use(inp, "other", sn.sub("input"))
            if acc.type != "SCALAR" or acc.component_type != F:
                raise self._fmt_error(acc, sn.sub("input"), "SCALAR FLOAT")
            if acc.min is None or acc.max is None:
                raise sn.err("input", "an animation input accessor must define min and max")
            if interp == "CUBICSPLINE" and acc.count < 2:
                raise sn.err("input", "CUBICSPLINE needs at least two keyframes")
            self.store.use(out, "other", sn.sub("output"))
            samplers.append({"path": sn.path, "input": inp, "output": out, "interp": interp or "LINEAR"})
        channels = []
        seen = {}
        for j, cn in enumerate(node.objects("channels", required=True)):
            s = cn.ref("sampler", len(samplers), "animation sampler", required=True)
            tn = cn.obj("target", required=True)
            tnode = tn.ref("node", len(self.asset.nodes), "node")
            path = tn.enum("path", ("translation", "rotation", "scale", "weights"), required=True, kind="str",
                           what="animation target path")
            if path is None or tnode < 0:
                continue
            key = (tnode, path)
            if key in seen:
                raise self.error(f"{node.sub('channels')}/{seen[key]}/target",
                                 f"channels {seen[key]} and {j} both target node {tnode} {path}")
            seen[key] = j
            nd = self.asset.nodes[tnode]
            if path != "weights" and nd.translation is None:
                raise tn.err(None, f"node {tnode} has a matrix, so its {path} cannot be animated")
            k = 1
            if path == "weights":
                k = self.mesh_defs[nd.mesh]["ntargets"] if nd.mesh >= 0 else 0
                if k == 0:
                    raise tn.err(None, f"node {tnode} has no morph targets to animate")
            sd = samplers[s]
            out = self.accs[sd["output"]]
            want = {"translation": ("VEC3", (F,)), "scale": ("VEC3", (F,)), "rotation": ("VEC4", (F, B, UB, S, US)),
                    "weights": ("SCALAR", (F, B, UB, S, US))}[path]
            if out.type != want[0] or out.component_type not in want[1] or (
                    out.component_type != F and not out.normalized):
                raise self._fmt_error(out, cn.sub("sampler"), f"{want[0]} FLOAT (or normalized integers)")
            n_in = self.accs[sd["input"]].count * (3 if sd["interp"] == "CUBICSPLINE" else 1) * k
            if out.count != n_in:
                raise cn.err("sampler", f"the output accessor has {out.count} elements, expected {n_in}")
            channels.append({"sampler": sd, "node": tnode, "path": path})
        return {"path": node.path, "name": node.str("name", ""), "channels": channels, "samplers": samplers}

    def _animation_data(self, d: dict) -> GltfAnimation:
        for sd in d["samplers"]:
            self.where = sd["path"]
            # an input without a bufferView is all zeros: one keyframe at 0, or a placeholder
            placeholder = self.store.zero_filled(sd["input"]) and self.accs[sd["input"]].count > 1
            sd["ok"] = self.store.available(sd["input"]) and self.store.available(sd["output"]) and not placeholder
            if not self.store.available(sd["input"]) or placeholder:
                continue
            t = self.store.raw(sd["input"])[:, 0]
            if (t < 0).any():
                raise self.error(f"{sd['path']}/input", "animation times must not be negative")
            if len(t) > 1 and not (np.diff(t) > 0).all():
                raise self.error(f"{sd['path']}/input", "animation times must strictly increase")
        chans = []
        for c in d["channels"]:
            sd = c["sampler"]
            if not sd["ok"]:
                self.warn(f"{sd['path']}: the sampler's accessors have no data; the channel is dropped")
                continue
            vals = self.store.floats(sd["output"])
            if c["path"] == "rotation":
                if sd["interp"] == "CUBICSPLINE":  # (in-tangent, value, out-tangent): only values are unit
                    keys = np.asarray(vals, np.float64).reshape(-1, 3, 4).copy()
                    q, bad = normalize_rows4(keys[:, 1])
                    keys[:, 1] = q
                    q = keys.reshape(-1, 4).astype(np.float32)
                else:
                    q, bad = normalize_rows4(vals)
                if bad:
                    self.warn(f"{sd['path']}/output: {bad} rotation keyframes are not unit quaternions; normalised")
                vals = q
            chans.append(GltfChannel(c["node"], c["path"], sd["interp"], self.store.floats(sd["input"])[:, 0].copy(),
                                     vals))
        return GltfAnimation(d["name"], chans)

    # -- meshes (data) ------------------------------------------------------------------------
    def _mesh_data(self, d: dict) -> GltfMesh:
        mesh = GltfMesh(name=d["name"], weights=d["weights"])
        for j, p in enumerate(d["prims"]):
            self.where = p["path"]
            prim = self._primitive(p, j, d["name"] or f"mesh{d['path'].rsplit('/', 1)[-1]}")
            if prim is not None:
                mesh.append(prim)
        return mesh

    def _influences(self, attrs: dict, path: str, rows=None) -> tuple:
        """(V, 4) joints and weights from JOINTS_n / WEIGHTS_n, n = 0, 1, … (of vertices ``rows``;
        None: all): with more than one set, each vertex keeps its 4 strongest influences (a warning
        names the vertices that had more; the weights are renormalised downstream)."""
        joints, weights = [], []
        k = 0
        while f"JOINTS_{k}" in attrs and f"WEIGHTS_{k}" in attrs:
            j = self.store.raw(attrs[f"JOINTS_{k}"])
            j = (j if rows is None else j[rows]).astype(np.int64).reshape(-1, 4)
            w = self.store.floats(attrs[f"WEIGHTS_{k}"], rows).astype(np.float64).reshape(-1, 4)
            if (self.store.raw(attrs[f"WEIGHTS_{k}"]) < 0).any():  # every vertex's (the spec's rule), kept or not
                raise self.error(f"{path}/attributes/WEIGHTS_{k}", "joint weights must not be negative")
            joints.append(j)
            weights.append(w)
            k += 1
        if k == 1:
            return joints[0], weights[0]
        j, w = np.concatenate(joints, axis=1), np.concatenate(weights, axis=1)
        many = (w > 0).sum(axis=1) > 4
        if many.any():
            ids = np.arange(len(w)) if rows is None else np.asarray(rows)  # (unwelded rows repeat vertices)
            self.warn(f"{path}/attributes/JOINTS_1: {len(np.unique(ids[many]))} of {len(np.unique(ids))} vertices have "
                      f"more than 4 joint influences (JOINTS_0 … JOINTS_{k - 1}); each keeps its 4 strongest, "
                      "renormalised")
        total = w.sum(axis=1)
        if (np.abs(total - 1.0) > 2e-2).any():  # glTF's sum is over every set
            self.warn(f"{path}/attributes/WEIGHTS_0: weights (over WEIGHTS_0 … WEIGHTS_{k - 1}) do not sum to 1; "
                      f"renormalised")
        keep = np.argsort(-w, axis=1, kind="stable")[:, :4]  # the strongest, the lower set first on ties
        kept = np.take_along_axis(w, keep, axis=1)
        s = kept.sum(axis=1, keepdims=True)
        # the 4 kept renormalised here (the dropped ones' share), so the check downstream stays quiet
        kept = np.where(s > 0, kept / np.where(s > 0, s, 1.0), kept)
        return np.take_along_axis(j, keep, axis=1), kept

    def _primitive(self, p: dict, index: int, name: str):
        attrs = p["attrs"]
        path = p["path"]
        for attr, idx in list(attrs.items()):  # check every attribute's data (NaN/inf) even if unused
            if self.store.available(idx):
                if not self.store.zero_filled(idx):  # (zeros need no check)
                    self.store.raw(idx)
            elif attr != "POSITION":
                self.warn(f"{path}/attributes/{attr}: accessor {idx} has no data; the attribute is ignored")
                attrs = {k: v for k, v in attrs.items() if k != attr}
        for t in p["targets"]:
            for idx in t.values():
                if self.store.available(idx) and not self.store.zero_filled(idx):
                    self.store.raw(idx)
        mode = p["mode"]
        if mode is None or mode < 4:
            names = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP"}
            self.warn(f"{path}/mode: {names.get(mode, 'unknown mode')} primitives are not drawn; skipped")
            return None
        if "POSITION" not in attrs:
            self.warn(f"{path}/attributes: no POSITION; the primitive is skipped")
            return None
        # all-zero positions or indices (an accessor without bufferView or sparse) draw nothing: skipped
        # before anything is decoded, as the spec's zeros would be a bomb (found in review: a 1 KB file
        # of 5,000,000-vertex zero primitives took 105 s and 4.4 GB)
        zeros = f"{path}: POSITION or indices have no bufferView (all zeros: nothing to draw); skipped"
        if p["indices"] >= 0 and self.store.zero_filled(p["indices"]):
            self.warn(zeros)
            return None
        v = self.accs[attrs["POSITION"]].count
        if p["indices"] >= 0 and self.store.available(p["indices"]):
            acc = self.accs[p["indices"]]
            idx = self.store.raw(p["indices"])[:, 0].astype(np.int64)
            restart = {UB: 0xFF, US: 0xFFFF, UI: 0xFFFFFFFF}[acc.component_type]
            if len(idx) and (idx == restart).any():
                raise self.error(f"{path}/indices", f"index value {restart} (primitive restart) is not allowed")
            if len(idx) and int(idx.max()) >= v:
                raise self.error(f"{path}/indices", f"index {int(idx.max())} is out of range (vertex count {v})")
        if self.store.zero_filled(attrs["POSITION"]) and not _movable(attrs, p["targets"]):
            # (after the indices' checks, which it does not change; morph targets or a skin could
            # still move the vertices apart: found in review, a shape held by its morph target)
            self.warn(zeros)
            return None
        if not self.store.available(attrs["POSITION"]) or (p["indices"] >= 0 and not self.store.available(
                p["indices"])):
            self.warn(f"{path}: POSITION or indices have no data (a placeholder buffer); skipped")
            return None
        if "JOINTS_0" in attrs and "WEIGHTS_0" not in attrs or "WEIGHTS_0" in attrs and "JOINTS_0" not in attrs:
            attrs = {k: v for k, v in attrs.items() if k not in ("JOINTS_0", "WEIGHTS_0")}
        v = self.accs[attrs["POSITION"]].count
        if p["indices"] < 0:
            idx = np.arange(v, dtype=np.int64)
        n = len(idx)
        if mode == 4:
            if n % 3:
                what = "indices" if p["indices"] >= 0 else "vertices (no indices)"
                self.warn(f"{path}: {n} {what} is not a multiple of 3; the last {n % 3} are dropped")
            tris = idx[: n - n % 3].reshape(-1, 3)
        elif mode == 5:
            k = np.arange(max(n - 2, 0))
            odd = k % 2
            tris = np.stack([idx[k], idx[k + 1 + odd], idx[k + 2 - odd]], axis=1) if len(k) else np.zeros((0, 3),
                                                                                                         np.int64)
        else:
            k = np.arange(max(n - 2, 0))
            tris = np.stack([idx[k + 1], idx[k + 2], np.full(len(k), idx[0] if n else 0)], axis=1) if len(k) else \
                np.zeros((0, 3), np.int64)
        if len(tris) == 0:  # nothing to draw (and its vertices would all be kept: found in review)
            self.warn(f"{path}: no triangles; skipped")
            return None
        has_normals = "NORMAL" in attrs
        # the vertices it keeps, taken from each decoded accessor before anything is converted (a
        # shared accessor is decoded once; converting it whole per use had let 64 targets of one
        # sparse 10⁶-vertex accessor reach 1.5 GB — found in review): without NORMAL one vertex per
        # triangle corner (unwelded for flat normals), else those its triangles use (primitives
        # sharing one vertex set, a batch per material, each keep their part)
        if not has_normals:
            rows = tris.reshape(-1)
            tris = np.arange(len(rows), dtype=np.int64).reshape(-1, 3)
        else:
            used = np.unique(tris)
            rows = used if len(used) < v else None
            if rows is not None:
                tris = np.searchsorted(used, tris)

        def take(idx):
            return self.store.floats(idx, rows).astype(np.float64)

        data = {"pos": take(attrs["POSITION"])}
        if "TEXCOORD_0" in attrs:
            data["uv0"] = take(attrs["TEXCOORD_0"])
        if "TEXCOORD_1" in attrs:
            data["uv1"] = take(attrs["TEXCOORD_1"])
        if "COLOR_0" in attrs:
            col = take(attrs["COLOR_0"])
            if col.shape[1] == 3:
                col = np.concatenate([col, np.ones((len(col), 1))], axis=1)
            if (col < 0).any() or (col > 1).any():
                self.warn(f"{path}/attributes/COLOR_0: values outside [0, 1] clamped")
                col = np.clip(col, 0.0, 1.0)
            data["color"] = col
        if "JOINTS_0" in attrs:
            data["joints"], data["weights"] = self._influences(attrs, path, rows)
        for t, target in enumerate(p["targets"]):  # morph target offsets (unwelded below with the rest)
            for tname, idx in target.items():
                if tname not in ("POSITION", "NORMAL", "TANGENT"):
                    self.warn(f"{path}/targets/{t}/{tname}: morph targets of {tname} are not applied")
                    continue
                if tname not in attrs:
                    continue
                if not self.store.available(idx):
                    self.warn(f"{path}/targets/{t}/{tname}: accessor {idx} has no data; the offsets are 0")
                    continue
                data[f"morph{t}_{tname}"] = take(idx)[:, :3]
        if has_normals:
            data["normal"] = take(attrs["NORMAL"])
            if "TANGENT" in attrs:
                data["tangent"] = take(attrs["TANGENT"])
        elif "TANGENT" in attrs:
            self.warn(f"{path}/attributes/TANGENT: ignored, because the primitive has no NORMAL")
        pos = data["pos"]
        v = len(pos)
        with np.errstate(all="ignore"):
            if has_normals:
                nrm, bad = normalize_rows(data["normal"])
                lens = np.sqrt((data["normal"] ** 2).sum(axis=1))
                if (np.abs(lens[~bad] - 1.0) > 1e-3).any():
                    self.warn(f"{path}/attributes/NORMAL: non-unit normals normalised")
                if bad.any():
                    self.warn(f"{path}/attributes/NORMAL: {int(bad.sum())} zero normals replaced by face normals")
                    nrm[bad] = compute_vertex_normals(pos, tris)[bad]
            else:
                nrm = compute_vertex_normals(pos, tris) if v else np.zeros((0, 3))
            uv0 = data.get("uv0", np.zeros((v, 2)))
            uv1 = data.get("uv1")
            if "tangent" in data:
                t4 = data["tangent"]
                tan, tbad = normalize_rows(t4[:, :3])
                lens = np.sqrt((t4[:, :3] ** 2).sum(axis=1))
                if (np.abs(lens[~tbad] - 1.0) > 1e-3).any():
                    self.warn(f"{path}/attributes/TANGENT: non-unit tangents normalised")
                w = np.where(t4[:, 3] < 0.0, -1.0, 1.0)
                if (np.abs(np.abs(t4[:, 3]) - 1.0) > 1e-3).any():
                    self.warn(f"{path}/attributes/TANGENT: w must be 1 or -1; its sign is used")
                if tbad.any():
                    tan[tbad] = any_orthogonal(nrm[tbad])
                tangents = np.concatenate([tan, w[:, None]], axis=1)
                gen_t = False
            else:
                uv_t = uv0
                mat = self.asset.material(p["material"])
                if mat.normal_texture is not None and mat.normal_texture[1] == 1 and uv1 is not None:
                    uv_t = uv1
                tangents = compute_tangents(pos, nrm, uv_t, tris) if v else np.zeros((0, 4))
                gen_t = True
        weights = None
        joints = None
        if "joints" in data:
            joints = data["joints"]
            w = data["weights"]
            s = w.sum(axis=1)
            if (np.abs(s - 1.0) > 2e-2).any():
                self.warn(f"{path}/attributes/WEIGHTS_0: weights do not sum to 1; renormalised")
            weights = np.where(s[:, None] > 0, w / np.where(s > 0, s, 1.0)[:, None], np.array([1.0, 0, 0, 0]))
            weights = weights.astype(np.float32)
            joints = joints.astype(np.uint16)
        kwargs = {}
        if uv1 is not None and "uv1" in {f.name for f in fields(Mesh)}:
            kwargs["uv1"] = uv1
        if "color" in data:
            kwargs["colors"] = data["color"]  # COLOR_0, clamped to [0, 1] above
        mesh = Mesh(pos, nrm, uv0, tangents, tris.reshape(-1), name=name, **kwargs)
        mesh.validate_finite()
        morph = self._morph_offsets(p, data, v, has_normals, gen_t, pos, nrm, tangents, tris, uv0, uv1, path)
        return GltfPrimitive(
            mesh=mesh, material=p["material"],
            uv1=None if uv1 is None else np.ascontiguousarray(uv1, dtype=np.float32),
            colors=None if "color" not in data else np.ascontiguousarray(data["color"], dtype=np.float32),
            joints=joints, weights=weights, mode=mode, index=index,
            normals_generated=not has_normals, tangents_generated=gen_t,
            morph_positions=morph.get("POSITION"), morph_normals=morph.get("NORMAL"),
            morph_tangents=morph.get("TANGENT"),
        )

    def _morph_offsets(self, p, data, v, has_normals, gen_t, pos, nrm, tangents, tris, uv0, uv1, path) -> dict:
        """(T, V, 3) float32 morph offsets per attribute ("POSITION", "NORMAL", "TANGENT"; {} without
        targets, or when no target moves anything): the file's, and for normals (tangents) the loader
        generated, the offsets that make them each target's own — exact at a single target's weight
        1, renormalised in between."""
        targets = range(len(p["targets"]))
        if not p["targets"]:
            return {}
        morph = {}
        for tname, keep in (("POSITION", True), ("NORMAL", has_normals), ("TANGENT", not gen_t)):
            if keep and any(f"morph{t}_{tname}" in data for t in targets):
                morph[tname] = np.stack([data.get(f"morph{t}_{tname}", np.zeros((v, 3))) for t in targets])
        dp = morph.get("POSITION", np.zeros((len(targets), v, 3)))
        if (not has_normals or gen_t) and np.abs(dp).max(initial=0.0) > 0:
            shapes = pos[None] + dp
            with np.errstate(all="ignore"):
                gen_n = np.stack([compute_vertex_normals(x, tris) for x in shapes]) if not has_normals else None
                if not has_normals:
                    morph["NORMAL"] = gen_n - nrm[None]
                if gen_t:
                    mat = self.asset.material(p["material"])
                    uv_t = uv1 if mat.normal_texture is not None and mat.normal_texture[1] == 1 and uv1 is not None \
                        else uv0
                    # one normal set per target (targets without NORMAL keep the base normals)
                    n_t = gen_n if gen_n is not None else \
                        np.broadcast_to(nrm[None] + morph.get("NORMAL", 0.0), shapes.shape)
                    morph["TANGENT"] = np.stack([compute_tangents(x, n, uv_t, tris)[:, :3] for x, n in zip(shapes, n_t)]) \
                        - tangents[None, :, :3]
        if not any(np.abs(a).max(initial=0.0) > 0 for a in morph.values()):
            return {}  # nothing moves (targets of other attributes only): no morph to run
        morph.setdefault("POSITION", np.zeros((len(targets), v, 3)))
        out = {k: np.asarray(a, np.float32) for k, a in morph.items()}
        if not np.isfinite(np.concatenate([a.reshape(-1) for a in out.values()])).all():
            raise self.error(f"{path}/targets", "morph target offsets contain NaN or inf")
        return out

    # -- images -------------------------------------------------------------------------------
    def _image_data(self, d: dict, srgb: bool) -> GltfImage:
        self.where = d["path"]
        try:
            if d["view"] >= 0:
                bv = self.views[d["view"]]
                buf = self.buffers[bv.buffer]
                if buf.data is None:
                    raise _Unavailable(f"buffer {bv.buffer} is not loaded")
                raw = bytes(memoryview(buf.data)[bv.byte_offset : bv.byte_offset + bv.byte_length])
            else:
                media = d.get("data_media")
                if media is not None and media not in d["allowed_media"]:
                    raise _Unavailable(f"the data URI's media type {media!r} is not one of "
                                       f"{sorted(d['allowed_media'])}", "invalid")
                raw, _ = self._resolve_uri(d["uri"], d["path"] + "/uri", "image")
            return self._decode_image(raw, d, srgb)
        except _Unavailable as why:
            self.warn(f"{d['path']}: {why}; its textures are drawn without it (a neutral texel in its place)")
        return GltfImage(d["name"], np.array(FALLBACK_RGBA, dtype=np.uint8).reshape(1, 1, 4), d["mime"], True, (1, 1))

    def _decode_image(self, raw: bytes, d: dict, srgb: bool) -> GltfImage:
        try:
            pixels = decode_image(raw, self.limits.image_pixels)
        except ImageDecodeError as why:
            raise _Unavailable(str(why)) from None
        h, w = pixels.shape[:2]
        limit = self.max_texture_size
        if limit is not None and max(w, h) > limit:
            # shrunk as the renderer shrinks to its device limit: straight alpha, sRGB in linear light
            pixels = shrink_texture(pixels, limit, srgb)
            self.warn(f"{d['path']}: {w}x{h} is larger than the maximum texture size {limit}; downscaled to "
                      f"{pixels.shape[1]}x{pixels.shape[0]}")
        return GltfImage(d["name"], np.ascontiguousarray(pixels), d["mime"], False, (w, h))

    # -- bounds -------------------------------------------------------------------------------
    def _bounds(self, asset: GltfAsset):
        world = asset._world
        visible = []
        stack = list(asset.scene_roots)
        while stack:
            i = stack.pop()
            visible.append(i)
            stack.extend(asset.nodes[i].children)
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        rigid: dict[int, list] = {}
        for i in visible:
            nd = asset.nodes[i]
            if nd.mesh < 0 or not asset.meshes[nd.mesh]:
                continue
            morphed = any(p.morph_positions is not None for p in asset.meshes[nd.mesh])
            if nd.skin >= 0 or morphed:  # the node's own shape: skinned, or at its morph weights
                for pts in skinned_positions(asset, i):
                    if len(pts):
                        lo = np.minimum(lo, pts.min(axis=0))
                        hi = np.maximum(hi, pts.max(axis=0))
            else:
                rigid.setdefault(nd.mesh, []).append(i)
        for m, nodes in rigid.items():
            mats = world[np.asarray(nodes)]  # (K, 4, 4)
            for prim in asset.meshes[m]:
                if prim.mesh.vertex_count == 0:
                    continue
                a, b = prim.mesh.aabb
                corners = np.array([[x, y, z, 1.0] for x in (a[0], b[0]) for y in (a[1], b[1]) for z in (a[2], b[2])])
                pts = np.einsum("kij,cj->kci", mats, corners)[..., :3].reshape(-1, 3)
                lo = np.minimum(lo, pts.min(axis=0))
                hi = np.maximum(hi, pts.max(axis=0))
        if not np.isfinite(lo).all():
            return None
        return lo, hi


def _vertex_accessors(p: dict):
    """The accessors of a primitive def's attributes and morph targets (per use: repeats kept)."""
    return (*p["attrs"].values(), *(j for t in p["targets"] for j in t.values()))


def _movable(attrs: dict, targets: list) -> bool:
    """What could move a primitive's all-zero positions apart: a skin, or a morph target with POSITION."""
    return "JOINTS_0" in attrs or any("POSITION" in t for t in targets)


def node_morph_weights(asset: GltfAsset, node: int) -> np.ndarray:
    """A node's morph weights at rest: the node's ``weights``, else its mesh's, else zeros."""
    nd = asset.nodes[node]
    gm = asset.meshes[nd.mesh]
    count = next((len(p.morph_positions) for p in gm if p.morph_positions is not None), 0)
    return np.asarray(nd.weights or getattr(gm, "weights", ()) or (0.0,) * count, np.float64)


def morphed_positions(prim: GltfPrimitive, weights) -> np.ndarray:
    """A primitive's positions (float64) at morph ``weights`` (its own without targets)."""
    pos = prim.mesh.positions.astype(np.float64)
    if prim.morph_positions is None or not len(weights):
        return pos
    return pos + np.einsum("t,tvi->vi", np.asarray(weights, np.float64), prim.morph_positions.astype(np.float64))


def _skinned_positions(prim: GltfPrimitive, skin: GltfSkin, world: np.ndarray, weights=()) -> np.ndarray:
    """Positions of a skinned primitive in the default pose (linear blend skinning, float64), at morph
    ``weights``."""
    pos = morphed_positions(prim, weights)
    if prim.joints is None or prim.weights is None or len(pos) == 0:
        return pos
    blend = skin_blend(prim, world[skin.joints] @ skin.inverse_bind_matrices)
    return np.einsum("vij,vj->vi", blend[:, :3, :3], pos) + blend[:, :3, 3]


def skin_blend(prim: GltfPrimitive, joint_matrices: np.ndarray) -> np.ndarray:
    """(V, 4, 4) float64 per-vertex matrices of linear blend skinning: the (J, 4, 4) joint matrices
    (world · inverse bind) blended by WEIGHTS_0 at JOINTS_0."""
    return np.einsum("vk,vkij->vij", prim.weights.astype(np.float64), joint_matrices[prim.joints.astype(np.int64)])


def skinned_positions(asset: GltfAsset, node: int) -> list:
    """Default-pose positions (float64, world space) of each primitive of a node's mesh: at the
    node's rest morph weights (node_morph_weights), then skinned, or moved by the node's world
    matrix where it has no skin."""
    nd = asset.nodes[node]
    if nd.mesh < 0:
        return []
    weights = node_morph_weights(asset, node)
    if nd.skin < 0:
        w = asset.world_matrices()[node]
        return [morphed_positions(p, weights) @ w[:3, :3].T + w[:3, 3] for p in asset.meshes[nd.mesh]]
    return [_skinned_positions(p, asset.skins[nd.skin], asset.world_matrices(), weights) for p in asset.meshes[nd.mesh]]


def normalize_rows4(q: np.ndarray) -> tuple[np.ndarray, int]:
    """Unit rows of (N, 4) quaternions and the number that were off by more than 1e-3 (zero rows -> identity)."""
    q = np.asarray(q, dtype=np.float64)
    length = np.sqrt((q * q).sum(axis=1))
    bad = int((np.abs(length - 1.0) > 1e-3).sum())
    zero = length < 1e-12
    out = q / np.where(zero, 1.0, length)[:, None]
    out[zero] = (0.0, 0.0, 0.0, 1.0)
    return out.astype(np.float32), bad


class _Unavailable(Exception):
    """A resource could not be fetched (internal; becomes a GltfError or a fallback).

    ``kind``: "invalid" (a malformed URI), "io" (a missing/unreadable file), "remote"
    (an absolute URI: never fetched), "limit" (over a size limit), "data" (undecodable).
    """

    def __init__(self, msg, kind="data"):
        super().__init__(msg)
        self.kind = kind
