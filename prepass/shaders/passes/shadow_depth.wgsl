// passes/shadow_depth.wgsl — rendering shadow maps: cascades, atlas tiles (spot, cube faces,
// dual-paraboloid hemispheres). Depth only, depth32float, "larger = nearer" (test `greater`,
// cleared to 0); see lib/shadows.wgsl for what each map stores.
//   vs_clear       one triangle at depth 0 over the viewport (clears a tile; test `always`)
//   vs_depth       casters through a world → clip matrix (cascades: orthographic; spot and cube
//                  faces: reverse-Z perspective, depth = near/z)
//   vs_paraboloid  casters through the paraboloid projection of their vertices, with
//   fs_paraboloid  the depth near/t evaluated per pixel: t is where the ray of this pixel's
//                  paraboloid direction meets the triangle's plane (from the derivatives of the
//                  interpolated light-frame position), exact for planar triangles however large —
//                  only their edges are approximated by straight lines in paraboloid space.
//   *_masked       the same for casters with a masked material (materials/texture_set.wgsl, group 1):
//                  the alpha test discards the fragments of cut-out texels, so holes cast no shadow.

#include "lib/shadows.wgsl"
#include "lib/fullscreen.wgsl"
#include "lib/instance.wgsl"
#include "materials/texture_set.wgsl"

struct ShadowTileView {
    matrix: mat4x4f,  // world → clip (cascade, spot, cube face); world → light frame (paraboloid)
    params: vec4f,    // paraboloid: x hemisphere (±1), y scale s, z near (m), w lowest cosine drawn
    viewport: vec4f,  // the tile in framebuffer pixels: x, y, width, height
};

@group(0) @binding(0) var<uniform> u_tile: ShadowTileView;  // one 256-byte slot per tile (dynamic offset)
@group(0) @binding(1) var<storage, read> caster_world: array<mat4x4f>;  // every object's world matrix
@group(0) @binding(2) var<storage, read> casters: array<u32>;  // object index per instance

@vertex
fn vs_clear(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

fn caster_clip(p: vec3f, ii: u32) -> vec4f {
    return u_tile.matrix * (caster_world[casters[ii]] * vec4f(p, 1.0));
}

@vertex
fn vs_depth(@location(0) p: vec3f, @builtin(instance_index) ii: u32) -> @builtin(position) vec4f {
    return caster_clip(p, ii);
}

struct ParaboloidOut {
    @builtin(position) clip: vec4f,
    @location(0) v: vec3f,  // light-frame position (metres)
};

@vertex
fn vs_paraboloid(@location(0) p: vec3f, @builtin(instance_index) ii: u32) -> ParaboloidOut {
    return paraboloid_vertex(p, ii);
}

fn paraboloid_vertex(p: vec3f, ii: u32) -> ParaboloidOut {
    let v = (u_tile.matrix * (caster_world[casters[ii]] * vec4f(p, 1.0))).xyz;
    let d = v / max(length(v), 1e-6);
    let q = paraboloid_project(d, u_tile.params.x);
    let lo = u_tile.params.w;
    // clip z ∈ [0, 1] exactly for directions whose cosine to the axis is ≥ lo (w = 1: affine)
    return ParaboloidOut(vec4f(q.xy / u_tile.params.y, (q.z - lo) / (1.0 - lo), 1.0), v);
}

@fragment
fn fs_paraboloid(in: ParaboloidOut) -> @builtin(frag_depth) f32 {
    return paraboloid_depth(in);
}

fn paraboloid_depth(in: ParaboloidOut) -> f32 {
    let plane = cross(dpdx(in.v), dpdy(in.v));
    let vp = u_tile.viewport;
    let ndc = vec2f((in.clip.x - vp.x) / vp.z * 2.0 - 1.0, 1.0 - (in.clip.y - vp.y) / vp.w * 2.0);
    let dir = paraboloid_direction(ndc * u_tile.params.y, u_tile.params.x);
    let denom = dot(dir, plane);
    var t = length(in.v);
    if (abs(denom) > 0.05 * length(plane)) {  // not edge-on: intersect the ray with the plane
        let t_plane = dot(in.v, plane) / denom;
        // the plane behind the light along this texel's ray: the triangle (a chord between rim
        // vertices of this hemisphere, whose straight edges pass inside the disc) covers the
        // texel without being in its direction — nothing casts here (found in review: a floor
        // just under the light shadowed the whole ceiling)
        t = select(1e30, t_plane, t_plane > 0.0);
    }
    return clamp(u_tile.params.z / max(t, 1e-6), 0.0, 1.0);
}

// -- masked casters: the vertex's texcoords go along for the alpha test ---------------------------

struct MaskedOut {
    @builtin(position) clip: vec4f,
    @location(1) uv0: vec2f,
    @location(2) uv1: vec2f,
    @location(3) alpha: f32,  // the vertex colour's alpha − 1 (exactly 0 interpolated without one)
};

// the base texel's alpha × the vertex colour's (materials/standard.wgsl fs_mask; ``alpha``: its
// alpha − 1, as the vertex stages pass it)
fn alpha_cut_at(uv0: vec2f, uv1: vec2f, alpha: f32) -> bool {
    return texset_alpha_cut(textureSample(t_base, s_base, texset_base_uv(uv0, uv1)).a * (1.0 + alpha)
                            + vertex_alpha_slack(alpha));
}

@vertex
fn vs_depth_masked(v: VertexIn, @builtin(instance_index) ii: u32) -> MaskedOut {
    return MaskedOut(caster_clip(v.position, ii), v.uv, v.uv1, v.color.a - 1.0);
}

@fragment
fn fs_depth_masked(in: MaskedOut) {
    if (alpha_cut_at(in.uv0, in.uv1, in.alpha)) {
        discard;
    }
}

struct ParaboloidMaskedOut {
    @builtin(position) clip: vec4f,
    @location(0) v: vec3f,
    @location(1) uv0: vec2f,
    @location(2) uv1: vec2f,
    @location(3) alpha: f32,
};

@vertex
fn vs_paraboloid_masked(v: VertexIn, @builtin(instance_index) ii: u32) -> ParaboloidMaskedOut {
    let o = paraboloid_vertex(v.position, ii);
    return ParaboloidMaskedOut(o.clip, o.v, v.uv, v.uv1, v.color.a - 1.0);
}

@fragment
fn fs_paraboloid_masked(in: ParaboloidMaskedOut) -> @builtin(frag_depth) f32 {
    let cut = alpha_cut_at(in.uv0, in.uv1, in.alpha);  // sampled before the depth's derivatives and the discard
    let depth = paraboloid_depth(ParaboloidOut(in.clip, in.v));
    if (cut) {
        discard;
    }
    return depth;
}
