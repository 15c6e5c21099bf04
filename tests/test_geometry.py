"""Shells and fins as live geometry: shape, attributes, per-area control, extremes, hygiene."""

import math

import numpy as np
import pytest

from helpers import activate, attribute, datablock_names, evaluated, mesh_object, positions, sphere

pytestmark = pytest.mark.usefixtures("blender")

A = None  # attribute names, bound per test from the installed extension


@pytest.fixture(autouse=True)
def names(blender):
    global A
    A = blender.shaders.attributes
    return A


def no_camera():
    import bpy
    for o in list(bpy.data.objects):
        if o.type in ("CAMERA", "MESH"):
            bpy.data.objects.remove(o)
    bpy.context.scene.camera = None


def add_fur(obj, **kw):
    import bpy
    activate(obj)
    kw.setdefault("preset", "velvet")
    kw.setdefault("resolution", 32)
    return bpy.ops.pelt.add_fur(**kw)


def coat(obj):
    import bpy
    return bpy.data.objects[f"{obj.name} Fur"]


def shells_of(me):
    kind_pt = attribute(me, A.SHELL_COUNT) > 0
    return kind_pt


def test_shells_sit_at_exact_heights_along_normals():
    no_camera()
    s = sphere(12, 6)
    assert add_fur(s, shells=8, auto_shells=False, height=0.1) == {"FINISHED"}
    fur = coat(s)
    me = evaluated(fur)
    base = evaluated(s)
    V = len(base.vertices)
    n = np.empty(V * 3, np.float32)
    base.vertex_normals.foreach_get("vector", n)
    n = n.reshape(-1, 3)
    p0 = positions(base)
    is_shell = shells_of(me)
    shell_pos = positions(me)[is_shell].reshape(8, V, 3)
    k = attribute(me, A.SHELL)[is_shell].reshape(8, V)
    assert (k == np.arange(8)[:, None]).all()
    for i in range(8):
        np.testing.assert_allclose(shell_pos[i], p0 + n * 0.1 * (i + 1) / 8, atol=2e-6)
    h = attribute(me, A.HEIGHT)[is_shell].reshape(8, V)
    np.testing.assert_array_equal(h[:, 0], (np.arange(8) + 1) / np.float32(8))
    kind = attribute(me, A.KIND)
    # documented counts: S copies of the skin and, without a camera, a quad on every edge; fins share
    # their vertices as the skin does, so they add each skin vertex and its lifted copy
    assert len(me.vertices) == 8 * V + 2 * V
    assert (kind == A.KIND_SHELL).sum() == 8 * len(base.polygons)
    assert (kind == A.KIND_FIN).sum() == len(base.edges)
    for name in (A.TANGENT, A.BASE_NORMAL, A.UV, A.DENSITY):
        assert name in me.attributes
    # each shell wears the material of the image holding its slice (four slices an image), fins the fin's
    index = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", index)
    material = np.array([m.name if m else "" for m in me.materials])[index]
    F = len(base.polygons)
    shell_faces = np.flatnonzero(kind == A.KIND_SHELL)
    fin_faces = np.flatnonzero(kind == A.KIND_FIN)
    shell_of_face = (shell_faces - shell_faces[0]) // F if shell_faces[0] > fin_faces.max() else shell_faces // F
    for k in range(8):
        names = set(material[shell_faces[shell_of_face == k]])
        assert names == {f"Pelt {fur.name} Shells {k // 4}"}, (k, names)
    assert set(material[fin_faces]) == {f"Pelt {fur.name} Fin"}
    assert not any(name.startswith("pelt_v") or name == "pelt_length" for name in me.attributes.keys())


