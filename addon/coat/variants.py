"""Strand parameters read from surface maps (Surface Map mode): each map read at the surface's points,
the variants' plan from their values (furgen.variants: how many strand sets, at which levels), and
the names the coat's geometry reads them by.

A vertex group is read by the coat's geometry where it is, so Weight Paint keeps working (a repaint
within the baked levels blends the baked variants anew; new levels need Bake Textures). An image is
sampled at each skin point into a float attribute of the surface (pelt_surface_map_1 or _2), as
Colour Source's image is, and dropped when no coat reads it.
"""

from __future__ import annotations

import json
from contextlib import contextmanager

import numpy as np
import bpy

from ... import furgen
from ...furgen import variants as V
from ... import attributes as A
from ..arrays import LUMA, corner_uv, loaded, pixels, write_attribute
from ..strands import parse_source
from .owners import PeltError, quiet

_PROBE = "pelt_probe"


def sources(params) -> list:
    """The distinct map sources of ``params``' Surface Map parameters, in the parameters' order."""
    return list(dict.fromkeys(V.mapped(params).values()))


def axes(params) -> dict:
    """{parameter: the map axis (0 or 1) it reads}."""
    order = sources(params)
    return {name: order.index(source) for name, source in V.mapped(params).items()}


def _label(source: str) -> str:
    kind, name = parse_source(source)
    return f"{'image' if kind == 'image' else 'vertex group'} '{name}'"


def check(fur, params):
    """Every Surface Map can be read (PeltError saying what is missing; nothing is changed)."""
    found = sources(params)
    if not found:
        return
    surface = fur.pelt.surface
    if surface is None or surface.type != "MESH":
        raise PeltError(f"Surface Map needs the coat's surface mesh ('{fur.name}' has none)")
    if len(found) > V.MOST_MAPS:
        raise PeltError(f"{len(found)} different Surface Maps ({', '.join(_label(s) for s in found)}); allowed at most "
                        f"{V.MOST_MAPS}: let parameters share a map")
    for source in found:
        kind, name = parse_source(source)
        if kind == "image":
            im = bpy.data.images.get(name)
            if im is None:
                raise PeltError(f"Surface Map image '{name}' does not exist")
            if not loaded(im):
                raise PeltError(f"Surface Map image '{name}' is not loaded (is its file missing?)")
            if fur.pelt.uv_map not in surface.data.uv_layers:
                raise PeltError(f"'{surface.name}' has no UV map '{fur.pelt.uv_map}' to read the Surface Map image '{name}' through")
        elif surface.vertex_groups.get(name) is None and not _point_float(surface.data, name):
            raise PeltError(f"'{surface.name}' has no vertex group (or point float attribute) '{name}' for its Surface Map")


def _point_float(mesh, name) -> bool:
    attr = mesh.attributes.get(name)
    return attr is not None and attr.domain == "POINT" and attr.data_type == "FLOAT"


@contextmanager
def _alone(surface):
    """While inside, ``surface`` evaluates with its own modifiers off (its original vertices)."""
    mods = [m for m in surface.modifiers if m.show_viewport]
    for m in mods:
        m.show_viewport = False
    try:
        yield
    finally:
        for m in mods:
            m.show_viewport = True
        surface.update_tag()


