"""Strand and texture settings rebake their coat by themselves: debounced, so dragging a slider does
not queue a bake per step, and in steps on a timer, so no single call blocks the UI for long (each step
of :func:`coat.build.build_steps` is one tick). Renders and saves finish what is pending first (handlers)."""

import time
import traceback

import bpy

from .coat.build import build_steps
from .coat.owners import is_coat

DEBOUNCE = 0.3   # seconds a setting rests before its coat rebakes
TICK = 0.02      # seconds between steps while work remains

_pending = {}    # coat pointer -> (coat name, time it is due, force a full rebake)
_running = {}    # coat pointer -> (coat name, build_steps generator)
_progress = {"on": False}


def request(fur, now=None, delay=DEBOUNCE, force=False):
    """Rebake ``fur`` once its settings rest for ``delay`` seconds (``force``: everything, as Bake
    Textures does); a bake under way for older settings is dropped (the next one redoes what it had
    not finished)."""
    key = fur.as_pointer()
    _running.pop(key, None)
    force = force or (key in _pending and _pending[key][2])
    _pending[key] = (fur.name, (time.monotonic() if now is None else now) + delay, force)
    if not bpy.app.timers.is_registered(_timer):
        bpy.app.timers.register(_timer, first_interval=TICK)


def busy() -> bool:
    return bool(_pending or _running)


def _find(key, name):
    """The coat a request was made for (by name, else by pointer: it may have been renamed), or None
    if it is gone (removed, or a new file was loaded)."""
    obj = bpy.data.objects.get(name)
    if obj is None or obj.as_pointer() != key:
        obj = next((o for o in bpy.data.objects if o.as_pointer() == key), None)
    return obj if obj is not None and is_coat(obj) else None


def _end_progress():
    if _progress["on"]:
        bpy.context.window_manager.progress_end()
        _progress["on"] = False


def step(now=None) -> bool:
    """Do one unit of pending work (start a due coat's rebake, or advance one). True while work remains."""
    if _running:
        key, (name, steps) = next(iter(_running.items()))
        fur = _find(key, name)
        if fur is None:
            _running.pop(key)
        else:
            try:
                done = next(steps)
                if _progress["on"]:
                    bpy.context.window_manager.progress_update(done)
            except StopIteration:
                _running.pop(key, None)
            except ValueError as e:   # a bad setting: reported on the coat, its textures left as they were
                _running.pop(key, None)
                fur.pelt.bake_error = str(e)
                print(f"Pelt: '{fur.name}' not rebaked: {e}")
        if not _running:
            _end_progress()
        return busy()
    now = time.monotonic() if now is None else now
    due = [k for k, (_n, t, _f) in _pending.items() if t <= now]
    if due:
        key = due[0]
        name, _t, force = _pending.pop(key)
        fur = _find(key, name)
        if fur is not None:
            _running[key] = (name, build_steps(bpy.context, fur, force=force))
            if not _progress["on"]:
                bpy.context.window_manager.progress_begin(0.0, 1.0)
                _progress["on"] = True
    return busy()


def flush():
    """Finish every pending rebake now (before a render or a save; scripts may call it too)."""
    while busy():
        step(now=float("inf"))


def clear():
    """Forget pending work (a new file was loaded)."""
    _pending.clear()
    _running.clear()
    _end_progress()


def _timer():
    try:
        more = step()
    except Exception:   # never leave a timer raising on every tick
        traceback.print_exc()
        clear()
        more = False
    return TICK if more else None
