// lib/color.wgsl — colour spaces, luminance and tone curves. All inputs linear unless named srgb.
//
// WGSL matrix constructors take COLUMNS; the matrices below are written as
// their columns, i.e. the transpose of the row-major tables in the docs.

fn srgb_to_linear(c: vec3f) -> vec3f {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3f(2.4));
    return select(hi, lo, c <= vec3f(0.04045));
}

fn linear_to_srgb(c: vec3f) -> vec3f {
    let x = max(c, vec3f(0.0));
    let lo = x * 12.92;
    let hi = 1.055 * pow(x, vec3f(1.0 / 2.4)) - 0.055;
    return select(hi, lo, x <= vec3f(0.0031308));
}

// Rec. 709 / sRGB relative luminance.
fn luminance(c: vec3f) -> f32 {
    return dot(c, vec3f(0.2126, 0.7152, 0.0722));
}

// Colour divided by its luminance (the Light Pre-Pass specular colour); white where lum is 0.
fn chroma(c: vec3f) -> vec3f {
    let l = luminance(c);
    return select(vec3f(1.0), c / l, l > 1e-20);
}

// W3C sRGB (D65) matrices.
// RGB→XYZ rows: [0.4125 0.3576 0.1805; 0.2126 0.7152 0.0722; 0.0193 0.1192 0.9505]
fn rgb_to_xyz(c: vec3f) -> vec3f {
    let m = mat3x3f(
        vec3f(0.4125, 0.2126, 0.0193),
        vec3f(0.3576, 0.7152, 0.1192),
        vec3f(0.1805, 0.0722, 0.9505));
    return m * c;
}

// XYZ→RGB rows: [3.2410 −1.5374 −0.4986; −0.9692 1.8760 0.0416; 0.0556 −0.2040 1.0570]
fn xyz_to_rgb(c: vec3f) -> vec3f {
    let m = mat3x3f(
        vec3f(3.2410, -0.9692, 0.0556),
        vec3f(-1.5374, 1.8760, -0.2040),
        vec3f(-0.4986, 0.0416, 1.0570));
    return m * c;
}

// The alternative pair from the diary.
// RGB→XYZ rows: [0.5141364 0.3238786 0.16036376; 0.265068 0.67023428 0.06409157; 0.0241188 0.1228178 0.84442666]
fn rgb_to_xyz_alt(c: vec3f) -> vec3f {
    let m = mat3x3f(
        vec3f(0.5141364, 0.265068, 0.0241188),
        vec3f(0.3238786, 0.67023428, 0.1228178),
        vec3f(0.16036376, 0.06409157, 0.84442666));
    return m * c;
}

// XYZ→RGB rows: [2.5651 −1.1665 −0.3986; −1.0217 1.9777 0.0439; 0.0753 −0.2543 1.1892]
fn xyz_to_rgb_alt(c: vec3f) -> vec3f {
    let m = mat3x3f(
        vec3f(2.5651, -1.0217, 0.0753),
        vec3f(-1.1665, 1.9777, -0.2543),
        vec3f(-0.3986, 0.0439, 1.1892));
    return m * c;
}

// ACES filmic curve, Narkowicz's fit: f(x) = x(2.51x + 0.03) / (x(2.43x + 0.59) + 0.14), clamped to [0, 1].
fn tonemap_aces_fitted(x: vec3f) -> vec3f {
    let c = max(x, vec3f(0.0));
    return clamp(c * (2.51 * c + 0.03) / (c * (2.43 * c + 0.59) + 0.14), vec3f(0.0), vec3f(1.0));
}

// Reinhard et al. 2002, "Photographic Tone Reproduction", eq. 4 on luminance L = lum(c):
// L_d = L·(1 + L/L_white²)/(1 + L); the colour is scaled by L_d/L = (1 + L/L_white²)/(1 + L)
// (no division by L), then clamped to [0, 1]. L = L_white maps to 1.
fn tonemap_reinhard_extended(c: vec3f, white: f32) -> vec3f {
    let x = max(c, vec3f(0.0));
    let l = luminance(x);
    return clamp(x * ((1.0 + l / (white * white)) / (1.0 + l)), vec3f(0.0), vec3f(1.0));
}

// Hable's filmic curve (Uncharted 2): f(x) = (x(Ax+CB)+DE)/(x(Ax+B)+DF) − E/F with
// A=0.15 B=0.50 C=0.10 D=0.20 E=0.02 F=0.30; out = f(2x)/f(W), W = 11.2 (exposure bias 2), clamped.
fn hable_partial(x: vec3f) -> vec3f {
    let a = 0.15; let b = 0.50; let c = 0.10; let d = 0.20; let e = 0.02; let f = 0.30;
    return (x * (a * x + c * b) + d * e) / (x * (a * x + b) + d * f) - e / f;
}

fn tonemap_hable(c: vec3f) -> vec3f {
    let x = max(c, vec3f(0.0));
    return clamp(hable_partial(2.0 * x) / hable_partial(vec3f(11.2)), vec3f(0.0), vec3f(1.0));
}

// Bradford cone response (Lam 1985): XYZ → LMS rows [0.8951 0.2664 −0.1614; −0.7502 1.7135 0.0367;
// 0.0389 −0.0685 1.0296]; the inverse rows [0.9869929 −0.1470543 0.1599627; 0.4323053 0.5183603 0.0492912;
// −0.0085287 0.0400428 0.9684867].
fn xyz_to_lms_bradford(c: vec3f) -> vec3f {
    let m = mat3x3f(
        vec3f(0.8951, -0.7502, 0.0389),
        vec3f(0.2664, 1.7135, -0.0685),
        vec3f(-0.1614, 0.0367, 1.0296));
    return m * c;
}

fn lms_bradford_to_xyz(c: vec3f) -> vec3f {
    let m = mat3x3f(
        vec3f(0.9869929, 0.4323053, -0.0085287),
        vec3f(-0.1470543, 0.5183603, 0.0400428),
        vec3f(0.1599627, 0.0492912, 0.9684867));
    return m * c;
}

// White balance: von Kries scaling in Bradford LMS of the linear sRGB colour c (through XYZ):
// rgb ← XYZ→RGB · Bradford⁻¹ · diag(gain) · Bradford · RGB→XYZ. gain = LMS(destination white) /
// LMS(source white), computed once per frame (prepass.passes.postfx.color.white_balance_gain).
fn white_balance(c: vec3f, lms_gain: vec3f) -> vec3f {
    return xyz_to_rgb(lms_bradford_to_xyz(lms_gain * xyz_to_lms_bradford(rgb_to_xyz(c))));
}

// Saturation: mix between the Rec. 709 luminance and the colour; 0 = grey, 1 = unchanged.
fn adjust_saturation(c: vec3f, s: f32) -> vec3f {
    let l = luminance(c);
    return vec3f(l) + (c - vec3f(l)) * s;
}

// Contrast around mid grey 0.18 in log space: 0.18·(c/0.18)^k (0 stays 0; negative input → 0).
fn adjust_contrast(c: vec3f, k: f32) -> vec3f {
    let x = max(c, vec3f(0.0));
    return select(vec3f(0.0), 0.18 * pow(x / 0.18, vec3f(k)), x > vec3f(0.0));
}

// Lift/gamma/gain as the ASC CDL: out = max(c·gain + lift, 0)^(1/gamma) per channel.
fn lift_gamma_gain(c: vec3f, lift: vec3f, gamma: vec3f, gain: vec3f) -> vec3f {
    let x = max(c * gain + lift, vec3f(0.0));
    return select(vec3f(0.0), pow(x, 1.0 / gamma), x > vec3f(0.0));
}
