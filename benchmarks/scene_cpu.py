"""CPU cost of the scene system per frame when every object moves (issue 4 target: ≤ 5 ms at 10,000).

    python benchmarks/scene_cpu.py [--counts 10000,100000,1000000] [--iterations N] [--hierarchy] [--aabbs]
    python benchmarks/scene_cpu.py --crossover      # brute force vs BVH (sets spatial.BVH_MIN_OBJECTS)

Each frame, for N objects (one SceneTree node each, all roots; ``--hierarchy`` puts
them under 100 moving parent nodes instead) whose transforms ALL change:

=========  ==================================================================
set        ``set_translations`` + ``set_rotations`` for all N (new arrays each frame,
           prepared before timing: producing the animation is the caller's work)
update     ``SceneTree.update`` (TRS → local matrices, level-by-level world matmuls)
bounds     ``SpatialGraph.update`` (world spheres; ``--aabbs``: and world AABBs)
cull       ``frustum_planes`` + ``SpatialGraph.cull`` (``accel="auto"``)
sort       view depths + ``RenderQueue.build`` (keys, argsort, runs → instanced draws)
pack       ``pack_instance_rows(world, material_rows, order=order, out=staging)``: the
           visible objects in draw order, the bytes of the one instance-buffer upload, into a staging array
           reused every frame
=========  ==================================================================

The camera sees ~85 % of the objects (a worst case for everything after culling).
Reported: the median over the iterations of each stage and of the whole frame (wall,
``time.perf_counter``), and the frame's thread CPU time (``time.thread_time``), in ms.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from prepass.frame import uniforms
from prepass.scene.camera import look_at, perspective_reverse_z
from prepass.scene.queue import RenderQueue, view_depths
from prepass.scene.spatial import SpatialGraph, frustum_planes
from prepass.scene.tree import SceneTree

STAGES = ("set", "update", "bounds", "cull", "sort", "pack")


def _random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class Bench:
    def __init__(self, n: int, hierarchy: bool = False, seed: int = 0, frames: int = 4, aabbs: bool = False):
        rng = np.random.default_rng(seed)
        self.n = n
        self.tree = SceneTree(capacity=n + 128)
        side = float(np.sqrt(n)) * 2.0  # objects on a ~2-unit grid spacing over a square field
        if hierarchy:
            groups = self.tree.add_nodes(np.full(100, -1), translations=rng.uniform(-side / 2, side / 2, (100, 3)))
            parents = groups[rng.integers(0, 100, n)]
            self.groups = groups
            self.group_pos = self.tree.translations[groups].copy()
        else:
            parents = np.full(n, -1)
            self.groups = None
        pos = np.stack([rng.uniform(-side / 2, side / 2, n), rng.uniform(-2, 2, n),
                        rng.uniform(-side / 2, side / 2, n)], axis=1)
        self.nodes = self.tree.add_nodes(parents, translations=pos, rotations=_random_quats(rng, n),
                                         scales=rng.uniform(0.5, 1.5, (n, 1)))
        # unit cubes (sphere radius √3/2 around the origin)
        self.spatial = SpatialGraph(np.zeros((n, 3)), np.full(n, np.sqrt(3) / 2), np.full((n, 3), -0.5),
                                    np.full((n, 3), 0.5), aabbs=aabbs)
        self.mesh_ids = rng.integers(0, 8, n)
        self.pipeline_ids = rng.integers(0, 4, n)
        self.queue = RenderQueue()
        from prepass.scene.materials import MATERIAL_FLOATS

        self.material_rows = rng.random((n, MATERIAL_FLOATS)).astype(np.float32)
        self.staging = np.empty((n, uniforms.INSTANCE_ROW_FLOATS), np.float32)  # reused, like SceneData's
        self.pack = lambda world, order: uniforms.pack_instance_rows(world, self.material_rows, order=order,
                                                                     out=self.staging)
        self.pack_name = "pack_instance_rows"
        # a camera above the field looking across it (sees a good part of the objects)
        self.view = look_at([0.0, side * 0.15, side * 0.6], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        self.proj = perspective_reverse_z(60.0, 16 / 9, 0.1)
        # animation frames, prepared outside the timing
        self.frames = [(pos + rng.normal(scale=0.05, size=(n, 3)), _random_quats(rng, n)) for _ in range(frames)]
        self.k = 0

    def frame(self, times: dict | None = None):
        t = time.perf_counter
        tr, q = self.frames[self.k % len(self.frames)]
        self.k += 1
        t0 = t()
        self.tree.set_translations(self.nodes, tr)
        self.tree.set_rotations(self.nodes, q)
        if self.groups is not None:
            self.tree.set_translations(self.groups, self.group_pos + 0.01 * self.k)
        t1 = t()
        self.tree.update()
        world = self.tree.world
        objw = world[self.n_offset:] if self.groups is not None else world
        t2 = t()
        self.spatial.update(objw)
        t3 = t()
        vis = self.spatial.cull(frustum_planes(self.proj @ self.view))
        t4 = t()
        depth = view_depths(self.view, self.spatial.world_centres, soa=True)
        order, draws = self.queue.build(vis, self.pipeline_ids, self.mesh_ids, depth)
        t5 = t()
        rows = self.pack(objw, order)
        t6 = t()
        if times is not None:
            for name, a, b in zip(STAGES, (t0, t1, t2, t3, t4, t5), (t1, t2, t3, t4, t5, t6)):
                times[name].append((b - a) * 1e3)
            times["frame"].append((t6 - t0) * 1e3)
        return rows, draws

    @property
    def n_offset(self) -> int:
        return 100 if self.groups is not None else 0


def run(n: int, iterations: int, hierarchy: bool, aabbs: bool = False) -> dict:
    b = Bench(n, hierarchy, aabbs=aabbs)
    b.frame()
    b.frame()  # warm-up
    times = {k: [] for k in STAGES + ("frame", "cpu")}
    for _ in range(iterations):
        c0 = time.thread_time()
        b.frame(times)
        times["cpu"].append((time.thread_time() - c0) * 1e3)
    med = {k: statistics.median(v) for k, v in times.items()}
    med["visible"] = b.spatial.stats.visible
    med["draws"] = b.queue.stats.draws
    med["pack_fn"] = b.pack_name
    med["cull_method"] = b.spatial.stats.method
    return med


def crossover(counts, repeats: int = 5):
    """Brute force vs BVH: frustum culling with a wide and a narrow camera (BVH current = static
    scene; and "moving": bounds changed, so the query pays the refit), and sphere queries."""
    rng = np.random.default_rng(1)
    print(f"{'objects':>9} | {'wide: vis':>9} {'brute':>7} {'bvh':>7} {'refit+bvh':>9} | {'narrow: vis':>11} "
          f"{'brute':>7} {'bvh':>7} | {'sphere: hits':>12} {'brute':>7} {'bvh':>7}   (ms, best of {repeats})")
    for n in counts:
        side = float(np.sqrt(n)) * 2.0
        g = SpatialGraph(np.zeros((n, 3)), np.full(n, np.sqrt(3) / 2))
        pos = rng.uniform(-side / 2, side / 2, (n, 3))
        pos[:, 1] = rng.uniform(-2, 2, n)
        w = np.tile(np.eye(4), (n, 1, 1))
        w[:, :3, 3] = pos
        g.update(w)
        eye = [0.0, side * 0.15, side * 0.6]
        view = look_at(eye, [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        wide = frustum_planes(perspective_reverse_z(60.0, 16 / 9, 0.1) @ view)
        narrow = frustum_planes(perspective_reverse_z(8.0, 16 / 9, 0.1) @ view)
        qc, qr = np.array([side * 0.1, 0.0, 0.0]), side * 0.03

        def best(fn):
            ts = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                fn()
                ts.append((time.perf_counter() - t0) * 1e3)
            return min(ts)

        row = {}
        for accel in ("brute", "bvh"):
            g.accel = accel
            for name, planes in (("wide", wide), ("narrow", narrow)):
                row[name, accel] = best(lambda: g.cull(planes))
                row[name, "vis", accel] = len(g.cull(planes))
            row["sphere", accel] = best(lambda: g.query_sphere(qc, qr))
            row["sphere", "hits", accel] = len(g.query_sphere(qc, qr))
        assert row["wide", "vis", "brute"] == row["wide", "vis", "bvh"]
        assert row["narrow", "vis", "brute"] == row["narrow", "vis", "bvh"]
        assert row["sphere", "hits", "brute"] == row["sphere", "hits", "bvh"]

        def moving():
            g._changed()  # bounds changed since the fit: the query pays the refit
            g.cull(wide)

        tm = best(moving)
        print(f"{n:>9} | {row['wide', 'vis', 'brute']:>9} {row['wide', 'brute']:>7.3f} {row['wide', 'bvh']:>7.3f} "
              f"{tm:>9.3f} | {row['narrow', 'vis', 'brute']:>11} {row['narrow', 'brute']:>7.3f} "
              f"{row['narrow', 'bvh']:>7.3f} | {row['sphere', 'hits', 'brute']:>12} {row['sphere', 'brute']:>7.3f} "
              f"{row['sphere', 'bvh']:>7.3f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--counts", default="10000,100000,1000000")
    ap.add_argument("--iterations", type=int, default=0, help="frames per count (default: 21/11/5 by size)")
    ap.add_argument("--hierarchy", action="store_true", help="objects under 100 moving parents")
    ap.add_argument("--aabbs", action="store_true", help="also keep world AABBs (SpatialGraph(aabbs=True))")
    ap.add_argument("--crossover", action="store_true")
    a = ap.parse_args(argv)
    counts = [int(x) for x in a.counts.split(",")]
    if a.crossover:
        crossover([1000, 3000, 10_000, 30_000, 100_000, 300_000, 1_000_000] if a.counts == ap.get_default("counts")
                  else counts)
        return
    print(f"{'objects':>9} " + " ".join(f"{s:>8}" for s in STAGES) + f" {'frame':>8} {'cpu':>8}  visible draws")
    for n in counts:
        it = a.iterations or (21 if n <= 10_000 else 11 if n <= 100_000 else 5)
        m = run(n, it, a.hierarchy, a.aabbs)
        print(f"{n:>9} " + " ".join(f"{m[s]:>8.3f}" for s in STAGES) + f" {m['frame']:>8.3f} {m['cpu']:>8.3f}"
              f"  {m['visible']} {m['draws']}  ({m['pack_fn']}, cull {m['cull_method']}; ms, median of {it})")


if __name__ == "__main__":
    main()
