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


def _eroded(mask, r):
    out = mask.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out &= np.roll(np.roll(mask, dy, 0), dx, 1)
    return out


@pytest.mark.render
def test_the_demo_shows_the_sheen_across_the_head_and_body_as_the_head_turns(blender):
    # Issue 24: the sheen (Sheen 0.6 minus 0, identical samples, linear light) reads across the body,
    # not only at the rim, and moves on the head as it turns. The demo's own scene: its stage with the
    # key raised and the coat combed flatter. Measured at 96 px (frames 1 and 2): the benchmarks' scene
    # (--as-measured) has 6-7 % of the fur's light in the sheen, 12-14 % of that inside the rim; this
    # one 28 %, 45-49 % inside. The flatter comb alone gives 24 %, and puts the band low on the body
    # (its sheen's height on the body 0.38-0.41, 0 the feet, 1 the head's top); the raised key brings
    # it across the middle (0.47-0.49). (Before the world's ambient and the light through the strands
    # lit the fur too, the shares were 14-15 % and 49-50 %.)
    import bpy
    from devtools import scenes
    scene, _bear, fur, demo = scenes.demo_bear(blender, "--frames", "2")
    demo.raise_key()
    demo.comb_flatter(blender, fur)
    scene.render.film_transparent = True
    bpy.data.objects["Ground"].hide_render = True
    fur.visible_shadow = False
    sheens, bodies = [], []
    for frame in (1, 2):   # the head turned one way, then the other
        scene.frame_set(frame)
        lit = {}
        for strength in (0.6, 0.0):
            fur.pelt.sheen_strength = strength
            lit[strength] = scenes.render(scene, 96, 4, scenes.eevee())[0]
        sheen = np.clip((lit[0.6] - lit[0.0])[..., :3].mean(-1), 0.0, None)
        body = lit[0.6][..., 3] > 0.5
        inner = _eroded(body, 3)   # 3 px inside the silhouette: the body, not its rim
        share = sheen[body].sum() / lit[0.6][..., :3].mean(-1)[body].sum()
        inside = sheen[inner].sum() / sheen[body].sum()
        rows = np.flatnonzero(body.any(axis=1))
        height = ((np.nonzero(body)[0] * sheen[body]).sum() / sheen[body].sum() - rows[0]) / (rows[-1] - rows[0])
        assert share > 0.25 and inside > 0.35 and height > 0.44, (frame, share, inside, height)
        sheens.append(sheen)
        bodies.append(body)
    rows = np.flatnonzero(bodies[0].any(axis=1))
    head = slice(rows[-len(rows) // 3], rows[-1] + 1)   # row 0 at the bottom: the head is the top third
    a, b = sheens[0][head], sheens[1][head]
    assert np.abs(a - b).sum() > 0.4 * (a + b).sum(), "the sheen on the head follows it as it turns"
