// postfx/bloom.wgsl — bloom: HDR threshold with a soft knee, a chain of half-resolution levels,
// each blurred by a separable 9-tap Gaussian in 5 bilinear fetches per direction, summed back up
// and added to the image.
//
// Merged taps: a bilinear fetch at offset o between texels i and i+1 returns
// (1−(o−i))·x_i + (o−i)·x_{i+1}; taps i and i+1 with weights w_i, w_{i+1} are therefore one fetch
// at o = (i·w_i + (i+1)·w_{i+1})/(w_i + w_{i+1}) with weight w_i + w_{i+1}. The 9 taps −4..4 become
// the centre plus the pairs (1, 2) and (3, 4) on each side: 5 fetches (prepass/passes/postfx/bloom.py
// computes them; the tests hold the result to the discrete kernel).

#include "lib/fullscreen.wgsl"
#include "lib/postfx.wgsl"

struct Bloom {
    weights: vec4f,  // centre, pair (1,2), pair (3,4), strength / levels
    offsets: vec4f,  // 0, pair (1,2), pair (3,4) in texels, 0
    thresh: vec4f,   // threshold (exposed units), knee, 0, 0
};

@group(0) @binding(0) var t_src: texture_2d<f32>;
@group(0) @binding(1) var s_linear: sampler;
@group(0) @binding(2) var<uniform> u_bloom: Bloom;
@group(0) @binding(3) var t_add: texture_2d<f32>;

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

// full → half resolution: the 2×2 average of the sanitised HDR, thresholded
@fragment
fn fs_prefilter(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let last = vec2i(textureDimensions(t_src)) - 1;
    let base = vec2i(frag.xy) * 2;
    var sum = vec3f(0.0);
    for (var i = 0; i < 4; i++) {
        sum += hdr_sanitize(textureLoad(t_src, min(base + vec2i(i & 1, i >> 1u), last), 0).rgb);
    }
    return vec4f(bloom_threshold(sum * 0.25, u_bloom.thresh.x, u_bloom.thresh.y), 1.0);
}

// level k → k+1: one bilinear fetch at the corner the 2×2 block shares (at an odd size the last
// block's corner is the level's edge: the clamped fetch returns its last texel)
@fragment
fn fs_downsample(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let uv = frag.xy / (vec2f(textureDimensions(t_src)) * 0.5);
    return vec4f(textureSampleLevel(t_src, s_linear, uv, 0.0).rgb, 1.0);
}

fn blur(frag: vec2f, dir: vec2f) -> vec4f {
    let texel = 1.0 / vec2f(textureDimensions(t_src));
    let uv = frag * texel;
    let d1 = dir * texel * u_bloom.offsets.y;
    let d2 = dir * texel * u_bloom.offsets.z;
    var c = u_bloom.weights.x * textureSampleLevel(t_src, s_linear, uv, 0.0).rgb;
    c += u_bloom.weights.y * (textureSampleLevel(t_src, s_linear, uv + d1, 0.0).rgb
                              + textureSampleLevel(t_src, s_linear, uv - d1, 0.0).rgb);
    c += u_bloom.weights.z * (textureSampleLevel(t_src, s_linear, uv + d2, 0.0).rgb
                              + textureSampleLevel(t_src, s_linear, uv - d2, 0.0).rgb);
    return vec4f(c, 1.0);
}

@fragment
fn fs_blur_h(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    return blur(frag.xy, vec2f(1.0, 0.0));
}

@fragment
fn fs_blur_v(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    return blur(frag.xy, vec2f(0.0, 1.0));
}

// Where a level's pixel lies in the next coarser level: every level is ⌈half⌉ the size of the one
// before (odd sizes round up, the last texel then covering one pixel, repeated by the clamped fetch
// or load), so coarse texel j covers fine pixels 2j and 2j + 1 and a fine pixel centre x + ½ is at
// (x + ½)/2 in the coarse texels — not x/fine size, which would stretch the coarse level over the
// fine one and move the bloom up to a coarse texel at the far edges of odd sizes.
fn coarse_uv(frag: vec2f, coarse: vec2u) -> vec2f {
    return frag / (2.0 * vec2f(coarse));
}

// level k's blur + the (upsampled, bilinear) sum of the coarser levels
@fragment
fn fs_upsample(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let uv = coarse_uv(frag.xy, textureDimensions(t_add));
    return vec4f(textureLoad(t_src, vec2i(frag.xy), 0).rgb + textureSampleLevel(t_add, s_linear, uv, 0.0).rgb, 1.0);
}

// the image + strength × the mean of the levels
@fragment
fn fs_composite(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let uv = coarse_uv(frag.xy, textureDimensions(t_add));
    let c = hdr_sanitize(textureLoad(t_src, vec2i(frag.xy), 0).rgb);
    return vec4f(hdr_sanitize(c + u_bloom.weights.w * textureSampleLevel(t_add, s_linear, uv, 0.0).rgb), 1.0);
}
