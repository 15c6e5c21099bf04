"""Colour from the surface (Colour Source): the fur takes the surface's image or colour attribute as its
root colour, read at each skin point, in EEVEE and in Cycles."""

import numpy as np
import pytest

from devtools.scenes import activate, bare_stage, render_image, skin_sphere

pytestmark = pytest.mark.usefixtures("blender")

SIZE = 80
COLOURS = np.array([(0.45, 0.08, 0.03), (0.04, 0.12, 0.45)], np.float32)   # linear: a red and a blue


def checker_image(cells=4, texels=64, name="Checker"):
    """A float image of ``cells`` x ``cells`` squares of the two COLOURS, and one of the same squares'
    indices (R = (index + 0.5) / cells^2), for reading which square a pixel shows."""
    import bpy
    y, x = np.mgrid[0:texels, 0:texels] * cells // texels
    which = (x + y) % 2
    images = []
    for label, rgb in ((name, COLOURS[which]), (f"{name} Index", np.repeat(((y * cells + x + 0.5) / cells**2)[..., None], 3, axis=2))):
        im = bpy.data.images.new(label, texels, texels, float_buffer=True)
        im.colorspace_settings.name = "Non-Color"   # the numbers as they are, in every reader
        im.pixels.foreach_set(np.concatenate([rgb, np.ones((texels, texels, 1))], axis=2).astype(np.float32).ravel())
        im.update()
        im.pack()
        images.append(im)
    return images


def emission_of(skin, image):
    """The skin shows ``image`` through its UVs, unlit and unfiltered (a render reads it back exactly)."""
    mat = skin.data.materials[0]
    tree = mat.node_tree
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, "Closest"
    emit = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(tex.outputs["Color"], emit.inputs["Color"])
    out = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    old = out.inputs["Surface"].links[0].from_socket
    tree.links.new(emit.outputs[0], out.inputs["Surface"])
    return lambda: tree.links.new(old, out.inputs["Surface"])


def white_world(scene):
    """Light from every side alike (no lamp): every part of the fur shows its colour, the far side too."""
    for node in scene.world.node_tree.nodes:
        if node.bl_idname == "ShaderNodeBackground":
            node.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
            node.inputs["Strength"].default_value = 1.0


def checker_coat(pelt, source="IMAGE"):
    import bpy
    scene, sun = bare_stage(energy=3.0, camera=((0.0, -4.2, 0.0), (90.0, 0.0, 0.0)))
    sun.hide_render = True
    white_world(scene)
    scene.camera.data.lens = 50
    scene.render.film_transparent = True
    scene.view_settings.view_transform = "Standard"
    skin = skin_sphere(colour=(0.0, 0.0, 0.0))   # a black, matte skin and no sheen: every colour seen is the fur's own
    bsdf = skin.data.materials[0].node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value, bsdf.inputs["Specular IOR Level"].default_value = 1.0, 0.0
    # turned so that the silhouette's sides fall in the middle of a square, not on a border between
    # the one in front and the one behind
    skin.rotation_euler[2] = np.pi / 4
    checker, index = checker_image()
    activate(skin)
    assert bpy.ops.pelt.add_fur(preset="bear", shells=8, auto_shells=False, resolution=64) == {"FINISHED"}
    fur = pelt.addon.coat.owners.coat_of(skin)
    fur.pelt.sheen_strength = 0.0
    if source == "IMAGE":
        fur.pelt.surface_image = checker
    fur.pelt.color_source = source
    assert fur.pelt.color_error == ""
    return scene, skin, fur, checker, index


def square_of_each_pixel(scene, skin, fur, index):
    """Which checker square each pixel shows (-1 off the skin), from the skin rendered alone with the
    index image, and the skin's coverage."""
    restore = emission_of(skin, index)
    fur.hide_render = True
    try:
        img = render_image(scene, size=SIZE, samples=1, linear=True, shadows=False)
    finally:
        fur.hide_render = False
        restore()
    on = img[..., 3] > 0.99
    return np.where(on, np.floor(img[..., 0] * 16).astype(int), -1), on


