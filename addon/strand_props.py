"""The per-strand FurGen parameters as Blender settings: one property group per parameter, made from
furgen's SPECS (name, unit, range, help), each fixed, drawn from a distribution, or read from an image
(the conversion to and from FurGen: addon/strands.py)."""

import bpy
from bpy.props import EnumProperty, FloatProperty, PointerProperty, StringProperty

from ..furgen.params import SPECS
from . import changes
from .coat.owners import listening
from .strands import NAMES, subtype, to_blender

MODES = [
    ("FIXED", "Fixed", "One value for every strand", 0),
    ("RANDOM", "Random", "Each strand draws its own value from a distribution", 1),
    ("TEXTURE", "Texture (Tile)", "Each strand reads an image at its root in tile space: the pattern repeats with "
                                  "every tile (vary the coat over the surface with the length map, density mask and comb)", 2),
    ("SURFACE", "Surface Map", "Each skin point reads a vertex group or a greyscale image in the surface's UV map: the coat "
                               "bakes a few strand sets at the map's levels and blends them over the body", 3),
]
MAP_SOURCES = [
    ("VERTEX_GROUP", "Vertex Group", "A vertex group (or float attribute) of the surface: weight 0 maps to Low, 1 to High", 0),
    ("IMAGE", "Image", "A greyscale image read through the coat's UV map: black maps to Low, white to High (its luminance)", 1),
]
DISTRIBUTIONS = [
    ("UNIFORM", "Uniform", "Evenly between Min and Max", 0),
    ("NORMAL", "Normal", "Gaussian around Mean with the given Deviation (clipped to the allowed range)", 1),
    ("LOGNORMAL", "Log-Normal", "Median times e^(Sigma x a standard normal): positive and skewed, like hair thickness", 2),
]


def _changed(name):
    def update(self, _context):
        if listening(self.id_data):
            changes.strands(self.id_data, name)
    return update


def _group(name, spec):
    """``PELT_PG_strand_<name>``: the settings of one per-strand parameter."""
    sub = subtype(spec)
    lo, hi = to_blender(spec, spec.low), to_blender(spec, spec.high)
    soft = to_blender(spec, spec.soft_high) if spec.soft_high is not None else hi
    default = to_blender(spec, spec.default)
    unit = f" ({spec.unit})"
    update = _changed(name)

    def value(label, what, default_value, **limits):
        return FloatProperty(name=label, description=f"{what}{unit}", default=default_value, subtype=sub, update=update, **limits)

    span = dict(min=lo, max=hi, soft_max=soft)
    annotations = {
        "mode": EnumProperty(name="Mode", items=MODES, default="FIXED", update=update,
                             description=f"How each strand's {name.replace('_', ' ')} is chosen"),
        "value": value("Value", spec.help, default, **span),
        "minimum": value("Min", "Smallest value drawn", lo if lo > -1e5 else 0.0, **span),
        "maximum": value("Max", "Largest value drawn", default, **span),
        "mean": value("Mean", "Centre of the normal distribution", default, **span),
        "deviation": value("Deviation", "Standard deviation of the normal distribution", 0.0, min=0.0, soft_max=soft),
        "median": value("Median", "Median of the log-normal distribution", max(default, 1e-6), min=1e-9, max=hi, soft_max=soft),
        "sigma": FloatProperty(name="Sigma", default=0.2, min=0.0, soft_max=1.5, update=update,
                               description="Spread of the log-normal distribution (standard deviation of the log, no unit)"),
        "distribution": EnumProperty(name="Distribution", items=DISTRIBUTIONS, default="UNIFORM", update=update,
                                     description="The distribution each strand draws from"),
        "image": PointerProperty(name="Image", type=bpy.types.Image, update=update,
                                 description="Image read in tile space: black maps to Low, white to High (its luminance)"),
        "map_low": value("Low", "Value where the map is 0 (black)", lo if lo > -1e5 else 0.0, **span),
        "map_high": value("High", "Value where the map is 1 (white)", default, **span),
        "map_source": EnumProperty(name="Map", items=MAP_SOURCES, default="VERTEX_GROUP", update=update,
                                   description="What the Surface Map reads"),
        "vertex_group": StringProperty(name="Vertex Group", default="", update=update,
                                       description="The surface's vertex group (or point float attribute) read at each skin point"),
        "surface_map": PointerProperty(name="Map Image", type=bpy.types.Image, update=update,
                                       description="Greyscale image read through the coat's UV map at each skin point"),
    }
    return type(f"PELT_PG_strand_{name}", (bpy.types.PropertyGroup,), {"__annotations__": annotations})


GROUPS = {name: _group(name, SPECS[name]) for name in NAMES}


def annotations():
    """Pointer properties for the coat's settings: one per per-strand parameter."""
    return {name: PointerProperty(type=GROUPS[name], name=name.replace("_", " ").title(), description=SPECS[name].help)
            for name in NAMES}


def draw(layout, group, name, surface=None):
    """One parameter's mode and only the fields that mode needs (``surface``: the coat's, whose vertex
    groups a Surface Map picks from)."""
    col = layout.column(align=True)
    col.prop(group, "mode", text=name.replace("_", " ").title())
    if group.mode == "SURFACE":
        col.prop(group, "map_source", text="")
        if group.map_source == "VERTEX_GROUP" and surface is not None:
            col.prop_search(group, "vertex_group", surface, "vertex_groups", text="")
        elif group.map_source == "VERTEX_GROUP":
            col.prop(group, "vertex_group", text="")
        else:
            col.template_ID(group, "surface_map", open="image.open")
        row = col.row(align=True)
        row.prop(group, "map_low")
        row.prop(group, "map_high")
        return
    if group.mode == "FIXED":
        col.prop(group, "value")
    elif group.mode == "RANDOM":
        col.prop(group, "distribution", text="")
        fields = {"UNIFORM": ("minimum", "maximum"), "NORMAL": ("mean", "deviation"), "LOGNORMAL": ("median", "sigma")}
        for field in fields[group.distribution]:
            col.prop(group, field)
    else:
        col.template_ID(group, "image", open="image.open")
        col.label(text="Repeats with every tile", icon="INFO")
        row = col.row(align=True)
        row.prop(group, "map_low")
        row.prop(group, "map_high")


CLASSES = tuple(GROUPS.values())
