"""What the light round costs: the demo's default coat rendered with this checkout's shading against the
same coat from an earlier commit's, in EEVEE, as a ratio in one run.

    .venv/bin/python -m benchmarks.light_cost [--baseline COMMIT] [--rounds N] [--size PX] [--samples N] [--out DIR]

The baseline (default 98d4cd2, the last commit before issue 24: fins emitting the lamps' unshadowed
light, no world lights) is exported with ``git archive`` into a scratch folder. Each round runs both
versions in turn (the order alternating), each in a fresh process that builds and installs its own
zip, builds the demo's scene with its own ``scripts/demo.py`` and renders frame 1 twice with the same
render settings: the first render compiles the shaders (what a farm pays per frame in a fresh
process), the second is what a viewport or an animation pays per frame. The ratio is taken pair by
pair (this checkout over the baseline, same round) and the median is reported. Writes DIR/light_cost.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "98d4cd2"


def child(tree: Path, size: int, samples: int) -> None:
    """In a fresh process: the demo's scene from ``tree``'s own scripts, Pelt installed from ``tree``;
    prints one JSON line with the first and second render's seconds."""
    from devtools.blender import ROOT as _  # noqa: F401  (sets the user folder before bpy)
    from devtools.scenes import demo_bear, eevee, render
    scene, _bear, _fur, _demo = demo_bear(None, "--resolution", str(size), "--samples", str(samples), tree=tree)
    first = render(scene, size, samples, eevee())[1]   # render() sets the same probe size for both
    second = render(scene, size, samples, eevee())[1]
    print("LIGHT_COST " + json.dumps({"first": first, "second": second}), flush=True)


def run(tree: Path, size: int, samples: int) -> dict:
    env = dict(os.environ, BLENDER_USER_RESOURCES=tempfile.mkdtemp(prefix="pelt-light-cost-user-"))
    r = subprocess.run([sys.executable, "-m", "benchmarks.light_cost", "--child", str(tree), "--size", str(size),
                        "--samples", str(samples)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800)
    line = next((x for x in r.stdout.splitlines() if x.startswith("LIGHT_COST ")), None)
    if r.returncode != 0 or line is None:
        raise RuntimeError(f"{tree}: exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return json.loads(line.split(" ", 1)[1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", default=BASELINE, help="the commit whose coat is the yardstick")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--size", type=int, default=480, help="image side (the demo's own: 480)")
    ap.add_argument("--samples", type=int, default=4, help="EEVEE samples")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--child", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        return child(args.child, args.size, args.samples)
    import numpy as np
    from devtools.blender import ROOT as _  # noqa: F401  (sets the user folder before bpy)
    import bpy  # noqa: F401  (the report names the Blender line: the children run the same one)
    from devtools.results import Report, command_line
    baseline = Path(tempfile.mkdtemp(prefix="pelt-baseline-"))
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(baseline)], input=archive, check=True)
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], check=True, capture_output=True,
                          text=True).stdout.strip()
    pairs = []
    for k in range(args.rounds):
        order = [("now", ROOT), ("baseline", baseline)]
        times = dict((name, run(tree, args.size, args.samples)) for name, tree in (order if k % 2 == 0 else order[::-1]))
        pairs.append(times)
        print(f"round {k + 1}: this checkout {times['now']}, baseline {times['baseline']}", flush=True)
    ratios = {key: [p["now"][key] / p["baseline"][key] for p in pairs] for key in ("first", "second")}
    cell = {key: f"{np.median(r):.2f}× ({min(r):.2f}–{max(r):.2f})" for key, r in ratios.items()}
    report = Report("light_cost", command_line("benchmarks.light_cost", argv if argv is not None else sys.argv[1:]), args.out)
    report.line(f"The demo's bear with its default coat, {args.size} px, EEVEE {args.samples} samples, frame 1: this checkout "
                f"({head}) against {args.baseline}, each in a fresh process, {args.rounds} rounds in alternating order; "
                "median of the paired ratios (min–max).")
    report.line()
    report.table(["render", "this checkout / baseline"], [
        ("first (compiles the shaders)", cell["first"]), ("second (the same frame again)", cell["second"])])
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main() or 0)
