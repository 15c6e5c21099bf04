"""Fur materials: node structure, light drivers, live parameters, Cycles, and what small renders show."""

import math

import numpy as np
import pytest

from helpers import activate, render_image, sphere

pytestmark = pytest.mark.usefixtures("blender")


def setup_scene(*, fins=True, shells=12, preset="bear", sheen_only=False, light_angle=-60.0):
    """A furry sphere seen from the front, lit by one sun rotated about the view axis."""
    import bpy
    for o in list(bpy.data.objects):
        if o.type in ("MESH", "LIGHT"):
            bpy.data.objects.remove(o)
    scene = bpy.context.scene
    cam = scene.camera
    cam.location = (0, -4.0, 0)
    cam.rotation_euler = (math.pi / 2, 0, 0)
    cam.data.lens = 50
    s = sphere(32, 16)
    bpy.ops.object.shade_smooth()
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.data.energy = 4.0
    aim(sun, light_angle)
    activate(s)
    bpy.ops.pelt.add_fur(preset=preset, resolution=64, shells=shells, auto_shells=False, fins=fins)
    fur = bpy.data.objects[f"{s.name} Fur"]
    scene.world.color = (0, 0, 0)
    if sheen_only:
        fur.pelt.root_color = fur.pelt.tip_color = (0, 0, 0)
        fur.pelt.sheen_strength = 3.0
        s.hide_render = True
    return scene, s, fur, sun


def aim(sun, angle_deg):
    """A sun in front of the sphere, a little above, swung by ``angle_deg`` about the vertical axis:
    its +Z axis (towards the light) is (0.94 sin a, -0.94 cos a, 0.34), screen right being +X."""
    sun.rotation_euler = (math.radians(70), 0, math.radians(angle_deg))


def brightest_x(img, frac=0.05):
    lum = img[..., :3].mean(-1)
    cut = np.quantile(lum, 1 - frac)
    ys, xs = np.nonzero(lum >= cut)
    return xs.mean()


def test_shell_material_structure(blender):
    import bpy
    scene, s, fur, sun = setup_scene(shells=8)
    mat = bpy.data.materials[f"Pelt {fur.name} Shells 0"]
    nodes = mat.node_tree.nodes
    kinds = {n.bl_idname for n in nodes}
    assert {"ShaderNodeAttribute", "ShaderNodeTexImage", "ShaderNodeGroup", "ShaderNodeOutputMaterial"} <= kinds
    attrs = {n.attribute_name for n in nodes if n.bl_idname == "ShaderNodeAttribute"}
    A = blender.shaders.attributes
    assert {A.HEIGHT, A.UV, A.TANGENT, A.BASE_NORMAL, A.DENSITY, A.SHELL_COUNT} <= attrs
    images = {n.image.name for n in nodes if n.bl_idname == "ShaderNodeTexImage"}
    assert images == {f"Pelt {fur.name} Shells 0", f"Pelt {fur.name} Color"}
    shading = nodes["Pelt Fur Shading"]
    out = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    assert out.inputs["Surface"].links[0].from_node == shading
    assert shading.inputs["Coverage"].is_linked and shading.inputs["Sheen"].links[0].from_node == nodes["Pelt Lights"]
    assert mat.surface_render_method == "DITHERED"
    # the fin material reads the fin strip and is marked as a fin
    fin = bpy.data.materials[f"Pelt {fur.name} Fin"]
    assert fin.node_tree.nodes["Pelt Fur Shading"].inputs["Is Fin"].default_value == 1.0
    assert any(n.bl_idname == "ShaderNodeTexImage" and n.image.name == f"Pelt {fur.name} Fin" for n in fin.node_tree.nodes)
    # images: slices four to an 8-bit image, the lookup texture float, all packed
    for im in bpy.data.images:
        if im.name.startswith("Pelt "):
            assert im.packed_file is not None and im.alpha_mode == "CHANNEL_PACKED"
    assert bpy.data.images[f"Pelt {fur.name} LUT"].is_float
    assert not bpy.data.images[f"Pelt {fur.name} Shells 0"].is_float
    fin_rows = blender.furgen.fin_height_texels(blender.furgen.PRESETS["bear"].replace(resolution=64))
    assert fur.pelt.texture_bytes == 2 * 64 * 64 * 4 + 64 * 64 * 4 + fin_rows * 64 * 4 + 64 * 64 * 16


def test_lights_group_has_one_term_per_light_with_simple_drivers():
    import bpy
    scene, s, fur, sun = setup_scene(shells=4)
    group = bpy.data.node_groups[f"Pelt Lights {fur.name}"]

    def luts():
        return sum(1 for n in group.nodes if n.bl_idname == "ShaderNodeTexImage")

    assert luts() == 1
    drivers = group.animation_data.drivers
    assert len(drivers) == 7 and all(d.driver.is_simple_expression and d.driver.is_valid for d in drivers)
    paths = {v.targets[0].data_path for d in drivers for v in d.driver.variables}
    assert {"matrix_world[2][0]", "data.color[0]", "data.energy", "hide_render"} <= paths
    # adding and removing lights is picked up (a depsgraph handler; the saved file needs none)
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    scene.collection.objects.link(lamp)
    bpy.context.view_layer.update()
    assert luts() == 2
    assert any(v.targets[0].data_path == "matrix_world[3][1]" for d in group.animation_data.drivers for v in d.driver.variables)
    bpy.data.objects.remove(lamp)
    bpy.context.view_layer.update()
    assert luts() == 1


