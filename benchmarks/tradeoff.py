"""Speed against accuracy: Pelt's shells and fins against the same strands as real hair curves.

    .venv/bin/python -m benchmarks.tradeoff [--quick] [--out DIR] [--size PX] [--samples N]

Scene: the demo's bear with its camera and lights, a grazing camera along its side and the main camera
pulled back 3x ("far"); --quick: a furry sphere instead (not the bear: at the bear preset's density
its 6.25 units^2 make about 600 000 curves). The reference is the coat converted to curves
(pelt.convert_to_curves, Pelt's own shading along each strand), rendered in EEVEE and in Cycles; a
second seed of the same curves gives the curves-against-curves ceiling.

One factor at a time around the defaults (Auto shells, fins on every edge, the preset's resolution,
proxy fur shadows, no camera culling, stable topology off for these stills): shells 4/8/16/32/64, fins
off / every edge / silhouette only, texture resolution 128/256/512, fur shadows none / full, camera
culling (also with full shadows, where culled faces cast nothing); at the far camera, Auto against the
full coat (64 shells, also its reference for "SSIM vs 64 shells"). Per configuration: geometry
evaluation time, first and later render time (the first compiles shaders), vertices, textures, texture
bytes, materials; the image error against the curves in the same engine and against Cycles' curves:
SSIM of luminance downsampled 2x, the mean colour difference on fur pixels and the IoU of the fringe's
alpha (> 0.5, outside the bare skin; the ground is opaque, so the fringe is measured against the sky);
times as ratios to the curves' render in the same run.

The fringe twice: at the run's samples against EEVEE's curves (``fringe_iou``), and resolved
(``fringe_iou_16``): the coat in EEVEE and the curves in Cycles, both at 16 samples, the bare skin
from Cycles at 16. At one sample EEVEE draws each sub-pixel strand into a pixel or not, so two seeds of
the very same curves agree only about 0.78 there; Cycles' 16-sample coverage of them agrees about 0.97
(``ceiling`` rows), which is what lets the resolved figure measure the silhouette rather than the
aliasing. EEVEE's curves at 16 samples would cost 16 times their one-sample render (measured: linear
in samples), hours a frame on the bear here.

    .venv/bin/python -m benchmarks.tradeoff --fringe          only the resolved fringe: the bear's main and grazing
                                                              cameras, a few configurations, no EEVEE curves
    .venv/bin/python -m benchmarks.tradeoff --headline PX     only the default coat against the curves at the main camera, PX pixels
    .venv/bin/python -m benchmarks.tradeoff --curve-samples   only EEVEE's curves at 1 and 4 samples (seconds)
    .venv/bin/python -m benchmarks.tradeoff --groom           a sphere groomed with Blender's procedural hair assets,
                                                              Fur from Curves' coat against the groom itself

Writes DIR/tradeoff.csv, DIR/tradeoff.md and DIR/tradeoff.png (SSIM against render-time ratio, the
Pareto front marked); the other modes DIR/fringe.md, DIR/fringe_engines.md, DIR/lod.md and
DIR/curve_samples.md, DIR/headline_PX.md and DIR/groom.md. Every figure is from the software renderer this machine has.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

from devtools.blender import ROOT, evaluate, install  # noqa: E402  (sets the user folder before bpy)
from devtools.results import Report, command_line  # noqa: E402

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from devtools import metrics  # noqa: E402
from devtools.scenes import eevee, render  # noqa: E402

EEVEE = eevee()

FIELDS = ["camera", "config", "vertices", "textures", "texture_mib", "materials", "eval_s", "first_render_s",
          "render_s", "render_ratio", "ssim", "ssim_cycles", "ssim_full_coat", "colour_diff", "fringe_iou",
          "fringe_iou_16"]
COMMAND = ".venv/bin/python -m benchmarks.tradeoff"   # this run's, as typed (main sets it)
FRINGE_SAMPLES = 16   # enough for coverage, not aliasing, in both engines (the ceiling rows show it)


def sphere_stage():
    """Factory settings, Pelt enabled, one sun and the camera on a dark 48 x 24 skin sphere: (scene, skin)."""
    from devtools.scenes import bare_stage, skin_sphere
    bpy.ops.wm.read_factory_settings(use_empty=False)
    import addon_utils
    addon_utils.enable("bl_ext.user_default.pelt", default_set=True)
    scene, _ = bare_stage(energy=3.0, sun_rotation=(55.0, 0.0, -35.0), camera=((0.0, -4.0, 0.3), (86.0, 0.0, 0.0)))
    return scene, skin_sphere(48, 24, colour=(0.05, 0.035, 0.02))


def sphere_scene(pelt, density):
    scene, skin = sphere_stage()
    assert bpy.ops.pelt.add_fur(preset="bear", density=density, resolution=64) == {"FINISHED"}
    bpy.ops.mesh.primitive_plane_add(size=12, location=(0.0, 0.0, -1.1))   # a ground for the coat's shadow
    cam = scene.camera
    return scene, skin, pelt.addon.coat.owners.coat_of(skin), {"main": (cam.location.copy(), (0.0, 0.0, 0.0)),
                                                        "grazing": ((2.2, -3.4, 0.2), (1.0, 0.0, 0.0))}


def bear_scene(pelt, size):
    from devtools.scenes import demo_bear
    scene, bear, fur, _ = demo_bear(pelt, "--resolution", str(size))
    main = (tuple(scene.camera.location), (0.0, 0.0, 1.3))
    far = (tuple(np.array(main[1]) + 3.0 * (np.array(main[0]) - np.array(main[1]))), main[1])   # pulled back 3x
    return scene, bear, fur, {"main": main, "grazing": ((3.6, -2.2, 1.5), (0.45, 0.0, 1.2)), "far": far}


def aim(cam, location, target):
    from mathutils import Vector
    cam.location = location
    cam.rotation_euler = (Vector(target) - Vector(location)).to_track_quat("-Z", "Y").to_euler()


def reference_curves(pelt, scene, fur, segments):
    """The coat's strands as curves (the reference) and a second seed of them (its ceiling, hidden),
    both casting shadows as the coat does by default, drawn at their true width."""
    bpy.context.view_layer.objects.active = fur
    assert bpy.ops.pelt.convert_to_curves(segments=segments) == {"FINISHED"}
    curves = bpy.data.objects[f"{fur.name} Curves"]
    other, _ = pelt.addon.curves.convert(bpy.context, fur, segments=segments, seed=fur.pelt.seed + 1,
                                         name=f"{fur.name} Curves (seed 2)")
    for c in (curves, other):
        c.visible_shadow = True
    # EEVEE's default curve shape (Strand) draws every curve about a pixel wide whatever its radius;
    # Strip draws the true width, as Cycles does: the reference is the strands as they are
    scene.render.hair_type = "STRIP"
    other.hide_render = True
    return curves, other


def cost(pelt, fur):
    owned = pelt.addon.coat.owners.owned(fur)
    images = [x for x in owned if isinstance(x, bpy.types.Image)]
    nbytes = sum(pelt.addon.images.image_bytes(im) for im in images)
    materials = len([x for x in owned if isinstance(x, bpy.types.Material)])
    return len(images), nbytes / 2**20, materials


TWICE = True   # --quick renders each image once (the later-frame time is then the first's)


def shoot(scene, size, samples, engine, twice=None):
    """First and later render of the same frame: (image, first seconds, later seconds)."""
    img, first = render(scene, size, samples, engine)
    if not (TWICE if twice is None else twice):
        return img, first, first
    img, later = render(scene, size, samples, engine)
    return img, first, later


IMAGES = None


def keep(img, camera, name):
    """Save a render as an sRGB PNG when --images asks for them."""
    if IMAGES is None:
        return
    from PIL import Image
    IMAGES.mkdir(parents=True, exist_ok=True)
    from furgen.export import srgb_encode
    rgb = srgb_encode(img[::-1, :, :3])
    Image.fromarray((rgb * 255 + 0.5).astype(np.uint8)).save(IMAGES / f"{camera} {name}.png".replace(",", ""))


def compare(img, ref, body):
    lum = lambda x: metrics.luminance(metrics.downsample(x[..., :3] * 1.0, 2))   # noqa: E731
    region = metrics.downsample((np.maximum(img[..., 3], ref[..., 3]) > 0.02).astype(float), 2) > 0
    ssim = metrics.ssim(np.clip(lum(img), 0, 1), np.clip(lum(ref), 0, 1), mask=region)
    fur_px = (img[..., 3] > 0.5) & (ref[..., 3] > 0.5)
    a, b = metrics.masked_mean(img, fur_px), metrics.masked_mean(ref, fur_px)
    colour = float(np.max(np.abs(a - b) / np.maximum(b, 1e-6)))
    return ssim, colour, fringe_iou(img, ref, body)


def fringe_iou(img, ref, body):
    """IoU of the alpha > 0.5 outside the bare skin ``body``."""
    return metrics.iou((img[..., 3] > 0.5) & ~body, (ref[..., 3] > 0.5) & ~body)


def resolved_fringe(scene, size, curves, other, fur):
    """The fringe's references at FRINGE_SAMPLES in Cycles: (the curves, the bare skin, the seed-2
    ceiling's IoU). Leaves the coat shown and both curves hidden, ready for coat_fringe."""
    def alone(*shown):
        for obj in (fur, curves, other):
            obj.hide_render = obj not in shown
        return render(scene, size, FRINGE_SAMPLES, "CYCLES")[0]
    ref, body, twin = alone(curves), alone()[..., 3] > 0.5, alone(other)
    fur.hide_render, other.hide_render = False, True
    return ref, body, fringe_iou(twin, ref, body)


