"""Simplify Skin: the shells and fins grow from the surface un-subdivided (a Decimate modifier, Un-Subdivide,
before the coat's own), for dense meshes whose edges are far smaller on screen than the fur."""

import numpy as np
import pytest

import attributes as A
from devtools.scenes import activate, evaluated, positions, preferences

pytestmark = pytest.mark.usefixtures("blender")

SHELLS = 8


def dense_surface(levels=4):
    """A smooth UV sphere (16 x 8) subdivided ``levels`` times (applied), as a production mesh is."""
    import bpy
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
    skin = bpy.context.active_object
    sub = skin.modifiers.new("Subdivision", "SUBSURF")
    sub.levels = levels
    bpy.ops.object.modifier_apply(modifier=sub.name)
    bpy.ops.object.shade_smooth()
    return skin


def furry(pelt, skin, **kw):
    import bpy
    activate(skin)
    assert bpy.ops.pelt.add_fur(preset="bear", resolution=32, shells=SHELLS, auto_shells=False, **kw) == {"FINISHED"}
    return pelt.addon.coat.owners.coat_of(skin)


def unsubdivided(skin, iterations):
    """The surface as Blender's Decimate (Un-Subdivide) leaves it: (vertex positions, edge count)."""
    import bpy
    mod = skin.modifiers.new("Check", "DECIMATE")
    mod.decimate_type, mod.iterations = "UNSUBDIV", iterations
    me = skin.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    out = positions(me), len(me.edges)
    skin.modifiers.remove(mod)
    return out


def skin_groups():
    import bpy
    return [g for g in bpy.data.node_groups if "pelt_skin_version" in g]


def fin_roots(me):
    """Positions of the coat's fin vertices at the skin (height 0 on fin faces)."""
    kind = np.empty(len(me.polygons), np.int32)
    me.attributes[A.KIND].data.foreach_get("value", kind)
    loops = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", loops)
    starts = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_start", starts)
    fin_vertices = np.unique(loops[(starts[kind == A.KIND_FIN][:, None] + np.arange(4)).ravel()])
    height = np.empty(len(me.vertices), np.float32)
    me.attributes[A.HEIGHT].data.foreach_get("value", height)
    return positions(me)[fin_vertices[height[fin_vertices] < 0.5]]


def test_the_coat_grows_from_the_unsubdivided_skin_and_goes_back_whole(pelt):
    from furgen import coat_vertex_count
    skin = dense_surface()
    fur = furry(pelt, skin)
    whole = len(evaluated(fur).vertices)
    assert [m.name for m in fur.modifiers] == ["Pelt"]
    coarse, coarse_edges = unsubdivided(skin, 2)
    assert len(coarse) < len(skin.data.vertices) / 3   # the check itself: Un-Subdivide did thin this mesh

    fur.pelt.skin_simplify = 2
    assert [m.name for m in fur.modifiers] == ["Pelt Skin", "Pelt Simplify", "Pelt"]
    me = evaluated(fur)
    assert len(me.vertices) == coat_vertex_count(len(coarse), coarse_edges, SHELLS, True)
    # the coarse skin keeps surface vertices where they were: every fin stands on one of them
    roots = fin_roots(me)
    assert len(roots) == len(coarse)
    gap = np.linalg.norm(roots[:, None, :] - coarse[None, :, :], axis=2).min(axis=1)
    assert gap.max() < 1e-5

    fur.pelt.skin_simplify = 2   # set again, and another setting changed: still one of each
    fur.pelt.fins = False
    fur.pelt.fins = True
    assert [m.name for m in fur.modifiers] == ["Pelt Skin", "Pelt Simplify", "Pelt"]

    fur.pelt.skin_simplify = 0
    assert [m.name for m in fur.modifiers] == ["Pelt"]
    assert len(evaluated(fur).vertices) == whole
    assert not skin_groups()