def redness(rgb):
    return rgb[..., 0] / np.maximum(rgb[..., 0] + rgb[..., 2], 1e-6)


def interior(squares, steps=2):
    """Pixels whose square reaches ``steps`` pixels on every side: a square's colour, not its border's
    (the colour is read at the skin's points and blended over its faces, and the hairs lean)."""
    same = np.ones(squares.shape, bool)
    for d in range(1, steps + 1):
        for dy, dx in ((0, d), (0, -d), (d, 0), (-d, 0)):
            same &= np.roll(squares, (dy, dx), axis=(0, 1)) == squares
    return same


def per_square_correlation(fur_img, squares, mask):
    """Pearson r over the checker squares seen (enough pixels each) between the redness of the fur's mean
    colour and the square's colour (1 red, 0 blue)."""
    ours, truth = [], []
    for k in np.unique(squares[mask]):
        pick = mask & (squares == k)
        if k < 0 or pick.sum() < 10:
            continue
        ours.append(redness(fur_img[..., :3][pick].mean(axis=0)))   # of the mean: a noisy black pixel has no hue
        truth.append(1.0 - ((k % 4 + k // 4) % 2))
    assert len(ours) >= 4 and 0 < sum(truth) < len(truth), (ours, truth)
    if __import__("os").environ.get("DBG"):
        print("CORR", np.round(ours, 3), truth)
    return float(np.corrcoef(ours, truth)[0, 1])


def nearest_square(squares, steps=6):
    """Each pixel off the skin takes the square of the skin pixel nearest it (within ``steps`` pixels)."""
    out = squares.copy()
    for _ in range(steps):
        grown = out.copy()
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            shifted = np.roll(out, (dy, dx), axis=(0, 1))
            grown = np.where((grown < 0) & (shifted >= 0), shifted, grown)
        out = grown
    return out


@pytest.mark.render
@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_the_fur_takes_the_surface_images_colour_square_by_square(blender, engine):
    scene, skin, fur, checker, index = checker_coat(blender)
    squares, on = square_of_each_pixel(scene, skin, fur, index)
    img = render_image(scene, size=SIZE, samples=8 if engine == "EEVEE" else 16, engine=engine, linear=True, shadows=False)
    fur_pixels = img[..., 3] > 0.5
    inside = fur_pixels & on & interior(squares)
    if __import__("os").environ.get("DBG"):
        np.save(f"/tmp/col_{engine}.npy", img); np.save("/tmp/col_sq.npy", squares)
    assert per_square_correlation(img, squares, inside) >= 0.9
    # the fringe beyond the skin's sides carries the colour of the square it grows from (at the top and
    # bottom every square meets at the poles)
    y, x = np.mgrid[0:SIZE, 0:SIZE] - (SIZE - 1) / 2
    fringe = (img[..., 3] > 0.05) & ~on & (np.abs(x) > np.abs(y))
    near = nearest_square(squares)
    assert fringe.sum() > 100
    assert per_square_correlation(img, near, fringe & (near >= 0)) >= 0.9


def test_a_colour_attribute_gives_the_fur_its_colour_and_a_missing_one_changes_nothing(blender):
    import bpy
    scene, skin, fur, checker, index = checker_coat(blender, source="COAT")
    me = skin.data
    red = me.color_attributes.new("Paint", "FLOAT_COLOR", "POINT")
    z = np.array([v.co.z for v in me.vertices])
    colours = np.where((z > 0)[:, None], np.r_[COLOURS[0], 1.0][None, :], np.r_[COLOURS[1], 1.0][None, :])
    red.data.foreach_set("color", colours.astype(np.float32).ravel())
    from devtools.scenes import attribute, evaluated
    fur.pelt.color_attribute = "Missing"
    fur.pelt.color_source = "ATTRIBUTE"
    assert "Missing" in fur.pelt.color_error                      # said in the panel ...
    assert fur.pelt.color_map == ""                               # ... and the coat as it was
    assert blender.attributes.COLOR not in evaluated(fur).attributes
    fur.pelt.color_attribute = "Paint"
    assert fur.pelt.color_error == "" and fur.pelt.color_map == "Paint"
    live = evaluated(fur)
    got = attribute(live, blender.attributes.COLOR)[:, :3]
    base = attribute(live, "pelt_base_normal")
    top = got[base[:, 2] > 0.5]
    assert len(top) > 50 and np.allclose(top, COLOURS[0], atol=1e-5)   # above the equator: the painted red
    assert "Paint" not in live.attributes                              # carried once, as pelt_color
    fur.pelt.color_attribute = "Missing again"                         # refused ...
    blender.addon.coat.sync.geometry(fur)                              # ... and a later sync keeps what was read
    assert np.allclose(attribute(evaluated(fur), blender.attributes.COLOR)[:, :3][base[:, 2] > 0.5], COLOURS[0], atol=1e-5)
    fur.pelt.color_attribute = "Paint"
    fur.pelt.color_source = "COAT"
    assert blender.attributes.COLOR not in evaluated(fur).attributes  # a coat's own colours store nothing


def test_the_colour_image_is_the_users_through_rebakes_and_removal(blender):
    """The picked image is a setting of its own, never the coat's colour texture: a rebake keeps it and the
    fur's colours, and removing the coat leaves it (it is the user's)."""
    import bpy
    scene, skin, fur, checker, index = checker_coat(blender)
    reading = skin.data.attributes[blender.attributes.SURFACE_COLOR]
    before = np.array([tuple(c.color) for c in reading.data])
    exact = np.isclose(before[:, None, :3], COLOURS[None], atol=1e-3).all(axis=2)
    assert exact[:, 0].mean() > 0.2 and exact[:, 1].mean() > 0.2, "points inside a square read its colour"
    assert fur.pelt.color_image is not checker
    fur.pelt.density = fur.pelt.density * 0.5
    assert bpy.ops.pelt.bake_textures() == {"FINISHED"}
    assert fur.pelt.surface_image is checker and fur.pelt.color_error == ""
    reading = skin.data.attributes[blender.attributes.SURFACE_COLOR]
    assert np.allclose(np.array([tuple(c.color) for c in reading.data]), before)
    activate(fur)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    assert bpy.data.images.get("Checker") is checker


def test_an_image_that_cannot_be_read_is_refused_and_changes_nothing(blender):
    import bpy
    scene, skin, fur, checker, index = checker_coat(blender)
    reading = skin.data.attributes[blender.attributes.SURFACE_COLOR]
    before = np.array([tuple(c.color) for c in reading.data])
    lost = bpy.data.images.new("Lost", 4, 4)
    lost.source, lost.filepath = "FILE", "/nonexistent/lost.png"
    fur.pelt.surface_image = lost
    assert "not loaded" in fur.pelt.color_error
    skin.data.uv_layers[0].name = "Other"
    fur.pelt.surface_image = checker
    assert "no UV map" in fur.pelt.color_error
    assert blender.attributes.SURFACE_COLOR in skin.data.attributes   # the last good reading stays
    reading = skin.data.attributes[blender.attributes.SURFACE_COLOR]
    assert np.array_equal(np.array([tuple(c.color) for c in reading.data]), before)
    activate(fur)
    assert bpy.ops.pelt.remove_fur() == {"FINISHED"}
    assert blender.attributes.SURFACE_COLOR not in skin.data.attributes   # removing the coat removes its reading


def test_image_at_points_reads_the_texel_under_each_corner_and_averages_a_vertexs_corners():
    from furgen import image_at_points
    img = np.zeros((2, 2, 4), np.float32)
    img[0, 0, :3], img[0, 1, :3], img[1, 0, :3], img[1, 1, :3] = (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)
    uv = np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75], [1.25, 0.25]])   # texel centres; the last wraps
    out = image_at_points(img, uv, np.array([0, 1, 2, 3, 3]), 5)
    np.testing.assert_allclose(out[:3, :3], [(1, 0, 0), (0, 1, 0), (0, 0, 1)])
    np.testing.assert_allclose(out[3, :3], [1.0, 0.5, 0.5], atol=1e-6)                  # mean of white and red
    assert np.all(out[:, 3] == 1) and np.all(out[4, :3] == 0)                           # untouched vertex: black
    half = image_at_points(img, np.array([[0.5, 0.25]]), np.array([0]), 1)            # between red and green
    np.testing.assert_allclose(half[0, :3], [0.5, 0.5, 0.0], atol=1e-6)
    srgb = image_at_points(np.full((1, 1, 3), 0.5, np.float32), np.zeros((1, 2)), np.array([0]), 1, srgb=True)
    assert srgb[0, 0] == pytest.approx(0.214, abs=1e-3)
    with pytest.raises(ValueError, match="corner_vertex"):
        image_at_points(img, uv, np.array([0, 1]), 5)


