"""Named coats, read from presets.json (the add-on's preset menu reads the same file)."""

from __future__ import annotations

import json
from pathlib import Path

from .params import FurParams

__all__ = ["PRESETS", "PRESET_DESCRIPTIONS", "PRESETS_FILE", "preset"]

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
