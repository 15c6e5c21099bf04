"""Convert to Curves: the coat's own strands as Blender hair curves, checked against the shells as one
coat (density, lengths, thickness, where the tips land) and at the extremes."""

import numpy as np
import pytest

import furgen
from furgen import curves as C
from devtools.scenes import activate, attribute, evaluated, mesh_object, positions, scaled_shape_key, sphere

pytestmark = pytest.mark.usefixtures("blender")


def curves_of(obj):
    cv = obj.data
    n = len(cv.curves)
    pts = np.empty(len(cv.points) * 3, np.float32)
    cv.points.foreach_get("position", pts)
    rad = np.empty(len(cv.points), np.float32)
    cv.points.foreach_get("radius", rad)
    strand = np.empty(n, np.int32)
    cv.attributes["pelt_strand"].data.foreach_get("value", strand)
    per = len(cv.points) // max(n, 1)
    return pts.reshape(n, per, 3), rad.reshape(n, per), strand


def strands_of(blender, fur):
    params = blender.addon.coat.params.params_of(fur.pelt)
    return params, furgen.place_strands(params, rng=fur.pelt.seed)


def convert(fur, **kw):
    import bpy
    activate(fur)
    assert bpy.ops.pelt.convert_to_curves(**kw) == {"FINISHED"}
    return bpy.data.objects[f"{fur.name} Curves"]


def test_curve_count_follows_density_and_the_local_uv_area(blender):
    # Two unit squares whose UVs differ in area 4:1: the tile repeats in UV space, so the right
    # square, stretched less, gets a quarter of the hairs per unit area of the left one
    verts = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)]
    plane = mesh_object("Halves", verts, [(0, 1, 2, 3), (1, 4, 5, 2)])
    uv = plane.data.uv_layers.new(name="UVMap")
    corners = [(0, 0), (0.4, 0), (0.4, 0.4), (0, 0.4), (0.4, 0), (0.6, 0), (0.6, 0.2), (0.4, 0.2)]
    uv.uv.foreach_set("vector", np.array(corners, np.float32).ravel())
    activate(plane)
    import bpy
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=32, shells=4, auto_shells=False, density=20000) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(plane)
    pts, _, _ = curves_of(convert(fur))
    per_tile = blender.addon.coat.params.params_of(fur.pelt).strand_count
    scale = fur.pelt.uv_scale
    for x0, uv_area in ((0.0, 0.16), (1.0, 0.04)):
        expected = per_tile * uv_area * scale ** 2
        got = ((pts[:, 0, 0] >= x0) & (pts[:, 0, 0] < x0 + 1)).sum()
        assert abs(got - expected) < 3 * np.sqrt(expected) + 2, (x0, got, expected)


def test_each_curve_is_its_strand_in_length_and_thickness(blender):
    # A flat plane with square UVs maps the tile onto the surface without distortion, so every curve is
    # its FurGen strand with the coat's lean put back: the same length (along the same samples) and
    # radius half the thickness, base to tip
    import bpy
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    plane = bpy.context.active_object
    assert bpy.ops.pelt.add_fur(preset="bear", resolution=32, shells=8, auto_shells=False, density=4000) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(plane)
    pts, rad, strand = curves_of(convert(fur, segments=6))
    params, strands = strands_of(blender, fur)
    sub = strands.take(strand)
    t = np.linspace(0.0, 1.0, 7)
    true = sub.center(t)
    true[..., :2] += true[..., 2:3] * strands.shear               # the mean lean the textures leave out
    want = np.linalg.norm(np.diff(true, axis=1), axis=2).sum(axis=1)
    got = np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(axis=1)
    np.testing.assert_allclose(got, want, rtol=0.02)
    np.testing.assert_allclose(rad[:, 0], sub.thickness_base / 2, rtol=1e-5)
    np.testing.assert_allclose(rad[:, -1], sub.thickness_tip / 2, rtol=1e-5)