def test_the_converted_curves_carry_the_surface_colour(blender):
    # Convert to Curves: each strand carries the colour of the surface at its root
    import bpy
    scene, skin, fur, checker, index = checker_coat(blender)
    activate(fur)
    assert bpy.ops.pelt.convert_to_curves(segments=4) == {"FINISHED"}
    curves = bpy.data.objects[f"{fur.name} Curves"]
    colour = np.empty(len(curves.data.curves) * 4, np.float32)
    curves.data.attributes[blender.attributes.COLOR].data.foreach_get("color", colour)
    colour = colour.reshape(-1, 4)[:, :3]
    pure = np.isclose(colour[:, None, :], COLOURS[None], atol=1e-4).all(axis=2).any(axis=1)
    # a root on a face whose points are all inside one square takes its colour exactly (on this sphere
    # a square is 8 x 4 faces, 6 x 2 of them inside: 37 %); the others blend their points' colours
    assert pure.mean() > 0.3
    assert np.all(colour.min(axis=0) >= COLOURS.min(axis=0) - 1e-4) and np.all(colour.max(axis=0) <= COLOURS.max(axis=0) + 1e-4)
    # its material is the coat's shading, adding pelt_color to the coat's own colours as the shells do
    # (an EEVEE render of these curves takes minutes here), which the look it copies from the coat
    # holds black
    assert tuple(curves[blender.shaders.materials.look_attribute("root_color")]) == (0.0, 0.0, 0.0)


