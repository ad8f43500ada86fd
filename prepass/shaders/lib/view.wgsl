// lib/view.wgsl — camera uniforms and depth reconstruction.
//
// Conventions: view space is right-handed, camera looks down −Z.
// Projection is infinite reverse-Z: depth = near / (−z_view), 1 at the near
// plane, 0 at infinity (depth tests use `greater`, clear 0).
// Matrices arrive column-major (numpy transposes them in exactly one place:
// prepass/frame/uniforms.py).

struct View {
    view: mat4x4f,        // world → view
    proj: mat4x4f,        // view → clip
    view_proj: mat4x4f,   // world → clip
    inv_proj: mat4x4f,    // clip → view
    viewport: vec4f,      // width, height, 1/width, 1/height (pixels)
    ambient: vec4f,       // ambient radiance × exposure (rgb); emission scale (a): pre-exposure / the
                          // settings' exposure, what emissive and particle colours (whose unit is the
                          // settings' exposure) are multiplied by; 1 but under auto-exposure
    background: vec4f,    // background radiance × exposure (rgb); near (a)
};

// Screen UV of a clip-space position: u = (x/w + 1)/2, v = (1 − y/w)/2 (v down, like texels).
fn clip_to_uv(clip: vec4f) -> vec2f {
    let ndc = clip.xy / clip.w;
    return vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
}

// View-space position of the point at screen `uv` with reverse-Z `depth`, via the inverse projection.
// depth must be > 0 (0 is the background, at infinity).
fn view_position_from_depth(uv: vec2f, depth: f32, inv_proj: mat4x4f) -> vec3f {
    let ndc = vec4f(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, depth, 1.0);
    let p = inv_proj * ndc;
    return p.xyz / p.w;
}

// Linear view distance along −Z from a reverse-Z depth (infinite projection): z = near / depth.
fn linear_depth(depth: f32, near: f32) -> f32 {
    return near / max(depth, 1e-30);
}

// The unit direction of a × b for pixel steps of any size: a step outside [10⁻⁶, 10⁶] (largest
// component) is divided by its largest component first — formed directly, the cross product of two
// steps of ~10⁻¹⁰ m has a squared length below float32's smallest normal number, which the GPU
// flushes to 0: SSAO's depth normal then was NaN and every pixel of a wall 10⁻⁸ m away black (found
// in review). Inside that range it is normalize(cross(a, b)) exactly, with its usual rounding (the
// SSGI gather's facing test on coplanar samples follows that rounding). a ∥ b (or a zero) gives
// NaN, as normalize does: callers test the result (a NaN fails every comparison). (Returned
// through select(0, normalize(c), |c|² > ε) instead, it made llvmpipe keep ~0.5 MB per SSAO frame:
// tests/gpu/test_ssao_api.py's growth test.)
fn cross_direction(a: vec3f, b: vec3f) -> vec3f {
    let sa = max(max(abs(a.x), abs(a.y)), abs(a.z));
    let sb = max(max(abs(b.x), abs(b.y)), abs(b.z));
    let ka = select(1.0, 1.0 / max(sa, 1e-37), sa < 1e-6 || sa > 1e6);
    let kb = select(1.0, 1.0 / max(sb, 1e-37), sb < 1e-6 || sb > 1e6);
    return normalize(cross(a * ka, b * kb));
}

// The geometric normal of the facet at view-space point p (the shadow lookups' slope bias: the
// G-buffer holds the normal-mapped one) from the surface points of the pixels left/right (x0, x1)
// and above/below (y0, y1), each with, in w, how far its depth is from p's (infinite for a pixel
// outside the frame or without a surface): on each axis the neighbour nearer in depth, so a
// silhouette takes the facet's own side; turned towards the eye (`view_dir`: a visible facet faces
// it); `fallback` where the neighbours give no plane (a one-pixel speck). The light passes read the
// depth buffer (passes/light_common.wgsl), the forward pass its depth pre-pass (materials/standard.wgsl),
// so all three renderers bias alike.
fn facet_from_neighbours(p: vec3f, x0: vec4f, x1: vec4f, y0: vec4f, y1: vec4f, view_dir: vec3f,
                         fallback: vec3f) -> vec3f {
    let dx = select(x1.xyz - p, p - x0.xyz, x0.w < x1.w);
    let dy = select(y1.xyz - p, p - y0.xyz, y0.w < y1.w);
    let g = cross_direction(dx, dy);  // (steps of any size: see above)
    if (!(dot(g, g) > 0.5) || min(x0.w, x1.w) > 1e38 || min(y0.w, y1.w) > 1e38) {
        return fallback;
    }
    return select(-g, g, dot(g, view_dir) >= 0.0);
}

// A neighbour for facet_from_neighbours: pixel q's surface point from its reverse-Z `depth`, taken
// at `at` in the pixel (½, ½: its centre; a multisampled depth's sample 0 lies elsewhere, and the
// point must be where that depth was — reconstructed at the centre, a floor came out 25–29° off:
// found in review), with its depth distance from z (`inside`: q is in the frame).
fn facet_neighbour(q: vec2i, at: vec2f, depth: f32, inside: bool, z: f32, viewport: vec4f, inv_proj: mat4x4f) -> vec4f {
    let p = view_position_from_depth((vec2f(q) + at) * viewport.zw, max(depth, 1e-30), inv_proj);
    return vec4f(p, select(3.0e38, abs(p.z - z), inside && depth > 0.0));
}
