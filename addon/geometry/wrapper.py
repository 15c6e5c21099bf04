"""Each coat's own group: the core's count turned into shell instances at fixed slice heights (see
:mod:`furgen.shells`), each wearing the material of the image that holds its slice, and shells and fins
realised once."""

from __future__ import annotations

import bpy
import numpy as np

from ... import furgen
from ... import attributes as A
from ...shaders.nodetree import rebuilding
from .core import around_core, named_something
from .nodes import named, remove, sample, store, switch, table

WRAPPER_TAG = "pelt_wrapper_slices"
DEPTHS_LABEL = "Pelt slice depths"


def _running_depth(slices: int, depths) -> list:
    """The cumulative share of the coat's mean optical depth below each slice (slices + 1 values; even
    shares when the depths are unknown)."""
    running = np.concatenate([[0.0], np.cumsum(depths)]) if len(depths) == slices else np.arange(slices + 1, dtype=float)
    return (running / max(float(running[-1]), 1e-12)).tolist()


def set_depths(tree, slices: int, depths) -> None:
    """Put new slice depths into a built wrapper group in place (a rebake with another seed changes
    only these numbers: nothing is rebuilt)."""
    running = _running_depth(slices, depths)
    for node in tree.nodes:
        if node.label == DEPTHS_LABEL:
            for i, v in enumerate(running):
                node.inputs[i + 1].default_value = float(v)


def wrapper_group(name: str, shell_materials, fin_material, slices: int, depths=(), existing=None):
    """The fur object's own group (see :func:`wrapper_steps`)."""
    return furgen.run_steps(wrapper_steps(name, shell_materials, fin_material, slices, depths, existing))


def wrapper_steps(name: str, shell_materials, fin_material, slices: int, depths=(), existing=None):
    """:func:`wrapper_group` in three steps (yields the fraction done, returns the group), rebuilt in
    place while its users hold a copy (see shaders.nodetree.rebuilding).

    The fur object's own group. Evaluated meshes keep the materials set in nodes, not the object's
    slots, so each image group's material goes on its own copy of the (small) skin, and each shell
    instance picks its copy: no pass over the full coat is needed to assign materials. Everything that
    differs between shells lives on the instances (a value a shell, not one a vertex) until one realise
    spreads it. Shell k of the drawing order sits at its slice's height and shows that slice."""
    tree = existing or bpy.data.node_groups.new(name, "GeometryNodeTree")
    with rebuilding(existing):
        yield from _build_wrapper(tree, shell_materials, fin_material, slices, depths)
        tree[WRAPPER_TAG] = slices
    return tree


def _as_the_coat_carries(t, geo, masked):
    """``geo`` (the core's skin or fins) with its attributes as every shell and fin realises them: the lift
    (a vector along the hair direction, pelt_tangent) as its length, one float a vertex instead of three;
    the density mask as what it takes away (pelt_bare), stored only when the coat has a mask: a missing
    attribute reads 0 in the materials, full density, so an unused mask costs the coat nothing."""
    lift = named(t, A.LIFT, "FLOAT_VECTOR").outputs["Attribute"]
    geo = remove(t, store(t, geo, A.REACH, t.vmath("LENGTH", lift, out="Value"), "FLOAT", "POINT"), (A.LIFT,))
    bare = t.math("SUBTRACT", 1.0, named(t, A.DENSITY).outputs["Attribute"])
    return remove(t, switch(t, "GEOMETRY", masked, geo, store(t, geo, A.BARE, bare, "FLOAT", "POINT")), (A.DENSITY,))


