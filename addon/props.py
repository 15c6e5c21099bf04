"""Settings of a coat, stored on its fur object (``object.pelt``), and the add-on preferences.

Every setting a user changes is made here from its row in ``settings.py`` (name, default, range, help,
and the change it triggers: a function of ``addon/changes.py``); the per-strand groups come from
FurGen's SPECS (addon/strand_props.py). What is declared by hand below is Pelt's own state: what the
coat was baked from and the datablocks it holds.

A coat holds its datablocks through ID pointers (``*_image``, ``shell_materials``, …): that is what
keeps them alive (a pointer is a user, saved with the file, also where Pelt is not installed) and how
Pelt finds them. Their names are for people only.
"""

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, PointerProperty, StringProperty)

from .. import furgen
from .. import settings as S
from . import changes, strand_props
from .coat.life import DEFAULT_VERTEX_BUDGET, DEFAULT_VERTEX_LIMIT
from .coat.owners import listening
from .package import ROOT_PACKAGE

_PRESET_ITEMS = []   # Blender keeps no reference to dynamic enum strings: hold them here


def preset_items(_self, _context):
    if not _PRESET_ITEMS:
        _PRESET_ITEMS.extend((k, k.title(), furgen.PRESET_DESCRIPTIONS[k]) for k in furgen.PRESETS)
    return _PRESET_ITEMS


def _callback(redo):
    """The update callback of a setting whose change is ``redo``: ``changes.<redo>(coat, context)`` while
    the coat is listening (not while Pelt writes its settings in bulk)."""
    act = getattr(changes, redo)

    def update(self, context):
        if listening(self.id_data):
            act(self.id_data, context)
    return update


def _property(row):
    """The bpy property of a settings row."""
    limits = dict(row.limits)
    kw = {"name": row.name, "description": row.help}
    if row.redo is not None:
        kw["update"] = _callback(row.redo)
    if row.hidden:
        kw["options"] = {"HIDDEN"}
    if "subtype" in limits and row.kind in ("float", "vector", "color"):
        kw["subtype"] = limits["subtype"]
    for key in ("min", "max", "soft_max"):
        if key in limits and row.kind in ("float", "int", "color"):
            kw[key] = limits[key]
    if row.kind == "float":
        return FloatProperty(default=row.default, **kw)
    if row.kind == "int":
        return IntProperty(default=row.default, **kw)
    if row.kind == "bool":
        return BoolProperty(default=row.default, **kw)
    if row.kind == "enum":
        return EnumProperty(items=limits["items"], default=row.default, **kw)
    if row.kind == "string":
        return StringProperty(default=row.default, **kw)
    if row.kind == "object":
        return PointerProperty(type=bpy.types.Object, **kw)
    if row.kind == "image":
        return PointerProperty(type=bpy.types.Image, **kw)
    if row.kind == "vector":
        return FloatVectorProperty(size=3, default=row.default, **kw)
    if row.kind == "color":
        return FloatVectorProperty(size=3, default=row.default, **kw)
    raise ValueError(f"settings row {row.key}: unknown kind {row.kind!r}")


class PELT_PG_image_ref(bpy.types.PropertyGroup):
    image: PointerProperty(type=bpy.types.Image)


class PELT_PG_material_ref(bpy.types.PropertyGroup):
    material: PointerProperty(type=bpy.types.Material)


