"""Built node groups kept in the extension's user folder, so a new file appends the shared core group
(about 50 ms) instead of building it node by node (seconds: every node added updates the whole tree).

A cached group is keyed by its version, this Blender's version and a digest of the source that
builds it, so any change to the builder rebuilds it. Without a user folder (Pelt not installed as an
extension) or when the folder cannot be written, groups are simply built."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import bpy

from ..package import ROOT_PACKAGE

_PACKAGE_DIR = Path(__file__).resolve().parents[2]


def source_digest(*relative_paths: str) -> str:
    """A digest of the named source files of the extension (paths from its root)."""
    h = hashlib.sha256()
    for rel in relative_paths:
        h.update(rel.encode())
        h.update((_PACKAGE_DIR / rel).read_bytes())
    return h.hexdigest()[:16]


def _prefix(name: str) -> str:
    """The start of every cached file of ``name`` for this Blender version."""
    return f"{name}-{'.'.join(map(str, bpy.app.version))}-"


def _path(name: str, key: str):
    try:
        folder = bpy.utils.extension_path_user(ROOT_PACKAGE, path="cache", create=True)
    except (ValueError, OSError, RuntimeError):
        return None
    return os.path.join(folder, f"{_prefix(name)}{key}.blend")


def load(name: str, tag: str, version: int, key: str):
    """The cached group ``name`` appended to this file, or None if there is no cache for ``key`` (or it
    does not hold a group tagged ``tag`` = ``version``)."""
    path = _path(name, key)
    if path is None or not os.path.isfile(path):
        return None
    try:
        with bpy.data.libraries.load(path, link=False) as (source, target):
            target.node_groups = [n for n in source.node_groups if n == name]
    except (OSError, RuntimeError):
        return None
    # Blender keeps the source file as a Library datablock after an append (for reuse on a later
    # append); the group is local, and a user's file must not point to the cache
    for lib in [lib for lib in bpy.data.libraries if os.path.normpath(bpy.path.abspath(lib.filepath)) == os.path.normpath(path)]:
        bpy.data.libraries.remove(lib)
    groups = [g for g in target.node_groups if g is not None]
    tree = next((g for g in groups if g.get(tag) == version), None)
    for g in groups:
        if g is not tree:
            bpy.data.node_groups.remove(g)
    return tree


def save(tree, name: str, key: str) -> None:
    """Keep ``tree`` for the next file (written whole, then moved into place)."""
    path = _path(name, key)
    if path is None:
        return
    partial = f"{path}.{os.getpid()}.part"
    try:
        bpy.data.libraries.write(partial, {tree}, compress=True)
        os.replace(partial, path)
        # older builds for this Blender: another Blender sharing the folder keeps its own
        for old in Path(path).parent.glob(f"{_prefix(name)}*.blend"):
            if str(old) != path:
                old.unlink()
    except (OSError, RuntimeError):
        if os.path.exists(partial):
            os.remove(partial)
