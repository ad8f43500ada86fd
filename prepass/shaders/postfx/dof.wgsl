// postfx/dof.wgsl — depth of field, steps 2–4 (after postfx/dof_coc.wgsl wrote dof.coc):
//
//   fs_downsample  full → half resolution: colour and CoC of each 2×2 block, near first (if any
//                  pixel of the block is in the near field, the block is near: its nearest CoC and
//                  the t-weighted colour of its near pixels, t = near_spread(|CoC|) the part of a
//                  pixel's light its blur spreads; else, if any is in the far field, its largest
//                  CoC and the colour of its far pixels, weighted alike by the part the composite
//                  blends to the far field; else in focus), into dof.half (rgba32float:
//                  rgb, a = CoC; a near block's a also carries its spread coverage: near_encode)
//   fs_tile_max    (option adaptive_radius) dof.coc → dof.tiles: the widest blur radius (|CoC|/4
//                  half-res px, near or far) of each 16 × 16-pixel tile
//   fs_reach       (adaptive_radius) dof.tiles → dof.reach (one texel): the widest of the frame
//   fs_gather      half resolution, scatter-as-gather over a golden-angle disk of `taps` samples
//                  of radius R = max_coc_px/4 (with adaptive_radius the frame's reach + ½, at most R:
//                  gather_radius):
//                  a sample contributes where its own blur disk (radius |CoC|/4 half-res px)
//                  reaches this pixel, weighted 1/radius² (its energy spread over its disk).
//                  Far and near fields are gathered apart and samples within ±0.5 px of focus join
//                  neither, so a sharp object never bleeds into the blur around it:
//                    far    → dof.far    (normalised colour, a = 1 where any far sample reached)
//                    near   → dof.near   (premultiplied colour, a = coverage Σ w·q·R²/taps ≤ 1:
//                                         a near sample weighs by its block's spread coverage q,
//                                         so a 1-px object spreads the light of 1 px)
//                    behind → dof.behind (the mean colour of the disk's samples that are not near,
//                                         a = 1 where there were any: what a near object hides)
//   fs_composite   full resolution: pixels with CoC ≤ 0.5 px keep their colour exactly; far pixels
//                  blend to the far field (smoothstep over 0.5–2 px); the near field goes over all;
//                  a near pixel is the near field plus the part 1 − t of its light kept sharp, over
//                  the colour behind it — its light counted once (the near field over its whole
//                  sharp colour made a thin near bar 2.8× as bright as without depth of field)

#include "lib/fullscreen.wgsl"
#include "lib/postfx.wgsl"

const GOLDEN_ANGLE: f32 = 2.39996323;
const HALF_TURN: f32 = 3.14159265;
const IN_FOCUS: f32 = 0.5;  // |CoC| (px) below which a pixel is sharp
const TILE: i32 = 8;  // half-res pixels per side of a dof.tiles texel (scale 1/16 of the frame)
const MIN_GATHER: f32 = 1.0;  // the smallest gather radius (half-res px): the first taps a pixel out

@group(0) @binding(0) var t_a: texture_2d<f32>;   // downsample: hdr; gather: dof.half; composite: hdr
@group(0) @binding(1) var t_coc: texture_2d<f32>; // dof.coc (downsample, composite)
@group(0) @binding(2) var t_far: texture_2d<f32>;
@group(0) @binding(3) var t_near: texture_2d<f32>;
@group(0) @binding(4) var s_linear: sampler;
@group(0) @binding(5) var<uniform> u_dof: DofParams;
@group(0) @binding(6) var t_behind: texture_2d<f32>;  // composite: dof.behind
@group(0) @binding(7) var t_reach: texture_2d<f32>;   // downsample, gather: dof.reach (1 × 1; adaptive_radius)

