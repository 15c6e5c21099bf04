"""The life of a coat: create or update a fur object for a surface, rebuild it, bake it, remove it."""

from __future__ import annotations

import json
import math

import numpy as np
import bpy

from ..shaders import attributes as A
from ..shaders import materials as M
from ..shaders.nodetree import add_driver
from . import bake as B
from . import geometry as G

DEFAULT_VERTEX_LIMIT = 20_000_000


class PeltError(ValueError):
    """A user-facing problem: the operator reports it and changes nothing."""


def fur_name(surface) -> str:
    return f"{surface.name} Fur"


def check_surface(obj):
    if obj is None:
        raise PeltError("Select a mesh object to grow fur on")
    if obj.type != "MESH":
        raise PeltError(f"'{obj.name}' is a {obj.type.lower()}, not a mesh: Pelt grows fur on meshes only")
    if len(obj.data.polygons) == 0:
        raise PeltError(f"'{obj.name}' has no faces: fur grows on faces")
    if obj.pelt.is_fur:
        raise PeltError(f"'{obj.name}' is a Pelt coat itself; select its surface instead")


def estimate(surface, shells: int, fins: bool) -> int:
    me = surface.data
    from .. import furgen
    return furgen.coat_vertex_count(len(me.vertices), len(me.edges), shells, fins)


def uv_scale(surface, uv_map: str, tile_size: float) -> float:
    """Tiles per UV unit so texels have the same size on the surface wherever the UVs allow."""
    from .. import furgen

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


def params_of(settings) -> "furgen.FurParams":  # noqa: F821
    from .. import furgen

    base = furgen.FurParams.from_json(json.loads(settings.params_json)) if settings.params_json else furgen.PRESETS[settings.preset]
    return base.replace(shells=settings.slices, resolution=int(settings.resolution), max_height=settings.height,
                        density=settings.density, shininess=settings.shininess,
                        root_color=tuple(settings.root_color), tip_color=tuple(settings.tip_color))


def material_settings(settings) -> dict:
    return {key: (tuple(getattr(settings, key)) if "color" in key else getattr(settings, key)) for _, key, _ in M.SETTINGS}


def _focal_driver(fur, mod, scene):
    """Focal length in pixels from the scene camera and render size: a simple expression (no camera:
    every variable reads 0, and max() keeps it from dividing by zero)."""
    add_driver(fur, G.input_path(mod, "Focal Pixels"),
               [(name, "SCENE", scene, path) for name, path in (
                   ("lens", "camera.data.lens"), ("sensor", "camera.data.sensor_width"),
                   ("resx", "render.resolution_x"), ("pct", "render.resolution_percentage"))],
               "lens * resx * pct / max(sensor * 100, 1e-6)")


def sync_geometry(fur):
    """Push the coat's geometry settings into its modifier (cheap: no rebake)."""
    s = fur.pelt
    mod = fur.modifiers.get("Pelt")
    if mod is None or mod.node_group is None:
        return
    values = {
        "Surface": s.surface, "Height": s.height, "Shells": s.shells, "Auto Shells": s.auto_shells,
        "Min Shells": s.min_shells, "Max Shells": max(s.min_shells, s.max_shells), "Pixels Per Shell": s.pixels_per_shell,
        "Fins": s.fins, "Silhouette Fins": s.silhouette_fins, "Fin Margin": s.fin_margin,
        "Density Mask": s.density_mask, "Length Map": s.length_map, "UV Map": s.uv_map,
        "Tile Size": s.tile_size, "UV Scale": s.uv_scale, "Tilt": s.tilt,
    }
    for name, value in values.items():
        G.set_input(mod, name, value)
    check_cycles_bounces(bpy.context.scene, fur)   # more shells may need more transparent bounces
    fur.update_tag()


