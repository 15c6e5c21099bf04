"""The coat's light against a physical reference, and world light on the fur: under a sun and under an
HDRI's dominant light the sheen lies where Blender's own Principled Hair BSDF has its highlight and the
fur's colour matches it; a plain-colour world gives fill and no highlight."""

import math

import numpy as np
import pytest

from devtools import metrics
from devtools.scenes import (HDRI, against_principled, brightest_direction, front_stage, hdri_world, principled_reference,
                             render_image, skin_sphere, sphere_normals, world_lit_sphere)

pytestmark = pytest.mark.usefixtures("blender")

SIZE = 64


def lit_sphere(pelt, light="hdri", density=3000.0):
    """Issue 24's sphere with the bear coat (by default fewer hairs, so that its curves stay small), lit by the
    HDRI alone, one sun, or a plain world."""
    return world_lit_sphere(pelt, light, resolution=64, shells=16, auto_shells=False, density=density)


def sheen(scene, fur, engine, samples):
    fur.pelt.sheen_strength = 0.0
    off = render_image(scene, size=SIZE, samples=samples, engine=engine, linear=True)
    fur.pelt.sheen_strength = 0.6
    on = render_image(scene, size=SIZE, samples=samples, engine=engine, linear=True)
    return metrics.luminance(on[..., :3] - off[..., :3]), on


@pytest.mark.render
def test_fur_lit_from_behind_is_as_bright_as_principled_hair(blender):
    # A sun behind the sphere, 45 degrees up: what reaches the camera of its light has gone through the
    # strands (forward scattering), which a diffuse lobe about the skin gives only where the skin faces
    # the sun. Measured before the transmission lobe: 0.06 of the reference's colour
    scene, _skin, fur = lit_sphere(blender, "backlit", density=10000.0)
    on = render_image(scene, size=SIZE, samples=3, engine="EEVEE", linear=True)
    reference, _ = principled_reference(blender, scene, fur, SIZE, samples=32, segments=6)
    _apart, coat, ref = against_principled(on, metrics.luminance(on[..., :3]), reference, sphere_normals(scene, SIZE))
    ratio = float(metrics.luminance(coat) / metrics.luminance(ref))
    print(f"backlit: colour {ratio:.2f} of Principled Hair's")
    assert 0.8 <= ratio <= 1.2, ratio


@pytest.mark.render
@pytest.mark.parametrize("light", ["sun", "hdri"])
def test_the_coat_is_lit_where_principled_hair_has_its_highlight(blender, light):
    # The reference is physical: the same strands as curves, Blender's Principled Hair (Chiang) in
    # Cycles, coloured root to tip as the coat. Under a sun and under the HDRI alone the coat's sheen
    # sits within 30 degrees of the reference's highlight on the sphere, and the fur's mean linear
    # colour is within 20 % of the reference's (the HDRI's sun is behind the sphere: its light reaches
    # the camera through the strands, and the sky lights the fur from all round)
    scene, skin, fur = lit_sphere(blender, light, density=10000.0)   # sparser strands leave the reference's highlight to noise
    if light == "hdri":
        assert [n for n in fur.pelt.lights.nodes if n.label == "World light direction"]   # the HDRI's sun, fed like a lamp
    highlight, on = sheen(scene, fur, "EEVEE", samples=3)
    normals = sphere_normals(scene, SIZE)
    on_sphere = np.isfinite(normals).all(axis=-1) & (on[..., 3] > 0.5)
    lit = metrics.luminance(on[..., :3])[on_sphere].mean()
    # a sheen (with no light the two renders are the same: exactly 0). The HDRI's sun is behind the
    # sphere, where the highlight is weak, and the sky around it is not relit as sheen: 0.6 % of the fur
    assert highlight[on_sphere].mean() > 0.003 * lit, (highlight[on_sphere].mean(), lit)
    reference, _ = principled_reference(blender, scene, fur, SIZE, samples=32, segments=6)
    apart, coat, ref = against_principled(on, highlight, reference, normals)
    ratio = float(metrics.luminance(coat) / metrics.luminance(ref))
    print(f"{light}: sheen {highlight[on_sphere].mean():.4f} of fur {lit:.4f}; highlight {apart:.1f} degrees from "
          f"Principled Hair's; colour {ratio:.2f} of its")
    assert apart < 30.0, apart
    assert 0.8 <= ratio <= 1.2, ratio


@pytest.mark.render
def test_the_worlds_fill_does_not_brighten_the_sheen(blender):
    # The sheen goes in as a colour relit by all the light the fur takes, the world's too: divided by
    # the lamps' irradiance alone, a grey world (here about a third of the sun's light on a surface
    # facing it) relit it half as bright again, most where the sun grazes the skin
    import bpy
    scene, _skin, fur = lit_sphere(blender, "sun")
    alone, on = sheen(scene, fur, "EEVEE", samples=3)
    fur_px = on[..., 3] > 0.5
    for node in scene.world.node_tree.nodes:
        if node.bl_idname == "ShaderNodeBackground":
            node.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1.0)
    bpy.context.view_layer.update()
    filled, lit = sheen(scene, fur, "EEVEE", samples=3)
    assert metrics.luminance(lit[..., :3])[fur_px].mean() > 2 * metrics.luminance(on[..., :3])[fur_px].mean()   # the fill lights the fur
    ratio = float(filled[fur_px].sum() / alone[fur_px].sum())
    print(f"sheen with the grey world: {ratio:.2f} of the sun's alone")
    assert 0.85 <= ratio <= 1.15, ratio


