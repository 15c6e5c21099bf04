"""What a coat baked for glTF costs an engine: textures, texture bytes, draw calls and file size.

    .venv/bin/python -m benchmarks.gltf_export [--resolution PX] [--out DIR]

The demo's bear (its Auto shell count at the demo's 480 px) and the sphere of
tests/test_export.py (bear preset, 8 shells, 64-texel slices), each baked with Bake Fur to Mesh (For
Export) and written by Blender's glTF exporter (GLB, selection only). Writes DIR/gltf_export.md.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import tempfile
from pathlib import Path

from devtools.results import Report, command_line  # noqa: E402
from devtools.blender import demo_file, install  # noqa: E402  (sets the user folder before bpy)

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
    return (f"{len(fur.data.vertices):,}", f"{len(s.shell_materials)} of {slices} + fins", len(js.get("textures", [])),
            f"{raw / 2**20:.2f} MiB", f"{raw * 4 / 3 / 2**20:.2f} MiB", prims, f"{len(data) / 2**20:.2f} MiB")


REPORT = None   # this run's report (main makes it)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", type=int, default=480)
    ap.add_argument("--out", type=Path, default=None, help="where the report goes (default benchmarks/results)")
    args = ap.parse_args(argv)
    global REPORT
    REPORT = Report("gltf_export", command_line("benchmarks.gltf_export", argv if argv is not None else sys.argv[1:]), args.out)
    install()
    bpy.ops.wm.open_mainfile(filepath=demo_file("--resolution", str(args.resolution), "--samples", "1"), load_ui=False)
    fur = bpy.data.objects["Bear Fur"]
    rows = [(f"demo bear, {fur.pelt.resolution}-texel slices, Auto at {args.resolution} px", *export(fur))]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    import addon_utils
    addon_utils.enable("bl_ext.user_default.pelt", default_set=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16)
    bpy.ops.object.shade_smooth()
    assert bpy.ops.pelt.add_fur(preset="bear", shells=8, auto_shells=False, resolution=64) == {"FINISHED"}
    rows.append(("test sphere, bear preset, 64-texel slices", *export(bpy.data.objects["Sphere Fur"])))
    REPORT.table(["coat", "vertices", "shells drawn", "textures", "RGBA8 texels", "with mip maps", "draw calls", ".glb"], rows)
    REPORT.line("Draw calls count the fur's materials × primitives (one primitive a material), not the surface's; "
                "the .glb holds its images PNG-compressed.")
    REPORT.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
