// passes/ssao.wgsl — ambient occlusion (passes/ssao_common.wgsl) from a single-sampled depth target.
// Defines: AXIS (fs_blur: 0 the x pass, 1 the y pass, 2 no blur).

#include "passes/ssao_common.wgsl"

@group(0) @binding(1) var t_depth: texture_depth_2d;

const GATHER: bool = false;

fn radiance_at(px: vec2i) -> vec3f {
    return vec3f(0.0);
}

fn depth_at(px: vec2i) -> f32 {
    return textureLoad(t_depth, px, 0);
}
