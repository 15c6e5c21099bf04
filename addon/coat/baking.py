"""A coat turned into something that no longer needs Pelt's modifier: a plain mesh (Bake Fur to Mesh,
and its export-ready form for glTF), a glTF file written from a baked copy, and the motion bake that
stores the inertia simulation in the .blend."""

from __future__ import annotations

import os

import bpy

from ... import settings as S
from ... import attributes as A
from .. import gltf as GLTF
from .. import images as B
from ..geometry import inputs as GI
from ..geometry import motion as MO
from . import sync
from .owners import BAKED, PeltError, drop_orphans, owned
from .params import baked_slices


def bake_to_mesh(context, fur, export_ready=False, separate_fins=False):
    """Replace the live coat by a plain mesh of its evaluated geometry (UVs, attributes, materials kept).
    The baked object keeps pointing to its datablocks, so live coats never rewrite them in place.
    ``export_ready``: one image and Principled material per drawn shell and for the fins instead, that
    glTF carries (addon.gltf); with ``separate_fins`` its fins are left out of the object, in
    ``stats["fin_mesh"]``. Returns the mesh and, for an export-ready bake, what it costs."""
    dg = context.evaluated_depsgraph_get()
    evaluated = fur.evaluated_get(dg)
    mesh = bpy.data.meshes.new_from_object(evaluated, preserve_all_data_layers=True, depsgraph=dg)
    stats = None
    if export_ready:
        if fur.pelt.color_image is None or fur.pelt.fin_image is None or not fur.pelt.shell_images:
            bpy.data.meshes.remove(mesh)
            raise PeltError(f"'{fur.name}' has no baked textures to export; use Bake Textures first")
        stats = GLTF.make_export_ready(fur, mesh, baked_slices(fur), separate_fins=separate_fins)
        bpy.data.meshes.remove(mesh)
        mesh = stats["mesh"]
    if export_ready:   # glTF has no shadow-only objects: an engine's own shadows stand in
        sync.drop_proxy(fur)
    else:
        _bake_proxy(context, fur)
    modifier = fur.modifiers["Pelt"]
    for name in sync.DRIVEN:
        fur.driver_remove(GI.input_path(modifier, name))
    wrapper = fur.pelt.wrapper
    fur.modifiers.remove(modifier)
    motion = fur.modifiers.get(MO.MODIFIER)   # its displacement is in the baked mesh already
    if motion is not None:
        fur.modifiers.remove(motion)
        sync.drop_motion_groups()
    sync.drop_skin(fur)   # Simplify Skin's modifiers would fetch the surface over the baked coat
    if A.VERTEX in mesh.attributes:
        mesh.attributes.remove(mesh.attributes[A.VERTEX])
    _swap_mesh(fur, mesh)
    if A.UV in mesh.uv_layers:   # the UV map exporters (glTF) take
        mesh.uv_layers.active = mesh.uv_layers[A.UV]
    before = owned(fur)
    s = fur.pelt
    if export_ready:   # the baked object now holds exactly what it draws, and the lookup texture
        # (a Surface Map coat's fins have one material per variant: all but the last held as the shells' are)
        s.shell_images.clear()
        for im in stats["shell_images"] + stats["fin_images"][:-1]:
            s.shell_images.add().image = im
        s.shell_materials.clear()
        for m in stats["shell_materials"] + stats["fin_materials"][:-1]:
            s.shell_materials.add().material = m
        s.fin_image, s.fin_material = stats["fin_image"], stats["fin_material"]
        s.color_image = None
        s.variant_images.clear()
        s.lights = None
    s.wrapper = None
    s.is_fur = False
    fur[BAKED] = True
    drop_orphans(before + ([wrapper] if wrapper is not None else []))
    return mesh, stats


def _bake_proxy(context, fur):
    """A baked coat keeps its shadow: the proxy becomes a plain mesh of what it evaluates to."""
    proxy = fur.pelt.shadow_proxy
    if proxy is None or proxy.modifiers.get(sync.PROXY_MODIFIER) is None:
        return
    proxy.hide_viewport = False   # evaluated only where it is drawn
    try:
        dg = context.evaluated_depsgraph_get()
        dg.update()
        mesh = bpy.data.meshes.new_from_object(proxy.evaluated_get(dg), depsgraph=dg)
    finally:
        proxy.hide_viewport = True
    proxy.modifiers.remove(proxy.modifiers[sync.PROXY_MODIFIER])
    _swap_mesh(proxy, mesh)


def _swap_mesh(obj, mesh):
    """``obj`` now shows ``mesh`` (named "<object> Baked"); its old mesh goes if nothing else uses it."""
    old = obj.data
    obj.data = mesh
    mesh.name = f"{obj.name} Baked"
    if old is not None and old.users == 0:
        bpy.data.meshes.remove(old)


