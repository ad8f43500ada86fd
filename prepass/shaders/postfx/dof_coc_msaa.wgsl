// postfx/dof_coc_msaa.wgsl — depth of field, step 1: the signed circle of confusion (diameter, px)
// of every pixel from a multisampled depth target (forward --msaa 4): sample 0, into dof.coc (r32float). See lib/postfx.wgsl dof_coc.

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
    return vec4f(dof_coc(textureLoad(t_depth, vec2i(frag.xy), 0), u_dof), 0.0, 0.0, 1.0);
}