def test_fins_stand_on_edges_with_uvs_along_them():
    no_camera()
    s = sphere(8, 4)
    add_fur(s, shells=2, auto_shells=False, height=0.2)
    me = evaluated(coat(s))
    kind = attribute(me, A.KIND)
    uv = attribute(me, A.UV).reshape(-1, 2)
    loops = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", loops)
    h = attribute(me, A.HEIGHT)
    fin_faces = np.flatnonzero(kind == A.KIND_FIN)
    starts = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_start", starts)
    corners = starts[fin_faces][:, None] + np.arange(4)
    v = uv[corners, 1]
    np.testing.assert_allclose(np.sort(v, axis=1), [[0, 0, 1, 1]] * len(fin_faces), atol=1e-6)
    np.testing.assert_allclose(h[loops[corners]], v, atol=1e-6)   # height runs up the fin, 0 to 1
    # u runs along the edge at the texture's scale: its span is edge length / tile size
    pos = positions(me)
    bottom = pos[loops[corners]][np.isclose(v, 0)].reshape(-1, 2, 3)
    span = np.ptp(uv[corners, 0], axis=1)
    tile = coat(s).pelt.tile_size
    np.testing.assert_allclose(span, np.linalg.norm(bottom[:, 0] - bottom[:, 1], axis=1) / tile, rtol=1e-4)


def test_follows_deformation_without_handlers():
    import bpy
    no_camera()
    s = sphere(12, 6)
    add_fur(s, shells=4, auto_shells=False)
    s.shape_key_add(name="Basis")
    key = s.shape_key_add(name="Stretch")
    co = np.empty(len(s.data.vertices) * 3, np.float32)
    s.data.vertices.foreach_get("co", co)
    key.data.foreach_set("co", co * 1.5)
    key.value = 0.0
    key.keyframe_insert("value", frame=1)
    key.value = 1.0
    key.keyframe_insert("value", frame=10)
    frame_handlers = [h for h in bpy.app.handlers.frame_change_pre[:] + bpy.app.handlers.frame_change_post[:]
                      if "pelt" in getattr(h, "__module__", "")]
    assert frame_handlers == []
    bpy.context.scene.frame_set(1)
    a = positions(evaluated(coat(s))).copy()
    bpy.context.scene.frame_set(10)
    b = positions(evaluated(coat(s)))
    assert np.linalg.norm(b, axis=1).max() > 1.4 and np.linalg.norm(a, axis=1).max() < 1.2
    # the coat follows an object transform too: it is parented to its surface
    s.location = (3, 0, 0)
    bpy.context.view_layer.update()
    assert coat(s).matrix_world.translation.x == pytest.approx(3)


@pytest.mark.parametrize("control", ["Density Mask", "Length Map"])
def test_zero_mask_makes_no_geometry(control):
    no_camera()
    s = sphere(16, 8)
    group = s.vertex_groups.new(name="grow")
    upper = [v.index for v in s.data.vertices if v.co.z > 0.01]
    group.add(upper, 1.0, "REPLACE")
    add_fur(s, shells=4, auto_shells=False, fins=False)
    fur = coat(s)
    full = len(evaluated(fur).vertices)
    if control == "Density Mask":
        fur.pelt.density_mask = "grow"
    else:
        fur.pelt.length_map = "grow"
    me = evaluated(fur)
    assert 0 < len(me.vertices) < 0.7 * full
    # no geometry at all below the equator: no face of the coat lies wholly where nothing grows
    pos = positions(me)
    assert pos[:, 2].min() > -0.25
    fur.pelt.density_mask = fur.pelt.length_map = "missing attribute"
    assert len(evaluated(fur).vertices) == full   # a name that does not exist means "grow everywhere"


def test_uvs_carry_over_scaled_to_tiles():
    no_camera()
    s = sphere(16, 8)
    add_fur(s, shells=2, auto_shells=False, fins=False)
    fur = coat(s)
    me = evaluated(fur)
    base_uv = np.empty(len(s.data.loops) * 2, np.float32)
    s.data.uv_layers.active.data.foreach_get("uv", base_uv)
    uv = attribute(me, A.UV).reshape(2, -1, 2)
    np.testing.assert_allclose(uv[1], base_uv.reshape(-1, 2) * fur.pelt.uv_scale, rtol=1e-5, atol=1e-5)
    assert fur.pelt.uv_scale > 1.0


