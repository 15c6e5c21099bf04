"""The life of a coat: create or update a fur object for a surface, build it, share it, bake it, remove it.

Ownership is explicit: a coat's datablocks are the ID pointers in its settings (``fur.pelt``). Coats
with equal settings point to the same datablocks, at three levels: the texture images (equal FurGen
settings), the lookup texture and lights group (equal shininess), and the materials and node group
(equal look). A coat that changes something it shares gets its own copy of that level first (copy on
write); nothing a coat points to is ever removed, and what no holder points to any more is.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections import Counter
from contextlib import contextmanager

import numpy as np
import bpy

from ..shaders import attributes as A
from ..shaders import materials as M
from ..shaders.nodetree import add_driver
from . import bake as B
from . import geometry as G
from . import gltf as GLTF
from . import motion as MO
from . import strand_props as SP

DEFAULT_VERTEX_LIMIT = 20_000_000
BAKED = "pelt_baked"   # ID property on an object that was a coat and was baked to a plain mesh
CURVES = "pelt_curves"   # ID property on a hair-curves object converted from a coat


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


def check_surface(obj):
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


def check_texture_memory(params, what="these textures"):
    """Refuse, before anything is made, textures over the memory limit (PeltError with the estimate)."""
    from .. import furgen
    need = furgen.estimate_bytes(params)
    if need > params.memory_limit:
        raise PeltError(f"{what} need about {need / 2**20:.0f} MiB, over the "
                        f"{params.memory_limit / 2**20:.0f} MiB limit; lower the resolution, slices or density")


def estimate(surface, shells: int, fins: bool) -> int:
    from .. import furgen
    me = surface.data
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


def stored_params(settings) -> "furgen.FurParams":  # noqa: F821
    """The preset parameters a coat was made from (its ``params_json``, else its Preset)."""
    from .. import furgen
    return furgen.FurParams.from_json(json.loads(settings.params_json)) if settings.params_json else furgen.PRESETS[settings.preset]


def params_of(settings) -> "furgen.FurParams":  # noqa: F821
    """The coat's FurGen parameters from its settings (ValueError, naming the parameter, if one is bad)."""
    from .. import furgen

    base = stored_params(settings)
    strands = SP.params(settings) if settings.strand_settings else {}
    if settings.strand_settings:
        strands["color_variation"] = settings.color_variation
    return base.replace(shells=settings.slices, resolution=int(settings.resolution), max_height=settings.height,
                        density=settings.density, tile_size=settings.tile_size, shininess=settings.shininess,
                        root_color=tuple(settings.root_color), tip_color=tuple(settings.tip_color), **strands)


def material_settings(settings) -> dict:
    return {key: (tuple(getattr(settings, key)) if "color" in key else getattr(settings, key)) for _, key, _ in M.SETTINGS}


def _digest(data) -> str:
    return hashlib.sha1(json.dumps(data, sort_keys=True, default=list).encode()).hexdigest()


def texture_key(fur, params=None) -> str:
    """What the texture images depend on (not the colours, shininess or height: the shader and the
    geometry apply those). A texture map counts by the digest of its pixels."""
    from .. import furgen
    params = params or params_of(fur.pelt)
    p = {name: (SP.key(getattr(params, name)) if spec.per_strand else getattr(params, name))
         for name, spec in furgen.SPECS.items()
         if name not in ("root_color", "tip_color", "shininess", "lut_size", "memory_limit")}
    return _digest({"params": p, "seed": fur.pelt.seed, "lod": fur.pelt.texture_lod})


def lut_key(fur) -> str:
    return _digest({"shininess": fur.pelt.shininess, "size": params_of(fur.pelt).lut_size})


# --- what a coat holds ----------------------------------------------------------------------------

def holders():
    """Objects whose settings point to Pelt datablocks: live coats, coats baked to meshes, and coats
    converted to hair curves."""
    return [o for o in bpy.data.objects
            if o.type == "MESH" and (o.pelt.is_fur or BAKED in o) or o.type == "CURVES" and CURVES in o]


def textures_of(fur):
    s = fur.pelt
    return [r.image for r in s.shell_images if r.image] + [im for im in (s.fin_image, s.color_image) if im]


def materials_of(fur):
    s = fur.pelt
    return [r.material for r in s.shell_materials if r.material] + ([s.fin_material] if s.fin_material else [])


def owned(fur):
    """Every datablock ``fur`` points to."""
    s = fur.pelt
    out = textures_of(fur) + materials_of(fur)
    out += [x for x in (s.lut, s.lights, s.wrapper, s.shadow_material) if x is not None]
    return out + SP.map_images(s)


def _shared(fur, item) -> bool:
    """Whether another holder points to ``item`` too."""
    return any(item in owned(o) for o in holders() if o != fur)


def sharers(fur):
    """Other holders pointing to any datablock ``fur`` points to."""
    mine = set(owned(fur))
    return [o for o in holders() if o != fur and mine & set(owned(o))]


def _drop_orphans(candidates):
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


def _label(fur) -> str:
    return fur.name