def export_gltf(context, fur, filepath, include_surface=True, fins=False) -> dict:
    """Write ``fur`` (and its surface) to a binary glTF at ``filepath`` through Blender's exporter, baked
    for export on a temporary copy, so the scene is left as it was; the lookup texture goes beside it
    as ``<name>_lut.png`` (8-bit data) for an engine's sheen. The shells alone look like fur in a stock
    importer; fins need an angle fade that glTF cannot carry (engines/three/pelt.js adds it), so
    ``fins`` adds them as a node of their own, "<coat> Fins", a child of the coat with the node extra
    ``pelt_fins``. Returns the bake's costs and the paths written."""
    path = os.path.splitext(filepath)[0]
    lut_name = os.path.basename(path) + "_lut.png"
    fin_obj = fin_mesh = None
    copy = fur.copy()
    copy.pelt.shadow_proxy = copy.pelt.shadow_material = None   # the coat's own proxy stays where it is
    context.scene.collection.objects.link(copy)
    selected = list(context.selected_objects)
    active = context.view_layer.objects.active
    name = fur.name
    fur.name = "Pelt exporting"   # the copy goes out under the coat's own name (names are cosmetic here)
    copy.name = name
    try:
        mesh, stats = bake_to_mesh(context, copy, export_ready=True, separate_fins=True)
        fin_mesh = stats.pop("fin_mesh")
        for mat in stats["shell_materials"] + stats["fin_materials"]:
            if fur.pelt.lut is not None:
                mat["pelt_lut"] = lut_name   # the sheen's lookup texture, beside the .glb
        for o in selected:
            o.select_set(False)
        copy.select_set(True)
        if fins and fin_mesh is not None:
            fin_obj = bpy.data.objects.new(f"{name} Fins", fin_mesh)
            fin_mesh.name = fin_obj.name
            fin_obj[GLTF.FINS_EXTRA] = 1
            context.scene.collection.objects.link(fin_obj)
            fin_obj.parent = copy   # identity parent inverse: the fins sit in the coat's own space
            fin_obj.select_set(True)
            stats["draw_calls"] += 1
        else:   # the fin textures are not written either
            stats["textures"] -= len(stats["fin_images"])
            stats["texture_bytes"] -= sum(B.image_bytes(im) for im in stats["fin_images"])
        if include_surface and fur.pelt.surface is not None:
            fur.pelt.surface.select_set(True)
        context.view_layer.objects.active = copy
        # modifiers applied: the coat is baked at this frame, so the surface goes out as posed here too
        # (an armature left out of the file would otherwise leave it in its rest pose, under a posed coat)
        result = bpy.ops.export_scene.gltf(filepath=path + ".glb", export_format="GLB", use_selection=True,
                                           export_attributes=True, export_extras=True, export_apply=True)
        if result != {"FINISHED"}:
            raise PeltError(f"Blender's glTF exporter could not write {path}.glb")
        lut_path = path + "_lut.png"
        if fur.pelt.lut is not None:
            B.save_data_png(fur.pelt.lut, lut_path)
    finally:
        if fin_obj is not None:
            bpy.data.objects.remove(fin_obj)
        if fin_mesh is not None:
            bpy.data.meshes.remove(fin_mesh)
        items = owned(copy) if copy.name in bpy.data.objects else []
        data = copy.data
        bpy.data.objects.remove(copy)
        if data is not None and data.users == 0:
            bpy.data.meshes.remove(data)
        drop_orphans(items)
        fur.name = name
        chosen = set(selected)
        for o in bpy.context.view_layer.objects:
            o.select_set(o in chosen)
        context.view_layer.objects.active = active
    stats = {k: v for k, v in stats.items() if k in ("textures", "texture_bytes", "draw_calls", "variants")}
    return dict(stats, glb=path + ".glb", lut=lut_path if fur.pelt.lut is not None else None, fins=fin_obj is not None)


def bake_motion(context, fur, free=False):
    """Store the coat's inertia simulation in the .blend (packed, as Blender's own simulation bakes can
    be), so any frame renders alone, on a farm, where Pelt is not installed, as it played here.
    ``free`` deletes the bake. Returns the frames baked."""
    mod = fur.modifiers.get(MO.MODIFIER)
    if mod is None or "inertia" not in S.motion_parts(fur.pelt):
        raise PeltError(f"'{fur.name}' has no inertia to bake (droop and wind follow the frame: they need no bake)")
    if not free and not bpy.data.filepath:
        raise PeltError("save the file first: the motion bake is packed into the saved .blend")
    if not free:
        mod.bake_target = "PACKED"
    op = bpy.ops.object.geometry_node_bake_delete_single if free else bpy.ops.object.geometry_node_bake_single
    with context.temp_override(object=fur, active_object=fur, selected_objects=[fur], selected_editable_objects=[fur]):
        for bake in mod.bakes:
            op(session_uid=fur.session_uid, modifier_name=mod.name, bake_id=bake.bake_id)
    fur.pelt.motion_baked = not free
    scene = context.scene
    return scene.frame_end - scene.frame_start + 1
