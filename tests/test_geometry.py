"""Shells and fins as live geometry: shape, lean, which slice each shell shows, per-area control,
extremes, stable topology, and datablock hygiene with explicit ownership."""

import math
import os

import numpy as np
import pytest

from devtools.scenes import large_sphere, RENDER_WITHOUT_PELT, RenderCounts, activate, attribute, black_world, datablock_names, evaluated, mesh_object, one_bone_rig, positions, scaled_shape_key, sphere

pytestmark = pytest.mark.usefixtures("blender")

A = None  # attribute names, bound per test from the installed extension
O = SH = PA = None  # the installed extension's coat modules (owners, shot, params)


@pytest.fixture(autouse=True)
def names(blender):
    global A, O, SH, PA
    A = blender.attributes
    O, SH, PA = blender.addon.coat.owners, blender.addon.coat.shot, blender.addon.coat.params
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
    return O.coat_of(obj)


def surface_frame(obj):
    base = evaluated(obj)
    n = np.empty(len(base.vertices) * 3, np.float32)
    base.vertex_normals.foreach_get("vector", n)
    return positions(base).copy(), n.reshape(-1, 3).copy(), base


def structure(tree):
    """A node group's nodes (type and settings) and links, independent of names and order."""
    def settings(n):
        keep = ("operation", "data_type", "domain", "mode", "transform_space", "use_clamp", "label")
        inputs = tuple(repr(getattr(i, "default_value", None)) for i in n.inputs if not i.is_linked and hasattr(i, "default_value"))
        return (n.bl_idname, tuple(str(getattr(n, k, "")) for k in keep), inputs)
    nodes = sorted(settings(n) for n in tree.nodes)
    links = sorted((settings(l.from_node), l.from_socket.identifier, settings(l.to_node), l.to_socket.identifier) for l in tree.links)
    face = [(i.name, i.in_out, i.socket_type) for i in tree.interface.items_tree if i.item_type == "SOCKET"]
    return nodes, links, face


def test_a_new_files_core_group_is_appended_from_the_cache_and_equals_a_built_one(blender):
    # The shared core group is built once, kept in the user folder, and appended in every later file;
    # the appended group is the built one, node for node, and a change to its builder's source (its
    # digest) builds it again instead of appending a stale copy.
    import bpy
    core = blender.addon.geometry.core
    built = structure(core.core_group(use_cache=False))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    core.core_group()                                    # built, and kept
    key = core.cache.source_digest(*core.CORE_SOURCES)
    kept = [p for p in os.listdir(bpy.utils.extension_path_user(blender.addon.package.ROOT_PACKAGE, path="cache"))
            if p.startswith(core.CORE_NAME)]
    assert len(kept) == 1 and key in kept[0], kept
    bpy.ops.wm.read_factory_settings(use_empty=True)
    appended = core.core_group()
    assert appended.get(core.CORE_TAG) == core.CORE_VERSION and structure(appended) == built
    assert not bpy.data.libraries                        # the file does not point to the cache
    bpy.ops.wm.read_factory_settings(use_empty=True)
    made = []
    original = core._build_core
    core._build_core = lambda t: (made.append(1), original(t))
    real_digest = core.cache.source_digest
    try:
        core.core_group()
        assert made == []                                # appended: nothing built
        bpy.ops.wm.read_factory_settings(use_empty=True)
        folder = bpy.utils.extension_path_user(blender.addon.package.ROOT_PACKAGE, path="cache")
        other_blender = os.path.join(folder, f"{core.CORE_NAME}-4.2.0-{key}.blend")   # another Blender's build
        with open(other_blender, "wb") as f:
            f.write(b"not read here")
        core.cache.source_digest = lambda *paths: "changed-source"
        assert structure(core.core_group()) == built and made == [1]   # another source: built again
        # the new build replaces this Blender's old one and leaves the other Blender's alone
        kept = sorted(p for p in os.listdir(folder) if p.startswith(core.CORE_NAME))
        assert kept == sorted([os.path.basename(other_blender), f"{core.cache._prefix(core.CORE_NAME)}changed-source.blend"]), kept
    finally:
        core._build_core, core.cache.source_digest = original, real_digest


def test_shells_sit_at_slice_heights_leaning_along_the_hair():
    no_camera()
    s = sphere(12, 6)
    assert add_fur(s, preset="bear", shells=8, auto_shells=False, height=0.1) == {"FINISHED"}
    fur = coat(s)
    me = evaluated(fur)
    p0, n, base = surface_frame(s)
    V = len(base.vertices)
    weight = attribute(me, A.WEIGHT)
    h = attribute(me, A.HEIGHT)
    kind = attribute(me, A.KIND)
    is_shell = weight > 0
    assert is_shell.sum() == 8 * V
    heights = h[is_shell].reshape(8, V)
    assert (heights == heights[:, :1]).all()
    np.testing.assert_array_equal(np.sort(heights[:, 0]), (np.arange(8) + 1) / np.float32(8))
    np.testing.assert_allclose(weight[is_shell], 1.0)            # 8 shells for 8 slices: each its own
    # the hair's mean lean shears the shells: shell at height h is lifted by h * Height * (n + lean * d)
    tangent = attribute(me, A.TANGENT)[is_shell].reshape(8, V, 3)[0]
    lean = fur.pelt.lean
    assert 0.3 < lean < 0.45                                   # the bear's ~20 degree mean tilt
    along_n = (tangent * n).sum(1, keepdims=True)
    sideways = (tangent - n * along_n) / along_n            # lean * direction (direction of length <= 1)
    reach = np.linalg.norm(sideways, axis=1)
    assert reach.max() <= lean * (1 + 1e-4)
    assert np.median(reach) == pytest.approx(lean, rel=1e-3)   # full strength away from the poles
    shell_pos = positions(me)[is_shell].reshape(8, V, 3)
    for i in range(8):
        np.testing.assert_allclose(shell_pos[i], p0 + 0.1 * heights[i, 0] * (n + sideways), atol=2e-5)
    # documented counts: S copies of the skin and, by default, a quad on every edge (fins share their
    # vertices as the skin does: each skin vertex and its lifted copy)
    assert len(me.vertices) == 8 * V + 2 * V
    assert (kind == A.KIND_SHELL).sum() == 8 * len(base.polygons)
    assert (kind == A.KIND_FIN).sum() == len(base.edges)
    for name in (A.TANGENT, A.BASE_NORMAL, A.UV):
        assert name in me.attributes
    # nothing the materials do not read, and no density without a mask (a missing pelt_bare is full density)
    assert not any(name in me.attributes for name in (A.LIFT, A.REACH, A.DENSITY, A.BARE, "pelt_base_pos", "pelt_fin",
                                                      "pelt_comb_corner", "pelt_comb_strength"))


