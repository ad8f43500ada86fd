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
    ambient: vec4f,       // ambient radiance × exposure (rgb); exposure (a)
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
