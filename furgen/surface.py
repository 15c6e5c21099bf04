"""Geometry math on the base mesh, bpy-free: texture scale from UVs, the size of a coat, and a surface
image read at the skin's points."""

from __future__ import annotations

import numpy as np

from .export import srgb_decode

__all__ = ["uv_density", "coat_vertex_count", "image_at_points"]


def uv_density(positions: np.ndarray, triangles: np.ndarray, uvs: np.ndarray) -> float:
    """Surface length per UV unit, sqrt(3-D area / UV area), so that UV * density / tile_size gives
    texels of the same size on the surface on average. 0 when the UVs have no area.

    positions (V, 3); triangles (T, 3) vertex indices; uvs (T, 3, 2) per-corner UVs of those triangles.
    """
    p = np.asarray(positions, dtype=np.float64)[np.asarray(triangles)]
    area3 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    q = np.asarray(uvs, dtype=np.float64)
    e1, e2 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
    area2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    if not np.isfinite(area3) or not np.isfinite(area2) or area2 <= 0:
        return 0.0
    return float(np.sqrt(area3 / area2))


def coat_vertex_count(vertices: int, edges: int, shells: int, fins: bool = True) -> int:
    """Vertices of a full coat: every shell copies the skin; fins on every edge share vertices as the
    skin does, adding each skin vertex and its lifted copy (``edges`` is kept for callers' clarity)."""
    return int(vertices) * int(shells) + (2 * int(vertices) if fins else 0)


def image_at_points(rgba: np.ndarray, uvs: np.ndarray, corner_vertex: np.ndarray, vertices: int,
                    srgb: bool = False) -> np.ndarray:
    """An image read at each skin point: bilinear at every face corner's UV (the image repeats), then
    averaged over the corners of each vertex (a vertex on a UV seam takes the mean of its sides).
    Between points, the renderer interpolates over the faces.

    rgba (H, W, C) with row 0 at the bottom (Blender's order), C >= 3; uvs (L, 2) per corner;
    corner_vertex (L,) the vertex of each corner; ``vertices`` the vertex count; ``srgb``: the texels
    are sRGB-encoded (an 8-bit colour image) and are decoded to linear first. Returns (vertices, 4)
    float32 linear RGBA, alpha 1; a vertex no corner touches gets black.
    """
    img = np.asarray(rgba, np.float32)
    if img.ndim != 3 or img.shape[2] < 3 or img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f"rgba has shape {img.shape}; expected (height, width, 3 or 4)")
    uv = np.asarray(uvs, np.float64).reshape(-1, 2)
    corner_vertex = np.asarray(corner_vertex, np.int64).reshape(-1)
    if len(corner_vertex) != len(uv):
        raise ValueError(f"corner_vertex has {len(corner_vertex)} entries for {len(uv)} UVs; expected one per corner")
    if vertices < 0 or (len(corner_vertex) and (corner_vertex.min() < 0 or corner_vertex.max() >= vertices)):
        raise ValueError(f"corner_vertex must index 0 to vertices - 1 = {vertices - 1}")
    h, w = img.shape[:2]
    uv = np.where(np.isfinite(uv), uv, 0.0)
    x = uv[:, 0] * w - 0.5   # texel centres at (i + 0.5) / w
    y = uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0 = x0.astype(np.int64) % w
    y0 = y0.astype(np.int64) % h
    x1, y1 = (x0 + 1) % w, (y0 + 1) % h
    rgb = img[..., :3]
    if srgb:
        c = np.clip(rgb, 0.0, 1.0)
        rgb = srgb_decode(c).astype(np.float32)
    corner = ((rgb[y0, x0] * (1 - fx) + rgb[y0, x1] * fx) * (1 - fy)
              + (rgb[y1, x0] * (1 - fx) + rgb[y1, x1] * fx) * fy)
    count = np.bincount(corner_vertex, minlength=vertices).astype(np.float64)
    out = np.zeros((vertices, 4), np.float32)
    for c in range(3):
        out[:, c] = np.bincount(corner_vertex, weights=corner[:, c], minlength=vertices) / np.maximum(count, 1.0)
    out[:, 3] = 1.0
    return out