def test_tips_land_where_the_shells_draw_them(blender):
    # On a sphere: take each sampled strand's highest slice, where the texture draws its cross-section,
    # find that texel on the evaluated shell, and the curve passes within a texel and a shell of it.
    # A curve keeps its root's tile frame (as Blender's hair keeps its root's), so the polar caps, where
    # the UV sphere's mapping is singular, are left out: there one strand measured 12 texels off.
    import bpy
    s = sphere(segments=32, rings=16)
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="bear", resolution=64, shells=8, auto_shells=False, density=3000) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(s)
    curves = convert(fur, segments=16)
    pts, _, strand = curves_of(curves)
    params, strands = strands_of(blender, fur)
    slices = fur.pelt.slices
    coat = evaluated(fur)
    height = attribute(coat, "pelt_height")
    uv = attribute(coat, "pelt_uv")
    pos = positions(coat)
    coat.calc_loop_triangles()
    tri_loops = np.array([lt.loops[:] for lt in coat.loop_triangles])
    loop_vert = np.array([lp.vertex_index for lp in coat.loops])
    rng = np.random.default_rng(0)
    pick = rng.choice(len(strand), 150, replace=False)
    texel = params.tile_size / params.resolution
    checked = 0
    for c in pick:
        st = strands.take([strand[c]])
        k = int(np.floor(st.reach[0] / params.max_height * slices + 1e-9)) - 1   # highest slice it reaches
        if k < 0 or abs(pts[c, 0, 2]) > 0.95:
            continue
        z = (k + 1) / slices * params.max_height
        tk = z / st.reach[0]
        xy = st.center(np.array([tk]))[0, 0, :2]
        shell = np.flatnonzero(np.isclose(height[loop_vert[tri_loops[:, 0]]], (k + 1) / slices, atol=1e-4))
        tri_uv = uv[tri_loops[shell]]
        found = C.place_roots(tri_uv, (xy / params.tile_size) % 1.0)   # every copy of that texel
        # the copy of the texel nearest the curve (the strand's own copy, not a neighbouring tile's)
        where = np.einsum("mk,mkd->md", found[2], pos[loop_vert[tri_loops[shell][found[1]]]])
        seg = tk * (pts.shape[1] - 1)
        i = min(int(seg), pts.shape[1] - 2)
        on_curve = pts[c, i] + (pts[c, i + 1] - pts[c, i]) * (seg - i)
        d = np.linalg.norm(where - on_curve, axis=1).min()
        assert d <= texel + params.max_height / slices + 1e-3, (c, d)
        checked += 1
    assert checked > 100


def test_curves_follow_the_surface_and_hold_their_look(blender):
    import bpy
    s = sphere()
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=4, auto_shells=False, density=500) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(s)
    obj = convert(fur)
    cv = obj.data
    assert obj.parent == s and cv.surface == s and cv.surface_uv_map == fur.pelt.uv_map
    assert "surface_uv_coordinate" in cv.attributes and obj.modifiers["Surface Deform"].node_group is not None
    mat = cv.materials[0]
    assert obj.get("pelt_root_color") is not None and mat.node_tree.nodes.get("Pelt Fur Shading")
    # removing the coat leaves the curves' sheen working: they hold the lookup texture and lights
    lights = fur.pelt.lights
    blender.addon.coat.life.remove(fur)
    assert obj.pelt.lights == lights and lights.name in bpy.data.node_groups
    # re-converting a coat updates its curves instead of making copies
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=4, auto_shells=False, density=500) == {"FINISHED"}
    convert(blender.addon.coat.owners.coat_of(s))
    assert len([o for o in bpy.data.objects if o.type == "CURVES"]) == 1
    assert len(bpy.data.hair_curves) == 1


def test_curves_refuse_a_coat_over_the_limit_before_making_anything(blender):
    import bpy
    from devtools.scenes import datablock_names
    s = sphere()
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=4, auto_shells=False) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(s)
    before = datablock_names()
    activate(fur)
    with pytest.raises(RuntimeError, match=r"about [\d,]+ curves .* over the limit of 1,000"):
        bpy.ops.pelt.convert_to_curves(limit=1000)
    assert datablock_names() == before


def test_curves_without_uvs_follow_the_planar_projection_the_shells_use(blender):
    import bpy
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    plane = bpy.context.active_object
    plane.data.uv_layers.remove(plane.data.uv_layers[0])
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=4, auto_shells=False, density=5000) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(plane)
    pts, _, _ = curves_of(convert(fur))
    assert len(pts) == pytest.approx(5000, rel=0.05)                 # density x area, unbound (no UVs)
    assert np.isfinite(pts).all()
    assert "surface_uv_coordinate" not in bpy.data.objects["Plane Fur Curves"].data.attributes


