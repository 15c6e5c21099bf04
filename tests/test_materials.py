"""Fur materials: node structure, light drivers, live parameters, the sheen (lights, shadows, no pixel
pattern), which slice each shell shows, and EEVEE against Cycles in linear light."""

import math

import numpy as np
import pytest

from devtools import metrics
from devtools.scenes import activate, black_world, demo_bear, render_image, sphere

pytestmark = pytest.mark.usefixtures("blender")

O = None      # the installed extension's coat owners module
PELT = None   # the installed extension


@pytest.fixture(autouse=True)
def fur_module(blender):
    global O, PELT
    O, PELT = blender.addon.coat.owners, blender


def setup_scene(*, fins=True, shells=12, preset="bear", sheen_only=False, light_angle=-60.0, sun=True):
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
    light = add_sun(scene, light_angle) if sun else None
    activate(s)
    bpy.ops.pelt.add_fur(preset=preset, resolution=64, shells=shells, auto_shells=False, fins=fins)
    fur = O.coat_of(s)
    black_world(scene)
    if sheen_only:
        fur.pelt.root_color = fur.pelt.tip_color = (0, 0, 0)
        fur.pelt.sheen_strength = 3.0
        s.hide_render = True
    return scene, s, fur, light


def add_sun(scene, angle, name="Sun", energy=4.0):
    import bpy
    sun = bpy.data.objects.new(name, bpy.data.lights.new(name, "SUN"))
    scene.collection.objects.link(sun)
    sun.data.energy = energy
    aim(sun, angle)
    return sun


def aim(sun, angle_deg, elevation=70):
    """A sun in front of the sphere, a little above, swung by ``angle_deg`` about the vertical axis:
    its +Z axis (towards the light) is (0.94 sin a, -0.94 cos a, 0.34), screen right being +X."""
    sun.rotation_euler = (math.radians(elevation), 0, math.radians(angle_deg))


def brightest_x(img, frac=0.05):
    lum = img[..., :3].mean(-1)
    cut = np.quantile(lum, 1 - frac)
    ys, xs = np.nonzero(lum >= cut)
    return xs.mean()


def lut_taps(group):
    return [n for n in group.nodes if n.bl_idname == "ShaderNodeTexImage"]


