// passes/light_tiled.wgsl — Light Pre-Pass stage 2 with tiled light culling.
//
// Writes the same light buffer as passes/light_accumulation.wgsl — rgb = Σ E·N·L,
// a = Σ lum(E)·N·L·(N·H)^n — with the same shading model (lib/lights.wgsl lpp_point_term and
// lpp_spot_term are lpp_light_term with the per-light divisions done once), but sums every
// light of a pixel in fp32 registers and writes once, instead of blending one fp16 fragment per
// light volume.
//
//   cs_cull (one invocation per 8×8-pixel tile): the tile's depth range and the box of its
//     normals (background pixels add nothing). The box of its surface points is the box of the
//     tile's frustum between those depths. A light gets the tile's bit when its sphere (a spot
//     light: the sphere around its cone) touches that box and it can fall on the front of a
//     normal in the box (`faces`). Tiles with a surface are appended to a list whose length
//     sets the size of cs_shade's indirect dispatch.
//   cs_shade (8 invocations per listed tile, 8 pixels each — a column of the tile): each pixel
//     walks its tile's set bits in index order and sums those lights, plus every directional
//     light, then stores the sum into the light buffer (a storage texture; the pass cleared it,
//     and unlisted tiles keep the clear).
// The cost follows the pixels a light lights, not the pixels its volume covers on screen. The
// summation order is fixed, so the image is deterministic (the list's order is not, but every
// tile is summed alone).
//
// Written for what a CPU rasteriser (llvmpipe) does with it, measured in docs/lightprepass.md:
// it runs both sides of every branch under a lane mask and every loop body at least once, so
// the light types are compile-time constants (no loop for an absent type), the bit walks test
// at the end of the body (do-while: no masked extra light), the shading has no branch, and an
// invocation shades eight pixels so a light's loads serve eight evaluations.
//
// Lights with shadow maps are not handled here: params give, per type, the range [first, end)
// of packed lights this pass sums (the shadowed ones are packed first and drawn afterwards,
// additively, by the volume pipelines of passes/light_accumulation.wgsl).
//
// Defines: POINT_LIGHTS, SPOT_LIGHTS, DIRECTIONAL_LIGHTS (bool: the pass sums lights of that type).

#include "lib/gbuffer.wgsl"
#include "lib/lights.wgsl"

struct TiledParams {
    point: vec4u,        // first, end, words (⌈(end − first)/32⌉), 0
    spot: vec4u,         // first, end, words, 0
    directional: vec4u,  // first, end, 0, 0
    tiles: vec4u,        // tiles across, tiles down, stride (point words + spot words), grid width
                         // (workgroups per row of a dispatch: the device's per-dimension limit)
};

