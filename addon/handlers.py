"""The one handler: follow lights being added or removed. Rendering never depends on it."""

import bpy
from bpy.app.handlers import persistent


@persistent
def pelt_lights_changed(scene, depsgraph):
    if not depsgraph.id_type_updated("OBJECT"):
        return
    from . import fur
    fur.refresh_lights(scene)


def register_handlers():
    if pelt_lights_changed not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(pelt_lights_changed)


def unregister_handlers():
    for h in list(bpy.app.handlers.depsgraph_update_post):
        if getattr(h, "__name__", "") == "pelt_lights_changed":
            bpy.app.handlers.depsgraph_update_post.remove(h)
