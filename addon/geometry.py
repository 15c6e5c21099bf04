"""The coat's Geometry Nodes: shells and fins built live from the surface's evaluated mesh.

Two groups. The shared "Pelt Coat" core prepares the skin (every attribute a shell inherits, the hair
direction, the lift to the top shell), the fins and the shell count. Each coat's own wrapper turns the
count into shell instances at fixed slice heights (see :mod:`furgen.shells`), each wearing the material
of the image that holds its slice, and realises shells and fins once.
"""

from __future__ import annotations

from contextlib import contextmanager

import bpy

from ..shaders import attributes as A
from ..shaders.nodetree import Tree, interface

CORE_NAME = "Pelt Coat"
CORE_VERSION = 18  # bump when the tree changes: files made by older versions get rebuilt
CORE_TAG = "pelt_core_version"   # the ID property that marks the core group (its name is for people)

STABLE_OFF, STABLE_RENDERS, STABLE_ALWAYS = 0, 1, 2

# The modifier's inputs, described once: (name, socket type, default, extra socket properties)
INPUTS = [
    ("Surface", "NodeSocketObject", None, {}),
    ("Slices", "NodeSocketInt", 32, {"min_value": 1, "max_value": 256, "description": "Slices baked into the shell textures (set by Pelt)"}),
    ("Height", "NodeSocketFloat", 0.08, {"min_value": 0.0, "subtype": "DISTANCE", "description": "Fur height above the skin"}),
    ("Viewport Shells", "NodeSocketInt", 16, {"min_value": 1, "max_value": 256, "description": "Shells drawn in the viewport when Auto Shells is off"}),
    ("Render Shells", "NodeSocketInt", 32, {"min_value": 1, "max_value": 256, "description": "Shells drawn in renders when Auto Shells is off"}),
    ("Auto Shells", "NodeSocketBool", True, {"description": "Follow the fur's projected height in pixels for the scene camera"}),
    ("Min Shells", "NodeSocketInt", 4, {"min_value": 1, "max_value": 256}),
    ("Max Shells", "NodeSocketInt", 32, {"min_value": 1, "max_value": 256}),
    ("Pixels Per Shell", "NodeSocketFloat", 1.0, {"min_value": 0.05, "description": "Target spacing of neighbouring shells on screen"}),
    ("Focal Pixels", "NodeSocketFloat", 0.0, {"min_value": 0.0, "description": "Focal length in pixels (driven from the scene camera and render size)"}),
    ("Frame Width", "NodeSocketFloat", 0.0, {"min_value": 0.0, "description": "Render width in pixels (driven)"}),
    ("Frame Height", "NodeSocketFloat", 0.0, {"min_value": 0.0, "description": "Render height in pixels (driven)"}),
    ("Camera Culling", "NodeSocketBool", False, {"description": "No shells or fins on skin faces turned away from or outside the scene camera (adaptive mode only)"}),
    ("Cull Margin", "NodeSocketFloat", 0.5236, {"min_value": 0.0, "max_value": 1.5708, "subtype": "ANGLE", "description": "Faces turned this far past edge-on keep their fur (the silhouette's margin)"}),
    ("Stable Mode", "NodeSocketInt", STABLE_RENDERS, {"min_value": 0, "max_value": 2, "description": "0 off, 1 renders, 2 always: a fixed shell count and fin set"}),
    ("Stable Shells", "NodeSocketInt", 0, {"min_value": 0, "max_value": 256, "description": "Shells built in stable mode: the largest count of the shot (set by Pelt)"}),
    ("Measure", "NodeSocketBool", False, {"description": "Output only the skin with the wanted shell count (Pelt's shot scan)"}),
    ("Fins", "NodeSocketBool", True, {}),
    ("Silhouette Fins", "NodeSocketBool", False, {"description": "Fins only where the fin material would show them (adaptive mode only)"}),
    ("Fin Fade Angle", "NodeSocketFloat", 0.436, {"subtype": "ANGLE", "description": "The fin material's fade angle: silhouette fins are kept where it shows them"}),
    ("Density Mask", "NodeSocketString", "", {"description": "Vertex group or attribute: where zero, no fur is made"}),
    ("Length Map", "NodeSocketString", "", {"description": "Vertex group or attribute scaling the fur height; zero makes no fur"}),
    ("UV Map", "NodeSocketString", "UVMap", {}),
    ("UV Scale", "NodeSocketFloat", 1.0, {"min_value": 0.0, "description": "Texture tiles per UV unit"}),
    ("Tile Size", "NodeSocketFloat", 0.25, {"min_value": 1e-6, "subtype": "DISTANCE", "description": "Side of one texture tile on the surface"}),
    ("Lean", "NodeSocketFloat", 0.0, {"min_value": 0.0, "description": "Sideways reach per unit of height of the hairs' mean lean (tan of the mean tilt)"}),
    ("Comb Angle", "NodeSocketFloat", 0.0, {"subtype": "ANGLE", "description": "Hair direction in UV space where no comb map is painted (0 = +U)"}),
    ("Comb Map", "NodeSocketString", A.COMB, {"description": "Colour attribute (face corners) painting the hair direction in UV space"}),
    ("Motion", "NodeSocketBool", False, {"description": "Keep each vertex's surface vertex index for the motion modifier (set by Pelt)"}),
]


def input_names():
    return [name for name, *_ in INPUTS]


