"""The shared "Pelt Coat" group: the skin prepared for the shells (every attribute a shell inherits,
the hair direction, the lift to the top shell), the fins on its edges, and the shell count the camera
asks for. One per file, rebuilt in place when CORE_VERSION changes."""

from __future__ import annotations

import bpy

from ... import attributes as A
from ...shaders.nodetree import Tree, tagged_group
from . import cache, inputs as GI
from .nodes import delete, named, on_domain, remove, sample, store, switch, xy

CORE_NAME = "Pelt Coat"
CORE_VERSION = 27  # bump when the tree changes: files made by older versions get rebuilt
CORE_TAG = "pelt_core_version"   # the ID property that marks the core group (its name is for people)

# the skin Simplify Skin made (the coat modifier's input geometry, handed on by the wrapper)
SKIN_INPUT = ("Skin In", "INPUT", "NodeSocketGeometry", {})
CORE_OUTPUTS = [("Skin", "OUTPUT", "NodeSocketGeometry", {}), ("Fins", "OUTPUT", "NodeSocketGeometry", {}),
                ("Count", "OUTPUT", "NodeSocketFloat", {}), ("Drawn", "OUTPUT", "NodeSocketInt", {}),
                ("Need", "OUTPUT", "NodeSocketFloat", {})]


def find_core():
    """The file's core group, found by its tag (a renamed core is still found)."""
    return tagged_group(CORE_TAG)


# what builds the core group: a change to any of them rebuilds the cached copy
CORE_SOURCES = ("addon/geometry/core.py", "addon/geometry/nodes.py", "addon/geometry/inputs.py",
                "shaders/nodetree.py", "attributes.py", "settings.py")


def core_group(use_cache=True):
    """The shared group: the prepared skin, the fins and the shell count. Once per file: appended from
    the user folder's cache when it holds this very build, else built (and cached); rebuilt in place
    when a file's group is from another CORE_VERSION."""
    tree = find_core()
    if tree is not None and tree[CORE_TAG] == CORE_VERSION:
        return tree
    via_cache = tree is None and use_cache   # a file's old group is rebuilt in place, never cached
    if via_cache:
        key = cache.source_digest(*CORE_SOURCES)
        loaded = cache.load(CORE_NAME, CORE_TAG, CORE_VERSION, key)
        if loaded is not None:
            return loaded
    if tree is None:
        tree = bpy.data.node_groups.new(CORE_NAME, "GeometryNodeTree")
    GI.declare(tree, outputs=CORE_OUTPUTS, extra=(SKIN_INPUT,))
    _build_core(Tree(tree))
    tree[CORE_TAG] = CORE_VERSION
    if via_cache:
        cache.save(tree, CORE_NAME, key)
    return tree


