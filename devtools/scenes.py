"""Scenes and renders for tests and benchmarks: numpy views of evaluated meshes, meshes from arrays,
lit stages, the demo's bear built in this process, small renders, and files rendered where Pelt was
never installed."""

import os
import sys
import tempfile
import time

from pathlib import Path

import numpy as np

EXTENSION_MODULE = "bl_ext.user_default.pelt"
ROOT = Path(__file__).resolve().parents[1]


def evaluated(obj):
    import bpy
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    return obj.evaluated_get(dg).data


def positions(mesh):
    a = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", a)
    return a.reshape(-1, 3)


def scaled_shape_key(obj, factor, name):
    """A Basis and a shape key ``name`` holding every vertex scaled by ``factor`` (value 0)."""
    obj.shape_key_add(name="Basis")
    key = obj.shape_key_add(name=name)
    key.data.foreach_set("co", (positions(obj.data) * factor).ravel())
    return key


def attribute(mesh, name):
    attr = mesh.attributes[name]
    width = {"FLOAT": 1, "INT": 1, "FLOAT_VECTOR": 3, "FLOAT2": 2, "BOOLEAN": 1, "FLOAT_COLOR": 4}[attr.data_type]
    key = {"FLOAT": "value", "INT": "value", "BOOLEAN": "value", "FLOAT_VECTOR": "vector", "FLOAT2": "vector",
           "FLOAT_COLOR": "color"}[attr.data_type]
    dtype = np.int32 if attr.data_type == "INT" else (bool if attr.data_type == "BOOLEAN" else np.float32)
    a = np.empty(len(attr.data) * width, dtype)
    attr.data.foreach_get(key, a)
    return a.reshape(-1, width) if width > 1 else a


def mesh_object(name, verts, faces, edges=()):
    import bpy
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(map(float, v)) for v in verts], list(edges), [list(f) for f in faces])
    me.update()
    ob = bpy.data.objects.new(name, me)
    bpy.context.collection.objects.link(ob)
    return ob


def large_sphere(segments, rings, name="Large"):
    """A UV sphere of segments x (rings - 1) + 2 vertices, built with foreach_set: the primitive operator
    takes over a minute for 130 k vertices on this machine, this a fraction of a second."""
    import bpy
    lat = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    lon = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack(np.broadcast_arrays(np.sin(lat)[:, None] * np.cos(lon), np.sin(lat)[:, None] * np.sin(lon),
                                        np.cos(lat)[:, None]), -1).reshape(-1, 3)
    verts = np.concatenate([[(0.0, 0.0, 1.0)], ring, [(0.0, 0.0, -1.0)]]).astype(np.float32)
    south = len(verts) - 1
    j = np.arange(segments)
    k = (j + 1) % segments
    r = np.arange(rings - 2)[:, None]
    quads = np.stack([1 + r * segments + j, 1 + r * segments + k, 1 + (r + 1) * segments + k, 1 + (r + 1) * segments + j], -1).reshape(-1, 4)
    last = 1 + (rings - 2) * segments
    tris = np.concatenate([np.stack([np.zeros_like(j), 1 + k, 1 + j], -1),
                           np.stack([np.full_like(j, south), last + j, last + k], -1)])
    loops = np.concatenate([tris.ravel(), quads.ravel()]).astype(np.int32)
    sizes = np.concatenate([np.full(len(tris), 3), np.full(len(quads), 4)]).astype(np.int32)
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(verts))
    me.vertices.foreach_set("co", verts.ravel())
    me.loops.add(len(loops))
    me.loops.foreach_set("vertex_index", loops)
    me.polygons.add(len(sizes))
    me.polygons.foreach_set("loop_start", (np.cumsum(sizes) - sizes).astype(np.int32))
    me.polygons.foreach_set("loop_total", sizes)
    me.update(calc_edges=True)
    me.validate()
    ob = bpy.data.objects.new(name, me)
    bpy.context.collection.objects.link(ob)
    return ob


def preferences():
    """Pelt's add-on preferences (Vertex Limit, Vertex Budget) in this process."""
    import bpy
    return bpy.context.preferences.addons[EXTENSION_MODULE].preferences


def activate(obj):
    import bpy
    for o in bpy.context.selected_objects:
        o.select_set(False)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)


