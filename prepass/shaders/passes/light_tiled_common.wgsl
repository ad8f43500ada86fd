// passes/light_tiled_common.wgsl — what the two tiled light passes share (included by
// passes/light_tiled.wgsl and passes/light_tiled_subgroup.wgsl; see the first for the method):
// the parameters, the tile list, the bindings, the light-vs-tile tests, and a column of 8 pixels
// with its loads, light sums and stores.
//
// Defines: POINT_LIGHTS, SPOT_LIGHTS, DIRECTIONAL_LIGHTS (bool: the pass sums lights of that type).
// SLOTS (int, 8 or 4): how many of a Column's texels are shaded — t0 … t7, or t0 … t3 for
// light_tiled_subgroup.wgsl's sparse tiles; a constant, so the compiler drops the unused half.

#include "lib/gbuffer.wgsl"
#include "lib/lights.wgsl"

struct TiledParams {
    point: vec4u,        // first, end, words (⌈(end − first)/32⌉), 0
    spot: vec4u,         // first, end, words, 0
    directional: vec4u,  // first, end, 0, 0
    tiles: vec4u,        // tiles across, tiles down, stride (point words + spot words), grid width
                         // (workgroups per row of a dispatch: the device's per-dimension limit)
    lobe: vec4f,         // x: the specular cutoff (lobe_cone; 0 keeps every lobe), yzw 0
};

// The indirect dispatch of cs_shade and the tiles it shades (written by the cull; the pass resets
// the header to (0, 1, 1, 0) every frame).
struct TileList {
    groups: atomic<u32>,    // workgroups of cs_shade, (x, y): ⌈count / SHADE_TILES⌉ in rows of
    groups_y: atomic<u32>,  // the grid width (a dispatch dimension is limited, 65535 by default)
    groups_z: u32,
    count: atomic<u32>,
    tiles: array<u32>,
};

struct ListedTiles {  // the same buffer, read by cs_shade
    groups: u32,
    groups_y: u32,
    groups_z: u32,
    count: u32,
    tiles: array<u32>,
};

const TILE: u32 = 8u;
const SHADE_TILES: u32 = 4u;  // tiles per cs_shade workgroup (8 invocations each)

@group(0) @binding(0) var<uniform> u_view: View;
@group(0) @binding(1) var<uniform> params: TiledParams;
@group(0) @binding(2) var<storage, read> point_lights: array<Light>;
@group(0) @binding(3) var<storage, read> spot_lights: array<Light>;
@group(0) @binding(4) var<storage, read> directional_lights: array<Light>;
@group(0) @binding(5) var t_depth: texture_depth_2d;
@group(0) @binding(6) var t_normals: texture_2d<u32>;
@group(0) @binding(9) var out_lights: texture_storage_2d<rgba16float, write>;
@group(0) @binding(10) var<storage, read_write> tile_list_rw: TileList;
@group(0) @binding(11) var<storage, read> tile_list: ListedTiles;

// Squared distance from c to the box [lo, hi] (0 inside).
fn box_distance2(c: vec3f, lo: vec3f, hi: vec3f) -> f32 {
    let d = max(max(lo - c, c - hi), vec3f(0.0));
    return dot(d, d);
}

fn point_reaches(light: Light, lo: vec3f, hi: vec3f) -> bool {
    let r = light.position_range.w;
    return box_distance2(light.position_range.xyz, lo, hi) <= r * r;
}

