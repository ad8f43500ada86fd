// lib/shadows.wgsl — shadow-map records and the pure functions of a shadow lookup (DESIGN §5).
//
// Conventions (prepass/passes/shadows/ builds every matrix and record in numpy):
//   * every shadow map stores "larger = nearer the light" (reverse-Z style): perspective maps
//     (spot, cube faces) store near/z, dual-paraboloid maps near/distance, cascades
//     (z_far − z)/(z_far − z_near) of an orthographic light box; cleared to 0 (nothing);
//   * a lookup compares with `greater-equal`: the receiver is lit where its own value is ≥ the
//     stored one, so the comparison sampler returns the lit fraction directly;
//   * positions, normals and light directions are view space (records are re-expressed in
//     view space every frame), so a lookup needs no inverse view matrix;
//   * biases are in shadow-map texels of the map that is read, converted to metres at the
//     receiver: the lookup point moves along the normal (normal offset) and towards the light
//     (constant + slope-scaled depth bias, the slope being tan of the angle of incidence).

// One cascade of a directional light's cascaded shadow map.
struct Cascade {
    matrix: mat4x4f,  // view → light clip: x, y in [−1, 1] over the cascade, z = 1 nearest the light
    sphere: vec4f,    // selection sphere: centre (view space, xyz), radius² (w)
    params: vec4f,    // x: texel size (m), y: texture layer, z: selection radius (m), w: 1/resolution
};

const SHADOW_MAX_CASCADES: u32 = 4u;
const SHADOW_MAX_DIRECTIONAL: u32 = 4u;

// Per-frame shadow constants (one uniform, packed by prepass/passes/shadows/resources.py).
struct ShadowGlobals {
    cascades: array<Cascade, 16>,  // SHADOW_MAX_DIRECTIONAL × SHADOW_MAX_CASCADES, light-major
    csm: vec4u,         // x: cascades per light, y: directional lights with cascades, z: PCF radius, w: unused
    csm_bias: vec4f,    // x: depth bias, y: slope bias, z: normal offset (texels), w: border blend fraction
    atlas: vec4f,       // x: atlas size (texels), y: 1 / size, z: PCF radius, w: unused
    atlas_bias: vec4f,  // x: depth bias, y: slope bias, z: normal offset (texels), w: unused
    bases: vec4u,       // x: first point-light record, y: first spot-light record
};

const SHADOW_NONE: f32 = 0.0;
const SHADOW_SPOT: f32 = 1.0;
const SHADOW_CUBE: f32 = 2.0;
const SHADOW_PARABOLOID: f32 = 3.0;

// The shadow of one point or spot light: its tiles in the shadow atlas.
struct ShadowLight {
    matrix: mat4x4f,  // spot: view → clip; point: view → light frame (metres, origin at the light)
    params: vec4f,    // x: kind (SHADOW_*), y: near (m), z: tan of the half field of view (spot, cube)
                      //    or the paraboloid scale s (p = d.xy/(1 + d.z) spans [−s, s]), w: tile size (texels)
    rects: array<vec4f, 6>,  // atlas uv rect of each tile: offset (xy), size (zw); size 0: not rendered (lit)
};

// -- cascades -----------------------------------------------------------------------------------
// Index of the first of `count` spheres (centre xyz, radius² w) that contains p (|p − c|² < r²),
// −1 when p is outside all of them ("lit": beyond the shadow distance).
fn cascade_select(p: vec3f, spheres: array<vec4f, 4>, count: u32) -> i32 {
    for (var i = 0u; i < min(count, SHADOW_MAX_CASCADES); i++) {
        let d = p - spheres[i].xyz;
        if (dot(d, d) < spheres[i].w) {
            return i32(i);
        }
    }
    return -1;
}

// Weight of the next cascade in the border band of a cascade (0 inside, rising to 1 at the
// sphere): smoothstep over the outer `fraction` of the radius. 0 when blending is off.
fn cascade_blend_weight(p: vec3f, sphere: vec4f, radius: f32, fraction: f32) -> f32 {
    if (fraction <= 0.0) {
        return 0.0;
    }
    let r = length(p - sphere.xyz);
    return smoothstep(radius * (1.0 - fraction), radius, r);
}

// -- cube maps (six atlas tiles) ------------------------------------------------------------------
// Face of the largest |component| of v: 0 +X, 1 −X, 2 +Y, 3 −Y, 4 +Z, 5 −Z (ties: x before y before z).
fn cube_face(v: vec3f) -> u32 {
    let a = abs(v);
    if (a.x >= a.y && a.x >= a.z) {
        return select(1u, 0u, v.x >= 0.0);
    }
    if (a.y >= a.z) {
        return select(3u, 2u, v.y >= 0.0);
    }
    return select(5u, 4u, v.z >= 0.0);
}

// (s, t, major) of v in the frame of cube face `face`: the face looks along f with up u and
// right r = f × u, so s = r·v, t = u·v, major = f·v (> 0 on its own face). The same table is
// prepass/passes/shadows/projections.py:CUBE_FACES.
fn cube_face_coords(v: vec3f, face: u32) -> vec3f {
    switch face {
        case 0u: { return vec3f(v.z, v.y, v.x); }    // f +X, u +Y, r +Z
        case 1u: { return vec3f(-v.z, v.y, -v.x); }  // f −X, u +Y, r −Z
        case 2u: { return vec3f(v.x, v.z, v.y); }    // f +Y, u +Z, r +X
        case 3u: { return vec3f(-v.x, v.z, -v.y); }  // f −Y, u +Z, r −X
        case 4u: { return vec3f(-v.x, v.y, v.z); }   // f +Z, u +Y, r −X
        default: { return vec3f(v.x, v.y, -v.z); }   // f −Z, u +Y, r +X
    }
}

