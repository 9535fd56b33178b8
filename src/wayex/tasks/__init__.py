"""Tasks: env construction, sparse reward, ``is_success``, relative features, start/goal placement."""

from wayex.tasks.base import PlacementMode, TaskEntry, TaskEnv, TaskSpec
from wayex.tasks.registry import get_task, make_env, task_ids

__all__ = ["PlacementMode", "TaskEntry", "TaskEnv", "TaskSpec", "get_task", "make_env", "task_ids"]
