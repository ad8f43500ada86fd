// materials/blinn.wgsl — Blinn-Phong material for the Light Pre-Pass material pass.
// Draws the opaque geometry again (depth `equal`, no depth write), reads the light buffer
// at its pixel and resolves: ambient·albedo + albedo/π·L.rgb + specular·(n+8)/(8π)·L.a·chroma(L.rgb).
// Output: pre-exposed radiance into "material.hdr".

#include "lib/view.wgsl"
#include "lib/instance.wgsl"
#include "lib/lighting.wgsl"

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var<storage, read> instances: array<Instance>;
@group(0) @binding(2) var t_light: texture_2d<f32>;

struct VsOut {
    @builtin(position) @invariant clip: vec4f,
    @location(0) @interpolate(flat) instance: u32,
};

@vertex
fn vs_main(v: VertexIn, @builtin(instance_index) ii: u32) -> VsOut {
    let inst = instances[ii];
    var out: VsOut;
    out.clip = u_view.view_proj * instance_world_position(inst, v.position);
    out.instance = ii;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4f {
    let inst = instances[in.instance];
    let light = textureLoad(t_light, vec2i(in.clip.xy), 0);
    let radiance = lpp_blinn_phong(light, u_view.ambient.rgb, inst.albedo.rgb, inst.specular.rgb, inst.specular.a);
    return vec4f(radiance, 1.0);
}
