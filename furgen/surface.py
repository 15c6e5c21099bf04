"""Geometry math on the base mesh, bpy-free: texture scale from UVs and the size of a coat."""

from __future__ import annotations

import numpy as np

__all__ = ["uv_density", "coat_vertex_count"]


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