// The gather's disk radius (half-res px): the kernel radius R (max_coc_px/4), or with option
// adaptive_radius the frame's widest blur radius `reach` + ½ (every weight of fs_gather is 0 past a
// sample's blur + ½, so the taps need go no further), within [MIN_GATHER, R]. Over a disk of R a
// blur of a few pixels meets only the disk's innermost taps: a near edge's 10–90 % ramp is 4.7–4.8 px
// for every CoC from 3.3 to 6.5 px (f/8 to f/4) and 8 px from 9 to 13; over the frame's disk it grows
// with every stop. One radius for the frame: the downsample divides a near block's coverage by the
// one the gather gives a uniform field over the same disk — exact. Off by default: the disk then
// follows the frame's content, and a wide blur entering the frame (a near object at its edge)
// changes how small blurs elsewhere look (a 1-px near bar's peak jumped 19–65 %, found in review)
// — for stills, not animation. (Tried: a radius per 16-px tile, the widest blur within reach of it
// — no pops far from a wide blur, but the coverage, taken at the block's tile, was wrong for the
// pixels of a tile with another radius: a thin bar beside the edge of a wide black near blur
// gained 31–85 % of its light and showed a seam at the tile border, found in review.)
fn gather_radius(reach: f32) -> f32 {
    return select(u_dof.zone.w, clamp(reach + 0.5, min(MIN_GATHER, u_dof.zone.w), u_dof.zone.w), adaptive());
}

// option adaptive_radius: the frame's disk, and the taps in crosses (gather_tap)
fn adaptive() -> bool {
    return u_dof.gather.x > 0.5;
}

// A near block's a (dof.half is rgba32float): −(1 + c + 4096·k), an integer below 2²⁴ (exact in
// f32): c = |CoC| in 1/16 px (12 bits, < 256 px), k = log₂ q in 1/128 steps from 2⁻²⁴ (12 bits, q up
// to 2⁸) — q the part of the block's area whose light its blur spreads (Σ over its near pixels of
// near_spread(their CoC), / 4) divided by the coverage the gather gives a uniform field of that
// blur (the spread table: up to 1/213 where few taps sample a small blur). Its log keeps 0.3 %
// over that range, which a linear code shared with the CoC could not (the CoC lost its precision).
// It stays ≤ −1, so a near block is a < −IN_FOCUS (an in-focus block's a is kept above −IN_FOCUS).
fn near_encode(coc: f32, q: f32) -> f32 {
    let c = near_coc_code(coc);
    let k = u32(clamp(round((log2(max(q, 1e-30)) + 24.0) * 128.0), 0.0, 4095.0));
    return -f32(1u + c + 4096u * k);
}

// |CoC| of a near CoC in 1/16 px, as near_encode stores it (the gather decodes it, and the
// downsample's coverage takes the same)
fn near_coc_code(coc: f32) -> u32 {
    return u32(round(clamp(-coc, 0.0, 255.9) * 16.0));
}

// (|CoC|, q) of a near block's a
fn near_decode(a: f32) -> vec2f {
    let code = u32(-a) - 1u;
    return vec2f(f32(code & 4095u) * 0.0625, exp2(f32(code >> 12u) * (1.0 / 128.0) - 24.0));
}

// The part of a near pixel's light its blur spreads (the rest the composite keeps sharp): 0 at
// a CoC of ½ px, all of it from 2 px — and none while the gather reaches at most half a half-res
// texel (max_coc_px ≤ 2): every tap then lands on the block itself, nothing estimates what the near
// pixel hides, and the spread light came back on top of the pixel's own (a 1-px bar at max_coc_px 2
// had 1.49× its light: found in review)
fn near_spread(coc_px: f32) -> f32 {
    return select(0.0, smoothstep(IN_FOCUS, 2.0, coc_px), u_dof.zone.w > 0.5);
}

// The gather's taps, two patterns (gather_tap: sample i's radius, angle and weight):
//
// Pairs (the fixed disk, default): point-symmetric pairs (tap 2k at angle k·golden angle, tap
// 2k + 1 opposite it), pair k at R·√((2k + ½)/taps) — the first pair a pixel out at the default
// radius, so the smallest blurs keep their taps; the first pair taken as a cross of four half taps
// (samples taps and taps + 1 its ±y half) and an odd count's last tap, which has no partner, as two
// half taps opposite each other (sample taps + 2). Symmetric, a blur that only the first taps reach
// stays centred and round: one tap at a time, a CoC of 2–8 px had reached only tap 0 at (+1, 0),
// moved the blurred image 0.3–1.6 px to the left and barely blurred it along y; alone, the odd
// count's last tap had moved a wide blur up to 7 px (found in review). (Tried: the pattern turned
// 90° on every other pixel was round too, but drew a dotted outline along blurred silhouettes; a
// second pair at a right angle to the first took a third of the x spread from wide blurs.)
//
// Crosses (adaptive_radius, where the disk shrinks to the blurs and many taps reach a small one):
// tap i in quad k = ⌊i/4⌋ at angle k·golden angle + (i mod 4)·90°, radius R·√((4k + 2)/taps) (the
// middle of the quad's share of the disk's area; the first quad at R·√(½/taps)), a count that is
// not a multiple of 4 ending with a quad of part weight at the middle of its share (the m = taps mod
// 4 taps': √((4k + m/2)/taps)). Rotating a rounded offset by 90° rotates its texel, so every blur —
// however few taps reach it, however small the disk — is as wide along y as along x: the pairs were
// 0.05–0.12 px wider one way than the other over a disk of a few pixels. The pairs stay the
// default: over the fixed disk their 16 radii (at 32 taps) sample a wide blur finer than 8 (a thin
// near bar's blurred peak was 1 % higher with crosses).
struct Tap {
    r: f32,
    angle: f32,
    part: f32,  // the sample's share of a tap
};