// The smallest sphere around the spherical sector a spot light reaches (apex p, axis d, range r,
// half angle θ): for θ > 45° radius R = r·sinθ at p + s·d with s = r·cosθ, else R = s = r/(2cosθ)
// (through the apex and the cap's rim). It touches the box where its point q nearest the centre
// has |q − p − s·d|² ≤ R², tested as |q'|² − 2s·(d·q') + (s − R)(s + R) ≤ 0 with q' = q − p: the
// centre itself is never formed, whose coordinates lose the tile's offset from the apex once s is
// ~10⁷ times it (a 10¹¹ m spot 2 m above a floor culled every tile, found in review).
fn spot_reaches(light: Light, lo: vec3f, hi: vec3f) -> bool {
    let r = light.position_range.w;
    let cos_t = max(light.direction_cos_outer.w, 1e-4);
    let d = light.direction_cos_outer.xyz;
    var s: f32;
    var radius: f32;
    if (cos_t < 0.70710678) {
        s = r * cos_t;
        radius = r * sqrt(max(1.0 - cos_t * cos_t, 0.0));
    } else {
        radius = r / (2.0 * cos_t);
        s = radius;
    }
    let lo_p = lo - light.position_range.xyz;  // the box, apex-relative
    let hi_p = hi - light.position_range.xyz;
    let q = clamp(d * s, lo_p, hi_p);           // its point nearest the centre (exact: a clamp)
    return dot(q, q) - 2.0 * s * dot(d, q) + (s - radius) * (s + radius) <= 0.0;
}

// Can a light at p.xyz (range p.w) fall on the front of a surface point of the tile? An upper
// bound of N·(p − P) over the box of the tile's points P and the box of its normals N: per
// component the largest product of the two intervals. At or below 0 (less a rounding margin)
// every pixel of the tile has N·L ≤ 0, where the shading model gives exactly 0.
fn faces(p: vec4f, lo: vec3f, hi: vec3f, nlo: vec3f, nhi: vec3f) -> bool {
    let a0 = p.xyz - hi;
    let a1 = p.xyz - lo;
    let m = max(max(nlo * a0, nlo * a1), max(nhi * a0, nhi * a1));
    // the margin is relative to the range: a bound near 0 comes from a thin box and small terms,
    // so whatever it could cull wrongly is rounding noise
    return m.x + m.y + m.z > -1e-5 * p.w;
}

// The (x, y) workgroup grid of an indirect cs_shade dispatch that reaches list entry `slot`
// (SHADE_TILES entries per workgroup, the workgroups in rows of the grid width); a list's header
// takes the atomic maximum over its entries.
fn grid_reaching(slot: u32) -> vec2u {
    let group = slot / SHADE_TILES;
    return vec2u(min(group + 1u, params.tiles.w), group / params.tiles.w + 1u);
}

// Appends a tile with a surface to the list cs_shade is dispatched over.
fn list_tile(tile: u32) {
    let slot = atomicAdd(&tile_list_rw.count, 1u);
    tile_list_rw.tiles[slot] = tile;
    let grid = grid_reaching(slot);
    atomicMax(&tile_list_rw.groups, grid.x);
    atomicMax(&tile_list_rw.groups_y, grid.y);
}

// The listed tile of cs_shade's invocation `slot` (SHADE_TILES per workgroup, the workgroups in
// rows of the grid width); the grid's last row may run past the list, hence `valid`.
struct Slot {
    tile: u32,
    valid: bool,
};

fn listed_tile(wg: vec3u, index: u32) -> Slot {
    let slot = (wg.y * params.tiles.w + wg.x) * SHADE_TILES + index;
    return Slot(tile_list.tiles[min(slot, max(tile_list.count, 1u) - 1u)], slot < tile_list.count);
}

// One pixel of the accumulation: its surface, whether it has one, and its sum so far.
struct Texel {
    surface: Surface,
    covered: bool,  // a surface (not the background)
    sum: vec4f,
};

// The 8 pixels (a column of a tile) one invocation shades: a light's loads serve 8 evaluations.
struct Column {
    t0: Texel, t1: Texel, t2: Texel, t3: Texel, t4: Texel, t5: Texel, t6: Texel, t7: Texel,
};

fn load_texel(px: vec2i) -> Texel {
    let depth = textureLoad(t_depth, px, 0);
    let uv = (vec2f(px) + 0.5) * u_view.viewport.zw;
    return Texel(gbuffer_surface(uv, depth, textureLoad(t_normals, px, 0), u_view.inv_proj), depth > 0.0, vec4f(0.0));
}

