"""Unicycle kinematics in compass convention.

Heading h is measured clockwise from north (+y): x' = v sin h, y' = v cos h, h' = omega,
so a positive omega turns right (heading increases). Under a constant command the pose is
known in closed form, which lets a whole rollout (N commands x T steps) be one array
expression. Headings stay unwrapped so a real control step is bit-identical to step 0 of
the rollout that chose it.
"""

from __future__ import annotations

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
    start = heading + np.concatenate([np.zeros((omega.shape[0], 1)), np.cumsum(2.0 * half, axis=1)[:, :-1]], axis=1)
    sinc = _sinc(half)
    mid = start + half
    end = start + 2.0 * half
    sin, cos = np.sin(mid), np.cos(mid)
    if omega_rows is not None:
        sinc, sin, cos, end = sinc[omega_rows], sin[omega_rows], cos[omega_rows], end[omega_rows]
    chord = v * dt * sinc
    return x + np.cumsum(chord * sin, axis=1), y + np.cumsum(chord * cos, axis=1), end


def braking_profile(
    v: float, omega: float, accel: float, turn_accel: float, dt: float, steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per-step commands (1, steps) of a full brake: both velocities to zero at the limits."""
    k = np.arange(1, steps + 1)
    vs = np.maximum(0.0, v - accel * dt * k)
    ws = np.sign(omega) * np.maximum(0.0, abs(omega) - turn_accel * dt * k)
    return vs[None, :], ws[None, :]


def _sinc(a: np.ndarray) -> np.ndarray:
    """sin(a) / a, 1 at 0."""
    nonzero = a != 0
    return np.where(nonzero, np.sin(a) / np.where(nonzero, a, 1.0), 1.0)


def compass_degrees(heading: np.ndarray | float) -> np.ndarray | float:
    """Radians (compass, unwrapped) to degrees in [0, 360)."""
    return np.mod(np.degrees(heading), 360.0)
