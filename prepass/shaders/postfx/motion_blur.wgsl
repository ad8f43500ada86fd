// postfx/motion_blur.wgsl — motion blur from per-pixel velocity.
//
//   vs_velocity/fs_velocity  every object again, with this frame's and the previous frame's
//                            transforms (previous model matrices in draw order, the previous
//                            view-projection) and, for skinned vertices (the first taps.y of the
//                            vertex buffer, passes/skinning.py), the previous frame's skinned
//                            position: velocity = screen position now − then, in pixels
//                            (x right, y down), into motion.velocity; own depth test
//   vs_main/fs_background    where no object was drawn (depth still 0: infinitely far), the camera's
//                            motion alone: the pixel's clip position reprojected into the previous frame
//   fs_camera                when no object moved (the usual case): every pixel's velocity from the
//                            renderer's depth and the camera's motion alone — one full-screen pass
//                            instead of drawing the scene again
//   fs_blur                  blur vector b = velocity × shutter × frame rate (the fraction of the
//                            frame interval the shutter is open), clamped to max_blur; the average of
//                            bilinear samples along [−b/2, b/2], at most 1 px apart and at most `taps`
//                            of them. |b| < ½ px: the pixel unchanged.

#include "lib/fullscreen.wgsl"
#include "lib/instance.wgsl"
#include "materials/texture_set.wgsl"
#include "lib/postfx.wgsl"

struct Motion {
    view_proj: mat4x4f,       // this frame's world → clip
    prev_view_proj: mat4x4f,  // the previous frame's
    reproject: mat4x4f,       // prev_view_proj · inverse(view_proj): clip now → clip then
    params: vec4f,            // width, height, blur scale (shutter × frame rate), max blur (px)
    taps: vec4u,              // samples, skinned vertices, 0, 0
};

@group(0) @binding(0) var<uniform> u_motion: Motion;
@group(0) @binding(1) var<storage, read> instances: array<Instance>;
@group(0) @binding(2) var<storage, read> prev_models: array<mat4x4f>;
@group(0) @binding(6) var<storage, read> velocity_remap: array<u32>;  // instance index → slot
@group(0) @binding(7) var<storage, read> prev_skinned: array<vec4f>;  // skinned vertex → last frame's position
@group(0) @binding(3) var t_hdr: texture_2d<f32>;
@group(0) @binding(4) var t_velocity: texture_2d<f32>;
@group(0) @binding(5) var s_linear: sampler;
@group(0) @binding(6) var t_depth: texture_depth_2d;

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

@fragment
fn fs_velocity(in: VelocityOut) -> @location(0) vec4f {
    return vec4f(screen_velocity(in.current, in.previous), 0.0, 1.0);
}

// Objects with a masked material: their cut-out texels leave the velocity of what is behind.
@fragment
fn fs_velocity_masked(in: VelocityOut) -> @location(0) vec4f {
    if (texset_alpha_cut(textureSample(t_base, s_base, texset_base_uv(in.uv0, in.uv1)).a * (1.0 + in.alpha)
                         + vertex_alpha_slack(in.alpha))) {
        discard;
    }
    return vec4f(screen_velocity(in.current, in.previous), 0.0, 1.0);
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
fn fs_background(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let ndc = vec2f(frag.x / u_motion.params.x * 2.0 - 1.0, 1.0 - frag.y / u_motion.params.y * 2.0);
    let current = vec4f(ndc, 0.0, 1.0);  // reverse-Z depth 0: a direction (infinitely far)
    return vec4f(screen_velocity(current, u_motion.reproject * current), 0.0, 1.0);
}

@fragment
fn fs_camera(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let ndc = vec2f(frag.x / u_motion.params.x * 2.0 - 1.0, 1.0 - frag.y / u_motion.params.y * 2.0);
    let current = vec4f(ndc, textureLoad(t_depth, vec2i(frag.xy), 0), 1.0);
    return vec4f(screen_velocity(current, u_motion.reproject * current), 0.0, 1.0);
}

@fragment
fn fs_blur(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let p = vec2i(frag.xy);
    var b = textureLoad(t_velocity, p, 0).xy * u_motion.params.z;
    let len = length(b);
    if (!(len >= 0.5)) {  // (also catches a NaN velocity)
        return vec4f(hdr_sanitize(textureLoad(t_hdr, p, 0).rgb), 1.0);
    }
    if (len > u_motion.params.w) {
        b *= u_motion.params.w / len;
    }
    // taps at most 1 px apart, up to the option's count: short blurs cost less
    let n = min(u_motion.taps.x, max(2u, u32(ceil(min(len, u_motion.params.w)))));
    var sum = vec3f(0.0);
    for (var i = 0u; i < n; i++) {
        let t = (f32(i) + 0.5) / f32(n) - 0.5;
        let uv = (frag.xy + b * t) / u_motion.params.xy;
        sum += hdr_sanitize(textureSampleLevel(t_hdr, s_linear, uv, 0.0).rgb);
    }
    return vec4f(hdr_sanitize(sum / f32(n)), 1.0);
}