def _set_textures(fur, baked):
    s = fur.pelt
    s.shell_images.clear()
    for im in baked["shells"]:
        s.shell_images.add().image = im
    s.fin_image = baked["fin"]
    s.color_image = baked["color"]


def _copy_textures(fur, donor):
    s, d = fur.pelt, donor.pelt
    s.shell_images.clear()
    for r in d.shell_images:
        s.shell_images.add().image = r.image
    s.fin_image, s.color_image = d.fin_image, d.color_image
    s.fin_brightness, s.lean, s.texture_key, s.baked_slices = d.fin_brightness, d.lean, d.texture_key, d.baked_slices
    s.slice_depths = d.slice_depths


def _set_materials(fur, shell_mats, fin_mat, wrapper):
    s = fur.pelt
    s.shell_materials.clear()
    for m in shell_mats:
        s.shell_materials.add().material = m
    s.fin_material = fin_mat
    s.wrapper = wrapper
    mod = fur.modifiers.get("Pelt") or fur.modifiers.new("Pelt", "NODES")
    mod.node_group = wrapper
    fur.data.materials.clear()
    for m in shell_mats + [fin_mat]:
        fur.data.materials.append(m)


def _texture_bytes(fur) -> int:
    s = fur.pelt
    return sum(B.image_bytes(im) for im in textures_of(fur)) + (B.image_bytes(s.lut) if s.lut else 0)


# --- building ---------------------------------------------------------------------------------------

PIXELS = {}   # image session id -> the texture or lookup key its pixels were baked for: undo restores
              # settings, never pixels, so this lives outside the file (see restore_pixels)
WORK = Counter()   # what the builds actually redid, by kind: tests count it ("textures", "lut", "materials", "geometry")


def _textures_current(fur, key) -> bool:
    s = fur.pelt
    return s.texture_key == key and s.color_image is not None and s.fin_image is not None and len(s.shell_images) > 0


def _texture_steps(fur, params, key):
    """Generate the coat's textures in FurGen's steps, then write them into its images. Returns the
    FurGen textures, or None when a donor's were taken."""
    from .. import furgen

    s = fur.pelt
    donor = next((o for o in holders() if o != fur and o.pelt.texture_key == key and o.pelt.color_image), None)
    if donor is not None:
        _copy_textures(fur, donor)
        return None
    tex = yield from furgen.scaled(furgen.generate_steps(params, rng=s.seed), 0.05, 0.45)
    mine = textures_of(fur)
    existing = None if any(_shared(fur, im) for im in mine) else {
        "shells": [r.image for r in s.shell_images], "fin": s.fin_image, "color": s.color_image}
    baked = B.bake_textures(_label(fur), tex, lod=s.texture_lod, existing=existing)
    _set_textures(fur, baked)
    s.fin_brightness = baked["mean_brightness"]
    s.slice_depths = json.dumps([round(float(x), 6) for x in baked["depths"]])
    s.lean = float(np.linalg.norm(tex.lean))
    s.texture_key = key
    s.baked_slices = baked["slices"]
    for im in textures_of(fur):
        PIXELS[_uid(im)] = key
    WORK["textures"] += 1
    return tex


def _build_lut(fur, scene):
    s = fur.pelt
    key = lut_key(fur)
    if s.lut_key == key and s.lut is not None and s.lights is not None:
        return
    WORK["lut"] += 1
    donor = next((o for o in holders() if o != fur and o.pelt.lut_key == key and o.pelt.lut and o.pelt.lights), None)
    if donor is not None:
        s.lut, s.lights, s.lut_key = donor.pelt.lut, donor.pelt.lights, key
        return
    params = params_of(s)
    lut = s.lut if (s.lut is not None and not _shared(fur, s.lut)) else None
    s.lut = B.bake_lut(_label(fur), params.lut_size, s.shininess, existing=lut)
    lights = s.lights if (s.lights is not None and not _shared(fur, s.lights)) else None
    s.lights = M.lights_group(datablock_name(_label(fur), "lights"), s.lut, scene, existing=lights)
    s.lights[B.ROLE] = "lights"
    s.lut_key = key
    PIXELS[_uid(s.lut)] = key


def _uid(item):
    return getattr(item, "session_uid", None) or item.name


def material_key(fur) -> str:
    """What the materials and the wrapper group are built from: the images and lights they point to,
    and the slices and their depths."""
    s = fur.pelt
    items = [r.image for r in s.shell_images] + [s.fin_image, s.color_image, s.lights]
    return _digest({"ids": [None if x is None else _uid(x) for x in items], "slices": _baked_slices(fur),
                    "depths": s.slice_depths, "fin": round(s.fin_brightness, 6)})


def _materials_current(fur, key) -> bool:
    s = fur.pelt
    mod = fur.modifiers.get("Pelt")
    return (s.material_key == key and s.wrapper is not None and s.fin_material is not None and mod is not None
            and mod.node_group == s.wrapper and len(s.shell_materials) == len(s.shell_images)
            and all(r.material is not None for r in s.shell_materials))


