"""door-open's collapse after its peak, branched: one run per seed to a checkpoint, then one branch per change.

Each seed's run (``wayex train door-open --demo-starts 0.5 --forward-share 0.8 --torch-threads 1``,
one demo recorded at the run's seed) trains to its fork step with ``--keep-checkpoint``; every
variant is then a branch of that checkpoint (``wayex train --resume RUN --branch NEW ...``) that
trains ``--span`` more steps. The variant ``control`` changes nothing: a resume starts a new
episode, so it is a second draw of the run's future from the same state. Runs go two at a time
(one torch thread each); once all have ended, each finished branch's files are copied to
``docs/results/door_open_ds05fc08_s<seed>_from<step>_<variant>/`` and the table of
``benchmarks/results_tables.py`` (block ``door-open-branches``) is printed.

    python benchmarks/door_open_branches.py --fork 1:90000 2:70000            # the committed study
    python benchmarks/door_open_branches.py --fork 1:90000 --variants control nofar --dry-run
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
RECIPE = ["--demo-starts", "0.5", "--forward-share", "0.8", "--torch-threads", "1", "--no-progress"]
VARIANTS = {
    "control": [],
    "tau005": ["--tau", "0.005"],
    "lr1e-4": ["--learning-rate", "0.0001"],
    "nofar": ["--no-far-bootstrap"],
}
"""Branch name -> the options it changes (``wayex train --branch`` takes these settings only)."""
KEPT = ("config.yaml", "evaluations.csv", "learning_curve.png", "branch.json", "best.json", "summary.json",
        "forward_curriculum.json", "curriculum_state.json")


def _k(steps: int) -> str:
    return f"{steps // 1000}k"


def _finished(run: Path) -> bool:
    summary = run / "summary.json"
    return summary.is_file() and not json.loads(summary.read_text()).get("interrupted", True)


def _keep(branch: Path, name: str) -> None:
    """Copy a finished branch's files (its source path made relative to the project) to docs/results/."""
    target = RESULTS / name
    target.mkdir(parents=True, exist_ok=True)
    for file in KEPT:
        if (branch / file).is_file():
            shutil.copy2(branch / file, target / file)
    meta = json.loads((target / "branch.json").read_text())
    source = Path(meta["source"])
    meta["source"] = str(source.relative_to(ROOT)) if source.is_relative_to(ROOT) else str(source)
    (target / "branch.json").write_text(json.dumps(meta, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fork", nargs="+", required=True, metavar="SEED:STEP",
                        help="each seed and the step its checkpoint is branched from")
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--span", type=int, default=40_000, help="env steps each branch trains past its fork")
    parser.add_argument("--runs", type=Path, default=ROOT / "runs" / "door_open_branches", help="where the run folders go")
    parser.add_argument("--workers", type=int, default=2, help="runs at a time (one torch thread each)")
    parser.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    args = parser.parse_args(argv)
    forks = []
    for item in args.fork:
        seed, _, step = item.partition(":")
        if not (seed.isdigit() and step.isdigit()):
            parser.error(f"--fork {item!r}: give SEED:STEP, such as 1:90000")
        forks.append((int(seed), int(step)))
    wayex = [sys.executable, "-m", "wayex", "train"]
    jobs = []  # (needs, folder, command, kept name)
    for seed, step in forks:
        base = args.runs / f"s{seed}_to{_k(step)}"
        jobs.append((None, base, [*wayex, "door-open", "--seed", str(seed), "--steps", str(step), *RECIPE,
                                  "--keep-checkpoint", "--out", str(base)], None))
        for variant in args.variants:
            branch = args.runs / f"s{seed}_from{_k(step)}_{variant}"
            jobs.append((base, branch, [*wayex, "--resume", str(base), "--branch", str(branch),
                                        "--steps", str(step + args.span), "--no-progress", *VARIANTS[variant]],
                         f"door_open_ds05fc08_s{seed}_from{_k(step)}_{variant}"))
    if args.dry_run:
        for _, _, command, _ in jobs:
            print(" ".join(command[2:]))
        return 0
    args.runs.mkdir(parents=True, exist_ok=True)
    running: list[tuple[subprocess.Popen, Path, str | None]] = []
    pending = [job for job in jobs if not _finished(job[1])]
    while pending or running:
        for process, folder, name in [r for r in running if r[0].poll() is not None]:
            running.remove((process, folder, name))
            if process.returncode != 0:
                print(f"{folder}: exited with {process.returncode} (see {folder}.log)", file=sys.stderr)
        startable = [job for job in pending if job[0] is None or _finished(job[0])]
        while startable and len(running) < args.workers:
            needs, folder, command, name = startable.pop(0)
            pending.remove((needs, folder, command, name))
            log = open(f"{folder}.log", "w")
            running.append((subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT), folder, name))
            print(time.strftime("%H:%M:%S"), "started", folder.name, flush=True)
        if pending and not running and not startable:
            print("a run these branches need did not finish: stopping", file=sys.stderr)
            return 1
        time.sleep(10)
    for _, folder, _, name in jobs:  # this call's branches and those an earlier call finished
        if name is not None and _finished(folder):
            _keep(folder, name)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import results_tables

    print(results_tables.door_open_branches(tuple((seed, _k(step)) for seed, step in forks)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
