// postfx/dof.wgsl — depth of field, steps 2–4 (after postfx/dof_coc.wgsl wrote dof.coc):
//
//   fs_downsample  full → half resolution: colour and CoC of each 2×2 block, near first (if any
//                  pixel of the block is in the near field, the block is near: its nearest CoC and
//                  the colour of its near pixels; else, if any is in the far field, its largest CoC
//                  and the colour of its far pixels; else in focus), into dof.half (rgb, a = CoC;
//                  a near block's a also carries how many of its pixels are near: near_encode)
//   fs_gather      half resolution, scatter-as-gather over a golden-angle disk of `taps` samples:
//                  a sample contributes where its own blur disk (radius |CoC|/4 half-res px)
//                  reaches this pixel, weighted 1/radius² (its energy spread over its disk).
//                  Far and near fields are gathered apart and samples within ±0.5 px of focus join
//                  neither, so a sharp object never bleeds into the blur around it:
//                    far    → dof.far    (normalised colour, a = 1 where any far sample reached)
//                    near   → dof.near   (premultiplied colour, a = coverage Σ w·cov·R²/taps ≤ 1:
//                                         a near sample weighs by the part of its block that is
//                                         near, so a 1-px object spreads the light of 1 px)
//                    behind → dof.behind (the mean colour of the disk's samples that are not near,
//                                         a = 1 where there were any: what a near object hides)
//   fs_composite   full resolution: pixels with CoC ≤ 0.5 px keep their colour exactly; far pixels
//                  blend to the far field (smoothstep over 0.5–2 px); the near field goes over all —
//                  over a near pixel's own colour only as far as that pixel is sharp (the same
//                  smoothstep), else over the colour behind it: the near field already holds the
//                  pixel's light, spread over its disk, and adding it to the sharp colour counted it
//                  twice (a thin near bar came out 2.8× as bright as without depth of field)

#include "lib/fullscreen.wgsl"
#include "lib/postfx.wgsl"

const GOLDEN_ANGLE: f32 = 2.39996323;
const IN_FOCUS: f32 = 0.5;  // |CoC| (px) below which a pixel is sharp

@group(0) @binding(0) var t_a: texture_2d<f32>;   // downsample: hdr; gather: dof.half; composite: hdr
@group(0) @binding(1) var t_coc: texture_2d<f32>; // dof.coc (downsample, composite)
@group(0) @binding(2) var t_far: texture_2d<f32>;
@group(0) @binding(3) var t_near: texture_2d<f32>;
@group(0) @binding(4) var s_linear: sampler;
@group(0) @binding(5) var<uniform> u_dof: DofParams;
@group(0) @binding(6) var t_behind: texture_2d<f32>;  // composite: dof.behind

// A near block's a: −(|CoC| rounded down to ½ px + (n − 1)/8) for its n near pixels (1 … 4). Every
// such value is a multiple of 1/8 below 129, exact in fp16; it stays ≤ −½, so a < −IN_FOCUS… is
// tested as a ≤ −IN_FOCUS (an in-focus block's a is kept above −IN_FOCUS by the downsample).
fn near_encode(coc: f32, n: f32) -> f32 {
    return -(floor(-coc * 2.0) * 0.5 + (n - 1.0) * 0.125);
}

