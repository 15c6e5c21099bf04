"""Operators: add, bake, remove fur; presets; grooming; refresh lights, measure shots, convert to curves,
export glTF. Expected problems are reported, never raised."""

import math
import os

import numpy as np
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from .. import attributes as A
from .. import furgen
from .. import settings as S
from ..settings import FUR_SHADOWS
from ..shaders import materials as M
from . import curves as CV
from . import groom as GR
from . import live
from . import presets as P
from .coat import baking, build, life, shot, textures
from .coat.owners import PeltError, active_coat, coat_of, coats, is_coat, quiet
from .coat.params import params_of
from .package import ROOT_PACKAGE
from .props import preset_items


def _prefs(context):
    addon = context.preferences.addons.get(ROOT_PACKAGE)
    return addon.preferences if addon else None


_coat = active_coat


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
    """Grow shell-and-fin fur on every selected mesh (or update the coats they have)"""

    bl_idname = "pelt.add_fur"
    bl_label = "Add Fur"
    bl_options = {"REGISTER", "UNDO"}

    preset: EnumProperty(name="Preset", items=preset_items)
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
    skin_simplify: IntProperty(name="Simplify Skin", default=0, min=0, max=S.BY_KEY["skin_simplify"].limits["max"],
                               description="Grow from the skin un-subdivided this many times, each about halving its vertices "
                                           "(unset: a new coat's fits the Vertex Budget preference; a coat keeps its own)")

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def invoke(self, context, _event):
        """Clicked in the UI: the coats appear at once and bake in steps on a timer, so Blender never
        waits on the whole bake (a script's call, which runs execute, gets finished coats)."""
        return self.run(context, defer=True)

    def execute(self, context):
        return self.run(context, defer=False)

    def run(self, context, defer):
        overrides = {"auto_shells": self.auto_shells, "fins": self.fins, "silhouette_fins": self.silhouette_fins,
                     "fur_shadows": self.fur_shadows, "camera_culling": self.camera_culling, "seed": self.seed}
        for key in ("shells", "max_shells", "height", "resolution", "density"):
            value = getattr(self, key)
            if value:
                overrides["max_height" if key == "height" else key] = value
        prefs = _prefs(context)
        limit = prefs.vertex_limit if prefs else life.DEFAULT_VERTEX_LIMIT
        budget = prefs.vertex_budget if prefs else life.DEFAULT_VERTEX_BUDGET
        surfaces = _surfaces(context)
        if not surfaces:
            self.report({"ERROR"}, "Pelt: select a mesh object to grow fur on")
            return {"CANCELLED"}
        each, fitted = {}, []
        for surface in surfaces:   # every check first: one bad mesh changes nothing anywhere
            try:
                level, budgeted = self.skin_level(surface, overrides, budget)
                each[surface.name] = dict(overrides, skin_simplify=level)
                life.plan(surface, preset=self.preset, overrides=each[surface.name], vertex_limit=limit)
            except PeltError as e:
                self.report({"ERROR"}, f"Pelt: {e}")
                return {"CANCELLED"}
            if budgeted and level:
                fitted.append(f"'{surface.name}' Simplify Skin {level}")
        made = []
        try:
            with _Progress(context) as step:
                for i, surface in enumerate(surfaces):
                    part = (lambda v, i=i: step((i + v) / len(surfaces)))
                    made.append(life.create(context, surface, preset=self.preset, overrides=each[surface.name], vertex_limit=limit,
                                            progress=part, build=not defer))
                    if defer:
                        live.request(made[-1], delay=0.0)
        except (PeltError, ValueError) as e:   # not expected after plan(): report what was done
            self.report({"ERROR"}, f"Pelt: {e} (on '{surface.name}')")
            return {"FINISHED"} if made else {"CANCELLED"}
        names = ", ".join(f"'{f.name}'" for f in made)
        if fitted:
            self.report({"INFO"}, f"Pelt: {', '.join(fitted)}, to fit the Vertex Budget of {budget:,} (Preferences)")
        if defer:
            self.report({"INFO"}, f"Pelt: {names}: baking the textures in steps")
        else:
            self.report({"INFO"}, f"Pelt: {names}, textures {sum(f.pelt.texture_bytes for f in made) / 2**20:.1f} MiB")
        return {"FINISHED"}

    def skin_level(self, surface, overrides, budget):
        """Simplify Skin, and whether the budget chose it: the level asked for; else a coat's own; else
        the least that fits the budget."""
        if self.properties.is_property_set("skin_simplify"):
            return self.skin_simplify, False
        fur = coat_of(surface)
        if fur is not None:
            return fur.pelt.skin_simplify, False
        return life.budget_skin_level(surface, preset=self.preset, overrides=overrides, budget=budget), True


