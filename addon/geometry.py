"""The "Pelt Coat" Geometry Nodes group: shells and fins built live from the surface's evaluated mesh."""

from __future__ import annotations

import bpy

from ..shaders import attributes as A
from ..shaders.nodetree import Tree, interface

CORE_NAME = "Pelt Coat"
CORE_VERSION = 9  # bump when the tree changes: files made by older versions get rebuilt

# The modifier's inputs, described once: (name, socket type, default, extra socket properties)
INPUTS = [
    ("Surface", "NodeSocketObject", None, {}),
    ("Height", "NodeSocketFloat", 0.08, {"min_value": 0.0, "subtype": "DISTANCE", "description": "Fur height above the skin"}),
    ("Shells", "NodeSocketInt", 32, {"min_value": 1, "max_value": 256, "description": "Shell count when Auto Shells is off"}),
    ("Auto Shells", "NodeSocketBool", True, {"description": "Follow the fur's projected height in pixels for the scene camera"}),
    ("Min Shells", "NodeSocketInt", 4, {"min_value": 1, "max_value": 256}),
    ("Max Shells", "NodeSocketInt", 64, {"min_value": 1, "max_value": 256}),
    ("Pixels Per Shell", "NodeSocketFloat", 1.0, {"min_value": 0.05, "description": "Target spacing of neighbouring shells on screen"}),
    ("Focal Pixels", "NodeSocketFloat", 0.0, {"min_value": 0.0, "description": "Focal length in pixels (driven from the scene camera and render size)"}),
    ("Fins", "NodeSocketBool", True, {}),
    ("Silhouette Fins", "NodeSocketBool", True, {"description": "Fins only near the silhouette seen from the scene camera"}),
    ("Fin Margin", "NodeSocketFloat", 0.25, {"min_value": 0.0, "max_value": 1.0, "description": "How far past the silhouette fins extend (cosine of the view angle)"}),
    ("Density Mask", "NodeSocketString", "", {"description": "Vertex group or attribute: where zero, no fur is made"}),
    ("Length Map", "NodeSocketString", "", {"description": "Vertex group or attribute scaling the fur height; zero makes no fur"}),
    ("UV Map", "NodeSocketString", "UVMap", {}),
    ("UV Scale", "NodeSocketFloat", 1.0, {"min_value": 0.0, "description": "Texture tiles per UV unit"}),
    ("Tile Size", "NodeSocketFloat", 0.25, {"min_value": 1e-6, "subtype": "DISTANCE", "description": "Side of one texture tile on the surface"}),
    ("Tilt", "NodeSocketFloat", 0.35, {"subtype": "ANGLE", "description": "Lean of the hair tangent towards the comb direction"}),
    ("Comb", "NodeSocketVector", (0.0, 0.0, -1.0), {"description": "Direction hair is combed towards (object space)"}),
]


def input_names():
    return [name for name, *_ in INPUTS]


CORE_OUTPUTS = [("Skin", "OUTPUT", "NodeSocketGeometry", {}), ("Fins", "OUTPUT", "NodeSocketGeometry", {}),
                ("Count", "OUTPUT", "NodeSocketFloat", {})]


def _declare(tree, outputs=(("Geometry", "OUTPUT", "NodeSocketGeometry", {}),)):
    sockets = list(outputs)
    for name, kind, default, props in INPUTS:
        p = dict(props)
        if default is not None:
            p["default_value"] = default
        sockets.append((name, "INPUT", kind, p))
    interface(tree, sockets)


def core_group():
    """The shared group: the prepared skin (every attribute the shells need), the fins and the shell
    count. Built once per file (and rebuilt when CORE_VERSION changes)."""
    tree = bpy.data.node_groups.get(CORE_NAME)
    if tree is not None and tree.get("pelt_version") == CORE_VERSION:
        return tree
    if tree is None:
        tree = bpy.data.node_groups.new(CORE_NAME, "GeometryNodeTree")
    _declare(tree, CORE_OUTPUTS)
    _build_core(Tree(tree))
    tree["pelt_version"] = CORE_VERSION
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
        rm.inputs["Name"].default_value = name
        geo = rm.outputs[0]
    return geo