def coat_key(fur) -> str:
    """Everything the coat's textures, materials and groups depend on: equal keys can share them."""
    import hashlib
    s = fur.pelt
    data = {"params": params_of(s).to_json(), "seed": s.seed, "lod": s.texture_lod, "material": material_settings(s)}
    return hashlib.sha1(json.dumps(data, sort_keys=True, default=list).encode()).hexdigest()


def owner_of(fur) -> str:
    """The coat whose name the datablocks this coat uses are named after (itself unless it shares)."""
    return fur.get("pelt_owner", fur.name)


def _is_coat(obj) -> bool:
    return obj.type == "MESH" and obj.pelt.is_fur


def _all_coats():
    return [o for o in bpy.data.objects if _is_coat(o)]


def sharers(fur):
    """Other coats using the same datablocks as ``fur``."""
    owner = owner_of(fur)
    return [o for o in _all_coats() if o != fur and owner_of(o) == owner]


def _datablocks(owner):
    """(collection, datablock) pairs named after ``owner`` (exact names: "A Fur" never matches "A Fur 2")."""
    import re
    mine = re.compile(rf"Pelt {re.escape(owner)} (Shells \d+|Fin|Color|LUT)")
    found = [(bpy.data.images, im) for im in bpy.data.images if mine.fullmatch(im.name)]
    found += [(bpy.data.materials, m) for m in bpy.data.materials if mine.fullmatch(m.name)]
    found += [(bpy.data.node_groups, g) for g in bpy.data.node_groups
              if g.name in (f"Pelt {owner}", f"Pelt Lights {owner}")]
    return found


def _hand_over(fur):
    """If other coats share what ``fur`` owns, rename it after one of them before ``fur`` changes or goes."""
    if owner_of(fur) != fur.name:
        return
    others = sharers(fur)
    if not others:
        return
    heir = others[0].name
    for _coll, item in _datablocks(fur.name):
        item.name = item.name.replace(f"Pelt {fur.name} ", f"Pelt {heir} ").replace(
            f"Pelt Lights {fur.name}", f"Pelt Lights {heir}").replace(f"Pelt {fur.name}", f"Pelt {heir}")
    for o in others + [fur]:
        o["pelt_owner"] = heir
        o["pelt_materials"] = [n.replace(f"Pelt {fur.name} ", f"Pelt {heir} ") for n in o.get("pelt_materials", [])]


def _drop_unused(owner):
    """Remove what is named after ``owner`` and no longer used, users before what they use."""
    def rank(pair):   # wrapper group -> materials -> lights group -> images
        coll, item = pair
        if coll == bpy.data.node_groups:
            return 2 if item.name.startswith("Pelt Lights") else 0
        return 1 if coll == bpy.data.materials else 3

    for coll, item in sorted(_datablocks(owner), key=rank):
        if item.users == 0:
            coll.remove(item)


def sync_materials(fur, context=None):
    """Live material parameters. A coat that shares its materials gets its own first (a rebuild)."""
    if sharers(fur):
        build(context or bpy.context, fur)
        return
    settings = material_settings(fur.pelt)
    for slot in fur.get("pelt_materials", []):
        mat = bpy.data.materials.get(slot)
        if mat is not None:
            M.apply_settings(mat, settings)


