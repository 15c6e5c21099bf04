"""The artist's workflow: strand settings in the panel, live rebakes (debounced, stepped, only the work a
change needs), presets (FurGen's and the user's), grooming, undo, and never leaving a mess."""

import time

import numpy as np
import pytest

import attributes as A
from devtools.scenes import activate, attribute, evaluated, mesh_object, positions, preferences, sphere

pytestmark = pytest.mark.usefixtures("blender")

O = BU = PA = L = P = SP = None   # the installed extension's modules, bound per test


@pytest.fixture(autouse=True)
def modules(blender):
    global O, BU, PA, L, P, SP
    O, BU, PA = blender.addon.coat.owners, blender.addon.coat.build, blender.addon.coat.params
    L, P, SP = blender.addon.live, blender.addon.presets, blender.addon.strands
    L.clear()
    yield
    L.clear()


def add_fur(obj, **kw):
    import bpy
    activate(obj)
    kw.setdefault("preset", "bear")
    kw.setdefault("resolution", 32)
    assert bpy.ops.pelt.add_fur(**kw) == {"FINISHED"}
    return O.coat_of(obj)


def pixels(image):
    a = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(a)
    return a


def shell_pixels(fur):
    return np.concatenate([pixels(r.image) for r in fur.pelt.shell_images])


def fresh_file(empty=True):
    """A new file (empty, or the factory scene), Pelt still enabled (factory settings turn extensions off)."""
    import bpy
    from conftest import _enable
    bpy.ops.wm.read_factory_settings(use_empty=empty)
    _enable()


def everything():
    """Every datablock in the file, by collection (all of bpy.data's ID collections)."""
    import bpy
    kinds = [p.identifier for p in bpy.data.bl_rna.properties if p.type == "COLLECTION"]
    return {k: sorted(x.name for x in getattr(bpy.data, k)) for k in kinds if k not in ("window_managers", "workspaces", "screens")}


# --- strand settings ---------------------------------------------------------------------------------

@pytest.mark.parametrize("preset", ["bear", "velvet", "shaggy", "sheep"])
def test_the_strand_settings_hold_the_preset_exactly(preset, blender):
    PRESETS = blender.furgen.PRESETS
    s = sphere(8, 4)
    fur = add_fur(s, preset=preset)
    params = PA.params_of(fur.pelt)
    for name in SP.NAMES:
        assert getattr(params, name) == getattr(PRESETS[preset], name), name
    assert params.color_variation == pytest.approx(PRESETS[preset].color_variation)


def test_every_mode_of_a_strand_parameter_reaches_furgen():
    import bpy
    fur = add_fur(sphere(8, 4))
    g = fur.pelt.curl_turns
    g.mode = "FIXED"
    g.value = 3.0
    assert PA.params_of(fur.pelt).curl_turns.kind == "fixed" and PA.params_of(fur.pelt).curl_turns.a == 3.0
    g.mode, g.distribution, g.minimum, g.maximum = "RANDOM", "UNIFORM", 1.0, 2.0
    assert (PA.params_of(fur.pelt).curl_turns.kind, PA.params_of(fur.pelt).curl_turns.b) == ("uniform", 2.0)
    g.distribution, g.median, g.sigma = "LOGNORMAL", 2.5, 0.25
    assert PA.params_of(fur.pelt).curl_turns.kind == "lognormal"
    # a texture map in tile space: black gives Low, white gives High
    im = bpy.data.images.new("Stripes", 8, 8, float_buffer=True)
    rgba = np.zeros((8, 8, 4), np.float32)
    rgba[:, 4:, :3] = 1.0
    rgba[..., 3] = 1.0
    im.pixels.foreach_set(rgba.ravel())
    g = fur.pelt.length
    g.mode, g.image, g.map_low, g.map_high = "TEXTURE", im, 0.2, 0.9
    p = PA.params_of(fur.pelt).length
    assert p.kind == "texture" and (p.a, p.b) == (0.2, 0.9)
    np.testing.assert_allclose(p.map[:, :4], 0.0) and np.testing.assert_allclose(p.map[:, 4:], 1.0)
    # tilt is an angle in Blender and degrees in FurGen
    fur.pelt.tilt.mode, fur.pelt.tilt.value = "FIXED", np.radians(30.0)
    assert PA.params_of(fur.pelt).tilt.a == pytest.approx(30.0)


def test_the_azimuths_mean_is_the_comb_and_turns_the_coat_at_once():
    fur = add_fur(sphere(8, 4), preset="bear")
    assert fur.pelt.comb_angle == pytest.approx(np.radians(-90.0), abs=1e-5)   # the bear combs down the UV map
    before = positions(evaluated(fur)).copy()
    fur.pelt.azimuth.mean = 0.0
    assert fur.pelt.comb_angle == pytest.approx(0.0, abs=1e-6)
    assert np.abs(positions(evaluated(fur)) - before).max() > 1e-3     # the lean turned before any rebake