def test_curves_follow_a_deforming_surface(blender):
    # Blender's hair binding: a shape key that swells the sphere carries every root along with it
    import bpy
    s = sphere()
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=4, auto_shells=False, density=300) == {"FINISHED"}
    obj = convert(blender.addon.coat.owners.coat_of(s))
    swell = scaled_shape_key(s, 1.5, "Swell")
    rest = curves_of(obj)[0][:, 0]
    swell.value = 1.0
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    ev = obj.evaluated_get(dg).data
    moved = np.empty(len(ev.points) * 3, np.float32)
    ev.points.foreach_get("position", moved)
    roots = moved.reshape(len(ev.curves), -1, 3)[:, 0]
    np.testing.assert_allclose(np.linalg.norm(roots, axis=1), 1.5 * np.linalg.norm(rest, axis=1), rtol=0.02)


def test_curves_made_on_a_deformed_surface_stand_on_it_deformed_once(blender):
    # Converted while a shape key swells the sphere and a modifier pushes it out: the curves are
    # authored on the original mesh (as Blender's hair is) and Deform Curves on Surface adds the
    # deformation, so the roots stand on the skin as it is shown, not swollen a second time; and the
    # surface is left as it was.
    import bpy
    s = sphere()
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=4, auto_shells=False, density=300) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(s)
    swell = scaled_shape_key(s, 1.5, "Swell")
    swell.value = 1.0
    push = s.modifiers.new("Push", "DISPLACE")
    push.strength, push.mid_level = 0.2, 0.0
    s.active_shape_key_index = 1
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    shown = np.linalg.norm(positions(s.evaluated_get(dg).data), axis=1).mean()
    assert shown == pytest.approx(1.7, rel=0.01)
    obj = convert(fur)
    assert push.show_viewport and not s.show_only_shape_key and s.active_shape_key_index == 1
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    assert np.linalg.norm(positions(s.evaluated_get(dg).data), axis=1).mean() == pytest.approx(shown, rel=1e-6)
    from mathutils.bvhtree import BVHTree
    skin = s.evaluated_get(dg).data
    bvh = BVHTree.FromPolygons(positions(skin).tolist(), [p.vertices[:] for p in skin.polygons])
    ev = obj.evaluated_get(dg).data
    pts = np.empty(len(ev.points) * 3, np.float32)
    ev.points.foreach_get("position", pts)
    pts = pts.reshape(len(ev.curves), -1, 3)
    off_skin = np.array([bvh.find_nearest(r)[3] for r in pts[:, 0]])
    assert off_skin.max() < 1e-3, off_skin.max()
    lift = np.linalg.norm(pts[:, -1], axis=1) - np.linalg.norm(pts[:, 0], axis=1)
    assert lift.max() <= fur.pelt.height * 1.01


@pytest.mark.render
@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_both_engines_render_the_curves_with_the_coats_shading(engine, blender):
    import math
    import bpy
    from devtools.scenes import black_world, render_image
    scene = bpy.context.scene
    for o in list(bpy.data.objects):
        if o.type in ("MESH", "LIGHT"):
            bpy.data.objects.remove(o)
    scene.camera.location, scene.camera.rotation_euler = (0.0, -4.0, 0.0), (math.pi / 2, 0.0, 0.0)
    black_world(scene)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.rotation_euler = (math.radians(60), 0.0, math.radians(-30))
    s = sphere(segments=32, rings=16)
    assert bpy.ops.pelt.add_fur(preset="bear", resolution=32, shells=4, auto_shells=False, density=3000) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(s)
    obj = convert(fur, segments=4)
    fur.hide_render = s.hide_render = True                       # the curves alone
    obj.visible_shadow = False
    scene.render.film_transparent = True
    samples = 1 if engine == "EEVEE" else 8   # opaque strands: one EEVEE sample shows them and their sheen
    lit = render_image(scene, size=64, samples=samples, engine=engine, linear=True, shadows=False)
    assert np.isfinite(lit).all()
    print(f"{engine}: mean coverage of the image {lit[..., 3].mean():.3f}")
    assert lit[..., 3].mean() > 0.05                              # the strands show
    obj["pelt_sheen_strength"] = 0.0                             # the look it carries is read live
    flat = render_image(scene, size=64, samples=samples, engine=engine, linear=True, shadows=False)
    covered = lit[..., 3] > 0.2
    assert lit[..., :3][covered].mean() > 1.05 * flat[..., :3][covered].mean()