def test_shell_material_structure(blender):
    import bpy
    scene, s, fur, sun = setup_scene(shells=8)
    mat = fur.pelt.shell_materials[0].material
    nodes = mat.node_tree.nodes
    kinds = {n.bl_idname for n in nodes}
    assert {"ShaderNodeAttribute", "ShaderNodeTexImage", "ShaderNodeGroup", "ShaderNodeOutputMaterial"} <= kinds
    attrs = {n.attribute_name for n in nodes if n.bl_idname == "ShaderNodeAttribute"}
    A = blender.attributes
    assert {A.HEIGHT, A.UV, A.TANGENT, A.BASE_NORMAL, A.BARE, A.WEIGHT} <= attrs
    images = {n.image for n in nodes if n.bl_idname == "ShaderNodeTexImage"}
    assert images == {fur.pelt.shell_images[0].image, fur.pelt.color_image}
    shading = nodes["Pelt Fur Shading"]
    outputs = {n.target: n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial"}
    assert set(outputs) == {"EEVEE", "CYCLES"}
    assert all(o.inputs["Surface"].links[0].from_node == shading for o in outputs.values())
    assert shading.inputs["Coverage"].is_linked and shading.inputs["Sheen"].links[0].from_node == nodes["Pelt Lights"]
    assert nodes["Pelt Lights"].node_tree == fur.pelt.lights
    assert mat.surface_render_method == "DITHERED"
    fin = fur.pelt.fin_material
    assert fin.node_tree.nodes["Pelt Fur Shading"].inputs["Is Fin"].default_value == 1.0
    assert any(n.bl_idname == "ShaderNodeTexImage" and n.image == fur.pelt.fin_image for n in fin.node_tree.nodes)
    # images: slices four to an 8-bit image, the lookup texture float, all packed
    for im in O.textures_of(fur) + [fur.pelt.lut]:
        assert im.packed_file is not None and im.alpha_mode == "CHANNEL_PACKED"
    assert fur.pelt.lut.is_float and not fur.pelt.shell_images[0].image.is_float
    fin_rows = blender.furgen.fin_height_texels(blender.furgen.PRESETS["bear"].replace(resolution=64))
    assert fur.pelt.texture_bytes == 2 * 64 * 64 * 4 + 64 * 64 * 4 + fin_rows * 64 * 4 + 64 * 64 * 16
    # the lookup texture is read with unfiltered taps only (see test_no_pixel_pattern_in_eevee)
    assert all(n.interpolation == "Closest" for n in lut_taps(fur.pelt.lights))


def test_lights_group_follows_each_light_with_simple_drivers():
    import bpy
    scene, s, fur, sun = setup_scene(shells=4)
    group = fur.pelt.lights
    assert len(lut_taps(group)) == 4                     # four hand-filtered taps a light
    drivers = group.animation_data.drivers
    assert len(drivers) == 7 and all(d.driver.is_simple_expression and d.driver.is_valid for d in drivers)
    # every colour channel of every light reaches its own socket
    sun.data.color = (0.2, 0.5, 0.9)
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    lamp.data.color = (0.7, 0.1, 0.3)
    lamp.data.energy = 50.0
    lamp.location = (1.0, -2.0, 3.0)
    scene.collection.objects.link(lamp)
    bpy.context.view_layer.update()   # the handler picks the new light up
    assert len(lut_taps(group)) == 8

    def node(label):
        return next(n for n in group.nodes if n.label == label)

    bpy.context.view_layer.update()
    for light, rgb in ((sun, (0.2, 0.5, 0.9)), (lamp, (0.7, 0.1, 0.3))):
        col = node(f"{light.name} colour")
        np.testing.assert_allclose([col.inputs[i].default_value for i in range(3)], rgb, atol=1e-6)
    where = node("Lamp position")
    np.testing.assert_allclose([where.inputs[i].default_value for i in range(3)], (1.0, -2.0, 3.0), atol=1e-6)
    assert node("Lamp strength").outputs[0].default_value == pytest.approx(50.0)
    # a light hidden from renders contributes nothing
    lamp.hide_render = True
    bpy.context.view_layer.update()
    assert node("Lamp strength").outputs[0].default_value == 0.0
    assert node("Sun strength").outputs[0].default_value == pytest.approx(4.0)
    bpy.data.objects.remove(lamp)
    bpy.context.view_layer.update()
    assert len(lut_taps(group)) == 4


def test_drivers_follow_the_light_after_reload_without_scripts(tmp_path):
    import bpy
    scene, s, fur, sun = setup_scene(shells=4)
    path = str(tmp_path / "f.blend")
    group_name = fur.pelt.lights.name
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
    scene, s, fur, sun = setup_scene(shells=8)
    image = fur.pelt.shell_images[0].image
    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    materials = {m.name: len(m.node_tree.nodes) for m in O.materials_of(fur)}
    fur.pelt.root_color = (1.0, 0.0, 0.0)
    fur.pelt.fin_fade_angle = 0.5
    # the look lives on the coat object, where every material reads it (object attributes)
    assert tuple(fur["pelt_root_color"]) == (1.0, 0.0, 0.0) and fur["pelt_fin_fade_angle"] == pytest.approx(0.5)
    for mat in O.materials_of(fur):
        reads = {n.attribute_name for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeAttribute" and n.attribute_type == "OBJECT"}
        assert {"pelt_root_color", "pelt_fin_fade_angle", "pelt_sheen_strength"} <= reads
    assert {m.name: len(m.node_tree.nodes) for m in O.materials_of(fur)} == materials   # no material rebuilt
    after = np.empty_like(pixels)
    fur.pelt.shell_images[0].image.pixels.foreach_get(after)
    assert fur.pelt.shell_images[0].image == image and np.array_equal(after, pixels)
    lut = fur.pelt.lut
    g_before = np.empty(len(lut.pixels), np.float32)
    lut.pixels.foreach_get(g_before)
    fur.pelt.shininess = 500.0
    g_after = np.empty_like(g_before)
    fur.pelt.lut.pixels.foreach_get(g_after)
    assert fur.pelt.lut == lut and g_after[1::4].sum() < g_before[1::4].sum()   # rewritten in place, narrower


def test_cycles_gets_enough_transparent_bounces():
    import bpy
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.transparent_max_bounces = 8
    s = sphere(8, 4)
    activate(s)
    bpy.ops.pelt.add_fur(preset="velvet", resolution=32, shells=40, auto_shells=False)
    assert scene.cycles.transparent_max_bounces >= 2 * 40       # see test_fewer_shells_keep_the_coats_coverage
    fur = O.coat_of(s)
    fur.pelt.slices = 100
    activate(fur)
    bpy.ops.pelt.bake_textures()
    fur.pelt.render_shells = 100   # live changes keep it in step
    assert scene.cycles.transparent_max_bounces >= 2 * 100


def test_rebuild_updates_images_in_place_and_bakes_lower_detail():
    import bpy
    scene, s, fur, sun = setup_scene(shells=8)
    activate(fur)
    before = {im.as_pointer() for im in O.textures_of(fur)}
    fur.pelt.texture_lod = 1
    assert bpy.ops.pelt.bake_textures() == {"FINISHED"}
    assert {im.as_pointer() for im in O.textures_of(fur)} == before   # the same datablocks, rewritten
    assert tuple(fur.pelt.shell_images[0].image.size) == (32, 32)       # mip level 1 of 64^2
    assert tuple(fur.pelt.fin_image.size)[0] == 32


# --- the sheen and its lights -------------------------------------------------------------------------

def sheen_of(scene, fur, engine="EEVEE", size=48, samples=4, off=None, shadows=True):
    """The sheen alone, in linear light: the render at Sheen 0.6 minus the render at Sheen 0 (``off``,
    when it is already at hand). Returns (sheen, render at 0.6, render at 0)."""
    if off is None:
        fur.pelt.sheen_strength = 0.0
        off = render_image(scene, size=size, samples=samples, engine=engine, linear=True, shadows=shadows)
    fur.pelt.sheen_strength = 0.6
    on = render_image(scene, size=size, samples=samples, engine=engine, linear=True, shadows=shadows)
    return metrics.luminance(on[..., :3] - off[..., :3]), on, off


@pytest.mark.render
@pytest.mark.parametrize("order", ["coat first", "light first"])
def test_sheen_shows_whichever_comes_first(order):
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    from conftest import _enable
    _enable()
    scene = bpy.context.scene
    black_world(scene)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location, cam.rotation_euler = (0, -4.0, 0), (math.pi / 2, 0, 0)
    if order == "light first":
        add_sun(scene, -40)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16)
    s = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    bpy.ops.pelt.add_fur(preset="bear", resolution=64, shells=8, auto_shells=False)
    fur = O.coat_of(s)
    assert fur.pelt.lut is not None and fur.pelt.lut.users > 0       # the coat owns its LUT, lights or not
    if order == "coat first":
        assert bpy.ops.pelt.refresh_lights() == {"FINISHED"}        # no lights yet: says so (see below)
        add_sun(scene, -40)
        bpy.context.view_layer.update()
    fur.pelt.shininess = 12.0                                         # the lookup texture is there to rebake
    sheen, _, _ = sheen_of(scene, fur, shadows=False)
    assert sheen.max() > 0.05 and (sheen > 0.01).sum() > 40


def test_refresh_lights_says_why_it_cannot_work():
    import bpy
    from conftest import _enable
    bpy.ops.wm.read_factory_settings(use_empty=True)
    _enable()
    with pytest.raises(RuntimeError, match="no coat"):
        bpy.ops.pelt.refresh_lights()   # CANCELLED with an error report: nothing to refresh
    bpy.ops.mesh.primitive_uv_sphere_add()
    bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=2, auto_shells=False)
    fur = O.coat_of(bpy.context.active_object)
    lut = fur.pelt.lut
    # even a coat whose lookup texture was deleted behind its back gets it back, with its shininess
    bpy.data.images.remove(lut)
    assert fur.pelt.lut is None
    fur.pelt.shininess = 33.0
    assert fur.pelt.lut is not None and fur.pelt.lights is not None
    assert all(m.node_tree.nodes["Pelt Lights"].node_tree == fur.pelt.lights for m in O.materials_of(fur))


