// passes/light_common.wgsl — what every screen-space light shader shares: the bindings,
// the G-buffer reads and the per-pixel surface reconstruction, and the light-volume vertex
// stages (entry points vs_fullscreen, vs_point, vs_spot).
//
// Volumes: the unit sphere mesh circumscribes the unit sphere; the unit cone has its apex at
// the origin and opens along +Z to a base at z = 1 of radius 1 (circumscribing polygon), per
// instance scaled to (range·tan outer, range·tan outer, range) and turned to the light's
// direction, so it contains the whole spherical sector the light reaches. Back faces are drawn
// with depth test `less-equal` (reverse-Z: the scene surface is in front of the volume's far
// side), which works with the camera inside or outside; pixels in front of the volume pass
// too but receive exactly 0 (Att = 0 beyond the range).
// Full-screen triangles sit at depth 0 (infinity) with test `less`: only covered pixels shade.
//
// Shadows: the `*_shadowed` fragment entry points of the including shaders scale E by the
// light's lit fraction (shadow_KIND of passes/shadow_lookup.wgsl, group 3; their pipelines bind
// empty groups 1 and 2); the plain entry points do not touch group 3.

#include "lib/gbuffer.wgsl"
#include "lib/lights.wgsl"
#include "lib/fullscreen.wgsl"
#include "passes/shadow_lookup.wgsl"

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var<storage, read> lights: array<Light>;
@group(0) @binding(2) var t_depth: texture_depth_2d;
@group(0) @binding(3) var t_normals: texture_2d<u32>;

fn load_surface(frag: vec4f) -> Surface {
    let px = vec2i(frag.xy);
    return gbuffer_surface(frag.xy * u_view.viewport.zw, textureLoad(t_depth, px, 0), textureLoad(t_normals, px, 0),
                           u_view.inv_proj);
}

// Pixel px's neighbour for facet_from_neighbours (lib/gbuffer.wgsl), from the depth buffer.
fn depth_neighbour(px: vec2i, z: f32) -> vec4f {
    let q = clamp(px, vec2i(0), vec2i(textureDimensions(t_depth)) - 1);
    return facet_neighbour(q, vec2f(0.5), textureLoad(t_depth, q, 0), all(q == px), z, u_view.viewport, u_view.inv_proj);
}

// The geometric normal of the facet under pixel `frag` (facet_from_neighbours).
fn facet_normal(frag: vec4f, s: Surface) -> vec3f {
    let px = vec2i(frag.xy);
    let z = s.position.z;
    return facet_from_neighbours(s.position, depth_neighbour(px - vec2i(1, 0), z), depth_neighbour(px + vec2i(1, 0), z),
                                 depth_neighbour(px - vec2i(0, 1), z), depth_neighbour(px + vec2i(0, 1), z),
                                 s.view_dir, s.normal);
}

struct LightVsOut {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) light: u32,
};

@vertex
fn vs_fullscreen(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> LightVsOut {
    return LightVsOut(fullscreen_position(vi, 0.0), ii);
}

@vertex
fn vs_point(@location(0) p: vec3f, @builtin(instance_index) ii: u32) -> LightVsOut {
    let light = lights[ii];
    let view_pos = light.position_range.xyz + p * light.position_range.w;
    return LightVsOut(u_view.proj * vec4f(view_pos, 1.0), ii);
}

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
fn vs_spot(@location(0) p: vec3f, @builtin(instance_index) ii: u32) -> LightVsOut {
    let light = lights[ii];
    let range = light.position_range.w;
    let cos_outer = light.direction_cos_outer.w;
    let tan_outer = sqrt(max(1.0 - cos_outer * cos_outer, 0.0)) / cos_outer;
    let local = vec3f(p.xy * range * tan_outer, p.z * range);
    let view_pos = light.position_range.xyz + basis_from(light.direction_cos_outer.xyz) * local;
    return LightVsOut(u_view.proj * vec4f(view_pos, 1.0), ii);
}

// The incident light of each type with its shadow applied (E × lit fraction). The lookup is
// skipped where the light adds nothing anyway (E = 0 beyond its range or cone, or N·L ≤ 0).
fn shadow_needed(inc: Incident, s: Surface) -> bool {
    return max(inc.e.r, max(inc.e.g, inc.e.b)) > 0.0 && dot(s.normal, inc.l) > 0.0;
}

fn incident_directional_shadowed(i: u32, s: Surface, frag: vec4f) -> Incident {
    var inc = incident_directional(lights[i]);
    if (shadow_needed(inc, s)) {
        inc.e *= shadow_directional(i, s.position, s.normal, facet_normal(frag, s), inc.l);
    }
    return inc;
}

fn incident_point_shadowed(i: u32, s: Surface, frag: vec4f) -> Incident {
    var inc = incident_point(lights[i], s.position);
    if (shadow_needed(inc, s)) {
        inc.e *= shadow_point(i, s.position, s.normal, facet_normal(frag, s), inc.l);
    }
    return inc;
}

fn incident_spot_shadowed(i: u32, s: Surface, frag: vec4f) -> Incident {
    var inc = incident_spot(lights[i], s.position);
    if (shadow_needed(inc, s)) {
        inc.e *= shadow_spot(i, s.position, s.normal, facet_normal(frag, s), inc.l);
    }
    return inc;
}
