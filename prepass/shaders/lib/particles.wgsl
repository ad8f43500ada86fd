// lib/particles.wgsl — OpenGL point parameters (ARB_point_parameters, GL 1.4) for point-sprite
// particles. numpy mirror: prepass/scene/particles.py point_size. Pure functions.

// |v| without overflow: a point 10¹⁹ m away has |v|² beyond f32.
fn eye_distance(v: vec3f) -> f32 {
    let m = max(abs(v.x), max(abs(v.y), abs(v.z)));
    return m * length(v / max(m, 1e-30));
}

// (drawn size in pixels, alpha factor) of a point of `size` pixels at eye distance `d`:
// derived = clamp(size · sqrt(1 / (a + b·d + c·d²)), lo, hi) with attenuation = (a, b, c); a point
// whose derived size is below `threshold` (GL_POINT_FADE_THRESHOLD_SIZE) is drawn `threshold`
// pixels wide with its alpha scaled by (derived / threshold)².
fn point_size(size: f32, d: f32, attenuation: vec3f, lo: f32, hi: f32, threshold: f32) -> vec2f {
    // a zero coefficient adds exactly 0, also where d (or d²) is beyond f32 (0·inf would be NaN)
    let k = attenuation.x + select(0.0, attenuation.y * d, attenuation.y != 0.0)
          + select(0.0, attenuation.z * d * d, attenuation.z != 0.0);
    let derived = clamp(size * sqrt(1.0 / max(k, 1e-30)), lo, hi);
    let ratio = derived / max(threshold, 1e-30);
    return select(vec2f(derived, 1.0), vec2f(threshold, ratio * ratio), derived < threshold);
}