@pytest.mark.render
def test_the_worlds_light_is_found_where_cycles_lights_a_matte_sphere(blender):
    # One bright spot in an environment image turned 90 degrees by a Mapping node: the light Pelt finds
    # (image mapping and turn) is where Cycles lights a matte sphere, not its mirror image
    import bpy
    from furgen.environment import texel_directions
    scene = front_stage()
    skin_sphere(32, 16, colour=(0.8, 0.8, 0.8))
    hdri_world(scene, HDRI, turn_degrees=90.0)
    wanted = np.array([0.5, -0.7, 0.5]) / np.linalg.norm([0.5, -0.7, 0.5])   # towards the light, in the world
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])        # the Mapping node's rotation
    dirs, _ = texel_directions(64, 128)
    pixels = np.zeros((64, 128, 4), np.float32)
    pixels[..., 3] = 1.0
    pixels[dirs @ (turn @ wanted) > math.cos(math.radians(8))] = (200.0, 200.0, 200.0, 1.0)   # seen at R d
    spot = bpy.data.images.new("Spot", 128, 64, float_buffer=True)
    spot.pixels.foreach_set(pixels.ravel())
    scene.world.node_tree.nodes["Environment Texture"].image = spot
    found = blender.shaders.world.lights(scene)
    assert len(found) == 1 and math.degrees(math.acos(np.clip(found[0][0] @ wanted, -1, 1))) < 3.0, found
    img = render_image(scene, size=SIZE, samples=16, engine="CYCLES", linear=True)
    normals = sphere_normals(scene, SIZE)
    lit = brightest_direction(np.where(np.isfinite(normals).all(axis=-1), metrics.luminance(img[..., :3]), 0.0), normals, 0.97)
    # the brightest pixels' mean normal leans towards the camera (about 20 degrees here); a mirrored or
    # wrongly turned image lights another side of the sphere, 60 degrees or more away
    assert math.degrees(math.acos(np.clip(lit @ wanted, -1, 1))) < 30.0, (lit, wanted)


@pytest.mark.render
def test_a_plain_world_lights_the_fur_and_gives_no_highlight(blender):
    scene, skin, fur = lit_sphere(blender, "plain")
    for node in scene.world.node_tree.nodes:
        if node.bl_idname == "ShaderNodeBackground":
            node.inputs["Color"].default_value = (0.3, 0.3, 0.3, 1.0)
    assert not [n for n in fur.pelt.lights.nodes if n.label == "World light direction"]
    highlight, on = sheen(scene, fur, "EEVEE", samples=1)
    fur_px = on[..., 3] > 0.5
    assert metrics.luminance(on[..., :3])[fur_px].mean() > 0.005      # fill light on the fur
    assert np.abs(highlight[fur_px]).max() < 1e-4                      # and no sheen at all


def test_the_sheen_follows_the_world_when_it_changes(blender):
    # no render: the lights group gains the world's light when an HDRI comes in, turns with the Mapping
    # node and loses it when the world is dimmed to nothing, through Blender's own update handler
    import bpy
    scene, skin, fur = lit_sphere(blender, "plain")

    def world_lights():
        return [tuple(round(i.default_value, 3) for i in n.inputs[:3]) for n in fur.pelt.lights.nodes
                if n.label == "World light direction"]

    assert world_lights() == []
    hdri_world(scene, HDRI, turn_degrees=0.0)
    bpy.context.view_layer.update()
    first = world_lights()
    assert len(first) >= 1
    scene.world.node_tree.nodes["Mapping"].inputs["Rotation"].default_value[2] = math.radians(90.0)
    bpy.context.view_layer.update()
    turned = world_lights()
    # the texture is looked up at R d, so its light turns by -90 degrees about Z
    assert turned[0] == pytest.approx((first[0][1], -first[0][0], first[0][2]), abs=0.01)
    scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    bpy.context.view_layer.update()
    assert world_lights() == []


def test_the_ambient_light_follows_the_world_when_it_changes(blender):
    # no render: the lights group's ambient irradiance (its nine polynomial terms' RGB, in the nodes)
    # is pi times a plain world's colour on every surface, follows its colour, turns with an HDRI's
    # Mapping node as its light does, and is gone with the world's strength
    import bpy
    from furgen.environment import irradiance
    scene, skin, fur = lit_sphere(blender, "plain")
    background = scene.world.node_tree.nodes["Background"]

    def ambient():
        nodes = fur.pelt.lights.nodes
        constant = [n for n in nodes if n.label == "Ambient constant"]
        if not constant:
            return None
        terms = [n for n in nodes if n.label == "Ambient term"]
        return [tuple(i.default_value for i in n.inputs[:3]) for n in constant + terms]

    background.inputs["Color"].default_value = (0.3, 0.2, 0.1, 1.0)
    background.inputs["Strength"].default_value = 2.0
    bpy.context.view_layer.update()
    assert ambient() == [pytest.approx((0.6 * math.pi, 0.4 * math.pi, 0.2 * math.pi), rel=1e-5)]
    hdri_world(scene, HDRI, turn_degrees=0.0)
    bpy.context.view_layer.update()
    shaders = blender.shaders.world
    _, still = shaders.light(scene)
    scene.world.node_tree.nodes["Mapping"].inputs["Rotation"].default_value[2] = math.radians(90.0)
    bpy.context.view_layer.update()
    _, turned = shaders.light(scene)
    # the texture is looked up at R d: the light once on a surface facing n is now on one facing R^T n
    n = np.array([[0.6, 0.0, 0.8], [0.0, -1.0, 0.0]])
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(irradiance(turned, n @ quarter), irradiance(still, n), rtol=1e-3)
    assert len(ambient()) > 1   # the city's light is not the same from every side
    scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    bpy.context.view_layer.update()
    assert ambient() is None
