"""The coat's evaluation against Blender's Array modifier at the same shell count, and where its time goes.

    .venv/bin/python -m benchmarks.eval_speed [--rounds N] [--segments S] [--out DIR]

A smooth UV sphere of about 100 000 vertices (400 x 250) with the bear preset baked at 64 slices, drawn at a fixed shell count
(16 and 64), fins on every edge and fins off (no camera: nothing is culled). Blender's Array modifier
on a copy of the sphere makes the same number of copies. Each evaluation follows a height change, as
a drag or an animated height does; the coat and the Array modifier alternate, and the figure is the
median of the paired ratios over the rounds. Goal (issue 28): the coat at most 1.3x the Array
modifier's time, fins on every edge, at 16 and 64 shells.

Where the time goes: the coat's evaluation (as above; the modifier's own ``execution_time`` reads 0
without an editor showing timings) with its group output cut at one stage at a time (a copy of the coat's group with the output relinked): the prepared skin alone, the
fins alone, the shells and fins as instances (before they are realised), and the whole coat.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from devtools.results import Report, command_line  # noqa: E402
from devtools.blender import install  # noqa: E402  (sets the user folder before bpy)

import bpy  # noqa: E402
import numpy as np  # noqa: E402

GOAL = 1.3   # the coat's time over the Array modifier's at the same shell count (issue 28)


def timed_update(obj, change):
    """Seconds to re-evaluate ``obj`` after ``change()``, and its evaluated vertex count."""
    dg = bpy.context.evaluated_depsgraph_get()
    change()
    obj.update_tag()
    t = time.perf_counter()
    dg.update()
    n = len(obj.evaluated_get(dg).data.vertices)
    return time.perf_counter() - t, n


def cut_at(wrapper, stage):
    """A copy of the coat's group whose output is one stage of it."""
    tree = wrapper.copy()
    out = next(n for n in tree.nodes if n.bl_idname == "NodeGroupOutput")
    core = next(n for n in tree.nodes if n.bl_idname == "GeometryNodeGroup")
    if stage in ("Skin", "Fins"):
        source = core.outputs[stage]
    else:   # the joined instances, before Realize Instances
        source = next(n for n in tree.nodes if n.bl_idname == "GeometryNodeRealizeInstances").inputs[0].links[0].from_socket
    tree.links.new(source, out.inputs["Geometry"])
    return tree


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=21, help="alternating rounds per case (single evaluations vary by tens of percent here)")
    ap.add_argument("--segments", type=int, default=400, help="sphere segments (rings: 5/8 of them)")
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    report = Report("eval_speed", command_line("benchmarks.eval_speed", argv if argv is not None else sys.argv[1:]), args.out)
    pelt = install()
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=args.segments, ring_count=args.segments * 5 // 8)
    sphere = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    assert bpy.ops.pelt.add_fur(preset="bear", resolution=64, shells=64, auto_shells=False,
                                skin_simplify=0) == {"FINISHED"}   # 64 slices: both counts drawable; the whole skin
    fur = bpy.data.objects[f"{sphere.name} Fur"]
    arr = bpy.data.objects.new("Arrayed", sphere.data.copy())
    bpy.context.collection.objects.link(arr)
    array = arr.modifiers.new("Array", "ARRAY")
    array.use_relative_offset, array.use_constant_offset = False, True
    skin = len(sphere.data.vertices)
    mod = fur.modifiers["Pelt"]
    wrapper = mod.node_group
    rows, stages, verdicts = [], [], []
    heights = (0.08, 0.1)
    for shells in (16, 64):
        for fins in (True, False):
            fur.pelt.fins = fins
            fur.pelt.viewport_shells = fur.pelt.render_shells = shells
            array.count = shells
            ratios, coat_t, arr_t = [], [], []
            for r in range(args.rounds + 1):
                h = heights[r % 2]
                tc, n_coat = timed_update(fur, lambda: setattr(fur.pelt, "height", h))
                ta, n_arr = timed_update(arr, lambda: setattr(array, "constant_offset_displace", (0.0, 0.0, h)))
                if r:   # the first round warms caches
                    ratios.append(tc / ta)
                    coat_t.append(tc)
                    arr_t.append(ta)
            ratio = float(np.median(ratios))
            low, high = np.percentile(ratios, [25, 75])
            tc, ta = float(np.median(coat_t)), float(np.median(arr_t))
            if fins:
                verdicts.append(ratio <= GOAL)
            rows.append((shells, "every edge" if fins else "off", f"{n_coat:,}", f"{n_arr:,}", f"{tc:.3f}", f"{ta:.3f}",
                         f"{tc / n_coat * 1e9:.0f}", f"{ta / n_arr * 1e9:.0f}", f"{ratio:.2f}×", f"{low:.2f}–{high:.2f}"))
            if fins:
                parts = {}
                for stage in ("Skin", "Fins", "Instances", "whole"):
                    mod.node_group = wrapper if stage == "whole" else cut_at(wrapper, stage)
                    times = []
                    for r in range(args.rounds + 1):
                        t, _n = timed_update(fur, lambda: setattr(fur.pelt, "height", heights[r % 2]))
                        if r:
                            times.append(t)
                    if mod.node_group != wrapper:
                        cut = mod.node_group
                        mod.node_group = wrapper
                        bpy.data.node_groups.remove(cut)
                    parts[stage] = float(np.median(times))
                stages.append((shells, *(f"{parts[k]:.3f}" for k in ("Skin", "Fins", "Instances", "whole")),
                               f"{(parts['whole'] - parts['Instances']) / parts['whole']:.0%}"))
    met = "met" if all(verdicts) else "missed"
    report.line(f"A UV sphere of {skin:,} vertices, the bear preset at a fixed shell count, no camera (nothing culled); each "
                f"evaluation follows a height change, the coat and the Array modifier (the same sphere, as many copies as "
                f"shells) alternating, medians over {args.rounds} rounds (coat / Array: the median of the paired ratios, with their quartiles). Goal: the coat at most {GOAL}× the Array "
                f"modifier's time with fins on every edge, at 16 and 64 shells: **{met}**.")
    report.line()
    report.table(["shells", "fins", "coat vertices", "Array vertices", "coat (s)", "Array (s)", "coat ns a vertex",
                  "Array ns a vertex", "coat / Array", "its quartiles"], rows)
    report.line()
    report.line("Where the coat's time goes (fins on every edge): its evaluation with the group's "
                "output cut at one stage (medians, seconds), and the share of the whole that realising the instances "
                "and lifting the shells takes:")
    report.line()
    report.table(["shells", "prepared skin", "fins", "shells and fins as instances", "whole coat", "realise and lift"], stages)
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
