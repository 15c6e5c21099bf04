"""Making, re-dressing and removing coats: every check before anything changes (:func:`plan`), a new or
updated coat for a surface (:func:`create`), a preset's strands and look (:func:`apply_preset`), the
settings of a coat from before the per-strand settings (:func:`adopt_strands`), and :func:`remove`.

A caller that must not wait (a click in the UI) passes ``build=False`` and asks the live rebake for the
build (addon/changes.py does)."""

from __future__ import annotations

import json
import math

import bpy

from ... import furgen
from ... import settings as S
from ...shaders import materials as M
from ..geometry.core import find_core
from .. import strands as SP
from . import colour, sync, variants
from .build import build as build_coat
from .owners import (PeltError, all_coats, check_surface, coat_of, drop_orphans, fur_name, owned, quiet, rename_for,
                     sharers)
from .params import check_texture_memory, estimate, stored_params, uv_scale

DEFAULT_VERTEX_LIMIT = 20_000_000
# Add Fur simplifies a new coat's skin until its estimate fits this many vertices: between the big
# mesh's level 2 (4.3 M, under issue 28's 2.5 GB) and its level 1 (8.6 M, over it; benchmarks/big_mesh.py)
DEFAULT_VERTEX_BUDGET = 6_000_000
# Add Fur's settings a caller may give besides FurGen's parameters
OVERRIDES = ("auto_shells", "min_shells", "pixels_per_shell", "fins", "silhouette_fins", "stable_mode", "density_mask",
             "length_map", "seed", "texture_lod", "fur_shadows", "camera_culling", "cull_margin",
             "skin_simplify")


def plan(surface, *, preset="bear", overrides=None, vertex_limit=DEFAULT_VERTEX_LIMIT):
    """Every check :func:`create` makes before it changes anything: (preset params, params with the
    overrides). Raises PeltError saying what is wrong."""
    check_surface(surface)
    overrides = dict(overrides or {})
    base, params = _preset_params(preset, overrides)
    worst = _most_shells(params, overrides)
    need = estimate(surface, worst, overrides.get("fins", True), overrides.get("skin_simplify", 0))
    if need > vertex_limit:
        raise PeltError(f"this coat would have about {need:,} vertices ({worst} shells on {len(surface.data.vertices):,} "
                        f"vertices plus fins), over the limit of {vertex_limit:,}; use fewer shells or a lighter mesh")
    check_texture_memory(params)
    return base, params


def budget_skin_level(surface, *, preset="bear", overrides=None, budget=DEFAULT_VERTEX_BUDGET) -> int:
    """Simplify Skin for a new coat: the fewest un-subdivisions whose estimated coat (the most shells
    it may draw, and fins) fits ``budget`` vertices, up to the setting's maximum; 0 with no budget (0).
    Raises PeltError for an unknown preset or bad overrides, as :func:`plan` does."""
    check_surface(surface)
    overrides = dict(overrides or {})
    _base, params = _preset_params(preset, overrides)
    if budget <= 0:
        return 0
    worst, fins = _most_shells(params, overrides), overrides.get("fins", True)
    deepest = S.BY_KEY["skin_simplify"].limits["max"]
    return next((level for level in range(deepest + 1) if estimate(surface, worst, fins, level) <= budget), deepest)


def _preset_params(preset, overrides):
    if preset not in furgen.PRESETS:
        raise PeltError(f"unknown preset '{preset}'; have {', '.join(sorted(furgen.PRESETS))}")
    base = furgen.PRESETS[preset]
    try:
        return base, base.replace(**{k: v for k, v in overrides.items() if k in furgen.SPECS})
    except ValueError as e:
        raise PeltError(str(e)) from None


def _most_shells(params, overrides) -> int:
    """The most shells the coat may draw: Auto's cap, or the fixed count."""
    if overrides.get("auto_shells", True):
        return min(overrides.get("max_shells", params.shells), params.shells)
    return params.shells