fn pair_radius(i: u32, taps: u32, radius: f32) -> f32 {
    return radius * sqrt((f32(2u * (i / 2u)) + 0.5) / f32(taps));
}

fn pair_angle(i: u32) -> f32 {
    return f32(i / 2u) * GOLDEN_ANGLE + f32(i & 1u) * HALF_TURN;
}



// the samples fs_gather takes: taps + 2 (+ 3 for an odd count) pairs' samples, or the taps rounded
// up to whole quads
fn gather_samples(taps: u32) -> u32 {
    return select(taps + select(2u, 3u, (taps & 1u) == 1u), 4u * ((taps + 3u) / 4u), adaptive());
}

fn gather_tap(i: u32, taps: u32, radius: f32) -> Tap {
    // crosses
    let k = i / 4u;
    let m = taps % 4u;
    let mid = select(f32(4u * k) + 2.0, f32(4u * k) + 0.5 * f32(m), k == taps / 4u);
    let quad = Tap(radius * sqrt(select(mid, 0.5, k == 0u && taps >= 4u) / f32(taps)),
                   f32(k) * GOLDEN_ANGLE + f32(i & 3u) * (0.5 * HALF_TURN),
                   select(1.0, f32(m) * 0.25, k == taps / 4u));
    // pairs
    let odd = (taps & 1u) == 1u;
    let cross = i >= taps && i < taps + 2u;
    let mate = i == taps + 2u;  // the lone tap's opposite half
    let j = select(select(i, i - taps, cross), taps - 1u, mate);  // the tap whose radius it takes
    let pair = Tap(pair_radius(j, taps, radius),
                   select(select(pair_angle(i), (f32(j) + 0.5) * HALF_TURN, cross), pair_angle(j) + HALF_TURN, mate),
                   select(1.0, 0.5, j < 2u || (odd && j == taps - 1u)));
    let c = adaptive();
    return Tap(select(pair.r, quad.r, c), select(pair.angle, quad.angle, c), select(pair.part, quad.part, c));
}

