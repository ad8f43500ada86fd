"""Scene files: a whole scene (render settings, camera, lights, objects) in TOML.

Load one with :func:`load_scene_file` (or :func:`parse_scene_text` for a
string); both return a :class:`SceneFile` holding the built
:class:`~prepass.scene.Scene`, the output ``size`` and the ``renderer`` name.
Every mistake in a file raises :class:`~prepass.errors.SceneFileError` whose
text is ``FILE:LINE: KEY: what is wrong``, e.g.
``scenes/demo.toml:14: light[2].range: must be > 0, got 0``. ``KEY`` is the
full key path; ``[[light]]`` and ``[[object]]`` entries are counted from 0 in
file order. When a required key is missing the line is that of its table's
header.

This docstring is the reference of the schema. The schema is public: keys are
added, never renamed. Conventions: right-handed world, +Y up, lengths in
metres, angles in degrees, colours are linear RGB. Integers are accepted
wherever a float is expected; booleans are never numbers. Every number must be
finite (TOML's ``inf``/``nan`` are rejected). Unknown keys are errors. A
file is UTF-8 text of at most 64 MiB (``MAX_FILE_BYTES``).

``[render]`` (optional table)
    ``size = [w, h]``
        Output size in pixels, integers in 1..16384. Default ``[1280, 720]``.
    ``renderer = "lightprepass"``
        One of :data:`RENDERERS`: ``"lightprepass"``, ``"forward"``,
        ``"deferred"``. Default ``"lightprepass"``.
    ``msaa = 1``
        Samples per pixel, 1 or 4 (lightprepass: a multisampled material
        pass over the single-sampled light buffer; forward; the deferred
        renderer has none, docs/renderers.md). ``--msaa`` overrides it; a
        ``--renderer deferred`` draws a file's 4 at 1 (said on stderr).
        Default ``1``.
    ``ambient = [r, g, b]``
        Uniform ambient radiance in cd/m² (each ≥ 0); it lights every surface
        as ``ambient × albedo``, the diffuse albedo (a pbr material's is its
        base colour × (1 − metallic): a metal gets none, docs/materials.md).
        Default ``[0, 0, 0]``.
    ``background = [r, g, b]``
        Radiance in cd/m² (each ≥ 0) of pixels no object covers. Default
        ``[0, 0, 0]``.
    ``ev100 = 0.0``
        Exposure value at ISO 100, in [-10, 30]; the image is scaled by
        ``1 / (1.2 · 2^ev100)`` before tone mapping. Default ``0``.

    Shadows (docs/shadows.md; they apply to lights with ``shadows = true``):

    ``shadows = true``
        false: no shadow maps at all (every light unshadowed).
    ``shadow_atlas = 4096``
        Side in texels of the shadow-map cache of point and spot lights, a
        power of two in 256..16384 (and within the device's limit). Default:
        4096, or the device's largest 2D texture if smaller.
    ``shadow_budget = 0``
        Atlas tiles drawn per frame at most, an integer in 0..2²⁰; 0: no limit.
    ``shadow_pcf = 1``
        Filter radius r of every shadow lookup, an integer in 0..3: the lit
        fraction over (2r + 1)² texels.
    ``cascades = 4``
        Cascades per directional light, an integer in 1..4.
    ``cascade_resolution = 2048``
        Texels per side of each cascade, an integer in 64..8192.
    ``cascade_lambda = 0.75``
        The split scheme, in [0, 1]: 0 uniform, 1 logarithmic.
    ``shadow_distance = 50``
        Metres from the camera that the cascades cover, in (0, 1e9], beyond the
        camera's ``near`` (where a directional light has shadows).
    ``cascade_blend = 0.1``
        Outer fraction of each cascade blended into the next, in [0, 0.5]
        (0: no blending).

    Ambient occlusion (docs/ssao.md; it darkens only the ambient term):

    ``ssao = true``
        Screen-space ambient occlusion (GTAO from the depth buffer). Default
        false.
    ``ssao_radius = 0.5``
        Metres within which occluders count, in (0, 1000].
    ``ssao_falloff = 0.6``
        Occluders fade out from this fraction of the radius to the radius,
        in [0, 1] (1: a hard edge).
    ``ssao_power = 1``
        The occlusion raised to this power, in [0, 8] (1: the physical
        value; more darkens).
    ``ssao_slices = 4``, ``ssao_steps = 4``
        Directions per pixel (1..16) and depth samples per side of each
        (1..32): quality against cost.
    ``ssao_resolution = "half"``
        ``"full"`` (default) or ``"half"``: computed on one pixel of every
        2×2 block, then upsampled — about 3× cheaper, softer contacts.

    One bounce of indirect light (docs/ssgi.md):

    ``ssgi = true``
        Screen-space indirect light: what the frame shows lights the surfaces
        near it once more (diffuse). Default false.
    ``ssgi_radius = 1.0``, ``ssgi_falloff = 0.6``, ``ssgi_slices = 4``, ``ssgi_steps = 4``
        As for ssao: how far light is gathered from, and the quality.
    ``ssgi_strength = 1``
        The bounce × this, in [0, 8] (1: physical).
    ``ssgi_resolution = "half"``
        As for ssao.

``[camera]`` (optional table; a perspective camera)
    ``position = [x, y, z]``
        Eye position in metres. Default ``[0, 2, 8]``.
    ``target = [x, y, z]``
        Point looked at; must differ from ``position``. Default ``[0, 0, 0]``.
    ``up = [x, y, z]``
        Up hint; must not be parallel to ``target − position``.
        Default ``[0, 1, 0]``.
    ``fov_deg = 50``
        Vertical field of view in degrees, in [0.1, 179]. Default ``50`` — on a
        physical camera too, unless ``focal_length_mm`` or ``model`` sets the lens.
        With a ``model`` it overrides the model's lens: the focal length becomes
        the one that gives this field of view on the model's sensor.
    ``near = 0.1``
        Near-plane distance in metres, ≥ 1e-9 (the far plane is at infinity,
        reverse-Z). Default ``0.1``.

    The physical camera (ranges are Filament's where it has them):

    ``model = "name"``
        A camera model (built-in — ``prepass cameras`` lists them — or a
        ``[camera_model."name"]`` of this file): sensor, lens, aperture,
        shutter, ISO, frame rate, colour and look at once; the keys below
        override it. Switch between frames with ``camera.model = "…"``.
    ``aperture = 16``
        f-number, in [0.5, 64].
    ``shutter = 0.008`` or ``"1/125"``
        Seconds the shutter is open, in [1/25000, 60].
    ``iso = 100``
        Sensor sensitivity, in [10, 204800].
        Any of ``aperture``, ``shutter``, ``iso``, ``model`` or
        ``auto_exposure`` makes the camera *physical*: the exposure is then
        1/(1.2·2^EV100) with EV100 = log2(N²/t · 100/S) (minus the
        compensation), ``[render] ev100`` is an error, and the camera's depth
        of field and motion blur are on (a model may turn them off). The
        defaults of the three are f/16, 1/125 s, ISO 100 ("sunny 16").
    ``sensor_mm = [w, h]``
        Sensor size in mm, each in [1, 100]. Default ``[36, 24]`` (full frame).
    ``sensor_fit = "crop"``
        How an image of another aspect than the sensor's records it:
        ``"crop"`` — the largest rectangle of the image's aspect on the
        sensor, as a real camera (a 16:9 image of a 3:2 sensor spans its
        width); ``"vertical"`` — the image's height spans the sensor's height;
        ``"horizontal"`` — its width the sensor's width. Default ``"crop"``,
        or ``"vertical"`` where ``fov_deg`` gives the field of view, or no key
        sets the lens (the image's vertical field of view is then that one).
    ``focal_length_mm = 50``
        Lens focal length in mm, in [1, 2000]; with the sensor it sets the
        vertical field of view 2·atan(h/2f) of an image of the sensor's
        aspect (of another, per ``sensor_fit``), so ``fov_deg`` is then an
        error unless it agrees (to 0.01°).
    ``focus_distance = 10``
        Metres to the plane in focus, in [0.01, 100000]. Default: the distance
        from ``position`` to ``target``.
    ``exposure_compensation = 0``
        EV added to the exposure, in [-10, 10] (+1 is twice as bright).
    ``white_balance_k = 6504``, ``tint = 0``
        The illuminant the camera neutralises, in [1000, 15000] K (6504 K with
        tint 0 leaves colours as they are), and its green (+) / magenta (−)
        offset in [-1, 1]. Default: no white balance; a ``tint`` alone shifts
        the neutral 6504 K.
    ``frame_rate = 24``
        Frames per second, in [1, 1000]: the time between frames that motion
        blur divides the shutter time by (1/48 s at 24 fps blurs half the
        motion, a 180° shutter).
    ``auto_exposure = false``, ``adaptation_speed = 2``
        Meter the scene (log-average luminance) instead of the aperture/
        shutter/ISO exposure; adapt at ``adaptation_speed`` (1/s, in [0, 100])
        over a sequence.
    ``tonemap = "aces"``, ``bloom``, ``vignette``, ``grain``, ``saturation``, ``contrast``
        The camera's look, as in a ``[camera_model]`` (below): the tone
        curve (``"aces"``, ``"reinhard"``, ``"hable"``, ``"linear"``), bloom,
        vignette and grain in [0, 1], saturation in [0, 4], contrast in
        [0.25, 4]; over a ``model``'s own. Default: the model's, else the
        default camera's (ACES; no bloom, vignette or grain: a look-only
        ``[camera]`` draws as no ``[camera]`` does but for the keys given).
        ``--camera-model`` replaces the whole look with the model's.
    Without any of the keys that make it physical, the lens and look keys
    above still apply (field of view, colour, look); the exposure stays
    ``[render] ev100`` and there is no depth of field or motion blur.

``[camera_model."name"]`` (zero or more; camera models this file defines)
    ``base = "name"`` — start from that model (built-in or defined earlier in
    the file); ``description = "…"``; and any of ``sensor_mm``,
    ``sensor_fit``, ``focal_length_mm``, ``aperture``, ``shutter``, ``iso``, ``frame_rate``,
    ``white_balance_k``, ``tint``, ``exposure_compensation``,
    ``auto_exposure`` (as in ``[camera]``), ``dof`` and ``motion_blur``
    (booleans: false makes a pinhole / an instantaneous shutter), ``tonemap``
    (``"aces"``, ``"reinhard"``, ``"hable"`` or ``"linear"``), ``bloom``,
    ``vignette``, ``grain`` (each in [0, 1]), ``saturation`` (in [0, 4]) and
    ``contrast`` (in [0.25, 4]). Unset settings come from ``base``, else the
    defaults: a 50 mm full-frame lens at sunny 16 (f/16, 1/125 s, ISO 100) with
    depth of field and motion blur on and no look — ``base = "pinhole"`` for none.

``[[light]]`` (zero or more; one table per light)
    ``type``
        Required: ``"directional"``, ``"point"`` or ``"spot"``.
    ``color = [r, g, b]``
        Linear colour, each ≥ 0. Default ``[1, 1, 1]``.
    ``intensity = 1.0``
        ≥ 0. Illuminance in lux for ``directional``; luminous intensity in
        candela for ``point`` and ``spot``. Default ``1``.
    ``direction = [x, y, z]``
        ``directional`` and ``spot`` only: the direction the light *travels*
        (from the light into the scene), non-zero, need not be unit length.
        Default ``[0, -1, 0]`` (straight down).
    ``position = [x, y, z]``
        ``point`` and ``spot`` only, required for them. Metres.
    ``range = 10``
        ``point`` and ``spot`` only, in (0, 1e15] metres (a wider volume would
        overflow the GPU's float32 clip coordinates): the light fades smoothly to
        exactly zero at this distance,
        ``Att(d) = clamp(1 − (d/range)⁴, 0, 1)² / d²``. Default ``10``.
    ``inner_angle_deg = 20``, ``outer_angle_deg = 30``
        ``spot`` only: half-angles of the cone in degrees from its axis, full
        intensity inside ``inner``, smooth falloff to zero at ``outer``;
        ``0 ≤ inner < outer ≤ 89``. Defaults ``20`` and ``30``.
    ``shadows = false``
        true: the light casts shadows (directional: cascaded shadow maps, the
        first four such lights; point and spot: tiles of the shadow atlas).
    ``shadow_kind = "cube"``
        ``point`` only: ``"cube"`` (a cube map, six atlas tiles) or
        ``"paraboloid"`` (a dual-paraboloid map, two tiles).
    A key that exists but not for the light's type (``range`` on a
    directional light, ``direction`` on a point light, …) is an error.

``[[object]]`` (zero or more; one table per object)
    ``shape``
        Required: ``"supershape"``, ``"sphere"``, ``"box"``, ``"plane"`` or ``"gltf"``.
    ``position = [x, y, z]``
        Translation in metres. Default ``[0, 0, 0]``.
    ``rotation_deg = [x, y, z]``
        XYZ Euler angles in degrees, applied X first (``R = Rz·Ry·Rx``).
        Default ``[0, 0, 0]``.
    ``scale = 1.0`` or ``[x, y, z]``
        Uniform or per-axis scale. A negative one mirrors the object (its
        winding and tangents follow), 0 flattens it, as ``Scene.add`` takes
        them. Default ``1``.
    ``positions = [[x, y, z], ...]``
        Instead of ``position`` (not with it): one object at each point —
        the same shape, material, rotation and scale, one mesh drawn
        instanced (``Scene.add_instances``) — at most ``MAX_INSTANCES``
        (1,000,000). For ``gltf``, one copy of the model at each point, at
        most ``MAX_GLTF_COPIES`` (10,000): each its own nodes and animation
        player (``--animation`` poses them all) and, with ``lights = true``,
        its own lights (a directional light once per copy); the file loaded
        once and its plain meshes drawn instanced (a skinned or morphed
        primitive is a mesh per copy). Error messages count the points from 0.
    Shape parameters (only those of the object's shape are allowed):

    ``supershape``
        ``r1 = [m, a, b, n1, n2, n3]`` — the longitude superformula, the profile
        around the vertical axis (Gielis): ``r(θ) = (|cos(mθ/4)/a|^n2 + |sin(mθ/4)/b|^n3)^(−1/n1)``;
        ``r2 = [m, a, b, n1, n2, n3]`` — the latitude one, pole to pole, default ``r1``
        (Bourke's r1(θ), r2(φ); prepass.geometry.supershape);
        ``preset = "name"`` (extension) — a named pair from
        ``prepass.geometry.PRESETS``, instead of ``r1``/``r2`` (exclusive with
        them). One of ``r1`` or ``preset`` is required.
        ``segments = [u, v]`` — integers, u in 3..4096 around, v in 2..4096
        from pole to pole, with at most 2²⁴ vertices: a supershape and a sphere
        have 2u + (u + 1)(v − 1) (so both are refused at 4096 × 4096, and at
        4096 × 4095); default: the geometry module's.
    ``sphere``
        ``radius = 1`` (> 0, metres); ``segments = [u, v]`` as above, default
        ``[32, 16]``.
    ``box``
        ``size = [x, y, z]`` (each > 0, metres), centred on ``position``.
        Default ``[1, 1, 1]``.
    ``plane``
        ``size = [x, z]`` (each > 0, metres), in the XZ plane facing +Y,
        centred on ``position``. Default ``[1, 1]``.
    ``gltf``
        ``path = "model.glb"`` — a glTF 2.0 file (.gltf or .glb), relative to
        the scene file. Its node hierarchy is added under one node with this
        object's position / rotation_deg / scale; its PBR materials are used
        (``[object.material]`` is not allowed). Its cameras are ignored (the
        scene file has its own); ``lights = true`` adds its
        KHR_lights_punctual lights (lux and candela, as the file's; a light
        with no range gets the distance where it falls to 10⁻⁴ lux, at least
        10 m: docs/scene.md) where its nodes put them, following them as
        they move or animate, without shadows. Default ``false``: the file's
        lights only.

``[object.material]`` (optional; belongs to the most recent ``[[object]]``;
an inline ``material = { ... }`` works too; the fields of ``Material``,
docs/materials.md):
    ``model = "blinn"``
        ``"blinn"`` (albedo, specular, power: the Light Pre-Pass's model) or
        ``"pbr"`` (albedo as the base colour, metallic, roughness, mapped to
        it as docs/materials.md says).
    ``albedo = [r, g, b]``
        Linear diffuse reflectance (pbr: the base colour), each in [0, 1].
        Default ``[0.8, 0.8, 0.8]``.
    ``specular = [r, g, b]``
        Linear specular colour, each in [0, 1]. Default ``[0.04, 0.04, 0.04]``.
    ``power = 32``
        Blinn-Phong exponent, in [1, 2048]. Default ``32``.
    ``double_sided = false``
        Draw the back faces too, shaded with the flipped normal (open
        surfaces, leaves, cloth). Default ``false``: back faces are culled.
    ``emissive = [r, g, b]``
        Emitted radiance relative to the exposure of the camera's settings
        (1 = exposed 1, white before the tone curve; under auto-exposure it
        is metered as radiance 1/exposure(settings): docs/materials.md), each
        ≥ 0 within float32 (as ``Material`` takes it). Default ``[0, 0, 0]``.
    ``alpha_mode = "opaque"``
        ``"mask"``: fragments whose opacity is below ``alpha_cutoff`` are cut
        out (in every pass, shadows included); ``"blend"``: drawn over the
        opaque image with ``opacity`` (docs/materials.md). Default ``"opaque"``.
    ``alpha_cutoff = 0.5``, ``opacity = 1``
        The cutoff ≥ 0 (above 1 every texel is cut, as ``Material`` takes
        it), the opacity in [0, 1].
    ``metallic = 0``, ``roughness = 0.5``
        pbr: each in [0, 1] (roughness perceptual). A key only the other
        model reads (``specular`` and ``power`` on a pbr material;
        ``metallic``, ``roughness`` and ``metallic_roughness_texture`` on a
        blinn one) is an error.
    ``base_color_texture``, ``metallic_roughness_texture``, ``normal_texture``,
    ``occlusion_texture``, ``emissive_texture``
        glTF's texture slots: an image file name (PNG, JPEG or WebP, relative
        to the scene file; at most 2²⁶ pixels), or a table ``{ path = "…",
        wrap_u, wrap_v = "repeat" | "mirror-repeat" | "clamp-to-edge", mag_filter,
        min_filter, mipmap_filter = "linear" | "nearest", mipmaps = true }``.
        Base colour and emission are sRGB-encoded, the others linear;
        metallic in B and roughness in G, occlusion in R (glTF's layout). The
        same file with the same sampler is one texture for every object.
    ``normal_scale = 1``, ``normal_map_kind = "tangent"``, ``occlusion_strength = 1``
        The normal map's XY scale and kind (``"tangent"`` or
        ``"derivative"``), the occlusion's strength in [0, 1].

``[[particles]]`` (zero or more; a point-sprite particle system each, drawn
over the opaque image, docs/particles.md):
    ``positions = [[x, y, z], ...]``
        Required: the points, world space, at least one.
    ``color = [r, g, b]``
        Radiance relative to the exposure (as ``emissive``), each in
        [0, 65504]. Default white.
    ``size = 4``, ``alpha = 1``
        Pixels before attenuation (0..4096) and opacity (0..1).
    ``attenuation = [a, b, c]``
        OpenGL's point attenuation: size · sqrt(1 / (a + b·d + c·d²)), each
        ≥ 0, not all 0. Default ``[1, 0, 0]`` (none).
    ``size_min = 0``, ``size_max = 4096``, ``fade_threshold = 1``
        The clamp of the attenuated size, and the size below which points fade.
    ``blend = "additive"``
        Or ``"alpha"`` (sorted, "over").
    ``soft_distance = 0``
        Metres of view depth over which a sprite fades out where it meets
        the scene behind it (soft particles; 0: a hard edge).
    ``texture = "spark.png"``
        The sprite over each particle's square (sRGB; its alpha multiplies the
        particle's): an image file or a texture table, as a material's
        textures (below ``[object.material]``). Default: solid squares.
    ``name``
        Names the system in errors.

``[passes.NAME]`` (optional tables; any option of a frame pass, over the
renderer's own options, for this scene's frames only):
    ``NAME`` is one of ``exposure``, ``dof``, ``motion_blur``, ``bloom``,
    ``tonemap`` (the PostFX chain: ``Scene.postfx_options``), ``csm``,
    ``shadow_atlas`` (shadows: ``LightSet.shadow_options``), ``ssao``,
    ``ssgi`` (``Scene.ssao_options``, ``ssgi_options``); its keys are that
    pass's option names (the ``Options`` dataclasses of ``prepass/passes``,
    listed in docs/postfx-*.md, docs/shadows.md, docs/ssao.md, docs/ssgi.md;
    ``msaa`` is ``[render]``'s), arrays for the per-channel ones, checked as
    the pass checks them — e.g. ``[passes.bloom] threshold = 2.0``,
    ``[passes.tonemap] gain = [1.1, 1.0, 0.9]``, ``[passes.csm]
    depth_bias = 2.0``, ``[passes.dof] samples = 64``. An option ``[render]``
    also sets (``shadow_pcf`` is ``csm`` and ``shadow_atlas`` ``pcf_radius``,
    ``ssao_radius`` is ``ssao`` ``radius``, …) is refused in one of the two.
    Options a camera decides (``enabled = None``, a bloom ``strength`` of
    None) are left to it unless given here.

Objects with identical shape definitions (same shape and same parameters)
share one :class:`~prepass.scene.Mesh`, so renderers draw them instanced.

Example::

    [render]
    size = [1280, 720]
    ambient = [0.03, 0.03, 0.04]

    [camera]
    position = [0, 3, 9]
    target = [0, 0.5, 0]

    [[light]]
    type = "directional"
    direction = [-0.4, -1, -0.3]
    intensity = 3.0

    [[light]]
    type = "point"
    position = [2, 1.5, 1]
    color = [1.0, 0.8, 0.6]
    intensity = 40
    range = 6

    [[object]]
    shape = "plane"
    size = [20, 20]

    [[object]]
    shape = "supershape"
    preset = "star"
    position = [0, 1, 0]
    [object.material]
    albedo = [0.7, 0.2, 0.2]
    power = 64
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError, SceneFileError
from ..scene import Camera, Material, Scene
from ..scene.camera import EV100_RANGE, FOV_RANGE_DEG, NEAR_MIN
from ..scene.materials import F32_MAX
from ..scene.tree import WORLD_LIMIT

#: renderer names a scene file may ask for in ``[render] renderer``
RENDERERS = ("lightprepass", "forward", "deferred")
DEFAULT_SIZE = (1280, 720)
MAX_SIZE = 16384
MAX_SEGMENTS = 4096
MAX_SPOT_ANGLE_DEG = 89.0
#: bytes a scene file may have (it is read whole; /dev/zero or a misnamed dump must not take the
#: machine's memory): far more than any hand-written scene, particle arrays included
MAX_FILE_BYTES = 64 * 2**20
FLOAT32_MAX = float(np.finfo(np.float32).max)  # scene numbers must fit the GPU's 32-bit floats
#: an object's position and scale components: its world matrix must stay inside the scene tree's
#: float32 margin (scene/tree.py WORLD_LIMIT), else the frame, not the file, would refuse it
OBJECT_LIMIT = WORLD_LIMIT
#: an error message shows nested arrays and tables this deep, then "…"
_SHOW_DEPTH = 4

LIGHT_TYPES = ("directional", "point", "spot")
SHAPES = ("supershape", "sphere", "box", "plane", "gltf")

_TOP_KEYS = ("render", "camera", "camera_model", "light", "object", "particles", "passes")
#: [passes.NAME] tables: the frame passes whose options a scene sets (over the renderer's), and
#: where they go — scene.postfx_options, scene.lights.shadow_options, scene.ssao/ssgi_options
_PASS_TABLES = ("exposure", "dof", "motion_blur", "bloom", "tonemap", "csm", "shadow_atlas", "ssao", "ssgi")


#: the [render] keys that set a pass option, by pass and option (shadow_options, screen_space_options)
_RENDER_SHORTCUTS = {
    "csm": {"enabled": "shadows", "pcf_radius": "shadow_pcf", "cascades": "cascades", "resolution": "cascade_resolution",
            "cascade_lambda": "cascade_lambda", "max_distance": "shadow_distance", "blend": "cascade_blend"},
    "shadow_atlas": {"enabled": "shadows", "atlas_size": "shadow_atlas", "update_budget": "shadow_budget",
                     "pcf_radius": "shadow_pcf"},
    **{p: {"enabled": p, **{o: f"{p}_{o}" for o in ("radius", "falloff", "slices", "steps", "resolution")},
           ("power" if p == "ssao" else "strength"): f"{p}_{'power' if p == 'ssao' else 'strength'}"}
       for p in ("ssao", "ssgi")},
}


def _pass_options_class(name: str):
    from ..passes.postfx import AutoExposureOptions, BloomOptions, DepthOfFieldOptions, MotionBlurOptions, ToneMapOptions
    from ..passes.shadows.atlas import AtlasOptions
    from ..passes.shadows.csm import CascadeOptions
    from ..passes.ssao import SSAOOptions
    from ..passes.ssgi import SSGIOptions

    return {"exposure": AutoExposureOptions, "dof": DepthOfFieldOptions, "motion_blur": MotionBlurOptions,
            "bloom": BloomOptions, "tonemap": ToneMapOptions, "csm": CascadeOptions, "shadow_atlas": AtlasOptions,
            "ssao": SSAOOptions, "ssgi": SSGIOptions}[name]


_RENDER_KEYS = ("size", "renderer", "msaa", "ambient", "background", "ev100", "shadows", "shadow_atlas",
                "shadow_budget", "shadow_pcf", "cascades", "cascade_resolution", "cascade_lambda", "shadow_distance",
                "cascade_blend",
                "ssao", "ssao_radius", "ssao_falloff", "ssao_power", "ssao_slices", "ssao_steps", "ssao_resolution",
                "ssgi", "ssgi_radius", "ssgi_falloff", "ssgi_strength", "ssgi_slices", "ssgi_steps", "ssgi_resolution")
_CAMERA_KEYS = ("position", "target", "up", "fov_deg", "near", "model", "aperture", "shutter", "iso", "sensor_mm",
                "sensor_fit", "focal_length_mm", "focus_distance", "exposure_compensation", "white_balance_k", "tint",
                "frame_rate", "auto_exposure", "adaptation_speed", "tonemap", "bloom", "vignette", "grain", "saturation",
                "contrast")
#: [camera] keys that make the camera physical (exposure from the camera)
_PHYSICAL_KEYS = ("aperture", "shutter", "iso", "model", "auto_exposure")
_MODEL_KEYS = ("base", "description", "sensor_mm", "sensor_fit", "focal_length_mm", "aperture", "shutter", "iso",
               "frame_rate", "white_balance_k", "tint", "exposure_compensation", "auto_exposure", "dof", "motion_blur", "tonemap",
               "bloom", "vignette", "grain", "saturation", "contrast")
_MATERIAL_KEYS = ("model", "albedo", "specular", "power", "metallic", "roughness", "double_sided", "emissive",
                  "alpha_mode", "alpha_cutoff", "opacity", "normal_scale", "normal_map_kind", "occlusion_strength",
                  "base_color_texture", "metallic_roughness_texture", "normal_texture", "occlusion_texture",
                  "emissive_texture")
#: material keys only one shading model reads (docs/materials.md "The two models")
_MODEL_ONLY = {"specular": "blinn", "power": "blinn", "metallic": "pbr", "roughness": "pbr",
               "metallic_roughness_texture": "pbr"}
#: a texture given as a table: its image file and the sampler (Texture's fields)
_TEXTURE_KEYS = ("path", "wrap_u", "wrap_v", "mag_filter", "min_filter", "mipmaps", "mipmap_filter")
_PARTICLE_KEYS = ("name", "positions", "color", "size", "alpha", "attenuation", "size_min", "size_max",
                  "fade_threshold", "blend", "soft_distance", "texture")
_LIGHT_KEYS = {
    "directional": ("type", "color", "intensity", "direction", "shadows"),
    "point": ("type", "color", "intensity", "position", "range", "shadows", "shadow_kind"),
    "spot": ("type", "color", "intensity", "direction", "position", "range", "inner_angle_deg", "outer_angle_deg",
             "shadows"),
}
_OBJECT_COMMON = ("shape", "position", "positions", "rotation_deg", "scale", "material")
#: the most objects one [[object]]'s ``positions`` places
MAX_INSTANCES = 1_000_000
#: the most copies of a glTF model one [[object]]'s ``positions`` places: each copy is its own
#: nodes, objects and AnimationPlayer (~2 ms each to add for the Fox sample, 20 s at the limit)
MAX_GLTF_COPIES = 10_000
_SHAPE_KEYS = {
    "supershape": ("r1", "r2", "preset", "segments"),
    "sphere": ("radius", "segments"),
    "box": ("size",),
    "plane": ("size",),
    "gltf": ("path", "lights"),
}


def check_pass_options(table: dict, where: str) -> dict:
    """{pass name: {option: value}} checked as a scene file's [passes.NAME] tables are (the passes
    of ``_PASS_TABLES``, their Options' names and checks), for options given elsewhere — the CLI's
    ``--pass`` (``where`` names it in the ParameterError)."""
    try:
        return _Builder("", where).pass_options(table, in_file=False)
    except SceneFileError as e:
        key = (e.key or "passes").removeprefix("passes").lstrip(".")
        raise ParameterError(f"{where} {key + ': ' if key else ''}{e.detail}") from None


def apply_pass_options(scene, options: dict) -> None:
    """Put checked pass options (``check_pass_options``) on ``scene``, over what it has, option by
    option: the PostFX passes' in ``scene.postfx_options``, csm and shadow_atlas in
    ``scene.lights.shadow_options``, ssao and ssgi in ``scene.ssao_options`` / ``ssgi_options``."""
    for name, opts in options.items():
        if name in ("csm", "shadow_atlas"):
            if not opts:
                continue
            shadow = dict(scene.lights.shadow_options or {})
            shadow[name] = {**shadow.get(name, {}), **opts}
            scene.lights.shadow_options = shadow
        elif name in ("ssao", "ssgi"):
            setattr(scene, f"{name}_options", {**getattr(scene, f"{name}_options"), **opts})
        else:
            scene.postfx_options = {**scene.postfx_options, name: {**scene.postfx_options.get(name, {}), **opts}}


@dataclass
class SceneFile:
    """What a scene file describes: the built scene plus how to render it."""

    scene: Scene
    size: tuple[int, int] = DEFAULT_SIZE  # output (width, height) in pixels
    renderer: str = "lightprepass"  # one of RENDERERS
    msaa: int = 1  # samples per pixel of the renderers with MSAA ([render] msaa)
    path: str | None = None  # the file it came from ("<string>" for parse_scene_text)
    camera_models: dict = field(default_factory=dict)  # the file's [camera_model."name"] models, by name
    animations: object = None  # a glTF file's AnimationPlayer (assets/gltf_animation.py), else None
    #: every [[object]]'s AnimationPlayer in the file's order (None for an object that is no glTF file
    #: or has no animations; a glTF object with ``positions`` has one per point, in their order):
    #: ``prepass render --animation`` poses each that has the animation; ``animations`` is the
    #: first of them, whose clips the viewer lists (and plays on every object)
    players: list = field(default_factory=list)
    #: the [[object]] index (from 0) of each of ``players`` (None: one per entry)
    player_objects: list | None = None

    @property
    def aspect(self) -> float:
        return self.size[0] / self.size[1]


# =============================================================================
# public entry points
# =============================================================================
def load_scene_file(path) -> SceneFile:
    """Read and build the scene file at ``path`` (str or path-like); see the module docstring."""
    if not isinstance(path, (str, os.PathLike)):
        raise ParameterError(f"scene file path must be a str or a path, got {path!r}")
    p = Path(os.fspath(path))
    name = str(p)
    try:
        if not p.exists():
            raise SceneFileError("scene file not found", path=name)
        if p.is_dir():
            raise SceneFileError("is a directory, not a scene file", path=name)
    except (OSError, ValueError) as e:  # a name the system refuses: too long, a NUL byte
        raise SceneFileError(f"cannot use this path: {getattr(e, 'strerror', None) or e}", path=name) from None
    try:
        with open(p, "rb") as f:  # at most one byte past the limit: a device or a pipe has no size
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise SceneFileError(f"cannot read scene file: {e.strerror or e}", path=name) from None
    if len(data) > MAX_FILE_BYTES:
        raise SceneFileError(f"scene file is over the limit of {MAX_FILE_BYTES} bytes ({MAX_FILE_BYTES >> 20} MiB); "
                             "is it the right file?", path=name)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise SceneFileError("scene file is not valid UTF-8 text", path=name, line=line) from None
    return parse_scene_text(text, path=name)


def parse_scene_text(text: str, path: str = "<string>") -> SceneFile:
    """Build a scene from TOML ``text``. ``path`` names it in errors and is where relative glTF
    paths start from (its folder; a name in <angle brackets>, the default, starts from the
    current directory)."""
    if not isinstance(text, str):
        raise ParameterError(f"parse_scene_text needs the scene file's text as a str (decode bytes with "
                             f".decode('utf-8'), or use load_scene_file(path)), got {type(text).__name__}")
    if not isinstance(path, (str, os.PathLike)):
        raise ParameterError(f"parse_scene_text path must be a str or a path (the file the text came from), "
                             f"got {path!r}")
    path = os.fspath(path)
    text = text.removeprefix("\ufeff")  # a byte-order mark, as open(..., encoding="utf-8") leaves it
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise SceneFileError("arrays or inline tables are nested too deeply to read", path=path) from None
    except ValueError as e:
        if not isinstance(e, tomllib.TOMLDecodeError):  # Python's limit on the digits of an int
            m = re.search(r"\d{4301}", text)
            raise SceneFileError(f"a number has too many digits ({e})", path=path,
                                 line=text[: m.start()].count("\n") + 1 if m else None) from None
        msg = str(e)
        m = re.search(r"\s*\(at line (\d+), column (\d+)\)\s*$", msg)
        if m:
            line = int(m.group(1))
            detail = f"TOML syntax error: {msg[: m.start()]} (column {m.group(2)})"
        else:
            m = re.search(r"\s*\(at end of document\)\s*$", msg)
            line = text.count("\n") + 1
            detail = f"TOML syntax error: {msg[: m.start()] if m else msg} (at end of file)"
        raise SceneFileError(detail, path=path, line=line) from None
    try:
        return _Builder(text, path).build(data)
    except RecursionError:  # (tomllib reads deeper arrays than the builder's checks walk)
        raise SceneFileError("arrays or inline tables are nested too deeply to check", path=path) from None


# =============================================================================
# locating keys in the text (tomllib keeps no positions)
# =============================================================================
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


class _ScanState:
    __slots__ = ("ml", "depth")

    def __init__(self):
        self.ml = None  # open multi-line string delimiter, or None
        self.depth = 0  # open [ / { nesting of a value spanning lines


def _skip_ws(s: str, i: int) -> int:
    while i < len(s) and s[i] in " \t":
        i += 1
    return i


def _parse_key(s: str, i: int):
    """Parse a (dotted, maybe quoted) TOML key at s[i:]; return (parts, end) or None."""
    parts = []
    n = len(s)
    while True:
        i = _skip_ws(s, i)
        if i >= n:
            return None
        c = s[i]
        if c == '"':
            j = i + 1
            while j < n and s[j] != '"':
                j += 2 if s[j] == "\\" else 1
            if j >= n:
                return None
            token = s[i : j + 1]
            try:
                parts.append(tomllib.loads(f"k = {token}")["k"])
            except tomllib.TOMLDecodeError:
                parts.append(token[1:-1])
            i = j + 1
        elif c == "'":
            j = s.find("'", i + 1)
            if j < 0:
                return None
            parts.append(s[i + 1 : j])
            i = j + 1
        else:
            m = _BARE_KEY.match(s, i)
            if not m:
                return None
            parts.append(m.group(0))
            i = m.end()
        i = _skip_ws(s, i)
        if i < n and s[i] == ".":
            i += 1
            continue
        return parts, i


def _scan_value(s: str, i: int, st: _ScanState) -> None:
    """Advance the string/bracket state over s[i:] (one line)."""
    n = len(s)
    while i < n:
        if st.ml == '"""':
            if s[i] == "\\":
                i += 2
            elif s.startswith('"""', i):
                st.ml = None
                i += 3
            else:
                i += 1
            continue
        if st.ml == "'''":
            j = s.find("'''", i)
            if j < 0:
                return
            st.ml = None
            i = j + 3
            continue
        c = s[i]
        if c == "#":
            return
        if s.startswith('"""', i) or s.startswith("'''", i):
            st.ml = s[i : i + 3]
            i += 3
            continue
        if c == '"':
            i += 1
            while i < n and s[i] != '"':
                i += 2 if s[i] == "\\" else 1
            i += 1
            continue
        if c == "'":
            j = s.find("'", i + 1)
            i = n if j < 0 else j + 1
            continue
        if c in "[{":
            st.depth += 1
        elif c in "]}":
            st.depth = max(0, st.depth - 1)
        i += 1