def test_simplify_skin_keeps_the_density_mask_and_is_off_while_the_fur_moves(pelt):
    import bpy
    skin = dense_surface(3)
    x = positions(skin.data)[:, 0]
    group = skin.vertex_groups.new(name="Bare Left")
    group.add([int(i) for i in np.flatnonzero(x > 0)], 1.0, "REPLACE")
    fur = furry(pelt, skin, skin_simplify=1)
    assert fur.pelt.skin_simplify == 1 and fur.modifiers.find("Pelt Simplify") == 1
    fur.pelt.density_mask = "Bare Left"
    me = evaluated(fur)
    assert len(me.vertices) > 0
    roots = fin_roots(me)
    assert roots[:, 0].min() > -0.2   # no fur grows far into the masked half (its faces' edges only)

    fur.pelt.density_mask = ""
    # an attribute and the UV map reach the coat through the coarse skin too: a Colour Source colour
    paint = skin.data.attributes.new("Paint", "FLOAT_COLOR", "POINT")
    paint.data.foreach_set("color", np.tile([0.8, 0.1, 0.05, 1.0], len(skin.data.vertices)).astype(np.float32))
    fur.pelt.color_attribute = "Paint"
    fur.pelt.color_source = "ATTRIBUTE"
    me = evaluated(fur)
    colour = np.empty(len(me.vertices) * 4, np.float32)
    me.attributes[A.COLOR].data.foreach_get("color", colour)
    np.testing.assert_allclose(colour.reshape(-1, 4)[:, :3], [[0.8, 0.1, 0.05]] * len(me.vertices), atol=1e-5)
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.attributes[A.UV].data.foreach_get("vector", uv)
    assert np.ptp(uv.reshape(-1, 2), axis=0).min() > 1.0   # tiles across the skin, not one point of it
    fur.pelt.color_source = "COAT"
    simplified = len(evaluated(fur).vertices)
    fur.pelt.motion_droop = 0.3   # motion keeps its state per vertex of the whole surface
    assert "Pelt Simplify" not in fur.modifiers and "Pelt Motion" in fur.modifiers
    moving = len(evaluated(fur).vertices)
    assert moving > 1.5 * simplified
    fur.pelt.motion_droop = 0.0
    assert fur.modifiers.find("Pelt Simplify") == 1
    assert len(evaluated(fur).vertices) == simplified

    activate(fur)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    assert not skin_groups()


