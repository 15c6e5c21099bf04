"""Fur shadows (None / Proxy / Full) and camera culling: what each makes, what it costs the picture, and
that remove, bake and export know about the proxy."""

import math

import numpy as np
import pytest

from devtools.scenes import activate, attribute, bare_stage, datablock_names, evaluated, positions, render_image, skin_sphere

O = LIFE = BK = None   # the installed extension's coat modules


@pytest.fixture(autouse=True)
def bound(blender):
    global O, LIFE, BK
    O, LIFE, BK = blender.addon.coat.owners, blender.addon.coat.life, blender.addon.coat.baking
    return blender


def furry(height=0.08, **kw):
    import bpy
    s = skin_sphere(24, 12, colour=(0.05, 0.035, 0.02))
    activate(s)
    kw.setdefault("preset", "velvet")
    kw.setdefault("resolution", 32)
    assert bpy.ops.pelt.add_fur(height=height, **kw) == {"FINISHED"}
    return s, O.coat_of(s)


def proxy_mesh(fur):
    """The proxy as renders see it (it is not drawn, so not evaluated, in viewports)."""
    proxy = fur.pelt.shadow_proxy
    proxy.hide_viewport = False
    try:
        me = evaluated(proxy)
        return positions(me).copy(), me
    finally:
        proxy.hide_viewport = True


def test_proxy_is_one_inside_out_shell_at_half_height_seen_by_shadows_only():
    s, fur = furry(height=0.2)
    assert fur.pelt.fur_shadows == "PROXY" and not fur.visible_shadow
    proxy = fur.pelt.shadow_proxy
    assert proxy.name == "Sphere Fur Shadow" and proxy.parent == s
    assert proxy.visible_shadow and not any(getattr(proxy, f"visible_{r}") for r in ("camera", "diffuse", "glossy", "transmission"))
    assert proxy.hide_viewport and not proxy.hide_render
    co, me = proxy_mesh(fur)
    assert len(co) == len(s.data.vertices)
    assert np.allclose(np.linalg.norm(co, axis=1), 1.0 + 0.5 * 0.2, atol=2e-3)
    normals = np.array([p.normal[:] for p in me.polygons])
    centres = np.array([p.center[:] for p in me.polygons])
    assert (np.sum(normals * centres, axis=1) < 0).all()   # inside out
    mat = fur.pelt.shadow_material
    assert set(me.materials[p.material_index].name for p in me.polygons) == {mat.name}
    assert mat.use_backface_culling_shadow and mat.use_transparent_shadow
    # it follows the coat's settings and the surface (a child of it: scaled with it in the world)
    fur.pelt.height = 0.4
    s.scale = (2.0, 2.0, 2.0)
    import bpy
    bpy.context.view_layer.update()
    local = proxy_mesh(fur)[0]
    assert np.allclose(np.linalg.norm(local, axis=1), 1.0 + 0.5 * 0.4, atol=2e-3)
    world = local @ np.array(proxy.matrix_world)[:3, :3].T + np.array(proxy.matrix_world)[:3, 3]
    assert np.allclose(np.linalg.norm(world - np.array(s.matrix_world.translation), axis=1), 2.0 * (1.0 + 0.5 * 0.4), atol=4e-3)
    s.data.transform(np.diag([1.5, 1.5, 1.5, 1.0]))          # and the surface's own mesh
    s.data.update()
    assert np.allclose(np.linalg.norm(proxy_mesh(fur)[0], axis=1), 1.5 + 0.5 * 0.4, atol=3e-3)


