"""Settings of a coat, stored on its fur object (``object.pelt``) and the add-on preferences."""

import math

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, PointerProperty, StringProperty

ROOT_PACKAGE = __package__.rpartition(".")[0]


_PRESET_ITEMS = []   # Blender keeps no reference to dynamic enum strings: hold them here


def _presets(_self, _context):
    from .. import furgen
    if not _PRESET_ITEMS:
        _PRESET_ITEMS.extend((k, k.title(), furgen.PRESET_DESCRIPTIONS[k]) for k in furgen.PRESETS)
    return _PRESET_ITEMS


def _geometry(self, _context):
    from . import fur
    if fur.listening(self.id_data):
        fur.sync_geometry(self.id_data)


def _materials(self, context):
    from . import fur
    if fur.listening(self.id_data):
        fur.sync_materials(self.id_data, context)


def _shininess(self, context):
    from . import bake, fur
    if fur.listening(self.id_data):
        if fur.sharers(self.id_data):
            fur.build(context, self.id_data)   # the lookup texture is shared: get one of its own
        else:
            bake.rebake_lut(fur.owner_of(self.id_data), self.shininess)


_RES = [(str(2 ** k), f"{2 ** k}", f"{2 ** k} x {2 ** k} texels a tile") for k in range(4, 13)]


class PELT_PG_fur(bpy.types.PropertyGroup):
    is_fur: BoolProperty(name="Is Pelt Fur", default=False, options={"HIDDEN"})
    surface: PointerProperty(name="Surface", type=bpy.types.Object, description="Mesh the fur grows on", update=_geometry)
    preset: EnumProperty(name="Preset", items=_presets, description="Coat the textures start from")
    params_json: StringProperty(name="FurGen Parameters", options={"HIDDEN"})
    seed: IntProperty(name="Seed", default=0, min=0, description="Random seed of the strands")
    # texture (rebake) settings
    slices: IntProperty(name="Texture Slices", default=32, min=1, max=256, description="Slices baked into the shell textures")
    resolution: EnumProperty(name="Resolution", items=_RES, default="512", description="Texels a tile")
    density: FloatProperty(name="Density", default=96000.0, min=0.0, description="Hairs per unit area")
    tile_size: FloatProperty(name="Tile Size", default=0.25, min=1e-6, subtype="DISTANCE", update=_geometry,
                             description="Side of one texture tile on the surface")
    texture_lod: IntProperty(name="Texture Level of Detail", default=0, min=0, max=8,
                             description="Bake this mip level instead of full resolution (0 = full)")
    texture_bytes: IntProperty(name="Texture Bytes", default=0, options={"HIDDEN"})
    # live geometry
    height: FloatProperty(name="Height", default=0.08, min=0.0, soft_max=1.0, subtype="DISTANCE", update=_geometry,
                          description="Fur height above the skin")
    shells: IntProperty(name="Shells", default=32, min=1, max=256, update=_geometry, description="Shell count when Auto is off")
    auto_shells: BoolProperty(name="Auto Shells", default=True, update=_geometry,
                              description="Shell count from the fur's projected height for the scene camera")
    min_shells: IntProperty(name="Min Shells", default=4, min=1, max=256, update=_geometry)
    max_shells: IntProperty(name="Max Shells", default=64, min=1, max=256, update=_geometry)
    pixels_per_shell: FloatProperty(name="Pixels per Shell", default=1.0, min=0.05, max=64.0, update=_geometry,
                                    description="On-screen spacing of neighbouring shells in Auto mode")
    fins: BoolProperty(name="Fins", default=True, update=_geometry, description="Strand cards on edges for the silhouette")
    silhouette_fins: BoolProperty(name="Silhouette Fins Only", default=True, update=_geometry,
                                  description="Make fins only near the silhouette seen from the scene camera")
    fin_margin: FloatProperty(name="Fin Margin", default=0.25, min=0.0, max=1.0, update=_geometry)
    density_mask: StringProperty(name="Density Mask", default="", update=_geometry,
                                 description="Vertex group or attribute: no fur where it is zero")
    length_map: StringProperty(name="Length Map", default="", update=_geometry,
                               description="Vertex group or attribute scaling the height: no fur where it is zero")
    uv_map: StringProperty(name="UV Map", default="UVMap", update=_geometry)
    uv_scale: FloatProperty(name="UV Scale", default=4.0, min=0.0, update=_geometry, description="Tiles per UV unit")
    tilt: FloatProperty(name="Comb Tilt", default=0.35, min=0.0, max=math.pi / 2, subtype="ANGLE", update=_geometry)
    # live material
    root_color: FloatVectorProperty(name="Root Color", subtype="COLOR", size=3, min=0, max=1, default=(0.06, 0.035, 0.02), update=_materials)
    tip_color: FloatVectorProperty(name="Tip Color", subtype="COLOR", size=3, min=0, max=1, default=(0.42, 0.27, 0.14), update=_materials)
    self_shadow: FloatProperty(name="Self Shadow", default=0.35, min=0.0, max=1.0, update=_materials,
                               description="Brightness at the roots, standing in for hair shadowing hair")
    sheen_strength: FloatProperty(name="Sheen", default=0.6, min=0.0, soft_max=4.0, update=_materials)
    shininess: FloatProperty(name="Shininess", default=60.0, min=1.0, max=10000.0, update=_shininess,
                             description="Narrowness of the anisotropic highlight (rebakes the small lookup texture)")
    shell_fade_angle: FloatProperty(name="Shell Fade Angle", default=math.radians(12), min=0.0, max=math.pi / 2,
                                    subtype="ANGLE", update=_materials)
    fin_fade_angle: FloatProperty(name="Fin Fade Angle", default=math.radians(25), min=0.0, max=math.pi / 2,
                                  subtype="ANGLE", update=_materials)


class PELT_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ROOT_PACKAGE
    vertex_limit: IntProperty(name="Vertex Limit", default=20_000_000, min=1000,
                              description="Refuse coats whose evaluated mesh would exceed this many vertices")

    def draw(self, _context):
        self.layout.prop(self, "vertex_limit")


CLASSES = (PELT_PG_fur, PELT_AP_preferences)


def register_properties():
    bpy.types.Object.pelt = PointerProperty(type=PELT_PG_fur)


def unregister_properties():
    del bpy.types.Object.pelt