def _surfaces(context):
    """The meshes Add Fur works on: every selected mesh (a selected coat stands for its surface), the
    active object first; the active object alone if nothing is selected."""
    picked = [context.active_object] if context.active_object is not None else []
    picked += [o for o in context.selected_objects if o != context.active_object]
    out = []
    for obj in picked:
        if is_coat(obj):
            obj = obj.pelt.surface
        if obj is not None and obj not in out and (obj.type == "MESH" or obj == context.active_object):
            out.append(obj)
    return out


class _OnCoat:
    """Operators on the active coat (the fur object, or the surface it grows on)."""

    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _coat(context) is not None


class PELT_OT_bake_textures(_OnCoat, bpy.types.Operator):
    """Regenerate the active coat's textures, lookup texture and materials from its settings now
    (strand settings also rebake by themselves once they rest)"""

    bl_idname = "pelt.bake_textures"
    bl_label = "Bake Textures"

    def invoke(self, context, _event):
        """Clicked in the UI: the bake runs in steps on a timer (a script's call bakes at once)."""
        fur = _coat(context)
        try:
            params_of(fur.pelt)   # a bad setting is reported now, not on the timer
        except ValueError as e:
            self.report({"ERROR"}, f"Pelt: {e}")
            return {"CANCELLED"}
        live.request(fur, delay=0.0, force=True)
        self.report({"INFO"}, f"Pelt: baking '{fur.name}' in steps")
        return {"FINISHED"}

    def execute(self, context):
        fur = _coat(context)
        try:
            with _Progress(context) as step:
                build.build(context, fur, step, force=True)
        except ValueError as e:
            self.report({"ERROR"}, f"Pelt: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Pelt: baked '{fur.name}', {fur.pelt.baked_slices} slices, "
                              f"textures {fur.pelt.texture_bytes / 2**20:.1f} MiB")
        return {"FINISHED"}


class PELT_OT_remove_fur(_OnCoat, bpy.types.Operator):
    """Delete the active coat and every image, material and node group it made"""

    bl_idname = "pelt.remove_fur"
    bl_label = "Remove Fur"

    def execute(self, context):
        fur = _coat(context)
        name = fur.name
        life.remove(fur)
        self.report({"INFO"}, f"Pelt: removed '{name}'")
        return {"FINISHED"}


class PELT_OT_preset_apply(_OnCoat, bpy.types.Operator):
    """Give the active coat a preset: its strands, textures and look"""

    bl_idname = "pelt.preset_apply"
    bl_label = "Apply Fur Preset"

    name: StringProperty(name="Preset", description="One of FurGen's presets (bear, velvet, ...)", default="")
    filepath: StringProperty(name="File", subtype="FILE_PATH", description="A user preset file (JSON)", default="")

    def execute(self, context):
        fur = _coat(context)
        try:
            if self.filepath:
                label, params, look = P.read(self.filepath, fur.pelt)
            elif self.name in furgen.PRESETS:
                label, params, look = "", None, None
                with quiet(fur):
                    fur.pelt.preset = self.name
            else:
                raise ValueError(f"unknown preset '{self.name}'; have {', '.join(furgen.PRESETS)}")
            life.apply_preset(context, fur, params, look, label, build=False)
            live.request(fur, delay=0.0)
        except ValueError as e:
            self.report({"ERROR"}, f"Pelt: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Pelt: '{fur.name}' now wears '{label or self.name}' (its textures bake in steps)")
        return {"FINISHED"}


class PELT_OT_preset_add(_OnCoat, bpy.types.Operator):
    """Save the active coat's strands and look as a user preset (or remove the user preset it wears)"""

    bl_idname = "pelt.preset_add"
    bl_label = "Add Fur Preset"
    bl_options = {"REGISTER"}   # files, not scene data: nothing to undo

    name: StringProperty(name="Name", description="Name of the new preset", default="My Coat")
    remove_active: BoolProperty(name="Remove", description="Remove the user preset the coat wears instead", default=False,
                                options={"SKIP_SAVE"})

    def invoke(self, context, event):
        if self.remove_active:
            return self.execute(context)
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        fur = _coat(context)
        if self.remove_active:
            label = fur.pelt.preset_name
            path = next((p for name, p in P.user_presets() if name == label), None) if label else None
            if path is None:
                self.report({"ERROR"}, "Pelt: the coat wears no user preset to remove (FurGen's own stay)")
                return {"CANCELLED"}
            os.remove(path)
            fur.pelt.preset_name = ""
            self.report({"INFO"}, f"Pelt: removed preset '{label}'")
            return {"FINISHED"}
        try:
            path = P.write(self.name, fur)
        except (OSError, ValueError) as e:
            self.report({"ERROR"}, f"Pelt: {e}")
            return {"CANCELLED"}
        fur.pelt.preset_name = bpy.path.display_name(os.path.basename(path), title_case=False)
        self.report({"INFO"}, f"Pelt: saved preset '{self.name}' to {path}")
        return {"FINISHED"}


