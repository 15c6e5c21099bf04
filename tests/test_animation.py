"""A coat that animates cleanly: motion blur that follows the skin in EEVEE and Cycles, and no shell
popping when the shell count a frame needs changes."""

import math

import numpy as np
import pytest

from devtools import metrics
from devtools.scenes import activate, bare_stage, one_bone_rig, render_image, sphere

pytestmark = pytest.mark.usefixtures("blender")

O = SH = SY = None   # the installed extension's coat modules, bound per test


@pytest.fixture(autouse=True)
def fur_module(blender):
    global O, SH, SY
    O, SH, SY = blender.addon.coat.owners, blender.addon.coat.shot, blender.addon.coat.sync


def lit_scene():
    return bare_stage()[0]


def rigged_sphere(scene):
    """A sphere deformed (not moved) by a bone that swings it sideways and towards the camera between
    frames 1 and 2, and a static cube beside it, where nothing moves."""
    import bpy
    s = sphere(24, 12)
    bpy.ops.object.shade_smooth()
    pb = one_bone_rig(scene, s)
    for frame, x, y in ((1, -0.5, 0.0), (2, 0.5, -1.5)):   # bone space: y runs along the bone (world z)
        pb.location = (x, 0.0, y)
        pb.keyframe_insert("location", frame=frame)
    bpy.ops.mesh.primitive_cube_add(size=0.6, location=(2.0, 0.0, -1.8))
    cam = scene.camera
    cam.location, cam.rotation_euler = (0, -6, 0), (math.pi / 2, 0, 0)
    scene.frame_start, scene.frame_end = 1, 2
    activate(s)
    return s


@pytest.mark.render
@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_motion_blur_follows_the_skin(engine):
    # The surface deforms and comes closer during the shutter, so an adaptive coat would change its
    # shell count between the blur's time steps and the renderer would drop its deformation blur.
    import bpy
    scene = lit_scene()
    s = rigged_sphere(scene)
    bpy.ops.pelt.add_fur(preset="bear", resolution=64, shells=32, auto_shells=True)
    fur = O.coat_of(s)
    fur.pelt.pixels_per_shell = 0.3          # a count that changes a lot with distance
    fur.pelt.root_color = fur.pelt.tip_color = (0.8, 0.8, 0.8)   # as bright as the factory-grey skin
    fur.pelt.self_shadow, fur.pelt.sheen_strength = 1.0, 0.0
    scene.frame_set(1)
    scene.render.motion_blur_shutter = 1.0
    samples = 8 if engine == "EEVEE" else 16

    def pair():
        scene.render.use_motion_blur = False
        sharp = render_image(scene, size=64, samples=samples, engine=engine, linear=True, shadows=False)
        scene.render.use_motion_blur = True
        blurred = render_image(scene, size=64, samples=samples, engine=engine, linear=True, shadows=False)
        return metrics.luminance(np.abs(blurred[..., :3] - sharp[..., :3]))

    coat = pair()
    fur.hide_render = True
    skin = pair()
    moving = skin > 0.02
    assert moving.sum() > 60
    assert coat[moving].mean() > 0.5 * skin[moving].mean(), (coat[moving].mean(), skin[moving].mean())
    # where nothing moves (the cube, the background: 4 pixels or more from anything the skin's blur
    # touched, where the fur's fringe cannot reach) both renders match their sharp selves
    near = moving.copy()
    for _ in range(4):
        near = near | np.roll(near, 1, 0) | np.roll(near, -1, 0) | np.roll(near, 1, 1) | np.roll(near, -1, 1)
    still = ~near
    assert still.sum() > 1000
    assert coat[still].mean() < 0.005 and skin[still].mean() < 0.005


FRAMES = 6