// The coverage fs_gather gives a pixel inside a uniform near field of blur radius h (half-res
// pixels) gathered over a disk of `radius` — Σ over the taps that reach of
// part·clamp(h − rᵢ + ½, 0, 1)/max(h², ¼) · radius²/taps, plus the centre's min(¼/max(h², ¼), 1)
// (passes/postfx/dof.py spread_coverage, its numpy mirror) — summed exactly, once a block: the
// disk samples a small blur by few taps (a disk of 0.7 px by one tap that stands for the area out
// to 1.4: 1.33), and a table of it, interpolated across the kink where a tap enters, was off by
// up to 24× there
fn spread_coverage(h: f32, radius: f32) -> f32 {
    let taps = u32(u_dof.zone.z);
    let inv = 1.0 / max(h * h, 0.25);
    var sum = 0.0;
    if (adaptive()) {
        // (the radii grow with i: the loop ends at the first tap past the disk, h + ½)
        for (var i = 0u; i < gather_samples(taps); i++) {
            let t = gather_tap(i, taps, radius);
            if (t.r >= h + 0.5) {
                break;
            }
            sum += t.part * clamp(h - t.r + 0.5, 0.0, 1.0);
        }
    } else {
        // the pairs' taps with rᵢ < h + ½ — 2⌊i/2⌋ + ½ < taps·(h + ½)²/radius² — and a pair more
        // (those past the disk add 0); whole taps (the cross's four halves are its first pair's two)
        let x = f32(taps) * (h + 0.5) * (h + 0.5) / max(radius * radius, 1e-12);
        let reach = u32(clamp(ceil(x) + 1.0, 0.0, f32(taps)));
        for (var i = 0u; i < reach; i++) {
            sum += clamp(h - pair_radius(i, taps, radius) + 0.5, 0.0, 1.0);
        }
    }
    return sum * inv * radius * radius / f32(taps) + min(0.25 * inv, 1.0);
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
    var inside: array<bool, 4>;  // at an odd size the last block's second column or row is outside
    var lo = 1e30;
    var hi = -1e30;
    for (var i = 0; i < 4; i++) {
        let q = base + vec2i(i & 1, i >> 1u);
        inside[i] = all(q <= last);
        cols[i] = hdr_sanitize(textureLoad(t_a, min(q, last), 0).rgb);
        cocs[i] = textureLoad(t_coc, min(q, last), 0).r;
        lo = min(lo, cocs[i]);
        hi = max(hi, cocs[i]);
    }
    let near = lo < -IN_FOCUS;
    let far = hi > IN_FOCUS;
    var sum = vec3f(0.0);
    var n = 0.0;
    for (var i = 0; i < 4; i++) {
        // a near block takes its near pixels' colour, each weighted by the part of its light that
        // spreads; a far block its far pixels', each weighted by the part the composite blends to
        // the far field, smoothstep(½, 2, CoC) (so a sharp pixel's colour never enters a blurred
        // field, and the light a barely blurred one keeps sharp does not come back in the blur
        // beside it: a 6-px emitter at +1.15 px before a wider-blurred background had 1.11× its
        // light, found this session); an in-focus block all four
        let take = select(select(true, cocs[i] > IN_FOCUS, far), cocs[i] < -IN_FOCUS, near);
        let w = select(0.0, select(select(1.0, smoothstep(IN_FOCUS, 2.0, cocs[i]), far), near_spread(-cocs[i]), near), take && inside[i]);
        sum += cols[i] * w;
        n += w;
    }
    // an in-focus block's CoC joins no field: kept above −IN_FOCUS so only near blocks reach it
    let radius = gather_radius(textureLoad(t_reach, vec2i(0), 0).r);  // the gather's
    // (once a block, not once a tap; at the CoC the gather decodes, in 1/16 px: a tap's weight
    // changes by the CoC's change/4, and at the unrounded CoC a blur of −1.02 px that two taps
    // just reached lost 3.3 % of its spread light)
    let coc_q = f32(near_coc_code(lo)) * 0.0625;
    let q = n * 0.25 / select(1.0, spread_coverage(coc_q * 0.25, radius), near);
    let a = select(select(max(hi, -0.25), hi, far), near_encode(lo, q), near);
    // (n > 0 from any weight at all: a floor on it darkened blocks whose far pixels are all within
    // 0.5005 px of focus, weights ~1e-7 — found in review)
    return vec4f(select(vec3f(0.0), sum / n, n > 0.0), a);
}

@fragment
fn fs_tile_max(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    // the tile's 2·TILE × 2·TILE full-res pixels: its blocks' blur radius is one of their |CoC|/4
    let last = vec2i(textureDimensions(t_coc)) - 1;
    let base = vec2i(frag.xy) * (2 * TILE);
    var m = 0.0;
    for (var y = 0; y < 2 * TILE; y++) {
        for (var x = 0; x < 2 * TILE; x++) {
            m = max(m, abs(textureLoad(t_coc, min(base + vec2i(x, y), last), 0).r));
        }
    }
    // (a CoC within ½ px of focus joins no field)
    return vec4f(select(0.0, m * 0.25, m > IN_FOCUS), 0.0, 0.0, 1.0);
}