class PELT_OT_bake_motion(_OnCoat, bpy.types.Operator):
    """Bake the coat's inertia into the saved .blend, so every frame renders alone (on a farm, without
    Pelt) as it plays here; or free that bake"""

    bl_idname = "pelt.bake_motion"
    bl_label = "Bake Motion"

    free: BoolProperty(name="Free", description="Delete the bake instead", default=False, options={"SKIP_SAVE"})

    def execute(self, context):
        fur = _coat(context)
        try:
            with _Progress(context):
                frames = baking.bake_motion(context, fur, free=self.free)
        except ValueError as e:
            self.report({"ERROR"}, f"Pelt: {e}")
            return {"CANCELLED"}
        if self.free:
            self.report({"INFO"}, f"Pelt: freed the motion bake of '{fur.name}'")
        else:
            self.report({"INFO"}, f"Pelt: baked the motion of '{fur.name}', {frames} frames, packed into the file")
        return {"FINISHED"}


def _surface_of(context):
    fur = _coat(context)
    return fur, (fur.pelt.surface if fur is not None else None)


def _enter(context, surface, mode):
    """Make ``surface`` the active, selected object and switch to a paint mode."""
    if context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for o in context.selected_objects:
        o.select_set(False)
    context.view_layer.objects.active = surface
    surface.select_set(True)
    bpy.ops.object.mode_set(mode=mode)


class _Grooming(_OnCoat):
    """Operators that switch the active coat's surface to a paint mode."""

    @classmethod
    def poll(cls, context):
        fur, surface = _surface_of(context)
        return surface is not None and surface.type == "MESH" and context.mode in ("OBJECT", "PAINT_VERTEX", "PAINT_WEIGHT")


class PELT_OT_paint_comb(_Grooming, bpy.types.Operator):
    """Paint the hair direction: make the surface's comb map (a colour on face corners holding the
    direction in UV space, started from the Comb Angle) and switch to Vertex Paint"""

    bl_idname = "pelt.paint_comb"
    bl_label = "Paint Comb"

    def execute(self, context):
        fur, surface = _surface_of(context)
        s, me = fur.pelt, surface.data
        made = me.color_attributes.get(s.comb_map) is None
        if made:
            attr = me.color_attributes.new(s.comb_map, "FLOAT_COLOR", "CORNER")
            rgba = np.array([0.5 + 0.5 * math.cos(s.comb_angle), 0.5 + 0.5 * math.sin(s.comb_angle), 0.5, 1.0], np.float32)
            attr.data.foreach_set("color", np.tile(rgba, len(me.loops)))
        me.color_attributes.active_color = me.color_attributes[s.comb_map]
        _enter(context, surface, "VERTEX_PAINT")
        self.report({"INFO"}, f"Pelt: painting '{s.comb_map}' on '{surface.name}' (red = +U, green = +V, grey = no lean)"
                              + (", made from the Comb Angle" if made else ""))
        return {"FINISHED"}


class _PaintWeights(_Grooming):
    setting = ""
    group_name = ""

    def execute(self, context):
        fur, surface = _surface_of(context)
        s = fur.pelt
        name = getattr(s, self.setting) or self.group_name
        group = surface.vertex_groups.get(name)
        made = group is None
        if made:   # everywhere 1: nothing changes until painted
            group = surface.vertex_groups.new(name=name)
            group.add(range(len(surface.data.vertices)), 1.0, "REPLACE")
        if getattr(s, self.setting) != name:
            setattr(s, self.setting, name)
        surface.vertex_groups.active_index = group.index
        _enter(context, surface, "WEIGHT_PAINT")
        self.report({"INFO"}, f"Pelt: painting vertex group '{name}' on '{surface.name}'" + (" (made, all 1)" if made else ""))
        return {"FINISHED"}


