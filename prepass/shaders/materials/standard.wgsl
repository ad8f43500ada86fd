// materials/standard.wgsl — the standard material (Blinn-Phong and glTF metallic-roughness mapped
// onto it, lib/material.wgsl), with an entry point per technique:
//   vs_main     the shared vertex transform (also the depth-only pass of every renderer);
//   fs_geometry Light Pre-Pass geometry pass: 16-bit octahedral view normal + power (rgba16uint);
//   fs_lpp      Light Pre-Pass material pass: reads the light buffer at its pixel and resolves
//               ambient·ao·albedo + albedo/π·L.rgb + specular·(n+8)/(8π)·L.a·chroma(L.rgb) + emissive;
//   fs_resolve  the same resolve in screen space, for the untextured variant (vs_fullscreen): the
//               geometry pass stores slot + 1 of the instance that won each pixel in the normals
//               target's alpha, so the pixel's material comes from the instance buffer and the
//               geometry need not be drawn again;
//   fs_forward  forward: loops over every light of every type (storage buffers, counts in a
//               uniform — no fixed light count, no recompilation when the count changes); the
//               first `shadowed` lights of each type (packed first) are scaled by their shadow
//               (passes/shadow_lookup.wgsl, group 3), exactly as the light passes scale them;
//   fs_gbuffer  classic deferred: writes the fat G-buffer (normal+power, albedo+ao, specular);
//   fs_transparent  blended materials over the opaque image (passes/transparent.py): fs_forward's
//               radiance, premultiplied by opacity × base alpha, hidden behind the scene's depth
//               (fs_transparent_ms: its sample 0; fs_transparent_msaa: multisampled, the depth
//               test per sample in the pipeline).
// Radiance is pre-exposed (× exposure); emissive is already relative to the exposure.
//   fs_lpp_albedo, fs_resolve_albedo, fs_forward_albedo  the same, also writing the albedo and the
//               material's occlusion (location 1: rgb, a) for screen-space indirect light (passes/ssgi.py);
//   fs_mask     the alpha test alone (MASKED variants of the depth-only passes): discards the
//               fragments of cut-out texels so the depth buffer has the holes.
// Variants (defines): TEXTURED — false for the untextured texture set, which then samples nothing;
// MASKED — the material's alpha test (materials/texture_set.wgsl texset_alpha_cut) runs in every
// fragment stage.
// The vertex stage is the same in every pass (@invariant), so depth `equal` tests hit exactly.

#include "lib/view.wgsl"
#include "lib/fullscreen.wgsl"
#include "lib/normals.wgsl"
#include "lib/instance.wgsl"
#include "lib/lights.wgsl"
#include "lib/material.wgsl"
#include "materials/texture_set.wgsl"
#include "passes/shadow_lookup.wgsl"

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var<storage, read> instances: array<Instance>;
@group(0) @binding(7) var<storage, read> remap: array<u32>;  // instance index → slot (identity, or
                                                            // the occlusion culler's phase lists)
@group(0) @binding(2) var t_light: texture_2d<f32>;  // fs_lpp, fs_resolve
@group(0) @binding(3) var t_gnormals: texture_2d<u32>;  // fs_resolve, fs_lpp*_ms: geometry.normals (a = slot_tag)
@group(0) @binding(4) var<uniform> u_resolve: vec4u;  // fs_resolve: x = untextured slots [0, x)
@group(0) @binding(10) var t_ssao: texture_2d<f32>;  // fs_lpp, fs_resolve, fs_forward: passes/ssao.py's
                                                     // ssao.ao, or 1×1 white when it is off

// The screen-space ambient occlusion at pixel px (it multiplies the material's occlusion: ambient only).
fn ssao_at(px: vec2i) -> f32 {
    return textureLoad(t_ssao, min(px, vec2i(textureDimensions(t_ssao)) - 1), 0).r;
}

// group 1: materials/texture_set.wgsl

