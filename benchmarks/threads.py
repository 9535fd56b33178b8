"""Benchmark: env steps/s of `wayex train door-open` alone and two side by side, by torch thread count.

Two training runs on a machine with few cores collapse when each lets torch start one thread per
core: the threads of one run spin on the cores the other needs. This measures, on the machine where
it runs, four cases of the same short run (``--steps`` env steps after 1,000 random ones, batch
256): alone with 1 thread, alone with torch's default (one per core), two at once with 1 thread
each, and two at once with the default. It reads each run's steps/s from the time between its
first and its last evaluation (the random-action steps are left out), and writes ``threads.json``
into ``--out``.

    python benchmarks/threads.py --steps 3000 --out docs/results/threads

The library's default (``--torch-threads``) follows from these numbers (docs/design.md).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

WAYEX = [sys.executable, "-m", "wayex"]


def _command(out: Path, steps: int, threads: str) -> list[str]:
    return [*WAYEX, "train", "door-open", "--steps", str(1000 + steps), "--learning-starts", "1000",
            "--eval-freq", "1000", "--eval-episodes", "1", "--eval-full-episodes", "0", "--no-progress",
            "--torch-threads", threads, "--out", str(out)]


def _rate(run_dir: Path) -> float:
    """Env steps/s between the run's evaluation at step 1,000 and its last one (evaluations excluded)."""
    import csv

    rows = list(csv.DictReader(open(run_dir / "evaluations.csv")))
    first = next(row for row in rows if int(row["timesteps"]) >= 1000)
    last = rows[-1]
    return (int(last["timesteps"]) - int(first["timesteps"])) / (float(last["wall_time"]) - float(first["wall_time"]))


def measure(case: str, *, runs: int, threads: str, steps: int, scratch: Path) -> list[float]:
    """Start ``runs`` trainings at once and return each one's steps/s.

    :param case: a name for the run folders.
    :param runs: how many side by side.
    :param threads: ``--torch-threads`` of each (``none``: torch's default).
    :param steps: learning steps of each.
    :param scratch: where the run folders go.
    """
    folders = [scratch / f"{case}_{i}" for i in range(runs)]
    processes = [subprocess.Popen(_command(folder, steps, threads), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
                 for folder in folders]
    for process in processes:
        _, error = process.communicate()
        if process.returncode != 0:
            raise RuntimeError(f"{case}: a run failed: {error.decode()[-2000:]}")
    return [_rate(folder) for folder in folders]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="learning steps per run, after 1,000 random ones")
    parser.add_argument("--out", type=Path, default=Path("benchmarks_out/threads"))
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    cases = {
        "alone_1_thread": dict(runs=1, threads="1"),
        "alone_default_threads": dict(runs=1, threads="none"),
        "two_1_thread_each": dict(runs=2, threads="1"),
        "two_default_threads_each": dict(runs=2, threads="none"),
    }
    scratch = Path(tempfile.mkdtemp(prefix="wayex-threads-"))
    results: dict[str, list[float]] = {}
    try:
        for case, spec in cases.items():
            results[case] = measure(case, steps=args.steps, scratch=scratch, **spec)
            print(f"{case:28s} " + "  ".join(f"{rate:6.1f} steps/s" for rate in results[case]), flush=True)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    alone = {"1": results["alone_1_thread"][0], "none": results["alone_default_threads"][0]}
    shares = {
        "two_1_thread_each": min(results["two_1_thread_each"]) / alone["1"],
        "two_default_threads_each": min(results["two_default_threads_each"]) / alone["none"],
    }
    for case, share in shares.items():
        print(f"{case}: the slower run at {share:.0%} of its alone speed")
    args.out.mkdir(parents=True, exist_ok=True)
    report = {"machine": {"cpu_count": cores, "platform": platform.platform(), "python": sys.version.split()[0]},
              "steps": args.steps, "steps_per_second": results, "share_of_alone_speed": shares}
    (args.out / "threads.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"written: {args.out / 'threads.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