// -- dual-paraboloid maps (two atlas tiles) -----------------------------------------------------
// Paraboloid coordinates of unit direction d in the hemisphere `hemi` (+1: +Z, −1: −Z):
// p = d.xy / (1 + hemi·d.z), returned with hemi·d.z (the cosine to the hemisphere's axis).
// |p| = tan(θ/2): 1 at 90°, so a tile spanning [−s, s] (s > 1) overlaps the other hemisphere.
fn paraboloid_project(d: vec3f, hemi: f32) -> vec3f {
    let c = hemi * d.z;
    return vec3f(d.xy / max(1.0 + c, 1e-6), c);
}

// The unit direction whose paraboloid coordinates are p in hemisphere `hemi` (the inverse).
fn paraboloid_direction(p: vec2f, hemi: f32) -> vec3f {
    let q = dot(p, p);
    return vec3f(2.0 * p, hemi * (1.0 - q)) / (1.0 + q);
}

// -- bias, uv, filtering ------------------------------------------------------------------------
// The size in metres of one texel of a perspective shadow map (a spot's tile, a cube face) at
// distance z along its axis: the map spans 2·tan(half field of view)·z over `size` texels (the
// near plane's size below it, where nothing is drawn anyway).
fn perspective_texel(tan_half_fov: f32, z: f32, near: f32, size: f32) -> f32 {
    return 2.0 * tan_half_fov * max(z, near) / size;
}

// The lookup point: p moved along the normal n by `bias.z` texels and towards the light by
// `bias.x + bias.y·tan θ` texels (tan clamped to 10), where one texel measures `texel` metres at p.
// θ is the larger of the angles n and g make with l: g is the geometric normal of the facet p
// lies on, which the shadow map holds, n the shading normal — a normal map tilting n towards a
// light at a grazing angle took the slope bias away while the facet still sloped steeply in the
// map (found in review: acne over a flat floor, lit fraction down to 0.59).
fn shadow_offset_position(p: vec3f, n: vec3f, g: vec3f, l: vec3f, texel: f32, bias: vec3f) -> vec3f {
    let c = clamp(min(dot(n, l), dot(g, l)), 0.0, 1.0);
    let tan_theta = min(sqrt(max(1.0 - c * c, 0.0)) / max(c, 1e-4), 10.0);
    return p + n * (bias.z * texel) + l * ((bias.x + bias.y * tan_theta) * texel);
}

// Texture uv of NDC xy inside the atlas rect (offset xy, size zw): u = (x+1)/2, v = (1−y)/2.
fn shadow_rect_uv(ndc: vec2f, rect: vec4f) -> vec2f {
    return rect.xy + vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5) * rect.zw;
}

// Percentage-closer filtering over (2r + 1) × (2r + 1) texels around uv: the mean of (2r)²
// bilinear `greater-equal` comparisons at half-texel offsets ±½, ±1½, … (r = 0: one bilinear
// comparison), so the kernel is a tent of radius r + ½ texels; every tap is clamped half a texel
// inside the rect (lo, hi) so that no filter footprint reads a neighbouring tile. Returns the lit
// fraction in [0, 1].
fn shadow_pcf(t: texture_depth_2d, s: sampler_comparison, uv: vec2f, reference: f32, lo: vec2f, hi: vec2f,
              texel: f32, radius: i32) -> f32 {
    let a = lo + vec2f(0.5 * texel);
    let b = hi - vec2f(0.5 * texel);
    if (radius <= 0) {
        return textureSampleCompareLevel(t, s, clamp(uv, a, b), reference);
    }
    var sum = 0.0;
    for (var y = -radius; y < radius; y++) {
        for (var x = -radius; x < radius; x++) {
            let c = clamp(uv + (vec2f(f32(x), f32(y)) + 0.5) * texel, a, b);
            sum += textureSampleCompareLevel(t, s, c, reference);
        }
    }
    let w = f32(2 * radius);
    return sum / (w * w);
}

// The same on one layer of a texture array (cascades), clamped to the whole layer.
fn shadow_pcf_layer(t: texture_depth_2d_array, s: sampler_comparison, uv: vec2f, layer: i32, reference: f32,
                    texel: f32, radius: i32) -> f32 {
    let a = vec2f(0.5 * texel);
    let b = vec2f(1.0 - 0.5 * texel);
    if (radius <= 0) {
        return textureSampleCompareLevel(t, s, clamp(uv, a, b), layer, reference);
    }
    var sum = 0.0;
    for (var y = -radius; y < radius; y++) {
        for (var x = -radius; x < radius; x++) {
            let c = clamp(uv + (vec2f(f32(x), f32(y)) + 0.5) * texel, a, b);
            sum += textureSampleCompareLevel(t, s, c, layer, reference);
        }
    }
    let w = f32(2 * radius);
    return sum / (w * w);
}