def group_weights(surface, name) -> np.ndarray:
    """A vertex group's weights at every vertex of ``surface`` (0 where unassigned): (n,) float32.
    Weights have no array access in Blender's API, so a throw-away Geometry Nodes modifier, alone on
    the surface, stores the group as an attribute of the evaluated mesh, read with foreach_get."""
    tree = bpy.data.node_groups.new(".Pelt Read Weights", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi, go = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    read = tree.nodes.new("GeometryNodeInputNamedAttribute")
    read.data_type = "FLOAT"
    read.inputs["Name"].default_value = name
    keep = tree.nodes.new("GeometryNodeStoreNamedAttribute")
    keep.data_type, keep.domain = "FLOAT", "POINT"
    keep.inputs["Name"].default_value = _PROBE
    tree.links.new(gi.outputs[0], keep.inputs["Geometry"])
    tree.links.new(read.outputs["Attribute"], keep.inputs["Value"])
    tree.links.new(keep.outputs[0], go.inputs[0])
    try:
        with _alone(surface):
            mod = surface.modifiers.new(".Pelt Read Weights", "NODES")
            mod.node_group = tree
            try:
                evaluated = surface.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
                values = np.empty(len(evaluated.vertices), np.float32)
                evaluated.attributes[_PROBE].data.foreach_get("value", values)
            finally:
                surface.modifiers.remove(mod)
    finally:
        bpy.data.node_groups.remove(tree)
    return values


def map_values(fur, source) -> np.ndarray:
    """One Surface Map's values in [0, 1] at every vertex of the coat's surface (checked first)."""
    surface = fur.pelt.surface
    me = surface.data
    kind, name = parse_source(source)
    if kind == "image":
        im = bpy.data.images[name]
        corner_vertex = np.empty(len(me.loops), np.int32)
        me.loops.foreach_get("vertex_index", corner_vertex)
        # a map is data: its stored values as they are (mid grey is the middle), as Texture (Tile) reads them
        rgba = furgen.image_at_points(pixels(im), corner_uv(me, fur.pelt.uv_map), corner_vertex, len(me.vertices))
        return np.clip(rgba[:, :3] @ LUMA, 0.0, 1.0)
    if _point_float(me, name) and surface.vertex_groups.get(name) is None:
        values = np.empty(len(me.vertices), np.float32)
        me.attributes[name].data.foreach_get("value", values)
        return np.clip(values, 0.0, 1.0)
    return np.clip(group_weights(surface, name), 0.0, 1.0)


def plan(fur, params):
    """(the VariantPlan, {parameter: axis}, per map: (the name the coat's geometry reads, its values or
    None when the surface carries them already)) for ``params`` (checked first: PeltError)."""
    check(fur, params)
    found = sources(params)
    values = [map_values(fur, source) for source in found]
    variant_plan = V.plan(values, [_label(s) for s in found])
    reads = []
    for n, (source, v) in enumerate(zip(found, values)):
        kind, name = parse_source(source)
        reads.append((A.SURFACE_MAPS[n], v) if kind == "image" else (name, None))
    return variant_plan, axes(params), reads


def apply(fur, variant_plan, reads):
    """Make the maps what the coat reads: the images' readings written on the surface, the names into
    the coat's geometry inputs and the levels into its settings."""
    s = fur.pelt
    me = s.surface.data if s.surface is not None else None
    reads = reads if variant_plan.count > 1 else []   # one strand set: the coat carries no map at all
    for name, values in reads:
        if values is not None:
            write_attribute(me, name, "FLOAT", "POINT", values)
    if me is not None and reads:
        me.update()
    names = [name for name, _v in reads] + ["", ""]
    levels = json.dumps(variant_plan.to_json()) if variant_plan.count > 1 else ""
    if (s.variant_map, s.variant_map_2, s.variant_levels) != (names[0], names[1], levels):
        with quiet(fur):
            s.variant_map, s.variant_map_2, s.variant_levels = names[0], names[1], levels
    drop(s.surface)


def stored_plan(settings) -> V.VariantPlan:
    """The plan the coat's textures were baked for (one variant when nothing is mapped)."""
    if not settings.variant_levels:
        return V.VariantPlan()
    return V.VariantPlan(tuple(np.asarray(lv, np.float64) for lv in json.loads(settings.variant_levels)))


def drop(surface):
    """Remove Pelt's image readings from ``surface`` unless a coat on it still reads them."""
    from .owners import all_coats
    if surface is None or surface.type != "MESH":
        return
    read = {c.pelt.variant_map for c in all_coats() if c.pelt.surface == surface} | \
           {c.pelt.variant_map_2 for c in all_coats() if c.pelt.surface == surface}
    for name in A.SURFACE_MAPS:
        if name in surface.data.attributes and name not in read:
            surface.data.attributes.remove(surface.data.attributes[name])


def variant_weights(settings, values) -> np.ndarray:
    """Each variant's weight (n, K) at points whose maps read ``values`` (n, 2: the coat's pelt_variant)."""
    variant_plan = stored_plan(settings)
    v = np.asarray(values, np.float64).reshape(-1, 2)
    if variant_plan.count == 1:
        return np.ones((len(v), 1))
    return V.blend_weights(variant_plan.index([v[:, 0], v[:, 1]][:len(variant_plan.levels)]), variant_plan.shape)

