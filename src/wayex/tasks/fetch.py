"""gymnasium-robotics Fetch tasks (pick-and-place, ``FetchPickAndPlace-v4``).

The flat observation is Fetch's ``observation`` (25 entries) followed by its ``desired_goal`` (3):

=========  ===============================================================
entries    meaning (Fetch's own layout)
=========  ===============================================================
0:3        gripper position (m)
3:6        object position (m): the achieved goal
6:9        object - gripper (m)
9:11       right and left finger joint displacement (m, 0 closed .. 0.05 open)
11:25      object rotation, object and gripper velocities, finger velocities
25:28      goal position (m)
=========  ===============================================================

Placement is ``(object_x, object_y, goal_x, goal_y, goal_z)``: the two things Fetch samples at
reset. A subclass of Fetch's env takes them from wayex instead of drawing them itself.
"""

from __future__ import annotations

import contextlib
import io
from functools import cache
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import GoalLayout, StoredPlacementTaskEnv, TaskEntry, TaskEnv, TaskSpec

GRIPPER = slice(0, 3)
OBJECT = slice(3, 6)
FINGERS = slice(9, 11)
FETCH_OBS_SIZE = 25
GOAL = slice(FETCH_OBS_SIZE, FETCH_OBS_SIZE + 3)
OBS_SIZE = FETCH_OBS_SIZE + 3

DISTANCE_THRESHOLD = 0.05
"""Fetch succeeds when the object is closer than this many metres to the goal (``_is_success``)."""
OBJECT_CLEARANCE = 0.1
"""Fetch never starts the object within this many metres (in x-y) of the gripper."""
GOAL_MAX_LIFT = 0.45
"""An in-the-air goal lies up to this many metres above the table surface (``_sample_goal``)."""


def fetch_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """Fetch's success test (object closer than 5 cm to the goal), vectorised over leading axes.

    >>> bool(fetch_goal_reached(np.zeros(3), np.array([0.0, 0.03, 0.03])))
    True
    """
    distance = np.linalg.norm(np.asarray(achieved) - np.asarray(desired), axis=-1)
    return distance < DISTANCE_THRESHOLD