def test_auto_shell_count_follows_camera_distance():
    import bpy
    s = sphere(16, 8)
    cam = bpy.context.scene.camera
    add_fur(s, auto_shells=True, height=0.1)
    fur = coat(s)
    fur.pelt.min_shells, fur.pelt.max_shells = 2, 48
    drv = fur.animation_data.drivers[0].driver
    assert drv.is_simple_expression and drv.is_valid

    def count(distance):
        cam.location = (0, -distance, 0)
        cam.rotation_euler = (math.pi / 2, 0, 0)
        me = evaluated(fur)
        return int(attribute(me, A.SHELL_COUNT).max())

    near, far, very_far = count(1.6), count(8), count(400)
    assert near > far > very_far and very_far == 2 and near <= 48
    # about one shell per pixel of projected fur height
    scene = bpy.context.scene
    focal = cam.data.lens / cam.data.sensor_width * scene.render.resolution_x * scene.render.resolution_percentage / 100
    assert far == math.ceil(0.1 * focal / (8 - 1.0 - 1e-6)) or abs(far - 0.1 * focal / 7) <= 1


def test_fins_only_near_silhouette_with_a_camera():
    import bpy
    s = sphere(24, 12)
    cam = bpy.context.scene.camera
    cam.location = (0, -6, 0)
    cam.rotation_euler = (math.pi / 2, 0, 0)
    add_fur(s, shells=2, auto_shells=False)
    fur = coat(s)
    me = evaluated(fur)
    fins = (attribute(me, A.KIND) == A.KIND_FIN).sum()
    edges = len(s.data.edges)
    assert 0 < fins < 0.6 * edges
    # fins stand where the skin turns edge-on: base normals of fin vertices are near perpendicular to the view
    on_fin = attribute(me, A.SHELL_COUNT) == 0
    assert 0 < on_fin.sum() <= 4 * fins and set(np.unique(attribute(me, A.HEIGHT)[on_fin])) == {0.0, 1.0}
    view = positions(me)[on_fin] - np.array(cam.location)
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    facing = np.abs((attribute(me, A.BASE_NORMAL)[on_fin] * view).sum(1))
    assert np.quantile(facing, 0.9) < 0.5   # edge-on to the camera, within the margin
    fur.pelt.silhouette_fins = False
    assert (attribute(evaluated(fur), A.KIND) == A.KIND_FIN).sum() == edges
    fur.pelt.fins = False
    assert (attribute(evaluated(fur), A.KIND) == A.KIND_FIN).sum() == 0


def _weird_meshes():
    quad = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    return {
        "zero-area faces": (quad + [(2, 0, 0)], [(0, 1, 2, 3), (1, 4, 4), (1, 1, 1)], ()),
        "duplicate vertices": (quad + quad, [(0, 1, 2, 3), (4, 5, 6, 7)], ()),
        "non-manifold edge": (quad + [(0, 0, 1), (1, 0, 1), (0, 0, -1)], [(0, 1, 2, 3), (0, 1, 5, 4), (0, 1, 6)], ()),
        "loose vertices and edges": (quad + [(5, 5, 5), (6, 6, 6), (7, 7, 7)], [(0, 1, 2, 3)], [(5, 6)]),
        "n-gon": ([(math.cos(a), math.sin(a), 0) for a in np.linspace(0, 2 * math.pi, 9)[:-1]], [tuple(range(8))], ()),
    }


@pytest.mark.parametrize("case", list(_weird_meshes()) + ["flipped normals", "negative scale", "scale 1e-3",
                                                          "scale 1e3", "height 0", "1 shell", "256 shells"])
