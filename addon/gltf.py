"""A baked coat made export-ready: one image and one Principled BSDF material per drawn shell, plus the
fins, in the node patterns Blender's glTF exporter recognises (an image's colour and alpha straight
into Base Color and Alpha, alpha mode BLEND).

Why one image per shell: the shells' UVs run over many tiles and rely on wrapping, which glTF's texture
transform cannot give a sub-rectangle of an atlas, and a glTF material reads one texture's alpha, not
one channel of four. Each image holds what the live material computes for that shell (its own slice,
its share of the coat's transmittance, the colour at the middle of the slices it stands for), so a
shell count below the slice count exports exactly what renders.
"""

from __future__ import annotations

import numpy as np
import bpy

from ..furgen import export as X
from .. import attributes as A
from ..shaders import materials as M
from . import images as B
from .arrays import attribute, pixels
from .coat import textures as T, variants as VR

EXPORT_ROLE = "Export"
HAIR_TANGENT = "_HAIR_TANGENT"   # point vector: the mean hair direction, for an engine's sheen, in glTF's axes (+Y up)
FIN_WEIGHT = "_FIN_WEIGHT"       # point float, on fins: the grazing chord's share (coverage 1 - (1 - alpha)^weight)
FINS_EXTRA = "pelt_fins"         # node extra of the glTF's fin node (a separate node, left out by default)
SURFACE_COLOUR = "Color"          # point colour (COLOR_0): Colour Source's colour, times each shell's base colour


def _image(name, rgba, existing=None):
    """An 8-bit sRGB image with straight alpha, packed (glTF's base colour + alpha)."""
    h, w = rgba.shape[:2]
    im = existing if existing is not None and not existing.is_float and tuple(existing.size) == (w, h) else None
    if im is None:
        im = bpy.data.images.new(name, w, h, alpha=True)
    im.colorspace_settings.name = "sRGB"
    im.alpha_mode = "STRAIGHT"
    # the values are already sRGB-encoded: byte images store them as they are
    im.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).reshape(-1))
    im.update()
    im.pack()
    im[B.ROLE] = EXPORT_ROLE
    return im


def _material(name, image, vertex_colour=False):
    """Principled BSDF with ``image`` as base colour and alpha; ``vertex_colour``: times the mesh's
    colour attribute (glTF's base colour x COLOR_0, which the exporter writes from this pattern)."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    bsdf = nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular IOR Level"].default_value = 0.0   # the live fur is a diffuse surface
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.extension = "REPEAT"
    colour = tex.outputs["Color"]
    if vertex_colour:
        painted = nodes.new("ShaderNodeVertexColor")
        painted.layer_name = SURFACE_COLOUR
        mix = nodes.new("ShaderNodeMix")
        mix.data_type, mix.blend_type = "RGBA", "MULTIPLY"
        mix.inputs["Factor"].default_value = 1.0
        links.new(colour, mix.inputs[6])
        links.new(painted.outputs["Color"], mix.inputs[7])
        colour = mix.outputs[2]
    links.new(colour, bsdf.inputs["Base Color"])
    links.new(tex.outputs["Alpha"], bsdf.inputs["Alpha"])
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    mat.surface_render_method = "BLENDED"
    mat.use_backface_culling = False
    mat[B.ROLE] = EXPORT_ROLE
    return mat


def _extras(mat, fur, height, sheen):
    """What an engine needs to replace the averaged sheen by the real one (glTF extras on request)."""
    s = fur.pelt
    mat["pelt_sheen_in_base_color"] = sheen          # strength x average, times the shade, in the colour
    mat["pelt_sheen_strength"] = float(s.sheen_strength)
    mat["pelt_self_shadow"] = float(s.self_shadow)
    mat["pelt_kind"] = "shell" if height is not None else "fin"
    mat["pelt_shell_fade_angle"] = float(s.shell_fade_angle)   # radians: what an engine's angle fade needs
    mat["pelt_fin_fade_angle"] = float(s.fin_fade_angle)
    # the live materials' light through the strands and ambient gain (shaders.materials), for the same light
    mat["pelt_transmission"] = M.TT_STRENGTH
    mat["pelt_forward"] = M.TT_FORWARD
    mat["pelt_terminator"] = M.TT_TERMINATOR
    mat["pelt_ambient_gain"] = M.AMBIENT_GAIN
    if height is not None:
        mat["pelt_height"] = height                  # 0 skin, 1 top shell; fins: their texture's v


def _faces(mesh):
    """Per face: first loop, loop count, kind, and height / weight / fill of its first vertex."""
    n = len(mesh.polygons)
    start = np.empty(n, np.int32)
    total = np.empty(n, np.int32)
    mesh.polygons.foreach_get("loop_start", start)
    mesh.polygons.foreach_get("loop_total", total)
    loops = np.empty(len(mesh.loops), np.int32)
    mesh.loops.foreach_get("vertex_index", loops)
    kind = np.empty(n, np.int32)
    mesh.attributes[A.KIND].data.foreach_get("value", kind)
    first = loops[start]
    return start, total, loops, kind, first


def _tilt(t, n) -> float:
    """The hairs' mean angle from the skin normal (radians), from the direction the lighting uses (t)."""
    cos = (t * n).sum(axis=1) / np.maximum(np.linalg.norm(t, axis=1) * np.linalg.norm(n, axis=1), 1e-12)
    return float(np.arccos(np.clip(cos.mean(), 0.0, 1.0)))


