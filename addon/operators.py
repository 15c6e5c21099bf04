"""Operators: add, rebuild, remove and bake fur; refresh lights, measure shots, convert to curves, export
glTF. Expected problems are reported, never raised."""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from . import fur as F
from .props import FUR_SHADOWS, ROOT_PACKAGE, _presets


def _prefs(context):
    addon = context.preferences.addons.get(ROOT_PACKAGE)
    return addon.preferences if addon else None


def _coat(context):
    """The active coat: the active object if it is one, else the coat growing on it."""
    obj = context.active_object
    if obj is None:
        return None
    if F.is_coat(obj):
        return obj
    return F.coat_of(obj)


class _Progress:
    def __init__(self, context):
        self.wm = context.window_manager

    def __enter__(self):
        self.wm.progress_begin(0, 1)
        return self.wm.progress_update

    def __exit__(self, *exc):
        self.wm.progress_end()
        return False


class PELT_OT_add_fur(bpy.types.Operator):
    """Grow shell-and-fin fur on the active mesh (or update the coat it has)"""

    bl_idname = "pelt.add_fur"
    bl_label = "Add Fur"
    bl_options = {"REGISTER", "UNDO"}

    preset: EnumProperty(name="Preset", items=_presets)
    shells: IntProperty(name="Shells", default=0, min=0, max=256, description="Texture slices and manual shell count (0 = preset's)")
    auto_shells: BoolProperty(name="Auto Shells", default=True)
    max_shells: IntProperty(name="Max Shells", default=0, min=0, max=256, description="Most shells Auto draws (0 = every slice)")
    height: FloatProperty(name="Height", default=0.0, min=0.0, subtype="DISTANCE", description="Fur height (0 = preset's)")
    resolution: IntProperty(name="Resolution", default=0, min=0, max=4096, description="Texels a tile (0 = preset's)")
    density: FloatProperty(name="Density", default=0.0, min=0.0, description="Hairs per unit area (0 = preset's)")
    fins: BoolProperty(name="Fins", default=True)
    silhouette_fins: BoolProperty(name="Silhouette Fins Only", default=False)
    fur_shadows: EnumProperty(name="Fur Shadows", items=FUR_SHADOWS, default="PROXY", description="What casts the coat's shadows")
    camera_culling: BoolProperty(name="Camera Culling", default=False, description="No fur where the scene camera cannot see it (adaptive mode only)")
    seed: IntProperty(name="Seed", default=0, min=0)

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def execute(self, context):
        overrides = {"auto_shells": self.auto_shells, "fins": self.fins, "silhouette_fins": self.silhouette_fins,
                     "fur_shadows": self.fur_shadows, "camera_culling": self.camera_culling, "seed": self.seed}
        for key in ("shells", "max_shells", "height", "resolution", "density"):
            value = getattr(self, key)
            if value:
                overrides["max_height" if key == "height" else key] = value
        prefs = _prefs(context)
        limit = prefs.vertex_limit if prefs else F.DEFAULT_VERTEX_LIMIT
        surface = context.active_object
        if F.is_coat(surface):
            surface = surface.pelt.surface
        try:
            with _Progress(context) as step:
                fur = F.create(context, surface, preset=self.preset, overrides=overrides, vertex_limit=limit, progress=step)
        except (F.PeltError, ValueError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Pelt: '{fur.name}' on '{surface.name}', textures {fur.pelt.texture_bytes / 2**20:.1f} MiB")
        return {"FINISHED"}


class _OnCoat:
    """Operators on the active coat (the fur object, or the surface it grows on)."""

    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _coat(context) is not None


class PELT_OT_rebuild(_OnCoat, bpy.types.Operator):
    """Regenerate the active coat's textures and materials from its settings"""

    bl_idname = "pelt.rebuild"
    bl_label = "Rebuild Fur"

    def execute(self, context):
        fur = _coat(context)
        try:
            with _Progress(context) as step:
                F.build(context, fur, step)
        except ValueError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class PELT_OT_remove_fur(_OnCoat, bpy.types.Operator):
    """Delete the active coat and every image, material and node group it made"""

    bl_idname = "pelt.remove_fur"
    bl_label = "Remove Fur"

    def execute(self, context):
        F.remove(_coat(context))
        return {"FINISHED"}


class PELT_OT_bake_to_mesh(_OnCoat, bpy.types.Operator):
    """Turn the active coat into a plain mesh, keeping UVs, attributes and materials (or, For Export,
    materials that glTF carries)"""

    bl_idname = "pelt.bake_to_mesh"
    bl_label = "Bake Fur to Mesh"

    export_ready: BoolProperty(
        name="For Export (glTF)",
        description="One image and Principled BSDF material per drawn shell and for the fins (alpha mode Blend), "
                    "which Blender's glTF exporter carries to game engines; the sheen becomes its average colour",
        default=False)

    def execute(self, context):
        try:
            mesh, stats = F.bake_to_mesh(context, _coat(context), export_ready=self.export_ready)
        except ValueError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        text = f"Pelt: baked {len(mesh.vertices):,} vertices"
        if stats:
            text += (f"; {stats['textures']} textures ({stats['texture_bytes'] / 2**20:.1f} MiB before mip maps), "
                     f"{stats['draw_calls']} draw calls")
        self.report({"INFO"}, text)
        return {"FINISHED"}


class PELT_OT_refresh_lights(bpy.types.Operator):
    """Pick up the scene's lights in every coat's sheen"""

    bl_idname = "pelt.refresh_lights"
    bl_label = "Refresh Fur Lights"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        changed, total = F.refresh_lights(context.scene)
        if total == 0:
            self.report({"ERROR"}, "Pelt: no coat in this scene to refresh")
            return {"CANCELLED"}
        lights = len(F.M.scene_lights(context.scene))
        if lights == 0:
            self.report({"WARNING"}, f"Pelt: the scene has no lights, so {total} coat(s) show no sheen (the sheen needs a lamp)")
        else:
            self.report({"INFO"}, f"Pelt: {changed} of {total} coat(s) updated for {lights} light(s)")
        return {"FINISHED"}


class PELT_OT_update_shot(bpy.types.Operator):
    """Measure the shell count every frame of the shot needs, for a stable topology in renders"""

    bl_idname = "pelt.update_shot"
    bl_label = "Update Shot"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        counts = F.scan_shot(context.scene)
        if not counts:
            self.report({"WARNING"}, "Pelt: no coat here uses Auto shells with stable topology (or the scene has no camera)")
            return {"CANCELLED"}
        self.report({"INFO"}, "Pelt: stable shells " + ", ".join(f"{k}: {v}" for k, v in counts.items()))
        return {"FINISHED"}


class PELT_OT_convert_to_curves(_OnCoat, bpy.types.Operator):
    """Make the coat's own strands as hair curves bound to the surface (the reference the shells
    approximate, and for close-ups): same roots, lengths, thickness, lean and curl"""

    bl_idname = "pelt.convert_to_curves"
    bl_label = "Convert to Curves"

    segments: IntProperty(name="Segments", description="Segments along each strand", default=8, min=1, max=64)
    limit: IntProperty(name="Curve Limit", description="Refuse coats that would make more curves than this",
                       default=2_000_000, min=1)

    def execute(self, context):
        from . import curves as CV
        try:
            obj, data = CV.convert(context, _coat(context), limit=self.limit, segments=self.segments)
        except ValueError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Pelt: {len(data['points']):,} curves in '{obj.name}'")
        return {"FINISHED"}


class PELT_OT_export_gltf(_OnCoat, bpy.types.Operator, ExportHelper):
    """Write the active coat and its surface to a binary glTF (baked for export on a copy: the scene is
    left as it was), with the coat's lookup texture beside it for an engine's sheen"""

    bl_idname = "pelt.export_gltf"
    bl_label = "Export Fur (glTF)"
    bl_options = {"REGISTER"}   # the scene is left as it was: nothing to undo
    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb", options={"HIDDEN"})
    include_surface: BoolProperty(name="Include Surface", description="Export the mesh the fur grows on too", default=True)

    def execute(self, context):
        try:
            stats = F.export_gltf(context, _coat(context), self.filepath, include_surface=self.include_surface)
        except ValueError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Pelt: wrote {stats['glb']} ({stats['textures']} textures, "
                              f"{stats['texture_bytes'] / 2**20:.1f} MiB, {stats['draw_calls']} draw calls)")
        return {"FINISHED"}


def menu_export(self, context):
    self.layout.operator(PELT_OT_export_gltf.bl_idname, text="Pelt Fur (.glb)")


CLASSES = (PELT_OT_add_fur, PELT_OT_rebuild, PELT_OT_remove_fur, PELT_OT_bake_to_mesh, PELT_OT_refresh_lights,
           PELT_OT_update_shot, PELT_OT_convert_to_curves, PELT_OT_export_gltf)
