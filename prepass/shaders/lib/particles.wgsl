// lib/particles.wgsl — OpenGL point parameters (ARB_point_parameters, GL 1.4) for point-sprite
// particles. numpy mirror: prepass/scene/particles.py point_size. Pure functions.

// (drawn size in pixels, alpha factor) of a point of `size` pixels at eye distance `d`:
// derived = clamp(size · sqrt(1 / (a + b·d + c·d²)), lo, hi) with attenuation = (a, b, c); a point
// whose derived size is below `threshold` (GL_POINT_FADE_THRESHOLD_SIZE) is drawn `threshold`
// pixels wide with its alpha scaled by (derived / threshold)².
fn point_size(size: f32, d: f32, attenuation: vec3f, lo: f32, hi: f32, threshold: f32) -> vec2f {
    let k = attenuation.x + attenuation.y * d + attenuation.z * d * d;
    let derived = clamp(size * sqrt(1.0 / max(k, 1e-30)), lo, hi);
    let ratio = derived / max(threshold, 1e-30);
    return select(vec2f(derived, 1.0), vec2f(threshold, ratio * ratio), derived < threshold);
}