def shell_plan(kind, face_height, face_weight, slices):
    """Which faces to keep and their material slot: drawn shells bottom up (their slice order), then the
    fins. Shells faded out (weight 0) are dropped. Returns (keep mask, slot per kept face, slice per slot)."""
    shell = kind == A.KIND_SHELL
    fin = kind == A.KIND_FIN
    slice_of = np.rint(face_height * slices).astype(np.int64) - 1
    keep = fin | (shell & (face_weight > 0.0))
    drawn = np.unique(slice_of[shell & keep])
    slot = np.where(fin, len(drawn), np.searchsorted(drawn, slice_of))
    return keep, slot[keep], drawn


def make_export_ready(fur, mesh, slices, separate_fins=False) -> dict:
    """A new mesh from ``mesh`` (a coat's baked geometry) for export, with its images and materials, and
    what it costs: {"mesh", "fin_mesh", "shell_images", "shell_materials", "fin_image", "fin_material",
    "textures", "texture_bytes", "draw_calls"} (one primitive per material: draw calls = materials).
    ``separate_fins``: the fins go in a mesh of their own ("fin_mesh", None without fins), for a glTF
    whose stock view shows shells only (a stock importer cannot fade fins by angle: they show as cards)."""
    s = fur.pelt
    start, total, loops, kind, first = _faces(mesh)
    height, weight, fill = (attribute(mesh, name) for name in (A.HEIGHT, A.WEIGHT, A.FILL))
    tangent, normal = attribute(mesh, A.TANGENT, 3), attribute(mesh, A.BASE_NORMAL, 3)
    keep, slot, drawn = shell_plan(kind, height[first], weight[first], slices)
    # one face of each drawn shell gives its weight and fill (uniform over a shell)
    shell_faces = np.flatnonzero(keep & (kind == A.KIND_SHELL))
    per_slot = np.full(len(drawn), -1)
    per_slot[slot[kind[keep] == A.KIND_SHELL]] = shell_faces
    # Colour Source: the textures hold the root-to-tip tint (white to Tip Tint) and COLOR_0 the surface's
    # colour at each vertex (core glTF multiplies them); the averaged sheen is then tinted by it too
    painted = bool(s.color_map) and A.COLOR in mesh.attributes
    colours = attribute(mesh, A.COLOR, 4) if painted else None
    look = dict(root=(1.0, 1.0, 1.0) if painted else tuple(s.root_color), tip=tuple(s.tip_tint) if painted else tuple(s.tip_color),
                self_shadow=float(s.self_shadow))
    sheen = float(s.sheen_strength) * X.sheen_average(pixels(s.lut), _tilt(tangent, normal)) if s.lut is not None else 0.0
    # Surface Map variants: a glTF material cannot blend them, so each face takes its dominant one (the
    # variant of most weight over its corners) and every (shell, variant) drawn gets its own material
    count = VR.stored_plan(s).count
    dominant = np.zeros(len(kind), np.int64)
    if count > 1 and A.VARIANT in mesh.attributes:
        weights = VR.variant_weights(s, attribute(mesh, A.VARIANT, 3)[:, :2])
        dominant = np.add.reduceat(weights[loops], start, axis=0).argmax(axis=1)
    sets = [T.variant_textures(fur, k) for k in range(count)]
    slot = slot * count + dominant[keep]
    used = np.unique(slot)
    images, materials = [], []
    fin_slot = len(drawn)
    for wanted in used:
        j, v = divmod(int(wanted), count)
        textures = sets[v]
        suffix = "" if count == 1 else f" Variant {v}"
        if j == fin_slot:
            rgba = X.fin_texture(pixels(textures["fin"]), s.fin_brightness, sheen=sheen, **look)
            images.append(_image(f"Pelt {fur.name} Export Fin{suffix}", rgba))
            materials.append(_material(f"Pelt {fur.name} Export Fin{suffix}", images[-1], painted))
            _extras(materials[-1], fur, None, sheen)
            continue
        k = drawn[j]
        f = first[per_slot[j]]
        colour = pixels(textures["color"])
        group = pixels(textures["shells"][k // A.SLICES_PER_IMAGE])
        rgba = X.shell_texture(group[..., k % A.SLICES_PER_IMAGE], colour[..., 3], colour[..., 0],
                               weight=float(weight[f]), fill=float(fill[f]), height=float(height[f]), slices=slices,
                               sheen=sheen, **look)
        images.append(_image(f"Pelt {fur.name} Export Shell {j}{suffix}", rgba))
        materials.append(_material(f"Pelt {fur.name} Export Shell {j}{suffix}", images[-1], painted))
        _extras(materials[-1], fur, float(height[f]), sheen)
    slot = np.searchsorted(used, slot)   # material slots in the order made
    is_fin = used // count == fin_slot
    fin_materials = [m for m, fin in zip(materials, is_fin) if fin]
    shell_materials = [m for m, fin in zip(materials, is_fin) if not fin]
    shell_images = [im for im, fin in zip(images, is_fin) if not fin]
    fin_images = [im for im, fin in zip(images, is_fin) if fin]
    fin_weight = attribute(mesh, A.FIN_WEIGHT) if A.FIN_WEIGHT in mesh.attributes else None
    slot_of = np.full(len(kind), -1)
    slot_of[keep] = slot
    fin_mesh = None
    if separate_fins:
        shells = keep & (kind != A.KIND_FIN)
        new = _compact(mesh, start, total, loops, shells, slot_of[shells], tangent, normal, f"{fur.name} Export", colours=colours)
        fins = keep & (kind == A.KIND_FIN)
        if fins.any():
            fin_mesh = _compact(mesh, start, total, loops, fins, slot_of[fins] - len(shell_materials), tangent, normal,
                                f"{fur.name} Fins Export", fin_weight, colours)
            for m in fin_materials:
                fin_mesh.materials.append(m)
    else:
        new = _compact(mesh, start, total, loops, keep, slot, tangent, normal, f"{fur.name} Export", fin_weight, colours)
    for m in (shell_materials if separate_fins else materials):
        new.materials.append(m)
    return {"mesh": new, "fin_mesh": fin_mesh, "shell_images": shell_images, "shell_materials": shell_materials,
            "fin_image": fin_images[-1] if fin_images else None, "fin_material": fin_materials[-1] if fin_materials else None,
            "fin_materials": fin_materials, "fin_images": fin_images, "variants": count, "textures": len(images),
            "texture_bytes": sum(B.image_bytes(im) for im in images), "draw_calls": len(new.materials)}


def _compact(mesh, start, total, loops, keep, slot, tangent, normal, name, fin_weight=None, colours=None):
    """A new mesh of the kept faces, sorted by material slot (the exporter's primitive order), with the
    coat's UVs, the skin's normals (the live materials shade every card with them), the hair direction
    and, given ``fin_weight`` (point floats of ``mesh``), the fins' chord weight, and given ``colours``
    (point RGBA), the surface's colour as the colour attribute glTF writes as COLOR_0."""
    order = np.flatnonzero(keep)[np.argsort(slot, kind="stable")]
    slot = np.sort(slot, kind="stable")
    counts = total[order]
    loop_ids = np.repeat(start[order] - np.cumsum(np.r_[0, counts[:-1]]), counts) + np.arange(counts.sum())
    old_verts = loops[loop_ids]
    used, new_loops = np.unique(old_verts, return_inverse=True)
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    uv = attribute(mesh, A.UV, 2)
    tangent = tangent[used]
    normals = normal[used]
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    new = bpy.data.meshes.new(name)
    new.vertices.add(len(used))
    new.loops.add(len(loop_ids))
    new.polygons.add(len(order))
    new.vertices.foreach_set("co", co.reshape(-1, 3)[used].ravel())
    new.loops.foreach_set("vertex_index", new_loops.astype(np.int32))
    new.polygons.foreach_set("loop_start", np.r_[0, np.cumsum(counts)[:-1]].astype(np.int32))
    new.polygons.foreach_set("material_index", slot.astype(np.int32))
    new.update(calc_edges=True)
    layer = new.uv_layers.new(name="UVMap")
    layer.uv.foreach_set("vector", uv[loop_ids].ravel())
    new.polygons.foreach_set("use_smooth", np.ones(len(order), bool))
    new.normals_split_custom_set_from_vertices(normals)
    # the hair direction an engine's sheen needs (glTF's exporter writes "_" attributes on request). The
    # exporter turns positions and normals into glTF's +Y-up axes but writes custom attributes as they
    # are, so the tangent is stored already turned: (x, y, z) -> (x, z, -y), the exporter's +Y Up default
    tangent = np.stack([tangent[:, 0], tangent[:, 2], -tangent[:, 1]], axis=1)
    new.attributes.new(HAIR_TANGENT, "FLOAT_VECTOR", "POINT").data.foreach_set("vector", np.ascontiguousarray(tangent, np.float32).ravel())
    if colours is not None:
        new.color_attributes.new(SURFACE_COLOUR, "FLOAT_COLOR", "POINT").data.foreach_set(
            "color", np.ascontiguousarray(colours[used], np.float32).ravel())
    if fin_weight is not None:
        weight = fin_weight[used]
        weight = np.where(weight > 1e-6, weight, 1.0)   # 1 (the coat's mean chord) where a vertex has none, as the fin material reads it
        new.attributes.new(FIN_WEIGHT, "FLOAT", "POINT").data.foreach_set("value", np.ascontiguousarray(weight, np.float32))
    return new

