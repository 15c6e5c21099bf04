"""How long the UI waits: the longest single call made on Blender's UI thread while a coat is tweaked.

    .venv/bin/python -m benchmarks.live_rebake [--preset NAME] [--repeat N] [--out DIR]

On the demo's bear with its preset (or ``--preset``): each kind of call the UI makes is timed on its
own, as Blender would make it (the live timer's steps are driven directly, as timers do not fire in
background mode): a property update through RNA (a strand setting, the seed, a colour, a shell count,
the Preset), every step of the live rebake that follows, and the operators (Add Fur, Bake Textures,
Apply Preset), both as a script calls them (execute: the bake at once) and as a click does (invoke:
the settings at once, the bake in timer steps). The goal (issue 28) is at most 0.25 s a call at the
bear preset, for everything a user's clicks and drags wait for.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from devtools.results import Report, command_line  # noqa: E402
from devtools.blender import install  # noqa: E402  (sets the user folder before bpy)

import bpy  # noqa: E402


def timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def drain(live):
    """Every live step's duration until the rebake is done."""
    steps = []
    while live.busy():
        steps.append(timed(lambda: live.step(now=float("inf"))))
    return steps


REPORT = None   # this run's report (main makes it)
GOAL = 0.25     # seconds: the longest a click or a drag may wait (issue 28)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="bear")
    ap.add_argument("--repeat", type=int, default=3, help="measure each call this many times (the longest counts)")
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    global REPORT
    REPORT = Report("live_rebake", command_line("benchmarks.live_rebake", argv if argv is not None else sys.argv[1:]), args.out)
    pelt = install()
    from devtools.scenes import activate, demo_bear
    scene, bear, fur, _ = demo_bear(pelt)
    O, LIFE, live = pelt.addon.coat.owners, pelt.addon.coat.life, pelt.addon.live
    if args.preset != "bear":
        activate(fur)
        bpy.ops.pelt.preset_apply(name=args.preset)
        live.flush()
    rows = []   # (what, longest call s, calls)

    def record(what, times):
        rows.append((what, max(times), len(times)))

    activate(fur)
    for what, change in (
        ("seed (strands)", lambda i: setattr(fur.pelt, "seed", i + 1)),
        ("tilt spread (strands)", lambda i: setattr(fur.pelt.tilt, "deviation", 0.1 + 0.02 * i)),
        ("density (texture)", lambda i: setattr(fur.pelt, "density", 90000.0 - 1000 * i)),
        ("preset menu", lambda i: setattr(fur.pelt, "preset", ("velvet", "bear")[i % 2])),
    ):
        updates, steps = [], []
        for i in range(args.repeat):
            updates.append(timed(lambda: change(i)))
            steps += drain(live)
        record(f"property update: {what}", updates)
        record(f"timer step after: {what}", steps)
    for what, change in (("root colour (look)", lambda i: setattr(fur.pelt, "root_color", (0.1 + 0.1 * i, 0.05, 0.02))),
                         ("render shells (geometry)", lambda i: setattr(fur.pelt, "render_shells", 16 + i))):
        record(f"property update: {what}", [timed(lambda: change(i)) for i in range(args.repeat)])
        assert not live.busy(), what
    for what, call in (("Bake Textures", lambda: bpy.ops.pelt.bake_textures()),
                       ("Apply Preset (menu)", lambda: bpy.ops.pelt.preset_apply(name="bear"))):
        times = []
        for _ in range(args.repeat):
            times.append(timed(call))
            steps = drain(live)
            if steps:
                record(f"timer step after: {what}", steps)
        record(f"operator: {what}", times)
    # clicked in the UI, the two bake operators run their invoke: settings now, the bake in timer steps
    # (background mode never invokes, so the calls invoke makes are timed here)
    times, steps = [], []
    for _ in range(args.repeat):
        times.append(timed(lambda: live.request(fur, delay=0.0, force=True)))
        steps += drain(live)
    record("operator clicked: Bake Textures (invoke)", times)
    record("timer step after: Bake Textures (invoke)", steps)
    activate(bear)
    LIFE.remove(fur)
    record("operator: Add Fur", [timed(lambda: bpy.ops.pelt.add_fur(preset=args.preset))])
    LIFE.remove(O.coat_of(bear))
    record("operator clicked: Add Fur (invoke)", [timed(lambda: live.request(LIFE.create(bpy.context, bear, preset=args.preset, build=False), delay=0.0))])
    record("timer step after: Add Fur (invoke)", drain(live))

    live_path = [r for r in rows if not r[0].startswith("operator:")]   # what a user's clicks and drags wait for
    worst = max(live_path, key=lambda r: r[1])
    REPORT.line(f"The longest single call on Blender's UI thread, on the demo's bear ({len(bear.data.vertices):,} skin vertices, "
                f"preset {args.preset}), each call timed {args.repeat} times; *operator:* rows are a script's call (the whole "
                f"bake at once), every other row is what a click or a drag waits for. Longest of those: {worst[0]}, "
                f"{worst[1]:.3f} s (goal: at most {GOAL} s: {'met' if worst[1] <= GOAL else 'missed'}).")
    REPORT.line()
    REPORT.table(["call", "longest (s)", "calls timed"], [(what, f"{longest:.3f}", n) for what, longest, n in rows])
    REPORT.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