@fragment
fn fs_reach(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    // one texel: the widest over every tile (80 × 45 of them at 1280×720)
    let n = vec2i(textureDimensions(t_a));
    var m = 0.0;
    for (var y = 0; y < n.y; y++) {
        for (var x = 0; x < n.x; x++) {
            m = max(m, textureLoad(t_a, vec2i(x, y), 0).r);
        }
    }
    return vec4f(m, 0.0, 0.0, 1.0);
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
    let radius = gather_radius(textureLoad(t_reach, vec2i(0), 0).r);
    let tap_area = radius * radius / f32(taps);  // a tap's share of the disk's area, / π (half-res px²)
    var far_sum = vec3f(0.0);
    var far_w = 0.0;
    var near_sum = vec3f(0.0);
    var near_w = 0.0;  // in units of the taps' weights (the centre's share divided by tap_area)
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
    if (centre.a < -IN_FOCUS) {
        let d = near_decode(centre.a);
        let h = d.x * 0.25;
        let w = min(0.25 / max(h * h, 0.25), 1.0) * d.y / tap_area;
        near_sum += centre.rgb * w;
        near_w += w;
    } else {
        behind_sum += centre.rgb;
        behind_n += 1.0;
    }
    for (var i = 0u; i < gather_samples(taps); i++) {
        let tap = gather_tap(i, taps, radius);
        let r = tap.r;
        let a = tap.angle;
        let part = tap.part;
        let q = p + vec2i(round(vec2f(cos(a), sin(a)) * r));
        let s = textureLoad(t_a, clamp(q, vec2i(0), last), 0);
        // a tap outside the frame sees the frame's edge there: what the frame cuts goes on past it
        // (a near object cut by the frame's edge spreads the light of its unseen part into the
        // frame, as through a lens). (Before, such a tap saw nothing: a near bar running off the
        // top of the frame lost half its coverage at the edge and showed the sky behind it through
        // its last rows — 208 grey levels instead of 69, found in a journey; the tap had been
        // made to see nothing because, clamped, it counts the edge's light again — right for what
        // the frame cuts, more than the frame's own light for what ends exactly at its edge.)
        // no branches (a CPU rasteriser runs both sides of each): the field's weights as factors
        let is_near = s.a < -IN_FOCUS;
        let d = near_decode(min(s.a, -1.0));  // (a far or in-focus sample: decoded for nothing)
        let h = select(s.a, d.x, is_near) * 0.25;  // the sample's blur radius in half-res pixels
        let w = clamp(h - r + 0.5, 0.0, 1.0) / max(h * h, 0.25) * part;
        let w_far = select(0.0, w, s.a > IN_FOCUS);
        // a near sample: the part of its block whose light spreads (with the table that makes a
        // uniform field's coverage 1 whatever its blur)
        let w_near = select(0.0, w * d.y, is_near);
        far_sum += s.rgb * w_far;
        far_w += w_far;
        near_sum += s.rgb * w_near;
        near_w += w_near;
        // (weights falling to 0 at the disk's edge: a tap that changes side as the disk moves by a
        // pixel changes the estimate a little, not by a whole tap's share)
        let b = select(1.0, 0.0, is_near) * (1.0 - r / (radius + 1.0)) * part;
        behind_sum += s.rgb * b;
        behind_n += b;
    }
    var out: GatherOut;
    out.far = select(vec4f(0.0), vec4f(far_sum / far_w, 1.0), far_w > 0.0);
    // coverage: Σ over the taps of (the sample's density 1/(π h²)) × (the tap's area π R²/taps),
    // plus the centre's own share; the colour is the mean over the same weights
    let cover = near_w * tap_area;
    let alpha = min(cover, 1.0);
    out.near = select(vec4f(0.0), vec4f(near_sum / near_w * alpha, alpha), cover > 0.0);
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
    }
    let near = textureSampleLevel(t_near, s_linear, uv, 0.0);
    if (coc < -IN_FOCUS) {
        // a near pixel: the part t of its light that its blur spreads is in the near field, the
        // rest stays sharp here, as part of the near layer (covering 1 − t of the pixel); under the
        // layer lies what it hides, estimated from the pixels around that are not near
        let t = near_spread(-coc);
        let behind = textureSampleLevel(t_behind, s_linear, uv, 0.0);
        let hidden = select(sharp, behind.rgb / max(behind.a, 1e-6), behind.a > 0.0);
        let cover = min(near.a + (1.0 - t), 1.0);
        c = near.rgb + sharp * (1.0 - t) + hidden * (1.0 - cover);
    } else if (near.a > 0.0) {
        c = c * (1.0 - near.a) + near.rgb;
    }
    return vec4f(hdr_sanitize(c), 1.0);
}
