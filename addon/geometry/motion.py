"""Fur that moves: droop under gravity, wind, and inertia, as a modifier of its own after the coat's.

A coat with every motion setting at zero has no motion modifier, so it costs nothing and does not
re-evaluate per frame (a Simulation Zone or a Scene Time node would make it, even behind a Switch).
The group is built from the parts a coat uses, and shared by coats that use the same parts:

- droop: static, a bend towards the gravity direction along the skin (its tangential part);
- wind: a world-space noise field over scene time (so neighbouring patches move together);
- inertia: a damped spring per surface vertex in a Simulation Zone, in world space (see
  :mod:`furgen.motion`, whose expressions it computes). Its state is only the surface points' offset,
  velocity and rest place, which is what a bake stores.

Each coat vertex is displaced by its surface vertex's tip displacement times ``bend(height)``, held
within the fur's height there; the lighting tangent follows the bent strand's derivative; fins, whose
tips sit at height 1, lean with the tip as straight quads.
"""

from __future__ import annotations

import math

import bpy

from ... import settings as S
from ... import attributes as A
from ...shaders.nodetree import Tree
from . import inputs as GI
from .nodes import named, remove, sample, store, switch

MODIFIER = "Pelt Motion"
TAG = "pelt_motion_parts"     # ID property of a motion group: the parts it has, e.g. "droop,inertia"
VERSION_TAG = "pelt_motion_version"
VERSION = 2

def find_group(parts):
    tag = ",".join(parts)
    return next((g for g in bpy.data.node_groups if g.bl_idname == "GeometryNodeTree" and g.get(TAG) == tag), None)


def motion_group(parts):
    """The shared group for ``parts`` (built once per file, rebuilt when VERSION changes)."""
    tree = find_group(parts)
    if tree is not None and tree.get(VERSION_TAG) == VERSION:
        return tree
    if tree is None:
        tree = bpy.data.node_groups.new("Pelt Motion (" + ", ".join(p.title() for p in parts) + ")", "GeometryNodeTree")
    GI.declare(tree, S.MOTION, outputs=(("Geometry", "OUTPUT", "NodeSocketGeometry", {}), ("Geometry", "INPUT", "NodeSocketGeometry", {})))
    _build(Tree(tree), parts)
    tree[TAG] = ",".join(parts)
    tree[VERSION_TAG] = VERSION
    return tree


def _xform_dir(t, matrix, vector):
    n = t.node("FunctionNodeTransformDirection")
    t.set(n.inputs["Direction"], vector)
    t.link(matrix, n.inputs["Transform"])
    return n.outputs[0]


def _xform_point(t, matrix, vector):
    n = t.node("FunctionNodeTransformPoint")
    t.set(n.inputs["Vector"], vector)
    t.link(matrix, n.inputs["Transform"])
    return n.outputs[0]


def _tangential(t, vector, normal):
    """``vector`` without its component along the unit ``normal``."""
    along = t.vmath("SCALE", normal, scale=t.vmath("DOT_PRODUCT", vector, normal, out="Value"))
    return t.vmath("SUBTRACT", vector, along)


