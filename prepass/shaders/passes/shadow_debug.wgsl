// passes/shadow_debug.wgsl — the `cascades` debug view: the final image tinted by the cascade
// that each pixel's shadow lookup selects (the shader's own test of the cascade spheres, in order;
// untinted outside all of them), the cascade index + 1 in alpha (/255; 0 outside).

#include "lib/view.wgsl"
#include "lib/fullscreen.wgsl"
#include "passes/shadow_lookup.wgsl"

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var t_depth: texture_depth_2d;
@group(0) @binding(2) var t_colour: texture_2d<f32>;

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

@fragment
fn fs_cascades(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let px = vec2i(frag.xy);
    let colour = textureLoad(t_colour, px, 0).rgb;
    let depth = textureLoad(t_depth, px, 0);
    var index = -1;
    if (depth > 0.0 && u_shadow.csm.y > 0u) {
        let p = view_position_from_depth(frag.xy * u_view.viewport.zw, depth, u_view.inv_proj);
        var spheres: array<vec4f, 4>;
        for (var i = 0u; i < SHADOW_MAX_CASCADES; i++) {
            spheres[i] = u_shadow.cascades[i].sphere;
        }
        index = cascade_select(p, spheres, u_shadow.csm.x);
    }
    var tints = array<vec3f, 4>(vec3f(1.0, 0.25, 0.2), vec3f(0.25, 1.0, 0.3), vec3f(0.25, 0.45, 1.0),
                                vec3f(1.0, 0.9, 0.2));
    var rgb = colour;
    if (index >= 0) {
        rgb = mix(colour, tints[index] * max(dot(colour, vec3f(0.2126, 0.7152, 0.0722)), 0.15) * 1.6, 0.6);
    }
    return vec4f(rgb, f32(index + 1) / 255.0);
}
