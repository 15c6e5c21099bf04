"""Bake for glTF: the exported file is still fur when Blender's own importer reads it back, without Pelt."""

import json
import struct
import subprocess
import sys

import numpy as np
import pytest

from devtools import metrics
from devtools.scenes import bare_stage, render_image, skin_sphere

pytestmark = pytest.mark.usefixtures("blender")

IMPORT_AND_RENDER = """
import os, sys, tempfile
os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp()   # a user folder where Pelt was never installed
import bpy
import addon_utils
bpy.ops.wm.open_mainfile(filepath=sys.argv[1], load_ui=False)
assert not hasattr(bpy.types, "PELT_OT_add_fur")
addon_utils.enable("io_scene_gltf2", default_set=True)
assert bpy.ops.import_scene.gltf(filepath=sys.argv[2]) == {"FINISHED"}
bpy.data.objects["Sphere Fur"].visible_shadow = False      # as the live coat rendered (no fur shadows)
bpy.context.scene.render.filepath = sys.argv[3]
bpy.ops.render.render(write_still=True)
"""


def glb_json(path):
    data = path.read_bytes()
    length, kind = struct.unpack("<II", data[12:20])
    assert kind == 0x4E4F534A   # "JSON"
    return json.loads(data[20:20 + length])


def furry_sphere(shells, preset="bear"):
    import bpy
    scene, _ = bare_stage(energy=3.0, camera=((0.0, -4.2, 0.0), (90.0, 0.0, 0.0)))
    scene.camera.data.lens = 50
    scene.render.film_transparent = True
    skin = skin_sphere(colour=(0.04, 0.03, 0.02))
    assert bpy.ops.pelt.add_fur(preset=preset, shells=shells, auto_shells=False, resolution=64) == {"FINISHED"}
    return scene, skin, bpy.data.objects["Sphere Fur"]


def export(scene, skin, fur, path):
    import bpy
    for o in bpy.context.selected_objects:
        o.select_set(False)
    bpy.context.view_layer.objects.active = fur
    assert bpy.ops.pelt.bake_to_mesh(export_ready=True) == {"FINISHED"}
    skin.select_set(True)
    fur.select_set(True)
    assert bpy.ops.export_scene.gltf(filepath=str(path), use_selection=True, export_format="GLB") == {"FINISHED"}


def test_export_names_a_texture_for_every_shell_and_blends(tmp_path, blender):
    import bpy
    scene, skin, fur = furry_sphere(shells=8)
    fur.pelt.render_shells = fur.pelt.viewport_shells = 5    # fewer drawn than baked: one image each
    export(scene, skin, fur, tmp_path / "fur.glb")
    js = glb_json(tmp_path / "fur.glb")
    fur_mats = [m for m in js["materials"] if m["name"].startswith("Pelt Sphere Fur Export")]
    assert len(fur_mats) == 5 + 1                            # five shells and the fins
    for m in fur_mats:
        assert m["alphaMode"] == "BLEND"
        assert "baseColorTexture" in m["pbrMetallicRoughness"], m["name"]
    textures = {m["pbrMetallicRoughness"]["baseColorTexture"]["index"] for m in fur_mats}
    assert len(textures) == 6                                # one image per shell, one for the fins
    # primitives bottom shell first, fins last: the order an engine blends them in
    names = [js["materials"][p["material"]]["name"] for mesh in js["meshes"] for p in mesh["primitives"]
             if js["materials"][p["material"]]["name"].startswith("Pelt")]
    assert names == [f"Pelt Sphere Fur Export Shell {j}" for j in range(5)] + ["Pelt Sphere Fur Export Fin"]
    # slot j is the j-th shell from the skin (its faces sit further out), the fins last
    me = fur.data
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    radius = np.linalg.norm(co.reshape(-1, 3), axis=1)
    start = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_start", start)
    slot = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", slot)
    loops = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", loops)
    face_radius = radius[loops[start]]
    shells = [face_radius[slot == j].mean() for j in range(5)]
    assert (np.diff(shells) > 0).all(), shells
    assert (slot == 5).sum() == len(bpy.data.objects["Sphere"].data.edges)   # a fin on every edge
    # the baked object holds exactly what it draws (and the lookup texture, for an engine's sheen)
    held = {(type(x).__name__, x.name) for x in blender.addon.coat.owners.owned(fur)}
    assert held == ({("Material", m["name"]) for m in fur_mats} | {("Image", m["name"]) for m in fur_mats}
                    | {("Image", "Pelt Sphere Fur LUT")})
    assert not [m for m in bpy.data.materials if m.name.startswith("Pelt Sphere Fur Shells")]   # live ones gone
    assert not [i for i in bpy.data.images if i.name.startswith("Pelt Sphere Fur Shells")]


