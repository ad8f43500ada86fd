// passes/output.wgsl — the simple output pass: pre-exposed HDR → tone curve → sRGB (rgba8unorm).
// HDR values are already multiplied by the exposure 1/(1.2·2^EV100); the curve is
// ACES fitted (lib/color.wgsl), then the sRGB transfer function. The camera-driven
// PostFX chain replaces this pass in a later issue.

#include "lib/fullscreen.wgsl"
#include "lib/color.wgsl"

@group(0) @binding(0) var t_hdr: texture_2d<f32>;

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

@fragment
fn fs_main(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let hdr = textureLoad(t_hdr, vec2i(frag.xy), 0).rgb;
    return vec4f(linear_to_srgb(tonemap_aces_fitted(hdr)), 1.0);
}
