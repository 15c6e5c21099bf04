"""FurGen output into packed image datablocks, written with foreach_set and updated in place."""

from __future__ import annotations

import numpy as np
import bpy

from .. import furgen
from .. import attributes as A

ROLE = "pelt_role"   # ID property naming what a datablock is to its coat (for people and for checks)


def _image(name, width, height, *, float_buffer=False, existing=None):
    """``existing`` updated in place when it can be (same kind), else a new image."""
    im = existing
    if im is not None and bool(im.is_float) != float_buffer:
        im = None   # the caller drops the old one once no coat points to it
    if im is None:
        im = bpy.data.images.new(name, width, height, alpha=True, float_buffer=float_buffer)
    # only when they differ: setting either reloads a packed image (undoing a resize)
    if im.colorspace_settings.name != "Non-Color":
        im.colorspace_settings.name = "Non-Color"
    if im.alpha_mode != "CHANNEL_PACKED":
        im.alpha_mode = "CHANNEL_PACKED"   # data in every channel: never premultiply
    if float_buffer and im.file_format != "OPEN_EXR":
        im.file_format = "OPEN_EXR"
    if tuple(im.size) != (width, height):
        im.scale(width, height)
    return im


def _write(im, rgba: np.ndarray, role: str):
    im.pixels.foreach_set(np.ascontiguousarray(rgba, dtype=np.float32).reshape(-1))
    im.update()
    im.pack()
    im[ROLE] = role


def bake_textures(label: str, textures, lod: int = 0, existing=None) -> dict:
    """Make or update one coat's texture images. Shell slices go four to an 8-bit RGBA image (one slice a
    channel, so each keeps its own mip chain). ``existing`` ({"shells": [...], "fin", "color"}) are the
    coat's own images to rewrite in place; anything else is made new, named after ``label``."""
    return furgen.run_steps(bake_texture_steps(label, textures, lod, existing))


def bake_texture_steps(label: str, textures, lod: int = 0, existing=None):
    """:func:`bake_textures` in steps, an image a step (yields the fraction done, returns its result)."""
    existing = existing or {}

    def level(image):   # mip level ``lod``, or the smallest there is
        if lod <= 0:
            return image
        chain = furgen.mip_chain(image)
        return chain[min(lod, len(chain) - 1)]

    shells, fin, color = level(textures.shells), level(textures.fin), level(textures.color)
    count, res = shells.shape[0], shells.shape[1]
    per = A.SLICES_PER_IMAGE
    groups = -(-count // per)
    old = list(existing.get("shells", ()))
    images, depths = [], []
    for g in range(groups):
        block = np.zeros((per, res, res), np.float32)   # the last image's unused channels stay 0
        alpha = shells[g * per:(g + 1) * per, ..., 3]
        block[:len(alpha)] = alpha
        im = _image(f"Pelt {label} Shells {g}", res, res, existing=old[g] if g < len(old) else None)
        _write(im, np.moveaxis(block, 0, -1), f"Shells {g}")
        images.append(im)
        codes = np.rint(np.clip(block[:len(alpha)], 0.0, 1.0) * 255.0).astype(np.uint8)   # as the 8-bit image holds them
        depths.append(furgen.slice_depths_8bit(codes))
        yield (g + 1) / (groups + 2)
    fin_im = _image(f"Pelt {label} Fin", fin.shape[1], fin.shape[0], existing=existing.get("fin"))
    _write(fin_im, fin, "Fin")
    yield (groups + 1) / (groups + 2)
    color_im = _image(f"Pelt {label} Color", color.shape[1], color.shape[0], existing=existing.get("color"))
    _write(color_im, color, "Color")
    nbytes = sum(im.size[0] * im.size[1] * 4 for im in (*images, fin_im, color_im))
    return {"shells": images, "fin": fin_im, "color": color_im, "bytes": nbytes, "slices": count,
            "mean_brightness": float(color[..., 0].mean()), "depths": np.concatenate(depths)}


def bake_lut(label: str, size: int, shininess: float, existing=None):
    """The float lookup texture (anisotropic lighting), made or rewritten in place."""
    im = _image(f"Pelt {label} LUT", size, size, float_buffer=True, existing=existing)
    _write(im, furgen.anisotropic_lut(size=size, shininess=shininess), "LUT")
    return im


def image_bytes(im) -> int:
    return im.size[0] * im.size[1] * (16 if im.is_float else 4)


def save_data_png(im, filepath):
    """Write ``im``'s pixels (data in [0, 1], not colour) to an 8-bit PNG exactly as numbers, without
    touching ``im``. Not OpenEXR: Blender's float-image save colour-manages the values on the way out."""
    out = bpy.data.images.new("Pelt Save", im.size[0], im.size[1], alpha=True)
    try:
        out.colorspace_settings.name = "Non-Color"   # before the pixels: changing it reloads the buffer
        out.alpha_mode = "CHANNEL_PACKED"
        out.filepath_raw = filepath
        out.file_format = "PNG"
        px = np.empty(im.size[0] * im.size[1] * 4, np.float32)
        im.pixels.foreach_get(px)
        out.pixels.foreach_set(np.clip(px, 0.0, 1.0))
        out.update()
        out.save()
    finally:
        bpy.data.images.remove(out)
