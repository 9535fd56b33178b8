"""Task ids -> specs and env factories, gathered from one module per simulator family.

A family module (``wayex.tasks.metaworld``, ``wayex.tasks.fetch``, ``wayex.tasks.robosuite``)
provides ``task_entries() -> dict[str, TaskEntry]`` (the named tasks, built without importing
the simulator) and may provide ``resolve(task_id) -> TaskEntry | None`` for ids it builds on
demand (``metaworld/<env-name>``). Its scripted demo source lives in ``wayex.experts.<family>``.
"""

from __future__ import annotations

import importlib
from functools import cache
from types import ModuleType

from wayex.errors import TaskError
from wayex.tasks.base import TaskEntry, TaskEnv

FAMILY_MODULES: tuple[str, ...] = ("wayex.tasks.metaworld", "wayex.tasks.fetch", "wayex.tasks.robosuite")


def _families() -> list[ModuleType]:
    modules = []
    for name in FAMILY_MODULES:
        try:
            modules.append(importlib.import_module(name))
        except ModuleNotFoundError as error:
            if error.name != name:  # the family module exists but fails to import: say so
                raise
    return modules


@cache
def _named_tasks() -> dict[str, TaskEntry]:
    tasks: dict[str, TaskEntry] = {}
    for module in _families():
        for task_id, entry in module.task_entries().items():
            if task_id in tasks:
                raise RuntimeError(f"task id {task_id!r} is registered twice ({module.__name__})")
            tasks[task_id] = entry
    return tasks


def task_ids() -> list[str]:
    """The named tasks (the paper's six), sorted."""
    return sorted(_named_tasks())


def get_task(task_id: str) -> TaskEntry:
    """Look a task up by id.

    :param task_id: e.g. ``door-open`` or ``metaworld/door-open-v3``.
    :raises TaskError: for an unknown id, listing the known ones.
    """
    named = _named_tasks()
    if task_id in named:
        return named[task_id]
    for module in _families():
        resolve = getattr(module, "resolve", None)
        entry = resolve(task_id) if resolve is not None else None
        if entry is not None:
            return entry
    raise TaskError(
        f"unknown task {task_id!r}; known tasks: {', '.join(task_ids())}, or metaworld/<env-name> "
        "(see `wayex tasks --all`)"
    )


def make_env(task_id: str, *, seed: int | None = None) -> TaskEnv:
    """Build the env of a task.

    :param task_id: a registered task id.
    :param seed: seeds the simulator and the placement generator.
    """
    return get_task(task_id).make_env(seed=seed)
