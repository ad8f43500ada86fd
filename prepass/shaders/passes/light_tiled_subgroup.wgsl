// passes/light_tiled_subgroup.wgsl — the tiled light pass of passes/light_tiled.wgsl with its light
// tests folded into cs_shade through subgroup operations (device feature "subgroup", subgroups of
// at least 8 invocations). The same light buffer; the pass picks this form where it can
// (LightAccumulationPass option `tiled_cull`).
//
//   cs_cover (one invocation per 8×8 tile): lists the tiles with a surface (depth only): those
//     with more than 32 covered pixels for cs_shade with SLOTS = 8, the others, with their
//     coverage masks, for cs_shade with SLOTS = 4 (the pass dispatches both).
//   cs_shade (8 invocations per listed tile, a column of 8 pixels each, the 8 in one subgroup):
//     loads its column; the tile's box of surface points and box of normals come from the 8
//     columns by xor-shuffles (the points' own box, tighter than the separate cull's frustum box);
//     then invocation k tests 32 lights — a batch of 256 lights per type gives every invocation
//     one 32-bit word of the tile's bits, then tests its kept lights' specular lobes
//     (`lobe_reaches`) — and the tile walks the words, fetched by shuffles, in index order as
//     light_tiled.wgsl does: the lights whose lobes it keeps in full, then the others' diffuse terms. Bits never go to memory, and the G-buffer is read
//     once for the cull and the shading. With SLOTS = 4 invocation k of a sparse tile takes its
//     covered pixels k, k + 8, k + 16 and k + 24 instead of a column: the same box, lights and
//     sums, with half the evaluations (on llvmpipe every slot is evaluated, covered or not).
//
// It assumes what WebGPU does not promise and GPU.subgroup_size probes for (the pass falls back to
// the separate cull where the probe fails): in a workgroup of 32, subgroup_id · subgroup_size +
// subgroup_invocation_id numbers the invocations 0..31, and each aligned 8 of them (a tile) are
// lanes 8k … 8k + 7 of one subgroup. Every shuffle runs with all 8 lanes of its tile active (the
// tile's lanes take the same branches; only the per-lane light-test loop differs, and it has none).
// No `enable subgroups;`: naga 0.32 rejects the directive and takes the builtins from the device's
// "subgroup" feature.
//
// Defines: POINT_LIGHTS, SPOT_LIGHTS, DIRECTIONAL_LIGHTS (see light_tiled_common.wgsl); SLOTS (8:
// cs_shade shades the full tiles, 4: the sparse ones — the pass builds both).

#include "passes/light_tiled_common.wgsl"

const BATCH: u32 = 256u;  // lights of a type per batch: one word for each of a tile's 8 invocations
const SPARSE: u32 = 32u;  // a tile with at most this many covered pixels is shaded 4 to an invocation

// The sparse tiles (written by cs_cover, read by cs_shade with SLOTS = 4 at binding 11 in place of
// the full tiles): entries of 3 words — the tile, then its coverage mask (bit 8y + x for pixel
// (x, y) of the tile; rows 0–3 in the first word, 4–7 in the second).
@group(0) @binding(12) var<storage, read_write> sparse_list_rw: TileList;

