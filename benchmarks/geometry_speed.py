"""What the live coat costs, as ratios measured in one run (the bpy module, Pelt installed from its zip).

    .venv/bin/python -m benchmarks.geometry_speed [--quick] [--no-render] [--out DIR]

1. Evaluating 32 shells + fins on a ~100 000-vertex surface against Blender's Array modifier making
   the same vertex count (target: <= 1.5x).
2. Re-evaluation after changing the shell count or the height (target: well under a second).
3. What "model only what the scene requires" saves, camera near and far: vertices, evaluation time and
   the image difference against the full coat (every edge finned, the maximum shell count).
4. Texture memory of the bear preset.
5. The viewport options at ~100 000 skin vertices (16 shells, camera near): fins on every edge,
   silhouette fins only, no fins, camera culling: vertices and evaluation time (paired medians).
"""

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from devtools.results import Report, command_line  # noqa: E402
from devtools.blender import evaluate, install  # noqa: E402  (sets the user folder before bpy)

import bpy  # noqa: E402
import numpy as np  # noqa: E402



def surface(segments, rings):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings)
    s = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    return s


def add_fur(s, **kw):
    bpy.context.view_layer.objects.active = s
    kw.setdefault("preset", "bear")
    kw.setdefault("resolution", 128)
    assert bpy.ops.pelt.add_fur(**kw) == {"FINISHED"}
    return bpy.data.objects[f"{s.name} Fur"]


