// passes/light_tiled.wgsl — Light Pre-Pass stage 2 with tiled light culling.
//
// Writes the same light buffer as passes/light_accumulation.wgsl — rgb = Σ E·N·L,
// a = Σ lum(E)·N·L·(N·H)^n — with the same lib/ functions, but sums every light of a pixel in
// fp32 registers and writes once, instead of blending one fp16 fragment per light volume.
//
//   cs_cull (one invocation per 8×8-pixel tile): the AABB of the tile's real surface points
//     (view space, from the depth buffer; background pixels add nothing), then one bit per
//     light: does the light's sphere (a spot light: the sphere around its cone) touch the box?
//     Bits go to tile_bits[tile · stride + 1 + word]: point-light words first, then spot-light
//     words; word 0 is 1 where the tile has any surface.
//   cs_shade (16 invocations per tile, 4 pixels each): each pixel walks its tile's set bits in
//     index order and sums those lights, plus every directional light, then stores the sum into
//     the light buffer (a storage texture; the pass cleared it, and tiles without a surface are
//     skipped).
// Because the box holds the tile's surface points (not its depth range × the tile's frustum), a
// light reaches a tile only where its sphere touches that tile's surfaces: the cost follows the
// pixels a light lights, not the pixels its volume covers on screen. The summation order is
// fixed, so the image is deterministic.
//
// Lights with shadow maps are not handled here: params give, per type, the range [first, end)
// of packed lights this pass sums (the shadowed ones are packed first and drawn afterwards,
// additively, by the volume pipelines of passes/light_accumulation.wgsl).

#include "lib/gbuffer.wgsl"
#include "lib/lights.wgsl"

struct TiledParams {
    point: vec4u,        // first, end, words (⌈(end − first)/32⌉), 0
    spot: vec4u,         // first, end, words, 0
    directional: vec4u,  // first, end, 0, 0
    tiles: vec4u,        // tiles across, tiles down, stride (1 + point words + spot words), 0
};

const TILE: u32 = 8u;
const EMPTY: f32 = 3.0e38;
const SHADE_TILES: u32 = 4u;  // tiles per cs_shade workgroup (a row of them, 16 invocations each)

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

@group(0) @binding(7) var<storage, read_write> tile_bits_rw: array<u32>;

@compute @workgroup_size(64, 1, 1)
fn cs_cull(@builtin(global_invocation_id) gid: vec3u) {
    let tiles = params.tiles.x * params.tiles.y;
    let tile = gid.x;
    if (tile >= tiles) {
        return;
    }
    let size = vec2u(textureDimensions(t_depth));
    let origin = vec2u(tile % params.tiles.x, tile / params.tiles.x) * TILE;
    var lo = vec3f(EMPTY);
    var hi = vec3f(-EMPTY);
    for (var k = 0u; k < TILE * TILE; k++) {
        let p = origin + vec2u(k % TILE, k / TILE);
        let depth = textureLoad(t_depth, vec2i(min(p, size - 1u)), 0);
        let valid = all(p < size) && depth > 0.0;
        let uv = (vec2f(p) + 0.5) * u_view.viewport.zw;
        let pos = view_position_from_depth(uv, max(depth, 1e-30), u_view.inv_proj);
        lo = min(lo, select(vec3f(EMPTY), pos, valid));
        hi = max(hi, select(vec3f(-EMPTY), pos, valid));
    }
    let empty = lo.x > hi.x;  // no surface in the tile: no light reaches it
    tile_bits_rw[tile * params.tiles.z] = select(1u, 0u, empty);
    let base = tile * params.tiles.z + 1u;
    for (var w = 0u; w < params.point.z; w++) {
        var word = 0u;
        let first = params.point.x + w * 32u;
        let n = min(params.point.y - first, 32u);
        for (var j = 0u; j < n && !empty; j++) {
            if (point_reaches(point_lights[first + j], lo, hi)) {
                word |= 1u << j;
            }
        }
        tile_bits_rw[base + w] = word;
    }
    for (var w = 0u; w < params.spot.z; w++) {
        var word = 0u;
        let first = params.spot.x + w * 32u;
        let n = min(params.spot.y - first, 32u);
        for (var j = 0u; j < n && !empty; j++) {
            if (spot_reaches(spot_lights[first + j], lo, hi)) {
                word |= 1u << j;
            }
        }
        tile_bits_rw[base + params.point.z + w] = word;
    }
}

