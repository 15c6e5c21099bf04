"""Convert to Curves: the coat's own strands as a Blender hair-curves object bound to the surface, the
reference that the shells approximate (furgen.curves does the placement; this reads the coat's skin
and writes the curves)."""

from __future__ import annotations

from contextlib import contextmanager, nullcontext

import numpy as np
import bpy

from .. import furgen
from ..furgen import curves as C
from .. import attributes as A
from ..shaders import materials as M
from .arrays import attribute, triangulated
from .coat.owners import CURVES, QUIET, drop_orphans, owned
from .coat.params import params_of
from .coat import variants as VR
from ..furgen import variants as V
from .geometry.inputs import measuring

DEFAULT_CURVE_LIMIT = 2_000_000
CURVES_ROLE = "Curves"
SHADE = "pelt_brightness"   # curve float: the hair's brightness (1 - colour variation x shade)
STRAND = "pelt_strand"      # curve int: which of the tile's FurGen strands this curve is


@contextmanager
def surface_at_rest(surface):
    """While inside, ``surface`` evaluates as its original mesh: its modifiers off in the viewport and
    only its basis shape key shown. Blender's hair is authored there, and Deform Curves on Surface
    adds the deformation (the curves' positions are read against the surface's rest position): curves
    made on the deformed skin would be deformed twice. Restored on the way out."""
    mods = [m for m in surface.modifiers if m.show_viewport]
    shape = (surface.show_only_shape_key, surface.active_shape_key_index)
    for m in mods:
        m.show_viewport = False
    surface.show_only_shape_key, surface.active_shape_key_index = True, 0
    surface.update_tag()
    try:
        yield
    finally:
        for m in mods:
            m.show_viewport = True
        surface.show_only_shape_key, surface.active_shape_key_index = shape
        surface.update_tag()


def _measured_skin(fur, at_rest):
    """The skin exactly as the coat's node tree sees it (its Measure output): positions in the coat's
    space, UVs in tiles (pelt_uv, per corner), the top shell's offset (pelt_lift), the skin normal and
    the density mask, per point. ``at_rest``: on the surface's original mesh (see surface_at_rest)."""
    with surface_at_rest(fur.pelt.surface) if at_rest else nullcontext(), measuring([fur]):
        me = fur.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        pos, tris, corner_vert = triangulated(me)
        return {"pos": pos, "tri_loops": tris, "corner_vert": corner_vert,
                "uv": attribute(me, A.UV, 2), "lift": attribute(me, A.LIFT, 3),
                "normal": attribute(me, A.BASE_NORMAL, 3), "density": attribute(me, A.DENSITY),
                "color": attribute(me, A.COLOR, 4) if A.COLOR in me.attributes else None,
                "variant": attribute(me, A.VARIANT, 3)[:, :2] if A.VARIANT in me.attributes else None}


def plan(fur, limit=DEFAULT_CURVE_LIMIT, segments=8, seed=None):
    """The strands and where they stand, before any datablock is made. Raises ValueError (with the
    estimate) over ``limit`` curves. ``seed``: another draw of the same strand model (default: the
    coat's own strands)."""
    s = fur.pelt
    params = params_of(s)
    skin = _measured_skin(fur, at_rest=bound(fur))
    tri_uv = skin["uv"][skin["tri_loops"]]
    estimate = C.estimate_roots(tri_uv, params.strand_count)
    points = estimate * (segments + 1)
    if estimate > limit:
        raise ValueError(f"about {estimate:,} curves ({points:,} points) for '{fur.name}', over the limit of {limit:,}; "
                         f"lower the density, or raise the limit")
    if estimate == 0 or params.strand_count == 0:
        raise ValueError(f"'{fur.name}' has no strands to convert (density {params.density:g} hairs per unit area, "
                         f"or no surface with UVs of any area)")
    seed = s.seed if seed is None else int(seed)
    # Surface Maps: the strand set of every baked variant (the same roots and unmapped draws), each root
    # blending them by its own maps' values as the shells above it do
    sets, shear = V.strand_sets(params, VR.axes(params), VR.stored_plan(s), seed)
    variants = [furgen.place_strands(one, rng=seed, shear=shear) for one in sets]
    strands = variants[0]
    strand, tri, bary, tile = C.place_roots(tri_uv, strands.root / params.tile_size)
    verts = skin["corner_vert"][skin["tri_loops"][tri]]                       # (M, 3) skin points
    mix = lambda field: np.einsum("mk,mkd->md", bary, field[verts])          # noqa: E731
    density = np.einsum("mk,mk->m", bary, skin["density"][verts])
    keep = C.keep_by_density(strand, tile, density, seed=seed)
    strand, tri, bary, tile, verts = strand[keep], tri[keep], bary[keep], tile[keep], verts[keep]
    tri_pos = skin["pos"][skin["corner_vert"][skin["tri_loops"]]]
    jac = C.triangle_jacobians(tri_pos, tri_uv)[tri]
    t = np.linspace(0.0, 1.0, segments + 1)
    if len(variants) > 1 and skin["variant"] is not None:
        weights = VR.variant_weights(s, mix(skin["variant"]))   # (M, K)
    else:
        weights = np.ones((len(strand), 1))
    subs = [v.take(strand) for v in variants[:weights.shape[1]]]
    blend = lambda arrays: sum(w.reshape(-1, *([1] * (a.ndim - 1))) * a for w, a in zip(weights.T, arrays))   # noqa: E731
    sub = subs[0]
    centre = blend([one.center(t) for one in subs])
    world = C.curve_points(centre, sub.root, jac, params.tile_size, params.max_height, mix(skin["pos"]), mix(skin["lift"]))
    shade = blend([one.shade for one in subs])
    return {"points": world, "radius": blend([one.thickness(t) for one in subs]) / 2.0, "height": centre[..., 2] / params.max_height,
            "normal": mix(skin["normal"]), "brightness": 1.0 - params.color_variation * shade,
            "tile_uv": np.einsum("mk,mkd->md", bary, tri_uv[tri]), "strand": strand, "tile": tile,
            "length": blend([one.length for one in subs]), "estimate": estimate,
            "color": mix(skin["color"]) if skin["color"] is not None else None}   # the surface's colour at each root


