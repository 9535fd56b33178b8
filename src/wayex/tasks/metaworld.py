"""Meta-World v3 tasks: the env class, the paper's door-open, peg-insert-side and assembly, and ``metaworld/<name>``.

The observation layout, the named tasks' specs, features and success tests live in
:mod:`wayex.tasks.metaworld_specs`; the generic ``metaworld/<name>`` specs, derived from the
layout alone, in :mod:`wayex.tasks.metaworld_generic`. Both are re-exported here. This module
holds the env (:class:`MetaWorldTaskEnv`) and the family's registry hooks
(:func:`task_entries`, :func:`resolve`).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import TaskEntry, TaskEnv, TaskSpec
from wayex.tasks.metaworld_generic import (  # noqa: F401  (re-exported)
    GENERIC_GRIPPER_SCALE,
    GOAL_LAYOUTS,
    PREFIX,
    env_names,
    generic_description,
    generic_features,
    generic_features_two_objects,
    generic_spec,
    generic_task_ids,
)
from wayex.tasks.metaworld_specs import (  # noqa: F401  (re-exported)
    ACTION_SIZE,
    ASSEMBLY_GOAL_LAYOUT,
    ASSEMBLY_SUCCESS_RADIUS,
    DOOR_GOAL_LAYOUT,
    DOOR_SUCCESS_X,
    EPISODE_LENGTH,
    FIRST_OBJECT,
    FIRST_QUAT,
    FRAME_SIZE,
    GOAL,
    GRIPPER,
    HAND,
    NUT_CENTRE_FROM_HANDLE,
    NUT_LAID_DOWN_OFFSET,
    OBSERVATION_SIZE,
    PEG_GOAL_LAYOUT,
    PEG_HEAD_FROM_GRASP,
    PEG_SUCCESS_DISTANCE,
    PEG_SUCCESS_SCALE,
    SECOND_OBJECT,
    assembly_features,
    assembly_goal_reached,
    assembly_spec,
    assembly_success,
    door_goal_reached,
    door_open_features,
    door_open_spec,
    nut_centre,
    peg_goal_reached,
    peg_head,
    peg_insert_side_features,
    peg_insert_side_spec,
    rotate,
)

MAX_PLACEMENT_TRIES = 100
"""Placements the env may reject in a row before a reset gives up (see :class:`MetaWorldTaskEnv`)."""

# --------------------------------------------------------------------------------------------
# the env


class _RejectedPlacement(Exception):
    """Raised inside a Meta-World reset that asked for a second task vector (see MetaWorldTaskEnv)."""


class MetaWorldTaskEnv(TaskEnv):
    """A Meta-World v3 env (goal observable) with wayex's sparse reward and placement control.

    Placement is Meta-World's task vector (``_last_rand_vec``, the object and goal positions that
    the env would otherwise sample at reset), frozen so that wayex chooses it at every reset.

    Some envs (reach, push, assembly, ...: 21 of 50) reject a task vector whose object and goal
    lie too close and draw another (``while |obj - goal| < d: _get_state_rand_vec()``); with the
    vector frozen that loop would never end. The env here answers the first request of each
    ``reset_model`` with wayex's placement and takes a second request as the env's rejection:
    the reset stops and wayex draws a new placement, so the accepted placements follow the env's
    own rule, whatever it is. A demo's own placement (sigma 0) was accepted when it was recorded.

    :param spec: the task's spec (``extra["env_name"]`` names the Meta-World env).
    :param features_fn: maps a 39-dim Meta-World observation to the task's features.
    :param seed: seeds Meta-World's own generator and the placement generator.
    """

    metadata = {"render_modes": []}

    def __init__(self, *, spec: TaskSpec, features_fn: Callable[[np.ndarray], np.ndarray], seed: int | None = None) -> None:
        super().__init__()
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE

        self.spec_ = spec
        self._features_fn = features_fn
        env_name = spec.extra["env_name"]
        self._mw = ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[f"{env_name}-goal-observable"](seed=seed)
        self._mw.max_path_length = spec.episode_length
        self._mw._freeze_rand_vec = True
        self._requests = 0
        self._install_placement_guard()
        box = self._mw.sawyer_observation_space
        self.observation_space = gym.spaces.Box(
            low=box.low.astype(np.float32), high=box.high.astype(np.float32), dtype=np.float32
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=self._mw.action_space.shape, dtype=np.float32)
        self._reset_space = self._mw._random_reset_space
        self._steps = 0
        self._last_obs = np.zeros(OBSERVATION_SIZE)  # float64, never handed out: the frame stack of simulator_state
        self._seed_placement(seed)

    def _install_placement_guard(self) -> None:
        mw = self._mw
        reset_model = mw.reset_model
        frozen_vector = mw._get_state_rand_vec

        def guarded_reset_model() -> np.ndarray:
            self._requests = 0
            return reset_model()

        def guarded_vector() -> np.ndarray:
            self._requests += 1
            if self._requests > 1:
                raise _RejectedPlacement
            return frozen_vector()

        mw.reset_model = guarded_reset_model
        mw._get_state_rand_vec = guarded_vector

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
        for _ in range(MAX_PLACEMENT_TRIES):
            self._mw._last_rand_vec = self.sample_placement()
            try:
                obs, _ = self._mw.reset()
                break
            except _RejectedPlacement:
                # only the demo's own placement at sigma 0 comes again on the next try
                if self.last_placement_source == "demo" and self.sigma == 0.0:
                    raise TaskError(
                        f"{self.spec_.task_id}: Meta-World rejects the placement "
                        f"{np.round(self._mw._last_rand_vec, 4).tolist()} (object and goal too close); "
                        "record the demonstration again with `wayex demo record`"
                    ) from None
        else:
            raise TaskError(f"{self.spec_.task_id}: Meta-World rejected {MAX_PLACEMENT_TRIES} placements in a row")
        self._steps = 0
        obs = np.array(obs, dtype=np.float64)  # Meta-World reuses its arrays: copy
        self._last_obs = obs
        return obs.astype(np.float32), {"features": self.features(obs), "is_success": False}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, dense, _, _, mw_info = self._mw.step(np.asarray(action, dtype=np.float32))
        self._steps += 1
        obs = np.array(obs, dtype=np.float64)
        self._last_obs = obs
        success = bool(mw_info["success"])
        info = {
            "is_success": success,
            "dense_reward": float(dense),
            "features": self.features(obs),
        }
        truncated = (not success) and self._steps >= self.spec_.episode_length
        return obs.astype(np.float32), (0.0 if success else -1.0), success, truncated, info

    def simulator_state(self) -> np.ndarray:
        """qpos, qvel, the mocap bodies' positions and quaternions (the hand's target, which the
        actions move), and the last observation's previous frame (Meta-World stacks two frames:
        the current one is computed from the rest)."""
        data = self._mw.data
        return np.concatenate([data.qpos, data.qvel, data.mocap_pos.ravel(), data.mocap_quat.ravel(), self._last_obs[FRAME_SIZE : 2 * FRAME_SIZE]])

    def restore_simulator_state(self, state: np.ndarray, *, placement: np.ndarray) -> tuple[np.ndarray, dict]:
        import mujoco

        mw, data = self._mw, self._mw.data
        sizes = (mw.model.nq, mw.model.nv, data.mocap_pos.size, data.mocap_quat.size, FRAME_SIZE)
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        if state.size != sum(sizes):
            raise ValueError(
                f"{self.spec_.task_id}: a simulator state has {sum(sizes)} entries, got {state.size}: "
                "was it recorded on another task or Meta-World version? Record the demonstration again"
            )
        qpos, qvel, mocap_pos, mocap_quat, before = np.split(state, np.cumsum(sizes)[:-1])
        # the episode's own task vector first: the goal and the success test are set from it at reset
        mw._last_rand_vec = np.asarray(placement, dtype=np.float64).copy()
        mw.reset()
        mw.set_state(qpos, qvel)
        data.mocap_pos[:] = mocap_pos.reshape(data.mocap_pos.shape)
        data.mocap_quat[:] = mocap_quat.reshape(data.mocap_quat.shape)
        mujoco.mj_forward(mw.model, data)
        mw._prev_obs = before.copy()
        # [this frame, the frame before, goal]; _get_obs keeps this frame as the next one's previous
        obs = np.array(mw._get_obs(), dtype=np.float64)
        self._last_obs = obs
        self._steps = 0
        return obs.astype(np.float32), {"features": self.features(obs), "is_success": False}

    def close(self) -> None:
        self._mw.close()
        super().close()


def _entry(spec: TaskSpec, features: Callable[[np.ndarray], np.ndarray]) -> TaskEntry:
    def make_env(*, seed: int | None = None) -> TaskEnv:
        return MetaWorldTaskEnv(spec=spec, features_fn=features, seed=seed)

    return TaskEntry(spec=spec, make_env=make_env, features=features)


def task_entries() -> dict[str, TaskEntry]:
    """The paper's Meta-World tasks."""
    return {
        "door-open": _entry(door_open_spec(), door_open_features),
        "peg-insert-side": _entry(peg_insert_side_spec(), peg_insert_side_features),
        "assembly": _entry(assembly_spec(), assembly_features),
    }


# --------------------------------------------------------------------------------------------
# metaworld/<name>


def resolve(task_id: str) -> TaskEntry | None:
    """Build ``metaworld/<env-name>`` on demand; None for ids that are not of that form.

    :param task_id: e.g. ``metaworld/reach-v3``.
    :raises TaskError: for a ``metaworld/`` id that names no Meta-World v3 env with a scripted policy.
    """
    if not task_id.startswith(PREFIX):
        return None
    env_name = task_id[len(PREFIX) :]
    names = env_names()
    if env_name not in names:
        close = [name for name in names if env_name.split("-")[0] in name][:5]
        hint = f" (did you mean {', '.join(PREFIX + n for n in close)}?)" if close and env_name else ""
        raise TaskError(
            f"unknown Meta-World task {task_id!r}{hint}; `wayex tasks --all` lists the {len(names)} "
            "metaworld/<env-name> ids (Meta-World v3 envs with a scripted policy)"
        )
    return _generic_entry(env_name)


@cache
def _generic_entry(env_name: str) -> TaskEntry:
    spec, features = generic_spec(env_name)
    return _entry(spec, features)
