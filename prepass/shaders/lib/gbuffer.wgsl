// lib/gbuffer.wgsl — the shading point a screen-space pass rebuilds from the G-buffer (depth and
// geometry.normals, frame/resources.py): what every light shader reads of a pixel.

#include "lib/view.wgsl"
#include "lib/normals.wgsl"

struct Surface {
    position: vec3f,  // view space
    normal: vec3f,    // view space, unit
    view_dir: vec3f,  // towards the camera, unit
    power: f32,
    n_dot_v: f32,     // normal · view_dir (the prepared light terms of lib/lights.wgsl use it)
};

// The surface at screen `uv` (pixel centre) with reverse-Z `depth` and the normals texel `g`
// (rg: 16-bit octahedral normal, b: 12.4 fixed-point power). A background pixel (depth 0) gets a
// finite far-away position (depth clamped to 1e-30); callers that shade only covered pixels never
// see it.
fn gbuffer_surface(uv: vec2f, depth: f32, g: vec4u, inv_proj: mat4x4f) -> Surface {
    var s: Surface;
    s.position = view_position_from_depth(uv, max(depth, 1e-30), inv_proj);
    s.normal = oct_decode_u16(g.xy);
    s.view_dir = safe_normalize(-s.position, vec3f(0.0, 0.0, 1.0));
    s.power = decode_power(g.z);
    s.n_dot_v = dot(s.normal, s.view_dir);
    return s;
}
