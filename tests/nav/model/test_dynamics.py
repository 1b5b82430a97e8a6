"""Unicycle rollouts: closed form vs integration; the real step is the rollout's first step."""

from __future__ import annotations

import math

import numpy as np

from rvspec.nav.model.dynamics import compass_degrees, rollout, rollout_profile


def _euler(x, y, h, v, w, dt, steps, sub=2000):
    out = []
    e = dt / sub
    for _ in range(steps):
        for _ in range(sub):
            x += v * math.sin(h) * e
            y += v * math.cos(h) * e
            h += w * e
        out.append((x, y, h))
    return out


def test_closed_form_matches_integration():
    vs = np.array([0.0, 1.0, 5.0, 3.0, 2.0])
    ws = np.array([1.0, 0.0, 0.5, -2.0, 1e-9])
    xs, ys, hs = rollout(10.0, 20.0, 0.3, vs, ws, 0.2, 10)
    for i in range(vs.size):
        ref = _euler(10.0, 20.0, 0.3, vs[i], ws[i], 0.2, 10)
        for k, (x, y, h) in enumerate(ref):
            assert abs(xs[i, k] - x) < 1e-3 and abs(ys[i, k] - y) < 1e-3 and abs(hs[i, k] - h) < 1e-9


def test_compass_convention():
    xs, ys, hs = rollout(0.0, 0.0, math.radians(90), np.array([1.0]), np.array([0.0]), 1.0, 1)
    assert xs[0, 0] == 1.0 and abs(ys[0, 0]) < 1e-12  # heading 90 is east (+x)
    xs, ys, hs = rollout(0.0, 0.0, 0.0, np.array([1.0]), np.array([0.0]), 1.0, 1)
    assert abs(xs[0, 0]) < 1e-12 and ys[0, 0] == 1.0  # heading 0 is north (+y)
    assert compass_degrees(-math.pi / 2) == 270.0


def test_profile_with_constant_commands_is_the_rollout():
    vs = np.array([0.5, 4.0, 2.0])
    ws = np.array([0.0, 0.7, -1.3])
    a = rollout(3.0, 4.0, 1.0, vs, ws, 0.2, 12)
    b = rollout_profile(3.0, 4.0, 1.0, np.repeat(vs[:, None], 12, 1), np.repeat(ws[:, None], 12, 1), 0.2)
    for p, q in zip(a, b, strict=True):
        assert np.allclose(p, q, atol=1e-9)
        # the first step is computed the same way in both, bit for bit
        assert np.array_equal(p[:, 0], q[:, 0])


def test_grid_and_shared_turn_profiles_give_the_same_numbers():
    from rvspec.nav.model.dynamics import rollout_grid

    speeds = np.array([0.0, 0.5, 4.0])
    turns = np.array([-1.3, 0.0, 0.7, 2.0])
    grid = rollout_grid(3.0, 4.0, 1.0, speeds, turns, 0.2, 12)
    each = rollout(3.0, 4.0, 1.0, np.repeat(speeds, turns.size), np.tile(turns, speeds.size), 0.2, 12)
    for p, q in zip(grid, each, strict=True):
        assert np.array_equal(p, q)
    rng = np.random.default_rng(3)
    v = rng.uniform(0, 5, (7, 12))
    profiles = rng.uniform(-2, 2, (3, 12))
    rows = np.array([0, 2, 1, 1, 0, 2, 2])
    shared = rollout_profile(3.0, 4.0, 1.0, v, profiles, 0.2, rows)
    full = rollout_profile(3.0, 4.0, 1.0, v, profiles[rows], 0.2)
    for p, q in zip(shared, full, strict=True):
        assert np.array_equal(p, q)


def test_all_robots_advanced_at_once_is_each_advanced_alone_bit_for_bit():
    from rvspec.nav.model.dynamics import advance, advance_all

    rng = np.random.default_rng(21)
    for n in (1, 2, 7):
        x, y = rng.uniform(-50, 150, n), rng.uniform(-50, 150, n)
        h = rng.uniform(-30, 30, n)
        v = rng.choice([0.0, 5.0, 1e-12, 2.345], n)
        w = rng.choice([0.0, -0.0, 0.7, -1.3, 1e-17], n)
        xs, ys, hs = advance_all(x, y, h, v, w, 0.2)
        for k in range(n):
            want = advance(float(x[k]), float(y[k]), float(h[k]), float(v[k]), float(w[k]), 0.2)
            got = (float(xs[k]), float(ys[k]), float(hs[k]))
            assert np.array(got).tobytes() == np.array(want).tobytes()