def test_extremes_give_finite_geometry(case):
    import bpy
    no_camera()
    if case in _weird_meshes():
        verts, faces, edges = _weird_meshes()[case]
        obj = mesh_object("Weird", verts, faces, edges)
    else:
        obj = sphere(8, 4, name="Weird")
    kw = dict(shells=4, auto_shells=False, height=0.1)
    if case == "flipped normals":
        obj.data.flip_normals()
    elif case == "negative scale":
        obj.scale = (-1, 1, 1)
    elif case == "scale 1e-3":
        obj.scale = (1e-3,) * 3
    elif case == "scale 1e3":
        obj.scale = (1e3,) * 3
    elif case == "height 0":
        kw["shells"] = 3
    elif case == "1 shell":
        kw["shells"] = 1
    elif case == "256 shells":
        kw["shells"] = 256
    bpy.context.view_layer.update()
    result = add_fur(obj, **kw)
    assert result == {"FINISHED"}
    if case == "height 0":
        coat(obj).pelt.height = 0.0   # the operator reads 0 as "the preset's height"
    me = evaluated(coat(obj))
    pos = positions(me)
    assert len(pos) > 0 and np.isfinite(pos).all()
    for name in (A.HEIGHT, A.TANGENT, A.BASE_NORMAL, A.UV):
        assert np.isfinite(attribute(me, name)).all(), name
    if case in ("1 shell", "256 shells"):
        assert int(attribute(me, A.SHELL_COUNT).max()) == kw["shells"]
    if case == "height 0":
        shell = attribute(me, A.SHELL_COUNT) > 0
        np.testing.assert_allclose(pos[shell].reshape(3, -1, 3), np.broadcast_to(positions(evaluated(obj)), (3, len(obj.data.vertices), 3)), atol=1e-7)
    if case == "loose vertices and edges":
        assert (attribute(me, A.KIND) == A.KIND_SHELL).sum() == 4 and len(pos) == 4 * 4 + 2 * 4


@pytest.mark.parametrize("what", ["camera", "empty mesh", "nothing selected"])
def test_bad_targets_report_and_change_nothing(what):
    import bpy
    if what == "camera":
        activate(bpy.context.scene.camera)
    elif what == "empty mesh":
        activate(mesh_object("Empty", [(0, 0, 0), (1, 0, 0)], [], [(0, 1)]))
    else:
        bpy.context.view_layer.objects.active = None
    before = datablock_names()
    with pytest.raises(RuntimeError, match="mesh|faces|Select"):
        bpy.ops.pelt.add_fur(preset="velvet")
    assert datablock_names() == before


def test_oversized_coat_refused_with_estimate():
    import bpy
    s = sphere(512, 256)   # 130 k vertices: 256 shells make 33 M
    activate(s)
    before = datablock_names()
    with pytest.raises(RuntimeError, match=r"about [\d,]+ vertices"):
        bpy.ops.pelt.add_fur(preset="velvet", shells=256, auto_shells=False)
    assert datablock_names() == before


def test_rerun_updates_and_remove_leaves_no_orphans():
    import bpy
    before = datablock_names()
    s = sphere(12, 6, name="Bunny")
    add_fur(s, shells=8, auto_shells=False)
    first = datablock_names()
    add_fur(s, shells=8, auto_shells=False)
    add_fur(s, shells=12, auto_shells=False)
    again = datablock_names()
    assert not any(".00" in n for names in again.values() for n in names)
    assert "Bunny Fur" in again["objects"]
    made = {n for k in ("materials", "images", "node_groups") for n in again[k]} - {n for k in ("materials", "images", "node_groups") for n in before[k]}
    assert all("Bunny Fur" in n or n in ("Pelt Coat", "Pelt Fur Shading") for n in made), made
    assert len([n for n in again["materials"] if "Shells" in n]) == 3   # 12 slices, four to an image
    assert len(again["materials"]) == len(first["materials"]) + 1   # 8 -> 12 slices: one more image
    activate(coat(s))
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    after = datablock_names()
    for kind in ("materials", "images", "node_groups", "meshes"):
        assert set(after[kind]) == set(before[kind]) | ({"Sphere"} if kind == "meshes" else set()), kind