def _sample(t, geo, value, index, data_type):
    n = t.node("GeometryNodeSampleIndex", data_type=data_type, domain="POINT")
    t.link(geo, n.inputs["Geometry"])
    t.set(n.inputs["Value"], value)
    t.set(n.inputs["Index"], index)
    return n.outputs[0]


def _build_core(t: Tree):
    gi = t.node("NodeGroupInput")
    go = t.node("NodeGroupOutput")
    I = gi.outputs  # noqa: E741

    surface = t.node("GeometryNodeObjectInfo", transform_space="RELATIVE")
    t.link(I["Surface"], surface.inputs["Object"])
    geo = surface.outputs["Geometry"]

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
    face_grows = t.node("GeometryNodeFieldOnDomain", data_type="FLOAT", domain="FACE")
    t.link(grows, face_grows.inputs["Value"])
    geo = _delete(t, geo, t.math("LESS_THAN", face_grows.outputs[0], 1e-6), "FACE", "ONLY_FACE")
    geo = _delete(t, geo, t.math("LESS_THAN", t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Face Count"], 0.5), "POINT")

    # Attributes every shell and fin inherits from the skin.
    normal = t.vmath("NORMALIZE", t.node("GeometryNodeInputNormal").outputs["Normal"])
    geo = _store(t, geo, A.BASE_NORMAL, normal, "FLOAT_VECTOR", "POINT")
    geo = _store(t, geo, A.DENSITY, density, "FLOAT", "POINT")
    # hair tangent: the normal leaned by Tilt towards the comb direction projected into the tangent plane
    comb = I["Comb"]
    along = t.vmath("SCALE", normal, scale=t.vmath("DOT_PRODUCT", comb, normal, out="Value"))
    side = t.vmath("NORMALIZE", t.vmath("SUBTRACT", comb, along))
    tangent = t.vmath("NORMALIZE", t.vmath("ADD", t.vmath("SCALE", normal, scale=t.math("COSINE", I["Tilt"])),
                                               t.vmath("SCALE", side, scale=t.math("SINE", I["Tilt"]))))
    safe_tangent = _switch(t, "VECTOR", t.math("LESS_THAN", t.vmath("LENGTH", tangent, out="Value"), 0.5), tangent, normal)
    geo = _store(t, geo, A.TANGENT, safe_tangent, "FLOAT_VECTOR", "POINT")
    # texture coordinates in tiles; without the named UV map, a planar projection of the positions
    uv = _named(t, I["UV Map"], "FLOAT_VECTOR")
    pos = t.node("GeometryNodeInputPosition").outputs[0]
    planar = t.vmath("SCALE", pos, scale=t.math("DIVIDE", 1.0, I["Tile Size"]))
    uv_tiles = _switch(t, "VECTOR", uv.outputs["Exists"], planar, t.vmath("SCALE", uv.outputs["Attribute"], scale=I["UV Scale"]))
    geo = _store(t, geo, A.UV, uv_tiles, "FLOAT2", "CORNER")
    # what every copy needs, computed once on the (small) skin: the lift to the top shell and the kind
    geo = _store(t, geo, "pelt_lift", t.vmath("SCALE", normal, scale=t.math("MULTIPLY", I["Height"], length)), "FLOAT_VECTOR", "POINT")
    geo = _store(t, geo, A.KIND, A.KIND_SHELL, "INT", "FACE")
    drop_uv = t.node("GeometryNodeRemoveAttribute")   # pelt_uv carries it, scaled: copy one, not two
    t.link(geo, drop_uv.inputs["Geometry"])
    t.link(I["UV Map"], drop_uv.inputs["Name"])
    skin = drop_uv.outputs[0]

    # Camera, in this object's space. A missing camera reads as scale 0.
    cam = t.node("GeometryNodeObjectInfo", transform_space="RELATIVE")
    t.link(t.node("GeometryNodeInputActiveCamera").outputs[0], cam.inputs["Object"])
    has_cam = t.math("GREATER_THAN", t.vmath("LENGTH", cam.outputs["Scale"], out="Value"), 0.0)
    cam_pos = cam.outputs["Location"]

    # Shell count: fixed, or enough shells that neighbours sit about Pixels Per Shell apart on screen.
    dist = t.vmath("DISTANCE", pos, cam_pos, out="Value")
    stat = t.node("GeometryNodeAttributeStatistic", data_type="FLOAT", domain="POINT")
    t.link(skin, stat.inputs["Geometry"])
    t.link(dist, stat.inputs["Attribute"])
    max_len = t.node("GeometryNodeAttributeStatistic", data_type="FLOAT", domain="POINT")
    t.link(skin, max_len.inputs["Geometry"])
    t.link(length, max_len.inputs["Attribute"])
    pixels = t.math("DIVIDE", t.math("MULTIPLY", t.math("MULTIPLY", I["Height"], max_len.outputs["Max"]), I["Focal Pixels"]),
                    t.math("MAXIMUM", stat.outputs["Min"], 1e-6))
    wanted = t.math("CEIL", t.math("DIVIDE", pixels, I["Pixels Per Shell"]))
    auto = t.math("MINIMUM", t.math("MAXIMUM", wanted, I["Min Shells"]), I["Max Shells"])
    use_auto = t.math("MULTIPLY", t.math("MULTIPLY", I["Auto Shells"], has_cam), t.math("GREATER_THAN", I["Focal Pixels"], 0.0))
    count = _switch(t, "FLOAT", use_auto, t.math("MAXIMUM", I["Shells"], 1.0), auto)

    # Fins: a quad on each chosen edge, standing along the two vertices' averaged normals.
    # Silhouette test per edge: some adjacent face is not clearly back-facing and some is not clearly
    # front-facing (face -> edge evaluation averages, so "> 0" means "at least one").
    face_pos = t.node("GeometryNodeInputPosition").outputs[0]
    view = t.vmath("NORMALIZE", t.vmath("SUBTRACT", cam_pos, face_pos))
    facing = t.vmath("DOT_PRODUCT", t.node("GeometryNodeInputNormal").outputs["Normal"], view, out="Value")
    not_back = t.node("GeometryNodeFieldOnDomain", data_type="FLOAT", domain="FACE")
    t.link(t.math("GREATER_THAN", facing, t.math("MULTIPLY", I["Fin Margin"], -1.0)), not_back.inputs["Value"])
    not_front = t.node("GeometryNodeFieldOnDomain", data_type="FLOAT", domain="FACE")
    t.link(t.math("LESS_THAN", facing, I["Fin Margin"]), not_front.inputs["Value"])
    silhouette = t.math("MULTIPLY", t.math("GREATER_THAN", not_back.outputs[0], 0.0), t.math("GREATER_THAN", not_front.outputs[0], 0.0))
    boundary = t.math("LESS_THAN", t.node("GeometryNodeInputMeshEdgeNeighbors").outputs["Face Count"], 1.5)
    only_silhouette = t.math("MULTIPLY", I["Silhouette Fins"], has_cam)
    chosen = _switch(t, "FLOAT", only_silhouette, 1.0, t.math("MAXIMUM", silhouette, boundary))
    chosen = t.math("MULTIPLY", chosen, I["Fins"])

    # The chosen edges as a wire mesh (the test above needs the faces, so its result is stored on the
    # edges first), extruded along the vertices' averaged normals in one native pass: just the fin
    # quads, sharing vertices as the skin does, with nothing to delete afterwards.
    fin_src = _store(t, skin, "pelt_base_pos", t.node("GeometryNodeInputPosition").outputs[0], "FLOAT_VECTOR", "POINT")
    fin_src = _store(t, fin_src, "pelt_fin", chosen, "BOOLEAN", "EDGE")
    fin_src = _remove(t, fin_src, (A.UV, A.KIND))   # recomputed for fins: not worth carrying through
    fin_src = _delete(t, fin_src, True, "FACE", "ONLY_FACE")
    keep = _named(t, "pelt_fin", "BOOLEAN").outputs["Attribute"]
    fin_src = _delete(t, fin_src, t.math("LESS_THAN", keep, 0.5), "EDGE", "EDGE_FACE")
    fin_src = _delete(t, fin_src, t.math("LESS_THAN", t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Vertex Count"], 0.5), "POINT")
    extrude = t.node("GeometryNodeExtrudeMesh", mode="EDGES")
    t.link(fin_src, extrude.inputs["Mesh"])
    t.link(_named(t, "pelt_lift", "FLOAT_VECTOR").outputs["Attribute"], extrude.inputs["Offset"])
    extrude.inputs["Offset Scale"].default_value = 1.0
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

    t.link(skin, go.inputs["Skin"])
    t.link(fins, go.inputs["Fins"])
    t.link(count, go.inputs["Count"])


def wrapper_group(name: str, shell_materials, fin_material, slices: int):
    """The fur object's own group. Evaluated meshes keep the materials set in nodes, not the object's
    slots, so each image group's material goes on its own copy of the (small) skin, and each shell
    instance picks its copy: no pass over the full coat is needed to assign materials. Everything that
    differs between shells lives on the instances (S values, not S x V) until one realise spreads it."""
    tree = bpy.data.node_groups.get(name) or bpy.data.node_groups.new(name, "GeometryNodeTree")
    _declare(tree)
    t = Tree(tree)
    gi = t.node("NodeGroupInput")
    go = t.node("NodeGroupOutput")
    core = t.node("GeometryNodeGroup")
    core.node_tree = core_group()
    for item in INPUTS:
        t.link(gi.outputs[item[0]], core.inputs[item[0]])
    count = core.outputs["Count"]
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
    points = t.node("GeometryNodePoints")
    t.link(count, points.inputs["Count"])
    index = t.node("GeometryNodeInputIndex").outputs[0]
    h = t.math("DIVIDE", t.math("ADD", index, 1.0), count)
    # shell k samples slice ceil(h * slices) - 1, packed four to an image
    slice_index = t.math("MINIMUM", t.math("MAXIMUM", t.math("SUBTRACT", t.math("CEIL", t.math("MULTIPLY", h, float(slices))), 1.0), 0.0),
                         float(slices - 1))
    inst = t.node("GeometryNodeInstanceOnPoints")
    t.link(points.outputs[0], inst.inputs["Points"])
    t.link(variants.outputs[0], inst.inputs["Instance"])
    inst.inputs["Pick Instance"].default_value = True
    t.link(t.math("FLOOR", t.math("DIVIDE", t.math("ADD", slice_index, 0.5), float(A.SLICES_PER_IMAGE))), inst.inputs["Instance Index"])
    shells = _store(t, inst.outputs[0], A.SHELL, index, "INT", "INSTANCE")
    shells = _store(t, shells, A.HEIGHT, h, "FLOAT", "INSTANCE")   # the skin has none: the fins' own wins there
    shells = _store(t, shells, "pelt_lift_h", h, "FLOAT", "INSTANCE")
    shells = _store(t, shells, A.SHELL_COUNT, count, "FLOAT", "INSTANCE")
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
    lift = t.node("GeometryNodeSetPosition")      # fins have lift_h 0: the extrusion lifted them
    t.link(real.outputs[0], lift.inputs["Geometry"])
    t.link(t.vmath("SCALE", _named(t, "pelt_lift", "FLOAT_VECTOR").outputs["Attribute"],
                   scale=_named(t, "pelt_lift_h").outputs["Attribute"]), lift.inputs["Offset"])
    out = _remove(t, lift.outputs[0], ("pelt_lift", "pelt_lift_h", "pelt_base_pos", "pelt_fin"))
    t.link(out, go.inputs["Geometry"])
    return tree


def set_input(modifier, name, value):
    """Set a modifier input by its interface name."""
    item = modifier.node_group.interface.items_tree[name]
    modifier[item.identifier] = value


def get_input(modifier, name):
    return modifier[modifier.node_group.interface.items_tree[name].identifier]


def input_path(modifier, name) -> str:
    return f'modifiers["{modifier.name}"]["{modifier.node_group.interface.items_tree[name].identifier}"]'
