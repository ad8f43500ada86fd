// lib/postfx.wgsl — the camera effects' per-pixel functions (DESIGN §4). Lengths: depth is
// reverse-Z (near / distance), the lens in mm, distances in metres, blur in pixels.

// The largest finite half float: every fp16 HDR target of the chain stays at or below it.
const HDR_MAX: f32 = 65504.0;

// HDR radiance made safe for the chain: NaN → 0, +inf → HDR_MAX, −inf → 0, then clamped to
// [0, HDR_MAX]. The tests are on the bits (a compiler may assume floats are never NaN).
fn hdr_sanitize(c: vec3f) -> vec3f {
    let bits = bitcast<vec3u>(c);
    let non_finite = (bits & vec3u(0x7f800000u)) == vec3u(0x7f800000u);
    let nan = (bits & vec3u(0x007fffffu)) != vec3u(0u);
    let negative = (bits >> vec3u(31u)) == vec3u(1u);
    let replaced = select(vec3f(HDR_MAX), vec3f(0.0), nan | negative);
    return clamp(select(c, replaced, non_finite), vec3f(0.0), vec3f(HDR_MAX));
}

// Bloom's HDR threshold with a soft knee (quadratic ramp of width 2·k around the threshold,
// on the brightest channel br): w = max(clamp(br − t + k, 0, 2k)²/(4k), br − t) / br; c·w, with
// k = min(knee, t) — a knee wider than the threshold would start the ramp above 0 at br = 0 and
// bloom a near-black pixel with more light than it has.
fn bloom_threshold(c: vec3f, threshold: f32, knee_in: f32) -> vec3f {
    let knee = min(knee_in, threshold);
    let br = max(c.r, max(c.g, c.b));
    let soft = clamp(br - threshold + knee, 0.0, 2.0 * knee);
    let rq = soft * soft / (4.0 * knee + 1e-5);
    return c * (max(rq, br - threshold) / max(br, 1e-5));
}

// Physical circle of confusion in pixels, signed (negative in front of the focus plane), clamped
// to ±max_px: coc = (f/N)·f/(S − f)·(1 − S/d) mm on the sensor, × px_per_mm (image height /
// sensor height). d = near/depth, so S/d = S·depth/near (depth 0: d = ∞, S/d = 0).
// aperture_mm = f/N, focal_mm = f, focus_m = S in metres, near_m in metres.
fn coc_physical(depth: f32, near_m: f32, focus_m: f32, aperture_mm: f32, focal_mm: f32, px_per_mm: f32,
                max_px: f32) -> f32 {
    let s_mm = focus_m * 1000.0;
    let s_over_d = focus_m * depth / near_m;
    let coc_mm = aperture_mm * focal_mm / (s_mm - focal_mm) * (1.0 - s_over_d);
    return clamp(coc_mm * px_per_mm, -max_px, max_px);
}

// The diary's simple model: blur = R·|z − z_focus| outside the zone [z_near, z_far] in focus
// (z_near = z_far = z_focus gives exactly R·|z − z_focus|), R in 1/m, saturating at max_px;
// signed like coc_physical. depth 0 (the background, z = ∞) is fully blurred when R > 0.
fn coc_simple(depth: f32, near_m: f32, z_near: f32, z_far: f32, rate: f32, max_px: f32) -> f32 {
    if (depth <= 0.0) {
        return select(0.0, max_px, rate > 0.0);
    }
    let z = near_m / depth;
    let outside = select(select(0.0, z - z_far, z > z_far), z - z_near, z < z_near);
    return clamp(rate * outside, -1.0, 1.0) * max_px;
}

// Natural vignetting of a lens (the cos⁴ law): for the pixel at ndc (x, y), tan θ =
// |(x·tan(hfov/2), y·tan(vfov/2))| and the illuminance falls by cos⁴θ = 1/(1 + tan²θ)².
fn vignette_cos4(ndc: vec2f, tan_half_fov: vec2f) -> f32 {
    let t = ndc * tan_half_fov;
    let r2 = dot(t, t);
    return 1.0 / ((1.0 + r2) * (1.0 + r2));
}

