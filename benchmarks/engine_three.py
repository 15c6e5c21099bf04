"""The demo's bear in three.js: the stock GLTFLoader view of the default export and pelt.js on the export
with fins, against EEVEE's render of the live coat (alpha only), and what the module costs the engine.

    .venv/bin/python -m benchmarks.engine_three [--size PX] [--frames N] [--rounds N] [--out DIR]

three.js 0.187.0 in headless Chromium (SwiftShader: software WebGL, as EEVEE is software here), one
browser, stock and module renders alternating; frame time is the mean of N frames, each waited for
(readPixels), and reported as the median of the rounds' paired ratios. Writes DIR/engine_three.md.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from devtools.results import Report, command_line  # noqa: E402
from devtools.blender import install  # noqa: E402  (sets the user folder before bpy)

import bpy  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=160)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    report = Report("engine_three", command_line("benchmarks.engine_three", argv if argv is not None else sys.argv[1:]), args.out)
    from devtools import engine as E
    from devtools import metrics
    from devtools.scenes import demo_bear, render_image
    pelt = install()
    scene, bear, fur, _demo = demo_bear(pelt, "--transparent")   # no ground: the coat's alpha is measurable
    live = render_image(scene, size=args.size, samples=8, shadows=False)[..., 3]
    fur.hide_render = True
    bare = render_image(scene, size=args.size, samples=1, shadows=False)[..., 3] > 0.5
    fur.hide_render = False
    work = Path(tempfile.mkdtemp(prefix="pelt-engine-"))
    default = pelt.addon.coat.baking.export_gltf(bpy.context, fur, str(work / "bear.glb"))
    with_fins = pelt.addon.coat.baking.export_gltf(bpy.context, fur, str(work / "bear_fins.glb"), fins=True)
    base = dict(size=args.size, camera=E.camera(scene), lights=E.lights(scene, fill=0.5), frames=args.frames)
    stock = dict(base, glb=str(work / "bear.glb"), module=False)
    module = dict(base, glb=str(work / "bear_fins.glb"), module=True)
    no_fins = dict(module, options={"fins": False}, frames=0)
    runs = E.render([stock, module] * args.rounds + [no_fins])
    for _img, info in runs:
        if info["errors"]:
            raise SystemExit(f"three.js reported: {info['errors']}")
    stock_runs, module_runs = runs[0:-1:2], runs[1:-1:2]
    ratio = float(np.median([m[1]["frameMs"] / s[1]["frameMs"] for s, m in zip(stock_runs, module_runs)]))
    (s_img, s_info), (m_img, m_info), (n_img, _) = stock_runs[0], module_runs[0], runs[-1]

    see_through = (live > 0.02) & (live < 0.9)
    out = ~bare
    rows = []
    for name, img in (("stock GLTFLoader, default export (shells)", s_img), ("pelt.js, fins off", n_img),
                      ("pelt.js, export with fins", m_img)):
        a = img[..., 3]
        rows.append((name, f"{metrics.iou(a > 0.5, live > 0.5):.3f}", f"{a[see_through].mean() / live[see_through].mean():.2f}",
                     f"{metrics.iou((a > 0.1) & out, (live > 0.1) & out):.3f}"))
    report.line(f"The demo's bear, its default coat exported by Export Fur (glTF) ({default['draw_calls']} fur draw calls; "
                f"with Fins on, {with_fins['draw_calls']}), at the demo's camera, {args.size} px, against EEVEE's live coat "
                f"(8 samples), alpha only:")
    report.line()
    report.table(["view", "silhouette IoU (alpha > 0.5)", "see-through coverage / live", "fringe IoU outside the skin (alpha > 0.1)"], rows)
    report.table(["view", "draw calls", "textures", "texture memory", "frame time"], [
        ("stock, default export", s_info["calls"], s_info["textures"], f"{s_info['bytes'] / 2**20:.2f} MiB", "1"),
        ("pelt.js, export with fins", m_info["calls"], m_info["textures"], f"{m_info['bytes'] / 2**20:.2f} MiB", f"{ratio:.2f}x"),
    ])
    report.line(f"Ratios to the stock view in the same browser ({args.rounds} alternating rounds of {args.frames} frames, "
                f"median of the paired ratios). Texture memory counts RGBA8 texels and their mip maps, as uploaded. "
                f"The export wrote {default['textures']} textures without fins and {with_fins['textures']} with them.")
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
