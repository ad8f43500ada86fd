// passes/ssao_half.wgsl — ambient occlusion (passes/ssao_common.wgsl) over the half-resolution grid:
// its depths are fs_half_depth's (r32float; texel (x, y) = pixel (2x, 2y)). fs_normals, fs_gtao and
// fs_blur run here; fs_half_depth and fs_upsample in the full-resolution wrappers. Defines: AXIS.

#include "passes/ssao_common.wgsl"

@group(0) @binding(1) var t_depth: texture_2d<f32>;

const GATHER: bool = false;

fn radiance_at(px: vec2i) -> vec3f {
    return vec3f(0.0);
}

fn depth_at(px: vec2i) -> f32 {
    return textureLoad(t_depth, px, 0).r;
}
