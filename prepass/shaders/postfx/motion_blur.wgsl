// postfx/motion_blur.wgsl — motion blur from per-pixel velocity.
//
//   vs_velocity/fs_velocity  every object again, with this frame's and the previous frame's
//                            transforms (previous model matrices in draw order, the previous
//                            view-projection) and, for skinned vertices (the first taps.y of the
//                            vertex buffer, passes/skinning.py), the previous frame's skinned
//                            position: velocity = screen position now − then, in pixels
//                            (x right, y down), into motion.velocity; own depth test. Also
//                            motion.pack: the depth, the blur length |b| and b (below)
//   vs_main/fs_background    where no object was drawn (depth still 0: infinitely far), the camera's
//                            motion alone: the pixel's clip position reprojected into the previous frame
//   *_ms, fs_resolve_ms      under the renderer's MSAA the same draw multisampled (velocity only, into
//                            motion.velocity_msaa, tested against motion.depth_msaa), then per
//                            pixel its nearest sample's velocity and depth into motion.velocity,
//                            motion.pack and motion.depth: a silhouette pixel, whose resolved colour
//                            holds part of the surface in front, moves with that surface
//   fs_camera                when no object moved (the usual case): every pixel's velocity from the
//                            renderer's depth and the camera's motion alone — one full-screen pass
//                            instead of drawing the scene again (fs_camera_ms: from a multisampled
//                            depth, its nearest sample)
//   fs_tile_max              per TILE×TILE tile: the longest blur vector b and the nearest depth
//                            (the largest reverse-Z) of its pixels, into motion.tiles
//   fs_neighbor_max          per tile, the same over the tiles within taps.z tiles of it (every
//                            pixel a blur of at most max_blur can reach), into motion.neighbors
//   fs_blur                  the reconstruction (after McGuire et al. 2012), per pixel X
//                            (docs/postfx-motion-blur.md). Blur vector b = velocity × shutter ×
//                            frame rate (the fraction of the frame interval the shutter is open),
//                            clamped to max_blur. Lines of taps, one per pixel of the major axis:
//                            X's own b for the own layer, b_N (the neighbourhood's longest) over
//                            |b_N| + 1 px for the foreground; one line for both where X is still
//                            or the two are within ~2.6°.
//                            own layer — the box average over X's own [−b/2, b/2], each tap
//                            weighted by 1 − motion_in_front (a nearer surface hides nothing at X
//                            here: it belongs to the foreground layer);
//                            foreground layer — a surface Y in front of X that its own blur spreads
//                            over X covers it for motion_reach(dist, |b_Y|/2)/|b_Y| of the shutter
//                            per pixel of its motion (front_weight: along Y's own motion); the
//                            coverage α of those taps (at most 1) goes
//                            over the own layer: out = α·foreground + (1 − α)·own.
//                            |b_N| < ½ px (nothing within reach moves): the pixel unchanged.

#include "lib/fullscreen.wgsl"
#include "lib/instance.wgsl"
#include "materials/texture_set.wgsl"
#include "lib/postfx.wgsl"

struct Motion {
    view_proj: mat4x4f,       // this frame's world → clip
    prev_view_proj: mat4x4f,  // the previous frame's
    reproject: mat4x4f,       // prev_view_proj · inverse(view_proj): clip now → clip then
    params: vec4f,            // width, height, blur scale (shutter × frame rate), max blur (px)
    taps: vec4u,              // samples, skinned vertices, neighbourhood radius (tiles), 0
};

const TILE: i32 = 16;         // tile size of motion.tiles / motion.neighbors (prepass/passes/postfx/motion_blur.py)
const FRONT_SOFT: f32 = 0.02; // motion_in_front: a sample 2 % nearer starts to count as in front, 4 % fully

