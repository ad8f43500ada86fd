// passes/ssgi_half.wgsl — passes/ssgi.wgsl's gather and blur over the half-resolution grid: its depths
// are fs_half_depth's (r32float; texel (x, y) = pixel (2x, 2y)), its radiance the renderer's at pixel
// (2x, 2y). Defines: AXIS (fs_blur).

#include "passes/ssgi_common.wgsl"

@group(0) @binding(1) var t_depth: texture_2d<f32>;

const RADIANCE_STEP: i32 = 2;  // grid texel → pixel of the renderer's HDR image

fn depth_at(px: vec2i) -> f32 {
    return textureLoad(t_depth, px, 0).r;
}
