// passes/ssao_common.wgsl — ground-truth ambient occlusion (GTAO, Jimenez et al. 2016) from the
// depth buffer, and its depth-aware blur (passes/ssao.py; numpy mirrors gtao_np and blur_np there).
// The including file binds the depth target at group 0 binding 1 and defines
//   fn depth_at(px: vec2i) -> f32   (reverse-Z depth of texel px, which is on the screen).
//
// Angles in a slice are measured from v (towards the camera), positive towards the slice's
// direction `ortho`; the slice's two horizons h0 ≤ 0 ≤ h1 bound what the pixel sees, and
//   â = ¼(−cos(2h0 − n) + cos n + 2h0·sin n) + ¼(−cos(2h1 − n) + cos n + 2h1·sin n)
// is the cosine-weighted visible arc for the normal projected into the slice (angle n, length
// |n_p|); the visibility is Σ |n_p|·â / slices, 1 for an unoccluded plane.

#include "lib/fullscreen.wgsl"
#include "lib/view.wgsl"

struct SSAOParams {
    proj_scale: vec2f,  // pixels per unit of x/(−z) and y/(−z): (P00·W/2, P11·H/2)
    radius: f32,        // metres
    falloff: f32,       // fraction of the radius where occluders start to fade out
    power: f32,
    max_pixels: f32,
    depth_tolerance: f32,   // the blur's neighbours: within this fraction of the distance of the tangent plane
    slices: u32,
    steps: u32,
    sample_tolerance: f32,  // a depth sample is bilinear where its 4 texels agree within this fraction
    pad1: u32,
    pad2: u32,
};

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(2) var<uniform> u_ssao: SSAOParams;
@group(0) @binding(3) var t_raw: texture_2d<f32>;  // fs_blur: ssao.raw

const PI: f32 = 3.14159265358979;

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

fn size_px() -> vec2i {
    return vec2i(u_view.viewport.xy);
}

// The view-space point at screen position q (pixels) with reverse-Z depth d.
fn position_at(q: vec2f, d: f32) -> vec3f {
    return view_position_from_depth(q * u_view.viewport.zw, max(d, 1e-30), u_view.inv_proj);
}

// The depth of texel px, 0 off the screen (the background).
fn texel_depth(px: vec2i) -> f32 {
    if (any(px < vec2i(0)) || any(px >= size_px())) {
        return 0.0;
    }
    return depth_at(px);
}

struct DepthSample {
    q: vec2f,    // screen position of the sample (pixels)
    depth: f32,
    valid: bool,
};

// The depth at screen position q: bilinear between the 4 nearest texels (exact on a plane: reverse-Z
// depth is affine in screen space) where their linear depths agree within the tolerance, else the
// nearest texel; invalid unless all 4 are on the screen, and on the background.
fn sample_depth(q: vec2f) -> DepthSample {
    let t = q - 0.5;
    let i0 = vec2i(floor(t));
    let f = t - floor(t);
    let d00 = texel_depth(i0);
    let d10 = texel_depth(i0 + vec2i(1, 0));
    let d01 = texel_depth(i0 + vec2i(0, 1));
    let d11 = texel_depth(i0 + vec2i(1, 1));
    let lo = min(min(d00, d10), min(d01, d11));
    let hi = max(max(d00, d10), max(d01, d11));
    let smooth_ = lo > 0.0 && hi <= lo * (1.0 + u_ssao.sample_tolerance);
    let top = d00 + (d10 - d00) * f.x;
    let bottom = d01 + (d11 - d01) * f.x;
    let near = vec2i(round(t));
    var s: DepthSample;
    s.depth = select(texel_depth(near), top + (bottom - top) * f.y, smooth_);
    s.q = select(vec2f(near) + 0.5, q, smooth_);
    s.valid = all(i0 >= vec2i(0)) && all(i0 + 1 < size_px()) && s.depth > 0.0;
    return s;
}

// The unit normal of the surface at texel px (position p) from its neighbours: on each axis the
// difference with the smaller depth step (a neighbour off the screen or on the background loses),
// turned towards the camera.
fn axis_difference(px: vec2i, p: vec3f, step: vec2i) -> vec3f {
    let df = texel_depth(px + step);
    let db = texel_depth(px - step);
    let fwd = position_at(vec2f(px + step) + 0.5, df) - p;
    let bwd = p - position_at(vec2f(px - step) + 0.5, db);
    let use_fwd = df > 0.0 && (db <= 0.0 || abs(fwd.z) <= abs(bwd.z));
    return select(bwd, fwd, use_fwd);
}

fn depth_normal(px: vec2i, p: vec3f) -> vec3f {
    let dx = axis_difference(px, p, vec2i(1, 0));
    let dy = axis_difference(px, p, vec2i(0, 1));
    let n = normalize(cross(dy, dx));
    return select(n, -n, dot(n, -p) < 0.0);
}

// The screen direction (pixels, y down) of view-space direction t at point p: the projection's derivative.
fn screen_direction(p: vec3f, t: vec3f) -> vec2f {
    let z = -p.z;
    let d = vec2f((t.x * z + p.x * t.z) * u_ssao.proj_scale.x, -(t.y * z + p.y * t.z) * u_ssao.proj_scale.y);
    return normalize(d);
}