@pytest.mark.render
def test_the_converted_curves_render_the_surface_colour_square_by_square(blender):
    """The converted curves' own render (Cycles: EEVEE takes minutes for curves here), at fewer hairs."""
    import bpy
    scene, skin, fur, checker, index = checker_coat(blender)
    squares, on = square_of_each_pixel(scene, skin, fur, index)
    fur.pelt.density = 8000.0
    bpy.ops.pelt.bake_textures()
    activate(fur)
    assert bpy.ops.pelt.convert_to_curves(segments=4) == {"FINISHED"}
    fur.hide_render = True
    img = render_image(scene, size=SIZE, samples=16, engine="CYCLES", linear=True, shadows=False)
    if __import__("os").environ.get("DBG"):
        np.save("/tmp/curves_cyc.npy", img)
    hair = img[..., 3] > 0.5
    assert per_square_correlation(img, squares, hair & on & interior(squares)) >= 0.9
    y, x = np.mgrid[0:SIZE, 0:SIZE] - (SIZE - 1) / 2
    fringe = (img[..., 3] > 0.05) & ~on & (np.abs(x) > np.abs(y))
    near = nearest_square(squares)
    assert fringe.sum() > 50
    assert per_square_correlation(img, near, fringe & (near >= 0)) >= 0.9


