"""Fur from Curves: a hair-curves groom bound to a surface turned into that surface's coat. The groom and
the surface move into numpy here; furgen.groom measures them; the result lands on the surface as maps
(density, length, comb, colour) and on the coat as settings. Nothing is changed before every check passed."""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import attributes as A
from ..furgen import groom as G
from . import strands as SP
from .arrays import attribute, corner_uv, triangulated, write_attribute
from .coat import build, colour, life
from .coat.params import check_texture_memory, params_of
from .coat.owners import PeltError, check_surface, coat_of, quiet
from .curves import surface_at_rest


def _groom_surface(obj):
    """The mesh ``obj`` (a hair-curves object) is bound to and its UV map, or a PeltError saying why not."""
    if obj is None or obj.type != "CURVES":
        raise PeltError("Fur from Curves works on a hair curves object (Add > Curves > Empty Hair)")
    surface = obj.data.surface
    if surface is None:
        raise PeltError(f"'{obj.name}' is not bound to a surface mesh: set its Surface (Object Data > Surface)")
    check_surface(surface)   # what any coat needs of its surface
    me = surface.data
    uv_map = obj.data.surface_uv_map or (me.uv_layers.active.name if me.uv_layers.active else "")
    if not uv_map or uv_map not in me.uv_layers:
        raise PeltError(f"'{surface.name}' has no UV map{f' {uv_map!r}' if uv_map else ''} to read the groom's roots through "
                        f"(set the curves' Surface UV Map)")
    return surface, uv_map


def _colour_of(curves, first):
    """The groom's colour per curve (linear RGBA), from Pelt's own curve colour or the first colour
    attribute on the curves or their points (a point colour read at the root, ``first`` each curve's
    first point); None if it has none."""
    attrs = [a for a in curves.attributes if not a.name.startswith(".") and a.data_type in ("FLOAT_COLOR", "BYTE_COLOR")
             and a.domain in ("CURVE", "POINT")]
    attrs.sort(key=lambda a: (a.name != A.COLOR, a.domain != "CURVE"))
    if not attrs:
        return None
    attr = attrs[0]
    rgba = np.empty(len(attr.data) * 4, np.float32)
    attr.data.foreach_get("color", rgba)
    rgba = rgba.reshape(-1, 4)
    return rgba[first] if attr.domain == "POINT" else rgba


_COLOUR_INPUTS = {"ShaderNodeBsdfHairPrincipled": "Color", "ShaderNodeBsdfHair": "Color", "ShaderNodeBsdfPrincipled": "Base Color"}


def material_colour(obj):
    """The groom's colour from its material, (r, g, b) linear, or None: the plain colour of the shader
    that feeds its output's surface (Principled Hair by colour, Hair BSDF or Principled BSDF), when it is
    a constant (a texture or ramp on it is not read)."""
    mat = next((slot.material for slot in obj.material_slots if slot.material is not None), None)
    tree = mat.node_tree if mat is not None else None
    if tree is None:
        return None
    out = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and n.is_active_output), None)
    if out is None or not out.inputs["Surface"].is_linked:
        return None
    shader = out.inputs["Surface"].links[0].from_node
    name = _COLOUR_INPUTS.get(shader.bl_idname)
    if name is None or (shader.bl_idname == "ShaderNodeBsdfHairPrincipled" and shader.parametrization != "COLOR"):
        return None
    socket = shader.inputs[name]
    return None if socket.is_linked else tuple(float(c) for c in socket.default_value[:3])


def read(context, obj):
    """(surface, the groom's UV map, SurfaceMesh with no coat UVs yet, Groom) for the hair-curves object
    ``obj``, in the surface's object space, the groom evaluated (a procedural groom's generated curves)
    on the surface at rest. PeltError when it is not bound, has no UV map, or has no curves."""
    surface, uv_map = _groom_surface(obj)
    with surface_at_rest(surface):
        curves = obj.evaluated_get(context.evaluated_depsgraph_get()).data
        n_curves, n_points = len(curves.curves), len(curves.points)
        if n_curves == 0 or n_points == 0:
            raise PeltError(f"'{obj.name}' has no curves to make a coat from")
        uv_attr = curves.attributes.get("surface_uv_coordinate")
        if uv_attr is None or uv_attr.domain != "CURVE":
            raise PeltError(f"'{obj.name}' has no root UVs (surface_uv_coordinate): attach its curves to the surface "
                            f"(Curves > Snap to Nearest Surface, or the Attach Hair Curves to Surface node)")
        points = attribute(curves, "position", 3).astype(np.float64)
        first = np.empty(n_curves, np.int32)
        counts = np.empty(n_curves, np.int32)
        curves.curves.foreach_get("first_point_index", first)
        curves.curves.foreach_get("points_length", counts)
        root_uv = attribute(curves, "surface_uv_coordinate", 2).astype(np.float64)
        radius = attribute(curves, "radius") if "radius" in curves.attributes else None
        rgba = _colour_of(curves, first)
    if counts.min() < 2:
        raise PeltError(f"'{obj.name}' has curves of a single point: every hair needs a root and a tip")
    to_surface = np.array(surface.matrix_world.inverted_safe() @ obj.matrix_world, np.float64)
    points = points @ to_surface[:3, :3].T + to_surface[:3, 3]
    me = surface.data
    pos, tris, corner_vertex = triangulated(me)
    normals = np.empty(len(me.vertices) * 3, np.float32)
    me.vertex_normals.foreach_get("vector", normals)
    face_start = np.empty(len(me.polygons), np.int32)
    face_size = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_start", face_start)
    me.polygons.foreach_get("loop_total", face_size)
    edges = np.empty(len(me.edges) * 2, np.int32)
    me.edges.foreach_get("vertices", edges)
    mesh = G.SurfaceMesh(positions=pos, normals=normals.reshape(-1, 3), triangles=tris,
                         corner_vertex=corner_vertex, face_start=face_start, face_size=face_size,
                         edges=edges.reshape(-1, 2), groom_uv=corner_uv(me, uv_map), coat_uv=None)
    return surface, uv_map, mesh, G.Groom(points=points, first=first, counts=counts, root_uv=root_uv, radius=radius, color=rgba)


