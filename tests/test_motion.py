"""Fur that moves: droop, wind and inertia in their own modifier, the spring against furgen's numpy
reference, stability at every extreme (no NaN, nothing further than the fur height from the still
coat at the same frame), and a bake that renders any frame alone where Pelt is not installed."""

import shutil
import subprocess
import sys

import numpy as np
import pytest

from devtools.scenes import RENDER_WITHOUT_PELT, activate, bat_pack, attribute, evaluated, positions, render_image, sphere

pytestmark = pytest.mark.usefixtures("blender")

O = A = MO = None
HEIGHT = 0.2


@pytest.fixture(autouse=True)
def modules(blender):
    global O, A, MO
    O, A, MO = blender.addon.coat.owners, blender.attributes, blender.addon.geometry.motion


def furry(name="Mover", **motion):
    """A sphere with a 4-shell coat (the top shell at height 1) and the given motion settings."""
    import bpy
    s = sphere(12, 6, name=name)
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=32, shells=4, auto_shells=False) == {"FINISHED"}
    fur = O.coat_of(s)
    fur.pelt.height = HEIGHT
    for key, value in motion.items():
        setattr(fur.pelt, f"motion_{key}", value)
    return s, fur


def still_twin(s):
    """The same surface (same mesh and animation) with a coat that does not move: the reference."""
    import bpy
    twin = bpy.data.objects.new(s.name + " Still", s.data)
    bpy.context.scene.collection.objects.link(twin)
    if s.animation_data and s.animation_data.action:
        twin.animation_data_create()
        twin.animation_data.action = s.animation_data.action
        if hasattr(s.animation_data, "action_slot") and s.animation_data.action_slot is not None:
            twin.animation_data.action_slot = s.animation_data.action_slot
    activate(twin)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=32, shells=4, auto_shells=False) == {"FINISHED"}
    coat = O.coat_of(twin)
    coat.pelt.height = HEIGHT
    return twin, coat


def deviation(fur, still):
    """Largest distance of the moving coat's vertices from the still coat's (both in object space)."""
    on, off = positions(evaluated(fur)), positions(evaluated(still))
    assert on.shape == off.shape
    assert np.isfinite(on).all(), "NaN or infinity in the coat"
    return np.linalg.norm(on - off, axis=1)


def key_location(obj, frames_and_places, constant=False):
    for frame, place in frames_and_places:
        obj.location = place
        obj.keyframe_insert("location", frame=frame)
    for fc in _fcurves(obj):
        for k in fc.keyframe_points:
            k.interpolation = "CONSTANT" if constant else "LINEAR"


def _fcurves(obj):
    action = obj.animation_data.action
    if hasattr(action, "fcurves") and len(action.fcurves):
        return list(action.fcurves)
    return [fc for layer in action.layers for strip in layer.strips for bag in strip.channelbags for fc in bag.fcurves]


# --- what each part does ------------------------------------------------------------------------------

def test_no_motion_costs_nothing_and_the_modifier_comes_and_goes_with_the_settings():
    import bpy
    s, fur = furry()
    assert [m.name for m in fur.modifiers] == ["Pelt"] and A.VERTEX not in evaluated(fur).attributes
    fur.pelt.motion_droop = 0.5
    assert [m.name for m in fur.modifiers] == ["Pelt", MO.MODIFIER] and A.VERTEX in evaluated(fur).attributes
    assert not any(n.bl_idname in ("GeometryNodeSimulationInput", "GeometryNodeInputSceneTime")
                   for n in fur.modifiers[MO.MODIFIER].node_group.nodes)   # droop alone does not re-evaluate per frame
    fur.pelt.motion_inertia = 0.5
    assert any(n.bl_idname == "GeometryNodeSimulationInput" for n in fur.modifiers[MO.MODIFIER].node_group.nodes)
    fur.pelt.motion_droop = fur.pelt.motion_inertia = 0.0
    assert [m.name for m in fur.modifiers] == ["Pelt"] and A.VERTEX not in evaluated(fur).attributes
    assert not [g for g in bpy.data.node_groups if MO.TAG in g]


