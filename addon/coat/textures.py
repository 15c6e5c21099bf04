"""A coat's images and materials: the texture images FurGen's output goes into, the lookup texture and
the lights group that carry the sheen, and the materials and wrapper group that draw them. Each level
is shared by coats with equal settings and copied on write (see :mod:`.owners`)."""

from __future__ import annotations

import json

import numpy as np

from ... import furgen
from ...shaders import materials as M
from .. import images as B
from ..geometry.wrapper import set_depths, wrapper_group, wrapper_steps
from ..images import ROLE
from . import sync
from .owners import WORK, datablock_name, drop_orphans, holders, label, materials_of, owned, shared, textures_of, uid
from .params import baked_slices, depths, digest, lut_key, params_of
from .variants import stored_plan
from ...furgen import variants as V

PIXELS = {}   # image session id -> the texture or lookup key its pixels were baked for: undo restores
              # settings, never pixels, so this lives outside the file (see build.restore_pixels)


def textures_current(fur, key) -> bool:
    s = fur.pelt
    return (s.texture_key == key and s.color_image is not None and s.fin_image is not None and len(s.shell_images) > 0
            and len(s.variant_images) == (stored_plan(s).count - 1) * (len(s.shell_images) + 2))


def variant_textures(fur, k):
    """Variant ``k``'s images, {"shells", "fin", "color"}: the coat's own for 0, else the k-th block of
    its Surface Map variants' images."""
    s = fur.pelt
    if k == 0:
        return {"shells": [r.image for r in s.shell_images], "fin": s.fin_image, "color": s.color_image}
    per = len(s.shell_images) + 2
    block = [r.image for r in s.variant_images][(k - 1) * per:k * per]
    return {"shells": block[:-2], "fin": block[-2], "color": block[-1]}


def texture_steps(fur, params, key, variant_plan=None, axes=None):
    """Generate the coat's textures in FurGen's steps, then write them into its images: one strand set,
    or one per Surface Map variant (furgen.variants), all from the same seed. Returns the first
    variant's FurGen textures, or None when a donor's were taken."""
    s = fur.pelt
    donor = next((o for o in holders() if o != fur and o.pelt.texture_key == key and o.pelt.color_image), None)
    if donor is not None:
        _copy_textures(fur, donor)
        return None
    sets, shear = V.strand_sets(params, axes or {}, variant_plan or V.VariantPlan(), s.seed)
    count = len(sets)
    keep = not any(shared(fur, im) for im in textures_of(fur))
    baked, first = [], None
    for k, one in enumerate(sets):
        span = 0.05 + 0.75 * k / count, 0.05 + 0.75 * (k + 1) / count
        tex = yield from furgen.scaled(furgen.generate_steps(one, rng=s.seed, shear=shear), span[0], span[0] + 0.87 * (span[1] - span[0]))
        first = tex if first is None else first
        existing = None
        if keep and k == 0:
            existing = variant_textures(fur, 0)
        elif keep and len(s.variant_images) >= k * (len(s.shell_images) + 2):
            existing = variant_textures(fur, k)
            roles = [im.get(ROLE, "") for im in (*existing["shells"], existing["fin"], existing["color"])]
            if roles != [f"Shells {g}" for g in range(len(existing["shells"]))] + ["Fin", "Color"]:
                existing = None   # laid out for other slices: made anew (the old ones are dropped)
        name = label(fur) if k == 0 else f"{label(fur)} Variant {k}"
        baked.append((yield from furgen.scaled(B.bake_texture_steps(name, tex, lod=s.texture_lod, existing=existing),
                                               span[0] + 0.87 * (span[1] - span[0]), span[1])))
    _set_textures(fur, baked)
    s.fin_brightness = float(np.mean([b["mean_brightness"] for b in baked]))
    # one shell set draws every variant: each slice stands for the variants' mean optical depth
    s.slice_depths = json.dumps([round(float(x), 6) for x in np.mean([b["depths"] for b in baked], axis=0)])
    s.lean = float(np.linalg.norm(first.lean))
    s.texture_key = key
    s.baked_slices = baked[0]["slices"]
    for im in textures_of(fur):
        PIXELS[uid(im)] = key
    WORK["textures"] += 1
    return first


