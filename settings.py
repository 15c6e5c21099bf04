"""Every coat setting described once: its property (name, default, range, help, what a change redoes) and
the node-group inputs it reaches. ``addon/props.py`` makes the coat's properties from these rows, the
node groups declare their inputs from them, and the syncs push them; a FurGen parameter takes its
name, range, default and help from ``furgen.params.SPECS``.

bpy-free, so that the shaders, the geometry and the add-on all read the same table.

Groups of inputs: ``COAT`` (the coat's and the shadow proxy's Geometry Nodes modifier), ``MOTION``
(the motion modifier) and ``LOOK`` (the fur shading group, fed from the coat object's attributes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from .furgen.params import SPECS
from . import attributes as A

COAT, MOTION, LOOK = "coat", "motion", "look"

# what a change redoes (addon/changes.py has one function for each)
GEOMETRY = "geometry"   # the modifier inputs only
SHOT = "shot"           # the inputs, and the shot's stable count measured again
TEXTURES = "textures"   # a debounced rebake of the textures
TILE = "tile"           # a new UV scale for the tile size, and a rebake
UV = "uv"               # a new UV scale for another UV map
MOTION_PARTS = "motion"  # the motion modifier's parts and inputs
SHADOWS = "shadows"     # what casts the coat's shadows
LOOK_ONLY = "look"      # the object attributes the materials read
COLOR = "color"         # the surface colour read again (an image sampled at the skin's points), inputs and look
SHININESS = "shininess"  # the lookup texture only

STABLE_MODES = [
    ("OFF", "Off", "Every frame builds the shells and fins its camera needs (the topology may change)", 0),
    ("RENDERS", "Renders", "Renders build the shot's largest shell count and every fin on every frame; the viewport adapts", 1),
    ("ALWAYS", "Always", "Viewport and renders keep the shot's fixed shell count and fin set", 2),
]
FUR_SHADOWS = [
    ("NONE", "None", "The coat casts no shadow (the skin still does)", 0),
    ("PROXY", "Proxy", "One shadow-only shell at half the fur height casts for the whole coat, on other objects "
                       "and the coat's far side: about the price of None in EEVEE", 1),
    ("FULL", "Full", "Every shell and fin casts: strand-level self-shadowing, for up to several times the render time "
                     "in EEVEE (more with samples and shells)", 2),
]
COLOR_SOURCES = [
    ("COAT", "Coat", "The coat's own Root and Tip colours", 0),
    ("IMAGE", "Image", "An image read through the surface's UV map (the coat's): root colour; the tip is it times Tip Tint", 1),
    ("ATTRIBUTE", "Attribute", "A colour attribute of the surface: root colour; the tip is it times Tip Tint", 2),
]


def color_map_name(settings) -> str:
    """The surface attribute the coat reads its colour from ("" for the coat's own colours)."""
    source = settings.color_source
    return A.SURFACE_COLOR if source == "IMAGE" else (settings.color_attribute if source == "ATTRIBUTE" else "")


RESOLUTIONS = [(str(2 ** k), f"{2 ** k}", f"{2 ** k} x {2 ** k} texels a tile") for k in range(4, 13)]


@dataclass(frozen=True)
class Setting:
    """One row: a coat property (``key``; None for an input no property holds) and its inputs.

    kind: "float", "int", "bool", "enum", "string", "object", "vector" or "color".
    limits: the property's min, max, soft_max, subtype and enum items (the inputs take min, max and
    subtype from them too).
    inputs: {group: input name} of the node groups it reaches.
    to_input: (value, coat settings) -> the input's value, where it is not the value itself.
    value: (coat settings) -> the input's value, for an input no property holds (None: set elsewhere).
    """

    key: str | None
    kind: str
    name: str
    default: object
    help: str
    redo: str | None = None
    inputs: dict = field(default_factory=dict)
    limits: dict = field(default_factory=dict)
    hidden: bool = False
    to_input: Callable | None = None
    value: Callable | None = None

    def input_value(self, settings):
        """What this row's inputs receive from a coat's settings (``settings``: its ``object.pelt``)."""
        if self.key is None:
            return self.value(settings) if self.value is not None else None
        v = getattr(settings, self.key)
        if self.kind in ("vector", "color"):
            v = tuple(v)
        return self.to_input(v, settings) if self.to_input is not None else v

    @property
    def input_default(self):
        """The inputs' default: the property's default as an input holds it."""
        if self.kind == "enum":
            return next(number for ident, _n, _h, number in self.limits["items"] if ident == self.default)
        if self.kind == "color":
            return (*self.default, 1.0)
        return self.default


def _spec(name, key=None, *, redo, inputs=None, **extra):
    """A row for a FurGen parameter: its name, range, default and help from SPECS."""
    spec = SPECS[name]
    limits = {"min": spec.low, "max": spec.high}
    if spec.soft_high is not None:
        limits["soft_max"] = spec.soft_high
    limits.update(extra.pop("limits", {}))
    kind = "int" if spec.integer else ("color" if spec.color else "float")
    label = extra.pop("label", name.replace("_", " ").title())
    text = spec.help if spec.unit in spec.help else f"{spec.help} ({spec.unit})"
    return Setting(key or name, kind, label, spec.default, text, redo=redo, inputs=inputs or {}, limits=limits, **extra)


def baked_slices(settings) -> int:
    """Slices the coat's shell images hold (the last image may hold fewer than four)."""
    return settings.baked_slices or settings.slices


def _at_most_slices(value, settings):
    return min(value, baked_slices(settings))


# --- FurGen's settings that are not per strand (the per-strand ones: addon/strand_props.py) ----------

TEXTURE_SETTINGS = [
    Setting("seed", "int", "Seed", 0, "Random seed of the strands (rebakes the textures)", TEXTURES, limits={"min": 0}),
    _spec("shells", "slices", redo=TEXTURES, label="Texture Slices"),
    Setting("resolution", "enum", "Resolution", str(SPECS["resolution"].default), SPECS["resolution"].help, TEXTURES,
            limits={"items": RESOLUTIONS}),
    _spec("density", redo=TEXTURES, limits={"soft_max": 1e6}),
    Setting("texture_lod", "int", "Texture Level of Detail", 0,
            "Bake this mip level instead of full resolution (0 = full; each level halves the side)", TEXTURES,
            limits={"min": 0, "max": 8}),
    _spec("color_variation", redo=TEXTURES, limits={"subtype": "FACTOR"}),
    _spec("shininess", redo=SHININESS, limits={"soft_max": 1000.0}),
]

# --- the coat's geometry: rows in the order of the coat modifier's inputs ----------------------------

GEOMETRY_SETTINGS = [
    Setting("surface", "object", "Surface", None, "Mesh the fur grows on", GEOMETRY, inputs={COAT: "Surface", MOTION: "Surface"}),
    Setting(None, "int", "Slices", SPECS["shells"].default, "Slices baked into the shell textures (set by Pelt)",
            inputs={COAT: "Slices"}, limits={"min": 1, "max": 256}, value=baked_slices),
    _spec("max_height", "height", redo=SHOT, inputs={COAT: "Height", MOTION: "Height"}, label="Height",
          limits={"max": 1e4, "soft_max": 1.0, "subtype": "DISTANCE"}),
    Setting("viewport_shells", "int", "Viewport Shells", 16, "Shells drawn in the viewport when Auto is off (at most the texture slices)",
            GEOMETRY, {COAT: "Viewport Shells"}, {"min": 1, "max": 256}, to_input=_at_most_slices),
    Setting("render_shells", "int", "Render Shells", 32, "Shells drawn in renders when Auto is off (at most the texture slices)",
            GEOMETRY, {COAT: "Render Shells"}, {"min": 1, "max": 256}, to_input=_at_most_slices),
    Setting("auto_shells", "bool", "Auto Shells", True, "Shell count from the fur's projected height for the scene camera",
            SHOT, {COAT: "Auto Shells"}),
    Setting("min_shells", "int", "Min Shells", 4, "Fewest shells Auto draws (count)", SHOT, {COAT: "Min Shells"}, {"min": 1, "max": 256}),
    Setting("max_shells", "int", "Max Shells", 32, "Most shells Auto draws (count; at most the texture slices)", SHOT,
            {COAT: "Max Shells"}, {"min": 1, "max": 256}, to_input=lambda v, s: max(s.min_shells, v)),
    Setting("pixels_per_shell", "float", "Pixels per Shell", 1.0,
            "On-screen spacing of neighbouring shells in Auto mode (pixels): higher is faster and coarser", SHOT,
            {COAT: "Pixels Per Shell"}, {"min": 0.05, "max": 64.0}),
    Setting(None, "float", "Focal Pixels", 0.0, "Focal length in pixels (driven from the scene camera and render size)",
            inputs={COAT: "Focal Pixels"}, limits={"min": 0.0}),
    Setting(None, "float", "Frame Width", 0.0, "Render width in pixels (driven)", inputs={COAT: "Frame Width"}, limits={"min": 0.0}),
    Setting(None, "float", "Frame Height", 0.0, "Render height in pixels (driven)", inputs={COAT: "Frame Height"}, limits={"min": 0.0}),
    Setting("camera_culling", "bool", "Camera Culling", False,
            "No fur on skin faces turned away from or outside the scene camera, but for a margin at the silhouette "
            "(adaptive mode only: stable renders keep every face)", GEOMETRY, {COAT: "Camera Culling"}),
    Setting("cull_margin", "float", "Cull Margin", math.radians(30),
            "Faces turned up to this angle past edge-on keep their fur, which still shows over the silhouette", GEOMETRY,
            {COAT: "Cull Margin"}, {"min": 0.0, "max": math.pi / 2, "subtype": "ANGLE"}),
    Setting("skin_simplify", "int", "Simplify Skin", 0,
            "Grow the shells and fins from the skin un-subdivided this many times, each about halving its vertices: "
            "for dense meshes whose edges are far smaller on screen than the fur (0 = the whole skin; off while the fur moves)",
            GEOMETRY, limits={"min": 0, "max": 6}),
    Setting(None, "bool", "Simplified Skin", False, "Grow from the modifier's input, the skin Simplify Skin made (set by Pelt)",
            inputs={COAT: "Simplified Skin"}, value=lambda s: skin_level(s) > 0),
    Setting("stable_mode", "enum", "Stable Topology", "RENDERS",
            "Keep the coat's vertex count fixed across the shot (needed for motion blur)", SHOT, {COAT: "Stable Mode"},
            {"items": STABLE_MODES}, to_input=lambda v, s: next(n for ident, _l, _h, n in STABLE_MODES if ident == v)),
    Setting("stable_shells", "int", "Stable Shells", 0, "Shells built in stable mode: the shot's largest Auto count (set by Pelt)",
            None, {COAT: "Stable Shells"}, {"min": 0, "max": 256}, hidden=True),
    Setting(None, "bool", "Measure", False, "Output only the skin with the wanted shell count (Pelt's shot scan)", inputs={COAT: "Measure"}),
    Setting("fins", "bool", "Fins", True, "Strand cards on the edges, for the silhouette", GEOMETRY, {COAT: "Fins"}),
    Setting("silhouette_fins", "bool", "Silhouette Fins Only", False,
            "Viewport speed-up: fins only where the fin material shows them for the scene camera "
            "(switches fins per frame, so stable renders keep every edge)", GEOMETRY, {COAT: "Silhouette Fins"}),
    Setting(None, "float", "Fin Fade Angle", math.radians(25), "The fin material's fade angle: silhouette fins are kept where it shows them",
            inputs={COAT: "Fin Fade Angle"}, limits={"subtype": "ANGLE"}, value=lambda s: s.fin_fade_angle),
    Setting("density_mask", "string", "Density Mask", "", "Vertex group or attribute: no fur where it is zero, thinner fur below 1",
            GEOMETRY, {COAT: "Density Mask"}),
    Setting("length_map", "string", "Length Map", "", "Vertex group or attribute scaling the height: no fur where it is zero",
            SHOT, {COAT: "Length Map", MOTION: "Length Map"}),
    Setting("color_map", "string", "Color Map", "", "The surface's colour attribute the coat carries as its root colour "
            "(set by Pelt from Colour Source when it could be read)", None, {COAT: "Color Map"}, hidden=True),
    Setting("variant_map", "string", "Variant Map", "", "The surface's vertex group or attribute the first Surface Map reads "
            "(set by Pelt when the textures are baked)", None, {COAT: "Variant Map"}, hidden=True),
    Setting("variant_map_2", "string", "Variant Map 2", "", "The surface's vertex group or attribute the second Surface Map reads "
            "(set by Pelt when the textures are baked)", None, {COAT: "Variant Map 2"}, hidden=True),
    Setting("uv_map", "string", "UV Map", "UVMap", "The surface's UV map the tiles follow (the active one when the coat was made)",
            UV, {COAT: "UV Map"}),
    Setting("uv_scale", "float", "UV Scale", 4.0, "Tiles per UV unit (set by Pelt from the UV map and the tile size)",
            GEOMETRY, {COAT: "UV Scale"}, {"min": 0.0}, hidden=True),
    _spec("tile_size", redo=TILE, inputs={COAT: "Tile Size"}, limits={"soft_max": 2.0, "subtype": "DISTANCE"}),
    Setting("lean", "float", "Lean", 0.0, "The strands' mean sideways reach per unit of height (from the bake)", None,
            {COAT: "Lean"}, {"min": 0.0}, hidden=True),
    Setting("comb_angle", "float", "Comb Angle", 0.0, "Hair direction in UV space where no comb map is painted (0 = towards +U)",
            GEOMETRY, {COAT: "Comb Angle"}, {"subtype": "ANGLE"}),
    Setting("comb_map", "string", "Comb Map", A.COMB, "Colour attribute on the surface's face corners painting the hair direction in UV space",
            GEOMETRY, {COAT: "Comb Map"}),
    Setting(None, "bool", "Motion", False, "Keep each vertex's surface vertex index for the motion modifier (set by Pelt)",
            inputs={COAT: "Motion"}, value=lambda s: bool(motion_parts(s))),
    # geometry settings with no input of their own
    Setting("color_source", "enum", "Colour Source", "COAT", "Where the fur's colour comes from", COLOR,
            limits={"items": COLOR_SOURCES}),
    Setting("surface_image", "image", "Colour Image", None, "The image read through the surface's UV map (Colour Source: Image)", COLOR),
    Setting("color_attribute", "string", "Colour Attribute", "Col",
            "The surface's colour attribute (Colour Source: Attribute); point or face-corner colours, read at each point", COLOR),
    Setting("shot_start", "int", "Shot Start", 0, "First frame of the shot the stable count covers (Start = End = 0: the scene's range)", SHOT),
    Setting("shot_end", "int", "Shot End", 0, "Last frame of the shot the stable count covers", SHOT),
    Setting("fur_shadows", "enum", "Fur Shadows", "PROXY", "What casts the coat's shadows (measured in benchmarks/tradeoff.py)", SHADOWS,
            limits={"items": FUR_SHADOWS}),
]

# --- motion: rows in the order of the motion modifier's inputs (after Surface, Height and Length Map) --

MOTION_SETTINGS = [
    Setting("motion_stiffness", "float", "Stiffness", 0.0, "Where strands bend under droop, wind and inertia: 0 evenly along their length, 1 near the tip",
            MOTION_PARTS, {MOTION: "Stiffness"}, {"min": 0.0, "max": 1.0, "subtype": "FACTOR"}),
    Setting("motion_droop", "float", "Droop", 0.0, "How far tips sag along the skin towards Gravity (fraction of the fur height; 0 = off)",
            MOTION_PARTS, {MOTION: "Droop"}, {"min": 0.0, "max": 1.0, "subtype": "FACTOR"}),
    Setting("motion_gravity", "vector", "Gravity", (0.0, 0.0, -1.0), "Direction the fur droops towards (world space)",
            MOTION_PARTS, {MOTION: "Gravity"}, {"subtype": "XYZ"}),
    Setting("motion_wind", "float", "Wind", 0.0, "How far an average gust moves the tips (fraction of the fur height; 0 = off)",
            MOTION_PARTS, {MOTION: "Wind"}, {"min": 0.0, "max": 1.0, "subtype": "FACTOR"}),
    Setting("motion_wind_direction", "vector", "Wind Direction", (1.0, 0.0, 0.0), "Where the wind blows (world space)",
            MOTION_PARTS, {MOTION: "Wind Direction"}, {"subtype": "XYZ"}),
    Setting("motion_gust_size", "float", "Gust Size", 1.0, "Size of a gust (world units): patches this far apart move differently",
            MOTION_PARTS, {MOTION: "Gust Size"}, {"min": 1e-4, "soft_max": 10.0, "subtype": "DISTANCE"}),
    Setting("motion_gust_speed", "float", "Gust Speed", 1.0, "How fast the gusts change (noise cycles per second)",
            MOTION_PARTS, {MOTION: "Gust Speed"}, {"min": 0.0, "max": 100.0}),
    Setting("motion_inertia", "float", "Inertia", 0.0, "How much the tips lag behind the surface's motion and spring back (0 = off)",
            MOTION_PARTS, {MOTION: "Inertia"}, {"min": 0.0, "max": 1.0, "subtype": "FACTOR"}),
    Setting("motion_spring", "float", "Spring", 2.0, "Natural frequency of the tips' spring (Hz): higher springs back faster",
            MOTION_PARTS, {MOTION: "Spring"}, {"min": 0.0, "max": 50.0, "soft_max": 10.0}),
    Setting("motion_damping", "float", "Damping", 0.3, "Damping ratio of the tips' spring (1 = critical: no overshoot)",
            MOTION_PARTS, {MOTION: "Damping"}, {"min": 0.0, "max": 10.0, "soft_max": 2.0}),
]

MOTION_AMOUNTS = {"droop": "motion_droop", "wind": "motion_wind", "inertia": "motion_inertia"}   # a part is on when its amount is


def skin_level(settings) -> int:
    """The un-subdivisions the coat's skin gets: Simplify Skin, but none while the fur moves (the motion
    modifier keeps its state per vertex of the whole surface)."""
    return 0 if motion_parts(settings) else settings.skin_simplify


def motion_parts(settings) -> tuple:
    """The motion parts a coat's settings ask for, in a fixed order (empty: no motion modifier at all)."""
    return tuple(part for part, key in MOTION_AMOUNTS.items() if getattr(settings, key) > 0.0)


# --- the look: rows in the order of the fur shading group's inputs ----------------------------------

LOOK_SETTINGS = [
    # while the coat carries a surface colour (Colour Source, color_map) the materials add pelt_color to
    # these: they read black then
    _spec("root_color", redo=LOOK_ONLY, inputs={LOOK: "Root Color"}, limits={"subtype": "COLOR"}, label="Root Color",
          to_input=lambda v, s: (0.0, 0.0, 0.0) if s.color_map else v),
    _spec("tip_color", redo=LOOK_ONLY, inputs={LOOK: "Tip Color"}, limits={"subtype": "COLOR"}, label="Tip Color",
          to_input=lambda v, s: (0.0, 0.0, 0.0) if s.color_map else v),
    Setting("self_shadow", "float", "Self Shadow", 0.35, "Brightness at the roots (fraction), standing in for hair shadowing hair",
            LOOK_ONLY, {LOOK: "Self Shadow"}, {"min": 0.0, "max": 1.0}),
    Setting("sheen_strength", "float", "Sheen", 0.6, "Strength of the anisotropic highlight (multiplier)",
            LOOK_ONLY, {LOOK: "Sheen Strength"}, {"min": 0.0, "soft_max": 4.0}),
    Setting("shell_fade_angle", "float", "Shell Fade Angle", math.radians(12), "Shells fade out within this angle of edge-on",
            LOOK_ONLY, {LOOK: "Shell Fade Angle"}, {"min": 0.0, "max": math.pi / 2, "subtype": "ANGLE"}),
    Setting("fin_fade_angle", "float", "Fin Fade Angle", math.radians(25), "Fins fade in within this angle of edge-on",
            LOOK_ONLY, {LOOK: "Fin Fade Angle"}, {"min": 0.0, "max": math.pi / 2, "subtype": "ANGLE"}),
    Setting("tip_tint", "color", "Tip Tint", (1.0, 1.0, 1.0), "With a surface colour: the tip's colour is the root's times this",
            LOOK_ONLY, {LOOK: "Tip Tint"}, {"subtype": "COLOR", "min": 0.0}),
    Setting("sheen_shadowing", "float", "Sheen in Shadow", 1.0, "How much shadows dim the sheen (1 = fully, 0 = the sheen ignores shadows)",
            LOOK_ONLY, {LOOK: "Sheen Shadowing"}, {"min": 0.0, "max": 1.0}),
]

SETTINGS = TEXTURE_SETTINGS + GEOMETRY_SETTINGS + MOTION_SETTINGS + LOOK_SETTINGS
BY_KEY = {row.key: row for row in SETTINGS if row.key is not None}


def inputs_of(group: str) -> list:
    """(input name, row) of a node group's inputs, in their order."""
    return [(row.inputs[group], row) for row in SETTINGS if group in row.inputs]


def input_values(settings, group: str) -> dict:
    """{input name: value} a coat's settings give a node group (inputs set elsewhere left out)."""
    out = {}
    for name, row in inputs_of(group):
        value = row.input_value(settings)
        if value is not None or row.kind == "object":
            out[name] = value
    return out


def look_keys() -> tuple:
    """The look settings a preset stores (the colours travel in the FurGen parameters)."""
    return tuple(row.key for row in LOOK_SETTINGS if row.kind != "color" and not row.hidden)


SOCKET = {"float": "NodeSocketFloat", "int": "NodeSocketInt", "bool": "NodeSocketBool", "enum": "NodeSocketInt",
          "image": "NodeSocketImage",
          "string": "NodeSocketString", "object": "NodeSocketObject", "vector": "NodeSocketVector",
          "color": "NodeSocketColor"}


def interface_input(row, name):
    """(name, "INPUT", socket type, socket properties) for a settings row's input."""
    props = {"description": row.help}
    if row.kind != "object" and row.input_default is not None:
        props["default_value"] = row.input_default
    limits = row.limits
    if row.kind == "enum":
        items = [number for *_rest, number in limits["items"]]
        props.update(min_value=min(items), max_value=max(items))
    else:
        if "min" in limits and row.kind in ("float", "int"):
            props["min_value"] = limits["min"]
        if "max" in limits and row.kind in ("float", "int"):
            props["max_value"] = limits["max"]
        if limits.get("subtype") in ("DISTANCE", "ANGLE", "FACTOR") and row.kind == "float":
            props["subtype"] = limits["subtype"]
    return (name, "INPUT", SOCKET[row.kind], props)


def interface_inputs(group: str) -> list:
    """A node group's inputs from the table, as ``shaders.nodetree.interface`` declares them."""
    return [interface_input(row, name) for name, row in inputs_of(group)]