def test_droop_bends_the_tips_down_along_the_skin_roots_stay_and_the_sheen_follows():
    s, fur = furry(droop=1.0)
    twin, still = still_twin(s)
    me = evaluated(fur)
    d = deviation(fur, still)
    height = attribute(me, A.HEIGHT)
    assert d[height < 1e-6].max() < 1e-6                      # roots (fin bottoms) do not move
    assert d.max() <= HEIGHT * (1 + 1e-4) and d.max() > 0.5 * HEIGHT
    moved = positions(me) - positions(evaluated(still))
    side = np.abs(attribute(me, A.BASE_NORMAL)[:, 2]) < 0.5   # on the sphere's sides gravity lies along the skin
    tips = side & (height > 0.99)
    assert (moved[tips, 2] < -0.3 * HEIGHT).all()
    assert (attribute(me, A.TANGENT)[tips, 2] < attribute(evaluated(still), A.TANGENT)[tips, 2] - 0.1).all()
    # stiffer hair bends nearer the tip: half way up it moves less
    mid = side & (np.abs(height - 0.5) < 1e-3)
    soft = np.abs(moved[mid, 2]).mean()
    fur.pelt.motion_stiffness = 1.0
    stiff = np.abs((positions(evaluated(fur)) - positions(evaluated(still)))[mid, 2]).mean()
    assert stiff < 0.5 * soft


def test_droop_and_wind_add_to_inertia_and_the_state_holds_only_the_springs():
    import bpy
    s, fur = furry(droop=0.5, wind=0.5)
    twin, still = still_twin(s)
    bpy.context.scene.frame_set(7)
    without = positions(evaluated(fur)) - positions(evaluated(still))
    assert np.abs(without).max() > 0.1 * HEIGHT
    fur.pelt.motion_wind = 0.0
    droop_alone = positions(evaluated(fur)) - positions(evaluated(still))
    assert np.abs(without - droop_alone).max() > 0.01 * HEIGHT    # the wind adds its own part
    fur.pelt.motion_wind = 0.5
    fur.pelt.motion_inertia = 1.0                  # a still surface: no lag, droop and wind stay as they were
    for frame in range(1, 8):                      # (the simulation runs from the start)
        bpy.context.scene.frame_set(frame)
        evaluated(fur)
    np.testing.assert_allclose(positions(evaluated(fur)) - positions(evaluated(still)), without, atol=1e-6)
    tree = fur.modifiers[MO.MODIFIER].node_group
    out = next(n for n in tree.nodes if n.bl_idname == "GeometryNodeSimulationOutput")
    names, node = set(), out.inputs["Geometry"].links[0].from_node
    while node.bl_idname == "GeometryNodeRemoveAttribute":   # what the state drops before it is stored
        names.add(node.inputs["Name"].default_value)
        node = node.inputs["Geometry"].links[0].from_node
    assert {"pelt_m_tip", "pelt_m_limit", "pelt_m_normal", "pelt_m_reach"} <= names


def test_wind_moves_neighbours_together_and_changes_over_time():
    import bpy
    s, fur = furry(wind=1.0)
    twin, still = still_twin(s)
    scene = bpy.context.scene
    scene.frame_set(1)
    a = positions(evaluated(fur)) - positions(evaluated(still))
    assert deviation(fur, still).max() <= HEIGHT * (1 + 1e-4)
    scene.frame_set(40)
    b = positions(evaluated(fur)) - positions(evaluated(still))
    height = attribute(evaluated(fur), A.HEIGHT)
    tips = height > 0.99
    assert np.abs(a[tips]).max() > 0.05 * HEIGHT and np.abs(b - a)[tips].max() > 0.02 * HEIGHT
    # the field is smooth in space: with gusts much larger than the sphere every tip moves alike
    fur.pelt.motion_gust_size = 100.0
    c = (positions(evaluated(fur)) - positions(evaluated(still)))[tips]
    fur.pelt.motion_gust_size = 0.05
    e = (positions(evaluated(fur)) - positions(evaluated(still)))[tips]
    spread = lambda x: np.linalg.norm(x - x.mean(axis=0), axis=1).mean() / max(np.linalg.norm(x, axis=1).mean(), 1e-9)  # noqa: E731
    assert spread(c) < spread(e)