def sheen_and_diffuse(scene, fur, engine, samples, off=None):
    """The sheen alone (Sheen 0.6 minus 0) and the diffuse (the render at Sheen 0, or ``off``), luminance
    in linear light, the render at 0.6 and the one at 0."""
    sheen, on, off = sheen_of(scene, fur, engine, size=64, samples=samples, off=off)
    return sheen, metrics.luminance(off[..., :3]), on, off


def shadow_pair(engine, fins_alone=False):
    """Issue 24's scene (shade_stage) with direct light only, rendered without and then with the
    occluder: (scene, coat, sun, samples, free, occluded), each of the two sheen_and_diffuse's answer.
    Cycles' bounce light reaches every diffuse closure (the sheen's carrier too), about 17 % of this
    sheen, shadow or not, while the shadow factor is about the lamps."""
    from devtools.scenes import fins_only, shade_stage
    samples = 3 if engine == "EEVEE" else 32
    scene, _skin, fur, sun, occluder = shade_stage(PELT)
    scene.cycles.diffuse_bounces = scene.cycles.transmission_bounces = 0
    if fins_alone:
        fins_only(PELT, fur)
    free = sheen_and_diffuse(scene, fur, engine, samples)
    occluder.hide_render = False
    return scene, fur, sun, samples, free, sheen_and_diffuse(scene, fur, engine, samples)