def test_drivers_follow_the_light_after_reload_without_scripts(tmp_path):
    import bpy
    scene, s, fur, sun = setup_scene(shells=4)
    path = str(tmp_path / "f.blend")
    group_name = f"Pelt Lights {fur.name}"
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)
    sun = bpy.data.objects["Sun"]
    group = bpy.data.node_groups[group_name]
    direction = next(n for n in group.nodes if n.label.endswith("direction"))
    for angle in (-60, 45):
        aim(sun, angle)
        bpy.context.view_layer.update()
        z_axis = np.array(sun.matrix_world.col[2][:3])
        np.testing.assert_allclose([direction.inputs[i].default_value for i in range(3)], z_axis, atol=1e-5)


def test_parameters_update_without_rebake():
    import bpy
    scene, s, fur, sun = setup_scene(shells=8)
    image = bpy.data.images[f"Pelt {fur.name} Shells 0"]
    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    fur.pelt.root_color = (1.0, 0.0, 0.0)
    fur.pelt.fin_fade_angle = 0.5
    for name in fur["pelt_materials"]:
        node = bpy.data.materials[name].node_tree.nodes["Pelt Fur Shading"]
        assert tuple(node.inputs["Root Color"].default_value)[:3] == (1.0, 0.0, 0.0)
        assert node.inputs["Fin Fade Angle"].default_value == pytest.approx(0.5)
    after = np.empty_like(pixels)
    bpy.data.images[f"Pelt {fur.name} Shells 0"].pixels.foreach_get(after)
    assert bpy.data.images[f"Pelt {fur.name} Shells 0"] == image and np.array_equal(after, pixels)
    lut = bpy.data.images[f"Pelt {fur.name} LUT"]
    g_before = np.empty(len(lut.pixels), np.float32)
    lut.pixels.foreach_get(g_before)
    fur.pelt.shininess = 500.0
    g_after = np.empty_like(g_before)
    lut.pixels.foreach_get(g_after)
    assert g_after[1::4].sum() < g_before[1::4].sum()   # narrower lobe


def test_cycles_gets_enough_transparent_bounces():
    import bpy
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.transparent_max_bounces = 8
    s = sphere(8, 4)
    activate(s)
    bpy.ops.pelt.add_fur(preset="velvet", resolution=32, shells=40, auto_shells=False)
    assert scene.cycles.transparent_max_bounces >= 48
    bpy.data.objects["Sphere Fur"].pelt.shells = 100   # live changes keep it in step
    assert scene.cycles.transparent_max_bounces >= 108


@pytest.mark.render
def test_sheen_follows_the_sun():
    scene, s, fur, sun = setup_scene(sheen_only=True, shells=12, fins=False)
    xs = []
    for angle in (-70, 70):
        aim(sun, angle)
        img = render_image(scene, size=64, samples=4)
        assert img[..., :3].max() > 0.05   # the sheen alone lights the fur
        xs.append(brightest_x(img))
    assert xs[1] > xs[0] + 6


@pytest.mark.render
def test_higher_shininess_narrows_the_highlight():
    scene, s, fur, sun = setup_scene(sheen_only=True, shells=12, fins=False, light_angle=-40)
    widths = []
    for shininess in (4.0, 40.0, 400.0):
        fur.pelt.shininess = shininess
        lum = render_image(scene, size=64, samples=4)[..., :3].mean(-1)
        widths.append(int((lum > 0.5 * lum.max()).sum()))
    assert widths[0] > widths[1] > widths[2], widths


@pytest.mark.render
def test_fins_add_coverage_beyond_the_silhouette_at_grazing_view():
    scene, s, fur, sun = setup_scene(fins=True, shells=12)
    scene.render.film_transparent = True
    fur.pelt.height = 0.2
    fur.hide_render = True
    base = render_image(scene, size=96, samples=4)[..., 3] > 0.5
    fur.hide_render = False
    covered = {}
    for fins in (True, False):
        fur.pelt.fins = fins
        alpha = render_image(scene, size=96, samples=4)[..., 3]
        covered[fins] = float(alpha[~base].sum())
    assert covered[True] > 1.3 * covered[False] > 0


def test_rebuild_updates_images_in_place_and_bakes_lower_detail():
    import bpy
    scene, s, fur, sun = setup_scene(shells=8)
    activate(fur)
    before = {im.name: im.as_pointer() for im in bpy.data.images if im.name.startswith("Pelt ")}
    fur.pelt.texture_lod = 1
    assert bpy.ops.pelt.rebuild() == {"FINISHED"}
    after = {im.name: im.as_pointer() for im in bpy.data.images if im.name.startswith("Pelt ")}
    assert after == before   # the same datablocks, rewritten
    assert tuple(bpy.data.images[f"Pelt {fur.name} Shells 0"].size) == (32, 32)   # mip level 1 of 64^2
    assert tuple(bpy.data.images[f"Pelt {fur.name} Fin"].size)[0] == 32


@pytest.mark.render
def test_cycles_renders_the_same_materials():
    scene, s, fur, sun = setup_scene(shells=12)
    scene.render.film_transparent = True
    fur.pelt.height = 0.2
    fur.hide_render = True
    base = render_image(scene, size=48, samples=8, engine="CYCLES")[..., 3] > 0.5
    fur.hide_render = False
    img = render_image(scene, size=48, samples=8, engine="CYCLES")
    assert scene.cycles.transparent_max_bounces >= 12 + 8
    assert img[..., 3][~base].sum() > 10          # fur beyond the bare silhouette
    lum = img[..., :3].mean(-1)[base]
    assert lum.mean() > 0.01 and np.isfinite(img).all()   # lit, not the black of too few bounces
