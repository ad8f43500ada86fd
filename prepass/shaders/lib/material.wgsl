// lib/material.wgsl — from material parameters and texture samples to the shading inputs
// (albedo, specular colour, Blinn-Phong power, ambient occlusion, emission). Pure functions.
//
// pbr (glTF metallic-roughness) is mapped onto the Blinn-Phong model of lib/lighting.wgsl:
//   albedo = base·(1 − metallic), specular = mix(0.04, base, metallic),
//   n = clamp(2/α² − 2, 1, 2048), α = roughness²  (numpy mirror: scene/materials.py pbr_to_blinn)

const MODEL_BLINN: f32 = 0.0;
const MODEL_PBR: f32 = 1.0;

struct ShadingInputs {
    albedo: vec3f,
    specular: vec3f,
    power: f32,
    occlusion: f32,   // multiplies the ambient term
    emissive: vec3f,  // relative to the exposure
};

fn pbr_power(roughness: f32) -> f32 {
    let a = roughness * roughness;
    return clamp(2.0 / max(a * a, 1e-8) - 2.0, 1.0, 2048.0);
}

// albedo/specular/params/emissive: the instance's material row; base_tex (rgba, linear),
// mr_tex (metallic in b, roughness in g), occ_tex (r), emissive_tex (rgb, linear): texture
// samples, white where the material has no texture.
fn shading_inputs(albedo: vec4f, specular: vec4f, params: vec4f, emissive: vec4f,
                  base_tex: vec4f, mr_tex: vec4f, occ_tex: vec4f, emissive_tex: vec4f) -> ShadingInputs {
    var s: ShadingInputs;
    let base = albedo.rgb * base_tex.rgb;
    if (params.x == MODEL_PBR) {
        let metallic = clamp(albedo.a * mr_tex.b, 0.0, 1.0);
        let roughness = clamp(params.y * mr_tex.g, 0.0, 1.0);
        s.albedo = base * (1.0 - metallic);
        s.specular = mix(vec3f(0.04), base, metallic);
        s.power = pbr_power(roughness);
    } else {
        s.albedo = base;
        s.specular = specular.rgb;
        s.power = specular.a;
    }
    // the power every renderer shades with is the G-buffer's 12.4 fixed point (lib/normals.wgsl
    // encode_power, 1/16 steps): the Light Pre-Pass takes its lobe from the G-buffer and its
    // normalisation from here, forward and deferred shade the same value (found in review: a
    // power of 1.03 — and any PBR power — put 6.7/255 between lightprepass and forward)
    s.power = round(clamp(s.power, 0.0, 4095.9375) * 16.0) / 16.0;
    s.occlusion = mix(1.0, occ_tex.r, params.w);
    s.emissive = emissive.rgb * emissive_tex.rgb;
    return s;
}

// Tangent-space normal mapping: `sample` is the texture's rgb in [0, 1]; xy scaled by `scale`
// (glTF normalTexture.scale). n, t are unit; `sign` is the bitangent handedness (tangent.w).
fn perturb_normal_tangent(n: vec3f, t: vec3f, sign: f32, sample: vec3f, scale: f32) -> vec3f {
    var ts = sample * 2.0 - 1.0;
    ts = vec3f(ts.xy * scale, ts.z);
    // scaled by its largest component first (the result is normalised): a scale of 1e20, which a
    // material takes, overflowed |m| to inf and the normal to 0 — black (found in review)
    ts = ts / max(max(abs(ts.x), abs(ts.y)), max(abs(ts.z), 1e-30));
    let tt = t - n * dot(n, t);
    let tl = length(tt);
    if (tl <= 1e-4 * length(t) || tl < 1e-12) {
        return n;  // degenerate tangent frame: keep the geometric normal
    }
    let tn = tt / tl;
    let b = cross(n, tn) * sign;
    let m = tn * ts.x + b * ts.y + n * ts.z;
    let ml = length(m);
    return select(n, m / ml, ml > 1e-12);
}

// glTF alphaMode MASK: a fragment is cut out (discarded) where its alpha — the material's opacity
// (baseColorFactor.a) × the base colour texel's alpha — is below the cutoff; alpha equal to the
// cutoff is kept.
fn alpha_cut(opacity: f32, texel_alpha: f32, cutoff: f32) -> bool {
    return opacity * texel_alpha < cutoff;
}
