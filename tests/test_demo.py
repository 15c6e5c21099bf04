"""The main job: the demo renders a furry bear whose head turns; its file renders the same without Pelt."""

import subprocess
import sys

import numpy as np
import pytest

from devtools import metrics
from conftest import ROOT
from devtools.scenes import RENDER_WITHOUT_PELT, bat_pack


def run_demo(out, *extra):
    cmd = [sys.executable, str(ROOT / "scripts" / "demo.py"), "--resolution", "64", "--samples", "2",
           "--transparent", "--out", str(out), *extra]
    if "--frames" not in extra:
        cmd += ["--frames", "2"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return r.stdout


def load(path):
    from PIL import Image
    return np.asarray(Image.open(path).convert("RGBA"), dtype=np.float32) / 255.0


@pytest.fixture(scope="module")
def head_turn(tmp_path_factory):
    """One demo run the tests below share: two frames of the head turn, and its saved file."""
    out = tmp_path_factory.mktemp("demo") / "fur"
    log = run_demo(out)
    assert "frame 2/2" in log and (out / "bear.blend").exists()
    return out


@pytest.mark.render
def test_demo_shows_fur_and_a_turning_head(head_turn, tmp_path):
    run_demo(tmp_path / "bare", "--no-fur")
    fur = load(head_turn / "bear_0001.png")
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
    second = load(head_turn / "bear_0002.png")
    rows = np.flatnonzero(body.any(axis=1))   # image rows run top-down
    top, bottom = rows[: len(rows) // 3], rows[-len(rows) // 4:]
    diff = np.abs(second[..., :3] - fur[..., :3]).mean(-1)
    assert diff[top].mean() > 3 * diff[bottom].mean() and diff[top].mean() > 0.01


@pytest.mark.render
def test_head_turn_with_motion_blur_shows_no_pops(tmp_path):
    # The Auto coat's head turn, blurred, changes from frame to frame per tile of fur no more than the
    # same turn with a fixed shell count (which cannot pop).
    import bpy
    frames = 3
    run_demo(tmp_path / "auto", "--frames", str(frames), "--motion-blur")
    run_demo(tmp_path / "fixed", "--frames", str(frames), "--motion-blur", "--shells", "32")
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "auto" / "bear.blend"), load_ui=False)
    assert bpy.context.scene.render.use_motion_blur

    def steps(folder):
        imgs = [load(folder / f"bear_{f:04d}.png") for f in range(1, frames + 1)]
        mask = np.all([im[..., 3] > 0.5 for im in imgs], axis=0)
        return metrics.tile_changes(imgs, mask, tile=8)

    auto, fixed = steps(tmp_path / "auto"), steps(tmp_path / "fixed")
    assert auto.max() <= 1.5 * fixed.max() + 0.01, (auto.max(), fixed.max())




@pytest.mark.render
def test_a_farm_renders_the_packed_bear_without_pelt(head_turn, tmp_path):
    # As Flamenco ships a file: packed by Blender Asset Tracer into another folder, the folder it came
    # from gone, and frame 2 (the head turned) rendered alone on a worker where Pelt was never installed.
    import shutil
    source = tmp_path / "studio"
    shutil.copytree(head_turn, source)
    packed = bat_pack(source / "bear.blend", tmp_path / "farm")
    shutil.rmtree(source)
    again = tmp_path / "again.png"
    r = subprocess.run([sys.executable, "-c", RENDER_WITHOUT_PELT, str(packed), str(again), "2"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert np.abs(load(again) - load(head_turn / "bear_0002.png")).mean() < 0.01
