// lib/fullscreen.wgsl — one triangle covering the viewport (vertex index 0..2, no buffers).

fn fullscreen_position(vertex_index: u32, depth: f32) -> vec4f {
    // (−1,−1), (3,−1), (−1,3): covers NDC [−1,1]² with a single triangle, CCW.
    let x = f32((vertex_index << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(vertex_index & 2u) * 2.0 - 1.0;
    return vec4f(x, y, depth, 1.0);
}
