"""Command line: ``prepass render | view | cameras | info | shaders | bench``.

Exit codes: 0 success; 1 a GPU/shader/runtime failure; 2 bad input (scene file, option or
parameter); 128 + the signal for Ctrl-C (130), SIGTERM (143) and SIGHUP (129) — in every failing
case no output file is written (or an old one changed); a file written whole before standard
output failed (``> /dev/full``) is kept, as is ``bench``'s JSON when its plot then fails.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import sys
import time

import click
import numpy as np

from .errors import ParameterError, PrepassError, SceneFileError
from .gpu.device import ADAPTER_CHOICES


def _echo(text: str) -> None:
    """Print a line of a command's output. A closed pipe (``prepass bench | head -1``) goes on to
    click, which ends quietly; another failure of standard output (``> /dev/full``) is one line
    on standard error, not a traceback — the files were written before anything is printed."""
    try:
        click.echo(text)
    except BrokenPipeError:
        raise
    except OSError as exc:
        _stdout_failed(exc)


def _stdout_failed(exc: OSError) -> None:
    """Standard output failed (a full disk): one line on standard error (if that works), exit 1."""
    with contextlib.suppress(OSError):
        click.echo(f"prepass: error: cannot write to standard output ({exc.strerror or exc})", err=True)
    sys.exit(1)


def _fail(exc: Exception) -> None:
    from .errors import GltfError

    code = 2 if isinstance(exc, (SceneFileError, ParameterError, GltfError)) else 1
    click.echo(f"prepass: error: {exc}", err=True)
    sys.exit(code)


def load_scene(scene: str | None, size=None):
    """The SceneFile for a CLI scene argument: none (the default scene), a .toml scene file or a
    .gltf/.glb model."""
    from pathlib import Path

    from .assets.default_scene import default_scene
    from .assets.scenefile import load_scene_file

    if not scene:
        return default_scene()
    if Path(scene).suffix.lower() in (".gltf", ".glb"):
        from .assets.gltf_scene import scene_from_gltf

        p = Path(scene)
        try:
            if not p.is_file():
                what = "is a folder" if p.is_dir() else "is not a regular file" if p.exists() else "does not exist"
                raise ParameterError(f"glTF file {scene!r} {what}")
        except OSError as exc:  # a link loop, a name too long
            raise ParameterError(f"glTF file {scene!r}: cannot use this path ({exc.strerror or exc})") from None
        return scene_from_gltf(scene, size or (1280, 720))
    try:
        return load_scene_file(scene)
    except SceneFileError as exc:
        if Path(scene).suffix.lower() == ".toml":
            raise
        # (found by a newcomer's journey: an image given as SCENE read "not valid UTF-8 text")
        raise SceneFileError(f"{exc.detail} — SCENE is a .toml scene file or a .gltf/.glb model", exc.path,
                             exc.key, exc.line) from None


def _parse_size(value: str | None):
    if value is None:
        return None
    # ASCII digits only (found in review: int() had taken "32_0", "+32", " 32" and full-width digits)
    m = re.fullmatch(r"([0-9]+)[xX]([0-9]+)", value)
    if m is None:
        raise click.BadParameter(f"expected WIDTHxHEIGHT such as 1280x720, got {value!r}", param_hint="--size")
    size = (int(m.group(1)), int(m.group(2)))
    if not all(1 <= s <= 16384 for s in size):
        raise click.BadParameter(f"each dimension must be in 1..16384, got {value!r}", param_hint="--size")
    return size


adapter_option = click.option(
    "--adapter", type=click.Choice(ADAPTER_CHOICES), default=None,
    help="auto (prefer a GPU, else the CPU adapter), gpu or cpu. Default: $PREPASS_ADAPTER or auto.",
)

pass_option = click.option(
    "--pass", "pass_options", multiple=True, metavar="NAME.OPTION=VALUE",
    help="An option of a frame pass for this scene, over the scene file's [passes.NAME] and [render] keys, "
         "e.g. --pass bloom.threshold=2.0 --pass tonemap.gain=[1.1,1,0.9] --pass csm.depth_bias=2 (passes: "
         "exposure, dof, motion_blur, bloom, tonemap, csm, shadow_atlas, ssao, ssgi; their options: docs/postfx.md, "
         "docs/shadows.md, docs/ssao.md, docs/ssgi.md). Repeatable.",
)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="prepass")
def main():
    """prepass: a Light Pre-Pass real-time rendering engine on WebGPU."""


@main.command()
@click.argument("scene", required=False, type=click.Path(dir_okay=False))
@click.option("-o", "--out", "out", default="out.png", show_default=True,
              help=".png: tone-mapped 8-bit image; .npy: float32 data (for --output color the scene's linear "
                   "radiance, before the camera's effects: no exposure, depth of field, motion blur or bloom); "
                   ".exr: OpenEXR float (for --output color the exposed HDR image before the tone curve, "
                   "with the camera's effects).")
@click.option("--size", default=None, help="WIDTHxHEIGHT; default: the scene's [render] size, else 1280x720.")
@click.option("--renderer", type=click.Choice(["lightprepass", "forward", "deferred"]), default=None,
              help="Overrides the scene's [render] renderer (default lightprepass).")
@click.option("--msaa", type=click.Choice(["1", "4"]), default=None,
              help="Samples per pixel (lightprepass: multisampled material pass; forward; not deferred); default: "
                   "the scene's [render] msaa, else 1.")
@click.option("--output", "view", type=click.Choice(["color", "normals", "depth", "lightbuffer", "ao", "cascades",
                                                    "shadowatlas"]), default="color",
              show_default=True, help="The final image, a viewable intermediate buffer (ao: the screen-space "
                                      "ambient occlusion), or a shadow debug view (cascades: the cascade each pixel "
                                      "uses; shadowatlas: the shadow-map cache).")
@click.option("--ssao/--no-ssao", "ssao", default=None,
              help="Screen-space ambient occlusion on or off (overrides the scene's [render] ssao; default off).")
@click.option("--ssao-radius", "ssao_radius", default=None,
              help="Metres within which occluders darken the ambient light, e.g. 0.5 (turns --ssao on).")
@click.option("--ssao-resolution", "ssao_resolution", type=click.Choice(["full", "half"]), default=None,
              help="half: ambient occlusion computed on one pixel of every 2×2 block, then upsampled (~3× cheaper; "
                   "turns --ssao on).")
@click.option("--ssgi/--no-ssgi", "ssgi", default=None,
              help="One bounce of screen-space indirect light on or off (overrides the scene's [render] ssgi; "
                   "default off).")
@click.option("--ssgi-radius", "ssgi_radius", default=None,
              help="Metres from which light bounces, e.g. 1.0 (turns --ssgi on).")
@click.option("--ssgi-resolution", "ssgi_resolution", type=click.Choice(["full", "half"]), default=None,
              help="half: indirect light gathered on one pixel of every 2×2 block, then upsampled (~3× cheaper; "
                   "turns --ssgi on).")
@click.option("--camera-model", "camera_model", default=None,
              help="A camera model (see `prepass cameras`): makes the camera physical with the model's settings.")
@click.option("--aperture", default=None, help="f-number, 0.5–64 (e.g. 2.8). Makes the camera physical.")
@click.option("--shutter", default=None, help="Shutter time in seconds, 1/25000–60 (e.g. 1/125 or 0.008).")
@click.option("--iso", default=None, help="Sensor sensitivity, 10–204800.")
@click.option("--focus", default=None, help="Focus distance in metres (default: the distance to the camera target).")
@click.option("--animation", default=None,
              help="glTF models: pose the model with this animation (its name or index) at --time; in a scene "
                   "file, every glTF object that has it.")
@click.option("--time", "anim_time", default=None,
              help="glTF models: seconds into --animation, e.g. 0.5 or 1/24 (default 0; wraps around its duration).")
@click.option("--blend", "blend", default=None,
              help="glTF models: blend --animation with another, NAME[@TIME]=WEIGHT, e.g. Run@0.2=0.4 (weight in "
                   "[0, 1]; TIME defaults to --time).")
@pass_option
@adapter_option
def render(scene, out, size, renderer, msaa, view, ssao, ssao_radius, ssao_resolution, ssgi, ssgi_radius,
           ssgi_resolution, camera_model, aperture, shutter, iso, focus, animation, anim_time, blend, pass_options,
           adapter):
    """Render SCENE.toml or a glTF model (.gltf/.glb; framed with a default camera and lights when
    it has none) — default: the built-in supershape scene — to OUT.

    --camera-model, --aperture, --shutter, --iso and --focus override the scene's camera (and make it
    a physical one: exposure from aperture, shutter and ISO; depth of field; motion blur).
    --animation and --time pose a glTF model (its nodes and skinned meshes) at a time of one of its
    animations (in a scene file: every glTF object that has an animation of that name or index);
    --blend mixes in a second animation."""
    from .api import render_to_file, with_camera
    from .assets.images import check_output_path
    from .assets.scenefile import apply_pass_options

    size = _parse_size(size)
    try:
        check_output_path(out)
        passes = _pass_flags(pass_options) if pass_options else {}
        _check_flags_before_loading(view, ssao, passes, animation, anim_time, blend)
        from_file = msaa is None  # the samples are the file's, not a flag's
        if not from_file:  # (else the views readable at the file's samples are listed below)
            _check_view(view, renderer, int(msaa))
        sf = load_scene(scene, size)
        msaa = _scene_msaa(msaa, renderer or sf.renderer, sf)
        try:  # the scene file's renderer and MSAA, checked as the flags are
            _check_view(view, renderer or sf.renderer, msaa)
        except ParameterError as exc:
            if not (from_file and "needs --msaa 1" in str(exc)):
                raise
            raise ParameterError(f"{exc} (the scene's [render] msaa = {msaa}; --msaa 1 overrides it)") from None
        if animation is not None or anim_time is not None:  # (--blend alone: refused before loading)
            _pose_animation(sf, scene, animation, anim_time, blend)
        _apply_screen_space(sf.scene, "ssao", ssao, ssao_radius, ssao_resolution)
        _apply_screen_space(sf.scene, "ssgi", ssgi, ssgi_radius, ssgi_resolution)
        apply_pass_options(sf.scene, passes)
        with _flags({"focus_distance": "--focus", "aperture": "--aperture", "shutter": "--shutter", "iso": "--iso",
                     "camera model": "--camera-model"}):
            with_camera(sf.scene, camera_model, sf.camera_models,
                        aperture=_camera_number(aperture, "--aperture"), shutter=shutter,
                        iso=_camera_number(iso, "--iso"), focus_distance=_camera_number(focus, "--focus"))
        t0 = time.perf_counter()
        result = render_to_file(sf.scene, out, size=size or sf.size, renderer=renderer or sf.renderer,
                                view=view, adapter=adapter, msaa=msaa)
        dt = time.perf_counter() - t0
    except (PrepassError, OSError) as exc:  # OSError: the output could not be written (disk full, permissions)
        _fail(exc)
    from .api import get_renderer

    gpu = get_renderer(renderer or sf.renderer, adapter, msaa).gpu
    w, h = result.size
    _echo(f"wrote {out} ({w}x{h}, {view}, {renderer or sf.renderer}) in {dt * 1000:.0f} ms on {gpu.describe()}")
    _note_if_black(result, sf.scene)
    _note_if_shadows_out_of_reach(sf.scene, result.size)
    _note_if_passes_idle(get_renderer(renderer or sf.renderer, adapter, msaa), passes)


def _note_if_passes_idle(renderer, passes: dict) -> None:
    """A note on stderr for each --pass NAME whose pass drew nothing in the frame (a PostFX pass
    that is off: dof without a physical camera whose lens has depth of field, motion_blur without a
    shutter, …) — its options changed nothing (found in a journey: --pass dof.adaptive_radius=true
    on the default scene had been taken without a word)."""
    frame = getattr(renderer, "frame", None)
    for name in passes:
        p = next((q for q in getattr(frame, "passes", ()) if q.name == name), None)
        if p is not None and getattr(p, "active", True) is False:
            click.echo(f"note: --pass {name}.…: the {name} pass is off for this scene (its option `enabled`), so its "
                       f"options changed nothing", err=True)


def _note_if_shadows_out_of_reach(scene, size) -> None:
    """A note on stderr when a shadowed directional light's cascades reach no object: every object
    lies beyond the shadow distance from the camera and no object's box touches a cascade's sphere
    (passes/shadows/csm.py: the cascades cover the view out to the shadow distance and their last
    sphere a little beyond). A model in centimetres framed from 400 units away under the 50 m
    default had cast no shadow without a word (found in a CLI journey). Objects nearer than the
    distance but out of view say nothing: a larger distance would not help them (found in review)."""
    from .passes.shadows.csm import MAX_SHADOW_DISTANCE, CascadeOptions, cascade_splits, slice_sphere
    from .scene.spatial import SpatialGraph

    csm = {**dataclasses.asdict(CascadeOptions()), **(scene.lights.shadow_options or {}).get("csm", {})}
    if not scene.object_count or not csm["enabled"] or not scene.lights.shadowed("directional"):
        return
    cam = scene.camera
    proj = cam.projection_matrix(size[0] / size[1])
    inv_view = np.linalg.inv(cam.view_matrix())
    eye, forward = inv_view[:3, 3], -inv_view[:3, 2] / np.linalg.norm(inv_view[:3, 2])
    near = float(cam.near)
    splits = cascade_splits(near, max(float(csm["max_distance"]), near * 1.001), int(csm["cascades"]),
                            float(csm["cascade_lambda"]))
    spheres = [slice_sphere(a, b, 1.0 / proj[0, 0], 1.0 / proj[1, 1]) for a, b in zip(splits[:-1], splits[1:])]
    graph = SpatialGraph.from_meshes(scene.meshes, scene.mesh_ids, aabbs=True)
    graph.update(scene.world)
    lo, hi = graph.world_aabbs
    nearest = float(np.min(np.linalg.norm(np.maximum(np.maximum(lo - eye, eye - hi), 0.0), axis=1)))
    if nearest <= float(csm["max_distance"]):
        return
    for zc, radius in spheres:  # a box within a sphere's reach (its nearest point to the centre)
        c = eye + forward * zc
        if (np.linalg.norm(np.maximum(np.maximum(lo - c, c - hi), 0.0), axis=1) <= radius).any():
            return
    # suggested: past the nearest object and the camera's target, what it frames (within the option's range)
    aim = max(nearest, float(np.linalg.norm(np.asarray(cam.target, np.float64) - eye)))
    fix = (f"raise it: --pass csm.max_distance={_round_up(min(aim, MAX_SHADOW_DISTANCE / 1.5))} (a scene file: "
           f"[render] shadow_distance)" if nearest < MAX_SHADOW_DISTANCE else
           f"the largest is {MAX_SHADOW_DISTANCE:g} m: scale the scene down")
    click.echo(f"note: no object is within the shadow distance ({csm['max_distance']:g} m from the camera; the "
               f"nearest is {nearest:.3g} m away): the directional lights cast no shadow here — {fix}", err=True)


def _round_up(x: float) -> str:
    """A round number half as much again as ``x`` (two significant digits), for a suggested value."""
    import math

    step = 10.0 ** (math.floor(math.log10(max(x, 1e-9))) - 1)
    return f"{math.ceil(x * 1.5 / step) * step:g}"


def _note_if_black(result, scene) -> None:
    """A note on stderr when the image written is nearly black (its brightest pixel ≤ 8/255): the
    exposure and how to raise it (found by a newcomer's journey: the pinhole model — sunny 16 — on
    the built-in scene wrote a black PNG without a word)."""
    from .scene.camera import shutter_text

    img = result.arrays.get("color")
    if img is None or int(img[..., :3].max()) > 8:
        return
    cam = scene.camera
    brightest = int(img[..., :3].max())
    comp = float(getattr(cam, "exposure_compensation", 0.0) or 0.0)  # (exposure = 1/(1.2·2^(EV100 − comp)))
    less = f", {comp:+g} EV of exposure_compensation" if comp else ""
    if "exposure_draws" in result.stats:  # auto-exposure ran (the camera's, or a [passes.exposure] table's)
        click.echo(f"note: the image is nearly black (its brightest pixel is {brightest}/255): auto-exposure meters "
                   f"the scene{' (' + less.removeprefix(', ') + ')' if less else ''} and finds almost no light in "
                   "view: add lights, or [render] ambient", err=True)
        return
    if getattr(cam, "physical", False):
        how = (f"exposed at EV {cam.ev100 - comp:.1f}: f/{cam.aperture:g}, {shutter_text(cam.shutter)}, ISO "
               f"{cam.iso:g} give EV100 {cam.ev100:.1f}{less}; raise --iso, open --aperture or lengthen --shutter"
               + (", or less negative compensation" if comp < 0 else ""))
    else:
        how = (f"exposed at EV {scene.ev100 - comp:.1f}: [render] ev100 = {scene.ev100:g}{less}; a lower ev100 "
               "brightens it" + (", or less negative compensation" if comp < 0 else ""))
    click.echo(f"note: the image is nearly black (its brightest pixel is {brightest}/255): the exposure is too low "
               f"for the scene's light ({how})", err=True)


def _scene_msaa(msaa, renderer: str, sf) -> int:
    """--msaa if given, else the scene's [render] msaa — at 1 for a renderer without MSAA (a
    ``--renderer deferred`` over a file that asks for 4; said on stderr)."""
    from .renderers import RENDERERS

    if msaa is not None:
        return int(msaa)
    samples = int(getattr(sf, "msaa", 1))
    if samples != 1 and not RENDERERS[renderer].MSAA_PASSES:
        click.echo(f"note: the {renderer} renderer has no MSAA: the scene's [render] msaa = {samples} is not used",
                   err=True)
        return 1
    return samples


@contextlib.contextmanager
def _flags(words: dict):
    """Re-raise a ParameterError of the block that does not name a flag with the flag of the one of
    ``words`` (message fragment → flag) that comes first in its message (a list of camera models
    may mention a shutter), so the user sees what to change."""
    try:
        yield
    except ParameterError as exc:
        msg = str(exc)
        found = [(msg.find(w), f) for w, f in words.items() if w in msg]
        if not found or "--" in msg:
            raise
        raise ParameterError(f"{min(found)[1]}: {msg}") from None  # the word the message starts nearest


def _check_view(view: str, renderer: str | None, msaa: int) -> None:
    """--output against --renderer and --msaa, before any work (the renderer's own errors name its
    render() outputs, which are not all --output views). ``renderer`` None: the scene's, checked
    again once the scene is loaded."""
    from .renderers import RENDERERS

    if renderer is None:
        return
    cls = RENDERERS[renderer]
    if view == "cascades" and msaa != 1 and cls.SOURCES["depth"].split(".")[0] in cls.MSAA_PASSES:
        raise ParameterError(f"--output cascades needs --msaa 1 with renderer {renderer!r} (the cascade view reads "
                             "the single-sampled depth, which its MSAA makes multisampled)")
    if view in ("color", "shadowatlas", "cascades"):
        return
    sources = cls.SOURCES
    if view in sources and msaa != 1 and sources[view].split(".")[0] in cls.MSAA_PASSES:
        raise ParameterError(f"--output {view} needs --msaa 1 with renderer {renderer!r} (its MSAA makes the {view} "
                             "buffer multisampled, which cannot be read back)")
    if view not in sources:
        # the views this renderer reads back at this --msaa (with 4, a buffer its MSAA passes write
        # is multisampled: the list had named views that then failed)
        def readable(v):
            src = sources.get("depth" if v == "cascades" else v)
            return src is not None and (msaa == 1 or src.split(".")[0] not in cls.MSAA_PASSES)

        views = ["color", *(v for v in ("normals", "depth", "lightbuffer", "ao", "cascades") if readable(v)),
                 "shadowatlas"]
        at = f" with --msaa {msaa}" if msaa != 1 else ""
        raise ParameterError(f"--output {view}: renderer {renderer!r} has no {view} buffer; its --output views{at}: "
                             f"{', '.join(views)}")


def _check_flags_before_loading(view, ssao, passes, animation, anim_time, blend) -> None:
    """What render's flags get wrong whatever the scene is, refused before it loads (a glTF's
    warnings and seconds of loading had come first: found in a CLI journey). ``passes``: --pass's
    checked options."""
    from .scene.animation import seconds

    # (the AO had been drawn anyway: --output ao turns it on over the scene's, not over a flag's)
    off = "--no-ssao" if ssao is False else ("--pass ssao.enabled=false" if passes.get("ssao", {}).get("enabled")
                                             is False else None)
    if view == "ao" and off:
        raise ParameterError(f"--output ao draws the screen-space ambient occlusion, which {off} turns off: drop one")
    if blend is not None and animation is None:
        raise ParameterError("--blend needs --animation (the animation it is blended with)")
    if anim_time is not None:
        with _flags({"animation time": "--time"}):
            seconds(anim_time)


def _pose_animation(sf, scene, animation, anim_time, blend) -> None:
    """--animation/--time/--blend: pose every glTF object of ``sf`` that has ``animation`` (a name, or
    an index into each object's own list) at --time, blended with --blend's animation where given.
    An animated object without it keeps its rest pose (said on stderr); none having it, or one that
    has it lacking --blend's animation, is a ParameterError naming the flag and the objects'
    animations (found in review: only the scene file's first animated object could be posed)."""
    from .assets.gltf_animation import pose_players
    from .scene.animation import seconds

    owners = sf.player_objects or range(len(sf.players))  # each player's [[object]] (positions: several)
    animated = [(i, p) for i, p in zip(owners, sf.players) if p is not None and p.names]
    if not animated:
        model = str(sf.path or "").lower().endswith((".gltf", ".glb"))
        what = "has none" if model else "has no glTF object with animations"
        raise ParameterError(f"--animation and --time pose glTF models by one of their animations: "
                             f"{scene or 'the scene'} {what}")
    one = len({i for i, _ in animated}) == 1  # one animated [[object]]: its own message, as the player words it

    def label(i):
        return "the model" if one else f"object[{i}]"  # (as scene-file errors count them: from 0)

    firsts = {i: p for i, p in reversed(animated)}  # an object's copies share its file's animations
    listing = "; ".join(f"{label(i)}: " + ", ".join(repr(n) for n in p.names) for i, p in sorted(firsts.items()))
    if animation is None:
        raise ParameterError(f"--time needs --animation (the name or index of an animation: {listing})")
    t = anim_time if anim_time is not None else 0.0
    with _flags({"animation time": "--time"}):
        seconds(t)

    def missing(p, name) -> ParameterError | None:
        try:
            p.index(name)
        except ParameterError as exc:
            return exc
        return None

    chosen = [(i, p) for i, p in animated if missing(p, animation) is None]
    if one and not chosen:
        raise ParameterError(f"--animation: {missing(animated[0][1], animation)}")
    if not chosen:
        raise ParameterError(f"--animation: no glTF object has an animation {animation!r} (their animations: "
                             f"{listing}; an index counts in each object's own list)")
    picked = {id(p) for _, p in chosen}
    for i in sorted({i for i, p in animated if id(p) not in picked}):
        click.echo(f"note: --animation {animation!r}: {label(i)} has no such animation; it keeps its rest pose",
                   err=True)
    if blend is None:
        pose_players([p for _, p in chosen], animation, t)
        return
    other, other_t, w = _parse_blend(blend, t, sorted({n for _, p in chosen for n in p.names}))
    with _flags({"animation time": "--blend"}):
        seconds(other_t)
    for i, p in chosen:
        exc = missing(p, other)
        if exc is not None:
            raise ParameterError(f"--blend: {exc}" if one else f"--blend: {label(i)}: {exc}")
    for _, p in chosen:
        p.pose_blend([(animation, t, 1.0 - w), (other, other_t, w)])


def _parse_blend(text: str, default_time, names=()):
    """--blend NAME[@TIME]=WEIGHT → (name, time, weight in [0, 1]); a NAME with "@" in it is taken
    whole when it is one of ``names`` (the model's animations), else the last "@" starts the time.
    ParameterError naming the flag."""
    spec, eq, weight = str(text).rpartition("=")
    if not eq or not spec:
        raise ParameterError(f"--blend must be NAME[@TIME]=WEIGHT, e.g. Run@0.2=0.4, got {text!r}")
    name, when = (spec, None) if spec in names or "@" not in spec else spec.rsplit("@", 1)
    try:
        w = float(weight)
    except ValueError:
        w = float("nan")
    if not 0.0 <= w <= 1.0:
        raise ParameterError(f"--blend weight must be a number in [0, 1], got {weight!r}")
    return name, default_time if when is None else when, w


def _apply_screen_space(scene, what: str, on, radius, resolution=None) -> None:
    """--ssao/--no-ssao, --ssao-radius, --ssao-resolution (what="ssao") or the --ssgi ones as overrides
    of the scene's ssao_options / ssgi_options."""
    from .passes.ssao import SSAOOptions, with_overrides
    from .passes.ssgi import SSGIOptions

    opts = dict(getattr(scene, f"{what}_options"))
    if on is False:  # (found in review: --no-ssao --ssao-radius 0.8 was taken without a word)
        given = [f"--{what}-{k}" for k, v in (("radius", radius), ("resolution", resolution)) if v is not None]
        if given:
            raise ParameterError(f"{' and '.join(given)} set{'s' if len(given) == 1 else ''} what --{what} computes, "
                                 f"but --no-{what} turns it off: drop one")
    if radius is not None:
        opts["radius"] = _camera_number(radius, f"--{what}-radius")
        if on is None:
            on = True
    if resolution is not None:
        opts["resolution"] = resolution
        if on is None:
            on = True
    if on is not None:
        opts["enabled"] = bool(on)
    try:
        with_overrides((SSAOOptions if what == "ssao" else SSGIOptions)(), opts, what)
    except ParameterError as exc:
        raise ParameterError(str(exc).replace(f"{what} radius", f"--{what}-radius")) from None
    setattr(scene, f"{what}_options", opts)


@main.command()
@click.argument("scene", required=False, type=click.Path(dir_okay=False))
@click.option("--size", default=None, help="Window size WIDTHxHEIGHT; default: the scene's [render] size, else 1280x720.")
@click.option("--renderer", type=click.Choice(["lightprepass", "forward", "deferred"]), default=None,
              help="The renderer to start with (switchable in the window).")
@click.option("--msaa", type=click.Choice(["1", "4"]), default=None,
              help="Samples per pixel to start with; default: the scene's [render] msaa, else 1.")
@click.option("--screenshot", default=None, type=click.Path(dir_okay=False),
              help="No window: draw the viewer (picture and panel) offscreen and write it to this PNG.")
@click.option("--no-ui", "no_ui", is_flag=True, help="Hide the panel.")
@pass_option
@adapter_option
def view(scene, size, renderer, msaa, screenshot, no_ui, pass_options, adapter):
    """Open SCENE.toml or a glTF model (default: the built-in scene) in the interactive viewer:
    drag to orbit, right/shift-drag to pan, wheel to zoom, WASD QE to fly, Esc to quit; the panel
    switches renderer, MSAA and debug views, sets the physical camera and plays glTF animations."""
    from .assets.images import check_output_path, write_png

    size = _parse_size(size)
    try:
        import imgui_bundle  # noqa: F401
    except ImportError:
        if not no_ui:
            _fail(ParameterError("the viewer's panel needs imgui-bundle: pip install 'prepass[viewer]' (which the "
                                 "window needs too: glfw)"))
    try:
        from .viewer import Viewer

        if screenshot is not None:  # ("" had meant no screenshot: a window, found in review)
            if not str(screenshot).lower().endswith(".png"):
                raise ParameterError(f"--screenshot writes a PNG: give a .png path, got {screenshot!r}")
            check_output_path(screenshot, "--screenshot")
        sf = load_scene(scene, size)
        _apply_pass_flags(sf.scene, pass_options)
        # refused as render refuses it (the window's switch to deferred drops MSAA; a file's 4 is a note)
        if (renderer or sf.renderer) == "deferred" and msaa not in (None, "1"):
            raise ParameterError("--msaa 4: the deferred renderer has no MSAA (docs/renderers.md); "
                                 "use --renderer lightprepass or forward, or --msaa 1")
        msaa = _scene_msaa(msaa, renderer or sf.renderer, sf)
        canvas = None
        if screenshot:
            from rendercanvas.offscreen import RenderCanvas

            canvas = RenderCanvas(size=size or sf.size)
        v = Viewer(sf, renderer=renderer or sf.renderer, size=size, adapter=adapter, msaa=msaa,
                   canvas=canvas, ui=not no_ui, settle=not screenshot)  # (a screenshot: render's first frame)
        if screenshot:
            canvas.draw()  # the panel sizes itself in its first frame
            canvas.request_draw()
            img = canvas.draw()
            if v.error or img is None:
                raise ParameterError(f"the viewer could not draw its picture: {v.error or 'the draw failed'}")
            write_png(screenshot, np.asarray(img)[..., :3])
            _echo(f"wrote {screenshot} ({v.size[0]}x{v.size[1]}, viewer, {v.renderer_name})")
            return
        v.run()
    except (PrepassError, OSError) as exc:
        _fail(exc)


def _apply_pass_flags(scene, values) -> None:
    """--pass NAME.OPTION=VALUE (repeatable): options of the scene's passes over the file's ([passes.NAME],
    [render] keys) and the --ssao/--ssgi flags' (``_pass_flags``)."""
    from .assets.scenefile import apply_pass_options

    if values:
        apply_pass_options(scene, _pass_flags(values))


def _pass_flags(values) -> dict:
    """--pass values as checked pass options ({pass: {option: value}}, as [passes.NAME] tables are
    checked). VALUE is a TOML value (2.0, true, [1.1, 1.0, 0.9], "hable"); a bare word is a string
    (operator=hable)."""
    import tomllib

    from .assets.scenefile import _PASS_TABLES, check_pass_options

    table: dict = {}
    for text in values:
        key, eq, raw = text.partition("=")
        name, dot, option = key.strip().partition(".")
        name, option, raw = name.strip(), option.strip(), raw.strip()
        if not eq or not dot or not name or not option or not raw:
            raise ParameterError(f"--pass {text!r}: give NAME.OPTION=VALUE, e.g. --pass bloom.threshold=2.0 (the "
                                 f"passes: {', '.join(_PASS_TABLES)})")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        if option in table.get(name, {}):
            raise ParameterError(f"--pass {name}.{option} is given twice: give it once")
        table.setdefault(name, {})[option] = value
    for name, opts in table.items():  # an array written without its brackets reads as a string
        fields = _pass_fields(name)
        for option, value in opts.items():
            if isinstance(value, str) and "," in value and isinstance(fields.get(option), tuple):
                raise ParameterError(f"--pass {name}.{option}: {value!r} is not an array: write it in brackets, "
                                     f"--pass '{name}.{option}=[{value}]'")
    return check_pass_options(table, "--pass")


def _pass_fields(name: str) -> dict:
    """{option: default} of the pass ``name``'s options ({} for a name that is not a pass)."""
    from .assets.scenefile import _PASS_TABLES, _pass_options_class

    if name not in _PASS_TABLES:
        return {}
    return {f.name: f.default for f in dataclasses.fields(_pass_options_class(name))}


def _camera_number(value, flag):
    if value is None:
        return None
    try:
        return float(value)
    except ValueError:
        raise ParameterError(f"{flag} must be a number, got {value!r}") from None


@main.command()
@click.argument("scene", required=False, type=click.Path(dir_okay=False))
def cameras(scene):
    """List the camera models (built-in, plus those SCENE.toml defines) with their settings."""
    from .assets.scenefile import load_scene_file
    from .scene.camera import CAMERA_MODELS, shutter_text

    try:
        if scene and str(scene).lower().endswith((".gltf", ".glb")):
            raise ParameterError(f"{scene}: glTF files define no camera models (scene files do, in "
                                 f"[camera_model.\"NAME\"] tables); the built-in ones: prepass cameras")
        extra = load_scene_file(scene).camera_models if scene else {}
    except PrepassError as exc:
        _fail(exc)
    for name, m in {**CAMERA_MODELS, **extra}.items():
        origin = "" if name in CAMERA_MODELS and name not in extra else f"  (from {scene})"
        _echo(f"{name}{origin}")
        if m.description:
            _echo(f"    {m.description}")
        lk = m.look
        wb = ("none" if not m.tint else f"6504 K, tint {m.tint:g}") if m.white_balance_k is None \
            else f"{m.white_balance_k:g} K, tint {m.tint:g}"
        _echo(f"    sensor {m.sensor_mm[0]:g}×{m.sensor_mm[1]:g} mm ({m.sensor_fit} fit), "
              f"{m.focal_length_mm:g} mm lens, "
              f"f/{m.aperture:g}, {shutter_text(m.shutter)}, ISO {m.iso:g}, {m.frame_rate:g} fps "
              f"→ EV100 {m.ev100:.2f}" + (f", compensation {m.exposure_compensation:+g} EV"
                                          if m.exposure_compensation else ""))
        _echo(f"    exposure {'auto' if m.auto_exposure else 'manual'}; depth of field "
              f"{'on' if m.dof else 'off'}; motion blur {'on' if m.motion_blur else 'off'}; white balance {wb}")
        _echo(f"    look: tone curve {lk.tonemap}, bloom {lk.bloom:g}, vignette {lk.vignette:g}, grain {lk.grain:g}, "
              f"saturation {lk.saturation:g}, contrast {lk.contrast:g}")


@main.command()
@adapter_option
def info(adapter):
    """Print the adapter, backend, driver, limits and features."""
    from .gpu.device import adapter_report, get_gpu

    try:
        report = adapter_report(get_gpu(adapter))
    except PrepassError as exc:
        _fail(exc)
    _echo(report)


@main.command()
@adapter_option
@click.option("--no-compile", is_flag=True, help="Only list the shaders.")
def shaders(adapter, no_compile):
    """List every shader (with its includes and variants) and compile each; exit 1 on any failure."""
    from .gpu.device import get_gpu
    from .shaders.compose import FEATURES, VARIANTS, compose, list_shaders, shader_module

    failures = 0
    try:
        gpu = None if no_compile else get_gpu(adapter)
    except PrepassError as exc:  # NoAdapterError, or ParameterError for a bad PREPASS_ADAPTER
        _fail(exc)
    names = list_shaders()
    for name in names:
        for defines in VARIANTS.get(name, [{}]):
            label = name + (" " + ",".join(f"{k}={v}" for k, v in sorted(defines.items())) if defines else "")
            try:
                composed = compose(name, defines)
                includes = [f for f in composed.files if f != name]
                status = "listed"
                if gpu is not None and FEATURES.get(name, "") not in gpu.features | {""}:
                    status = "skipped"  # needs a device feature this one lacks (noted below)
                elif gpu is not None:
                    t0 = time.perf_counter()
                    shader_module(gpu, name, defines)
                    status = f"ok {1000 * (time.perf_counter() - t0):6.1f} ms"
                _echo(f"{status:>14}  {label:<44} {len(composed.code.splitlines()):4d} lines"
                      + (f"  includes {', '.join(includes)}" if includes else "")
                      + (f"  (the device has no {FEATURES[name]!r})" if status == "skipped" else ""))
            except PrepassError as exc:
                failures += 1
                click.echo(f"{'FAILED':>14}  {label}\n{exc}", err=True)
    variants = sum(len(VARIANTS.get(name, [{}])) for name in names)
    _echo(f"{len(names)} shaders ({variants} variants), {failures} variant{'s' if failures != 1 else ''} failed")
    sys.exit(1 if failures else 0)


@main.command()
@click.argument("scene", required=False, default="lights")
@click.option("--n", "counts", default=None,
              help="Comma-separated counts, e.g. 1,64,256 (lights for 'lights', cubes for 'objects'). "
                   "Default: all of the scene's (lights 1,4,16,64,256,1024; objects 100,1000,10000); "
                   "any in lights 0..32768, objects 1..1000000.")
@click.option("--renderer", "renderers", default=None,
              help="Comma-separated renderers, e.g. lightprepass,forward,deferred. Default: every available one.")
@click.option("--size", default=None, help="WIDTHxHEIGHT. Default 1280x720 (a scene file: its [render] size).")
@click.option("--frames", type=click.IntRange(1, 100000), default=7, show_default=True,
              help="Timed frames per measurement (use ≥ 5).")
@click.option("--warmup", type=click.IntRange(0, 100000), default=2, show_default=True,
              help="Untimed warm-up frames before them.")
@click.option("--compare", default=None,
              help="Also time peer engines on the same scene: pygfx and/or pyrender (extra prepass[peers]).")
@click.option("--json", "json_path", default=None, help="Write one record per measurement to this JSON file.")
@click.option("--plot", "plot_path", default=None,
              help="Write a PNG plot of frame time vs n (matplotlib). Default: next to --json as .png, else none.")
@click.option("--move", is_flag=True,
              help="objects: every cube's transform changes every frame (per-stage scene CPU time reported).")
@click.option("--interleave", is_flag=True,
              help="Time prepass's measurements in rounds, one frame of every count and renderer per round "
                   "(each with its own renderer), so machine noise hits all alike; prints their ratios.")
@pass_option
@adapter_option
def bench(scene, counts, renderers, size, frames, warmup, compare, json_path, plot_path, move, interleave, pass_options,
          adapter):
    """Time frames (readback included) of SCENE: lights (default), objects, empty, a SCENE.toml file or a
    glTF model (.gltf/.glb, framed as `prepass render` frames it).

    Prints the adapter and a table: median and min–max frame ms, median main-thread CPU ms,
    per-pass GPU ms (where the adapter has timestamp-query) and the estimated MB of render
    targets written/read; with --compare, the ratios prepass/peer. See docs/benchmarks.md.
    """
    from pathlib import Path

    from . import bench as B
    from .assets.scenefile import load_scene_file
    from . import renderers as _renderers
    from .peers import parse_peers

    RENDERERS = _renderers.RENDERERS

    size = _parse_size(size)
    try:
        names = B.parse_names(renderers, tuple(RENDERERS), "renderer")
        peers = parse_peers(compare)
        sf = None
        if scene in B.SCENES:
            ns, label = B.parse_counts(counts, scene), scene
        elif scene.lower().endswith((".toml", ".gltf", ".glb")) or Path(scene).is_file():
            if counts is not None:
                raise ParameterError("--n does not apply to a scene file (its n is its light count)")
            # a glTF model as `prepass render` frames it (its camera and lights, else defaults)
            sf = load_scene(scene, size) if scene.lower().endswith((".gltf", ".glb")) else load_scene_file(scene)
            ns, label = None, Path(scene).name
        elif Path(scene).is_dir():
            raise ParameterError(f"scene {scene!r} is a folder; give a SCENE.toml or glTF file in it, or one of "
                                 f"{', '.join(B.SCENES)}")
        else:
            raise ParameterError(f"unknown bench scene {scene!r}; choose {', '.join(B.SCENES)}, a SCENE.toml file "
                                 f"or a glTF model")
        json_out = B.check_output(json_path, None, "--json")
        if json_out is not None and json_out.suffix.lower() == ".png":
            raise ParameterError(f"--json {json_path}: that names a picture; give the JSON its own path (e.g. "
                                 f"{json_out.with_suffix('.json').name}: the plot goes beside it as .png, or --plot PATH)")
        plot_option = "--plot"
        if plot_path is None and json_out is not None:
            plot_path, plot_option = str(json_out.with_suffix(".png")), "the plot beside --json"
        plot_out = B.check_output(plot_path, ".png", plot_option)
        if plot_out is not None and not B.have_matplotlib():
            click.echo("prepass: matplotlib is not installed (pip install 'prepass[bench]'): no plot will be written",
                       err=True)
            plot_out = None
        options = _pass_flags(pass_options)
        records = B.run_bench(label, ns, names, size or (sf.size if sf else B.DEFAULT_SIZE), frames, warmup,
                              peers, adapter, log=lambda line: click.echo(line, err=True), scene_file=sf,
                              move=move, interleave=interleave, pass_options=options)
    except (PrepassError, OSError) as exc:
        _fail(exc)
    if plot_out is not None and any(r["n"] <= 0 for r in records):
        drawn = any(r["n"] > 0 for r in records)
        click.echo("prepass: " + ("the plot leaves out n = 0 (log axes cannot show it)" if drawn else
                                  f"no plot: every measurement has n = 0, which log axes cannot show ({plot_out} "
                                  f"is not written)"), err=True)
    try:  # the files first: a closed or full standard output must not lose them
        if json_out is not None:
            B.write_json(records, json_out)
        plotted = plot_out is not None and B.write_plot(records, plot_out)
    except (PrepassError, OSError) as exc:  # the measurements are not lost with the file
        click.echo(B.format_table(records), err=True)
        _fail(exc)
    _echo(B.format_table(records))
    if json_out is not None:
        _echo(f"wrote {json_out} ({len(records)} records)")
    if plotted:
        _echo(f"wrote {plot_out}")


def exit_on_signals() -> None:
    """Turn SIGTERM and SIGHUP into a normal exit (status 128 + the signal), so an output being
    written is cleaned up as on Ctrl-C (assets/images.py atomic_path) instead of its temporary
    file being left beside it, as the signals' default action (no Python cleanup) left it."""
    import signal

    def _exit(signum, _frame):
        sys.exit(128 + signum)

    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is not None and signal.getsignal(sig) is not signal.SIG_IGN:  # nohup, trap '' TERM: still ignored
            signal.signal(sig, _exit)


def _hard_exit(code: int) -> None:  # os._exit, replaced in tests
    os._exit(code)


def interrupt_handler(interrupted: list):
    """The SIGINT handler of ``run``: the first Ctrl-C raises KeyboardInterrupt (outputs are cleaned
    up, the exit status is 130); a second one, while that cleanup or a GPU wait is still running,
    exits at once with 130 — "Aborted!" and no traceback — after removing the temporary files of
    outputs being written (assets/images.py atomic_path), which the cleanup it cuts short would have."""
    def _interrupt(signum, _frame):
        interrupted.append(signum)
        if len(interrupted) == 1:
            raise KeyboardInterrupt
        from .assets.images import remove_pending

        remove_pending()
        with contextlib.suppress(OSError, ValueError):
            sys.stderr.write("\nAborted!\n")
            sys.stderr.flush()
        _hard_exit(128 + signum)
    return _interrupt


def run() -> None:
    """The ``prepass`` command: ``main`` after ``exit_on_signals``. Ctrl-C exits with 130 (128 +
    SIGINT, as a shell reports an interrupted command; click's own handler says "Aborted!" and
    exits 1), a second Ctrl-C at once (:func:`interrupt_handler`), and click's own output failing
    (``prepass --help > /dev/full``) is one line, not a traceback — the commands' outputs go through
    ``_echo``."""
    import errno
    import signal

    exit_on_signals()
    interrupted: list = []
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not where SIGINT is ignored
        signal.signal(signal.SIGINT, interrupt_handler(interrupted))
    try:
        main()
    except SystemExit:
        if interrupted:
            sys.exit(128 + signal.SIGINT)
        raise
    except OSError as exc:
        if exc.errno == errno.EPIPE:  # click quiets a closed pipe itself; anything left is the same
            sys.exit(1)
        tb = exc.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        code = tb.tb_frame.f_code if tb is not None else None
        if code is None or code.co_name != "echo" or "click" not in code.co_filename:
            raise  # not click's own output failing: a bug, with its traceback
        _stdout_failed(exc)


if __name__ == "__main__":  # pragma: no cover
    run()
