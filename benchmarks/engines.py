"""EEVEE against Cycles, measured in one run (linear light).

    .venv/bin/python -m benchmarks.engines [--quick] [--out DIR]

1. The demo's bear in both engines (480 px; --quick 160): mean linear colour of the fur, brightness and
   coverage of the fringe beyond the bare body, as EEVEE / Cycles ratios.
2. Level of detail: the bear's coverage at 8 and 4 of its 32 slices against all 32, in each engine.
3. The pixel pattern on the demo's bear: the strongest 2- or 4-pixel period of the fur's high-passed
   spectrum (peak over median) with Pelt's hand-filtered lookup taps, and with the filtered image node
   they replaced.
4. The sheen in a cast shadow (and where lit), against the unshadowed sheen, in each engine.

Writes DIR/engines.md (default benchmarks/results).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from devtools.results import Report, command_line  # noqa: E402
from devtools.blender import demo_file as run_demo, install  # noqa: E402  (sets the user folder before bpy)

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from devtools import metrics  # noqa: E402
from devtools.scenes import eevee, render  # noqa: E402

EEVEE = eevee()



def demo_file(size):
    return run_demo("--resolution", str(size), "--samples", "1", "--transparent")


def open_demo(path):
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    return bpy.context.scene, bpy.data.objects["Bear Fur"]


def engines_on_the_demo(path, size):
    scene, fur = open_demo(path)
    e, _ = render(scene, size, 16, EEVEE)
    c, _ = render(scene, size, 64, "CYCLES")
    fur.hide_render = True
    body = render(scene, size, 1, "CYCLES")[0][..., 3] > 0.5
    fur_px = (e[..., 3] > 0.5) & (c[..., 3] > 0.5)
    ring = ~body & (e[..., 3] > 0.2) & (c[..., 3] > 0.2)
    colour = metrics.masked_mean(e, fur_px) / metrics.masked_mean(c, fur_px)
    bright = metrics.luminance(e)[ring].mean() / metrics.luminance(c)[ring].mean()
    cover = e[..., 3][~body].sum() / c[..., 3][~body].sum()
    REPORT.line(f"1. demo at {size} px, EEVEE / Cycles: fur colour R {colour[0]:.3f} G {colour[1]:.3f} B {colour[2]:.3f}; "
          f"fringe brightness {bright:.3f}, fringe coverage {cover:.3f}")


def coverage_at_lod(path, pelt, size):
    """White fur, black skin and no lamps under a white sky: the image is the coverage."""
    results = {}
    for engine, samples in ((EEVEE, 16), ("CYCLES", 48)):
        values = {}
        for shells in (32, 8, 4):
            scene, fur = open_demo(path)
            for light in [o for o in bpy.data.objects if o.type == "LIGHT"]:
                bpy.data.objects.remove(light)
            fur.pelt.root_color = fur.pelt.tip_color = (1, 1, 1)
            fur.pelt.sheen_strength, fur.pelt.self_shadow = 0.0, 1.0
            fur.pelt.auto_shells = False
            fur.pelt.render_shells = fur.pelt.viewport_shells = shells
            skin = bpy.data.materials["Bear Skin"].node_tree.nodes["Principled BSDF"]
            skin.inputs["Base Color"].default_value = (0, 0, 0, 1)
            scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
            img, _ = render(scene, size, samples, engine)
            values[shells] = img
        mask = metrics.luminance(values[32]) > 0.02
        full = metrics.luminance(values[32])[mask].mean()
        results[engine] = {n: metrics.luminance(values[n])[mask].mean() / full for n in (8, 4)}
    e, c = results[EEVEE], results["CYCLES"]
    REPORT.line(f"2. coverage against all 32 slices: EEVEE 8 shells {e[8]:.3f}, 4 shells {e[4]:.3f}; "
          f"Cycles 8 shells {c[8]:.3f}, 4 shells {c[4]:.3f}")


def furry_sphere(pelt, shells=16, fins=False, angle=-30.0):
    from devtools.scenes import bare_stage, skin_sphere
    bpy.ops.wm.read_factory_settings(use_empty=False)
    import addon_utils
    addon_utils.enable("bl_ext.user_default.pelt", default_set=True)
    scene, sun = bare_stage(energy=4.0, sun_rotation=(70.0, 0.0, angle), camera=((0, -4.0, 0), (90.0, 0, 0)))
    s = skin_sphere()
    bpy.ops.pelt.add_fur(preset="bear", resolution=64, shells=shells, auto_shells=False, fins=fins)
    fur = pelt.addon.coat.owners.coat_of(s)
    fur.visible_shadow = False
    return scene, s, fur, sun


def pixel_pattern(pelt, size, samples):
    """The demo's bear in EEVEE with Pelt's hand-filtered taps, and with the one filtered image node
    they replaced (patched in before the coat is made)."""
    from devtools.scenes import demo_bear
    materials = pelt.shaders.materials
    taps = materials._lut_bilinear

    def filtered(t, lut_image, u, v):
        uv = t.node("ShaderNodeCombineXYZ")
        t.link(t.math("MULTIPLY_ADD", u, 0.5, 0.5), uv.inputs["X"])
        t.link(t.math("MULTIPLY_ADD", v, 0.5, 0.5), uv.inputs["Y"])
        tex = t.node("ShaderNodeTexImage", image=lut_image, interpolation="Linear", extension="EXTEND")
        t.link(uv.outputs[0], tex.inputs["Vector"])
        return tex.outputs["Color"]

    ratios = {}
    for name, lookup in (("taps", taps), ("filtered", filtered)):
        materials._lut_bilinear = lookup
        try:
            scene, *_ = demo_bear(pelt, "--resolution", str(size), "--samples", str(samples))
        finally:
            materials._lut_bilinear = taps
        bpy.data.objects["Bear Fur"].visible_shadow = False
        img, _ = render(scene, size, samples, EEVEE)
        mask = np.zeros((size, size), bool)
        mask[size * 35 // 100:size * 65 // 100, size * 35 // 100:size * 65 // 100] = True   # the body
        _, _, (periods, r) = metrics.stripe_spectrum(img[::-1], mask)
        grid = (np.abs(periods - 2.0) < 0.15) | (np.abs(periods - 4.0) < 0.25)
        ratios[name] = r[grid].max()
    REPORT.line(f"3. pixel pattern on the demo, strongest 2/4-px peak over median (EEVEE, {size} px, {samples} samples): "
          f"taps {ratios['taps']:.2f}, filtered image node {ratios['filtered']:.2f}")


def sheen_in_shadow(pelt):
    for engine, samples in ((EEVEE, 8), ("CYCLES", 32)):
        scene, s, fur, sun = furry_sphere(pelt, shells=12, angle=-20.0)
        skin = bpy.data.materials.new("Skin")
        skin.use_nodes = True
        skin.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.035, 0.022, 0.014, 1)
        s.data.materials.append(skin)
        fur.pelt.shininess = 6.0
        sun.data.angle = math.radians(1.0)
        scene.cycles.diffuse_bounces = scene.cycles.transmission_bounces = 0
        scene.render.film_transparent = True
        bpy.ops.mesh.primitive_plane_add(size=4, location=(-2.05, -1.4, 1.0))
        occluder = bpy.context.active_object
        occluder.rotation_euler = (math.radians(70), 0, math.radians(-20))
        occluder.visible_camera = False

        def sheen(shadowing, occluded):
            occluder.hide_render = not occluded
            fur.pelt.sheen_shadowing = shadowing
            fur.pelt.sheen_strength = 0.6
            on, _ = render(scene, 64, samples, engine)
            fur.pelt.sheen_strength = 0.0
            off, _ = render(scene, 64, samples, engine)
            return metrics.luminance(on[..., :3] - off[..., :3]), on

        free, lit_free = sheen(1.0, False)
        shaded, lit_occ = sheen(1.0, True)
        old, _ = sheen(0.0, True)
        ratio = metrics.luminance(lit_occ[..., :3]) / np.maximum(metrics.luminance(lit_free[..., :3]), 1e-6)
        fur_px = lit_free[..., 3] > 0.5
        shadow = fur_px & (ratio < 0.3) & (free > 0.02)
        lit = fur_px & (ratio > 0.95) & (free > 0.02)
        REPORT.line(f"4. {'EEVEE' if engine == EEVEE else 'Cycles'}: sheen in the cast shadow {shaded[shadow].mean() / free[shadow].mean():.0%} "
              f"of the unoccluded sheen (unshadowed build {old[shadow].mean() / free[shadow].mean():.0%}); "
              f"lit part {shaded[lit].mean() / old[lit].mean():.3f}x the unshadowed build")


REPORT = None   # this run's report (main makes it)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the demo at 160 px")
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    global REPORT
    REPORT = Report("engines", command_line("benchmarks.engines", argv if argv is not None else sys.argv[1:]), args.out)
    pelt = install()
    size = 160 if args.quick else 480
    path = demo_file(size)
    engines_on_the_demo(path, size)
    coverage_at_lod(demo_file(160), pelt, 160)
    pixel_pattern(pelt, size, 16)
    sheen_in_shadow(pelt)
    REPORT.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