def test_tile_size_reaches_furgen_and_keeps_the_texels_their_size_on_the_surface():
    fur = add_fur(sphere(8, 4))
    scale, key = fur.pelt.uv_scale, fur.pelt.texture_key
    fur.pelt.tile_size = 0.5
    L.flush()
    assert PA.params_of(fur.pelt).tile_size == pytest.approx(0.5)
    assert fur.pelt.uv_scale == pytest.approx(scale / 2, rel=1e-4) and fur.pelt.texture_key != key


def test_a_texture_map_that_cannot_be_read_is_refused_and_the_textures_stay(tmp_path):
    import bpy
    fur = add_fur(sphere(8, 4))
    before = shell_pixels(fur)
    missing = bpy.data.images.new("Gone", 4, 4)
    missing.source = "FILE"
    missing.filepath = str(tmp_path / "gone.png")   # no such file: no pixels
    fur.pelt.thickness_base.mode = "TEXTURE"
    fur.pelt.thickness_base.image = missing
    L.flush()
    assert "not loaded" in fur.pelt.bake_error and np.array_equal(shell_pixels(fur), before)
    wide = bpy.data.images.new("Wide", SP.MAX_MAP_SIDE + 1, 1)
    fur.pelt.thickness_base.image = wide
    L.flush()
    assert "allowed 1 to 4096" in fur.pelt.bake_error and np.array_equal(shell_pixels(fur), before)
    fur.pelt.thickness_base.mode = "FIXED"
    L.flush()
    assert fur.pelt.bake_error == "" and not np.array_equal(shell_pixels(fur), before)


# --- live rebakes ------------------------------------------------------------------------------------

def test_strand_settings_rebake_by_themselves_debounced_and_in_steps():
    fur = add_fur(sphere(8, 4))
    before = shell_pixels(fur)
    O.WORK.clear()
    for seed in (1, 2, 3, 4, 5):   # a slider dragged through five values
        fur.pelt.seed = seed
    assert L.busy() and O.WORK["textures"] == 0      # nothing baked while the setting moves
    assert L.step(now=time.monotonic()) and not L._running   # not due until it has rested
    steps = 0
    while L.busy():
        L.step(now=float("inf"))
        steps += 1
    assert O.WORK["textures"] == 1 and steps >= 4    # one bake, for the last value, over several calls
    assert not np.array_equal(shell_pixels(fur), before)
    assert fur.pelt.texture_key == PA.texture_key(fur)


def test_a_bad_value_typed_through_python_is_reported_and_changes_nothing():
    fur = add_fur(sphere(8, 4))
    before, keys = shell_pixels(fur), (fur.pelt.texture_key, fur.pelt.material_key)
    fur.pelt.density = -5.0            # clamped by Blender to its minimum (0 hairs)...
    assert fur.pelt.density == 0.0
    fur.pelt.density = 96000.0
    fur.pelt.length.mode = "RANDOM"
    fur.pelt.length.distribution = "UNIFORM"
    fur.pelt.length.minimum, fur.pelt.length.maximum = 0.9, 0.5   # ...but a range upside down is refused
    L.flush()
    assert "length" in fur.pelt.bake_error and "low <= high" in fur.pelt.bake_error
    assert np.array_equal(shell_pixels(fur), before) and (fur.pelt.texture_key, fur.pelt.material_key) == keys


def test_only_the_work_a_change_needs_is_redone_with_two_coats_sharing():
    a, b = sphere(8, 4, name="A"), sphere(8, 4, name="B")
    fa, fb = add_fur(a), add_fur(b)
    assert O.textures_of(fa) == O.textures_of(fb) and O.materials_of(fa) == O.materials_of(fb)
    O.WORK.clear()
    fb.pelt.root_color = (1.0, 0.0, 0.0)          # look: no texture, lookup, material or geometry work
    fb.pelt.sheen_strength = 1.5
    L.flush()
    assert sum(O.WORK.values()) == 0 and O.materials_of(fa) == O.materials_of(fb)
    fb.pelt.render_shells = 4                     # a shell count: geometry inputs only
    fb.pelt.height = 0.05
    L.flush()
    assert set(O.WORK) == {"geometry"} and O.textures_of(fa) == O.textures_of(fb)
    O.WORK.clear()
    fb.pelt.shininess = 200.0                     # the small lookup texture only
    assert O.WORK["textures"] == 0 and O.WORK["lut"] == 1 and O.textures_of(fa) == O.textures_of(fb)
    O.WORK.clear()
    mine = shell_pixels(fa)
    fb.pelt.seed = 9                              # strands: B's own textures, A's untouched
    L.flush()
    assert O.WORK["textures"] == 1 and O.textures_of(fa) != O.textures_of(fb)
    assert np.array_equal(shell_pixels(fa), mine)
    O.WORK.clear()
    BU.build(__import__("bpy").context, fb)        # nothing changed since: nothing is redone
    assert O.WORK["textures"] == O.WORK["lut"] == O.WORK["materials"] == 0