def dolly_scene(auto):
    """A furry sphere the camera slowly approaches over 6 frames (the wanted count rises from about
    6 to 12 shells), either with Auto shells or with the final count fixed."""
    import bpy
    scene = lit_scene()
    s = sphere(24, 12)
    bpy.ops.object.shade_smooth()
    cam = scene.camera
    cam.rotation_euler = (math.pi / 2, 0, 0)
    for frame, d in ((1, 7.0), (FRAMES, 4.0)):
        cam.location = (0, -d, 0)
        cam.keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = 1, FRAMES
    activate(s)
    bpy.ops.pelt.add_fur(preset="bear", resolution=64, shells=32, auto_shells=auto)
    fur = O.coat_of(s)
    fur.pelt.pixels_per_shell = 0.3
    if not auto:
        fur.pelt.render_shells = fur.pelt.viewport_shells = 12
    scene.render.film_transparent = True
    return scene, fur


def tile_steps(scene):
    frames = []
    for f in range(1, FRAMES + 1):
        scene.frame_set(f)
        frames.append(render_image(scene, size=64, samples=3, linear=True, shadows=False))
    mask = np.all([fr[..., 3] > 0.5 for fr in frames], axis=0)
    return metrics.tile_changes(frames, mask, tile=8)


@pytest.mark.render
def test_no_shell_pops_as_the_count_changes():
    # Per-tile frame-to-frame change inside the fur mask: the Auto coat (shells fading in as the count
    # rises) changes no more from frame to frame than a coat of fixed count under the same motion.
    scene, fur = dolly_scene(auto=True)
    assert fur.pelt.stable_shells >= 10
    auto = tile_steps(scene)
    scene, fur = dolly_scene(auto=False)
    fixed = tile_steps(scene)
    assert auto.max() <= 1.5 * fixed.max() + 0.005, (auto.max(), fixed.max())
    assert np.quantile(auto, 0.99) <= 1.5 * np.quantile(fixed, 0.99) + 0.003


def test_the_hair_direction_turns_with_the_head(blender):
    # the demo's head turn (70 degrees about the neck): on the head, the lighting tangent (what the
    # highlight is computed from) and the base normal turn with the skin, as a rigid rotation would
    # turn them; a direction fixed in object space would stay 70 degrees behind
    from devtools.scenes import attribute, demo_bear, evaluated, positions
    scene, bear, fur, _ = demo_bear(blender, "--frames", "12")
    fur.pelt.lean = 0.6   # a combed coat (the bear's own strands stand nearly straight: tangent = normal)
    SY.geometry(fur)
    fur.pelt.stable_mode = "ALWAYS"   # one topology on both frames: vertex i is the same hair point
    SH.scan_shot(scene, [fur])

    def state(frame):
        scene.frame_set(frame)
        me = evaluated(fur)
        return (positions(me).copy(), attribute(me, "pelt_tangent").copy(), attribute(me, "pelt_base_normal").copy(),
                attribute(me, "pelt_height").copy())

    p1, t1, n1, h = state(1)
    p2, t2, n2, _ = state(12)
    assert len(p1) == len(p2)
    assert np.median(np.sum(t1 * n1, axis=1)) < 0.9   # the tangent leans off the normal along the comb
    head = (p1[:, 2] > 1.8) & (h == 0.0)   # skin-level points of the head, where the head bone's weight is 1
    assert head.sum() > 100
    a, b = p1[head] - p1[head].mean(0), p2[head] - p2[head].mean(0)   # the head's own rotation (Kabsch)
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(u @ vt))
    rot = (u @ np.diag([1.0, 1.0, d]) @ vt).T
    turned = math.degrees(math.acos(np.clip((np.trace(rot) - 1) / 2, -1, 1)))
    assert 60.0 < turned < 80.0
    for before, after in ((t1, t2), (n1, n2)):
        expected = before[head] @ rot.T
        err = np.degrees(np.arccos(np.clip(np.sum(expected * after[head], 1) /
                                           (np.linalg.norm(expected, axis=1) * np.linalg.norm(after[head], axis=1)), -1, 1)))
        assert np.median(err) < 2.0 and np.percentile(err, 95) < 6.0, (np.median(err), np.percentile(err, 95))
