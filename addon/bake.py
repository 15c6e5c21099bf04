"""FurGen output into packed image datablocks, written with foreach_set and updated in place."""

from __future__ import annotations

import numpy as np
import bpy

from ..shaders import attributes as A


def _image(name, width, height, *, float_buffer=False):
    im = bpy.data.images.get(name)
    if im is not None and (bool(im.is_float) != float_buffer):
        bpy.data.images.remove(im)
        im = None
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


def _write(im, rgba: np.ndarray):
    im.pixels.foreach_set(np.ascontiguousarray(rgba, dtype=np.float32).reshape(-1))
    im.update()
    im.pack()


def image_names(owner: str, shell_images: int) -> dict:
    return {
        "shells": [f"Pelt {owner} Shells {i}" for i in range(shell_images)],
        "fin": f"Pelt {owner} Fin",
        "color": f"Pelt {owner} Color",
        "lut": f"Pelt {owner} LUT",
    }


def bake(owner: str, textures, lod: int = 0) -> dict:
    """Make or update the images of one coat. Shell slices go four to an 8-bit RGBA image (one slice a
    channel, so each keeps its own mip chain); the lookup texture is float. Returns the images and the
    bytes they hold."""
    from .. import furgen

    def level(image):   # mip level ``lod``, or the smallest there is
        if lod <= 0:
            return image
        chain = furgen.mip_chain(image)
        return chain[min(lod, len(chain) - 1)]

    shells, fin, color = level(textures.shells), level(textures.fin), level(textures.color)
    count, res = shells.shape[0], shells.shape[1]
    groups = -(-count // A.SLICES_PER_IMAGE)
    names = image_names(owner, groups)
    alpha = shells[..., 3]
    padded = np.zeros((groups * A.SLICES_PER_IMAGE, res, res), np.float32)
    padded[:count] = alpha
    images = []
    per = A.SLICES_PER_IMAGE
    for g, name in enumerate(names["shells"]):
        im = _image(name, res, res)
        _write(im, np.moveaxis(padded[g * per:(g + 1) * per], 0, -1))
        images.append(im)
    fin_im = _image(names["fin"], fin.shape[1], fin.shape[0])
    _write(fin_im, fin)
    color_im = _image(names["color"], color.shape[1], color.shape[0])
    _write(color_im, color)
    lut_im = _image(names["lut"], textures.lut.shape[1], textures.lut.shape[0], float_buffer=True)
    _write(lut_im, textures.lut)
    nbytes = sum(im.size[0] * im.size[1] * 4 for im in (*images, fin_im, color_im)) + lut_im.size[0] * lut_im.size[1] * 16
    return {"shells": images, "fin": fin_im, "color": color_im, "lut": lut_im, "bytes": nbytes,
            "slices": count, "mean_brightness": float(color[..., 0].mean())}


def rebake_lut(owner: str, shininess: float):
    from .. import furgen

    im = bpy.data.images.get(image_names(owner, 0)["lut"])
    if im is None:
        return None
    lut = furgen.anisotropic_lut(size=im.size[0], shininess=shininess)
    _write(im, lut)
    return im
