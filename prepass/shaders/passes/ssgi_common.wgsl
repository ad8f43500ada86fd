// passes/ssgi_common.wgsl — one bounce of screen-space indirect light (passes/ssgi.py): fs_gtao of
// passes/ssao_common.wgsl with GATHER — every occluded arc of a slice takes the outgoing radiance the
// frame shows at the sample that hid it, where that sample's surface faces the pixel — gives the irradiance E (rgb) and the visibility (a) in
// ssgi.raw; fs_blur (AXIS 0, 1; 2 no blur) smooths all four; fs_composite adds the diffuse reflection
// albedo/π · strength · E to the renderer's HDR image. Radiance and irradiance are pre-exposed.
// The including file binds the depth (binding 1) and defines depth_at, as for ssao_common.wgsl.

#include "passes/ssao_common.wgsl"
#include "lib/postfx.wgsl"

@group(0) @binding(4) var t_radiance: texture_2d<f32>;  // the renderer's HDR target (pre-exposed)
@group(0) @binding(5) var t_albedo: texture_2d<f32>;    // fs_composite: linear albedo (rgb)
@group(0) @binding(6) var t_gi: texture_2d<f32>;        // fs_composite: the blurred irradiance (rgb)

const GATHER: bool = true;

fn radiance_at(px: vec2i) -> vec3f {
    return hdr_sanitize(textureLoad(t_radiance, px, 0).rgb);
}

@fragment
fn fs_composite(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let px = vec2i(frag.xy);
    let base = radiance_at(px);
    if (depth_at(px) <= 0.0) {
        return vec4f(base, 1.0);
    }
    let albedo = textureLoad(t_albedo, px, 0).rgb;
    let gi = textureLoad(t_gi, px, 0);
    let e = hdr_sanitize(gi.rgb);
    // without SSAO the ambient term lit the directions the bounce now brings the occluders' light from:
    // take ambient · albedo · (1 − visibility) out, so ambient + bounce count each direction once
    let hidden = u_ssao.ambient_out * (1.0 - clamp(gi.a, 0.0, 1.0)) * u_view.ambient.rgb * albedo;
    return vec4f(hdr_sanitize(max(base - hidden, vec3f(0.0)) + albedo / PI * u_ssao.power * e), 1.0);
}