def sphere(segments=16, rings=8, radius=1.0, name=None):
    import bpy
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=radius)
    obj = bpy.context.active_object
    if name:
        obj.name = name
    return obj


def black_world(scene):
    """No world light at all (the factory world's Background node ignores ``world.color``)."""
    import bpy
    scene.world = scene.world or bpy.data.worlds.new("World")
    scene.world.color = (0.0, 0.0, 0.0)
    if scene.world.node_tree is not None:
        for node in scene.world.node_tree.nodes:
            if node.bl_idname == "ShaderNodeBackground":
                node.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)


def datablock_names():
    import bpy
    return {kind: sorted(x.name for x in getattr(bpy.data, kind))
            for kind in ("objects", "meshes", "materials", "images", "node_groups")}


def small_world_probe(scene):
    """EEVEE bakes the world into a light probe before every render; at the default 1024 px that is
    about 2 of the 3-5 s each tiny render takes on a software renderer. The test worlds are flat colours,
    which a 128 px probe holds exactly."""
    if scene.world is not None:
        scene.world.probe_resolution = "128"


def render_image(scene, size=64, samples=4, engine="EEVEE", linear=False, fur_shadows=False, shadows=True):
    """Render ``scene`` and return its pixels (size, size, 4), row 0 at the bottom. ``linear``: scene
    linear light from an OpenEXR file (PNG pixels are display-encoded). Fur casts no shadows unless
    asked: fur shadows cost minutes on a software renderer. ``shadows=False``: EEVEE draws no shadow
    maps at all (most of its render time here), for a test that compares EEVEE with itself."""
    import bpy
    import importlib
    compat = importlib.import_module(EXTENSION_MODULE + ".compat") if EXTENSION_MODULE in sys.modules else None
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    if engine == "EEVEE":
        scene.render.engine = compat.EEVEE if compat else ("BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT")
        scene.eevee.taa_render_samples = samples
        scene.eevee.shadow_resolution_scale = 0.25
        scene.eevee.use_shadows = shadows
        small_world_probe(scene)
    else:
        scene.render.engine = "CYCLES"
        scene.cycles.samples = samples
        scene.cycles.device = "CPU"
        scene.cycles.use_denoising = False
    if not fur_shadows:
        for o in scene.objects:
            if o.type == "MESH" and (o.modifiers.get("Pelt") or o.get("pelt_shadow_proxy")):   # works with Pelt disabled too
                o.visible_shadow = False
    ext = "exr" if linear else "png"
    path = os.path.join(tempfile.mkdtemp(), f"r.{ext}")
    scene.render.filepath = path
    scene.render.image_settings.file_format = "OPEN_EXR" if linear else "PNG"
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.empty(size * size * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(size, size, 4)


class RenderCounts:
    """A render engine for tests that renders nothing but records, for each render, the vertex count of
    named objects as the *render* depsgraph evaluates them (the viewport one answers Is Viewport True)."""

    def __init__(self, *names):
        import bpy
        self.names = names
        self.counts = []
        recorder = self

        class PELT_TEST_count_engine(bpy.types.RenderEngine):
            bl_idname = "PELT_TEST_COUNT"
            bl_label = "Pelt test counter"

            def render(self, depsgraph):
                row = {}
                for name in recorder.names:
                    ob = bpy.data.objects[name].evaluated_get(depsgraph)
                    row[name] = len(ob.data.vertices)
                recorder.counts.append(row)
                r = depsgraph.scene.render
                result = self.begin_result(0, 0, r.resolution_x * r.resolution_percentage // 100,
                                           r.resolution_y * r.resolution_percentage // 100)
                self.end_result(result)

        self.engine = PELT_TEST_count_engine

    def __enter__(self):
        import bpy
        bpy.utils.register_class(self.engine)
        return self

    def __exit__(self, *exc):
        import bpy
        bpy.utils.unregister_class(self.engine)
        return False

    def render(self, scene, frame=None):
        """One render at ``frame`` (the resolution stays: the shell count depends on it)."""
        import bpy
        engine = scene.render.engine
        scene.render.engine = "PELT_TEST_COUNT"
        if frame is not None:
            scene.frame_set(frame)
        try:
            bpy.ops.render.render()
        finally:
            scene.render.engine = engine
        return self.counts[-1]


def demo_bear(pelt, *flags, tree=ROOT):
    """The demo's scene built in this process (``tree``/scripts/demo.py's own functions; ``pelt`` None:
    with that tree's Pelt, built and installed by the demo): its camera, lights, ground and the rigged
    bear with the default coat, as ``demo.py --as-measured`` has them (the demo's pictures then raise
    the key and comb the coat flatter: ``demo.raise_key``, ``demo.comb_flatter``). Returns (scene,
    bear, fur, demo module)."""
    import importlib.util
    import bpy
    spec = importlib.util.spec_from_file_location("pelt_demo", Path(tree) / "scripts" / "demo.py")
    demo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(demo)
    if pelt is None:   # the tree's own Pelt, built and installed as its demo does
        pelt = demo.load_pelt(Path(tempfile.mkdtemp(prefix="pelt-demo-")))
    args = demo.parse(list(flags))
    bpy.ops.wm.read_homefile(use_empty=True)
    demo.stage(args, pelt)
    bear, rig = demo.build_bear()
    demo.animate_head(rig, args.frames)
    scene = bpy.context.scene
    scene.frame_set(1)
    activate(bear)   # Add Fur grows on every selected mesh: the bear only
    assert bpy.ops.pelt.add_fur(preset=args.preset) == {"FINISHED"}
    return scene, bear, pelt.addon.coat.owners.coat_of(bear), demo


def bare_stage(energy=4.0, sun_rotation=(60.0, 0.0, -30.0), camera=None):
    """The factory scene emptied of meshes and lights, one sun (rotation in degrees), no world light,
    and the camera at ``camera`` = (location, rotation in degrees) if given. Returns (scene, sun)."""
    import math
    import bpy
    scene = bpy.context.scene
    for o in list(bpy.data.objects):
        if o.type in ("MESH", "LIGHT"):
            bpy.data.objects.remove(o)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.data.energy = energy
    sun.rotation_euler = tuple(math.radians(a) for a in sun_rotation)
    black_world(scene)
    if camera is not None:
        scene.camera.location = camera[0]
        scene.camera.rotation_euler = tuple(math.radians(a) for a in camera[1])
    return scene, sun


def skin_sphere(segments=32, rings=16, colour=None):
    """A smooth UV sphere, with a Principled skin of ``colour`` if given."""
    import bpy
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings)
    s = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    if colour is not None:
        mat = bpy.data.materials.new("Skin")
        if mat.node_tree is None:   # 4.5: a new material has no nodes yet
            mat.use_nodes = True
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*colour, 1.0)
        s.data.materials.append(mat)
    return s