def _build_materials(fur):
    """Materials and the wrapper group for the coat's current textures and lights (shared with a coat
    that has the very same images, lights and look)."""
    s = fur.pelt
    key = material_key(fur)
    if _materials_current(fur, key):
        return
    WORK["materials"] += 1
    shells = [r.image for r in s.shell_images]
    donor = next((o for o in holders() if o != fur and o.pelt.is_fur and o.pelt.wrapper is not None
                  and [r.image for r in o.pelt.shell_images] == shells and o.pelt.lights == s.lights
                  and len(o.pelt.shell_materials) == len(shells)), None)
    if donor is not None:
        _set_materials(fur, materials_of(donor)[:-1], donor.pelt.fin_material, donor.pelt.wrapper)
        s.material_key = key
        return
    slices = _baked_slices(fur)
    own = [m for m in materials_of(fur) if not _shared(fur, m)]
    reuse = {m.get(B.ROLE): m for m in own}
    label = _label(fur)
    shell_mats = []
    for i, im in enumerate(shells):
        role = f"Shells {i}"
        m = M.shell_material(datablock_name(label, role), im, i, slices, s.color_image, s.lights, existing=reuse.get(role))
        m[B.ROLE] = role
        shell_mats.append(m)
    fin_mat = M.fin_material(datablock_name(label, "Fin"), s.fin_image, s.fin_brightness, s.lights, existing=reuse.get("Fin"))
    fin_mat[B.ROLE] = "Fin"
    wrapper = s.wrapper if (s.wrapper is not None and not _shared(fur, s.wrapper)) else None
    wrapper = G.wrapper_group(datablock_name(label, "wrapper"), shell_mats, fin_mat, slices, _depths(fur), existing=wrapper)
    wrapper[B.ROLE] = "wrapper"
    _set_materials(fur, shell_mats, fin_mat, wrapper)
    s.material_key = key


def _depths(fur):
    """Mean optical depth of each baked slice (what each shell stands for is weighed by it)."""
    return json.loads(fur.pelt.slice_depths) if fur.pelt.slice_depths else []


def _baked_slices(fur) -> int:
    """Slices the coat's shell images hold (the last image may hold fewer than four)."""
    return fur.pelt.baked_slices or fur.pelt.slices


def build_steps(context, fur, force=False):
    """(Re)generate what the coat's settings need, and only that: textures when their key changed,
    lookup texture and lights when shininess did, materials and groups when what they point to did.
    A generator yielding progress in [0, 1] between steps (the live rebake runs one step a timer tick);
    it checks every setting before it changes anything, and returns the FurGen textures if it made any.
    ``force`` rebakes everything (Bake Textures)."""
    s = fur.pelt
    params = params_of(s)   # ValueError names a bad setting: nothing has changed yet
    check_texture_memory(params)
    if force:
        s.texture_key = s.lut_key = s.material_key = ""
    yield 0.05
    before = owned(fur)
    tex = None
    key = texture_key(fur, params)
    if not _textures_current(fur, key):
        tex = yield from _texture_steps(fur, params, key)
        yield 0.8
    _build_lut(fur, context.scene)
    yield 0.85
    _build_materials(fur)
    yield 0.9
    s.texture_bytes = _texture_bytes(fur)
    M.apply_look(fur, material_settings(s))
    _focal_driver(fur, context.scene)
    sync_shadows(fur)   # and the geometry inputs, the proxy's with them
    yield 0.95
    check_cycles_bounces(context.scene, fur)
    _drop_orphans(before)
    scan_shot(context.scene, [fur])
    s.bake_error = ""
    yield 1.0
    return tex


def build(context, fur, progress=None, force=False):
    """Run :func:`build_steps` to the end at once; returns the FurGen textures if it made any."""
    from .. import furgen
    return furgen.run_steps(build_steps(context, fur, force=force), progress)


def _own_materials(fur):
    """Give ``fur`` its own materials and wrapper if it shares them (the textures stay shared)."""
    s = fur.pelt
    mats = materials_of(fur)
    if not mats or not any(_shared(fur, m) for m in mats + [s.wrapper]):
        return False
    copies = []
    for m in mats:
        c = m.copy()
        c.name = datablock_name(_label(fur), m.get(B.ROLE, "Fin"))
        copies.append(c)
    wrapper = G.wrapper_group(datablock_name(_label(fur), "wrapper"), copies[:-1], copies[-1], _baked_slices(fur), _depths(fur))
    wrapper[B.ROLE] = "wrapper"
    _set_materials(fur, copies[:-1], copies[-1], wrapper)
    sync_geometry(fur)
    return True


def sync_materials(fur):
    """Live look parameters: written where the coat's materials read them (its own custom
    properties), so no material, texture or geometry changes, shared or not."""
    M.apply_look(fur, material_settings(fur.pelt))
    mod = fur.modifiers.get("Pelt")
    if mod is not None and mod.node_group is not None and G.get_input(mod, "Fin Fade Angle") != fur.pelt.fin_fade_angle:
        G.set_input(mod, "Fin Fade Angle", fur.pelt.fin_fade_angle)   # silhouette fins follow the fade
        WORK["geometry"] += 1
        fur.update_tag()


