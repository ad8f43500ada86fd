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

// 16-bit quantized octahedral encoding (the G-buffer's rgba16uint normals): each component of
// oct_encode(n) ∈ [−1, 1] maps to round((e + 1)/2 · 65535). Angular error ≤ 6.5e-5 rad
// (3·√2/65535, reached at the octahedron face centres).
fn oct_encode_u16(n: vec3f) -> vec2u {
    let e = clamp(oct_encode(n), vec2f(-1.0), vec2f(1.0));
    return vec2u(round((e * 0.5 + 0.5) * 65535.0));
}

fn oct_decode_u16(q: vec2u) -> vec3f {
    return oct_decode(vec2f(q) / 65535.0 * 2.0 - 1.0);
}

// Blinn-Phong power in the G-buffer: unsigned fixed point with 4 fraction bits
// (exact for every multiple of 1/16 up to 4095.9375).
fn encode_power(power: f32) -> u32 {
    return u32(round(clamp(power, 0.0, 4095.9375) * 16.0));
}

fn decode_power(q: u32) -> f32 {
    return f32(q) / 16.0;
}

// Partial-derivative normal maps: a tangent-space normal n is stored as the slopes
// (−nx/nz, −ny/nz) of the height field it comes from; rebuilding is normalize(−dx, −dy, 1)…
// with the stored d = (−nx/nz, −ny/nz) that gives back n. Derivative maps blend by addition
// (detail maps) and need no renormalisation before filtering.
fn tangent_to_derivative(n: vec3f) -> vec2f {
    let nz = max(n.z, 1e-4);  // a normal in the tangent plane has unbounded slope: clamped
    return -n.xy / nz;
}

fn derivative_to_tangent(d: vec2f) -> vec3f {
    let s = max(max(abs(d.x), abs(d.y)), 1.0);  // huge slopes: no overflow in the length
    return normalize(vec3f(-d.x, -d.y, 1.0) / s);
}

// Normal of a height field h(x, y) from its central differences dh/dx, dh/dy (same units).
fn height_to_normal(dhdx: f32, dhdy: f32) -> vec3f {
    return normalize(vec3f(-dhdx, -dhdy, 1.0));
}

// normalize() that returns `fallback` for (near-)zero vectors instead of NaN.
fn safe_normalize(v: vec3f, fallback: vec3f) -> vec3f {
    let l2 = dot(v, v);
    return select(fallback, v * inverseSqrt(l2), l2 > 1e-24);
}
