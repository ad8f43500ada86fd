// passes/occlusion.wgsl — two-phase GPU occlusion culling of the geometry pass (Haar & Aaltonen,
// "GPU-Driven Rendering Pipelines", SIGGRAPH 2015), for passes/occlusion.py.
//
// Per frame, over the instance slots the render queue sorted (slot k = object slots[k].x, in draw
// run slots[k].y):
//   cs_split     phase 1 = the objects that were visible last frame: their slots are appended to
//                their run's phase-1 list (remap[first + i]) and indirect instance count;
//   (geometry pass, phase 1 draws)
//   cs_hzb_depth, cs_hzb_down
//                a min-depth pyramid of that depth (reverse-Z: min = farthest), levels packed in
//                one storage buffer (a mipmapped texture read with a per-invocation level gave
//                wrong texels on llvmpipe, culling visible objects): level 0 is half
//                the viewport (rounded up), texel (i, j) of level L the min of the 2×2 texels
//                under it (the last one of a row also the odd remainder), so it covers pixels
//                [2^(L+1)·i, 2^(L+1)·(i+1)) × … and the last texels the rest of the screen;
//   cs_cull      each object's bounding sphere against the pyramid: visible unless its nearest
//                depth is farther than every depth in the pyramid texels under its screen
//                rectangle. Visible objects not drawn in phase 1 go to the phase-2 lists;
//                visibility[object] becomes this frame's answer (next frame's phase 1);
//   (geometry pass, phase 2 draws; later passes draw both phases)
// The test is conservative — a visible object is never culled: phase-1 depth only gets nearer
// as phase 2 adds geometry — so the image is exactly that of drawing everything.
//
// Indirect records (5 u32: index count, instance count, first index, base vertex, first
// instance), phase-major: record r is run r's phase 1, R + r its phase 2 (R runs), so the runs
// of one pipeline and texture set are one multi-draw per phase (common.draw_meshes); the CPU
// writes them each frame with instance count 0 and first instance = the run's first slot (phase
// 1) or n + first slot (phase 2), which index `remap` (2n entries) in the vertex shader.

#include "lib/view.wgsl"

struct OcclusionParams {
    counts: vec4u,  // slots n, runs, pyramid levels, 0
    size: vec4u,    // viewport width, height; pyramid level-0 width, height
    levels: array<vec4u, 16>,  // per level: offset in `pyramid`, width, height, 0
};

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var<uniform> params: OcclusionParams;
@group(0) @binding(2) var<storage, read> slots: array<vec2u>;         // object, run
@group(0) @binding(3) var<storage, read> spheres: array<vec4f>;       // view-space centre, radius
@group(0) @binding(4) var<storage, read> runs: array<vec2u>;          // first slot, count
@group(0) @binding(5) var<storage, read_write> visibility: array<u32>;  // per object, across frames
@group(0) @binding(6) var<storage, read_write> args: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> remap: array<u32>;
@group(0) @binding(8) var<storage, read> pyramid: array<f32>;

fn append(slot: u32, run: u32, phase: u32) {
    let rec = (phase * params.counts.y + run) * 5u;  // phase-major (see the header)
    let i = atomicAdd(&args[rec + 1u], 1u);
    remap[phase * params.counts.x + runs[run].x + i] = slot;
}

// The slot of an invocation of the per-slot dispatches: their grids are rows of workgroups (a
// dispatch dimension holds at most the device's limit, 65535 by default, of 64 slots each).
fn slot_index(wg: vec3u, groups: vec3u, li: u32) -> u32 {
    return (wg.y * groups.x + wg.x) * 64u + li;
}

@compute @workgroup_size(64, 1, 1)
fn cs_split(@builtin(workgroup_id) wg: vec3u, @builtin(num_workgroups) groups: vec3u,
            @builtin(local_invocation_index) li: u32) {
    let k = slot_index(wg, groups, li);
    if (k >= params.counts.x) {
        return;
    }
    let s = slots[k];
    if (visibility[s.x] != 0u) {
        append(k, s.y, 0u);
    }
}

// The projected screen rectangle (pixels, y down) and nearest reverse-Z depth of a view-space
// sphere, from the 8 corners of its view-space box; `ok` false when the box reaches the camera
// plane (then it cannot be tested: visible).
struct Footprint {
    lo: vec2f,
    hi: vec2f,
    depth: f32,
    ok: bool,
};