def _set_textures(fur, baked):
    s = fur.pelt
    s.shell_images.clear()
    for im in baked[0]["shells"]:
        s.shell_images.add().image = im
    s.fin_image = baked[0]["fin"]
    s.color_image = baked[0]["color"]
    s.variant_images.clear()
    for more in baked[1:]:
        for im in (*more["shells"], more["fin"], more["color"]):
            s.variant_images.add().image = im


def _copy_textures(fur, donor):
    s, d = fur.pelt, donor.pelt
    s.shell_images.clear()
    for r in d.shell_images:
        s.shell_images.add().image = r.image
    s.variant_images.clear()
    for r in d.variant_images:
        s.variant_images.add().image = r.image
    s.fin_image, s.color_image = d.fin_image, d.color_image
    s.fin_brightness, s.lean, s.texture_key, s.baked_slices = d.fin_brightness, d.lean, d.texture_key, d.baked_slices
    s.slice_depths = d.slice_depths


def texture_bytes(fur) -> int:
    s = fur.pelt
    return sum(B.image_bytes(im) for im in textures_of(fur)) + (B.image_bytes(s.lut) if s.lut else 0)


# --- the lookup texture and the lights group ----------------------------------------------------------

def build_lut(fur, scene):
    """The coat's lookup texture and lights group for its shininess (a donor's, if another coat has them)."""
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
    lut = s.lut if (s.lut is not None and not shared(fur, s.lut)) else None
    s.lut = B.bake_lut(label(fur), params.lut_size, s.shininess, existing=lut)
    lights = s.lights if (s.lights is not None and not shared(fur, s.lights)) else None
    s.lights = M.lights_group(datablock_name(label(fur), "lights"), s.lut, scene, existing=lights)
    s.lights[ROLE] = "lights"
    s.lut_key = key
    PIXELS[uid(s.lut)] = key


def rebake_lut(fur, scene):
    """Shininess: rewrite only the small lookup texture (its own copy first, if it is shared)."""
    s = fur.pelt
    before = owned(fur)
    if s.lut is None or s.lights is None or shared(fur, s.lut):
        s.lut_key = ""
        build_lut(fur, scene)         # a lookup texture and lights group of its own
        own_materials(fur)
        for mat in materials_of(fur):
            node = mat.node_tree.nodes.get("Pelt Lights")
            if node is not None:
                node.node_tree = s.lights
    else:
        B.bake_lut(label(fur), s.lut.size[0], s.shininess, existing=s.lut)
        s.lut_key = lut_key(fur)
        PIXELS[uid(s.lut)] = s.lut_key
    drop_orphans(before)
    return s.lut


def refresh_lights(scene, furs):
    """Bring the coats' lights groups in line with the scene's lights (rebuilding a missing lookup
    texture or group). Returns the number of coats updated."""
    changed = 0
    for fur in furs:
        s = fur.pelt
        if s.lut is None or s.lights is None:
            s.lut_key = ""
            before = owned(fur)
            build_lut(fur, scene)
            build_materials(fur)
            drop_orphans(before)
            changed += 1
        elif s.lights.get(M.LIGHTS_TAG) != M.lights_key(scene, s.lut):
            M.lights_group(s.lights.name, s.lut, scene, existing=s.lights)
            changed += 1
    return changed


# --- materials and the wrapper group ------------------------------------------------------------------

def material_key(fur) -> str:
    """What the materials and the wrapper group are built from: the images and lights they point to and
    the slices, then (after a colon) what a rebake with another seed changes and is set in place: the
    slices' depths in the wrapper and the fins' brightness."""
    s = fur.pelt
    items = [r.image for r in s.shell_images] + [s.fin_image, s.color_image, s.lights] + [r.image for r in s.variant_images]
    built = digest({"ids": [None if x is None else uid(x) for x in items], "slices": baked_slices(fur),
                    **({"levels": s.variant_levels} if s.variant_levels else {})})
    return f"{built}:{digest([s.slice_depths, round(s.fin_brightness, 6)])}"