// (|CoC|, coverage n/4) of a near block's a
fn near_decode(a: f32) -> vec2f {
    let k = -a * 2.0;
    let code = round(fract(k) * 4.0);
    return vec2f(floor(k) * 0.5, (code + 1.0) * 0.25);
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

@fragment
fn fs_downsample(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let last = vec2i(textureDimensions(t_a)) - 1;
    let base = vec2i(frag.xy) * 2;
    var cols: array<vec3f, 4>;
    var cocs: array<f32, 4>;
    var lo = 1e30;
    var hi = -1e30;
    for (var i = 0; i < 4; i++) {
        let q = min(base + vec2i(i & 1, i >> 1u), last);
        cols[i] = hdr_sanitize(textureLoad(t_a, q, 0).rgb);
        cocs[i] = textureLoad(t_coc, q, 0).r;
        lo = min(lo, cocs[i]);
        hi = max(hi, cocs[i]);
    }
    let near = lo < -IN_FOCUS;
    let far = hi > IN_FOCUS;
    var sum = vec3f(0.0);
    var n = 0.0;
    for (var i = 0; i < 4; i++) {
        // a near block takes its near pixels' colour, a far block its far pixels' (so a sharp
        // pixel's colour never enters a blurred field), an in-focus block all four
        let take = select(select(true, cocs[i] > IN_FOCUS, far), cocs[i] < -IN_FOCUS, near);
        if (take) {
            sum += cols[i];
            n += 1.0;
        }
    }
    // an in-focus block's CoC joins no field: kept above −IN_FOCUS so only near blocks reach it
    let a = select(select(max(hi, -0.25), hi, far), near_encode(lo, n), near);
    return vec4f(sum / max(n, 1.0), a);
}

struct GatherOut {
    @location(0) far: vec4f,
    @location(1) near: vec4f,
    @location(2) behind: vec4f,
};

@fragment
fn fs_gather(@builtin(position) frag: vec4f) -> GatherOut {
    let p = vec2i(frag.xy);
    let last = vec2i(textureDimensions(t_a)) - 1;
    let taps = u32(u_dof.zone.z);
    let radius = u_dof.zone.w;
    let tap_area = radius * radius / f32(taps);  // a tap's share of the disk's area, / π (half-res px²)
    var far_sum = vec3f(0.0);
    var far_w = 0.0;
    var near_sum = vec3f(0.0);
    var near_w = 0.0;
    var behind_sum = vec3f(0.0);
    var behind_n = 0.0;
    let centre = textureLoad(t_a, p, 0);
    if (centre.a > IN_FOCUS) {
        let h = centre.a * 0.25;
        let w = 1.0 / max(h * h, 0.25);
        far_sum += centre.rgb * w;
        far_w += w;
    }
    // the centre's own disk, which the taps (the first one a pixel out) miss for a CoC under ~2 px:
    // the part of it inside this pixel's disk (radius ½), min(¼/h², 1), as a coverage
    var near_centre = 0.0;
    if (centre.a <= -IN_FOCUS) {
        let d = near_decode(centre.a);
        let h = d.x * 0.25;
        near_centre = min(0.25 / max(h * h, 0.25), 1.0) * d.y;
        near_sum += centre.rgb * (near_centre / tap_area);
    } else {
        behind_sum += centre.rgb;
        behind_n += 1.0;
    }
    for (var i = 0u; i < taps; i++) {
        let r = radius * sqrt((f32(i) + 0.5) / f32(taps));
        let a = f32(i) * GOLDEN_ANGLE;
        let q = clamp(p + vec2i(round(vec2f(cos(a), sin(a)) * r)), vec2i(0), last);
        let s = textureLoad(t_a, q, 0);
        // no branches (a CPU rasteriser runs both sides of each): the field's weights as factors
        let is_near = s.a <= -IN_FOCUS;
        let d = near_decode(s.a);
        let h = select(s.a, d.x, is_near) * 0.25;  // the sample's blur radius in half-res pixels
        let w = clamp(h - r + 0.5, 0.0, 1.0) / max(h * h, 0.25);
        let w_far = select(0.0, w, s.a > IN_FOCUS);
        let w_near = select(0.0, w * d.y, is_near);
        far_sum += s.rgb * w_far;
        far_w += w_far;
        near_sum += s.rgb * w_near;
        near_w += w_near;
        let b = select(1.0, 0.0, is_near);
        behind_sum += s.rgb * b;
        behind_n += b;
    }
    var out: GatherOut;
    out.far = select(vec4f(0.0), vec4f(far_sum / far_w, 1.0), far_w > 0.0);
    // coverage: Σ over the taps of (the sample's density 1/(π h²)) × (the tap's area π R²/taps),
    // plus the centre's own share; the colour is the mean over the same weights
    let cover = near_w * tap_area + near_centre;
    let alpha = min(cover, 1.0);
    out.near = select(vec4f(0.0), vec4f(near_sum / (cover / tap_area) * alpha, alpha), cover > 0.0);
    out.behind = select(vec4f(0.0), vec4f(behind_sum / behind_n, 1.0), behind_n > 0.0);
    return out;
}

@fragment
fn fs_composite(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let p = vec2i(frag.xy);
    let sharp = hdr_sanitize(textureLoad(t_a, p, 0).rgb);
    let coc = textureLoad(t_coc, p, 0).r;
    // half pixel i covers pixels 2i and 2i + 1 (the grid rounds up at an odd size)
    let uv = frag.xy / (2.0 * vec2f(textureDimensions(t_far)));
    var c = sharp;
    if (coc > IN_FOCUS) {
        let far = textureSampleLevel(t_far, s_linear, uv, 0.0);
        if (far.a > 0.0) {
            c = mix(sharp, far.rgb / far.a, smoothstep(IN_FOCUS, 2.0, coc));
        }
    } else if (coc < -IN_FOCUS) {
        // this pixel's own light is in the near field; under the near field lies what it hides
        let behind = textureSampleLevel(t_behind, s_linear, uv, 0.0);
        if (behind.a > 0.0) {
            c = mix(sharp, behind.rgb / behind.a, smoothstep(IN_FOCUS, 2.0, -coc));
        }
    }
    let near = textureSampleLevel(t_near, s_linear, uv, 0.0);
    if (near.a > 0.0) {
        c = c * (1.0 - near.a) + near.rgb;
    }
    return vec4f(hdr_sanitize(c), 1.0);
}
