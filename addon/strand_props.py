"""The per-strand FurGen parameters as Blender settings: one property group per parameter, made from
furgen's SPECS (name, unit, range, help), each fixed, drawn from a distribution, or read from an image
(the conversion to and from FurGen: addon/strands.py)."""

import bpy
from bpy.props import EnumProperty, FloatProperty, PointerProperty

from ..furgen.params import SPECS
from . import changes
from .coat.owners import listening
from .strands import NAMES, subtype, to_blender

MODES = [
    ("FIXED", "Fixed", "One value for every strand", 0),
    ("RANDOM", "Random", "Each strand draws its own value from a distribution", 1),
    ("TEXTURE", "Texture (Tile)", "Each strand reads an image at its root in tile space: the pattern repeats with "
                                  "every tile (vary the coat over the surface with the length map, density mask and comb)", 2),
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
        "map_low": value("Low", "Value where the image is black", lo if lo > -1e5 else 0.0, **span),
        "map_high": value("High", "Value where the image is white", default, **span),
    }
    return type(f"PELT_PG_strand_{name}", (bpy.types.PropertyGroup,), {"__annotations__": annotations})


GROUPS = {name: _group(name, SPECS[name]) for name in NAMES}


def annotations():
    """Pointer properties for the coat's settings: one per per-strand parameter."""
    return {name: PointerProperty(type=GROUPS[name], name=name.replace("_", " ").title(), description=SPECS[name].help)
            for name in NAMES}


def draw(layout, group, name):
    """One parameter's mode and only the fields that mode needs."""
    col = layout.column(align=True)
    col.prop(group, "mode", text=name.replace("_", " ").title())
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
