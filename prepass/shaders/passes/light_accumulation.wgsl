// passes/light_accumulation.wgsl — Light Pre-Pass stage 2: each light adds its term into the
// light buffer (rgba16float, additive):  rgb = E·N·L,  a = lum(E)·N·L·(N·H)^n.
// Vertex stages (volumes, full-screen) are in passes/light_common.wgsl; the *_shadowed entry
// points scale E by the light's shadow (lights with shadow maps, drawn first).

#include "passes/light_common.wgsl"

@fragment
fn fs_directional(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    let inc = incident_directional(lights[in.light]);
    return LIGHT_BUFFER_SCALE * lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
}

@fragment
fn fs_point(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    let inc = incident_point(lights[in.light], s.position);
    return LIGHT_BUFFER_SCALE * lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
}

@fragment
fn fs_spot(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    let inc = incident_spot(lights[in.light], s.position);
    return LIGHT_BUFFER_SCALE * lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
}

@fragment
fn fs_directional_shadowed(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    let inc = incident_directional_shadowed(in.light, s, in.clip);
    return LIGHT_BUFFER_SCALE * lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
}

@fragment
fn fs_point_shadowed(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    let inc = incident_point_shadowed(in.light, s, in.clip);
    return LIGHT_BUFFER_SCALE * lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
}

@fragment
fn fs_spot_shadowed(in: LightVsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    let inc = incident_spot_shadowed(in.light, s, in.clip);
    return LIGHT_BUFFER_SCALE * lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
}