def front_stage():
    """The factory scene emptied of meshes and lights, its camera 4 units in front of the origin on -Y,
    looking along +Y with a 50 mm lens. Returns the scene."""
    import math
    import bpy
    scene = bpy.context.scene
    for o in list(bpy.data.objects):
        if o.type in ("MESH", "LIGHT"):
            bpy.data.objects.remove(o)
    scene.camera.location, scene.camera.rotation_euler = (0.0, -4.0, 0.0), (math.pi / 2, 0.0, 0.0)
    scene.camera.data.lens = 50
    return scene


def issue_24_sun(scene):
    """Issue 24's sun (energy 5, 1 degree wide), linked into ``scene``; returns it. Its light travels
    along its -Z: tilted 30 degrees off straight down (60 down from the horizon), from the camera's
    side and the right."""
    import math
    import bpy
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.data.energy, sun.data.angle = 5.0, math.radians(1.0)
    sun.rotation_euler = (math.radians(30.0), 0.0, math.radians(30.0))
    return sun


def shade_stage(pelt, fins=True, shells=16):
    """Issue 24's scene, which no other test tuned: a smooth UV sphere (48 x 24) with the bear coat at
    ``shells`` fixed shells, made before any light; then a sun 60 degrees down (energy 5), a dim world
    (0.02) and a 1.8-unit plane, hidden from the camera, whose shadow covers the left third of the
    sphere. Returns (scene, sphere, coat, sun, occluder); the occluder starts hidden from renders."""
    import bpy
    from mathutils import Vector
    scene = front_stage()
    skin = skin_sphere(48, 24, colour=(0.035, 0.022, 0.014))
    bpy.ops.pelt.add_fur(preset="bear", resolution=64, shells=shells, auto_shells=False, fins=fins)
    fur = pelt.addon.coat.owners.coat_of(skin)
    sun = issue_24_sun(scene)
    black_world(scene)
    for node in scene.world.node_tree.nodes if scene.world.node_tree else ():
        if node.bl_idname == "ShaderNodeBackground":
            node.inputs["Color"].default_value = (0.02, 0.02, 0.02, 1.0)
    scene.world.color = (0.02, 0.02, 0.02)
    # the plane square to the light, between it and the sphere's left third (x < -1/3)
    toward_light = sun.rotation_euler.to_matrix() @ Vector((0.0, 0.0, 1.0))
    bpy.ops.mesh.primitive_plane_add(size=1.8)
    occluder = bpy.context.active_object
    occluder.name = "Occluder"
    occluder.rotation_euler = sun.rotation_euler
    right_edge = sun.rotation_euler.to_matrix() @ Vector((1.0, 0.0, 0.0))
    occluder.location = Vector((-1.0 / 3.0, 0.0, 0.0)) - 0.9 * right_edge + 1.6 * toward_light
    occluder.visible_camera = False
    occluder.hide_render = True
    scene.render.film_transparent = True
    return scene, skin, fur, sun, occluder


