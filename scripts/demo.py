"""The main job: a furry bear, built from nothing but code, rendered with Pelt.

    python scripts/demo.py [options]                 (the bpy module; make demo does this)
    blender -b --python scripts/demo.py -- [options]

Writes out/bear.png (or out/bear_####.png with --frames N) and out/bear.blend, which renders the same
in a Blender without Pelt installed.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def parse(argv):
    ap = argparse.ArgumentParser(prog="demo.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", type=int, default=480, help="image side in pixels (default 480)")
    ap.add_argument("--samples", type=int, default=16, help="render samples (default 16)")
    ap.add_argument("--shells", type=int, default=0, help="texture slices and manual shell count (default: the preset's, auto count)")
    ap.add_argument("--preset", default="bear", help="fur preset (bear, velvet, shaggy, sheep)")
    ap.add_argument("--engine", choices=("eevee", "cycles"), default="eevee")
    ap.add_argument("--frames", type=int, default=0, help="render a head turn of N frames instead of a still")
    ap.add_argument("--motion-blur", action="store_true", help="motion blur on the head turn (the coat keeps one topology in renders)")
    ap.add_argument("--motion", action="store_true",
                    help="fur with inertia: the head turns in the first half of --frames and stops, the fur lags and settles "
                         "(baked into bear.blend, so any frame renders alone); writes out/bear_motion_strip.png")
    ap.add_argument("--out", type=Path, default=ROOT / "out", help="output folder (default out/)")
    ap.add_argument("--no-fur", action="store_true", help="render the bare body (for comparisons)")
    ap.add_argument("--transparent", action="store_true", help="no ground, transparent background (for measuring coverage)")
    ap.add_argument("--as-measured", action="store_true",
                    help="the scene the benchmarks measure: Add Fur's default coat and the first key light, without "
                         "the flatter comb and higher key that show the sheen")
    return ap.parse_args(argv)


def load_pelt(out: Path):
    """Pelt as a user has it: the built zip installed into a scratch user folder (bpy module), or the
    enabled extension of a real Blender; failing that, the source tree registered in place."""
    import importlib
    import bpy
    for name in list(bpy.context.preferences.addons.keys()):
        if name.endswith(".pelt"):
            return importlib.import_module(name)
    if not bpy.app.binary_path:   # the bpy module: BLENDER_USER_RESOURCES was set before import
        import glob
        import subprocess
        tool = next(f for p in sys.path for f in glob.glob(os.path.join(p, "bpy", "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")))
        dist = Path(tempfile.mkdtemp(prefix="pelt-dist-"))
        subprocess.run([sys.executable, tool, "build", "--source-dir", str(ROOT), "--output-dir", str(dist)], check=True, capture_output=True)
        zip_path = next(dist.glob("pelt-*.zip"))
        bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo="user_default", enable_on_install=True)
        return importlib.import_module("bl_ext.user_default.pelt")
    spec = importlib.util.spec_from_file_location("pelt", ROOT / "__init__.py", submodule_search_locations=[str(ROOT)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["pelt"] = module
    spec.loader.exec_module(module)
    module.register()
    return module


def material(name, color, roughness=0.6):
    import bpy
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    return mat


def build_bear():
    """Head, ears, snout, body and limbs as metaballs, turned into one smooth mesh with UVs, and an
    armature whose head bone turns the head (weights fall off smoothly across the neck)."""
    import bpy
    import numpy as np
    ball = bpy.data.metaballs.new("Bear")
    ball.resolution = ball.render_resolution = 0.06
    ball.threshold = 0.6
    parts = [  # (x, y, z, radius, stretch x, y, z)
        (0, 0, 0.95, 0.72, 1.0, 0.9, 1.15),       # body
        (0, -0.05, 1.95, 0.52, 1.0, 0.95, 0.95),  # head
        (0, -0.42, 1.84, 0.27, 1.0, 1.1, 0.8),    # snout
        (-0.3, 0.04, 2.14, 0.22, 1, 0.6, 1),      # ears
        (0.3, 0.04, 2.14, 0.22, 1, 0.6, 1),
        (-0.62, -0.15, 1.15, 0.26, 1.0, 1.0, 1.6),  # arms
        (0.62, -0.15, 1.15, 0.26, 1.0, 1.0, 1.6),
        (-0.34, -0.2, 0.25, 0.3, 1.0, 1.2, 1.0),    # legs
        (0.34, -0.2, 0.25, 0.3, 1.0, 1.2, 1.0),
    ]
    for x, y, z, r, sx, sy, sz in parts:
        e = ball.elements.new(type="ELLIPSOID")
        e.co = (x, y, z)
        e.radius = r * 2.0
        e.size_x, e.size_y, e.size_z = r * sx, r * sy, r * sz
    meta = bpy.data.objects.new("BearMeta", ball)
    bpy.context.collection.objects.link(meta)
    dg = bpy.context.evaluated_depsgraph_get()
    mesh = bpy.data.meshes.new_from_object(meta.evaluated_get(dg))
    bpy.data.objects.remove(meta)
    bpy.data.metaballs.remove(ball)
    mesh.name = "Bear"
    bear = bpy.data.objects.new("Bear", mesh)
    bpy.context.collection.objects.link(bear)
    # UVs: a cylindrical projection around the body axis, cut along the back, computed per corner
    loops = np.empty(len(mesh.loops), np.int32)
    mesh.loops.foreach_get("vertex_index", loops)
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    p = co.reshape(-1, 3)[loops]
    # in surface units (a 0.7 mean radius around, height up) so texels come out about square on the body
    u = (np.arctan2(p[:, 0], -p[:, 1]) / (2 * np.pi) + 0.5)
    v = p[:, 2] / (2 * np.pi * 0.7)
    starts = np.empty(len(mesh.polygons), np.int32)
    mesh.polygons.foreach_get("loop_start", starts)
    face = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, len(loops))))
    straddles = (np.maximum.reduceat(u, starts) - np.minimum.reduceat(u, starts)) > 0.5
    u = np.where(straddles[face] & (u < 0.5), u + 1.0, u)   # faces across the seam stay on one side
    uv_layer = mesh.uv_layers.new(name="UVMap")
    uv_layer.data.foreach_set("uv", np.stack([u, v], axis=1).astype(np.float32).ravel())
    mesh.shade_smooth()
    bear.data.materials.append(material("Bear Skin", (0.035, 0.022, 0.014), 0.8))
    # armature: body and head bones; the head's weight rises smoothly across the neck
    arm = bpy.data.armatures.new("BearRig")
    rig = bpy.data.objects.new("BearRig", arm)
    bpy.context.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    body = arm.edit_bones.new("body")
    body.head, body.tail = (0, 0, 0.2), (0, 0, 1.5)
    head = arm.edit_bones.new("head")
    head.head, head.tail = (0, 0, 1.55), (0, 0, 2.4)
    head.parent = body
    bpy.ops.object.mode_set(mode="OBJECT")
    z = co.reshape(-1, 3)[:, 2]
    w = np.clip((z - 1.4) / 0.3, 0.0, 1.0)
    w = w * w * (3 - 2 * w)
    g_head = bear.vertex_groups.new(name="head")
    g_body = bear.vertex_groups.new(name="body")
    # vertex groups have no bulk setter: add vertices by weight level (65 calls, not one per vertex)
    level = np.round(w * 64).astype(np.int32)
    for k in np.unique(level):
        idx = np.flatnonzero(level == k).tolist()
        if k > 0:
            g_head.add(idx, k / 64, "REPLACE")
        if k < 64:
            g_body.add(idx, 1 - k / 64, "REPLACE")
    mod = bear.modifiers.new("Rig", "ARMATURE")
    mod.object = rig
    bear.parent = rig
    return bear, rig


def animate_head(rig, frames, stop_half_way=False):
    """A still looks a little towards the camera; frames turn the head from one side to the other (with
    ``stop_half_way``, in the first half, then hold: what inertia needs to show a lag and a settle)."""
    import bpy
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, max(frames, 1)
    bone = rig.pose.bones["head"]
    bone.rotation_mode = "XYZ"
    end = max(frames // 2, 2) if stop_half_way else max(frames, 2)
    keys = ((1, 20.0),) if frames <= 0 else ((1, -35.0), (end, 35.0))
    for frame, angle in keys:
        bone.rotation_euler = (0.0, math.radians(angle), 0.0)   # about the bone's axis: the neck turns
        bone.keyframe_insert("rotation_euler", frame=frame)


def strip_frames(frames, count=6):
    """Frames for the strip: spread over the shot, with more where the fur settles (after the turn)."""
    half = max(frames // 2, 2)
    picks = [1, half // 2, half, half + max(frames // 16, 1), half + max(frames // 6, 2), frames]
    return sorted({min(max(f, 1), frames) for f in picks})[:count]


def write_strip(paths, target):
    """The rendered PNGs side by side, written through Blender's own image I/O (no Pillow in Blender)."""
    import bpy
    import numpy as np
    tiles = []
    for p in paths:
        im = bpy.data.images.load(str(p))
        px = np.empty(im.size[0] * im.size[1] * 4, np.float32)
        im.pixels.foreach_get(px)
        tiles.append(px.reshape(im.size[1], im.size[0], 4))
        bpy.data.images.remove(im)
    row = np.concatenate(tiles, axis=1)
    out = bpy.data.images.new("Strip", row.shape[1], row.shape[0], alpha=True)
    out.pixels.foreach_set(row.ravel())
    out.filepath_raw = str(target)
    out.file_format = "PNG"
    out.save()
    bpy.data.images.remove(out)