@compute @workgroup_size(64, 1, 1)
fn cs_cover(@builtin(workgroup_id) wg: vec3u, @builtin(local_invocation_index) li: u32) {
    let tile = (wg.y * params.tiles.w + wg.x) * 64u + li;
    if (tile >= params.tiles.x * params.tiles.y) {
        return;
    }
    let size = vec2u(textureDimensions(t_depth));
    let origin = vec2u(tile % params.tiles.x, tile / params.tiles.x) * TILE;
    var mask = vec2u(0u);  // pixels with a surface (depth > 0; pixels past the frame's edge have none)
    for (var k = 0u; k < TILE * TILE; k++) {
        let px = origin + vec2u(k % TILE, k / TILE);
        let covered = all(px < size) && textureLoad(t_depth, vec2i(min(px, size - 1u)), 0) > 0.0;
        let bit = select(0u, 1u << (k % 32u), covered);
        mask |= select(vec2u(bit, 0u), vec2u(0u, bit), k >= 32u);
    }
    let count = countOneBits(mask.x) + countOneBits(mask.y);
    if (count > SPARSE) {
        list_tile(tile);
    } else if (count > 0u) {
        let slot = atomicAdd(&sparse_list_rw.count, 1u);
        sparse_list_rw.tiles[3u * slot] = tile;
        sparse_list_rw.tiles[3u * slot + 1u] = mask.x;
        sparse_list_rw.tiles[3u * slot + 2u] = mask.y;
        let grid = grid_reaching(slot);
        atomicMax(&sparse_list_rw.groups, grid.x);
        atomicMax(&sparse_list_rw.groups_y, grid.y);
    }
}

// min / max over the 8 invocations of this tile (lanes 8k … 8k + 7 of the subgroup)
fn tile_min(v: vec3f) -> vec3f {
    let a = min(v, subgroupShuffleXor(v, 1u));
    let b = min(a, subgroupShuffleXor(a, 2u));
    return min(b, subgroupShuffleXor(b, 4u));
}

fn tile_max(v: vec3f) -> vec3f {
    let a = max(v, subgroupShuffleXor(v, 1u));
    let b = max(a, subgroupShuffleXor(a, 2u));
    return max(b, subgroupShuffleXor(b, 4u));
}

// The box of a tile's surface points and the box of their normals.
struct Bounds {
    lo: vec3f,
    hi: vec3f,
    nlo: vec3f,
    nhi: vec3f,
    plo: f32,  // the range of the specular powers
    phi: f32,
};

fn add_to_bounds(b: ptr<function, Bounds>, t: Texel) {
    (*b).lo = min((*b).lo, select(vec3f(3.0e38), t.surface.position, t.covered));
    (*b).hi = max((*b).hi, select(vec3f(-3.0e38), t.surface.position, t.covered));
    (*b).nlo = min((*b).nlo, select(vec3f(1.0), t.surface.normal, t.covered));
    (*b).nhi = max((*b).nhi, select(vec3f(-1.0), t.surface.normal, t.covered));
    (*b).plo = min((*b).plo, select(1e30, t.surface.power, t.covered));
    (*b).phi = max((*b).phi, select(0.0, t.surface.power, t.covered));
}

fn tile_bounds(c: Column) -> Bounds {
    var b = Bounds(vec3f(3.0e38), vec3f(-3.0e38), vec3f(1.0), vec3f(-1.0), 1e30, 0.0);
    add_to_bounds(&b, c.t0);
    add_to_bounds(&b, c.t1);
    add_to_bounds(&b, c.t2);
    add_to_bounds(&b, c.t3);
    if (SLOTS == 8) {
        add_to_bounds(&b, c.t4);
        add_to_bounds(&b, c.t5);
        add_to_bounds(&b, c.t6);
        add_to_bounds(&b, c.t7);
    }
    let p = tile_min(vec3f(b.plo, -b.phi, 0.0));
    return Bounds(tile_min(b.lo), tile_max(b.hi), tile_min(b.nlo), tile_max(b.nhi), p.x, -p.y);
}

// Advances (word *w of the tile's `words`, its remaining bits *bits) to the next word with a set
// bit, or to the last word (then *bits is 0); word k is held by the tile's invocation k.
fn next_word(w: ptr<function, u32>, bits: ptr<function, u32>, word: u32, first_lane: u32, words: u32) {
    loop {
        if (*bits != 0u || *w + 1u >= words) {
            break;
        }
        *w += 1u;
        *bits = subgroupShuffle(word, first_lane + *w);
    }
}

// Point or spot lights: `kind` is always a literal at the call, so the compiler keeps one side of
// every choice below (on llvmpipe an unresolved choice would run both).
const POINT: u32 = 0u;
const SPOT: u32 = 1u;

