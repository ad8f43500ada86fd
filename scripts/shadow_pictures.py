"""The pictures and the cube-map vs dual-paraboloid figures of docs/shadows.md.

    python scripts/shadow_pictures.py [--out docs/images]

Writes shadows-scene.png, shadows-cascades.png, shadows-atlas.png and shadows-point-kinds.png,
and prints the comparison table (memory, draw calls, GPU time, error against the numpy ray-cast
of tests/gpu/test_shadows_raycast.py) in markdown.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "gpu"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from test_shadows_raycast import PRIMS, blocked, build_scene, camera_hits, edge_distance_ok  # noqa: E402


def save(path, img):
    from prepass.assets.images import write_png

    write_png(path, np.ascontiguousarray(img[..., :3]))
    print(f"wrote {path}")


def scene_pictures(out: Path, gpu):
    from shadows import shadow_bench_scene

    from prepass.passes.shadows.debug import atlas_image, render_cascades
    from prepass.renderers import create_renderer
    from prepass.scene import Camera

    scene = shadow_bench_scene(64)
    r = create_renderer("lightprepass", gpu)
    res = r.render(scene, (1280, 720), ("color",))
    save(out / "shadows-scene.png", res["color"])
    atlas, _ = atlas_image(r, max_size=1024)
    save(out / "shadows-atlas.png", atlas)
    # cascades: a low camera over the same floor, so all four cascades and the outside show
    scene.camera = Camera(position=(-9.0, 2.2, 12.0), target=(2.0, 0.0, -6.0), fov_deg=60)
    r.update("csm", max_distance=25.0)
    cas = render_cascades(r, scene, (1280, 720))
    save(out / "shadows-cascades.png", cas["image"])


def point_case(gpu, kind, tile, tessellation, size=(384, 288)):
    """One point light over the ray-cast scene with shadow map ``kind`` at ``tile``² texels:
    (picture with the disagreements marked, metrics)."""
    import test_shadows as T

    from prepass.renderers import create_renderer

    scene = build_scene(tessellation=tessellation)
    pos = np.asarray(T.POINT["position"], np.float64)
    scene.lights.add_points(pos, intensity=T.POINT["intensity"], range=T.POINT["range"], shadows=True,
                            shadow_kind=kind)
    r = create_renderer("lightprepass", gpu, timestamps=True)
    r.update("shadow_atlas", atlas_size=4096, max_tile=tile, levels=1)
    first = r.render(scene, size, ("color",))
    atlas_draws = first.stats["draw_calls"]
    warm = [r.render(scene, size, ("lightbuffer", "depth", "color")) for _ in range(4)]
    atlas_draws -= warm[-1].stats["draw_calls"]  # the maps' draws: the first frame's extra draw calls
    r.update("shadow_atlas", cache=False)
    redraw = [r.render(scene, size, ("color",)) for _ in range(4)]
    r.update("shadow_atlas", cache=True)
    r.update("lights", shadow_maps=False)
    off = r.render(scene, size, ("lightbuffer",))
    r.update("lights", shadow_maps=True)
    on = warm[-1]
    lon = on["lightbuffer"][..., :3].sum(-1)
    loff = off["lightbuffer"][..., :3].sum(-1)
    p, n, which, depth = camera_hits(PRIMS, scene.camera, size)
    to = pos - p
    to /= np.linalg.norm(to, axis=-1, keepdims=True)
    cand = ((which >= 0) & (on["depth"] > 0) & (np.abs(on["depth"] - depth) <= 1e-3 * np.maximum(depth, 1e-9))
            & ((n * to).sum(-1) > 0.15) & (loff > 0.02 * np.percentile(loff[loff > 0], 99)))
    ys, xs = np.nonzero(cand)
    pts, ex = p[ys, xs], which[ys, xs]
    ref = blocked(PRIMS, pts, ("point", pos), ex)
    frac = (lon / np.maximum(loff, 1e-30))[ys, xs]
    gpu_sh = frac < 0.5
    texel = T.texel_sizes(r, kind, pts, scene.camera.view_matrix())
    far = edge_distance_ok(PRIMS, pts, ex, ("point", pos), texel, ref)
    img = on["color"][..., :3].copy()
    wrong = gpu_sh != ref
    img[ys[wrong & gpu_sh], xs[wrong & gpu_sh]] = (255, 40, 40)  # shadowed here, lit in the ray-cast
    img[ys[wrong & ~gpu_sh], xs[wrong & ~gpu_sh]] = (40, 120, 255)  # lit here, shadowed in the ray-cast
    tiles = 6 if kind == "cube" else 2

    def med(rs, k):
        return statistics.median(x.stats["gpu_ms"].get(k, 0.0) for x in rs)

    metrics = dict(
        kind=kind, tile=tile, tessellation=tessellation, memory_mib=tiles * tile * tile * 4 / 2 ** 20,
        draws=atlas_draws, render_ms=med(redraw, "shadow_atlas"), lookup_ms=med(warm, "lights"),
        mismatch=float(wrong.mean()), mean_abs=float(np.abs(frac.clip(0, 1) - (~ref)).mean()),
        far_agree=float((gpu_sh[far] == ref[far]).mean()), pixels=int(len(ref)))
    return img, metrics


def point_kinds(out: Path, gpu):
    cases = [("cube", 512, 1), ("paraboloid", 512, 1), ("paraboloid", 512, 8), ("paraboloid", 1024, 8)]
    imgs, rows = [], []
    for kind, tile, tess in cases:
        img, m = point_case(gpu, kind, tile, tess)
        imgs.append(img)
        rows.append(m)
    top = np.concatenate(imgs[:2], 1)
    bot = np.concatenate(imgs[2:], 1)
    save(out / "shadows-point-kinds.png", np.concatenate([top, bot], 0))
    print("\n| map | tiles × size | memory | draw calls to draw it | GPU ms to draw | light pass GPU ms "
          "| pixels misclassified (all) | mean abs. error of the lit fraction | agreement > 2 texels from edges |")
    print("|---|---|---|---|---|---|---|---|---|")
    for m in rows:
        name = "cube map" if m["kind"] == "cube" else "dual paraboloid"
        tess = "boxes 1 × 1 quads/face" if m["tessellation"] == 1 else f"boxes {m['tessellation']}² quads/face"
        t = 6 if m["kind"] == "cube" else 2
        print(f"| {name}, {tess} | {t} × {m['tile']}² | {m['memory_mib']:.1f} MiB | {m['draws']} | "
              f"{m['render_ms']:.2f} | {m['lookup_ms']:.2f} | {m['mismatch']:.3%} | {m['mean_abs']:.4f} | "
              f"{m['far_agree']:.3%} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "docs" / "images"))
    a = ap.parse_args()
    from prepass.gpu import get_gpu

    gpu = get_gpu()
    print(gpu.describe())
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    scene_pictures(out, gpu)
    point_kinds(out, gpu)


if __name__ == "__main__":
    main()
