"""Task ids -> specs and env factories. One place for every task wayex knows."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import TaskEnv, TaskSpec
from wayex.tasks import metaworld as mw


@dataclass(frozen=True)
class TaskEntry:
    """A registered task: its spec and how to build its env."""

    spec: TaskSpec
    make_env: Callable[..., TaskEnv]
    features: Callable[[np.ndarray], np.ndarray]


def _metaworld_entry(spec: TaskSpec, features: Callable[[np.ndarray], np.ndarray]) -> TaskEntry:
    def make_env(*, seed: int | None = None) -> TaskEnv:
        return mw.MetaWorldTaskEnv(spec=spec, features_fn=features, seed=seed)

    return TaskEntry(spec=spec, make_env=make_env, features=features)


_TASKS: dict[str, TaskEntry] = {
    "door-open": _metaworld_entry(mw.door_open_spec(), mw.door_open_features),
}


def task_ids() -> list[str]:
    """Every registered task id, sorted."""
    return sorted(_TASKS)


def get_task(task_id: str) -> TaskEntry:
    """Look a task up by id.

    :param task_id: e.g. ``door-open``.
    :raises TaskError: for an unknown id, listing the known ones.
    """
    try:
        return _TASKS[task_id]
    except KeyError:
        raise TaskError(f"unknown task {task_id!r}; known tasks: {', '.join(task_ids())} (see `wayex tasks`)") from None


def make_env(task_id: str, *, seed: int | None = None) -> TaskEnv:
    """Build the env of a task.

    :param task_id: a registered task id.
    :param seed: seeds the simulator and the placement generator.
    """
    return get_task(task_id).make_env(seed=seed)