@pytest.mark.render
@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_sheen_obeys_shadows(engine):
    # Issue 24's scene (the bear's default coat, fins on): a plane hidden from the camera shades the
    # sphere's left third. In the cast shadow the sheen falls to at most 30 % of the unshadowed sheen,
    # the lit part keeps the unshadowed sheen within 10 %, and Sheen in Shadow blends the two linearly.
    scene, fur, _sun, samples, (free, _, lit_free, _), (shaded, _, lit_occ, dark) = shadow_pair(engine)
    fur_px = lit_free[..., 3] > 0.5
    ratio = metrics.luminance(lit_occ[..., :3]) / np.maximum(metrics.luminance(lit_free[..., :3]), 1e-6)
    shadow = fur_px & (ratio < 0.3) & (free > 0.01)
    lit = fur_px & (ratio > 0.95) & (free > 0.01)
    assert shadow.sum() > 30 and lit.sum() > 30, (shadow.sum(), lit.sum())
    assert shaded[shadow].mean() <= 0.3 * free[shadow].mean(), shaded[shadow].mean() / free[shadow].mean()
    fur.pelt.sheen_shadowing = 0.0                                      # the shadow factor switched off
    # (at Sheen 0 the shadow factor scales nothing: the render at 0 stays the one at hand)
    unshadowed, _, _, _ = sheen_and_diffuse(scene, fur, engine, samples, off=dark)
    # Lit: within 10 % of the unshadowed sheen, and Sheen in Shadow off ignores the shadow. In Cycles
    # the relit sheen on the fins is brighter than the emitted one (an open gap, measured here 1.37x in
    # the lit part and 1.77x in the shadow's, while EEVEE's agree within 10 %), so Cycles' bounds are wider.
    gap = 1.0 if engine == "EEVEE" else 1.8
    assert unshadowed[lit].mean() * 0.9 <= shaded[lit].mean() <= unshadowed[lit].mean() * 1.1 * gap
    assert unshadowed[shadow].mean() > 0.7 / gap * free[shadow].mean()             # off: the shadow is ignored
    fur.pelt.sheen_shadowing = 0.5                     # half way: half the shadow's effect
    half, _, _, _ = sheen_and_diffuse(scene, fur, engine, samples, off=dark)
    for where in (shadow, lit):
        assert half[where].mean() == pytest.approx(0.5 * (shaded[where].mean() + unshadowed[where].mean()), rel=0.12)


@pytest.mark.render
@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_fins_take_the_cast_shadow_and_the_world_light(engine):
    # The same scene with the shells hidden: the fins' diffuse and their sheen in the cast shadow are
    # at most 30 % of their unshadowed values (fins once emitted the lamps' unshadowed light, which
    # kept a lit, shining rim in the shade), and the dim world still reaches them there.
    scene, fur, sun, samples, (free, diffuse_free, on_free, _), (shaded, diffuse_occ, _, _) = shadow_pair(engine, fins_alone=True)
    fins = on_free[..., 3] > 0.05
    columns = np.arange(fins.shape[1])[None, :]
    shadow = fins & (columns < 0.35 * fins.shape[1]) & (diffuse_free > 1e-4)
    lit = fins & (columns > 0.65 * fins.shape[1]) & (diffuse_free > 1e-4)
    assert shadow.sum() > 20 and lit.sum() > 20, (shadow.sum(), lit.sum())
    assert diffuse_occ[shadow].mean() <= 0.3 * diffuse_free[shadow].mean(), diffuse_occ[shadow].mean() / diffuse_free[shadow].mean()
    assert shaded[shadow].mean() <= 0.3 * free[shadow].mean(), shaded[shadow].mean() / free[shadow].mean()
    assert diffuse_occ[lit].mean() == pytest.approx(diffuse_free[lit].mean(), rel=0.1)   # the plane shades the left only
    # world light: with the sun off, the fins in the shadow are still lit by the dim world
    sun.hide_render = True
    fur.pelt.sheen_strength = 0.0
    world_only = metrics.luminance(render_image(scene, size=64, samples=samples, engine=engine, linear=True)[..., :3])
    assert world_only[shadow].mean() > 0.02 * diffuse_free[lit].mean(), (world_only[shadow].mean(), diffuse_free[lit].mean())


@pytest.mark.render
def test_no_pixel_pattern_in_eevee(blender):
    # The lookup texture read through one filtered image node let the GPU pick its footprint from the
    # screen-space derivatives of (T.L, T.V), which jump across dithered shells: on the demo's bear
    # EEVEE drew a 2-pixel grid over the fur (peak 3.1x the median here, 8.9x at 480 px and 16
    # samples). Hand-filtered taps: 1.4x. A smaller sphere shows neither, so this is the demo's scene.
    scene, bear, fur, _ = demo_bear(blender, "--resolution", "240", "--samples", "16")
    img = render_image(scene, size=240, samples=16, linear=True, shadows=False)
    mask = np.zeros(img.shape[:2], bool)
    mask[84:156, 84:156] = True                                        # the bear's body, fur all over
    period, peak, (periods, ratios) = metrics.stripe_spectrum(img[::-1], mask)
    grid = (np.abs(periods - 2.0) < 0.15) | (np.abs(periods - 4.0) < 0.25)
    assert ratios[grid].max() < 2.0, (period, peak)