def stage(args, pelt):
    import bpy
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    from mathutils import Vector
    cam.location = (1.7, -4.6, 1.95)
    cam.rotation_euler = (Vector((0, 0, 1.3)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    cam.data.lens = 55
    key = bpy.data.objects.new("Key", bpy.data.lights.new("Key", "SUN"))
    key.data.energy = 3.0
    key.data.angle = math.radians(4)
    key.rotation_euler = (math.radians(50), math.radians(-10), math.radians(-35))
    rim = bpy.data.objects.new("Rim", bpy.data.lights.new("Rim", "SUN"))
    rim.data.energy = 1.5
    rim.data.color = (0.85, 0.9, 1.0)
    rim.rotation_euler = (math.radians(-65), math.radians(0), math.radians(-20))
    for light in (key, rim):
        scene.collection.objects.link(light)
    bpy.ops.mesh.primitive_plane_add(size=12, location=(0, 0, -0.05))
    ground = bpy.context.active_object
    ground.name = "Ground"
    ground.data.materials.append(material("Ground", (0.1, 0.11, 0.09), 0.9))
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    world.color = (0.05, 0.06, 0.08)
    if world.use_nodes and world.node_tree and "Background" in world.node_tree.nodes:
        world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.05, 0.06, 0.08, 1)
        world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    if args.transparent:
        bpy.data.objects.remove(ground)
        scene.render.film_transparent = True
    r = scene.render
    r.resolution_x = r.resolution_y = args.resolution
    r.resolution_percentage = 100
    if args.engine == "eevee":
        r.engine = pelt.compat.EEVEE
        scene.eevee.taa_render_samples = args.samples
        scene.eevee.shadow_resolution_scale = 0.5
        world.probe_resolution = "128"   # the world is one colour: a small probe holds it, and saves ~2 s a frame
    else:
        r.engine = "CYCLES"
        scene.cycles.samples = args.samples
        scene.cycles.device = "CPU"
    r.image_settings.file_format = "PNG"
    r.use_motion_blur = args.motion_blur


# What the demo's pictures add to the stage and the default coat, to show the sheen as the white paper's
# bear does, across the head and body as it turns. Kajiya-Kay's highlight lies where the hair is square
# to the half vector; hair standing near the normal (the preset's 22 degrees) puts it at the silhouette
# and under the belly, where the skin is lit and seen only edge-on. Hair laid flatter along the body
# and a higher key bring it across the chest and face.
SHEEN_TILT = 45.0                 # degrees from the normal: the mean of the coat's per-hair tilt
SHEEN_KEY = (25.0, 0.0, -20.0)    # the key sun's rotation in degrees: 65 degrees up, from the front right


def raise_key():
    import bpy
    bpy.data.objects["Key"].rotation_euler = tuple(math.radians(a) for a in SHEEN_KEY)


def comb_flatter(pelt, fur):
    fur.pelt.tilt.mean = math.radians(SHEEN_TILT)
    pelt.addon.live.flush()   # the textures and the coat follow at once (no timers in a background script)


def main(argv=None):
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    args = parse(argv)
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    if "bpy" not in sys.modules:
        os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="pelt-demo-user-"))
    import bpy
    start = time.perf_counter()
    pelt = load_pelt(out)
    bpy.ops.wm.read_homefile(use_empty=True)
    stage(args, pelt)
    if not args.as_measured:
        raise_key()
    bear, rig = build_bear()
    animate_head(rig, args.frames, stop_half_way=args.motion)
    scene = bpy.context.scene
    scene.frame_set(1)
    if not args.no_fur:
        for obj in bpy.context.selected_objects:   # Add Fur grows fur on every selected mesh: the bear only
            obj.select_set(False)
        bpy.context.view_layer.objects.active = bear
        bear.select_set(True)
        kw = {"preset": args.preset}
        if args.shells:
            kw.update(shells=args.shells, auto_shells=False)
        result = bpy.ops.pelt.add_fur(**kw)
        if result != {"FINISHED"}:
            print("demo: Pelt could not add fur", file=sys.stderr)
            return 1
        fur = bpy.data.objects["Bear Fur"]
        fur.visible_shadow = False   # fur shadows cost minutes on a software renderer
        if not args.as_measured:
            comb_flatter(pelt, fur)
        if args.motion:
            fur.pelt.motion_inertia, fur.pelt.motion_spring, fur.pelt.motion_damping = 1.0, 1.5, 0.25
            bpy.ops.wm.save_as_mainfile(filepath=str(out / "bear.blend"))   # the bake is packed into the saved file
            bpy.context.view_layer.objects.active = fur
            if bpy.ops.pelt.bake_motion() != {"FINISHED"}:
                print("demo: Pelt could not bake the motion", file=sys.stderr)
                return 1
    print(f"demo: scene built in {time.perf_counter() - start:.1f} s ({len(bear.data.vertices)} skin vertices)", flush=True)
    stills = [1] if args.frames <= 0 else list(range(1, args.frames + 1))
    for i, frame in enumerate(stills, 1):
        scene.frame_set(frame)
        name = "bear.png" if args.frames <= 0 else f"bear_{frame:04d}.png"
        scene.render.filepath = str(out / name)
        t = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        print(f"demo: frame {i}/{len(stills)} -> {out / name} ({time.perf_counter() - t:.1f} s)", flush=True)
    if args.motion and args.frames > 0:
        strip = out / "bear_motion_strip.png"
        write_strip([out / f"bear_{f:04d}.png" for f in strip_frames(args.frames)], strip)
        print(f"demo: strip of frames {strip_frames(args.frames)} -> {strip}", flush=True)
    scene.frame_set(1)
    bpy.ops.wm.save_as_mainfile(filepath=str(out / "bear.blend"), compress=True)
    print(f"demo: saved {out / 'bear.blend'}; total {time.perf_counter() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    code = main()
    if code:
        sys.exit(code)
