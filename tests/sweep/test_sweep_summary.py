"""summary.png: the runs of a sweep grouped by swept values, side by side in one colour each,
rounds as counts."""

from __future__ import annotations

import matplotlib.colors
import numpy as np
from matplotlib import image

from rvspec.sweep import runner as sw


def _result(seed, choice, rounds):
    run = sw.Run(f"seed={seed},planner.goal_choice={choice}", seed, (("planner.goal_choice", choice),),
                 "", None, "")
    robots = {f"G{k}": {"rounds": r, "min_wall_clearance": 0.25 + 0.01 * k, "min_robot_distance": 0.3,
                        "brake_steps": k} for k, r in enumerate(rounds, 1)}
    stalls = {n: {"stuck_events": 1, "longest_without_reaching": 40.0 + seed} for n in robots}
    return sw.RunResult(run, "ok", metrics={"robots": robots}, stalls=stalls)


def test_runs_are_grouped_by_their_swept_values_in_the_order_given():
    results = [_result(s, c, (5, 5)) for s in range(3) for c in ("plan", "nearest")]
    groups = sw.sweep_groups(results)
    assert [label for label, _ in groups] == ["planner.goal_choice=plan", "planner.goal_choice=nearest"]
    assert [len(runs) for _, runs in groups] == [3, 3]
    assert sw.sweep_groups([_result(0, "plan", (1,))])[0][0] == "planner.goal_choice=plan"


def test_each_swept_value_has_its_colour_in_the_picture(tmp_path):
    results = [_result(s, "plan", (6, 5)) for s in range(4)] + [_result(s, "nearest", (4, 5)) for s in range(4)]
    out = tmp_path / "summary.png"
    sw.plot_summary(out, results)
    pixels = image.imread(out)[..., :3].reshape(-1, 3)
    for colour in ("tab:blue", "tab:orange"):  # the first two groups' colours
        rgb = np.array(matplotlib.colors.to_rgb(colour))
        assert (np.abs(pixels - rgb).max(axis=1) < 0.05).sum() > 50, colour
    # one group only: still a picture, in one colour
    sw.plot_summary(tmp_path / "one.png", results[:4])
    assert (tmp_path / "one.png").stat().st_size > 10_000


def test_mappings_and_lists_as_swept_values_are_grouped_too():
    def result(seed, value):
        run = sw.Run(f"seed={seed}", seed, (("specs.trajectory", value),), "", None, "")
        return sw.RunResult(run, "ok", metrics={"robots": {"G1": {"rounds": 1}}})

    a, b = {"file": "a.rv", "properties": ["CA"]}, ["x", {"y": 1}]
    groups = sw.sweep_groups([result(0, a), result(0, b), result(1, a)])
    assert [(label, len(runs)) for label, runs in groups] == [
        ('specs.trajectory={"file":"a.rv","properties":["CA"]}', 2),
        ('specs.trajectory=["x",{"y":1}]', 1)]