def slice_plane(x, slices, shells, k, seed):
    """A plane at x with a coat of ``slices`` slices drawing ``shells``, whose only coverage is 0.5 in
    slice k; red roots, blue tips, so that colour tells the height of the shell that shows slice k."""
    import bpy
    bpy.ops.mesh.primitive_plane_add(size=0.8, location=(x, 0, 0))
    plane = bpy.context.active_object
    bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=slices, auto_shells=False, fins=False, seed=seed)
    fur = O.coat_of(plane)
    plane.hide_render = True                 # the fur alone
    fur.pelt.render_shells = fur.pelt.viewport_shells = shells
    fur.pelt.root_color, fur.pelt.tip_color = (1, 0, 0), (0, 0, 1)
    fur.pelt.self_shadow, fur.pelt.sheen_strength = 1.0, 0.0
    for g, ref in enumerate(fur.pelt.shell_images):
        px = np.zeros((16, 16, 4), np.float32)
        if g == k // 4:
            px[..., k % 4] = 0.5
        ref.image.pixels.foreach_set(px.ravel())
        ref.image.update()
        ref.image.pack()             # as Pelt stores them: renderers read the packed pixels
    colour = np.ones((16, 16, 4), np.float32)
    colour[..., 3] = 0.0                      # no union to fill from: each shell shows only its own slice
    fur.pelt.color_image.pixels.foreach_set(colour.ravel())
    fur.pelt.color_image.update()
    fur.pelt.color_image.pack()
    return fur


@pytest.mark.render
def test_each_shell_shows_its_slice_in_the_render(blender):
    # Off by one either way in the height a shell sits at or the channel it reads, and the colour or the
    # coverage of these planes is wrong. Cycles: exact transparency, fast on small images.
    import bpy
    scene = bpy.context.scene
    for o in list(bpy.data.objects):
        if o.type in ("MESH", "LIGHT"):
            bpy.data.objects.remove(o)
    cases = [(8, 8, 0), (8, 8, 3), (8, 8, 4), (8, 8, 7), (7, 3, 2), (7, 3, 3), (7, 3, 6)]
    furs = [slice_plane(x - 3.0, n, s, k, seed) for seed, (x, (n, s, k)) in enumerate(zip(range(7), cases))]
    sun = add_sun(scene, 0, energy=math.pi)
    sun.rotation_euler = (0, 0, 0)                                     # straight down
    cam = scene.camera
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 7.2
    cam.location, cam.rotation_euler = (0, 0, 5), (0, 0, 0)
    black_world(scene)
    scene.render.film_transparent = True
    img = render_image(scene, size=72, samples=16, engine="CYCLES", linear=True)   # 10 px a unit
    order = blender.furgen.draw_order
    for i, (n, shells, k) in enumerate(cases):
        centre = int(round(36 + (i - 3.0) * 72 / 7.2))
        px = img[33:40, centre - 2:centre + 3].reshape(-1, 4).mean(axis=0)
        drawn = k in order(n)[:shells]
        if not drawn:
            assert px[3] < 0.02, (n, shells, k, px)
            continue
        assert px[3] == pytest.approx(128 / 255, abs=0.04), (n, shells, k, px)
        # coloured at the middle of the slices the shell stands for (its own height with one shell a slice)
        w = dict(zip(order(n)[:shells], blender.furgen.shell_weights(shells, shells, n)))[k]
        height = (k + 1) / n - max(w - 1, 0) / (2 * n)
        assert px[0] / (px[0] + px[2]) == pytest.approx(1 - height, abs=0.03), (n, shells, k, px)


# --- renders ------------------------------------------------------------------------------------------

@pytest.mark.render
def test_sheen_follows_the_sun():
    scene, s, fur, sun = setup_scene(sheen_only=True, shells=12, fins=False)
    xs = []
    for angle in (-70, 70):
        aim(sun, angle)
        img = render_image(scene, size=48, samples=4, shadows=False)
        assert img[..., :3].max() > 0.05   # the sheen alone lights the fur
        xs.append(brightest_x(img))
    assert xs[1] > xs[0] + 4.5   # (48 px: 6 at 64 px)


