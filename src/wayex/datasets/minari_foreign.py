"""Demonstrations from Minari datasets that wayex did not write: features computed by the named task.

Such a dataset carries no wayex metadata; :func:`foreign_demos` checks that its observations are
the task env's flat observations, computes the task's features of each, and reads each episode's
success from its infos (:data:`SUCCESS_INFO_KEYS`) or, without them, from its last termination.
:func:`wayex.datasets.minari.import_minari` is the entry point.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.demo import Demonstration
from wayex.errors import DemoError
from wayex.tasks.base import TaskEntry

SUCCESS_INFO_KEYS = ("is_success", "success")
"""Per-step info entries read as the success flag of a foreign dataset (Gymnasium's, Meta-World's)."""


def _success_flags(infos: dict[str, Any], steps: int) -> np.ndarray | None:
    """Per-state success flags (T + 1,) from a foreign episode's infos, or None where it has none.

    Minari's own collector stores the reset's info too (T + 1 entries); a dataset with one
    info per step (T entries) describes the state each step reached.
    """
    for key in SUCCESS_INFO_KEYS:
        if key in infos and not isinstance(infos[key], dict):
            flags = np.asarray(infos[key]).reshape(-1).astype(bool)
            if flags.size == steps + 1:
                return flags
            if flags.size == steps:
                return np.concatenate([[False], flags])
    return None


def _observation_width(task: str) -> tuple[int, ...]:
    from wayex.tasks import get_task

    env = get_task(task).make_env(seed=0)
    try:
        return tuple(env.observation_space.shape or ())
    finally:
        env.close()


def foreign_demos(dataset: Any, dataset_id: str, task: str) -> Iterator[Demonstration]:
    from wayex.tasks import get_task

    entry = get_task(task)
    spec = entry.spec
    where = f"Minari dataset {dataset_id!r}"
    space = dataset.observation_space
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise DemoError(f"{where} has observations {space}: wayex computes features from flat Box observations of the task env")
    expected = _observation_width(task)
    if space.shape != expected:
        raise DemoError(
            f"{where} has observations of width {space.shape[0]}, task {task!r} has {expected[0] if expected else expected}: "
            f"its episodes are not of {task} ({spec.description}); name the task they were recorded on"
        )
    return _foreign_episodes(dataset, where, entry, task, f"minari:{dataset_id}")


def _foreign_episodes(dataset: Any, where: str, entry: TaskEntry, task: str, source: str) -> Iterator[Demonstration]:
    spec = entry.spec
    indices = [int(i) for i in dataset.episode_indices]
    metadata = dataset.storage.get_episode_metadata(indices)
    for episode_meta, episode in zip(metadata, dataset.iterate_episodes(indices), strict=True):
        observations = np.asarray(episode.observations, dtype=np.float64)
        steps = len(episode.rewards)
        if observations.ndim != 2 or observations.shape[0] != steps + 1:
            raise DemoError(f"{where}: episode {episode.id} has {len(observations)} observations for {steps} steps, not {steps + 1}")
        flags = _success_flags(episode.infos or {}, steps)
        if flags is None:
            success = steps > 0 and bool(episode.terminations[-1])
            end = steps
        else:
            hits = np.flatnonzero(flags[1:]) + 1  # a start that already counts as success demonstrates nothing
            success = hits.size > 0
            end = int(hits[0]) if success else steps
        if end < 1:
            continue
        actions = episode.actions
        if isinstance(dataset.action_space, gym.spaces.Box) and len(dataset.action_space.shape) == 1:
            actions = np.asarray(actions, dtype=np.float64)[:end]
        else:
            actions = None
        observations = observations[: end + 1]
        states = np.stack([np.asarray(entry.features(obs), dtype=np.float64) for obs in observations])
        seed = episode_meta.get("seed")
        yield Demonstration(
            states=states,
            feature_names=spec.feature_names,
            task_id=task,
            actions=actions,
            observations=observations,
            seed=None if seed is None else int(seed),
            source=source,
            success=success,
        )