def _materials_whole(fur) -> bool:
    """The coat has its materials and wrapper group, and its modifier uses the wrapper."""
    s = fur.pelt
    mod = fur.modifiers.get("Pelt")
    return (s.wrapper is not None and s.fin_material is not None and mod is not None
            and mod.node_group == s.wrapper and len(s.shell_materials) == len(s.shell_images)
            and all(r.material is not None for r in s.shell_materials))


def build_materials(fur):
    """Materials and the wrapper group for the coat's current textures and lights (shared with a coat
    that has the very same images, lights and look)."""
    furgen.run_steps(material_steps(fur))


def material_steps(fur):
    """:func:`build_materials` in steps, a material or the wrapper group a step (yields the fraction done)."""
    s = fur.pelt
    key = material_key(fur)
    whole = _materials_whole(fur)
    if whole and s.material_key == key:
        return
    if (whole and s.material_key.split(":")[0] == key.split(":")[0]
            and not shared(fur, s.wrapper) and not shared(fur, s.fin_material)):
        set_depths(s.wrapper, baked_slices(fur), depths(fur))   # only these numbers changed (a new seed)
        M.set_fin_brightness(s.fin_material, s.fin_brightness)
        s.material_key = key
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
    slices = baked_slices(fur)
    own = [m for m in materials_of(fur) if not shared(fur, m)]
    reuse = {m.get(ROLE): m for m in own}
    name = label(fur)
    shell_mats = []
    variant_plan = stored_plan(s)
    others = [variant_textures(fur, k) for k in range(1, variant_plan.count)]
    levels = variant_plan.to_json()
    for i, im in enumerate(shells):
        role = f"Shells {i}"
        m = M.shell_material(datablock_name(name, role), im, i, slices, s.color_image, s.lights, existing=reuse.get(role),
                             variants=[(v["shells"][i], v["color"]) for v in others], levels=levels)
        m[ROLE] = role
        shell_mats.append(m)
        yield (i + 1) / (len(shells) + 2)
    fin_mat = M.fin_material(datablock_name(name, "Fin"), s.fin_image, s.fin_brightness, s.lights, existing=reuse.get("Fin"),
                             variants=[v["fin"] for v in others], levels=levels)
    fin_mat[ROLE] = "Fin"
    yield (len(shells) + 1) / (len(shells) + 2)
    wrapper = s.wrapper if (s.wrapper is not None and not shared(fur, s.wrapper)) else None
    wrapper = yield from furgen.scaled(wrapper_steps(datablock_name(name, "wrapper"), shell_mats, fin_mat, slices,
                                                     depths(fur), existing=wrapper), (len(shells) + 1) / (len(shells) + 2), 1.0)
    wrapper[ROLE] = "wrapper"
    _set_materials(fur, shell_mats, fin_mat, wrapper)
    s.material_key = key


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


def own_materials(fur):
    """Give ``fur`` its own materials and wrapper if it shares them (the textures stay shared)."""
    s = fur.pelt
    mats = materials_of(fur)
    if not mats or not any(shared(fur, m) for m in mats + [s.wrapper]):
        return False
    copies = []
    for m in mats:
        c = m.copy()
        c.name = datablock_name(label(fur), m.get(ROLE, "Fin"))
        copies.append(c)
    # the wrapper is copied too, not rebuilt: a file's coat made by an older Pelt keeps the wrapper its
    # materials were built with (they agree on the attributes the coat carries)
    if s.wrapper is None:
        wrapper = wrapper_group(datablock_name(label(fur), "wrapper"), copies[:-1], copies[-1], baked_slices(fur), depths(fur))
    else:
        wrapper = s.wrapper.copy()
        wrapper.name = datablock_name(label(fur), "wrapper")
        swap = dict(zip(mats, copies))
        for node in wrapper.nodes:
            if node.bl_idname == "GeometryNodeSetMaterial" and node.inputs["Material"].default_value in swap:
                node.inputs["Material"].default_value = swap[node.inputs["Material"].default_value]
    wrapper[ROLE] = "wrapper"
    _set_materials(fur, copies[:-1], copies[-1], wrapper)
    sync.geometry(fur)
    return True
