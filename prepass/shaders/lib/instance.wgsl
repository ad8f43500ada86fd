// lib/instance.wgsl — per-object instance data and the one vertex transform every
// geometry-drawing pass shares (the same code in every pass keeps depth bit-identical,
// so the material pass can test depth `equal`).
//
// Layout written by prepass/frame/uniforms.py:pack_instance_rows (176 bytes).

struct Instance {
    model: mat4x4f,      // object → world
    normal_x: vec4f,     // columns of the world normal matrix (cofactor of model's 3×3,
    normal_y: vec4f,     //   sign-corrected: inverse-transpose up to a positive scale)
    normal_z: vec4f,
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
};

fn instance_world_position(inst: Instance, p: vec3f) -> vec4f {
    return inst.model * vec4f(p, 1.0);
}

fn instance_world_normal(inst: Instance, n: vec3f) -> vec3f {
    return mat3x3f(inst.normal_x.xyz, inst.normal_y.xyz, inst.normal_z.xyz) * n;
}

// Tangents transform with the model matrix (they lie in the surface), not the normal matrix.
fn instance_world_tangent(inst: Instance, t: vec3f) -> vec3f {
    return mat3x3f(inst.model[0].xyz, inst.model[1].xyz, inst.model[2].xyz) * t;
}