fn light_of(kind: u32, i: u32) -> Light {
    if (kind == SPOT) {
        return spot_lights[i];
    }
    return point_lights[i];
}

// Adds the lights of the tile's words (word k held by invocation k) of batch `batch` to the
// column, in index order: with their specular lobes (`lobe`, a literal at the call) or without.
fn walk(kind: u32, lobe: bool, c: ptr<function, Column>, word: u32, batch: u32, first_lane: u32, words: u32,
        first_light: u32) {
    var w = 0u;
    var bits = subgroupShuffle(word, first_lane);
    next_word(&w, &bits, word, first_lane, words);
    if (bits != 0u) {
        loop {  // a do-while (see light_tiled.wgsl)
            let light = light_of(kind, first_light + batch * BATCH + w * 32u + firstTrailingBit(bits));
            if (kind == SPOT) {
                if (lobe) {
                    add_spot(c, prepare_spot(light));
                } else {
                    add_spot_diffuse(c, prepare_spot(light));
                }
            } else {
                if (lobe) {
                    add_point(c, prepare_point(light));
                } else {
                    add_point_diffuse(c, prepare_point(light));
                }
            }
            bits &= bits - 1u;
            next_word(&w, &bits, word, first_lane, words);
            continuing {
                break if bits == 0u;
            }
        }
    }
}

// Culls the lights of `kind` against the tile (invocation k tests 32 of every 256) and adds the
// kept ones to the column, batch by batch: first those whose lobe can reach a pixel of the tile
// (lobe_reaches, tested by each invocation for its kept lights only), then the others' diffuse
// terms, each in index order.
fn add_lights(kind: u32, c: ptr<function, Column>, b: Bounds, cone: LobeCone, k: u32, first_lane: u32) {
    let range = select(params.point, params.spot, kind == SPOT);  // first, end, words
    let count = range.y - range.x;
    var batch = 0u;
    loop {
        // this invocation's word: lights batch·256 + 32k … + 31
        let first = batch * BATCH + k * 32u;
        let n = min(count - min(first, count), 32u);
        var word = 0u;
        for (var j = 0u; j < n; j++) {
            let light = light_of(kind, range.x + first + j);
            let sphere = select(point_reaches(light, b.lo, b.hi), spot_reaches(light, b.lo, b.hi), kind == SPOT);
            if (sphere && faces(light.position_range, b.lo, b.hi, b.nlo, b.nhi)) {
                word |= 1u << j;
            }
        }
        var lobes = 0u;
        var rest = word;
        loop {  // per invocation: leaves when every lane's kept lights are tested
            if (rest == 0u) {
                break;
            }
            let j = firstTrailingBit(rest);
            rest &= rest - 1u;
            let light = light_of(kind, range.x + first + j);
            if (lobe_reaches(cone, light.position_range.xyz)) {
                lobes |= 1u << j;
            }
        }
        let words = min(range.z - batch * 8u, 8u);
        walk(kind, true, c, lobes, batch, first_lane, words, range.x);
        walk(kind, false, c, word & ~lobes, batch, first_lane, words, range.x);
        batch++;
        continuing {
            break if batch * 8u >= range.z;
        }
    }
}

// The position (0 … 31) of the set bit number n (from 0, lowest first) of x; n < countOneBits(x).
fn nth_bit(x: u32, n: u32) -> u32 {
    var v = x;
    var k = n;
    var pos = 0u;
    for (var width = 16u; width > 0u; width /= 2u) {  // a constant trip count: unrolled
        let c = countOneBits(v & ((1u << width) - 1u));
        let up = k >= c;
        k = select(k, k - c, up);
        v = select(v, v >> width, up);
        pos += select(0u, width, up);
    }
    return pos;
}

