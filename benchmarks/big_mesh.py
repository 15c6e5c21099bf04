"""Add Fur on a production-size mesh: its time, the coat's size and the process's peak memory.

    .venv/bin/python -m benchmarks.big_mesh [--level L] [--runs R] [--out DIR]

Suzanne subdivided (level 5: 504,482 vertices, applied), smooth, with a camera 4 units in front of it;
Add Fur at its defaults, as a script calls it (the whole bake at once), in a fresh process (the median
of R). At its defaults Add Fur simplifies a new coat's skin until the coat fits the Vertex Budget
preference (a coat that models only what a camera this far needs: the skin's edges are far smaller on
screen than the fur). Then the same Add Fur on the whole skin (``skin_simplify=0``), in processes of
their own. Memory is the process's peak resident size, less what it held before Add Fur, per vertex
of the evaluated coat; Blender's Array modifier making as many vertices as the whole skin's coat from
the same mesh is measured the same way in a process of its own. One level less than the budget's is
measured too, to show where the budget sits. Goals (issue 28): at most 8 s and a peak of at most
2.5 GB.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

GOAL_SECONDS, GOAL_PEAK_GB = 8.0, 2.5
DEFAULTS = -1   # the child's --simplify for Add Fur without a Simplify Skin level (the budget picks it)


def peak_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024   # Linux reports KiB


def stage(level):
    import bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_monkey_add()
    head = bpy.context.active_object
    sub = head.modifiers.new("Subdivision", "SUBSURF")
    sub.levels = level
    bpy.ops.object.modifier_apply(modifier=sub.name)
    bpy.ops.object.shade_smooth()
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location, cam.rotation_euler = (0.0, -4.0, 0.0), (math.pi / 2, 0.0, 0.0)
    return head


def child(mode, level, count, simplify=DEFAULTS):
    """One measurement in this process: JSON on stdout."""
    budget = None
    if mode == "coat":
        from devtools.blender import install
        install()
    import bpy
    head = stage(level)
    dg = bpy.context.evaluated_depsgraph_get()
    before = peak_bytes()
    t = time.perf_counter()
    if mode == "coat":
        assert bpy.ops.pelt.add_fur(**({} if simplify == DEFAULTS else {"skin_simplify": simplify})) == {"FINISHED"}
        obj = bpy.data.objects[f"{head.name} Fur"]
        simplify = obj.pelt.skin_simplify
        from devtools.scenes import preferences
        budget = preferences().vertex_budget
    else:
        obj = head
        array = head.modifiers.new("Array", "ARRAY")
        array.count = count
    dg.update()
    me = obj.evaluated_get(dg).data
    vertices = len(me.vertices)
    seconds = time.perf_counter() - t
    print(json.dumps({"seconds": seconds, "vertices": vertices, "skin": len(head.data.vertices),
                      "peak": peak_bytes(), "before": before, "mesh_bytes": mesh_bytes(me), "simplify": simplify, "budget": budget}))


ITEM_BYTES = {"FLOAT": 4, "INT": 4, "BOOLEAN": 1, "INT8": 1, "FLOAT2": 8, "INT32_2D": 8, "INT16_2D": 4, "INT8_2D": 2,
              "FLOAT_VECTOR": 12, "FLOAT_COLOR": 16, "BYTE_COLOR": 4, "QUATERNION": 16, "FLOAT4X4": 64}


def mesh_bytes(me) -> int:
    """The bytes a mesh's attributes hold (every layer, selections included) and its face offsets."""
    size = {"POINT": len(me.vertices), "EDGE": len(me.edges), "FACE": len(me.polygons), "CORNER": len(me.loops)}
    return sum(size[a.domain] * ITEM_BYTES[a.data_type] for a in me.attributes) + 4 * (len(me.polygons) + 1)


