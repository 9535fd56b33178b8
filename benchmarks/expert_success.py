"""Success rate of each task's scripted expert, for ``wayex tasks`` (src/wayex/tasks/expert_success.json).

Each task's expert runs from ``--episodes`` random start/goal placements (seeds ``--seed`` ...,
the placements ``wayex demo record`` would try) and the share that succeeds is saved with the
task's observation and action sizes and feature names, so that ``wayex tasks`` can list them
without building every simulator. The file is rewritten atomically after every task, keeping the
entries of tasks not measured this time; an expert that raises is saved with its error.

    python benchmarks/expert_success.py                       # the named tasks (wayex.tasks.task_ids())
    python benchmarks/expert_success.py --all                 # and every metaworld/<env-name>
    python benchmarks/expert_success.py --tasks door-open metaworld/reach-v3 --episodes 20

Seconds per task and 50 episodes for Meta-World and Fetch, about a minute for robosuite, on one core
(OMP_NUM_THREADS=1); each entry of the JSON records its own time.
"""

from __future__ import annotations

import argparse
import datetime
import time
import traceback
from pathlib import Path

from wayex.experts.recording import EXPERT_FAILED_BELOW, EXPERT_SUCCESS_FILE, load_expert_success, measure_expert
from wayex.io import write_json_atomic
from wayex.tasks import get_task, task_ids


def measure(task_id: str, *, episodes: int, seed: int) -> dict:
    """One task's record: the success rate (None if the expert or the env raised) and its facts."""
    record: dict = {"episodes": episodes, "seed": seed, "measured": datetime.date.today().isoformat()}
    start = time.perf_counter()
    try:
        entry = get_task(task_id)
        env = entry.make_env(seed=seed)
        record.update(
            observation_size=int(env.observation_space.shape[0]),
            action_size=int(env.action_space.shape[0]),
            episode_length=entry.spec.episode_length,
            feature_names=list(entry.spec.feature_names),
        )
        env.close()
        record["success_rate"] = measure_expert(task_id, episodes=episodes, seed=seed)
    except Exception as error:  # a failing expert is a result to list, not a reason to stop
        record["success_rate"] = None
        record["error"] = f"{type(error).__name__}: {error}".splitlines()[0]
        traceback.print_exc()
    record["seconds"] = round(time.perf_counter() - start, 1)
    return record


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--all", action="store_true", help="also every metaworld/<env-name>")
    parser.add_argument("--tasks", nargs="+", help="these task ids only")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0, help="placement seed of the first episode")
    parser.add_argument("--out", type=Path, default=EXPERT_SUCCESS_FILE)
    args = parser.parse_args(argv)

    if args.tasks:
        ids = list(args.tasks)
    else:
        ids = task_ids()
        if args.all:
            from wayex.tasks.metaworld import generic_task_ids

            ids += generic_task_ids()
    results = load_expert_success(args.out)
    print(f"{'task':34s} {'success':>8s} {'episodes':>8s} {'seconds':>8s}")
    for task_id in ids:
        record = measure(task_id, episodes=args.episodes, seed=args.seed)
        results[task_id] = record
        write_json_atomic(args.out, dict(sorted(results.items())))
        rate = record["success_rate"]
        shown = "error" if rate is None else f"{rate:.2f}" + (" FAIL" if rate < EXPERT_FAILED_BELOW else "")
        print(f"{task_id:34s} {shown:>8s} {args.episodes:8d} {record['seconds']:8.1f}", flush=True)
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