def rebake_lut(fur, scene):
    """Shininess: rewrite only the small lookup texture (its own copy first, if it is shared)."""
    s = fur.pelt
    before = owned(fur)
    if s.lut is None or s.lights is None or _shared(fur, s.lut):
        s.lut_key = ""
        _build_lut(fur, scene)         # a lookup texture and lights group of its own
        _own_materials(fur)
        for mat in materials_of(fur):
            node = mat.node_tree.nodes.get("Pelt Lights")
            if node is not None:
                node.node_tree = s.lights
    else:
        B.bake_lut(_label(fur), s.lut.size[0], s.shininess, existing=s.lut)
        s.lut_key = lut_key(fur)
        PIXELS[_uid(s.lut)] = s.lut_key
    _drop_orphans(before)
    return s.lut


def restore_pixels(context, fur) -> bool:
    """After undo or redo: Blender put the settings back but not the images' pixels. Rebake what was
    baked for other settings than the coat now holds. True if anything was rebaked."""
    s = fur.pelt
    if s.color_image is None or not s.shell_images:   # redone before its first bake had finished
        build(context, fur)
        return True
    stale_textures = any(PIXELS.get(_uid(im), s.texture_key) != s.texture_key for im in textures_of(fur))
    stale_lut = s.lut is not None and PIXELS.get(_uid(s.lut), s.lut_key) != s.lut_key
    if not (stale_textures or stale_lut):
        return False
    if stale_textures:
        s.texture_key = ""
    if stale_lut:
        s.lut_key = ""
    build(context, fur)
    return True


def sync_geometry(fur):
    """Push the coat's geometry settings into its modifier (cheap: no rebake)."""
    s = fur.pelt
    mod = fur.modifiers.get("Pelt")
    if mod is None or mod.node_group is None:
        return
    WORK["geometry"] += 1
    slices = _baked_slices(fur)
    mode = {"OFF": G.STABLE_OFF, "RENDERS": G.STABLE_RENDERS, "ALWAYS": G.STABLE_ALWAYS}[s.stable_mode]
    values = {
        "Surface": s.surface, "Slices": slices, "Height": s.height,
        "Viewport Shells": min(s.viewport_shells, slices), "Render Shells": min(s.render_shells, slices),
        "Auto Shells": s.auto_shells, "Min Shells": s.min_shells, "Max Shells": max(s.min_shells, s.max_shells),
        "Pixels Per Shell": s.pixels_per_shell, "Stable Mode": mode, "Stable Shells": s.stable_shells,
        "Fins": s.fins, "Silhouette Fins": s.silhouette_fins, "Fin Fade Angle": s.fin_fade_angle,
        "Density Mask": s.density_mask, "Length Map": s.length_map, "UV Map": s.uv_map,
        "Tile Size": s.tile_size, "UV Scale": s.uv_scale, "Lean": s.lean, "Comb Angle": s.comb_angle,
        "Comb Map": s.comb_map, "Camera Culling": s.camera_culling, "Cull Margin": s.cull_margin,
        "Motion": bool(MO.parts_of(s)),
    }
    G.set_inputs(mod, values)
    proxy = s.shadow_proxy.modifiers.get(PROXY_MODIFIER) if s.shadow_proxy is not None else None
    if proxy is not None and proxy.node_group is not None:   # the proxy stands for the whole coat: never culled
        G.set_inputs(proxy, dict(values, **{"Camera Culling": False, "Motion": False, "Material": s.shadow_material}))
        s.shadow_proxy.update_tag()
    motion = fur.modifiers.get(MO.MODIFIER)
    if motion is not None and motion.node_group is not None:
        G.set_inputs(motion, MO.input_values(s))
    check_cycles_bounces(bpy.context.scene, fur)   # more shells may need more transparent bounces
    fur.update_tag()


def sync_motion(fur):
    """Give the coat the motion modifier its settings need (its group built from the parts they use),
    or none at all when every amount is zero; then push the inputs."""
    s = fur.pelt
    parts = MO.parts_of(s)
    mod = fur.modifiers.get(MO.MODIFIER)
    if not parts:
        if mod is not None:
            fur.modifiers.remove(mod)
            s.motion_baked = False
            _drop_motion_groups()
    else:
        wrapper = fur.modifiers.get("Pelt")
        if wrapper is not None and wrapper.node_group is not None and "Motion" not in wrapper.node_group.interface.items_tree:
            s.material_key = ""   # a coat from before motion: its group is rebuilt on today's core
            build(bpy.context, fur)
        group = MO.motion_group(parts)
        if mod is None:
            mod = fur.modifiers.new(MO.MODIFIER, "NODES")   # after "Pelt": it moves the coat Pelt built
        if mod.node_group != group:
            mod.node_group = group   # a new group: Blender drops the old bake with it
            s.motion_baked = False
            _drop_motion_groups()
    sync_geometry(fur)


