// passes/ssgi.wgsl — one bounce of screen-space indirect light (passes/ssgi.py) over a single-sampled
// depth target; passes/ssgi_common.wgsl holds the draws. Defines: AXIS (fs_blur).

#include "passes/ssgi_common.wgsl"

@group(0) @binding(1) var t_depth: texture_depth_2d;

const RADIANCE_STEP: i32 = 1;  // grid texel → pixel of the renderer's HDR image

fn depth_at(px: vec2i) -> f32 {
    return textureLoad(t_depth, px, 0);
}