def build(context, fur, progress=None):
    """(Re)generate textures, images, materials and node groups of ``fur`` from its settings."""
    from .. import furgen

    s = fur.pelt
    step = progress or (lambda _v: None)
    key = coat_key(fur)
    _hand_over(fur)   # others keep what they share with this coat's old settings
    previous = owner_of(fur)
    donor = next((o for o in _all_coats() if o != fur and o.get("pelt_key") == key and o.get("pelt_materials")), None)
    mod = fur.modifiers.get("Pelt") or fur.modifiers.new("Pelt", "NODES")
    if donor is not None:   # identical settings: use its textures, materials and groups
        fur["pelt_owner"] = owner_of(donor)
        fur["pelt_key"] = key
        fur["pelt_materials"] = list(donor["pelt_materials"])
        mod.node_group = donor.modifiers["Pelt"].node_group
        fur.data.materials.clear()
        for name in fur["pelt_materials"]:
            fur.data.materials.append(bpy.data.materials[name])
        s.texture_bytes = donor.pelt.texture_bytes
        sync_geometry(fur)
        _focal_driver(fur, mod, context.scene)
        check_cycles_bounces(context.scene, fur)
        if previous != owner_of(fur):
            _drop_unused(previous)
        step(1.0)
        return None
    params = params_of(s)
    step(0.05)
    tex = furgen.generate(params, rng=s.seed)
    step(0.6)
    owner = fur.name
    baked = B.bake(owner, tex, lod=s.texture_lod)
    step(0.8)
    lights = M.lights_group(f"Pelt Lights {owner}", baked["lut"], context.scene)
    mat_settings = material_settings(s)
    shell_mats = [M.shell_material(f"Pelt {owner} Shells {i}", im, i, baked["slices"], baked["color"], lights, mat_settings)
                  for i, im in enumerate(baked["shells"])]
    fin_mat = M.fin_material(f"Pelt {owner} Fin", baked["fin"], baked["mean_brightness"], lights, mat_settings)
    names = [m.name for m in shell_mats] + [fin_mat.name]
    fur["pelt_materials"] = names
    fur["pelt_owner"] = owner
    fur["pelt_key"] = key
    mod.node_group = G.wrapper_group(f"Pelt {owner}", shell_mats, fin_mat, baked["slices"])
    fur.data.materials.clear()
    for m in shell_mats + [fin_mat]:
        fur.data.materials.append(m)
    sync_geometry(fur)
    _focal_driver(fur, mod, context.scene)
    s.texture_bytes = baked["bytes"]
    check_cycles_bounces(context.scene, fur)
    if previous != owner:
        _drop_unused(previous)
    _drop_unused(owner)   # slice images and materials a smaller bake no longer has
    step(1.0)
    return baked


def check_cycles_bounces(scene, fur):
    """Shells need a transparent bounce each in Cycles: raise the limit if it is below the coat's."""
    need = (max(fur.pelt.max_shells, fur.pelt.shells) if fur.pelt.auto_shells else fur.pelt.shells) + 8
    cycles = getattr(scene, "cycles", None)
    if cycles is None or cycles.transparent_max_bounces >= need:
        return None
    cycles.transparent_max_bounces = need
    if scene.render.engine == "CYCLES" and cycles.max_bounces < need:
        cycles.max_bounces = need
    return need


