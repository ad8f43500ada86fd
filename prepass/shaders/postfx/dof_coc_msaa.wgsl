// postfx/dof_coc_msaa.wgsl — depth of field, step 1: the signed circle of confusion (diameter, px)
// of every pixel from a multisampled depth target (--msaa 4): the pixel's nearest sample (reverse-Z:
// the largest depth), so a silhouette pixel — whose resolved colour holds the surface in front —
// takes that surface's CoC and a sharp object's colour does not join the blurred field behind it
// (found in review: sample 0 bled an in-focus box into the blurred wall). Into dof.coc (r32float).
// See lib/postfx.wgsl dof_coc.

#include "lib/fullscreen.wgsl"
#include "lib/postfx.wgsl"

@group(0) @binding(0) var t_depth: texture_depth_multisampled_2d;
@group(0) @binding(1) var<uniform> u_dof: DofParams;

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

@fragment
fn fs_coc(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let p = vec2i(frag.xy);
    var depth = textureLoad(t_depth, p, 0);
    for (var i = 1; i < i32(textureNumSamples(t_depth)); i++) {
        depth = max(depth, textureLoad(t_depth, p, i));
    }
    return vec4f(dof_coc(depth, u_dof), 0.0, 0.0, 1.0);
}