// Column x from row y down; pixels past the frame's edge repeat its last row or column.
fn load_column(x: i32, y: i32, last: vec2i) -> Column {
    return Column(load_texel(min(vec2i(x, y), last)), load_texel(min(vec2i(x, y + 1), last)),
                  load_texel(min(vec2i(x, y + 2), last)), load_texel(min(vec2i(x, y + 3), last)),
                  load_texel(min(vec2i(x, y + 4), last)), load_texel(min(vec2i(x, y + 5), last)),
                  load_texel(min(vec2i(x, y + 6), last)), load_texel(min(vec2i(x, y + 7), last)));
}

fn store_texel(px: vec2i, t: Texel, size: vec2u) {
    if (all(vec2u(px) < size)) {
        textureStore(out_lights, px, select(vec4f(0.0), t.sum * LIGHT_BUFFER_SCALE, t.covered));
    }
}

fn store_column(c: Column, x: i32, y: i32, size: vec2u) {
    store_texel(vec2i(x, y), c.t0, size);
    store_texel(vec2i(x, y + 1), c.t1, size);
    store_texel(vec2i(x, y + 2), c.t2, size);
    store_texel(vec2i(x, y + 3), c.t3, size);
    store_texel(vec2i(x, y + 4), c.t4, size);
    store_texel(vec2i(x, y + 5), c.t5, size);
    store_texel(vec2i(x, y + 6), c.t6, size);
    store_texel(vec2i(x, y + 7), c.t7, size);
}

fn point_term(q: PreparedLight, s: Surface) -> vec4f {
    return lpp_point_term(q, s.position, s.normal, s.view_dir, s.n_dot_v, s.power);
}

fn add_point(c: ptr<function, Column>, q: PreparedLight) {
    (*c).t0.sum += point_term(q, (*c).t0.surface);
    (*c).t1.sum += point_term(q, (*c).t1.surface);
    (*c).t2.sum += point_term(q, (*c).t2.surface);
    (*c).t3.sum += point_term(q, (*c).t3.surface);
    if (SLOTS == 8) {
        (*c).t4.sum += point_term(q, (*c).t4.surface);
        (*c).t5.sum += point_term(q, (*c).t5.surface);
        (*c).t6.sum += point_term(q, (*c).t6.surface);
        (*c).t7.sum += point_term(q, (*c).t7.surface);
    }
}

fn spot_term(q: PreparedLight, s: Surface) -> vec4f {
    return lpp_spot_term(q, s.position, s.normal, s.view_dir, s.n_dot_v, s.power);
}

fn add_spot(c: ptr<function, Column>, q: PreparedLight) {
    (*c).t0.sum += spot_term(q, (*c).t0.surface);
    (*c).t1.sum += spot_term(q, (*c).t1.surface);
    (*c).t2.sum += spot_term(q, (*c).t2.surface);
    (*c).t3.sum += spot_term(q, (*c).t3.surface);
    if (SLOTS == 8) {
        (*c).t4.sum += spot_term(q, (*c).t4.surface);
        (*c).t5.sum += spot_term(q, (*c).t5.surface);
        (*c).t6.sum += spot_term(q, (*c).t6.surface);
        (*c).t7.sum += spot_term(q, (*c).t7.surface);
    }
}

// The same lights without their specular lobe (a tile where lobe_reaches says it is negligible):
// the sums' rgb get the same values, their a nothing.
fn add_point_diffuse(c: ptr<function, Column>, q: PreparedLight) {
    (*c).t0.sum += vec4f(lpp_point_diffuse(q, (*c).t0.surface.position, (*c).t0.surface.normal), 0.0);
    (*c).t1.sum += vec4f(lpp_point_diffuse(q, (*c).t1.surface.position, (*c).t1.surface.normal), 0.0);
    (*c).t2.sum += vec4f(lpp_point_diffuse(q, (*c).t2.surface.position, (*c).t2.surface.normal), 0.0);
    (*c).t3.sum += vec4f(lpp_point_diffuse(q, (*c).t3.surface.position, (*c).t3.surface.normal), 0.0);
    if (SLOTS == 8) {
        (*c).t4.sum += vec4f(lpp_point_diffuse(q, (*c).t4.surface.position, (*c).t4.surface.normal), 0.0);
        (*c).t5.sum += vec4f(lpp_point_diffuse(q, (*c).t5.surface.position, (*c).t5.surface.normal), 0.0);
        (*c).t6.sum += vec4f(lpp_point_diffuse(q, (*c).t6.surface.position, (*c).t6.surface.normal), 0.0);
        (*c).t7.sum += vec4f(lpp_point_diffuse(q, (*c).t7.surface.position, (*c).t7.surface.normal), 0.0);
    }
}

