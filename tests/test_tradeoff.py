"""The speed/accuracy benchmark's own logic: the configurations it measures, the Pareto front it draws,
and the table, CSV and plot it writes. Its renders are the benchmark's job, not the suite's: even its
--quick run (`.venv/bin/python -m benchmarks.tradeoff --quick`) takes tens of minutes a line on the
software renderer, so the suite checks everything around the renders and leaves them to the command."""

import csv

import pytest

from benchmarks import tradeoff  # noqa: E402  (imports bpy, as every Blender test here does)


@pytest.mark.parametrize("quick", [True, False])
def test_each_configuration_changes_one_setting_from_the_defaults(quick):
    configs = tradeoff.configurations(quick)
    names = [name for name, _ in configs]
    assert names[0] == "default" and len(set(names)) == len(names)
    assert {"16 shells", "no fins", "fur shadows none", "fur shadows full", "camera culling"} <= set(names)
    assert configs[0][1] == tradeoff.BASE
    for name, settings in configs[1:]:
        changed = {k for k in settings if tradeoff.BASE.get(k) != settings[k]}
        if name.endswith(" shells"):
            assert changed == {"auto_shells", "shells"} and settings["shells"] == int(name.split()[0]), name
        elif name == "camera culling, full shadows":
            assert changed == {"culling", "shadows"}
        else:
            assert len(changed) == 1, (name, changed)
    if not quick:
        assert {"4 shells", "64 shells", "silhouette fins", "resolution 512"} <= set(names)


def test_the_pareto_front_keeps_only_what_nothing_beats():
    # (time, SSIM): the second is beaten by the first (slower and worse); ties in both stay
    points = [(1.0, 0.8), (2.0, 0.7), (0.5, 0.6), (3.0, 0.9), (3.0, 0.9)]
    assert tradeoff.pareto(points) == [2, 0, 3, 4]


def test_the_report_writes_every_row_to_the_table_the_csv_and_the_plot(tmp_path):
    def row(config, ratio, ssim, **extra):
        return {"camera": "main", "config": config, "vertices": 1000, "render_ratio": ratio, "ssim": ssim,
                "ssim_cycles": ssim - 0.05, "fringe_iou": 0.8, "fringe_iou_16": 0.85, "colour_diff": 0.04, **extra}

    rows = [row("curves (EEVEE)", 1.0, 1.0),
            row("default", 0.01, 0.853, textures=11, texture_mib=9.3, materials=12),
            row("no fins", 0.008, 0.801, textures=11, texture_mib=9.3, materials=11)]
    tradeoff.write(tmp_path, rows, 64, 1, "sphere (quick)")
    back = list(csv.DictReader(open(tmp_path / "tradeoff.csv")))
    assert [r["config"] for r in back] == ["curves (EEVEE)", "default", "no fins"]
    assert float(back[1]["ssim"]) == pytest.approx(0.853)
    table = (tmp_path / "tradeoff.md").read_text().splitlines()
    assert table[0].startswith("Measured by `") and "sphere (quick); 64 px" in table[2]
    assert "| main | default | 1000 | 11 (9.3) | 0.01x | 0.853 | 0.803 |" in "\n".join(table)
    from PIL import Image
    assert Image.open(tmp_path / "tradeoff.png").size == (720, 480)
