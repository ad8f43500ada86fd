// passes/ssao_common.wgsl — ground-truth ambient occlusion (GTAO, Jimenez et al. 2016) from the
// depth buffer, and its separable plane-aware blur (passes/ssao.py; numpy mirrors gtao_np and blur_np there).
// The including file binds the depth target at group 0 binding 1 and defines
//   fn depth_at(px: vec2i) -> f32       (reverse-Z depth of texel px of the grid, which is on it);
//   const GATHER: bool                  (true: fs_gtao also gathers one bounce of light, passes/ssgi.wgsl);
//   fn radiance_at(px: vec2i) -> vec3f  (GATHER: the lit image's outgoing radiance at texel px).
//
// Angles in a slice are measured from v (towards the camera), positive towards the slice's
// direction `ortho`; the slice's two horizons h0 ≤ 0 ≤ h1 bound what the pixel sees, and
//   â = ¼(−cos(2h0 − n) + cos n + 2h0·sin n) + ¼(−cos(2h1 − n) + cos n + 2h1·sin n)
// is the cosine-weighted visible arc for the normal projected into the slice (angle n, length
// |n_p|); the visibility is Σ |n_p|·â / slices, 1 for an unoccluded plane.
//
// SLICES and STEPS (the loops' trip counts) are defines, not uniforms: llvmpipe (Mesa 22.3) leaks
// ~1 MB per draw of a fragment shader whose nested loops run a uniform number of times (measured:
// 0.9 MB a frame, unbounded, with fs_gtao's loops over u_ssao.slices / steps; none with constants).
//
// The grid: the draws run over the full-resolution frame (texel step 1), or over a half-resolution
// one (step 2: passes/ssao_half.wgsl, ssgi_half.wgsl) whose texel (x, y) holds the depth of full-res
// pixel (2x, 2y) — fs_half_depth — and stands at that pixel's centre; fs_upsample then brings the
// result back to every pixel (numpy: gtao_np(step=2), upsample_np).

#include "lib/fullscreen.wgsl"
#include "lib/view.wgsl"

struct SSAOParams {
    inv_p: vec2f,       // 1/P00, 1/P11 of the symmetric infinite reverse-Z projection
    near: f32,
    sample_x: f32,      // where in its pixel a depth was taken (x; y in sample_y): ½ — a multisampled
                        // depth's sample 0 is at (0.375, 0.125)
    proj_scale: vec2f,  // pixels per unit of x/(−z) and y/(−z): (P00·W/2, P11·H/2)
    radius: f32,        // metres
    falloff: f32,       // fraction of the radius where occluders start to fade out
    power: f32,
    max_pixels: f32,
    depth_tolerance: f32,   // the blur's neighbours: within this fraction of the distance of the tangent plane
    sample_y: f32,
    slices: u32,        // = SLICES, STEPS (the shader uses the defines; kept for the layout)
    steps: u32,
    slice_turn: vec2f,  // cos, sin of π / slices
    grid: vec4f,        // the grid's width and height (texels), its texel step in pixels (1 or 2), 0
};

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(2) var<uniform> u_ssao: SSAOParams;
@group(0) @binding(3) var t_src: texture_2d<f32>;  // fs_blur: ssao.raw or the x pass's output
@group(0) @binding(8) var t_normals: texture_2d<f32>;  // fs_normals' output: every texel's depth normal (xyz)
@group(0) @binding(9) var t_half_depth: texture_2d<f32>;  // fs_upsample: the half grid's depths (fs_half_depth)

const PI: f32 = 3.14159265358979;

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

fn size_px() -> vec2i {
    return vec2i(u_ssao.grid.xy);
}

