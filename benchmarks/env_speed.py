"""Benchmark: raw env steps/s of each task, with and without the wrappers WayEx trains through.

For every task id given (default: every registered task), one env runs bare and one runs inside
``wayex.methods.wrap_env`` for method ``wayex`` (the :class:`~wayex.wrappers.WaypointRewardWrapper`
scoring every state against a recorded demo), both at the demo's placement (sigma 0, as training
starts) and on the same seeded random actions. The two alternate in rounds, and the rate of each is
the median over rounds (``ab_overhead`` compares them). On a shared machine a load change between
rounds moves that comparison by more than the wrappers cost on a 5-10 ms robosuite step, so the
wrappers' own time is also measured inside the same steps (the wrapped step minus the task env's
step within it): ``wrapper_us_per_step`` and ``wrapper_overhead``, its share of the env step. Also reports the
reset time, and for the robosuite tasks robosuite's own reset with ``hard_reset=True`` against the
``hard_reset=False`` that wayex uses. Prints a table and writes ``env_speed.json``.

    python benchmarks/env_speed.py rs-lift rs-door door-open --steps 500 --rounds 5
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.experts import record_demos
from wayex.io import write_json_atomic
from wayex.methods import get_method, wrap_env
from wayex.tasks import get_task, task_ids
from wayex.training import resolve_config
from wayex.training.run import build_rewarder


class StepTimer(gym.Wrapper):
    """Times the task env's own ``step`` from inside a wrapper stack (placed directly on the task env)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.seconds = 0.0

    def step(self, action: Any) -> Any:
        start = time.perf_counter()
        out = self.env.step(action)
        self.seconds += time.perf_counter() - start
        return out


def run_steps(env: gym.Env, actions: np.ndarray, seed: int) -> float:
    """Seconds per step over ``actions``, resetting at every episode end (resets not counted)."""
    env.reset(seed=seed)
    elapsed = 0.0
    for action in actions:
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        elapsed += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
    return elapsed / len(actions)


def reset_ms(env: gym.Env, resets: int = 10) -> float:
    start = time.perf_counter()
    for i in range(resets):
        env.reset(seed=i)
    return (time.perf_counter() - start) / resets * 1000.0


def robosuite_reset_ms(env_name: str, hard_reset: bool, resets: int = 5) -> float:
    """robosuite's own reset, with the model rebuilt (hard) or the state restored (soft)."""
    from wayex.tasks.robosuite import import_robosuite

    suite = import_robosuite()
    env = suite.make(
        env_name, robots="Panda", has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False,
        ignore_done=True, hard_reset=hard_reset,
    )
    start = time.perf_counter()
    for _ in range(resets):
        env.reset()
    seconds = (time.perf_counter() - start) / resets
    env.close()
    return seconds * 1000.0


def measure(task_id: str, steps: int, rounds: int, seed: int) -> dict[str, Any]:
    entry = get_task(task_id)
    demo = record_demos(task_id, episodes=1, seed=seed)[0]
    raw = entry.make_env(seed=seed)
    inner = entry.make_env(seed=seed)
    timer = StepTimer(inner)
    wrapped = wrap_env(get_method("wayex"), timer, entry.spec, build_rewarder(resolve_config(task=task_id), demo))
    for env in (raw, inner):
        env.set_placement("demo", demo.placement)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(steps, *raw.action_space.shape)).astype(np.float32)
    run_steps(raw, actions[: min(50, steps)], seed)  # warm caches and lazy imports
    run_steps(wrapped, actions[: min(50, steps)], seed)
    raw_times, wrapped_times, inside = [], [], []
    for _ in range(rounds):
        raw_times.append(run_steps(raw, actions, seed))
        timer.seconds = 0.0
        wrapped_times.append(run_steps(wrapped, actions, seed))
        inside.append(timer.seconds / len(actions))
    raw_s, wrapped_s = float(np.median(raw_times)), float(np.median(wrapped_times))
    # the wrappers' own time, measured within the same steps: immune to the load changing between rounds
    own = float(np.median(np.array(wrapped_times) - np.array(inside)))
    inner_s = float(np.median(inside))
    result: dict[str, Any] = {
        "task": task_id,
        "obs_dim": int(np.prod(raw.observation_space.shape)),
        "num_waypoints": demo.num_states,
        "raw_steps_per_s": 1.0 / raw_s,
        "wayex_steps_per_s": 1.0 / wrapped_s,
        "ab_overhead": wrapped_s / raw_s - 1.0,
        "wrapper_us_per_step": own * 1e6,
        "wrapper_overhead": own / inner_s,
        "reset_ms": reset_ms(raw),
    }
    if entry.spec.family == "robosuite":
        name = entry.spec.extra["env_name"]
        result["robosuite_reset_ms"] = {"hard": robosuite_reset_ms(name, True), "soft": robosuite_reset_ms(name, False)}
    raw.close()
    wrapped.close()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("tasks", nargs="*", help="task ids (default: every registered task)")
    parser.add_argument("--steps", type=int, default=500, help="env steps per round and variant")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds; the median is reported")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="docs/results", help="folder for env_speed.json")
    args = parser.parse_args()
    results = [measure(task, args.steps, args.rounds, args.seed) for task in (args.tasks or task_ids())]
    print(f"{'task':12s} {'raw steps/s':>12s} {'wayex steps/s':>14s} {'A/B':>7s} {'overhead':>9s} {'us/step':>8s} {'reset ms':>9s}")
    for row in results:
        print(
            f"{row['task']:12s} {row['raw_steps_per_s']:12.1f} {row['wayex_steps_per_s']:14.1f} {row['ab_overhead']:7.1%} "
            f"{row['wrapper_overhead']:9.1%} {row['wrapper_us_per_step']:8.1f} {row['reset_ms']:9.2f}"
            + (f"  robosuite reset hard {row['robosuite_reset_ms']['hard']:.0f} ms, soft {row['robosuite_reset_ms']['soft']:.1f} ms"
               if "robosuite_reset_ms" in row else "")
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        out / "env_speed.json",
        {"machine": {"platform": platform.platform(), "python": platform.python_version()},
         "steps": args.steps, "rounds": args.rounds, "seed": args.seed, "results": results},
    )
    print(f"wrote {out / 'env_speed.json'}")


if __name__ == "__main__":
    main()
