// passes/light_directional.wgsl — directional lights: one full-screen triangle per light, instanced.
// The triangle sits at depth 0 (infinity) with depth test `less`, so only covered pixels
// (scene depth > 0) shade; the background is skipped by the depth test.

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
    let l = -light.direction_cos_outer.xyz;
    return lpp_light_term(s.normal, l, s.view_dir, light.color_cos_inner.rgb, s.power);
}
