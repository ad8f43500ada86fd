// passes/light_fullscreen.wgsl — point or spot lights drawn as full-screen triangles instead of
// volumes (the reference for the volume test: both must give the same light buffer). SPOT
// selects the spot model. Same maths as light_point.wgsl / light_spot.wgsl.

#include "passes/light_common.wgsl"
#include "lib/fullscreen.wgsl"

struct VsOut {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) light: u32,
};

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> VsOut {
    var out: VsOut;
    out.clip = fullscreen_position(vi, 0.0);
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
    var att = attenuation_point(d, light.position_range.w);
    if (SPOT) {
        let cos_angle = dot(-l, light.direction_cos_outer.xyz);
        att = attenuation_spot(d, light.position_range.w, cos_angle,
                               light.color_cos_inner.a, light.direction_cos_outer.w);
    }
    return lpp_light_term(s.normal, l, s.view_dir, light.color_cos_inner.rgb * att, s.power);
}