def fins_only(pelt, fur):
    """Draw only ``fur``'s fins: its shell materials output nothing but transparency."""
    for mat in pelt.addon.coat.owners.materials_of(fur)[:-1]:
        tree = mat.node_tree
        clear = tree.nodes.new("ShaderNodeBsdfTransparent")
        for out in [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]:
            tree.links.new(clear.outputs[0], out.inputs["Surface"])


def hdri_world(scene, name="city", strength=1.0, turn_degrees=0.0):
    """The world lit by one of the HDRIs that ship with Blender (datafiles/studiolights/world/NAME.exr),
    turned about Z by a Mapping node. Returns the image's path."""
    import math
    import bpy
    path = os.path.join(bpy.utils.system_resource("DATAFILES", path="studiolights/world"), f"{name}.exr")
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    tree = world.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputWorld")
    background = tree.nodes.new("ShaderNodeBackground")
    background.inputs["Strength"].default_value = strength
    texture = tree.nodes.new("ShaderNodeTexEnvironment")
    texture.image = bpy.data.images.load(path, check_existing=True)
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(turn_degrees))
    coords = tree.nodes.new("ShaderNodeTexCoord")
    tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
    tree.links.new(texture.outputs["Color"], background.inputs["Color"])
    tree.links.new(background.outputs["Background"], out.inputs["Surface"])
    return path


HDRI, HDRI_TURN = "city", 190.0   # Blender's own datafiles/studiolights/world/city.exr, turned so its sun is behind the sphere, high on the left


def world_lit_sphere(pelt, light="hdri", **fur):
    """Issue 24's sphere for the shading checks: a smooth UV sphere (48 x 24) with a matte skin (its
    specular would show between the strands as the brightest spot) and the bear coat (``fur``: Add
    Fur's settings), lit by ``light``: the HDRI alone, one sun (issue 24's: 30 degrees off straight
    down, energy 5, no world light), "backlit" (that sun behind the sphere, 45 degrees up), or "plain"
    (the factory world's grey). Returns (scene, sphere, coat)."""
    import math
    import bpy
    scene = front_stage()
    if light == "hdri":
        hdri_world(scene, HDRI, strength=1.0, turn_degrees=HDRI_TURN)
    elif light in ("sun", "backlit"):
        sun = issue_24_sun(scene)
        if light == "backlit":   # its light travels along its -Z: here forwards, away from the camera, and down
            sun.rotation_euler = (math.radians(-45.0), 0.0, 0.0)
        black_world(scene)
    skin = skin_sphere(48, 24, colour=(0.035, 0.022, 0.014))
    bsdf = skin.data.materials[0].node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value, bsdf.inputs["Specular IOR Level"].default_value = 1.0, 0.0
    activate(skin)
    assert bpy.ops.pelt.add_fur(preset="bear", **fur) == {"FINISHED"}
    scene.render.film_transparent = True
    bpy.context.view_layer.update()   # the update handler reads the world's lights
    return scene, skin, pelt.addon.coat.owners.coat_of(skin)