WEIGHT_STEPS = 1024   # a map's weights are written in steps of 1 / 1024 (one add call per step used)


def _write_group(surface, name, weights):
    """Make (or rewrite) the vertex group ``name`` with ``weights`` (V,) in [0, 1]: paintable afterwards in
    Weight Paint, as Paint Density and Paint Length's groups are. Vertices of weight 0 are left out
    (they read 0 all the same)."""
    group = surface.vertex_groups.get(name) or surface.vertex_groups.new(name=name)
    group.remove(list(range(len(weights))))
    steps = np.round(np.clip(np.asarray(weights, np.float64), 0.0, 1.0) * WEIGHT_STEPS).astype(np.int64)
    order = np.argsort(steps, kind="stable")
    levels, starts = np.unique(steps[order], return_index=True)
    for level, chunk in zip(levels, np.split(order, starts[1:])):
        if level > 0:
            group.add(chunk.tolist(), float(level) / WEIGHT_STEPS, "REPLACE")


def fur_from_curves(context, obj, *, preset="bear", vertex_limit=life.DEFAULT_VERTEX_LIMIT,
                    vertex_budget=life.DEFAULT_VERTEX_BUDGET, progress=None):
    """Make or update the coat of the surface ``obj`` is bound to so that it matches the groom: the
    surface gets the density mask, length map, comb map (and colour) as attributes, the coat the density,
    height, tilt, azimuth, length, thickness and curl; a new coat's skin simplified to fit
    ``vertex_budget`` as Add Fur's. Returns (coat, measurement)."""
    surface, uv_map, mesh, groom = read(context, obj)
    fur = coat_of(surface)
    active = surface.data.uv_layers.active
    coat_uv_name = fur.pelt.uv_map if fur is not None else (active.name if active is not None else uv_map)   # as Add Fur's
    if coat_uv_name not in surface.data.uv_layers:
        raise PeltError(f"'{surface.name}' has no UV map '{coat_uv_name}' (the coat's) to paint the comb in")
    mesh = dataclasses.replace(mesh, coat_uv=corner_uv(surface.data, coat_uv_name))
    try:
        result = G.read_groom(mesh, groom)
    except ValueError as e:
        raise PeltError(f"'{obj.name}': {e}") from None
    settings = {"density": result.density, "max_height": result.max_height, **result.params}
    # a new coat's settings: the groom's, its maps, and the skin level that fits the budget
    overrides = dict(settings, uv_map=coat_uv_name, density_mask=A.DENSITY_GROUP, length_map=A.LENGTH_GROUP)
    try:   # every check before anything changes
        if fur is None:
            overrides["skin_simplify"] = life.budget_skin_level(surface, preset=preset, overrides=overrides,
                                                                budget=vertex_budget)
            life.plan(surface, preset=preset, overrides=overrides, vertex_limit=vertex_limit)
        else:
            check_texture_memory(params_of(fur.pelt).replace(**settings))
    except ValueError as e:
        raise PeltError(str(e)) from None
    me = surface.data
    made = fur is None
    if made:
        fur = life.create(context, surface, preset=preset, overrides=overrides, vertex_limit=vertex_limit, build=False)
    s = fur.pelt
    _write_group(surface, A.DENSITY_GROUP, result.density_mask)
    _write_group(surface, A.LENGTH_GROUP, result.length_map)
    write_attribute(me, s.comb_map or A.COMB, "FLOAT_COLOR", "CORNER", result.comb)
    with quiet(fur):
        s.comb_map = s.comb_map or A.COMB
        s.density, s.height = result.density, result.max_height
        s.density_mask, s.length_map = A.DENSITY_GROUP, A.LENGTH_GROUP
        s.comb_angle = result.comb_angle
        for name, param in result.params.items():
            SP.write_param(getattr(s, name), name, param, fur.name)
        if result.color is not None:
            write_attribute(me, A.GROOM_COLOR, "FLOAT_COLOR", "POINT", result.color)
            s.color_source, s.color_attribute, s.tip_tint = "ATTRIBUTE", A.GROOM_COLOR, (1.0, 1.0, 1.0)
        elif (plain := material_colour(obj)) is not None:   # one colour root to tip, as the groom's shader has it
            s.root_color = s.tip_color = plain
    me.update()
    try:
        if result.color is not None:
            colour.apply(fur)
        build.build(context, fur, progress)
    except Exception:
        if made:
            life.remove(fur)
        raise
    return fur, result