class PELT_PG_fur(bpy.types.PropertyGroup):
    is_fur: BoolProperty(name="Is Pelt Fur", default=False, options={"HIDDEN"})
    preset: EnumProperty(name="Preset", items=preset_items, update=_callback("preset"),
                         description="Coat the textures start from: choosing one rebuilds the coat with its strands, height and look")
    params_json: StringProperty(name="FurGen Parameters", options={"HIDDEN"})
    preset_name: StringProperty(name="Preset Name", default="", options={"HIDDEN"},
                                description="The user preset the coat was last given (empty: its Preset)")
    strand_settings: BoolProperty(default=False, options={"HIDDEN"},
                                  description="The per-strand settings hold the coat's strands (files from before them: params_json)")
    color_error: StringProperty(name="Colour Error", default="", options={"HIDDEN"},
                                description="Why Colour Source could not be read (empty: it was)")
    bake_error: StringProperty(name="Bake Error", default="", options={"HIDDEN"},
                               description="Why the last automatic rebake was refused (the textures are as they were)")
    texture_bytes: IntProperty(name="Texture Bytes", default=0, options={"HIDDEN"})
    scanned_shot: StringProperty(name="Scanned Shot", default="", options={"HIDDEN"},
                                 description="What the stable count was measured for (frames, camera): a change asks for a new scan")
    shadow_proxy: PointerProperty(type=bpy.types.Object, options={"HIDDEN"}, description="The shadow-only proxy object (Proxy mode)")
    shadow_material: PointerProperty(type=bpy.types.Material, options={"HIDDEN"})
    motion_baked: BoolProperty(name="Motion Baked", default=False, options={"HIDDEN"},
                               description="The inertia simulation is baked into the file (set by Bake Motion)")
    # what the coat owns (ID pointers: users, saved, found without names)
    shell_images: CollectionProperty(type=PELT_PG_image_ref, options={"HIDDEN"})
    fin_image: PointerProperty(type=bpy.types.Image, options={"HIDDEN"})
    color_image: PointerProperty(type=bpy.types.Image, options={"HIDDEN"})
    # Surface Map variants past the first: per variant its shell images, then its colour and fin images
    variant_images: CollectionProperty(type=PELT_PG_image_ref, options={"HIDDEN"})
    variant_levels: StringProperty(options={"HIDDEN"}, description="The map levels the variants were baked at (JSON, one list per map)")
    lut: PointerProperty(type=bpy.types.Image, options={"HIDDEN"})
    lights: PointerProperty(type=bpy.types.NodeTree, options={"HIDDEN"})
    shell_materials: CollectionProperty(type=PELT_PG_material_ref, options={"HIDDEN"})
    fin_material: PointerProperty(type=bpy.types.Material, options={"HIDDEN"})
    wrapper: PointerProperty(type=bpy.types.NodeTree, options={"HIDDEN"})
    # what the textures were baked as
    fin_brightness: FloatProperty(default=0.8, options={"HIDDEN"})
    baked_slices: IntProperty(default=0, options={"HIDDEN"}, description="Slices the shell images hold")
    slice_depths: StringProperty(options={"HIDDEN"}, description="Mean optical depth of each baked slice (JSON)")
    texture_key: StringProperty(options={"HIDDEN"})
    lut_key: StringProperty(options={"HIDDEN"})
    material_key: StringProperty(options={"HIDDEN"})


# before registration: Blender reads them then
GENERATED = {row.key: _property(row) for row in S.SETTINGS if row.key is not None}
PELT_PG_fur.__annotations__.update(GENERATED)
PELT_PG_fur.__annotations__.update(strand_props.annotations())


class PELT_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ROOT_PACKAGE
    vertex_limit: IntProperty(name="Vertex Limit", default=DEFAULT_VERTEX_LIMIT, min=1000,
                              description="Refuse coats whose evaluated mesh would exceed this many vertices")
    vertex_budget: IntProperty(name="Vertex Budget", default=DEFAULT_VERTEX_BUDGET, min=0,
                               description="Add Fur simplifies a new coat's skin (Simplify Skin) until its coat fits this "
                                           "many vertices, unless told a level (0 = never)")

    def draw(self, _context):
        self.layout.prop(self, "vertex_limit")
        self.layout.prop(self, "vertex_budget")


CLASSES = (PELT_PG_image_ref, PELT_PG_material_ref, *strand_props.CLASSES, PELT_PG_fur, PELT_AP_preferences)


def register_properties():
    bpy.types.Object.pelt = PointerProperty(type=PELT_PG_fur)


def unregister_properties():
    del bpy.types.Object.pelt
