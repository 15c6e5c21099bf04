"""Differences between the Blender lines Pelt supports (4.5 LTS and 5.0), in one place."""

import bpy

VERSION = bpy.app.version
# EEVEE's engine id: EEVEE Next was renamed back to EEVEE in 5.0.
EEVEE = "BLENDER_EEVEE" if VERSION >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"


def is_eevee(engine: str) -> bool:
    return engine in ("BLENDER_EEVEE", "BLENDER_EEVEE_NEXT")


def keep_shading_normal(material) -> None:
    """Cycles bends a shading normal that would reflect the view below the surface towards the surface's
    own normal ("Bump Map Correction"); a fin's normal (the skin's) lies in its card, so it must stay."""
    cycles = getattr(material, "cycles", None)
    if cycles is not None and hasattr(cycles, "use_bump_map_correction"):
        cycles.use_bump_map_correction = False


def set_dithered(material) -> None:
    """Dithered transparency with transparent shadows (4.2+ keeps the old blend_method only as an alias)."""
    material.surface_render_method = "DITHERED"
    if hasattr(material, "use_transparent_shadow"):
        material.use_transparent_shadow = True

