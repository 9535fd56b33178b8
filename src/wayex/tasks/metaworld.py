"""Meta-World v3 tasks (door-open and the generic ``metaworld/<name>``)."""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.tasks.base import GoalLayout, TaskEntry, TaskEnv, TaskSpec

HAND = slice(0, 3)
GRIPPER = 3
FIRST_OBJECT = slice(4, 7)
GOAL = slice(36, 39)


DOOR_SUCCESS_X = 0.08
"""door-open-v3 succeeds when the handle is within this many metres of the goal in x (``evaluate_state``)."""


def door_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """door-open-v3's success test on a handle position and a goal, vectorised over leading axes."""
    return np.abs(np.asarray(achieved)[..., 0] - np.asarray(desired)[..., 0]) <= DOOR_SUCCESS_X


def door_open_spec() -> TaskSpec:
    """door-open: grasp the handle and swing the door until the handle is within 8 cm (in x) of the goal."""
    return TaskSpec(
        task_id="door-open",
        family="metaworld",
        episode_length=150,
        feature_names=(
            "hand_minus_handle_x",
            "hand_minus_handle_y",
            "hand_minus_handle_z",
            "handle_minus_goal_x",
            "handle_minus_goal_y",
            "handle_minus_goal_z",
            "gripper_opening",
        ),
        # The gripper opening spans 0.3-1.0 (unitless) against centimetre-scale positions, and the
        # door opens whatever the fingers do: at weight 0.1 the scripted policy itself, run with an
        # open gripper, succeeds yet is proximal on 7 % of its steps; at 0.02, 67 % (docs/design.md).
        feature_scale=(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.02),
        placement_names=("door_x", "door_y", "door_z"),
        description="Meta-World v3 door-open-v3: open a door with a revolving joint",
        # Meta-World's observation: hand, gripper, object pose(s) and the previous frame (0:36), goal (36:39)
        goal_layout=GoalLayout(
            observation=slice(0, 36), achieved_goal=FIRST_OBJECT, desired_goal=GOAL, goal_reached=door_goal_reached
        ),
        extra={"env_name": "door-open-v3"},
    )


def policy_class_name(env_name: str) -> str:
    """Meta-World's scripted policy class for an env name (``door-open-v3`` -> ``SawyerDoorOpenV3Policy``)."""
    camel = "".join(part.capitalize() for part in re.split(r"[-_]", env_name))
    return f"Sawyer{camel}Policy"


class MetaWorldTaskEnv(TaskEnv):
    """A Meta-World v3 env (goal observable) with wayex's sparse reward and placement control.

    Placement is Meta-World's task vector (``_last_rand_vec``, the object and goal positions that
    the env would otherwise sample at reset), frozen so that wayex chooses it at every reset.

    :param spec: the task's spec (``extra["env_name"]`` names the Meta-World env).
    :param features_fn: maps a 39-dim Meta-World observation to the task's features.
    :param seed: seeds Meta-World's own generator and the placement generator.
    """

    metadata = {"render_modes": []}

    def __init__(self, *, spec: TaskSpec, features_fn: Any, seed: int | None = None) -> None:
        super().__init__()
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE

        self.spec_ = spec
        self._features_fn = features_fn
        env_name = spec.extra["env_name"]
        self._mw = ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[f"{env_name}-goal-observable"](seed=seed)
        self._mw.max_path_length = spec.episode_length
        self._mw._freeze_rand_vec = True
        box = self._mw.sawyer_observation_space
        self.observation_space = gym.spaces.Box(
            low=box.low.astype(np.float32), high=box.high.astype(np.float32), dtype=np.float32
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=self._mw.action_space.shape, dtype=np.float32)
        self._reset_space = self._mw._random_reset_space
        self._steps = 0
        self._seed_placement(seed)

    @property
    def unwrapped_metaworld(self) -> Any:
        """The Meta-World env inside (for its scripted policies and tests)."""
        return self._mw

    @property
    def placement_low(self) -> np.ndarray:
        return np.asarray(self._reset_space.low, dtype=np.float64)

    @property
    def placement_high(self) -> np.ndarray:
        return np.asarray(self._reset_space.high, dtype=np.float64)

    @property
    def current_placement(self) -> np.ndarray:
        return np.array(self._mw._last_rand_vec, dtype=np.float64)

    def features(self, observation: np.ndarray) -> np.ndarray:
        return self._features_fn(np.asarray(observation, dtype=np.float64))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._seed_placement(seed)
        self._mw._last_rand_vec = self.sample_placement()
        obs, _ = self._mw.reset()
        self._steps = 0
        obs = np.array(obs, dtype=np.float64)  # Meta-World reuses its arrays: copy
        return obs.astype(np.float32), {"features": self.features(obs), "is_success": False}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, dense, _, _, mw_info = self._mw.step(np.asarray(action, dtype=np.float32))
        self._steps += 1
        obs = np.array(obs, dtype=np.float64)
        success = bool(mw_info["success"])
        info = {
            "is_success": success,
            "dense_reward": float(dense),
            "features": self.features(obs),
        }
        truncated = (not success) and self._steps >= self.spec_.episode_length
        return obs.astype(np.float32), (0.0 if success else -1.0), success, truncated, info


def door_open_features(obs: np.ndarray) -> np.ndarray:
    """hand - handle (3), handle - goal (3), gripper opening (1)."""
    return np.concatenate([obs[HAND] - obs[FIRST_OBJECT], obs[FIRST_OBJECT] - obs[GOAL], obs[GRIPPER : GRIPPER + 1]])


def _entry(spec: TaskSpec, features: Any) -> TaskEntry:
    def make_env(*, seed: int | None = None) -> TaskEnv:
        return MetaWorldTaskEnv(spec=spec, features_fn=features, seed=seed)

    return TaskEntry(spec=spec, make_env=make_env, features=features)


def task_entries() -> dict[str, TaskEntry]:
    """The paper's Meta-World tasks."""
    return {"door-open": _entry(door_open_spec(), door_open_features)}