def coat_fringe(scene, size, fringe):
    """The visible coat's resolved fringe IoU against ``fringe`` (resolved_fringe's answer). Rendered
    without shadow maps: the fringe is the alpha, which shadows do not change, and a coat whose every
    shell casts (Full) took ten minutes a 16-sample render with them here."""
    ref, body, _ = fringe
    shadows = scene.eevee.use_shadows
    scene.eevee.use_shadows = False
    try:
        return fringe_iou(render(scene, size, FRINGE_SAMPLES, EEVEE)[0], ref, body)
    finally:
        scene.eevee.use_shadows = shadows


BASE = {"auto_shells": True, "fins": True, "silhouette_fins": False, "shadows": "PROXY", "culling": False}


def configurations(quick):
    """(name, settings) one factor at a time around the defaults."""
    out = [("default", {})]
    shells = (16,) if quick else (4, 8, 16, 32, 64)
    out += [(f"{n} shells", {"auto_shells": False, "shells": n}) for n in shells]
    out += [("no fins", {"fins": False})]
    if not quick:
        out += [("silhouette fins", {"silhouette_fins": True})]
        out += [(f"resolution {r}", {"resolution": r}) for r in (128, 256, 512)]
    out += [(f"fur shadows {mode.lower()}", {"shadows": mode}) for mode in ("NONE", "FULL")]
    out += [("camera culling", {"culling": True})]
    if not quick:
        out += [("camera culling, full shadows", {"culling": True, "shadows": "FULL"})]
    return [(name, dict(BASE, **kw)) for name, kw in out]


