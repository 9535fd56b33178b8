"""Roll a scripted expert in a task env and keep its successful episodes as demonstrations."""

from __future__ import annotations

import importlib
import json
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from wayex.demo import Demonstration
from wayex.errors import TaskError
from wayex.tasks import get_task
from wayex.tasks.base import TaskEnv


def expert_for(env: TaskEnv) -> tuple[Callable[[np.ndarray], np.ndarray], str]:
    """The scripted expert of a task env and its provenance label.

    Each family's module ``wayex.experts.<family>`` provides ``scripted_policy(env) -> obs -> action``
    and ``SOURCE`` (the label stored in the demo), or ``source_for(env)`` where the label depends on
    the task. A policy with a ``reset()`` method is reset at
    the start of every episode (scripted controllers that keep a phase).
    """
    family = env.spec_.family
    try:
        module = importlib.import_module(f"wayex.experts.{family}")
    except ModuleNotFoundError as error:
        if error.name != f"wayex.experts.{family}":
            raise
        raise TaskError(f"no scripted expert for task family {family!r}") from None
    source_for = getattr(module, "source_for", None)
    return module.scripted_policy(env), (source_for(env) if source_for is not None else module.SOURCE)


def rollout(env: TaskEnv, policy: Callable[[np.ndarray], np.ndarray], seed: int) -> tuple[Demonstration, bool]:
    """One expert episode from the task's random start/goal drawn with ``seed``, stopped at success.

    :return: the episode as a demonstration, and whether it succeeded.
    """
    env.set_placement("uniform")
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    placement = env.current_placement
    observations, features, actions = [obs.astype(np.float64)], [info["features"].copy()], []
    first_state = env.simulator_state()
    simulator_states = None if first_state is None else [first_state]
    success = False
    for _ in range(env.spec_.episode_length):
        action = policy(obs)
        obs, _, terminated, truncated, info = env.step(action)
        actions.append(np.asarray(action, dtype=np.float64))
        observations.append(obs.astype(np.float64))
        features.append(info["features"].copy())
        if simulator_states is not None:
            simulator_states.append(env.simulator_state())
        if info["is_success"]:
            success = True
            break
        if terminated or truncated:
            break
    demo = Demonstration(
        states=np.array(features),
        feature_names=env.spec_.feature_names,
        task_id=env.spec_.task_id,
        placement=placement,
        actions=np.array(actions),
        observations=np.array(observations),
        simulator_states=None if simulator_states is None else np.array(simulator_states),
        seed=seed,
        source="",
        success=success,
    )
    return demo, success


def record_demos(task_id: str, *, episodes: int = 1, seed: int = 0, max_attempts: int | None = None) -> list[Demonstration]:
    """Record ``episodes`` successful expert demonstrations of a task.

    Episode i of the search uses placement seed ``seed + i``; failed episodes are dropped.

    :param task_id: a registered task id.
    :param episodes: how many successful demonstrations to return.
    :param seed: the first placement seed.
    :param max_attempts: give up after this many episodes (default: ``max(10, 3 * episodes)``).
    :raises TaskError: if the expert succeeds too rarely.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    entry = get_task(task_id)
    env = entry.make_env(seed=seed)
    attempts = max_attempts or max(10, 3 * episodes)
    demos: list[Demonstration] = []
    try:
        policy, source = expert_for(env)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Constant\\(s\\) may be too high")
            for i in range(attempts):
                demo, success = rollout(env, policy, seed + i)
                if success:
                    demos.append(Demonstration(**{**demo.__dict__, "source": source}))
                    if len(demos) == episodes:
                        break
    finally:
        env.close()
    if len(demos) < episodes:
        raise TaskError(f"the scripted expert of {task_id!r} succeeded in {len(demos)} of {attempts} episodes; asked for {episodes}")
    return demos


EXPERT_SUCCESS_FILE = Path(__file__).resolve().parents[1] / "tasks" / "expert_success.json"
"""Measured success rates of the scripted experts (``python benchmarks/expert_success.py`` writes it)."""
EXPERT_FAILED_BELOW = 0.5
"""``wayex tasks`` lists an expert that succeeds less often than this (or that raised) as failed."""


def measure_expert(task_id: str, *, episodes: int = 50, seed: int = 0) -> float:
    """The scripted expert's success rate on a task, over the task's random start/goal distribution.

    Episode i uses placement seed ``seed + i``, as :func:`record_demos` does, so the rate is the
    share of the placements that recording would turn into demonstrations.

    :param task_id: a registered task id.
    :param episodes: how many episodes to run (>= 1).
    :param seed: the first placement seed.
    :return: the fraction of episodes that reached success within the episode length.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    env = get_task(task_id).make_env(seed=seed)
    successes = 0
    try:
        policy, _ = expert_for(env)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Constant\\(s\\) may be too high")
            for i in range(episodes):
                successes += rollout(env, policy, seed + i)[1]
    finally:
        env.close()
    return successes / episodes


def load_expert_success(path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """The measured expert success rates, ``{task_id: {"success_rate", "episodes", "measured", ...}}``.

    :param path: the JSON file (default: :data:`EXPERT_SUCCESS_FILE`); a missing file reads as {}.
    """
    target = Path(path) if path is not None else EXPERT_SUCCESS_FILE
    if not target.is_file():
        return {}
    return json.loads(target.read_text())