def principled_reference(pelt, scene, fur, size, samples, segments=8):
    """The coat's strands as curves shaded by Principled Hair (coloured root to tip as the coat, times
    each strand's shade), drawn at their true width, in Cycles with the coat hidden: linear RGBA."""
    import bpy
    activate(fur)
    assert bpy.ops.pelt.convert_to_curves(segments=segments) == {"FINISHED"}
    curves = bpy.data.objects[f"{fur.name} Curves"]
    principled_hair(curves, tuple(fur.pelt.root_color), tuple(fur.pelt.tip_color), pelt.addon.curves.SHADE)
    scene.render.hair_type = "STRIP"
    fur.hide_render, curves.hide_render = True, False   # (converting again keeps the object and its visibility)
    try:
        return render(scene, size, samples, "CYCLES")[0], len(curves.data.curves)
    finally:
        fur.hide_render = False
        curves.hide_render = True


def against_principled(coat, sheen, reference, normals):
    """The coat against its Principled Hair reference on the sphere: (the angle in degrees between the
    brightest 10 % of the coat's sheen and of the reference's light, both box-blurred 3 px: at 64 px the
    brightest 5 % of a strand render moves by tens of degrees with the sampling; the coat's and the
    reference's mean linear RGB where both cover the pixel)."""
    import math
    from devtools import metrics
    sphere = np.isfinite(normals).all(axis=-1)
    coat_dir = brightest_direction(np.where(sphere & (coat[..., 3] > 0.5), metrics.box_blur(sheen, 3), 0.0), normals, 0.9)
    light = metrics.box_blur(metrics.luminance(reference[..., :3]), 3)
    ref_dir = brightest_direction(np.where(sphere & (reference[..., 3] > 0.5), light, 0.0), normals, 0.9)
    apart = math.degrees(math.acos(np.clip(coat_dir @ ref_dir, -1.0, 1.0)))
    shared = (coat[..., 3] > 0.5) & (reference[..., 3] > 0.5)
    return apart, metrics.masked_mean(coat, shared)[:3], metrics.masked_mean(reference, shared)[:3]


def principled_hair(obj, colour, tip=None, brightness_attribute=None):
    """``obj`` (hair curves) shaded by Blender's Principled Hair BSDF (Chiang), coloured directly:
    ``colour`` at the root, blended to ``tip`` (if given) along each strand, times the curve attribute
    ``brightness_attribute`` (if given; Pelt's per-strand shade)."""
    import bpy
    mat = bpy.data.materials.new("Principled Hair")
    mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    hair = tree.nodes.new("ShaderNodeBsdfHairPrincipled")
    if hasattr(hair, "model"):
        hair.model = "CHIANG"
    hair.parametrization = "COLOR"
    hair.inputs["Color"].default_value = (*colour, 1.0)
    if tip is not None:
        mix = tree.nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        mix.inputs[6].default_value = (*colour, 1.0)   # the colour sockets (A and B name several)
        mix.inputs[7].default_value = (*tip, 1.0)
        tree.links.new(tree.nodes.new("ShaderNodeHairInfo").outputs["Intercept"], mix.inputs["Factor"])
        shaded = mix.outputs[2]
        if brightness_attribute:
            times = tree.nodes.new("ShaderNodeMix")
            times.data_type, times.blend_type = "RGBA", "MULTIPLY"
            times.inputs["Factor"].default_value = 1.0
            tree.links.new(shaded, times.inputs[6])
            bright = tree.nodes.new("ShaderNodeAttribute")
            bright.attribute_type, bright.attribute_name = "GEOMETRY", brightness_attribute
            tree.links.new(bright.outputs["Color"], times.inputs[7])
            shaded = times.outputs[2]
        tree.links.new(shaded, hair.inputs["Color"])
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(hair.outputs[0], out.inputs["Surface"])
    obj.data.materials.clear()
    obj.data.materials.append(mat)
    return mat


