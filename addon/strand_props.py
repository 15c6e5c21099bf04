"""The per-strand FurGen parameters as Blender settings: one property group per parameter, made from
furgen's SPECS (name, unit, range, help), each fixed, drawn from a distribution, or read from an image.

Angles are shown as Blender angles (radians inside) and handed to FurGen in degrees; distances are
surface units. Values cross to FurGen rounded to 7 significant digits, so a preset written into these
float32 settings reads back as the numbers in its file.
"""

import math

import numpy as np
import bpy
from bpy.props import EnumProperty, FloatProperty, PointerProperty

from ..furgen.params import SPECS, Param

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
NAMES = tuple(name for name, spec in SPECS.items() if spec.per_strand)
MAX_MAP_SIDE = 4096
MAP_ROLE = "Map "   # ROLE prefix of the images Pelt made for a preset's texture maps (the coat owns those)
_LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)


def _subtype(spec):
    if spec.unit == "degrees":
        return "ANGLE"
    if spec.unit == "surface units":
        return "DISTANCE"
    return "FACTOR" if (spec.low, spec.high) == (0.0, 1.0) else "NONE"


def _to_blender(spec, value):
    return math.radians(value) if _subtype(spec) == "ANGLE" else value


def _to_furgen(spec, value):
    v = math.degrees(value) if _subtype(spec) == "ANGLE" else value
    return float(f"{v:.7g}")


def _changed(name):
    def update(self, _context):
        from . import fur
        if fur.listening(self.id_data):
            fur.strands_changed(self.id_data, name)
    return update


def _group(name, spec):
    """``PELT_PG_strand_<name>``: the settings of one per-strand parameter."""
    sub = _subtype(spec)
    lo, hi = _to_blender(spec, spec.low), _to_blender(spec, spec.high)
    soft = _to_blender(spec, spec.soft_high) if spec.soft_high is not None else hi
    default = _to_blender(spec, spec.default)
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


def image_map(image, name) -> np.ndarray:
    """An image as a FurGen texture map: (H, W) float64 luminance in [0, 1], bottom row first (row = v)."""
    if image is None:
        raise ValueError(f"{name}: Texture mode needs an image")
    width, height = image.size
    if width == 0 or height == 0:
        raise ValueError(f"{name}: image '{image.name}' has no pixels (not loaded: is its file missing?)")
    if max(width, height) > MAX_MAP_SIDE:
        raise ValueError(f"{name}: image '{image.name}' is {width}x{height} texels; allowed 1 to {MAX_MAP_SIDE} a side")
    channels = image.channels
    px = np.empty(width * height * channels, np.float32)
    image.pixels.foreach_get(px)
    px = px.reshape(height, width, channels)
    lum = px[..., :3] @ _LUMA if channels >= 3 else px[..., 0]
    return np.clip(lum, 0.0, 1.0).astype(np.float64)


def to_param(group, name) -> Param:
    spec = SPECS[name]
    f = lambda v: _to_furgen(spec, v)   # noqa: E731
    if group.mode == "FIXED":
        return Param.fixed(f(group.value))
    if group.mode == "TEXTURE":
        return Param.texture(image_map(group.image, name), f(group.map_low), f(group.map_high))
    if group.distribution == "UNIFORM":
        return Param.uniform(f(group.minimum), f(group.maximum))
    if group.distribution == "NORMAL":
        return Param.normal(f(group.mean), f(group.deviation))
    return Param.lognormal(f(group.median), float(f"{group.sigma:.7g}"))


def params(settings) -> dict:
    """Every per-strand parameter of a coat's settings as FurGen Params (ValueError names a bad one)."""
    out = {}
    for name in NAMES:
        param = to_param(getattr(settings, name), name)
        param.validate(name, SPECS[name])
        out[name] = param
    return out


def write(settings, furgen_params, label: str):
    """Set every per-strand group from ``furgen_params`` (a FurParams). A texture map becomes a packed
    float image the coat owns, named after it."""
    for name in NAMES:
        spec, param, group = SPECS[name], getattr(furgen_params, name), getattr(settings, name)
        b = lambda v: _to_blender(spec, v)   # noqa: E731
        if param.kind == "fixed":
            group.mode, group.value = "FIXED", b(param.a)
        elif param.kind == "texture":
            group.mode, group.map_low, group.map_high = "TEXTURE", b(param.a), b(param.b)
            group.image = _map_image(f"Pelt {label} {name.replace('_', ' ').title()} Map", param.map, name, group.image)
        else:
            group.mode = "RANDOM"
            group.distribution = param.kind.upper()
            if param.kind == "uniform":
                group.minimum, group.maximum = b(param.a), b(param.b)
            elif param.kind == "normal":
                group.mean, group.deviation = b(param.a), b(param.b)
            else:
                group.median, group.sigma = b(param.a), param.b
            group.value = b(param.mean_hint(spec))   # what Fixed would start from


def _map_image(label, data, name, existing):
    from .bake import ROLE
    h, w = data.shape
    im = existing if existing is not None and existing.get(ROLE) == MAP_ROLE + name and tuple(existing.size) == (w, h) else None
    if im is None:
        im = bpy.data.images.new(label, w, h, alpha=False, float_buffer=True)
        im.colorspace_settings.name = "Non-Color"
    rgba = np.repeat(np.asarray(data, np.float32)[..., None], 4, axis=-1)
    rgba[..., 3] = 1.0
    im.pixels.foreach_set(rgba.reshape(-1))
    im.update()
    im.pack()
    im[ROLE] = MAP_ROLE + name
    return im


def map_images(settings):
    """The texture-map images Pelt made for this coat (images the user picked are theirs, not the coat's)."""
    from .bake import ROLE
    out = []
    for name in NAMES:
        im = getattr(settings, name).image
        if im is not None and str(im.get(ROLE, "")).startswith(MAP_ROLE):
            out.append(im)
    return out


def key(param) -> dict:
    """What a Param contributes to the texture key: its numbers, and a map by the digest of its bytes."""
    import hashlib
    if param.kind != "texture":
        return {"kind": param.kind, "a": param.a, "b": param.b}
    return {"kind": "texture", "a": param.a, "b": param.b, "map": hashlib.sha1(np.ascontiguousarray(param.map).tobytes()).hexdigest(),
            "shape": list(param.map.shape)}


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
