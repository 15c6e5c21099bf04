"""Every coat setting is described once (settings.py): its property, its node-group inputs and their
defaults come from one row, and every row's value reaches its inputs."""

import math

import numpy as np
import pytest

from devtools.scenes import activate, evaluated, sphere

pytestmark = pytest.mark.usefixtures("blender")


def close(a, b):
    if isinstance(a, str) or a is None or isinstance(b, str) or b is None:
        return a == b
    return np.allclose(np.asarray(a, float).ravel(), np.asarray(b, float).ravel(), atol=1e-5)


def test_every_setting_a_user_changes_comes_from_its_row(blender):
    import bpy
    S, SP = blender.settings, blender.addon.strands
    fur_props = blender.addon.props.PELT_PG_fur.bl_rna.properties
    rows = {row.key: row for row in S.SETTINGS if row.key is not None}
    by_hand = {"preset", "name"}   # the Preset menu (dynamic items) and every PropertyGroup's own name
    shown = {p.identifier for p in fur_props if p.identifier != "rna_type" and not p.is_hidden}
    assert not shown - set(rows) - set(SP.NAMES) - by_hand, "settings without a row"
    assert {p.identifier for p in fur_props if p.identifier.startswith("motion_") and p.identifier != "motion_baked"} == \
           {row.key for row in S.MOTION_SETTINGS}
    for key, row in rows.items():
        prop = fur_props[key]
        assert prop.name == row.name and prop.description == row.help, key
        if row.kind in ("object", "image"):
            continue
        default = prop.default_array if getattr(prop, "is_array", False) else prop.default
        assert close(tuple(default) if row.kind in ("vector", "color") else default, row.default), (key, default, row.default)
        for limit, attr in (("min", "hard_min"), ("max", "hard_max"), ("soft_max", "soft_max")):
            if limit in row.limits and row.kind in ("float", "int"):
                assert close(getattr(prop, attr), row.limits[limit]), (key, limit)
    # FurGen's parameters keep FurGen's description: the CLI, the tooltips and the docs agree
    specs = blender.furgen.SPECS
    for key, name in (("density", "density"), ("tile_size", "tile_size"), ("color_variation", "color_variation"),
                      ("shininess", "shininess"), ("height", "max_height"), ("slices", "shells"), ("root_color", "root_color")):
        assert rows[key].help.startswith(specs[name].help) and close(rows[key].default, specs[name].default), key


def _group_inputs(tree):
    return {i.name: i for i in tree.interface.items_tree if i.item_type == "SOCKET" and i.in_out == "INPUT"}


def moving_coat(blender):
    """A small coat with every motion part on (so that its motion modifier exists)."""
    import bpy
    s = sphere(8, 4)
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=4, auto_shells=False) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(s)
    fur.pelt.motion_droop = fur.pelt.motion_wind = fur.pelt.motion_inertia = 0.5
    return fur


def test_every_rows_input_exists_with_the_rows_default(blender):
    S = blender.settings
    fur = moving_coat(blender)
    groups = {S.COAT: blender.addon.geometry.core.core_group(), S.MOTION: fur.modifiers["Pelt Motion"].node_group,
              S.LOOK: blender.shaders.materials.shading_group()}
    socket_kind = {"float": "NodeSocketFloat", "int": "NodeSocketInt", "bool": "NodeSocketBool", "enum": "NodeSocketInt",
                   "string": "NodeSocketString", "object": "NodeSocketObject", "vector": "NodeSocketVector", "color": "NodeSocketColor"}
    for group, tree in groups.items():
        have = _group_inputs(tree)
        for name, row in S.inputs_of(group):
            assert name in have, (group, name)
            item = have[name]
            assert item.socket_type == socket_kind[row.kind], (group, name)
            if row.kind != "object":
                default = item.default_value
                default = tuple(default) if row.kind in ("vector", "color") else default
                assert close(default, row.input_default), (group, name, default, row.input_default)
        extra = set(have) - {name for name, _ in S.inputs_of(group)} - {"Geometry", "Skin In", "Coverage", "Height", "Brightness",
                                                                       "Base Normal", "Density", "Sheen", "Irradiance", "Ambient",
                                                                       "Transmission", "Is Fin", "Surface RGB"}
        assert not extra, (group, extra)   # nothing but the table's inputs (geometry, and the shading group's own data)


def _other_value(row, settings):
    """A value unlike the row's present one, within its range."""
    current = getattr(settings, row.key)
    lo, hi = row.limits.get("min", -10.0), row.limits.get("soft_max", row.limits.get("max", 10.0))
    if row.kind == "float":
        return float(min(max(current * 0.5 + 0.37 * (hi - lo) / max(abs(hi - lo), 1.0), lo), hi)) if current else (lo + hi) * 0.3
    if row.kind == "int":
        return int(min(max(current + 3, lo), min(hi, 256)))
    if row.kind == "bool":
        return not current
    if row.kind == "enum":
        return next(ident for ident, *_ in row.limits["items"] if ident != current)
    if row.kind == "string":
        return current + "_other"
    if row.kind == "vector":
        return (0.3, -0.2, 0.5)
    if row.kind == "color":
        return (0.3, 0.2, 0.1)
    return None


def test_every_rows_value_reaches_its_inputs(blender):
    S = blender.settings
    fur = moving_coat(blender)
    GI = blender.addon.geometry.inputs
    mods = {S.COAT: fur.modifiers["Pelt"], S.MOTION: fur.modifiers["Pelt Motion"]}
    reached = set()
    for row in S.SETTINGS:
        if row.key is None or not row.inputs or row.hidden or row.kind == "object":
            continue
        value = _other_value(row, fur.pelt)
        setattr(fur.pelt, row.key, value)
        blender.addon.live.flush()
        for group, name in row.inputs.items():
            want = row.input_value(fur.pelt)
            if group == S.LOOK:
                got = fur[blender.shaders.materials.look_attribute(row.key)]
                got = tuple(got) if row.kind == "color" else got
            else:
                got = GI.get_input(mods[group], name)
                got = tuple(got) if row.kind == "vector" else got
            assert close(got, want), (row.key, group, name, got, want)
            reached.add((group, name))
    expected = {(group, name) for row in S.SETTINGS if row.key is not None and not row.hidden and row.kind != "object"
                for group, name in row.inputs.items()}
    assert reached == expected and len(expected) > 30
    # and what no property holds: the inputs set from the coat's state
    slices = blender.addon.coat.params.baked_slices(fur)
    assert GI.get_input(mods[S.COAT], "Slices") == slices and GI.get_input(mods[S.COAT], "Motion") == 1
    assert math.isclose(GI.get_input(mods[S.COAT], "Fin Fade Angle"), fur.pelt.fin_fade_angle, rel_tol=1e-6)
    assert len(evaluated(fur).vertices) > 0
