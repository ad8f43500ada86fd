// passes/ssgi_msaa.wgsl — passes/ssgi.wgsl over a multisampled depth target (forward with MSAA): every
// texel's sample 0. Defines: AXIS (fs_blur).

#include "passes/ssgi_common.wgsl"

@group(0) @binding(1) var t_depth: texture_depth_multisampled_2d;

const RADIANCE_STEP: i32 = 1;  // grid texel → pixel of the renderer's HDR image

fn depth_at(px: vec2i) -> f32 {
    return textureLoad(t_depth, px, 0);
}