// The indirect dispatch of cs_shade and the tiles it shades (written by cs_cull; the pass resets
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
// half angle θ): for θ > 45° radius r·sinθ at p + r·cosθ·d, else radius r/(2cosθ) at
// p + d·r/(2cosθ) (through the apex and the cap's rim).
fn spot_reaches(light: Light, lo: vec3f, hi: vec3f) -> bool {
    let r = light.position_range.w;
    let cos_t = max(light.direction_cos_outer.w, 1e-4);
    let d = light.direction_cos_outer.xyz;
    var centre: vec3f;
    var radius: f32;
    if (cos_t < 0.70710678) {
        centre = light.position_range.xyz + d * (r * cos_t);
        radius = r * sqrt(max(1.0 - cos_t * cos_t, 0.0));
    } else {
        radius = r / (2.0 * cos_t);
        centre = light.position_range.xyz + d * radius;
    }
    return box_distance2(centre, lo, hi) <= radius * radius;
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

@group(0) @binding(7) var<storage, read_write> tile_bits_rw: array<u32>;
@group(0) @binding(10) var<storage, read_write> tile_list_rw: TileList;

@compute @workgroup_size(64, 1, 1)
fn cs_cull(@builtin(workgroup_id) wg: vec3u, @builtin(local_invocation_index) li: u32) {
    let tiles = params.tiles.x * params.tiles.y;
    let tile = (wg.y * params.tiles.w + wg.x) * 64u + li;
    if (tile >= tiles) {
        return;
    }
    let size = vec2u(textureDimensions(t_depth));
    let origin = vec2u(tile % params.tiles.x, tile / params.tiles.x) * TILE;
    var near = 0.0;     // reverse-Z: the largest depth of a surface pixel, 0 if none
    var far = 2.0;      // the smallest
    var nlo = vec3f(1.0);
    var nhi = vec3f(-1.0);
    for (var k = 0u; k < TILE * TILE; k++) {
        let p = vec2i(min(origin + vec2u(k % TILE, k / TILE), size - 1u));  // clamped: repeats an edge pixel
        let depth = textureLoad(t_depth, p, 0);
        let n = oct_decode_u16(textureLoad(t_normals, p, 0).xy);
        let valid = depth > 0.0;
        near = max(near, depth);
        far = min(far, select(2.0, depth, valid));
        nlo = min(nlo, select(vec3f(1.0), n, valid));
        nhi = max(nhi, select(vec3f(-1.0), n, valid));
    }
    let empty = near == 0.0;
    // The box of the tile's frustum between its depths (the pixel centres are inside the tile's
    // rectangle; depth is constant on planes): its 8 corners, in view space.
    let uv0 = vec2f(origin) * u_view.viewport.zw;
    let uv1 = vec2f(min(origin + TILE, size)) * u_view.viewport.zw;
    let near_depth = max(near, 1e-30);
    let far_depth = min(far, near_depth);
    var lo = view_position_from_depth(uv0, near_depth, u_view.inv_proj);
    var hi = lo;
    for (var c = 1u; c < 8u; c++) {
        let uv = select(uv0, uv1, vec2<bool>((c & 1u) != 0u, (c & 2u) != 0u));
        let corner = view_position_from_depth(uv, select(near_depth, far_depth, (c & 4u) != 0u), u_view.inv_proj);
        lo = min(lo, corner);
        hi = max(hi, corner);
    }
    let base = tile * params.tiles.z;
    if (POINT_LIGHTS) {
        for (var w = 0u; w < params.point.z; w++) {
            var word = 0u;
            let first = params.point.x + w * 32u;
            let n = min(params.point.y - first, 32u);
            for (var j = 0u; j < n && !empty; j++) {  // a loop leaves at once when all its lanes are done
                let light = point_lights[first + j];
                if (point_reaches(light, lo, hi) && faces(light.position_range, lo, hi, nlo, nhi)) {
                    word |= 1u << j;
                }
            }
            tile_bits_rw[base + w] = word;
        }
    }
    if (SPOT_LIGHTS) {
        for (var w = 0u; w < params.spot.z; w++) {
            var word = 0u;
            let first = params.spot.x + w * 32u;
            let n = min(params.spot.y - first, 32u);
            for (var j = 0u; j < n && !empty; j++) {
                let light = spot_lights[first + j];
                if (spot_reaches(light, lo, hi) && faces(light.position_range, lo, hi, nlo, nhi)) {
                    word |= 1u << j;
                }
            }
            tile_bits_rw[base + params.point.z + w] = word;
        }
    }
    if (!empty) {
        let slot = atomicAdd(&tile_list_rw.count, 1u);
        tile_list_rw.tiles[slot] = tile;
        let group = slot / SHADE_TILES;
        atomicMax(&tile_list_rw.groups, min(group + 1u, params.tiles.w));
        atomicMax(&tile_list_rw.groups_y, group / params.tiles.w + 1u);
    }
}

@group(0) @binding(8) var<storage, read> tile_bits: array<u32>;
@group(0) @binding(9) var out_lights: texture_storage_2d<rgba16float, write>;
@group(0) @binding(11) var<storage, read> tile_list: ListedTiles;

// One pixel of the accumulation: its surface, whether it has one, and its sum so far.
struct Texel {
    surface: Surface,
    covered: bool,  // a surface (not the background)
    sum: vec4f,
};

fn load_texel(px: vec2i) -> Texel {
    let depth = textureLoad(t_depth, px, 0);
    let uv = (vec2f(px) + 0.5) * u_view.viewport.zw;
    return Texel(gbuffer_surface(uv, depth, textureLoad(t_normals, px, 0), u_view.inv_proj), depth > 0.0, vec4f(0.0));
}

fn add_point(t: ptr<function, Texel>, q: PreparedLight) {
    let s = (*t).surface;
    (*t).sum += lpp_point_term(q, s.position, s.normal, s.view_dir, s.n_dot_v, s.power);
}

fn add_spot(t: ptr<function, Texel>, q: PreparedLight) {
    let s = (*t).surface;
    (*t).sum += lpp_spot_term(q, s.position, s.normal, s.view_dir, s.n_dot_v, s.power);
}

fn add_directional(t: ptr<function, Texel>, light: Light) {
    let s = (*t).surface;
    let inc = incident_directional(light);
    (*t).sum += lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
}

fn store_texel(px: vec2i, t: Texel, size: vec2u) {
    if (all(vec2u(px) < size)) {
        textureStore(out_lights, px, select(vec4f(0.0), t.sum, t.covered));
    }
}

// Advances (word index *w, that word's remaining bits *bits) of the tile's bits at `base` to the
// next word with a set bit, or to the last word (then *bits is 0).
fn next_word(w: ptr<function, u32>, bits: ptr<function, u32>, base: u32, words: u32) {
    loop {
        if (*bits != 0u || *w + 1u >= words) {
            break;
        }
        *w += 1u;
        *bits = tile_bits[base + *w];
    }
}

// A workgroup shades SHADE_TILES listed tiles, 8 invocations each: invocation x of a tile shades
// its column x (8 pixels), so each light record is read once for eight pixels, and the eight
// invocations of a tile (one SIMD row on llvmpipe) walk the same bits.
@compute @workgroup_size(8, 4, 1)
fn cs_shade(@builtin(workgroup_id) wg: vec3u, @builtin(local_invocation_id) lid: vec3u) {
    let size = vec2u(textureDimensions(t_depth));
    let slot = (wg.y * params.tiles.w + wg.x) * SHADE_TILES + lid.y;  // the grid's last row may run past count
    if (slot < tile_list.count) {
        let tile = tile_list.tiles[slot];
        let base = tile * params.tiles.z;
        let x = i32((tile % params.tiles.x) * TILE + lid.x);
        let y = i32((tile / params.tiles.x) * TILE);
        let last = vec2i(size) - 1;
        var t0 = load_texel(min(vec2i(x, y), last));
        var t1 = load_texel(min(vec2i(x, y + 1), last));
        var t2 = load_texel(min(vec2i(x, y + 2), last));
        var t3 = load_texel(min(vec2i(x, y + 3), last));
        var t4 = load_texel(min(vec2i(x, y + 4), last));
        var t5 = load_texel(min(vec2i(x, y + 5), last));
        var t6 = load_texel(min(vec2i(x, y + 6), last));
        var t7 = load_texel(min(vec2i(x, y + 7), last));
        if (POINT_LIGHTS) {
            var w = 0u;
            var bits = tile_bits[base];
            next_word(&w, &bits, base, params.point.z);
            if (bits != 0u) {
                loop {
                    let q = prepare_point(point_lights[params.point.x + w * 32u + firstTrailingBit(bits)]);
                    bits &= bits - 1u;
                    add_point(&t0, q);
                    add_point(&t1, q);
                    add_point(&t2, q);
                    add_point(&t3, q);
                    add_point(&t4, q);
                    add_point(&t5, q);
                    add_point(&t6, q);
                    add_point(&t7, q);
                    next_word(&w, &bits, base, params.point.z);
                    continuing {
                        break if bits == 0u;
                    }
                }
            }
        }
        if (SPOT_LIGHTS) {
            let sbase = base + params.point.z;
            var w = 0u;
            var bits = tile_bits[sbase];
            next_word(&w, &bits, sbase, params.spot.z);
            if (bits != 0u) {
                loop {
                    let q = prepare_spot(spot_lights[params.spot.x + w * 32u + firstTrailingBit(bits)]);
                    bits &= bits - 1u;
                    add_spot(&t0, q);
                    add_spot(&t1, q);
                    add_spot(&t2, q);
                    add_spot(&t3, q);
                    add_spot(&t4, q);
                    add_spot(&t5, q);
                    add_spot(&t6, q);
                    add_spot(&t7, q);
                    next_word(&w, &bits, sbase, params.spot.z);
                    continuing {
                        break if bits == 0u;
                    }
                }
            }
        }
        if (DIRECTIONAL_LIGHTS) {
            var i = params.directional.x;
            loop {
                let light = directional_lights[i];
                add_directional(&t0, light);
                add_directional(&t1, light);
                add_directional(&t2, light);
                add_directional(&t3, light);
                add_directional(&t4, light);
                add_directional(&t5, light);
                add_directional(&t6, light);
                add_directional(&t7, light);
                i++;
                continuing {
                    break if i >= params.directional.y;
                }
            }
        }
        store_texel(vec2i(x, y), t0, size);
        store_texel(vec2i(x, y + 1), t1, size);
        store_texel(vec2i(x, y + 2), t2, size);
        store_texel(vec2i(x, y + 3), t3, size);
        store_texel(vec2i(x, y + 4), t4, size);
        store_texel(vec2i(x, y + 5), t5, size);
        store_texel(vec2i(x, y + 6), t6, size);
        store_texel(vec2i(x, y + 7), t7, size);
    }
}