def bake_motion(context, fur, free=False):
    """Store the coat's inertia simulation in the .blend (packed, as Blender's own simulation bakes can
    be), so any frame renders alone, on a farm, where Pelt is not installed, as it played here.
    ``free`` deletes the bake. Returns the frames baked."""
    mod = fur.modifiers.get(MO.MODIFIER)
    if mod is None or "inertia" not in MO.parts_of(fur.pelt):
        raise PeltError(f"'{fur.name}' has no inertia to bake (droop and wind follow the frame: they need no bake)")
    if not free and not bpy.data.filepath:
        raise PeltError("save the file first: the motion bake is packed into the saved .blend")
    if not free:
        mod.bake_target = "PACKED"
    op = bpy.ops.object.geometry_node_bake_delete_single if free else bpy.ops.object.geometry_node_bake_single
    with context.temp_override(object=fur, active_object=fur, selected_objects=[fur], selected_editable_objects=[fur]):
        for bake in mod.bakes:
            op(session_uid=fur.session_uid, modifier_name=mod.name, bake_id=bake.bake_id)
    fur.pelt.motion_baked = not free
    scene = context.scene
    return scene.frame_end - scene.frame_start + 1


def _drop_motion_groups():
    for group in [g for g in bpy.data.node_groups if MO.TAG in g and g.users == 0]:
        bpy.data.node_groups.remove(group)


DRIVEN = ("Focal Pixels", "Frame Width", "Frame Height")


def _focal_driver(fur, scene):
    """Focal length and frame size in pixels from the scene camera and render size: simple expressions
    (no camera: every variable reads 0, and max() keeps the focal length from dividing by zero)."""
    mod = fur.modifiers["Pelt"]
    add_driver(fur, G.input_path(mod, "Focal Pixels"),
               [(name, "SCENE", scene, path) for name, path in (
                   ("lens", "camera.data.lens"), ("sensor", "camera.data.sensor_width"),
                   ("resx", "render.resolution_x"), ("pct", "render.resolution_percentage"))],
               "lens * resx * pct / max(sensor * 100, 1e-6)")
    for name, axis in (("Frame Width", "x"), ("Frame Height", "y")):
        add_driver(fur, G.input_path(mod, name),
                   [("res", "SCENE", scene, f"render.resolution_{axis}"), ("pct", "SCENE", scene, "render.resolution_percentage")],
                   "res * pct / 100")


# --- fur shadows ----------------------------------------------------------------------------------

PROXY_MODIFIER = "Pelt Shadow"
PROXY = "pelt_shadow_proxy"   # ID property on a shadow proxy object


def sync_shadows(fur):
    """Make what casts the coat's shadows match its Fur Shadows mode: the coat itself (Full), a
    shadow-only proxy object (Proxy) or nothing (None); then push the geometry inputs to both."""
    s = fur.pelt
    fur.visible_shadow = s.fur_shadows == "FULL"
    if s.fur_shadows == "PROXY":
        _make_proxy(fur)
    else:
        _drop_proxy(fur)
    sync_geometry(fur)


def _make_proxy(fur):
    s = fur.pelt
    label = _label(fur)
    mat = M.shadow_material(datablock_name(label, "Shadow"), existing=s.shadow_material)
    mat[B.ROLE] = "Shadow"
    s.shadow_material = mat
    proxy = s.shadow_proxy
    if proxy is None:
        proxy = bpy.data.objects.new(f"{fur.name} Shadow", bpy.data.meshes.new(f"{fur.name} Shadow"))
        for coll in fur.users_collection:
            coll.objects.link(proxy)
        proxy.parent = s.surface
        proxy.matrix_parent_inverse.identity()
        proxy.matrix_basis.identity()
        proxy[PROXY] = True
        s.shadow_proxy = proxy
    # seen by shadow rays only; not drawn in viewports (the workbench would show a solid shell)
    for ray in ("camera", "diffuse", "glossy", "transmission", "volume_scatter"):
        setattr(proxy, f"visible_{ray}", False)
    proxy.visible_shadow = True
    proxy.hide_viewport = True
    proxy.hide_select = True
    mod = proxy.modifiers.get(PROXY_MODIFIER) or proxy.modifiers.new(PROXY_MODIFIER, "NODES")
    mod.node_group = G.proxy_group()


def _drop_proxy(fur):
    s = fur.pelt
    proxy, mat = s.shadow_proxy, s.shadow_material
    s.shadow_proxy = None
    s.shadow_material = None
    if proxy is not None:
        mesh = proxy.data
        bpy.data.objects.remove(proxy)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)
    if mat is not None:
        _drop_orphans([mat])
    group = G.find_proxy_group()
    if group is not None and group.users == 0:
        bpy.data.node_groups.remove(group)


def _bake_proxy(context, fur):
    """A baked coat keeps its shadow: the proxy becomes a plain mesh of what it evaluates to."""
    proxy = fur.pelt.shadow_proxy
    if proxy is None or proxy.modifiers.get(PROXY_MODIFIER) is None:
        return
    proxy.hide_viewport = False   # evaluated only where it is drawn
    try:
        dg = context.evaluated_depsgraph_get()
        dg.update()
        mesh = bpy.data.meshes.new_from_object(proxy.evaluated_get(dg), depsgraph=dg)
    finally:
        proxy.hide_viewport = True
    proxy.modifiers.remove(proxy.modifiers[PROXY_MODIFIER])
    _swap_mesh(proxy, mesh)