// group 2: forward only
struct LightCounts {
    directional: u32,
    point: u32,
    spot: u32,
    pad: u32,
    shadowed: vec4u,  // how many of each type (packed first) have shadow maps this frame
};
@group(2) @binding(0) var<storage, read> directional_lights: array<Light>;
@group(2) @binding(1) var<storage, read> point_lights: array<Light>;
@group(2) @binding(2) var<storage, read> spot_lights: array<Light>;
@group(2) @binding(3) var<uniform> light_counts: LightCounts;

// derivative normal maps store d = (−nx/nz, −ny/nz) as rg = d / (2·DERIVATIVE_RANGE) + 0.5
const DERIVATIVE_RANGE: f32 = 4.0;

struct VsOut {
    @builtin(position) @invariant clip: vec4f,
    @location(0) view_normal: vec3f,
    @location(1) view_tangent: vec4f,
    @location(2) uv0: vec2f,
    @location(3) uv1: vec2f,
    @location(4) @interpolate(flat) instance: u32,
    // the vertex colour − 1 (× base colour and opacity as 1 + this): interpolating zeros gives exactly 0,
    // so a mesh without colours shades bit-identically to the screen-space resolve (which has none)
    @location(5) color_offset: vec4f,
};

@vertex
fn vs_main(v: VertexIn, @builtin(instance_index) ii: u32) -> VsOut {
    let slot = remap[ii];
    let inst = instances[slot];
    let world = instance_world_position(inst, v.position);
    var out: VsOut;
    out.clip = u_view.view_proj * world;
    out.view_normal = (u_view.view * vec4f(instance_world_normal(inst, v.normal), 0.0)).xyz;
    out.view_tangent = vec4f((u_view.view * vec4f(instance_world_tangent(inst, v.tangent.xyz), 0.0)).xyz,
                             instance_world_handedness(inst, v.tangent.w));
    out.uv0 = v.uv;
    out.uv1 = v.uv1;
    out.instance = slot;
    out.color_offset = v.color - 1.0;
    return out;
}

fn pick_uv(in: VsOut, uv_set: u32) -> vec2f {
    return select(in.uv0, in.uv1, uv_set == 1u);
}

struct Surface {
    normal: vec3f,  // view space, unit, normal-mapped
    shading: ShadingInputs,
    alpha: f32,     // coverage: opacity × the base colour texel's alpha (transparent pass)
};

fn surface(in: VsOut, front: bool) -> Surface {
    let inst = instances[in.instance];
    var base = vec4f(1.0);
    var mr = vec4f(1.0);
    var nmap = vec3f(0.5, 0.5, 1.0);
    var occ = vec4f(1.0);
    var emi = vec4f(1.0);
    if (TEXTURED) {  // a constant: control flow stays uniform for the implicit derivatives
        base = textureSample(t_base, s_base, pick_uv(in, u_texset.uv_sets.x));
        mr = textureSample(t_mr, s_mr, pick_uv(in, u_texset.uv_sets.y));
        nmap = textureSample(t_normal, s_normal, pick_uv(in, u_texset.uv_sets.z)).rgb;
        occ = textureSample(t_occlusion, s_occlusion, pick_uv(in, u_texset.uv_sets.w));
        emi = textureSample(t_emissive, s_emissive, pick_uv(in, u_texset.extra.x));
    }
    base = base * (1.0 + in.color_offset);  // glTF COLOR_0 multiplies the base colour and its alpha
    if (MASKED && texset_alpha_cut(base.a + vertex_alpha_slack(in.color_offset.a))) {  // after every sample: their derivatives stay uniform
        discard;
    }
    var s: Surface;
    s.shading = shading_inputs(inst.albedo, inst.specular, inst.params, inst.emissive, base, mr, occ, emi);
    s.shading.emissive *= u_view.ambient.a;  // the settings' exposure → this frame's pre-exposure (lib/view.wgsl)
    if (inst.emissive.a > 0.5) {  // emissive_vertex_color (KHR_materials_unlit): COLOR_0 tints the emission too
        s.shading.emissive *= 1.0 + in.color_offset.rgb;
    }
    s.alpha = bitcast<f32>(u_texset.extra.z) * base.a;
    var n = safe_normalize(in.view_normal, vec3f(0.0, 0.0, 1.0));
    var t = in.view_tangent.xyz;
    let kind = select(0u, u_texset.extra.y, TEXTURED);
    // the tangent as interpolated: perturb_normal_tangent keeps the geometric normal where it is
    // zero or along n (a fallback axis made one of the view's, so the shading turned with the camera:
    // found in review)
    if (kind == 1u) {
        n = perturb_normal_tangent(n, t, in.view_tangent.w, nmap, inst.params.z);
    } else if (kind == 2u) {
        let d = (nmap.xy - 0.5) * (2.0 * DERIVATIVE_RANGE) * inst.params.z;
        let ts = derivative_to_tangent(d);
        n = perturb_normal_tangent(n, t, in.view_tangent.w, ts * 0.5 + 0.5, 1.0);
    }
    // a back face (drawn only for double-sided materials) reverses the whole shading normal — the
    // mapped one, as glTF asks; flipping only the geometric normal would mirror the map's tilt
    s.normal = select(-n, n, front);
    return s;
}

