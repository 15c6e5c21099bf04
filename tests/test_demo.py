"""The main job: the demo renders a furry bear whose head turns; the README's commands stay true."""

import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT


def run_demo(out, *extra):
    cmd = [sys.executable, str(ROOT / "scripts" / "demo.py"), "--resolution", "64", "--samples", "2",
           "--frames", "2", "--transparent", "--out", str(out), *extra]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return r.stdout


def load(path):
    from PIL import Image
    return np.asarray(Image.open(path).convert("RGBA"), dtype=np.float32) / 255.0


@pytest.mark.render
def test_demo_shows_fur_and_a_turning_head(tmp_path):
    out = run_demo(tmp_path / "fur")
    assert "frame 2/2" in out and (tmp_path / "fur" / "bear.blend").exists()
    run_demo(tmp_path / "bare", "--no-fur")
    fur = load(tmp_path / "fur" / "bear_0001.png")
    bare = load(tmp_path / "bare" / "bear_0001.png")
    body = bare[..., 3] > 0.5
    # Fur beyond the bare silhouette: a rim about (projected fur height) wide around the body's outline.
    # The camera sees the 2.6-unit bear over ~40 px, so the 0.08 fur is ~1.2 px; at the fins' and shells'
    # ~50 % coverage that is ~0.6 px of alpha per outline pixel. Require a third of that.
    outline = body & ~(np.roll(body, 1, 0) & np.roll(body, -1, 0) & np.roll(body, 1, 1) & np.roll(body, -1, 1))
    # The bare body's anti-aliased edge already gives ~0.2 alpha per outline pixel outside the mask, so
    # count only what the fur adds over it.
    excess = np.maximum(fur[..., 3] - bare[..., 3], 0.0)[~body].sum()
    assert excess > 0.2 * outline.sum(), (excess, outline.sum())
    # the head turns: frames differ far more in the head (top of the body) than in the legs
    second = load(tmp_path / "fur" / "bear_0002.png")
    rows = np.flatnonzero(body.any(axis=1))   # image rows run top-down
    top, bottom = rows[: len(rows) // 3], rows[-len(rows) // 4:]
    diff = np.abs(second[..., :3] - fur[..., :3]).mean(-1)
    assert diff[top].mean() > 3 * diff[bottom].mean() and diff[top].mean() > 0.01


RENDER_WITHOUT_PELT = """
import os, sys, tempfile
os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp()   # a user folder where Pelt was never installed
import bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1], load_ui=False)
assert not any(name.endswith("pelt") for name in bpy.context.preferences.addons.keys())
assert not hasattr(bpy.types, "PELT_OT_add_fur")
bpy.context.scene.render.filepath = sys.argv[2]
bpy.ops.render.render(write_still=True)
"""


@pytest.mark.render
def test_saved_bear_renders_the_same_without_pelt(tmp_path):
    run_demo(tmp_path / "fur")
    again = tmp_path / "again.png"
    r = subprocess.run([sys.executable, "-c", RENDER_WITHOUT_PELT, str(tmp_path / "fur" / "bear.blend"), str(again)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    first = load(tmp_path / "fur" / "bear_0001.png")
    assert np.abs(load(again) - first).mean() < 0.01


def _readme_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```(?:sh|bash)\n(.*?)```", text, flags=re.S)
    return [line.strip() for b in blocks for line in b.splitlines() if line.strip() and not line.startswith("#")]


# How each README command is exercised. CI runs `make test` itself (.ci/run); the blender binary is not
# on this machine, so its form is checked by running the same script through the bpy module with "--".
COVERED = {
    "make demo": "test_readme_make_demo_runs",
    "make test": ".ci/run",
    "make build": "test_readme_build_and_furgen_commands",
    "python -m furgen --preset bear --out out/fur": "test_readme_build_and_furgen_commands",
    "blender -b --python scripts/demo.py -- --resolution 240": "test_readme_make_demo_runs (same script, '--' arguments)",
    "python scripts/demo.py --frames 24 --out out/turn": "test_demo_shows_fur_and_a_turning_head",
    "python my_fur_script.py": "test_readme_script_example",
}


def test_every_readme_command_is_exercised():
    commands = _readme_commands()
    assert "make demo" in commands[:3] and "make test" in commands[:3]
    for cmd in commands:
        assert cmd in COVERED, f"README command not run by any test or CI: {cmd!r}"


def test_readme_build_and_furgen_commands(tmp_path):
    r = subprocess.run(["make", "build"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "pelt-" in r.stdout, r.stdout + r.stderr
    r = subprocess.run([sys.executable, "-m", "furgen", "--preset", "bear", "--out", str(tmp_path / "fur")],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "fur" / "shell_031.png").exists() and (tmp_path / "fur" / "params.json").exists()


@pytest.mark.render
def test_readme_make_demo_runs(tmp_path):
    args = f"-- --resolution 48 --samples 1 --out {tmp_path}"
    r = subprocess.run(["make", "demo", f"DEMO_ARGS={args}"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert (tmp_path / "bear.png").exists() and (tmp_path / "bear.blend").exists()


@pytest.mark.render
def test_readme_script_example(tmp_path, blender):
    import bpy
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text, flags=re.S).group(1)
    assert len(code.strip().splitlines()) <= 12
    code = code.replace("/tmp/sheep.png", str(tmp_path / "sheep.png"))
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "sheep.png").exists()
    fur = bpy.data.objects["Sphere Fur"]
    assert fur.pelt.is_fur and len(fur.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.vertices) > 0