@pytest.mark.render
def test_the_gltf_carries_the_surface_colour_as_vertex_colours(blender, tmp_path):
    # Export Fur (glTF): COLOR_0 on every shell primitive times its base colour (core glTF), and
    # Blender's own importer, in a Blender without Pelt, renders it square by square
    import subprocess
    import sys
    import bpy
    from devtools.glb import read_glb
    from test_export import IMPORT_AND_RENDER
    scene, skin, fur, checker, index = checker_coat(blender)
    squares, on = square_of_each_pixel(scene, skin, fur, index)
    blender.addon.coat.baking.export_gltf(bpy.context, fur, str(tmp_path / "fur.glb"), include_surface=False)
    js, _blob = read_glb(tmp_path / "fur.glb")
    prims = [p for m in js["meshes"] for p in m["primitives"]]
    assert prims and all("COLOR_0" in p["attributes"] for p in prims)
    for o in list(bpy.data.objects):
        if o.type == "MESH" and o != skin:
            bpy.data.objects.remove(o)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "stage.blend"))   # the skin, camera, world, render settings
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.eevee.taa_render_samples = 8
    scene.eevee.use_shadows = False
    bpy.ops.wm.save_mainfile()
    out = tmp_path / "imported.exr"
    r = subprocess.run([sys.executable, "-c", IMPORT_AND_RENDER, str(tmp_path / "stage.blend"), str(tmp_path / "fur.glb"), str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    im = bpy.data.images.load(str(out))
    px = np.empty(SIZE * SIZE * 4, np.float32)
    im.pixels.foreach_get(px)
    back = px.reshape(SIZE, SIZE, 4)
    assert per_square_correlation(back, squares, (back[..., 3] > 0.5) & on & interior(squares)) >= 0.9


def test_a_preset_keeps_the_colour_source_by_name_and_a_new_coat_reads_it(blender):
    # a user preset holds the Colour Source, its image's name (never its pixels) and Tip Tint; applied
    # to another coat of this file, that coat reads the same image
    import json
    import os
    import bpy
    _scene, _skin, fur, checker, _index = checker_coat(blender)
    fur.pelt.tip_tint = (0.9, 0.8, 0.7)
    path = blender.addon.presets.write("Checked", fur)
    try:
        saved = json.loads(open(path, encoding="utf-8").read())["Checked"]
        assert saved["colour"] == {"source": "IMAGE", "image": checker.name, "attribute": "Col", "tip_tint": [0.9, 0.8, 0.7]}
        other = skin_sphere(16, 8)
        activate(other)
        assert bpy.ops.pelt.add_fur(preset="bear", resolution=32) == {"FINISHED"}
        coat = blender.addon.coat.owners.coat_of(other)
        activate(coat)
        assert bpy.ops.pelt.preset_apply(filepath=path) == {"FINISHED"}
        s = coat.pelt
        assert (s.color_source, s.surface_image, s.color_error) == ("IMAGE", checker, "")
        assert tuple(round(c, 6) for c in s.tip_tint) == (0.9, 0.8, 0.7) and s.color_map != ""
        assert blender.attributes.SURFACE_COLOR in other.data.attributes   # read at once, as picking it would
        # a colour entry that names no Colour Source is refused whole
        bad = dict(saved, colour=dict(saved["colour"], source="PAINT"))
        with open(path, "w", encoding="utf-8") as f:
            json.dump({"Checked": bad}, f)
        with pytest.raises(RuntimeError, match="colour source 'PAINT'; allowed COAT, IMAGE, ATTRIBUTE"):
            bpy.ops.pelt.preset_apply(filepath=path)
        assert s.color_source == "IMAGE"
    finally:
        os.remove(path)
