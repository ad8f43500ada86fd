// lib/instance.wgsl — per-object instance data and the one vertex transform every
// geometry-drawing pass shares (the same code in every pass keeps depth bit-identical,
// so the material pass can test depth `equal`).

struct Instance {
    model: mat4x4f,      // object → world
    normal_x: vec4f,     // columns of the world normal matrix (cofactor of model's 3×3,
    normal_y: vec4f,     //   sign-corrected: inverse-transpose up to a positive scale)
    normal_z: vec4f,
    albedo: vec4f,       // linear albedo (rgb)
    specular: vec4f,     // linear specular colour (rgb), Blinn-Phong power (a)
};

struct VertexIn {
    @location(0) position: vec3f,
    @location(1) normal: vec3f,
    @location(2) uv: vec2f,
    @location(3) tangent: vec4f,
};

fn instance_world_position(inst: Instance, p: vec3f) -> vec4f {
    return inst.model * vec4f(p, 1.0);
}

fn instance_world_normal(inst: Instance, n: vec3f) -> vec3f {
    return mat3x3f(inst.normal_x.xyz, inst.normal_y.xyz, inst.normal_z.xyz) * n;
}
