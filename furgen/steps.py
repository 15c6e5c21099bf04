"""Work in steps: generators that yield their progress in [0, 1] and return their result, so a caller
that must not block for long (the add-on's live rebake) runs one step at a time, and others run them
all at once."""

from __future__ import annotations

__all__ = ["run_steps", "scaled"]


def run_steps(steps, progress=None):
    """Run ``steps`` to its end, handing each progress value to ``progress`` if given; its return value."""
    while True:
        try:
            value = next(steps)
        except StopIteration as done:
            return done.value
        if progress is not None:
            progress(value)


def scaled(steps, low, high):
    """``steps`` with its progress mapped into [low, high]; its return value."""
    while True:
        try:
            value = next(steps)
        except StopIteration as done:
            return done.value
        yield low + (high - low) * value