CORE_OUTPUTS = [("Skin", "OUTPUT", "NodeSocketGeometry", {}), ("Fins", "OUTPUT", "NodeSocketGeometry", {}),
                ("Count", "OUTPUT", "NodeSocketFloat", {}), ("Drawn", "OUTPUT", "NodeSocketInt", {}),
                ("Need", "OUTPUT", "NodeSocketFloat", {})]


def _declare(tree, outputs=(("Geometry", "OUTPUT", "NodeSocketGeometry", {}),), extra=()):
    sockets = list(outputs)
    for name, kind, default, props in INPUTS + list(extra):
        p = dict(props)
        if default is not None:
            p["default_value"] = default
        sockets.append((name, "INPUT", kind, p))
    interface(tree, sockets)


def find_core():
    """The file's core group, found by its tag (a renamed core is still found)."""
    return next((g for g in bpy.data.node_groups if g.bl_idname == "GeometryNodeTree" and CORE_TAG in g), None)


def core_group():
    """The shared group: the prepared skin, the fins and the shell count. Built once per file (and
    rebuilt in place when CORE_VERSION changes)."""
    tree = find_core()
    if tree is not None and tree[CORE_TAG] == CORE_VERSION:
        return tree
    if tree is None:
        tree = bpy.data.node_groups.new(CORE_NAME, "GeometryNodeTree")
    _declare(tree, CORE_OUTPUTS)
    _build_core(Tree(tree))
    tree[CORE_TAG] = CORE_VERSION
    return tree


def _named(t, name_socket, data_type="FLOAT"):
    n = t.node("GeometryNodeInputNamedAttribute", data_type=data_type)
    t.set(n.inputs["Name"], name_socket)
    return n


def _store(t, geo, name, value, data_type, domain, selection=None):
    n = t.node("GeometryNodeStoreNamedAttribute", data_type=data_type, domain=domain)
    t.link(geo, n.inputs["Geometry"])
    n.inputs["Name"].default_value = name
    t.set(n.inputs["Value"], value)
    if selection is not None:
        t.set(n.inputs["Selection"], selection)
    return n.outputs[0]


def _switch(t, kind, cond, false, true):
    n = t.node("GeometryNodeSwitch", input_type=kind)
    t.set(n.inputs["Switch"], cond)
    t.set(n.inputs["False"], false)
    t.set(n.inputs["True"], true)
    return n.outputs[0]


def _delete(t, geo, selection, domain, mode="ALL"):
    n = t.node("GeometryNodeDeleteGeometry", domain=domain, mode=mode)
    t.link(geo, n.inputs["Geometry"])
    t.set(n.inputs["Selection"], selection)
    return n.outputs[0]


def _remove(t, geo, names):
    for name in names:
        rm = t.node("GeometryNodeRemoveAttribute")
        t.link(geo, rm.inputs["Geometry"])
        t.set(rm.inputs["Name"], name)
        geo = rm.outputs[0]
    return geo


def _sample(t, geo, value, index, data_type, domain="POINT"):
    n = t.node("GeometryNodeSampleIndex", data_type=data_type, domain=domain)
    t.link(geo, n.inputs["Geometry"])
    t.set(n.inputs["Value"], value)
    t.set(n.inputs["Index"], index)
    return n.outputs[0]


def _on_domain(t, value, domain, data_type="FLOAT"):
    n = t.node("GeometryNodeFieldOnDomain", data_type=data_type, domain=domain)
    t.link(value, n.inputs[0])
    return n.outputs[0]


def _xy(t, vector):
    sep = t.node("ShaderNodeSeparateXYZ")
    t.link(vector, sep.inputs[0])
    return sep.outputs["X"], sep.outputs["Y"]


