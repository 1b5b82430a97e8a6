"""Speed-up of ``rvspec check --jobs N`` over the unsliced check on a large first-order log.

The FILE property on a DejaVu-shaped log (bench/first_order.py's generator), checked by the
``rvspec`` command itself, unsliced and with ``--jobs N`` on the process pool; the reports must
be identical. Each slice reads and parses the whole log and steps its monitor over every step
(the steps of other slices' files are empty there), so the speed-up is bounded by the share of
the monitor in the unsliced time; on a machine shared with other work the ratio moves.

    python bench/check_jobs.py                       # 1M events, --jobs 2, 3 repeats
    python bench/check_jobs.py --events 200000 --jobs 2 --repeat 5

This is a measurement, not a test.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.first_order import FILE, file_log  # noqa: E402


def timed(cmd: list[str]) -> tuple[float, float, str]:
    """Wall time, CPU time (the command and its worker processes) and output of a command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return dt, cpu, proc.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--events", type=int, default=1_000_000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "file.rv"
        spec.write_text(FILE + "\n")
        log = Path(tmp) / "file.dejavu"
        with open(log, "w") as f:
            for kind, name, mode in file_log(args.events):
                f.write(f"open,{name},{mode}\n" if kind == "open" else f"close,{name}\n")
        base = [sys.executable, "-m", "rvspec.cli", "check", str(spec), "--trace", str(log),
                "--format", "json"]
        print(f"FILE on {args.events} DejaVu events, --jobs {args.jobs} vs unsliced")
        ratios, bounds = [], []
        for i in range(args.repeat):
            plain, plain_cpu, plain_out = timed(base)
            sliced, sliced_cpu, sliced_out = timed(base + ["--jobs", str(args.jobs)])
            if sliced_out != plain_out:
                raise SystemExit("the sliced report differs from the unsliced one")
            ratios.append(plain / sliced)
            # with a free core per slice the wall time is about one slice's CPU time
            bounds.append(plain_cpu / (sliced_cpu / args.jobs))
            print(f"  run {i + 1}: unsliced {plain:.2f} s ({plain_cpu:.2f} s CPU), --jobs "
                  f"{args.jobs} {sliced:.2f} s ({sliced_cpu:.2f} s CPU in all), speed-up "
                  f"{plain / sliced:.2f}x; unsliced CPU / CPU per slice {bounds[-1]:.2f}x")
        print(f"speed-up over {args.repeat} runs: {min(ratios):.2f}-{max(ratios):.2f}x "
              f"(unsliced CPU / CPU per slice: {min(bounds):.2f}-{max(bounds):.2f}x)")


if __name__ == "__main__":
    main()