def _slices_and_materials(me, fur):
    """For each drawn shell: its slice (from its height) and the material names its faces wear."""
    slices = fur.pelt.baked_slices
    kind = attribute(me, A.KIND)
    h_point = attribute(me, A.HEIGHT)
    loops = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", loops)
    starts = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_start", starts)
    face_h = h_point[loops[starts]]
    index = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", index)
    names = np.array([m.name if m else "" for m in me.materials])[index]
    shell = kind == A.KIND_SHELL
    out = {}
    for hv in np.unique(face_h[shell]):
        j = int(round(hv * slices)) - 1
        out[j] = set(names[shell & (face_h == hv)])
    return out, set(names[kind == A.KIND_FIN])


@pytest.mark.parametrize("slices,shells", [(3, 3), (7, 7), (44, 44), (8, 3), (16, 7), (48, 41)])
def test_each_shell_shows_its_own_slice(blender, slices, shells):
    # Shells sit at slice heights: shell at (j + 1) / slices shows slice j, in the image holding it.
    # With fewer shells than slices the coat draws the first `shells` of the nested drawing order, each
    # standing for slices / shells slices.
    no_camera()
    s = sphere(8, 4)
    add_fur(s, shells=slices, auto_shells=False)
    fur = coat(s)
    fur.pelt.render_shells = fur.pelt.viewport_shells = shells
    me = evaluated(fur)
    drawn, fin_names = _slices_and_materials(me, fur)
    assert sorted(drawn) == sorted(blender.furgen.draw_order(slices)[:shells].tolist())
    for j, mats in drawn.items():
        assert len(mats) == 1 and fur.pelt.shell_materials[j // 4].material.name in mats, (j, mats)
    assert fin_names == {fur.pelt.fin_material.name}
    # each stands for the slices from above the next lower shell up to its own (furgen.shell_weights)
    expected = dict(zip(blender.furgen.draw_order(slices)[:shells], blender.furgen.shell_weights(shells, shells, slices)))
    weight, height = attribute(me, A.WEIGHT), attribute(me, A.HEIGHT)
    for j in drawn:
        on_shell = (weight > 0) & np.isclose(height, (j + 1) / slices)
        np.testing.assert_allclose(weight[on_shell], expected[j], rtol=1e-5)
    assert weight[weight > 0].sum() == pytest.approx(slices * len(s.data.vertices), rel=1e-5)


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
    # fin tops are lifted exactly as the top shell is: the same lean
    top = pos[loops[corners]][np.isclose(v, 1)]
    assert np.linalg.norm(top, axis=1).min() > 1.0 + 0.15


def fin_weights(obj):
    """(fin vertex positions, their pelt_fin_weight) of obj's evaluated coat."""
    me = evaluated(coat(obj))
    kind = attribute(me, A.KIND)
    loops = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", loops)
    starts = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_start", starts)
    fin_verts = np.unique(loops[starts[kind == A.KIND_FIN][:, None] + np.arange(4)])
    return positions(me)[fin_verts], attribute(me, A.FIN_WEIGHT)[fin_verts]


def chord_weights(mesh, height):
    """The fin weights worked out in numpy from the surface mesh: per edge the angle between its end
    normals over its length, its points' mean of that, R = 1 / it (capped at 100 fur heights), and
    sqrt(R) over its mean."""
    pos = positions(mesh)
    normal = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertex_normals.foreach_get("vector", normal)
    normal = normal.reshape(-1, 3)
    ends = np.empty(len(mesh.edges) * 2, np.int32)
    mesh.edges.foreach_get("vertices", ends)
    ends = ends.reshape(-1, 2)
    bend = np.arccos(np.clip((normal[ends[:, 0]] * normal[ends[:, 1]]).sum(1), -1, 1)) / np.linalg.norm(
        pos[ends[:, 0]] - pos[ends[:, 1]], axis=1)
    n = len(pos)
    per_point = np.bincount(ends.ravel(), np.repeat(bend, 2), n) / np.bincount(ends.ravel(), None, n)
    root = np.sqrt(1.0 / np.maximum(per_point, 1.0 / (100.0 * height)))
    return pos, root / root.mean()


def test_fins_weigh_the_grazing_chord_by_the_skins_curvature():
    # A grazing line of sight crosses about 2 sqrt(2 R H) of fur over skin curved with radius R, so a
    # fin's weight is sqrt(R) over the skin's mean. On an ellipsoid with semi-axes 3, 1, 1, R = 1 / its
    # mean curvature runs from 1/3 at the tips to 1.8 at the waist. A sphere is one curvature (all 1),
    # and scaling skin and fur alike changes nothing.
    from mathutils.kdtree import KDTree
    no_camera()
    s = sphere(48, 24)
    axes = np.array([3.0, 1.0, 1.0])
    s.data.transform(np.diag([*axes, 1.0]))
    add_fur(s, shells=2, auto_shells=False, height=0.05)
    pos, w = fin_weights(s)
    assert w.mean() == pytest.approx(1.0, abs=1e-3)
    skin, expected = chord_weights(s.data, 0.05)
    tree = KDTree(len(skin))
    for i, p in enumerate(skin):
        tree.insert(p, i)
    tree.balance()
    found = [tree.find(p) for p in pos]
    root = np.array([d for _, _, d in found]) < 1e-6                  # the fins' feet, on the skin
    index = np.array([i for _, i, _ in found])[root]
    assert root.sum() == len(skin)
    np.testing.assert_allclose(w[root], expected[index], rtol=2e-3)
    # ... and it follows the true curvature: mean curvature of the ellipsoid at each foot
    p = skin[index]
    curvature = np.abs((p ** 2).sum(1) - (axes ** 2).sum()) / (2 * np.prod(axes) ** 2 * ((p ** 2 / axes ** 4).sum(1)) ** 1.5)
    truth = np.sqrt(1.0 / curvature)
    truth /= truth.mean()
    assert np.ptp(truth) > 0.5                                        # something to see
    assert np.median(np.abs(w[root] / truth - 1.0)) < 0.1
    assert np.corrcoef(w[root], truth)[0, 1] > 0.85
    ball = sphere(32, 16, radius=1.0, name="Ball")
    add_fur(ball, shells=2, auto_shells=False, height=0.05)
    _, w1 = fin_weights(ball)
    assert np.abs(w1 - 1.0).max() < 0.1
    big = sphere(32, 16, radius=3.0, name="Big")
    add_fur(big, shells=2, auto_shells=False, height=0.15)
    _, w3 = fin_weights(big)
    np.testing.assert_allclose(np.sort(w3), np.sort(w1), rtol=1e-3, atol=1e-4)


def test_the_chord_weight_counts_skin_flatter_than_a_hundred_fur_heights_as_flat():
    # With short fur the cap bites: on the 3 x 1 x 1 ellipsoid R reaches 1.8, and at a fur height of
    # 0.005 every point flatter than R = 0.5 counts as R = 0.5. The GN weights follow the capped
    # formula, which differs plainly from the uncapped one there.
    no_camera()
    s = sphere(48, 24)
    s.data.transform(np.diag([3.0, 1.0, 1.0, 1.0]))
    add_fur(s, shells=2, auto_shells=False, height=0.005)
    pos, w = fin_weights(s)
    skin, capped = chord_weights(s.data, 0.005)
    _, uncapped = chord_weights(s.data, 1e9)
    at_foot = {tuple(p): x for p, x in zip(np.round(pos, 5), w)}        # fin roots sit on skin points
    got = np.array([at_foot[tuple(p)] for p in np.round(skin, 5)])
    np.testing.assert_allclose(got, capped, rtol=2e-3)
    flat = np.isclose(capped, capped.max(), rtol=1e-4)
    assert 0.2 * len(capped) < flat.sum() < len(capped)                  # the cap bites on part of the skin
    assert np.abs(capped - uncapped).max() > 0.1


def test_follows_deformation_without_handlers():
    import bpy
    no_camera()
    s = sphere(12, 6)
    add_fur(s, shells=4, auto_shells=False)
    key = scaled_shape_key(s, 1.5, "Stretch")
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
    pos = positions(me)
    assert pos[:, 2].min() > -0.25   # no face of the coat lies wholly where nothing grows
    fur.pelt.density_mask = fur.pelt.length_map = "missing attribute"
    assert len(evaluated(fur).vertices) == full   # a name that does not exist means "grow everywhere"


def test_the_density_mask_reaches_every_shell_and_fin_vertex_as_its_value():
    # the mask thins the fur where it is between 0 and 1: what it takes away travels with each vertex
    # to the materials (pelt_bare, 1 - the mask), which multiply the coverage by 1 - it (see test_materials)
    no_camera()
    s = sphere(16, 8)
    group = s.vertex_groups.new(name="thin")
    weights = np.array([(0.25, 0.5, 1.0, 0.75)[i % 4] for i in range(len(s.data.vertices))])
    for i, w in enumerate(weights):
        group.add([i], float(w), "REPLACE")
    add_fur(s, shells=3, auto_shells=False, fins=True)
    fur = coat(s)
    fur.pelt.density_mask = "thin"
    me = evaluated(fur)
    V = len(s.data.vertices)
    assert A.DENSITY not in me.attributes
    density, weight = 1.0 - attribute(me, A.BARE), attribute(me, A.WEIGHT)
    np.testing.assert_allclose(density[weight > 0].reshape(3, V), np.broadcast_to(weights, (3, V)), atol=1e-6)
    fin_vertices = weight == 0
    assert fin_vertices.sum() == 2 * V
    assert sorted(np.round(np.unique(density[fin_vertices]), 4)) == [0.25, 0.5, 0.75, 1.0]


def test_length_map_scales_the_height():
    no_camera()
    s = sphere(16, 8)
    group = s.vertex_groups.new(name="len")
    weights = {}
    for v in s.data.vertices:
        w = [1.0, 0.5, 0.25, 0.75][v.index % 4]
        group.add([v.index], w, "REPLACE")
        weights[v.index] = w
    add_fur(s, shells=4, auto_shells=False, fins=False, height=0.2)
    fur = coat(s)
    fur.pelt.length_map = "len"
    p0, n, base = surface_frame(s)
    me = evaluated(fur)
    V = len(base.vertices)
    h = attribute(me, A.HEIGHT)
    top = positions(me)[h == 1.0].reshape(V, 3)
    lift = np.linalg.norm(top - p0, axis=1)
    expected = 0.2 * np.array([weights[i] for i in range(V)])   # velvet has no lean: straight up
    np.testing.assert_allclose(lift, expected, rtol=1e-4, atol=1e-6)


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


def aim_camera(cam, distance):
    cam.location = (0, -distance, 0)
    cam.rotation_euler = (math.pi / 2, 0, 0)


def test_auto_shell_count_follows_camera_distance(blender):
    import bpy
    s = sphere(16, 8)
    cam = bpy.context.scene.camera
    add_fur(s, auto_shells=True, height=0.1, shells=48)
    fur = coat(s)
    fur.pelt.stable_mode = "OFF"
    fur.pelt.min_shells, fur.pelt.max_shells = 2, 48
    drv = fur.animation_data.drivers[0].driver
    assert drv.is_simple_expression and drv.is_valid
    scene = bpy.context.scene
    focal = cam.data.lens / cam.data.sensor_width * scene.render.resolution_x * scene.render.resolution_percentage / 100

    def count(distance):
        aim_camera(cam, distance)
        me = evaluated(fur)
        w = attribute(me, A.WEIGHT)
        return w[w > 0].sum() / len(s.data.vertices) / 48, len(np.unique(attribute(me, A.HEIGHT)[w > 0]))

    for pixels_per_shell in (1.0, 2.5):
        fur.pelt.pixels_per_shell = pixels_per_shell
        for distance in (1.6, 4.0, 8.0, 30.0, 400.0):
            wanted = float(blender.furgen.needed_shells(0.1, 1.0, focal, distance - 1.0, pixels_per_shell, 2, 48))
            optical, drawn = count(distance)
            assert drawn == math.ceil(wanted - 1e-4), (pixels_per_shell, distance)   # whole shells plus the one coming in
            assert optical == pytest.approx(1.0, rel=1e-4)    # the weights always add up to every slice
    fur.pelt.pixels_per_shell = 1.0
    assert count(400.0)[1] == 2 and count(1.6)[1] == 48


def test_silhouette_fins_only_where_the_fin_material_shows_them():
    import bpy
    s = sphere(24, 12)
    cam = bpy.context.scene.camera
    aim_camera(cam, 6)
    add_fur(s, shells=2, auto_shells=False)
    fur = coat(s)
    edges = len(s.data.edges)
    assert (attribute(evaluated(fur), A.KIND) == A.KIND_FIN).sum() == edges   # the default: every edge
    fur.pelt.silhouette_fins = True
    fur.pelt.stable_mode = "OFF"
    me = evaluated(fur)
    fins = (attribute(me, A.KIND) == A.KIND_FIN).sum()
    assert 0 < fins < 0.6 * edges
    on_fin = attribute(me, A.WEIGHT) == 0
    view = positions(me)[on_fin] - np.array(cam.location)
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    facing = np.abs((attribute(me, A.BASE_NORMAL)[on_fin] * view).sum(1))
    limit = math.sin(fur.pelt.fin_fade_angle) + 0.05
    assert np.quantile(facing, 0.5) < limit   # edge-on to the camera, where the fin material shows them
    # a wider fade keeps more fins (the selection follows the material's fade)
    fur.pelt.fin_fade_angle = math.radians(50)
    assert (attribute(evaluated(fur), A.KIND) == A.KIND_FIN).sum() > fins
    fur.pelt.stable_mode = "ALWAYS"            # stable topology keeps every edge
    assert (attribute(evaluated(fur), A.KIND) == A.KIND_FIN).sum() == edges
    fur.pelt.fins = False
    assert (attribute(evaluated(fur), A.KIND) == A.KIND_FIN).sum() == 0


def _fly(cam, frames, near, far):
    """Keyframe the camera from ``far`` to ``near`` units over ``frames`` frames."""
    for frame, d in ((1, far), (frames, near)):
        aim_camera(cam, d)
        cam.keyframe_insert("location", frame=frame)


def _adaptive_counts(scene, fur, frames):
    """The per-frame Auto count (whole shells drawn) of the adaptive coat, frame by frame."""
    mode = fur.pelt.stable_mode
    fur.pelt.stable_mode = "OFF"
    out = []
    for f in frames:
        scene.frame_set(f)
        w = attribute(evaluated(fur), A.WEIGHT)
        out.append(len(np.unique(attribute(evaluated(fur), A.HEIGHT)[w > 0])))
    fur.pelt.stable_mode = mode
    return out


def _flying_shot(frames, near, far, away=False):
    """A shot of ``frames`` frames whose camera flies from ``far`` to ``near`` (``away``: from ``near``
    to ``far``) at a sphere with an Auto coat."""
    import bpy
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    s = sphere(16, 8)
    cam = scene.camera
    if away:
        for frame, d in ((1, near), (frames, far)):
            aim_camera(cam, d)
            cam.keyframe_insert("location", frame=frame)
    else:
        _fly(cam, frames, near=near, far=far)
    add_fur(s, shells=32, auto_shells=True)
    return scene, s, cam, coat(s)


@pytest.mark.parametrize("away", [False, True], ids=["towards the camera", "away from the camera"])
def test_stable_topology_over_a_camera_move_in_renders(away):
    scene, s, cam, fur = _flying_shot(48, near=3.0, far=20.0, away=away)
    assert fur.pelt.stable_mode == "RENDERS"
    per_frame = _adaptive_counts(scene, fur, range(1, 49))
    assert (per_frame[0] > per_frame[-1]) == away            # the adaptive coat changes every few frames
    assert fur.pelt.stable_shells == max(per_frame)          # the shot's maximum: not a fixed 32, nor the last frame's
    with RenderCounts(fur.name) as rc:
        counts = {rc.render(scene, f)[fur.name] for f in range(1, 49, 6)}
    assert len(counts) == 1                                  # renders: one vertex count all shot long
    V, E = len(s.data.vertices), len(s.data.edges)
    assert counts == {max(per_frame) * V + 2 * V}
    # the viewport still adapts (Renders mode) ...
    scene.frame_set(1)
    near_far = {len(evaluated(fur).vertices)}
    scene.frame_set(48)
    near_far.add(len(evaluated(fur).vertices))
    assert len(near_far) == 2
    # ... and Always mode fixes it there too
    fur.pelt.stable_mode = "ALWAYS"
    always = set()
    for f in (1, 20, 48):
        scene.frame_set(f)
        always.add(len(evaluated(fur).vertices))
    assert always == counts


def _still_shot(distance=12.0):
    """A 10-frame shot of a sphere with an Auto coat, seen by a camera standing ``distance`` away (after
    the shot, from frame 11 to 20, the camera comes in to 4 units)."""
    import bpy
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 10
    s = sphere(16, 8)
    for frame, d in ((10, distance), (20, 4.0)):
        aim_camera(scene.camera, d)
        scene.camera.keyframe_insert("location", frame=frame)
    scene.frame_set(1)
    add_fur(s, shells=32, auto_shells=True)
    return scene, s, scene.camera, coat(s)


def _edit(what, scene, s, cam):
    """One edit a stable count must follow, and nothing else (the frame range stays, and so on)."""
    import bpy
    if what == "camera moved":
        cam.animation_data_clear()
        aim_camera(cam, 4.0)
    elif what == "camera lens":
        cam.data.lens = 150.0
    elif what == "surface scaled":
        s.scale = (2.5, 2.5, 2.5)
    elif what == "surface mesh edited":
        from mathutils import Matrix
        s.data.transform(Matrix.Translation((0.0, -7.0, 0.0)))   # the skin itself nearer the camera
        s.data.update()
    elif what == "frame range":
        scene.frame_end = 20                  # the camera's approach now falls inside the shot
    elif what == "another scene camera":   # made and measured first: the switch is the only edit
        other = bpy.data.objects.new("Close", cam.data.copy())
        scene.collection.objects.link(other)
        aim_camera(other, 4.0)
        bpy.context.view_layer.update()
        SH.scan_shot(scene)
        assert not SH.shot_is_stale(scene, O.coats(scene)[0])
        scene.camera = other
    bpy.context.view_layer.update()


@pytest.mark.parametrize("what", ["camera moved", "camera lens", "surface scaled", "surface mesh edited", "frame range",
                                  "another scene camera"])
def test_each_edit_that_changes_the_shots_need_makes_it_stale_alone(what):
    # Each edit on its own: the next render re-measures the shot and builds what the shot now needs
    # (here more shells: the fur is nearer or larger on screen); until then the count is stale.
    import bpy
    scene, s, cam, fur = _still_shot()
    first = fur.pelt.stable_shells
    assert not SH.shot_is_stale(scene, fur) and first < 32
    _edit(what, scene, s, cam)
    assert SH.shot_is_stale(scene, fur), what
    with RenderCounts(fur.name) as rc:
        rendered = rc.render(scene, 1)[fur.name]
    assert fur.pelt.stable_shells > first and not SH.shot_is_stale(scene, fur), (what, first, fur.pelt.stable_shells)
    expected = max(_adaptive_counts(scene, fur, range(scene.frame_start, scene.frame_end + 1)))
    assert fur.pelt.stable_shells == expected
    V = len(evaluated(s).vertices)
    assert rendered == expected * V + 2 * V


def test_an_edit_elsewhere_leaves_the_shot_as_it_was():
    import bpy
    bpy.ops.mesh.primitive_cube_add(location=(4.0, 0.0, 0.0))
    cube = bpy.context.active_object
    cube.keyframe_insert("location", frame=1)
    scene, s, cam, fur = _still_shot()
    cube.scale = (2.0, 1.0, 1.0)
    cube.data.transform(np.diag([1.0, 2.0, 1.0, 1.0]))
    cube.data.update()
    bpy.data.objects["Light"].location.z += 1.0
    bpy.context.view_layer.update()
    assert not SH.shot_is_stale(scene, fur)
    cube.animation_data_clear()       # a full update: it lists every object, the surface too, for shading only
    bpy.context.view_layer.update()
    assert not SH.shot_is_stale(scene, fur)


def test_a_height_change_measures_the_shot_again_at_once():
    scene, s, cam, fur = _still_shot()
    first = fur.pelt.stable_shells
    fur.pelt.height = 2.5 * fur.pelt.height          # taller fur: more pixels, more shells
    assert not SH.shot_is_stale(scene, fur)
    assert fur.pelt.stable_shells > first
    assert fur.pelt.stable_shells == max(_adaptive_counts(scene, fur, range(1, 11)))


def test_a_user_given_shot_range_counts_only_its_frames():
    import bpy
    scene, s, cam, fur = _flying_shot(30, near=2.5, far=20.0)
    assert fur.pelt.stable_shells == max(_adaptive_counts(scene, fur, range(1, 31)))
    fur.pelt.shot_start, fur.pelt.shot_end = 1, 10
    assert fur.pelt.stable_shells == max(_adaptive_counts(scene, fur, range(1, 11))) < max(_adaptive_counts(scene, fur, range(1, 31)))
    assert bpy.ops.pelt.update_shot() == {"FINISHED"}


def test_stable_topology_under_an_armature():
    import bpy
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 48
    s = sphere(16, 8)
    pb = one_bone_rig(scene, s)
    for frame, z in ((1, 0.0), (48, 2.0)):
        pb.location = (0, 0, z)          # the surface walks towards the camera: more shells wanted
        pb.keyframe_insert("location", frame=frame)
    aim_camera(scene.camera, 8)
    scene.camera.rotation_euler = (math.pi / 2, 0, 0)
    scene.camera.location = (0, -3, 3)
    add_fur(s, shells=32, auto_shells=True)
    fur = coat(s)
    per_frame = _adaptive_counts(scene, fur, range(1, 49))
    assert len(set(per_frame)) > 1
    assert fur.pelt.stable_shells == max(per_frame)          # the deformed surface's nearest frame
    with RenderCounts(fur.name) as rc:
        counts = {rc.render(scene, f)[fur.name] for f in range(1, 49, 8)}
    V = len(s.data.vertices)
    assert counts == {max(per_frame) * V + 2 * V}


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
                                                          "scale 1e3", "height 0", "1 shell", "256 shells",
                                                          "no UVs", "degenerate UVs"])