def test_a_new_seed_updates_the_slice_depths_in_place_as_a_full_rebuild_would():
    # Another seed changes the textures in place and, with them, each slice's share of the coat's
    # optical depth and the fins' mean brightness. Only those numbers change, in the wrapper group and
    # the fin material: no material is rebuilt, and the shells' fills and the fins' brightness are
    # what a forced rebuild of everything gives.
    import bpy
    fur = add_fur(sphere(8, 4), shells=12, auto_shells=False)
    fur.pelt.render_shells = fur.pelt.viewport_shells = 3   # each shell stands for 4 slices: fills > 0
    L.flush()
    fills = lambda: attribute(evaluated(fur), A.FILL).copy()   # noqa: E731
    brightness = lambda: fur.pelt.fin_material.node_tree.nodes["Pelt Fur Shading"].inputs["Brightness"].default_value  # noqa: E731
    first, mats, depths, lit = fills(), O.materials_of(fur), fur.pelt.slice_depths, brightness()
    O.WORK.clear()
    fur.pelt.seed = 11
    L.flush()
    assert O.WORK["textures"] == 1 and O.WORK["materials"] == 0 and O.materials_of(fur) == mats
    assert fur.pelt.slice_depths != depths and not np.array_equal(fills(), first) and brightness() != lit
    in_place, lit = fills(), brightness()
    activate(fur)
    assert bpy.ops.pelt.bake_textures() == {"FINISHED"}
    L.flush()
    assert O.WORK["materials"] == 1
    np.testing.assert_array_equal(fills(), in_place)
    assert brightness() == lit


@pytest.mark.parametrize("how", ["save", "render"])
def test_renders_and_saves_finish_a_pending_rebake(how, tmp_path):
    import bpy
    from devtools.scenes import RenderCounts
    fur = add_fur(sphere(8, 4))
    old = shell_pixels(fur)
    fur.pelt.seed = 4
    assert L.busy() and fur.pelt.texture_key != PA.texture_key(fur)
    if how == "save":
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "coat.blend"))
    else:
        with RenderCounts(fur.name) as rc:
            rc.render(bpy.context.scene)
    assert not L.busy() and fur.pelt.texture_key == PA.texture_key(fur)
    assert not np.array_equal(shell_pixels(fur), old)


def test_the_live_timer_waits_for_the_setting_to_rest_then_bakes_in_steps():
    # the timer function Blender calls (background mode runs no timers, so the test calls it as
    # Blender would: each time it returns its next interval, until it returns None)
    import bpy
    fur = add_fur(sphere(8, 4))
    O.WORK.clear()
    fur.pelt.seed = 6
    assert bpy.app.timers.is_registered(L._timer)
    start = time.monotonic()
    calls, began = 0, None
    while True:
        interval = L._timer()
        calls += 1
        if began is None and (L._running or O.WORK["textures"]):
            began = time.monotonic() - start   # the rebake's first step
        if O.WORK["textures"] == 0:
            assert time.monotonic() - start < L.DEBOUNCE + 0.5 or L._running   # nothing baked before it rests
        if interval is None:
            break
        assert interval == L.TICK
        time.sleep(interval)
    # it starts once the setting has rested (not on the first tick), however long the bake then takes
    assert began is not None and began >= L.DEBOUNCE - L.TICK, began
    assert time.monotonic() - start >= L.DEBOUNCE and calls > L.DEBOUNCE / L.TICK
    assert O.WORK["textures"] == 1 and fur.pelt.texture_key == PA.texture_key(fur) and not L.busy()
    bpy.app.timers.unregister(L._timer) if bpy.app.timers.is_registered(L._timer) else None


def test_bake_textures_asked_for_then_a_setting_changed_bakes_everything_once_for_the_new_setting():
    fur = add_fur(sphere(8, 4))
    O.WORK.clear()
    L.request(fur, delay=0.0, force=True)      # Bake Textures clicked ...
    fur.pelt.seed = 8                          # ... and a strand setting changed before it ran
    L.flush()
    assert O.WORK["textures"] == 1 and O.WORK["lut"] == 1 and O.WORK["materials"] == 1   # still forced: everything, once
    assert fur.pelt.texture_key == PA.texture_key(fur) and fur.pelt.seed == 8


# --- presets ---------------------------------------------------------------------------------------

def strands(params):
    return {name: getattr(params, name).to_json() for name in SP.NAMES} | {
        k: round(float(getattr(params, k)), 5) for k in ("density", "max_height", "tile_size", "shells", "color_variation", "shininess")}