def apply(pelt, fur, settings, resolution, baked_slices):
    s = fur.pelt
    s.stable_mode = "OFF"
    s.auto_shells = settings["auto_shells"]
    if "shells" in settings:
        s.render_shells = s.viewport_shells = settings["shells"]
    s.fins = settings["fins"]
    s.silhouette_fins = settings["silhouette_fins"]
    slices = max(settings.get("shells", 0), baked_slices)   # more shells than slices need more slices baked
    want = str(settings.get("resolution", resolution))
    if s.slices != slices or s.resolution != want:
        s.slices, s.resolution = slices, want
        pelt.addon.coat.build.build(bpy.context, fur)
    s.fur_shadows = settings["shadows"]
    s.camera_culling = settings["culling"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a furry sphere, fewer configurations")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--size", type=int, default=0, help="image side (default 128, --quick 64)")
    ap.add_argument("--samples", type=int, default=0, help="EEVEE samples (default 2, --quick 1); Cycles gets 4x")
    ap.add_argument("--repeat", action="store_true", help="--quick: render each image twice too (later-frame times)")
    ap.add_argument("--density", type=float, default=1500.0, help="--quick: the sphere's hairs per unit area")
    ap.add_argument("--images", type=Path, default=None, help="also save every render here as PNG")
    ap.add_argument("--lod", type=int, default=0, metavar="PX",
                    help="only Auto against the full coat (64 shells) at the main and far cameras, PX pixels, no curves")
    ap.add_argument("--headline", type=int, default=0, metavar="PX",
                    help="only the default coat against the curves in EEVEE at the bear's main camera, PX pixels")
    ap.add_argument("--shading", action="store_true",
                    help="only the coat's shading against Principled Hair curves in Cycles, under a sun from the front and from behind and under an HDRI (a sphere, 128 px)")
    ap.add_argument("--curve-samples", action="store_true",
                    help="only how EEVEE's curves render time grows with samples (the quick sphere at 5000 hairs per unit area, 128 px)")
    ap.add_argument("--fringe", action="store_true",
                    help="only the resolved fringe IoU on the bear (main and grazing cameras, a few configurations, no EEVEE curves)")
    ap.add_argument("--fringe-engines", action="store_true",
                    help="only whether Cycles' curves stand in for EEVEE's in the resolved fringe (the quick sphere, 128 px, about 13 minutes)")
    ap.add_argument("--groom", action="store_true",
                    help="only Fur from Curves' coat against the procedural groom it was made from")
    ap.add_argument("--skin", action="store_true",
                    help="only Simplify Skin's levels against the whole skin on a subdivided Suzanne (no curves)")
    ap.add_argument("--seeds", type=int, default=0, metavar="N",
                    help="--fringe: also the default for N more draws of the coat's strands, each against its own curves")
    args = ap.parse_args(argv)
    global COMMAND
    COMMAND = command_line("benchmarks.tradeoff", argv if argv is not None else sys.argv[1:])
    size = args.size or (48 if args.quick else 128)
    samples = args.samples or (1 if args.quick else 2)
    global TWICE, IMAGES
    TWICE = args.repeat or not args.quick
    IMAGES = args.images
    pelt = install()
    if args.groom:
        return groom(pelt, args.size or 128, args.samples or 2, args.out)
    if args.lod:
        return level_of_detail(pelt, args.lod, samples, args.out)
    if args.headline:
        return headline(pelt, args.headline, args.samples or 1, args.out)
    if args.shading:
        return shading(pelt, args.size or 128, args.out)
    if args.fringe:
        return fringe_only(pelt, size, args.out, args.seeds)
    if args.curve_samples:
        return curve_samples(pelt, args.out)
    if args.fringe_engines:
        return fringe_engines(pelt, args.out)
    if args.skin:
        return skin_levels(pelt, args.size or 256, args.samples or 2, args.out)
    scene, skin, fur, cameras = sphere_scene(pelt, args.density) if args.quick else bear_scene(pelt, size)
    scene.render.film_transparent = True
    resolution, slices = fur.pelt.resolution, fur.pelt.slices
    curves, other = reference_curves(pelt, scene, fur, segments=6 if args.quick else 8)
    rows = []
    if args.quick:
        cameras.pop("grazing")
    for cam_name, (location, target) in cameras.items():
        aim(scene.camera, location, target)
        # the reference: curves alone over the same skin, in both engines, and the curves' own ceiling
        fur.hide_render, curves.hide_render = True, False
        t_eval, n_curve_pts = evaluate(curves, repeat=1)
        # (rendered once: minutes a frame on the bear, where shader compilation is noise; the ceiling once, at the main camera)
        ref, ref_first, ref_later = shoot(scene, size, samples, EEVEE, twice=False)
        ref_cycles, cyc_first, cyc_later = shoot(scene, size, samples * 4, "CYCLES", twice=False)
        keep(ref, cam_name, "curves EEVEE")
        keep(ref_cycles, cam_name, "curves Cycles")
        curves.hide_render = True
        body = render(scene, size, 1, "CYCLES")[0][..., 3] > 0.5   # the bare skin (and the ground)
        if cam_name == "main":
            other.hide_render = False
            ceiling = render(scene, size, samples, EEVEE)[0]
            other.hide_render = True
            ssim_ceiling, _, iou_ceiling = compare(ceiling, ref, body)
        # the fringe gate is posed at the main and grazing cameras only
        fringe = resolved_fringe(scene, size, curves, other, fur) if cam_name != "far" else None
        rows.append({"camera": cam_name, "config": "curves (EEVEE)", "vertices": n_curve_pts, "eval_s": t_eval,
                     "first_render_s": ref_first, "render_s": ref_later, "render_ratio": 1.0,
                     "ssim": 1.0, "ssim_cycles": compare(ref, ref_cycles, body)[0], "colour_diff": 0.0, "fringe_iou": 1.0})
        rows.append({"camera": cam_name, "config": "curves, seed 2 (ceiling)", "vertices": n_curve_pts,
                     "ssim": ssim_ceiling if cam_name == "main" else None,
                     "fringe_iou": iou_ceiling if cam_name == "main" else None, "fringe_iou_16": None if fringe is None else fringe[2]})
        rows.append({"camera": cam_name, "config": "curves (Cycles)", "vertices": n_curve_pts,
                     "first_render_s": cyc_first, "render_s": cyc_later, "render_ratio": cyc_later / ref_later,
                     "ssim": compare(ref_cycles, ref, body)[0], "ssim_cycles": 1.0})
        print(f"{cam_name:8s} curves: {n_curve_pts} points, EEVEE {ref_later:.1f} s; seed-2 ceiling SSIM {ssim_ceiling:.3f}, "
              f"fringe IoU {iou_ceiling:.3f}{'' if fringe is None else f' (resolved {fringe[2]:.3f})'}; Cycles render {cyc_later / ref_later:.2f}x EEVEE's", flush=True)
        fur.hide_render = False
        configs = configurations(args.quick) if cam_name != "far" else [   # the full coat first: Auto is compared with it
            ("64 shells", dict(BASE, auto_shells=False, shells=64)), ("default", dict(BASE))]
        full_coat = None
        for name, settings in configs:
            apply(pelt, fur, settings, resolution, slices)
            t_eval, n = evaluate(fur, repeat=1)
            img, first, later = shoot(scene, size, samples, EEVEE)
            ssim, colour, iou = compare(img, ref, body)
            textures, mib, materials = cost(pelt, fur)
            resolved = coat_fringe(scene, size, fringe) if fringe is not None else None
            keep(img, cam_name, name)
            if name == "64 shells":
                full_coat = img
            rows.append({"camera": cam_name, "config": name, "vertices": n, "textures": textures, "texture_mib": mib,
                         "materials": materials, "eval_s": t_eval, "first_render_s": first, "render_s": later,
                         "render_ratio": later / ref_later, "ssim": ssim, "ssim_cycles": compare(img, ref_cycles, body)[0],
                         "ssim_full_coat": compare(img, full_coat, body)[0] if full_coat is not None else None,
                         "colour_diff": colour, "fringe_iou": iou, "fringe_iou_16": resolved})
            print(f"{cam_name:8s} {name:18s} {n:>9} verts  render {later / ref_later:5.2f}x curves  "
                  f"SSIM {ssim:.3f} (Cycles curves {rows[-1]['ssim_cycles']:.3f})  fringe IoU {iou:.3f}"
                  f"{'' if resolved is None else f' (resolved {resolved:.3f})'}  "
                  f"colour {colour:.3f}", flush=True)
        apply(pelt, fur, dict(BASE), resolution, slices)
    write(args.out, rows, size, samples, "sphere (quick)" if args.quick else "demo bear")
    return 0


