// passes/geometry.wgsl — Light Pre-Pass stage 1: depth + (octahedral view normal, specular power).
//
// Target "geometry.normals" (rgba16uint): rg = 16-bit octahedral view normal (oct_encode_u16),
// b = Blinn-Phong power in 12.4 fixed point (encode_power), a = 1 (covered).
// The same vertex stage, without a fragment stage, is every renderer's depth-only pass.

#include "lib/view.wgsl"
#include "lib/normals.wgsl"
#include "lib/instance.wgsl"

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var<storage, read> instances: array<Instance>;

struct VsOut {
    @builtin(position) @invariant clip: vec4f,
    @location(0) view_normal: vec3f,
    @location(1) @interpolate(flat) instance: u32,
};

@vertex
fn vs_main(v: VertexIn, @builtin(instance_index) ii: u32) -> VsOut {
    let inst = instances[ii];
    var out: VsOut;
    out.clip = u_view.view_proj * instance_world_position(inst, v.position);
    out.view_normal = (u_view.view * vec4f(instance_world_normal(inst, v.normal), 0.0)).xyz;
    out.instance = ii;
    return out;
}

@fragment
fn fs_main(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4u {
    var n = safe_normalize(in.view_normal, vec3f(0.0, 0.0, 1.0));
    n = select(-n, n, front);
    let power = instances[in.instance].specular.a;
    return vec4u(oct_encode_u16(n), encode_power(power), 1u);
}
