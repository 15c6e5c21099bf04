"""The coat in a real game engine: Pelt's glTF in three.js's stock GLTFLoader and with engines/three/pelt.js,
rendered in headless Chromium, against EEVEE's render of the live coat; Khronos' validator on the exports.
These tests need node, the npm packages of engines/three and Debian's chromium (scripts/engine_setup.sh,
run by the README's test command): without them they fail, never skip."""

import math

import numpy as np
import pytest

from devtools import engine as E
from devtools import metrics
from devtools.scenes import activate, brightest_direction, render_image, skin_sphere, sphere_normals

from test_export import furry_sphere

pytestmark = [pytest.mark.usefixtures("blender"), pytest.mark.render]

SIZE = 96


def export(pelt, fur, path, fins):
    import bpy
    return pelt.addon.coat.baking.export_gltf(bpy.context, fur, str(path), fins=fins)


def three(scene, glb, **job):
    """One render per job of ``glb`` with the scene's camera and suns, a dim rim light and a fill (the
    module's shaders meet two directional lights and a hemisphere light); [(RGBA, info)]."""
    rim = {"type": "directional", "direction": [-0.5, 0.2, -1.0], "color": [1, 1, 1], "intensity": 0.5}
    base = dict(glb=str(glb), size=SIZE, camera=E.camera(scene), lights=E.lights(scene, fill=0.5) + [rim], module=False)
    jobs = job.pop("jobs", [{}])
    out = E.render([dict(base, **job, **j) for j in jobs])
    for _img, info in out:
        assert info["errors"] == [], info["errors"]
    return out


def body(alpha):
    """The opaque body, away from the fringe: where a render and its 5-pixel neighbourhood are opaque."""
    return (alpha > 0.99) & (metrics.box_blur(alpha, 5) > 0.99)


def high_pass_energy(lum, mask):
    """Mean squared difference from a 3-pixel box blur, over ``mask``: the grid a card pattern draws."""
    return float(((lum - metrics.box_blur(lum, 3)) ** 2)[mask].mean())


@pytest.mark.parametrize("case", ["1 shell", "64 shells", "fins off", "half masked", "no UVs"])
def test_the_exports_pass_khronos_validator(blender, tmp_path, case):
    # The default export and the one with fins, of the extremes of issue 15 (the demo bear has its own test)
    import bpy
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
    skin = bpy.context.object
    kw = dict(preset="bear", shells=4, auto_shells=False, resolution=32)
    if case == "1 shell":
        kw["shells"] = 1
    elif case == "64 shells":
        kw["shells"] = 64
    elif case == "fins off":
        kw["fins"] = False
    elif case == "no UVs":
        skin.data.uv_layers.remove(skin.data.uv_layers[0])
    elif case == "half masked":
        skin.vertex_groups.new(name="half").add([v.index for v in skin.data.vertices if v.co.x > 0], 1.0, "REPLACE")
    activate(skin)
    assert bpy.ops.pelt.add_fur(**kw) == {"FINISHED"}
    fur = blender.addon.coat.owners.coat_of(skin)
    if case == "half masked":
        fur.pelt.density_mask = "half"
    paths = [tmp_path / "default.glb", tmp_path / "fins.glb"]
    assert not export(blender, fur, paths[0], fins=False)["fins"]
    assert export(blender, fur, paths[1], fins=case != "fins off")["fins"] == (case != "fins off")
    for report in E.validate(*paths):
        assert report["errors"] == 0 and report["warnings"] == 0, report


def test_the_demo_bears_export_passes_khronos_validator(blender, tmp_path):
    from devtools.scenes import demo_bear
    scene, bear, fur, _demo = demo_bear(blender, "--resolution", "128")
    export(blender, fur, tmp_path / "bear.glb", fins=True)
    report, = E.validate(tmp_path / "bear.glb")
    assert report["errors"] == 0 and report["warnings"] == 0, report


def test_a_stock_importer_shows_the_default_export_as_fur_without_cards(blender, tmp_path):
    # three.js's GLTFLoader with no code of ours: the default export against the same coat's shells
    # alone (the export with fins, its fin node hidden), and the fins shown as a stock importer would
    scene, skin, fur = furry_sphere(shells=16)
    export(blender, fur, tmp_path / "coat.glb", fins=False)
    export(blender, fur, tmp_path / "fins.glb", fins=True)
    (default, info), = three(scene, tmp_path / "coat.glb")
    (alone, _), (cards, _) = three(scene, tmp_path / "fins.glb", jobs=[{"hide": [f"{fur.name} Fins"]}, {}])
    inside = body(alone[..., 3])
    assert inside.mean() > 0.2
    lum = {k: metrics.luminance(v[..., :3]) for k, v in (("default", default), ("alone", alone), ("cards", cards))}
    energy = {k: high_pass_energy(v, inside) for k, v in lum.items()}

    def brightness_change(k):
        return abs(lum[k][inside].mean() / lum["alone"][inside].mean() - 1.0)

    assert brightness_change("default") <= 0.05
    assert energy["default"] <= 1.5 * energy["alone"]
    # the check can fail: fins in the stock view draw their grid of cards
    assert energy["cards"] > 1.5 * energy["alone"] or brightness_change("cards") > 0.05, energy
    assert info["calls"] > 0


