"""What Surface Map variants cost: texture memory, bake time and render time of a coat whose thickness
is read from a vertex group with 1, 2 and 4 values (so 1, 2 and 4 strand sets), as ratios to the coat
with no map, in one run.

    .venv/bin/python -m benchmarks.variants [--size PX] [--samples N] [--rounds N] [--out DIR]

Three smooth UV spheres (48 x 24), each with the bear preset at its own resolution and slices and a
vertex group "Thickness" painted in bands across x (one value, two, four). Each is baked by Bake
Textures and rendered in EEVEE alone (the others hidden), the configurations alternating round by
round; the render time is a second render's (the first compiles the shaders). Medians of the rounds,
and of the paired ratios to the one-variant coat.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from devtools.results import Report, command_line  # noqa: E402
from devtools.blender import install  # noqa: E402  (sets the user folder before bpy)

import numpy as np  # noqa: E402
import bpy  # noqa: E402

BANDS = (1, 2, 4)   # distinct values of the map: the variants baked


def coat_with_bands(pelt, bands, x_offset):
    """A sphere at ``x_offset`` with the bear coat and, for more than one band, both thicknesses read from
    a vertex group of ``bands`` values across x (Low half, High twice the coat's own)."""
    from devtools.scenes import activate, positions
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, location=(x_offset, 0.0, 0.0))
    skin = bpy.context.active_object
    skin.name = f"Sphere {bands}"
    bpy.ops.object.shade_smooth()
    x = positions(skin.data)[:, 0]
    group = skin.vertex_groups.new(name="Thickness")
    band = np.minimum(((x + 1.0) / 2.0 * bands).astype(int), bands - 1)
    for b in range(bands):
        weight = b / (bands - 1) if bands > 1 else 0.5
        if weight > 0:
            group.add([int(i) for i in np.flatnonzero(band == b)], weight, "REPLACE")
    activate(skin)
    assert bpy.ops.pelt.add_fur(preset="bear") == {"FINISHED"}
    fur = pelt.addon.coat.owners.coat_of(skin)
    if bands > 1:
        for name in ("thickness_base", "thickness_tip"):
            p = getattr(fur.pelt, name)
            p.map_low, p.map_high, p.vertex_group = 0.5 * p.value, 2.0 * p.value, "Thickness"
            p.mode = "SURFACE"
        pelt.addon.live.flush()
    count = len(fur.pelt.variant_images) // (len(fur.pelt.shell_images) + 2) + 1
    assert fur.pelt.bake_error == "" and count == bands, (fur.pelt.bake_error, count)
    return skin, fur


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    report = Report("variants", command_line("benchmarks.variants", argv if argv is not None else sys.argv[1:]), args.out)
    pelt = install()
    from devtools.scenes import activate, eevee, render
    from mathutils import Vector
    bpy.ops.wm.read_factory_settings(use_empty=True)
    import addon_utils
    addon_utils.enable("bl_ext.user_default.pelt", default_set=True)
    scene = bpy.context.scene
    coats = {bands: coat_with_bands(pelt, bands, 3.0 * n) for n, bands in enumerate(BANDS)}
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.rotation_euler = (0.6, 0.0, 0.5)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    bake, draw = {b: [] for b in BANDS}, {b: [] for b in BANDS}
    for round_ in range(args.rounds):
        for bands in (BANDS if round_ % 2 == 0 else BANDS[::-1]):
            skin, fur = coats[bands]
            for other, (s2, f2) in coats.items():
                s2.hide_render = f2.hide_render = other != bands
            activate(fur)
            t = time.perf_counter()
            assert bpy.ops.pelt.bake_textures() == {"FINISHED"}
            bake[bands].append(time.perf_counter() - t)
            camera.location = skin.location + Vector((0.0, -4.0, 1.0))
            camera.rotation_euler = (skin.location - camera.location).to_track_quat("-Z", "Y").to_euler()
            render(scene, args.size, args.samples, eevee())   # the first compiles the shaders
            draw[bands].append(render(scene, args.size, args.samples, eevee())[1])
            print(f"round {round_}: {bands} variants, bake {bake[bands][-1]:.2f} s, render {draw[bands][-1]:.2f} s", flush=True)
    one = BANDS[0]
    rows = []
    for bands in BANDS:
        fur = coats[bands][1]
        mib = fur.pelt.texture_bytes / 2**20
        base_mib = coats[one][1].pelt.texture_bytes / 2**20
        bake_ratio = statistics.median(b / a for a, b in zip(bake[one], bake[bands]))
        draw_ratio = statistics.median(b / a for a, b in zip(draw[one], draw[bands]))
        rows.append((bands, f"{mib:.1f}", f"{mib / base_mib:.2f}×", f"{statistics.median(bake[bands]):.2f}", f"{bake_ratio:.2f}×",
                     f"{statistics.median(draw[bands]):.2f}", f"{draw_ratio:.2f}×"))
    report.line(f"Three UV spheres (48 × 24) with the bear preset (its own resolution and slices), both thicknesses read "
                f"from a vertex group of 1, 2 or 4 values (Low half, High twice the coat's own); Bake Textures and a second "
                f"EEVEE render at {args.size} px and {args.samples} samples with only that coat shown, alternating, "
                f"{args.rounds} rounds; medians, ratios to the coat with one strand set paired within a round.")
    report.line()
    report.table(("variants", "textures (MiB)", "memory ratio", "bake (s)", "bake ratio", "render (s)", "render ratio"), rows)
    print(report.write())


if __name__ == "__main__":
    main()
