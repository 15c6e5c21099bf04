"""The fur's colour from its surface (Colour Source): an image read at each skin point through the
coat's UV map into a colour attribute on the surface, or one of the surface's own colour attributes.
The coat carries it onto every shell and fin (the geometry's Color Map input) and the materials take
it as the root colour, the tip being it times Tip Tint. It travels as data, so the file renders the
same in a Blender without Pelt."""

from __future__ import annotations

import numpy as np

from ... import furgen
from ... import attributes as A
from ... import settings as S
from ..arrays import corner_uv, loaded, pixels, write_attribute
from .owners import PeltError, quiet


def check(fur):
    """What Colour Source needs, or a PeltError saying what is missing (nothing is changed)."""
    s = fur.pelt
    surface = s.surface
    if s.color_source == "COAT" or surface is None:
        return
    me = surface.data
    if s.color_source == "IMAGE":
        im = s.surface_image
        if im is None:
            raise PeltError("Colour Source is Image: pick a Colour Image")
        if not loaded(im):
            raise PeltError(f"Colour Image '{im.name}' is not loaded (is its file missing?)")
        if s.uv_map not in me.uv_layers:
            raise PeltError(f"'{surface.name}' has no UV map '{s.uv_map}' to read the Colour Image through")
    else:
        attr = me.attributes.get(s.color_attribute)
        if attr is None or attr.domain not in ("POINT", "CORNER") or attr.data_type not in ("FLOAT_COLOR", "BYTE_COLOR"):
            raise PeltError(f"'{surface.name}' has no point or face-corner colour attribute '{s.color_attribute}'")


def refresh(fur):
    """Read the surface's colour again (checked first: on error nothing changes): the image sampled at
    the skin's points into the surface's pelt_surface_color, which is dropped when no coat reads it."""
    check(fur)
    s = fur.pelt
    surface = s.surface
    if surface is None:
        return
    me = surface.data
    if s.color_source == "IMAGE":
        corner_vertex = np.empty(len(me.loops), np.int32)
        me.loops.foreach_get("vertex_index", corner_vertex)
        im = s.surface_image
        encoded = not im.is_float and im.colorspace_settings.name == "sRGB"   # byte pixels read as stored
        colour = furgen.image_at_points(pixels(im), corner_uv(me, s.uv_map), corner_vertex, len(me.vertices), srgb=encoded)
        write_attribute(me, A.SURFACE_COLOR, "FLOAT_COLOR", "POINT", colour)
        me.update()
    else:
        drop(surface)


def apply(fur):
    """Read the surface's colour again (:func:`refresh`; PeltError on a source that cannot be read, with
    nothing changed) and make it what the coat carries: the geometry's Color Map is only ever a reading
    that succeeded."""
    refresh(fur)
    s = fur.pelt
    with quiet(fur):
        s.color_error = ""
        s.color_map = S.color_map_name(s)


def drop(surface):
    """Remove Pelt's image colour from ``surface`` unless a coat on it still reads it."""
    from .owners import all_coats
    if surface is None or surface.type != "MESH" or A.SURFACE_COLOR not in surface.data.attributes:
        return
    readers = [c for c in all_coats() if c.pelt.surface == surface and c.pelt.color_source == "IMAGE"]
    if not readers:
        surface.data.attributes.remove(surface.data.attributes[A.SURFACE_COLOR])
