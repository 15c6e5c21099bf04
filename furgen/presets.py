"""Named coats, read from presets.json (the add-on's preset menu reads the same file)."""

from __future__ import annotations

import json
from pathlib import Path

from .params import FurParams

__all__ = ["PRESETS", "PRESET_DESCRIPTIONS", "PRESETS_FILE", "preset", "read_preset", "preset_text"]

PRESETS_FILE = Path(__file__).with_name("presets.json")

with PRESETS_FILE.open(encoding="utf-8") as _f:
    _RAW = json.load(_f)

PRESETS: dict[str, FurParams] = {name: FurParams.from_json(entry["params"]) for name, entry in _RAW.items()}
PRESET_DESCRIPTIONS: dict[str, str] = {name: entry["description"] for name, entry in _RAW.items()}


def preset(name: str, **changes) -> FurParams:
    """The preset ``name`` with ``changes`` applied."""
    if name not in PRESETS:
        raise ValueError(f"preset={name!r} is unknown; allowed {', '.join(sorted(PRESETS))}")
    return PRESETS[name].replace(**changes) if changes else PRESETS[name]


def read_preset(text: str) -> tuple[str, FurParams, str, dict]:
    """One preset in presets.json's format (``{name: {"description", "params", "look"?}}``, one entry),
    validated completely: (name, params, description, look). ``look`` holds the add-on's shading
    settings, a flat object of numbers, checked by the add-on. Raises ValueError saying what is wrong."""
    try:
        data = json.loads(text)
    except (TypeError, ValueError) as e:
        raise ValueError(f"not a JSON preset: {e}") from None
    if not isinstance(data, dict) or len(data) != 1:
        raise ValueError("a preset file holds one object with one entry, {name: {\"description\", \"params\"}}")
    (name, entry), = data.items()
    if not isinstance(entry, dict) or not isinstance(entry.get("params"), dict):
        raise ValueError(f"preset '{name}' has no \"params\" object")
    unknown = set(entry) - {"description", "params", "look", "colour"}
    if unknown:
        raise ValueError(f"preset '{name}' has unknown entries {sorted(unknown)}; allowed description, params, look, colour")
    look = entry.get("look", {})
    if not isinstance(look, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in look.values()):
        raise ValueError(f"preset '{name}': \"look\" must be an object of numbers")
    # the colour's source (the add-on's Colour Source: names of the surface's image or attribute, never
    # their pixels), handed on within the look under "colour" and checked by the add-on
    colour = entry.get("colour")
    if colour is not None:
        if not isinstance(colour, dict) or not all(isinstance(v, str) or (isinstance(v, list) and len(v) == 3 and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)) for v in colour.values()):
            raise ValueError(f"preset '{name}': \"colour\" must be an object of names and three-number colours")
        look = dict(look, colour=dict(colour))
    try:
        params = FurParams.from_json(entry["params"])
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"preset '{name}': {e}") from None
    return str(name), params, str(entry.get("description", "")), dict(look)


def preset_text(name: str, params: FurParams, description: str = "", look: dict | None = None) -> str:
    """``params`` as a preset file :func:`read_preset` reads back."""
    entry = {"description": description, "params": params.to_json()}
    look = dict(look or {})
    colour = look.pop("colour", None)
    if look:
        entry["look"] = look
    if colour:
        entry["colour"] = colour
    return json.dumps({name: entry}, indent=2)