def level_of_detail(pelt, size, samples, out):
    """Auto shells near and far on the bear at ``size`` pixels: vertices and SSIM against 64 shells."""
    report = Report("lod", COMMAND, out)
    rows = []
    scene, bear, fur, cameras = bear_scene(pelt, size)
    scene.render.film_transparent = True
    resolution, slices = fur.pelt.resolution, fur.pelt.slices
    for cam_name in ("main", "far"):
        location, target = cameras[cam_name]
        aim(scene.camera, location, target)
        shots = {}
        for name, settings in (("64 shells", dict(BASE, auto_shells=False, shells=64)), ("default", dict(BASE))):
            apply(pelt, fur, settings, resolution, slices)
            _, n = evaluate(fur, repeat=1)
            shots[name] = (render(scene, size, samples, EEVEE)[0], n)
        fur.hide_render = True
        body = render(scene, size, 1, "CYCLES")[0][..., 3] > 0.5
        fur.hide_render = False
        full, auto = shots["64 shells"], shots["default"]
        rows.append((cam_name, f"{auto[1]:,}", f"{full[1]:,}", f"{auto[1] / full[1]:.0%}", f"{compare(auto[0], full[0], body)[0]:.3f}"))
    report.line(f"The demo's bear at {size} px, EEVEE {samples} samples, no curves: Auto (the default) against the full coat "
                f"(64 shells), SSIM of luminance downsampled 2×.")
    report.line()
    report.table(["camera", "Auto vertices", "64 shells' vertices", "Auto's share", "SSIM against 64 shells"], rows)
    report.write()
    return 0


SKIN_MESH_LEVEL = 4   # Suzanne subdivided 4 times: 126,290 vertices
SKIN_LEVELS = (0, 1, 2, 3, 4)


def skin_levels(pelt, size, samples, out):
    """Simplify Skin: the coat at each level against the whole skin's (level 0) on a dense mesh, Suzanne
    subdivided SKIN_MESH_LEVEL times, at ``size`` pixels: vertices, render time, SSIM, fringe IoU."""
    from benchmarks.big_mesh import stage
    report = Report("skin_simplify", COMMAND, out)
    head = stage(SKIN_MESH_LEVEL)
    scene = bpy.context.scene
    scene.render.film_transparent = True
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.rotation_euler = (math.radians(50), 0.0, math.radians(30))
    assert bpy.ops.pelt.add_fur(skin_simplify=0) == {"FINISHED"}   # the whole skin, whatever the Vertex Budget
    fur = bpy.data.objects[f"{head.name} Fur"]
    fur.pelt.stable_mode = "OFF"
    fur.hide_render = True
    body = render(scene, size, 1, "CYCLES")[0][..., 3] > 0.5   # the bare skin
    fur.hide_render = False
    rows, whole = [], []

    def row(label):
        """The coat as it stands against the whole skin's (the first row's): one table row."""
        _, n = evaluate(fur, repeat=1)
        img, _first, later = shoot(scene, size, samples, EEVEE, twice=True)
        keep(img, "suzanne", label)
        if not whole:
            whole.extend((img, n, later))
        ssim, colour, iou = compare(img, whole[0], body)
        print(f"{label}: {n:,} vertices, render {later:.1f} s, SSIM {ssim:.3f}, fringe IoU {iou:.3f}", flush=True)
        return f"{n:,}", f"{n / whole[1]:.0%}", f"{later / whole[2]:.2f}×", f"{ssim:.3f}", f"{iou:.3f}", f"{colour:.3f}"

    for level in SKIN_LEVELS:
        fur.pelt.skin_simplify = level
        rows.append((level, *row(f"simplify {level}")))
    # the floor of these figures: the whole skin's coat from other strands (seed 1) against seed 0's
    fur.pelt.skin_simplify = 0
    fur.pelt.seed = 1
    pelt.addon.live.flush()
    rows.append(("0, seed 1 (other strands)", *row("seed 1")))
    report.line(f"Suzanne subdivided {SKIN_MESH_LEVEL} times ({len(head.data.vertices):,} vertices), smooth, its camera 4 units "
                f"away, a sun; the default coat at {size} px, EEVEE {samples} samples (the later of two renders), each Simplify "
                f"Skin level against the whole skin's coat (level 0): SSIM of luminance downsampled 2×, the fringe IoU "
                f"(alpha > 0.5 outside the bare skin) and the largest relative difference of the fur's mean colour. The last "
                f"row is their floor: the whole skin's coat drawn from other strands (seed 1), which differs from seed 0's "
                f"strand by strand as much as any change of pattern does.")
    report.line()
    report.table(["Simplify Skin", "coat vertices", "of the whole skin's", "render time", "SSIM", "fringe IoU", "colour diff"], rows)
    report.write()
    return 0