// PCG hash (Jarzynski & Olano 2020, "Hash Functions for GPU Rendering": pcg, RXS-M-XS output).
fn pcg_hash(v: u32) -> u32 {
    let state = v * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// Triangular noise in [−1, 1) for a pixel and a seed: the sum of two uniforms (24 bits each)
// minus 1 — mean 0, variance 1/6, fully determined by (pixel, seed).
fn grain_noise(pixel: vec2u, seed: u32) -> f32 {
    let h1 = pcg_hash(pixel.x + pcg_hash(pixel.y + pcg_hash(seed)));
    let h2 = pcg_hash(h1);
    return f32(h1 >> 8u) / 16777216.0 + f32(h2 >> 8u) / 16777216.0 - 1.0;
}

// Film grain: luminance noise proportional to the signal, c·max(1 + a·n, 0)/E(a), n = grain_noise
// (triangular in [−1, 1)), a = amount; the pass sets a = grain·√(ISO/100)·0.1. Up to a = 1 nothing
// is clipped and E = 1; above (ISO ≳ 10,000 at full grain) the clip at 0 would brighten the image
// (1.37× at ISO 204,800), so it is divided by the clipped noise's mean, with b = 1/a:
// E(a) = ∫ max(1 + a·n, 0)(1 − |n|) dn = ½ + a/6 + b/2 − b²/6.
fn film_grain(c: vec3f, pixel: vec2u, seed: u32, amount: f32) -> vec3f {
    let b = 1.0 / max(amount, 1.0);
    let mean = select(1.0, 0.5 + amount / 6.0 + 0.5 * b - b * b / 6.0, amount > 1.0);
    return c * (max(1.0 + amount * grain_noise(pixel, seed), 0.0) / mean);
}

// Motion blur's reconstruction (postfx/motion_blur.wgsl), after McGuire et al. 2012, "A
// Reconstruction Filter for Plausible Motion Blur", as a coverage model along a blur line:
//
// How far a sample lies in front of the pixel, from reverse-Z depths (near / distance):
// rel = 1 − d_sample/d_pixel = (depth_sample − depth_pixel)/depth_sample, the fraction of the
// pixel's distance the sample is nearer; 0 up to rel = soft, 1 from 2·soft (smoothstep between).
// The background (depth 0) is behind everything; two background samples are level (rel = 0).
fn motion_in_front(sample_depth: f32, pixel_depth: f32, soft: f32) -> f32 {
    let rel = (sample_depth - pixel_depth) / max(sample_depth, 1e-30);
    return smoothstep(soft, 2.0 * soft, rel);
}

// The part of a pixel, `dist` px from a sample's pixel (centre to centre), that the sample's
// surface covers when the shutter spreads it over a segment of half-length r ≥ ½ px around its
// own pixel: the overlap of [−r, r] with [dist − ½, dist + ½], at most 1. A still surface
// (r = ½) covers its own pixel and nothing else.
fn motion_reach(dist: f32, r: f32) -> f32 {
    return clamp(r + 0.5 - dist, 0.0, 1.0);
}

// Depth-of-field parameters (prepass/passes/postfx/dof.py packs them).
struct DofParams {
    lens: vec4f,  // near (m), focus distance S (m), aperture diameter f/N (mm), focal length f (mm)
    conv: vec4f,  // px per mm (image height / sensor height), max CoC (px), model (0 physical, 1 simple), R (1/m)
    zone: vec4f,  // simple model's zone in focus z_near, z_far (m); gather taps; kernel radius (half-res px)
    gather: vec4f,  // x: 1 = the gather's disk is the frame's widest blur (option adaptive_radius); yzw 0
};

// The signed CoC diameter (px) of a pixel with reverse-Z `depth`, by the model the params select.
fn dof_coc(depth: f32, p: DofParams) -> f32 {
    if (p.conv.z > 0.5) {
        return coc_simple(depth, p.lens.x, p.zone.x, p.zone.y, p.conv.w, p.conv.y);
    }
    return coc_physical(depth, p.lens.x, p.lens.y, p.lens.z, p.lens.w, p.conv.x, p.conv.y);
}
