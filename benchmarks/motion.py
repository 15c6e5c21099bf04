"""What fur that moves costs, and how it moves.

    .venv/bin/python -m benchmarks.motion [--quick] [--lag-only | --cost-only] [--out DIR]

1. Cost, at 100k skin vertices and 32 shells (fins on every edge, textures at 64 texels: the
   geometry is what is measured): the coat's evaluation time with each motion part against the still
   coat in the same run, forced (every part re-evaluated), and on playback (a frame change: the still
   coat and droop alone do not re-evaluate at all; wind and inertia do, every frame).
2. Lag and settle, on the demo's head turn (48 frames, the turn in the first half, then still) with
   the demo's inertia (1.5 Hz, damping 0.25): per frame, the mean offset of the coat's tips (the top
   shell's vertices and the fins' tops: every vertex at height 1) from the still coat's (a copy of the
   bear without motion), as a fraction of the fur height: the peak, where it peaks, the largest after
   the turn stops, and the frame from which it stays below a tenth of the peak. Writes DIR/motion.md.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from devtools.results import Report, command_line  # noqa: E402
from devtools.blender import install  # noqa: E402  (sets the user folder before bpy)

import bpy  # noqa: E402
import numpy as np  # noqa: E402

PARTS = {"still": {}, "droop": {"droop": 0.5}, "wind": {"wind": 0.5}, "inertia": {"inertia": 1.0},
         "all three": {"droop": 0.5, "wind": 0.5, "inertia": 1.0}}


def coat_positions(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    me = obj.evaluated_get(dg).data
    a = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", a)
    return a.reshape(-1, 3), me


def cost(pelt, segments, rings, repeat):
    O = pelt.addon.coat.owners
    bpy.ops.wm.read_factory_settings(use_empty=True)
    import addon_utils
    addon_utils.enable("bl_ext.user_default.pelt", default_set=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings)
    s = bpy.context.active_object
    assert bpy.ops.pelt.add_fur(preset="bear", resolution=64, shells=32, auto_shells=False) == {"FINISHED"}
    fur = O.coat_of(s)
    scene = bpy.context.scene
    dg = bpy.context.evaluated_depsgraph_get()
    rows = []
    for name, settings in PARTS.items():
        for key in ("droop", "wind", "inertia"):
            setattr(fur.pelt, f"motion_{key}", settings.get(key, 0.0))
        scene.frame_set(1)
        dg.update()
        forced, playback = [], []
        for i in range(repeat):
            fur.update_tag()
            t = time.perf_counter()
            dg.update()
            forced.append(time.perf_counter() - t)
            t = time.perf_counter()
            scene.frame_set(2 + i)           # the next frame, as playback does
            dg.update()
            fur.evaluated_get(dg)
            playback.append(time.perf_counter() - t)
        verts = len(fur.evaluated_get(dg).data.vertices)
        rows.append((name, statistics.median(forced), statistics.median(playback), verts))
    base = rows[0][1]
    REPORT.line(f"**Cost**: a UV sphere of {len(s.data.vertices):,} skin vertices, 32 shells and fins on every edge; the "
                f"coat's evaluation forced, as a ratio to the still coat's, and a frame of playback (median of {repeat}).")
    REPORT.line()
    REPORT.table(["motion", "evaluation / still coat", "a frame of playback (s)", "vertices"],
                 [(name, f"{forced / base:.2f}×", f"{playback:.3f}", f"{verts:,}") for name, forced, playback, verts in rows])


def lag(pelt, frames):
    from devtools.scenes import activate, demo_bear
    scene, bear, fur, demo = demo_bear(pelt, "--frames", str(frames), "--motion")
    O = pelt.addon.coat.owners
    demo.animate_head(bpy.data.objects["BearRig"], frames, stop_half_way=True)
    fur.pelt.auto_shells = False                   # one topology for both coats
    twin = bear.copy()                             # the same mesh and armature: the still reference
    scene.collection.objects.link(twin)
    activate(twin)
    assert bpy.ops.pelt.add_fur(preset="bear", shells=fur.pelt.render_shells, auto_shells=False) == {"FINISHED"}
    still = O.coat_of(twin)
    still.pelt.height = fur.pelt.height
    fur.pelt.motion_inertia, fur.pelt.motion_spring, fur.pelt.motion_damping = 1.0, 1.5, 0.25
    height = fur.pelt.height
    series = []
    for frame in range(1, frames + 1):
        scene.frame_set(frame)
        p, me = coat_positions(fur)
        q, _ = coat_positions(still)
        h = np.empty(len(me.vertices), np.float32)
        me.attributes["pelt_height"].data.foreach_get("value", h)
        tips = h > 0.999
        series.append(float(np.linalg.norm(p[tips] - q[tips], axis=1).mean() / height))
    series = np.array(series)
    peak = int(series.argmax())
    above = np.flatnonzero(series >= 0.1 * series[peak])
    settled = int(above[-1]) + 1 if above[-1] + 1 < frames else None   # from here on, below a tenth for good
    REPORT.line(f"**Lag**: the demo's head turn, {frames} frames (the turn in frames 1–{frames // 2}, then still), inertia 1 at "
                f"1.5 Hz, damping 0.25: the mean offset of the coat's tips (every vertex at height 1: the top shell and the "
                f"fins' tops) from the still coat's, as a fraction of the fur height. Peak {series[peak]:.3f} at frame "
                f"{peak + 1}; after the turn stops the largest is {series[frames // 2:].max():.3f}; below a tenth of the peak "
                f"for good from frame {'never' if settled is None else settled + 1}.")
    REPORT.line()
    REPORT.line("Frame by frame: " + ", ".join(f"{f + 1}: {v:.3f}" for f, v in enumerate(series)) + ".")


REPORT = None   # this run's report (main makes it)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a 10k-vertex sphere and a 16-frame turn")
    ap.add_argument("--lag-only", action="store_true")
    ap.add_argument("--cost-only", action="store_true")
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    global REPORT
    REPORT = Report("motion", command_line("benchmarks.motion", argv if argv is not None else sys.argv[1:]), args.out)
    pelt = install()
    if not args.lag_only:
        cost(pelt, *((140, 70) if args.quick else (448, 224)), repeat=3 if args.quick else 5)
    if not args.cost_only:
        lag(pelt, 16 if args.quick else 48)
    REPORT.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