fn add_spot_diffuse(c: ptr<function, Column>, q: PreparedLight) {
    (*c).t0.sum += vec4f(lpp_spot_diffuse(q, (*c).t0.surface.position, (*c).t0.surface.normal), 0.0);
    (*c).t1.sum += vec4f(lpp_spot_diffuse(q, (*c).t1.surface.position, (*c).t1.surface.normal), 0.0);
    (*c).t2.sum += vec4f(lpp_spot_diffuse(q, (*c).t2.surface.position, (*c).t2.surface.normal), 0.0);
    (*c).t3.sum += vec4f(lpp_spot_diffuse(q, (*c).t3.surface.position, (*c).t3.surface.normal), 0.0);
    if (SLOTS == 8) {
        (*c).t4.sum += vec4f(lpp_spot_diffuse(q, (*c).t4.surface.position, (*c).t4.surface.normal), 0.0);
        (*c).t5.sum += vec4f(lpp_spot_diffuse(q, (*c).t5.surface.position, (*c).t5.surface.normal), 0.0);
        (*c).t6.sum += vec4f(lpp_spot_diffuse(q, (*c).t6.surface.position, (*c).t6.surface.normal), 0.0);
        (*c).t7.sum += vec4f(lpp_spot_diffuse(q, (*c).t7.surface.position, (*c).t7.surface.normal), 0.0);
    }
}

// -- the specular cull -----------------------------------------------------------------------
// A tile drops a light's specular lobe where (n+8)/(8π)·(N·H)^n ≤ c, the cutoff (params.lobe.x,
// option `specular_cutoff`), at every one of its pixels — the lobe with the normalisation the
// material pass applies: the tile adds that light's diffuse term only, without the lobe (its N·H,
// pow and sum: over half of an evaluation on llvmpipe). The specular radiance dropped at a pixel is at
// most c · specular · L.rgb, L.rgb the pixel's light buffer (docs/lightprepass.md).

// Cones around what a tile's pixels can have: l within θl of the light seen from the box's
// centre, v within θv of the centre's view direction (both from the ball around the box of the
// points), N within θn of the axis of the box of the normals. N·H ≤ cos(∠(n̄, h̄) − θn − θh) for
// H = normalize(l + v), h̄ its cone's axis; the lobe is negligible where that angle is at least α
// (N·H ≤ cos α ⇒ every power in the tile gives at most the cutoff).
struct LobeCone {
    centre: vec3f,   // of the box of the tile's points (view space)
    radius: f32,     // of the ball around it (half the box's diagonal)
    view: vec3f,     // cos θv · v̄
    sin_view: f32,   // sin θv
    axis: vec3f,     // n̄
    cos_beta: f32,   // cos(θn + α)
    sin_beta: f32,   // sin(θn + α)
    keep: bool,      // no bound (θn + α ≥ 90°, or a tile around the eye): every lobe is kept
};

