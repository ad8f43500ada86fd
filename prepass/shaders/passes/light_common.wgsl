// passes/light_common.wgsl — what every light-accumulation shader shares: the light record,
// the G-buffer reads and the per-pixel surface reconstruction.
//
// The light buffer (rgba16float, additive blend) receives per light:
//   rgb = E·N·L, a = lum(E)·N·L·(N·H)^n   (E pre-exposed: × the frame's exposure scale).

#include "lib/view.wgsl"
#include "lib/normals.wgsl"
#include "lib/lighting.wgsl"

// One light, view space, packed by prepass/frame/uniforms.py:pack_lights.
struct Light {
    position_range: vec4f,       // position (point/spot), range
    direction_cos_outer: vec4f,  // direction the light travels (directional/spot), cos outer angle
    color_cos_inner: vec4f,      // intensity·colour·exposure, cos inner angle
};

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var<storage, read> lights: array<Light>;
@group(0) @binding(2) var t_depth: texture_depth_2d;
@group(0) @binding(3) var t_normals: texture_2d<f32>;

struct Surface {
    position: vec3f,  // view space
    normal: vec3f,    // view space, unit
    view_dir: vec3f,  // towards the camera, unit
    power: f32,
};

fn load_surface(frag: vec4f) -> Surface {
    let px = vec2i(frag.xy);
    let depth = textureLoad(t_depth, px, 0);
    let g = textureLoad(t_normals, px, 0);
    let uv = frag.xy * u_view.viewport.zw;
    var s: Surface;
    s.position = view_position_from_depth(uv, depth, u_view.inv_proj);
    s.normal = oct_decode(g.xy);
    s.view_dir = safe_normalize(-s.position, vec3f(0.0, 0.0, 1.0));
    s.power = g.z;
    return s;
}
