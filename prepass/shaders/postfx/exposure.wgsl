// postfx/exposure.wgsl — auto-exposure: meter the log-average scene luminance with a compute
// reduction, adapt the EV100 towards it, and scale the pre-exposed HDR image by
// exposure(EV100) / pre-exposure.
//
//   cs_reduce  one 16×16 workgroup per 64×64 tile: Σ log2(L) and the count of metered pixels
//              (L = lum(pixel) / pre-exposure, absolute cd/m²; pixels below min_luminance are
//              not metered) → partials[tile]
//   cs_adapt   one workgroup: sums the partials, EV_target = clamp(log2(L_avg·100/12.5)),
//              EV ← EV + (EV_target − EV)·(1 − e^(−dt·speed)) (a jump on the first frame or a reset),
//              held where |EV_target − EV| ≤ SETTLED_EV,
//              correction = 1/(1.2·2^(EV − compensation)) / pre-exposure → state
//   fs_apply   hdr·correction → exposure.hdr

#include "lib/fullscreen.wgsl"
#include "lib/color.wgsl"
#include "lib/postfx.wgsl"

struct Meter {
    p0: vec4f,    // pre-exposure, min luminance (cd/m²), min EV100, max EV100
    p1: vec4f,    // dt (s), speed (1/s), compensation (EV), reset (1: jump to the target)
    size: vec4u,  // width, height, tiles in x, tiles in total
    p2: vec4f,    // the settings' EV100 (what a first frame that meters nothing holds), unused ×3
};

struct State {
    ev100: f32,         // adapted EV100
    valid: f32,         // 1 once a frame was metered
    average: f32,       // log-average luminance (cd/m²) of this frame
    count: f32,         // metered pixels
    correction: f32,    // the factor fs_apply multiplies by
    target_ev100: f32,  // this frame's EV100 before adaptation
    pad0: f32,
    pad1: f32,
};

// Within this many EV of its target the adapted EV holds (2⁻¹⁰ EV: 0.07 % of brightness, under a fifth
// of an 8-bit step). The meter reads targets stored at the last frame's pre-exposure, so the target of a
// still shot moves by ~10⁻⁴ EV with each EV it is written at: without the band the EV followed it round
// for good and ~5 % of the pixels flickered by 1/255 every frame (found in a sequence journey).
const SETTLED_EV: f32 = 0.0009765625;

@group(0) @binding(0) var t_hdr: texture_2d<f32>;
@group(0) @binding(1) var<uniform> u_meter: Meter;
@group(0) @binding(2) var<storage, read_write> partials: array<vec2f>;
@group(0) @binding(3) var<storage, read_write> state: State;
@group(0) @binding(4) var<storage, read> state_in: State;

var<workgroup> wg_sum: array<f32, 256>;
var<workgroup> wg_count: array<f32, 256>;

fn reduce_workgroup(li: u32) {
    workgroupBarrier();
    for (var stride = 128u; stride > 0u; stride = stride >> 1u) {
        if (li < stride) {
            wg_sum[li] += wg_sum[li + stride];
            wg_count[li] += wg_count[li + stride];
        }
        workgroupBarrier();
    }
}

@compute @workgroup_size(16, 16)
fn cs_reduce(@builtin(local_invocation_id) lid: vec3u, @builtin(local_invocation_index) li: u32,
             @builtin(workgroup_id) wid: vec3u) {
    // each invocation meters a 4×4 block: one workgroup per 64×64 tile
    var s = 0.0;
    var n = 0.0;
    let origin = wid.xy * 64u + lid.xy * 4u;
    for (var j = 0u; j < 16u; j++) {
        let q = origin + vec2u(j & 3u, j >> 2u);
        if (q.x < u_meter.size.x && q.y < u_meter.size.y) {
            let lum = luminance(hdr_sanitize(textureLoad(t_hdr, vec2i(q), 0).rgb)) / u_meter.p0.x;
            if (lum > u_meter.p0.y) {
                s += log2(lum);
                n += 1.0;
            }
        }
    }
    wg_sum[li] = s;
    wg_count[li] = n;
    reduce_workgroup(li);
    if (li == 0u) {
        partials[wid.y * u_meter.size.z + wid.x] = vec2f(wg_sum[0], wg_count[0]);
    }
}

@compute @workgroup_size(256)
fn cs_adapt(@builtin(local_invocation_index) li: u32) {
    var s = 0.0;
    var n = 0.0;
    for (var i = li; i < u_meter.size.w; i += 256u) {
        let p = partials[i];
        s += p.x;
        n += p.y;
    }
    wg_sum[li] = s;
    wg_count[li] = n;
    reduce_workgroup(li);
    if (li == 0u) {
        let pre = u_meter.p0.x;
        let count = wg_count[0];
        // nothing metered (a black frame): hold the current EV (the camera's on the first frame and
        // after a reset: a cut that opens on black must not keep the last shot's EV, found in review)
        let held = select(u_meter.p2.x, state.ev100, state.valid > 0.5 && u_meter.p1.w < 0.5);
        let log_avg = wg_sum[0] / max(count, 1.0);
        let target_ev = select(held, clamp(log_avg + log2(100.0 / 12.5), u_meter.p0.z, u_meter.p0.w), count > 0.0);
        var ev = target_ev;
        if (state.valid > 0.5 && u_meter.p1.w < 0.5) {
            let step = (target_ev - state.ev100) * (1.0 - exp(-u_meter.p1.x * u_meter.p1.y));
            ev = select(state.ev100 + step, state.ev100, abs(target_ev - state.ev100) <= SETTLED_EV);
        }
        state.ev100 = ev;
        state.valid = 1.0;
        state.average = select(0.0, exp2(log_avg), count > 0.0);
        state.count = count;
        state.target_ev100 = target_ev;
        state.correction = 1.0 / (1.2 * exp2(ev - u_meter.p1.z)) / pre;
    }
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

@fragment
fn fs_apply(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let c = hdr_sanitize(textureLoad(t_hdr, vec2i(frag.xy), 0).rgb);
    return vec4f(hdr_sanitize(c * state_in.correction), 1.0);
}
