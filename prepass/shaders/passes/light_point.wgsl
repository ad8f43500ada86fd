// passes/light_point.wgsl — point lights as instanced sphere volumes.
//
// The unit volume mesh circumscribes the unit sphere (its vertices are pushed out so every
// face lies outside radius 1). Back faces are drawn with depth test `less-equal` against
// the scene (reverse-Z: the scene surface is in front of the volume's far side), which
// works with the camera inside or outside the volume. Pixels in front of the volume pass
// too but receive exactly 0 (Att = 0 beyond range).

#include "passes/light_common.wgsl"

struct VsOut {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) light: u32,
};

@vertex
fn vs_main(@location(0) p: vec3f, @builtin(instance_index) ii: u32) -> VsOut {
    let light = lights[ii];
    let view_pos = light.position_range.xyz + p * light.position_range.w;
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
    let e = light.color_cos_inner.rgb * attenuation_point(d, light.position_range.w);
    return lpp_light_term(s.normal, l, s.view_dir, e, s.power);
}