def _curves_material(fur, existing, name):
    """The curves' material, rebuilt in place when the object already has one of its own."""
    mat = M.curves_material(name, fur.pelt.lights, SHADE, existing=existing)
    mat["pelt_role"] = CURVES_ROLE
    return mat


def bound(fur) -> bool:
    """Whether the coat's curves follow their surface's deformation (a surface with the coat's UV map)."""
    surface = fur.pelt.surface
    return surface is not None and fur.pelt.uv_map in surface.data.uv_layers and fur.pelt.uv_scale > 0


def convert(context, fur, limit=DEFAULT_CURVE_LIMIT, segments=8, seed=None, name=None):
    """Make (or remake) ``<coat> Curves`` (or ``name``): a hair-curves object with the coat's strands,
    parented and bound to the surface like Blender's own hair. Returns the object and the plan."""
    data = plan(fur, limit=limit, segments=segments, seed=seed)
    surface = fur.pelt.surface
    name = name or f"{fur.name} Curves"
    old = bpy.data.objects.get(name)
    curves = bpy.data.hair_curves.new(name)
    count, per = data["points"].shape[:2]
    curves.add_curves([per] * count)
    curves.points.foreach_set("position", np.ascontiguousarray(data["points"], np.float32).ravel())
    curves.points.foreach_set("radius", np.ascontiguousarray(data["radius"], np.float32).ravel())

    def add(attr, kind, domain, values, key="value"):
        curves.attributes.new(attr, kind, domain).data.foreach_set(key, np.ascontiguousarray(values, np.float32).ravel())

    add(A.HEIGHT, "FLOAT", "POINT", data["height"])
    add(A.BASE_NORMAL, "FLOAT_VECTOR", "POINT", np.repeat(data["normal"], per, axis=0), "vector")
    add(SHADE, "FLOAT", "CURVE", data["brightness"])
    if data["color"] is not None:   # Colour Source: each strand the colour of the surface at its root
        add(A.COLOR, "FLOAT_COLOR", "CURVE", data["color"], "color")
    curves.attributes.new(STRAND, "INT", "CURVE").data.foreach_set("value", data["strand"].astype(np.int32))
    uv_map = fur.pelt.uv_map if bound(fur) else ""
    if uv_map:   # Blender's hair binding: each root's surface UV
        add("surface_uv_coordinate", "FLOAT2", "CURVE", data["tile_uv"] / fur.pelt.uv_scale, "vector")
    obj = old if old is not None and old.type == "CURVES" else None
    mine = [r.material for r in obj.pelt.shell_materials if r.material] if obj is not None else []
    curves.materials.append(_curves_material(fur, mine[0] if mine else None, f"Pelt {name}"))
    obj = obj or bpy.data.objects.new(name, curves)
    if obj is old:
        previous = obj.data
        obj.data = curves
        if previous.users == 0:
            bpy.data.hair_curves.remove(previous)
        curves.name = name
    else:
        for collection in fur.users_collection:
            collection.objects.link(obj)
    obj.parent = surface
    obj.matrix_parent_inverse.identity()
    obj.matrix_basis.identity()
    before = owned(obj) if CURVES in obj else []
    obj[CURVES] = True
    for key, value in fur.items():   # the look its material reads, as the coat's own materials do
        if key.startswith("pelt_") and key not in (CURVES, QUIET):
            obj[key] = value
    # it holds what it draws with, so removing the coat leaves its sheen working
    s = obj.pelt
    s.shell_materials.clear()
    s.shell_materials.add().material = curves.materials[0]
    s.lights, s.lut = fur.pelt.lights, fur.pelt.lut
    drop_orphans(before)
    if surface is not None:
        curves.surface = surface
        curves.surface_uv_map = uv_map
        _bind(obj, surface, bool(uv_map))
    return obj, data


def _bind(obj, surface, has_uv):
    """Follow the surface's deformation like Blender's own hair: Deform Curves on Surface, reading the
    surface's rest position."""
    if not has_uv:
        return
    surface.add_rest_position_attribute = True
    group = bpy.data.node_groups.get("Pelt Curves on Surface")
    if group is None or group.get("pelt_role") != CURVES_ROLE:
        group = bpy.data.node_groups.new("Pelt Curves on Surface", "GeometryNodeTree")
        group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        gi = group.nodes.new("NodeGroupInput")
        go = group.nodes.new("NodeGroupOutput")
        deform = group.nodes.new("GeometryNodeDeformCurvesOnSurface")
        group.links.new(gi.outputs[0], deform.inputs[0])
        group.links.new(deform.outputs[0], go.inputs[0])
        group["pelt_role"] = CURVES_ROLE
    mod = obj.modifiers.get("Surface Deform") or obj.modifiers.new("Surface Deform", "NODES")
    mod.node_group = group