def headline(pelt, size, samples, out):
    """The main table's headline row at another size: the default coat (its later render) against the
    curves' single EEVEE render at the bear's main camera, with the shells Auto draws there."""
    scene, bear, fur, cameras = bear_scene(pelt, size)
    scene.render.film_transparent = True
    aim(scene.camera, *cameras["main"])
    apply(pelt, fur, dict(BASE), fur.pelt.resolution, fur.pelt.slices)
    _, n = evaluate(fur, repeat=1)
    img, _, coat_s = shoot(scene, size, samples, EEVEE, twice=True)
    curves, _ = reference_curves(pelt, scene, fur, segments=8)
    fur.hide_render, curves.hide_render = True, False
    _, n_curve_pts = evaluate(curves, repeat=1)
    ref, curves_s, _ = shoot(scene, size, samples, EEVEE, twice=False)
    curves.hide_render = True
    body = render(scene, size, 1, "CYCLES")[0][..., 3] > 0.5
    ssim, colour, iou = compare(img, ref, body)
    report = Report(f"headline_{size}", COMMAND, out)
    report.line(f"The demo's bear at {size} px, main camera, EEVEE {samples} sample(s): the default coat (Auto shells, "
                f"fins on every edge, proxy shadows; its second render) against the same strands as curves (one render).")
    report.line()
    report.table(["what", "vertices", "render (s)", "curves' render / coat's", "SSIM", "fringe IoU", "colour diff"], [
        ("curves (EEVEE)", f"{n_curve_pts:,}", f"{curves_s:.1f}", "", "1.000", "1.000", "0.000"),
        ("default coat", f"{n:,}", f"{coat_s:.2f}", f"{curves_s / coat_s:.0f}×", f"{ssim:.3f}", f"{iou:.3f}", f"{colour:.3f}")])
    report.write()
    print(f"headline {size} px: coat {coat_s:.2f} s, curves {curves_s:.1f} s, {curves_s / coat_s:.0f}x, SSIM {ssim:.3f}", flush=True)
    return 0


GROOM_DENSITY = 20000.0   # hairs per unit area: about 250 000 curves on the sphere, fur rather than stubble
PROFILE = ("Set Hair Curve Profile", {"Radius": 0.0003})
GROOMS = {   # Blender's procedural hair assets after Generate Hair Curves
    "frizzed": (("Frizz Hair Curves", {"Distance": 0.002}), PROFILE),
    "curled in clumps": (("Curl Hair Curves", {"Radius": 0.003, "Frequency": 6.0, "Curl Start": 0.2}),
                         ("Frizz Hair Curves", {"Distance": 0.002}), PROFILE),
}


def groom_reference(pelt, fur, groom_obj):
    """The groom drawn with the coat's own curve material (as the main table's curves are): Convert to
    Curves makes the material and the look it reads, then the curves are swapped for the groom's, given
    the attributes that material reads (height along each hair, the skin normal at its root)."""
    curves, _ = pelt.addon.curves.convert(bpy.context, fur, segments=2, name="Groom (drawn)")
    src = groom_obj.data
    n_curves, n_points = len(src.curves), len(src.points)
    data = src.copy()
    first = np.empty(n_curves, np.int32)
    data.curves.foreach_get("first_point_index", first)
    counts = np.diff(np.append(first, n_points))
    pos = np.empty(n_points * 3, np.float32)
    data.points.foreach_get("position", pos)
    pos = pos.reshape(-1, 3)
    curve_of = np.repeat(np.arange(n_curves), counts)
    step = np.r_[0.0, np.linalg.norm(np.diff(pos, axis=0), axis=1)]
    step[first] = 0.0
    along = np.cumsum(step)
    along -= along[first][curve_of]
    total = np.maximum(np.bincount(curve_of, step, n_curves), 1e-12)
    root = pos[first]
    normal = root / np.linalg.norm(root, axis=1, keepdims=True)   # the sphere's normal at each root
    A = pelt.attributes

    def add(name, kind, domain, values, key="value"):
        if name in data.attributes:
            data.attributes.remove(data.attributes[name])
        data.attributes.new(name, kind, domain).data.foreach_set(key, np.ascontiguousarray(values, np.float32).ravel())

    add(A.HEIGHT, "FLOAT", "POINT", along / total[curve_of])
    add(A.BASE_NORMAL, "FLOAT_VECTOR", "POINT", normal[curve_of], "vector")
    add(pelt.addon.curves.SHADE, "FLOAT", "CURVE", np.ones(n_curves))
    for m in list(curves.modifiers):   # the groom's points are already where they grow
        curves.modifiers.remove(m)
    old = curves.data
    data.materials.clear()
    data.materials.append(old.materials[0])
    curves.data = data
    bpy.data.hair_curves.remove(old)
    curves.visible_shadow = True
    return curves


def groom(pelt, size, samples, out):
    """Fur from Curves against the groom it reads: a sphere groomed with Blender's procedural hair assets
    (Generate Hair Curves, then frizz, or curls that the Curl asset turns around guide hairs in clumps,
    and a hair profile), the coat made from it at its defaults and at 64 shells, each against the groom
    drawn as curves with the coat's own curve material, both casting shadows; the main table's figures."""
    report = Report("groom", COMMAND, out)
    report.line(f"A UV sphere (48 × 24) groomed with Blender's procedural hair assets: Generate Hair Curves at "
                f"{GROOM_DENSITY:,.0f} hairs a unit area, 0.08 long, then the steps named; {size} px, EEVEE {samples} "
                f"sample(s), one sun, both casting shadows. *Fur from Curves* builds the coat (its figures are what it "
                f"read). The groom is drawn with the coat's own curve material; fringe IoU resolved as in the main "
                f"table (the coat in EEVEE, the groom in Cycles, {FRINGE_SAMPLES} samples); mean colour is the coat's "
                f"over the groom's on the fur both cover.")
    rows = []
    for label, steps in GROOMS.items():
        rows += _groom_rows(pelt, size, samples, label, steps)
    report.line()
    report.table(["groom", "what", "vertices", "render (s)", "groom's render / coat's", "SSIM", "fringe IoU",
                  "mean colour ratio", "Fur from Curves read"], rows)
    report.write()
    return 0