def sphere_normals(scene, size, radius=1.0):
    """For each pixel of a ``size`` render (row 0 at the bottom), the normal where its camera ray meets
    the sphere of ``radius`` at the origin (NaN where it misses)."""
    cam = scene.camera
    frame = [cam.matrix_world @ c for c in cam.data.view_frame(scene=scene)]   # tr, br, bl, tl
    tr, br, bl, tl = (np.array(c, float) for c in frame)
    x = (np.arange(size) + 0.5) / size
    y = (np.arange(size) + 0.5) / size
    bottom = bl[None, :] + x[:, None] * (br - bl)[None, :]
    top = tl[None, :] + x[:, None] * (tr - tl)[None, :]
    points = bottom[None, :, :] + y[:, None, None] * (top - bottom)[None, :, :]
    origin = np.array(cam.matrix_world.translation, float)
    d = points - origin
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    b = d @ origin
    disc = b * b - (origin @ origin - radius * radius)
    t = -b - np.sqrt(np.where(disc >= 0, disc, np.nan))
    hit = origin + t[..., None] * d
    return hit / radius


def brightest_direction(values, normals, quantile=0.95):
    """The mean normal of the brightest pixels (at or above ``quantile`` of ``values`` on the sphere)."""
    on = np.isfinite(normals).all(axis=-1)
    level = np.quantile(values[on], quantile)
    pick = on & (values >= level)
    mean = (normals[pick] * np.maximum(values[pick], 0.0)[:, None]).sum(axis=0)
    return mean / max(np.linalg.norm(mean), 1e-12)


# Renders a saved .blend in a fresh process whose user folder never had Pelt: argv[1] the file, argv[2]
# the image to write, argv[3] (optional) the frame.
RENDER_WITHOUT_PELT = """
import os, sys, tempfile
os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp()   # a user folder where Pelt was never installed
import bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1], load_ui=False)
assert not any(name.endswith("pelt") for name in bpy.context.preferences.addons.keys())
assert not hasattr(bpy.types, "PELT_OT_add_fur")
if len(sys.argv) > 3:
    bpy.context.scene.frame_set(int(sys.argv[3]))
bpy.context.scene.render.filepath = sys.argv[2]
bpy.ops.render.render(write_still=True)
"""


