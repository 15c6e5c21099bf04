"""The Pelt panels: in the Object properties and as a 3D-viewport sidebar tab, the same coat controls
in collapsible sub-panels (Coat, Strands, Look, Motion), with the preset menu at the top."""

import bpy

from .. import furgen
from .. import settings as S
from . import presets as P
from . import strand_props as SP
from .coat import variants as VR
from .coat.owners import active_coat
from .strands import NAMES

_coat = active_coat


class PELT_MT_presets(bpy.types.Menu):
    """FurGen's presets, then the user's (JSON files in the extension's user folder)"""

    bl_label = "Fur Presets"

    def draw(self, context):
        layout = self.layout
        for name in furgen.PRESETS:
            op = layout.operator("pelt.preset_apply", text=name.title())
            op.name, op.filepath = name, ""
        users = P.user_presets()
        if users:
            layout.separator()
        for label, path in users:
            op = layout.operator("pelt.preset_apply", text=label)
            op.name, op.filepath = "", path


class _Pelt:
    """Shared by both editors' panels: shown for a mesh, drawing the coat it wears or is."""

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type in ("MESH", "CURVES")


class _Sub(_Pelt):
    @classmethod
    def poll(cls, context):
        return _coat(context) is not None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        self.draw_coat(layout, _coat(context))


def _draw_main(layout, context):
    obj = context.active_object
    if obj is not None and obj.type == "CURVES":   # a groom: make its surface's coat from it
        layout.operator("pelt.fur_from_curves", icon="OUTLINER_OB_CURVES")
        return
    coat = _coat(context)
    if coat is None:
        layout.operator("pelt.add_fur", icon="OUTLINER_OB_CURVES")
        return
    s = coat.pelt
    row = layout.row(align=True)
    row.menu("PELT_MT_presets", text=s.preset_name or s.preset.title())
    row.operator("pelt.preset_add", text="", icon="ADD")
    row.operator("pelt.preset_add", text="", icon="REMOVE").remove_active = True
    if s.bake_error:
        layout.label(text=s.bake_error, icon="ERROR")
    col = layout.column(align=True)
    col.operator("pelt.bake_textures", icon="FILE_REFRESH")
    row = col.row(align=True)
    row.operator("pelt.bake_to_mesh")
    row.operator("pelt.bake_to_mesh", text="For glTF").export_ready = True
    col.operator("pelt.convert_to_curves", icon="CURVES")
    col.operator("pelt.remove_fur", icon="X")


def _draw_coat(layout, coat):
    s = coat.pelt
    col = layout.column()
    row = col.row()
    row.enabled = False   # what the coat grows on (it is parented to it); shown, not changed here
    row.prop(s, "surface")
    col.prop(s, "height")
    col.prop(s, "auto_shells", text="Auto Shells")
    if s.auto_shells:
        sub = col.column(align=True)
        sub.prop(s, "min_shells", text="Shells Min")
        sub.prop(s, "max_shells", text="Max")
        col.prop(s, "pixels_per_shell")
        col.prop(s, "stable_mode")
        if s.stable_mode != "OFF":
            sub = col.column(align=True)
            sub.prop(s, "shot_start")
            sub.prop(s, "shot_end", text="End")
            sub.operator("pelt.update_shot", icon="FILE_REFRESH")
    else:
        sub = col.column(align=True)
        sub.prop(s, "viewport_shells", text="Shells Viewport")
        sub.prop(s, "render_shells", text="Render")
    col.separator()
    col.prop(s, "fins")
    sub = col.column()
    sub.active = s.fins
    sub.prop(s, "silhouette_fins", text="Silhouette Only")
    col.prop(s, "fur_shadows")
    col.prop(s, "camera_culling")
    if s.camera_culling:
        col.prop(s, "cull_margin")
    row = col.row()
    row.prop(s, "skin_simplify")
    if S.skin_level(s) != s.skin_simplify:   # off while the fur moves
        row.active = False
        col.label(text="Simplify Skin is off while the fur moves", icon="INFO")
    col.separator()
    if s.surface is not None:   # masks name the surface's vertex groups (or any attribute)
        for key, op in (("density_mask", "pelt.paint_density"), ("length_map", "pelt.paint_length")):
            row = col.row(align=True)
            row.prop_search(s, key, s.surface, "vertex_groups")
            row.operator(op, text="", icon="BRUSH_DATA")
    row = col.row(align=True)
    row.prop(s, "comb_angle")
    row.operator("pelt.paint_comb", text="", icon="BRUSH_DATA")
    if s.surface is not None:
        col.prop_search(s, "comb_map", s.surface.data, "color_attributes")
        col.prop_search(s, "uv_map", s.surface.data, "uv_layers")
    col.prop(s, "tile_size")


