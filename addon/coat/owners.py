"""Finding coats and what they own.

Ownership is explicit: a coat's datablocks are the ID pointers in its settings (``fur.pelt``). Coats
with equal settings point to the same datablocks, at three levels: the texture images (equal FurGen
settings), the lookup texture and lights group (equal shininess), and the materials and node group
(equal look). A coat that changes something it shares gets its own copy of that level first (copy on
write); nothing a coat points to is ever removed, and what no holder points to any more is.
"""

from __future__ import annotations

from collections import Counter
from contextlib import contextmanager

import bpy

from .. import strands as SP
from ..images import ROLE

BAKED = "pelt_baked"     # ID property on an object that was a coat and was baked to a plain mesh
CURVES = "pelt_curves"   # ID property on a hair-curves object converted from a coat

QUIET = "pelt_quiet"     # ID property: the coat's property callbacks wait
WORK = Counter()   # what builds and syncs actually redid, by kind: tests count it ("textures", "lut", "materials", "geometry")


class PeltError(ValueError):
    """A user-facing problem: the operator reports it and changes nothing."""


def fur_name(surface) -> str:
    return f"{surface.name} Fur"


def is_coat(obj) -> bool:
    return obj is not None and obj.type == "MESH" and obj.pelt.is_fur


def all_coats():
    return [o for o in bpy.data.objects if is_coat(o)]


def coats(scene):
    return [o for o in scene.objects if is_coat(o)]


def coat_of(surface):
    """The coat growing on ``surface`` (found by its Surface pointer, never by name)."""
    if surface is None:
        return None
    return next((o for o in all_coats() if o.pelt.surface == surface), None)


def active_coat(context):
    """The active coat: the active object if it is one, else the coat growing on it."""
    obj = context.active_object
    if obj is None:
        return None
    return obj if is_coat(obj) else coat_of(obj)


def holders():
    """Objects whose settings point to Pelt datablocks: live coats, coats baked to meshes, and coats
    converted to hair curves."""
    return [o for o in bpy.data.objects
            if o.type == "MESH" and (o.pelt.is_fur or BAKED in o) or o.type == "CURVES" and CURVES in o]


def textures_of(fur):
    s = fur.pelt
    return ([r.image for r in s.shell_images if r.image] + [im for im in (s.fin_image, s.color_image) if im]
            + [r.image for r in s.variant_images if r.image])


def materials_of(fur):
    s = fur.pelt
    return [r.material for r in s.shell_materials if r.material] + ([s.fin_material] if s.fin_material else [])


def owned(fur):
    """Every datablock ``fur`` points to."""
    s = fur.pelt
    out = textures_of(fur) + materials_of(fur)
    out += [x for x in (s.lut, s.lights, s.wrapper, s.shadow_material) if x is not None]
    return out + SP.map_images(s)


def shared(fur, item) -> bool:
    """Whether another holder points to ``item`` too."""
    return any(item in owned(o) for o in holders() if o != fur)


def sharers(fur):
    """Other holders pointing to any datablock ``fur`` points to."""
    mine = set(owned(fur))
    return [o for o in holders() if o != fur and mine & set(owned(o))]


def drop_orphans(candidates):
    """Remove the datablocks among ``candidates`` that no holder points to any more."""
    held = {x for o in holders() for x in owned(o)}
    for item in candidates:
        try:
            if item in held:
                continue
            if isinstance(item, bpy.types.NodeTree):
                bpy.data.node_groups.remove(item)
            elif isinstance(item, bpy.types.Material):
                bpy.data.materials.remove(item)
            elif isinstance(item, bpy.types.Image):
                bpy.data.images.remove(item)
        except ReferenceError:   # already gone
            pass


def datablock_name(label: str, role: str) -> str:
    """The (cosmetic) name of a coat's datablock from its role: "Pelt <coat> Shells 0", "Pelt Lights <coat>"…"""
    if role == "wrapper":
        return f"Pelt {label}"
    if role == "lights":
        return f"Pelt Lights {label}"
    return f"Pelt {label} {role}"


def label(fur) -> str:
    """What a coat's datablocks are named after."""
    return fur.name


def uid(item):
    """An ID's identity for this session (names are cosmetic and may be cut or reused)."""
    return getattr(item, "session_uid", None) or item.name


def rename_for(heir, items):
    """Shared datablocks take the name of the coat that now holds them (names are for people only)."""
    for item in items:
        role = item.get(ROLE)
        if role:
            item.name = datablock_name(heir.name, role)


@contextmanager
def quiet(fur):
    """While inside, property callbacks on ``fur`` do nothing: several settings are written and the
    caller updates once after. Yields the coat's settings."""
    fur[QUIET] = True
    try:
        yield fur.pelt
    finally:
        if QUIET in fur:
            del fur[QUIET]


def listening(fur) -> bool:
    """Whether property changes on ``fur`` should update it now (not while settings are written in bulk)."""
    return fur.pelt.is_fur and QUIET not in fur


def check_surface(obj):
    """Refuse (PeltError) what fur cannot grow on."""
    if obj is None:
        raise PeltError("Select a mesh object to grow fur on")
    if obj.type != "MESH":
        raise PeltError(f"'{obj.name}' is a {obj.type.lower()}, not a mesh: Pelt grows fur on meshes only")
    if len(obj.data.polygons) == 0:
        raise PeltError(f"'{obj.name}' has no faces: fur grows on faces")
    if obj.pelt.is_fur:
        raise PeltError(f"'{obj.name}' is a Pelt coat itself; select its surface instead")
    if obj.library is not None:
        raise PeltError(f"'{obj.name}' is linked from '{obj.library.filepath}' and cannot be changed here: make a "
                        f"library override of it (Object > Library Override > Make) and add fur to that")
