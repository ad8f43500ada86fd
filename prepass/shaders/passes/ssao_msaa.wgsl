// passes/ssao_msaa.wgsl — ambient occlusion (passes/ssao_common.wgsl) from a multisampled depth target
// (forward with MSAA): every texel's sample 0. Defines: AXIS, as passes/ssao.wgsl.

#include "passes/ssao_common.wgsl"

@group(0) @binding(1) var t_depth: texture_depth_multisampled_2d;

const GATHER: bool = false;

fn radiance_at(px: vec2i) -> vec3f {
    return vec3f(0.0);
}

fn depth_at(px: vec2i) -> f32 {
    return textureLoad(t_depth, px, 0);
}
