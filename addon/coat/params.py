"""A coat's settings as FurGen parameters, and the keys that say whether what was baked still fits them.

A texture key digests everything the texture images depend on (not the colours, shininess or height:
the shader and the geometry apply those); a lookup key what the lookup texture does. A build compares
them with the keys stored on the coat and redoes only what differs.
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from ... import furgen
from ...furgen import variants as V
from ... import settings as S
from .. import strands as SP
from .owners import PeltError
from .variants import stored_plan


def stored_params(settings) -> furgen.FurParams:
    """The preset parameters a coat was made from (its ``params_json``, else its Preset)."""
    return furgen.FurParams.from_json(json.loads(settings.params_json)) if settings.params_json else furgen.PRESETS[settings.preset]


def params_of(settings) -> furgen.FurParams:
    """The coat's FurGen parameters from its settings (ValueError, naming the parameter, if one is bad)."""
    base = stored_params(settings)
    strands = SP.params(settings) if settings.strand_settings else {}
    if settings.strand_settings:
        strands["color_variation"] = settings.color_variation
    return base.replace(shells=settings.slices, resolution=int(settings.resolution), max_height=settings.height,
                        density=settings.density, tile_size=settings.tile_size, shininess=settings.shininess,
                        root_color=tuple(settings.root_color), tip_color=tuple(settings.tip_color), **strands)


def look_of(settings) -> dict:
    """The coat's look settings, {key: value} (colours as tuples)."""
    return {row.key: row.input_value(settings) for row in S.LOOK_SETTINGS}


def check_texture_memory(params, what="these textures", sets=1):
    """Refuse, before anything is made, textures over the memory limit (PeltError with the estimate);
    ``sets``: the Surface Map variants, each a strand set's textures."""
    need = furgen.estimate_bytes(params) * sets
    if need > params.memory_limit:
        sets_text = f", or the Surface Maps' levels ({sets} strand sets)" if sets > 1 else ""
        raise PeltError(f"{what} need about {need / 2**20:.0f} MiB, over the "
                        f"{params.memory_limit / 2**20:.0f} MiB limit; lower the resolution, slices or density{sets_text}")


def estimate(surface, shells: int, fins: bool, simplify: int = 0) -> int:
    """Vertices of a coat of ``shells`` shells (and fins) on ``surface``, un-subdivided ``simplify`` times
    (each about halves the skin)."""
    me = surface.data
    share = 0.5 ** simplify
    return furgen.coat_vertex_count(math.ceil(len(me.vertices) * share), math.ceil(len(me.edges) * share), shells, fins)


def uv_scale(surface, uv_map: str, tile_size: float) -> float:
    """Tiles per UV unit so texels have the same size on the surface wherever the UVs allow."""
    me = surface.data
    uv_layer = me.uv_layers.get(uv_map)
    if uv_layer is None:
        return 1.0 / tile_size
    me.calc_loop_triangles()
    n = len(me.loop_triangles)
    tris = np.empty(n * 3, np.int32)
    me.loop_triangles.foreach_get("vertices", tris)
    loops = np.empty(n * 3, np.int32)
    me.loop_triangles.foreach_get("loops", loops)
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    uv = np.empty(len(me.loops) * 2, np.float32)
    uv_layer.data.foreach_get("uv", uv)
    # in the surface's own space, like the height and the fins: the whole coat scales with its object
    density = furgen.uv_density(co.reshape(-1, 3), tris.reshape(-1, 3), uv.reshape(-1, 2)[loops].reshape(-1, 3, 2))
    return density / tile_size if density > 0 else 1.0 / tile_size


def digest(data) -> str:
    return hashlib.sha1(json.dumps(data, sort_keys=True, default=list).encode()).hexdigest()


def texture_key(fur, params=None, variant_plan=None) -> str:
    """What the texture images depend on. A texture map counts by the digest of its pixels; Surface Maps
    by the levels their variants are baked at (``variant_plan``; default: the coat's stored one)."""
    params = params or params_of(fur.pelt)
    p = {name: (SP.key(getattr(params, name)) if spec.per_strand else getattr(params, name))
         for name, spec in furgen.SPECS.items()
         if name not in ("root_color", "tip_color", "shininess", "lut_size", "memory_limit")}
    data = {"params": p, "seed": fur.pelt.seed, "lod": fur.pelt.texture_lod}
    if V.mapped(params):
        data["variants"] = (variant_plan or stored_plan(fur.pelt)).to_json()
    return digest(data)


def lut_key(fur) -> str:
    return digest({"shininess": fur.pelt.shininess, "size": params_of(fur.pelt).lut_size})


def baked_slices(fur) -> int:
    """Slices the coat's shell images hold (the last image may hold fewer than four)."""
    return S.baked_slices(fur.pelt)


def depths(fur):
    """Mean optical depth of each baked slice (what each shell stands for is weighed by it)."""
    return json.loads(fur.pelt.slice_depths) if fur.pelt.slice_depths else []
