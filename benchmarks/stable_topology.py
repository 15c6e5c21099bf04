"""What stable topology costs on the demo's head turn, against the coat that adapts every frame.

    .venv/bin/python -m benchmarks.stable_topology [--frames N] [--rounds R] [--out DIR]

The demo's bear (Auto shells) turns its head over N frames (default 48). Each frame is evaluated with
Stable Topology Off (the count follows the camera every frame, as the viewport does by default) and
Always (the shot's largest count and fins on every edge, as renders do by default); then again with
the camera flying in from three times its distance. Reported: the vertex counts, and the evaluation
time of all frames as a median ratio of R interleaved passes. Writes DIR/stable_topology.md.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

from devtools.results import Report, command_line  # noqa: E402
from devtools.blender import ROOT, demo_file, install  # noqa: E402  (sets the user folder before bpy)

import bpy  # noqa: E402
import numpy as np  # noqa: E402


def demo_module():
    spec = importlib.util.spec_from_file_location("pelt_demo", ROOT / "scripts" / "demo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def one_pass(scene, fur, frames):
    """Seconds to evaluate every frame of the turn, and the coat's vertex count on each."""
    counts, total = [], 0.0
    for frame in range(1, frames + 1):
        t = time.perf_counter()
        scene.frame_set(frame)
        dg = bpy.context.evaluated_depsgraph_get()
        counts.append(len(fur.evaluated_get(dg).data.vertices))
        total += time.perf_counter() - t
    return total, counts


def report(pelt, scene, fur, args, label):
    times = {"OFF": [], "ALWAYS": []}
    counts = {}
    for _ in range(args.rounds):
        for mode in times:   # interleaved: this machine's speed drifts within a minute
            fur.pelt.stable_mode = mode
            if mode == "ALWAYS":
                pelt.addon.coat.shot.scan_shot(scene)
            seconds, counts[mode] = one_pass(scene, fur, args.frames)
            times[mode].append(seconds)
    ratio = float(np.median(np.array(times["ALWAYS"]) / np.array(times["OFF"])))
    adaptive, stable = np.array(counts["OFF"]), np.array(counts["ALWAYS"])
    ROWS.append((label, fur.pelt.stable_shells, f"{adaptive.min():,}–{adaptive.max():,} (mean {adaptive.mean():,.0f})",
                 f"{int((np.diff(adaptive) != 0).sum())} of {args.frames - 1}", f"{stable.min():,}",
                 f"{stable.mean() / adaptive.mean():.2f}×", f"{ratio:.2f}×"))


ROWS = []


REPORT = None   # this run's report (main makes it)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--resolution", type=int, default=480, help="the render size Auto shells count for (the demo's)")
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    global REPORT
    REPORT = Report("stable_topology", command_line("benchmarks.stable_topology", argv if argv is not None else sys.argv[1:]), args.out)
    pelt = install()
    bpy.ops.wm.open_mainfile(filepath=demo_file("--resolution", str(args.resolution), "--samples", "1"), load_ui=False)
    scene, fur = bpy.context.scene, bpy.data.objects["Bear Fur"]
    demo_module().animate_head(bpy.data.objects["BearRig"], args.frames)
    report(pelt, scene, fur, args, f"head turn of {args.frames} frames at {args.resolution} px")
    # the same turn while the camera flies in from three times its distance: the Auto count now changes
    cam = scene.camera
    target = cam.location.copy()
    for frame, scale in ((1, 3.0), (args.frames, 1.0)):
        cam.location = target * scale
        cam.keyframe_insert("location", frame=frame)
    report(pelt, scene, fur, args, "with the camera flying in from 3x its distance")
    REPORT.line(f"The demo's bear, {len(bpy.data.objects['Bear'].data.vertices):,} skin vertices, Auto shells counted for "
                f"{args.resolution} px; Off adapts every frame, Always keeps the shot's largest count and fins on every edge "
                f"(as renders do by default). Evaluation: every frame of the shot, median of {args.rounds} interleaved passes.")
    REPORT.line()
    REPORT.table(["shot", "stable shells", "adaptive vertices", "adaptive count changes", "stable vertices",
                  "stable / adaptive mean", "evaluation, stable / adaptive"], ROWS)
    REPORT.write()
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.exit(code)
