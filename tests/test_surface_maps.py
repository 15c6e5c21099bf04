"""Strand parameters over the body (Surface Map): a vertex group or an image in the surface's UV map
drives a strand parameter; the coat bakes a few strand sets (variants) at the map's levels and blends
them over the skin, in renders, converted curves and exports alike."""

import json
import os

import numpy as np
import pytest

import attributes as A
from devtools.scenes import activate, evaluated, front_stage, positions, render_image, skin_sphere

pytestmark = pytest.mark.usefixtures("blender")

THICKNESS = ("thickness_base", "thickness_tip")


def pixels(image):
    a = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(a)
    return a


def texture_pixels(fur):
    s = fur.pelt
    return np.concatenate([pixels(r.image) for r in s.shell_images] + [pixels(s.fin_image), pixels(s.color_image)])


def halves(pelt, density=2500.0, weight_right=1.0, weight_left=0.0, name="Thick"):
    """The front stage's smooth sphere (32 x 16) with the bear coat, and a vertex group ``name`` of
    ``weight_right`` where x > 0 and ``weight_left`` elsewhere. Returns (scene, skin, coat)."""
    import bpy
    scene = front_stage()
    skin = skin_sphere(32, 16)
    x = positions(skin.data)[:, 0]
    group = skin.vertex_groups.new(name=name)
    for weight, where in ((weight_right, x > 0), (weight_left, x <= 0)):
        if weight > 0:
            group.add([int(i) for i in np.flatnonzero(where)], weight, "REPLACE")
    activate(skin)
    assert bpy.ops.pelt.add_fur(preset="bear", resolution=64, shells=16, auto_shells=False, density=density) == {"FINISHED"}
    return scene, skin, pelt.addon.coat.owners.coat_of(skin)


def map_thickness(pelt, fur, low=0.5, high=2.0, group="Thick"):
    """Both thicknesses read the vertex group ``group``: Low ``low`` times and High ``high`` times the
    coat's own (its mean); rebaked as the panel would. Returns the coat's own (base, tip)."""
    own = []
    for name in THICKNESS:
        p = getattr(fur.pelt, name)
        own.append(p.value)
        p.map_low, p.map_high, p.vertex_group = low * p.value, high * p.value, group
        p.mode = "SURFACE"
    pelt.addon.live.flush()
    return own


def coverage_profile(scene, skin):
    """The fur's own coverage (the skin hidden from the camera) across the sphere's middle rows, per
    image column (x from left to right), at 64 px."""
    skin.visible_camera = False
    scene.render.film_transparent = True
    img = render_image(scene, size=64, samples=8, linear=True)
    skin.visible_camera = True
    return img[26:38, :, 3].mean(axis=0)


@pytest.mark.render
def test_a_thickness_map_thickens_the_fur_on_its_side_and_the_border_shows_no_seam(blender):
    scene, skin, fur = halves(blender)
    map_thickness(blender, fur)
    assert fur.pelt.bake_error == "" and json.loads(fur.pelt.variant_levels) == [[0.0, 1.0]]
    assert len(fur.pelt.variant_images) == len(fur.pelt.shell_images) + 2   # one variant more: its shells, fin and colour
    profile = coverage_profile(scene, skin)
    thin, thick = profile[14:26].mean(), profile[38:50].mean()   # the halves' fronts, away from the border
    print(f"coverage thin {thin:.3f}, thick {thick:.3f}: {thick / thin:.2f}x; border {np.round(profile[26:38], 3)}")
    assert thick >= 1.5 * thin, (thin, thick)
    # across the border the coverage goes from one to the other with no line of its own
    border = profile[26:38]
    assert border.max() <= thick + 0.25 * (thick - thin) and border.min() >= thin - 0.25 * (thick - thin), border
    assert np.abs(np.diff(profile[20:44])).max() <= thick - thin


