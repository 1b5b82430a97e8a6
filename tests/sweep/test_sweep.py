"""`rvspec sweep`: the product of seeds and --set values, equal to single `rvspec simulate`
runs on both executors (a process pool and a real local Dask cluster), resume, failures and
timeouts recorded, and bad overrides refused with the key path (exit 2)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from rvspec.cli import main
from rvspec.sweep import runner as sw

ROOT = Path(__file__).resolve().parents[2]
OFFICE = ROOT / "scenarios" / "office.yaml"
SEEDS = [0, 1, 2, 3]
DURATION = 10  # simulated seconds per run: short, but with goals, routes and a reached location
TIMING = {"wall_time", "realtime_factor"}


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def scenario_with_seed(tmp_path, seed):
    """The office with another seed, written as a user would (spec paths made absolute by
    hand, independently of the sweep's own rewriting)."""
    data = yaml.safe_load(OFFICE.read_text())
    data["simulation"]["seed"] = seed
    for ref in data["specs"].values():
        ref["file"] = str((OFFICE.parent / ref["file"]).resolve())
    path = tmp_path / f"office-{seed}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def simulate_each_seed(tmp: Path, duration: float) -> dict:
    """Plain `rvspec simulate` runs, one per seed: seed -> output directory."""
    out = {}
    for seed in SEEDS:
        res = cli("simulate", scenario_with_seed(tmp, seed), "--duration", duration,
                  "--out", tmp / f"out{seed}", "--quiet")
        assert res.exit_code == 0, res.output
        out[seed] = tmp / f"out{seed}"
    return out


@pytest.fixture(scope="module")
def single_runs(tmp_path_factory):
    return simulate_each_seed(tmp_path_factory.mktemp("single"), DURATION)


def assert_equal_to_single_runs(sweep_dir: Path, single_runs: dict) -> None:
    rows = read_rows(sweep_dir / "runs.csv")
    with open(sweep_dir / "runs.csv", newline="") as f:
        header = next(csv.reader(f))
    assert len(header) == len(set(header)), header  # one column per field
    assert [r["run_id"] for r in rows] == [f"seed={s}" for s in single_runs for _ in range(4)]
    for seed, out in single_runs.items():
        metrics = json.loads((out / "metrics.json").read_text())
        mine = [r for r in rows if r["seed"] == str(seed)]
        assert [r["robot"] for r in mine] == list(metrics["robots"])
        for row in mine:
            assert row["status"] == "ok" and row["error"] == ""
            for key, value in metrics["robots"][row["robot"]].items():
                assert row[key] == str(value), (seed, row["robot"], key)
            assert float(row["wall_time"]) > 0 and float(row["realtime_factor"]) > 0
        # the same runs, step for step: every output but the timings is the same file
        run_dir = sweep_dir / f"seed={seed}"
        for name in ("events.jsonl", "trajectories.csv"):
            assert (run_dir / name).read_bytes() == (out / name).read_bytes(), (seed, name)
        theirs = {k: v for k, v in metrics.items() if k not in TIMING}
        ours = json.loads((run_dir / "metrics.json").read_text())
        assert {k: v for k, v in ours.items() if k not in TIMING} == theirs
        # the stall columns, recomputed from the single run's own events
        stalls = sw.stalls_from_events(out / "events.jsonl", metrics["robots"],
                                       metrics["simulated_time"])
        for row in mine:
            for key in sw.STALL_FIELDS:
                assert row[key] == str(stalls[row["robot"]][key])
    assert (sweep_dir / "summary.png").stat().st_size > 10_000


def test_process_sweep_equals_single_runs_and_resumes(tmp_path, single_runs):
    out = tmp_path / "sweep"
    args = ["sweep", OFFICE, "--seeds", "0-3", "--duration", DURATION, "--workers", 2,
            "--executor", "process", "--out", out]
    res = cli(*args)
    assert res.exit_code == 0, res.output
    assert_equal_to_single_runs(out, single_runs)
    # resume: the same command runs nothing again and writes the same table
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/metrics.json")}
    table = (out / "runs.csv").read_text()
    res = cli(*args)
    assert res.exit_code == 0, res.output
    assert "4 of 4 runs already complete" in res.output
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/metrics.json")} == stamps
    assert (out / "runs.csv").read_text() == table
    # a run whose marker is gone is run again; a changed duration is another sweep
    (out / "seed=2" / sw.MARKER).unlink()
    runs = sw.plan_runs(str(OFFICE), SEEDS, [], DURATION, str(out))
    assert [sw.completed(r) is None for r in runs] == [False, False, True, False]
    longer = sw.plan_runs(str(OFFICE), SEEDS, [], DURATION + 1, str(out))
    assert all(sw.completed(r) is None for r in longer)


def test_dask_sweep_on_a_local_cluster_equals_single_runs(tmp_path, single_runs):
    """A real cluster of two worker processes, reached through its scheduler's address
    (without --scheduler the sweep starts such a cluster itself: `rvspec check --jobs
    --executor dask` takes that path in tests/check/test_slicing.py). Two seeds here for the time
    of the default suite; the deep test runs the issue's four seeds of 60 s on both executors."""
    from distributed import LocalCluster

    out = tmp_path / "sweep"
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster:
        res = cli("sweep", OFFICE, "--seeds", "0-1", "--duration", DURATION, "--executor",
                  "dask", "--scheduler", cluster.scheduler_address, "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    assert_equal_to_single_runs(out, {s: single_runs[s] for s in (0, 1)})


@pytest.mark.deep
@pytest.mark.parametrize("executor", ["process", "dask"])
def test_one_minute_sweeps_equal_single_runs(tmp_path, executor):
    """The issue's own command, 60 s per run (about 30 s per run on a loaded machine)."""
    single = simulate_each_seed(tmp_path, 60)
    out = tmp_path / "sweep"
    res = cli("sweep", OFFICE, "--seeds", "0-3", "--duration", 60, "--workers", 2,
              "--executor", executor, "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    assert_equal_to_single_runs(out, single)


def test_failed_and_timed_out_runs_are_recorded_and_do_not_stop_the_others(tmp_path):
    bad = tmp_path / "bad.rv"
    bad.write_text("property CA = never (\n")
    good = (ROOT / "specs" / "safety.rv").resolve()
    out = tmp_path / "sweep"
    res = cli("sweep", OFFICE, "--seeds", "0", "--set", f"specs.trajectory.file={good},{bad}",
              "--duration", 1, "--workers", 2, "--out", out, "--quiet")
    assert res.exit_code == 1, res.output
    rows = read_rows(out / "runs.csv")
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] == "error"]
    assert len(ok) == 4 and {r["specs.trajectory.file"] for r in ok} == {str(good)}
    assert len(failed) == 1 and failed[0]["robot"] == "" and "bad.rv" in failed[0]["error"]
    assert "1 failed" in res.output
    # a run past its time is stopped and recorded; the failed run is tried again on resume
    res = cli("sweep", OFFICE, "--seeds", "0", "--duration", 600, "--timeout", 0.5,
              "--out", tmp_path / "slow", "--quiet")
    assert res.exit_code == 1, res.output
    (row,) = read_rows(tmp_path / "slow" / "runs.csv")
    assert row["status"] == "timeout" and "timed out after 0.5 s" in row["error"]
    assert not (tmp_path / "slow" / "seed=0" / sw.MARKER).exists()


def test_the_runs_are_the_product_of_seeds_and_values(tmp_path):
    runs = sw.plan_runs(str(OFFICE), [1, 2], [("planner.safety_margin", [0.2, 0.3]),
                                              ("robots", [2, 3])], 5.0, str(tmp_path))
    assert [r.run_id for r in runs] == [
        f"seed={s},planner.safety_margin={m},robots={n}"
        for s in (1, 2) for m in (0.2, 0.3) for n in (2, 3)]
    data = yaml.safe_load(runs[3].scenario_text)
    assert data["simulation"]["seed"] == 1 and data["planner"]["safety_margin"] == 0.3
    assert [r["name"] for r in data["robots"]] == ["G1", "G2", "G3"]
    for ref in data["specs"].values():  # the copy in the run's directory finds the specs
        assert Path(ref["file"]).is_absolute() and Path(ref["file"]).is_file()
    runs = sw.plan_runs(str(OFFICE), None, [("robots.1.start", [[90, 40, 0], [90, 45, 90]])],
                        None, str(tmp_path))
    assert [r.run_id for r in runs] == ["seed=7,robots.1.start=[90,40,0]",
                                        "seed=7,robots.1.start=[90,45,90]"]
    assert yaml.safe_load(runs[1].scenario_text)["robots"][1]["start"] == [90, 45, 90]


def test_arguments():
    assert sw.parse_seeds("0-3") == [0, 1, 2, 3]
    assert sw.parse_seeds("5, 1-2,2") == [5, 1, 2]
    assert sw.parse_set("a.b=0.2,0.3") == ("a.b", [0.2, 0.3])
    assert sw.parse_set("robots.0.start=[1, 2, 3],[4,5,6]") == (
        "robots.0.start", [[1, 2, 3], [4, 5, 6]])
    assert sw.parse_set("name='x,y',z") == ("name", ["x,y", "z"])
    assert sw.run_id(3, [("a", "x y/z")]) == "seed=3,a=x_y_z"
    for bad in ("", "a", "3-1", "1-x"):
        with pytest.raises(sw.SweepError):
            sw.parse_seeds(bad)
    for bad in ("novalue", "a..b=1", "a=1,,2", "=1"):
        with pytest.raises(sw.SweepError):
            sw.parse_set(bad)


@pytest.mark.parametrize("args, message", [
    (["--set", "planner.safety_margin=0.2,-1"],
     "office.yaml [seed=7,planner.safety_margin=-1]: planner.safety_margin: must be >= 0"),
    (["--set", "planner.safty=1"], "planner.safty: unknown key"),
    (["--set", "robots.9.start=[1,1,0]"], "--set robots.9.start: robots.9: no item 9"),
    (["--set", "robots.0.start=[1,1]"], "robots[0].start: expected [x, y, heading_deg]"),
    (["--set", "name.x=1"], "--set name.x: name is str, not a mapping or a list"),
    (["--set", "robots=0"], "--set robots=0: the scenario has 4 robots"),
    (["--set", "simulation.seed=1"], "give seeds with --seeds"),
    (["--seeds", "4-1"], "--seeds: empty range '4-1'"),
    (["--set", "a=1", "--set", "a=2"], "--set a given twice"),
    (["--scheduler", "tcp://127.0.0.1:1"], "needs --executor dask"),
    (["--workers", "0"], "must be at least 1"),
])
def test_bad_sweeps_are_refused_with_the_key_path(tmp_path, args, message):
    res = cli("sweep", OFFICE, *args, "--out", tmp_path / "o")
    assert res.exit_code == 2, res.output
    assert message in res.output and "Traceback" not in res.output
    assert not (tmp_path / "o").exists()


def test_stalls_from_events(tmp_path):
    events = [{"time": 0.0, "robot": "G1", "event": "goal"},
              {"time": 12.0, "robot": "G1", "event": "reached"},
              {"time": 13.0, "robot": "G1", "event": "stuck"},
              {"time": 14.0, "robot": "G2", "event": "stuck"},
              {"time": 40.0, "robot": "G1", "event": "reached"},
              {"time": 41.0, "robot": "G2", "event": "stuck"},
              {"time": 42.0, "robot": None, "event": "other"}]
    path = tmp_path / "events.jsonl"
    path.write_text("".join(json.dumps(e) + "\n" for e in events))
    assert sw.stalls_from_events(path, ["G1", "G2", "G3"], 50.0) == {
        "G1": {"stuck_events": 1, "longest_without_reaching": 28.0},
        "G2": {"stuck_events": 2, "longest_without_reaching": 50.0},
        "G3": {"stuck_events": 0, "longest_without_reaching": 50.0}}
