"""The shot scan: the shell count a stable-topology coat builds on every frame of its shot.

Motion blur needs one vertex count on neighbouring frames, so a stable Auto coat builds the largest
count any frame of its shot wants, measured by stepping the frames with each coat outputting only its
skin (its Measure input) and stored in the modifier, where a farm without Pelt reads it. The
signature of what was measured (frames, camera) tells a later scan when it is stale.
"""

from __future__ import annotations

from contextlib import contextmanager

import bpy

from ... import furgen
from ... import attributes as A
from ..geometry import inputs as GI
from ..geometry.skin import SIMPLIFY_MODIFIER
from . import sync
from .owners import coats, is_coat, quiet
from .params import baked_slices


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
    furs = [f for f in (furs if furs is not None else coats(scene)) if is_coat(f) and f.modifiers.get("Pelt")]
    todo = [f for f in furs if f.pelt.auto_shells and f.pelt.stable_mode != "OFF" and scene.camera is not None]
    for f in furs:
        if f not in todo and f.pelt.stable_shells:
            _set_stable(f, 0, "")
    if not todo:
        return {}
    frames = {f.name: shot_range(scene, f) for f in todo}
    lo = min(a for a, _ in frames.values())
    hi = max(b for _, b in frames.values())
    current = scene.frame_current, scene.frame_subframe
    needs = {f.name: [] for f in todo}
    try:
        with GI.measuring(todo), _whole_skins(todo):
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
        count = furgen.stable_count(needs[f.name], baked_slices(f)) if needs[f.name] else 0
        _set_stable(f, count, shot_signature(scene, f))
        out[f.name] = count
    return out


@contextmanager
def _whole_skins(furs):
    """While the shot is measured, Simplify Skin's Decimate is skipped: the wanted count is read off
    the whole skin (its nearest point to the camera: at least the simplified skin's count), where
    un-subdividing would only cost time (about 1.5 s on half a million vertices)."""
    skipped = [m for m in (f.modifiers.get(SIMPLIFY_MODIFIER) for f in furs) if m is not None and m.show_viewport]
    for mod in skipped:
        mod.show_viewport = False
    try:
        yield
    finally:
        for mod in skipped:
            mod.show_viewport = True


def _set_stable(fur, count, signature):
    with quiet(fur) as s:
        s.stable_shells = count
        s.scanned_shot = signature
    sync.geometry(fur)


def shot_is_stale(scene, fur) -> bool:
    s = fur.pelt
    return s.auto_shells and s.stable_mode != "OFF" and s.scanned_shot != shot_signature(scene, fur)