def test_identical_coats_share_and_part_when_one_changes():
    import bpy
    a, b, c = (sphere(8, 4, name=n) for n in "ABC")
    for obj in (a, b):
        add_fur(obj, shells=4, auto_shells=False)
    fa, fb = coat(a), coat(b)
    assert fb["pelt_materials"] == fa["pelt_materials"] and fb.modifiers["Pelt"].node_group == fa.modifiers["Pelt"].node_group
    assert not any(n.startswith("Pelt B Fur") for n in datablock_names()["images"] + datablock_names()["materials"])
    assert len(evaluated(fb).materials) == len(evaluated(fa).materials)
    # a change to one of them gives it its own materials, named after it; the other keeps its look
    fb.pelt.root_color = (1.0, 0.0, 0.0)
    assert all(n.startswith("Pelt B Fur") for n in fb["pelt_materials"])
    shading = bpy.data.materials[fa["pelt_materials"][0]].node_tree.nodes["Pelt Fur Shading"]
    assert tuple(shading.inputs["Root Color"].default_value)[:3] != (1.0, 0.0, 0.0)
    # removing the owner of shared datablocks hands them to the coat still using them
    add_fur(c, shells=4, auto_shells=False)
    fc = coat(c)
    assert fc["pelt_materials"] == fa["pelt_materials"]
    before = datablock_names()
    add_fur(c, shells=4, auto_shells=False)   # re-running on a sharing coat keeps sharing, makes nothing
    assert coat(c)["pelt_materials"] == fa["pelt_materials"] and datablock_names() == before
    activate(fa)
    bpy.ops.pelt.remove_fur()
    names = datablock_names()
    assert not any("A Fur" in n for k in ("images", "materials", "node_groups") for n in names[k])
    assert all(n.startswith("Pelt C Fur") for n in fc["pelt_materials"]) and "Pelt C Fur" in names["node_groups"]
    assert len(evaluated(fc).vertices) > 0 and all(m is None or m.name.startswith("Pelt C Fur") for m in evaluated(fc).materials)
    for obj in (fb, fc):
        activate(obj)
        bpy.ops.pelt.remove_fur()
    left = datablock_names()
    assert not any(n.startswith("Pelt ") for k in ("images", "materials", "node_groups") for n in left[k])


def test_bake_to_mesh_keeps_uvs_attributes_and_materials():
    import bpy
    no_camera()
    s = sphere(12, 6)
    add_fur(s, shells=4, auto_shells=False)
    fur = coat(s)
    live = evaluated(fur)
    n, mats = len(live.vertices), [m.name if m else None for m in live.materials]
    activate(fur)
    assert bpy.ops.pelt.bake_to_mesh() == {"FINISHED"}
    assert len(fur.modifiers) == 0 and len(fur.data.vertices) == n
    assert [m.name if m else None for m in fur.data.materials] == mats
    assert A.UV in fur.data.uv_layers and A.HEIGHT in fur.data.attributes
    s.scale = (2, 2, 2)   # no longer live
    assert len(evaluated(fur).vertices) == n


@pytest.mark.render
def test_coat_renders_the_same_without_pelt_installed(tmp_path):
    import addon_utils
    import bpy
    from conftest import EXTENSION_MODULE
    from helpers import render_image
    s = sphere(12, 6)
    add_fur(s, shells=6, auto_shells=True)
    fur_name = coat(s).name
    ref = positions(evaluated(coat(s))).copy()
    image = render_image(bpy.context.scene, size=48, samples=2)
    path = str(tmp_path / "fur.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    addon_utils.disable(EXTENSION_MODULE, default_set=True)
    try:
        bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)
        fur = bpy.data.objects[fur_name]
        assert not hasattr(bpy.types, "PELT_OT_add_fur")
        np.testing.assert_array_equal(positions(evaluated(fur)), ref)
        assert all(d.driver.is_simple_expression for d in fur.animation_data.drivers)
        for im in bpy.data.images:
            if im.name.startswith("Pelt "):
                assert im.packed_file is not None, im.name
        again = render_image(bpy.context.scene, size=48, samples=2)
        assert np.abs(again - image).mean() < 0.01
    finally:
        addon_utils.enable(EXTENSION_MODULE, default_set=True)
