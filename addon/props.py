"""Settings of a coat, stored on its fur object (``object.pelt``), and the add-on preferences.

A coat holds its datablocks through ID pointers (``PELT_PG_fur`` ``*_image``, ``shell_materials``, …):
that is what keeps them alive (a pointer is a user, saved with the file, also where Pelt is not
installed) and how Pelt finds them. Their names are for people only.
"""

import math

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, PointerProperty, StringProperty)

from . import strand_props

ROOT_PACKAGE = __package__.rpartition(".")[0]


_PRESET_ITEMS = []   # Blender keeps no reference to dynamic enum strings: hold them here


def _presets(_self, _context):
    from .. import furgen
    if not _PRESET_ITEMS:
        _PRESET_ITEMS.extend((k, k.title(), furgen.PRESET_DESCRIPTIONS[k]) for k in furgen.PRESETS)
    return _PRESET_ITEMS


def _calls(action):
    """An update callback that runs ``fur.<action>(coat)`` when the coat is listening (not while Pelt
    writes its settings in bulk)."""
    def update(self, _context):
        from . import fur
        if fur.listening(self.id_data):
            getattr(fur, action)(self.id_data)
    return update


_geometry = _calls("sync_geometry")
_textures = _calls("strands_changed")
_tile = _calls("tile_changed")
_uv = _calls("uv_changed")
_motion = _calls("sync_motion")
_shadows = _calls("sync_shadows")
_materials = _calls("sync_materials")


def _shot(self, context):
    from . import fur
    if fur.listening(self.id_data):
        fur.sync_geometry(self.id_data)
        fur.scan_shot(context.scene, [self.id_data])


def _preset(self, context):
    from . import fur
    if fur.listening(self.id_data):
        try:
            fur.apply_preset(context, self.id_data, defer=True)
        except ValueError as e:
            self.bake_error = str(e)


def _shininess(self, context):
    from . import fur
    if fur.listening(self.id_data):
        fur.rebake_lut(self.id_data, context.scene)


_RES = [(str(2 ** k), f"{2 ** k}", f"{2 ** k} x {2 ** k} texels a tile") for k in range(4, 13)]
FUR_SHADOWS = [
    ("NONE", "None", "The coat casts no shadow (the skin still does)", 0),
    ("PROXY", "Proxy", "One shadow-only shell at half the fur height casts for the whole coat, on other objects "
                       "and the coat's far side: about the price of None in EEVEE", 1),
    ("FULL", "Full", "Every shell and fin casts: strand-level self-shadowing, for up to several times the render time "
                     "in EEVEE (more with samples and shells)", 2),
]
STABLE_MODES = [
    ("OFF", "Off", "Every frame builds the shells and fins its camera needs (the topology may change)", 0),
    ("RENDERS", "Renders", "Renders build the shot's largest shell count and every fin on every frame; the viewport adapts", 1),
    ("ALWAYS", "Always", "Viewport and renders keep the shot's fixed shell count and fin set", 2),
]


class PELT_PG_image_ref(bpy.types.PropertyGroup):
    image: PointerProperty(type=bpy.types.Image)


class PELT_PG_material_ref(bpy.types.PropertyGroup):
    material: PointerProperty(type=bpy.types.Material)


