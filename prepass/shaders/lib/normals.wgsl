// lib/normals.wgsl — normal encodings.
//
// Octahedral encoding (Cigolle et al. 2014): a unit vector maps to [-1, 1]²
// by projecting onto the octahedron |x|+|y|+|z| = 1 and folding the lower
// hemisphere over the diagonals.

fn oct_sign(v: vec2f) -> vec2f {
    return select(vec2f(-1.0), vec2f(1.0), v >= vec2f(0.0));
}

fn oct_encode(n: vec3f) -> vec2f {
    let p = n.xy / (abs(n.x) + abs(n.y) + abs(n.z));
    if (n.z < 0.0) {
        return (vec2f(1.0) - abs(p.yx)) * oct_sign(p);
    }
    return p;
}

fn oct_decode(e: vec2f) -> vec3f {
    var n = vec3f(e.x, e.y, 1.0 - abs(e.x) - abs(e.y));
    let t = max(-n.z, 0.0);
    n.x = n.x + select(t, -t, n.x >= 0.0);
    n.y = n.y + select(t, -t, n.y >= 0.0);
    return normalize(n);
}

// normalize() that returns `fallback` for (near-)zero vectors instead of NaN.
fn safe_normalize(v: vec3f, fallback: vec3f) -> vec3f {
    let l2 = dot(v, v);
    return select(fallback, v * inverseSqrt(l2), l2 > 1e-24);
}