def test_the_module_draws_the_live_coats_silhouette_and_fins_raise_its_fringe(blender, tmp_path):
    # pelt.js on the export with fins, against EEVEE's live coat from the same camera, alpha only
    # (transparent background in both): the silhouette, the see-through coverage, and the fringe
    # outside the skin, which the fins must bring closer to the live coat's than the shells alone
    scene, skin, fur = furry_sphere(shells=16)
    # 6 samples: at 8, EEVEE on the software renderer took 106-118 s on this coat, against 18 s at 7
    # (a stall, not the samples' own work: a plain material renders all 8 in 2 s), and 6 give the
    # gates' figures within 2 % of 4 samples' (IoU 0.98, see-through ratio 1.00, fringe 0.86)
    live = render_image(scene, size=SIZE, samples=6, shadows=False)[..., 3]
    fur.hide_render = True
    bare = render_image(scene, size=SIZE, samples=1, shadows=False)[..., 3] > 0.5
    fur.hide_render = False
    export(blender, fur, tmp_path / "coat.glb", fins=True)
    (module, info), (no_fins, _), (stock, _) = three(scene, tmp_path / "coat.glb", jobs=[
        {"module": True}, {"module": True, "options": {"fins": False}}, {"hide": [f"{fur.name} Fins"]}])
    assert info["patched"] == {"shells": 16, "fins": 1, "lut": True}
    alpha = module[..., 3]
    assert metrics.iou(alpha > 0.5, live > 0.5) >= 0.9
    see_through = (live > 0.02) & (live < 0.9)
    assert see_through.sum() > 100
    assert alpha[see_through].mean() == pytest.approx(live[see_through].mean(), rel=0.30)
    out = ~bare

    def fringe(a):
        return metrics.iou((a > 0.1) & out, (live > 0.1) & out)

    assert fringe(alpha) > fringe(no_fins[..., 3]) + 0.1
    assert fringe(alpha) > fringe(stock[..., 3]) + 0.1   # what the stock view loses at the silhouette
    # and the fins fade where the skin faces the viewer: no cards over the body (as in the stock test)
    inside = body(no_fins[..., 3])
    lum, plain = metrics.luminance(module[..., :3]), metrics.luminance(no_fins[..., :3])
    assert lum[inside].mean() == pytest.approx(plain[inside].mean(), rel=0.05)
    assert high_pass_energy(lum, inside) <= 1.5 * high_pass_energy(plain, inside)


def test_the_modules_fades_and_chord_weight_follow_the_live_coat_where_the_skin_curves(blender, tmp_path):
    # A sphere squashed to 0.45 of its height: seen from the side, its outline curves tightly at the
    # left and right (fin chord weight about 0.6) and gently at the top and bottom (about 1.4). Outside
    # the skin, against EEVEE's live coat: the fins alone cover as the live fins do in both regions,
    # and the shells alone as the live shells, faded by angle (without the fade they cover 27 % more)
    import bpy
    from devtools.scenes import fins_only
    scene, skin, fur = furry_sphere(shells=16)
    co = np.empty(len(skin.data.vertices) * 3, np.float32)
    skin.data.vertices.foreach_get("co", co)
    co[2::3] *= 0.45
    skin.data.vertices.foreach_set("co", co)
    skin.data.update()
    bpy.context.view_layer.update()
    fur.hide_render = True
    outside = render_image(scene, size=SIZE, samples=1, shadows=False)[..., 3] <= 0.5
    fur.hide_render = False
    export(blender, fur, tmp_path / "coat.glb", fins=True)
    (fins, _), (shells, _) = three(scene, tmp_path / "coat.glb", jobs=[
        {"module": True, "only": "fins"}, {"module": True, "options": {"fins": False}}])
    fur.pelt.fins = False
    live_shells = render_image(scene, size=SIZE, samples=8, shadows=False)[..., 3]
    fur.pelt.fins = True
    fins_only(blender, fur)
    live_fins = render_image(scene, size=SIZE, samples=8, shadows=False)[..., 3]
    y, x = np.mgrid[0:SIZE, 0:SIZE] - (SIZE - 1) / 2
    sides, ends = outside & (np.abs(x) > 2.2 * np.abs(y)), outside & (np.abs(y) > 0.3 * np.abs(x))
    assert sides.sum() > 500 and ends.sum() > 500
    for region in (sides, ends):
        assert fins[..., 3][region].mean() == pytest.approx(live_fins[region].mean(), rel=0.06)
    assert shells[..., 3][outside].mean() == pytest.approx(live_shells[outside].mean(), rel=0.15)