def _groom_rows(pelt, size, samples, label, steps):
    from devtools.scenes import procedural_groom
    scene, skin = sphere_stage()
    scene.render.film_transparent = True
    hair = procedural_groom(skin, density=GROOM_DENSITY, length=0.08, points=8, steps=steps, apply=True)
    bpy.context.view_layer.objects.active = hair
    t = time.perf_counter()
    assert bpy.ops.pelt.fur_from_curves() == {"FINISHED"}
    read_s = time.perf_counter() - t
    fur = pelt.addon.coat.owners.coat_of(skin)
    s = fur.pelt
    p = pelt.addon.coat.params.params_of(s)
    read = (f"{read_s:.1f} s: density {s.density:,.0f}, height {s.height:.3f}, tilt {math.degrees(s.tilt.mean):.0f}° ± "
            f"{math.degrees(s.tilt.deviation):.0f}°, curl {p.curl_radius.a * 1000:.1f} mm × {p.curl_turns.a:.1f} turns")
    reference = groom_reference(pelt, fur, hair)
    hair.hide_render = True
    scene.render.hair_type = "STRIP"   # the true width, as Cycles draws it (see reference_curves)

    def shown(*objs):
        for o in (fur, reference):
            o.hide_render = o not in objs

    shown(reference)
    ref, ref_s, _ = shoot(scene, size, samples, EEVEE, twice=False)   # minutes: once, as the main table's curves
    ref_cycles = render(scene, size, FRINGE_SAMPLES, "CYCLES")[0]
    keep(ref, f"groom {label}", "curves EEVEE")
    keep(ref_cycles, f"groom {label}", "curves Cycles")
    shown()
    body = render(scene, size, FRINGE_SAMPLES, "CYCLES")[0][..., 3] > 0.5
    name = f"{label} (" + ", ".join(a.replace(" Hair Curves", "") for a, _ in steps) + ")"
    rows = [(name, "groom (curves)", f"{len(hair.data.points):,} points", f"{ref_s:.1f}", "", "1.000", "1.000", "1.00", read)]
    for what, settings in (("default coat", dict(BASE)), ("64 shells", dict(BASE, auto_shells=False, shells=64))):
        shown(fur)
        apply(pelt, fur, settings, s.resolution, s.slices)
        _, n = evaluate(fur, repeat=1)
        img, _, coat_s = shoot(scene, size, samples, EEVEE)
        keep(img, f"groom {label}", what)
        ssim, _, _ = compare(img, ref, body)
        fringe = coat_fringe(scene, size, (ref_cycles, body, None))
        fur_px = (img[..., 3] > 0.5) & (ref[..., 3] > 0.5)
        ratio = float(metrics.masked_mean(img, fur_px)[:3].mean() / max(float(metrics.masked_mean(ref, fur_px)[:3].mean()), 1e-9))
        rows.append(("", what, f"{n:,}", f"{coat_s:.2f}", f"{ref_s / coat_s:.0f}×", f"{ssim:.3f}", f"{fringe:.3f}", f"{ratio:.2f}", ""))
        print(f"groom {label}: {what}: coat {coat_s:.2f} s, groom {ref_s:.1f} s, SSIM {ssim:.3f}, fringe {fringe:.3f}", flush=True)
    return rows


SHADING_DENSITY = 10000.0   # hairs per unit area: about 125 000 curves on the sphere


def shading(pelt, size, out):
    """The coat in EEVEE against the same strands as curves with Principled Hair (Chiang) in Cycles, in
    the coat's root and tip colours and per-strand shade, on issue 24's sphere under one sun, that sun
    behind the sphere, and Blender's city HDRI alone: the mean linear colour of the fur both cover, and the angle between the
    brightest sheen on the coat (Sheen 0.6 minus 0, same samples) and the brightest light on the
    reference. Writes DIR/shading.md."""
    import addon_utils
    from devtools.scenes import HDRI, against_principled, principled_reference, sphere_normals, world_lit_sphere
    coat_samples, ref_samples = 8, 64
    rows = []
    for light in ("sun", "backlit", "hdri"):
        bpy.ops.wm.read_factory_settings(use_empty=False)
        addon_utils.enable("bl_ext.user_default.pelt", default_set=True)
        scene, _skin, fur = world_lit_sphere(pelt, light, density=SHADING_DENSITY)
        fur.pelt.sheen_strength = 0.0
        off, _ = render(scene, size, coat_samples, EEVEE)
        fur.pelt.sheen_strength = 0.6
        on, coat_s = render(scene, size, coat_samples, EEVEE)
        sheen = metrics.luminance(on[..., :3] - off[..., :3])
        ref, curves = principled_reference(pelt, scene, fur, size, ref_samples)
        # the reference's direct light alone: how much of it is light scattered from strand to strand
        fur.hide_render, bpy.data.objects[f"{fur.name} Curves"].hide_render = True, False
        scene.cycles.max_bounces = 0
        direct, _ = render(scene, size, ref_samples, "CYCLES")
        keep(on, light, "coat"), keep(ref, light, "Principled Hair")
        keep(np.dstack([np.repeat(np.clip(sheen[..., None] * 10, 0, 1), 3, axis=2), on[..., 3:]]), light, "coat sheen x10")
        apart, a, b = against_principled(on, sheen, ref, sphere_normals(scene, size))
        ratio = float(metrics.luminance(a) / max(float(metrics.luminance(b)), 1e-9))
        name = {"sun": "one sun", "backlit": "that sun behind the sphere"}.get(light, f"HDRI {HDRI}.exr")
        shared = (on[..., 3] > 0.5) & (ref[..., 3] > 0.5)
        direct_share = float(metrics.luminance(metrics.masked_mean(direct, shared)[:3]) / max(float(metrics.luminance(b)), 1e-9))
        rows.append((name, f"{curves:,}", " ".join(f"{c:.4f}" for c in a), " ".join(f"{c:.4f}" for c in b),
                     f"{ratio:.2f}", f"{direct_share:.0%}", f"{apart:.1f}°"))
        print(f"shading {name}: coat {a}, Principled Hair {b}, ratio {ratio:.2f}, highlight {apart:.1f} degrees apart", flush=True)
    report = Report("shading", COMMAND, out)
    report.line(f"Issue 24's sphere (48 × 24, matte skin) with the bear coat at its defaults but {SHADING_DENSITY:.0f} hairs "
                f"per unit area, {size} px: the coat in EEVEE ({coat_samples} samples) against its strands as curves with "
                f"Principled Hair (Chiang, coloured root to tip as the coat, times each strand's shade) in Cycles "
                f"({ref_samples} samples). Colour: mean linear RGB where both cover the pixel; highlight: the angle "
                "between the mean normals of the brightest 10 % of the coat's sheen and of the reference's light.")
    report.line()
    report.table(["light", "curves", "coat's mean colour", "Principled Hair's", "coat / reference (luminance)",
                  "reference's direct light (no bounces) of its whole", "highlight apart"], rows)
    report.write()
    return 0