fn footprint(sphere: vec4f) -> Footprint {
    var f: Footprint;
    f.lo = vec2f(3.0e38);
    f.hi = vec2f(-3.0e38);
    f.depth = 0.0;
    f.ok = true;
    let near = u_view.background.a;
    for (var i = 0u; i < 8u; i++) {
        let corner = sphere.xyz + sphere.w * vec3f(select(-1.0, 1.0, (i & 1u) != 0u), select(-1.0, 1.0, (i & 2u) != 0u),
                                                     select(-1.0, 1.0, (i & 4u) != 0u));
        let clip = u_view.proj * vec4f(corner, 1.0);
        if (clip.w <= near * 0.5) {
            f.ok = false;
        }
        let ndc = clip.xyz / max(clip.w, 1e-30);
        let px = vec2f((ndc.x * 0.5 + 0.5), (0.5 - ndc.y * 0.5)) * vec2f(params.size.xy);
        f.lo = min(f.lo, px);
        f.hi = max(f.hi, px);
        f.depth = max(f.depth, ndc.z);
    }
    return f;
}

@compute @workgroup_size(64, 1, 1)
fn cs_cull(@builtin(workgroup_id) wg: vec3u, @builtin(num_workgroups) groups: vec3u,
           @builtin(local_invocation_index) li: u32) {
    let k = slot_index(wg, groups, li);
    if (k >= params.counts.x) {
        return;
    }
    let s = slots[k];
    let f = footprint(spheres[k]);
    var visible = true;
    let size = vec2f(params.size.xy);
    if (f.ok) {
        let lo = clamp(f.lo, vec2f(0.0), size - 1.0);
        let hi = clamp(f.hi, vec2f(0.0), size - 1.0);
        if (f.hi.x < 0.0 || f.hi.y < 0.0 || f.lo.x > size.x || f.lo.y > size.y) {
            visible = false;  // off screen (the frustum cull's spheres are looser than its planes)
        } else {
            // the level whose texels (2^(L+1) pixels wide) are at least half the rectangle: it spans
            // at most 3 of them per axis (finer levels test tighter; 9 loads at most)
            let extent = max(hi.x - lo.x, hi.y - lo.y) + 1.0;
            let level = min(u32(max(ceil(log2(extent)) - 2.0, 0.0)), params.counts.z - 1u);
            let texel = f32(1u << (level + 1u));
            let info = params.levels[level];
            let dims = vec2i(info.yz);
            let a = min(vec2i(floor(lo / texel)), dims - 1);
            let b = min(vec2i(floor(hi / texel)), dims - 1);
            var far = 3.0e38;
            for (var y = a.y; y <= b.y; y++) {
                for (var x = a.x; x <= b.x; x++) {
                    far = min(far, pyramid[info.x + u32(y * dims.x + x)]);
                }
            }
            visible = f.depth >= far;
        }
    }
    let was = visibility[s.x] != 0u;
    visibility[s.x] = select(0u, 1u, visible);
    if (visible && !was) {
        append(k, s.y, 1u);
    }
}

// -- the min-depth pyramid ----------------------------------------------------------------------
// (group 0 too, bindings of their own: the pyramid entry points use only these)
@group(0) @binding(9) var t_depth: texture_depth_2d;
@group(0) @binding(10) var<storage, read_write> pyramid_rw: array<f32>;
@group(0) @binding(11) var<uniform> u_level: vec4u;  // the level this dispatch writes
@group(0) @binding(12) var<uniform> u_params: OcclusionParams;

@compute @workgroup_size(8, 8, 1)
fn cs_hzb_depth(@builtin(global_invocation_id) gid: vec3u) {
    let info = u_params.levels[0];
    if (any(gid.xy >= info.yz)) {
        return;
    }
    let last = vec2i(textureDimensions(t_depth)) - 1;
    let p = vec2i(gid.xy) * 2;
    let d = min(min(textureLoad(t_depth, min(p, last), 0), textureLoad(t_depth, min(p + vec2i(1, 0), last), 0)),
                min(textureLoad(t_depth, min(p + vec2i(0, 1), last), 0), textureLoad(t_depth, min(p + vec2i(1, 1), last), 0)));
    pyramid_rw[info.x + gid.y * info.y + gid.x] = d;
}

// Level sizes round down, so the last texel of a level also takes the odd last row or column
// of the level above: every pixel stays under some texel of every level.
@compute @workgroup_size(8, 8, 1)
fn cs_hzb_down(@builtin(global_invocation_id) gid: vec3u) {
    let info = u_params.levels[u_level.x];
    let prev = u_params.levels[u_level.x - 1u];
    if (any(gid.xy >= info.yz)) {
        return;
    }
    let src = vec2i(prev.yz);
    let a = vec2i(gid.xy) * 2;
    let b = select(min(a + 1, src - 1), src - 1, gid.xy == info.yz - 1u);
    var d = 3.0e38;
    for (var y = a.y; y <= b.y; y++) {
        for (var x = a.x; x <= b.x; x++) {
            d = min(d, pyramid_rw[prev.x + u32(y * src.x + x)]);
        }
    }
    pyramid_rw[info.x + gid.y * info.y + gid.x] = d;
}
