"""How long the UI waits: the longest single call made on Blender's UI thread while a coat is tweaked.

    python benchmarks/live_rebake.py [--preset NAME] [--repeat N]

On the demo's bear with its preset (or ``--preset``): each kind of call the UI makes is timed on its
own, as Blender would make it (the live timer's steps are driven directly, as timers do not fire in
background mode): a property update through RNA (a strand setting, the seed, a colour, a shell count,
the Preset), every step of the live rebake that follows, and the operators (Add Fur, Bake Textures,
Apply Preset), both as a script calls them (execute: the bake at once) and as a click does (invoke:
the settings at once, the bake in timer steps). The bar is one second a call at the bear preset, for
everything a user's clicks and drags wait for.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from benchmarks.common import install  # noqa: E402  (sets the user folder before bpy)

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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="bear")
    ap.add_argument("--repeat", type=int, default=3, help="measure each call this many times (the longest counts)")
    args = ap.parse_args(argv)
    pelt = install()
    from helpers import activate, demo_bear
    scene, bear, fur, _ = demo_bear(pelt)
    F, live = pelt.addon.fur, pelt.addon.live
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
    F.remove(fur)
    record("operator: Add Fur", [timed(lambda: bpy.ops.pelt.add_fur(preset=args.preset))])
    F.remove(F.coat_of(bear))
    record("operator clicked: Add Fur (invoke)", [timed(lambda: F.create(bpy.context, bear, preset=args.preset, defer=True))])
    record("timer step after: Add Fur (invoke)", drain(live))

    print(f"# Longest UI-thread call, demo bear ({len(bear.data.vertices)} skin vertices), preset {args.preset}, "
          f"bpy {bpy.app.version_string}")
    print("| call | longest (s) | calls timed |\n|---|---:|---:|")
    for what, longest, n in rows:
        print(f"| {what} | {longest:.3f} | {n} |")
    live_path = [r for r in rows if not r[0].startswith("operator:")]   # what a user's clicks and drags wait for
    worst = max(live_path, key=lambda r: r[1])
    print(f"\nlive path worst: {worst[0]} {worst[1]:.3f} s (bar 1 s: {'met' if worst[1] <= 1.0 else 'MISSED'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