def _direction_field(t, geo, I, normal):
    """Per skin point: the hair direction in the tangent plane (object space), of length 0 to 1.

    The direction is given in UV space (a painted comb map, or the Comb Angle) and carried onto the
    surface through each face corner's UV Jacobian (dP/du, dP/dv of the corner's triangle with its
    neighbours), so it turns with the skin wherever the surface deforms. Corners average to points;
    a corner whose UVs have no area adds nothing. Length is the comb's strength (neutral grey: 0)."""
    corner = t.node("GeometryNodeInputIndex").outputs[0]

    def neighbour(offset):
        n = t.node("GeometryNodeOffsetCornerInFace")
        t.link(corner, n.inputs["Corner Index"])
        n.inputs["Offset"].default_value = offset
        return n.outputs[0]

    def at(corner_index):
        vert = t.node("GeometryNodeVertexOfCorner")
        t.link(corner_index, vert.inputs["Corner Index"])
        p = _sample(t, geo, t.node("GeometryNodeInputPosition").outputs[0], vert.outputs[0], "FLOAT_VECTOR")
        uv = _sample(t, geo, _named(t, A.UV, "FLOAT_VECTOR").outputs["Attribute"], corner_index, "FLOAT_VECTOR", "CORNER")
        return p, uv

    p0, uv0 = at(corner)
    p1, uv1 = at(neighbour(1))
    p2, uv2 = at(neighbour(-1))
    e1, e2 = t.vmath("SUBTRACT", p1, p0), t.vmath("SUBTRACT", p2, p0)
    ax, ay = _xy(t, t.vmath("SUBTRACT", uv1, uv0))
    bx, by = _xy(t, t.vmath("SUBTRACT", uv2, uv0))
    det = t.math("SUBTRACT", t.math("MULTIPLY", ax, by), t.math("MULTIPLY", bx, ay))
    ok = t.math("GREATER_THAN", t.math("ABSOLUTE", det), 1e-12)
    inv = t.math("DIVIDE", ok, t.math("MAXIMUM", t.math("ABSOLUTE", det), 1e-12))
    inv = t.math("MULTIPLY", inv, t.math("SIGN", det))
    dpdu = t.vmath("SCALE", t.vmath("SUBTRACT", t.vmath("SCALE", e1, scale=by), t.vmath("SCALE", e2, scale=ay)), scale=inv)
    dpdv = t.vmath("SCALE", t.vmath("SUBTRACT", t.vmath("SCALE", e2, scale=ax), t.vmath("SCALE", e1, scale=bx)), scale=inv)
    # the UV-space direction: the comb map's RG (0.5 = none), else the constant Comb Angle at full strength
    comb = _named(t, I["Comb Map"], "FLOAT_VECTOR")
    painted = t.vmath("SUBTRACT", t.vmath("SCALE", comb.outputs["Attribute"], scale=2.0), (1.0, 1.0, 1.0))
    cx, cy = _xy(t, painted)
    angle = t.node("ShaderNodeCombineXYZ")
    t.link(t.math("COSINE", I["Comb Angle"]), angle.inputs["X"])
    t.link(t.math("SINE", I["Comb Angle"]), angle.inputs["Y"])
    flat = t.node("ShaderNodeCombineXYZ")
    t.link(cx, flat.inputs["X"])
    t.link(cy, flat.inputs["Y"])
    uv_dir = _switch(t, "VECTOR", comb.outputs["Exists"], angle.outputs[0], flat.outputs[0])
    ux, uy = _xy(t, uv_dir)
    strength = t.math("MINIMUM", t.vmath("LENGTH", uv_dir, out="Value"), 1.0)
    on_skin = t.vmath("ADD", t.vmath("SCALE", dpdu, scale=ux), t.vmath("SCALE", dpdv, scale=uy))
    unit = t.vmath("SCALE", t.vmath("NORMALIZE", on_skin), scale=strength)
    geo = _store(t, geo, "pelt_comb_corner", unit, "FLOAT_VECTOR", "CORNER")
    geo = _store(t, geo, "pelt_comb_strength", strength, "FLOAT", "CORNER")
    # the corners' mean direction, at their mean strength: averaging unit vectors that differ from
    # face to face would shorten the lean on a coarse mesh
    averaged = _on_domain(t, _named(t, "pelt_comb_corner", "FLOAT_VECTOR").outputs["Attribute"], "POINT", "FLOAT_VECTOR")
    mean_strength = _on_domain(t, _named(t, "pelt_comb_strength").outputs["Attribute"], "POINT")
    along_n = t.vmath("SCALE", normal, scale=t.vmath("DOT_PRODUCT", averaged, normal, out="Value"))
    tangential = t.vmath("SUBTRACT", averaged, along_n)
    direction = t.vmath("SCALE", t.vmath("NORMALIZE", tangential), scale=t.math("MINIMUM", mean_strength, 1.0))
    return geo, direction


