"""Coat presets: FurGen's own (furgen/presets.json) and the user's, JSON files of the same format in the
extension's user folder. A file is validated completely before anything is applied: Blender's stock
ExecutePreset runs ``.py`` files and keeps half an applied preset when one line fails."""

import os
import re

import bpy

from .. import furgen
from .. import settings as S
from .coat.params import params_of
from .package import ROOT_PACKAGE

LOOK = S.look_keys()   # the look settings a preset stores (its colours live in the params)


def folder(create=False):
    """The user presets folder (None if it does not exist and ``create`` is False)."""
    path = bpy.utils.extension_path_user(ROOT_PACKAGE, path="presets", create=create)
    return path if create or os.path.isdir(path) else None


def user_presets():
    """(label, path) of every user preset file, sorted by label."""
    path = folder()
    if path is None:
        return []
    files = sorted(f for f in os.listdir(path) if f.lower().endswith(".json"))
    return [(bpy.path.display_name(f, title_case=False), os.path.join(path, f)) for f in files]


def file_name(label: str) -> str:
    stem = re.sub(r"[^\w\- ]", "_", label).strip()
    if not stem:
        raise ValueError("a preset needs a name")
    return stem + ".json"


def read(path, settings):
    """(name, FurParams, look) of the preset file at ``path``, every value checked against the coat's
    settings (``settings``: a PELT_PG_fur, for its ranges). ValueError says what is wrong."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"cannot read preset '{path}': {e}") from None
    name, params, _description, look = furgen.read_preset(text)
    colour = look.pop("colour", None)
    if colour is not None:
        look["colour"] = _read_colour(name, colour, settings)
    for key, value in look.items():
        if key == "colour":
            continue
        if key not in LOOK:
            raise ValueError(f"preset '{name}': unknown look setting '{key}'; allowed {', '.join(LOOK)}")
        prop = settings.bl_rna.properties[key]
        if not prop.hard_min <= value <= prop.hard_max:
            raise ValueError(f"preset '{name}': {key}={value!r} is out of range: allowed {prop.hard_min:g} to {prop.hard_max:g}")
    return name, params, look


COLOUR = {"source": "color_source", "image": "surface_image", "attribute": "color_attribute", "tip_tint": "tip_tint"}


def _read_colour(name, colour, settings) -> dict:
    """A preset's colour entry as coat settings ({setting: value}), checked: a known Colour Source, names
    as strings, a Tip Tint of three numbers in [0, 1]. The image is the file's image of that name (None
    if it has none: Colour Source then says so)."""
    unknown = set(colour) - set(COLOUR)
    if unknown:
        raise ValueError(f"preset '{name}': unknown colour entries {sorted(unknown)}; allowed {', '.join(COLOUR)}")
    out = {}
    for key, value in colour.items():
        setting = COLOUR[key]
        if key == "source":
            items = [i.identifier for i in settings.bl_rna.properties[setting].enum_items]
            if value not in items:
                raise ValueError(f"preset '{name}': colour source {value!r}; allowed {', '.join(items)}")
        elif key == "tip_tint":
            if isinstance(value, str) or not all(0.0 <= c <= 1.0 for c in value):
                raise ValueError(f"preset '{name}': tip_tint={value!r} must be three numbers in [0, 1]")
            value = tuple(float(c) for c in value)
        elif not isinstance(value, str):
            raise ValueError(f"preset '{name}': colour {key} must be a name")
        out[setting] = bpy.data.images.get(value) if key == "image" else value
    return out


def write(label, fur):
    """Save ``fur``'s strands, look and colour source as a user preset named ``label``; returns its path
    (the surface's image and attribute by name, never their pixels)."""
    s = fur.pelt
    params = params_of(s)
    look = {key: round(float(getattr(s, key)), 6) for key in LOOK}
    look["colour"] = {"source": s.color_source, "image": s.surface_image.name if s.surface_image else "",
                      "attribute": s.color_attribute, "tip_tint": [round(float(c), 6) for c in s.tip_tint]}
    path = os.path.join(folder(create=True), file_name(label))
    text = furgen.preset_text(label, params, f"Saved from '{fur.name}'", look)
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    return path
