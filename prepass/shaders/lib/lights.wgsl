// lib/lights.wgsl — the light record every renderer reads, and the light arriving at a point.
//
// Records are view space and pre-exposed (intensity·colour·exposure), packed in numpy by
// prepass/frame/uniforms.py:pack_lights — one storage buffer per light type.
// `direction` is the direction the light travels.

#include "lib/lighting.wgsl"

// The Light Pre-Pass light buffer holds exposed illuminance × this (rgb = Σ E·N·L, a = the specular
// sum): fp16 stops at 65504, and illuminance is π/albedo times the radiance forward and deferred
// store, so without it a 100,000 lux sun at EV100 0 saturated (found in review); a power of two,
// so the stored values round exactly as before. The resolve and the read-back divide it out
// (frame/resources.py LIGHT_BUFFER_SCALE mirrors it).
const LIGHT_BUFFER_SCALE: f32 = 0.0625;

struct Light {
    position_range: vec4f,       // position (point/spot), range (point/spot)
    direction_cos_outer: vec4f,  // direction of travel (directional/spot), cos outer angle (spot)
    color_cos_inner: vec4f,      // intensity·colour·exposure, cos inner angle (spot)
};

// Unit direction towards the light (xyz) and the illuminance E it delivers at normal incidence (rgb).
struct Incident {
    l: vec3f,
    e: vec3f,
};

fn incident_directional(light: Light) -> Incident {
    return Incident(-light.direction_cos_outer.xyz, light.color_cos_inner.rgb);
}

fn incident_point(light: Light, p: vec3f) -> Incident {
    let to_light = light.position_range.xyz - p;
    let d = length(to_light);
    let l = to_light / max(d, 1e-20);
    return Incident(l, light.color_cos_inner.rgb * attenuation_point(d, light.position_range.w));
}

fn incident_spot(light: Light, p: vec3f) -> Incident {
    let to_light = light.position_range.xyz - p;
    let d = length(to_light);
    let l = to_light / max(d, 1e-20);
    let cos_angle = dot(-l, light.direction_cos_outer.xyz);
    let att = attenuation_spot(d, light.position_range.w, cos_angle,
                               light.color_cos_inner.a, light.direction_cos_outer.w);
    return Incident(l, light.color_cos_inner.rgb * att);
}

// A point or spot light prepared once for many shading points: the divisions and the luminance
// that incident_* and lpp_light_term would repeat at every point. The tiled light pass prepares
// a light once per invocation and evaluates it for eight pixels.
struct PreparedLight {
    position: vec3f,
    inv_range2: f32,  // 1 / range² (not range⁻⁴: range⁴ overflows f32 past 4.3·10⁹ m, found in review)
    e: vec3f,         // intensity·colour·exposure
    lum: f32,         // luminance(e)
    direction: vec3f, // spot: direction of travel
    cos_outer: f32,   // spot
    inv_cone: f32,    // spot: 1 / (cos inner − cos outer)
};

fn prepare_point(light: Light) -> PreparedLight {
    let e = light.color_cos_inner.rgb;
    return PreparedLight(light.position_range.xyz, 1.0 / (light.position_range.w * light.position_range.w), e,
                         luminance(e), vec3f(0.0), 0.0, 0.0);
}

fn prepare_spot(light: Light) -> PreparedLight {
    var q = prepare_point(light);
    q.direction = light.direction_cos_outer.xyz;
    q.cos_outer = light.direction_cos_outer.w;
    // the scene keeps inner < outer; the floor only guards edges that are equal in f32
    q.inv_cone = 1.0 / max(light.color_cos_inner.a - light.direction_cos_outer.w, 1e-7);
    return q;
}

