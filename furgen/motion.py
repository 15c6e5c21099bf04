"""Fur that moves: the per-skin-point spring behind inertia, and the bend profiles of droop and motion.

The coat's motion node group (addon/motion.py) computes exactly these expressions; tests compare the
two. Everything is in world space, per skin point.

The spring: each skin point's fur tip ``x`` is pulled towards its rest place ``r`` (the tip the coat
draws at rest) by a damped spring, ``x'' = -k (x - r) - c x'``, with ``k = (2 pi f)^2`` for a natural
frequency ``f`` (Hz) and ``c = 2 zeta sqrt(k)`` for a damping ratio ``zeta``. One step is backward
(implicit) Euler, stable for any time step, stiffness and damping; the offset ``x - r`` is then held
within ``limit`` (the fur's height there), so no surface motion, however violent, throws a tip further
than the fur is long.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["spring_step", "bend", "MAX_FREQUENCY", "MAX_DAMPING"]

MAX_FREQUENCY = 50.0   # Hz: the stiffest spring offered
MAX_DAMPING = 10.0     # damping ratio: 1 is critical, above it overdamped


def _check(name, value, low, high):
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"{name}={value!r} is out of range: allowed {low:g} to {high:g}")


def spring_step(offset, velocity, rest_delta, dt, frequency, damping, limit):
    """One step of the tip spring for every skin point.

    Parameters
    ----------
    offset, velocity : (n, 3) arrays
        The tip's offset from its rest place and its velocity (world units, per second) before the step.
    rest_delta : (n, 3) array
        How far each rest place moved during the step (world units).
    dt : float
        The step in seconds (0 keeps the state, but for the rest place's move).
    frequency : float
        Natural frequency in Hz, 0 to :data:`MAX_FREQUENCY` (0: no spring, the tip keeps its velocity).
    damping : float
        Damping ratio, 0 to :data:`MAX_DAMPING`.
    limit : (n,) array or float
        Largest offset allowed (the fur's height at each point); the velocity is scaled with the offset.

    Returns
    -------
    (offset, velocity) : (n, 3) float64 arrays
    """
    _check("frequency", frequency, 0.0, MAX_FREQUENCY)
    _check("damping", damping, 0.0, MAX_DAMPING)
    _check("dt", dt, 0.0, 1e6)
    o = np.asarray(offset, np.float64) - np.asarray(rest_delta, np.float64)   # the tip stays, its rest place moved
    v = np.asarray(velocity, np.float64)
    k = (2.0 * math.pi * frequency) ** 2
    c = 2.0 * damping * math.sqrt(k)
    v = (v - dt * k * o) / (1.0 + c * dt + k * dt * dt)
    o = o + dt * v
    length = np.linalg.norm(o, axis=-1)
    lim = np.broadcast_to(np.asarray(limit, np.float64), length.shape)
    scale = np.where(length > lim, lim / np.maximum(length, 1e-30), 1.0)[..., None]
    return o * scale, v * scale


def bend(height, stiffness=0.0):
    """How much of a tip's displacement a point at relative ``height`` (0 root … 1 tip) takes:
    ``height ** (1 + 3 stiffness)``, 0 at the root and 1 at the tip; stiffer hair bends nearer its tip.
    Its derivative over height gives the bent strand's direction (the lighting tangent)."""
    _check("stiffness", stiffness, 0.0, 1.0)
    return np.asarray(height, np.float64) ** (1.0 + 3.0 * stiffness)
