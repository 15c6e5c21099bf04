"""Fur from Curves (issue 27): a hair groom bound to a surface becomes a coat that matches it. Round trips
through Convert to Curves, grooms made with Blender's procedural hair assets, and the operator's errors."""

import math

import numpy as np
import pytest

from devtools import scenes


def _arr(collection, key, width):
    a = np.empty(len(collection) * width, np.float32)
    collection.foreach_get(key, a)
    return a.reshape(-1, width) if width > 1 else a


def _corner_uv(me, name):
    return _arr(me.uv_layers[name].data, "uv", 2).astype(np.float64)


def _point_map(obj, name):
    """A density mask or length map per vertex, as the coat reads it: 1 where the name is empty; a vertex
    group's weights (0 where a vertex is not in it) or a point attribute."""
    me = obj.data
    if not name:
        return np.ones(len(me.vertices))
    group = obj.vertex_groups.get(name)
    if group is not None:
        out = np.zeros(len(me.vertices))
        for v in me.vertices:   # a test's small mesh: no faster reader of vertex-group weights exists
            for g in v.groups:
                if g.group == group.index:
                    out[v.index] = g.weight
        return out
    if name in me.attributes:
        return _arr(me.attributes[name].data, "value", 1).astype(np.float64)
    raise AssertionError(f"no map {name!r}")


def _comb_uv(fur):
    """The coat's hair direction in UV per face corner: its comb map's RG, else the Comb Angle."""
    s, me = fur.pelt, fur.pelt.surface.data
    if s.comb_map and s.comb_map in me.color_attributes:
        rg = _arr(me.color_attributes[s.comb_map].data, "color", 4)[:, :2].astype(np.float64)
        return 2.0 * rg - 1.0
    return np.tile([math.cos(s.comb_angle), math.sin(s.comb_angle)], (len(me.loops), 1))


def _face_mean(me, per_corner):
    start = _arr(me.polygons, "loop_start", 1).astype(np.int64)
    total = _arr(me.polygons, "loop_total", 1).astype(np.int64)
    face = np.repeat(np.arange(len(start)), total)
    out = np.zeros((len(start), per_corner.shape[1]))
    for c in range(per_corner.shape[1]):
        out[:, c] = np.bincount(face, per_corner[:, c], len(start)) / total
    return out


