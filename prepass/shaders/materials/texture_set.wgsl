// materials/texture_set.wgsl — group 1 of every pass that draws meshes with their materials: the
// material's texture set (white 1×1 textures where the material has none; SceneData
// texture_set_bind_group writes it), and the alpha test of masked materials (Material
// alpha_mode "mask": a fragment whose opacity × base colour alpha is below the cutoff is
// discarded — in the depth, G-buffer, material, forward, deferred, shadow and motion passes alike,
// so every pass sees the same holes; the test itself is lib/material.wgsl alpha_cut).

#include "lib/material.wgsl"

struct TextureSet {
    uv_sets: vec4u,  // texcoord set of base colour, metallic-roughness, normal, occlusion
    extra: vec4u,    // emissive texcoord set, normal map kind (0 none, 1 tangent, 2 derivative),
                     // opacity and alpha cutoff (f32 bits; an opaque set has 1 and 0)
};
@group(1) @binding(0) var t_base: texture_2d<f32>;
@group(1) @binding(1) var t_mr: texture_2d<f32>;
@group(1) @binding(2) var t_normal: texture_2d<f32>;
@group(1) @binding(3) var t_occlusion: texture_2d<f32>;
@group(1) @binding(4) var t_emissive: texture_2d<f32>;
@group(1) @binding(5) var s_base: sampler;
@group(1) @binding(6) var s_mr: sampler;
@group(1) @binding(7) var s_normal: sampler;
@group(1) @binding(8) var s_occlusion: sampler;
@group(1) @binding(9) var s_emissive: sampler;
@group(1) @binding(10) var<uniform> u_texset: TextureSet;

// Whether this texture set's alpha test cuts a fragment whose base colour texel has alpha
// `base_alpha` (an opaque set cuts nothing: opacity 1, cutoff 0).
fn texset_alpha_cut(base_alpha: f32) -> bool {
    return alpha_cut(bitcast<f32>(u_texset.extra.z), base_alpha, bitcast<f32>(u_texset.extra.w));
}

// The base colour texcoord of a vertex with texcoord sets uv0 and uv1.
fn texset_base_uv(uv0: vec2f, uv1: vec2f) -> vec2f {
    return select(uv0, uv1, u_texset.uv_sets.x == 1u);
}
