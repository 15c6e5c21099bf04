"""Blender data as contiguous numpy arrays (foreach_get): mesh attributes and image pixels."""

from __future__ import annotations

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)   # linear RGB -> luminance (Rec. 709), for greyscale maps


def attribute(mesh, name, width=1) -> np.ndarray:
    """Attribute ``name`` of ``mesh``: (n,) for width 1, else (n, width); vectors and 2-D vectors alike,
    colours (width 4) as RGBA."""
    attr = mesh.attributes[name]
    data = attr.data
    a = np.empty(len(data) * width, np.float32)
    data.foreach_get("color" if attr.data_type in ("FLOAT_COLOR", "BYTE_COLOR") else ("vector" if width > 1 else "value"), a)
    return a.reshape(-1, width) if width > 1 else a


def triangulated(mesh):
    """A mesh's points and its triangles: (positions (V, 3), the face corners of each triangle (T, 3),
    the vertex of each corner (L,))."""
    pos = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", pos)
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, np.int32)
    mesh.loop_triangles.foreach_get("loops", tris)
    corner_vertex = np.empty(len(mesh.loops), np.int32)
    mesh.loops.foreach_get("vertex_index", corner_vertex)
    return pos.reshape(-1, 3), tris.reshape(-1, 3), corner_vertex


def corner_uv(mesh, name) -> np.ndarray:
    """UV map ``name`` of ``mesh``, per face corner: (L, 2) float32."""
    uv = np.empty(len(mesh.loops) * 2, np.float32)
    mesh.uv_layers[name].data.foreach_get("uv", uv)
    return uv.reshape(-1, 2)


def write_attribute(mesh, name, kind, domain, values):
    """Set attribute ``name`` of ``mesh`` to ``values``, made anew if it is missing or of another type or
    domain; colours as RGBA, vectors by their components."""
    attr = mesh.attributes.get(name)
    if attr is not None and (attr.domain != domain or attr.data_type != kind):
        mesh.attributes.remove(attr)
        attr = None
    if attr is None:
        attr = mesh.attributes.new(name, kind, domain)
    key = "color" if kind in ("FLOAT_COLOR", "BYTE_COLOR") else ("value" if kind in ("FLOAT", "INT", "BOOLEAN") else "vector")
    attr.data.foreach_set(key, np.ascontiguousarray(values, np.float32).ravel())


def pixels(im) -> np.ndarray:
    """An image's pixels, (height, width, 4) float32, row 0 at the bottom."""
    a = np.empty(im.size[0] * im.size[1] * 4, np.float32)
    im.pixels.foreach_get(a)
    return a.reshape(im.size[1], im.size[0], 4)


def loaded(im) -> bool:
    """Whether image ``im`` has pixels, reloading it once from its file if it has none yet (a file's
    image is read lazily); False when it cannot be (its file is missing)."""
    if not im.has_data and tuple(im.size) == (0, 0):
        im.reload()
    return tuple(im.size) != (0, 0)
