"""What a coat baked for glTF costs an engine: textures, texture bytes, draw calls and file size.

    python benchmarks/gltf_export.py [--resolution PX]

The demo's bear (its Auto shell count at the demo's 480 px) and the sphere of
tests/test_export.py (bear preset, 8 shells, 64-texel slices), each baked with Bake Fur to Mesh (For
Export) and written by Blender's glTF exporter (GLB, selection only).
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.common import demo_file, install  # noqa: E402  (sets the user folder before bpy)

import bpy  # noqa: E402


def export(fur, extra=()):
    import addon_utils
    addon_utils.enable("io_scene_gltf2", default_set=True)
    for o in bpy.context.selected_objects:
        o.select_set(False)
    bpy.context.view_layer.objects.active = fur
    slices = fur.pelt.slices
    assert bpy.ops.pelt.bake_to_mesh(export_ready=True) == {"FINISHED"}
    fur.select_set(True)
    path = Path(tempfile.mkdtemp()) / "fur.glb"
    assert bpy.ops.export_scene.gltf(filepath=str(path), use_selection=True, export_format="GLB") == {"FINISHED"}
    data = path.read_bytes()
    length = struct.unpack("<I", data[12:16])[0]
    js = json.loads(data[20:20 + length])
    prims = sum(len(m["primitives"]) for m in js["meshes"])
    s = fur.pelt
    images = [r.image for r in s.shell_images] + ([s.fin_image] if s.fin_image else [])
    raw = sum(im.size[0] * im.size[1] * 4 for im in images)
    return (f"{len(fur.data.vertices):,} vertices, {len(s.shell_materials)} of {slices} slices drawn + fins: "
            f"{len(js.get('textures', []))} textures, {raw / 2**20:.2f} MiB of RGBA8 texels "
            f"({raw * 4 / 3 / 2**20:.2f} MiB with mip maps on a GPU), {prims} draw calls "
            f"(materials x primitives), {len(data) / 2**20:.2f} MiB .glb (PNG-compressed)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", type=int, default=480)
    args = ap.parse_args(argv)
    install()
    bpy.ops.wm.open_mainfile(filepath=demo_file("--resolution", str(args.resolution), "--samples", "1"), load_ui=False)
    fur = bpy.data.objects["Bear Fur"]
    print(f"demo bear ({fur.pelt.resolution}-texel slices): {export(fur)}", flush=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    import addon_utils
    addon_utils.enable("bl_ext.user_default.pelt", default_set=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16)
    bpy.ops.object.shade_smooth()
    assert bpy.ops.pelt.add_fur(preset="bear", shells=8, auto_shells=False, resolution=64) == {"FINISHED"}
    print(f"test sphere (64-texel slices): {export(bpy.data.objects['Sphere Fur'])}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