// The view-space point at grid position q (texels; pixels on the full grid) with reverse-Z depth d:
// the pixel position f = s·q − s/2 + a (s: the texel step; half-grid texel x's centre x + ½ is pixel
// 2x, whose depth it holds; a: where that depth was taken in the pixel — its centre, ½, or a
// multisampled depth's sample 0, where the surface point is: placed at the centre, a floor's depth
// normals came out up to 29° off, found in review), z = −near/d, x = ndc_x·(−z)/P00,
// y = ndc_y·(−z)/P11 (numpy: positions_np, at the centre).
fn position_at(q: vec2f, d: f32) -> vec3f {
    let zl = u_ssao.near / max(d, 1e-30);
    let f = q * u_ssao.grid.z - 0.5 * u_ssao.grid.z + vec2f(u_ssao.sample_x, u_ssao.sample_y);
    let ndc = vec2f(f.x * (2.0 * u_view.viewport.z) - 1.0, 1.0 - f.y * (2.0 * u_view.viewport.w));
    return vec3f(ndc * zl * u_ssao.inv_p, -zl);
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

// A slice's screen line from a pixel, by its major axis (the one |dir| is larger along): samples sit
// on whole texels of that axis, k = 1, 2, … from the pixel.
struct Line {
    major_x: bool,
    step: f32,     // ± texels along the major axis per k (its sign: dir's)
    slope: f32,    // minor-axis texels per k: dir_minor / |dir_major|
    pmaj: i32,     // the pixel's major and minor coordinates
    pmin: f32,
    n_maj: i32,    // the screen's extent along each
    n_min: i32,
};

fn slice_line(px: vec2i, dir: vec2f) -> Line {
    let major_x = abs(dir.x) >= abs(dir.y);
    let dmaj = select(dir.y, dir.x, major_x);
    let n = size_px();
    return Line(major_x, sign(dmaj), select(dir.x, dir.y, major_x) / abs(dmaj), select(px.y, px.x, major_x),
                f32(select(px.x, px.y, major_x)), select(n.y, n.x, major_x), select(n.x, n.y, major_x));
}

// Sample k ≥ 1 whole texels along the major axis of the line, on side sgn: the line crosses that
// texel column (or row) between two texels of the minor axis, where the depth is linear between them
// (reverse-Z depth is affine in screen space on a plane, so a plane's samples lie on it and in the
// slice, at any slope; across an edge between two surfaces the sample falls between them); where
// one of them is the background or off the screen, the nearer texel's. Valid where the column (or
// row) is on the screen and the texel the depth comes from has a surface (numpy: sample_depth_np) —
// a sample on the frame's edge texel counts (it had needed both texels around it on the screen: the
// edge column lost its vertical samples, and a one-texel-wide frame every one, found in review).
fn sample_depth(l: Line, sgn: f32, k: f32) -> DepthSample {
    let major_x = l.major_x;
    let cmaj = l.pmaj + i32(sgn * l.step * k);
    let cmin = l.pmin + sgn * k * l.slope;
    let i0 = i32(floor(cmin));
    let f = cmin - floor(cmin);
    var s: DepthSample;
    s.valid = cmaj >= 0 && cmaj < l.n_maj;
    let a = select(vec2i(i0, cmaj), vec2i(cmaj, i0), major_x);
    let b = select(vec2i(i0 + 1, cmaj), vec2i(cmaj, i0 + 1), major_x);
    let d0 = texel_depth(a);  // 0 off the screen, as the background
    let d1 = texel_depth(b);
    let smooth_ = min(d0, d1) > 0.0;
    let near1 = f >= 0.5;
    s.depth = select(select(d0, d1, near1), d0 + (d1 - d0) * f, smooth_);
    let qmin = select(f32(select(i0, i0 + 1, near1)), cmin, smooth_) + 0.5;
    let qmaj = f32(cmaj) + 0.5;
    s.q = select(vec2f(qmin, qmaj), vec2f(qmaj, qmin), major_x);
    s.valid = s.valid && s.depth > 0.0;
    return s;
}

// The unit normal of the surface at texel px (position p) from its neighbours: on each axis the
// difference with the smaller depth step, unless one side clearly continues the pixel's plane and
// the other does not — its second difference of the depths (reverse-Z depth is linear across a plane
// on the screen, so ~0 there) under half the other side's and under a sixteenth of its own step, both
// sides having two texels on a surface (a quarter let a pole two texels wide touching a sloped wall
// take the wall, whose line passed within a tenth of a step of it: found in review). By the step alone, a floor texel next to a crease took the
// wall as its neighbour where the wall's step was the smaller (73° off; found in review: its SSGI
// gathered like the wall, 5× the bound); by the second difference alone, a feature two texels wide
// took the surface behind it (both sides cross an edge there: found in the next review). A neighbour
// off the screen or on the background loses; where both do — a feature one texel wide, a one-texel
// frame — the pixel's own depth stands in for them: that axis faces the camera. Turned towards the
// camera.
fn axis_difference(px: vec2i, p: vec3f, step: vec2i) -> vec3f {
    let d0 = depth_at(px);
    let df = texel_depth(px + step);
    let db = texel_depth(px - step);
    if (df <= 0.0 && db <= 0.0) {
        return position_at(vec2f(px + step) + 0.5, d0) - p;
    }
    let fwd = position_at(vec2f(px + step) + 0.5, df) - p;
    let bwd = p - position_at(vec2f(px - step) + 0.5, db);
    let df2 = texel_depth(px + 2 * step);
    let db2 = texel_depth(px - 2 * step);
    let ef = abs((df2 - df) - (df - d0));
    let eb = abs((db - db2) - (d0 - db));
    let planar = min(min(df, db), min(df2, db2)) > 0.0;
    let plane_f = planar && ef < 0.5 * eb && ef <= 0.0625 * abs(df - d0);
    let plane_b = planar && eb < 0.5 * ef && eb <= 0.0625 * abs(d0 - db);
    let by_step = abs(fwd.z) <= abs(bwd.z);
    let use_fwd = df > 0.0 && (db <= 0.0 || plane_f || (!plane_b && by_step));
    return select(bwd, fwd, use_fwd);
}

fn depth_normal(px: vec2i, p: vec3f) -> vec3f {
    let dx = axis_difference(px, p, vec2i(1, 0));
    let dy = axis_difference(px, p, vec2i(0, 1));
    let n = cross_direction(dy, dx);  // (not normalize(cross): steps of 10⁻¹⁰ m underflowed to NaN)
    return select(n, -n, dot(n, -p) < 0.0);
}

// The screen direction (pixels, y down) of view-space direction t at point p: the projection's derivative.
fn screen_direction(p: vec3f, t: vec3f) -> vec2f {
    let z = -p.z;
    let d = vec2f((t.x * z + p.x * t.z) * u_ssao.proj_scale.x, -(t.y * z + p.y * t.z) * u_ssao.proj_scale.y);
    return normalize(d);
}

// The depth normal of texel px as fs_normals stored it (rgba32float: exactly depth_normal's value).
fn normal_at(px: vec2i) -> vec3f {
    return textureLoad(t_normals, px, 0).xyz;
}

// Every texel's depth normal, once: fs_gtao, the blur and the gather's facing test read it.
@fragment
fn fs_normals(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let px = vec2i(frag.xy);
    let depth = depth_at(px);
    if (depth <= 0.0) {
        return vec4f(0.0, 0.0, 1.0, 0.0);
    }
    return vec4f(depth_normal(px, position_at(vec2f(px) + 0.5, depth)), 1.0);
}

const BAYER = array<u32, 16>(0u, 8u, 2u, 10u, 12u, 4u, 14u, 6u, 3u, 11u, 1u, 9u, 15u, 7u, 13u, 5u);

// The cosine-weighted arc of a slice from v to the horizon at angle θ = sgn·acos(c) on side sgn:
// F(θ) = ¼(−cos(2θ − n) + cos n + 2θ·sin n), from the cosines — cos(2θ − n) = cos 2θ·cos n +
// sin 2θ·sin n, cos 2θ = 2c² − 1, sin 2θ = sgn·2c·√(1 − c²). Both sides of an open hemisphere sum to
// 1 (n = 0); an arc between two horizons weighs the difference of their F.
fn arc_integral(c: f32, sgn: f32, cos_n: f32, sin_n: f32) -> f32 {
    let cos_2t_n = (2.0 * c * c - 1.0) * cos_n + sgn * 2.0 * c * sqrt(max(1.0 - c * c, 0.0)) * sin_n;
    return 0.25 * (-cos_2t_n + cos_n + 2.0 * sgn * acos(c) * sin_n);
}

struct Gathered {
    visibility: f32,     // the cosine-weighted visible fraction of the hemisphere (1 unoccluded)
    irradiance: vec3f,   // GATHER: ∫ L cos θ dω over the occluded directions, L the occluders' radiance
};

// GTAO at pixel px (with GATHER: each occluded arc of a slice lit by the sample that raised the
// horizon over it, marching outwards — a one-bounce gather of the radiance the frame shows there).
fn gtao(px: vec2i) -> Gathered {
    var out = Gathered(1.0, vec3f(0.0));
    let depth = depth_at(px);
    if (depth <= 0.0) {
        return out;
    }
    let centre = vec2f(px) + 0.5;
    let p = position_at(centre, depth);
    let n = normal_at(px);
    let v = normalize(-p);
    let r_px = min(u_ssao.radius * u_ssao.proj_scale.y / -p.z, u_ssao.max_pixels);  // grid texels
    if (r_px * u_ssao.grid.z < 1.0) {  // the radius under one pixel: nothing to search
        return out;
    }
    let rot = f32(BAYER[u32(px.y & 3) * 4u + u32(px.x & 3)]) / 16.0;
    let jitter = (f32((px.x + 2 * px.y) & 3) + 0.5) * 0.25;  // the steps' offset: 1/8, 3/8, 5/8 or 7/8
    let start = u_ssao.falloff * u_ssao.radius;
    let span = max(u_ssao.radius - start, 1e-6 * u_ssao.radius);
    // slices uniform in angle around v: ortho = cos φ·b1 + sin φ·b2, marched along its screen image
    let b1 = normalize(vec3f(v.z, 0.0, -v.x));  // (0, 1, 0) × v
    let b2 = cross(v, b1);
    var total = 0.0;
    var light = vec3f(0.0);
    // φ_i = π (i + rot) / slices: the first by trigonometry, the next by rotating (cos, sin) by π/slices
    let phi0 = PI * rot / f32(SLICES);
    var cs = vec2f(cos(phi0), sin(phi0));
    for (var i = 0u; i < u32(SLICES); i++) {
        let ortho = cs.x * b1 + cs.y * b2;
        cs = vec2f(cs.x * u_ssao.slice_turn.x - cs.y * u_ssao.slice_turn.y,
                   cs.x * u_ssao.slice_turn.y + cs.y * u_ssao.slice_turn.x);
        let dir = screen_direction(p, ortho);
        let major = max(abs(dir.x), abs(dir.y));
        let line = slice_line(px, dir);
        let axis = cross(ortho, v);  // unit: ortho ⊥ v
        let n_proj = n - axis * dot(n, axis);
        let n_len = length(n_proj);
        // the normal's angle n in the slice as its cosine and sine (no trigonometry: see below)
        let cos_n = clamp(dot(n_proj, v) / max(n_len, 1e-30), -1.0, 1.0);
        let sin_n = select(-1.0, 1.0, dot(ortho, n_proj) >= 0.0) * sqrt(max(1.0 - cos_n * cos_n, 0.0));
        var vis = 0.0;
        for (var side = 0u; side < 2u; side++) {
            let sgn = select(-1.0, 1.0, side == 0u);
            let low = -sgn * sin_n;  // cos(n ± π/2): the tangent plane's horizon
            var best = low;
            var arc = 0.0;  // GATHER: F of the horizon so far
            if (GATHER) {
                arc = arc_integral(low, sgn, cos_n, sin_n);
            }
            for (var j = 0u; j < u32(STEPS); j++) {
                let s = 1.0 + (f32(j) + jitter) / f32(STEPS) * max(r_px - 1.0, 0.0);
                let smp = sample_depth(line, sgn, max(round(s * major), 1.0));
                if (smp.valid) {
                    let delta = position_at(smp.q, smp.depth) - p;
                    let dist = length(delta);
                    var hc = dot(delta, v) / max(dist, 1e-30);
                    let fade = clamp((dist - start) / span, 0.0, 1.0);
                    hc = hc + (low - hc) * fade;
                    if (GATHER) {  // the arc this sample newly hides is lit by it — if its surface faces p
                        let raised = arc_integral(clamp(max(best, hc), -1.0, 1.0), sgn, cos_n, sin_n);
                        let texel = vec2i(floor(smp.q));
                        let sp = position_at(vec2f(texel) + 0.5, depth_at(texel));
                        let facing = dot(normal_at(texel), p - sp) > 0.0;
                        light += select(0.0, n_len * max(arc - raised, 0.0), facing) * radiance_at(texel);
                        arc = min(arc, raised);
                    }
                    best = max(best, hc);
                }
            }
            vis += arc_integral(clamp(best, -1.0, 1.0), sgn, cos_n, sin_n);
        }
        total += n_len * vis;
    }
    // not clamped at 1: a few slices' quadrature scatters around the true value on both sides, and the
    // blur's average is unbiased only over the unclamped values (fs_blur clamps)
    out.visibility = max(total / f32(SLICES), 0.0);
    // E = π · (cosine-weighted average of L), kept within fp16 (ssgi.raw) so nothing turns infinite
    out.irradiance = min(light * (PI / f32(SLICES)), vec3f(65504.0));
    return out;
}

@fragment
fn fs_gtao(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let g = gtao(vec2i(frag.xy));
    if (GATHER) {
        return vec4f(g.irradiance, g.visibility);  // ssgi.raw (rgba16float)
    }
    return vec4f(g.visibility, 0.0, 0.0, 1.0);  // ssao.raw (r16float)
}

// One axis of the 5×5 tent [½, 1, 1, 1, ½]² (one period of the 4×4 pattern; AXIS 0: x, 1: y) over
// the covered neighbours within the tolerance × distance of the pixel's tangent plane (a plane keeps
// them at any slope) — with GATHER, also facing within acos(BLUR_GATHER_COS) of it; AXIS 2: no blur
// (one tap). Without GATHER the y pass and AXIS 2 clamp the
// occlusion to [0, 1] and raise it to the power; with GATHER all four components are blurred as they are.
const BLUR_GATHER_COS: f32 = 0.9;  // the indirect light's blur: neighbours whose normals face alike

@fragment
fn fs_blur(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let px = vec2i(frag.xy);
    if (depth_at(px) <= 0.0) {
        return select(vec4f(1.0, 0.0, 0.0, 1.0), vec4f(0.0, 0.0, 0.0, 1.0), GATHER);
    }
    var value = textureLoad(t_src, px, 0);
    if (AXIS < 2) {
        let p = position_at(vec2f(px) + 0.5, depth_at(px));
        let n = normal_at(px);
        let tolerance = u_ssao.depth_tolerance * -p.z;
        let step = select(vec2i(0, 1), vec2i(1, 0), AXIS == 0);
        var acc = vec4f(0.0);
        var wsum = 0.0;
        for (var k = -2; k <= 2; k++) {
            let q = px + k * step;
            let dq = texel_depth(q);
            // (GATHER: and facing within ~26° of the pixel — across a crease the plane test keeps the
            // other side's texels near the line, and their irradiance is another surface's: the floor
            // beside a red wall took 1.6–2.9× the light the wall can send it, found in review)
            if (dq > 0.0 && abs(dot(n, position_at(vec2f(q) + 0.5, dq) - p)) <= tolerance
                    && (!GATHER || dot(n, normal_at(q)) >= BLUR_GATHER_COS)) {
                let w = select(1.0, 0.5, abs(k) == 2);
                acc += w * textureLoad(t_src, q, 0);
                wsum += w;
            }
        }
        value = acc / max(wsum, 1e-30);
    }
    if (GATHER || AXIS == 0) {
        return value;  // the x pass leaves the occlusion unclamped
    }
    // pow(0, 0) is undefined in WGSL: power 0 (no occlusion) is 1 everywhere, as numpy's 0 ** 0
    let ao = clamp(value.r, 0.0, 1.0);
    return vec4f(select(pow(ao, u_ssao.power), 1.0, u_ssao.power == 0.0), 0.0, 0.0, 1.0);
}

// The half grid's depths (drawn over the half-resolution target, from the full-resolution depth):
// texel (x, y) takes pixel (2x, 2y)'s depth — one of the four, not a mix of surfaces at an edge.
@fragment
fn fs_half_depth(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    return vec4f(depth_at(min(vec2i(frag.xy) * 2, size_px() - 1)), 0.0, 0.0, 1.0);
}

// The half grid's result (t_src: blurred; t_normals, t_half_depth: the half grid's) at every pixel of
// the full grid: the mean of the half texels around the pixel — its own (pixel 2x, 2y), or the 2 or 4
// halfway around an odd pixel, as bilinear weights give them — that are near the pixel: the pixel's
// position within the tolerance × distance of the texel's tangent plane (the same surface) — with
// GATHER, also facing within acos(BLUR_GATHER_COS) of the pixel's own depth normal, as the blur: at a
// crease a floor pixel within the tolerance of the wall's plane had taken the wall's irradiance (found
// in review: 3.8× the bound). None is: the nearest plane's (of those facing alike, if any). No texel
// has a surface: no occlusion, no light (numpy: upsample_np).
@fragment
fn fs_upsample(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let px = vec2i(frag.xy);
    let nothing = select(vec4f(1.0, 0.0, 0.0, 1.0), vec4f(0.0, 0.0, 0.0, 1.0), GATHER);
    let depth = depth_at(px);
    if (depth <= 0.0) {
        return nothing;
    }
    let p = position_at(vec2f(px) + 0.5, depth);
    var own = vec3f(0.0);
    if (GATHER) {
        own = depth_normal(px, p);
    }
    let tolerance = u_ssao.depth_tolerance * -p.z;
    let last = vec2i(textureDimensions(t_src)) - 1;
    let base = px / 2;
    let odd = px & vec2i(1);
    var acc = vec4f(0.0);
    var count = 0.0;
    var best = nothing;
    var best_d = 3.4e38;
    var best_alike = false;
    for (var j = 0; j <= odd.y; j++) {
        for (var i = 0; i <= odd.x; i++) {
            let h = min(base + vec2i(i, j), last);
            let hd = textureLoad(t_half_depth, h, 0).r;
            if (hd > 0.0) {
                let hn = textureLoad(t_normals, h, 0).xyz;
                let d = abs(dot(hn, p - position_at(vec2f(h * 2) + 0.5, hd)));
                let value = textureLoad(t_src, h, 0);
                let alike = !GATHER || dot(own, hn) >= BLUR_GATHER_COS;
                if (d <= tolerance && alike) {
                    acc += value;
                    count += 1.0;
                }
                if ((alike && !best_alike) || (alike == best_alike && d < best_d)) {
                    best_d = d;
                    best = value;
                    best_alike = alike;
                }
            }
        }
    }
    return select(best, acc / max(count, 1.0), count > 0.0);
}