const BAYER = array<u32, 16>(0u, 8u, 2u, 10u, 12u, 4u, 14u, 6u, 3u, 11u, 1u, 9u, 15u, 7u, 13u, 5u);

@fragment
fn fs_gtao(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let px = vec2i(frag.xy);
    let depth = depth_at(px);
    if (depth <= 0.0) {
        return vec4f(1.0, 0.0, 0.0, 1.0);
    }
    let centre = vec2f(px) + 0.5;
    let p = position_at(centre, depth);
    let n = depth_normal(px, p);
    let v = normalize(-p);
    let r_px = min(u_ssao.radius * u_ssao.proj_scale.y / -p.z, u_ssao.max_pixels);
    if (r_px < 1.0) {
        return vec4f(1.0, 0.0, 0.0, 1.0);
    }
    let rot = f32(BAYER[u32(px.y & 3) * 4u + u32(px.x & 3)]) / 16.0;
    let jitter = select(0.75, 0.25, ((px.x + px.y) & 1) == 0);
    let start = u_ssao.falloff * u_ssao.radius;
    let span = max(u_ssao.radius - start, 1e-6 * u_ssao.radius);
    // slices uniform in angle around v: ortho = cos φ·b1 + sin φ·b2, marched along its screen image
    let b1 = normalize(vec3f(v.z, 0.0, -v.x));  // (0, 1, 0) × v
    let b2 = cross(v, b1);
    var total = 0.0;
    for (var i = 0u; i < u_ssao.slices; i++) {
        let phi = PI * (f32(i) + rot) / f32(u_ssao.slices);
        let ortho = cos(phi) * b1 + sin(phi) * b2;
        let dir = screen_direction(p, ortho);
        let axis = normalize(cross(ortho, v));
        let n_proj = n - axis * dot(n, axis);
        let n_len = length(n_proj);
        let cos_n = clamp(dot(n_proj, v) / max(n_len, 1e-30), -1.0, 1.0);
        let ang_n = sign(dot(ortho, n_proj)) * acos(cos_n);
        var h = vec2f(0.0);
        for (var side = 0u; side < 2u; side++) {
            let sgn = select(-1.0, 1.0, side == 0u);
            let low = cos(ang_n + sgn * 0.5 * PI);
            var best = low;
            for (var j = 0u; j < u_ssao.steps; j++) {
                let s = 1.0 + (f32(j) + jitter) / f32(u_ssao.steps) * max(r_px - 1.0, 0.0);
                let smp = sample_depth(centre + sgn * s * dir);
                if (smp.valid) {
                    let delta = position_at(smp.q, smp.depth) - p;
                    let dist = length(delta);
                    var hc = dot(delta, v) / max(dist, 1e-30);
                    let fade = clamp((dist - start) / span, 0.0, 1.0);
                    hc = hc + (low - hc) * fade;
                    best = max(best, hc);
                }
            }
            h[side] = acos(clamp(best, -1.0, 1.0));
        }
        let h1 = h.x;
        let h0 = -h.y;
        let vis = 0.25 * (-cos(2.0 * h0 - ang_n) + cos_n + 2.0 * h0 * sin(ang_n))
                + 0.25 * (-cos(2.0 * h1 - ang_n) + cos_n + 2.0 * h1 * sin(ang_n));
        total += n_len * vis;
    }
    return vec4f(clamp(total / f32(u_ssao.slices), 0.0, 1.0), 0.0, 0.0, 1.0);
}

// The 5×5 tent [½, 1, 1, 1, ½]² (one period of the 4×4 pattern) over the covered neighbours within
// the tolerance × distance of the pixel's tangent plane (a plane keeps them at any slope), then
// ^power. Defines: BLUR (false: one tap).
@fragment
fn fs_blur(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let px = vec2i(frag.xy);
    if (depth_at(px) <= 0.0) {
        return vec4f(1.0, 0.0, 0.0, 1.0);
    }
    var ao = textureLoad(t_raw, px, 0).r;
    if (BLUR) {
        let p = position_at(vec2f(px) + 0.5, depth_at(px));
        let n = depth_normal(px, p);
        let tolerance = u_ssao.depth_tolerance * -p.z;
        var acc = 0.0;
        var wsum = 0.0;
        for (var dy = -2; dy <= 2; dy++) {
            for (var dx = -2; dx <= 2; dx++) {
                let q = px + vec2i(dx, dy);
                let dq = texel_depth(q);
                if (dq > 0.0 && abs(dot(n, position_at(vec2f(q) + 0.5, dq) - p)) <= tolerance) {
                    let w = select(1.0, 0.5, abs(dx) == 2) * select(1.0, 0.5, abs(dy) == 2);
                    acc += w * textureLoad(t_raw, q, 0).r;
                    wsum += w;
                }
            }
        }
        ao = acc / max(wsum, 1e-30);
    }
    // pow(0, 0) is undefined in WGSL: power 0 (no occlusion) is 1 everywhere, as numpy's 0 ** 0
    return vec4f(select(pow(clamp(ao, 0.0, 1.0), u_ssao.power), 1.0, u_ssao.power == 0.0), 0.0, 0.0, 1.0);
}
