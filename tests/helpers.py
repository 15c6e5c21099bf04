"""Shared helpers for the Blender tests: numpy views of evaluated meshes, meshes from arrays, small renders."""

import numpy as np


def evaluated(obj):
    import bpy
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    return obj.evaluated_get(dg).data


def positions(mesh):
    a = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", a)
    return a.reshape(-1, 3)


def attribute(mesh, name):
    attr = mesh.attributes[name]
    width = {"FLOAT": 1, "INT": 1, "FLOAT_VECTOR": 3, "FLOAT2": 2, "BOOLEAN": 1}[attr.data_type]
    key = {"FLOAT": "value", "INT": "value", "BOOLEAN": "value", "FLOAT_VECTOR": "vector", "FLOAT2": "vector"}[attr.data_type]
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


def datablock_names():
    import bpy
    return {kind: sorted(x.name for x in getattr(bpy.data, kind))
            for kind in ("objects", "meshes", "materials", "images", "node_groups")}


def render_image(scene, size=64, samples=4, engine="EEVEE"):
    import os
    import tempfile
    import bpy
    import importlib
    compat = importlib.import_module("bl_ext.user_default.pelt.compat")
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    if engine == "EEVEE":
        scene.render.engine = compat.EEVEE
        scene.eevee.taa_render_samples = samples
        scene.eevee.shadow_resolution_scale = 0.25
    else:
        scene.render.engine = "CYCLES"
        scene.cycles.samples = samples
        scene.cycles.device = "CPU"
    for o in scene.objects:
        if o.type == "MESH" and o.modifiers.get("Pelt"):   # works with Pelt disabled too
            o.visible_shadow = False
    path = os.environ.get("PELT_RENDER_TO") or os.path.join(tempfile.mkdtemp(), "r.png")
    scene.render.filepath = path
    scene.render.image_settings.file_format = "PNG"
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.empty(size * size * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(size, size, 4)