// The pixel of slot n of a sparse tile: its covered pixel number n in the mask's order, or (n ≥
// the count) the last one again — sparse_texel marks that slot not covered.
fn sparse_pixel(origin: vec2i, mask: vec2u, count: u32, n: u32) -> vec2i {
    let m = min(n, count - 1u);
    let low = countOneBits(mask.x);
    let bit = select(32u + nth_bit(mask.y, m - low), nth_bit(mask.x, m), m < low);
    return origin + vec2i(i32(bit % TILE), i32(bit / TILE));
}

// Slot n's texel: a slot past the count adds nothing to the bounds and is not stored.
fn sparse_texel(px: vec2i, count: u32, n: u32) -> Texel {
    var t = load_texel(px);
    t.covered = t.covered && n < count;
    return t;
}

fn store_sparse(px: vec2i, t: Texel) {
    if (t.covered) {
        textureStore(out_lights, px, t.sum * LIGHT_BUFFER_SCALE);
    }
}

fn shade(c: ptr<function, Column>, k: u32, first_lane: u32) {
    let b = tile_bounds(*c);
    let cone = lobe_cone(b.lo, b.hi, b.nlo, b.nhi, b.plo, b.phi, params.lobe.x);
    if (POINT_LIGHTS) {
        add_lights(POINT, c, b, cone, k, first_lane);
    }
    if (SPOT_LIGHTS) {
        add_lights(SPOT, c, b, cone, k, first_lane);
    }
    if (DIRECTIONAL_LIGHTS) {
        add_directionals(c);
    }
}

// SLOTS = 8: the full tiles, invocation k a column of 8 pixels. SLOTS = 4: the sparse tiles,
// invocation k their covered pixels k, k + 8, k + 16, k + 24 — half the evaluations for tiles
// that are at most half covered (a silhouette's), the same lights and the same sums.
@compute @workgroup_size(32, 1, 1)
fn cs_shade(@builtin(workgroup_id) wg: vec3u, @builtin(subgroup_id) sg: u32,
            @builtin(subgroup_size) sg_size: u32, @builtin(subgroup_invocation_id) lane: u32) {
    let size = vec2u(textureDimensions(t_depth));
    let index = sg * sg_size + lane;  // within the workgroup; a tile's 8 invocations share a subgroup
    let k = index % 8u;
    let first_lane = lane - k;
    if (SLOTS == 8) {
        let listed = listed_tile(wg, index / 8u);
        if (listed.valid) {
            let tile = listed.tile;
            let x = i32((tile % params.tiles.x) * TILE + k);
            let y = i32((tile / params.tiles.x) * TILE);
            var c = load_column(x, y, vec2i(size) - 1);
            shade(&c, k, first_lane);
            store_column(c, x, y, size);
        }
    } else {
        let slot = (wg.y * params.tiles.w + wg.x) * SHADE_TILES + index / 8u;
        if (slot < tile_list.count) {
            let tile = tile_list.tiles[3u * slot];
            let mask = vec2u(tile_list.tiles[3u * slot + 1u], tile_list.tiles[3u * slot + 2u]);
            let count = countOneBits(mask.x) + countOneBits(mask.y);
            let origin = vec2i(vec2u(tile % params.tiles.x, tile / params.tiles.x) * TILE);
            let p0 = sparse_pixel(origin, mask, count, k);
            let p1 = sparse_pixel(origin, mask, count, k + 8u);
            let p2 = sparse_pixel(origin, mask, count, k + 16u);
            let p3 = sparse_pixel(origin, mask, count, k + 24u);
            let t0 = sparse_texel(p0, count, k);
            var c = Column(t0, sparse_texel(p1, count, k + 8u), sparse_texel(p2, count, k + 16u),
                           sparse_texel(p3, count, k + 24u), t0, t0, t0, t0);
            shade(&c, k, first_lane);
            store_sparse(p0, c.t0);
            store_sparse(p1, c.t1);
            store_sparse(p2, c.t2);
            store_sparse(p3, c.t3);
        }
    }
}
