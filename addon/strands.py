"""The per-strand FurGen parameters between a coat's settings and FurGen: each one fixed, drawn from a
distribution, or read from an image (the property groups holding them: addon/strand_props.py).

Angles are Blender angles (radians) in the settings and degrees in FurGen; distances are surface units.
Values cross to FurGen rounded to 7 significant digits, so a preset written into these float32
settings reads back as the numbers in its file.
"""

import hashlib
import math

import numpy as np
import bpy

from ..furgen.params import SPECS, Param
from .arrays import LUMA
from .images import ROLE

NAMES = tuple(name for name, spec in SPECS.items() if spec.per_strand)
MAX_MAP_SIDE = 4096
MAP_ROLE = "Map "   # ROLE prefix of the images Pelt made for a preset's texture maps (the coat owns those)


def subtype(spec):
    """The Blender property subtype of a FurGen parameter's unit."""
    if spec.unit == "degrees":
        return "ANGLE"
    if spec.unit == "surface units":
        return "DISTANCE"
    return "FACTOR" if (spec.low, spec.high) == (0.0, 1.0) else "NONE"


def to_blender(spec, value):
    return math.radians(value) if subtype(spec) == "ANGLE" else value


def _to_furgen(spec, value):
    v = math.degrees(value) if subtype(spec) == "ANGLE" else value
    return float(f"{v:.7g}")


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
    lum = px[..., :3] @ LUMA if channels >= 3 else px[..., 0]
    return np.clip(lum, 0.0, 1.0).astype(np.float64)


GROUP_SOURCE, IMAGE_SOURCE = "group:", "image:"   # a Surface Map's source, as FurGen and presets hold it (a name, never pixels)


def parse_source(source: str) -> tuple:
    """(``"image"`` or ``"group"``, the name) of a Surface Map's source."""
    if source.startswith(IMAGE_SOURCE):
        return "image", source[len(IMAGE_SOURCE):]
    return "group", source.removeprefix(GROUP_SOURCE)


def map_source(group) -> str:
    """A Surface Map's source: ``group:<vertex group>`` or ``image:<image name>`` ("" if none is picked)."""
    if group.map_source == "IMAGE":
        return IMAGE_SOURCE + group.surface_map.name if group.surface_map is not None else ""
    return GROUP_SOURCE + group.vertex_group if group.vertex_group else ""


def to_param(group, name) -> Param:
    spec = SPECS[name]
    f = lambda v: _to_furgen(spec, v)   # noqa: E731
    if group.mode == "FIXED":
        return Param.fixed(f(group.value))
    if group.mode == "SURFACE":
        source = map_source(group)
        if not source:
            what = "a Map Image" if group.map_source == "IMAGE" else "a vertex group"
            raise ValueError(f"{name}: Surface Map needs {what}")
        return Param.surface(f(group.map_low), f(group.map_high), source)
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
        write_param(getattr(settings, name), name, getattr(furgen_params, name), label)


def write_param(group, name, param, label: str):
    """Set one per-strand group (``PELT_PG_strand_<name>``) from a FurGen Param."""
    spec = SPECS[name]
    b = lambda v: to_blender(spec, v)   # noqa: E731
    if param.kind == "fixed":
        group.mode, group.value = "FIXED", b(param.a)
    elif param.kind == "surface":
        group.mode, group.map_low, group.map_high = "SURFACE", b(param.a), b(param.b)
        kind, name = parse_source(param.source)
        if kind == "image":
            # a preset names its image: the file's own image of that name, if there is one
            group.map_source, group.surface_map = "IMAGE", bpy.data.images.get(name)
        else:
            group.map_source, group.vertex_group = "VERTEX_GROUP", name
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
    out = []
    for name in NAMES:
        im = getattr(settings, name).image
        if im is not None and str(im.get(ROLE, "")).startswith(MAP_ROLE):
            out.append(im)
    return out


def key(param) -> dict:
    """What a Param contributes to the texture key: its numbers, and a map by the digest of its bytes."""
    if param.kind == "surface":
        return {"kind": "surface", "a": param.a, "b": param.b, "source": param.source}
    if param.kind != "texture":
        return {"kind": param.kind, "a": param.a, "b": param.b}
    return {"kind": "texture", "a": param.a, "b": param.b, "map": hashlib.sha1(np.ascontiguousarray(param.map).tobytes()).hexdigest(),
            "shape": list(param.map.shape)}