fn lobe_cone(lo: vec3f, hi: vec3f, nlo: vec3f, nhi: vec3f, pmin: f32, pmax: f32, cutoff: f32) -> LobeCone {
    var c: LobeCone;
    c.centre = 0.5 * (lo + hi);
    c.radius = 0.5 * length(hi - lo);
    let dist = length(c.centre);
    c.sin_view = min(c.radius / max(dist, 1e-30), 1.0);
    c.view = -c.centre / max(dist, 1e-30) * sqrt(max(1.0 - c.sin_view * c.sin_view, 0.0));
    let nc = 0.5 * (nlo + nhi);
    c.axis = nc * inverseSqrt(max(dot(nc, nc), 1e-30));
    // the cone {x: ∠(x, n̄) ≤ θ} (θ < 90°) is convex: it holds the box if it holds its corners
    var cos_n = 1.0;
    for (var k = 0u; k < 8u; k++) {
        let corner = select(nlo, nhi, vec3<bool>((k & 1u) != 0u, (k & 2u) != 0u, (k & 4u) != 0u));
        cos_n = min(cos_n, dot(corner, c.axis) * inverseSqrt(max(dot(corner, corner), 1e-30)));
    }
    cos_n -= 1e-5;  // rounding
    // (n+8)/(8π)·x^n ≤ norm(pmax)·x^pmin for x ≤ 1 and n in [pmin, pmax]
    // (a cutoff flushed to 0 gives cos α = 0: every lobe kept)
    let cos_a = exp2(log2(cutoff / blinn_phong_norm(pmax)) / max(pmin, 1e-4));
    let sin_a = sqrt(max(1.0 - cos_a * cos_a, 0.0));
    let sin_n = sqrt(max(1.0 - cos_n * cos_n, 0.0));
    c.cos_beta = cos_n * cos_a - sin_n * sin_a;
    c.sin_beta = sin_n * cos_a + cos_n * sin_a;
    c.keep = !(cutoff > 0.0) || cos_n <= 0.0 || c.cos_beta <= 0.0 || c.sin_view >= 1.0 || dot(nc, nc) < 1e-12;
    return c;
}

// Can the specular lobe of a light at p be more than the cutoff at a pixel of the cone's tile?
fn lobe_reaches(c: LobeCone, p: vec3f) -> bool {
    let d = p - c.centre;
    let d2 = dot(d, d);
    let inv_d = inverseSqrt(max(d2, 1e-30));
    let sin_l = min(c.radius * inv_d, 1.0);
    // l + v lies in the ball of radius sin θl + sin θv around cos θl·l̄ + cos θv·v̄
    let s = d * (sqrt(max(1.0 - sin_l * sin_l, 0.0)) * inv_d) + c.view;
    let s2 = dot(s, s);
    let r = sin_l + c.sin_view;
    let inv_s = inverseSqrt(max(s2, 1e-30));
    let sin_h = min(r * inv_s, 1.0);
    let cos_h = sqrt(max(1.0 - sin_h * sin_h, 0.0));
    // ∠(n̄, h̄) ≥ θn + α + θh ⇔ cos ∠ ≤ cos(β + θh) (β, θh < 90°)
    let bound = c.cos_beta * cos_h - c.sin_beta * sin_h;
    return c.keep || sin_l >= 1.0 || r * r >= 0.999 * s2 || dot(c.axis, s) * inv_s > bound - 1e-5;
}

fn directional_term(light: Light, s: Surface) -> vec4f {
    let inc = incident_directional(light);
    return lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
}

// Every directional light (not culled: they light every tile), in index order.
fn add_directionals(c: ptr<function, Column>) {
    var i = params.directional.x;
    loop {  // the test at the end (see light_tiled.wgsl); the pass only runs this with ≥ 1 light
        let light = directional_lights[i];
        (*c).t0.sum += directional_term(light, (*c).t0.surface);
        (*c).t1.sum += directional_term(light, (*c).t1.surface);
        (*c).t2.sum += directional_term(light, (*c).t2.surface);
        (*c).t3.sum += directional_term(light, (*c).t3.surface);
        if (SLOTS == 8) {
            (*c).t4.sum += directional_term(light, (*c).t4.surface);
            (*c).t5.sum += directional_term(light, (*c).t5.surface);
            (*c).t6.sum += directional_term(light, (*c).t6.surface);
            (*c).t7.sum += directional_term(light, (*c).t7.surface);
        }
        i++;
        continuing {
            break if i >= params.directional.y;
        }
    }
}