class _Locator:
    """Maps key paths (``("light", 2, "range")``) to the 1-based line they are on."""

    def __init__(self, text: str):
        self.lines: dict[tuple, int] = {}
        self._aot: dict[tuple, int] = {}  # array-of-tables path -> index of its latest element
        table: tuple = ()
        st = _ScanState()
        for lineno, s in enumerate(text.split("\n"), 1):
            if st.ml or st.depth > 0:
                _scan_value(s, 0, st)
                continue
            i = _skip_ws(s, 0)
            if i >= len(s) or s[i] in "#\r":
                continue
            if s[i] == "[":
                aot = s.startswith("[[", i)
                r = _parse_key(s, i + (2 if aot else 1))
                if r is not None:
                    table = self._header(r[0], aot)
                    for k in range(1, len(table) + 1):
                        self.lines.setdefault(table[:k], lineno)
                continue
            r = _parse_key(s, i)
            if r is None:
                continue
            parts, j = r
            j = _skip_ws(s, j)
            if j >= len(s) or s[j] != "=":
                continue
            full = table + tuple(parts)
            for k in range(len(table) + 1, len(full) + 1):
                self.lines.setdefault(full[:k], lineno)
            _scan_value(s, j + 1, st)

    def _header(self, parts, aot: bool) -> tuple:
        resolved: tuple = ()
        for k, name in enumerate(parts):
            resolved += (name,)
            if aot and k == len(parts) - 1:
                idx = self._aot.get(resolved, -1) + 1
                self._aot[resolved] = idx
                resolved += (idx,)
            elif resolved in self._aot:
                resolved += (self._aot[resolved],)
        return resolved

    def line(self, keypath: tuple) -> int | None:
        for k in range(len(keypath), 0, -1):
            if keypath[:k] in self.lines:
                return self.lines[keypath[:k]]
        return None


