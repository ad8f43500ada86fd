"""Light scaling, measured so that machine noise hits both sides alike: frames of the bench's
``lights`` scene at two (or more) light counts, rendered **interleaved** (one frame of each count in
turn, each count with its own renderer), instead of one count's frames after the other's.

    python benchmarks/light_scaling.py [--n 1,256] [--frames 31] [--renderer lightprepass]
                                       [--size 1280x720] [--adapter auto]

A frame is what ``prepass bench`` times (upload, every pass, readback of the final image; no
timestamp queries). Printed per count: median and min–max frame ms; then, against the first count,
the ratio of the medians, of the minimums, and the median of the per-round ratios (each round
renders every count once, back to back, so a slow stretch of the machine slows all of them).
The renderer issue's target is "256 lights ≤ 1.5× 1 light"; on a shared VM `prepass bench`'s
sequential runs moved that ratio by ±0.1 from run to run (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import statistics
import time


def main() -> None:
    from prepass import bench
    from prepass.gpu.device import get_gpu

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="1,256", help="comma-separated light counts; the first is the reference")
    ap.add_argument("--frames", type=int, default=31, help="timed rounds (every count renders once per round)")
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--renderer", default="lightprepass")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--adapter", default=None)
    args = ap.parse_args()
    counts = bench.parse_counts(args.n, "lights")
    if len(counts) < 2:
        ap.error("--n needs at least two counts")
    w, h = (int(v) for v in args.size.lower().split("x"))
    gpu = get_gpu(args.adapter)
    jobs = []
    for n in counts:
        scene = bench.lights_scene(n)
        r = bench.make_renderer(args.renderer, gpu, timestamps=False)
        jobs.append((n, scene, r))
    for _ in range(args.warmup):
        for _n, scene, r in jobs:
            r.render(scene, (w, h), ("color",))
    times = {n: [] for n in counts}
    paths = {}
    for _ in range(args.frames):
        for n, scene, r in jobs:
            t0 = time.perf_counter()
            res = r.render(scene, (w, h), ("color",))
            times[n].append((time.perf_counter() - t0) * 1e3)
            paths[n] = res.stats.get("light_path"), res.stats.get("tiled_cull")
    print(f"adapter: {gpu.describe()}")
    print(f"{args.renderer}, lights scene, {w}x{h}, {args.frames} interleaved rounds after {args.warmup}, "
          "readback included")
    ref = counts[0]
    for n in counts:
        t = times[n]
        line = f"  n={n:5d}: median {statistics.median(t):7.1f} ms  (min {min(t):6.1f}, max {max(t):6.1f})"
        path, cull = paths[n]
        line += f"  lights: {path}{'/' + cull if cull else ''}" if path else ""
        if n != ref:
            rounds = [a / b for a, b in zip(t, times[ref])]
            q1, _, q3 = statistics.quantiles(rounds, n=4)
            line += (f"  vs n={ref}: medians {statistics.median(t) / statistics.median(times[ref]):.2f}x, "
                     f"minimums {min(t) / min(times[ref]):.2f}x, per round {statistics.median(rounds):.2f}x "
                     f"(quartiles {q1:.2f}–{q3:.2f})")
        print(line)


if __name__ == "__main__":
    main()
