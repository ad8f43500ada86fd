// passes/light_tiled.wgsl — Light Pre-Pass stage 2 with tiled light culling.
//
// Writes the same light buffer as passes/light_accumulation.wgsl — rgb = Σ E·N·L,
// a = Σ lum(E)·N·L·(N·H)^n — with the same shading model (lib/lights.wgsl lpp_point_term and
// lpp_spot_term are lpp_light_term with the per-light divisions done once), but sums every
// light of a pixel in fp32 registers and writes once, instead of blending one fp16 fragment per
// light volume.
//
// Two forms of the cull, the same result: this file's separate pass, and (where the device has
// subgroups of at least 8) passes/light_tiled_subgroup.wgsl, which folds the light tests into
// cs_shade. Both share passes/light_tiled_common.wgsl.
//
//   cs_cull (one invocation per 8×8-pixel tile): the tile's depth range and the box of its
//     normals (background pixels add nothing). The box of its surface points is the box of the
//     tile's frustum between those depths. A light gets the tile's bit when its sphere (a spot
//     light: the sphere around its cone) touches that box and it can fall on the front of a
//     normal in the box (`faces`); the light's bit goes to one of two sets: the lights whose
//     specular lobe can exceed the cutoff somewhere in the tile (`lobe_reaches`), and the others.
//     Tiles with a surface are appended to a list whose length sets the size of cs_shade's
//     indirect dispatch.
//   cs_shade (8 invocations per listed tile, 8 pixels each — a column of the tile): each pixel
//     walks its tile's first set of bits in index order and sums those lights, then the second
//     set's diffuse terms, plus every directional light, then stores the sum into the light
//     buffer (a storage texture; the pass cleared it, and unlisted tiles keep the clear).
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
// Defines: POINT_LIGHTS, SPOT_LIGHTS, DIRECTIONAL_LIGHTS (bool: the pass sums lights of that type);
// SLOTS = 8 (every texel of a column, see light_tiled_common.wgsl).

#include "passes/light_tiled_common.wgsl"

@group(0) @binding(7) var<storage, read_write> tile_bits_rw: array<u32>;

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
    var plo = 1e30;  // the range of the specular powers
    var phi = 0.0;
    for (var k = 0u; k < TILE * TILE; k++) {
        let p = vec2i(min(origin + vec2u(k % TILE, k / TILE), size - 1u));  // clamped: repeats an edge pixel
        let depth = textureLoad(t_depth, p, 0);
        let g = textureLoad(t_normals, p, 0);
        let n = oct_decode_u16(g.xy);
        let valid = depth > 0.0;
        near = max(near, depth);
        far = min(far, select(2.0, depth, valid));
        nlo = min(nlo, select(vec3f(1.0), n, valid));
        nhi = max(nhi, select(vec3f(-1.0), n, valid));
        plo = min(plo, select(1e30, decode_power(g.z), valid));
        phi = max(phi, select(0.0, decode_power(g.z), valid));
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
    let cone = lobe_cone(lo, hi, nlo, nhi, plo, phi, params.lobe.x);
    // a tile's record: the words of the lights whose lobes it keeps, then (at + stride) of the others
    let base = tile * 2u * params.tiles.z;
    let flat = base + params.tiles.z;
    // The point and spot loops (here and in cs_shade) are written out twice on purpose: one routine
    // taking the type as a literal, as light_tiled_subgroup.wgsl's add_lights does, measured ~3 ms
    // slower at 256 lights on llvmpipe in this form (33.5–34.8 → 37.5–44 ms, three rounds each).
    if (POINT_LIGHTS) {
        for (var w = 0u; w < params.point.z; w++) {
            var word = 0u;
            var lobes = 0u;
            let first = params.point.x + w * 32u;
            let n = min(params.point.y - first, 32u);
            for (var j = 0u; j < n && !empty; j++) {  // a loop leaves at once when all its lanes are done
                let light = point_lights[first + j];
                if (point_reaches(light, lo, hi) && faces(light.position_range, lo, hi, nlo, nhi)) {
                    word |= 1u << j;
                    lobes |= select(0u, 1u << j, lobe_reaches(cone, light.position_range.xyz));
                }
            }
            tile_bits_rw[base + w] = lobes;
            tile_bits_rw[flat + w] = word & ~lobes;
        }
    }
    if (SPOT_LIGHTS) {
        for (var w = 0u; w < params.spot.z; w++) {
            var word = 0u;
            var lobes = 0u;
            let first = params.spot.x + w * 32u;
            let n = min(params.spot.y - first, 32u);
            for (var j = 0u; j < n && !empty; j++) {
                let light = spot_lights[first + j];
                if (spot_reaches(light, lo, hi) && faces(light.position_range, lo, hi, nlo, nhi)) {
                    word |= 1u << j;
                    lobes |= select(0u, 1u << j, lobe_reaches(cone, light.position_range.xyz));
                }
            }
            tile_bits_rw[base + params.point.z + w] = lobes;
            tile_bits_rw[flat + params.point.z + w] = word & ~lobes;
        }
    }
    if (!empty) {
        list_tile(tile);
    }
}