def _build_wrapper(tree, shell_materials, fin_material, slices, depths):
    t, gi, go, core = around_core(tree)
    count, drawn = core.outputs["Count"], core.outputs["Drawn"]
    variants = t.node("GeometryNodeGeometryToInstance")
    masked = named_something(t, gi.outputs["Density Mask"])   # (a single value: a mask's name is given)
    skin, fins = (_as_the_coat_carries(t, core.outputs[k], masked) for k in ("Skin", "Fins"))
    # A multi-input socket lists its newest link first and makes instances in that order: link the
    # materials last to first so instance i carries material i, and check that it does.
    for mat in reversed(shell_materials):
        sm = t.node("GeometryNodeSetMaterial")
        t.link(skin, sm.inputs["Geometry"])
        sm.inputs["Material"].default_value = mat
        t.link(sm.outputs[0], variants.inputs[0])
    order = [link.from_node.inputs["Material"].default_value for link in variants.inputs[0].links]
    if order != list(shell_materials):
        raise RuntimeError("Pelt: this Blender orders multi-input links differently; shell materials would be mixed up")
    yield 1 / 3
    # One point a drawn shell, in drawing order. Each works out which slices it stands for (see
    # furgen.shells): the run from above the next lower active shell up to its own, the shell coming in
    # taking its fraction of its run from the shell above it. Shells past the count weigh nothing.
    pts = t.node("GeometryNodePoints")
    t.link(drawn, pts.inputs["Count"])
    rank = t.node("GeometryNodeInputIndex").outputs[0]
    order = table(t, furgen.draw_order(slices).tolist(), rank, "INT")   # the slice of each rank
    whole = t.math("FLOOR", t.math("ADD", count, 1e-6))
    frac = t.math("SUBTRACT", count, whole)
    frac = t.math("MULTIPLY", frac, t.math("GREATER_THAN", frac, 1e-6))
    active = t.math("LESS_THAN", rank, t.math("SUBTRACT", count, 1e-6))
    incoming = t.math("MULTIPLY", active, t.math("GREATER_THAN", rank, t.math("SUBTRACT", count, 1.0 - 1e-6)))
    geo = store(t, pts.outputs[0], "pelt_slice", order, "INT", "POINT")
    geo = store(t, geo, "pelt_active", active, "FLOAT", "POINT")
    geo = store(t, geo, "pelt_incoming", incoming, "FLOAT", "POINT")
    # active shells by slice, lowest first (the others after them)
    sort = t.node("GeometryNodeSortElements", domain="POINT")
    t.link(geo, sort.inputs["Geometry"])
    t.link(t.math("ADD", order, t.math("MULTIPLY", t.math("SUBTRACT", 1.0, active), 1000.0)), sort.inputs["Sort Weight"])
    geo = sort.outputs[0]
    index = t.node("GeometryNodeInputIndex").outputs[0]
    previous = t.math("MAXIMUM", t.math("SUBTRACT", index, 1.0), 0.0)
    first = t.math("LESS_THAN", index, 0.5)

    def below(name, data_type="FLOAT", at_first=0.0):
        value = sample(t, geo, named(t, name, data_type).outputs["Attribute"], previous, data_type)
        return switch(t, data_type, first, value, at_first)

    sigma = named(t, "pelt_slice", "INT").outputs["Attribute"]
    sigma_below = below("pelt_slice", "INT", -1)
    # cumulative share of the coat's mean optical depth: cum[j + 1] = share of slices 0 … j
    running = _running_depth(slices, depths)

    def cum_at(index_socket):
        socket = table(t, running, index_socket, "FLOAT")
        socket.node.label = DEPTHS_LABEL
        return socket

    run_start = cum_at(t.math("ADD", sigma_below, 1.0))
    others = t.math("SUBTRACT", cum_at(sigma), run_start)                  # slices below + 1 … sigma - 1
    run = t.math("SUBTRACT", cum_at(t.math("ADD", sigma, 1.0)), run_start)  # … and its own
    gap = t.math("SUBTRACT", sigma, sigma_below)
    yield 2 / 3
    geo = store(t, geo, "pelt_gap", gap, "FLOAT", "POINT")
    geo = store(t, geo, "pelt_run", run, "FLOAT", "POINT")
    is_active = named(t, "pelt_active").outputs["Attribute"]
    is_incoming = named(t, "pelt_incoming").outputs["Attribute"]
    inherit = t.math("MULTIPLY", below("pelt_incoming"), t.math("SUBTRACT", 1.0, frac))   # (1 - f) if the shell below is coming in
    keep = t.math("SUBTRACT", 1.0, t.math("MULTIPLY", is_incoming, t.math("SUBTRACT", 1.0, frac)))   # f for the incoming one
    weight = t.math("MULTIPLY", is_active, t.math("ADD", t.math("MULTIPLY", keep, gap), t.math("MULTIPLY", inherit, below("pelt_gap"))))
    fill = t.math("MULTIPLY", is_active, t.math("ADD", t.math("MULTIPLY", keep, others), t.math("MULTIPLY", inherit, below("pelt_run"))))
    height = t.math("DIVIDE", t.math("ADD", sigma, 1.0), float(slices))
    # on the points: Instance on Points hands them to the instances, and realising to every shell vertex
    # (the skin has none of them; the fins carry their own height)
    geo = store(t, geo, A.WEIGHT, weight, "FLOAT", "POINT")
    geo = store(t, geo, A.FILL, fill, "FLOAT", "POINT")
    geo = store(t, geo, A.HEIGHT, height, "FLOAT", "POINT")
    points = remove(t, geo, ("pelt_active", "pelt_incoming", "pelt_gap", "pelt_run"))
    slice_index = named(t, "pelt_slice", "INT").outputs["Attribute"]
    inst = t.node("GeometryNodeInstanceOnPoints")
    t.link(points, inst.inputs["Points"])
    t.link(variants.outputs[0], inst.inputs["Instance"])
    inst.inputs["Pick Instance"].default_value = True
    t.link(t.math("FLOOR", t.math("DIVIDE", t.math("ADD", slice_index, 0.5), float(A.SLICES_PER_IMAGE))), inst.inputs["Instance Index"])
    shells = remove(t, inst.outputs[0], ("pelt_slice",))
    fin_mat = t.node("GeometryNodeSetMaterial")
    t.link(fins, fin_mat.inputs["Geometry"])
    fin_mat.inputs["Material"].default_value = fin_material
    as_instance = t.node("GeometryNodeGeometryToInstance")
    t.link(fin_mat.outputs[0], as_instance.inputs[0])
    join = t.node("GeometryNodeJoinGeometry")   # instances only: no copy yet
    t.link(as_instance.outputs[0], join.inputs[0])
    t.link(shells, join.inputs[0])
    real = t.node("GeometryNodeRealizeInstances")
    t.link(join.outputs[0], real.inputs["Geometry"])
    lift = t.node("GeometryNodeSetPosition")      # shells by their height, fin tops by 1, fin roots by 0
    t.link(real.outputs[0], lift.inputs["Geometry"])
    reach = t.math("MULTIPLY", named(t, A.REACH).outputs["Attribute"], named(t, A.HEIGHT).outputs["Attribute"])
    t.link(t.vmath("SCALE", named(t, A.TANGENT, "FLOAT_VECTOR").outputs["Attribute"], scale=reach), lift.inputs["Offset"])
    coat = remove(t, lift.outputs[0], (A.REACH,))
    # Pelt's shot scan reads the wanted count off the bare skin instead of building the coat.
    measured = store(t, core.outputs["Skin"], A.NEED, core.outputs["Need"], "FLOAT", "POINT")
    t.link(switch(t, "GEOMETRY", gi.outputs["Measure"], coat, measured), go.inputs["Geometry"])