# =============================================================================
# validation helpers
# =============================================================================
def _name(key: str) -> str:
    """A key or name as a message quotes it: its repr, or (_show) its first 60 characters where long."""
    return repr(key) if len(key) <= 80 else _show(key)


def _fmt_key(keypath: tuple) -> str:
    out = ""
    for part in keypath:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            # (a 100,000-character key had been echoed whole: found in review)
            name = part if _BARE_KEY.fullmatch(part) and len(part) <= 80 else _show(part)
            out += f".{name}" if out else name
    return out


_SHOW_ITEMS = 8  # entries of an array or table a message shows


def _show(v, depth: int = 0) -> str:
    """A value as TOML-ish text for messages (nested arrays and tables to _SHOW_DEPTH)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):  # (a 100,000-character value had been echoed whole: found in review)
        return json.dumps(v) if len(v) <= 80 else json.dumps(v[:60]) + f"… ({len(v)} characters)"
    if isinstance(v, (list, dict)) and depth >= _SHOW_DEPTH:
        return "[…]" if isinstance(v, list) else "{…}"
    if isinstance(v, list):  # at most _SHOW_ITEMS entries (found in review: a 100,000-entry array
        # was echoed whole, a 300 KB "line")
        more = f", … ({len(v)} entries)" if len(v) > _SHOW_ITEMS else ""
        return "[" + ", ".join(_show(x, depth + 1) for x in v[:_SHOW_ITEMS]) + more + "]"
    if isinstance(v, dict):
        items = list(v.items())
        more = f", … ({len(items)} keys)" if len(items) > _SHOW_ITEMS else ""
        return "{" + ", ".join(f"{k} = {_show(x, depth + 1)}" for k, x in items[:_SHOW_ITEMS]) + more + "}"
    if isinstance(v, int) and abs(v) >= 10**20:
        return f"an integer of {len(str(abs(v)))} digits"
    return repr(v)


def _kind(v) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a float"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, dict):
        return "a table"
    return f"a {type(v).__name__}"


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _as_float(v) -> float:
    """A TOML number as a float; an integer past float range as ±inf (then out of every range)."""
    try:
        return float(v)
    except OverflowError:
        return math.inf if v > 0 else -math.inf


def _bound(x) -> str:
    """An interval's end as a person writes it: integers in full (1048576, not 1.04858e+06)."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def _interval(lo, hi, lo_open, hi_open) -> str:
    if hi is None:
        return f"{'>' if lo_open else '≥'} {_bound(lo)}"
    if lo is None:
        return f"{'<' if hi_open else '≤'} {_bound(hi)}"
    return f"in {'(' if lo_open else '['}{_bound(lo)}, {_bound(hi)}{')' if hi_open else ']'}"


