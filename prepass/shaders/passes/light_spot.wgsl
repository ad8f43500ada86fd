// passes/light_spot.wgsl — spot lights as instanced cone volumes.
//
// The unit cone has its apex at the origin and opens along +Z to a base at z = 1 of
// radius 1 (polygon circumscribing the circle). Per instance it is scaled to
// (range·tan(outer), range·tan(outer), range) and turned to the light's direction:
// such a cone contains the whole spherical sector the light reaches. Same back-face
// / `less-equal` depth trick as point lights.

#include "passes/light_common.wgsl"

struct VsOut {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) light: u32,
};

// Orthonormal basis whose third axis is `d` (Duff et al. 2017, branchless).
fn basis_from(d: vec3f) -> mat3x3f {
    let s = select(-1.0, 1.0, d.z >= 0.0);
    let a = -1.0 / (s + d.z);
    let b = d.x * d.y * a;
    let t = vec3f(1.0 + s * d.x * d.x * a, s * b, -s * d.x);
    let bt = vec3f(b, s + d.y * d.y * a, -d.y);
    return mat3x3f(t, bt, d);
}

@vertex
fn vs_main(@location(0) p: vec3f, @builtin(instance_index) ii: u32) -> VsOut {
    let light = lights[ii];
    let range = light.position_range.w;
    let cos_outer = light.direction_cos_outer.w;
    let tan_outer = sqrt(max(1.0 - cos_outer * cos_outer, 0.0)) / cos_outer;
    let local = vec3f(p.xy * range * tan_outer, p.z * range);
    let view_pos = light.position_range.xyz + basis_from(light.direction_cos_outer.xyz) * local;
    var out: VsOut;
    out.clip = u_view.proj * vec4f(view_pos, 1.0);
    out.light = ii;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4f {
    let s = load_surface(in.clip);
    let light = lights[in.light];
    let to_light = light.position_range.xyz - s.position;
    let d = length(to_light);
    let l = to_light / max(d, 1e-20);
    let cos_angle = dot(-l, light.direction_cos_outer.xyz);
    let att = attenuation_spot(d, light.position_range.w, cos_angle,
                               light.color_cos_inner.a, light.direction_cos_outer.w);
    return lpp_light_term(s.normal, l, s.view_dir, light.color_cos_inner.rgb * att, s.power);
}
