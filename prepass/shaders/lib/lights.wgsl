// lib/lights.wgsl — the light record every renderer reads, and the light arriving at a point.
//
// Records are view space and pre-exposed (intensity·colour·exposure), packed in numpy by
// prepass/frame/uniforms.py:pack_lights — one storage buffer per light type.
// `direction` is the direction the light travels.

#include "lib/lighting.wgsl"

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