def test_inertia_lags_and_settles_as_the_numpy_spring_does(blender):
    import bpy
    motion = blender.furgen.motion
    s, fur = furry(inertia=1.0, spring=2.0, damping=0.2)
    scene = bpy.context.scene
    scene.render.fps = 24
    key_location(s, [(1, (0.0, 0.0, 0.0)), (9, (0.4, 0.0, 0.0))])   # 0.05 a frame, then still
    twin, still = still_twin(s)
    o = np.zeros((1, 3))
    v = np.zeros((1, 3))
    seen, expected = [], []
    for frame in range(1, 61):
        scene.frame_set(frame)
        me = evaluated(fur)
        tips = attribute(me, A.HEIGHT) > 0.99
        seen.append((positions(me) - positions(evaluated(still)))[tips].mean(axis=0))
        if frame > 1:
            step = np.array([[0.05, 0.0, 0.0]]) if frame <= 9 else np.zeros((1, 3))
            o, v = motion.spring_step(o, v, step, 1 / 24, 2.0, 0.2, HEIGHT)
        expected.append(o[0])
    seen, expected = np.array(seen), np.array(expected)
    np.testing.assert_allclose(seen, expected, atol=2e-4)
    lag = np.linalg.norm(seen, axis=1)
    assert seen[5, 0] < -0.02                               # the tips trail behind the motion
    assert lag.max() > 0.1 * HEIGHT and lag[-5:].max() < 0.1 * lag.max()   # and settle


def test_droop_follows_world_gravity_on_a_turned_and_scaled_surface():
    # The surface turned on its side and scaled 3x: the tips still sag towards world -Z, by the droop
    # times the fur's world height (3x its local height), and the coat's local offsets equal the
    # unscaled coat's turned into the surface's frame.
    import math
    import bpy
    s, fur = furry(droop=1.0)
    twin, still = still_twin(s)
    for obj in (s, twin):
        obj.rotation_euler = (math.radians(90.0), 0.0, 0.0)
        obj.scale = (3.0, 3.0, 3.0)
    bpy.context.view_layer.update()
    me = evaluated(fur)
    world = np.array(fur.matrix_world)
    moved_local = positions(me) - positions(evaluated(still))
    moved = moved_local @ world[:3, :3].T
    height = attribute(me, A.HEIGHT)
    normal_world = attribute(me, A.BASE_NORMAL) @ world[:3, :3].T
    normal_world /= np.linalg.norm(normal_world, axis=1, keepdims=True)
    tips = height > 0.99
    gravity = np.array([0.0, 0.0, -1.0])
    along_skin = gravity - normal_world * (normal_world @ gravity)[:, None]   # gravity's part along the skin
    np.testing.assert_allclose(moved[tips], 3.0 * HEIGHT * along_skin[tips], atol=2e-3 * HEIGHT)
    assert np.linalg.norm(moved[tips], axis=1).max() > 2.5 * HEIGHT          # in world units: 3x the local height


def test_inertia_follows_a_surface_carried_through_the_world_by_its_parent(blender):
    # Nothing on the surface itself moves: an empty it is parented to does. The tips lag in world
    # space as furgen's spring says, for the world motion of the surface.
    import bpy
    motion = blender.furgen.motion
    s, fur = furry(inertia=1.0, spring=2.0, damping=0.2)
    twin, still = still_twin(s)
    carrier = bpy.data.objects.new("Carrier", None)
    bpy.context.scene.collection.objects.link(carrier)
    for obj in (s, twin):
        obj.parent = carrier
    carrier.scale = (2.0, 2.0, 2.0)
    scene = bpy.context.scene
    scene.render.fps = 24
    key_location(carrier, [(1, (0.0, 0.0, 0.0)), (9, (0.8, 0.0, 0.0))])   # 0.1 a frame in the world
    o, v = np.zeros((1, 3)), np.zeros((1, 3))
    for frame in range(1, 13):
        scene.frame_set(frame)
        me = evaluated(fur)
        tips = attribute(me, A.HEIGHT) > 0.99
        seen = ((positions(me) - positions(evaluated(still)))[tips] @ np.array(fur.matrix_world)[:3, :3].T).mean(axis=0)
        if frame > 1:
            step = np.array([[0.1, 0.0, 0.0]]) if frame <= 9 else np.zeros((1, 3))
            o, v = motion.spring_step(o, v, step, 1 / 24, 2.0, 0.2, 2.0 * HEIGHT)
        np.testing.assert_allclose(seen, o[0], atol=4e-4)
    assert np.abs(o).max() > 0.05 * HEIGHT


# --- stable at the extremes -----------------------------------------------------------------------

EXTREMES = {
    "teleport 1000 units": dict(settings={"inertia": 1.0}, path=[(1, (0, 0, 0)), (5, (0, 0, 0)), (6, (1000.0, 0, 0))], constant=True),
    "damping 0": dict(settings={"inertia": 1.0, "damping": 0.0}),
    "damping at its maximum": dict(settings={"inertia": 1.0, "damping": 10.0}),
    "no spring": dict(settings={"inertia": 1.0, "spring": 0.0}),
    "the stiffest spring": dict(settings={"inertia": 1.0, "spring": 50.0, "damping": 0.0}),
    "wind at its maximum": dict(settings={"wind": 1.0, "gust_speed": 100.0, "gust_size": 1e-4, "inertia": 1.0}),
    "everything at once": dict(settings={"droop": 1.0, "wind": 1.0, "inertia": 1.0, "stiffness": 1.0}),
    "1 fps": dict(settings={"inertia": 1.0, "spring": 50.0}, fps=1),
    "240 fps": dict(settings={"inertia": 1.0, "spring": 50.0}, fps=240),
}