// lpp_light_term(n, L, v, E, power) of a point light at shading point p (n_dot_v = n·v): the
// same value, to f32 rounding, with no division and without L or H as vectors: N·L and L·V are
// dot products with p's offset to the light times 1/d, and N·H = (N·L + N·V) / |L + V| with
// |L + V|² = 2 + 2·L·V. The attenuation window is max(1 − d⁴/r⁴, 0)² · min(1/d², 1e4), which is
// attenuation_point's clamp(1 − (d/r)⁴, 0, 1)² / max(d², 1e−4), (d/r)⁴ as ((d²)·(1/r²))².
fn lpp_point_term(q: PreparedLight, p: vec3f, n: vec3f, v: vec3f, n_dot_v: f32, power: f32) -> vec4f {
    let to_light = q.position - p;
    let d2 = max(dot(to_light, to_light), 1e-30);
    let inv_d = inverseSqrt(d2);
    let dr2 = d2 * q.inv_range2;  // (d/r)²
    let x = max(1.0 - dr2 * dr2, 0.0);
    return lpp_prepared_term(q, dot(n, to_light) * inv_d, dot(to_light, v) * inv_d,
                             x * x * min(inv_d * inv_d, 1e4), n_dot_v, power);
}

// The same for a spot light: the point term × smoothstep(cos outer, cos inner, cos angle).
fn lpp_spot_term(q: PreparedLight, p: vec3f, n: vec3f, v: vec3f, n_dot_v: f32, power: f32) -> vec4f {
    let to_light = q.position - p;
    let d2 = max(dot(to_light, to_light), 1e-30);
    let inv_d = inverseSqrt(d2);
    let dr2 = d2 * q.inv_range2;  // (d/r)²
    let x = max(1.0 - dr2 * dr2, 0.0);
    let t = clamp((-dot(to_light, q.direction) * inv_d - q.cos_outer) * q.inv_cone, 0.0, 1.0);
    return lpp_prepared_term(q, dot(n, to_light) * inv_d, dot(to_light, v) * inv_d,
                             x * x * min(inv_d * inv_d, 1e4) * (t * t * (3.0 - 2.0 * t)), n_dot_v, power);
}

// The rgb of lpp_point_term alone (E·k, the same expression, so the same rounding): for a light
// whose specular lobe is culled where it cannot reach (passes/light_tiled_common.wgsl lobe_reaches).
fn lpp_point_diffuse(q: PreparedLight, p: vec3f, n: vec3f) -> vec3f {
    let to_light = q.position - p;
    let d2 = max(dot(to_light, to_light), 1e-30);
    let inv_d = inverseSqrt(d2);
    let dr2 = d2 * q.inv_range2;  // (d/r)²
    let x = max(1.0 - dr2 * dr2, 0.0);
    let att = x * x * min(inv_d * inv_d, 1e4);
    return q.e * (att * max(dot(n, to_light) * inv_d, 0.0));
}

// The rgb of lpp_spot_term alone.
fn lpp_spot_diffuse(q: PreparedLight, p: vec3f, n: vec3f) -> vec3f {
    let to_light = q.position - p;
    let d2 = max(dot(to_light, to_light), 1e-30);
    let inv_d = inverseSqrt(d2);
    let dr2 = d2 * q.inv_range2;  // (d/r)²
    let x = max(1.0 - dr2 * dr2, 0.0);
    let t = clamp((-dot(to_light, q.direction) * inv_d - q.cos_outer) * q.inv_cone, 0.0, 1.0);
    let att = x * x * min(inv_d * inv_d, 1e4) * (t * t * (3.0 - 2.0 * t));
    return q.e * (att * max(dot(n, to_light) * inv_d, 0.0));
}

// lpp_light_term from the cosines N·L, L·V, N·V and the attenuation att, without a branch (a
// CPU rasteriser runs both sides of one): (E·k, lum(E)·k·(N·H)^n), k = att·max(N·L, 0).
fn lpp_prepared_term(q: PreparedLight, n_dot_l: f32, l_dot_v: f32, att: f32, n_dot_v: f32, power: f32) -> vec4f {
    // clamped at 1: where L ≈ −V (a light behind the surface on the pixel's view ray, which only a
    // back-facing shading normal with N·L > 0 sees) 2 + 2·L·V is rounding and the quotient
    // unbounded; there the lobe is off by at most lum(E)·k, where it would overflow
    let n_dot_h = min((n_dot_l + n_dot_v) * inverseSqrt(max(2.0 + 2.0 * l_dot_v, 1e-30)), 1.0);
    let k = att * max(n_dot_l, 0.0);
    return vec4f(q.e * k, q.lum * k * specular_lobe(n_dot_h, power));
}
