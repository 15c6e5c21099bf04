"""Pelt: real-time shell-and-fin fur for any mesh."""


def register():
    from .addon import register as _register
    _register()


def unregister():
    from .addon import unregister as _unregister
    _unregister()
