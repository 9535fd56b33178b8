"""Benchmark: what one feature's weight does to the waypoint boxes, for the expert and for a trained policy.

A task contributes its features and their weights (``TaskSpec.feature_scale``). A weight w
multiplies its feature before every distance and box test (Eq. 2), so where that feature's
threshold is the initial one its box shrinks to ``initial_threshold / w`` (where the demo moves
fast the step rule, ``step_multiplier`` times the demo's own step, sets the box and the weight
changes nothing). A weight is right when the task's own way of doing it stays in the boxes and a
way of failing leaves them. For each seed's demo (recorded as ``wayex train`` records it) and each
candidate weight of one feature this measures:

* ``expert``: the task's scripted expert with Gaussian action noise, from the demo's own
  placement: the share of its states in a box and the highest waypoint whose box it entered.
  A weight that lowers this share turns the task's own way of doing it away.
* ``policy`` (with ``--run``): a trained run's stochastic policy from the run's demo states
  ``--from-states``: the same two numbers, against the run's demo. A weight that lowers this
  share where the run fails says the boxes were accepting that failure as the demo's path.

Both are scored with the initial thresholds of each weight (the recipe does not grow them). Prints
a table and writes a JSON file.

    python benchmarks/feature_weights.py peg-insert-side hand_minus_peg_z --weights 1 2 3 --seeds 0 1 \\
        --run runs/peg_insert_side_ds05fc08_advance_s0 --from-states 30 45
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np

from wayex.experts import record_demos
from wayex.experts.recording import expert_for, rollout
from wayex.io import write_json_atomic
from wayex.tasks import get_task
from wayex.training import resolve_config
from wayex.training.evaluation import BoxShare, box_share
from wayex.training.run import build_rewarder


def weighted_scale(scale: tuple[float, ...], feature_names: tuple[str, ...], feature: str, weight: float) -> tuple[float, ...]:
    """The task's feature weights with one of them replaced.

    :param scale: the task's weights, one per feature.
    :param feature_names: the task's feature names, in the same order.
    :param feature: the name of the feature whose weight is replaced.
    :param weight: its new weight (> 0).
    :raises ValueError: if the task has no such feature or the weight is not positive.
    """
    if feature not in feature_names:
        raise ValueError(f"the task has no feature {feature!r}; its features: {', '.join(feature_names)}")
    if not weight > 0.0:
        raise ValueError(f"a feature weight must be > 0, got {weight}")
    weights = list(scale)
    weights[feature_names.index(feature)] = float(weight)
    return tuple(weights)


class NoisyExpert:
    """The scripted expert with Gaussian noise on each action, clipped to the action space.

    :param expert: the scripted policy (``obs -> action``), reset with the episode if it has a ``reset``.
    :param noise: the noise's standard deviation, in action units.
    :param low: the action space's lower bound.
    :param high: its upper bound.
    :param rng: the noise's generator.
    """

    def __init__(self, *, expert: Callable[[np.ndarray], np.ndarray], noise: float, low: np.ndarray, high: np.ndarray,
                 rng: np.random.Generator) -> None:
        self.expert, self.noise, self.low, self.high, self.rng = expert, noise, low, high, rng

    def reset(self) -> None:
        if callable(getattr(self.expert, "reset", None)):
            self.expert.reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        action = np.asarray(self.expert(obs), dtype=np.float64)
        return np.clip(action + self.rng.normal(0.0, self.noise, action.shape), self.low, self.high)


def expert_episodes(task: str, seed: int, *, noises: list[float], episodes: int) -> dict[float, list[tuple[np.ndarray, bool]]]:
    """``episodes`` noisy expert episodes per noise level from the demo's placement (placement seed ``seed``).

    :return: per noise level, each episode's features and whether it succeeded.
    """
    env = get_task(task).make_env(seed=seed)
    try:
        expert, _ = expert_for(env)
        rng = np.random.default_rng(seed)
        low, high = env.action_space.low, env.action_space.high
        result = {}
        for noise in noises:
            policy = NoisyExpert(expert=expert, noise=noise, low=low, high=high, rng=rng)
            result[noise] = [(demo.states, success) for demo, success in
                             (rollout(env, policy, seed) for _ in range(episodes))]
        return result
    finally:
        env.close()


def policy_episodes(run: Path, *, from_states: list[int], episodes: int, seed: int) -> tuple[Any, Any, list[dict[str, Any]]]:
    """A run's stochastic policy played ``episodes`` times from each of its demo's states ``from_states``.

    :return: the run's config, its demo, and per episode its start state, features and success.
    """
    from wayex.demo_state_profile import play_from_demo_state
    from wayex.evaluate import opened_run

    played = []
    with opened_run(run, best=False, seed=seed) as (config, model, demo, _, _, _, env):
        for start in from_states:
            if not 0 <= start < demo.num_states:
                raise ValueError(f"--from-states: the run's demo has states 0-{demo.num_states - 1}, got {start}")
            for episode in play_from_demo_state(model, env, demo, start, episodes=episodes, seed=seed,
                                                deterministic=False, keep_features=True):
                played.append({"start": start, "features": episode.features, "success": episode.success})
    return config, demo, played


def _summary(rows: list[BoxShare], successes: list[bool]) -> dict[str, Any]:
    return {"mean_in_box_share": float(np.mean([row.in_box_share for row in rows])),
            "mean_highest_waypoint": float(np.mean([row.highest_waypoint for row in rows])),
            "successes": int(sum(successes)), "episodes": len(rows)}


def measure(task: str, feature: str, *, weights: list[float], seeds: list[int], noises: list[float], episodes: int,
            run: Path | None, from_states: list[int], rollouts: int) -> dict[str, Any]:
    """Every weight's box shares for the expert on each seed's demo and, with ``run``, for the run's policy."""
    spec = get_task(task).spec
    scales = {weight: weighted_scale(spec.feature_scale, spec.feature_names, feature, weight) for weight in weights}
    result: dict[str, Any] = {"task": task, "feature": feature, "task_weight": spec.feature_scale[spec.feature_names.index(feature)],
                              "weights": weights, "expert": [], "policy": None}
    for seed in seeds:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            demo = record_demos(task, seed=seed)[0]
            played = expert_episodes(task, seed, noises=noises, episodes=episodes)
        for weight, scale in scales.items():
            rewarder = build_rewarder(resolve_config(task=task, seed=seed, feature_scale=scale), demo)
            for noise, rows in played.items():
                shares = [box_share(rewarder, states, from_demo_state=False) for states, _ in rows]
                result["expert"].append({"seed": seed, "weight": weight, "noise": noise,
                                         **_summary(shares, [success for _, success in rows])})
    if run is not None:
        config, demo, played_episodes = policy_episodes(run, from_states=from_states, episodes=rollouts, seed=12345)
        result["policy"] = {"run": str(run), "seed": config.seed, "from_states": from_states, "rows": []}
        for weight, scale in scales.items():
            weighted = dataclasses.replace(config, reward=dataclasses.replace(config.reward, feature_scale=scale))
            rewarder = build_rewarder(weighted, demo)
            for start in from_states:
                mine = [episode for episode in played_episodes if episode["start"] == start]
                shares = [box_share(rewarder, episode["features"], from_demo_state=True) for episode in mine]
                result["policy"]["rows"].append({"weight": weight, "from_state": start,
                                                 **_summary(shares, [episode["success"] for episode in mine])})
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", help="task id")
    parser.add_argument("feature", help="the feature whose weight varies (`wayex tasks` names them)")
    parser.add_argument("--weights", type=float, nargs="+", default=[1.0, 2.0, 3.0], help="candidate weights")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="demo seeds (placement seed = run seed)")
    parser.add_argument("--noise", type=float, nargs="+", default=[0.1, 0.3], help="the expert's action noise levels")
    parser.add_argument("--episodes", type=int, default=6, help="expert episodes per seed and noise level")
    parser.add_argument("--run", type=Path, default=None, help="a `wayex train` run folder whose policy to score too")
    parser.add_argument("--from-states", type=int, nargs="+", default=[30, 45], help="the run's demo states to start from")
    parser.add_argument("--rollouts", type=int, default=3, help="policy episodes per start state")
    parser.add_argument("--out", type=Path, default=None,
                        help="JSON file (default docs/results/feature_weights_<task>_<feature>.json)")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.rollouts < 1:
        parser.error("--episodes and --rollouts must be >= 1")
    try:
        result = measure(args.task, args.feature, weights=args.weights, seeds=args.seeds, noises=args.noise,
                         episodes=args.episodes, run=args.run, from_states=args.from_states, rollouts=args.rollouts)
    except ValueError as error:
        parser.error(str(error))
    print(f"{args.task}, weight of {args.feature} (the task's: {result['task_weight']:g}); in a box: share of states, "
          "highest waypoint entered (mean), successes")
    print(f"{'who':<34}{'weight':>7}{'in a box':>10}{'highest':>9}{'success':>9}")
    for row in result["expert"]:
        who = f"expert, seed {row['seed']}, noise {row['noise']:g}"
        print(f"{who:<34}{row['weight']:>7g}{row['mean_in_box_share']:>10.2f}{row['mean_highest_waypoint']:>9.1f}"
              f"{row['successes']:>5}/{row['episodes']}")
    if result["policy"] is not None:
        for row in result["policy"]["rows"]:
            who = f"policy, seed {result['policy']['seed']}, from state {row['from_state']}"
            print(f"{who:<34}{row['weight']:>7g}{row['mean_in_box_share']:>10.2f}{row['mean_highest_waypoint']:>9.1f}"
                  f"{row['successes']:>5}/{row['episodes']}")
    out = args.out or Path("docs/results") / f"feature_weights_{args.task.replace('-', '_')}_{args.feature}.json"
    write_json_atomic(out, result)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
