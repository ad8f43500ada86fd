// passes/geometry.wgsl — Light Pre-Pass stage 1: depth + (octahedral view normal, specular power).
//
// Target "geometry.normals" (rgba16float): rg = oct_encode(view normal), b = Blinn-Phong power
// (stored as-is: fp16 holds every integer power up to 2048 exactly), a = 1 (covered).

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
fn fs_main(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    var n = safe_normalize(in.view_normal, vec3f(0.0, 0.0, 1.0));
    n = select(-n, n, front);
    let power = instances[in.instance].specular.a;
    return vec4f(oct_encode(n), power, 1.0);
}
