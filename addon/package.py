"""The extension's own module name (``bl_ext.<repo>.pelt``), which Blender keys its preferences and
per-user folder by."""

ROOT_PACKAGE = __package__.rpartition(".")[0]