class PELT_PG_fur(bpy.types.PropertyGroup):
    is_fur: BoolProperty(name="Is Pelt Fur", default=False, options={"HIDDEN"})
    surface: PointerProperty(name="Surface", type=bpy.types.Object, description="Mesh the fur grows on", update=_geometry)
    preset: EnumProperty(name="Preset", items=_presets, update=_preset,
                         description="Coat the textures start from: choosing one rebuilds the coat with its strands, height and look")
    params_json: StringProperty(name="FurGen Parameters", options={"HIDDEN"})
    preset_name: StringProperty(name="Preset Name", default="", options={"HIDDEN"},
                                description="The user preset the coat was last given (empty: its Preset)")
    seed: IntProperty(name="Seed", default=0, min=0, update=_textures, description="Random seed of the strands (rebakes the textures)")
    # texture settings: a change rebakes the textures by itself, debounced (addon/live.py)
    slices: IntProperty(name="Texture Slices", default=32, min=1, max=256, update=_textures,
                        description="Slices baked into the shell textures: the most shells the coat can draw (count)")
    resolution: EnumProperty(name="Resolution", items=_RES, default="512", update=_textures, description="Texels a tile")
    density: FloatProperty(name="Density", default=96000.0, min=0.0, max=1e12, soft_max=1e6, update=_textures,
                           description="Hairs per unit area (per square surface unit)")
    tile_size: FloatProperty(name="Tile Size", default=0.25, min=1e-6, max=1e6, soft_max=2.0, subtype="DISTANCE", update=_tile,
                             description="Side of one texture tile on the surface (surface units; rebakes the textures)")
    texture_lod: IntProperty(name="Texture Level of Detail", default=0, min=0, max=8, update=_textures,
                             description="Bake this mip level instead of full resolution (0 = full; each level halves the side)")
    color_variation: FloatProperty(name="Color Variation", default=0.3, min=0.0, max=1.0, subtype="FACTOR", update=_textures,
                                   description="How much a strand's shade value darkens it (fraction; rebakes the textures)")
    strand_settings: BoolProperty(default=False, options={"HIDDEN"},
                                  description="The per-strand settings hold the coat's strands (files from before them: params_json)")
    bake_error: StringProperty(name="Bake Error", default="", options={"HIDDEN"},
                               description="Why the last automatic rebake was refused (the textures are as they were)")
    texture_bytes: IntProperty(name="Texture Bytes", default=0, options={"HIDDEN"})
    # live geometry
    height: FloatProperty(name="Height", default=0.08, min=0.0, soft_max=1.0, subtype="DISTANCE", update=_shot,
                          description="Fur height above the skin (surface units)")
    render_shells: IntProperty(name="Render Shells", default=32, min=1, max=256, update=_geometry,
                               description="Shells drawn in renders when Auto is off (at most the texture slices)")
    viewport_shells: IntProperty(name="Viewport Shells", default=16, min=1, max=256, update=_geometry,
                                 description="Shells drawn in the viewport when Auto is off (at most the texture slices)")
    auto_shells: BoolProperty(name="Auto Shells", default=True, update=_shot,
                              description="Shell count from the fur's projected height for the scene camera")
    min_shells: IntProperty(name="Min Shells", default=4, min=1, max=256, update=_shot, description="Fewest shells Auto draws (count)")
    max_shells: IntProperty(name="Max Shells", default=32, min=1, max=256, update=_shot,
                            description="Most shells Auto draws (count; at most the texture slices)")
    pixels_per_shell: FloatProperty(name="Pixels per Shell", default=1.0, min=0.05, max=64.0, update=_shot,
                                    description="On-screen spacing of neighbouring shells in Auto mode (pixels): higher is faster and coarser")
    stable_mode: EnumProperty(name="Stable Topology", items=STABLE_MODES, default="RENDERS", update=_shot,
                              description="Keep the coat's vertex count fixed across the shot (needed for motion blur)")
    stable_shells: IntProperty(name="Stable Shells", default=0, min=0, max=256, options={"HIDDEN"},
                               description="Shells built in stable mode: the shot's largest Auto count (set by Pelt)")
    shot_start: IntProperty(name="Shot Start", default=0, update=_shot,
                            description="First frame of the shot the stable count covers (Start = End = 0: the scene's range)")
    shot_end: IntProperty(name="Shot End", default=0, update=_shot, description="Last frame of the shot the stable count covers")
    scanned_shot: StringProperty(name="Scanned Shot", default="", options={"HIDDEN"},
                                 description="What the stable count was measured for (frames, camera): a change asks for a new scan")
    fins: BoolProperty(name="Fins", default=True, update=_geometry, description="Strand cards on the edges, for the silhouette")
    silhouette_fins: BoolProperty(name="Silhouette Fins Only", default=False, update=_geometry,
                                  description="Viewport speed-up: fins only where the fin material shows them for the scene camera "
                                              "(switches fins per frame, so stable renders keep every edge)")
    fur_shadows: EnumProperty(name="Fur Shadows", items=FUR_SHADOWS, default="PROXY", update=_shadows,
                              description="What casts the coat's shadows (measured in benchmarks/tradeoff.py)")
    shadow_proxy: PointerProperty(type=bpy.types.Object, options={"HIDDEN"}, description="The shadow-only proxy object (Proxy mode)")
    shadow_material: PointerProperty(type=bpy.types.Material, options={"HIDDEN"})
    camera_culling: BoolProperty(name="Camera Culling", default=False, update=_geometry,
                                 description="No fur on skin faces turned away from or outside the scene camera, but for a margin "
                                             "at the silhouette (adaptive mode only: stable renders keep every face)")
    cull_margin: FloatProperty(name="Cull Margin", default=math.radians(30), min=0.0, max=math.pi / 2, subtype="ANGLE", update=_geometry,
                               description="Faces turned up to this angle past edge-on keep their fur, which still shows over the silhouette")
    density_mask: StringProperty(name="Density Mask", default="", update=_geometry,
                                 description="Vertex group or attribute: no fur where it is zero")
    length_map: StringProperty(name="Length Map", default="", update=_shot,
                               description="Vertex group or attribute scaling the height: no fur where it is zero")
    uv_map: StringProperty(name="UV Map", default="UVMap", update=_uv,
                           description="The surface's UV map the tiles follow (the active one when the coat was made)")
    uv_scale: FloatProperty(name="UV Scale", default=4.0, min=0.0, update=_geometry, options={"HIDDEN"},
                            description="Tiles per UV unit (set by Pelt from the UV map and the tile size)")
    comb_angle: FloatProperty(name="Comb Angle", default=0.0, subtype="ANGLE", update=_geometry,
                              description="Hair direction in UV space where no comb map is painted (0 = towards +U)")
    comb_map: StringProperty(name="Comb Map", default="pelt_comb", update=_geometry,
                             description="Colour attribute on the surface's face corners painting the hair direction in UV space")
    lean: FloatProperty(name="Lean", default=0.0, min=0.0, options={"HIDDEN"},
                        description="The strands' mean sideways reach per unit of height (from the bake)")
    # motion (addon/motion.py): every amount 0 = no motion modifier at all
    motion_droop: FloatProperty(name="Droop", default=0.0, min=0.0, max=1.0, subtype="FACTOR", update=_motion,
                                description="How far tips sag along the skin towards Gravity (fraction of the fur height; 0 = off)")
    motion_stiffness: FloatProperty(name="Stiffness", default=0.0, min=0.0, max=1.0, subtype="FACTOR", update=_motion,
                                    description="Where strands bend under droop, wind and inertia: 0 evenly along their length, 1 near the tip")
    motion_gravity: FloatVectorProperty(name="Gravity", size=3, default=(0.0, 0.0, -1.0), subtype="XYZ", update=_motion,
                                        description="Direction the fur droops towards (world space)")
    motion_wind: FloatProperty(name="Wind", default=0.0, min=0.0, max=1.0, subtype="FACTOR", update=_motion,
                               description="How far an average gust moves the tips (fraction of the fur height; 0 = off)")
    motion_wind_direction: FloatVectorProperty(name="Wind Direction", size=3, default=(1.0, 0.0, 0.0), subtype="XYZ", update=_motion,
                                               description="Where the wind blows (world space)")
    motion_gust_size: FloatProperty(name="Gust Size", default=1.0, min=1e-4, soft_max=10.0, subtype="DISTANCE", update=_motion,
                                    description="Size of a gust (world units): patches this far apart move differently")
    motion_gust_speed: FloatProperty(name="Gust Speed", default=1.0, min=0.0, max=100.0, update=_motion,
                                     description="How fast the gusts change (noise cycles per second)")
    motion_inertia: FloatProperty(name="Inertia", default=0.0, min=0.0, max=1.0, subtype="FACTOR", update=_motion,
                                  description="How much the tips lag behind the surface's motion and spring back (0 = off)")
    motion_spring: FloatProperty(name="Spring", default=2.0, min=0.0, max=50.0, soft_max=10.0, update=_motion,
                                 description="Natural frequency of the tips' spring (Hz): higher springs back faster")
    motion_damping: FloatProperty(name="Damping", default=0.3, min=0.0, max=10.0, soft_max=2.0, update=_motion,
                                  description="Damping ratio of the tips' spring (1 = critical: no overshoot)")
    motion_baked: BoolProperty(name="Motion Baked", default=False, options={"HIDDEN"},
                               description="The inertia simulation is baked into the file (set by Bake Motion)")
    # live material
    root_color: FloatVectorProperty(name="Root Color", subtype="COLOR", size=3, min=0, max=1, default=(0.06, 0.035, 0.02), update=_materials,
                                    description="Hair colour at the root (linear RGB)")
    tip_color: FloatVectorProperty(name="Tip Color", subtype="COLOR", size=3, min=0, max=1, default=(0.42, 0.27, 0.14), update=_materials,
                                   description="Hair colour at the tip (linear RGB)")
    self_shadow: FloatProperty(name="Self Shadow", default=0.35, min=0.0, max=1.0, update=_materials,
                               description="Brightness at the roots (fraction), standing in for hair shadowing hair")
    sheen_strength: FloatProperty(name="Sheen", default=0.6, min=0.0, soft_max=4.0, update=_materials,
                                  description="Strength of the anisotropic highlight (multiplier)")
    sheen_shadowing: FloatProperty(name="Sheen in Shadow", default=1.0, min=0.0, max=1.0, update=_materials,
                                   description="How much shadows dim the sheen (1 = fully, 0 = the sheen ignores shadows)")
    shininess: FloatProperty(name="Shininess", default=60.0, min=1.0, max=10000.0, soft_max=1000.0, update=_shininess,
                             description="Narrowness of the anisotropic highlight (Kajiya-Kay exponent; rebakes only the small lookup texture)")
    shell_fade_angle: FloatProperty(name="Shell Fade Angle", default=math.radians(12), min=0.0, max=math.pi / 2,
                                    subtype="ANGLE", update=_materials, description="Shells fade out within this angle of edge-on")
    fin_fade_angle: FloatProperty(name="Fin Fade Angle", default=math.radians(25), min=0.0, max=math.pi / 2,
                                  subtype="ANGLE", update=_materials, description="Fins fade in within this angle of edge-on")
    # what the coat owns (ID pointers: users, saved, found without names)
    shell_images: CollectionProperty(type=PELT_PG_image_ref, options={"HIDDEN"})
    fin_image: PointerProperty(type=bpy.types.Image, options={"HIDDEN"})
    color_image: PointerProperty(type=bpy.types.Image, options={"HIDDEN"})
    lut: PointerProperty(type=bpy.types.Image, options={"HIDDEN"})
    lights: PointerProperty(type=bpy.types.NodeTree, options={"HIDDEN"})
    shell_materials: CollectionProperty(type=PELT_PG_material_ref, options={"HIDDEN"})
    fin_material: PointerProperty(type=bpy.types.Material, options={"HIDDEN"})
    wrapper: PointerProperty(type=bpy.types.NodeTree, options={"HIDDEN"})
    fin_brightness: FloatProperty(default=0.8, options={"HIDDEN"})
    baked_slices: IntProperty(default=0, options={"HIDDEN"}, description="Slices the shell images hold")
    slice_depths: StringProperty(options={"HIDDEN"}, description="Mean optical depth of each baked slice (JSON)")
    texture_key: StringProperty(options={"HIDDEN"})
    lut_key: StringProperty(options={"HIDDEN"})
    material_key: StringProperty(options={"HIDDEN"})


PELT_PG_fur.__annotations__.update(strand_props.annotations())   # before registration: Blender reads them then


class PELT_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ROOT_PACKAGE
    vertex_limit: IntProperty(name="Vertex Limit", default=20_000_000, min=1000,
                              description="Refuse coats whose evaluated mesh would exceed this many vertices")

    def draw(self, _context):
        self.layout.prop(self, "vertex_limit")


CLASSES = (PELT_PG_image_ref, PELT_PG_material_ref, *strand_props.CLASSES, PELT_PG_fur, PELT_AP_preferences)


def register_properties():
    bpy.types.Object.pelt = PointerProperty(type=PELT_PG_fur)


def unregister_properties():
    del bpy.types.Object.pelt