def create(context, surface, *, preset="bear", overrides=None, vertex_limit=DEFAULT_VERTEX_LIMIT, progress=None):
    """Give ``surface`` a coat (or update the one it has). Raises PeltError before changing anything."""
    from .. import furgen

    check_surface(surface)
    overrides = dict(overrides or {})
    fur = bpy.data.objects.get(fur_name(surface))
    if fur is not None and not fur.pelt.is_fur:
        raise PeltError(f"an object named '{fur.name}' already exists and is not a Pelt coat")
    if preset not in furgen.PRESETS:
        raise PeltError(f"unknown preset '{preset}'; have {', '.join(sorted(furgen.PRESETS))}")
    base = furgen.PRESETS[preset]
    shells = overrides.get("shells", base.shells)
    worst = max(shells, overrides.get("max_shells", 64)) if overrides.get("auto_shells", True) else shells
    need = estimate(surface, worst, overrides.get("fins", True))
    if need > vertex_limit:
        raise PeltError(f"this coat would have about {need:,} vertices ({worst} shells on {len(surface.data.vertices):,} "
                        f"vertices plus fins), over the limit of {vertex_limit:,}; use fewer shells or a lighter mesh")
    try:
        params = base.replace(**{k: v for k, v in overrides.items() if k in furgen.SPECS})
    except ValueError as e:
        raise PeltError(str(e)) from None
    if furgen.estimate_bytes(params) > params.memory_limit:
        raise PeltError(f"these textures need about {furgen.estimate_bytes(params) / 2**20:.0f} MiB, over the "
                        f"{params.memory_limit / 2**20:.0f} MiB limit; lower the resolution, slices or density")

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
        fur["pelt_quiet"] = True   # property callbacks wait: the coat is built once, at the end
        s = fur.pelt
        s.is_fur = True
        s.surface = surface
        s.preset = preset
        s.params_json = json.dumps(base.to_json())
        s.slices = params.shells
        s.shells = overrides.get("shells", params.shells)
        s.resolution = str(params.resolution)
        s.height = params.max_height
        s.density = params.density
        s.tile_size = params.tile_size
        s.shininess = params.shininess
        s.root_color = params.root_color
        s.tip_color = params.tip_color
        s.tilt = math.radians(params.tilt.mean_hint(furgen.SPECS["tilt"]))
        for key in ("auto_shells", "min_shells", "max_shells", "pixels_per_shell", "fins", "silhouette_fins",
                    "fin_margin", "density_mask", "length_map", "seed", "texture_lod"):
            if key in overrides:
                setattr(s, key, overrides[key])
        s.uv_map = overrides.get("uv_map") or (surface.data.uv_layers.active.name if surface.data.uv_layers.active else "")
        s.uv_scale = uv_scale(surface, s.uv_map, s.tile_size)
        del fur["pelt_quiet"]
        build(context, fur, progress)
    except Exception:
        if made:
            remove(fur)
        elif "pelt_quiet" in fur:
            del fur["pelt_quiet"]
        raise
    return fur


def listening(fur) -> bool:
    """Whether property changes on ``fur`` should update it now (not while create() writes them)."""
    return fur.pelt.is_fur and "pelt_quiet" not in fur


def remove(fur):
    """Delete a coat and everything it made that no other coat shares; shared groups go with the last coat."""
    _hand_over(fur)
    owner = owner_of(fur)
    mesh = fur.data
    bpy.data.objects.remove(fur)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)
    _drop_unused(owner)
    for name in (G.CORE_NAME, M.SHADING_NAME):
        group = bpy.data.node_groups.get(name)
        if group is not None and group.users == 0:
            bpy.data.node_groups.remove(group)


def coats(scene):
    return [o for o in scene.objects if _is_coat(o)]


def refresh_lights(scene) -> int:
    """Rebuild the lights group of every coat whose scene lights changed. Returns how many changed."""
    key = M.lights_key(scene)
    changed = 0
    for fur in coats(scene):
        group = bpy.data.node_groups.get(f"Pelt Lights {owner_of(fur)}")
        lut = bpy.data.images.get(B.image_names(owner_of(fur), 0)["lut"])
        if group is not None and lut is not None and group.get("pelt_lights_key") != key:
            M.lights_group(group.name, lut, scene)
            changed += 1
    return changed


def bake_to_mesh(context, fur):
    """Replace the live coat by a plain mesh of its evaluated geometry (UVs, attributes, materials kept)."""
    dg = context.evaluated_depsgraph_get()
    evaluated = fur.evaluated_get(dg)
    mesh = bpy.data.meshes.new_from_object(evaluated, preserve_all_data_layers=True, depsgraph=dg)
    old = fur.data
    modifier = fur.modifiers["Pelt"]
    fur.driver_remove(G.input_path(modifier, "Focal Pixels"))
    group = modifier.node_group
    fur.modifiers.remove(modifier)
    fur.data = mesh
    mesh.name = f"{fur.name} Baked"
    if old.users == 0:
        bpy.data.meshes.remove(old)
    if group is not None and group.users == 0:
        bpy.data.node_groups.remove(group)
    if A.UV in mesh.uv_layers:   # the UV map exporters (glTF) take
        mesh.uv_layers.active = mesh.uv_layers[A.UV]
    fur.pelt.is_fur = False
    fur["pelt_baked"] = True
    return mesh