def _angle(a, b):
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    return np.degrees(np.arccos(np.clip(a @ b, -1, 1)))


def test_one_hair_direction_on_uv_islands_turned_apart(blender):
    # Two separate squares whose UV islands are turned 90 degrees apart: the coat is combed down in UV
    # space, so on the surface its hairs lean along -y on the left and along -x on the right. The
    # shells' lean, the lighting tangent and the curves' lean agree in each half.
    import bpy
    verts = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (1.5, 0, 0), (2.5, 0, 0), (2.5, 1, 0), (1.5, 1, 0)]
    plane = mesh_object("Islands", verts, [(0, 1, 2, 3), (4, 5, 6, 7)])
    uv = plane.data.uv_layers.new(name="UVMap")
    corners = [(0, 0), (0.5, 0), (0.5, 0.5), (0, 0.5), (0.5, 0), (0.5, 0.5), (0, 0.5), (0, 0)]
    uv.uv.foreach_set("vector", np.array(corners, np.float32).ravel())
    activate(plane)
    assert bpy.ops.pelt.add_fur(preset="bear", resolution=32, shells=4, auto_shells=False, density=3000, fins=False) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(plane)
    assert fur.pelt.lean > 0.2                                   # the bear leans: the test means something
    coat = evaluated(fur)
    pos = positions(coat)
    tangent = attribute(coat, "pelt_tangent")
    height = attribute(coat, "pelt_height")
    start = np.array([p.loop_start for p in coat.polygons])
    loop_vert = np.array([lp.vertex_index for lp in coat.loops])
    top = np.isclose(height[loop_vert[start]], 1.0)
    faces = np.flatnonzero(top)
    centres = np.array([pos[[coat.loops[i].vertex_index for i in range(coat.polygons[f].loop_start,
                                                                       coat.polygons[f].loop_start + 4)]].mean(axis=0) for f in faces])
    curves = curves_of(convert(fur))[0]
    for x0, down in ((0.0, np.array([0.0, -1.0])), (1.5, np.array([-1.0, 0.0]))):
        half = (centres[:, 0] > x0) & (centres[:, 0] < x0 + 1)
        shell_lean = centres[half][0, :2] - np.array([x0 + 0.5, 0.5])         # the top shell's shift
        in_half = (pos[:, 0] > x0 - 0.01) & (pos[:, 0] < x0 + 1.01) & (height > 0.99)
        light_lean = tangent[in_half][:, :2].mean(axis=0)                      # what the sheen uses
        rooted = (curves[:, 0, 0] > x0) & (curves[:, 0, 0] < x0 + 1)
        curve_lean = (curves[rooted, -1, :2] - curves[rooted, 0, :2]).mean(axis=0)
        assert _angle(shell_lean, down) < 5 and _angle(light_lean, down) < 5
        assert _angle(curve_lean, down) < 10                       # each hair's own spread averages out


def test_zero_density_is_refused_with_a_reason_and_changes_nothing(blender):
    import bpy
    from devtools.scenes import datablock_names
    s = sphere()
    activate(s)
    assert bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=4, auto_shells=False) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(s)
    fur.pelt.density = 0.0
    before = datablock_names()
    activate(fur)
    with pytest.raises(RuntimeError, match="no strands"):
        bpy.ops.pelt.convert_to_curves()
    assert datablock_names() == before


def test_strands_longer_than_the_tile_stay_whole(blender):
    # hairs several tiles long cross tile edges: their curves are not cut or wrapped at the tile
    import bpy
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    plane = bpy.context.active_object
    assert bpy.ops.pelt.add_fur(preset="shaggy", resolution=16, shells=4, auto_shells=False, density=2000) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(plane)
    fur.pelt.height = 2.0                                       # hairs far longer than the 0.4 tile
    pts, _, strand = curves_of(convert(fur))
    params, strands = strands_of(blender, fur)
    assert strands.length.max() > 3 * params.tile_size and params.max_height == pytest.approx(2.0)
    reach = np.linalg.norm(pts[:, -1] - pts[:, 0], axis=1)
    sub = strands.take(strand)
    assert (reach > 0.5 * sub.length).mean() > 0.9 and np.isfinite(pts).all()