# One EEVEE sample for the sheen's direction: the second costs about 10 s on the software renderer (a
# stall, not the sample's own work), and the blurred brightest direction moved by 2.5 degrees at most
# against 4 samples (3.7 and 7.9 degrees from the module's, against 3.6 and 10.4). The light through the
# strands keeps 4: its backlit mean moved by 14 % at one sample
SHEEN_SAMPLES = 1


def test_the_modules_sheen_follows_the_light_as_eevees_does(blender, tmp_path):
    # A sun at two azimuths: the brightest sheen on the sphere (Sheen strength on minus off, both
    # engines) lies within 20 degrees of EEVEE's, and EEVEE's moves by more than that between them
    scene, skin, fur = furry_sphere(shells=16)
    sun = next(o for o in scene.objects if o.type == "LIGHT")
    normals = sphere_normals(scene, SIZE)
    directions = []
    for azimuth in (-60.0, 40.0):
        sun.rotation_euler = (math.radians(55.0), 0.0, math.radians(azimuth))
        scene.view_layers[0].update()
        fur.pelt.sheen_strength = 0.0
        flat = render_image(scene, size=SIZE, samples=SHEEN_SAMPLES, linear=True, shadows=False)
        fur.pelt.sheen_strength = 0.6
        shiny = render_image(scene, size=SIZE, samples=SHEEN_SAMPLES, linear=True, shadows=False)
        eevee = metrics.luminance(shiny[..., :3] - flat[..., :3])
        path = tmp_path / f"coat_{azimuth:+.0f}.glb"
        export(blender, fur, path, fins=True)
        (on, _), (off, _) = three(scene, path, lights=E.lights(scene), jobs=[
            {"module": True}, {"module": True, "options": {"sheenScale": 0.0}}])
        engine = metrics.luminance(_linear(on[..., :3]) - _linear(off[..., :3]))
        fur_pixels = (shiny[..., 3] > 0.5) & (on[..., 3] > 0.5)
        ours = brightest_direction(np.where(fur_pixels, metrics.box_blur(engine, 3), 0.0), normals, 0.9)
        theirs = brightest_direction(np.where(fur_pixels, metrics.box_blur(eevee, 3), 0.0), normals, 0.9)
        assert math.degrees(math.acos(np.clip(ours @ theirs, -1, 1))) <= 20.0
        directions.append(theirs)
    assert math.degrees(math.acos(np.clip(directions[0] @ directions[1], -1, 1))) > 20.0


def _linear(srgb):
    return np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)


def test_the_modules_light_through_the_strands_and_ambient_light_follow_eevees(blender, tmp_path):
    # The fur lit by a sun behind the sphere, and by a uniform ambient light alone, each over the same
    # engine's fur lit by the sun in front (which cancels what the engines do differently anyway): the
    # module's within 30 % of EEVEE's live coat (measured 0.99 and 0.89). Without the two terms the
    # module's backlit fur had 0.11 of its front-lit light, EEVEE's 1.27
    import bpy
    from devtools.scenes import black_world
    scene, _skin, fur = furry_sphere(shells=16)
    black_world(scene)
    sun = next(o for o in scene.objects if o.type == "LIGHT")
    path = tmp_path / "coat.glb"
    export(blender, fur, path, fins=True)
    radiance = 0.3   # the uniform world's; three's hemisphere light of pi times it gives the same irradiance
    cases = {"front": None, "behind": (math.radians(-45.0), 0.0, 0.0), "ambient": "world"}
    eevee, lights = {}, {}
    for name, how in cases.items():
        if how == "world":
            sun.hide_render = True
            for node in scene.world.node_tree.nodes:
                if node.bl_idname == "ShaderNodeBackground":
                    node.inputs["Color"].default_value = (radiance, radiance, radiance, 1.0)
            lights[name] = [{"type": "hemisphere", "sky": [1, 1, 1], "ground": [1, 1, 1], "intensity": math.pi * radiance}]
        else:
            if how is not None:
                sun.rotation_euler = how
            lights[name] = E.lights(scene)
        bpy.context.view_layer.update()
        eevee[name] = render_image(scene, size=SIZE, samples=4, linear=True, shadows=False)
    rendered = three(scene, path, jobs=[{"module": True, "lights": lights[name]} for name in cases])
    module = {name: _linear(img[..., :3]) for name, (img, _) in zip(cases, rendered)}
    fur_px = {name: (eevee[name][..., 3] > 0.5) & (img[..., 3] > 0.5) for name, (img, _) in zip(cases, rendered)}

    def mean(images, name):
        return float(metrics.luminance(images[name][..., :3])[fur_px[name]].mean())

    for name in ("behind", "ambient"):
        ours, theirs = mean(module, name) / mean(module, "front"), mean(eevee, name) / mean(eevee, "front")
        print(f"{name} over front: module {ours:.3f}, EEVEE {theirs:.3f}")
        assert 0.7 <= ours / theirs <= 1.3, (name, ours, theirs)