FRINGE_CONFIGS = [("default", {}), ("no fins", {"fins": False}), ("silhouette fins", {"silhouette_fins": True}),
                  ("16 shells", {"auto_shells": False, "shells": 16}), ("64 shells", {"auto_shells": False, "shells": 64})]


def fringe_only(pelt, size, out: Path, seeds=0):
    """The resolved fringe IoU (16 samples, curves in Cycles) at the bear's main and grazing cameras,
    then the default's for ``seeds`` more draws of the coat's strands (each against its own curves):
    writes DIR/fringe.md."""
    scene, bear, fur, cameras = bear_scene(pelt, size)
    scene.render.film_transparent = True
    resolution, slices = fur.pelt.resolution, fur.pelt.slices
    curves, other = reference_curves(pelt, scene, fur, segments=8)
    # every curve has segments + 1 points
    points = pelt.addon.arrays.attribute(curves.data, "position", 3).reshape(len(curves.data.curves), -1, 3)
    reach = np.linalg.norm(points - points[:, :1], axis=2).max(axis=1) / fur.pelt.height
    strays = f"{int((reach > 2).sum())} of {len(reach)} curves reach further than 2 fur heights from their roots (furthest {reach.max():.2f})"
    print(strays, flush=True)
    lines = [f"The demo's bear, {size} px; the coat in EEVEE and the curves in Cycles, {FRINGE_SAMPLES} samples each. "
             f"Fringe: alpha > 0.5 outside the bare skin. {strays}.", "", "| camera | configuration | fringe IoU |", "|---|---|---|"]
    for cam_name in ("main", "grazing"):
        aim(scene.camera, *cameras[cam_name])
        fringe = resolved_fringe(scene, size, curves, other, fur)
        lines.append(f"| {cam_name} | curves, seed 2 (ceiling) | {fringe[2]:.3f} |")
        print(f"{cam_name:8s} curves, seed 2 (ceiling)  fringe IoU {fringe[2]:.3f}", flush=True)
        for name, kw in FRINGE_CONFIGS:
            apply(pelt, fur, dict(BASE, **kw), resolution, slices)
            value = coat_fringe(scene, size, fringe)
            lines.append(f"| {cam_name} | {name} | {value:.3f} |")
            print(f"{cam_name:8s} {name:25s} fringe IoU {value:.3f}", flush=True)
        apply(pelt, fur, dict(BASE), resolution, slices)
    lines += seed_spread(pelt, scene, fur, cameras, size, seeds)
    report = Report("fringe", COMMAND, out)
    report.lines = lines
    report.write()
    return 0


def seed_spread(pelt, scene, fur, cameras, size, seeds):
    """Table rows: the default's resolved fringe IoU for the coat's seed + 1 … + seeds, each coat
    rebuilt and measured against its own curves (converting again replaces them) and their second
    seed's ceiling."""
    if not seeds:
        return []
    rows, seen = [], {"main": [], "grazing": []}
    base = fur.pelt.seed
    for k in range(1, seeds + 1):
        fur.pelt.seed = base + k
        pelt.addon.coat.build.build(bpy.context, fur, force=True)
        apply(pelt, fur, dict(BASE), fur.pelt.resolution, fur.pelt.slices)
        curves, other = reference_curves(pelt, scene, fur, segments=8)
        for cam_name in seen:
            aim(scene.camera, *cameras[cam_name])
            fringe = resolved_fringe(scene, size, curves, other, fur)
            value = coat_fringe(scene, size, fringe)
            seen[cam_name].append(value)
            rows.append(f"| {cam_name} | default, coat seed +{k} (ceiling {fringe[2]:.3f}) | {value:.3f} |")
            print(f"{cam_name:8s} default, coat seed +{k}     fringe IoU {value:.3f} (ceiling {fringe[2]:.3f})", flush=True)
    return rows + [f"| {cam_name} | default, mean of seeds +1 … +{seeds} | {np.mean(v):.3f} |" for cam_name, v in seen.items()]