def _in_range(x, lo, hi, lo_open, hi_open) -> bool:
    if lo is not None and (x <= lo if lo_open else x < lo):
        return False
    if hi is not None and (x >= hi if hi_open else x > hi):
        return False
    return True


class _Builder:
    def __init__(self, text: str, path: str):
        self.path = path
        self.loc = _Locator(text)
        self.textures: dict = {}  # (file, sampler) → Texture: a file named twice is one texture
        self.assets: dict = {}  # glTF file → its GltfAsset: a model placed twice is loaded once

    # -- errors ---------------------------------------------------------------
    def fail(self, keypath: tuple, message: str):
        if len(message) > 2000:  # a huge value echoed back whole: one line still (the key lists fit)
            message = message[:1500] + f"… ({len(message) - 1500} more characters)"
        raise SceneFileError(message, path=self.path, key=_fmt_key(keypath) or None, line=self.loc.line(keypath))

    def attribute(self, exc: Exception, base: tuple, keys) -> None:
        """Re-raise a ParameterError at the key its message names first (else at ``base``)."""
        msg = str(exc)
        best = None
        for k in keys:
            m = re.search(rf"(?<![A-Za-z0-9_]){re.escape(k)}(?![A-Za-z0-9_])", msg)
            if m and (best is None or m.start() < best[0]):
                best = (m.start(), k)
        raise SceneFileError(
            msg, path=self.path, key=_fmt_key(base + ((best[1],) if best else ())) or None,
            line=self.loc.line(base + ((best[1],) if best else ())),
        ) from exc

    # -- typed readers ----------------------------------------------------------
    def table(self, value, kp: tuple, allowed, what: str) -> dict:
        if not isinstance(value, dict):
            self.fail(kp, f"must be a table ({what}), got {_kind(value)} {_show(value)}")
        self.known(value, kp, allowed, what)
        return value

    def known(self, value: dict, kp: tuple, allowed, what: str) -> None:
        for k in value:
            if k not in allowed:
                self.fail(kp + (k,), f"unknown key {_name(k)} in {what}; allowed keys: {', '.join(sorted(allowed))}")

    def number(self, v, kp, lo=None, hi=None, lo_open=False, hi_open=False) -> float:
        if not _is_number(v):
            self.fail(kp, f"must be a number, got {_kind(v)} {_show(v)}")
        x = _as_float(v)
        if not math.isfinite(x) and not isinstance(v, int):
            self.fail(kp, f"must be a finite number, got {_show(v)}")
        if abs(x) > FLOAT32_MAX:
            self.fail(kp, f"must fit a 32-bit float (|x| ≤ 3.4e38: the GPU's numbers), got {_show(v)}")
        if not _in_range(x, lo, hi, lo_open, hi_open):
            self.fail(kp, f"must be {_interval(lo, hi, lo_open, hi_open)}, got {_show(v)}")
        return x

    def boolean(self, v, kp) -> bool:
        if not isinstance(v, bool):
            self.fail(kp, f"must be true or false, got {_kind(v)} {_show(v)}")
        return v

    def integer(self, v, kp, lo=None, hi=None) -> int:
        if not isinstance(v, int) or isinstance(v, bool):
            self.fail(kp, f"must be an integer, got {_kind(v)} {_show(v)}")
        if not _in_range(v, lo, hi, False, False):
            self.fail(kp, f"must be {_interval(lo, hi, False, False)}, got {_show(v)}")
        return v

    def _array(self, v, kp, n: int, what: str) -> list:
        if not isinstance(v, list):
            self.fail(kp, f"must be an array of {n} {what}, got {_kind(v)} {_show(v)}")
        if len(v) != n:
            self.fail(kp, f"must have {n} {what}, got {len(v)}: {_show(v)}")
        return v

    def vector(self, v, kp, n=3, lo=None, hi=None, lo_open=False, hi_open=False, nonzero=False) -> tuple:
        a = self._array(v, kp, n, "numbers")
        for x in a:
            if not _is_number(x):
                self.fail(kp, f"must be {n} numbers, but contains {_kind(x)} {_show(x)}: {_show(v)}")
            if isinstance(x, float) and not math.isfinite(x):
                self.fail(kp, f"must be {n} finite numbers, got {_show(v)}")
            if abs(_as_float(x)) > FLOAT32_MAX:
                self.fail(kp, f"must be {n} numbers that fit a 32-bit float (|x| ≤ 3.4e38: the GPU's numbers), "
                              f"got {_show(v)}")
            if not _in_range(_as_float(x), lo, hi, lo_open, hi_open):
                self.fail(kp, f"each component must be {_interval(lo, hi, lo_open, hi_open)}, got {_show(v)}")
        out = tuple(float(x) for x in a)
        if nonzero and not any(out):
            self.fail(kp, f"must not be a zero vector, got {_show(v)}")
        return out

    def int_vector(self, v, kp, mins, maxs) -> tuple:
        a = self._array(v, kp, len(mins), "integers")
        for x, lo, hi in zip(a, mins, maxs):
            if not isinstance(x, int) or isinstance(x, bool):
                self.fail(kp, f"must be {len(mins)} integers, but contains {_kind(x)} {_show(x)}: {_show(v)}")
            if not lo <= x <= hi:
                lims = ", ".join(f"{lo_}..{hi_}" for lo_, hi_ in zip(mins, maxs))
                self.fail(kp, f"components must be in {lims}, got {_show(v)}")
        return tuple(a)

    def choice(self, v, kp, choices, what: str) -> str:
        if not isinstance(v, str):
            self.fail(kp, f"must be a string (one of {', '.join(map(repr, choices))}), got {_kind(v)} {_show(v)}")
        if v not in choices:
            self.fail(kp, f"unknown {what} {_name(v)}; available: {', '.join(map(repr, choices))}")
        return v

    def require(self, t: dict, kp: tuple, key: str, hint: str = ""):
        if key not in t:
            self.fail(kp + (key,), f"missing required key {key!r}{hint}")
        return t[key]

    # -- sections ---------------------------------------------------------------
    def build(self, data: dict) -> SceneFile:
        self.known(data, (), _TOP_KEYS, "the top level")
        size, renderer, msaa, scene_kw = self.render(data.get("render", {}))
        models = self.camera_models(data.get("camera_model", {}))
        camera = self.camera(data.get("camera", {}), models)
        if getattr(camera, "physical", False) and "ev100" in scene_kw:
            self.fail(("render", "ev100"), "conflicts with the physical camera: [camera] aperture/shutter/iso/model "
                                           "set the exposure (use [camera] exposure_compensation, or remove them)")
        lights = [self.light(t, ("light", i)) for i, t in enumerate(self.aot(data, "light"))]
        objects = [self.object(t, ("object", i)) for i, t in enumerate(self.aot(data, "object"))]
        particles_tables = self.aot(data, "particles")
        particles = [self.particles(t, ("particles", i)) for i, t in enumerate(particles_tables)]

        try:
            scene = Scene(camera=camera, **scene_kw)
        except ParameterError as e:
            self.attribute(e, ("render",), _RENDER_KEYS)
        self.add_lights(scene, lights)
        render = data.get("render", {})
        scene.lights.shadow_options = self.shadow_options(render)
        scene.ssao_options = self.screen_space_options(render)
        scene.ssgi_options = self.screen_space_options(render, "ssgi")
        passes = self.pass_options(data.get("passes", {}))
        self.check_with_render_keys(scene, passes)
        apply_pass_options(scene, passes)  # [render]'s shortcut keys and [passes.NAME] as one
        self.check_shadow_distance(scene, ("passes", "csm", "max_distance") if "max_distance" in passes.get("csm", {})
                                   else ("render", "shadow_distance"))
        for i, kw in enumerate(particles):
            try:
                scene.add_particles(**kw)
            except ParameterError as e:  # at the key the message names (size_min against size_max)
                self.attribute(e, ("particles", i), [k for k in _PARTICLE_KEYS if k in particles_tables[i]])
        meshes: dict = {}
        players, player_objects = [], []
        for i, spec in enumerate(objects):
            placed = self.add_object(scene, spec, meshes)
            players += placed
            player_objects += [i] * len(placed)
        # the viewer lists the clips of the first glTF object that has animations (and plays the chosen
        # one on every object, as `prepass render --animation` poses them)
        players = [p if p is not None and p.names else None for p in players]
        player = next((p for p in players if p is not None), None)
        return SceneFile(scene=scene, size=size, renderer=renderer, msaa=msaa, path=self.path, camera_models=models,
                         animations=player, players=players, player_objects=player_objects)

    def check_with_render_keys(self, scene, passes: dict) -> None:
        """[passes.NAME] options against the [render] keys that set the same passes (already on
        ``scene``): an option given both ways is refused at its [passes] key, naming the [render]
        one; the two together are checked as the pass will check them (found in review: [render]
        shadow_atlas = 512 with [passes.shadow_atlas] max_tile = 1024 was refused at the frame)."""
        for name, given in passes.items():
            if name not in _RENDER_SHORTCUTS or not given:
                continue
            shortcut = (scene.lights.shadow_options.get(name, {}) if name in ("csm", "shadow_atlas")
                        else getattr(scene, f"{name}_options"))
            twice = sorted(set(shortcut) & set(given))
            if twice:
                key = _RENDER_SHORTCUTS[name].get(twice[0], "key")
                self.fail(("passes", name, twice[0]), f"is also set by [render] {key} (line "
                                                      f"{self.loc.line(('render', key))}): give it once")
            try:
                dataclasses.replace(_pass_options_class(name)(), **shortcut, **given).validate()
            except ParameterError as e:
                self.attribute(e, ("passes", name), list(given))

    def check_shadow_distance(self, scene, key: tuple) -> None:
        """A ``shadow_distance`` the file gives must lie beyond the camera's near plane (the renderer
        refuses the frame otherwise): said here at the key, before anything renders. Without one the
        renderer's own distance applies, which Python may set after loading (renderer.update), so the
        renderer checks it."""
        csm = scene.lights.shadow_options.get("csm", {})
        if "max_distance" not in csm or not (csm.get("enabled", True) and scene.lights.shadowed("directional")):
            return
        near = float(scene.camera.near)
        if csm["max_distance"] <= near:
            self.fail(key,
                      f"the shadow distance ({csm['max_distance']:g} m) must be beyond the camera's near plane "
                      f"({near:g} m): set it larger")

    def aot(self, data: dict, key: str) -> list:
        v = data.get(key, [])
        if not isinstance(v, list) or not all(isinstance(t, dict) for t in v):
            hint = ""
            if isinstance(v, dict):  # [object] for [[object]], or an [object.material] with no [[object]] above
                # (only sub-tables: no [object] header of its own, whose brackets are what is wrong)
                sub = next(iter(v), None) if v and all(isinstance(x, dict) for x in v.values()) else None
                hint = (f" — [{key}.{sub}] belongs to the [[{key}]] section before it: add one above it" if sub
                        else f" — write [[{key}]], with two brackets")
            self.fail((key,), f"must be an array of tables ([[{key}]] sections), got {_kind(v)}{hint}")
        return v

    def render(self, t):
        kp = ("render",)
        t = self.table(t, kp, _RENDER_KEYS, "[render]")
        size = DEFAULT_SIZE
        if "size" in t:
            size = self.int_vector(t["size"], kp + ("size",), (1, 1), (MAX_SIZE, MAX_SIZE))
        renderer = "lightprepass"
        if "renderer" in t:
            renderer = self.choice(t["renderer"], kp + ("renderer",), RENDERERS, "renderer")
        msaa = 1
        if "msaa" in t:
            msaa = self.integer(t["msaa"], kp + ("msaa",), 1, 4)
            if msaa not in (1, 4):
                self.fail(kp + ("msaa",), f"must be 1 or 4 samples per pixel, got {msaa}")
            from ..renderers import RENDERERS as CLASSES  # (here: the renderers import the GPU modules)

            if msaa != 1 and not CLASSES[renderer].MSAA_PASSES:
                self.fail(kp + ("msaa",), f"the {renderer} renderer has no MSAA (docs/renderers.md): use msaa = 1, "
                                          "or renderer = \"lightprepass\" or \"forward\"")
        kw = {}
        for k in ("ambient", "background"):
            if k in t:
                kw[k] = self.vector(t[k], kp + (k,), 3, lo=0.0)
        if "ev100" in t:
            kw["ev100"] = self.number(t["ev100"], kp + ("ev100",), *EV100_RANGE)
        return size, renderer, msaa, kw

    def shadow_options(self, t) -> dict:
        """The [render] shadow keys as overrides of the shadow passes' options (LightSet.shadow_options)."""
        kp = ("render",)
        out: dict = {"csm": {}, "shadow_atlas": {}}
        if "shadows" in t:
            out["csm"]["enabled"] = out["shadow_atlas"]["enabled"] = self.boolean(t["shadows"], kp + ("shadows",))
        if "shadow_atlas" in t:
            v = self.integer(t["shadow_atlas"], kp + ("shadow_atlas",), 256, 16384)
            if v & (v - 1):
                self.fail(kp + ("shadow_atlas",), f"must be a power of two, got {v}")
            out["shadow_atlas"]["atlas_size"] = v
        if "shadow_budget" in t:
            out["shadow_atlas"]["update_budget"] = self.integer(t["shadow_budget"], kp + ("shadow_budget",), 0, 1 << 20)
        if "shadow_pcf" in t:
            out["csm"]["pcf_radius"] = out["shadow_atlas"]["pcf_radius"] = self.integer(
                t["shadow_pcf"], kp + ("shadow_pcf",), 0, 3)
        if "cascades" in t:
            out["csm"]["cascades"] = self.integer(t["cascades"], kp + ("cascades",), 1, 4)
        if "cascade_resolution" in t:
            out["csm"]["resolution"] = self.integer(t["cascade_resolution"], kp + ("cascade_resolution",), 64, 8192)
        if "cascade_lambda" in t:
            out["csm"]["cascade_lambda"] = self.number(t["cascade_lambda"], kp + ("cascade_lambda",), 0.0, 1.0)
        if "shadow_distance" in t:
            out["csm"]["max_distance"] = self.number(t["shadow_distance"], kp + ("shadow_distance",), 0.0,
                                                     1e9, lo_open=True)
        if "cascade_blend" in t:
            out["csm"]["blend"] = self.number(t["cascade_blend"], kp + ("cascade_blend",), 0.0, 0.5)
        return {k: v for k, v in out.items() if v}

    def pass_options(self, t, in_file: bool = True) -> dict:
        """[passes.NAME] tables: any option of those passes (their Options dataclasses; the schema above)
        as the scene's overrides, checked as the pass checks them — {pass name: {option: value}}."""
        kp = ("passes",)
        t = self.table(t, kp, _PASS_TABLES, "[passes]" if in_file else "the passes")
        out: dict = {}
        for name, opts in t.items():
            pk = kp + (name,)
            cls = _pass_options_class(name)
            defaults = {f.name: f.default for f in dataclasses.fields(cls) if f.name != "msaa"}  # ([render]'s)
            opts = self.table(opts, pk, defaults, (f"[passes.{name}] (" if in_file else "") + f"the {name} pass's options"
                              + (")" if in_file else ""))
            kw = {k: tuple(v) if isinstance(v, list) else v for k, v in opts.items()}
            for k, v in kw.items():
                if isinstance(v, dict):
                    self.fail(pk + (k,), f"must be a value, got a table {_show(v)}")
            try:
                dataclasses.replace(cls(), **kw).validate()
            except ParameterError as e:
                # a None written as a word (a file or a flag has no None): say how it is given
                nones = [k for k, v in kw.items() if isinstance(v, str) and v.lower() in ("none", "null")
                         and defaults.get(k) is None and re.search(rf"\b{k}\b", str(e))]
                if nones:
                    e = ParameterError(f"{e} — None is given by leaving the option out")
                self.attribute(e, pk, list(kw))
            except (TypeError, ValueError) as e:  # a value of a kind the check did not expect
                self.attribute(ParameterError(f"{name}: {e}"), pk, list(kw))
            out[name] = kw
        return out

    def screen_space_options(self, t, prefix: str = "ssao") -> dict:
        """The [render] ssao (or ssgi) keys as overrides of that pass's options (Scene.ssao_options,
        Scene.ssgi_options)."""
        kp = ("render",)
        out: dict = {}
        if prefix in t:
            out["enabled"] = self.boolean(t[prefix], kp + (prefix,))
        scale = "power" if prefix == "ssao" else "strength"
        for name, lo, hi in (("radius", 0.0, 1000.0), ("falloff", 0.0, 1.0), (scale, 0.0, 8.0)):
            key = f"{prefix}_{name}"
            if key in t:
                out[name] = self.number(t[key], kp + (key,), lo, hi, lo_open=name == "radius")
        for name, hi in (("slices", 16), ("steps", 32)):
            key = f"{prefix}_{name}"
            if key in t:
                out[name] = self.integer(t[key], kp + (key,), 1, hi)
        key = f"{prefix}_resolution"
        if key in t:
            from ..passes.ssao import RESOLUTIONS

            if not isinstance(t[key], str) or t[key] not in RESOLUTIONS:
                self.fail(kp + (key,), f"must be one of {', '.join(map(repr, RESOLUTIONS))}, got {_show(t[key])}")
            out["resolution"] = t[key]
        return out

    def camera(self, t, models: dict | None = None) -> Camera:
        from ..scene.camera import CAMERA_MODELS, PhysicalCamera

        kp = ("camera",)
        t = self.table(t, kp, _CAMERA_KEYS, "[camera]")
        kw = {}
        for k in ("position", "target", "up"):
            if k in t:
                kw[k] = np.array(self.vector(t[k], kp + (k,)))
        if "up" in kw and not kw["up"].any():
            self.fail(kp + ("up",), "must not be a zero vector")
        if "fov_deg" in t:
            kw["fov_deg"] = self.number(t["fov_deg"], kp + ("fov_deg",), *FOV_RANGE_DEG)
        if "near" in t:
            kw["near"] = self.number(t["near"], kp + ("near",), NEAR_MIN)
        lens = [k for k in t if k in _CAMERA_KEYS[5:]]
        if not lens:
            try:
                return Camera(**kw)
            except ParameterError as e:
                self.attribute(e, kp, _CAMERA_KEYS)
        all_models = {**CAMERA_MODELS, **(models or {})}
        if "model" in t:
            kw["model"] = self.choice(t["model"], kp + ("model",), tuple(all_models), "camera model")
        for k in lens:
            if k != "model":
                kw[k] = self.camera_value(t[k], kp + (k,), k)
        kw["physical"] = any(k in t for k in _PHYSICAL_KEYS)
        if not {"fov_deg", "focal_length_mm", "model"} & set(t):
            # nothing here sets the lens: the documented field of view stays (a colour or exposure key
            # must not reframe the shot to the default model's 50 mm, 27°)
            kw["fov_deg"] = Camera().fov_deg
        try:
            cam = PhysicalCamera(models=all_models, **kw)
            cam.check()  # what only the whole camera shows (a focus inside the focal length) names its key
            return cam
        except ParameterError as e:
            self.attribute(e, kp, _CAMERA_KEYS)

    def camera_value(self, v, kp: tuple, key: str):
        """Type-check one physical-camera or camera-model value (ranges: PhysicalCamera/CameraModel)."""
        from ..scene.camera import TONEMAPS

        if key == "sensor_mm":
            return self.vector(v, kp, 2)
        if key == "sensor_fit":
            from ..scene.camera import SENSOR_FITS

            return self.choice(v, kp, SENSOR_FITS, "sensor fit")
        if key == "shutter" and isinstance(v, str):
            from ..scene.camera import parse_shutter

            try:
                return parse_shutter(v)
            except ParameterError as e:
                self.fail(kp, str(e).replace("shutter ", "", 1))
        if key in ("auto_exposure", "dof", "motion_blur"):
            return self.boolean(v, kp)
        if key == "tonemap":
            return self.choice(v, kp, TONEMAPS, "tone curve")
        if key in ("base", "description"):
            if not isinstance(v, str):
                self.fail(kp, f"must be a string, got {_kind(v)} {_show(v)}")
            return v
        return self.number(v, kp)

    def camera_models(self, t) -> dict:
        from ..scene.camera import CAMERA_MODELS, make_camera_model

        kp = ("camera_model",)
        if not isinstance(t, dict):
            self.fail(kp, f'must be tables ([camera_model."name"] sections), got {_kind(t)} {_show(t)}')
        out: dict = {}
        for name, spec in t.items():
            mkp = kp + (name,)
            spec = self.table(spec, mkp, _MODEL_KEYS, f'[camera_model.{_fmt_key((name,))}]')
            kw = {k: self.camera_value(v, mkp + (k,), k) for k, v in spec.items()}
            base = kw.pop("base", None)
            known = {**CAMERA_MODELS, **out}
            if base is not None and base not in known:
                later = (" (a model cannot be its own base)" if base == name else
                         " (it is defined later in the file: a base must come before the models built on it)"
                         if base in t else "")
                self.fail(mkp + ("base",), f"unknown camera model {base!r}{later}; available: "
                                           f"{', '.join(map(repr, known))}")
            try:
                out[name] = make_camera_model(name, base=base, models=known, **kw)
            except ParameterError as e:
                self.attribute(e, mkp, _MODEL_KEYS)
        return out

    def light(self, t: dict, kp: tuple) -> tuple:
        ltype = self.choice(self.require(t, kp, "type", f" (one of {', '.join(map(repr, LIGHT_TYPES))})"),
                            kp + ("type",), LIGHT_TYPES, "light type")
        allowed = _LIGHT_KEYS[ltype]
        for k in t:
            if k not in allowed:
                others = [lt for lt in LIGHT_TYPES if k in _LIGHT_KEYS[lt]]
                why = (f"{k!r} is not valid for a {ltype} light (only for {' and '.join(others)})" if others
                       else f"unknown key {_name(k)} in [[light]]")
                self.fail(kp + (k,), f"{why}; allowed keys for {ltype}: {', '.join(sorted(allowed))}")
        kw = {
            "color": self.vector(t["color"], kp + ("color",), lo=0.0) if "color" in t else (1.0, 1.0, 1.0),
            "intensity": self.number(t["intensity"], kp + ("intensity",), lo=0.0) if "intensity" in t else 1.0,
        }
        if "direction" in allowed:
            kw["direction"] = (self.vector(t["direction"], kp + ("direction",), nonzero=True)
                               if "direction" in t else (0.0, -1.0, 0.0))
        if "position" in allowed:
            kw["position"] = self.vector(self.require(t, kp, "position", f" for a {ltype} light"), kp + ("position",))
        if "range" in allowed:
            kw["range"] = self.number(t["range"], kp + ("range",), lo=0.0, hi=1e15, lo_open=True) \
                if "range" in t else 10.0
        if ltype == "spot":
            inner = (self.number(t["inner_angle_deg"], kp + ("inner_angle_deg",), 0.0, MAX_SPOT_ANGLE_DEG, hi_open=True)
                     if "inner_angle_deg" in t else 20.0)
            outer = (self.number(t["outer_angle_deg"], kp + ("outer_angle_deg",), 0.0, MAX_SPOT_ANGLE_DEG,
                                 lo_open=True) if "outer_angle_deg" in t else 30.0)
            if inner >= outer:
                blame = "inner_angle_deg" if "inner_angle_deg" in t else "outer_angle_deg"
                self.fail(kp + (blame,), f"spot angles need inner_angle_deg < outer_angle_deg, "
                                         f"got inner {inner:g} and outer {outer:g}")
            kw["inner_angle_deg"], kw["outer_angle_deg"] = inner, outer
        kw["shadows"] = self.boolean(t["shadows"], kp + ("shadows",)) if "shadows" in t else False
        if ltype == "point":
            from ..scene.lights import SHADOW_KINDS

            kw["shadow_kind"] = (self.choice(t["shadow_kind"], kp + ("shadow_kind",), SHADOW_KINDS, "shadow kind")
                                 if "shadow_kind" in t else "cube")
        return ltype, kp, kw

    def points(self, t: dict, kp: tuple, lim: float) -> np.ndarray:
        """An object's ``positions``: (N, 3) float64, each point checked as ``position`` is."""
        pk = kp + ("positions",)
        if "position" in t:
            self.fail(pk, "and 'position' are exclusive: give one point (position) or many (positions)")
        v = t["positions"]
        if not isinstance(v, list) or not v:
            self.fail(pk, f"must be a non-empty list of [x, y, z] points, got {_kind(v)} {_show(v)}")
        most, what = (MAX_GLTF_COPIES, "copies of a glTF model") if t["shape"] == "gltf" else (MAX_INSTANCES, "objects")
        if len(v) > most:
            self.fail(pk, f"places at most {most:,} {what}, got {len(v):,} points")
        try:  # the common case at numpy's speed; anything odd is found point by point, at its index
            a = np.array(v, dtype=np.float64)
            ok = (a.ndim == 2 and a.shape[1] == 3 and np.isfinite(a).all() and (np.abs(a) < lim).all()
                  and not any(isinstance(x, bool) for p in v for x in p))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            a = np.array([self.vector(p, pk + (i,), lo=-lim, hi=lim, lo_open=True, hi_open=True)
                          for i, p in enumerate(v)], np.float64)
        return a

    def object(self, t: dict, kp: tuple) -> dict:
        shape = self.choice(self.require(t, kp, "shape", f" (one of {', '.join(map(repr, SHAPES))})"),
                            kp + ("shape",), SHAPES, "shape")
        allowed = _OBJECT_COMMON + _SHAPE_KEYS[shape]
        for k in t:
            if k not in allowed:
                others = [s for s in SHAPES if k in _SHAPE_KEYS[s]]
                why = (f"{k!r} is not a parameter of shape {shape!r} (only of {', '.join(others)})" if others
                       else f"unknown key {_name(k)} in [[object]]")
                self.fail(kp + (k,), f"{why}; allowed keys for {shape}: {', '.join(sorted(allowed))}")

        spec = {"kp": kp, "shape": shape, "keys": [k for k in t if k in _SHAPE_KEYS[shape]]}
        lim = OBJECT_LIMIT
        spec["position"] = (self.vector(t["position"], kp + ("position",), lo=-lim, hi=lim, lo_open=True, hi_open=True)
                            if "position" in t else (0.0, 0.0, 0.0))
        if "positions" in t:
            spec["positions"] = self.points(t, kp, lim)
        spec["rotation_deg"] = (self.vector(t["rotation_deg"], kp + ("rotation_deg",))
                                if "rotation_deg" in t else (0.0, 0.0, 0.0))
        if "scale" in t:
            s = t["scale"]
            # the API's range (a mirror and a zero scale are legal there: found in review)
            spec["scale"] = (self.vector(s, kp + ("scale",), lo=-lim, hi=lim, lo_open=True, hi_open=True)
                             if isinstance(s, list) else self.number(s, kp + ("scale",), lo=-lim, hi=lim, lo_open=True,
                                                                     hi_open=True))
        else:
            spec["scale"] = 1.0
        spec["material"] = self.material(t.get("material", {}), kp + ("material",))

        seg_kp = kp + ("segments",)
        if shape == "supershape":
            if "preset" in t:
                for k in ("r1", "r2"):
                    if k in t:
                        self.fail(kp + (k,), f"{k!r} and 'preset' are exclusive: give either a preset or r1/r2")
                from ..geometry import PRESETS

                name = self.choice(t["preset"], kp + ("preset",), tuple(PRESETS), "supershape preset")
                args = {"name": name}
            else:
                r1 = self.vector(self.require(t, kp, "r1", " (or 'preset') for a supershape"), kp + ("r1",), 6)
                r2 = self.vector(t["r2"], kp + ("r2",), 6) if "r2" in t else r1
                args = {"r1": r1, "r2": r2}
            if "segments" in t:
                args["segments"] = self.int_vector(t["segments"], seg_kp, (3, 2), (MAX_SEGMENTS, MAX_SEGMENTS))
        elif shape == "sphere":
            args = {
                "radius": self.number(t["radius"], kp + ("radius",), lo=0.0, lo_open=True) if "radius" in t else 1.0,
                "segments": (self.int_vector(t["segments"], seg_kp, (3, 2), (MAX_SEGMENTS, MAX_SEGMENTS))
                             if "segments" in t else (32, 16)),
            }
        elif shape == "box":
            args = {"size": self.vector(t["size"], kp + ("size",), 3, lo=0.0, lo_open=True) if "size" in t
                    else (1.0, 1.0, 1.0)}
        elif shape == "gltf":
            if "material" in t:
                self.fail(kp + ("material",), "a gltf object uses the file's own materials; remove [object.material]")
            p = self.require(t, kp, "path", " (the .gltf/.glb file, relative to the scene file)")
            full = self.file(p, kp + ("path",), (".gltf", ".glb"), "a .gltf or .glb file")
            args = {"path": str(full)}
            if "lights" in t:
                spec["gltf_lights"] = self.boolean(t["lights"], kp + ("lights",))
        else:  # plane
            args = {"size": self.vector(t["size"], kp + ("size",), 2, lo=0.0, lo_open=True) if "size" in t
                    else (1.0, 1.0)}
        spec["args"] = args
        return spec

    def file(self, p, kp: tuple, suffixes: tuple, what: str) -> Path:
        """A file named by a scene-file string, relative to the scene file: resolved, with one of
        ``suffixes`` (lower case), existing and regular — else the error at ``kp``."""
        if not isinstance(p, str) or not p.strip():
            self.fail(kp, f"must be a file name string, got {_show(p)}")
        base = Path(self.path).parent if self.path and not str(self.path).startswith("<") else Path.cwd()
        try:
            full = (base / p).resolve()
            suffix_ok = full.suffix.lower() in suffixes
            exists = suffix_ok and full.is_file()
        except (OSError, ValueError, RuntimeError) as e:  # a name the system refuses: too long, a NUL
            # byte; RuntimeError: a symlink loop (Python 3.11's resolve)
            self.fail(kp, f"cannot use the path {p!r}: {getattr(e, 'strerror', None) or e}")
        if not suffix_ok:
            self.fail(kp, f"must name {what}, got {p!r}")
        if not exists:
            why = "is a folder" if full.is_dir() else "is not a regular file" if full.exists() else "does not exist"
            self.fail(kp, f"file {str(full)!r} {why}")
        return full

    def texture(self, v, kp: tuple):
        """A material's texture: an image file name (PNG, JPEG or WebP, relative to the scene file)
        or a table ``{ path = "…", wrap_u, wrap_v, mag_filter, min_filter, mipmaps, mipmap_filter }``
        (Texture's sampler settings). The same file and sampler named twice is one Texture."""
        from ..scene.materials import Texture
        from .textures import IMAGE_PIXELS, ImageDecodeError, decode_image

        opts = {}
        if isinstance(v, dict):
            v = self.table(v, kp, _TEXTURE_KEYS, "a texture table")
            p = self.require(v, kp, "path", " (the image file, relative to the scene file)")
            path_kp = kp + ("path",)
            for k in _TEXTURE_KEYS[1:]:
                if k in v:
                    if k == "mipmaps":
                        self.boolean(v[k], kp + (k,))
                    elif not isinstance(v[k], str):
                        self.fail(kp + (k,), f"must be a string, got {_kind(v[k])} {_show(v[k])}")
                    opts[k] = v[k]
        else:
            p, path_kp = v, kp
        full = self.file(p, path_kp, (".png", ".jpg", ".jpeg", ".webp"), "a PNG, JPEG or WebP image")
        # the sampler written out whole: a default given (wrap_u = "repeat") is the same texture
        sampler = {k: opts.get(k, Texture.__dataclass_fields__[k].default) for k in _TEXTURE_KEYS[1:]}
        key = (str(full), tuple(sorted(sampler.items())))
        if key not in self.textures:
            try:
                image = decode_image(full.read_bytes(), IMAGE_PIXELS)
            except ImageDecodeError as e:
                self.fail(path_kp, f"{str(full)!r}: {e}")
            except OSError as e:
                self.fail(path_kp, f"cannot read {str(full)!r}: {e.strerror or e}")
            try:
                self.textures[key] = Texture(image, name=str(p), **sampler)
            except ParameterError as e:  # a sampler setting out of its choices
                self.attribute(e, kp, _TEXTURE_KEYS[1:])
        return self.textures[key]

    def material(self, t, kp: tuple) -> dict:
        t = self.table(t, kp, _MATERIAL_KEYS, "[object.material]")
        kw = {}
        if "model" in t:
            kw["model"] = self.choice(t["model"], kp + ("model",), ("blinn", "pbr"), "material model")
        model = kw.get("model", "blinn")
        for k in t:  # a key the model does not read is refused, as a light type's or a shape's (found
            # by a scene-file journey: metallic on a Blinn-Phong box rendered as if never written)
            if k in _MODEL_ONLY and _MODEL_ONLY[k] != model:
                self.fail(kp + (k,), f"is read only by model = \"{_MODEL_ONLY[k]}\" materials; this one is "
                                     f"\"{model}\" ({'the default' if 'model' not in t else 'its model key'}): "
                                     f"remove it, or set model = \"{_MODEL_ONLY[k]}\"")
        for k in ("albedo", "specular"):
            if k in t:
                kw[k] = self.vector(t[k], kp + (k,), lo=0.0, hi=1.0)
        if "power" in t:
            kw["power"] = self.number(t["power"], kp + ("power",), 1.0, 2048.0)
        for k in ("metallic", "roughness", "occlusion_strength"):
            if k in t:
                kw[k] = self.number(t[k], kp + (k,), 0.0, 1.0)
        if "normal_scale" in t:
            kw["normal_scale"] = self.number(t["normal_scale"], kp + ("normal_scale",))
        if "normal_map_kind" in t:
            kw["normal_map_kind"] = self.choice(t["normal_map_kind"], kp + ("normal_map_kind",),
                                                ("tangent", "derivative"), "normal map kind")
        from ..scene.materials import TEXTURE_SLOTS

        for k in TEXTURE_SLOTS:
            if k in t:
                kw[k] = self.texture(t[k], kp + (k,))
        if "double_sided" in t:
            kw["double_sided"] = self.boolean(t["double_sided"], kp + ("double_sided",))
        if "emissive" in t:
            kw["emissive"] = self.vector(t["emissive"], kp + ("emissive",), lo=0.0, hi=F32_MAX)
        if "alpha_mode" in t:
            kw["alpha_mode"] = self.choice(t["alpha_mode"], kp + ("alpha_mode",), ("opaque", "mask", "blend"),
                                           "alpha mode")
        if "alpha_cutoff" in t:
            kw["alpha_cutoff"] = self.number(t["alpha_cutoff"], kp + ("alpha_cutoff",), 0.0, F32_MAX)
        if "opacity" in t:
            kw["opacity"] = self.number(t["opacity"], kp + ("opacity",), 0.0, 1.0)
        return kw

    def particles(self, t, kp: tuple) -> dict:
        """A [[particles]] table as Particles fields (scene/particles.py; docs/particles.md)."""
        t = self.table(t, kp, _PARTICLE_KEYS, "[[particles]]")
        pos = self.require(t, kp, "positions", " (a list of [x, y, z] points)")
        if not isinstance(pos, list) or not pos:
            self.fail(kp + ("positions",), f"must be a non-empty list of [x, y, z] points, got {_show(pos)}")
        kw = {"positions": np.array([self.vector(p, kp + ("positions", i)) for i, p in enumerate(pos)])}
        if "name" in t:
            if not isinstance(t["name"], str):
                self.fail(kp + ("name",), f"must be a string, got {_kind(t['name'])} {_show(t['name'])}")
            kw["name"] = t["name"]
        if "color" in t:
            kw["color"] = self.vector(t["color"], kp + ("color",), lo=0.0, hi=65504.0)
        for k, lo, hi in (("size", 0.0, 4096.0), ("alpha", 0.0, 1.0), ("size_min", 0.0, 4096.0),
                          ("size_max", 0.0, 4096.0), ("fade_threshold", 0.0, 4096.0), ("soft_distance", 0.0, 1e6)):
            if k in t:
                kw[k] = self.number(t[k], kp + (k,), lo, hi)
        if "attenuation" in t:
            kw["attenuation"] = self.vector(t["attenuation"], kp + ("attenuation",), lo=0.0, nonzero=True)
        if "blend" in t:
            kw["blend"] = self.choice(t["blend"], kp + ("blend",), ("additive", "alpha"), "particle blend")
        if "texture" in t:  # the sprite: an image file or a texture table, as a material's textures
            kw["texture"] = self.texture(t["texture"], kp + ("texture",))
        return kw

    # -- building ---------------------------------------------------------------
    def add_lights(self, scene: Scene, lights: list) -> None:
        from ..scene import LightSet

        adders = {"directional": "add_directional", "point": "add_points", "spot": "add_spots"}
        for ltype, adder in adders.items():
            group = [(kp, kw) for lt, kp, kw in lights if lt == ltype]
            if not group:
                continue
            cols = {k: np.array([kw[k] for _, kw in group],
                                dtype={"shadows": bool, "shadow_kind": object}.get(k, np.float64))
                    for k in group[0][1]}
            try:
                getattr(scene.lights, adder)(**cols)
            except ParameterError as bulk_error:
                # find the light to blame by adding them one at a time to a scratch set
                scratch = LightSet()
                for kp, kw in group:
                    try:
                        getattr(scratch, adder)(**kw)
                    except ParameterError as e:
                        self.attribute(e, kp, _LIGHT_KEYS[ltype])
                self.attribute(bulk_error, ("light",), _LIGHT_KEYS[ltype])

    def add_object(self, scene: Scene, spec: dict, meshes: dict) -> list:
        """Add one [[object]]; returns the AnimationPlayer of each glTF model it placed (one per
        point of ``positions``), ``[None]`` for other shapes."""
        kp = spec["kp"]
        if spec["shape"] == "gltf":
            from ..errors import GltfError
            from ..scene.scene import trs_matrix
            from .gltf import load_gltf
            from .gltf_scene import add_gltf, add_gltf_lights

            path = spec["args"]["path"]
            if path not in self.assets:  # once per file: its warnings once, its meshes shared (instanced)
                try:
                    self.assets[path] = load_gltf(path)
                except GltfError as e:
                    self.fail(kp + ("path",), str(e))
            asset = self.assets[path]
            copies = spec["positions"] if "positions" in spec else [spec["position"]]
            players = []
            for j, p in enumerate(copies):  # a copy each: its own nodes and player, the file's meshes shared
                where = (("positions", j),) if "positions" in spec else ()
                try:  # the model's own transforms times the object's can still overflow
                    added = add_gltf(scene, asset, trs_matrix(p, spec["rotation_deg"], spec["scale"]))
                except ParameterError as e:
                    if where:  # (the point's index: the message says only "matrix")
                        self.fail(kp + where[0], str(e).replace("add_gltf: matrix", "this point's placement", 1)
                                  .replace("scale the asset down", "bring the point nearer or lower the scale"))
                    self.attribute(e, kp, ("position", "rotation_deg", "scale"))
                if spec.get("gltf_lights"):  # its KHR_lights_punctual lights, following their nodes
                    try:
                        add_gltf_lights(scene, added["lights"], added["light_nodes"])
                    except ParameterError as e:
                        self.attribute(e, kp, ("lights",))
                players.append(added["player"])
            return players
        key = (spec["shape"], tuple(sorted(spec["args"].items())))
        mesh = meshes.get(key)
        if mesh is None:
            try:
                mesh = self.make_mesh(spec["shape"], spec["args"])
            except ParameterError as e:
                self.attribute(e, kp, spec["keys"] or ("shape",))
            meshes[key] = mesh
        try:
            material = Material(**spec["material"])
        except ParameterError as e:
            self.attribute(e, kp + ("material",), _MATERIAL_KEYS)
        try:
            if "positions" in spec:  # one instanced run of this mesh and material
                from ..scene.scene import euler_xyz_quaternion

                sc = np.broadcast_to(np.asarray(spec["scale"], np.float64), (3,))
                scene.add_instances(mesh, material=material, translations=spec["positions"],
                                    rotations=euler_xyz_quaternion(np.asarray(spec["rotation_deg"], np.float64)),
                                    scales=sc)  # (one row each: every instance's)
            else:
                scene.add(mesh, material, position=spec["position"], rotation_deg=spec["rotation_deg"],
                          scale=spec["scale"])
        except ParameterError as e:
            self.attribute(e, kp, ("position", "positions", "rotation_deg", "scale"))
        return [None]

    @staticmethod
    def make_mesh(shape: str, args: dict):
        from .. import geometry

        if shape == "supershape":
            seg = {"segments": args["segments"]} if "segments" in args else {}
            if "name" in args:
                return geometry.supershape_preset(args["name"], **seg)
            return geometry.supershape(args["r1"], args["r2"], name="supershape", **seg)
        if shape == "sphere":
            return geometry.uv_sphere(radius=args["radius"], segments=args["segments"])
        if shape == "box":
            return geometry.box(size=args["size"])
        return geometry.plane(size=args["size"])
