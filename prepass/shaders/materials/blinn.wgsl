// materials/blinn.wgsl — the Blinn-Phong material, with an entry point per technique:
//   fs_lpp      Light Pre-Pass material pass: reads the light buffer at its pixel and resolves
//               ambient·albedo + albedo/π·L.rgb + specular·(n+8)/(8π)·L.a·chroma(L.rgb);
//   fs_forward  forward renderer: loops over every light of every type (storage buffers, counts
//               in a uniform — no fixed light count, no recompilation when the count changes);
//   fs_gbuffer  classic deferred: writes the fat G-buffer (normal+power, albedo, specular).
// All output pre-exposed radiance. The vertex stage is the same transform as the geometry pass
// (lib/instance.wgsl, @invariant), so depth `equal` tests hit exactly.

#include "lib/view.wgsl"
#include "lib/normals.wgsl"
#include "lib/instance.wgsl"
#include "lib/lights.wgsl"

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var<storage, read> instances: array<Instance>;
@group(0) @binding(2) var t_light: texture_2d<f32>;

// forward only
struct LightCounts {
    directional: u32,
    point: u32,
    spot: u32,
    pad: u32,
};
@group(1) @binding(0) var<storage, read> directional_lights: array<Light>;
@group(1) @binding(1) var<storage, read> point_lights: array<Light>;
@group(1) @binding(2) var<storage, read> spot_lights: array<Light>;
@group(1) @binding(3) var<uniform> light_counts: LightCounts;

struct VsOut {
    @builtin(position) @invariant clip: vec4f,
    @location(0) view_normal: vec3f,
    @location(1) view_position: vec3f,
    @location(2) @interpolate(flat) instance: u32,
};

@vertex
fn vs_main(v: VertexIn, @builtin(instance_index) ii: u32) -> VsOut {
    let inst = instances[ii];
    let world = instance_world_position(inst, v.position);
    var out: VsOut;
    out.clip = u_view.view_proj * world;
    out.view_normal = (u_view.view * vec4f(instance_world_normal(inst, v.normal), 0.0)).xyz;
    out.view_position = (u_view.view * world).xyz;
    out.instance = ii;
    return out;
}

fn surface_normal(in: VsOut, front: bool) -> vec3f {
    let n = safe_normalize(in.view_normal, vec3f(0.0, 0.0, 1.0));
    return select(-n, n, front);
}

@fragment
fn fs_lpp(in: VsOut) -> @location(0) vec4f {
    let inst = instances[in.instance];
    let light = textureLoad(t_light, vec2i(in.clip.xy), 0);
    let radiance = lpp_blinn_phong(light, u_view.ambient.rgb, inst.albedo.rgb, inst.specular.rgb, inst.specular.a);
    return vec4f(radiance, 1.0);
}

@fragment
fn fs_forward(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    let inst = instances[in.instance];
    let n = surface_normal(in, front);
    // the shading point is rebuilt from this fragment's depth exactly as the screen-space light
    // passes rebuild it from the depth buffer, so the renderers differ only in what they store
    let p = view_position_from_depth(in.clip.xy * u_view.viewport.zw, in.clip.z, u_view.inv_proj);
    let v = safe_normalize(-p, vec3f(0.0, 0.0, 1.0));
    let albedo = inst.albedo.rgb;
    let specular = inst.specular.rgb;
    let power = inst.specular.a;
    var c = u_view.ambient.rgb * albedo;
    for (var i = 0u; i < light_counts.directional; i++) {
        let inc = incident_directional(directional_lights[i]);
        c += blinn_phong(n, inc.l, v, inc.e, albedo, specular, power);
    }
    for (var i = 0u; i < light_counts.point; i++) {
        let inc = incident_point(point_lights[i], p);
        c += blinn_phong(n, inc.l, v, inc.e, albedo, specular, power);
    }
    for (var i = 0u; i < light_counts.spot; i++) {
        let inc = incident_spot(spot_lights[i], p);
        c += blinn_phong(n, inc.l, v, inc.e, albedo, specular, power);
    }
    return vec4f(c, 1.0);
}

struct GBuffer {
    @location(0) normals: vec4u,   // oct normal (rg), power (b), covered (a) — as geometry.normals
    @location(1) albedo: vec4f,    // linear albedo (rgb)
    @location(2) specular: vec4f,  // linear specular colour (rgb)
};

@fragment
fn fs_gbuffer(in: VsOut, @builtin(front_facing) front: bool) -> GBuffer {
    let inst = instances[in.instance];
    var g: GBuffer;
    g.normals = vec4u(oct_encode_u16(surface_normal(in, front)), encode_power(inst.specular.a), 1u);
    g.albedo = vec4f(inst.albedo.rgb, 1.0);
    g.specular = vec4f(inst.specular.rgb, 1.0);
    return g;
}