def test_presets_menu_applies_furgens_and_the_users_own(tmp_path, blender):
    import bpy
    PRESETS = blender.furgen.PRESETS
    fur = add_fur(sphere(8, 4))
    activate(fur)
    fur.pelt.seed = 3
    fur.pelt.tilt.mean = np.radians(40.0)
    fur.pelt.self_shadow = 0.2
    L.flush()
    mine = PA.params_of(fur.pelt)
    assert bpy.ops.pelt.preset_add(name="Long Brown") == {"FINISHED"}
    labels = [label for label, _ in P.user_presets()]
    assert labels == ["Long Brown"] and fur.pelt.preset_name == "Long Brown"
    fur.pelt.self_shadow = 0.6
    assert bpy.ops.pelt.preset_apply(name="velvet") == {"FINISHED"}   # FurGen's presets hold strands, not the look
    assert L.busy()   # the textures follow in steps
    L.flush()
    assert fur.pelt.texture_key == PA.texture_key(fur)
    assert strands(PA.params_of(fur.pelt)) == strands(PRESETS["velvet"]) and fur.pelt.self_shadow == pytest.approx(0.6)
    path = P.user_presets()[0][1]
    assert bpy.ops.pelt.preset_apply(filepath=path) == {"FINISHED"}
    L.flush()
    assert strands(PA.params_of(fur.pelt)) == strands(mine) and fur.pelt.seed == 3 and fur.pelt.self_shadow == pytest.approx(0.2)
    assert bpy.ops.pelt.preset_add(remove_active=True) == {"FINISHED"}
    assert P.user_presets() == []


def _look_out_of_range(look, settings):
    """A preset file for every look setting and each of its limits, one value just beyond it."""
    props = settings.bl_rna.properties
    texts = []
    for key in look:
        for value in (props[key].hard_min - 0.5, props[key].hard_max + 0.5):
            if abs(value) < 1e30:
                texts.append(f'{{"a": {{"params": {{}}, "look": {{"{key}": {value!r}}}}}}}')
    return texts


GARBAGE = [
    "{garbage", "[1, 2]", '{"a": 1}', '{"a": {"params": {"density": -1}}}', '{"a": {"params": {"wool": 1}}}',
    '{"a": {"params": {"tilt": {"kind": "texture", "a": 0, "b": 1}}}}', '{"a": {"params": {}, "look": {"self_shadow": 7}}}',
    '{"a": {"params": {}, "look": {"sparkle": 1}}}', '{"a": {"params": {}, "extra": 1}}', '{"a": {"params": {}, "look": 3}}',
    '{"a": {"params": {}, "look": {"sheen_strength": true}}}', '{"a": {"params": {"tilt": {"kind": "wobbly", "a": 0, "b": 1}}}}',
]


def test_every_look_setting_has_its_range_checked_in_a_preset(blender):
    import tempfile
    from pathlib import Path
    LOOK = P.LOOK
    fur = add_fur(sphere(8, 4))
    texts = _look_out_of_range(LOOK, fur.pelt)
    assert len(texts) >= len(LOOK)                      # at least one limit a setting
    assert {key for key in LOOK if any(f'"{key}"' in t for t in texts)} == set(LOOK)
    for text in texts:
        path = Path(tempfile.mkdtemp()) / "bad.json"
        path.write_text(text)
        with pytest.raises(ValueError, match="out of range"):
            P.read(str(path), fur.pelt)


@pytest.mark.parametrize("text", GARBAGE)
def test_a_garbage_preset_file_is_refused_and_leaves_the_scene_unchanged(text, tmp_path):
    import bpy
    fur = add_fur(sphere(8, 4))
    activate(fur)
    path = tmp_path / "bad.json"
    path.write_text(text)
    settings = {k: str(getattr(fur.pelt, k)) for k in ("params_json", "density", "texture_key", "self_shadow", "preset_name")}
    strands = PA.params_of(fur.pelt)
    before = everything()
    with pytest.raises(RuntimeError, match="Pelt: "):
        bpy.ops.pelt.preset_apply(filepath=str(path))
    assert {k: str(getattr(fur.pelt, k)) for k in settings} == settings and PA.params_of(fur.pelt) == strands
    assert everything() == before


# --- operators --------------------------------------------------------------------------------------

def test_add_fur_works_on_every_selected_mesh_and_updates_on_a_second_call():
    import bpy
    a, b = sphere(8, 4, name="A"), sphere(8, 4, name="B")
    camera = bpy.context.scene.camera
    for o in bpy.context.selected_objects:
        o.select_set(False)
    a.select_set(True)
    b.select_set(True)
    camera.select_set(True)                          # not a mesh: skipped, not refused
    bpy.context.view_layer.objects.active = a
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=32) == {"FINISHED"}
    assert O.coat_of(a) is not None and O.coat_of(b) is not None
    names = sorted(o.name for o in bpy.data.objects)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=32, seed=4) == {"FINISHED"}
    assert sorted(o.name for o in bpy.data.objects) == names and O.coat_of(b).pelt.seed == 4


def test_operators_have_tooltips_and_undo_where_they_change_data():
    import bpy
    ops = [getattr(bpy.types, name) for name in dir(bpy.types) if name.startswith("PELT_OT_")]
    assert len(ops) >= 13
    files_only = {"pelt.export_gltf", "pelt.preset_add"}   # write files: nothing in the scene to undo
    for op in ops:
        assert op.__doc__ and len(op.__doc__.split()) >= 5, op.bl_idname
        if op.bl_idname not in files_only:
            assert {"REGISTER", "UNDO"} <= set(op.bl_options), op.bl_idname


