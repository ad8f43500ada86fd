// lib/skinning.wgsl — linear blend skinning with a matrix palette.
//
// A vertex's blended matrix is B = Σₖ wₖ · palette[jₖ] (four influences, weights summing to 1;
// palette matrices are joint world · inverse bind: bind space → object space). Positions move by
// B, normals by the cofactor of its 3×3 times sign(det) (lib/instance.wgsl normal_matrix: the
// inverse transpose up to a positive scale, finite for a singular blend), tangents by its 3×3,
// their handedness flipped by a mirror.
// numpy mirror: prepass/scene/skin.py skin_vertices_np.

#include "lib/instance.wgsl"

fn skin_blend(m0: mat4x4f, m1: mat4x4f, m2: mat4x4f, m3: mat4x4f, w: vec4f) -> mat4x4f {
    return m0 * w.x + m1 * w.y + m2 * w.z + m3 * w.w;
}

fn skin_position(b: mat4x4f, p: vec3f) -> vec3f {
    return (b * vec4f(p, 1.0)).xyz;
}

// normalize(v), or 0 for a zero vector (a degenerate blend: downstream safe_normalize decides)
fn skin_unit(v: vec3f) -> vec3f {
    let l2 = dot(v, v);
    return select(vec3f(0.0), v * inverseSqrt(l2), l2 > 0.0);
}

fn skin_normal(b: mat4x4f, n: vec3f) -> vec3f {
    return skin_unit(normal_matrix(b) * n);
}

fn skin_tangent(b: mat4x4f, t: vec4f) -> vec4f {
    let l = mat3x3f(b[0].xyz, b[1].xyz, b[2].xyz);
    let mirror = dot(l[0], cross(l[1], l[2])) < 0.0;
    return vec4f(skin_unit(l * t.xyz), select(t.w, -t.w, mirror));
}
