// passes/particles.wgsl — point-sprite particles over the opaque frame (passes/particles.py).
//
//   vs_blit/fs_blit   the renderer's HDR image, sanitised (lib/postfx.wgsl hdr_sanitize: this is
//                     the first pass of the PostFX chain), into the pass's target (fs_blit_ms: its
//                     multisampled image, sample by sample)
//   vs_main           particle ii of the storage buffer (its system's parameters: systems[owner[ii]],
//                     so one draw serves consecutive systems of one blend mode and sprite) as a camera-facing square of whole pixels,
//                     as OpenGL rasterises a non-antialiased point: the drawn size
//                     (lib/particles.wgsl point_size) rounded to a whole number n ≥ 1 of pixels, the
//                     square's left/top edge at ⌊centre − n/2 + ½⌋ in window pixels, so it covers
//                     exactly n × n pixels wherever the point projects; it keeps the centre's depth
//                     (points behind the eye are dropped whole, as GL clips points by their centre)
//   fs_main           hidden where the scene's depth is nearer (reverse-Z: larger), else
//                     colour · alpha · sprite texel, premultiplied (the pipelines blend additively
//                     or "over"); soft particles fade that alpha by the view-depth gap to the scene
//                     over the soft distance; fs_main_ms tests and fades against each sample of a
//                     multisampled depth and takes the mean (depth_factor per sample)

#include "lib/view.wgsl"
#include "lib/fullscreen.wgsl"
#include "lib/particles.wgsl"
#include "lib/postfx.wgsl"

struct Particle {
    pos_size: vec4f,     // world position, size (pixels)
    color_alpha: vec4f,  // radiance relative to the exposure, alpha
};

struct System {
    attenuation: vec4f,  // a, b, c, 0
    sizes: vec4f,        // size_min, size_max, fade_threshold (pixels), soft distance (metres; 0: hard)
};

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var<storage, read> particles: array<Particle>;
@group(0) @binding(2) var<storage, read> systems: array<System>;
@group(0) @binding(7) var<storage, read> owner: array<u32>;  // each particle's system
@group(0) @binding(3) var t_depth: texture_depth_2d;
@group(0) @binding(4) var t_depth_ms: texture_depth_multisampled_2d;
@group(0) @binding(5) var t_source: texture_2d<f32>;
@group(0) @binding(6) var t_source_ms: texture_multisampled_2d<f32>;  // fs_blit_ms
@group(1) @binding(0) var t_sprite: texture_2d<f32>;
@group(1) @binding(1) var s_sprite: sampler;

