// passes/skinning.wgsl — the frame's skinned and morphed meshes, posed into the mesh vertex buffer.
//
// cs_skin: one invocation per deformed vertex (every skinned or morphed mesh of the scene in one
// dispatch): its morph targets first — p + Σ wₜ·Δpₜ, normalize(n + Σ wₜ·Δnₜ), normalize(t + Σ wₜ·Δtₜ)
// (numpy: scene/morph.py morph_vertices_np) — then its skin (lib/skinning.wgsl; a mesh without a
// skin has one identity matrix). The deformed meshes come first in the interleaved mesh vertex
// buffer (renderers/scene_data.py), so base record i poses vertex i (prepass/scene/mesh.py VERTEX_FLOATS = 18: position 0–2,
// normal 3–5, uv 6–7, tangent 8–11, uv1 12–13, colour 14–17 — the last copied from the record); each record says where
// its mesh's palette starts. Before the position is overwritten it is kept in `previous[i]`, the
// velocity pass's previous-frame position of the vertex (with keep_previous = 0 the new one
// instead: no motion on the first frame after an upload).

#include "lib/skinning.wgsl"

struct SkinVertex {
    position: vec4f,  // xyz bind pose | 1
    normal: vec4f,    // xyz | bitcast<f32>(first palette matrix of the mesh)
    tangent: vec4f,   // xyz handedness
    weights: vec4f,
    joints: vec4u,    // palette indices within the mesh's palette
    morph: vec4u,     // first offset of the vertex (v·T + t: its target t), targets T, first weight, 0
    uvs: vec4f,       // uv, uv1 (copied: the pass writes the whole vertex, so a new base shape's
    color: vec4f,     // uvs and colours arrive with it)
};

struct SkinParams {
    count: u32,         // skinned vertices
    keep_previous: u32, // 1: `previous` gets the position being overwritten; 0: the new one
    row: u32,           // invocations per row of the dispatch grid (rows of the device's workgroup limit)
    pad: u32,
};

@group(0) @binding(0) var<uniform> params: SkinParams;
@group(0) @binding(1) var<storage, read> rest: array<SkinVertex>;
@group(0) @binding(2) var<storage, read> palette: array<mat4x4f>;
@group(0) @binding(3) var<storage, read_write> vertices: array<f32>;
@group(0) @binding(4) var<storage, read_write> previous: array<vec4f>;
@group(0) @binding(5) var<storage, read> offsets: array<vec4f>;  // per (vertex, target): Δp, Δn, Δt (xyz)
@group(0) @binding(6) var<storage, read> morph_weights: array<f32>;

const STRIDE: u32 = 18u;

@compute @workgroup_size(64)
fn cs_skin(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x + gid.y * params.row;
    if (i >= params.count) {
        return;
    }
    let r = rest[i];
    var mp = r.position.xyz;
    var mn = r.normal.xyz;
    var mt = r.tangent.xyz;
    for (var k = 0u; k < r.morph.y; k++) {
        let w = morph_weights[r.morph.z + k];
        if (w != 0.0) {  // the same for every vertex of a mesh: idle targets cost no loads
            let o = (r.morph.x + k) * 3u;
            mp += w * offsets[o].xyz;
            mn += w * offsets[o + 1u].xyz;
            mt += w * offsets[o + 2u].xyz;
        }
    }
    if (r.morph.y > 0u) {
        mn = skin_unit(mn);
        mt = skin_unit(mt);
    }
    let base = bitcast<u32>(r.normal.w);
    let b = skin_blend(palette[base + r.joints.x], palette[base + r.joints.y], palette[base + r.joints.z],
                       palette[base + r.joints.w], r.weights);
    let p = skin_position(b, mp);
    let n = skin_normal(b, mn);
    let t = skin_tangent(b, vec4f(mt, r.tangent.w));
    let o = i * STRIDE;
    let old = vec3f(vertices[o], vertices[o + 1u], vertices[o + 2u]);
    previous[i] = vec4f(select(p, old, params.keep_previous == 1u), 1.0);
    vertices[o] = p.x;
    vertices[o + 1u] = p.y;
    vertices[o + 2u] = p.z;
    vertices[o + 3u] = n.x;
    vertices[o + 4u] = n.y;
    vertices[o + 5u] = n.z;
    vertices[o + 6u] = r.uvs.x;
    vertices[o + 7u] = r.uvs.y;
    vertices[o + 12u] = r.uvs.z;
    vertices[o + 13u] = r.uvs.w;
    vertices[o + 14u] = r.color.x;
    vertices[o + 15u] = r.color.y;
    vertices[o + 16u] = r.color.z;
    vertices[o + 17u] = r.color.w;
    vertices[o + 8u] = t.x;
    vertices[o + 9u] = t.y;
    vertices[o + 10u] = t.z;
    vertices[o + 11u] = t.w;
}
