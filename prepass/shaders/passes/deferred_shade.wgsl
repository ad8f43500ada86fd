// passes/deferred_shade.wgsl — classic deferred shading: the same light volumes as the Light
// Pre-Pass (passes/light_common.wgsl), but each light evaluates the whole Blinn-Phong model
// from the fat G-buffer and adds outgoing radiance into the HDR target. fs_ambient writes
// ambient·ao·albedo + emissive over the background clear on covered pixels (no blending),
// before the lights; ao is the material's occlusion × screen-space AO (passes/ssao.py).

#include "passes/light_common.wgsl"

@group(0) @binding(4) var t_albedo: texture_2d<f32>;
@group(0) @binding(5) var t_specular: texture_2d<f32>;
@group(0) @binding(6) var t_emissive: texture_2d<f32>;
@group(0) @binding(7) var t_ssao: texture_2d<f32>;  // fs_ambient: passes/ssao.py's ssao.ao, or 1×1 white

fn shade(frag: vec4f, inc: Incident, s: Surface) -> vec4f {
    let px = vec2i(frag.xy);
    let albedo = textureLoad(t_albedo, px, 0).rgb;
    let specular = textureLoad(t_specular, px, 0).rgb;
    return vec4f(blinn_phong(s.normal, inc.l, s.view_dir, inc.e, albedo, specular, s.power), 0.0);
}

@fragment
fn fs_ambient(in: LightVsOut) -> @location(0) vec4f {
    let px = vec2i(in.clip.xy);
    let albedo_ao = textureLoad(t_albedo, px, 0);
    let emissive = textureLoad(t_emissive, px, 0).rgb;
    let ssao = textureLoad(t_ssao, min(px, vec2i(textureDimensions(t_ssao)) - 1), 0).r;
    return vec4f(u_view.ambient.rgb * (albedo_ao.a * ssao) * albedo_ao.rgb + emissive, 1.0);
}

@fragment
fn fs_directional(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    return shade(in.clip, incident_directional(lights[in.light]), s);
}

@fragment
fn fs_point(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    return shade(in.clip, incident_point(lights[in.light], s.position), s);
}

@fragment
fn fs_spot(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    return shade(in.clip, incident_spot(lights[in.light], s.position), s);
}

@fragment
fn fs_directional_shadowed(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    return shade(in.clip, incident_directional_shadowed(in.light, s, in.clip), s);
}

@fragment
fn fs_point_shadowed(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    return shade(in.clip, incident_point_shadowed(in.light, s, in.clip), s);
}

@fragment
fn fs_spot_shadowed(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    return shade(in.clip, incident_spot_shadowed(in.light, s, in.clip), s);
}