def test_extremes_give_finite_geometry(case):
    import bpy
    no_camera()
    if case in _weird_meshes():
        verts, faces, edges = _weird_meshes()[case]
        obj = mesh_object("Weird", verts, faces, edges)
    else:
        obj = sphere(8, 4, name="Weird")
    kw = dict(shells=4, auto_shells=False, height=0.1, preset="bear")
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
        kw.update(shells=256, preset="velvet")
    elif case == "no UVs":
        obj.data.uv_layers.remove(obj.data.uv_layers[0])
    elif case == "degenerate UVs":
        obj.data.uv_layers[0].data.foreach_set("uv", np.zeros(len(obj.data.loops) * 2, np.float32))
    bpy.context.view_layer.update()
    result = add_fur(obj, **kw)
    assert result == {"FINISHED"}
    if case == "height 0":
        coat(obj).pelt.height = 0.0   # the operator reads 0 as "the preset's height"
    me = evaluated(coat(obj))
    pos = positions(me)
    assert len(pos) > 0 and np.isfinite(pos).all()
    for name in (A.HEIGHT, A.TANGENT, A.BASE_NORMAL, A.UV, A.WEIGHT):
        assert np.isfinite(attribute(me, name)).all(), name
    skin = positions(evaluated(obj))
    reach = np.linalg.norm(pos[:, None, :] - skin[None, :, :], axis=2).min(axis=1) if len(skin) < 200 else None
    if reach is not None and case != "scale 1e3" and case != "scale 1e-3":
        # nothing flies off: every vertex within the fur height (and its lean) of the skin
        assert reach.max() <= 0.1 * (1 + 5.7) + 1e-5
    if case in ("1 shell", "256 shells"):
        w = attribute(me, A.WEIGHT)
        assert len(np.unique(attribute(me, A.HEIGHT)[w > 0])) == kw["shells"]
    if case == "height 0":
        shell = attribute(me, A.WEIGHT) > 0
        np.testing.assert_allclose(pos[shell].reshape(3, -1, 3), np.broadcast_to(skin, (3, len(skin), 3)), atol=1e-7)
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
        for o in bpy.context.selected_objects:
            o.select_set(False)
        bpy.context.view_layer.objects.active = None
    before = datablock_names()
    with pytest.raises(RuntimeError, match="mesh|faces|Select"):
        bpy.ops.pelt.add_fur(preset="velvet")
    assert datablock_names() == before