@vertex
fn vs_blit(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

@fragment
fn fs_blit(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    return vec4f(hdr_sanitize(textureLoad(t_source, vec2i(frag.xy), 0).rgb), 1.0);
}

// The same from a multisampled source into a multisampled target, sample by sample (sample_index
// runs the shader once per sample): each sample keeps its own colour (passes/transparent.py).
@fragment
fn fs_blit_ms(@builtin(position) frag: vec4f, @builtin(sample_index) i: u32) -> @location(0) vec4f {
    return vec4f(hdr_sanitize(textureLoad(t_source_ms, vec2i(frag.xy), i32(i)).rgb), 1.0);
}

struct SpriteOut {
    @builtin(position) clip: vec4f,
    @location(0) uv: vec2f,                       // gl_PointCoord: (0, 0) at the top-left
    @location(1) @interpolate(flat) color: vec4f,  // rgb, alpha × fade
    @location(2) @interpolate(flat) soft: f32,     // the system's soft distance (m; 0: hard)
};

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> SpriteOut {
    let corners = array<vec2f, 6>(vec2f(-1.0, -1.0), vec2f(1.0, -1.0), vec2f(1.0, 1.0),
                                  vec2f(-1.0, -1.0), vec2f(1.0, 1.0), vec2f(-1.0, 1.0));
    let p = particles[ii];
    let sys = systems[owner[ii]];
    let view_pos = u_view.view * vec4f(p.pos_size.xyz, 1.0);
    let s = point_size(p.pos_size.w, eye_distance(view_pos.xyz), sys.attenuation.xyz, sys.sizes.x,
                       sys.sizes.y, sys.sizes.z);
    let corner = corners[vi];
    var clip = u_view.proj * view_pos;
    var out: SpriteOut;
    if (clip.w <= 0.0) {  // behind the eye: outside the clip volume
        out.clip = vec4f(0.0, 0.0, -1.0, 1.0);
        return out;
    }
    let size = u_view.viewport.xy;
    let n = max(round(s.x), 1.0);
    let centre = vec2f(clip.x / clip.w * 0.5 + 0.5, 0.5 - clip.y / clip.w * 0.5) * size;  // window pixels, y down
    let lo = floor(centre - n * 0.5 + 0.5);
    let px = lo + (vec2f(corner.x, -corner.y) * 0.5 + 0.5) * n;  // this corner, in window pixels
    // divided through (w = 1): the six corners share one w, so nothing interpolates differently, and
    // a particle 1e38 m away is not clipped by ndc·w overflowing (found in review: not drawn)
    out.clip = vec4f(px.x / size.x * 2.0 - 1.0, 1.0 - px.y / size.y * 2.0, clip.z / clip.w, 1.0);
    out.uv = vec2f(corner.x * 0.5 + 0.5, 0.5 - corner.y * 0.5);
    // colours are relative to the settings' exposure: × the emission scale for this frame's pre-exposure
    out.color = vec4f(p.color_alpha.rgb * u_view.ambient.a, p.color_alpha.a * s.y);
    out.soft = sys.sizes.w;
    return out;
}

// What of a particle's alpha the scene's depth at one sample lets through: 0 where the scene is nearer
// (reverse-Z: larger), else 1 — or, for a soft particle, the view-depth gap over the soft distance.
fn depth_factor(in: SpriteOut, scene_depth: f32) -> f32 {
    if (scene_depth > in.clip.z) {
        return 0.0;
    }
    if (in.soft > 0.0) {
        // view depths from reverse-Z infinite depths: z = near / depth (background: infinitely far)
        let near = u_view.background.a;
        let gap = near / max(scene_depth, 1e-30) - near / max(in.clip.z, 1e-30);
        return clamp(gap / in.soft, 0.0, 1.0);
    }
    return 1.0;
}

fn sprite(in: SpriteOut, factor: f32) -> vec4f {
    let texel = textureSample(t_sprite, s_sprite, in.uv);  // before the discard: uniform control flow
    if (factor <= 0.0) {  // hidden by the scene (at every sample)
        discard;
    }
    let a = in.color.a * texel.a * factor;
    return vec4f(in.color.rgb * texel.rgb * a, a);
}

@fragment
fn fs_main(in: SpriteOut) -> @location(0) vec4f {
    return sprite(in, depth_factor(in, textureLoad(t_depth, vec2i(in.clip.xy), 0)));
}

// Over a multisampled depth: each sample tested (and faded) against its own depth, the mean taken —
// the pixel's share of the particle as its samples see it: at a silhouette the uncovered samples',
// in an interior the plane's across the pixel. (Sample 0 alone, off the centre, had moved soft
// particles over a sloped floor 18 % brighter than at 1×; the mean of the depths, no surface's depth
// at an edge, had drawn a bright rim round soft particles: found in a journey and a review.)
@fragment
fn fs_main_ms(in: SpriteOut) -> @location(0) vec4f {
    let p = vec2i(in.clip.xy);
    let n = textureNumSamples(t_depth_ms);
    var sum = 0.0;
    for (var i = 0u; i < n; i += 1u) {
        sum += depth_factor(in, textureLoad(t_depth_ms, p, i32(i)));
    }
    return sprite(in, sum / f32(n));
}
