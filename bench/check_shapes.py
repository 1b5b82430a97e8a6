"""Trace shapes for ``bench/check.py --shapes``: the same robot written five ways.

Each shape is a spec and a writer of the robot's columns (``bench.check.make_columns``)
as JSON Lines and CSV, and the baseline's reading of a row (what a Python loop of
``json``/``csv`` feeding reelay's monitors needs from it):

- ``robot``: the trace of bench/check.py (time, orientation, speed, two predicate
  lists), specs/safety.rv with ``SPEED``;
- ``unread20``: the same plus 20 keys no property reads, as real logs carry (a
  sequence number, an ISO time stamp with colons, names, floats, integers, a
  Boolean, a null, a list of numbers and a nested object), checked with the
  same properties without declarations (a spec that declares its inputs refuses
  undeclared keys);
- ``intfloat``: orientation and speed on a 0.5 grid, integral values written as
  integers (``90`` next to ``90.5``), as ``json.dumps`` of Python numbers that
  are sometimes ints does;
- ``predlists``: ``inside`` holds for one to three regions at once, in varying
  order (``["R2", "eastway"]``), ``dangerously_close`` for zero or one value;
- ``clock``: Unix time stamps (``1766400000.2``) read as the clock by a
  time-bounded ``SPEED = historically[0s:4.1s] (...)``; with one step every 0.2 s
  that is the 20-step window of the other shapes, which reelay's discrete-time
  monitor (the peer) is given.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHAPES = ("robot", "unread20", "intfloat", "predlists", "clock")
SPEED = "input speed: number\nproperty SPEED = historically[0:20] (speed < 12.5)"
CLOCK_SPEED = "input speed: number\nproperty SPEED = historically[0s:4.1s] (speed < 12.5)"
UNDECLARED = """
def going_east = 75 < orientation < 105
def going_west = 255 < orientation < 285
def entered(X) = inside(X) and not previously inside(X)
property CA = never dangerously_close(obstacles)
property OWE = inside(eastway) implies (going_east since entered(eastway))
property OWW = inside(westway) implies (going_west since entered(westway))
property SPEED = historically[0:20] (speed < 12.5)
"""
EPOCH = 1766400000.0
REGIONS = ["R1", "R2", "R3", "A", "B"]


def spec_text(shape: str) -> str:
    if shape == "unread20":
        return UNDECLARED
    safety = (ROOT / "specs" / "safety.rv").read_text()
    return safety + "\n" + (CLOCK_SPEED if shape == "clock" else SPEED) + "\n"


def _num(x: float) -> str:
    """A number as json.dumps writes a Python number that is an int when integral."""
    return str(int(x)) if x == int(x) else repr(x)


def _extra(n: int, rng) -> list[list[tuple[str, str]]]:
    """Per step, the 20 unread keys as (key, JSON text)."""
    seq = np.arange(n)
    x, y = np.round(rng.uniform(0, 40, n), 3), np.round(rng.uniform(0, 20, n), 3)
    vx, vy = np.round(rng.normal(0, 1, n), 4), np.round(rng.normal(0, 1, n), 4)
    wz = np.round(rng.normal(0, 0.3, n), 4)
    battery = np.round(100 - seq * 1e-4, 2)
    cpu = rng.integers(0, 100, n)
    temp = np.round(rng.normal(45, 2, n), 1)
    modes = np.array(['"auto"', '"manual"', '"docking"'])[rng.integers(0, 3, n)].tolist()
    x, y, vx, vy, wz, battery, cpu, temp = (a.tolist() for a in (x, y, vx, vy, wz, battery,
                                                               cpu, temp))
    rows = []
    for i in range(n):
        s = int(i // 5)
        stamp = f'"2026-12-22T{(s // 3600) % 24:02d}:{(s // 60) % 60:02d}:{s % 60:02d}.{(i % 5) * 2}00Z"'
        rows.append([
            ("seq", str(i)), ("stamp", stamp), ("frame_id", '"map"'), ("robot_name", '"G1"'),
            ("x", repr(x[i])), ("y", repr(y[i])), ("z", "0.0"), ("vx", repr(vx[i])),
            ("vy", repr(vy[i])), ("wz", repr(wz[i])), ("battery", repr(battery[i])),
            ("mode", modes[i]), ("localised", "true" if cpu[i] > 2 else "false"),
            ("cpu", str(cpu[i])), ("temperature", repr(temp[i])), ("error", "null"),
            ("covariance", f"[{vx[i]}, 0.0, {vy[i]}]"),
            ("pose", f'{{"x": {x[i]}, "y": {y[i]}}}'), ("lap", str(i // 1000)),
            ("note", '"ok"')])
    return rows


def rows(shape: str, cols, seed: int = 1):
    """(ordered keys -> JSON text) per step, and the values the baseline reads."""
    n = len(cols["time"])
    rng = np.random.default_rng(seed + 100)
    t = cols["time"].tolist()
    o, s = cols["orientation"], cols["speed"]
    if shape == "intfloat":
        o, s = np.round(o * 2) / 2, np.round(s * 2) / 2
    o, s = o.tolist(), s.tolist()
    east, close = cols["eastway"].tolist(), cols["close"].tolist()
    extra = _extra(n, rng) if shape == "unread20" else None
    others = rng.integers(0, len(REGIONS), (n, 2)).tolist()
    many = rng.random(n).tolist()
    out = []
    for i in range(n):
        time_text = f"{EPOCH + t[i]:.1f}" if shape == "clock" else f"{t[i]:.1f}"
        inside = ['"eastway"'] if east[i] else []
        if shape == "predlists":
            more = [f'"{REGIONS[k]}"' for k in others[i][:1 + (many[i] < 0.3)]]
            inside = (more + inside) if i % 2 else (inside + more)
        keys = [("time", time_text), ("orientation", _num(o[i]) if shape == "intfloat"
                                      else repr(o[i])),
                ("speed", _num(s[i]) if shape == "intfloat" else repr(s[i])),
                ("inside", "[" + ", ".join(inside) + "]"),
                ("dangerously_close", '["obstacles"]' if close[i] else "[]")]
        if extra is not None:
            keys[3:3] = extra[i][:10]
            keys.extend(extra[i][10:])
        out.append(keys)
    return out, o, s


def write_shape(shape: str, cols, directory: Path) -> tuple[dict[str, Path], Path]:
    """The shape's JSON Lines and CSV files and its spec, in ``directory``."""
    spec = directory / f"{shape}.rv"
    spec.write_text(spec_text(shape))
    table, _, _ = rows(shape, cols)
    paths = {"jsonl": directory / f"{shape}.jsonl", "csv": directory / f"{shape}.csv"}
    with open(paths["jsonl"], "w") as f:
        f.write("".join("{" + ", ".join(f'"{k}": {v}' for k, v in r) + "}\n" for r in table))
    with open(paths["csv"], "w") as f:
        f.write(",".join(_csv_names(table[0])) + "\n")
        f.write("".join(",".join(_csv_cell(k, v) for k, v in r) + "\n" for r in table))
    return paths, spec


def _csv_cell(key: str, text: str) -> str:
    """A JSON text as CSV cells: lists as ``;``-separated values, strings bare, null
    empty, a nested object as one cell per member (``pose.x``, ``pose.y``)."""
    value = json.loads(text)
    if isinstance(value, list):
        return ";".join(str(v) for v in value)
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return ",".join(json.dumps(v) for v in value.values())
    return text


def _csv_names(row) -> list[str]:
    names = []
    for k, v in row:
        value = json.loads(v)
        names.extend(f"{k}.{m}" for m in value) if isinstance(value, dict) else names.append(k)
    return names
