"""The speed/accuracy benchmark's --quick run: every configuration measured, the table and plot written."""

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.render
def test_tradeoff_quick_run_measures_every_configuration(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "tradeoff.py"), "--quick", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    rows = list(csv.DictReader(open(tmp_path / "tradeoff.csv")))
    names = {row["config"] for row in rows}
    assert {"curves (EEVEE)", "curves (Cycles)", "curves, seed 2 (ceiling)", "default", "16 shells", "no fins",
            "fur shadows none", "fur shadows full", "camera culling"} <= names
    for row in rows:
        if row["config"].startswith("curves"):
            continue
        for key in ("vertices", "render_ratio", "ssim", "ssim_cycles", "fringe_iou", "fringe_iou_16", "colour_diff", "eval_s"):
            assert math.isfinite(float(row[key])), (row["config"], key)
        assert 0.0 <= float(row["ssim"]) <= 1.0 and 0.0 <= float(row["fringe_iou"]) <= 1.0
        assert 0.0 <= float(row["fringe_iou_16"]) <= 1.0
    by = {row["config"]: row for row in rows}
    assert 0.0 < float(by["curves, seed 2 (ceiling)"]["fringe_iou_16"]) < 1.0   # a second seed: close, not the same
    assert int(by["16 shells"]["vertices"]) > int(by["default"]["vertices"]) > int(by["no fins"]["vertices"])
    assert int(by["camera culling"]["vertices"]) < int(by["default"]["vertices"]) == int(by["fur shadows full"]["vertices"])
    # fins are what keeps the fringe: without them the silhouette's IoU collapses (measured 0.03 to 0.69)
    assert float(by["no fins"]["fringe_iou"]) < float(by["default"]["fringe_iou"])
    assert float(by["no fins"]["fringe_iou_16"]) < float(by["default"]["fringe_iou_16"])
    assert (tmp_path / "tradeoff.md").read_text().count("|") > 20
    from PIL import Image
    assert Image.open(tmp_path / "tradeoff.png").size == (720, 480)