def _swap_mesh(obj, mesh):
    """``obj`` now shows ``mesh`` (named "<object> Baked"); its old mesh goes if nothing else uses it."""
    old = obj.data
    obj.data = mesh
    mesh.name = f"{obj.name} Baked"
    if old is not None and old.users == 0:
        bpy.data.meshes.remove(old)


def check_cycles_bounces(scene, fur):
    """Shells need transparent bounces in Cycles: raise the limit if it is below the coat's. Coverage
    converged at twice the shell count (32 shells face-on: 40 bounces drew 69 % of the coverage, 48
    drew 86 %, 64 and more all of it), and fins add a few."""
    s = fur.pelt
    shells = min(max(s.max_shells, s.min_shells) if s.auto_shells else s.render_shells, _baked_slices(fur))
    need = 2 * shells + 16
    cycles = getattr(scene, "cycles", None)
    if cycles is None or cycles.transparent_max_bounces >= need:
        return None
    cycles.transparent_max_bounces = need
    if scene.render.engine == "CYCLES" and cycles.max_bounces < need:
        cycles.max_bounces = need
    return need


# --- the shot scan (stable topology) ----------------------------------------------------------------

def shot_range(scene, fur):
    s = fur.pelt
    if s.shot_start or s.shot_end:
        return min(s.shot_start, s.shot_end), max(s.shot_start, s.shot_end)
    return scene.frame_start, scene.frame_end


def shot_signature(scene, fur) -> str:
    start, end = shot_range(scene, fur)
    cam = scene.camera.name if scene.camera else ""
    return f"{start}:{end}:{cam}"


def scan_shot(scene, furs=None) -> dict:
    """Measure each stable Auto coat's wanted shell count on every frame of its shot and store the
    largest (rounded up) as its stable count. One pass over the frames serves every coat; each coat
    outputs only its measured skin meanwhile. Returns {coat name: stable count}."""
    from .. import furgen

    furs = [f for f in (furs if furs is not None else coats(scene)) if is_coat(f) and f.modifiers.get("Pelt")]
    todo = [f for f in furs if f.pelt.auto_shells and f.pelt.stable_mode != "OFF" and scene.camera is not None]
    for f in furs:
        if f not in todo and f.pelt.stable_shells:
            _set_stable(f, 0, "")
    if not todo:
        return {}
    frames = {}
    for f in todo:
        start, end = shot_range(scene, f)
        frames[f.name] = (start, end)
    lo = min(a for a, _ in frames.values())
    hi = max(b for _, b in frames.values())
    current = scene.frame_current, scene.frame_subframe
    needs = {f.name: [] for f in todo}
    try:
        with G.measuring(todo):
            for frame in range(lo, hi + 1):
                scene.frame_set(frame)
                dg = bpy.context.evaluated_depsgraph_get()
                for f in todo:
                    a, b = frames[f.name]
                    if a <= frame <= b:
                        me = f.evaluated_get(dg).data
                        attr = me.attributes.get(A.NEED)
                        if attr is not None and len(attr.data):
                            needs[f.name].append(attr.data[0].value)
    finally:
        scene.frame_set(current[0], subframe=current[1])
    out = {}
    for f in todo:
        count = furgen.stable_count(needs[f.name], _baked_slices(f)) if needs[f.name] else 0
        _set_stable(f, count, shot_signature(scene, f))
        out[f.name] = count
    return out


def _set_stable(fur, count, signature):
    with quiet(fur) as s:
        s.stable_shells = count
        s.scanned_shot = signature
    sync_geometry(fur)


def shot_is_stale(scene, fur) -> bool:
    s = fur.pelt
    return s.auto_shells and s.stable_mode != "OFF" and s.scanned_shot != shot_signature(scene, fur)


# --- create, remove, bake ---------------------------------------------------------------------------

def plan(surface, *, preset="bear", overrides=None, vertex_limit=DEFAULT_VERTEX_LIMIT):
    """Every check :func:`create` makes before it changes anything: (preset params, params with the
    overrides). Raises PeltError saying what is wrong."""
    from .. import furgen

    check_surface(surface)
    overrides = dict(overrides or {})
    if preset not in furgen.PRESETS:
        raise PeltError(f"unknown preset '{preset}'; have {', '.join(sorted(furgen.PRESETS))}")
    base = furgen.PRESETS[preset]
    try:
        params = base.replace(**{k: v for k, v in overrides.items() if k in furgen.SPECS})
    except ValueError as e:
        raise PeltError(str(e)) from None
    auto = overrides.get("auto_shells", True)
    worst = min(overrides.get("max_shells", params.shells), params.shells) if auto else params.shells
    need = estimate(surface, worst, overrides.get("fins", True))
    if need > vertex_limit:
        raise PeltError(f"this coat would have about {need:,} vertices ({worst} shells on {len(surface.data.vertices):,} "
                        f"vertices plus fins), over the limit of {vertex_limit:,}; use fewer shells or a lighter mesh")
    check_texture_memory(params)
    return base, params


