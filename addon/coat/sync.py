"""Push a coat's settings where the renderer reads them, without rebaking anything: the coat's and the
shadow proxy's modifier inputs, the motion modifier, what casts the fur's shadows, the look the
materials read from the coat object, the camera drivers, and Cycles' transparent bounces."""

from __future__ import annotations

import bpy

from ... import settings as S
from ...shaders import materials as M
from ...shaders.nodetree import add_driver
from ..geometry import inputs as GI
from ..geometry import motion as MO
from ..geometry.proxy import find_proxy_group, proxy_group
from ..geometry import skin as SK
from ..images import ROLE
from .owners import WORK, datablock_name, drop_orphans, label
from .params import baked_slices, look_of

PROXY_MODIFIER = "Pelt Shadow"
PROXY = "pelt_shadow_proxy"   # ID property on a shadow proxy object
DRIVEN = ("Focal Pixels", "Frame Width", "Frame Height")


def geometry(fur):
    """Push the coat's geometry settings into its modifier, the proxy's and the motion modifier's."""
    s = fur.pelt
    mod = fur.modifiers.get("Pelt")
    if mod is None or mod.node_group is None:
        return
    WORK["geometry"] += 1
    skin(fur)
    values = S.input_values(s, S.COAT)
    GI.set_inputs(mod, values)
    proxy = s.shadow_proxy.modifiers.get(PROXY_MODIFIER) if s.shadow_proxy is not None else None
    if proxy is not None and proxy.node_group is not None:   # the proxy stands for the whole coat: never culled
        GI.set_inputs(proxy, dict(values, **{"Camera Culling": False, "Motion": False, "Simplified Skin": False,
                                             "Material": s.shadow_material}))
        s.shadow_proxy.update_tag()
    motion = fur.modifiers.get(MO.MODIFIER)
    if motion is not None and motion.node_group is not None:
        GI.set_inputs(motion, S.input_values(s, S.MOTION))
    cycles_bounces(bpy.context.scene, fur)   # more shells may need more transparent bounces
    fur.update_tag()


def look(fur):
    """Live look parameters: written where the coat's materials read them (its own custom properties),
    so no material, texture or geometry changes, shared or not; silhouette fins follow the fin fade."""
    M.apply_look(fur, look_of(fur.pelt))
    mod = fur.modifiers.get("Pelt")
    if mod is not None and mod.node_group is not None and GI.get_input(mod, "Fin Fade Angle") != fur.pelt.fin_fade_angle:
        GI.set_input(mod, "Fin Fade Angle", fur.pelt.fin_fade_angle)
        WORK["geometry"] += 1
        fur.update_tag()


def motion(fur):
    """Give the coat the motion modifier its settings need (its group built from the parts they use),
    or none at all when every amount is zero; then push the inputs."""
    s = fur.pelt
    parts = S.motion_parts(s)
    mod = fur.modifiers.get(MO.MODIFIER)
    if not parts:
        if mod is not None:
            fur.modifiers.remove(mod)
            s.motion_baked = False
            drop_motion_groups()
    else:
        group = MO.motion_group(parts)
        if mod is None:
            mod = fur.modifiers.new(MO.MODIFIER, "NODES")   # after "Pelt": it moves the coat Pelt built
        if mod.node_group != group:
            mod.node_group = group   # a new group: Blender drops the old bake with it
            s.motion_baked = False
            drop_motion_groups()
    geometry(fur)


def skin(fur):
    """Simplify Skin: before the coat's modifier, one that fetches the surface and a Decimate that
    un-subdivides it (the coat then grows from its input); neither at level 0, nor while the fur moves."""
    s = fur.pelt
    level = S.skin_level(s)
    if level == 0:
        drop_skin(fur)
        return
    fetch, simplify = fur.modifiers.get(SK.SKIN_MODIFIER), fur.modifiers.get(SK.SIMPLIFY_MODIFIER)
    if fetch is None:
        fetch = fur.modifiers.new(SK.SKIN_MODIFIER, "NODES")
    if fetch.node_group is None or SK.SKIN_TAG not in fetch.node_group:
        fetch.node_group = SK.skin_group()
    GI.set_input(fetch, "Surface", s.surface)
    if simplify is None:
        simplify = fur.modifiers.new(SK.SIMPLIFY_MODIFIER, "DECIMATE")
        simplify.decimate_type = "UNSUBDIV"
    if simplify.iterations != level:
        simplify.iterations = level
    for index, mod in enumerate((fetch, simplify)):   # first in the stack: the coat grows from their result
        at = fur.modifiers.find(mod.name)
        if at != index:
            fur.modifiers.move(at, index)


