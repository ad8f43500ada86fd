"""Render the pictures and plots of docs/postfx*.md (lavapipe is fine: ~1 minute).

    python scripts/postfx_pictures.py [--out docs/images] [--size 640x360]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from prepass import default_scene
from prepass.renderers import create_renderer
from prepass.scene.camera import CAMERA_MODELS, PhysicalCamera

HERE = Path(__file__).resolve().parents[1]


def label(img: np.ndarray, text: str) -> np.ndarray:
    im = Image.fromarray(np.ascontiguousarray(img[..., :3]))
    d = ImageDraw.Draw(im)
    w = 7 * len(text) + 10
    d.rectangle([0, 0, w, 16], fill=(0, 0, 0))
    d.text((5, 2), text, fill=(255, 255, 255))
    return np.asarray(im)


def grid(images, cols):
    rows = [np.concatenate(images[i:i + cols], axis=1) for i in range(0, len(images), cols)]
    return np.concatenate(rows, axis=0)


def save(img, path):
    Image.fromarray(img).save(path, optimize=True)
    print("wrote", path)


def scene_with(camera):
    sf = default_scene()
    sf.scene.camera = camera
    return sf.scene


def close_camera(**kw):
    """Nearer the shapes than the default view: a 35 mm full-frame lens at dusk (f/1.4, 1/30 s,
    ISO 800: EV100 2.9), focused on the second row."""
    cam = PhysicalCamera(position=(0.0, 2.6, 9.5), target=(0.0, 0.7, 0.0), near=0.1, model="full-frame 50mm f/1.8")
    cam.focal_length_mm = 35.0
    cam.focus_distance = 8.0
    cam.aperture, cam.shutter, cam.iso = 1.4, 1 / 30, 800
    cam.motion_blur = False
    for k, v in kw.items():
        setattr(cam, k, v)
    return cam


def portrait_camera(**kw):
    """Low, an 85 mm lens focused on the middle row 10.5 m away: a shape of the front row 5.3 m away
    and the rows behind blur."""
    cam = close_camera(**kw)
    cam.position, cam.target = np.array([0.8, 1.0, 9.5]), np.array([0.0, 0.8, -1.0])
    cam.focal_length_mm = 85.0
    cam.focus_distance = 10.5
    for k, v in kw.items():
        setattr(cam, k, v)
    return cam


def dof_pictures(r, out: Path, size):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # renders across apertures (same exposure: the shutter compensates)
    imgs = []
    for n in (1.4, 2.8, 8.0, 22.0):
        cam = portrait_camera(aperture=n, shutter=min((1 / 30) * (n / 1.4) ** 2, 60.0))  # the same exposure
        imgs.append(label(r.render(scene_with(cam), size)["color"], f"85 mm f/{n:g}, focus 10.5 m"))
    save(grid(imgs, 2), out / "postfx-dof-apertures.png")

    # the CoC map (physical) of the f/1.4 frame
    cam = portrait_camera(aperture=1.4)
    s = scene_with(cam)
    r.render(s, size)
    ctx, raw = r.run_frame(s, size, ("dof.coc",))
    coc = raw["dof.coc"]
    rgb = np.zeros(coc.shape + (3,))
    m = r.frame.pass_named("dof").options.max_coc_px
    rgb[..., 0] = np.clip(-coc / m, 0, 1) ** 0.5  # near: red
    rgb[..., 2] = np.clip(coc / m, 0, 1) ** 0.5  # far: blue
    save(label((rgb * 255).astype(np.uint8), "signed CoC: near red, far blue, black in focus"),
         out / "postfx-dof-coc.png")

    # the simple model as a surface: blur over depth and range R
    z = np.linspace(0.0, 20.0, 120)
    rates = np.linspace(0.0, 1.0, 60)
    Z, R = np.meshgrid(z, rates)
    zf = 10.5
    blur = np.clip(R * np.abs(Z - zf), 0, 1) * m
    fig = plt.figure(figsize=(9, 4))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot_surface(Z, R, blur, cmap="viridis", linewidth=0)
    ax.set_xlabel("depth z (m)")
    ax.set_ylabel("range R (1/m)")
    ax.set_zlabel("blur (px)")
    ax.set_title(f"simple model: min(R·|z − {zf:g}|, 1)·{m:g} px")
    ax2 = fig.add_subplot(1, 2, 2)
    d = np.linspace(0.3, 20, 400)
    for n in (1.4, 2.8, 8.0, 22.0):
        ax2.plot(d, portrait_camera(aperture=n).coc_px(d, size[1], m), label=f"85 mm f/{n:g}")
    ax2.axhline(0, color="k", lw=0.5)
    ax2.set_xlabel("distance d (m)")
    ax2.set_ylabel(f"physical CoC (px at {size[1]} px high)")
    ax2.set_title("thin lens: (f/N)·f/(S−f)·(1 − S/d)")
    ax2.legend()
    fig.tight_layout()
    fig.savefig(out / "postfx-dof-models.png", dpi=90)
    plt.close(fig)
    print("wrote", out / "postfx-dof-models.png")

    # the simple model rendered
    r.update("dof", model="simple", rate=0.25)
    img = r.render(scene_with(portrait_camera(aperture=2.8)), size)["color"]
    r.update("dof", model="physical", rate=0.5)
    save(label(img, "simple model, R = 0.25 /m, focus 10.5 m"), out / "postfx-dof-simple.png")


def motion_pictures(r, out: Path, size):
    """A camera pan (5° per frame at 24 fps) across shutter times."""
    imgs = []
    for shutter, name in ((1 / 1000, "1/1000 s"), (1 / 96, "1/96 s (90°)"), (1 / 48, "1/48 s (180°)"),
                          (1 / 24, "1/24 s (360°)")):
        cam = close_camera(motion_blur=True, dof=False, aperture=1.4)
        cam.iso = float(np.clip(800 * (1 / 48) / shutter, 10, 204800))
        cam.shutter = shutter
        cam.frame_rate = 24
        s = scene_with(cam)
        target = cam.target.copy()

        def aim(deg):
            a = np.radians(deg)
            d = target - cam.position
            cam.target = cam.position + np.array([d[0] * np.cos(a) - d[2] * np.sin(a), d[1],
                                                  d[0] * np.sin(a) + d[2] * np.cos(a)])

        aim(-5.0)
        r.render(s, size)
        aim(0.0)
        imgs.append(label(r.render(s, size)["color"], f"pan 5°/frame, 24 fps, shutter {name}"))
    save(grid(imgs, 2), out / "postfx-motion-shutters.png")


def motion_object_picture(r, out: Path, size):
    """A still camera; the front-row shape nearest the middle moves 0.4 m per frame to the right."""
    imgs = []
    for shutter, name in ((1 / 1000, "1/1000 s"), (1 / 48, "1/48 s (180°)")):
        cam = close_camera(motion_blur=True, dof=False, aperture=1.4)
        cam.iso = float(np.clip(800 * (1 / 48) / shutter, 10, 204800))
        cam.shutter, cam.frame_rate = shutter, 24
        s = scene_with(cam)
        t = s.tree.translations[s.object_nodes]
        front = 1 + np.flatnonzero(t[1:, 2] > t[1:, 2].max() - 0.7)  # the front row (object 0 is the ground)
        k = int(front[np.argmin(np.abs(t[front, 0]))])
        start = t[k].copy()
        s.move([k], translations=[start - (0.2, 0, 0)])
        r.render(s, size)
        s.move([k], translations=[start + (0.2, 0, 0)])
        imgs.append(label(r.render(s, size)["color"], f"still camera, shape moving 0.4 m/frame, 24 fps, {name}"))
    save(grid(imgs, 2), out / "postfx-motion-object.png")


def bloom_pictures(r, out: Path, size):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from prepass.passes.postfx.bloom import discrete_gaussian, gaussian_taps

    imgs = []
    for strength in (0.0, 0.3):
        cam = close_camera(aperture=2.0, shutter=1 / 30, iso=800, dof=False)
        cam.look = type(cam.look)(tonemap="aces", bloom=0.0)
        r.update("bloom", enabled=strength > 0, strength=strength or None, threshold=0.8)
        imgs.append(label(r.render(scene_with(cam), size)["color"],
                          "no bloom" if not strength else f"bloom strength {strength:g}, threshold 0.8"))
    r.update("bloom", enabled=None, strength=None, threshold=1.0)
    save(grid(imgs, 2), out / "postfx-bloom.png")

    sigma = 1.5
    k = discrete_gaussian(sigma)
    w, o = gaussian_taps(sigma)
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.bar(np.arange(-4, 5), k, width=0.8, color="#9ab", label="9 discrete taps")
    offs = np.concatenate([-o[:0:-1], o])
    wts = np.concatenate([w[:0:-1], w])
    ax.stem(offs, wts, linefmt="C3-", markerfmt="C3o", basefmt=" ", label="5 bilinear fetches (merged pairs)")
    ax.set_xlabel("texel offset")
    ax.set_title(f"Gaussian σ = {sigma}: offset = (w₁o₁ + w₂o₂)/(w₁+w₂), weight = w₁ + w₂")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "postfx-bloom-taps.png", dpi=90)
    plt.close(fig)
    print("wrote", out / "postfx-bloom-taps.png")


def colour_pictures(r, out: Path, size):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    imgs = []
    for op in ("aces", "reinhard", "hable", "linear"):
        r.update("tonemap", operator=op)
        cam = close_camera(aperture=2.0, shutter=1 / 30, iso=800, dof=False)
        imgs.append(label(r.render(scene_with(cam), size)["color"], f"tone curve: {op}"))
    r.update("tonemap", operator=None)
    save(grid(imgs, 2), out / "postfx-tonemap.png")

    imgs = []
    for k, tint in ((3200, 0.0), (6504, 0.0), (9500, 0.0), (6504, 0.6)):
        cam = close_camera(aperture=2.0, shutter=1 / 30, iso=800, dof=False, white_balance_k=k, tint=tint)
        imgs.append(label(r.render(scene_with(cam), size)["color"], f"white balance {k} K, tint {tint:g}"))
    save(grid(imgs, 2), out / "postfx-white-balance.png")

    x = np.logspace(-3, 2, 400)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    lum = x  # grey
    curves = {
        "aces": np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0, 1),
        "reinhard (white 4)": np.clip(x * (1 + lum / 16) / (1 + lum), 0, 1),
        "hable": None,
        "linear": np.clip(x, 0, 1),
    }
    f = lambda v: (v * (0.15 * v + 0.05) + 0.004) / (v * (0.15 * v + 0.5) + 0.06) - 0.02 / 0.3  # noqa: E731
    curves["hable"] = np.clip(f(2 * x) / f(11.2), 0, 1)
    for name, y in curves.items():
        ax.semilogx(x, y, label=name)
    ax.set_xlabel("exposed value (0.18 = mid grey)")
    ax.set_ylabel("display (linear)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "postfx-tone-curves.png", dpi=90)
    plt.close(fig)
    print("wrote", out / "postfx-tone-curves.png")


def model_pictures(r, out: Path, size):
    imgs = []
    for name in CAMERA_MODELS:
        cam = PhysicalCamera(position=(0.0, 2.6, 9.5), target=(0.0, 0.7, 0.0), model=name)
        cam.focus_distance = 8.0
        if name != "phone":  # the phone meters; the others: a dusk exposure of about EV100 3
            cam.exposure_compensation = float(np.clip(cam.ev100 - 3.0, -10, 10))
        s = scene_with(cam)
        cam.target = cam.target + np.array([-0.15, 0, 0])
        r.render(s, size)
        cam.target = cam.target + np.array([0.15, 0, 0])  # a small pan: the shutter shows
        imgs.append(label(r.render(s, size)["color"], name))
    save(grid(imgs, 2), out / "postfx-camera-models.png")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(HERE / "docs" / "images"))
    ap.add_argument("--size", default="640x360")
    a = ap.parse_args()
    size = tuple(int(v) for v in a.size.split("x"))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    r = create_renderer("lightprepass")
    dof_pictures(r, out, (size[0] * 5 // 4, size[1] * 5 // 4))
    motion_pictures(create_renderer("lightprepass", gpu=r.gpu), out, size)
    motion_object_picture(create_renderer("lightprepass", gpu=r.gpu), out, size)
    bloom_pictures(create_renderer("lightprepass", gpu=r.gpu), out, size)
    colour_pictures(create_renderer("lightprepass", gpu=r.gpu), out, size)
    model_pictures(create_renderer("lightprepass", gpu=r.gpu), out, size)


if __name__ == "__main__":
    main()
