// lib/lighting.wgsl — the shading model shared by every renderer (physical units).
//
// E = intensity·colour·Att (lux for directional; candela·Att for point/spot),
//   point Att(d) = clamp(1 − (d/range)⁴, 0, 1)² / max(d², 1e−4)
//   spot  Att    = point Att × smoothstep(cos outer, cos inner, cos angle-to-axis)
// Outgoing radiance = ambient·albedo
//   + Σ E·max(N·L, 0)·(albedo/π + specular·(n + 8)/(8π)·max(N·H, 0)^n), specular 0 where N·L ≤ 0.

#include "lib/color.wgsl"

const PI: f32 = 3.14159265358979;

fn attenuation_point(d: f32, range: f32) -> f32 {
    let r = d / range;
    let x = clamp(1.0 - r * r * r * r, 0.0, 1.0);
    return x * x / max(d * d, 1e-4);
}

fn attenuation_spot(d: f32, range: f32, cos_angle: f32, cos_inner: f32, cos_outer: f32) -> f32 {
    return attenuation_point(d, range) * smoothstep(cos_outer, cos_inner, cos_angle);
}

// (N·H)^n, 0 for N·H ≤ 0 (pow of 0 is undefined in WGSL).
fn specular_lobe(n_dot_h: f32, power: f32) -> f32 {
    return select(0.0, pow(n_dot_h, power), n_dot_h > 0.0);
}

// Energy normalisation of the Blinn-Phong lobe: (n + 8) / (8π).
fn blinn_phong_norm(power: f32) -> f32 {
    return (power + 8.0) / (8.0 * PI);
}

// Radiance reflected towards v from a light of illuminance-at-normal-incidence e arriving from l.
fn blinn_phong(n: vec3f, l: vec3f, v: vec3f, e: vec3f, albedo: vec3f, specular: vec3f, power: f32) -> vec3f {
    let n_dot_l = dot(n, l);
    if (n_dot_l <= 0.0) {
        return vec3f(0.0);
    }
    let h = normalize(l + v);
    let spec = specular * blinn_phong_norm(power) * specular_lobe(dot(n, h), power);
    return e * n_dot_l * (albedo / PI + spec);
}

// Light Pre-Pass accumulation term of one light:
//   rgb = E·N·L (coloured illuminance), a = lum(E)·N·L·(N·H)^n.
fn lpp_light_term(n: vec3f, l: vec3f, v: vec3f, e: vec3f, power: f32) -> vec4f {
    let n_dot_l = dot(n, l);
    if (n_dot_l <= 0.0) {
        return vec4f(0.0);
    }
    let h = normalize(l + v);
    return vec4f(e * n_dot_l, luminance(e) * n_dot_l * specular_lobe(dot(n, h), power));
}

// Light Pre-Pass material resolve (Blinn-Phong):
//   ambient·albedo + albedo/π·L.rgb + specular·(n+8)/(8π)·L.a·chroma(L.rgb).
// Exact for one light; an approximation of the specular colour for several.
fn lpp_blinn_phong(light: vec4f, ambient: vec3f, albedo: vec3f, specular: vec3f, power: f32) -> vec3f {
    return ambient * albedo + albedo / PI * light.rgb
        + specular * blinn_phong_norm(power) * light.a * chroma(light.rgb);
}
