// lib/instance.wgsl — per-object instance data and the one vertex transform every
// geometry-drawing pass shares (the same code in every pass keeps depth bit-identical,
// so the material pass can test depth `equal`).
//
// Layout written by prepass/frame/uniforms.py:pack_instance_rows (128 bytes).

struct Instance {
    model: mat4x4f,      // object → world
    albedo: vec4f,       // blinn: albedo; pbr: base colour (rgb) | metallic (a)
    specular: vec4f,     // blinn: specular colour (rgb) | power (a)
    params: vec4f,       // model (0 blinn, 1 pbr), roughness, normal scale, occlusion strength
    emissive: vec4f,     // emissive relative to the exposure (rgb)
};

struct VertexIn {
    @location(0) position: vec3f,
    @location(1) normal: vec3f,
    @location(2) uv: vec2f,
    @location(3) tangent: vec4f,
    @location(4) uv1: vec2f,
    @location(5) color: vec4f,  // linear RGBA vertex colour (white without one): × base colour and opacity
};

fn instance_world_position(inst: Instance, p: vec3f) -> vec4f {
    return inst.model * vec4f(p, 1.0);
}

// The length of the longest of three columns, safe at any float32 scale: a squared entry past ~1.8e19
// overflows (every normal of an object scaled 1e20 had come out zero, found in a journey) and one
// below ~1e-19 underflows, so outside [1e-15, 1e15] the largest absolute entry stands in for it (a
// scale within √3 of the length's: the callers only need a divisor of that size; inside the range
// the length keeps the pictures the engine drew before).
fn column_scale(a: vec3f, b: vec3f, c: vec3f) -> f32 {
    let m3 = max(max(abs(a), abs(b)), abs(c));
    let m = max(max(m3.x, m3.y), m3.z);
    let l = max(max(length(a), length(b)), length(c));
    return select(m, l, m > 1e-15 && m < 1e15);
}

// The world normal matrix of a model matrix: the cofactor of its 3×3 — columns b×c, c×a, a×b of
// its columns a, b, c — times sign(det), i.e. the inverse-transpose up to a positive scale, finite
// for singular (zero-scale) transforms (safe_normalize takes over downstream). The columns are
// first divided by the longest one, and the cofactor columns then by theirs (column_scale), so tiny
// or huge scales do not under- or overflow float32.
// numpy mirror: prepass/frame/uniforms.py normal_matrices (the same matrix up to a positive scale).
fn normal_matrix(model: mat4x4f) -> mat3x3f {
    let s = column_scale(model[0].xyz, model[1].xyz, model[2].xyz);
    let k = select(1.0 / s, 1.0, s == 0.0);
    let a = model[0].xyz * k;
    let b = model[1].xyz * k;
    let c = model[2].xyz * k;
    let bc = cross(b, c);
    let ca = cross(c, a);
    let ab = cross(a, b);
    // the cofactor columns divided by their own longest too: a plane scaled (s, 1, s) has a normal
    // column of s², which safe_normalize took for zero below s ≈ 10⁻⁶ (the floor then lit as if
    // facing the camera, found in review); now its normal keeps s
    let t = column_scale(bc, ca, ab);
    let sign = select(1.0, -1.0, dot(a, bc) < 0.0) * select(1.0 / t, 1.0, t == 0.0);
    return mat3x3f(bc * sign, ca * sign, ab * sign);
}

fn instance_world_normal(inst: Instance, n: vec3f) -> vec3f {
    return normal_matrix(inst.model) * n;
}

// Tangents transform with the model matrix (they lie in the surface), not the normal matrix.
fn instance_world_tangent(inst: Instance, t: vec3f) -> vec3f {
    return mat3x3f(inst.model[0].xyz, inst.model[1].xyz, inst.model[2].xyz) * t;
}

// The bitangent handedness (tangent.w) in world space: w · sign(det) — a mirroring model matrix
// reverses cross(normal, tangent) against the transformed bitangent (passes/skinning.wgsl does
// the same for a skin's matrix).
fn instance_world_handedness(inst: Instance, w: f32) -> f32 {
    let m = mat3x3f(inst.model[0].xyz, inst.model[1].xyz, inst.model[2].xyz);
    return select(w, -w, determinant(m) < 0.0);
}

// A coloured vertex's alpha reaches the fragment stages as the interpolated offset o = alpha − 1 and
// is rebuilt as 1 + o (zeros interpolate exactly, so a mesh without colours stays exactly white):
// within a few float32 steps of the vertex's alpha (o's rounding, 2⁻²⁵, and the interpolation's,
// measured on llvmpipe up to ~2⁻²²). Its alpha tests therefore allow 2⁻²¹ below the cutoff, so an
// alpha equal to the cutoff is kept (glTF); an uncoloured vertex (o = 0) none.
fn vertex_alpha_slack(o: f32) -> f32 {
    return select(0.0, 4.8e-7, o != 0.0);
}