@pytest.mark.parametrize("case", list(EXTREMES))
def test_motion_stays_finite_and_within_the_fur_height(case):
    import bpy
    spec = EXTREMES[case]
    s, fur = furry(**spec["settings"])
    scene = bpy.context.scene
    scene.render.fps = spec.get("fps", 24)
    key_location(s, spec.get("path", [(1, (0, 0, 0)), (4, (3.0, 0, 0)), (7, (0, 2.0, 1.0))]), constant=spec.get("constant", False))
    twin, still = still_twin(s)
    for frame in range(1, 16):
        scene.frame_set(frame)
        assert deviation(fur, still).max() <= HEIGHT * (1 + 1e-4), (case, frame)


def test_frame_jumps_skips_and_a_late_start_frame_stay_bounded():
    import bpy
    s, fur = furry(inertia=1.0, wind=0.5)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 7, 40
    key_location(s, [(7, (0, 0, 0)), (12, (2.0, 0, 0)), (20, (0, 0, 0))])
    twin, still = still_twin(s)
    for frame in (7, 8, 9, 14, 30, 11, 25, 7, 40, 8, 9, 10):   # forward, skipping, backward, to the start, past the end
        scene.frame_set(frame)
        assert deviation(fur, still).max() <= HEIGHT * (1 + 1e-4), frame


def test_a_changed_vertex_count_restarts_the_motion_with_a_warning():
    # The state is kept per surface vertex: when the count changes it starts again from rest, so on
    # the frame of the change the coat is exactly the still coat (a state carried over by index would
    # hold tips where other vertices had them).
    import bpy
    s, fur = furry(inertia=1.0)
    scene = bpy.context.scene
    key_location(s, [(1, (0, 0, 0)), (8, (2.0, 0, 0))])
    twin, still = still_twin(s)
    for frame in range(1, 5):
        scene.frame_set(frame)
        evaluated(fur)
    assert deviation(fur, still).max() > 0.1 * HEIGHT              # lagging before the change
    for obj in (s, twin):                                          # the surface gains vertices mid-animation
        obj.modifiers.new("More", "SUBSURF").levels = 1
    scene.frame_set(5)
    assert deviation(fur, still).max() < 1e-5                     # restarted from rest
    warnings = [w.message for w in fur.modifiers[MO.MODIFIER].node_warnings]
    assert any("vertex count changed" in m for m in warnings), warnings
    scene.frame_set(6)
    assert 0.0 < deviation(fur, still).max() <= HEIGHT * (1 + 1e-4)   # and runs on from there


def test_the_coat_removed_and_added_again_mid_animation_starts_clean():
    import bpy
    s, fur = furry(inertia=1.0)
    scene = bpy.context.scene
    key_location(s, [(1, (0, 0, 0)), (10, (3.0, 0, 0))])
    for frame in range(1, 6):
        scene.frame_set(frame)
        evaluated(fur)
    activate(fur)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    assert not [g for g in bpy.data.node_groups if MO.TAG in g]
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=32, shells=4, auto_shells=False) == {"FINISHED"}
    fur = O.coat_of(s)
    fur.pelt.height = HEIGHT
    fur.pelt.motion_inertia = 1.0
    twin, still = still_twin(s)
    for frame in range(6, 12):
        scene.frame_set(frame)
        assert deviation(fur, still).max() <= HEIGHT * (1 + 1e-4), frame


# --- farm-safe -------------------------------------------------------------------------------------

def test_bake_motion_needs_a_saved_file_and_inertia():
    import bpy
    s, fur = furry(droop=0.5)
    activate(fur)
    with pytest.raises(RuntimeError, match="no inertia to bake"):
        bpy.ops.pelt.bake_motion()
    fur.pelt.motion_inertia = 1.0
    with pytest.raises(RuntimeError, match="save the file first"):
        bpy.ops.pelt.bake_motion()