def create(context, surface, *, preset="bear", overrides=None, vertex_limit=DEFAULT_VERTEX_LIMIT, progress=None, build=True):
    """Give ``surface`` a coat (or update the one it has). Raises PeltError before changing anything.
    ``build=False``: write the settings only (the caller has the live rebake build it in steps)."""
    base, params = plan(surface, preset=preset, overrides=overrides, vertex_limit=vertex_limit)
    overrides = dict(overrides or {})
    fur = coat_of(surface)
    made = fur is None
    if made:
        me = bpy.data.meshes.new(fur_name(surface))
        fur = bpy.data.objects.new(fur_name(surface), me)
        for coll in surface.users_collection:
            coll.objects.link(fur)
        fur.parent = surface
        fur.matrix_parent_inverse.identity()
        fur.matrix_basis.identity()
    try:
        with quiet(fur) as s:   # the coat is built once, at the end
            s.is_fur = True
            s.surface = surface
            s.preset = preset
            take_preset(s, base, params, overrides)
            s.fur_shadows = s.fur_shadows   # set, not defaulted: files from before Fur Shadows are told apart by this
            for key in OVERRIDES:
                if key in overrides:
                    setattr(s, key, overrides[key])
            s.uv_map = overrides.get("uv_map") or (surface.data.uv_layers.active.name if surface.data.uv_layers.active else "")
            s.uv_scale = uv_scale(surface, s.uv_map, s.tile_size)
        if build:
            build_coat(context, fur, progress)
    except Exception:
        if made:
            remove(fur)
        raise
    return fur


def take_preset(s, base, params, overrides):
    """Write a preset's settings (``params``: the preset with the caller's overrides) onto a coat."""
    s.params_json = json.dumps(base.to_json())
    s.slices = params.shells
    s.render_shells = min(overrides.get("shells", params.shells), params.shells)
    s.viewport_shells = min(overrides.get("viewport_shells", s.render_shells), params.shells)
    s.max_shells = min(overrides.get("max_shells", params.shells), params.shells)
    s.resolution = str(params.resolution)
    s.height = params.max_height
    s.density = params.density
    s.tile_size = params.tile_size
    s.shininess = params.shininess
    s.root_color = params.root_color
    s.tip_color = params.tip_color
    s.comb_angle = math.radians(params.azimuth.mean_hint(furgen.SPECS["azimuth"]))
    SP.write(s, params, s.id_data.name)
    s.color_variation = params.color_variation
    s.strand_settings = True


def adopt_strands(fur):
    """A coat from before the per-strand settings: write them from the parameters it stored (no rebake:
    they describe the very textures it has)."""
    s = fur.pelt
    base = stored_params(s)
    with quiet(fur):
        SP.write(s, base, fur.name)
        s.color_variation = base.color_variation
        s.strand_settings = True


def apply_preset(context, fur, params=None, look=None, label="", build=True):
    """Give the coat a preset's strands, textures and look, and rebuild: the coat's Preset (``params``
    None) or a user preset's validated ``params`` and ``look``. Checked before anything changes.
    ``build=False``: the settings change now and the geometry follows; the caller has the textures rebaked."""
    s = fur.pelt
    params = params or furgen.PRESETS[s.preset]
    check_texture_memory(params, f"the textures of preset '{label or s.preset}'")
    look = dict(look or {})
    colour_settings = look.pop("colour", {})
    with quiet(fur):
        take_preset(s, params, params, {})
        for key, value in {**look, **colour_settings}.items():
            setattr(s, key, value)
        s.preset_name = label
        if s.surface is not None:
            s.uv_scale = uv_scale(s.surface, s.uv_map, s.tile_size)
    if colour_settings:   # the colour read from its new source (a source that cannot be read says why)
        try:
            colour.apply(fur)
        except ValueError as e:
            with quiet(fur):
                s.color_error = str(e)
    if build:
        build_coat(context, fur)
    else:
        sync.geometry(fur)


def remove(fur):
    """Delete a coat and every datablock it points to that no other holder points to."""
    sync.drop_proxy(fur)
    items = owned(fur)
    others = sharers(fur)
    name = fur.name
    mesh = fur.data
    surface = fur.pelt.surface
    bpy.data.objects.remove(fur)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)
    drop_orphans(items)
    colour.drop(surface)   # the image's reading on the surface, unless another coat reads it
    variants.drop(surface)   # and the Surface Map images' readings
    for heir in others:   # what passed on takes the name of a coat that holds it
        rename_for(heir, [x for x in owned(heir) if x in items and x.name.startswith(f"Pelt {name} ")
                          or x in items and x.name in (f"Pelt {name}", f"Pelt Lights {name}")])
    sync.drop_motion_groups()
    sync.drop_skin_group()
    if not all_coats():
        for group in (find_core(), M.find_shading()):
            if group is not None and group.users == 0:
                bpy.data.node_groups.remove(group)
