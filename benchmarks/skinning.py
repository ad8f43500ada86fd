"""A crowd of animated glTF characters: the Python time of posing them and the frame time.

    python benchmarks/skinning.py [--model ../shared/assets/gltf/Fox.gltf] [--counts 1,25,100]
                                  [--animation Walk] [--size 640x360] [--frames 10] [--adapter auto]
                                  [--batch]

N copies of the model on a grid over a floor under a shadowed directional light; every frame
every copy is posed at its own time of the animation (``AnimationPlayer.pose``: channel sampling,
the SceneTree, the skins' palettes — the renderer skins on the GPU, passes/skinning.py; with
``--batch`` all of them in one ``pose_players`` call), then the
frame is rendered with its readback (``render``). Reported per N: the medians over ``--frames``
frames (after 4 warm-up frames) of the posing and of the frame, in ms, and the skinned vertices.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def crowd(model: Path, n: int, animation: str, size, frames: int, adapter: str, batch: bool = False):
    from prepass.assets.gltf import load_gltf
    from prepass.assets.gltf_scene import add_gltf
    from prepass.geometry import plane
    from prepass.gpu import get_gpu
    from prepass.renderers import create_renderer
    from prepass.scene import Camera, Material, Scene

    asset = load_gltf(model, max_texture_size=256)
    lo, hi = asset.bounds if asset.bounds is not None else (np.zeros(3), np.ones(3))
    extent = float(np.max(hi - lo))
    s = Scene(ambient=(0.2, 0.2, 0.2), ev100=0.0)
    k = int(np.ceil(np.sqrt(n)))
    spacing = 1.5 * extent
    s.camera = Camera(position=(0.0, 0.5 * k * spacing, 1.2 * k * spacing), target=(0.0, 0.0, 0.0), fov_deg=50)
    s.add(plane((2 * k * spacing, 2 * k * spacing)), Material())
    s.lights.add_directional((0.3, -1.0, -0.4), (1.0, 1.0, 1.0), 3.0, shadows=True)
    players = []
    for i in range(n):
        m = np.eye(4)
        m[:3, 3] = ((i % k - k / 2) * spacing, 0.0, (i // k - k / 2) * spacing)
        players.append(add_gltf(s, asset, m)["player"])
    r = create_renderer("lightprepass", get_gpu(adapter))
    pose_ms, frame_ms = [], []
    for f in range(frames + 4):
        t0 = time.perf_counter()
        if batch:
            from prepass.assets.gltf_animation import pose_players

            pose_players(players, animation, 0.05 * f + 0.1 * np.arange(n))
        else:
            for j, p in enumerate(players):
                p.pose(animation, 0.05 * f + 0.1 * j)
        t1 = time.perf_counter()
        res = r.render(s, size)
        t2 = time.perf_counter()
        if f >= 4:
            pose_ms.append((t1 - t0) * 1e3)
            frame_ms.append((t2 - t1) * 1e3)
    skins = getattr(r.data, "skins", None)  # (absent before GPU skinning: run against older checkouts too)
    skinned = skins.count if skins is not None else 0
    return statistics.median(pose_ms), statistics.median(frame_ms), skinned, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=HERE.parent.parent / "shared" / "assets" / "gltf" / "Fox.gltf")
    ap.add_argument("--counts", default="1,25,100")
    ap.add_argument("--animation", default="Walk")
    ap.add_argument("--size", default="640x360")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--adapter", default="auto")
    ap.add_argument("--batch", action="store_true", help="pose the crowd with one pose_players call")
    a = ap.parse_args()
    logging.disable(logging.WARNING)  # the sample files' warnings, once per copy
    from prepass.gpu import get_gpu

    size = tuple(int(x) for x in a.size.lower().split("x"))
    print(f"adapter: {get_gpu(a.adapter).describe()}")
    print(f"{'copies':>7} {'skinned vertices':>17} {'pose ms':>8} {'frame ms':>9}")
    for n in (int(x) for x in a.counts.split(",")):
        pose, frame, skinned, _ = crowd(a.model, n, a.animation, size, a.frames, a.adapter, a.batch)
        print(f"{n:>7} {skinned:>17,} {pose:>8.1f} {frame:>9.1f}")


if __name__ == "__main__":
    main()
