"""Python cost per rendered frame of the scene system inside a renderer, static and with 1 % moving.

    python benchmarks/scene_frame.py [--counts 1000,10000,100000] [--frames 7]

For N cubes (one node each) of which 1–2 are in view (the others off to the sides and behind the
camera: the GPU work stays small, so the figures are the Python side), a lightprepass renderer draws a 32×24 frame;
reported, per count, the medians over ``--frames`` frames after two warm-up frames of the
renderer's ``data.cpu_ms`` stages (transforms = ``scene.world``, cull = bounds update + frustum
cull, sort, pack + upload) and of the whole frame's wall time, for a static scene and for one where
1 % of the cubes move every frame (``scene.move``, not timed). A static scene updates no bounds
(SceneTree.stamps) and culls with a BVH from 100,000 objects (SpatialGraph.cull).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from prepass.geometry import box
from prepass.renderers import create_renderer
from prepass.scene import Camera, Material, Scene


def measure(n: int, frames: int, moving: bool) -> dict:
    rng = np.random.default_rng(0)
    scene = Scene(ambient=(0.3, 0.3, 0.3))
    scene.camera = Camera(position=(0, 0, 10), target=(0, 0, 0), fov_deg=40)
    t = np.c_[rng.uniform(-30, 30, n), rng.uniform(-15, 15, n), rng.uniform(20, 60, n)]  # behind the camera
    t[:50, 2] = 0.0  # in front of the camera (1–2 of them in its view)
    scene.add_instances(box((0.3, 0.3, 0.3)), material=Material(), translations=t)
    r = create_renderer("lightprepass")
    r.update("geometry", occlusion=False)
    for _ in range(2):
        r.render(scene, (32, 24), ("hdr",))
    rows = []
    for _ in range(frames):
        if moving:
            sel = rng.choice(n, max(n // 100, 1), replace=False)
            scene.move(sel, translations=t[sel] + rng.normal(size=(len(sel), 3)) * 0.01)
        t0 = time.perf_counter()
        r.render(scene, (32, 24), ("hdr",))
        wall = (time.perf_counter() - t0) * 1e3
        c = r.data.cpu_ms
        rows.append((c["transforms"], c["cull"], c["sort"], c["pack+upload"], wall))
    return dict(zip(("transforms", "cull", "sort", "pack", "frame"), (statistics.median(x) for x in zip(*rows))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", default="1000,10000,100000")
    ap.add_argument("--frames", type=int, default=7)
    args = ap.parse_args()
    print(f"{'objects':>8} {'scene':>9} {'transforms':>11} {'cull':>7} {'sort':>7} {'pack':>7} {'frame':>8}  (ms)")
    for n in (int(c) for c in args.counts.split(",")):
        for moving in (False, True):
            m = measure(n, args.frames, moving)
            print(f"{n:>8} {'1 % move' if moving else 'static':>9} {m['transforms']:>11.2f} {m['cull']:>7.2f} "
                  f"{m['sort']:>7.2f} {m['pack']:>7.2f} {m['frame']:>8.1f}")


if __name__ == "__main__":
    main()