def test_the_converted_curves_are_as_thick_as_their_roots_map_says(blender):
    import bpy
    _scene, _skin, fur = halves(blender, density=2000.0)
    map_thickness(blender, fur)
    activate(fur)
    assert bpy.ops.pelt.convert_to_curves(segments=4) == {"FINISHED"}
    curves = bpy.data.objects[f"{fur.name} Curves"].data
    radius = np.empty(len(curves.points), np.float32)
    curves.points.foreach_get("radius", radius)
    co = np.empty(len(curves.points) * 3, np.float32)
    curves.points.foreach_get("position", co)
    starts = np.empty(len(curves.curves) + 1, np.int32)
    curves.curve_offset_data.foreach_get("value", starts)
    per = np.diff(starts)
    mean_radius = np.add.reduceat(radius, starts[:-1]) / per
    x = co.reshape(-1, 3)[starts[:-1], 0]
    curve_ratio = mean_radius[x > 0.25].mean() / mean_radius[x < -0.25].mean()
    # the shells' own: a slice's optical depth grows with the strands' cross-section (radius squared)
    def depth(images):
        return sum(-np.log(np.maximum(1.0 - pixels(im).reshape(-1, 4), 1e-4)).sum() for im in images)
    thin = depth([r.image for r in fur.pelt.shell_images])
    thick = depth([r.image for r in fur.pelt.variant_images][:len(fur.pelt.shell_images)])
    shell_ratio = float(np.sqrt(thick / thin))
    print(f"curves' radius ratio {curve_ratio:.3f}, the shells' {shell_ratio:.3f}")
    assert abs(curve_ratio / shell_ratio - 1.0) <= 0.10, (curve_ratio, shell_ratio)


def test_a_constant_map_bakes_the_fixed_coats_bytes_and_no_more_texture_memory(blender):
    _scene, _skin, fur = halves(blender, weight_right=0.5, weight_left=0.5, name="Even")
    s = fur.pelt
    for name in THICKNESS:
        p = getattr(s, name)
        p.mode, p.value = "FIXED", 0.0015 if name == "thickness_base" else 0.0004
    blender.addon.live.flush()
    fixed, fixed_bytes, fixed_count = texture_pixels(fur), s.texture_bytes, len(blender.addon.coat.owners.textures_of(fur))
    for name, (low, high) in zip(THICKNESS, ((0.001, 0.002), (0.0002, 0.0006))):
        p = getattr(s, name)
        p.map_low, p.map_high, p.vertex_group = low, high, "Even"
        p.mode = "SURFACE"
    blender.addon.live.flush()
    assert s.bake_error == "" and s.variant_levels == "" and len(s.variant_images) == 0 and s.variant_map == ""
    assert A.VARIANT not in evaluated(fur).attributes   # nor any geometry: the coat carries no map
    assert texture_pixels(fur).tobytes() == fixed.tobytes()
    assert (s.texture_bytes, len(blender.addon.coat.owners.textures_of(fur))) == (fixed_bytes, fixed_count)


def test_a_map_that_cannot_be_read_says_why_and_the_textures_stay(blender, tmp_path):
    import bpy
    _scene, skin, fur = halves(blender)
    s = fur.pelt
    before = texture_pixels(fur)
    p = s.thickness_base
    p.mode, p.vertex_group = "SURFACE", "Nowhere"
    blender.addon.live.flush()
    assert "no vertex group (or point float attribute) 'Nowhere'" in s.bake_error
    missing = bpy.data.images.new("Gone", 4, 4)
    missing.source, missing.filepath = "FILE", str(tmp_path / "gone.png")   # no such file: no pixels
    p.map_source, p.surface_map = "IMAGE", missing
    blender.addon.live.flush()
    assert "Surface Map image 'Gone' is not loaded" in s.bake_error
    stripes = bpy.data.images.new("Stripes", 8, 8)
    s.uv_map = "Elsewhere"
    p.surface_map = stripes
    blender.addon.live.flush()
    assert "has no UV map 'Elsewhere'" in s.bake_error
    assert texture_pixels(fur).tobytes() == before.tobytes() and len(s.variant_images) == 0 and s.variant_map == ""
    assert not [a.name for a in skin.data.attributes if a.name in A.SURFACE_MAPS]