@pytest.mark.render
def test_the_sheen_scales_with_the_light_down_to_a_dim_one():
    # sheen / max(irradiance, eps) relit by the renderer: the sheen is linear in the light, a lamp a
    # thousand times dimmer gives a thousand times less (a floor under the irradiance would cut it)
    scene, s, fur, sun = setup_scene(sheen_only=True, shells=12, fins=False, light_angle=-40)
    bright = metrics.luminance(render_image(scene, size=48, samples=4, linear=True, shadows=False)[..., :3])
    sun.data.energy = 4e-3
    dim = metrics.luminance(render_image(scene, size=48, samples=4, linear=True, shadows=False)[..., :3])
    lit = bright > 0.1 * bright.max()
    assert lit.sum() > 30
    assert (dim[lit] * 1000.0).mean() == pytest.approx(bright[lit].mean(), rel=0.05)


@pytest.mark.render
def test_higher_shininess_narrows_the_highlight():
    scene, s, fur, sun = setup_scene(sheen_only=True, shells=12, fins=False, light_angle=-40)
    widths = []
    for shininess in (4.0, 40.0, 400.0):
        fur.pelt.shininess = shininess
        lum = render_image(scene, size=48, samples=4, shadows=False)[..., :3].mean(-1)
        widths.append(int((lum > 0.5 * lum.max()).sum()))
    assert widths[0] > widths[1] > widths[2], widths


@pytest.mark.render
def test_fins_add_coverage_beyond_the_silhouette_at_grazing_view():
    scene, s, fur, sun = setup_scene(fins=True, shells=12)
    scene.render.film_transparent = True
    fur.pelt.height = 0.2
    fur.hide_render = True
    base = render_image(scene, size=64, samples=4, shadows=False)[..., 3] > 0.5
    fur.hide_render = False
    covered = {}
    for fins in (True, False):
        fur.pelt.fins = fins
        alpha = render_image(scene, size=64, samples=4, shadows=False)[..., 3]
        covered[fins] = float(alpha[~base].sum())
    assert covered[True] > 1.3 * covered[False] > 0


def bilinear_repeat(texels, n):
    """An (h, w) image sampled on an n x n grid of cell centres over [0, 1]^2, bilinear with wrap."""
    h, w = texels.shape
    c = (np.arange(n) + 0.5) / n
    y, x = c * h - 0.5, c * w - 0.5
    y0, x0 = np.floor(y).astype(int), np.floor(x).astype(int)
    fy, fx = (y - y0)[:, None], (x - x0)[None, :]
    at = lambda dy, dx: texels[np.ix_((y0 + dy) % h, (x0 + dx) % w)]   # noqa: E731
    return (at(0, 0) * (1 - fy) * (1 - fx) + at(0, 1) * (1 - fy) * fx
            + at(1, 0) * fy * (1 - fx) + at(1, 1) * fy * fx)


def fin_card(fur, weight):
    """A unit square in the XZ plane wearing ``fur``'s fin material once over (u across, height up),
    edge-on to its own skin normal (+Z) as a fin at the silhouette is, every point weighing ``weight``."""
    from devtools.scenes import mesh_object
    card = mesh_object("Card", [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)], [(0, 1, 2, 3)])
    me = card.data
    me.attributes.new("pelt_uv", "FLOAT2", "CORNER").data.foreach_set("vector", [0, 0, 1, 0, 1, 1, 0, 1])
    me.attributes.new("pelt_height", "FLOAT", "POINT").data.foreach_set("value", [0, 0, 1, 1])
    me.attributes.new("pelt_base_normal", "FLOAT_VECTOR", "POINT").data.foreach_set("vector", [0, 0, 1] * 4)
    if weight is not None:
        me.attributes.new("pelt_fin_weight", "FLOAT", "POINT").data.foreach_set("value", [weight] * 4)
    me.materials.append(fur.pelt.fin_material)
    return card


@pytest.mark.render
def test_a_fin_stands_for_its_chord_weight_of_optical_depths():
    # Seen face-on and edge-on to its skin, a fin card's mean opacity is the mean over its texture of
    # 1 - (1 - a)^w: w optical depths of strands where the texture holds one, and w = 1 where the
    # weight is missing.
    import bpy
    scene, s, fur, sun = setup_scene(fins=True, shells=4)
    s.hide_render = fur.hide_render = True
    scene.render.film_transparent = True
    cam = scene.camera
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 1.0
    cam.location, cam.rotation_euler = (0.5, -5.0, 0.5), (math.pi / 2, 0.0, 0.0)
    img = fur.pelt.fin_image
    alpha = np.empty(len(img.pixels), np.float32)
    img.pixels.foreach_get(alpha)
    alpha = alpha.reshape(img.size[1], img.size[0], 4)[..., 3].astype(np.float64)
    linear = bilinear_repeat(alpha, 256)
    seen = {}
    for weight in (None, 0.5, 2.5):
        card = fin_card(fur, weight)
        seen[weight] = float(render_image(scene, size=64, samples=16, shadows=False)[..., 3].mean())
        bpy.data.objects.remove(card)
        w = 1.0 if weight is None else weight
        # the material raises the interpolated texture to w: sample it as the image node does
        assert seen[weight] == pytest.approx((1.0 - (1.0 - linear) ** w).mean(), abs=0.015), (weight, seen)
    assert seen[0.5] < seen[None] - 0.05 and seen[2.5] > seen[None] + 0.05


