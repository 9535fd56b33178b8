"""Meta-World's own scripted expert policies (``metaworld.policies``)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import TaskEnv
from wayex.tasks.metaworld import policy_class_name

SOURCE = "metaworld-scripted-policy"


def scripted_policy(env: TaskEnv) -> Callable[[np.ndarray], np.ndarray]:
    """Meta-World's scripted policy for the env's task, as ``obs -> action``.

    :param env: a Meta-World task env.
    :raises TaskError: if Meta-World ships no scripted policy for it.
    """
    import metaworld.policies as policies

    env_name = env.spec_.extra["env_name"]
    name = policy_class_name(env_name)
    cls = getattr(policies, name, None)
    if cls is None:
        raise TaskError(f"Meta-World has no scripted policy {name} for {env_name}")
    policy = cls()

    def act(obs: np.ndarray) -> np.ndarray:
        # the policies edit their input in place (door_pos[0] -= 0.05): give them a copy
        return np.clip(np.asarray(policy.get_action(np.array(obs, dtype=np.float64)), dtype=np.float32), -1.0, 1.0)

    return act