@pytest.mark.render
def test_reimported_export_is_still_fur(tmp_path, blender):
    # Live coat against its glTF, re-imported by Blender's importer in a Blender without Pelt (EEVEE,
    # 64 px, 8 samples, linear light): silhouette IoU >= 0.9, coverage where the coat is see-through
    # within 30 %, and the fur's mean colour within 15 % (the sheen is exported as its average).
    import bpy
    scene, skin, fur = furry_sphere(shells=8)
    live = render_image(scene, size=64, samples=8, linear=True, shadows=False)   # (saved with it: the import renders alike)
    export(scene, skin, fur, tmp_path / "fur.glb")
    for o in (skin, fur):
        bpy.data.objects.remove(o)
    bpy.data.orphans_purge(do_recursive=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "stage.blend"))   # camera, sun, render settings
    out = tmp_path / "imported.exr"
    scene.render.image_settings.file_format = "OPEN_EXR"
    bpy.ops.wm.save_mainfile()
    r = subprocess.run([sys.executable, "-c", IMPORT_AND_RENDER, str(tmp_path / "stage.blend"), str(tmp_path / "fur.glb"), str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    im = bpy.data.images.load(str(out))
    px = np.empty(64 * 64 * 4, np.float32)
    im.pixels.foreach_get(px)
    back = px.reshape(64, 64, 4)
    iou = metrics.iou(live[..., 3] > 0.5, back[..., 3] > 0.5)
    see_through = (live[..., 3] > 0.02) & (live[..., 3] < 0.95)
    cover = back[..., 3][see_through].sum() / live[..., 3][see_through].sum()
    fur_px = (live[..., 3] > 0.5) & (back[..., 3] > 0.5)
    colour = metrics.masked_mean(back, fur_px) / metrics.masked_mean(live, fur_px)
    print(f"glTF against live: IoU {iou:.3f}, see-through coverage {cover:.3f} ({see_through.sum()} px), "
          f"mean colour {np.round(colour, 3)}")
    assert iou >= 0.9
    assert see_through.sum() > 50
    assert cover == pytest.approx(1.0, abs=0.30)
    assert np.all(np.abs(colour - 1.0) < 0.15), colour


def test_export_operator_writes_glb_and_lut_and_leaves_the_scene(tmp_path, blender):
    import bpy
    from devtools.scenes import datablock_names
    scene, skin, fur = furry_sphere(shells=6)
    before = datablock_names()
    bpy.context.view_layer.objects.active = fur
    assert bpy.ops.pelt.export_gltf(filepath=str(tmp_path / "coat.glb")) == {"FINISHED"}
    assert datablock_names() == before                           # no copy, image or material left behind
    assert fur.modifiers.get("Pelt") is not None and fur.pelt.is_fur   # the live coat is still live
    js = glb_json(tmp_path / "coat.glb")
    assert {n["name"] for n in js["nodes"]} >= {"Sphere", "Sphere Fur"}
    prim = next(p for m in js["meshes"] for p in m["primitives"] if js["materials"][p["material"]]["name"].endswith("Shell 0"))
    assert "_HAIR_TANGENT" in prim["attributes"]                   # the hair direction, for an engine's sheen
    assert js["materials"][prim["material"]]["extras"]["pelt_sheen_strength"] == pytest.approx(fur.pelt.sheen_strength)
    from PIL import Image                                        # an independent reader
    lut = np.asarray(Image.open(tmp_path / "coat_lut.png"), np.float32)[::-1] / 255.0   # PNG rows run top down
    s = fur.pelt.lut.size
    ours = np.empty(s[0] * s[1] * 4, np.float32)
    fur.pelt.lut.pixels.foreach_get(ours)
    np.testing.assert_allclose(lut, ours.reshape(s[1], s[0], 4), atol=0.6 / 255)


def test_export_writes_the_skin_normals_and_the_hair_direction_of_every_vertex(tmp_path, blender):
    # Every exported vertex, shells and fins: its normal is the skin's (the live materials shade every
    # card with it, so fins do not flash), its _HAIR_TANGENT the coat's hair direction, both as the
    # live coat has them at that point.
    import bpy
    from devtools.glb import from_gltf_axes, glb_accessor, read_glb
    from devtools.scenes import attribute, evaluated, positions
    scene, skin, fur = furry_sphere(shells=4)
    fur.pelt.lean = 0.5                                      # a combed coat: the tangent leans off the normal
    blender.addon.coat.sync.geometry(fur)
    live = evaluated(fur)
    where = {tuple(p): i for i, p in enumerate(np.round(positions(live), 4))}
    normal, tangent = attribute(live, "pelt_base_normal"), attribute(live, "pelt_tangent")
    normal = normal / np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.median(np.sum(normal * tangent, axis=1)) < 0.95
    blender.addon.coat.baking.export_gltf(bpy.context, fur, str(tmp_path / "coat.glb"))
    js, blob = read_glb(tmp_path / "coat.glb")
    mesh = js["meshes"][next(n["mesh"] for n in js["nodes"] if n["name"] == fur.name)]
    seen = 0
    for prim in mesh["primitives"]:
        a = prim["attributes"]
        pos, nor, tan = (from_gltf_axes(glb_accessor(js, blob, a[k])) for k in ("POSITION", "NORMAL", "_HAIR_TANGENT"))
        index = np.array([where[tuple(p)] for p in np.round(pos, 4)])
        # (Blender stores custom normals relative to each corner's own normal space, coarsest on fin
        # cards, whose custom normal lies 90 degrees from their face's: up to 0.012 seen, under a degree)
        np.testing.assert_allclose(nor, normal[index], atol=0.02)
        np.testing.assert_allclose(tan, tangent[index], atol=2e-3)
        seen += len(pos)
    assert seen > 4 * len(skin.data.vertices)


def test_export_of_fewer_shells_than_slices_gives_each_its_share_of_the_coat(tmp_path, blender):
    # 3 of 8 slices drawn: each exported image's alpha is its slice's coverage with that shell's weight
    # and fill (furgen.shells), 1 - (1 - a)^min(w, 1) (1 - union)^fill, the live material's formula
    import bpy
    furgen = blender.furgen
    from furgen import export as X
    scene, skin, fur = furry_sphere(shells=8)
    fur.pelt.render_shells = fur.pelt.viewport_shells = 3
    s = fur.pelt
    groups = [blender.addon.arrays.pixels(r.image) for r in s.shell_images]
    colour = blender.addon.arrays.pixels(s.color_image)
    depths = np.array(__import__("json").loads(s.slice_depths))
    order = furgen.draw_order(8)[:3]
    weights = dict(zip(order, furgen.shell_weights(3, 3, 8)))
    fills = dict(zip(order, furgen.shell_fills(3, 3, 8, depths)))
    bpy.context.view_layer.objects.active = fur
    mesh, stats = blender.addon.coat.baking.bake_to_mesh(bpy.context, fur, export_ready=True)
    assert len(stats["shell_images"]) == 3
    for image, k in zip(stats["shell_images"], sorted(order)):
        a = groups[k // 4][..., k % 4]
        expected = X.shell_texture(a, colour[..., 3], colour[..., 0], weight=weights[k], fill=fills[k], height=(k + 1) / 8,
                                   slices=8, root=(0, 0, 0), tip=(1, 1, 1), self_shadow=0.5)[..., 3]
        got = blender.addon.arrays.pixels(image)[..., 3]
        np.testing.assert_allclose(got, expected, atol=1.0 / 255 + 1e-6)
        assert weights[k] > 1.0 and expected.mean() > a.mean()     # each stands for more than its own slice


def test_export_refuses_a_coat_without_textures_and_changes_nothing(blender):
    import bpy
    from devtools.scenes import datablock_names
    scene, skin, fur = furry_sphere(shells=4)
    fur.pelt.color_image = None                                  # as if its textures were lost
    before = datablock_names()
    bpy.context.view_layer.objects.active = fur
    with pytest.raises(RuntimeError, match="no baked textures to export"):   # reported as an error
        bpy.ops.pelt.bake_to_mesh(export_ready=True)
    assert datablock_names() == before and fur.pelt.is_fur
