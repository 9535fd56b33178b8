"""The generic ``metaworld/<env-name>`` tasks: specs and features derived from the observation layout alone.

Every Meta-World v3 env with a scripted policy becomes a task ``metaworld/<env-name>`` whose
features are hand - object 1, object 1 - goal and the gripper opening (see :func:`generic_spec`);
:func:`wayex.tasks.metaworld.resolve` builds its env on demand.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np

from wayex.tasks.base import GoalLayout, TaskSpec
from wayex.tasks.metaworld_specs import (
    ACTION_SIZE,
    ASSEMBLY_GOAL_LAYOUT,
    DOOR_GOAL_LAYOUT,
    EPISODE_LENGTH,
    FIRST_OBJECT,
    OBSERVATION_SIZE,
    PEG_GOAL_LAYOUT,
    SECOND_OBJECT,
    relative_feature_names,
    relative_features,
)

PREFIX = "metaworld/"


GOAL_LAYOUTS: dict[str, GoalLayout] = {
    "door-open-v3": DOOR_GOAL_LAYOUT,
    "peg-insert-side-v3": PEG_GOAL_LAYOUT,
    "assembly-v3": ASSEMBLY_GOAL_LAYOUT,
}
"""The generic tasks with a success test written out here (the others have no HER view)."""


def env_names() -> list[str]:
    """The Meta-World v3 envs that ship a scripted policy (``metaworld.policies.ENV_POLICY_MAP``), sorted."""
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS
    from metaworld.policies import ENV_POLICY_MAP

    return sorted(name for name in ENV_POLICY_MAP if name in ALL_V3_ENVIRONMENTS)


def generic_task_ids() -> list[str]:
    """Every ``metaworld/<name>`` id, sorted."""
    return [PREFIX + name for name in env_names()]


def generic_features(obs: np.ndarray) -> np.ndarray:
    """hand - object 1 (3), object 1 - goal (3), gripper opening (1)."""
    obs = np.asarray(obs, dtype=np.float64)
    return relative_features(obs, obs[..., FIRST_OBJECT])


def generic_features_two_objects(obs: np.ndarray) -> np.ndarray:
    """:func:`generic_features`, then object 2 - object 1 (3)."""
    obs = np.asarray(obs, dtype=np.float64)
    return np.concatenate([generic_features(obs), obs[..., SECOND_OBJECT] - obs[..., FIRST_OBJECT]], axis=-1)


GENERIC_GRIPPER_SCALE = 0.02
"""Weight of the gripper opening in the generic tasks, door-open's. A generic task cannot know
whether the grasp matters, and a weight that is too high costs more than one too low: on
``metaworld/door-open-v3`` the expert run with open fingers still opens the door, yet is
proximal on 0.98 of its steps at 0.02 and on 0.07-0.12 at 0.1-2; on ``metaworld/pick-place-v3``
the open-fingered expert (which fails) stays proximal to the demo's pre-grasp waypoints at every
weight from 0.02 to 2 (best waypoint 27 of 56 at 0.02, 20 at 1), and the noisy expert is
proximal on 0.94-1.00 of its steps throughout (demo of seed 0, 6 roll-outs each). The named tasks
that need a grasp weigh it more (peg-insert-side 1, assembly 2)."""


def generic_description(env_name: str) -> str:
    """What ``wayex tasks --all`` says of ``metaworld/<env_name>``."""
    return f"Meta-World v3 {env_name} (features from the observation layout)"


@cache
def _probe(env_name: str) -> tuple[bool, int]:
    """Whether the env has a second object (obs 11:14 not all zero at reset), and its task-vector size.

    Builds the env once (about 0.2 s); cached for the process.
    """
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE

    env = ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[f"{env_name}-goal-observable"](seed=0)
    try:
        obs, _ = env.reset()
        return bool(np.any(np.asarray(obs)[SECOND_OBJECT] != 0.0)), int(env._random_reset_space.low.size)
    finally:
        env.close()


def generic_spec(env_name: str) -> tuple[TaskSpec, Callable[[np.ndarray], np.ndarray]]:
    """The spec and features of ``metaworld/<env_name>``, derived from the observation layout.

    Features: hand - object 1, object 1 - goal, the gripper opening, and object 2 - object 1 where
    the env has a second object (hammer, stick-pull, stick-push). Object 1 is whatever point the
    env reports (a handle, a site on the object), so these are the paper's object-relative
    features without any task-specific offsets. Placement: the env's task vector, the object's
    position (3 entries) or the object's and the goal's (6).

    :param env_name: a Meta-World v3 env name with a scripted policy (``reach-v3``).
    """
    second, vector_size = _probe(env_name)
    names = relative_feature_names("object", "object")
    features: Callable[[np.ndarray], np.ndarray] = generic_features
    if second:
        names = (*names, *(f"object2_minus_object_{axis}" for axis in "xyz"))
        features = generic_features_two_objects
    placement = tuple(f"object_{axis}" for axis in "xyz")
    if vector_size == 6:
        placement = (*placement, *(f"goal_{axis}" for axis in "xyz"))
    elif vector_size != 3:
        placement = tuple(f"task_vector_{i}" for i in range(vector_size))
    scale = [1.0] * len(names)
    scale[names.index("gripper_opening")] = GENERIC_GRIPPER_SCALE
    spec = TaskSpec(
        task_id=PREFIX + env_name,
        family="metaworld",
        episode_length=EPISODE_LENGTH,
        feature_names=names,
        feature_scale=tuple(scale),
        placement_names=placement,
        description=generic_description(env_name),
        goal_layout=GOAL_LAYOUTS.get(env_name),
        extra={"env_name": env_name, "observation_size": OBSERVATION_SIZE, "action_size": ACTION_SIZE},
    )
    return spec, features