def pick_and_place_spec() -> TaskSpec:
    """pick-and-place: grasp a block and carry it to a goal on the table or in the air."""
    return TaskSpec(
        task_id="pick-and-place",
        family="fetch",
        episode_length=50,
        feature_names=(
            "gripper_minus_object_x",
            "gripper_minus_object_y",
            "gripper_minus_object_z",
            "object_minus_goal_x",
            "object_minus_goal_y",
            "object_minus_goal_z",
            "finger_opening",
        ),
        # finger_opening is the sum of the two finger joints, in metres like the positions (0 at
        # reset, 0.1 open, 0.048 closed on the 5 cm block), so unlike door-open's unitless opening
        # it needs no down-weighting. Weights 1, 2 and 4 measured alike (docs/design.md): the
        # expert with action noise 0.3 is proximal on 0.90-1.00 of its steps, and a policy with an
        # open hand never gets past the grasp waypoint, since the object features already demand
        # that the block moves with the gripper.
        feature_scale=(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
        placement_names=("object_x", "object_y", "goal_x", "goal_y", "goal_z"),
        # at SB3's -4 the gripper's action noise shrinks to a few hundredths while the agent
        # approaches with the hand open, and it never closes on the block once there (parked at
        # the waypoint before the grasp for 40k steps); at 0 it grasps but, the fingers moving
        # relative to where they are, one noisy step of a carry opens them and drops the block
        # (seed 1, its goal in the air). At -2 it grasps and carries: seeds 0 and 1 learn, seed 2
        # at neither (docs/design.md, "pick-and-place"). Retargeted, the demo's boxes reach the
        # forward curriculum's placements, whose object - goal features lie in none of the demo's
        # own: seeds 0 and 2 with the recipe (docs/design.md, "A task's own train settings")
        train_defaults={"target_entropy": -2.0, "retarget": True},
        description="gymnasium-robotics FetchPickAndPlace-v4: pick a block up and place it at a goal (on the table or in the air)",
        goal_layout=GoalLayout(
            observation=slice(0, FETCH_OBS_SIZE), achieved_goal=OBJECT, desired_goal=GOAL, goal_reached=fetch_goal_reached
        ),
    )


def pick_and_place_features(obs: np.ndarray) -> np.ndarray:
    """gripper - object (3), object - goal (3), finger opening (1: the sum of both fingers).

    >>> obs = np.zeros(28); obs[0:3] = 1.0; obs[9:11] = 0.05; obs[25:28] = 0.5
    >>> pick_and_place_features(obs).tolist()
    [1.0, 1.0, 1.0, -0.5, -0.5, -0.5, 0.1]
    """
    obs = np.asarray(obs, dtype=np.float64)
    return np.concatenate(
        [obs[..., GRIPPER] - obs[..., OBJECT], obs[..., OBJECT] - obs[..., GOAL], obs[..., FINGERS].sum(axis=-1, keepdims=True)],
        axis=-1,
    )


@cache
def _placed_fetch_class() -> type:
    """Fetch's pick-and-place env whose reset places object and goal where wayex says.

    Built on first use so that importing wayex does not import gymnasium-robotics.
    """
    # gymnasium-robotics 1.4.2 prints a notice about its Adroit envs' rewards to stderr on import;
    # it does not concern Fetch, and would otherwise open every `wayex` command on this task
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            from gymnasium_robotics.envs.fetch.pick_and_place import MujocoFetchPickAndPlaceEnv
    except ModuleNotFoundError as error:
        raise TaskError(
            f"the pick-and-place task needs gymnasium-robotics ({error}); install it with `pip install 'wayex[fetch]'`"
        ) from None

    class PlacedFetchPickAndPlaceEnv(MujocoFetchPickAndPlaceEnv):
        """``_reset_sim`` and ``_sample_goal`` read :attr:`placement` instead of sampling."""

        placement: np.ndarray | None = None

        def _reset_sim(self) -> bool:
            super()._reset_sim()  # Fetch's reset, with its own random object position ...
            if self.placement is None:
                return True
            # ... which is then moved: the object's free joint keeps Fetch's height and orientation
            qpos = self._utils.get_joint_qpos(self.model, self.data, "object0:joint").copy()
            qpos[:2] = self.placement[:2]
            self._utils.set_joint_qpos(self.model, self.data, "object0:joint", qpos)
            self._mujoco.mj_forward(self.model, self.data)
            return True

        def _sample_goal(self) -> np.ndarray:
            if self.placement is None:
                return super()._sample_goal()
            return np.array(self.placement[2:5], dtype=np.float64)

    return PlacedFetchPickAndPlaceEnv


class FetchTaskEnv(StoredPlacementTaskEnv):
    """Fetch pick-and-place with wayex's sparse reward, a flat observation and placement control.

    Reward 0 on the step at which Fetch's own ``_is_success`` holds (the episode then terminates),
    -1 otherwise; 50 steps without success truncate. ``info["dense_reward"]`` is the reward that
    ``FetchPickAndPlaceDense-v4`` pays, ``-|object - goal|`` (what Fetch's ``compute_reward`` returns
    in its dense form; computed here, since the inner env is built with the sparse one).

    Placement ``(object_x, object_y, goal_x, goal_y, goal_z)``. Its valid range is the box Fetch
    samples from (object: gripper x-y +- ``obj_range``; goal: gripper x-y + ``target_offset`` +-
    ``target_range``, height from the table to ``GOAL_MAX_LIFT`` above it) together with Fetch's
    rule that the object starts at least ``OBJECT_CLEARANCE`` from the gripper in x-y: a placement
    that breaks it is pushed radially out to that distance. In ``uniform`` mode placements follow
    Fetch's own distribution, including its ``target_in_the_air`` rule (the goal on the table half
    the time, else lifted by U(0, 0.45)), except that a goal the object already reaches at the
    start is drawn again (about 3-4 % of Fetch's draws by a Monte-Carlo of its sampling rule; such an episode "succeeds" on its first step
    and would make a 2-state demo); in ``demo`` mode ``goal_z`` alone says where the goal is.

    :param spec: the task's spec.
    :param seed: seeds Fetch's own generator and the placement generator.
    """

    metadata = {"render_modes": []}

    def __init__(self, *, spec: TaskSpec, seed: int | None = None) -> None:
        super().__init__()
        self.spec_ = spec
        self._fetch = _placed_fetch_class()(reward_type="sparse")
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(OBS_SIZE,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        fetch = self._fetch
        gripper_xy = np.asarray(fetch.initial_gripper_xpos[:2], dtype=np.float64)
        goal_xy = gripper_xy + np.broadcast_to(np.asarray(fetch.target_offset, dtype=np.float64), (3,))[:2]
        table_z = float(fetch.height_offset)
        self._gripper_xy = gripper_xy
        self._low = np.concatenate([gripper_xy - fetch.obj_range, goal_xy - fetch.target_range, [table_z]])
        self._high = np.concatenate([gripper_xy + fetch.obj_range, goal_xy + fetch.target_range, [table_z + GOAL_MAX_LIFT]])
        self._placement = np.zeros(5)
        self._steps = 0
        self._seed_placement(seed)
        self._fetch_seed = seed

    @property
    def unwrapped_fetch(self) -> Any:
        """The gymnasium-robotics env inside (for tests and the scripted controller)."""
        return self._fetch

    def features(self, observation: np.ndarray) -> np.ndarray:
        return pick_and_place_features(observation)

    def valid_placement(self, placement: np.ndarray) -> np.ndarray:
        """The nearest placement Fetch could have drawn: clipped to the box, object off the gripper.

        :param placement: a placement vector (5,).
        """
        placement = np.clip(np.asarray(placement, dtype=np.float64), self._low, self._high)
        offset = placement[:2] - self._gripper_xy
        distance = float(np.linalg.norm(offset))
        if distance < OBJECT_CLEARANCE:
            # radially out from the gripper; inside the box because the clearance (0.1) < obj_range (0.15)
            direction = offset / distance if distance > 1e-12 else np.array([1.0, 0.0])
            placement[:2] = self._gripper_xy + OBJECT_CLEARANCE * direction
        return placement

    def sample_placement(self) -> np.ndarray:
        if self.placement_mode == "demo" or self._next_placement is not None:
            return self.valid_placement(super().sample_placement())
        self.last_placement_source = "uniform"
        rng = self._placement_rng
        while True:  # Fetch's rejection rule for the object's start
            object_xy = rng.uniform(self._low[:2], self._high[:2])
            if np.linalg.norm(object_xy - self._gripper_xy) >= OBJECT_CLEARANCE:
                break
        while True:  # ours: a goal the object already reaches at the start is no task (2-state demos)
            goal_xy = rng.uniform(self._low[2:4], self._high[2:4])
            lift = rng.uniform(0.0, GOAL_MAX_LIFT) if rng.uniform() < 0.5 else 0.0
            placement = np.concatenate([object_xy, goal_xy, [self._low[4] + lift]])
            start = np.append(object_xy, self._low[4])
            if not fetch_goal_reached(start, placement[2:5]):
                return placement

    def simulator_state(self) -> np.ndarray:
        """qpos, qvel and the gripper's mocap position and quaternion (the target the actions move);
        with the goal, which the placement sets, Fetch's observation is a function of them."""
        data = self._fetch.data
        return np.concatenate([data.qpos, data.qvel, data.mocap_pos.ravel(), data.mocap_quat.ravel()])

    def restore_simulator_state(self, state: np.ndarray, *, placement: np.ndarray) -> tuple[np.ndarray, dict]:
        fetch, data = self._fetch, self._fetch.data
        sizes = (fetch.model.nq, fetch.model.nv, data.mocap_pos.size, data.mocap_quat.size)
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        if state.size != sum(sizes):
            raise ValueError(
                f"{self.spec_.task_id}: a simulator state has {sum(sizes)} entries, got {state.size}: "
                "was it recorded on another task or gymnasium-robotics version? Record the demonstration again"
            )
        qpos, qvel, mocap_pos, mocap_quat = np.split(state, np.cumsum(sizes)[:-1])
        # the episode's placement (its goal too), without a draw from the placement generator
        self._placement = np.asarray(placement, dtype=np.float64).copy()
        fetch.placement = self._placement
        fetch.reset(seed=None)
        data.qpos[:], data.qvel[:] = qpos, qvel
        data.mocap_pos[:] = mocap_pos.reshape(data.mocap_pos.shape)
        data.mocap_quat[:] = mocap_quat.reshape(data.mocap_quat.shape)
        fetch._mujoco.mj_forward(fetch.model, data)
        self._steps = 0
        obs = self._flat(fetch._get_obs())
        success = bool(fetch_goal_reached(obs[OBJECT], obs[GOAL]))
        return obs.astype(np.float32), {"features": self.features(obs), "is_success": success}

    def _flat(self, fetch_obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([fetch_obs["observation"], fetch_obs["desired_goal"]]).astype(np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._seed_placement(seed)
        self._placement = self.sample_placement()
        self._fetch.placement = self._placement
        # Fetch's generator only feeds the draws the placement overrides; seed it once, for repeatability
        fetch_seed, self._fetch_seed = (seed if seed is not None else self._fetch_seed), None
        fetch_obs, _ = self._fetch.reset(seed=fetch_seed)
        self._steps = 0
        obs = self._flat(fetch_obs)
        success = bool(fetch_goal_reached(obs[OBJECT], obs[GOAL]))
        return obs.astype(np.float32), {"features": self.features(obs), "is_success": success}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        fetch_obs, _, _, _, fetch_info = self._fetch.step(np.asarray(action, dtype=np.float32))
        self._steps += 1
        obs = self._flat(fetch_obs)
        success = bool(fetch_info["is_success"])
        info = {
            "is_success": success,
            "dense_reward": -float(np.linalg.norm(fetch_obs["achieved_goal"] - fetch_obs["desired_goal"])),
            "features": self.features(obs),
        }
        truncated = (not success) and self._steps >= self.spec_.episode_length
        return obs.astype(np.float32), (0.0 if success else -1.0), success, truncated, info

    def close(self) -> None:
        self._fetch.close()
        super().close()


def _entry(spec: TaskSpec) -> TaskEntry:
    def make_env(*, seed: int | None = None) -> TaskEnv:
        return FetchTaskEnv(spec=spec, seed=seed)

    return TaskEntry(spec=spec, make_env=make_env, features=pick_and_place_features)


def task_entries() -> dict[str, TaskEntry]:
    """The paper's Fetch task."""
    return {"pick-and-place": _entry(pick_and_place_spec())}
