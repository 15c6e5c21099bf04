"""What a change to a coat's settings redoes, one function per kind of change (the ``redo`` of each row
in ``settings.py``; the property callbacks in props.py call them). Cheap changes happen at once; a
change that needs new textures asks the live rebake (addon/live.py) for them."""

from __future__ import annotations

import math

import bpy

from .. import furgen
from .. import settings as S
from . import live
from . import strands as SP
from .coat import build, colour, life, sync
from .coat import shot as shot_scan
from .coat import textures as T
from .coat.owners import quiet
from .coat.params import uv_scale


def geometry(fur, _context=None):
    """A geometry setting: the modifier inputs."""
    sync.geometry(fur)


def shot(fur, context):
    """A setting the shot's shell count depends on: the inputs, and the shot measured again."""
    sync.geometry(fur)
    shot_scan.scan_shot(context.scene, [fur])


def textures(fur, _context=None):
    """A texture setting: rebaked once it rests (debounced, in steps)."""
    strands(fur)


def strands(fur, name=None):
    """A strand or texture setting: the coat rebakes by itself once the setting rests (debounced, in
    steps). The azimuth's mean is the comb: it turns the coat at once."""
    s = fur.pelt
    if name == "azimuth":
        try:
            mean = SP.to_param(s.azimuth, "azimuth").mean_hint(furgen.SPECS["azimuth"])
        except ValueError:
            mean = None   # reported by the rebake
        if mean is not None and abs(math.radians(mean) - s.comb_angle) > 1e-6:
            with quiet(fur):
                s.comb_angle = math.radians(mean)
            sync.geometry(fur)
    live.request(fur)


def tile(fur, _context=None):
    """Tile Size: texels keep their size on the surface (a new UV scale) and the textures rebake."""
    uv(fur)
    strands(fur)


def uv(fur, _context=None):
    """UV Map (and Tile Size): the tiles follow the UV map at the texel size Tile Size keeps (no rebake)."""
    s = fur.pelt
    if s.surface is not None:
        with quiet(fur):
            s.uv_scale = uv_scale(s.surface, s.uv_map, s.tile_size)
    sync.geometry(fur)


def motion(fur, _context=None):
    """A motion setting: the motion modifier its parts need, and its inputs. A coat from before motion
    gets its group rebuilt on today's core first."""
    wrapper = fur.modifiers.get("Pelt")
    if (S.motion_parts(fur.pelt) and wrapper is not None and wrapper.node_group is not None
            and "Motion" not in wrapper.node_group.interface.items_tree):
        fur.pelt.material_key = ""
        build.build(bpy.context, fur)
    sync.motion(fur)


def shadows(fur, _context=None):
    """Fur Shadows: what casts the coat's shadows."""
    sync.shadows(fur)


def color(fur, _context=None):
    """Colour Source, its image or attribute: the surface's colour read again, the geometry's inputs and
    the look. A source that cannot be read says why in the panel and changes nothing."""
    try:
        colour.apply(fur)   # what the coat now reads: later syncs push it, never a source that failed
    except ValueError as e:
        with quiet(fur):
            fur.pelt.color_error = str(e)
        return
    sync.geometry(fur)
    sync.look(fur)


def look(fur, _context=None):
    """A look setting: the object attributes the materials read (no rebuild)."""
    sync.look(fur)


def shininess(fur, context):
    """Shininess: only the small lookup texture is rewritten."""
    T.rebake_lut(fur, context.scene)


def preset(fur, context):
    """The Preset menu: the coat takes the preset's strands and look at once and rebakes in steps; a
    preset whose textures are refused says why on the coat and changes nothing."""
    try:
        life.apply_preset(context, fur, build=False)
    except ValueError as e:
        fur.pelt.bake_error = str(e)
        return
    live.request(fur, delay=0.0)
