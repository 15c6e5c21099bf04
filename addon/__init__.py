"""Blender glue: the coat's properties, the operators, the panels and the handlers, registered together.
What a coat is and does lives in ``coat/``; what a setting change redoes in ``changes.py``."""

import bpy

from . import handlers, operators, panel, props

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(props.CLASSES + operators.CLASSES + panel.CLASSES)


def _menu(self, context):
    obj = context.active_object
    if obj is not None and obj.type == "CURVES":   # a groom: its surface's coat from it
        self.layout.operator("pelt.fur_from_curves", icon="OUTLINER_OB_CURVES")
    else:
        self.layout.operator("pelt.add_fur", icon="OUTLINER_OB_CURVES")


def register():
    _register_classes()
    props.register_properties()
    handlers.register_handlers()
    bpy.types.VIEW3D_MT_object.append(_menu)
    bpy.types.TOPBAR_MT_file_export.append(operators.menu_export)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(operators.menu_export)
    bpy.types.VIEW3D_MT_object.remove(_menu)
    handlers.unregister_handlers()
    props.unregister_properties()
    _unregister_classes()