def _build(t, parts):
    gi = t.node("NodeGroupInput")
    go = t.node("NodeGroupOutput")
    I = gi.outputs
    coat = I["Geometry"]
    # the coat's world matrix (the surface's: the coat is its child with an identity parent inverse)
    me = t.node("GeometryNodeObjectInfo", transform_space="ORIGINAL")
    t.link(t.node("GeometryNodeSelfObject").outputs[0], me.inputs["Object"])
    world = me.outputs["Transform"]
    inv = t.node("FunctionNodeInvertMatrix")
    t.link(world, inv.inputs["Matrix"])
    local = inv.outputs["Matrix"]

    # the surface, per vertex: world position, world unit normal and the fur's world height there
    surface = t.node("GeometryNodeObjectInfo", transform_space="RELATIVE")
    t.link(I["Surface"], surface.inputs["Object"])
    skin = surface.outputs["Geometry"]
    length = named(t, I["Length Map"])
    length = switch(t, "FLOAT", length.outputs["Exists"], 1.0, t.math("MAXIMUM", length.outputs["Attribute"], 0.0))
    normal_local = t.vmath("NORMALIZE", t.node("GeometryNodeInputNormal").outputs["Normal"])
    reach_w = _xform_dir(t, world, t.vmath("SCALE", normal_local, scale=t.math("MULTIPLY", I["Height"], length)))
    limit = t.vmath("LENGTH", reach_w, out="Value")                    # the fur's height there, in world units
    normal_w = t.vmath("NORMALIZE", reach_w)
    pos_w = _xform_point(t, world, t.node("GeometryNodeInputPosition").outputs[0])
    skin = store(t, skin, "pelt_m_limit", limit, "FLOAT", "POINT")
    skin = store(t, skin, "pelt_m_reach", t.math("MULTIPLY", I["Height"], length), "FLOAT", "POINT")   # the same, local
    skin = store(t, skin, "pelt_m_normal", normal_w, "FLOAT_VECTOR", "POINT")
    skin = store(t, skin, "pelt_m_rest", t.vmath("ADD", pos_w, reach_w), "FLOAT_VECTOR", "POINT")
    points = t.node("GeometryNodeMeshToPoints", mode="VERTICES")
    t.link(skin, points.inputs["Mesh"])
    points = points.outputs[0]

    def at(name, data_type="FLOAT_VECTOR"):
        return named(t, name, data_type).outputs["Attribute"]

    tip = t.vmath("SCALE", (0.0, 0.0, 0.0), scale=0.0)   # the tip displacement per surface point (world), summed
    if "droop" in parts:
        sag = _tangential(t, t.vmath("NORMALIZE", I["Gravity"]), at("pelt_m_normal"))
        tip = t.vmath("ADD", tip, t.vmath("SCALE", sag, scale=t.math("MULTIPLY", I["Droop"], at("pelt_m_limit", "FLOAT"))))
    if "wind" in parts:
        time = t.node("GeometryNodeInputSceneTime").outputs["Seconds"]
        noise = t.node("ShaderNodeTexNoise", noise_dimensions="4D")
        t.link(t.vmath("SCALE", at("pelt_m_rest"), scale=t.math("DIVIDE", 1.0, t.math("MAXIMUM", I["Gust Size"], 1e-4))), noise.inputs["Vector"])
        t.link(t.math("MULTIPLY", time, I["Gust Speed"]), noise.inputs["W"])
        noise.inputs["Detail"].default_value = 1.0
        gust = t.vmath("SCALE", t.vmath("SUBTRACT", noise.outputs["Color"], (0.5, 0.5, 0.5)), scale=2.0)   # about -1 … 1 a channel
        strength = t.math("MULTIPLY", noise.outputs["Fac"], 2.0)                                       # about 0 … 2, mean 1
        blow = t.vmath("ADD", t.vmath("SCALE", t.vmath("NORMALIZE", I["Wind Direction"]), scale=strength), t.vmath("SCALE", gust, scale=0.5))
        blow = _tangential(t, blow, at("pelt_m_normal"))
        tip = t.vmath("ADD", tip, t.vmath("SCALE", blow, scale=t.math("MULTIPLY", I["Wind"], at("pelt_m_limit", "FLOAT"))))
    points = store(t, points, "pelt_m_tip", tip, "FLOAT_VECTOR", "POINT")
    if "inertia" in parts:
        state = _inertia(t, I, points)
        offset = sample(t, state, at("pelt_m_offset"), t.node("GeometryNodeInputIndex").outputs[0], "FLOAT_VECTOR")
        lag = t.vmath("SCALE", offset, scale=I["Inertia"])
        points = store(t, points, "pelt_m_tip", t.vmath("ADD", at("pelt_m_tip"), lag), "FLOAT_VECTOR", "POINT")
    # never further than the fur's height from where the still coat has it
    tip = at("pelt_m_tip")
    size = t.vmath("LENGTH", tip, out="Value")
    held = t.vmath("SCALE", tip, scale=t.math("DIVIDE", t.math("MINIMUM", size, at("pelt_m_limit", "FLOAT")), t.math("MAXIMUM", size, 1e-12)))
    points = store(t, points, "pelt_m_tip", held, "FLOAT_VECTOR", "POINT")

    # every coat vertex: its surface vertex's tip displacement, bent by height, in the coat's space
    vertex = named(t, A.VERTEX, "INT").outputs["Attribute"]
    tip_local = _xform_dir(t, local, sample(t, points, at("pelt_m_tip"), vertex, "FLOAT_VECTOR"))
    height = named(t, A.HEIGHT).outputs["Attribute"]
    power = t.math("ADD", 1.0, t.math("MULTIPLY", I["Stiffness"], 3.0))
    bend = t.math("POWER", t.math("MAXIMUM", height, 0.0), power)     # furgen.motion.bend
    move = t.vmath("SCALE", tip_local, scale=bend)
    # the bent strand's direction: the still tangent times the fur height, plus d(move)/d(height)
    slope = t.vmath("SCALE", tip_local, scale=t.math("MULTIPLY", power, t.math("POWER", t.math("MAXIMUM", height, 1e-3), t.math("SUBTRACT", power, 1.0))))
    reach = sample(t, points, at("pelt_m_reach", "FLOAT"), vertex, "FLOAT")
    still = t.vmath("SCALE", named(t, A.TANGENT, "FLOAT_VECTOR").outputs["Attribute"], scale=reach)
    tangent = t.vmath("NORMALIZE", t.vmath("ADD", still, slope))
    coat = store(t, coat, A.TANGENT, tangent, "FLOAT_VECTOR", "POINT")
    moved = t.node("GeometryNodeSetPosition")
    t.link(coat, moved.inputs["Geometry"])
    t.link(move, moved.inputs["Offset"])
    t.link(moved.outputs[0], go.inputs["Geometry"])


