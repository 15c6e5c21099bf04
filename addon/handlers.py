"""Handlers: follow lights being added or removed, and keep each shot's stable shell count measured.
Rendering never depends on them: a saved file renders the same where Pelt is not installed."""

import bpy
from bpy.app.handlers import persistent

from . import live
from .coat import build, life, shot, textures
from .coat.owners import all_coats, coats


@persistent
def pelt_depsgraph_changed(scene, depsgraph):
    """Lights added or removed, or another world image: refresh the sheen. The camera or a surface moved or reshaped: the shots'
    stable counts are stale (re-measured before the next render or save, not now: frame changes do
    not come here, only edits do). A changed frame range or scene camera shows in the shot's signature."""
    furs = coats(scene)
    if not furs:
        return
    # lights added or removed, or the world's environment changed (its key is cheap: no pixels read)
    if any(depsgraph.id_type_updated(kind) for kind in ("OBJECT", "WORLD", "SCENE", "IMAGE")):
        textures.refresh_lights(scene, furs)
    watched = set()
    if scene.camera is not None:
        watched |= {scene.camera.as_pointer(), scene.camera.data.as_pointer()}
    for f in furs:
        if f.pelt.surface is not None:
            watched.add(f.pelt.surface.as_pointer())
    # a moved or reshaped camera or surface; not a redraw of their shading, which a full update
    # (animation data cleared, another scene camera) also lists for every object
    if any(u.id.original.as_pointer() in watched and (u.is_updated_geometry or u.is_updated_transform)
           for u in depsgraph.updates):
        for f in furs:
            if f.pelt.scanned_shot:
                f.pelt.scanned_shot = ""


@persistent
def pelt_scan_stale_shots(*_args):
    """Before a render or a save: finish pending rebakes, and re-measure the shots that changed since their scan."""
    live.flush()
    scene = next((a for a in _args if isinstance(a, bpy.types.Scene)), None) or bpy.context.scene
    stale = [f for f in coats(scene) if shot.shot_is_stale(scene, f)]
    if stale:
        shot.scan_shot(scene, stale)


@persistent
def pelt_file_loaded(*_args):
    """Coats saved before Fur Shadows existed cast with every shell (or not at all): keep that look,
    named by the mode that gives it, instead of the default's proxy. Coats saved before the strand
    settings take theirs from the parameters they stored."""
    live.clear()
    for f in all_coats():
        if not f.pelt.is_property_set("fur_shadows"):
            f.pelt.fur_shadows = "FULL" if f.visible_shadow else "NONE"
        if not f.pelt.strand_settings:
            life.adopt_strands(f)


@persistent
def pelt_undone(*_args):
    """Undo and redo restore a coat's settings but not its images' pixels: rebake those that differ."""
    for f in all_coats():
        build.restore_pixels(bpy.context, f)


_HANDLERS = (("depsgraph_update_post", pelt_depsgraph_changed), ("render_init", pelt_scan_stale_shots),
             ("save_pre", pelt_scan_stale_shots), ("load_post", pelt_file_loaded),
             ("undo_post", pelt_undone), ("redo_post", pelt_undone))


def register_handlers():
    for kind, fn in _HANDLERS:
        lst = getattr(bpy.app.handlers, kind)
        if fn not in lst:
            lst.append(fn)


def unregister_handlers():
    live.clear()
    if bpy.app.timers.is_registered(live._timer):
        bpy.app.timers.unregister(live._timer)
    names = {fn.__name__ for _, fn in _HANDLERS}
    for kind, _fn in _HANDLERS:
        lst = getattr(bpy.app.handlers, kind)
        for h in list(lst):
            if getattr(h, "__name__", "") in names:
                lst.remove(h)