// The depth-only passes of MASKED variants: the fragment survives where the material's alpha
// test passes (the same texel, so the same holes, as surface()).
@fragment
fn fs_mask(in: VsOut) {
    var alpha = 1.0;
    if (TEXTURED) {
        alpha = textureSample(t_base, s_base, pick_uv(in, u_texset.uv_sets.x)).a;
    }
    if (texset_alpha_cut(alpha * (1.0 + in.color_offset.a) + vertex_alpha_slack(in.color_offset.a))) {
        discard;
    }
}

// Shading position rebuilt from this fragment's depth exactly as the screen-space light passes
// rebuild it from the depth buffer, so the renderers differ only in what they store.
fn shading_position(in: VsOut) -> vec3f {
    return view_position_from_depth(in.clip.xy * u_view.viewport.zw, in.clip.z, u_view.inv_proj);
}

// a = (instance slot mod 65535) + 1: ≥ 1 ("covered"), the slot + 1 itself below 65535 (fs_resolve is
// used only there); beyond, lpp_light_ms's "same object" test wraps (slots 65535 apart look alike)
@fragment
fn fs_geometry(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4u {
    let s = surface(in, front);
    return vec4u(oct_encode_u16(s.normal), encode_power(s.shading.power), slot_tag(in.instance));
}

fn slot_tag(slot: u32) -> u32 {
    return slot % 65535u + 1u;
}

// The Light Pre-Pass resolve of shading inputs `s` with the light buffer texel `light` (fs_lpp, fs_resolve).
fn lpp_resolve(s: ShadingInputs, light_in: vec4f) -> vec4f {
    // the fp16 light buffer saturates at 65504 (× LIGHT_BUFFER_SCALE exposed lux): a driver that
    // stores inf there would make chroma(inf) NaN; lavapipe clamps, and so does this
    let light = min(light_in, vec4f(65504.0)) * (1.0 / LIGHT_BUFFER_SCALE);
    let radiance = lpp_blinn_phong(light, u_view.ambient.rgb * s.occlusion, s.albedo, s.specular, s.power);
    return vec4f(radiance + s.emissive, 1.0);
}

@fragment
fn fs_lpp(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    return lpp_shade(vec2i(in.clip.xy), surface(in, front).shading);
}

// lpp_resolve at pixel px with the screen-space ambient occlusion there
fn lpp_shade(px: vec2i, inputs: ShadingInputs) -> vec4f {
    var s = inputs;
    s.occlusion *= ssao_at(px);
    return lpp_resolve(s, textureLoad(t_light, px, 0));
}

// MSAA (the material pass multisampled, the light buffer not): a fragment is shaded once per pixel
// for the samples its triangle covers, also where the pixel's centre — what the light buffer holds —
// shows another surface: the background at a silhouette (no light there: the rim came out unlit)
// or an object behind or in front. Such a fragment takes the light of the nearest pixel of its own
// object (G-buffer normals alpha = slot_tag of the instance slot): the 4 neighbours, then the diagonals; the
// pixel's own light where none is.
fn lpp_light_ms(px: vec2i, slot: u32) -> vec4f {
    let own = slot_tag(slot);
    if (textureLoad(t_gnormals, px, 0).a == own) {
        return textureLoad(t_light, px, 0);
    }
    let last = vec2i(textureDimensions(t_light)) - 1;
    var q = px;
    for (var k = 0; k < 8; k++) {
        // the 4 neighbours (k < 4: ±x, ±y), then the diagonals — offsets from k arithmetically: a
        // constant array indexed by k lives in scratch memory on llvmpipe (twice the pass's extra cost)
        let s = 1 - 2 * (k & 1);
        let off = select(vec2i(select(0, s, k < 2), select(0, s, k >= 2)), vec2i(s, 1 - 2 * ((k >> 1) & 1)), k >= 4);
        let n = clamp(px + off, vec2i(0), last);
        if (textureLoad(t_gnormals, n, 0).a == own) {
            q = n;
            break;
        }
    }
    return textureLoad(t_light, q, 0);
}

fn lpp_shade_ms(px: vec2i, slot: u32, inputs: ShadingInputs) -> vec4f {
    var s = inputs;
    s.occlusion *= ssao_at(px);
    return lpp_resolve(s, lpp_light_ms(px, slot));
}

@fragment
fn fs_lpp_ms(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    return lpp_shade_ms(vec2i(in.clip.xy), in.instance, surface(in, front).shading);
}

// The *_albedo entry points also write the linear albedo and the material's occlusion (location 1:
// rgb, a — as deferred's G-buffer) for one bounce of screen-space indirect light (passes/ssgi.py),
// which the Light Pre-Pass and forward frames do not keep otherwise.
struct ShadedAlbedo {
    @location(0) color: vec4f,
    @location(1) albedo: vec4f,
};

@fragment
fn fs_lpp_albedo(in: VsOut, @builtin(front_facing) front: bool) -> ShadedAlbedo {
    let s = surface(in, front).shading;
    return ShadedAlbedo(lpp_shade(vec2i(in.clip.xy), s), vec4f(s.albedo, s.occlusion));
}

@fragment
fn fs_lpp_albedo_ms(in: VsOut, @builtin(front_facing) front: bool) -> ShadedAlbedo {
    let s = surface(in, front).shading;
    return ShadedAlbedo(lpp_shade_ms(vec2i(in.clip.xy), in.instance, s), vec4f(s.albedo, s.occlusion));
}

// The full-screen triangle at depth 0: with test `less` against the geometry depth it covers
// exactly the pixels geometry was drawn on.
@vertex
fn vs_fullscreen(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4f {
    return fullscreen_position(vi, 0.0);
}

// fs_lpp of the untextured variant at the pixel's winning instance: the same inputs (the instance's
// constants, white textures, the light buffer at the pixel), the same arithmetic, so the same
// value. Pixels of textured instances (slots from u_resolve.x on) are left to fs_lpp.
fn resolve_inputs(px: vec2i) -> ShadingInputs {
    let slot = textureLoad(t_gnormals, px, 0).a - 1u;
    if (slot >= u_resolve.x) {
        discard;
    }
    let inst = instances[slot];
    let white = vec4f(1.0);
    var si = shading_inputs(inst.albedo, inst.specular, inst.params, inst.emissive, white, white, white, white);
    si.emissive *= u_view.ambient.a;  // as surface() does
    return si;
}

@fragment
fn fs_resolve(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let px = vec2i(frag.xy);
    return lpp_shade(px, resolve_inputs(px));
}

@fragment
fn fs_resolve_albedo(@builtin(position) frag: vec4f) -> ShadedAlbedo {
    let px = vec2i(frag.xy);
    let s = resolve_inputs(px);
    return ShadedAlbedo(lpp_shade(px, s), vec4f(s.albedo, s.occlusion));
}

// Whether a light's shadow can matter here (as passes/light_common.wgsl: E > 0 and N·L > 0).
fn forward_shadow_needed(inc: Incident, n: vec3f) -> bool {
    return max(inc.e.r, max(inc.e.g, inc.e.b)) > 0.0 && dot(n, inc.l) > 0.0;
}

// The geometric normal of the fragment's facet (view space, towards the eye): the shadow lookups'
// slope bias (lib/shadows.wgsl shadow_offset_position). The transparent pass takes it from the
// derivatives of the position (call it first, in uniform control flow); the forward pass rebuilds it
// from its depth pre-pass as the screen-space light passes do from theirs (lib/gbuffer.wgsl
// facet_from_neighbours), so the renderers bias alike (the derivatives' exact facet and the rebuilt
// one differ where a pixel's neighbour lies on the next facet or surface).
fn derivative_facet_normal(in: VsOut) -> vec3f {
    let p = shading_position(in);
    let c = cross_direction(dpdx(p), dpdy(p));  // (derivatives of any size)
    let g = select(vec3f(0.0, 0.0, 1.0), c, dot(c, c) > 0.5);
    return select(-g, g, dot(g, -p) >= 0.0);
}

fn any_shadowed() -> bool {
    return light_counts.shadowed.x + light_counts.shadowed.y + light_counts.shadowed.z > 0u;
}

// The facet normal from the forward depth pre-pass and the depths `d` of the pixel's neighbours
// (NEIGHBOURS order; 0, no surface, for one outside the frame) that prepass_facet_normal /
// _ms read — one function per texture type, so each entry point uses only the binding its
// pipeline layout has; n itself where no light has a shadow map (the facet is only theirs).
fn prepass_facet(in: VsOut, n: vec3f, d: vec4f, at: vec2f) -> vec3f {
    let px = vec2i(in.clip.xy);
    let p = shading_position(in);
    var nb: array<vec4f, 4>;
    for (var k = 0; k < 4; k++) {
        nb[k] = facet_neighbour(px + NEIGHBOURS[k], at, d[k], true, p.z, u_view.viewport, u_view.inv_proj);
    }
    return facet_from_neighbours(p, nb[0], nb[1], nb[2], nb[3], safe_normalize(-p, vec3f(0.0, 0.0, 1.0)), n);
}

fn prepass_facet_normal(in: VsOut, n: vec3f) -> vec3f {
    if (!any_shadowed()) {
        return n;
    }
    let size = vec2i(textureDimensions(t_scene_depth));
    var d: vec4f;
    for (var k = 0; k < 4; k++) {
        let q = vec2i(in.clip.xy) + NEIGHBOURS[k];
        d[k] = select(0.0, textureLoad(t_scene_depth, clamp(q, vec2i(0), size - 1), 0), all(q >= vec2i(0) & q < size));
    }
    return prepass_facet(in, n, d, vec2f(0.5));
}

// (sample 0 of each pixel, at its place in the standard 4× pattern: (0.375, 0.125)); `fallback` where
// neither neighbour on an axis has its sample 0 on a surface — along an edge that crosses the pixels'
// tops — the fragment's own facet from derivatives (the shading normal there brought back the acne
// along the floor's far edge)
fn prepass_facet_normal_ms(in: VsOut, fallback: vec3f) -> vec3f {
    let n = fallback;
    if (!any_shadowed()) {
        return n;
    }
    let size = vec2i(textureDimensions(t_scene_depth_ms));
    var d: vec4f;
    for (var k = 0; k < 4; k++) {
        let q = vec2i(in.clip.xy) + NEIGHBOURS[k];
        d[k] = select(0.0, textureLoad(t_scene_depth_ms, clamp(q, vec2i(0), size - 1), 0), all(q >= vec2i(0) & q < size));
    }
    return prepass_facet(in, n, d, MSAA4_SAMPLE0);
}

const MSAA4_SAMPLE0 = vec2f(0.375, 0.125);  // WebGPU's standard sample positions (the only MSAA is 4×)

const NEIGHBOURS = array<vec2i, 4>(vec2i(-1, 0), vec2i(1, 0), vec2i(0, -1), vec2i(0, 1));  // x0, x1, y0, y1

// The forward pass (depth pre-pass at binding 8, multisampled at 9): radiance, and the albedo SSGI reads.
fn forward_surface(in: VsOut, front: bool) -> Surface {
    var sf = surface(in, front);
    sf.shading.occlusion *= ssao_at(vec2i(in.clip.xy));
    return sf;
}

@fragment
fn fs_forward(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    let sf = forward_surface(in, front);
    return vec4f(forward_radiance(in, sf, prepass_facet_normal(in, sf.normal)), 1.0);
}

@fragment
fn fs_forward_ms(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    let own = derivative_facet_normal(in);
    let sf = forward_surface(in, front);
    return vec4f(forward_radiance(in, sf, prepass_facet_normal_ms(in, own)), 1.0);
}

// the material's own occlusion with the albedo (SSGI applies SSAO's itself)
@fragment
fn fs_forward_albedo(in: VsOut, @builtin(front_facing) front: bool) -> ShadedAlbedo {
    let sf = surface(in, front);
    var lit = sf;
    lit.shading.occlusion *= ssao_at(vec2i(in.clip.xy));
    return ShadedAlbedo(vec4f(forward_radiance(in, lit, prepass_facet_normal(in, sf.normal)), 1.0),
                        vec4f(sf.shading.albedo, sf.shading.occlusion));
}

@fragment
fn fs_forward_albedo_ms(in: VsOut, @builtin(front_facing) front: bool) -> ShadedAlbedo {
    let own = derivative_facet_normal(in);
    let sf = surface(in, front);
    var lit = sf;
    lit.shading.occlusion *= ssao_at(vec2i(in.clip.xy));
    return ShadedAlbedo(vec4f(forward_radiance(in, lit, prepass_facet_normal_ms(in, own)), 1.0),
                        vec4f(sf.shading.albedo, sf.shading.occlusion));
}

// Blended materials (passes/transparent.py): forward-lit, hidden where the opaque scene is nearer
// (reverse-Z: larger; its depth read here, so a multisampled one serves too — sample 0), and
// premultiplied by their coverage for the "over" blend.
fn transparent(in: VsOut, front: bool, scene_depth: f32) -> vec4f {
    let g = derivative_facet_normal(in);
    let sf = surface(in, front);  // every texture sample (and derivative) before the discard
    if (scene_depth > in.clip.z) {
        discard;
    }
    return vec4f(forward_radiance(in, sf, g) * sf.alpha, sf.alpha);
}

@group(0) @binding(8) var t_scene_depth: texture_depth_2d;  // fs_transparent, fs_forward(_albedo)
@group(0) @binding(9) var t_scene_depth_ms: texture_depth_multisampled_2d;  // fs_transparent_ms, fs_forward(_albedo)_ms

@fragment
fn fs_transparent(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    return transparent(in, front, textureLoad(t_scene_depth, vec2i(in.clip.xy), 0));
}

@fragment
fn fs_transparent_ms(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    return transparent(in, front, textureLoad(t_scene_depth_ms, vec2i(in.clip.xy), 0));
}

// Multisampled (passes/transparent.py, msaa > 1): the renderer's depth is the pass's read-only
// depth attachment, tested per sample (`greater-equal`, as transparent's own test); shaded once
// per pixel, written to the samples it covers.
@fragment
fn fs_transparent_msaa(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    let g = derivative_facet_normal(in);
    let sf = surface(in, front);
    return vec4f(forward_radiance(in, sf, g) * sf.alpha, sf.alpha);
}

// Radiance of a surface fragment lit by every light (forward: fs_forward, fs_transparent); g its
// facet's geometric normal (facet_normal).
fn forward_radiance(in: VsOut, sf: Surface, g: vec3f) -> vec3f {
    let s = sf.shading;
    let n = sf.normal;
    let p = shading_position(in);
    let v = safe_normalize(-p, vec3f(0.0, 0.0, 1.0));
    var c = u_view.ambient.rgb * s.occlusion * s.albedo + s.emissive;
    // shadowed lights are packed first: their loop does the lookups, the rest stay a tight loop
    // (a lookup branch inside one loop made lavapipe's plain-light loop ~3× slower)
    for (var i = 0u; i < light_counts.shadowed.x; i++) {
        var inc = incident_directional(directional_lights[i]);
        if (forward_shadow_needed(inc, n)) {
            inc.e *= shadow_directional(i, p, n, g, inc.l);
        }
        c += blinn_phong(n, inc.l, v, inc.e, s.albedo, s.specular, s.power);
    }
    for (var i = light_counts.shadowed.x; i < light_counts.directional; i++) {
        let inc = incident_directional(directional_lights[i]);
        c += blinn_phong(n, inc.l, v, inc.e, s.albedo, s.specular, s.power);
    }
    for (var i = 0u; i < light_counts.shadowed.y; i++) {
        var inc = incident_point(point_lights[i], p);
        if (forward_shadow_needed(inc, n)) {
            inc.e *= shadow_point(i, p, n, g, inc.l);
        }
        c += blinn_phong(n, inc.l, v, inc.e, s.albedo, s.specular, s.power);
    }
    for (var i = light_counts.shadowed.y; i < light_counts.point; i++) {
        let inc = incident_point(point_lights[i], p);
        c += blinn_phong(n, inc.l, v, inc.e, s.albedo, s.specular, s.power);
    }
    for (var i = 0u; i < light_counts.shadowed.z; i++) {
        var inc = incident_spot(spot_lights[i], p);
        if (forward_shadow_needed(inc, n)) {
            inc.e *= shadow_spot(i, p, n, g, inc.l);
        }
        c += blinn_phong(n, inc.l, v, inc.e, s.albedo, s.specular, s.power);
    }
    for (var i = light_counts.shadowed.z; i < light_counts.spot; i++) {
        let inc = incident_spot(spot_lights[i], p);
        c += blinn_phong(n, inc.l, v, inc.e, s.albedo, s.specular, s.power);
    }
    return c;
}

struct GBuffer {
    @location(0) normals: vec4u,   // as geometry.normals: oct normal (rg), power (b), covered (a)
    @location(1) albedo: vec4f,    // linear albedo (rgb), ambient occlusion (a)
    @location(2) specular: vec4f,  // linear specular colour (rgb)
    @location(3) emissive: vec4f,  // emissive (rgb), relative to the exposure
};

@fragment
fn fs_gbuffer(in: VsOut, @builtin(front_facing) front: bool) -> GBuffer {
    let sf = surface(in, front);
    var g: GBuffer;
    g.normals = vec4u(oct_encode_u16(sf.normal), encode_power(sf.shading.power), 1u);
    g.albedo = vec4f(sf.shading.albedo, sf.shading.occlusion);
    g.specular = vec4f(sf.shading.specular, 1.0);
    g.emissive = vec4f(sf.shading.emissive, 1.0);
    return g;
}
