"""DejaVu's published example properties (specs/dejavu/), translated into
rvspec, checked against the reference semantics at every step on event logs
generated here (one event per step, as in DejaVu's logs, now and then an
empty step), with small pools of values so that events meet.

Each property must also both hold and fail on some of the logs: a test whose
property never fails would check nothing.
"""

from __future__ import annotations

import itertools
import random
from pathlib import Path

import pytest

from rvspec.codegen.compile import analyse, compile_source, load_source, read_spec_text
from rvspec.semantics.reference import evaluate

SPECS = Path(__file__).resolve().parents[2] / "specs" / "dejavu"

# spec file -> (event name -> the value pool of each argument), logs, events per log
T, L, F, U = ("t1", "t2", "t3"), ("l1", "l2"), ("f1", "f2", "f3"), ("u1", "u2")
EVENTS = {
    "access.rv": ({"login": [U], "logout": [U], "open": [F], "close": [F],
                   "access": [U, F]}, 10, 14),
    "file.rv": ({"open": [F, ("r", "w")], "close": [F]}, 20, 16),
    "gc.rv": ({"open": [F], "close": [F]}, 20, 16),
    "auction.rv": ({"list": [("i1", "i2"), (10, 20)], "bid": [("i1", "i2"), (10, 20, 30)],
                    "sell": [("i1", "i2")]}, 10, 12),
    "locks_basic.rv": ({"acq": [T, L], "rel": [T, L], "sleep": [T]}, 8, 12),
    "locks_deadlocks.rv": ({"acq": [T[:2], L], "rel": [T[:2], L]}, 1, 9),
    "locks_dataraces.rv": ({"acq": [T[:2], L], "rel": [T[:2], L], "read": [T[:2], ("x",)],
                            "write": [T[:2], ("x",)]}, 2, 10),
    "unsafe_map_iterator.rv": ({"create": [("m1", "m2"), ("c1", "c2")],
                                "iterator": [("c1", "c2"), ("i1",)],
                                "update": [("m1",)], "next": [("i1", "i2")]}, 4, 12),
    "password.rv": ({"login": [U, ("pw1", "pw2")], "logout": [U]}, 20, 14),
}


# Hand-written logs, checked like the generated ones (a violation of the unsafe
# iterator needs four events in order, which random logs seldom line up).
HAND_LOGS = {
    "unsafe_map_iterator.rv": [
        [{"create": {("m1", "c2")}}, {"iterator": {("c2", "i4")}}, {"update": {"m1"}},
         {"create": {("m2", "c1")}}, {"next": {"i4"}}],
        [{"create": {("m1", "c2")}}, {"update": {"m1"}}, {"iterator": {("c2", "i4")}},
         {"next": {"i4"}}, {"update": {"m2"}}, {"next": {"i4"}}],
    ],
    "locks_deadlocks.rv": [
        [{"acq": {("t1", "l1")}}, {"acq": {("t1", "l2")}}, {"rel": {("t1", "l2")}},
         {"rel": {("t1", "l1")}}, {"acq": {("t2", "l2")}}, {"acq": {("t2", "l1")}}],
    ],
}


def random_event(rng: random.Random, events: dict) -> dict:
    if rng.random() < 0.1:
        return {}
    name = rng.choice(sorted(events))
    args = tuple(rng.choice(pool) for pool in events[name])
    return {name: {args[0] if len(args) == 1 else args}}


def event_log(rng: random.Random, module, events: dict, length: int,
              breaking: bool) -> list[dict]:
    """A log that keeps every property, as far as a few tries find events
    that do; with ``breaking``, from a random step on, events that falsify a
    property are sought instead until one is found. The events are chosen
    with the monitor; the test then checks the monitor against the
    reference, so the choice only shapes the logs."""
    mon = module.Monitor()
    out = []
    turn = rng.randrange(length // 2) if breaking else length
    broken = False
    for k in range(length):
        want = None if broken else k < turn
        for _ in range(20):
            step = random_event(rng, events)
            if want is None or all(mon.copy().step(step).values()) == want:
                break
        broken = broken or not all(mon.step(step).values())
        out.append(step)
    return out


def test_every_example_has_a_spec():
    assert sorted(p.name for p in SPECS.glob("*.rv")) == sorted(EVENTS)


@pytest.mark.parametrize("name", sorted(EVENTS))
def test_dejavu_example_matches_reference(name):
    check_example(name, EVENTS[name][1])


@pytest.mark.deep
@pytest.mark.parametrize("name", sorted(EVENTS))
def test_dejavu_example_matches_reference_on_more_logs(name):
    check_example(name, EVENTS[name][1] * 8, seed="deep")


def check_example(name: str, count: int, seed: str = ""):
    path = SPECS / name
    text = read_spec_text(path)
    module = load_source(compile_source(text, str(path)))
    spec = analyse(text, str(path))
    events, _, length = EVENTS[name]
    rng = random.Random(seed + name)
    outcomes = {p.name: set() for p in spec.properties}
    logs = (event_log(rng, module, events, length, breaking=n % 2 == 1) for n in range(count))
    for log in itertools.chain(HAND_LOGS.get(name, []), logs):
        mon = module.Monitor()
        got = {p.name: [] for p in spec.properties}
        for step in log:
            for k, v in mon.step(step).items():
                got[k].append(v)
        for p in spec.properties:
            want = evaluate(p.formula, log)
            assert got[p.name] == want, (name, p.name, log)
            outcomes[p.name].add(all(want))
    for prop, seen in outcomes.items():
        assert seen == {True, False}, f"{name} {prop}: only ever {seen} on the logs"