def create(context, surface, *, preset="bear", overrides=None, vertex_limit=DEFAULT_VERTEX_LIMIT, progress=None, defer=False):
    """Give ``surface`` a coat (or update the one it has). Raises PeltError before changing anything.
    ``defer``: write the settings now and build in steps on the live timer (Add Fur clicked in the UI)."""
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
            _take_preset(s, base, params, overrides)
            s.fur_shadows = s.fur_shadows   # set, not defaulted: files from before Fur Shadows are told apart by this
            for key in ("auto_shells", "min_shells", "pixels_per_shell", "fins", "silhouette_fins", "stable_mode",
                        "density_mask", "length_map", "seed", "texture_lod", "fur_shadows", "camera_culling", "cull_margin"):
                if key in overrides:
                    setattr(s, key, overrides[key])
            s.uv_map = overrides.get("uv_map") or (surface.data.uv_layers.active.name if surface.data.uv_layers.active else "")
            s.uv_scale = uv_scale(surface, s.uv_map, s.tile_size)
        if defer:
            from . import live
            live.request(fur, delay=0.0)
        else:
            build(context, fur, progress)
    except Exception:
        if made:
            remove(fur)
        raise
    return fur


def _take_preset(s, base, params, overrides):
    """Write a preset's settings (``params``: the preset with the caller's overrides) onto a coat."""
    from .. import furgen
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


def strands_changed(fur, name=None):
    """A strand or texture setting changed: the coat rebakes by itself once the setting rests
    (debounced, in steps: addon/live.py). The azimuth's mean is the comb: it turns the coat at once."""
    from . import live
    from .. import furgen
    s = fur.pelt
    if name == "azimuth":
        try:
            mean = SP.to_param(s.azimuth, "azimuth").mean_hint(furgen.SPECS["azimuth"])
        except ValueError:
            mean = None   # reported by the rebake
        if mean is not None and abs(math.radians(mean) - s.comb_angle) > 1e-6:
            with quiet(fur):
                s.comb_angle = math.radians(mean)
            sync_geometry(fur)
    live.request(fur)


def tile_changed(fur):
    """Tile Size: texels keep their size on the surface (a new UV scale) and the textures rebake."""
    s = fur.pelt
    if s.surface is not None:
        with quiet(fur):
            s.uv_scale = uv_scale(s.surface, s.uv_map, s.tile_size)
    sync_geometry(fur)
    strands_changed(fur)


def uv_changed(fur):
    """UV Map: the tiles follow another UV map, at the texel size Tile Size keeps (no rebake)."""
    s = fur.pelt
    if s.surface is not None:
        with quiet(fur):
            s.uv_scale = uv_scale(s.surface, s.uv_map, s.tile_size)
    sync_geometry(fur)


def apply_preset(context, fur, params=None, look=None, label="", defer=False):
    """Give the coat a preset's strands, textures and look, and rebuild: the coat's Preset (``params``
    None) or a user preset's validated ``params`` and ``look``. Checked before anything changes.
    ``defer``: the rebuild runs in steps on the live timer (the settings change at once)."""
    from .. import furgen
    s = fur.pelt
    params = params or furgen.PRESETS[s.preset]
    check_texture_memory(params, f"the textures of preset '{label or s.preset}'")
    with quiet(fur):
        _take_preset(s, params, params, {})
        for key, value in (look or {}).items():
            setattr(s, key, value)
        s.preset_name = label
        if s.surface is not None:
            s.uv_scale = uv_scale(s.surface, s.uv_map, s.tile_size)
    if defer:
        from . import live
        sync_geometry(fur)
        live.request(fur, delay=0.0)
    else:
        build(context, fur)


QUIET = "pelt_quiet"   # ID property: the coat's property callbacks wait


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


def _rename_for(heir, items):
    """Shared datablocks take the name of the coat that now holds them (names are for people only)."""
    for item in items:
        role = item.get(B.ROLE)
        if role:
            item.name = datablock_name(heir.name, role)


def remove(fur):
    """Delete a coat and every datablock it points to that no other holder points to."""
    _drop_proxy(fur)
    items = owned(fur)
    others = sharers(fur)
    name = fur.name
    mesh = fur.data
    bpy.data.objects.remove(fur)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)
    _drop_orphans(items)
    for heir in others:   # what passed on takes the name of a coat that holds it
        _rename_for(heir, [x for x in owned(heir) if x in items and x.name.startswith(f"Pelt {name} ")
                           or x in items and x.name in (f"Pelt {name}", f"Pelt Lights {name}")])
    _drop_motion_groups()
    if not all_coats():
        for group in (G.find_core(), M.find_shading()):
            if group is not None and group.users == 0:
                bpy.data.node_groups.remove(group)


def refresh_lights(scene):
    """Bring every coat's lights group in line with the scene's lights (rebuilding a missing lookup
    texture or group). Returns (coats updated, coats in the scene)."""
    changed = 0
    furs = coats(scene)
    for fur in furs:
        s = fur.pelt
        if s.lut is None or s.lights is None:
            s.lut_key = ""
            before = owned(fur)
            _build_lut(fur, scene)
            _build_materials(fur)
            _drop_orphans(before)
            changed += 1
        elif s.lights.get(M.LIGHTS_TAG) != M.lights_key(scene, s.lut):
            M.lights_group(s.lights.name, s.lut, scene, existing=s.lights)
            changed += 1
    return changed, len(furs)