def _inertia(t, I, points):
    """The Simulation Zone: per surface point, the tip's offset from its rest place under a damped
    spring (furgen.motion.spring_step), restarted when the surface's vertex count changes."""
    sim_in = t.node("GeometryNodeSimulationInput")
    sim_out = t.node("GeometryNodeSimulationOutput")
    sim_in.pair_with_output(sim_out)
    start = store(t, points, "pelt_m_offset", (0.0, 0.0, 0.0), "FLOAT_VECTOR", "POINT")
    start = store(t, start, "pelt_m_velocity", (0.0, 0.0, 0.0), "FLOAT_VECTOR", "POINT")
    t.link(start, sim_in.inputs["Geometry"])
    before = sim_in.outputs["Geometry"]   # the state geometry of the previous step
    dt = sim_in.outputs["Delta Time"]

    def prev(name, data_type="FLOAT_VECTOR"):
        return sample(t, before, named(t, name, data_type).outputs["Attribute"],
                         t.node("GeometryNodeInputIndex").outputs[0], data_type)

    size_before = t.node("GeometryNodeAttributeDomainSize", component="POINTCLOUD")
    t.link(before, size_before.inputs["Geometry"])
    size_now = t.node("GeometryNodeAttributeDomainSize", component="POINTCLOUD")
    t.link(points, size_now.inputs["Geometry"])
    changed = t.math("COMPARE", size_before.outputs["Point Count"], size_now.outputs["Point Count"], 0.5)
    changed = t.math("SUBTRACT", 1.0, changed)
    warn = t.node("GeometryNodeWarning", warning_type="WARNING")
    t.set(warn.inputs["Show"], t.math("GREATER_THAN", changed, 0.5))
    warn.inputs["Message"].default_value = "Pelt: the surface's vertex count changed, so the fur's motion restarted"
    restart = warn.outputs["Show"]

    rest_now = named(t, "pelt_m_rest", "FLOAT_VECTOR").outputs["Attribute"]
    moved = t.vmath("SUBTRACT", rest_now, prev("pelt_m_rest"))
    o = t.vmath("SUBTRACT", prev("pelt_m_offset"), moved)
    v = prev("pelt_m_velocity")
    k = t.math("POWER", t.math("MULTIPLY", I["Spring"], 2.0 * math.pi), 2.0)
    c = t.math("MULTIPLY", t.math("MULTIPLY", I["Damping"], 2.0), t.math("SQRT", k))
    denom = t.math("ADD", t.math("ADD", 1.0, t.math("MULTIPLY", c, dt)), t.math("MULTIPLY", k, t.math("MULTIPLY", dt, dt)))
    v = t.vmath("SCALE", t.vmath("SUBTRACT", v, t.vmath("SCALE", o, scale=t.math("MULTIPLY", dt, k))), scale=t.math("DIVIDE", 1.0, denom))
    o = t.vmath("ADD", o, t.vmath("SCALE", v, scale=dt))
    size = t.vmath("LENGTH", o, out="Value")
    limit = named(t, "pelt_m_limit").outputs["Attribute"]
    scale = t.math("DIVIDE", t.math("MINIMUM", size, limit), t.math("MAXIMUM", size, 1e-30))
    o = t.vmath("SCALE", o, scale=scale)
    v = t.vmath("SCALE", v, scale=scale)
    step = store(t, points, "pelt_m_offset", o, "FLOAT_VECTOR", "POINT")
    step = store(t, step, "pelt_m_velocity", v, "FLOAT_VECTOR", "POINT")
    state = switch(t, "GEOMETRY", restart, step, start)
    # the state (what a bake stores): per surface point its offset, velocity and rest place, nothing else
    state = remove(t, state, ("pelt_m_tip", "pelt_m_limit", "pelt_m_normal", "pelt_m_reach"))
    t.link(state, sim_out.inputs["Geometry"])
    return sim_out.outputs["Geometry"]
