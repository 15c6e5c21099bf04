"""The Pelt panel in the Object properties."""

import bpy

from . import fur as F


class PELT_PT_fur(bpy.types.Panel):
    bl_label = "Pelt Fur"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == "MESH"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        coat = obj if F.is_coat(obj) else F.coat_of(obj)
        if coat is None:
            layout.operator("pelt.add_fur", icon="OUTLINER_OB_CURVES")
            return
        s = coat.pelt
        col = layout.column()
        col.prop(s, "preset")
        col.prop(s, "height")
        col.prop(s, "auto_shells")
        if s.auto_shells:
            row = col.row(align=True)
            row.prop(s, "min_shells")
            row.prop(s, "max_shells")
            col.prop(s, "pixels_per_shell")
            col.prop(s, "stable_mode")
        else:
            row = col.row(align=True)
            row.prop(s, "viewport_shells")
            row.prop(s, "render_shells")
        col.prop(s, "fins")
        col.prop(s, "silhouette_fins")
        col.prop(s, "fur_shadows")
        col.prop(s, "camera_culling")
        if s.camera_culling:
            col.prop(s, "cull_margin")
        if s.surface is not None:   # masks name the surface's vertex groups (or any attribute)
            col.prop_search(s, "density_mask", s.surface, "vertex_groups")
            col.prop_search(s, "length_map", s.surface, "vertex_groups")
        col.prop(s, "comb_angle")
        box = layout.box()
        for key in ("root_color", "tip_color", "self_shadow", "sheen_strength", "shininess", "shell_fade_angle", "fin_fade_angle"):
            box.prop(s, key)
        box = layout.box()
        for key in ("slices", "resolution", "density", "seed", "texture_lod"):
            box.prop(s, key)
        box.label(text=f"Textures: {s.texture_bytes / 2**20:.1f} MiB")
        row = layout.row()
        row.operator("pelt.rebuild", icon="FILE_REFRESH")
        row.operator("pelt.bake_to_mesh")
        row.operator("pelt.bake_to_mesh", text="Bake for glTF").export_ready = True
        layout.operator("pelt.convert_to_curves", icon="CURVES")
        row.operator("pelt.remove_fur", icon="X")


CLASSES = (PELT_PT_fur,)