def test_modes_switch_cleanly_and_remove_leaves_nothing():
    import bpy
    before = datablock_names()
    s, fur = furry()
    for mode, casts in (("FULL", True), ("NONE", False), ("PROXY", False), ("FULL", True)):
        fur.pelt.fur_shadows = mode
        assert fur.visible_shadow == casts
        assert (fur.pelt.shadow_proxy is not None) == (mode == "PROXY")
        names = datablock_names()
        assert ("Sphere Fur Shadow" in names["objects"]) == (mode == "PROXY")
        assert ("Pelt Shadow Proxy" in names["node_groups"]) == (mode == "PROXY")
        assert ("Pelt Sphere Fur Shadow" in names["materials"]) == (mode == "PROXY")
        assert not any(".00" in n for kind in names.values() for n in kind)
    fur.pelt.fur_shadows = "PROXY"
    activate(fur)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    after = datablock_names()
    for kind in ("objects", "materials", "images", "node_groups"):
        assert set(after[kind]) == set(before[kind]) | {"objects": {"Sphere"}, "materials": {"Skin"}}.get(kind, set()), kind
    assert set(after["meshes"]) == set(before["meshes"]) | {"Sphere"}


def test_bake_keeps_the_proxy_as_a_mesh_and_export_leaves_it_alone(tmp_path):
    import bpy
    s, fur = furry()
    t, other = furry()   # a second coat keeps the shared core alive, as in a real scene
    n = len(proxy_mesh(fur)[0])
    path = tmp_path / "coat.glb"
    assert BK.export_gltf(bpy.context, fur, str(path))["glb"] == str(path)
    assert fur.pelt.shadow_proxy is not None and fur.pelt.shadow_proxy.modifiers.get("Pelt Shadow")
    import json, struct
    raw = path.read_bytes()
    (length,) = struct.unpack("<I", raw[12:16])
    nodes = [node.get("name") for node in json.loads(raw[20:20 + length])["nodes"]]
    assert not any("Shadow" in name for name in nodes), nodes
    activate(fur)
    assert bpy.ops.pelt.bake_to_mesh() == {"FINISHED"}
    proxy = fur.pelt.shadow_proxy
    assert proxy is not None and len(proxy.modifiers) == 0 and len(proxy.data.vertices) == n
    assert proxy.data.materials[:] and fur.pelt.shadow_material.users > 0
    # the live coat's proxy still works, and removing it leaves the baked one's
    activate(other)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    assert proxy.name in bpy.data.objects and fur.pelt.shadow_material is not None
    # an export-ready bake has no proxy: glTF has no shadow-only objects
    u, third = furry()
    activate(third)
    assert bpy.ops.pelt.bake_to_mesh(export_ready=True) == {"FINISHED"}
    assert third.pelt.shadow_proxy is None and "Sphere.002 Fur Shadow" not in bpy.data.objects


def _stage(height):
    import bpy
    scene, _ = bare_stage(energy=3.0, sun_rotation=(0.0, -45.0, 0.0), camera=((0.0, -5.5, 1.2), (80.0, 0.0, 0.0)))
    bpy.ops.mesh.primitive_plane_add(size=12, location=(0.0, 0.0, -1.0 - height - 0.01))
    s, fur = furry(height=height)
    fur.pelt.stable_mode = "OFF"
    return scene, s, fur


@pytest.mark.render
@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_proxy_shadows_the_ground_not_the_coat(engine):
    # the proxy's shadow on the ground reaches past the skin's, most of the way to the full coat's
    # (more than half its extra shadowed ground pixels: 68 of 90 seen in EEVEE, 65 of 109 in Cycles), and the
    # coat's lit side looks as it does with no fur shadows: the proxy does not shadow the coat it stands for
    scene, s, fur = _stage(0.35)
    samples = 4 if engine == "EEVEE" else 16
    shots = {}
    for mode in ("NONE", "PROXY", "FULL"):
        fur.pelt.fur_shadows = mode
        shots[mode] = render_image(scene, 64, samples, engine, fur_shadows=True)
    ground = next(o for o in scene.objects if o.name.startswith("Plane"))
    ground.hide_render, scene.render.film_transparent = True, True
    coat = render_image(scene, 64, 1, "CYCLES")[..., 3] > 0.99   # where the sphere and its fur are
    ground.hide_render, scene.render.film_transparent = False, False
    none, proxy, full = shots["NONE"], shots["PROXY"], shots["FULL"]
    assert abs(lum_of(proxy)[coat].mean() / lum_of(none)[coat].mean() - 1.0) < 0.06

    ground_px = ~coat[:28]   # the lower part of the frame (row 0 is the bottom), the ground only: Full's
    # shadow of the coat on itself is not the ground's shadow, and it moves with the coat's shading

    def shadowed(im):
        low = lum_of(im)[:28][ground_px]
        return int((low < 0.4 * np.percentile(low, 95)).sum())

    extra, proxy_extra = shadowed(full) - shadowed(none), shadowed(proxy) - shadowed(none)
    assert extra > 40 and 0.5 * extra < proxy_extra < 1.3 * extra, (shadowed(none), shadowed(proxy), shadowed(full))