def test_undo_and_redo_bring_back_the_settings_and_the_pixels():
    import bpy
    s = sphere(8, 4, name="Undone")
    fur = add_fur(s)
    first = shell_pixels(fur)
    bpy.ops.ed.undo_push(message="coat")
    fur.pelt.seed = 7
    fur.pelt.shininess = 300.0
    L.flush()
    second, lut = shell_pixels(fur), pixels(fur.pelt.lut)
    bpy.ops.ed.undo_push(message="seed")
    assert bpy.ops.ed.undo() == {"FINISHED"}
    fur = O.coat_of(bpy.data.objects["Undone"])
    assert fur.pelt.seed == 0 and np.array_equal(shell_pixels(fur), first)
    assert not np.array_equal(pixels(fur.pelt.lut), lut)
    assert bpy.ops.ed.redo() == {"FINISHED"}
    fur = O.coat_of(bpy.data.objects["Undone"])
    assert fur.pelt.seed == 7 and np.array_equal(shell_pixels(fur), second) and np.array_equal(pixels(fur.pelt.lut), lut)


# --- grooming ---------------------------------------------------------------------------------------

def test_paint_length_and_density_make_groups_that_shape_the_coat_live():
    import bpy
    s = sphere(8, 4, name="Groomed")
    fur = add_fur(s, preset="velvet", shells=4, auto_shells=False)
    count = len(evaluated(fur).vertices)
    reach = np.abs(positions(evaluated(fur))).max()
    activate(fur)
    assert bpy.ops.pelt.paint_length() == {"FINISHED"}
    assert bpy.context.mode == "PAINT_WEIGHT" and bpy.context.active_object == s
    assert fur.pelt.length_map == "Pelt Length" and np.abs(positions(evaluated(fur))).max() == pytest.approx(reach)
    s.vertex_groups["Pelt Length"].add(range(len(s.data.vertices)), 0.5, "REPLACE")   # what a brush stroke writes
    assert np.abs(positions(evaluated(fur))).max() < reach
    bpy.ops.object.mode_set(mode="OBJECT")
    activate(fur)
    assert bpy.ops.pelt.paint_density() == {"FINISHED"} and fur.pelt.density_mask == "Pelt Density"
    assert len(evaluated(fur).vertices) == count
    s.vertex_groups["Pelt Density"].add(range(len(s.data.vertices)), 0.0, "REPLACE")
    assert len(evaluated(fur).vertices) < count


def test_paint_comb_starts_from_the_comb_angle_and_the_painted_direction_leans_the_coat():
    import bpy
    s = sphere(12, 6, name="Combed")
    fur = add_fur(s, preset="bear", shells=4, auto_shells=False)
    fur.pelt.comb_angle = 0.0
    lean_u = positions(evaluated(fur)).copy()
    activate(fur)
    assert bpy.ops.pelt.paint_comb() == {"FINISHED"} and bpy.context.mode == "PAINT_VERTEX"
    attr = s.data.color_attributes[fur.pelt.comb_map]
    assert attr.domain == "CORNER" and s.data.color_attributes.active_color.name == attr.name
    np.testing.assert_allclose(positions(evaluated(fur)), lean_u, atol=1e-5)   # started from the Comb Angle: no change
    rgba = np.tile(np.array([0.5, 1.0, 0.5, 1.0], np.float32), len(s.data.loops))   # paint +V everywhere
    attr.data.foreach_set("color", rgba)
    s.data.update()
    # every hair now leans along the surface's +V direction (dP/dv), no longer along +U
    me = evaluated(fur)
    tangent, normal = attribute(me, "pelt_tangent"), attribute(me, "pelt_base_normal")
    side = tangent - normal * (tangent * normal).sum(1, keepdims=True)
    p = positions(me)
    dpdv = np.stack([np.zeros(len(p)), np.zeros(len(p)), np.ones(len(p))], axis=1)   # a UV sphere's v runs up, pole to pole
    dpdv -= normal * (dpdv * normal).sum(1, keepdims=True)
    ok = (np.linalg.norm(dpdv, axis=1) > 0.3) & (np.linalg.norm(side, axis=1) > 1e-3)
    cos = (side[ok] * dpdv[ok]).sum(1) / (np.linalg.norm(side[ok], axis=1) * np.linalg.norm(dpdv[ok], axis=1))
    assert ok.sum() > 50 and np.median(cos) > 0.95, np.median(cos)


# --- never leave a mess -----------------------------------------------------------------------------

def test_add_then_remove_leaves_every_collection_and_the_presets_as_they_were():
    import bpy
    s = sphere(8, 4, name="Clean")
    before, presets = everything(), P.user_presets()
    add_fur(s)
    activate(O.coat_of(s))
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    assert everything() == before and P.user_presets() == presets


