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
