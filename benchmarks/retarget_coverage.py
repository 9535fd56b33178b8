"""Benchmark: how much of an expert's episode from another placement lies in the demo's waypoint boxes.

The waypoint reward pays along the demo only where a state lies in a box (Eq. 2). An episode from
another start/goal placement than the demo's passes through those boxes only where its relative
features match the demo's; what it earns there bounds what the reward can teach about that
placement. For each task and run seed, this records the run's demo (as ``wayex train`` does), the
scripted expert's successful episodes from other placements (placement seeds from ``--from-seed``),
and scores each of their states with the run's own rewarder (``resolve_config(task=..., seed=...)``,
its initial thresholds), once against the demo's own states (``own_states``) and once with ``--retarget`` (the
demo's path carried over to the episode's start). Per episode: the share of its states in a box,
the highest waypoint whose box it entered, and that waypoint's value (0: the goal's box). Prints a
table and writes ``retarget_coverage.json``.

    python benchmarks/retarget_coverage.py pick-and-place door-open rs-lift --seeds 0 1 2 --episodes 10
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from wayex.experts import record_demos
from wayex.io import write_json_atomic
from wayex.reward import WaypointRewarder
from wayex.training import resolve_config
from wayex.training.evaluation import box_share
from wayex.training.run import build_rewarder


def episode_coverage(rewarder: WaypointRewarder, states: np.ndarray) -> dict[str, float]:
    """What one episode's states earn from the rewarder's boxes, scored from the episode's first state.

    :param rewarder: the rewarder that holds the boxes.
    :param states: the episode's features, shape (N, K), unscaled.
    """
    share = box_share(rewarder, states)
    highest = share.highest_waypoint
    return {
        "proximal_share": share.in_box_share,
        "highest_waypoint": highest,
        "highest_value": float(rewarder.values[highest]) if highest >= 0 else float(rewarder.far_value),
    }


def measure(task: str, seed: int, *, episodes: int, from_seed: int) -> dict[str, Any]:
    """Coverage of ``episodes`` expert episodes by the demo of run seed ``seed``, without and with retargeting."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        demo = record_demos(task, seed=seed)[0]
        others = record_demos(task, episodes=episodes, seed=from_seed)
    result: dict[str, Any] = {"task": task, "seed": seed, "demo_length": demo.num_states, "episodes": episodes}
    for name, retarget in (("own_states", False), ("retarget", True)):
        rewarder = build_rewarder(resolve_config(task=task, seed=seed, retarget=retarget), demo)
        rows = [episode_coverage(rewarder, other.states) for other in others]
        result[name] = {
            "mean_proximal_share": float(np.mean([row["proximal_share"] for row in rows])),
            "episodes_in_any_box": sum(row["highest_waypoint"] >= 0 for row in rows),
            "episodes_in_goal_box": sum(row["highest_waypoint"] == demo.num_states - 1 for row in rows),
            "mean_highest_value": float(np.mean([row["highest_value"] for row in rows])),
            "per_episode": rows,
        }
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="+", help="task ids")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="run seeds (each records its own demo)")
    parser.add_argument("--episodes", type=int, default=10, help="expert episodes from other placements")
    parser.add_argument("--from-seed", type=int, default=1000, help="first placement seed of those episodes")
    parser.add_argument("--out", default="docs/results/retarget_coverage.json")
    args = parser.parse_args(argv)
    results = [measure(task, seed, episodes=args.episodes, from_seed=args.from_seed) for task in args.tasks for seed in args.seeds]
    print(f"{'task':<16}{'seed':>5}{'T+1':>5}  {'':<12}{'in a box':>9}{'in goal box':>12}{'share':>7}{'value':>8}")
    for row in results:
        for name in ("own_states", "retarget"):
            part = row[name]
            print(f"{row['task']:<16}{row['seed']:>5}{row['demo_length']:>5}  {name:<12}"
                  f"{part['episodes_in_any_box']:>5}/{row['episodes']:<3}{part['episodes_in_goal_box']:>8}/{row['episodes']:<3}"
                  f"{part['mean_proximal_share']:>7.2f}{part['mean_highest_value']:>8.1f}")
    out = Path(args.out)
    write_json_atomic(out, {"from_seed": args.from_seed, "results": results})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