def test_oversized_coat_refused_with_estimate():
    import bpy
    s = large_sphere(512, 256)   # 130 k vertices: 256 shells make 33 M
    assert len(s.data.vertices) == 130_562
    activate(s)
    before = datablock_names()
    # on the whole skin: left unset, the Vertex Budget would simplify the skin until the coat fits
    with pytest.raises(RuntimeError, match=r"about [\d,]+ vertices"):
        bpy.ops.pelt.add_fur(preset="velvet", shells=256, auto_shells=False, skin_simplify=0)
    assert datablock_names() == before


def pelt_datablocks():
    names = datablock_names()
    return {k: [n for n in names[k] if n.startswith("Pelt")] for k in ("materials", "images", "node_groups")}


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
    assert len([n for n in again["materials"] if "Shells" in n]) == 3   # 12 slices, four to an image
    assert len(again["materials"]) == len(first["materials"]) + 1   # 8 -> 12 slices: one more image
    activate(coat(s))
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    after = datablock_names()
    for kind in ("materials", "images", "node_groups", "meshes"):
        assert set(after[kind]) == set(before[kind]) | ({"Sphere"} if kind == "meshes" else set()), kind


@pytest.mark.parametrize("sizes", [(12, 4), (44, 8), (8, 44)])
def test_resizing_a_coat_leaves_no_stale_images(sizes):
    # shrinking drops the images the smaller bake no longer needs; more than 40 slices (two-digit image
    # numbers) included
    import bpy
    s = sphere(8, 4)
    add_fur(s, shells=sizes[0], auto_shells=False)
    fur = coat(s)
    fur.pelt.slices = sizes[1]
    activate(fur)
    assert bpy.ops.pelt.bake_textures() == {"FINISHED"}
    groups = -(-sizes[1] // 4)
    assert len(fur.pelt.shell_images) == groups and len(fur.pelt.shell_materials) == groups
    owned = set(O.owned(fur))
    assert len([im for im in bpy.data.images if im.name.startswith("Pelt")]) == groups + 3   # + fin, colour, LUT
    assert all(im in owned for im in bpy.data.images if im.name.startswith("Pelt"))
    assert all(m in owned for m in bpy.data.materials if m.name.startswith("Pelt"))
    assert len(evaluated(fur).vertices) > 0


def test_identical_coats_share_and_part_when_one_changes():
    import bpy
    a, b, c = (sphere(8, 4, name=n) for n in "ABC")
    for obj in (a, b):
        add_fur(obj, shells=4, auto_shells=False)
    fa, fb = coat(a), coat(b)
    assert O.materials_of(fb) == O.materials_of(fa) and fb.pelt.wrapper == fa.pelt.wrapper
    assert len(pelt_datablocks()["images"]) == 4                       # one set for both
    # a colour change stays on that coat (its materials read the look from the object): all else shared
    before = datablock_names()
    fb.pelt.root_color = (1.0, 0.0, 0.0)
    assert O.materials_of(fb) == O.materials_of(fa) and datablock_names() == before
    assert tuple(fb["pelt_root_color"]) == (1.0, 0.0, 0.0) and tuple(fa["pelt_root_color"]) != (1.0, 0.0, 0.0)
    # shininess: its own lookup texture and lights, still the same slices
    fb.pelt.shininess = 300.0
    assert fb.pelt.lut != fa.pelt.lut and fb.pelt.lights != fa.pelt.lights and O.textures_of(fb) == O.textures_of(fa)
    assert all(m.node_tree.nodes["Pelt Lights"].node_tree == fb.pelt.lights for m in O.materials_of(fb))
    # a third identical coat shares with the first; re-running Add Fur on it makes nothing new
    add_fur(c, shells=4, auto_shells=False)
    fc = coat(c)
    assert O.materials_of(fc) == O.materials_of(fa)
    before = datablock_names()
    add_fur(c, shells=4, auto_shells=False)
    assert O.materials_of(coat(c)) == O.materials_of(fa) and datablock_names() == before
    # removing the coat the datablocks are named after hands them to the coat still using them
    activate(fa)
    bpy.ops.pelt.remove_fur()
    assert all(x.name for x in O.owned(fc)) and len(evaluated(fc).vertices) > 0
    assert all(m is not None and m.original in O.materials_of(fc) for m in evaluated(fc).materials)
    assert not any(n.startswith("Pelt A Fur") for names in pelt_datablocks().values() for n in names)
    for obj in (fb, fc):
        activate(obj)
        bpy.ops.pelt.remove_fur()
    assert not any(pelt_datablocks().values())


@pytest.mark.parametrize("names", [("A", "A Fur Hat"), ("X" * 40, "X" * 40 + "Y" * 20)])
def test_sharing_never_depends_on_names(names, blender):
    # "A" and "A Fur Hat": the old hand-over renamed by string replacement and lost live material edits;
    # names over 63 bytes are cut by Blender 4.5, which broke any name-based lookup
    import bpy
    first, second = (sphere(8, 4, name=n) for n in names)
    for obj in (first, second):
        add_fur(obj, shells=4, auto_shells=False)
    f1, f2 = coat(first), coat(second)
    assert O.materials_of(f1) == O.materials_of(f2)
    f1.name = "Renamed"                 # names are for people
    f2.pelt.shininess = 250.0           # its own lookup texture, lights and materials now
    assert f2.pelt.lut != f1.pelt.lut and not set(O.materials_of(f2)) & set(O.materials_of(f1))
    assert all(m.node_tree.nodes["Pelt Lights"].node_tree == f2.pelt.lights for m in O.materials_of(f2))
    activate(f1)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    f2.pelt.shininess = 40.0            # live edits still reach the survivor's lookup texture
    lut = np.empty(len(f2.pelt.lut.pixels), np.float32)
    f2.pelt.lut.pixels.foreach_get(lut)
    expected = blender.furgen.anisotropic_lut(size=f2.pelt.lut.size[0], shininess=40.0)
    np.testing.assert_allclose(lut.reshape(expected.shape), expected, atol=1e-6)
    assert len(evaluated(f2).vertices) > 0 and all(x is not None for x in O.owned(f2))
    activate(f2)
    bpy.ops.pelt.bake_to_mesh()
    assert len(f2.data.materials) == 2 and all(m.users for m in f2.data.materials)


def test_a_coat_given_its_own_look_keeps_the_wrapper_its_materials_were_built_with():
    # A file's coats may come from an older Pelt, whose wrapper and materials agree on attributes the
    # current ones do not (pelt_density became pelt_bare). A coat taking its own copies of shared
    # materials (a shininess change) must take a copy of their wrapper too, not a new build: marked
    # here by a node the current build does not make
    first, second = (sphere(8, 4, name=n) for n in ("First", "Second"))
    for obj in (first, second):
        add_fur(obj, shells=4, auto_shells=False)
    f1, f2 = coat(first), coat(second)
    shared = f1.pelt.wrapper
    assert f2.pelt.wrapper == shared
    shared.nodes.new("NodeFrame").label = "built by an older Pelt"
    f2.pelt.shininess = 250.0
    own = f2.pelt.wrapper
    assert own != shared and f1.pelt.wrapper == shared and f2.modifiers["Pelt"].node_group == own
    assert any(n.label == "built by an older Pelt" for n in own.nodes)
    worn = [n.inputs["Material"].default_value for n in own.nodes if n.bl_idname == "GeometryNodeSetMaterial"]
    assert sorted(m.name for m in worn) == sorted(m.name for m in O.materials_of(f2))
    assert not set(worn) & set(O.materials_of(f1))
    assert {m.original for m in evaluated(f2).materials} == set(O.materials_of(f2))


def test_bake_to_mesh_keeps_uvs_attributes_and_materials():
    import bpy
    no_camera()
    s = sphere(12, 6)
    t = sphere(12, 6, name="Other")
    add_fur(s, shells=4, auto_shells=False)
    add_fur(t, shells=4, auto_shells=False)   # shares everything with the first
    fur, other = coat(s), coat(t)
    live = evaluated(fur)
    n, mats = len(live.vertices), [m.name if m else None for m in live.materials]
    activate(fur)
    assert bpy.ops.pelt.bake_to_mesh() == {"FINISHED"}
    assert len(fur.modifiers) == 0 and len(fur.data.vertices) == n
    assert [m.name if m else None for m in fur.data.materials] == mats
    assert A.UV in fur.data.uv_layers and A.HEIGHT in fur.data.attributes
    s.scale = (2, 2, 2)   # no longer live
    assert len(evaluated(fur).vertices) == n
    # the other coat keeps working, and its edits leave the baked mesh's look alone
    other.pelt.root_color = (1.0, 0.0, 0.0)
    other.pelt.shininess = 300.0
    assert tuple(fur["pelt_root_color"]) != (1.0, 0.0, 0.0) and fur.pelt.lut != other.pelt.lut
    assert len(evaluated(other).vertices) > 0




@pytest.mark.render
def test_coat_renders_the_same_without_pelt_installed(tmp_path):
    # a scene where the fur plainly shows: a furry sphere against a dark background, nothing in front
    import subprocess
    import sys
    import bpy
    from devtools.scenes import render_image
    scene = bpy.context.scene
    for o in list(bpy.data.objects):
        if o.type == "MESH":
            bpy.data.objects.remove(o)
    s = sphere(24, 12)
    aim_camera(scene.camera, 5)
    black_world(scene)
    add_fur(s, preset="shaggy", shells=8, auto_shells=True, height=0.4)
    fur = coat(s)
    scene.render.film_transparent = True
    fur.hide_render = True
    bare = render_image(scene, size=48, samples=2, shadows=False)
    fur.hide_render = False
    image = render_image(scene, size=48, samples=2, shadows=False)
    # the fur plainly shows: a fringe of at least 40 pixels' worth of coverage beyond the bare sphere
    outside = bare[..., 3] < 0.5
    assert (image[..., 3] - bare[..., 3])[outside].sum() > 40
    path = str(tmp_path / "fur.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    out = tmp_path / "again.png"
    r = subprocess.run([sys.executable, "-c", RENDER_WITHOUT_PELT, path, str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    img = bpy.data.images.load(str(out))
    again = np.empty(48 * 48 * 4, np.float32)
    img.pixels.foreach_get(again)
    again = again.reshape(48, 48, 4)
    assert np.abs(again - image).mean() < 0.01                        # and renders the same without Pelt


def test_choosing_a_preset_changes_the_coat(blender):
    import json
    s = sphere(12, 6, name="Bunny")
    add_fur(s, preset="velvet")
    fur = coat(s)
    key, height = fur.pelt.texture_key, fur.pelt.height
    colour = np.array(fur.pelt.color_image.pixels[:])
    fur.pelt.preset = "shaggy"   # the settings change at once, the textures follow in steps on a timer
    blender.addon.live.flush()
    shaggy = blender.furgen.PRESETS["shaggy"]
    assert json.loads(fur.pelt.params_json) == shaggy.to_json()
    assert fur.pelt.height == pytest.approx(shaggy.max_height) != pytest.approx(height)
    assert fur.pelt.slices == shaggy.shells and fur.pelt.resolution == str(shaggy.resolution)
    assert fur.pelt.texture_key != key and fur.pelt.texture_key == PA.texture_key(fur)
    new = np.array(fur.pelt.color_image.pixels[:])
    assert new.shape != colour.shape or not np.array_equal(new, colour)   # the textures were baked again
    assert not any(".00" in n for names in datablock_names().values() for n in names)


# The demo bear's evaluated coat at frames 1 and 24 of its 24-frame head turn, as evaluated on
# 2026-12-18 at f9eb30e (before issue 28's speed work): every 16th vertex, and the whole coat's vertex
# count and per-axis sums of positions and of their squares. A faster coat must not move a vertex.
PINNED_POSITIONS = os.path.join(os.path.dirname(__file__), "pinned", "demo_coat_positions.npz")


def test_the_demo_coat_keeps_its_pinned_positions(blender):
    from devtools.scenes import demo_bear
    scene, _bear, fur, _ = demo_bear(blender, "--frames", "24")
    pinned = np.load(PINNED_POSITIONS)
    for frame in (1, 24):
        scene.frame_set(frame)
        p = positions(evaluated(fur))
        moments = pinned[f"frame{frame}_moments"]
        assert len(p) == int(moments[0]), frame
        # float32 rounding, not a moved vertex: tens of ulps of coordinates up to 2.3 units in size (the
        # skinned skin's arithmetic differs between CPUs: 2.9e-6 at most on an AMD EPYC, 0 on the machine
        # that pinned them; a lift that turns the lean or the height moves vertices by 1e-3 and more)
        np.testing.assert_allclose(p[::16], pinned[f"frame{frame}_every_16th"], rtol=0, atol=1e-5, err_msg=f"frame {frame}")
        p64 = p.astype(np.float64)
        np.testing.assert_allclose(np.concatenate([p64.sum(axis=0), (p64 * p64).sum(axis=0)]), moments[1:],
                                   rtol=1e-6, atol=1e-6 * len(p), err_msg=f"frame {frame}")
