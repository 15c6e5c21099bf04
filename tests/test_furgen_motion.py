"""furgen.motion: the tip spring behind inertia (backward Euler, held within the fur height) and the
bend profile, bpy-free."""

import math

import numpy as np
import pytest

from furgen import motion


def run(steps, dt, frequency, damping, limit=1.0, start=0.5):
    o = np.array([[start, 0.0, 0.0]])
    v = np.zeros((1, 3))
    out = []
    for _ in range(steps):
        o, v = motion.spring_step(o, v, np.zeros((1, 3)), dt, frequency, damping, limit)
        out.append(o[0, 0])
    return np.array(out)


def test_a_lightly_damped_tip_rings_at_its_natural_frequency():
    dt, f = 1 / 2400, 2.0
    x = run(2400, dt, f, 0.0)                     # one second: two periods
    crossings = np.flatnonzero(np.diff(np.sign(x)) != 0)
    period = 2 * np.mean(np.diff(crossings)) * dt
    assert period == pytest.approx(1 / f, rel=0.01)
    assert 0.8 * 0.5 < np.abs(x[-600:]).max() <= 0.5   # backward Euler loses a little energy, never gains


def test_critical_damping_returns_without_overshoot_and_overdamping_slower():
    crit = run(240, 1 / 24, 2.0, 1.0)
    over = run(240, 1 / 24, 2.0, 10.0)
    assert (crit >= 0).all() and crit[-1] < 1e-3
    assert (over >= 0).all() and over[24] > crit[24]


@pytest.mark.parametrize("dt", [1.0, 1 / 24, 1 / 240, 100.0])
@pytest.mark.parametrize("frequency, damping", [(0.0, 0.0), (50.0, 0.0), (50.0, 10.0), (0.1, 0.0)])
def test_stable_for_any_step_stiffness_and_damping(dt, frequency, damping):
    x = run(500, dt, frequency, damping, limit=0.3, start=0.3)
    assert np.isfinite(x).all() and np.abs(x).max() <= 0.3 + 1e-12


def test_a_teleport_is_held_within_the_fur_height_and_then_settles():
    o, v = np.zeros((2, 3)), np.zeros((2, 3))
    limit = np.array([0.1, 0.05])
    o, v = motion.spring_step(o, v, np.array([[1000.0, 0, 0], [0, -1000.0, 0]]), 1 / 24, 2.0, 0.5, limit)
    np.testing.assert_allclose(np.linalg.norm(o, axis=1), limit)
    for _ in range(24 * 10):
        o, v = motion.spring_step(o, v, np.zeros((2, 3)), 1 / 24, 2.0, 0.5, limit)
        assert (np.linalg.norm(o, axis=1) <= limit + 1e-12).all()
    assert np.abs(o).max() < 1e-4


def test_a_moving_surface_leaves_the_tip_behind():
    o, v = np.zeros((1, 3)), np.zeros((1, 3))
    o, v = motion.spring_step(o, v, np.array([[0.01, 0, 0]]), 1 / 24, 2.0, 0.3, 1.0)
    assert o[0, 0] < 0 and v[0, 0] > 0        # trails, and is pulled after


@pytest.mark.parametrize("name, kw", [("frequency", {"frequency": -1.0}), ("frequency", {"frequency": 51.0}),
                                      ("damping", {"damping": float("nan")}), ("dt", {"dt": -0.1})])
def test_bad_settings_are_refused_by_name(name, kw):
    args = dict(offset=np.zeros((1, 3)), velocity=np.zeros((1, 3)), rest_delta=np.zeros((1, 3)), dt=0.04,
                frequency=2.0, damping=0.3, limit=1.0)
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        motion.spring_step(**args)


def test_bend_is_zero_at_the_root_one_at_the_tip_and_stiffer_bends_later():
    h = np.linspace(0, 1, 11)
    soft, stiff = motion.bend(h, 0.0), motion.bend(h, 1.0)
    assert soft[0] == stiff[0] == 0 and soft[-1] == stiff[-1] == 1
    assert (stiff[1:-1] < soft[1:-1]).all()
    with pytest.raises(ValueError, match="stiffness"):
        motion.bend(h, 2.0)