def test_an_image_map_reads_through_the_uv_map_and_its_reading_goes_with_the_coat(blender):
    import bpy
    _scene, skin, fur = halves(blender)
    s = fur.pelt
    # white on the UV map's right half (u > 0.5): a UV sphere's u runs around it
    im = bpy.data.images.new("Half", 16, 4, float_buffer=True)
    rgba = np.ones((4, 16, 4), np.float32)
    rgba[:, :8, :3] = 0.0
    im.pixels.foreach_set(rgba.ravel())
    s.curl_turns.mode, s.curl_turns.value = "FIXED", 3.0   # (a radius curls nothing without turns)
    p = s.curl_radius
    p.map_low, p.map_high, p.map_source, p.surface_map = 0.0, 0.004, "IMAGE", im
    p.mode = "SURFACE"
    blender.addon.live.flush()
    assert s.bake_error == "" and s.variant_map == A.SURFACE_MAPS[0]
    reading = np.empty(len(skin.data.vertices), np.float32)
    skin.data.attributes[A.SURFACE_MAPS[0]].data.foreach_get("value", reading)
    assert 0.0 in reading and 1.0 in reading and len(json.loads(s.variant_levels)[0]) >= 2
    straight = np.concatenate([pixels(r.image) for r in s.shell_images])
    curly = np.concatenate([pixels(r.image) for r in s.variant_images][-len(s.shell_images) - 2:-2])   # the top level's shells
    assert np.abs(curly - straight).sum() > 0.5 * straight.sum()   # the curliest strands lie elsewhere in the slices
    # a map is data: an 8-bit colour image painted mid grey reads as the middle, not decoded from sRGB
    grey = bpy.data.images.new("Grey", 4, 4)
    grey.pixels.foreach_set(np.full(64, 0.5, np.float32))
    values = blender.addon.coat.variants.map_values(fur, "image:Grey")
    np.testing.assert_allclose(values, 0.5, atol=1.0 / 255)
    activate(fur)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    assert A.SURFACE_MAPS[0] not in skin.data.attributes and not [i.name for i in bpy.data.images if i.name.startswith("Pelt ")]


def test_a_preset_keeps_the_maps_name_and_a_glb_takes_each_faces_dominant_variant(blender, tmp_path):
    import bpy
    _scene, skin, fur = halves(blender)
    map_thickness(blender, fur)
    path = blender.addon.presets.write("Patchy", fur)
    saved = json.loads(open(path, encoding="utf-8").read())["Patchy"]
    assert saved["params"]["thickness_base"]["source"] == "group:Thick" and "map" not in saved["params"]["thickness_base"]
    # the glTF export: a material per shell and variant (glTF cannot blend them)
    from devtools.glb import read_glb
    activate(fur)
    assert bpy.ops.pelt.export_gltf(filepath=str(tmp_path / "patchy.glb")) == {"FINISHED"}
    js, _blob = read_glb(tmp_path / "patchy.glb")
    names = [m["name"] for m in js["materials"]]
    assert sum(n.endswith("Variant 1") for n in names) >= 8 and sum(n.endswith("Variant 0") for n in names) >= 8, names
    # Bake Fur to Mesh, export-ready: the same, each face its dominant variant
    activate(fur)
    assert bpy.ops.pelt.bake_to_mesh(export_ready=True) == {"FINISHED"}
    me = fur.data
    centres = np.empty(len(me.polygons) * 3, np.float32)
    me.polygons.foreach_get("center", centres)
    slots = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", slots)
    names = np.array([me.materials[i].name for i in slots])
    x = centres.reshape(-1, 3)[:, 0]
    assert all(n.endswith("Variant 1") for n in names[x > 0.3]) and not any(n.endswith("Variant 1") for n in names[x < -0.3])
    # the user's preset, applied to a new coat, reads the same group (of the new coat's surface)
    try:
        other = skin_sphere(16, 8)
        other.vertex_groups.new(name="Thick")
        activate(other)
        assert bpy.ops.pelt.add_fur(preset="bear", resolution=32) == {"FINISHED"}
        coat = blender.addon.coat.owners.coat_of(other)
        activate(coat)
        assert bpy.ops.pelt.preset_apply(filepath=path) == {"FINISHED"}
        blender.addon.live.flush()
        p = coat.pelt.thickness_base
        assert (p.mode, p.map_source, p.vertex_group, coat.pelt.bake_error) == ("SURFACE", "VERTEX_GROUP", "Thick", "")
    finally:
        os.remove(path)