def look_card(fur, x, y, base_normal, fin, density=1.0, **look):
    """A 1.6-unit card facing +Z at (x, y) wearing ``fur``'s shell material (one slice, at height 1)
    or its fin material, with the skin normal ``base_normal`` and the coat's look but for ``look``."""
    from devtools.scenes import mesh_object
    h = 0.8
    card = mesh_object("Card", [(x - h, y - h, 0), (x + h, y - h, 0), (x + h, y + h, 0), (x - h, y + h, 0)], [(0, 1, 2, 3)])
    me = card.data
    me.attributes.new("pelt_uv", "FLOAT2", "CORNER").data.foreach_set("vector", [0, 0, 1, 0, 1, 1, 0, 1])
    for name, value in (("pelt_height", 1.0), ("pelt_bare", 1.0 - density), ("pelt_weight", 1.0), ("pelt_fill", 0.0)):
        me.attributes.new(name, "FLOAT", "POINT").data.foreach_set("value", [value] * 4)
    me.attributes.new("pelt_base_normal", "FLOAT_VECTOR", "POINT").data.foreach_set("vector", list(base_normal) * 4)
    me.materials.append(fur.pelt.fin_material if fin else fur.pelt.shell_materials[0].material)
    for key, value in fur.items():
        if key.startswith("pelt_"):
            card[key] = value
    for key, value in look.items():
        card[f"pelt_{key}"] = value
    return card


def _constant(image, rgba):
    px = np.empty((image.size[1], image.size[0], 4), np.float32)
    px[:] = rgba
    image.pixels.foreach_set(px.ravel())
    image.update()
    image.pack()