def render(scene, size):
    path = os.path.join(tempfile.mkdtemp(), "r.png")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.empty(size * size * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(size, size, 4)[..., :3]


REPORT = None   # this run's report (main makes it)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a 25 000-vertex surface")
    ap.add_argument("--no-render", action="store_true", help="skip the image differences")
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    global REPORT
    REPORT = Report("geometry_speed", command_line("benchmarks.geometry_speed", argv if argv is not None else sys.argv[1:]), args.out)
    pelt = install()
    bpy.ops.wm.read_homefile(use_empty=True)
    seg, rings = (200, 125) if args.quick else (400, 250)

    # 1. the coat against the Array modifier at the same vertex count
    s = surface(seg, rings)
    fur = add_fur(s, shells=32, auto_shells=False)   # no camera in the scene: fins on every edge
    _, n_fur = evaluate(fur, repeat=1)
    base = len(s.data.vertices)
    arr = bpy.data.objects.new("Arrayed", s.data.copy())
    bpy.context.collection.objects.link(arr)
    mod = arr.modifiers.new("Array", "ARRAY")
    mod.count = math.ceil(n_fur / base)
    mod.use_relative_offset = False
    _, n_arr = evaluate(arr, repeat=1)
    # This machine's speed drifts by 2x within a minute: time the two alternately and take the median of
    # the paired ratios, so drift cancels instead of landing on one side.
    pairs = [(evaluate(fur, repeat=1)[0], evaluate(arr, repeat=1)[0]) for _ in range(3 if args.quick else 15)]
    ratios = sorted(f / a for f, a in pairs)
    t_fur = float(np.median([f for f, _ in pairs]))
    t_arr = float(np.median([a for _, a in pairs]))
    arr.hide_viewport = True
    ratio = float(np.median(ratios)) * n_arr / n_fur
    REPORT.line(f"- **The coat against the Array modifier**, a UV sphere of {base:,} vertices ({len(s.data.edges):,} edges): "
                f"32 shells and fins, {n_fur:,} vertices in {t_fur:.3f} s; Blender's Array modifier, {n_arr:,} vertices in "
                f"{t_arr:.3f} s (medians of {len(pairs)} alternating evaluations): {ratio:.2f}× its time per vertex "
                f"(quartiles {ratios[len(ratios) // 4]:.2f} to {ratios[3 * len(ratios) // 4]:.2f}; target at most 1.5).")

    # 2. live tweaks
    dg = bpy.context.evaluated_depsgraph_get()
    for label, change in (("shell count 32 -> 24", lambda: setattr(fur.pelt, "viewport_shells", 24)),
                          ("height 0.08 -> 0.12", lambda: setattr(fur.pelt, "height", 0.12))):
        t = time.perf_counter()
        change()
        dg.update()
        len(fur.evaluated_get(dg).data.vertices)
        REPORT.line(f"- **Live tweak**, {label}: re-evaluated in {time.perf_counter() - t:.3f} s (target: well under 1 s).")
    fur.pelt.viewport_shells, fur.pelt.height = 32, 0.08

    # 4. texture memory of the bear preset as baked
    bpy.ops.wm.read_homefile(use_empty=True)
    small = surface(32, 16)
    bear = add_fur(small, resolution=512)
    REPORT.line(f"- **Texture memory** of the bear preset as baked ({bear.pelt.slices} slices at {bear.pelt.resolution}²): "
                f"{bear.pelt.texture_bytes:,} bytes ({bear.pelt.texture_bytes / 2**20:.2f} MiB) before GPU mip maps.")
    REPORT.line()

    # 5. the viewport options where their geometry cost shows
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    s = surface(seg, rings)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location, cam.rotation_euler = (0, -3.0, 0), (math.pi / 2, 0, 0)
    fur = add_fur(s, shells=16, auto_shells=False)
    fur.pelt.stable_mode = "OFF"
    options = {"every edge": {}, "silhouette fins": {"silhouette_fins": True}, "no fins": {"fins": False},
               "camera culling": {"camera_culling": True}}

    def use(settings):
        fur.pelt.silhouette_fins = settings.get("silhouette_fins", False)
        fur.pelt.fins = settings.get("fins", True)
        fur.pelt.camera_culling = settings.get("camera_culling", False)
        return evaluate(fur, repeat=1)

    counts = {name: use(kw)[1] for name, kw in options.items()}
    paired = {name: [] for name in options}
    for _ in range(3 if args.quick else 9):
        base_t = use({})[0]
        for name, kw in options.items():
            paired[name].append(use(kw)[0] / base_t)
    REPORT.line(f"**The viewport options**, {len(s.data.vertices):,} skin vertices, 16 shells, the camera 3 units from the unit "
                f"sphere; evaluation as a median ratio to fins on every edge over {len(paired['every edge'])} interleaved rounds "
                f"(the row *every edge* against itself is the noise):")
    REPORT.line()
    REPORT.table(["option", "vertices", "of every edge's", "evaluation"],
                 [(name, f"{counts[name]:,}", f"{counts[name] / counts['every edge']:.0%}", f"{float(np.median(paired[name])):.2f}×")
                  for name in options])

    # 3. what auto shells and silhouette fins save
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    s = surface(seg // 4, rings // 4)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.rotation_euler = (0.8, 0.2, 0.4)
    fur = add_fur(s, resolution=256, shells=64)
    fur.pelt.stable_mode = "OFF"
    fur.visible_shadow = False
    size = 96
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.engine = pelt.compat.EEVEE
    scene.eevee.taa_render_samples = 8
    REPORT.line(f"**What Auto shells and silhouette fins save**, a {len(s.data.vertices):,}-vertex sphere, {size}² EEVEE renders, "
                f"against the full coat (64 shells and fins on every edge):")
    REPORT.line()
    table = []
    for label, distance in (("near", 3.0), ("far", 14.0)):
        cam.location = (0, -distance, 0)
        cam.rotation_euler = (math.pi / 2, 0, 0)
        cam.data.lens = 50
        rows = {}
        for mode in ("full", "auto shells", "silhouette fins", "both"):
            fur.pelt.auto_shells = mode in ("auto shells", "both")
            fur.pelt.silhouette_fins = mode in ("silhouette fins", "both")
            fur.pelt.viewport_shells = fur.pelt.render_shells = 64
            t, n = evaluate(fur)
            img = None if args.no_render else render(scene, size)
            rows[mode] = (t, n, img)
        full = rows["full"]
        for mode, (t, n, img) in rows.items():
            diff = "" if img is None else f"{np.abs(img - full[2]).mean():.4f}"
            table.append((label, mode, f"{n:,}", f"{n / full[1]:.0%}", f"{t / full[0]:.0%}", diff))
    REPORT.table(["camera", "coat", "vertices", "of the full coat's", "evaluation time", "mean image difference"], table)
    REPORT.write()
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)