def _angles_apart(a, b):
    """Degrees between directions (2-D or 3-D), row by row."""
    cos = np.einsum("nd,nd->n", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _lean(pelt, fur):
    """Per skin point, the coat's hair direction along the skin (the top shell's offset less its part
    along the normal), as the coat's node tree lays it: what its comb does on the body."""
    skin = pelt.addon.curves._measured_skin(fur, at_rest=True)
    lift, normal = skin["lift"].astype(np.float64), skin["normal"].astype(np.float64)
    return lift - np.einsum("vd,vd->v", lift, normal)[:, None] * normal


def _snapshot(pelt, fur):
    s = fur.pelt
    return {"density": s.density, "reach": s.height * _point_map(s.surface, s.length_map), "lean": _lean(pelt, fur)}


def _round_trip(pelt, fur):
    import bpy
    before = _snapshot(pelt, fur)
    scenes.activate(fur)
    assert bpy.ops.pelt.convert_to_curves() == {"FINISHED"}
    groom = bpy.data.objects[f"{fur.name} Curves"]
    scenes.activate(groom)
    assert bpy.ops.pelt.fur_from_curves() == {"FINISHED"}
    surface = fur.pelt.surface
    assert pelt.addon.coat.owners.coat_of(surface) == fur, "Fur from Curves updates the surface's coat, never a second one"
    assert len([o for o in bpy.data.objects if o.pelt.is_fur and o.pelt.surface == surface]) == 1
    after = _snapshot(pelt, fur)
    return before, after


def _check_round_trip(before, after, fur):
    assert after["density"] == pytest.approx(before["density"], rel=0.05)
    height = before["reach"].max()
    worst = np.abs(after["reach"] - before["reach"]).max()
    assert worst <= 0.05 * height, f"length map off by {worst / height:.3f} of the fur height at worst"
    # where the coat's own comb turns sharply from one skin point to the next (a pole, where the comb's
    # directions meet, or a UV seam between islands turned apart), strands rooted between the points
    # carry a blend: those points and the ring around them are left out
    me = fur.pelt.surface.data
    edges = _arr(me.edges, "vertices", 2).astype(np.int64)
    turn = _angles_apart(before["lean"][edges[:, 0]], before["lean"][edges[:, 1]])
    blurred = np.zeros(len(me.vertices), bool)
    blurred[edges[turn > 30.0].ravel()] = True
    blurred[edges[blurred[edges].any(axis=1)].ravel()] = True
    assert blurred.mean() < 0.3
    apart = _angles_apart(after["lean"][~blurred], before["lean"][~blurred])
    assert apart.max() <= 10.0, f"comb {apart.max():.1f} degrees off at worst"


def test_a_coat_converted_to_curves_and_back_gives_back_its_settings_on_a_sphere(blender):
    import bpy
    obj = scenes.sphere(48, 24, name="Ball")
    scenes.activate(obj)
    assert bpy.ops.pelt.add_fur(preset="bear", density=20000.0) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(obj)
    before, after = _round_trip(blender, fur)
    _check_round_trip(before, after, fur)


def test_the_demo_bear_converted_to_curves_and_back_gives_back_its_settings(blender):
    import bpy
    scene, bear, fur, _demo = scenes.demo_bear(blender)
    fur.pelt.density = 20000.0   # fewer curves, the same coat otherwise
    before, after = _round_trip(blender, fur)
    _check_round_trip(before, after, fur)


def _face_du(me, uv_map="UVMap"):
    """Per face, the unit direction of +U on the surface (from its first three corners) and its centre."""
    pos = _arr(me.vertices, "co", 3).astype(np.float64)
    uv = _corner_uv(me, uv_map)
    start = _arr(me.polygons, "loop_start", 1).astype(np.int64)
    cv = _arr(me.loops, "vertex_index", 1).astype(np.int64)
    p0, p1, p2 = (pos[cv[start + k]] for k in range(3))
    q0, q1, q2 = (uv[start + k] for k in range(3))
    a, b = q1 - q0, q2 - q0
    det = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
    det = np.where(np.abs(det) > 1e-12, det, np.inf)
    du = ((p1 - p0) * b[:, 1:2] - (p2 - p0) * a[:, 1:2]) / det[:, None]
    return du / np.maximum(np.linalg.norm(du, axis=1, keepdims=True), 1e-300), _arr(me.polygons, "center", 3)


def _groomed_sphere(blender, density=1500.0, length=0.08, uv_map="UVMap"):
    """A smooth 48 x 24 UV sphere and a groom on it from Generate Hair Curves (applied: plain curves)."""
    import bpy
    scenes.bare_stage()
    obj = scenes.sphere(48, 24, name="Ball")
    bpy.ops.object.shade_smooth()
    if uv_map != "UVMap":   # a second UV map, mirrored in U: the groom's, not the coat's
        me = obj.data
        layer = me.uv_layers.new(name=uv_map)
        uv = _corner_uv(me, "UVMap")
        uv[:, 0] = 1.0 - uv[:, 0]
        layer.data.foreach_set("uv", uv.astype(np.float32).ravel())
        me.uv_layers.active = me.uv_layers["UVMap"]
    groom = scenes.procedural_groom(obj, density=density, length=length, uv_map=uv_map, apply=True)
    return obj, groom


def _restyle(groom, points):
    """The groom's curves replaced by ``points`` (C, P, 3), roots where they were."""
    _, root_uv = scenes.curve_arrays(groom)
    scenes.hair_curves_data(groom, points, root_uv)


def _make_coat(blender, groom):
    import bpy
    scenes.activate(groom)
    assert bpy.ops.pelt.fur_from_curves() == {"FINISHED"}
    return blender.addon.coat.owners.coat_of(groom.data.surface)


def test_a_procedural_groom_combed_towards_plus_u_gives_a_comb_map_towards_plus_u(blender):
    obj, groom = _groomed_sphere(blender)
    points, _ = scenes.curve_arrays(groom)
    root, tip = points[:, 0], points[:, -1]
    length = np.linalg.norm(tip - root, axis=1)
    normal = (tip - root) / length[:, None]      # Generate Hair Curves grows along the normal
    du, centre = _face_du(obj.data)
    nearest = np.argmin(((root[:, None, :] - centre[None, :, :]) ** 2).sum(-1), axis=1)
    along = du[nearest] - np.einsum("cd,cd->c", du[nearest], normal)[:, None] * normal
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    lean = math.radians(40.0)
    t = np.linspace(0.0, 1.0, points.shape[1])[None, :, None]
    _restyle(groom, root[:, None, :] + t * (length[:, None] * (math.cos(lean) * normal + math.sin(lean) * along))[:, None, :])
    fur = _make_coat(blender, groom)
    comb = _face_mean(obj.data, _comb_uv(fur))
    apart = _angles_apart(comb, np.tile([1.0, 0.0], (len(comb), 1)))
    assert (apart <= 10.0).mean() >= 0.95, f"{(apart <= 10.0).mean():.3f} of the faces within 10 degrees of +U"
    tilt = fur.pelt.tilt
    assert tilt.mode == "RANDOM" and math.degrees(tilt.mean) == pytest.approx(40.0, abs=2.0)
    names = scenes.datablock_names()
    assert _make_coat(blender, groom) == fur and scenes.datablock_names() == names, "run again, it updates what it made"


def test_a_groom_short_to_long_along_x_gives_a_length_map_that_follows_it(blender):
    obj, groom = _groomed_sphere(blender)
    points, _ = scenes.curve_arrays(groom)
    root = points[:, :1]
    wanted = lambda x: 0.3 + 0.7 * (x + 1.0) / 2.0   # noqa: E731
    _restyle(groom, root + (points - root) * wanted(root[:, :, 0:1]))
    fur = _make_coat(blender, groom)
    me = obj.data
    length = _point_map(obj, fur.pelt.length_map)
    x = _arr(me.vertices, "co", 3)[:, 0]
    r = np.corrcoef(length, wanted(x))[0, 1]
    assert r >= 0.9, f"Pearson r {r:.3f}"


def _furred_sides(scene, fur, surface):
    """Fur pixels (alpha, surface hidden) on the image's side where +Y lies and on the other side."""
    from bpy_extras.object_utils import world_to_camera_view
    import mathutils
    surface.hide_render = True
    scene.render.film_transparent = True
    scene.camera.location, scene.camera.rotation_euler = (6.0, 0.0, 0.0), (math.radians(90), 0.0, math.radians(90))
    alpha = scenes.render_image(scene, size=64, samples=1)[..., 3]
    plus_y_right = world_to_camera_view(scene, scene.camera, mathutils.Vector((0.0, 1.0, 0.0))).x > 0.5
    right, left = alpha[:, 32:].sum(), alpha[:, :32].sum()
    return (right, left) if plus_y_right else (left, right)


@pytest.mark.render
def test_a_groom_on_half_the_surface_leaves_the_other_half_bare_read_through_its_own_uv_map(blender):
    import bpy
    obj, groom = _groomed_sphere(blender, uv_map="Groom UV")
    points, root_uv = scenes.curve_arrays(groom)
    keep = points[:, 0, 1] > 0.0                          # roots on the +Y half
    scenes.hair_curves_data(groom, points[keep], root_uv[keep])
    fur = _make_coat(blender, groom)
    me = obj.data
    mask = _point_map(obj, fur.pelt.density_mask)
    y = _arr(me.vertices, "co", 3)[:, 1]
    bare = y < -math.sin(math.radians(15.0))   # the bare half, but the ring of points sharing faces with the edge
    assert mask[bare].max() <= 0.1, f"density mask up to {mask[bare].max():.2f} on the bare half"
    assert mask[y > 0.25].mean() >= 0.8
    assert fur.pelt.density_mask in obj.vertex_groups and fur.pelt.length_map in obj.vertex_groups   # paintable maps
    assert fur.pelt.uv_map == "UVMap"   # the coat keeps the surface's active UV map; the groom read through its own
    groom.hide_render = True
    furred, bare = _furred_sides(bpy.context.scene, fur, obj)
    assert furred > 0 and bare <= 0.05 * furred, f"fur on the bare side: {bare:.1f} against {furred:.1f}"


def test_fur_from_curves_refuses_a_groom_it_cannot_read_and_changes_nothing(blender):
    import bpy
    obj = scenes.sphere(16, 8, name="Ball")
    curves = bpy.data.hair_curves.new("Loose")
    loose = bpy.data.objects.new("Loose", curves)
    bpy.context.scene.collection.objects.link(loose)
    names = scenes.datablock_names()

    def refused(target, words):
        scenes.activate(target)
        with pytest.raises(RuntimeError, match=words):
            bpy.ops.pelt.fur_from_curves()
        assert scenes.datablock_names() == names
        assert blender.addon.coat.owners.coat_of(obj) is None

    refused(loose, "not bound to a surface")
    curves.surface = obj
    refused(loose, "no curves")
    curves.add_curves([4])
    refused(loose, "no root UVs")
    curves.attributes.new("surface_uv_coordinate", "FLOAT2", "CURVE")
    obj.data.uv_layers.remove(obj.data.uv_layers[0])
    curves.surface_uv_map = ""
    refused(loose, "no UV map")


def test_the_grooms_colour_thickness_and_curl_reach_the_coat(blender):
    """A procedural groom with a hair profile and curls, coloured red on +X and blue on -X: the coat
    reads its thickness, curl and colour (Colour Source: Attribute on the surface)."""
    import bpy
    scenes.bare_stage()
    obj = scenes.sphere(32, 16, name="Ball")
    bpy.ops.object.shade_smooth()
    groom = scenes.procedural_groom(obj, density=1500.0, length=0.1, apply=True, steps=(
        ("Curl Hair Curves", {"Radius": 0.004, "Frequency": 6.0, "Curl Start": 0.0}),
        ("Set Hair Curve Profile", {"Radius": 0.0005, "Shape": 0.0})))
    points, _ = scenes.curve_arrays(groom)
    red = points[:, 0, 0] > 0.0
    colour = np.where(red[:, None], [0.8, 0.05, 0.05, 1.0], [0.05, 0.05, 0.8, 1.0])
    groom.data.attributes.new("Col", "FLOAT_COLOR", "CURVE").data.foreach_set("color", colour.astype(np.float32).ravel())
    fur = _make_coat(blender, groom)
    s, me = fur.pelt, obj.data
    assert s.color_source == "ATTRIBUTE" and s.color_error == ""
    got = _arr(me.attributes[s.color_attribute].data, "color", 4)
    x = _arr(me.vertices, "co", 3)[:, 0]
    assert (got[x > 0.3, 0] > 0.6).all() and (got[x < -0.3, 2] > 0.6).all()
    base = blender.addon.strands.to_param(s.thickness_base, "thickness_base")
    assert base.mean_hint(blender.furgen.SPECS["thickness_base"]) == pytest.approx(0.001, rel=0.15)
    assert s.curl_radius.mode == "FIXED" and s.curl_radius.value > 0.001
    assert s.curl_turns.value >= 0.5


def test_a_grooms_plain_hair_shader_colours_the_coat(blender):
    import bpy
    obj, groom = _groomed_sphere(blender, density=300.0)
    mat = bpy.data.materials.new("Ginger")
    mat.use_nodes = True
    tree = mat.node_tree
    hair = tree.nodes.new("ShaderNodeBsdfHairPrincipled")
    hair.parametrization = "COLOR"
    hair.inputs["Color"].default_value = (0.6, 0.25, 0.05, 1.0)
    out = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    tree.links.new(hair.outputs[0], out.inputs["Surface"])
    groom.data.materials.append(mat)
    fur = _make_coat(blender, groom)
    assert tuple(fur.pelt.root_color) == pytest.approx((0.6, 0.25, 0.05)) and tuple(fur.pelt.tip_color) == pytest.approx((0.6, 0.25, 0.05))
    assert fur.pelt.color_source == "COAT"


def test_a_new_coat_from_a_groom_fits_the_vertex_budget(blender):
    """As Add Fur's: the Vertex Budget preference simplifies a new coat's skin; a coat keeps its own."""
    import furgen
    obj, groom = _groomed_sphere(blender)
    life = blender.addon.coat.life
    prefs = scenes.preferences()
    prefs.vertex_budget = life.estimate(obj, furgen.PRESETS["bear"].shells, True, 1)   # the whole skin's is over it
    fur = _make_coat(blender, groom)
    assert fur.pelt.skin_simplify == 1
    fur.pelt.skin_simplify = 0
    assert _make_coat(blender, groom).pelt.skin_simplify == 0