@group(0) @binding(8) var<storage, read> tile_bits: array<u32>;
@group(0) @binding(9) var out_lights: texture_storage_2d<rgba16float, write>;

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

fn add_point(t: ptr<function, Texel>, light: Light) {
    let s = (*t).surface;
    let inc = incident_point(light, s.position);
    (*t).sum += lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
}

fn add_spot(t: ptr<function, Texel>, light: Light) {
    let s = (*t).surface;
    let inc = incident_spot(light, s.position);
    (*t).sum += lpp_light_term(s.normal, inc.l, s.view_dir, inc.e, s.power);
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

// A workgroup shades SHADE_TILES tiles of a row, 16 invocations each: invocation (x, h) of a
// tile shades its pixels (x, h), (x, h + 2), (x, h + 4), (x, h + 6), so each light record is read
// once for four pixels (on a CPU rasteriser a light's loads cost about as much as its
// arithmetic); the eight invocations of a SIMD row share the tile and so its light bits.
// Tiles without a surface are skipped whole (the pass cleared the light buffer to 0).
@compute @workgroup_size(8, 8, 1)
fn cs_shade(@builtin(workgroup_id) wg: vec3u, @builtin(local_invocation_id) lid: vec3u) {
    let size = vec2u(textureDimensions(t_depth));
    let tile_xy = vec2u(wg.x * SHADE_TILES + lid.y / 2u, wg.y);
    let tile = min(tile_xy.x, params.tiles.x - 1u) + tile_xy.y * params.tiles.x;
    let covered_tile = select(0u, tile_bits[tile * params.tiles.z], tile_xy.x < params.tiles.x);
    let base = tile * params.tiles.z + 1u;
    if (covered_tile != 0u) {
        let x = i32(tile_xy.x * TILE + lid.x);
        let y = i32(tile_xy.y * TILE + lid.y % 2u);
        let last = vec2i(size) - 1;
        var t0 = load_texel(min(vec2i(x, y), last));
        var t1 = load_texel(min(vec2i(x, y + 2), last));
        var t2 = load_texel(min(vec2i(x, y + 4), last));
        var t3 = load_texel(min(vec2i(x, y + 6), last));
        for (var w = 0u; w < params.point.z; w++) {
            var bits = tile_bits[base + w];
            let first = params.point.x + w * 32u;
            while (bits != 0u) {
                let j = firstTrailingBit(bits);
                bits &= bits - 1u;
                let light = point_lights[first + j];
                add_point(&t0, light);
                add_point(&t1, light);
                add_point(&t2, light);
                add_point(&t3, light);
            }
        }
        for (var w = 0u; w < params.spot.z; w++) {
            var bits = tile_bits[base + params.point.z + w];
            let first = params.spot.x + w * 32u;
            while (bits != 0u) {
                let j = firstTrailingBit(bits);
                bits &= bits - 1u;
                let light = spot_lights[first + j];
                add_spot(&t0, light);
                add_spot(&t1, light);
                add_spot(&t2, light);
                add_spot(&t3, light);
            }
        }
        for (var i = params.directional.x; i < params.directional.y; i++) {
            let light = directional_lights[i];
            add_directional(&t0, light);
            add_directional(&t1, light);
            add_directional(&t2, light);
            add_directional(&t3, light);
        }
        store_texel(vec2i(x, y), t0, size);
        store_texel(vec2i(x, y + 2), t1, size);
        store_texel(vec2i(x, y + 4), t2, size);
        store_texel(vec2i(x, y + 6), t3, size);
    }
}
