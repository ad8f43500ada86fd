// passes/ssgi_common.wgsl — one bounce of screen-space indirect light (passes/ssgi.py): fs_gtao of
// passes/ssao_common.wgsl with GATHER — every occluded arc of a slice takes the outgoing radiance the
// frame shows at the sample that hid it, where that sample's surface faces the pixel — gives the irradiance E (rgb) and the visibility (a) in
// ssgi.raw; fs_blur (AXIS 0, 1; 2 no blur) smooths all four; fs_composite adds the diffuse reflection
// albedo/π · strength · E to the renderer's HDR image. Radiance and irradiance are pre-exposed.
// The including file binds the depth (binding 1) and defines depth_at, as for ssao_common.wgsl, and
// RADIANCE_STEP: the pixels per grid texel (1, or 2 on the half grid: passes/ssgi_half.wgsl).

#include "passes/ssao_common.wgsl"
#include "lib/postfx.wgsl"

@group(0) @binding(4) var t_radiance: texture_2d<f32>;  // the renderer's HDR target (pre-exposed)
@group(0) @binding(5) var t_albedo: texture_2d<f32>;    // fs_composite: linear albedo (rgb)
@group(0) @binding(6) var t_gi: texture_2d<f32>;        // fs_composite: the blurred irradiance (rgb)
@group(0) @binding(7) var t_ao: texture_2d<f32>;        // fs_composite: ssao.ao, or 1×1 white without SSAO

const GATHER: bool = true;

fn radiance_at(px: vec2i) -> vec3f {
    return hdr_sanitize(textureLoad(t_radiance, px * RADIANCE_STEP, 0).rgb);
}

@fragment
fn fs_composite(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let px = vec2i(frag.xy);
    let base = radiance_at(px);
    if (depth_at(px) <= 0.0) {
        return vec4f(base, 1.0);
    }
    let surface = textureLoad(t_albedo, px, 0);
    let albedo = surface.rgb;
    let occlusion = clamp(surface.a, 0.0, 1.0);  // the material's (its occlusion texture; 1 without)
    let gi = textureLoad(t_gi, px, 0);
    let e = hdr_sanitize(gi.rgb);
    // the ambient term (× SSAO's occlusion, 1 without it, × the material's) still lights directions
    // the bounce now brings the occluders' light from: take ambient · albedo · occlusion · max(ao −
    // visibility, 0) out, so ambient and bounce count each direction once (nothing where SSAO already
    // occluded as much, at its radius). The bounce is indirect light too: × the material's occlusion.
    let ao = textureLoad(t_ao, min(px, vec2i(textureDimensions(t_ao)) - 1), 0).r;
    let hidden = max(ao - clamp(gi.a, 0.0, 1.0), 0.0) * occlusion * u_view.ambient.rgb * albedo;
    return vec4f(hdr_sanitize(max(base - hidden, vec3f(0.0)) + albedo / PI * u_ssao.power * occlusion * e), 1.0);
}