def fringe_engines(pelt, out):
    """The resolved fringe's stand-in checked: on the quick sphere (few enough curves for EEVEE at
    FRINGE_SAMPLES), EEVEE's curves against Cycles' and the coat against each."""
    scene, skin, fur, cameras = sphere_scene(pelt, 5000.0)
    scene.render.film_transparent = True
    curves, other = reference_curves(pelt, scene, fur, segments=8)
    aim(scene.camera, *cameras["main"])
    ref, body, ceiling = resolved_fringe(scene, 128, curves, other, fur)
    coat = render(scene, 128, FRINGE_SAMPLES, EEVEE)[0]
    fur.hide_render, curves.hide_render = True, False
    eevee_curves = render(scene, 128, FRINGE_SAMPLES, EEVEE)[0]
    report = Report("fringe_engines", COMMAND, out)
    report.line(f"Does Cycles' resolved curves stand in for EEVEE's? A furry sphere of {len(curves.data.curves):,} curves, 128 px, "
                f"{FRINGE_SAMPLES} samples, main camera; fringe IoU:")
    report.line()
    report.table(["what", "against", "fringe IoU"], [
        ("Cycles' curves, second seed", "Cycles' curves", f"{ceiling:.3f}"),
        ("EEVEE's curves", "Cycles' curves", f"{fringe_iou(eevee_curves, ref, body):.3f}"),
        ("the coat", "Cycles' curves", f"{fringe_iou(coat, ref, body):.3f}"),
        ("the coat", "EEVEE's curves", f"{fringe_iou(coat, eevee_curves, body):.3f}")])
    report.write()
    return 0


def curve_samples(pelt, out):
    """EEVEE's curves render at 1 (twice: the first compiles) and 4 samples: seconds each."""
    scene, skin, fur, _ = sphere_scene(pelt, 5000.0)
    scene.render.film_transparent = True
    curves, _ = reference_curves(pelt, scene, fur, segments=8)
    fur.hide_render = True
    times = [render(scene, 128, n, EEVEE)[1] for n in (1, 1, 4)]
    report = Report("curve_samples", COMMAND, out)
    report.line(f"{len(curves.data.curves):,} curves, EEVEE 128 px: 1 sample {times[0]:.1f} s, again {times[1]:.1f} s, "
                f"4 samples {times[2]:.1f} s ({times[2] / times[1]:.2f}× one sample's second render).")
    report.write()
    return 0


def write(out: Path, rows, size, samples, scene_name):
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "tradeoff.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in r.items()})
    fmt = lambda v, p=3: "" if v is None else (f"{v:.{p}f}" if isinstance(v, float) else str(v))   # noqa: E731
    lines = [f"Scene: {scene_name}; {size} px; EEVEE {samples} samples, Cycles {4 * samples}. Render-time ratios are to the "
             "curves' EEVEE render in the same run (rendered once).", "",
             "| camera | configuration | vertices | textures (MiB) | render vs curves | SSIM | SSIM vs Cycles curves | SSIM vs 64 shells | fringe IoU | fringe IoU, 16 samples vs Cycles' curves | colour diff |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        tex = "" if r.get("textures") is None else f"{r['textures']} ({r['texture_mib']:.1f})"
        lines.append(f"| {r['camera']} | {r['config']} | {r['vertices']} | {tex} | {fmt(r.get('render_ratio'), 2) + ('x' if r.get('render_ratio') is not None else '')} | "
                     f"{fmt(r.get('ssim'))} | {fmt(r.get('ssim_cycles'))} | {fmt(r.get('ssim_full_coat'))} | {fmt(r.get('fringe_iou'))} | "
                     f"{fmt(r.get('fringe_iou_16'))} | {fmt(r.get('colour_diff'))} |")
    report = Report("tradeoff", COMMAND, out)
    report.lines = lines
    report.write()
    plot(out / "tradeoff.png", [r for r in rows if r["camera"] == "main" and "textures" in r])


def pareto(points):
    """Indices of the points no other point beats in both time (lower) and SSIM (higher)."""
    keep = []
    for i, (t, s) in enumerate(points):
        if not any((t2 <= t and s2 >= s) and (t2 < t or s2 > s) for j, (t2, s2) in enumerate(points) if j != i):
            keep.append(i)
    return sorted(keep, key=lambda i: points[i][0])


def plot(path, rows):
    """SSIM against render time (log ratio to the curves), Pillow only: the Pareto front joined in red."""
    from PIL import Image, ImageDraw
    w, h, m = 720, 480, 60
    img = Image.new("RGB", (w, h), "white")
    d = ImageDraw.Draw(img)
    pts = [(math.log10(max(r["render_ratio"], 1e-3)), r["ssim"]) for r in rows]
    x0, x1 = min(p[0] for p in pts) - 0.1, max(p[0] for p in pts) + 0.1   # the coat's range: the curves sit at 1x, SSIM 1
    y0, y1 = min(p[1] for p in pts) - 0.02, min(max(p[1] for p in pts) + 0.02, 1.0)
    to = lambda p: (m + (p[0] - x0) / (x1 - x0) * (w - 2 * m), h - m - (p[1] - y0) / (y1 - y0) * (h - 2 * m))   # noqa: E731
    d.rectangle([m, m, w - m, h - m], outline="black")
    d.text((w // 2 - 110, h - m + 25), "render time / curves render (log10)", fill="black")
    d.text((8, m - 20), "SSIM against the curves (EEVEE, 2x downsampled)", fill="black")
    for tick in np.arange(math.floor(x0 * 10) / 10, x1 + 1e-9, 0.1 if x1 - x0 < 1.5 else 0.5):
        if tick < x0:
            continue
        x, _ = to((tick, y0))
        d.line([x, h - m, x, h - m + 5], fill="black")
        d.text((x - 12, h - m + 8), f"{10 ** tick:.2g}x", fill="black")
    for tick in np.arange(math.ceil(y0 * 100) / 100, y1 + 1e-9, 0.01 if y1 - y0 < 0.15 else 0.05):
        _, y = to((x0, tick))
        d.line([m - 5, y, m, y], fill="black")
        d.text((m - 40, y - 6), f"{tick:.2f}", fill="black")
    front = pareto(pts)
    d.line([to(pts[i]) for i in front], fill="red", width=2) if len(front) > 1 else None
    for i, (p, r) in enumerate(zip(pts, rows)):
        x, y = to(p)
        colour = "red" if i in front else "navy"
        d.ellipse([x - 4, y - 4, x + 4, y + 4], fill=colour)
        d.text((x + 6, y - 6 + 10 * (i % 2)), r["config"], fill=colour)   # alternate rows: fewer overlaps
    d.text((w - m - 230, m + 8), "the curves themselves: 1x, SSIM 1", fill="grey")
    img.save(path)


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.exit(code)