def bake_to_mesh(context, fur, export_ready=False):
    """Replace the live coat by a plain mesh of its evaluated geometry (UVs, attributes, materials kept).
    The baked object keeps pointing to its datablocks, so live coats never rewrite them in place.
    ``export_ready``: one image and Principled material per drawn shell and for the fins instead, that
    glTF carries (addon.gltf). Returns the mesh and, for an export-ready bake, what it costs."""
    dg = context.evaluated_depsgraph_get()
    evaluated = fur.evaluated_get(dg)
    mesh = bpy.data.meshes.new_from_object(evaluated, preserve_all_data_layers=True, depsgraph=dg)
    stats = None
    if export_ready:
        if fur.pelt.color_image is None or fur.pelt.fin_image is None or not fur.pelt.shell_images:
            bpy.data.meshes.remove(mesh)
            raise PeltError(f"'{fur.name}' has no baked textures to export; use Bake Textures first")
        stats = GLTF.make_export_ready(fur, mesh, _baked_slices(fur))
        bpy.data.meshes.remove(mesh)
        mesh = stats["mesh"]
    if export_ready:   # glTF has no shadow-only objects: an engine's own shadows stand in
        _drop_proxy(fur)
    else:
        _bake_proxy(context, fur)
    modifier = fur.modifiers["Pelt"]
    for name in DRIVEN:
        fur.driver_remove(G.input_path(modifier, name))
    wrapper = fur.pelt.wrapper
    fur.modifiers.remove(modifier)
    motion = fur.modifiers.get(MO.MODIFIER)   # its displacement is in the baked mesh already
    if motion is not None:
        fur.modifiers.remove(motion)
        _drop_motion_groups()
    if A.VERTEX in mesh.attributes:
        mesh.attributes.remove(mesh.attributes[A.VERTEX])
    _swap_mesh(fur, mesh)
    if A.UV in mesh.uv_layers:   # the UV map exporters (glTF) take
        mesh.uv_layers.active = mesh.uv_layers[A.UV]
    before = owned(fur)
    s = fur.pelt
    if export_ready:   # the baked object now holds exactly what it draws, and the lookup texture
        s.shell_images.clear()
        for im in stats["shell_images"]:
            s.shell_images.add().image = im
        s.shell_materials.clear()
        for m in stats["shell_materials"]:
            s.shell_materials.add().material = m
        s.fin_image, s.fin_material = stats["fin_image"], stats["fin_material"]
        s.color_image = None
        s.lights = None
    s.wrapper = None
    s.is_fur = False
    fur[BAKED] = True
    _drop_orphans(before + ([wrapper] if wrapper is not None else []))
    return mesh, stats


def export_gltf(context, fur, filepath, include_surface=True) -> dict:
    """Write ``fur`` (and its surface) to a binary glTF at ``filepath`` through Blender's exporter, baked
    for export on a temporary copy, so the scene is left as it was; the lookup texture goes beside it
    as ``<name>_lut.png`` (8-bit data) for an engine's sheen. Returns the bake's costs and the paths written."""
    import os
    path = os.path.splitext(filepath)[0]
    copy = fur.copy()
    copy.pelt.shadow_proxy = copy.pelt.shadow_material = None   # the coat's own proxy stays where it is
    context.scene.collection.objects.link(copy)
    selected = list(context.selected_objects)
    active = context.view_layer.objects.active
    name = fur.name
    fur.name = "Pelt exporting"   # the copy goes out under the coat's own name (names are cosmetic here)
    copy.name = name
    try:
        mesh, stats = bake_to_mesh(context, copy, export_ready=True)
        for o in selected:
            o.select_set(False)
        copy.select_set(True)
        if include_surface and fur.pelt.surface is not None:
            fur.pelt.surface.select_set(True)
        context.view_layer.objects.active = copy
        result = bpy.ops.export_scene.gltf(filepath=path + ".glb", export_format="GLB", use_selection=True,
                                           export_attributes=True, export_extras=True)
        if result != {"FINISHED"}:
            raise PeltError(f"Blender's glTF exporter could not write {path}.glb")
        lut_path = path + "_lut.png"
        if fur.pelt.lut is not None:
            B.save_data_png(fur.pelt.lut, lut_path)
    finally:
        items = owned(copy) if copy.name in bpy.data.objects else []
        data = copy.data
        bpy.data.objects.remove(copy)
        if data is not None and data.users == 0:
            bpy.data.meshes.remove(data)
        _drop_orphans(items)
        fur.name = name
        chosen = set(selected)
        for o in bpy.context.view_layer.objects:
            o.select_set(o in chosen)
        context.view_layer.objects.active = active
    stats = {k: v for k, v in stats.items() if k in ("textures", "texture_bytes", "draw_calls")}
    return dict(stats, glb=path + ".glb", lut=lut_path if fur.pelt.lut is not None else None)
