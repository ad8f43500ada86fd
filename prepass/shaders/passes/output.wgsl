// passes/output.wgsl — the end of the PostFX chain (frame pass "tonemap"): exposed HDR → colour →
// tone curve → sRGB (rgba8unorm). All stages before the tone curve are linear HDR; each is compiled in
// only when its bit is set in the TONE_FLAGS define (and TONE_OPERATOR picks the curve), so the
// defaults are exactly linear_to_srgb(tonemap_aces_fitted(hdr)).

#include "lib/fullscreen.wgsl"
#include "lib/color.wgsl"
#include "lib/postfx.wgsl"

struct Tone {
    p0: vec4f,     // 2^exposure_compensation, Reinhard white, saturation, contrast
    lift: vec4f,   // rgb
    gamma: vec4f,  // rgb
    gain: vec4f,   // rgb
    wb: vec4f,     // rgb: Bradford LMS gains of the white balance
    vig: vec4f,    // tan(hfov/2), tan(vfov/2), vignette amount, grain amount
    flags: vec4u,  // operator (0 aces, 1 reinhard, 2 hable, 3 linear), stage bits, grain seed, 0
};

const F_EXPOSURE: u32 = 1u;
const F_WHITE_BALANCE: u32 = 2u;
const F_VIGNETTE: u32 = 4u;
const F_GRAIN: u32 = 8u;
const F_SATURATION: u32 = 16u;
const F_CONTRAST: u32 = 32u;
const F_LGG: u32 = 64u;

@group(0) @binding(0) var t_hdr: texture_2d<f32>;
@group(0) @binding(1) var<uniform> u_tone: Tone;

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

fn tone_curve(c: vec3f, op: u32, white: f32) -> vec3f {
    switch op {
        case 1u: { return tonemap_reinhard_extended(c, white); }
        case 2u: { return tonemap_hable(c); }
        case 3u: { return clamp(c, vec3f(0.0), vec3f(1.0)); }
        default: { return tonemap_aces_fitted(c); }
    }
}

@fragment
fn fs_main(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let pixel = vec2i(frag.xy);
    var c = hdr_sanitize(textureLoad(t_hdr, pixel, 0).rgb);
    let flags = u32(TONE_FLAGS);  // a define: disabled stages compile away
    if ((flags & F_EXPOSURE) != 0u) {
        c *= u_tone.p0.x;
    }
    if ((flags & F_VIGNETTE) != 0u) {
        let size = vec2f(textureDimensions(t_hdr));
        let ndc = vec2f(frag.x / size.x * 2.0 - 1.0, 1.0 - frag.y / size.y * 2.0);
        c *= mix(1.0, vignette_cos4(ndc, u_tone.vig.xy), u_tone.vig.z);
    }
    if ((flags & F_GRAIN) != 0u) {
        c = film_grain(c, vec2u(pixel), u_tone.flags.z, u_tone.vig.w);
    }
    if ((flags & F_WHITE_BALANCE) != 0u) {
        c = max(white_balance(c, u_tone.wb.xyz), vec3f(0.0));
    }
    if ((flags & F_SATURATION) != 0u) {
        c = max(adjust_saturation(c, u_tone.p0.z), vec3f(0.0));
    }
    if ((flags & F_CONTRAST) != 0u) {
        c = adjust_contrast(c, u_tone.p0.w);
    }
    if ((flags & F_LGG) != 0u) {
        c = lift_gamma_gain(c, u_tone.lift.xyz, u_tone.gamma.xyz, u_tone.gain.xyz);
    }
    if ((flags & (F_CONTRAST | F_LGG)) != 0u) {
        // a steep contrast or gamma can overflow float32: inf is HDR_MAX (white), not the NaN that
        // ACES's and Hable's inf/inf would make (black)
        c = hdr_sanitize(c);
    }
    return vec4f(linear_to_srgb(tone_curve(c, u32(TONE_OPERATOR), u_tone.p0.y)), 1.0);
}