def run(mode, level, count=0, simplify=DEFAULTS):
    out = subprocess.run([sys.executable, "-m", "benchmarks.big_mesh", "--child", mode, "--level", str(level),
                          "--count", str(count), "--simplify", str(simplify)], check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def spread(result) -> str:
    return ", ".join(f"{s:.1f}" for s in result["runs"]) + " s"


def median_run(runs, *args, **kw):
    """The run of median time among ``runs`` fresh processes (this shared machine's times spread by a
    third from one process to the next)."""
    results = sorted((run(*args, **kw) for _ in range(runs)), key=lambda r: r["seconds"])
    return dict(results[len(results) // 2], runs=[r["seconds"] for r in results])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--level", type=int, default=5, help="Suzanne's subdivision level (5: 504,482 vertices)")
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    ap.add_argument("--child", choices=("coat", "array"), help=argparse.SUPPRESS)
    ap.add_argument("--count", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--runs", type=int, default=3, help="fresh processes per coat; the median one is reported")
    ap.add_argument("--simplify", type=int, default=DEFAULTS, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(args.child, args.level, args.count, args.simplify)
        return 0
    from devtools.results import Report, command_line
    import bpy  # noqa: F401  (the report names the Blender line its children measure with)
    report = Report("big_mesh", command_line("benchmarks.big_mesh", argv if argv is not None else sys.argv[1:]), args.out)
    coat = median_run(args.runs, "coat", args.level)
    less = median_run(args.runs, "coat", args.level, simplify=coat["simplify"] - 1) if coat["simplify"] > 1 else None
    whole = median_run(args.runs, "coat", args.level, simplify=0)
    copies = max(1, round(whole["vertices"] / whole["skin"]))
    array = run("array", args.level, copies)

    def met(r):
        return "met" if r["seconds"] <= GOAL_SECONDS and r["peak"] <= GOAL_PEAK_GB * 1e9 else "missed"

    def per_vertex(r):
        return (r["peak"] - r["before"]) / max(r["vertices"], 1)

    report.line(f"Suzanne subdivided to {coat['skin']:,} vertices, a camera 4 units in front of it; Add Fur at its defaults "
                f"in a fresh process (the median of {args.runs}: {spread(coat)}), which the Vertex Budget "
                f"({coat['budget']:,} vertices) gives Simplify Skin {coat['simplify']}: **{coat['seconds']:.1f} s**, "
                f"{coat['vertices']:,} coat vertices, the process's peak resident memory **{coat['peak'] / 1e9:.2f} GB** "
                f"({per_vertex(coat):.0f} B a coat vertex). Goals: at most {GOAL_SECONDS:g} s and {GOAL_PEAK_GB:g} GB: "
                f"**{met(coat)}**. The look Simplify Skin costs: `python -m benchmarks.tradeoff --skin`.")
    if less is not None:
        report.line()
        report.line(f"One level less, Simplify Skin {less['simplify']} ({spread(less)}): **{less['seconds']:.1f} s**, "
                    f"{less['vertices']:,} coat vertices, peak **{less['peak'] / 1e9:.2f} GB** ({per_vertex(less):.0f} B a "
                    f"coat vertex). Goals: **{met(less)}**.")
    report.line()
    report.line(f"The same on the whole skin (`add_fur(skin_simplify=0)`; {spread(whole)}): **{whole['seconds']:.1f} s**, "
                f"{whole['vertices']:,} coat vertices, peak **{whole['peak'] / 1e9:.2f} GB** "
                f"({(whole['peak'] - whole['before']) / 1e9:.2f} GB more than before Add Fur: {per_vertex(whole):.0f} B a coat "
                f"vertex, of which the evaluated coat's attributes hold {whole['mesh_bytes'] / whole['vertices']:.0f} B). "
                f"Blender's Array modifier making {array['vertices']:,} vertices ({copies} copies) from the same mesh: "
                f"{array['seconds']:.1f} s, {per_vertex(array):.0f} B a vertex "
                f"({array['mesh_bytes'] / array['vertices']:.0f} B in its attributes). Goals: **{met(whole)}**.")
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