def test_motion_and_stable_topology_keep_the_variants_blend(blender):
    from devtools.scenes import attribute
    scene, skin, fur = halves(blender)
    map_thickness(blender, fur)
    still = evaluated(fur)
    count, blend = len(still.vertices), attribute(still, A.VARIANT).copy()
    fur.pelt.stable_mode = "ALWAYS"
    fur.pelt.motion_droop = 0.5
    scene.frame_set(2)
    moved = evaluated(fur)
    assert len(moved.vertices) == count and A.VARIANT in moved.attributes
    np.testing.assert_array_equal(attribute(moved, A.VARIANT), blend)   # each vertex keeps its maps' values
    assert set(np.unique(blend[:, 0]).round(6)) >= {0.0, 1.0}


def test_a_mapped_tilts_variants_share_the_one_lean_the_coat_shears_its_shells_by(blender):
    _scene, _skin, fur = halves(blender, name="Tilt")
    s = fur.pelt
    p = s.tilt
    p.map_low, p.map_high, p.vertex_group = np.radians(10.0), np.radians(50.0), "Tilt"
    p.mode = "SURFACE"
    blender.addon.live.flush()
    V, VR = blender.furgen.variants, blender.addon.coat.variants
    params = blender.addon.coat.params.params_of(s)
    variant_plan = VR.stored_plan(s)
    sets = [V.variant_params(params, VR.axes(params), variant_plan, k) for k in range(variant_plan.count)]
    own = [np.linalg.norm(blender.furgen.place_strands(v, rng=s.seed).shear) for v in sets]
    assert s.bake_error == "" and variant_plan.count == 2
    assert s.lean == pytest.approx(np.linalg.norm(V.common_shear(sets, s.seed)), rel=1e-5) and own[0] < s.lean < own[1]


def test_a_rebake_rewrites_the_variants_images_in_place(blender):
    import bpy
    _scene, _skin, fur = halves(blender)
    map_thickness(blender, fur)
    images = [r.image for r in fur.pelt.variant_images]
    before = texture_pixels(fur)
    fur.pelt.seed = 7
    blender.addon.live.flush()
    assert [r.image for r in fur.pelt.variant_images] == images and not texture_pixels(fur).tobytes() == before.tobytes()
    assert not [im.name for im in bpy.data.images if ".00" in im.name]


@pytest.mark.render
def test_two_maps_make_a_grid_and_a_map_of_one_value_beside_one_that_varies_blends_along_the_other(blender):
    scene, skin, fur = halves(blender)
    z = positions(skin.data)[:, 2]
    skin.vertex_groups.new(name="Even").add([int(i) for i in range(len(z))], 0.5, "REPLACE")
    up = skin.vertex_groups.new(name="Up")
    up.add([int(i) for i in np.flatnonzero(z > 0)], 1.0, "REPLACE")
    s = fur.pelt
    map_thickness(blender, fur)                        # x > 0 thick
    s.curl_turns.map_low, s.curl_turns.map_high, s.curl_turns.vertex_group = 0.0, 3.0, "Up"
    s.curl_turns.mode = "SURFACE"
    s.curl_radius.mode, s.curl_radius.value = "FIXED", 0.003
    blender.addon.live.flush()
    assert s.bake_error == "" and json.loads(s.variant_levels) == [[0.0, 1.0], [0.0, 1.0]]
    assert len(s.variant_images) == 3 * (len(s.shell_images) + 2)
    # the curl map replaced by one of one value: two variants along the thickness, the curl at its middle
    s.curl_turns.vertex_group = "Even"
    blender.addon.live.flush()
    assert s.bake_error == "" and json.loads(s.variant_levels) == [[0.0, 1.0], [0.5]]
    assert len(s.variant_images) == len(s.shell_images) + 2
    profile = coverage_profile(scene, skin)   # the materials build and draw with an axis of one level
    assert profile[38:50].mean() >= 1.5 * profile[14:26].mean()