def test_add_twice_and_rebake_three_times_makes_no_copies():
    # a name that collides once collides every time: three forced rebakes show it as ten did
    import bpy
    s = sphere(8, 4, name="Twice")
    add_fur(s)
    add_fur(s, seed=2)
    fur = O.coat_of(s)
    activate(fur)
    for seed in range(3):
        fur.pelt.seed = seed
        L.flush()
        assert bpy.ops.pelt.bake_textures() == {"FINISHED"}
    names = [n for names in everything().values() for n in names]
    assert not [n for n in names if ".00" in n]


def test_invalid_targets_are_refused_with_a_message_and_change_nothing():
    import bpy
    before = everything()
    cam = bpy.context.scene.camera
    activate(cam)
    with pytest.raises(RuntimeError, match="camera, not a mesh"):
        bpy.ops.pelt.add_fur()
    activate(mesh_object("Wire", [(0, 0, 0), (1, 0, 0)], [], [(0, 1)]))
    with pytest.raises(RuntimeError, match="no faces"):
        bpy.ops.pelt.add_fur()
    assert {k: v for k, v in everything().items() if k not in ("objects", "meshes")} == \
           {k: v for k, v in before.items() if k not in ("objects", "meshes")}


def test_a_linked_duplicate_gets_no_coat_until_asked_and_an_appended_coat_comes_whole(tmp_path):
    import bpy
    s = sphere(8, 4, name="Original")
    fur = add_fur(s, preset="velvet", shells=4, auto_shells=False)
    activate(s)
    bpy.ops.object.duplicate(linked=True)
    twin = bpy.context.active_object
    assert twin.data == s.data and O.coat_of(twin) is None
    assert O.coat_of(s) == fur and len([o for o in bpy.data.objects if O.is_coat(o)]) == 1
    twin_fur = add_fur(twin, preset="velvet", shells=4, auto_shells=False)
    assert twin_fur.pelt.surface == twin and len(evaluated(twin_fur).vertices) == len(evaluated(fur).vertices)
    count, name = len(evaluated(fur).vertices), fur.name
    path = tmp_path / "source.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    fresh_file()
    with bpy.data.libraries.load(str(path), link=False) as (src, dst):
        dst.objects = ["Original", name]
    for obj in dst.objects:
        bpy.context.scene.collection.objects.link(obj)
    appended = O.coat_of(bpy.data.objects["Original"])
    assert appended is not None and len(evaluated(appended).vertices) == count
    assert all(m is not None and m.users for m in O.materials_of(appended)) and appended.pelt.shell_images[0].image.packed_file is not None
    assert tuple(appended.pelt.shell_images[0].image.size) == (32, 32)


def test_a_library_linked_surface_is_refused_and_its_override_gets_fur(tmp_path):
    import bpy
    sphere(8, 4, name="Linked")
    path = tmp_path / "library.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    fresh_file()
    with bpy.data.libraries.load(str(path), link=True) as (src, dst):
        dst.objects = ["Linked"]
    linked = dst.objects[0]
    bpy.context.scene.collection.objects.link(linked)
    activate(linked)
    with pytest.raises(RuntimeError, match="linked from .*library override"):
        bpy.ops.pelt.add_fur()
    override = linked.override_create(remap_local_usages=True)
    fur = add_fur(override, preset="velvet", shells=4, auto_shells=False)
    assert fur.pelt.surface == override and len(evaluated(fur).vertices) > 0


# --- the panel --------------------------------------------------------------------------------------

class _Layout:
    """Stands in for a UILayout: records what the panel draws and checks every property exists."""

    def __init__(self, seen):
        self.seen = seen
        self.use_property_split = self.use_property_decorate = self.active = True

    def _child(self, *_a, **_k):
        return _Layout(self.seen)

    row = column = box = split = _child

    def prop(self, data, key, **_k):
        assert key in data.bl_rna.properties, key
        self.seen.append(key)

    def template_ID(self, data, key, **_k):
        self.seen.append(key)

    def prop_search(self, data, key, search_data, search_key, **_k):
        assert key in data.bl_rna.properties and search_key in search_data.bl_rna.properties
        self.seen.append(key)

    def operator(self, idname, **_k):
        import bpy
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name), idname
        self.seen.append(f"op:{idname}")

        class _Props:
            pass
        return _Props()

    def menu(self, name, **_k):
        self.seen.append(f"menu:{name}")

    def label(self, *_a, text="", **_k):
        self.seen.append(f"label:{text}")

    def separator(self, *_a, **_k):
        pass


def _drawn(panel, fur, context=None):
    """Every property key the coat's panels draw in its present state (and the main panel's menu)."""
    seen = []
    layout = _Layout(seen)
    if context is not None:
        panel._draw_main(layout, context)
    for draw in (panel._draw_coat, panel._draw_strands, panel._draw_look, panel._draw_motion):
        draw(_Layout(seen), fur)
    return seen


