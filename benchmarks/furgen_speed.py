"""FurGen speed and memory, as ratios to a same-run baseline that only writes arrays of the output's size.

    python -m benchmarks.furgen_speed [--quick]

Targets (issue 3, this 2-core machine): bear preset <= 1.0 s and ratio <= 30; time linear in
shells x strands (not shells x texels x strands); peak memory <= 3x the output size.
"""

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import furgen  # noqa: E402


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
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else 3
    bear = furgen.PRESETS["bear"]
    furgen.generate(bear.replace(resolution=64), rng=0)   # warm imports and caches
    # alternate the two and take medians: this machine's speed drifts within a run
    pairs = [(best_of(lambda: furgen.generate(bear, rng=0), 1), baseline(bear)[0]) for _ in range(repeat + 2)]
    gen = float(np.median([g for g, _ in pairs]))
    base = float(np.median([b for _, b in pairs]))
    ratio = float(np.median([g / b for g, b in pairs]))
    out_bytes = baseline(bear)[1]
    tracemalloc.start()
    furgen.generate(bear, rng=0)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"bear preset: {bear.shells} shells at {bear.resolution}^2, {bear.strand_count} hairs a tile")
    print(f"  generate {gen:.3f} s   baseline {base:.4f} s (medians of {len(pairs)})   median paired ratio {ratio:.1f}"
          f"   (targets: <= 1.0 s, ratio <= 30)")
    print(f"  peak memory {peak / 2**20:.0f} MiB = {peak / out_bytes:.2f} x output ({out_bytes / 2**20:.0f} MiB)   (target <= 3)")
    print()
    shells_grid = (8, 32) if args.quick else (8, 16, 32, 64)
    res_grid = (128, 512) if args.quick else (128, 256, 512)
    dens_grid = (0.5, 2.0) if args.quick else (0.5, 1.0, 2.0)
    print(f"{'shells':>6} {'res':>5} {'hairs':>7} {'time s':>8} {'base s':>8} {'ratio':>6} {'us/(shell*hair)':>16}")
    rows = []
    for shells in shells_grid:
        for res in res_grid:
            for k in dens_grid:
                p = bear.replace(shells=shells, resolution=res, density=bear.density * k)
                t = best_of(lambda: furgen.generate(p, rng=0), 1)
                b = min(baseline(p)[0] for _ in range(3))
                per = t / (shells * p.strand_count) * 1e6
                rows.append((shells, res, p.strand_count, t, b, per))
                print(f"{shells:>6} {res:>5} {p.strand_count:>7} {t:>8.3f} {b:>8.4f} {t / b:>6.1f} {per:>16.3f}")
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
    print(f"fit t = {coef[0]:.3f} s + {coef[1] * 1e9:.1f} ns * shells*hairs + {coef[2] * 1e9:.2f} ns * shells*texels: R^2 = {r2:.3f}")
    print(f"a shells*texels*hairs term would explain at most {np.abs(share).max():.1%} of any run's time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