def lum_of(im):
    return im[..., :3].mean(axis=2)


def test_camera_culling_keeps_every_face_the_camera_can_see():
    import bpy
    scene = bpy.context.scene
    cam = scene.camera
    cam.location, cam.rotation_euler = (0.0, -6.0, 0.0), (math.radians(90), 0.0, 0.0)
    s, fur = furry(height=0.1, auto_shells=False, shells=4)
    fur.pelt.stable_mode = "OFF"
    full = len(evaluated(fur).vertices)
    fur.pelt.camera_culling = True
    me = evaluated(fur)
    kept = positions(me)[attribute(me, "pelt_height") == 0.0]   # skin-level vertices (shell roots, fin roots)
    assert 0.5 * full < len(me.vertices) < 0.9 * full   # the margin keeps faces up to 30 degrees past edge-on
    # every vertex that faces the camera keeps its fur; what is kept lies in front, up to the margin
    co = positions(evaluated(s))
    view = np.array(cam.location) - co
    facing = np.sum(co * view, axis=1) / np.linalg.norm(view, axis=1) > 0.0
    kept_set = {tuple(np.round(v, 4)) for v in kept}
    assert all(tuple(np.round(v, 4)) in kept_set for v in co[facing])
    margin = math.sin(fur.pelt.cull_margin)
    towards = np.sum(kept * (np.array(cam.location) - kept), axis=1) / np.linalg.norm(np.array(cam.location) - kept, axis=1)
    assert towards.min() > -margin - 0.3   # a kept face's other vertices may sit one face further round
    assert tuple(np.round(co[np.argmax(co[:, 1])], 4)) not in kept_set   # the far pole
    # outside the frame: the camera turned away culls everything
    cam.rotation_euler = (math.radians(-90), 0.0, 0.0)
    assert len(evaluated(fur).vertices) == 0
    # stable topology keeps every face, as the coat must for renders with motion blur
    fur.pelt.stable_mode = "ALWAYS"
    assert len(evaluated(fur).vertices) == full


@pytest.mark.render
def test_camera_culling_leaves_the_picture_as_it_was():
    scene, s, fur = _stage(0.12)
    fur.pelt.fur_shadows = "PROXY"   # the proxy is never culled, so the shadow stays too
    whole = render_image(scene, 64, 16, "CYCLES", fur_shadows=True)
    n = len(evaluated(fur).vertices)
    fur.pelt.camera_culling = True
    assert len(evaluated(fur).vertices) < 0.9 * n
    culled = render_image(scene, 64, 16, "CYCLES", fur_shadows=True)
    diff = np.abs(culled[..., :3] - whole[..., :3])
    assert diff.mean() < 0.01 and np.percentile(diff.max(axis=2), 99) < 0.15


def test_files_from_before_fur_shadows_keep_their_look(tmp_path):
    import bpy
    s, old = furry()
    new = LIFE.create(bpy.context, skin_sphere(8, 4), preset="velvet", overrides={"resolution": 32})   # the Python API's defaults
    old.pelt.fur_shadows = "FULL"           # what every coat was: every shell casting
    old.pelt.property_unset("fur_shadows")  # ... with no such setting saved
    path, names = tmp_path / "coats.blend", (old.name, new.name)
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    old, new = (bpy.data.objects[n] for n in names)
    assert old.pelt.fur_shadows == "FULL" and old.visible_shadow and old.pelt.shadow_proxy is None
    assert new.pelt.fur_shadows == "PROXY" and not new.visible_shadow and new.pelt.shadow_proxy is not None