def around_core(tree, extra=()):
    """Clear ``tree`` into a group with the modifier's inputs (and ``extra``) that hands every input on
    to one core node. Returns (builder, group input, group output, core node)."""
    # the modifier's input geometry (a coat object's own stack: Simplify Skin's skin) must come first
    GI.declare(tree, outputs=(("Geometry", "OUTPUT", "NodeSocketGeometry", {}), ("Geometry", "INPUT", "NodeSocketGeometry", {})),
               extra=extra)
    t = Tree(tree)
    gi = t.node("NodeGroupInput")
    go = t.node("NodeGroupOutput")
    core = t.node("GeometryNodeGroup")
    core.node_tree = core_group()
    for name in GI.input_names():
        t.link(gi.outputs[name], core.inputs[name])
    t.link(gi.outputs["Geometry"], core.inputs[SKIN_INPUT[0]])
    return t, gi, go, core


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
        p = sample(t, geo, t.node("GeometryNodeInputPosition").outputs[0], vert.outputs[0], "FLOAT_VECTOR")
        uv = sample(t, geo, named(t, A.UV, "FLOAT_VECTOR").outputs["Attribute"], corner_index, "FLOAT_VECTOR", "CORNER")
        return p, uv

    # the corner's own vertex and UV are read where the field is evaluated (on the corners): no sample
    p0 = t.node("GeometryNodeInputPosition").outputs[0]
    uv0 = named(t, A.UV, "FLOAT_VECTOR").outputs["Attribute"]
    p1, uv1 = at(neighbour(1))
    p2, uv2 = at(neighbour(-1))
    e1, e2 = t.vmath("SUBTRACT", p1, p0), t.vmath("SUBTRACT", p2, p0)
    ax, ay = xy(t, t.vmath("SUBTRACT", uv1, uv0))
    bx, by = xy(t, t.vmath("SUBTRACT", uv2, uv0))
    det = t.math("SUBTRACT", t.math("MULTIPLY", ax, by), t.math("MULTIPLY", bx, ay))
    # the direction is normalised below, so the Jacobian's 1 / det enters only by its sign (0 where the
    # corner's UVs have no area)
    orient = t.math("MULTIPLY", t.math("GREATER_THAN", t.math("ABSOLUTE", det), 1e-12), t.math("SIGN", det))
    # the UV-space direction: the comb map's RG (0.5 = none), else the constant Comb Angle at full strength
    comb = named(t, I["Comb Map"], "FLOAT_VECTOR")
    painted = t.vmath("SUBTRACT", t.vmath("SCALE", comb.outputs["Attribute"], scale=2.0), (1.0, 1.0, 1.0))
    cx, cy = xy(t, painted)
    angle = t.node("ShaderNodeCombineXYZ")
    t.link(t.math("COSINE", I["Comb Angle"]), angle.inputs["X"])
    t.link(t.math("SINE", I["Comb Angle"]), angle.inputs["Y"])
    flat = t.node("ShaderNodeCombineXYZ")
    t.link(cx, flat.inputs["X"])
    t.link(cy, flat.inputs["Y"])
    uv_dir = switch(t, "VECTOR", comb.outputs["Exists"], angle.outputs[0], flat.outputs[0])
    ux, uy = xy(t, uv_dir)
    strength = t.math("MINIMUM", t.vmath("LENGTH", uv_dir, out="Value"), 1.0)
    # dP/du ux + dP/dv uy, gathered by edge: e1 (by ux - bx uy) + e2 (ax uy - ay ux), over det. Scalar
    # weights first: the corners are the skin's largest domain, and a vector node costs three floats
    w1 = t.math("MULTIPLY", t.math("SUBTRACT", t.math("MULTIPLY", by, ux), t.math("MULTIPLY", bx, uy)), orient)
    w2 = t.math("MULTIPLY", t.math("SUBTRACT", t.math("MULTIPLY", ax, uy), t.math("MULTIPLY", ay, ux)), orient)
    on_skin = t.vmath("ADD", t.vmath("SCALE", e1, scale=w1), t.vmath("SCALE", e2, scale=w2))
    unit = t.vmath("SCALE", t.vmath("NORMALIZE", on_skin), scale=strength)
    # the corners' mean direction, at their mean strength: averaging unit vectors that differ from
    # face to face would shorten the lean on a coarse mesh (evaluated on the corners, averaged to the
    # points that use them, not stored there)
    averaged = on_domain(t, unit, "CORNER", "FLOAT_VECTOR")
    mean_strength = on_domain(t, strength, "CORNER")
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
    reach = t.vmath("LENGTH", named(t, A.LIFT, "FLOAT_VECTOR").outputs["Attribute"], out="Value")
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
    hidden = t.math("LESS_THAN", on_domain(t, seen, "FACE"), 1e-6)   # no vertex of the face seen
    culled = delete(t, skin, hidden, "FACE", "ONLY_FACE")
    culled = delete(t, culled, t.math("LESS_THAN", t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Face Count"], 0.5), "POINT")
    # a switch evaluates only the branch it picks: with culling off, no camera field runs per vertex
    return switch(t, "GEOMETRY", t.math("GREATER_THAN", on, 0.5), skin, culled)


CHORD_FLAT = 100.0   # radii of curvature above this many fur heights count as flat


def _chord_weight(t, skin, normal, height):
    """Per skin point: how much fur a line of sight grazing the skin there crosses, relative to the
    skin's mean. The chord through fur of height H over skin curved with radius R is about
    2 sqrt(2 R H), so the weight is sqrt(R) over its mean on the skin (mean 1: the fin texture's one
    optical depth stays the coat's average). R is 1 / the mean normal curvature of the point's edges
    (the angle between their end normals over their length), capped at CHORD_FLAT fur heights."""
    ends = t.node("GeometryNodeInputMeshEdgeVertices")
    n1 = sample(t, skin, normal, ends.outputs["Vertex Index 1"], "FLOAT_VECTOR")
    n2 = sample(t, skin, normal, ends.outputs["Vertex Index 2"], "FLOAT_VECTOR")
    cos = t.math("MAXIMUM", t.math("MINIMUM", t.vmath("DOT_PRODUCT", n1, n2, out="Value"), 1.0), -1.0)
    span = t.vmath("DISTANCE", ends.outputs["Position 1"], ends.outputs["Position 2"], out="Value")
    bend = t.math("DIVIDE", t.math("ARCCOSINE", cos), t.math("MAXIMUM", span, 1e-12))
    flat = t.math("DIVIDE", 1.0, t.math("MAXIMUM", t.math("MULTIPLY", height, CHORD_FLAT), 1e-9))
    radius = t.math("DIVIDE", 1.0, t.math("MAXIMUM", on_domain(t, bend, "EDGE"), flat))   # edges -> point: their mean
    root = t.math("SQRT", radius)
    mean = t.node("GeometryNodeAttributeStatistic", data_type="FLOAT", domain="POINT")
    t.link(skin, mean.inputs["Geometry"])
    t.link(root, mean.inputs["Attribute"])
    return t.math("DIVIDE", root, t.math("MAXIMUM", mean.outputs["Mean"], 1e-12))


def named_something(t, name_socket):
    """1 where a name is given (a string input that is not empty), else 0: a single value, no field."""
    empty = t.node("FunctionNodeCompare", data_type="STRING", operation="EQUAL")
    t.set(empty.inputs[8], name_socket)   # the string sockets (A and B name several)
    empty.inputs[9].default_value = ""
    return t.math("SUBTRACT", 1.0, empty.outputs[0])


def _build_core(t: Tree):
    gi = t.node("NodeGroupInput")
    go = t.node("NodeGroupOutput")
    I = gi.outputs  # noqa: E741

    surface = t.node("GeometryNodeObjectInfo", transform_space="RELATIVE")
    t.link(I["Surface"], surface.inputs["Object"])
    # Simplify Skin: the modifiers before the coat's fetched the surface (in this object's space too)
    # and un-subdivided it (addon/coat/sync.py: skin)
    geo = switch(t, "GEOMETRY", I["Simplified Skin"], surface.outputs["Geometry"], I[SKIN_INPUT[0]])
    # which surface vertex each coat vertex grows from: the motion modifier's state is kept per surface
    # vertex (dropped at the outputs unless Motion is on, so a still coat carries nothing extra)
    # (a switch evaluates only the branch it picks: a coat without motion stores nothing)
    geo = switch(t, "GEOMETRY", I["Motion"], geo, store(t, geo, A.VERTEX, t.node("GeometryNodeInputIndex").outputs[0], "INT", "POINT"))

    # Only faces carry fur: drop loose edges and loose vertices (and everything that is not a mesh).
    edge_faces = t.node("GeometryNodeInputMeshEdgeNeighbors").outputs["Face Count"]
    geo = delete(t, geo, t.math("LESS_THAN", edge_faces, 0.5), "EDGE", "EDGE_FACE")
    vert_faces = t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Face Count"]
    geo = delete(t, geo, t.math("LESS_THAN", vert_faces, 0.5), "POINT")

    # Per-area control: density mask and length map, 1 where the attribute does not exist.
    def map_or_one(name_socket):
        n = named(t, name_socket)
        return switch(t, "FLOAT", n.outputs["Exists"], 1.0, t.math("MAXIMUM", n.outputs["Attribute"], 0.0))

    density = map_or_one(I["Density Mask"])
    length = map_or_one(I["Length Map"])
    grows = t.math("MULTIPLY", density, length)
    bare = delete(t, geo, t.math("LESS_THAN", on_domain(t, grows, "FACE"), 1e-6), "FACE", "ONLY_FACE")
    bare = delete(t, bare, t.math("LESS_THAN", t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Face Count"], 0.5), "POINT")
    # without a mask or a map no face is bare, and nothing is counted to find out
    mapped = t.math("MAXIMUM", named_something(t, I["Density Mask"]), named_something(t, I["Length Map"]))
    geo = switch(t, "GEOMETRY", t.math("GREATER_THAN", mapped, 0.5), geo, bare)

    normal = t.vmath("NORMALIZE", t.node("GeometryNodeInputNormal").outputs["Normal"])
    geo = store(t, geo, A.BASE_NORMAL, normal, "FLOAT_VECTOR", "POINT")
    geo = store(t, geo, A.DENSITY, density, "FLOAT", "POINT")
    # the surface's colour (Colour Source) at each skin point, for every shell and fin above it; a coat
    # without one stores nothing (the switch takes a single value: whether a name is given)
    coloured = store(t, geo, A.COLOR, named(t, I["Color Map"], "FLOAT_COLOR").outputs["Attribute"], "FLOAT_COLOR", "POINT")
    geo = switch(t, "GEOMETRY", named_something(t, I["Color Map"]), geo, coloured)
    # the Surface Maps' values (a vertex group or attribute each) under every shell and fin: the
    # materials blend the strand variants baked at the maps' levels. Nothing stored without a map
    values = t.node("ShaderNodeCombineXYZ")
    t.link(t.math("MAXIMUM", named(t, I["Variant Map"]).outputs["Attribute"], 0.0), values.inputs["X"])
    t.link(t.math("MAXIMUM", named(t, I["Variant Map 2"]).outputs["Attribute"], 0.0), values.inputs["Y"])
    varied = store(t, geo, A.VARIANT, values.outputs[0], "FLOAT_VECTOR", "POINT")
    geo = switch(t, "GEOMETRY", named_something(t, I["Variant Map"]), geo, varied)
    # texture coordinates in tiles; without the named UV map, a planar projection of the positions
    uv = named(t, I["UV Map"], "FLOAT_VECTOR")
    pos = t.node("GeometryNodeInputPosition").outputs[0]
    planar = t.vmath("SCALE", pos, scale=t.math("DIVIDE", 1.0, I["Tile Size"]))
    uv_tiles = switch(t, "VECTOR", uv.outputs["Exists"], planar, t.vmath("SCALE", uv.outputs["Attribute"], scale=I["UV Scale"]))
    geo = store(t, geo, A.UV, uv_tiles, "FLOAT2", "CORNER")
    # One hair direction: the field leans the shells (a shear), the fins and the lighting tangent alike.
    geo, direction = _direction_field(t, geo, I, normal)
    # stored once: a field is evaluated anew for every node that reads it, and the direction field is
    # the skin's most expensive (the tangent and the lift both need it)
    geo = store(t, geo, "pelt_lean", t.vmath("ADD", normal, t.vmath("SCALE", direction, scale=I["Lean"])), "FLOAT_VECTOR", "POINT")
    lean = named(t, "pelt_lean", "FLOAT_VECTOR").outputs["Attribute"]
    geo = store(t, geo, A.TANGENT, t.vmath("NORMALIZE", lean), "FLOAT_VECTOR", "POINT")
    # the offset of the top shell, computed once on the (small) skin; every shell and fin top is lifted
    # by it times its relative height
    geo = store(t, geo, A.LIFT, t.vmath("SCALE", lean, scale=t.math("MULTIPLY", I["Height"], length)), "FLOAT_VECTOR", "POINT")
    geo = store(t, geo, A.KIND, A.KIND_SHELL, "INT", "FACE")
    skin = remove(t, geo, (I["UV Map"], I["Comb Map"], I["Color Map"], I["Variant Map"], I["Variant Map 2"], "pelt_lean"))   # pelt_uv carries the UVs, scaled; pelt_color the colour
    # (a coat without fins skips the edge pass: the switch evaluates only the branch it picks)
    # (the skin's stored normal: a plain read where the Normal field would be normalised again)
    stored_normal = named(t, A.BASE_NORMAL, "FLOAT_VECTOR").outputs["Attribute"]
    weight = switch(t, "FLOAT", I["Fins"], 1.0, _chord_weight(t, skin, stored_normal, I["Height"]))
    skin = store(t, skin, A.FIN_WEIGHT, weight, "FLOAT", "POINT")

    # Camera, in this object's space. A missing camera reads as scale 0.
    cam = t.node("GeometryNodeObjectInfo", transform_space="RELATIVE")
    t.link(t.node("GeometryNodeInputActiveCamera").outputs[0], cam.inputs["Object"])
    has_cam = t.math("GREATER_THAN", t.vmath("LENGTH", cam.outputs["Scale"], out="Value"), 0.0)
    cam_pos = cam.outputs["Location"]
    viewport = t.node("GeometryNodeIsViewport").outputs[0]
    # Stable topology (renders, or always) fixes the shell count and the fin set for the shot.
    mode_on = switch(t, "BOOLEAN", viewport, t.math("GREATER_THAN", I["Stable Mode"], 0.5), t.math("GREATER_THAN", I["Stable Mode"], 1.5))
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
    manual = switch(t, "INT", viewport, I["Render Shells"], I["Viewport Shells"])
    manual = t.math("MINIMUM", t.math("MAXIMUM", manual, 1.0), slices)
    need = switch(t, "FLOAT", use_auto, manual, auto)
    # Stable topology: in renders (or always) an auto coat builds the shot's largest count, every frame.
    stable = t.math("MULTIPLY", t.math("MULTIPLY", mode_on, use_auto), t.math("GREATER_THAN", I["Stable Shells"], 0.5))
    adaptive_drawn = t.math("CEIL", t.math("SUBTRACT", need, 1e-4))
    drawn = switch(t, "FLOAT", stable, adaptive_drawn, t.math("MINIMUM", I["Stable Shells"], slices))
    drawn = t.math("MAXIMUM", drawn, 1.0)
    count = t.math("MINIMUM", need, drawn)

    # Fins: a quad on each chosen edge. Every edge, unless Silhouette Fins asks for only those the fin
    # material shows (a skin vertex seen within the fade angle of edge-on), which switches fins per
    # frame and so is an adaptive-mode option: stable mode keeps every edge. A fin is dropped only
    # where its material has already faded it out, so the switch shows no pop.
    view = t.vmath("NORMALIZE", t.vmath("SUBTRACT", cam_pos, pos))
    facing = t.math("ABSOLUTE", t.vmath("DOT_PRODUCT", normal, view, out="Value"))
    shows = t.math("LESS_THAN", facing, t.math("ADD", t.math("SINE", I["Fin Fade Angle"]), 0.05))
    near_silhouette = t.math("GREATER_THAN", on_domain(t, shows, "EDGE"), 0.0)   # point -> edge averages: any vertex
    boundary = t.math("LESS_THAN", t.node("GeometryNodeInputMeshEdgeNeighbors").outputs["Face Count"], 1.5)
    only_silhouette = t.math("MULTIPLY", t.math("MULTIPLY", I["Silhouette Fins"], has_cam), t.math("SUBTRACT", 1.0, mode_on))
    chosen = switch(t, "FLOAT", only_silhouette, 1.0, t.math("MAXIMUM", near_silhouette, boundary))
    chosen = t.math("MULTIPLY", chosen, I["Fins"])

    # The chosen edges as a wire mesh, extruded in one native pass into just the fin quads, sharing
    # vertices as the skin does. The extrusion has no offset (every fin vertex stands on its skin
    # vertex): the one Set Position after realising lifts fin tops (height 1) with the shells, along
    # the same leaning lift.
    fin_src = store(t, skin, "pelt_fin", chosen, "BOOLEAN", "EDGE")
    fin_src = remove(t, fin_src, (A.UV, A.KIND))   # recomputed for fins: not worth carrying through
    fin_src = delete(t, fin_src, True, "FACE", "ONLY_FACE")
    keep = named(t, "pelt_fin", "BOOLEAN").outputs["Attribute"]
    fin_src = delete(t, fin_src, t.math("LESS_THAN", keep, 0.5), "EDGE", "EDGE_FACE")
    fin_src = delete(t, fin_src, t.math("LESS_THAN", t.node("GeometryNodeInputMeshVertexNeighbors").outputs["Vertex Count"], 0.5), "POINT")
    extrude = t.node("GeometryNodeExtrudeMesh", mode="EDGES")
    t.link(fin_src, extrude.inputs["Mesh"])
    extrude.inputs["Offset"].default_value = (0.0, 0.0, 0.0)
    extrude.inputs["Offset Scale"].default_value = 0.0
    fins = store(t, extrude.outputs["Mesh"], A.HEIGHT, extrude.outputs["Top"], "FLOAT", "POINT")
    fins = store(t, fins, A.KIND, A.KIND_FIN, "INT", "FACE")
    # UVs: v up the fin (0 at the skin), u along the edge in tiles from the face's first corner, plus
    # a random shift a fin. Every corner of the quad stands on one of the edge's two skin vertices (the
    # extrusion has no offset), so u is the shift plus the corner's distance from the first corner's
    # vertex, in tiles: only that vertex's position is looked up, once a face.
    fin_pos = t.node("GeometryNodeInputPosition").outputs[0]
    face = t.node("GeometryNodeInputIndex").outputs[0]   # on the face domain: the face's index
    corners = t.node("GeometryNodeCornersOfFace")
    t.link(face, corners.inputs["Face Index"])
    corners.inputs["Sort Index"].default_value = 0
    vert = t.node("GeometryNodeVertexOfCorner")
    t.link(corners.outputs["Corner Index"], vert.inputs["Corner Index"])
    p0 = sample(t, fins, fin_pos, vert.outputs["Vertex Index"], "FLOAT_VECTOR")
    rnd = t.node("FunctionNodeRandomValue", data_type="FLOAT")
    t.link(face, rnd.inputs["ID"])
    along = t.vmath("DISTANCE", fin_pos, on_domain(t, p0, "FACE", "FLOAT_VECTOR"), out="Value")
    fuv = t.node("ShaderNodeCombineXYZ")
    t.link(t.math("ADD", t.math("DIVIDE", along, I["Tile Size"]), on_domain(t, rnd.outputs[1], "FACE")), fuv.inputs["X"])
    t.link(named(t, A.HEIGHT).outputs["Attribute"], fuv.inputs["Y"])
    fins = store(t, fins, A.UV, fuv.outputs[0], "FLOAT2", "CORNER")
    fins = remove(t, fins, ("pelt_fin",))

    skin = remove(t, skin, (A.FIN_WEIGHT,))   # the fins' alone
    t.link(switch(t, "GEOMETRY", I["Motion"], remove(t, skin, (A.VERTEX,)), skin), go.inputs["Skin"])
    t.link(switch(t, "GEOMETRY", I["Motion"], remove(t, fins, (A.VERTEX,)), fins), go.inputs["Fins"])
    t.link(count, go.inputs["Count"])
    t.link(drawn, go.inputs["Drawn"])
    t.link(need, go.inputs["Need"])