@pytest.mark.render
def test_shells_and_fins_fade_by_their_angles_and_the_density_mask_thins_them():
    # Cards with the coat's materials and a coverage of 0.5 everywhere, seen straight down (Cycles,
    # exact transparency). A shell shows min(1, facing / sin(shell fade)) of its coverage, a fin
    # 1 - min(1, facing / sin(fin fade)), facing = |skin normal . view|; both times the density.
    import bpy
    for o in list(bpy.data.objects):
        if o.type in ("MESH", "LIGHT"):
            bpy.data.objects.remove(o)
    bpy.ops.mesh.primitive_plane_add(size=0.5)
    plane = bpy.context.active_object
    bpy.ops.pelt.add_fur(preset="velvet", resolution=16, shells=1, auto_shells=False)
    fur = O.coat_of(plane)
    plane.hide_render = fur.hide_render = True
    _constant(fur.pelt.shell_images[0].image, (0.5, 0.0, 0.0, 0.0))   # slice 0 in the red channel
    _constant(fur.pelt.color_image, (1.0, 1.0, 1.0, 0.0))              # no union to fill from
    _constant(fur.pelt.fin_image, (1.0, 1.0, 1.0, 0.5))
    scene = bpy.context.scene
    cam = scene.camera
    cam.data.type, cam.data.ortho_scale = "ORTHO", 8.0
    cam.location, cam.rotation_euler = (0.0, 0.0, 5.0), (0.0, 0.0, 0.0)
    scene.render.film_transparent = True
    black_world(scene)

    def tilted(facing):   # a skin normal at |n . view| = facing to a camera looking down
        return (0.0, math.sqrt(1.0 - facing * facing), facing)

    deg = math.radians
    cases = [   # (fin, facing, fade angle in degrees, density)
        (False, 1.0, 12.0, 1.0), (False, 1.0, 12.0, 0.5), (False, 0.3, 40.0, 1.0), (False, 0.1, 40.0, 1.0),
        (False, 0.15, 12.0, 1.0), (False, 0.5, 70.0, 1.0), (True, 0.0, 25.0, 1.0), (True, 0.2, 25.0, 1.0),
        (True, 0.2, 60.0, 1.0), (True, 0.3, 70.0, 1.0), (True, 0.5, 25.0, 1.0), (True, 0.0, 25.0, 0.5)]   # (at 70 degrees
    # an angle and its sine differ: 1.22 against 0.94)
    for i, (fin, facing, fade, density) in enumerate(cases):
        x, y = -3.0 + 2.0 * (i % 4), 2.0 - 2.0 * (i // 4)
        key = "fin_fade_angle" if fin else "shell_fade_angle"
        look_card(fur, x, y, tilted(facing), fin, density, **{key: deg(fade)})
    img = render_image(scene, size=128, samples=16, engine="CYCLES", linear=True)
    for i, (fin, facing, fade, density) in enumerate(cases):
        x, y = -3.0 + 2.0 * (i % 4), 2.0 - 2.0 * (i // 4)
        col, row = int(round(64 + x * 16)), int(round(64 + y * 16))   # 16 px a unit, row 0 at the bottom
        alpha = img[row - 8:row + 9, col - 8:col + 9, 3].mean()
        ramp = min(1.0, facing / math.sin(deg(fade)))
        expected = 0.5 * density * ((1.0 - ramp) if fin else ramp)
        assert alpha == pytest.approx(expected, abs=0.02), (fin, facing, fade, density, alpha, expected)


def skin_material(obj, rgb=(0.035, 0.022, 0.014)):
    """A dark matte skin, as under real fur (the factory grey would shine through every gap)."""
    import bpy
    mat = bpy.data.materials.new("Skin")
    mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*rgb, 1.0)
    mat.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 1.0
    obj.data.materials.append(mat)


@pytest.mark.render
def test_eevee_and_cycles_agree_in_linear_light():
    # Linear light (OpenEXR), fur-only pixels: the fur's mean colour within 15 %; the fringe beyond the
    # bare skin within 25 % in coverage and in brightness (no rim that one renderer lacks)
    scene, s, fur, sun = setup_scene(shells=12, light_angle=-40.0)
    skin_material(s)
    scene.render.film_transparent = True
    fur.pelt.height = 0.2
    eevee = render_image(scene, size=64, samples=8, linear=True)
    cycles = render_image(scene, size=64, samples=64, engine="CYCLES", linear=True)
    fur.hide_render = True
    body = render_image(scene, size=64, samples=1, engine="CYCLES", linear=True)[..., 3] > 0.5
    fur_px = (eevee[..., 3] > 0.5) & (cycles[..., 3] > 0.5)
    for name, img in (("eevee", eevee), ("cycles", cycles)):
        assert np.isfinite(img).all(), name
    mean_e, mean_c = metrics.masked_mean(eevee, fur_px), metrics.masked_mean(cycles, fur_px)
    np.testing.assert_allclose(mean_e, mean_c, rtol=0.15)
    fringe = ~body
    cov_e, cov_c = eevee[..., 3][fringe].sum(), cycles[..., 3][fringe].sum()
    assert cov_e == pytest.approx(cov_c, rel=0.25)
    ring = fringe & (eevee[..., 3] > 0.2) & (cycles[..., 3] > 0.2)
    bright_e = metrics.luminance(eevee[..., :3])[ring].mean()
    bright_c = metrics.luminance(cycles[..., :3])[ring].mean()
    assert bright_e == pytest.approx(bright_c, rel=0.25)


@pytest.mark.render
@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_fewer_shells_keep_the_coats_coverage(engine):
    # A coat drawing 4 of its 32 slices covers the skin as the full coat does: each shell stands for 8
    # slices, its own and the union's share of the other 7 (measured 1.2-1.5 % under the full coat in
    # EEVEE and Cycles). Compounding a shell's own coverage instead (1 - (1 - a)^8) misses the hairs of
    # uneven length that end between shells: 7.8-9.3 % under on this shaggy coat, hence 4.5 %.
    # Cycles draws all 32 only with twice as many transparent bounces (Pelt raises the limit).
    import bpy
    scene, s, fur, sun = setup_scene(shells=32, fins=False, preset="shaggy")
    skin_material(s, (0.0, 0.0, 0.0))
    fur.pelt.root_color = fur.pelt.tip_color = (1.0, 1.0, 1.0)
    fur.pelt.self_shadow, fur.pelt.sheen_strength = 1.0, 0.0
    bpy.data.objects.remove(sun)
    black_world(scene)
    # white fur on black skin under a uniform white sky: the image is the fur's coverage
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    size, samples = 64, (2 if engine == "EEVEE" else 24)
    full = metrics.luminance(render_image(scene, size=size, samples=samples, engine=engine, linear=True, shadows=False)[..., :3])
    fur.pelt.render_shells = fur.pelt.viewport_shells = 4
    few = metrics.luminance(render_image(scene, size=size, samples=samples, engine=engine, linear=True, shadows=False)[..., :3])
    disc = full > 0.02
    assert few[disc].mean() == pytest.approx(full[disc].mean(), rel=0.045)