def test_the_panel_says_simplify_skin_is_off_while_the_fur_moves(blender):
    panel = blender.addon.panel
    fur = add_fur(sphere(8, 4))
    note = "label:Simplify Skin is off while the fur moves"
    fur.pelt.skin_simplify = 1
    assert note not in _drawn(panel, fur)
    fur.pelt.motion_droop = 0.3
    assert note in _drawn(panel, fur)
    fur.pelt.skin_simplify = 0   # nothing to say: it is not asked for
    assert note not in _drawn(panel, fur)


def test_the_panel_shows_every_setting_and_only_the_fields_a_mode_needs(blender):
    # Every setting a user may change (every property not hidden) is drawn in some state of the
    # panel: Auto on and off, stable topology on, culling on, motion on. The per-strand groups show
    # their mode, and only the fields that mode needs.
    import bpy
    from types import SimpleNamespace
    panel = blender.addon.panel
    fur = add_fur(sphere(8, 4))
    seen = set()
    context = SimpleNamespace(active_object=fur)
    fur.pelt.motion_inertia = fur.pelt.motion_droop = fur.pelt.motion_wind = 0.5
    fur.pelt.camera_culling = True
    for auto in (True, False):
        fur.pelt.auto_shells = auto
        seen |= set(_drawn(panel, fur, context))
    for source in ("IMAGE", "ATTRIBUTE"):   # (each shows its own field, and Tip Tint for the root colours)
        fur.pelt.color_source = source
        seen |= set(_drawn(panel, fur, context))
    groups = set(SP.NAMES)
    settings = {p.identifier for p in fur.pelt.bl_rna.properties if p.identifier != "rna_type" and not p.is_hidden}
    missing = settings - groups - seen - {"preset", "name"}   # (name: every PropertyGroup's own)
    assert not missing, missing
    assert "menu:PELT_MT_presets" in seen                       # the Preset setting is the menu at the top
    for op in ("pelt.update_shot", "pelt.paint_comb", "pelt.paint_length", "pelt.paint_density", "pelt.bake_motion"):
        assert f"op:{op}" in seen, op
    seen_list = _drawn(panel, fur)
    assert seen_list.count("mode") == len(SP.NAMES)
    # bear: thickness_base is log-normal, thickness_tip fixed: each shows its own fields
    assert {"median", "sigma", "value", "minimum", "maximum", "mean", "deviation"} <= set(seen_list)
    for name in SP.NAMES:
        getattr(fur.pelt, name).mode = "FIXED"
    only = []
    panel._draw_strands(_Layout(only), fur)
    assert not {"median", "sigma", "minimum", "maximum", "mean", "deviation", "image"} & set(only)
    # Surface Map: the map's source and its picker (the surface's vertex groups, or an image), Low and High
    group = fur.pelt.thickness_base
    group.mode = "SURFACE"
    for source, picker in (("VERTEX_GROUP", "vertex_group"), ("IMAGE", "surface_map")):
        group.map_source = source
        only = []
        panel._draw_strands(_Layout(only), fur)
        assert {"map_source", picker, "map_low", "map_high"} <= set(only) and "image" not in only, (source, only)
    fur.pelt.stable_mode = "OFF"                                  # no shot to measure: no shot controls
    assert "shot_start" not in _drawn(panel, fur)
    for cls in ("PELT_PT_fur", "PELT_PT_coat", "PELT_PT_strands", "PELT_PT_look", "PELT_PT_motion", "PELT_PT_view3d_fur",
                "PELT_PT_view3d_coat"):
        assert hasattr(bpy.types, cls), cls
    for settings in [fur.pelt] + [getattr(fur.pelt, n) for n in SP.NAMES]:
        for prop in settings.bl_rna.properties:
            if prop.identifier != "rna_type" and not prop.is_hidden:
                assert prop.name and prop.description, f"{settings.bl_rna.identifier}.{prop.identifier}"


def test_a_new_uv_map_keeps_the_texels_their_size_on_the_surface():
    # a second UV map at half the scale of the first: the coat follows it with twice the tiles per UV unit
    fur = add_fur(sphere(8, 4))
    s = fur.pelt.surface
    first = s.data.uv_layers[0]
    half = s.data.uv_layers.new(name="Half")
    uv = np.empty(len(s.data.loops) * 2, np.float32)
    first.data.foreach_get("uv", uv)
    half.data.foreach_set("uv", uv * 0.5)
    scale = fur.pelt.uv_scale
    fur.pelt.uv_map = "Half"
    assert fur.pelt.uv_scale == pytest.approx(2 * scale, rel=1e-4)
    got = attribute(evaluated(fur), "pelt_uv").reshape(-1, len(s.data.loops), 2)[0]
    np.testing.assert_allclose(got, uv.reshape(-1, 2) * 0.5 * fur.pelt.uv_scale, rtol=1e-4, atol=1e-5)


