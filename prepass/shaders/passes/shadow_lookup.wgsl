// passes/shadow_lookup.wgsl — the shadow lookups every lit shader shares (light accumulation,
// deferred shading, forward): the shadow bindings (group 3) and one function per light type that
// returns the lit fraction in [0, 1] of view-space point p with shading normal n and geometric
// (facet) normal g, l pointing to the light.
// Each scales the light's E (its Att), so all three renderers darken by the same factor.
// Records are built by prepass/passes/shadows/ (csm.py, atlas.py); see lib/shadows.wgsl.

#include "lib/shadows.wgsl"

@group(3) @binding(0) var<uniform> u_shadow: ShadowGlobals;
@group(3) @binding(1) var<storage, read> shadow_lights: array<ShadowLight>;
@group(3) @binding(2) var t_shadow_cascades: texture_depth_2d_array;
@group(3) @binding(3) var t_shadow_atlas: texture_depth_2d;
@group(3) @binding(4) var s_shadow: sampler_comparison;

// PCF lookup of cascade slot k (light-major index into u_shadow.cascades).
fn shadow_cascade_sample(k: u32, p: vec3f, n: vec3f, g: vec3f, l: vec3f) -> f32 {
    let c = u_shadow.cascades[k];
    let q = shadow_offset_position(p, n, g, l, c.params.x, u_shadow.csm_bias.xyz);
    let clip = c.matrix * vec4f(q, 1.0);
    let uv = vec2f(clip.x * 0.5 + 0.5, 0.5 - clip.y * 0.5);
    return shadow_pcf_layer(t_shadow_cascades, s_shadow, uv, i32(c.params.y), clip.z, c.params.w,
                            i32(u_shadow.csm.z));
}

// Cascaded shadow of directional light `light` (< u_shadow.csm.y): the first cascade sphere that
// contains p, optionally blended with the next one across the outer band of its sphere; lit (1)
// outside every sphere.
fn shadow_directional(light: u32, p: vec3f, n: vec3f, g: vec3f, l: vec3f) -> f32 {
    let count = min(u_shadow.csm.x, SHADOW_MAX_CASCADES);
    let first = light * SHADOW_MAX_CASCADES;
    var spheres: array<vec4f, 4>;
    for (var i = 0u; i < SHADOW_MAX_CASCADES; i++) {
        spheres[i] = u_shadow.cascades[first + i].sphere;
    }
    let c = cascade_select(p, spheres, count);
    if (c < 0) {
        return 1.0;
    }
    let k = first + u32(c);
    let s0 = shadow_cascade_sample(k, p, n, g, l);
    let w = cascade_blend_weight(p, u_shadow.cascades[k].sphere, u_shadow.cascades[k].params.z, u_shadow.csm_bias.w);
    if (w <= 0.0) {
        return s0;
    }
    let next = u32(c) + 1u;
    if (next >= count) {
        return mix(s0, 1.0, w);  // the last cascade fades out towards the shadow distance
    }
    let sn = u_shadow.cascades[first + next].sphere;
    let d = p - sn.xyz;
    if (dot(d, d) >= sn.w) {
        return s0;  // the next cascade does not reach here: no blend
    }
    return mix(s0, shadow_cascade_sample(first + next, p, n, g, l), w);
}

// Spot light `light` (index among the spot lights with shadows, packed first): one atlas tile.
fn shadow_spot(light: u32, p: vec3f, n: vec3f, g: vec3f, l: vec3f) -> f32 {
    let i = u_shadow.bases.y + light;
    let params = shadow_lights[i].params;
    let rect = shadow_lights[i].rects[0];
    if (params.x != SHADOW_SPOT || rect.z <= 0.0) {
        return 1.0;
    }
    let m = shadow_lights[i].matrix;
    let texel = perspective_texel(params.z, (m * vec4f(p, 1.0)).w, params.y, params.w);  // clip w: depth
    let clip = m * vec4f(shadow_offset_position(p, n, g, l, texel, u_shadow.atlas_bias.xyz), 1.0);
    // behind the light, or outside the map (a cone wider than the 85° it is mapped at): unshadowed,
    // not the clamped edge texel's depth (which streaked every caster at the edge out to the cone)
    if (clip.w <= 0.0 || any(abs(clip.xy) > vec2f(clip.w))) {
        return 1.0;
    }
    let uv = shadow_rect_uv(clip.xy / clip.w, rect);
    return shadow_pcf(t_shadow_atlas, s_shadow, uv, clip.z / clip.w, rect.xy, rect.xy + rect.zw, u_shadow.atlas.y,
                      i32(u_shadow.atlas.z));
}

// Point light `light` (index among the point lights with shadows, packed first): a cube map
// (six tiles, face by the major axis) or a dual-paraboloid map (two tiles, hemisphere by the sign
// of z in the light frame, the paraboloid projection evaluated here per pixel).
fn shadow_point(light: u32, p: vec3f, n: vec3f, g: vec3f, l: vec3f) -> f32 {
    let i = u_shadow.bases.x + light;
    let params = shadow_lights[i].params;
    let m = shadow_lights[i].matrix;
    let v = (m * vec4f(p, 1.0)).xyz;
    var rect: vec4f;
    var ndc: vec2f;
    var reference: f32;
    if (params.x == SHADOW_CUBE) {
        let face = cube_face(v);
        rect = shadow_lights[i].rects[face];
        if (rect.z <= 0.0) {
            return 1.0;
        }
        let texel = perspective_texel(params.z, cube_face_coords(v, face).z, params.y, params.w);
        let q = (m * vec4f(shadow_offset_position(p, n, g, l, texel, u_shadow.atlas_bias.xyz), 1.0)).xyz;
        let g = cube_face_coords(q, face);
        let major = max(g.z, 1e-6);
        ndc = g.xy / (major * params.z);
        reference = params.y / major;
    } else if (params.x == SHADOW_PARABOLOID) {
        let front = v.z >= 0.0;
        let hemi = select(-1.0, 1.0, front);
        rect = shadow_lights[i].rects[select(1u, 0u, front)];
        if (rect.z <= 0.0) {
            return 1.0;
        }
        let dist = length(v);
        let cos_axis = hemi * v.z / max(dist, 1e-6);
        let texel = max(dist, params.y) * (1.0 + cos_axis) * 2.0 * params.z / params.w;
        let q = (m * vec4f(shadow_offset_position(p, n, g, l, texel, u_shadow.atlas_bias.xyz), 1.0)).xyz;
        let dq = max(length(q), 1e-6);
        ndc = paraboloid_project(q / dq, hemi).xy / params.z;
        reference = params.y / dq;
    } else {
        return 1.0;
    }
    let uv = shadow_rect_uv(ndc, rect);
    return shadow_pcf(t_shadow_atlas, s_shadow, uv, reference, rect.xy, rect.xy + rect.zw, u_shadow.atlas.y,
                      i32(u_shadow.atlas.z));
}