@group(0) @binding(0) var<uniform> u_motion: Motion;
@group(0) @binding(1) var<storage, read> instances: array<Instance>;
@group(0) @binding(2) var<storage, read> prev_models: array<mat4x4f>;
@group(0) @binding(6) var<storage, read> velocity_remap: array<u32>;  // instance index → slot
@group(0) @binding(7) var<storage, read> prev_skinned: array<vec4f>;  // skinned vertex → last frame's position
@group(0) @binding(3) var t_hdr: texture_2d<f32>;
@group(0) @binding(6) var t_depth: texture_depth_2d;
@group(0) @binding(11) var t_depth_ms: texture_depth_multisampled_2d;  // fs_camera_ms, fs_resolve_ms
@group(0) @binding(12) var t_velocity_ms: texture_multisampled_2d<f32>;  // fs_resolve_ms (motion.velocity_msaa)
@group(0) @binding(8) var t_tiles: texture_2d<f32>;      // fs_neighbor_max's input (motion.tiles)
@group(0) @binding(9) var t_neighbors: texture_2d<f32>;  // fs_blur's (motion.neighbors)
@group(0) @binding(10) var t_pack: texture_2d<f32>;      // motion.pack: depth, |b|, b

struct VelocityOut {
    @builtin(position) clip: vec4f,
    @location(0) current: vec4f,
    @location(1) previous: vec4f,
    @location(2) uv0: vec2f,  // for the alpha test of masked materials (fs_velocity_masked)
    @location(3) uv1: vec2f,
    @location(4) alpha: f32,  // the vertex colour's alpha − 1 (the base texel's × 1 + this)
};

// Pixels moved between the previous and this frame's clip positions; 0 if either is behind the eye.
fn screen_velocity(current: vec4f, previous: vec4f) -> vec2f {
    if (current.w <= 0.0 || previous.w <= 0.0) {
        return vec2f(0.0);
    }
    let d = current.xy / current.w - previous.xy / previous.w;
    return d * vec2f(0.5, -0.5) * u_motion.params.xy;
}

@vertex
fn vs_velocity(v: VertexIn, @builtin(instance_index) ii: u32, @builtin(vertex_index) vi: u32) -> VelocityOut {
    let slot = velocity_remap[ii];  // as materials/standard.wgsl: identity or the occlusion lists
    let p = vec4f(v.position, 1.0);
    // vertex_index includes the draw's base vertex: the vertex's place in the whole buffer
    let then = select(p, vec4f(prev_skinned[min(vi, arrayLength(&prev_skinned) - 1u)].xyz, 1.0), vi < u_motion.taps.y);
    var out: VelocityOut;
    out.current = u_motion.view_proj * (instances[slot].model * p);
    out.previous = u_motion.prev_view_proj * (prev_models[slot] * then);
    out.clip = out.current;
    out.uv0 = v.uv;
    out.uv1 = v.uv1;
    out.alpha = v.color.a - 1.0;
    return out;
}

// The velocity passes write motion.velocity and motion.pack: the pixel's reverse-Z depth, the
// length of its blur vector and the vector (from the fp32 velocity: within fp16 rounding of the
// stored one's), all that a tap of fs_blur needs of a sample, in one texel.
struct MotionOut {
    @location(0) velocity: vec4f,
    @location(1) pack: vec4f,
};

fn motion_out(velocity: vec2f, depth: f32) -> MotionOut {
    let v = clamp(velocity, vec2f(-HDR_MAX), vec2f(HDR_MAX));  // finite in fp16 too, as the pack
    let b = blur_vector(v);
    return MotionOut(vec4f(v, 0.0, 1.0), vec4f(depth, length(b), b));
}

@fragment
fn fs_velocity(in: VelocityOut) -> MotionOut {
    return motion_out(screen_velocity(in.current, in.previous), in.clip.z);
}

// Objects with a masked material: their cut-out texels leave the velocity of what is behind.
fn velocity_cut(in: VelocityOut) -> bool {
    return texset_alpha_cut(textureSample(t_base, s_base, texset_base_uv(in.uv0, in.uv1)).a * (1.0 + in.alpha)
                            + vertex_alpha_slack(in.alpha));
}