class PELT_OT_paint_length(_PaintWeights, bpy.types.Operator):
    """Paint the fur's length: make the surface's length vertex group (all 1) and switch to Weight Paint"""

    bl_idname = "pelt.paint_length"
    bl_label = "Paint Length"
    setting = "length_map"
    group_name = A.LENGTH_GROUP


class PELT_OT_paint_density(_PaintWeights, bpy.types.Operator):
    """Paint where fur grows: make the surface's density vertex group (all 1) and switch to Weight Paint"""

    bl_idname = "pelt.paint_density"
    bl_label = "Paint Density"
    setting = "density_mask"
    group_name = A.DENSITY_GROUP


def _dominant(stats) -> str:
    """What an export-ready bake says of Surface Map variants, which glTF's materials cannot blend."""
    count = stats.get("variants", 1)
    return f"; each face takes the dominant of its {count} Surface Map variants (glTF cannot blend them)" if count > 1 else ""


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
            mesh, stats = baking.bake_to_mesh(context, _coat(context), export_ready=self.export_ready)
        except ValueError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        text = f"Pelt: baked {len(mesh.vertices):,} vertices"
        if stats:
            text += (f"; {stats['textures']} textures ({stats['texture_bytes'] / 2**20:.1f} MiB before mip maps), "
                     f"{stats['draw_calls']} draw calls{_dominant(stats)}")
        self.report({"INFO"}, text)
        return {"FINISHED"}


class PELT_OT_refresh_lights(bpy.types.Operator):
    """Pick up the scene's lights in every coat's sheen"""

    bl_idname = "pelt.refresh_lights"
    bl_label = "Refresh Fur Lights"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        furs = coats(context.scene)
        changed, total = textures.refresh_lights(context.scene, furs), len(furs)
        if total == 0:
            self.report({"ERROR"}, "Pelt: no coat in this scene to refresh")
            return {"CANCELLED"}
        lights = len(M.scene_lights(context.scene))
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
        counts = shot.scan_shot(context.scene)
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
    fins: BoolProperty(name="Fins", default=False,
                       description="Add the fins as a node of their own (\"<coat> Fins\"). glTF cannot fade them by angle: "
                                   "a stock importer shows them as cards, so use them with an engine module that fades "
                                   "them (engines/three/pelt.js for three.js)")

    def execute(self, context):
        try:
            stats = baking.export_gltf(context, _coat(context), self.filepath, include_surface=self.include_surface, fins=self.fins)
        except ValueError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Pelt: wrote {stats['glb']} ({stats['textures']} textures, "
                              f"{stats['texture_bytes'] / 2**20:.1f} MiB, {stats['draw_calls']} draw calls{_dominant(stats)})")
        return {"FINISHED"}


class PELT_OT_fur_from_curves(bpy.types.Operator):
    """Make or update the coat of the surface this hair groom is bound to so that it matches the groom:
    its density, length, direction, thickness, curl and colour, as maps on the surface and coat settings"""

    bl_idname = "pelt.fur_from_curves"
    bl_label = "Fur from Curves"
    bl_options = {"REGISTER", "UNDO"}

    preset: EnumProperty(name="Preset", items=preset_items,
                         description="Textures and look of a new coat (a coat the surface has keeps its own)")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return context.mode == "OBJECT" and obj is not None and obj.type == "CURVES"

    def execute(self, context):
        try:
            with _Progress(context) as step:
                prefs = _prefs(context)
                fur, result = GR.fur_from_curves(context, context.active_object, preset=self.preset, progress=step,
                                                 vertex_limit=prefs.vertex_limit if prefs else life.DEFAULT_VERTEX_LIMIT,
                                                 vertex_budget=prefs.vertex_budget if prefs else life.DEFAULT_VERTEX_BUDGET)
        except ValueError as e:
            self.report({"ERROR"}, f"Pelt: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Pelt: '{fur.name}' from {result.located:,} curves: {result.density:,.0f} hairs per unit area, "
                              f"height {result.max_height:.4g}")
        return {"FINISHED"}


def menu_export(self, context):
    self.layout.operator(PELT_OT_export_gltf.bl_idname, text="Pelt Fur (.glb)")


CLASSES = (PELT_OT_add_fur, PELT_OT_bake_textures, PELT_OT_remove_fur, PELT_OT_preset_apply, PELT_OT_preset_add,
           PELT_OT_paint_comb, PELT_OT_paint_length, PELT_OT_paint_density, PELT_OT_bake_motion, PELT_OT_bake_to_mesh, PELT_OT_refresh_lights,
           PELT_OT_update_shot, PELT_OT_convert_to_curves, PELT_OT_export_gltf, PELT_OT_fur_from_curves)
