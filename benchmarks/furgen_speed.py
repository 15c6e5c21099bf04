"""FurGen speed and memory, as ratios to a same-run baseline that only writes arrays of the output's size.

    .venv/bin/python -m benchmarks.furgen_speed [--quick] [--out DIR]

Targets (this 2-core machine): bear preset <= 0.5 s and ratio <= 15 (issue 28; issue 3 asked for 1.0 s
and 30); time linear in shells x strands (not shells x texels x strands); peak memory <= 3x the output. Writes
DIR/furgen_speed.md (default benchmarks/results).
"""

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

import furgen
from devtools.results import Report, command_line


GOAL_SECONDS, GOAL_RATIO = 0.5, 15   # issue 28


def baseline(params):
    """Allocate and fill arrays of exactly the output's size: the floor any generator pays."""
    res = params.resolution
    t = time.perf_counter()
    shells = np.empty((params.shells, res, res, 4), np.float32)
    shells[:] = 0.5
    fin = np.empty((furgen.fin_height_texels(params), res, 4), np.float32)
    fin[:] = 0.5
    color = np.empty((res, res, 4), np.float32)
    color[:] = 0.5
    return time.perf_counter() - t, shells.nbytes + fin.nbytes + color.nbytes


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smaller grid, one repeat")
    ap.add_argument("--out", type=Path, default=None, help="where furgen_speed.md goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    report = Report("furgen_speed", command_line("benchmarks.furgen_speed", ["--quick"] if args.quick else []), args.out)
    repeat = 1 if args.quick else 3
    bear = furgen.PRESETS["bear"]
    furgen.generate(bear.replace(resolution=64), rng=0)   # warm imports and caches
    # alternate the two and take medians: this machine's speed drifts within a run
    pairs = [(best_of(lambda: furgen.generate(bear, rng=0), 1), baseline(bear)[0]) for _ in range(repeat + 2)]
    gen = float(np.median([g for g, _ in pairs]))
    base = float(np.median([b for _, b in pairs]))
    ratio = float(np.median([g / b for g, b in pairs]))
    verdict = "met" if gen <= GOAL_SECONDS and ratio <= GOAL_RATIO else "missed"
    out_bytes = baseline(bear)[1]
    tracemalloc.start()
    furgen.generate(bear, rng=0)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    report.line(f"Bear preset ({bear.shells} shells at {bear.resolution}², {bear.strand_count} hairs a tile): generate "
                f"{gen:.3f} s against a same-size fill's {base:.4f} s (medians of {len(pairs)} alternating runs), median paired "
                f"ratio {ratio:.1f} (goals: at most {GOAL_SECONDS} s and {GOAL_RATIO}: {verdict}); peak memory {peak / 2**20:.0f} MiB = "
                f"{peak / out_bytes:.2f} × the output's {out_bytes / 2**20:.0f} MiB (target at most 3).")
    report.line()
    shells_grid = (8, 32) if args.quick else (8, 16, 32, 64)
    res_grid = (128, 512) if args.quick else (128, 256, 512)
    dens_grid = (0.5, 2.0) if args.quick else (0.5, 1.0, 2.0)
    rows = []
    for shells in shells_grid:
        for res in res_grid:
            for k in dens_grid:
                p = bear.replace(shells=shells, resolution=res, density=bear.density * k)
                t = best_of(lambda: furgen.generate(p, rng=0), 1)
                b = min(baseline(p)[0] for _ in range(3))
                per = t / (shells * p.strand_count) * 1e6
                rows.append((shells, res, p.strand_count, t, b, per))
    # Cost model: t = a + b * shells * hairs + c * shells * texels. If the work were shells x texels x
    # hairs (every hair touching every texel), this fit would leave large residuals.
    r = np.array([(row[0] * row[2], row[0] * row[1] ** 2, row[3]) for row in rows], dtype=np.float64)
    design = np.column_stack([np.ones(len(r)), r[:, 0], r[:, 1]])
    coef, *_ = np.linalg.lstsq(design, r[:, 2], rcond=None)
    fit = design @ coef
    r2 = 1 - ((r[:, 2] - fit) ** 2).sum() / ((r[:, 2] - r[:, 2].mean()) ** 2).sum()
    cubic = np.column_stack([design, r[:, 0] * np.array([row[1] ** 2 for row in rows], dtype=np.float64)])
    coef3, *_ = np.linalg.lstsq(cubic, r[:, 2], rcond=None)
    share = coef3[3] * cubic[:, 3] / r[:, 2]
    report.table(["shells", "resolution", "hairs", "time (s)", "fill (s)", "ratio", "µs per shell × hair"],
                 [(sh, res, n, f"{t:.3f}", f"{b:.4f}", f"{t / b:.1f}", f"{per:.3f}") for sh, res, n, t, b, per in rows])
    report.line(f"Fit t = {coef[0]:.3f} s + {coef[1] * 1e9:.1f} ns × shells × hairs + {coef[2] * 1e9:.2f} ns × shells × texels: "
                f"R² = {r2:.3f}; a shells × texels × hairs term would explain at most {np.abs(share).max():.1%} of any run's time.")
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