@fragment
fn fs_velocity_masked(in: VelocityOut) -> MotionOut {
    if (velocity_cut(in)) {
        discard;
    }
    return motion_out(screen_velocity(in.current, in.previous), in.clip.z);
}

// The multisampled draw (the renderer's MSAA): the velocity alone (an rgba32float pack cannot be
// multisampled); fs_resolve_ms makes the pack from the nearest sample.
@fragment
fn fs_velocity_ms(in: VelocityOut) -> @location(0) vec4f {
    return motion_out(screen_velocity(in.current, in.previous), 0.0).velocity;
}

@fragment
fn fs_velocity_masked_ms(in: VelocityOut) -> @location(0) vec4f {
    if (velocity_cut(in)) {
        discard;
    }
    return motion_out(screen_velocity(in.current, in.previous), 0.0).velocity;
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

struct BackgroundOut {
    @builtin(position) @invariant clip: vec4f,  // depth-tested `equal` against the cleared 0
};

@vertex
fn vs_background(@builtin(vertex_index) vi: u32) -> BackgroundOut {
    return BackgroundOut(fullscreen_position(vi, 0.0));
}

@fragment
fn fs_background(@builtin(position) frag: vec4f) -> MotionOut {
    return background_motion(frag);
}

fn background_motion(frag: vec4f) -> MotionOut {
    let ndc = vec2f(frag.x / u_motion.params.x * 2.0 - 1.0, 1.0 - frag.y / u_motion.params.y * 2.0);
    let current = vec4f(ndc, 0.0, 1.0);  // reverse-Z depth 0: a direction (infinitely far)
    return motion_out(screen_velocity(current, u_motion.reproject * current), 0.0);
}

@fragment
fn fs_background_ms(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    return background_motion(frag).velocity;
}

// Per pixel the multisampled draw's nearest sample (the largest reverse-Z; the first of equals):
// its velocity and depth make motion.velocity, motion.pack and motion.depth, as the
// single-sampled draw writes them.
struct ResolveOut {
    @location(0) velocity: vec4f,
    @location(1) pack: vec4f,
    @builtin(frag_depth) depth: f32,
};

@fragment
fn fs_resolve_ms(@builtin(position) frag: vec4f) -> ResolveOut {
    let p = vec2i(frag.xy);
    let near = nearest_sample(p);
    let m = motion_out(textureLoad(t_velocity_ms, p, near.index).xy, near.depth);
    return ResolveOut(m.velocity, m.pack, near.depth);
}

// The nearest of pixel p's samples in t_depth_ms (the largest reverse-Z; the first of equals).
struct Nearest {
    depth: f32,
    index: i32,
};

fn nearest_sample(p: vec2i) -> Nearest {
    var near = Nearest(textureLoad(t_depth_ms, p, 0), 0);
    for (var i = 1; i < i32(textureNumSamples(t_depth_ms)); i++) {
        let d = textureLoad(t_depth_ms, p, i);
        if (d > near.depth) {
            near = Nearest(d, i);
        }
    }
    return near;
}

@fragment
fn fs_camera(@builtin(position) frag: vec4f) -> MotionOut {
    return camera_motion(frag, textureLoad(t_depth, vec2i(frag.xy), 0));
}

// The same from the renderer's multisampled depth (under MSAA): the pixel's nearest sample, so a
// silhouette pixel moves with the surface in front — whose colour it holds part of — and counts
// as in front of the pixels beside it.
@fragment
fn fs_camera_ms(@builtin(position) frag: vec4f) -> MotionOut {
    return camera_motion(frag, nearest_sample(vec2i(frag.xy)).depth);
}

fn camera_motion(frag: vec4f, depth: f32) -> MotionOut {
    let ndc = vec2f(frag.x / u_motion.params.x * 2.0 - 1.0, 1.0 - frag.y / u_motion.params.y * 2.0);
    let current = vec4f(ndc, depth, 1.0);
    return motion_out(screen_velocity(current, u_motion.reproject * current), depth);
}

// The blur vector of a velocity: × shutter × frame rate, clamped to max_blur px (NaN stays NaN:
// every caller tests its length with a comparison that a NaN fails).
fn blur_vector(velocity: vec2f) -> vec2f {
    let b = velocity * u_motion.params.z;
    let len = length(b);
    return select(b, b * (u_motion.params.w / len), len > u_motion.params.w);
}

fn clamped(p: vec2i) -> vec2i {
    return clamp(p, vec2i(0), vec2i(u_motion.params.xy) - 1);
}

@fragment
fn fs_tile_max(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let origin = vec2i(frag.xy) * TILE;
    let size = vec2i(u_motion.params.xy);
    var best = vec2f(0.0);
    var best2 = 0.0;
    var nearest = 0.0;
    for (var y = 0; y < TILE; y++) {
        for (var x = 0; x < TILE; x++) {
            let p = origin + vec2i(x, y);
            if (all(p < size)) {
                let here = textureLoad(t_pack, p, 0);  // depth, |b|, b
                let l2 = dot(here.zw, here.zw);
                if (l2 > best2) {  // first of equals in row order; a NaN never wins
                    best = here.zw;
                    best2 = l2;
                }
                nearest = max(nearest, here.x);
            }
        }
    }
    return vec4f(best, nearest, 1.0);
}

@fragment
fn fs_neighbor_max(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let t = vec2i(frag.xy);
    let tiles = vec2i(textureDimensions(t_tiles));
    let r = i32(u_motion.taps.z);
    var best = vec2f(0.0);
    var best2 = 0.0;
    var nearest = 0.0;
    for (var dy = -r; dy <= r; dy++) {
        for (var dx = -r; dx <= r; dx++) {
            let q = t + vec2i(dx, dy);
            if (all(q >= vec2i(0)) && all(q < tiles)) {
                let v = textureLoad(t_tiles, q, 0);
                let l2 = dot(v.xy, v.xy);
                if (l2 > best2) {
                    best = v.xy;
                    best2 = l2;
                }
                nearest = max(nearest, v.z);
            }
        }
    }
    return vec4f(best, nearest, 1.0);
}

// Taps along a line through X, one per pixel of its major axis (a horizontal line visits every
// pixel of its row once): tap k (−count … count) at k·stride px along that axis from X, standing
// for stride/major px of the line's length; each tap is the pixel nearest that point of the line.
// stride > 1 only where the line would need more than the option's `samples` taps (a blur
// longer than samples − 2 px).
// extent = the line's half-length along the major axis, in taps.
struct Taps {
    step: vec2f,    // one major-axis pixel along the line (|step| = 1/major)
    extent: f32,
    stride: f32,
    count: i32,
    length: f32,    // px of the line one tap stands for: stride / major
};

fn line_taps(direction: vec2f, half_length: f32) -> Taps {
    let major = max(abs(direction.x), abs(direction.y));
    let e = half_length * major;
    // 2·count + 1 ≤ 2e/stride + 2 taps: at most `samples`
    let stride = max(1.0, ceil(2.0 * e / (f32(u_motion.taps.x) - 2.0)));
    let extent = e / stride;
    return Taps(direction / major, extent, stride, i32(floor(extent + 0.5)), stride / major);
}

// A foreground tap's coverage of X: f (how far in front it is) × its blur's coverage of X's pixel
// per pixel of its motion (motion_reach over 2r, r = half its blur, at least ½ px) × the pixels of
// its motion one tap stands for. Both along the tap's own blur (the line of taps may cross its
// motion at an angle: a surface moving along its edge does not sweep over the pixels beside the
// edge, and a tap stands for its stride projected on that motion); for a still one, the distance
// pixel centre to pixel centre (a still pixel beside X is a pixel away) and the taps' own spacing.
fn front_weight(f: f32, sample: vec4f, q: vec2i, frag: vec2f, t: Taps) -> f32 {
    let d = vec2f(q) + 0.5 - frag;
    let u = sample.zw / max(sample.y, 1e-30);  // its motion's direction
    let moving = sample.y > 1.0 && all(u == u);  // (NaN: still)
    let r = select(0.5, 0.5 * sample.y, moving);
    let dist = select(length(d), abs(dot(d, u)), moving);
    let per_tap = select(t.length, abs(dot(t.step, u)) * t.stride, moving);
    return f * per_tap * motion_reach(dist, r) / (2.0 * r);
}

@fragment
fn fs_blur(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let p = vec2i(frag.xy);
    let c = hdr_sanitize(textureLoad(t_hdr, p, 0).rgb);
    let neighbors = textureLoad(t_neighbors, p / TILE, 0);
    let bn = neighbors.xy;
    let len_n = length(bn);
    if (!(len_n >= 0.5)) {  // nothing within reach moves (also catches a NaN)
        return vec4f(c, 1.0);
    }
    let here = textureLoad(t_pack, p, 0);  // depth, |b|, b
    let depth = here.x;
    let b = here.zw;
    let len = length(b);
    let moving = len >= 0.5;

    // The own layer's taps run along X's own blur; the foreground layer's along b_N, the
    // neighbourhood's longest (what moves fastest near X). Where X is still, or the two are within
    // ~2.6° (cos 0.999), one line serves both. The foreground line spans |b_N| and ½ px more each
    // way: a surface spread over ±r covers pixels up to r + ½ px away (motion_reach). No foreground
    // tap is taken unless the neighbourhood's nearest depth is in front of X.
    let dir_n = bn / len_n;
    let one_line = !moving || abs(dot(b / len, dir_n)) > 0.999;
    let foreground = neighbors.z * (1.0 - 0.5 * FRONT_SOFT) > depth;
    let t = line_taps(select(dir_n, b / len, moving), select(0.5 * len, 0.5 * len_n + 0.5, one_line));
    // own layer: the box of X's own blur [−b/2, b/2] (its end taps weighted by the part of their
    // pixel inside it), without the samples in front of X: `own_extent` taps each way
    let own_extent = select(-1.0, 0.5 * len * t.extent / select(0.5 * len, 0.5 * len_n + 0.5, one_line), moving);
    var sum = vec3f(0.0);
    var weight = 0.0;
    var alpha = 0.0;
    var front = vec3f(0.0);
    let count = select(i32(floor(own_extent + 0.5)), t.count, foreground && one_line);
    for (var k = -count; k <= count; k++) {
        let q = clamped(vec2i(floor(frag.xy + t.step * (f32(k) * t.stride))));
        let sample = textureLoad(t_pack, q, 0);  // its depth and blur
        let f = motion_in_front(sample.x, depth, FRONT_SOFT);
        let cq = hdr_sanitize(textureLoad(t_hdr, q, 0).rgb);
        let w_own = clamp(own_extent - f32(abs(k)) + 0.5, 0.0, 1.0) * (1.0 - f);
        sum += w_own * cq;
        weight += w_own;
        let w = select(0.0, front_weight(f, sample, q, frag.xy, t), one_line);
        alpha += w;
        front += w * cq;
    }
    // the foreground layer on a line of its own
    let tn = line_taps(dir_n, 0.5 * len_n + 0.5);
    let count_n = select(-1, tn.count, foreground && !one_line);
    for (var k = -count_n; k <= count_n; k++) {
        let q = clamped(vec2i(floor(frag.xy + tn.step * (f32(k) * tn.stride))));
        let sample = textureLoad(t_pack, q, 0);
        let w = front_weight(motion_in_front(sample.x, depth, FRONT_SOFT), sample, q, frag.xy, tn);
        alpha += w;
        front += w * hdr_sanitize(textureLoad(t_hdr, q, 0).rgb);
    }
    let own = select(c, hdr_sanitize(sum / weight), weight > 0.0);
    if (alpha > 0.0) {
        let a = min(alpha, 1.0);
        return vec4f(hdr_sanitize(a * (front / alpha) + (1.0 - a) * own), 1.0);
    }
    return vec4f(own, 1.0);
}