def drop_skin(fur):
    """Remove Simplify Skin's modifiers from ``fur`` (if it has them) and the shared group once unused."""
    mods = [m for m in (fur.modifiers.get(SK.SKIN_MODIFIER), fur.modifiers.get(SK.SIMPLIFY_MODIFIER)) if m is not None]
    for mod in mods:
        fur.modifiers.remove(mod)
    if mods:
        drop_skin_group()


def drop_skin_group():
    group = SK.find_skin_group()
    if group is not None and group.users == 0:
        bpy.data.node_groups.remove(group)


def drop_motion_groups():
    for group in [g for g in bpy.data.node_groups if MO.TAG in g and g.users == 0]:
        bpy.data.node_groups.remove(group)


def camera_drivers(fur, scene):
    """Focal length and frame size in pixels from the scene camera and render size: simple expressions
    (no camera: every variable reads 0, and max() keeps the focal length from dividing by zero)."""
    mod = fur.modifiers["Pelt"]
    add_driver(fur, GI.input_path(mod, "Focal Pixels"),
               [(name, "SCENE", scene, path) for name, path in (
                   ("lens", "camera.data.lens"), ("sensor", "camera.data.sensor_width"),
                   ("resx", "render.resolution_x"), ("pct", "render.resolution_percentage"))],
               "lens * resx * pct / max(sensor * 100, 1e-6)")
    for name, axis in (("Frame Width", "x"), ("Frame Height", "y")):
        add_driver(fur, GI.input_path(mod, name),
                   [("res", "SCENE", scene, f"render.resolution_{axis}"), ("pct", "SCENE", scene, "render.resolution_percentage")],
                   "res * pct / 100")


def cycles_bounces(scene, fur):
    """Shells need transparent bounces in Cycles: raise the limit if it is below the coat's. Coverage
    converged at twice the shell count (32 shells face-on: 40 bounces drew 69 % of the coverage, 48
    drew 86 %, 64 and more all of it), and fins add a few."""
    s = fur.pelt
    shells = min(max(s.max_shells, s.min_shells) if s.auto_shells else s.render_shells, baked_slices(fur))
    need = 2 * shells + 16
    cycles = getattr(scene, "cycles", None)
    if cycles is None or cycles.transparent_max_bounces >= need:
        return None
    cycles.transparent_max_bounces = need
    if scene.render.engine == "CYCLES" and cycles.max_bounces < need:
        cycles.max_bounces = need
    return need


# --- fur shadows ----------------------------------------------------------------------------------

def shadows(fur):
    """Make what casts the coat's shadows match its Fur Shadows mode: the coat itself (Full), a
    shadow-only proxy object (Proxy) or nothing (None); then push the geometry inputs to both."""
    s = fur.pelt
    fur.visible_shadow = s.fur_shadows == "FULL"
    if s.fur_shadows == "PROXY":
        _make_proxy(fur)
    else:
        drop_proxy(fur)
    geometry(fur)


def _make_proxy(fur):
    s = fur.pelt
    mat = M.shadow_material(datablock_name(label(fur), "Shadow"), existing=s.shadow_material)
    mat[ROLE] = "Shadow"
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
    mod.node_group = proxy_group()


def drop_proxy(fur):
    """Remove the coat's shadow proxy, its material and (unused) group."""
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
        drop_orphans([mat])
    group = find_proxy_group()
    if group is not None and group.users == 0:
        bpy.data.node_groups.remove(group)