def _cull(t, skin, I, cam, has_cam, mode_on, normal):
    """Camera culling: drop the skin faces none of whose vertices can show fur to the camera, that is
    turned more than Cull Margin past edge-on or whose fur (a sphere of the top shell's reach around
    the vertex) lies outside the frame. The topology then follows the camera, so it is an adaptive-mode
    option: stable mode keeps every face."""
    pos = t.node("GeometryNodeInputPosition").outputs[0]
    to_cam = t.node("FunctionNodeInvertMatrix")
    t.link(cam.outputs["Transform"], to_cam.inputs[0])
    local = t.node("FunctionNodeTransformPoint")
    t.link(pos, local.inputs["Vector"])
    t.link(to_cam.outputs[0], local.inputs["Transform"])
    sep = t.node("ShaderNodeSeparateXYZ")
    t.link(local.outputs[0], sep.inputs[0])
    depth = t.math("MULTIPLY", sep.outputs["Z"], -1.0)
    reach = t.vmath("LENGTH", _named(t, A.LIFT, "FLOAT_VECTOR").outputs["Attribute"], out="Value")
    focal = t.math("MAXIMUM", I["Focal Pixels"], 1e-6)

    def inside(coord, frame):   # |coord| within the frame's half-width at this depth, plus the reach
        tan = t.math("DIVIDE", t.math("MULTIPLY", frame, 0.5), focal)
        slack = t.math("MULTIPLY", reach, t.math("SQRT", t.math("ADD", 1.0, t.math("MULTIPLY", tan, tan))))
        return t.math("LESS_THAN", t.math("ABSOLUTE", coord), t.math("ADD", t.math("MULTIPLY", depth, tan), slack))

    in_front = t.math("GREATER_THAN", t.math("ADD", depth, reach), 0.0)
    view = t.vmath("NORMALIZE", t.vmath("SUBTRACT", cam.outputs["Location"], pos))
    facing = t.math("GREATER_THAN", t.vmath("DOT_PRODUCT", normal, view, out="Value"), t.math("MULTIPLY", t.math("SINE", I["Cull Margin"]), -1.0))
    seen = t.math("MULTIPLY", t.math("MULTIPLY", inside(sep.outputs["X"], I["Frame Width"]), inside(sep.outputs["Y"], I["Frame Height"])),
                  t.math("MULTIPLY", in_front, facing))
    on = t.math("MULTIPLY", t.math("MULTIPLY", I["Camera Culling"], has_cam),
                t.math("MULTIPLY", t.math("SUBTRACT", 1.0, mode_on), t.math("GREATER_THAN", I["Focal Pixels"], 0.0)))
    hidden = t.math("MULTIPLY", on, t.math("LESS_THAN", _on_domain(t, seen, "FACE"), 1e-6))   # no vertex of the face seen
    skin = _delete(t, skin, hidden, "FACE", "ONLY_FACE")
    return _delete(t, skin, t.math("LESS_THAN", t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Face Count"], 0.5), "POINT")


CHORD_FLAT = 100.0   # radii of curvature above this many fur heights count as flat


def _chord_weight(t, skin, normal, height):
    """Per skin point: how much fur a line of sight grazing the skin there crosses, relative to the
    skin's mean. The chord through fur of height H over skin curved with radius R is about
    2 sqrt(2 R H), so the weight is sqrt(R) over its mean on the skin (mean 1: the fin texture's one
    optical depth stays the coat's average). R is 1 / the mean normal curvature of the point's edges
    (the angle between their end normals over their length), capped at CHORD_FLAT fur heights."""
    ends = t.node("GeometryNodeInputMeshEdgeVertices")
    n1 = _sample(t, skin, normal, ends.outputs["Vertex Index 1"], "FLOAT_VECTOR")
    n2 = _sample(t, skin, normal, ends.outputs["Vertex Index 2"], "FLOAT_VECTOR")
    cos = t.math("MAXIMUM", t.math("MINIMUM", t.vmath("DOT_PRODUCT", n1, n2, out="Value"), 1.0), -1.0)
    span = t.vmath("DISTANCE", ends.outputs["Position 1"], ends.outputs["Position 2"], out="Value")
    bend = t.math("DIVIDE", t.math("ARCCOSINE", cos), t.math("MAXIMUM", span, 1e-12))
    flat = t.math("DIVIDE", 1.0, t.math("MAXIMUM", t.math("MULTIPLY", height, CHORD_FLAT), 1e-9))
    radius = t.math("DIVIDE", 1.0, t.math("MAXIMUM", _on_domain(t, bend, "EDGE"), flat))   # edges -> point: their mean
    root = t.math("SQRT", radius)
    mean = t.node("GeometryNodeAttributeStatistic", data_type="FLOAT", domain="POINT")
    t.link(skin, mean.inputs["Geometry"])
    t.link(root, mean.inputs["Attribute"])
    return t.math("DIVIDE", root, t.math("MAXIMUM", mean.outputs["Mean"], 1e-12))


def _build_core(t: Tree):
    gi = t.node("NodeGroupInput")
    go = t.node("NodeGroupOutput")
    I = gi.outputs  # noqa: E741

    surface = t.node("GeometryNodeObjectInfo", transform_space="RELATIVE")
    t.link(I["Surface"], surface.inputs["Object"])
    geo = surface.outputs["Geometry"]
    # which surface vertex each coat vertex grows from: the motion modifier's state is kept per surface
    # vertex (dropped at the outputs unless Motion is on, so a still coat carries nothing extra)
    geo = _store(t, geo, A.VERTEX, t.node("GeometryNodeInputIndex").outputs[0], "INT", "POINT")

    # Only faces carry fur: drop loose edges and loose vertices (and everything that is not a mesh).
    edge_faces = t.node("GeometryNodeInputMeshEdgeNeighbors").outputs["Face Count"]
    geo = _delete(t, geo, t.math("LESS_THAN", edge_faces, 0.5), "EDGE", "EDGE_FACE")
    vert_faces = t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Face Count"]
    geo = _delete(t, geo, t.math("LESS_THAN", vert_faces, 0.5), "POINT")

    # Per-area control: density mask and length map, 1 where the attribute does not exist.
    def map_or_one(name_socket):
        n = _named(t, name_socket)
        return _switch(t, "FLOAT", n.outputs["Exists"], 1.0, t.math("MAXIMUM", n.outputs["Attribute"], 0.0))

    density = map_or_one(I["Density Mask"])
    length = map_or_one(I["Length Map"])
    grows = t.math("MULTIPLY", density, length)
    geo = _delete(t, geo, t.math("LESS_THAN", _on_domain(t, grows, "FACE"), 1e-6), "FACE", "ONLY_FACE")
    geo = _delete(t, geo, t.math("LESS_THAN", t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Face Count"], 0.5), "POINT")

    normal = t.vmath("NORMALIZE", t.node("GeometryNodeInputNormal").outputs["Normal"])
    geo = _store(t, geo, A.BASE_NORMAL, normal, "FLOAT_VECTOR", "POINT")
    geo = _store(t, geo, A.DENSITY, density, "FLOAT", "POINT")
    # texture coordinates in tiles; without the named UV map, a planar projection of the positions
    uv = _named(t, I["UV Map"], "FLOAT_VECTOR")
    pos = t.node("GeometryNodeInputPosition").outputs[0]
    planar = t.vmath("SCALE", pos, scale=t.math("DIVIDE", 1.0, I["Tile Size"]))
    uv_tiles = _switch(t, "VECTOR", uv.outputs["Exists"], planar, t.vmath("SCALE", uv.outputs["Attribute"], scale=I["UV Scale"]))
    geo = _store(t, geo, A.UV, uv_tiles, "FLOAT2", "CORNER")
    # One hair direction: the field leans the shells (a shear), the fins and the lighting tangent alike.
    geo, direction = _direction_field(t, geo, I, normal)
    lean = t.vmath("ADD", normal, t.vmath("SCALE", direction, scale=I["Lean"]))
    geo = _store(t, geo, A.TANGENT, t.vmath("NORMALIZE", lean), "FLOAT_VECTOR", "POINT")
    # the offset of the top shell, computed once on the (small) skin; every shell and fin top is lifted
    # by it times its relative height
    geo = _store(t, geo, A.LIFT, t.vmath("SCALE", lean, scale=t.math("MULTIPLY", I["Height"], length)), "FLOAT_VECTOR", "POINT")
    geo = _store(t, geo, A.KIND, A.KIND_SHELL, "INT", "FACE")
    skin = _remove(t, geo, (I["UV Map"], "pelt_comb_corner", "pelt_comb_strength", I["Comb Map"]))   # pelt_uv carries the UVs, scaled
    # (a coat without fins skips the edge pass: the switch evaluates only the branch it picks)
    weight = _switch(t, "FLOAT", I["Fins"], 1.0, _chord_weight(t, skin, normal, I["Height"]))
    skin = _store(t, skin, A.FIN_WEIGHT, weight, "FLOAT", "POINT")

    # Camera, in this object's space. A missing camera reads as scale 0.
    cam = t.node("GeometryNodeObjectInfo", transform_space="RELATIVE")
    t.link(t.node("GeometryNodeInputActiveCamera").outputs[0], cam.inputs["Object"])
    has_cam = t.math("GREATER_THAN", t.vmath("LENGTH", cam.outputs["Scale"], out="Value"), 0.0)
    cam_pos = cam.outputs["Location"]
    viewport = t.node("GeometryNodeIsViewport").outputs[0]
    # Stable topology (renders, or always) fixes the shell count and the fin set for the shot.
    mode_on = _switch(t, "BOOLEAN", viewport, t.math("GREATER_THAN", I["Stable Mode"], 0.5), t.math("GREATER_THAN", I["Stable Mode"], 1.5))
    skin = _cull(t, skin, I, cam, has_cam, mode_on, normal)

    # Shell count (fractional): fixed per viewport/render, or so that neighbours sit about Pixels Per
    # Shell apart on screen (furgen.needed_shells computes the same).
    slices = t.math("MAXIMUM", I["Slices"], 1.0)
    top = t.math("MINIMUM", t.math("MAXIMUM", I["Max Shells"], 1.0), slices)
    dist = t.node("GeometryNodeAttributeStatistic", data_type="FLOAT", domain="POINT")
    t.link(skin, dist.inputs["Geometry"])
    t.link(t.vmath("DISTANCE", pos, cam_pos, out="Value"), dist.inputs["Attribute"])
    max_len = t.node("GeometryNodeAttributeStatistic", data_type="FLOAT", domain="POINT")
    t.link(skin, max_len.inputs["Geometry"])
    t.link(length, max_len.inputs["Attribute"])
    pixels = t.math("DIVIDE", t.math("MULTIPLY", t.math("MULTIPLY", I["Height"], max_len.outputs["Max"]), I["Focal Pixels"]),
                    t.math("MAXIMUM", dist.outputs["Min"], 1e-6))
    wanted = t.math("DIVIDE", pixels, I["Pixels Per Shell"])
    auto = t.math("MINIMUM", t.math("MAXIMUM", wanted, t.math("MINIMUM", I["Min Shells"], top)), top)
    use_auto = t.math("MULTIPLY", t.math("MULTIPLY", I["Auto Shells"], has_cam), t.math("GREATER_THAN", I["Focal Pixels"], 0.0))
    manual = _switch(t, "INT", viewport, I["Render Shells"], I["Viewport Shells"])
    manual = t.math("MINIMUM", t.math("MAXIMUM", manual, 1.0), slices)
    need = _switch(t, "FLOAT", use_auto, manual, auto)
    # Stable topology: in renders (or always) an auto coat builds the shot's largest count, every frame.
    stable = t.math("MULTIPLY", t.math("MULTIPLY", mode_on, use_auto), t.math("GREATER_THAN", I["Stable Shells"], 0.5))
    adaptive_drawn = t.math("CEIL", t.math("SUBTRACT", need, 1e-4))
    drawn = _switch(t, "FLOAT", stable, adaptive_drawn, t.math("MINIMUM", I["Stable Shells"], slices))
    drawn = t.math("MAXIMUM", drawn, 1.0)
    count = t.math("MINIMUM", need, drawn)

    # Fins: a quad on each chosen edge. Every edge, unless Silhouette Fins asks for only those the fin
    # material shows (a skin vertex seen within the fade angle of edge-on), which switches fins per
    # frame and so is an adaptive-mode option: stable mode keeps every edge. A fin is dropped only
    # where its material has already faded it out, so the switch shows no pop.
    view = t.vmath("NORMALIZE", t.vmath("SUBTRACT", cam_pos, pos))
    facing = t.math("ABSOLUTE", t.vmath("DOT_PRODUCT", normal, view, out="Value"))
    shows = t.math("LESS_THAN", facing, t.math("ADD", t.math("SINE", I["Fin Fade Angle"]), 0.05))
    near_silhouette = t.math("GREATER_THAN", _on_domain(t, shows, "EDGE"), 0.0)   # point -> edge averages: any vertex
    boundary = t.math("LESS_THAN", t.node("GeometryNodeInputMeshEdgeNeighbors").outputs["Face Count"], 1.5)
    only_silhouette = t.math("MULTIPLY", t.math("MULTIPLY", I["Silhouette Fins"], has_cam), t.math("SUBTRACT", 1.0, mode_on))
    chosen = _switch(t, "FLOAT", only_silhouette, 1.0, t.math("MAXIMUM", near_silhouette, boundary))
    chosen = t.math("MULTIPLY", chosen, I["Fins"])

    # The chosen edges as a wire mesh, extruded in one native pass into just the fin quads, sharing
    # vertices as the skin does. The extrusion has no offset: the one Set Position after realising
    # lifts fin tops (height 1) with the shells, along the same leaning lift.
    fin_src = _store(t, skin, "pelt_base_pos", pos, "FLOAT_VECTOR", "POINT")
    fin_src = _store(t, fin_src, "pelt_fin", chosen, "BOOLEAN", "EDGE")
    fin_src = _remove(t, fin_src, (A.UV, A.KIND))   # recomputed for fins: not worth carrying through
    fin_src = _delete(t, fin_src, True, "FACE", "ONLY_FACE")
    keep = _named(t, "pelt_fin", "BOOLEAN").outputs["Attribute"]
    fin_src = _delete(t, fin_src, t.math("LESS_THAN", keep, 0.5), "EDGE", "EDGE_FACE")
    fin_src = _delete(t, fin_src, t.math("LESS_THAN", t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Vertex Count"], 0.5), "POINT")
    extrude = t.node("GeometryNodeExtrudeMesh", mode="EDGES")
    t.link(fin_src, extrude.inputs["Mesh"])
    extrude.inputs["Offset"].default_value = (0.0, 0.0, 0.0)
    extrude.inputs["Offset Scale"].default_value = 0.0
    fins = _store(t, extrude.outputs["Mesh"], A.HEIGHT, extrude.outputs["Top"], "FLOAT", "POINT")
    fins = _store(t, fins, A.KIND, A.KIND_FIN, "INT", "FACE")
    # UVs: v up the fin (0 at the skin), u along the edge in tiles from the face's first corner.
    # The quad's diagonal corners 0 and 2 always sit on the edge's two different skin vertices.
    base_pos = _named(t, "pelt_base_pos", "FLOAT_VECTOR").outputs["Attribute"]
    face = t.node("GeometryNodeFaceOfCorner").outputs["Face Index"]

    def corner_base(sort):
        corners = t.node("GeometryNodeCornersOfFace")
        t.link(face, corners.inputs["Face Index"])
        corners.inputs["Sort Index"].default_value = sort
        vert = t.node("GeometryNodeVertexOfCorner")
        t.link(corners.outputs["Corner Index"], vert.inputs["Corner Index"])
        return _sample(t, fins, base_pos, vert.outputs["Vertex Index"], "FLOAT_VECTOR")

    p0 = corner_base(0)
    along = t.vmath("SUBTRACT", corner_base(2), p0)
    u = t.math("DIVIDE", t.vmath("DOT_PRODUCT", t.vmath("SUBTRACT", base_pos, p0), t.vmath("NORMALIZE", along), out="Value"), I["Tile Size"])
    rnd = t.node("FunctionNodeRandomValue", data_type="FLOAT")
    t.link(face, rnd.inputs["ID"])
    fuv = t.node("ShaderNodeCombineXYZ")
    t.link(t.math("ADD", u, rnd.outputs[1]), fuv.inputs["X"])
    t.link(_named(t, A.HEIGHT).outputs["Attribute"], fuv.inputs["Y"])
    fins = _store(t, fins, A.UV, fuv.outputs[0], "FLOAT2", "CORNER")
    fins = _remove(t, fins, ("pelt_base_pos", "pelt_fin"))

    skin = _remove(t, skin, (A.FIN_WEIGHT,))   # the fins' alone
    t.link(_switch(t, "GEOMETRY", I["Motion"], _remove(t, skin, (A.VERTEX,)), skin), go.inputs["Skin"])
    t.link(_switch(t, "GEOMETRY", I["Motion"], _remove(t, fins, (A.VERTEX,)), fins), go.inputs["Fins"])
    t.link(count, go.inputs["Count"])
    t.link(drawn, go.inputs["Drawn"])
    t.link(need, go.inputs["Need"])


def _around_core(tree, extra=()):
    """Clear ``tree`` into a group with the modifier's inputs (and ``extra``) that hands every input on
    to one core node. Returns (builder, group input, group output, core node)."""
    _declare(tree, extra=extra)
    t = Tree(tree)
    gi = t.node("NodeGroupInput")
    go = t.node("NodeGroupOutput")
    core = t.node("GeometryNodeGroup")
    core.node_tree = core_group()
    for item in INPUTS:
        t.link(gi.outputs[item[0]], core.inputs[item[0]])
    return t, gi, go, core


def wrapper_group(name: str, shell_materials, fin_material, slices: int, depths=(), existing=None):
    """The fur object's own group. Evaluated meshes keep the materials set in nodes, not the object's
    slots, so each image group's material goes on its own copy of the (small) skin, and each shell
    instance picks its copy: no pass over the full coat is needed to assign materials. Everything that
    differs between shells lives on the instances (a value a shell, not one a vertex) until one realise
    spreads it. Shell k of the drawing order sits at its slice's height and shows that slice."""
    import numpy as np
    from .. import furgen

    tree = existing or bpy.data.node_groups.new(name, "GeometryNodeTree")
    t, gi, go, core = _around_core(tree)
    count, drawn = core.outputs["Count"], core.outputs["Drawn"]
    variants = t.node("GeometryNodeGeometryToInstance")
    # A multi-input socket lists its newest link first and makes instances in that order: link the
    # materials last to first so instance i carries material i, and check that it does.
    for mat in reversed(shell_materials):
        sm = t.node("GeometryNodeSetMaterial")
        t.link(core.outputs["Skin"], sm.inputs["Geometry"])
        sm.inputs["Material"].default_value = mat
        t.link(sm.outputs[0], variants.inputs[0])
    order = [link.from_node.inputs["Material"].default_value for link in variants.inputs[0].links]
    if order != list(shell_materials):
        raise RuntimeError("Pelt: this Blender orders multi-input links differently; shell materials would be mixed up")
    # One point a drawn shell, in drawing order. Each works out which slices it stands for (see
    # furgen.shells): the run from above the next lower active shell up to its own, the shell coming in
    # taking its fraction of its run from the shell above it. Shells past the count weigh nothing.
    pts = t.node("GeometryNodePoints")
    t.link(drawn, pts.inputs["Count"])
    rank = t.node("GeometryNodeInputIndex").outputs[0]
    order = _table(t, furgen.draw_order(slices).tolist(), rank, "INT")   # the slice of each rank
    whole = t.math("FLOOR", t.math("ADD", count, 1e-6))
    frac = t.math("SUBTRACT", count, whole)
    frac = t.math("MULTIPLY", frac, t.math("GREATER_THAN", frac, 1e-6))
    active = t.math("LESS_THAN", rank, t.math("SUBTRACT", count, 1e-6))
    incoming = t.math("MULTIPLY", active, t.math("GREATER_THAN", rank, t.math("SUBTRACT", count, 1.0 - 1e-6)))
    geo = _store(t, pts.outputs[0], "pelt_slice", order, "INT", "POINT")
    geo = _store(t, geo, "pelt_active", active, "FLOAT", "POINT")
    geo = _store(t, geo, "pelt_incoming", incoming, "FLOAT", "POINT")
    # active shells by slice, lowest first (the others after them)
    sort = t.node("GeometryNodeSortElements", domain="POINT")
    t.link(geo, sort.inputs["Geometry"])
    t.link(t.math("ADD", order, t.math("MULTIPLY", t.math("SUBTRACT", 1.0, active), 1000.0)), sort.inputs["Sort Weight"])
    geo = sort.outputs[0]
    index = t.node("GeometryNodeInputIndex").outputs[0]
    previous = t.math("MAXIMUM", t.math("SUBTRACT", index, 1.0), 0.0)
    first = t.math("LESS_THAN", index, 0.5)

    def below(name, data_type="FLOAT", at_first=0.0):
        value = _sample(t, geo, _named(t, name, data_type).outputs["Attribute"], previous, data_type)
        return _switch(t, data_type, first, value, at_first)

    sigma = _named(t, "pelt_slice", "INT").outputs["Attribute"]
    sigma_below = below("pelt_slice", "INT", -1)
    # cumulative share of the coat's mean optical depth: cum[j + 1] = share of slices 0 … j
    running = np.concatenate([[0.0], np.cumsum(depths)]) if len(depths) == slices else np.arange(slices + 1, dtype=float)
    running = (running / max(float(running[-1]), 1e-12)).tolist()

    def cum_at(index_socket):
        return _table(t, running, index_socket, "FLOAT")

    run_start = cum_at(t.math("ADD", sigma_below, 1.0))
    others = t.math("SUBTRACT", cum_at(sigma), run_start)                  # slices below + 1 … sigma - 1
    run = t.math("SUBTRACT", cum_at(t.math("ADD", sigma, 1.0)), run_start)  # … and its own
    gap = t.math("SUBTRACT", sigma, sigma_below)
    geo = _store(t, geo, "pelt_gap", gap, "FLOAT", "POINT")
    geo = _store(t, geo, "pelt_run", run, "FLOAT", "POINT")
    is_active = _named(t, "pelt_active").outputs["Attribute"]
    is_incoming = _named(t, "pelt_incoming").outputs["Attribute"]
    inherit = t.math("MULTIPLY", below("pelt_incoming"), t.math("SUBTRACT", 1.0, frac))   # (1 - f) if the shell below is coming in
    keep = t.math("SUBTRACT", 1.0, t.math("MULTIPLY", is_incoming, t.math("SUBTRACT", 1.0, frac)))   # f for the incoming one
    weight = t.math("MULTIPLY", is_active, t.math("ADD", t.math("MULTIPLY", keep, gap), t.math("MULTIPLY", inherit, below("pelt_gap"))))
    fill = t.math("MULTIPLY", is_active, t.math("ADD", t.math("MULTIPLY", keep, others), t.math("MULTIPLY", inherit, below("pelt_run"))))
    height = t.math("DIVIDE", t.math("ADD", sigma, 1.0), float(slices))
    # on the points: Instance on Points hands them to the instances, and realising to every shell vertex
    # (the skin has none of them; the fins carry their own height)
    geo = _store(t, geo, A.WEIGHT, weight, "FLOAT", "POINT")
    geo = _store(t, geo, A.FILL, fill, "FLOAT", "POINT")
    geo = _store(t, geo, A.HEIGHT, height, "FLOAT", "POINT")
    points = _remove(t, geo, ("pelt_active", "pelt_incoming", "pelt_gap", "pelt_run"))
    slice_index = _named(t, "pelt_slice", "INT").outputs["Attribute"]
    inst = t.node("GeometryNodeInstanceOnPoints")
    t.link(points, inst.inputs["Points"])
    t.link(variants.outputs[0], inst.inputs["Instance"])
    inst.inputs["Pick Instance"].default_value = True
    t.link(t.math("FLOOR", t.math("DIVIDE", t.math("ADD", slice_index, 0.5), float(A.SLICES_PER_IMAGE))), inst.inputs["Instance Index"])
    shells = _remove(t, inst.outputs[0], ("pelt_slice",))
    fin_mat = t.node("GeometryNodeSetMaterial")
    t.link(core.outputs["Fins"], fin_mat.inputs["Geometry"])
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
    t.link(t.vmath("SCALE", _named(t, A.LIFT, "FLOAT_VECTOR").outputs["Attribute"],
                   scale=_named(t, A.HEIGHT).outputs["Attribute"]), lift.inputs["Offset"])
    coat = _remove(t, lift.outputs[0], (A.LIFT,))
    # Pelt's shot scan reads the wanted count off the bare skin instead of building the coat.
    measured = _store(t, core.outputs["Skin"], A.NEED, core.outputs["Need"], "FLOAT", "POINT")
    t.link(_switch(t, "GEOMETRY", gi.outputs["Measure"], coat, measured), go.inputs["Geometry"])
    tree[WRAPPER_TAG] = slices
    return tree


WRAPPER_TAG = "pelt_wrapper_slices"

PROXY_NAME = "Pelt Shadow Proxy"
PROXY_TAG = "pelt_proxy_version"
PROXY_VERSION = 1
PROXY_HEIGHT = 0.5   # of the fur height: the caster stands where the coat is about half way through
PROXY_INPUTS = [("Material", "NodeSocketMaterial", None, {"description": "The proxy's shadow material (set by Pelt)"})]


def find_proxy_group():
    return next((g for g in bpy.data.node_groups if g.bl_idname == "GeometryNodeTree" and PROXY_TAG in g), None)


def proxy_group():
    """The shared group of shadow proxies: one shell of the skin at PROXY_HEIGHT, turned inside out. Its
    material culls back faces in shadow maps, so only the side away from each light casts: the coat
    shades other objects (and the skin's far side) while its lit side is not shadowed by its own proxy."""
    tree = find_proxy_group()
    if tree is not None and tree[PROXY_TAG] == PROXY_VERSION:
        return tree
    tree = tree or bpy.data.node_groups.new(PROXY_NAME, "GeometryNodeTree")
    t, gi, go, core = _around_core(tree, PROXY_INPUTS)
    lift = t.node("GeometryNodeSetPosition")
    t.link(core.outputs["Skin"], lift.inputs["Geometry"])
    t.link(t.vmath("SCALE", _named(t, A.LIFT, "FLOAT_VECTOR").outputs["Attribute"], scale=PROXY_HEIGHT), lift.inputs["Offset"])
    flip = t.node("GeometryNodeFlipFaces")
    t.link(lift.outputs[0], flip.inputs["Mesh"])
    mat = t.node("GeometryNodeSetMaterial")
    t.link(flip.outputs[0], mat.inputs["Geometry"])
    t.link(gi.outputs["Material"], mat.inputs["Material"])
    t.link(mat.outputs[0], go.inputs["Geometry"])
    tree[PROXY_TAG] = PROXY_VERSION
    return tree


def _table(t, values, index, data_type):
    """values[index] for a field index: an Index Switch holding the list."""
    n = t.node("GeometryNodeIndexSwitch", data_type=data_type)
    while len(n.index_switch_items) < len(values):
        n.index_switch_items.new()
    for i, v in enumerate(values):
        n.inputs[i + 1].default_value = int(v) if data_type == "INT" else float(v)
    t.set(n.inputs["Index"], index)
    return n.outputs[0]


def set_input(modifier, name, value):
    """Set a modifier input by its interface name."""
    item = modifier.node_group.interface.items_tree[name]
    modifier[item.identifier] = value


def set_inputs(modifier, values: dict):
    """Set the modifier inputs its group has, by interface name (a group from an older Pelt, in an
    older file, may lack the newest)."""
    have = modifier.node_group.interface.items_tree
    for name, value in values.items():
        if name in have:
            modifier[have[name].identifier] = value


@contextmanager
def measuring(furs):
    """While inside, each coat of ``furs`` outputs only its measured skin (its Measure input): the
    skin as the node tree sees it, with the wanted shell count and the top shell's lift. An ID-property
    write does not tag the object by itself, hence the update tags."""
    mods = [f.modifiers["Pelt"] for f in furs]
    for f, mod in zip(furs, mods):
        set_input(mod, "Measure", True)
        f.update_tag()
    try:
        yield
    finally:
        for f, mod in zip(furs, mods):
            set_input(mod, "Measure", False)
            f.update_tag()


def get_input(modifier, name):
    return modifier[modifier.node_group.interface.items_tree[name].identifier]


def input_path(modifier, name) -> str:
    return f'modifiers["{modifier.name}"]["{modifier.node_group.interface.items_tree[name].identifier}"]'