def _draw_strands(layout, coat):
    s = coat.pelt
    col = layout.column()
    for key in ("density", "resolution", "slices", "seed", "texture_lod", "color_variation"):
        col.prop(s, key)
    col.label(text=f"Textures: {s.texture_bytes / 2**20:.1f} MiB")
    if s.variant_levels:   # Surface Maps: the strand sets baked
        col.label(text=f"Surface Map variants: {VR.stored_plan(s).count}", icon="MOD_VERTEX_WEIGHT")
    for name in NAMES:
        box = layout.box()
        SP.draw(box, getattr(s, name), name, s.surface)


def _draw_look(layout, coat):
    s = coat.pelt
    col = layout.column()
    col.prop(s, "color_source")
    if s.color_source == "IMAGE":
        col.template_ID(s, "surface_image", open="image.open")
    elif s.color_source == "ATTRIBUTE":
        if s.surface is not None and s.surface.type == "MESH":
            col.prop_search(s, "color_attribute", s.surface.data, "color_attributes")
        else:
            col.prop(s, "color_attribute")
    if s.color_error:
        col.label(text=s.color_error, icon="ERROR")
    on_surface = s.color_source != "COAT"
    for key in (("tip_tint",) if on_surface else ("root_color", "tip_color")):
        col.prop(s, key)
    for key in ("self_shadow", "sheen_strength", "sheen_shadowing", "shininess",
                "shell_fade_angle", "fin_fade_angle"):
        col.prop(s, key)


def _draw_motion(layout, coat):
    s = coat.pelt
    col = layout.column()
    col.prop(s, "motion_droop")
    sub = col.column()
    sub.active = s.motion_droop > 0
    sub.prop(s, "motion_gravity")
    col.prop(s, "motion_wind")
    sub = col.column()
    sub.active = s.motion_wind > 0
    for key in ("motion_wind_direction", "motion_gust_size", "motion_gust_speed"):
        sub.prop(s, key)
    col.prop(s, "motion_inertia")
    sub = col.column()
    sub.active = s.motion_inertia > 0
    sub.prop(s, "motion_spring")
    sub.prop(s, "motion_damping")
    col.prop(s, "motion_stiffness")
    if s.motion_inertia > 0:
        row = col.row(align=True)
        row.operator("pelt.bake_motion", icon="PHYSICS")
        row.operator("pelt.bake_motion", text="Free", icon="TRASH").free = True
        if not s.motion_baked:
            col.label(text="Not baked: a farm rendering frames alone", icon="ERROR")
            col.label(text="shows no inertia. Bake Motion first.")


def _classes(space, region, prefix, **where):
    """The main panel and its sub-panels for one editor."""
    main_id = f"PELT_PT_{prefix}fur"
    main = type(main_id, (_Pelt, bpy.types.Panel), {
        "bl_label": "Pelt Fur", "bl_space_type": space, "bl_region_type": region, **where,
        "draw": lambda self, context: _draw_main(self.layout, context)})
    subs = []
    for name, label, draw, options in (("coat", "Coat", _draw_coat, set()), ("strands", "Strands", _draw_strands, {"DEFAULT_CLOSED"}),
                                       ("look", "Look", _draw_look, {"DEFAULT_CLOSED"}),
                                       ("motion", "Motion", _draw_motion, {"DEFAULT_CLOSED"})):
        subs.append(type(f"PELT_PT_{prefix}{name}", (_Sub, bpy.types.Panel), {
            "bl_label": label, "bl_space_type": space, "bl_region_type": region, "bl_parent_id": main_id, **where,
            "bl_options": options, "draw_coat": staticmethod(draw)}))
    return (main, *subs)


CLASSES = (PELT_MT_presets,
           *_classes("PROPERTIES", "WINDOW", "", bl_context="object"),
           *_classes("VIEW_3D", "UI", "view3d_", bl_category="Pelt"))