def test_the_vertex_limit_counts_the_simplified_skin(pelt):
    from furgen import coat_vertex_count
    skin = dense_surface(3)
    life = pelt.addon.coat.life
    whole = coat_vertex_count(len(skin.data.vertices), len(skin.data.edges), SHELLS, True)
    overrides = {"shells": SHELLS, "auto_shells": False}
    with pytest.raises(pelt.addon.coat.owners.PeltError, match="over the limit"):
        life.plan(skin, overrides=overrides, vertex_limit=whole // 2)
    life.plan(skin, overrides=dict(overrides, skin_simplify=2), vertex_limit=whole // 2)


def test_unsubdividing_keeps_the_same_vertices_when_the_surface_deforms(pelt):
    """What the docs promise an animated surface: Un-Subdivide picks its vertices by topology alone."""
    skin = dense_surface(3)
    rest = positions(skin.data)

    def kept(reference):
        coarse, _edges = unsubdivided(skin, 2)
        return np.sort(np.linalg.norm(coarse[:, None, :] - reference[None, :, :], axis=2).argmin(axis=1))

    before = kept(rest)
    jittered = rest + np.random.default_rng(0).normal(0.0, 0.02, rest.shape).astype(np.float32)
    skin.data.vertices.foreach_set("co", jittered.ravel())
    skin.data.update()
    assert np.array_equal(kept(jittered), before)


def test_the_shot_is_measured_on_the_whole_skin_and_the_skin_simplified_again(pelt):
    """The shot scan skips the Decimate while it measures (it would only cost time) and brings it back."""
    import bpy
    skin = dense_surface(3)
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location, cam.rotation_euler = (0.0, -5.0, 0.0), (1.5708, 0.0, 0.0)
    scene.frame_start = scene.frame_end = 1
    activate(skin)
    assert bpy.ops.pelt.add_fur(preset="bear", resolution=32, skin_simplify=1) == {"FINISHED"}
    fur = pelt.addon.coat.owners.coat_of(skin)
    simplified = len(evaluated(fur).vertices)
    decimating = []   # the Decimate's state on each frame the scan steps to (its last: the frame put back)

    def record(_scene, *_args):
        decimating.append(fur.modifiers["Pelt Simplify"].show_viewport)

    bpy.app.handlers.frame_change_post.append(record)
    try:
        whole_count = pelt.addon.coat.shot.scan_shot(scene, [fur])[fur.name]
    finally:
        bpy.app.handlers.frame_change_post.remove(record)
    assert len(decimating) >= 2 and not any(decimating[:-1]), decimating
    fur.pelt.skin_simplify = 0
    assert pelt.addon.coat.shot.scan_shot(scene, [fur])[fur.name] == whole_count > 0
    fur.pelt.skin_simplify = 1
    pelt.addon.coat.shot.scan_shot(scene, [fur])
    assert fur.modifiers["Pelt Simplify"].show_viewport
    assert len(evaluated(fur).vertices) == simplified


def test_bake_fur_to_mesh_keeps_the_simplified_coat_and_drops_its_modifiers(pelt):
    import bpy
    skin = dense_surface(3)
    fur = furry(pelt, skin, skin_simplify=1)
    simplified = positions(evaluated(fur))
    activate(fur)
    assert bpy.ops.pelt.bake_to_mesh() == {"FINISHED"}
    assert [m.name for m in fur.modifiers] == []
    baked = positions(evaluated(fur))
    assert baked.shape == simplified.shape and np.allclose(baked, simplified)
    assert not skin_groups()


def test_add_fur_simplifies_a_new_coat_until_it_fits_the_vertex_budget(pelt):
    """The Vertex Budget preference: the fewest un-subdivisions whose estimate fits, reported; a level
    asked for wins; a coat Add Fur runs on again keeps its own; 0 turns the budget off."""
    import bpy
    from furgen import coat_vertex_count
    skin = dense_surface(3)
    whole = coat_vertex_count(len(skin.data.vertices), len(skin.data.edges), SHELLS, True)
    prefs = preferences()
    prefs.vertex_budget = whole // 3   # level 1 (about half) is over it, level 2 (a quarter) fits
    fur = furry(pelt, skin)
    assert fur.pelt.skin_simplify == 2
    assert len(evaluated(fur).vertices) == coat_vertex_count(len(unsubdivided(skin, 2)[0]), 0, SHELLS, True)
    fur.pelt.skin_simplify = 1   # the artist's choice stays when Add Fur runs on the coat again
    furry(pelt, skin)
    assert fur.pelt.skin_simplify == 1
    activate(skin)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    assert furry(pelt, skin, skin_simplify=0).pelt.skin_simplify == 0   # asked for: the budget is not consulted
    bpy.ops.pelt.remove_fur()
    prefs.vertex_budget = 0
    assert furry(pelt, skin).pelt.skin_simplify == 0
    bpy.ops.pelt.remove_fur()
    prefs.vertex_budget = whole   # it fits whole: the default mesh sizes never simplify
    assert furry(pelt, skin).pelt.skin_simplify == 0


def test_the_budget_level_is_the_least_that_fits(pelt):
    from furgen import coat_vertex_count
    skin = dense_surface(3)
    life = pelt.addon.coat.life
    overrides = {"shells": SHELLS, "auto_shells": False}
    v = len(skin.data.vertices)
    estimates = [coat_vertex_count(-(-v // 2 ** k), 0, SHELLS, True) for k in range(7)]
    for level in range(4):
        assert life.budget_skin_level(skin, overrides=overrides, budget=estimates[level]) == level
        assert life.budget_skin_level(skin, overrides=overrides, budget=estimates[level] - 1) == level + 1
    assert life.budget_skin_level(skin, overrides=overrides, budget=1) == 6   # the deepest, where nothing fits
    auto = {"max_shells": 4}   # Auto Shells: the most it may draw counts
    assert life.budget_skin_level(skin, overrides=auto, budget=coat_vertex_count(v, 0, 4, True)) == 0
    with pytest.raises(pelt.addon.coat.owners.PeltError, match="unknown preset"):
        life.budget_skin_level(skin, preset="nope", overrides=overrides)