@pytest.mark.render
def test_an_appended_coat_renders_the_same_in_the_new_file(tmp_path):
    import bpy
    from devtools.scenes import render_image
    for o in list(bpy.data.objects):
        if o.type == "MESH":
            bpy.data.objects.remove(o)
    s = sphere(16, 8, name="Source")
    fur = add_fur(s, preset="bear", shells=8, auto_shells=False)
    name = fur.name
    here = render_image(bpy.context.scene, size=48, samples=1, shadows=False)
    path = tmp_path / "source.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    fresh_file(empty=False)   # the same camera and light, no Pelt datablocks
    for o in list(bpy.data.objects):
        if o.type == "MESH":
            bpy.data.objects.remove(o)
    with bpy.data.libraries.load(str(path), link=False) as (src, dst):
        dst.objects = ["Source", name]
    for obj in dst.objects:
        bpy.context.scene.collection.objects.link(obj)
    there = render_image(bpy.context.scene, size=48, samples=1, shadows=False)
    assert (here[..., 3] > 0.5).mean() > 0.2                     # the coat is in the picture
    assert np.abs(there - here).mean() < 0.01


def _invoke(operator_class, **props):
    """Run ``operator_class.invoke`` as a click would (background mode never calls invoke: Blender runs
    execute even for INVOKE_DEFAULT without a window), on a stand-in holding the operator's settings."""
    import bpy
    from types import SimpleNamespace
    settings = {k: v.keywords.get("default") for k, v in vars(operator_class).get("__annotations__", {}).items()}
    op = SimpleNamespace(**dict(settings, **props))
    reports = []
    op.report = lambda kind, text: reports.append((kind, text))
    op.properties = SimpleNamespace(is_property_set=lambda name: name in props)   # given: set, as a click's redo would
    for name, value in vars(operator_class).items():   # its own methods (run, and what run calls)
        if callable(value) and not name.startswith("_") and name not in ("invoke", "execute", "poll"):
            setattr(op, name, value.__get__(op))
    return operator_class.invoke(op, bpy.context, None), reports


def test_add_fur_says_when_the_vertex_budget_simplified_a_skin(blender):
    ops = blender.addon.operators
    s = sphere(32, 16, name="Dense")
    preferences().vertex_budget = 5 * len(s.data.vertices)
    activate(s)
    result, reports = _invoke(ops.PELT_OT_add_fur, preset="bear", resolution=32)
    assert result == {"FINISHED"} and O.coat_of(s).pelt.skin_simplify > 0
    assert any("'Dense' Simplify Skin" in text and "Vertex Budget" in text for _kind, text in reports), reports
    blender.addon.live.flush()


def test_add_fur_and_bake_textures_invoked_bake_in_timer_steps(blender):
    # What a click runs (the operators' invoke): the coat at once, its bake later in timer steps.
    import bpy
    ops = blender.addon.operators
    s = sphere(8, 4, name="Clicked")
    activate(s)
    result, reports = _invoke(ops.PELT_OT_add_fur, preset="bear", resolution=32)
    fur = O.coat_of(s)
    assert result == {"FINISHED"} and "in steps" in reports[-1][1]
    assert fur is not None and not fur.pelt.shell_images and L.busy()   # the coat is there, its bake to come
    steps = 0
    while L.busy():
        L.step(now=float("inf"))
        steps += 1
    assert steps >= 6 and fur.pelt.shell_images and len(evaluated(fur).vertices) > 0
    O.WORK.clear()
    activate(fur)
    result, reports = _invoke(ops.PELT_OT_bake_textures)
    assert result == {"FINISHED"} and O.WORK["textures"] == 0 and L.busy()
    L.flush()
    assert O.WORK["textures"] == 1 and O.WORK["lut"] == 1   # forced: everything again
    fur.pelt.length.minimum, fur.pelt.length.maximum = 0.9, 0.5
    fur.pelt.length.mode, fur.pelt.length.distribution = "RANDOM", "UNIFORM"
    L.clear()
    result, reports = _invoke(ops.PELT_OT_bake_textures)          # a bad setting: said at once, nothing queued
    assert result == {"CANCELLED"} and reports[-1][0] == {"ERROR"} and not L.busy()


def test_undo_and_redo_of_add_and_remove_leave_a_whole_coat():
    import bpy
    s = sphere(8, 4, name="Steps")
    bpy.ops.ed.undo_push(message="sphere")
    before = everything()
    fur = add_fur(s)
    pixels_then = shell_pixels(fur)
    bpy.ops.ed.undo_push(message="add fur")
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert O.coat_of(bpy.data.objects["Steps"]) is None and everything() == before
    assert bpy.ops.ed.redo() == {"FINISHED"}
    fur = O.coat_of(bpy.data.objects["Steps"])
    assert fur is not None and np.array_equal(shell_pixels(fur), pixels_then) and len(evaluated(fur).vertices) > 0
    activate(fur)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="remove fur")
    assert bpy.ops.ed.undo() == {"FINISHED"}
    fur = O.coat_of(bpy.data.objects["Steps"])
    assert fur is not None and np.array_equal(shell_pixels(fur), pixels_then) and len(evaluated(fur).vertices) > 0