def bat_pack(blend, target):
    """Pack ``blend`` as a render farm ships it (Flamenco: Blender Asset Tracer's pack) into the folder
    ``target``; returns the packed copy's path."""
    import subprocess
    import sys
    from pathlib import Path
    bat = Path(sys.executable).with_name("bat")
    r = subprocess.run([str(bat), "pack", str(blend), str(target)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    packed = Path(target) / Path(blend).name
    assert packed.exists(), list(Path(target).rglob("*"))
    return packed


def one_bone_rig(scene, obj):
    """An armature with one bone along z that deforms every vertex of ``obj``; returns its pose bone."""
    import bpy
    arm = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    bone = arm.data.edit_bones.new("b")
    bone.head, bone.tail = (0, 0, -1), (0, 0, 1)
    bpy.ops.object.mode_set(mode="OBJECT")
    group = obj.vertex_groups.new(name="b")
    group.add(list(range(len(obj.data.vertices))), 1.0, "REPLACE")
    obj.modifiers.new("Arm", "ARMATURE").object = arm
    return arm.pose.bones["b"]


def eevee():
    """EEVEE's engine id on this Blender line."""
    import bpy
    return "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"


def render(scene, size, samples, engine):
    """Linear RGBA (OpenEXR), row 0 at the bottom, and the seconds the render took. The scene's own
    shadow settings stay (render_image turns fur shadows off; this does not)."""
    import bpy
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.engine = engine
    if engine == "CYCLES":
        scene.cycles.samples = samples
        scene.cycles.use_denoising = False
        scene.cycles.device = "CPU"
    else:
        scene.eevee.taa_render_samples = samples
        small_world_probe(scene)
    scene.render.image_settings.file_format = "OPEN_EXR"
    path = os.path.join(tempfile.mkdtemp(), "r.exr")
    scene.render.filepath = path
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    seconds = time.perf_counter() - t
    img = bpy.data.images.load(path)
    px = np.empty(size * size * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(size, size, 4), seconds


HAIR_ASSETS = "procedural_hair_node_assets.blend"   # ships with Blender (datafiles/assets/nodes in 5.0, geometry_nodes in 4.5)


def hair_assets():
    """The path of Blender's own procedural hair node assets in this bpy."""
    import glob as _glob
    import bpy
    found = _glob.glob(os.path.join(bpy.utils.resource_path("LOCAL"), "datafiles", "assets", "*", HAIR_ASSETS))
    assert found, f"no {HAIR_ASSETS} in this Blender"
    return found[0]


def _asset_group(name):
    import bpy
    group = bpy.data.node_groups.get(name)
    if group is None:
        with bpy.data.libraries.load(hair_assets(), link=False) as (_src, dst):
            dst.node_groups = [name]
        group = bpy.data.node_groups[name]
    return group


def _set_inputs(mod, values):
    """Set a node-group modifier's inputs by their names; a string given to a field input names an attribute."""
    inputs = {i.name: i for i in mod.node_group.interface.items_tree if getattr(i, "in_out", None) == "INPUT"}
    for name, value in values.items():
        item = inputs[name] if name != "Surface Object" else next(i for i in inputs.values() if i.socket_type == "NodeSocketObject")
        if isinstance(value, str) and item.socket_type != "NodeSocketMenu":
            mod[item.identifier + "_use_attribute"] = True
            mod[item.identifier + "_attribute_name"] = value
        else:
            mod[item.identifier] = value


def procedural_groom(surface, *, density, length, uv_map="UVMap", seed=0, points=12, steps=(), name="Groom", apply=False):
    """A hair-curves groom on ``surface`` made with Blender's procedural hair assets: Generate Hair Curves
    (``density`` hairs per unit area, ``length`` long, ``points`` a hair, bound through ``uv_map``), then each of ``steps``,
    (asset name, {input: value}) such as ("Curl Hair Curves", {"Radius": 0.01}). ``apply``: the modifiers
    applied, so the curves are plain data. Returns the curves object."""
    import bpy
    curves = bpy.data.hair_curves.new(name)
    obj = bpy.data.objects.new(name, curves)
    for collection in surface.users_collection:
        collection.objects.link(obj)
    obj.parent = surface
    curves.surface, curves.surface_uv_map = surface, uv_map
    mod = obj.modifiers.new("Generate Hair Curves", "NODES")
    mod.node_group = _asset_group("Generate Hair Curves")
    _set_inputs(mod, {"Surface Object": surface, "Surface UV Map": uv_map, "Density": float(density),
                      "Hair Length": float(length), "Control Points": int(points), "Seed": int(seed)})
    for asset, values in steps:
        step = obj.modifiers.new(asset, "NODES")
        step.node_group = _asset_group(asset)
        _set_inputs(step, values)
    if apply:
        activate(obj)
        for m in list(obj.modifiers):
            bpy.ops.object.modifier_apply(modifier=m.name)
    return obj


def hair_curves_data(obj, points, root_uv):
    """Give the hair-curves object ``obj`` new curves: ``points`` (C, P, 3) in its space, roots at
    ``root_uv`` (C, 2) in its surface UV map; its surface binding is kept."""
    import bpy
    old = obj.data
    curves = bpy.data.hair_curves.new(old.name)
    count, per = points.shape[:2]
    curves.add_curves([per] * count)
    curves.points.foreach_set("position", np.ascontiguousarray(points, np.float32).ravel())
    curves.attributes.new("surface_uv_coordinate", "FLOAT2", "CURVE").data.foreach_set(
        "vector", np.ascontiguousarray(root_uv, np.float32).ravel())
    curves.surface, curves.surface_uv_map = old.surface, old.surface_uv_map
    obj.data = curves
    bpy.data.hair_curves.remove(old)
    return obj


def curve_arrays(obj):
    """(points (C, P, 3), root UVs (C, 2)) of a hair-curves object whose curves all have P points."""
    curves = obj.data
    pos = np.empty(len(curves.points) * 3, np.float32)
    curves.points.foreach_get("position", pos)
    uv = np.empty(len(curves.curves) * 2, np.float32)
    curves.attributes["surface_uv_coordinate"].data.foreach_get("vector", uv)
    return pos.reshape(len(curves.curves), -1, 3).astype(np.float64), uv.reshape(-1, 2).astype(np.float64)