@pytest.mark.render
def test_a_baked_frame_renders_alone_without_pelt_as_it_played(tmp_path):
    import bpy
    for o in list(bpy.data.objects):
        if o.type == "MESH":
            bpy.data.objects.remove(o)
    s, fur = furry(inertia=1.0, spring=1.0, damping=0.1)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 12
    key_location(s, [(1, (0, 0, 0)), (8, (1.2, 0, 0))])
    path = tmp_path / "baked.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    activate(fur)
    assert bpy.ops.pelt.bake_motion() == {"FINISHED"} and fur.pelt.motion_baked
    scene.frame_set(10)
    played = positions(evaluated(fur)).copy()
    here = render_image(scene, size=48, samples=1, shadows=False)   # (saved with it: the farm renders alike)
    scene.render.image_settings.file_format = "PNG"
    bpy.ops.wm.save_mainfile()
    # packed as a farm ships it (Blender Asset Tracer), the studio's folder gone: the bake travels inside
    studio = tmp_path / "studio"
    studio.mkdir()
    shutil.copy(path, studio / "baked.blend")
    packed = bat_pack(studio / "baked.blend", tmp_path / "farm")
    shutil.rmtree(studio)
    out = tmp_path / "farm.png"
    r = subprocess.run([sys.executable, "-c", RENDER_WITHOUT_PELT, str(packed), str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    img = bpy.data.images.load(str(out))
    there = np.empty(48 * 48 * 4, np.float32)
    img.pixels.foreach_get(there)
    there = there.reshape(48, 48, 4)
    assert (here[..., 3] > 0.5).mean() > 0.1
    assert np.abs(there - here).mean() < 0.01
    # and the coat itself, vertex for vertex: the lag of the played frame, not a fresh start
    r = subprocess.run([sys.executable, "-c", EVALUATE_WITHOUT_PELT, str(packed), fur.name, str(tmp_path / "farm.npy")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    np.testing.assert_allclose(np.load(tmp_path / "farm.npy"), played, atol=1e-5)
    twin, still = still_twin(s)
    assert np.abs(played - positions(evaluated(still))).max() > 0.05


def test_bake_to_mesh_keeps_the_moved_coat_and_drops_the_motion_modifier():
    import bpy
    s, fur = furry(droop=1.0)
    moved = positions(evaluated(fur)).copy()
    activate(fur)
    assert bpy.ops.pelt.bake_to_mesh() == {"FINISHED"}
    assert not fur.modifiers and A.VERTEX not in fur.data.attributes
    np.testing.assert_allclose(positions(evaluated(fur)), moved, atol=1e-6)
    assert not [g for g in bpy.data.node_groups if MO.TAG in g]


EVALUATE_WITHOUT_PELT = """
import os, sys, tempfile
import numpy as np
os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp()   # a user folder where Pelt was never installed
import bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1], load_ui=False)
fur = bpy.data.objects[sys.argv[2]]
me = fur.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
p = np.empty(len(me.vertices) * 3, np.float32)
me.vertices.foreach_get("co", p)
np.save(sys.argv[3], p.reshape(-1, 3))
"""


def test_an_unbaked_frame_evaluated_alone_shows_no_inertia_as_the_panel_warns(tmp_path):
    import bpy
    s, fur = furry(inertia=1.0, spring=1.0, damping=0.1)
    twin, still = still_twin(s)
    scene = bpy.context.scene
    key_location(s, [(1, (0, 0, 0)), (8, (1.2, 0, 0))])
    for frame in range(1, 11):
        scene.frame_set(frame)
        evaluated(fur)
    played = positions(evaluated(fur)).copy()
    rest = positions(evaluated(still)).copy()
    assert np.abs(played - rest).max() > 0.05
    path = tmp_path / "unbaked.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    out = tmp_path / "alone.npy"
    r = subprocess.run([sys.executable, "-c", EVALUATE_WITHOUT_PELT, str(path), fur.name, str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    alone = np.load(out)
    np.testing.assert_allclose(alone, rest, atol=1e-5)   # the simulation started afresh at frame 10


def test_a_coat_from_before_motion_gets_todays_group_when_it_asks_for_motion():
    s, fur = furry()
    wrapper = fur.modifiers["Pelt"].node_group
    wrapper.interface.remove(wrapper.interface.items_tree["Motion"])   # as in a file from an older Pelt
    fur.pelt.height = 0.15                                              # its settings still work
    assert len(evaluated(fur).vertices) > 0
    fur.pelt.motion_droop = 1.0
    assert "Motion" in fur.modifiers["Pelt"].node_group.interface.items_tree
    assert A.VERTEX in evaluated(fur).attributes and [m.name for m in fur.modifiers] == ["Pelt", MO.MODIFIER]