@group(0) @binding(8) var<storage, read> tile_bits: array<u32>;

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

// Adds the point lights of the words at `base` (params.point.z of them) to the column, in index
// order: with their specular lobes (`lobe`, a literal at the call) or without. (One routine per
// type: one taking the type as a literal measured slower here, see cs_cull.)
fn walk_points(c: ptr<function, Column>, base: u32, lobe: bool) {
    var w = 0u;
    var bits = tile_bits[base];
    next_word(&w, &bits, base, params.point.z);
    if (bits != 0u) {
        loop {  // a do-while: on llvmpipe a loop's body runs once more, masked, per test at its top
            let q = prepare_point(point_lights[params.point.x + w * 32u + firstTrailingBit(bits)]);
            if (lobe) {
                add_point(c, q);
            } else {
                add_point_diffuse(c, q);
            }
            bits &= bits - 1u;
            next_word(&w, &bits, base, params.point.z);
            continuing {
                break if bits == 0u;
            }
        }
    }
}

// The same for the spot lights (params.spot.z words at `base`).
fn walk_spots(c: ptr<function, Column>, base: u32, lobe: bool) {
    var w = 0u;
    var bits = tile_bits[base];
    next_word(&w, &bits, base, params.spot.z);
    if (bits != 0u) {
        loop {
            let q = prepare_spot(spot_lights[params.spot.x + w * 32u + firstTrailingBit(bits)]);
            if (lobe) {
                add_spot(c, q);
            } else {
                add_spot_diffuse(c, q);
            }
            bits &= bits - 1u;
            next_word(&w, &bits, base, params.spot.z);
            continuing {
                break if bits == 0u;
            }
        }
    }
}

// A workgroup shades SHADE_TILES listed tiles, 8 invocations each: invocation x of a tile shades
// its column x (8 pixels), so each light record is read once for eight pixels, and the eight
// invocations of a tile (one SIMD row on llvmpipe) walk the same bits.
@compute @workgroup_size(8, 4, 1)
fn cs_shade(@builtin(workgroup_id) wg: vec3u, @builtin(local_invocation_id) lid: vec3u) {
    let size = vec2u(textureDimensions(t_depth));
    let listed = listed_tile(wg, lid.y);
    if (listed.valid) {
        let tile = listed.tile;
        let x = i32((tile % params.tiles.x) * TILE + lid.x);
        let y = i32((tile / params.tiles.x) * TILE);
        var c = load_column(x, y, vec2i(size) - 1);
        let base = tile * 2u * params.tiles.z;  // the lights whose lobes the tile keeps, then the others
        if (POINT_LIGHTS) {
            walk_points(&c, base, true);
            walk_points(&c, base + params.tiles.z, false);
        }
        if (SPOT_LIGHTS) {
            walk_spots(&c, base + params.point.z, true);
            walk_spots(&c, base + params.tiles.z + params.point.z, false);
        }
        if (DIRECTIONAL_LIGHTS) {
            add_directionals(&c);
        }
        store_column(c, x, y, size);
    }
}
