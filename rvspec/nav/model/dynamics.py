"""Unicycle kinematics in compass convention.

Heading h is measured clockwise from north (+y): x' = v sin h, y' = v cos h, h' = omega,
so a positive omega turns right (heading increases). Under a constant command the pose is
known in closed form, which lets a whole rollout (N commands x T steps) be one array
expression. Headings stay unwrapped so a real control step is bit-identical to step 0 of
the rollout that chose it.
"""

from __future__ import annotations

import math

import numpy as np


def rollout(
    x: float, y: float, heading: float, v: np.ndarray, omega: np.ndarray, dt: float, steps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poses after 1..steps steps of dt under each constant command (v[i], omega[i]).

    Returns x, y, heading arrays of shape (N, steps); heading in radians, not wrapped.
    """
    v = np.asarray(v, dtype=float)[:, None]
    omega = np.asarray(omega, dtype=float)[:, None]
    t = dt * np.arange(1, steps + 1)[None, :]
    half = 0.5 * omega * t
    # chord of the arc: length v t sinc(omega t / 2), direction h + omega t / 2
    chord = v * t * _sinc(half)
    mid = heading + half
    return x + chord * np.sin(mid), y + chord * np.cos(mid), heading + 2.0 * half


def rollout_grid(
    x: float, y: float, heading: float, speeds: np.ndarray, turn_rates: np.ndarray, dt: float, steps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`rollout` of every command (speeds[i], turn_rates[j]), in row i * len(turn_rates) + j.

    The same numbers as `rollout`, with the turning (the costly sines) worked out once per
    turn rate rather than once per command.
    """
    speeds = np.asarray(speeds, dtype=float)
    omega = np.asarray(turn_rates, dtype=float)[:, None]
    t = dt * np.arange(1, steps + 1)[None, :]
    half = 0.5 * omega * t
    # chord of the arc: length v t sinc(omega t / 2), direction h + omega t / 2
    sinc = _sinc(half)
    mid = heading + half
    chord = (speeds[:, None] * t)[:, None, :] * sinc  # (speeds, turn rates, steps)
    shape = (speeds.size * omega.shape[0], steps)
    headings = np.broadcast_to(heading + 2.0 * half, chord.shape).reshape(shape)
    return (x + chord * np.sin(mid)).reshape(shape), (y + chord * np.cos(mid)).reshape(shape), headings


def rollout_profile(
    x: float, y: float, heading: float, v: np.ndarray, omega: np.ndarray, dt: float,
    omega_rows: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poses under per-step commands v, omega of shape (N, T) (each held for one dt).

    With `omega_rows` (N,), `omega` holds only the distinct turn profiles and row i turns as
    omega[omega_rows[i]]: the same numbers, the turning worked out once per profile.
    """
    v = np.asarray(v, dtype=float)
    omega = np.asarray(omega, dtype=float)
    half = 0.5 * omega * dt
    start = heading + np.concatenate([np.zeros((omega.shape[0], 1)), np.add.accumulate(2.0 * half, axis=1)[:, :-1]], axis=1)
    sinc = _sinc(half)
    mid = start + half
    end = start + 2.0 * half
    sin, cos = np.sin(mid), np.cos(mid)
    if omega_rows is not None:
        sinc, sin, cos, end = sinc[omega_rows], sin[omega_rows], cos[omega_rows], end[omega_rows]
    chord = v * dt * sinc
    return x + np.add.accumulate(chord * sin, axis=1), y + np.add.accumulate(chord * cos, axis=1), end


def brake_ramp(
    v0: np.ndarray, w0: np.ndarray, accel: float, turn_accel: float, dt: float, steps: int, first: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Per-step commands of braking fully from speeds v0 (K,) and turn rates w0 (L,): arrays
    (K, steps) and (L, steps) whose step k holds max(0, v0 - accel dt (k + first)) and the
    turn rate likewise towards 0. `accel`, `turn_accel` may be (K, 1) arrays, one limit per row.

    This is the discrete brake exactly as executed: a robot that brakes holds each reduced
    command for a whole step (`first=0`: the first step still holds v0, w0)."""
    k = np.arange(first, first + steps)[None, :]
    v0 = np.asarray(v0, dtype=float)[:, None]
    w0 = np.asarray(w0, dtype=float)[:, None]
    vs = np.maximum(0.0, v0 - accel * dt * k)
    ws = np.sign(w0) * np.maximum(0.0, np.abs(w0) - turn_accel * dt * k)
    return vs, ws


def advance(x: float, y: float, heading: float, v: float, omega: float, dt: float) -> tuple[float, float, float]:
    """The executed step: the pose after holding (v, omega) for dt. The simulator moves robots
    with this; it is the first step of `rollout` (the same arithmetic)."""
    xs, ys, hs = rollout(x, y, heading, np.array([v]), np.array([omega]), dt, 1)
    return float(xs[0, 0]), float(ys[0, 0]), float(hs[0, 0])


def advance_all(
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`advance` of several robots in one call, arrays (N,): the same arithmetic element by
    element (each robot's pose is its own row of `rollout`), so the same numbers."""
    col = [np.asarray(a, dtype=float)[:, None] for a in (x, y, heading)]
    xs, ys, hs = rollout(col[0], col[1], col[2], v, omega, dt, 1)
    return xs[:, 0], ys[:, 0], hs[:, 0]


def future_after(
    x: float, y: float, heading: float, v: float, omega: float, accel: float, turn_accel: float,
    dt: float, steps: int, brake: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Centres (steps,) after 1..steps steps of a robot at (x, y, heading) that holds (v, omega)
    for one step and then brakes fully at its limits (`brake=False`: holds it throughout).

    With (v, omega) its chosen command, this is exactly what it executes if it brakes from
    the next step on; with (v, omega) the first braking command, what it executes braking now."""
    if brake:
        vs, ws = brake_ramp(np.array([v]), np.array([omega]), accel, turn_accel, dt, steps)
    else:
        vs, ws = np.full((1, steps), float(v)), np.full((1, steps), float(omega))
    xs, ys, _ = rollout_profile(x, y, heading, vs, ws, dt)
    return xs[0], ys[0]


def stopping_steps(v_max: float, w_max: float, accel: float, turn_accel: float, dt: float) -> int:
    """Control steps a robot needs to come to rest from its limits, braking fully (the step
    of the command itself counted): the horizon must be at least this long for a brake at
    its end to be at rest."""
    return 1 + max(math.ceil(v_max / (accel * dt) - 1e-9), math.ceil(w_max / (turn_accel * dt) - 1e-9))


def _sinc(a: np.ndarray) -> np.ndarray:
    """sin(a) / a, 1 at 0."""
    nonzero = a != 0
    return np.where(nonzero, np.sin(a) / np.where(nonzero, a, 1.0), 1.0)


def compass_degrees(heading: np.ndarray | float) -> np.ndarray | float:
    """Radians (compass, unwrapped) to degrees in [0, 360)."""
    return np.mod(np.degrees(heading), 360.0)
