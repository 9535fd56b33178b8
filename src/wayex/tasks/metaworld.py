"""Meta-World v3 tasks: the paper's door-open, peg-insert-side and assembly, and ``metaworld/<name>``.

Every Meta-World v3 env observes 39 numbers (``SawyerXYZEnv._get_obs``, goal observable):

====== =====================================================================================
0:3    hand (end-effector) position
3      gripper opening: finger distance / 0.1 m, clipped to [0, 1]
4:7    object 1 position (what the env's ``_get_pos_objects`` reports: a site on the object)
7:11   object 1 orientation (a quaternion; the order is the env's: MuJoCo's w-x-y-z or scipy's x-y-z-w)
11:18  object 2 position and quaternion, zeros where the env has one object
18:36  the same 18 entries one step earlier
36:39  goal position
====== =====================================================================================

The paper's three Meta-World tasks read what each env puts there from its source
(``metaworld/envs/sawyer_*_v3.py``) and compare the quantity its ``evaluate_state`` tests.
``metaworld/<name>`` derives the same relative form from the layout alone (see :func:`resolve`).

Episodes last 150 steps, the paper's l_max (§IV-A), not Meta-World's ``max_path_length`` of 500.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import GoalLayout, TaskEntry, TaskEnv, TaskSpec

HAND = slice(0, 3)
GRIPPER = 3
FIRST_OBJECT = slice(4, 7)
FIRST_QUAT = slice(7, 11)
SECOND_OBJECT = slice(11, 14)
GOAL = slice(36, 39)
OBSERVATION_SIZE = 39
FRAME_SIZE = 18
"""Entries of one frame of a Meta-World observation (hand, gripper, objects); it holds two, then the goal."""
ACTION_SIZE = 4
"""Meta-World's action: hand displacement (3) and grip effort (1), each in [-1, 1]."""
EPISODE_LENGTH = 150
"""The paper's episode length for Meta-World (Meta-World's own ``max_path_length`` is 500)."""
PREFIX = "metaworld/"
MAX_PLACEMENT_TRIES = 100
"""Placements the env may reject in a row before a reset gives up (see :class:`MetaWorldTaskEnv`)."""


def rotate(quat_wxyz: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Rotate ``vector`` by unit quaternions (w, x, y, z), vectorised over leading axes.

    >>> q = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])  # 90 degrees about z
    >>> np.round(rotate(q, np.array([1.0, 0.0, 0.0])), 6).tolist()
    [0.0, 1.0, 0.0]
    """
    q = np.asarray(quat_wxyz, dtype=np.float64)
    v = np.broadcast_to(np.asarray(vector, dtype=np.float64), q.shape[:-1] + (3,))
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _relative(obs: np.ndarray, first: np.ndarray) -> np.ndarray:
    """hand - object (3), object - goal (3), gripper opening (1) for a given object point."""
    return np.concatenate([obs[..., HAND] - first, first - obs[..., GOAL], obs[..., GRIPPER : GRIPPER + 1]], axis=-1)


def _names(hand_to: str, to_goal: str) -> tuple[str, ...]:
    return (
        *(f"hand_minus_{hand_to}_{axis}" for axis in "xyz"),
        *(f"{to_goal}_minus_goal_{axis}" for axis in "xyz"),
        "gripper_opening",
    )


# --------------------------------------------------------------------------------------------
# door-open

DOOR_SUCCESS_X = 0.08
"""door-open-v3 succeeds when the handle is within this many metres of the goal in x (``evaluate_state``)."""


def door_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """door-open-v3's success test on a handle position and a goal, vectorised over leading axes.

    >>> door_goal_reached(np.array([[0.0, 0, 0], [0.1, 0, 0]]), np.zeros(3)).tolist()
    [True, False]
    """
    return np.abs(np.asarray(achieved)[..., 0] - np.asarray(desired)[..., 0]) <= DOOR_SUCCESS_X


DOOR_GOAL_LAYOUT = GoalLayout(
    observation=slice(0, 36), achieved_goal=FIRST_OBJECT, desired_goal=GOAL, goal_reached=door_goal_reached
)


def door_open_spec() -> TaskSpec:
    """door-open: grasp the handle and swing the door until the handle is within 8 cm (in x) of the goal."""
    return TaskSpec(
        task_id="door-open",
        family="metaworld",
        episode_length=EPISODE_LENGTH,
        feature_names=("hand_minus_handle_x", "hand_minus_handle_y", "hand_minus_handle_z",
                       "handle_minus_goal_x", "handle_minus_goal_y", "handle_minus_goal_z", "gripper_opening"),
        # The gripper opening spans 0.3-1.0 (unitless) against centimetre-scale positions, and the
        # door opens whatever the fingers do: at weight 0.1 the scripted policy itself, run with an
        # open gripper, succeeds yet is proximal on 7 % of its steps; at 0.02, 67 % (docs/design.md).
        feature_scale=(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.02),
        placement_names=("door_x", "door_y", "door_z"),
        description="Meta-World v3 door-open-v3: open a door with a revolving joint",
        # Meta-World's observation: hand, gripper, object pose(s) and the previous frame (0:36), goal (36:39)
        goal_layout=DOOR_GOAL_LAYOUT,
        extra={"env_name": "door-open-v3", "observation_size": OBSERVATION_SIZE, "action_size": ACTION_SIZE},
    )


def door_open_features(obs: np.ndarray) -> np.ndarray:
    """hand - handle (3), handle - goal (3), gripper opening (1)."""
    obs = np.asarray(obs, dtype=np.float64)
    return _relative(obs, obs[..., FIRST_OBJECT])


# --------------------------------------------------------------------------------------------
# peg-insert-side

PEG_HEAD_FROM_GRASP = np.array([-0.13, 0.0, -0.01])
"""The peg's head (site ``pegHead``, body frame (-0.1, 0, 0)) seen from the grasp point that the
observation reports (site ``pegGrasp``, (0.03, 0, 0.01)), in the peg's frame."""
PEG_SUCCESS_SCALE = np.array([1.0, 2.0, 2.0])
PEG_SUCCESS_DISTANCE = 0.07
"""peg-insert-side-v3 succeeds when ``|(head - goal) * (1, 2, 2)| <= 0.07`` (``evaluate_state``)."""


def peg_head(obs: np.ndarray) -> np.ndarray:
    """The peg head's position from the grasp point (obs 4:7) and the peg's orientation (obs 7:11).

    peg-insert-side reports the orientation in scipy's order (x, y, z, w), from the site's matrix.
    """
    obs = np.asarray(obs, dtype=np.float64)
    quat_wxyz = np.roll(obs[..., FIRST_QUAT], 1, axis=-1)
    return obs[..., FIRST_OBJECT] + rotate(quat_wxyz, PEG_HEAD_FROM_GRASP)


def peg_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """peg-insert-side-v3's success test on the peg's grasp point and the goal, vectorised.

    The env tests the peg's head; the head lies at a fixed offset from the grasp point because
    the peg never turns (its body has a rotational inertia of 1e5 kg m^2: over scripted and
    random episodes the offset stays (-0.13, 0, -0.01) to 1e-15 m, tests/tasks/test_metaworld.py).

    >>> goal = np.array([-0.3, 0.6, 0.13])
    >>> peg_goal_reached(np.array([[-0.17, 0.6, 0.14], [-0.17, 0.64, 0.14]]), goal).tolist()
    [True, False]
    """
    head = np.asarray(achieved, dtype=np.float64) + PEG_HEAD_FROM_GRASP
    return np.linalg.norm((head - np.asarray(desired)) * PEG_SUCCESS_SCALE, axis=-1) <= PEG_SUCCESS_DISTANCE


PEG_GOAL_LAYOUT = GoalLayout(
    observation=slice(0, 36), achieved_goal=FIRST_OBJECT, desired_goal=GOAL, goal_reached=peg_goal_reached
)


def peg_insert_side_features(obs: np.ndarray) -> np.ndarray:
    """hand - peg grasp point (3), peg head - hole (3), gripper opening (1)."""
    obs = np.asarray(obs, dtype=np.float64)
    grasp = obs[..., FIRST_OBJECT]
    return np.concatenate(
        [obs[..., HAND] - grasp, peg_head(obs) - obs[..., GOAL], obs[..., GRIPPER : GRIPPER + 1]], axis=-1
    )


def peg_insert_side_spec() -> TaskSpec:
    """peg-insert-side: pick a peg up and push its head sideways into the hole of a box."""
    return TaskSpec(
        task_id="peg-insert-side",
        family="metaworld",
        episode_length=EPISODE_LENGTH,
        feature_names=("hand_minus_peg_x", "hand_minus_peg_y", "hand_minus_peg_z",
                       "peg_head_minus_goal_x", "peg_head_minus_goal_y", "peg_head_minus_goal_z", "gripper_opening"),
        # head - goal: the env's success test weighs y and z twice (the hole is a slot in the y-z
        # plane that the peg enters along x), so the features do too. The gripper opening: 1.0
        # open, 0.30 closed on the peg; unlike door-open the grasp is the task (a peg pushed with
        # open fingers stays on the table). Measured with WaypointRewarder.score against the demo
        # of seed 0 (default thresholds), 6 roll-outs each: the expert with action noise 0.1 / 0.3
        # is proximal on 0.99 / 0.85 of its steps at every weight from 0.02 to 2; the expert with
        # its fingers held open (it never lifts the peg) is proximal on 1.00 of its steps up to
        # weight 0.2 (reaching waypoint 41-47 of 103, the demo's lift), on 0.27-0.28 at 0.5-2
        # (waypoint 35-37, where the demo closes). 1.0: the smallest weight past that step.
        feature_scale=(1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 1.0),
        placement_names=("peg_x", "peg_y", "peg_z", "box_x", "box_y", "box_z"),
        # measured (docs/design.md, "A task's own train settings"): the library's settings never
        # succeeded (seeds 0-2, 100-150k steps; fourteen variations to 130k): the policy grasps and
        # does not lift. Half the episodes from later demo states carry it past the lift; with
        # rs-lift's window and progress term (the window scaled to the demo's length), the target
        # 0 and the curriculum moving back at a 0.1 success rate, seed 2 succeeded from 385k and
        # averaged 0.24 at the demo's start/goal over 545-820k (0.37 over 795-820k), its best
        # policy 26 of 50. A long budget, so the fast update (the same losses, less wall time).
        train_defaults={"target_entropy": 0.0, "near_window": 13, "inside_progress": 1.0, "demo_starts": 0.5,
                        "demo_start_min_success": 0.1, "fast_update": True, "steps": 800_000},
        description="Meta-World v3 peg-insert-side-v3: grasp a peg and insert it sideways into a hole",
        goal_layout=PEG_GOAL_LAYOUT,
        extra={"env_name": "peg-insert-side-v3", "observation_size": OBSERVATION_SIZE, "action_size": ACTION_SIZE},
    )


# --------------------------------------------------------------------------------------------
# assembly

NUT_CENTRE_FROM_HANDLE = np.array([0.0, 0.13, 0.0])
"""The nut's centre (site ``RoundNut``, the body origin) seen from the handle site that the
observation reports (``RoundNut-8``, body frame (0, -0.13, 0)), in the nut's frame."""
NUT_LAID_DOWN_OFFSET = np.array([-0.13, 0.0, 0.0])
"""The same offset in the world frame with the wrench laid down (quaternion (0.707, 0, 0, 0.707),
a quarter turn about z: how it starts, and what the env's dense reward keeps it near)."""
ASSEMBLY_SUCCESS_RADIUS = 0.02
"""assembly-v3 succeeds when the nut's centre is within 2 cm of the peg in x-y and below its top."""


def nut_centre(obs: np.ndarray) -> np.ndarray:
    """The nut's centre from the handle site (obs 4:7) and the nut's orientation (obs 7:11).

    assembly reports the orientation in MuJoCo's order (w, x, y, z), the body's ``xquat``.
    """
    obs = np.asarray(obs, dtype=np.float64)
    return obs[..., FIRST_OBJECT] + rotate(obs[..., FIRST_QUAT], NUT_CENTRE_FROM_HANDLE)


def assembly_success(centre: np.ndarray, peg_top: np.ndarray) -> np.ndarray:
    """assembly-v3's own test (``_reward_pos``): aligned in x-y within 2 cm and hooked below the top."""
    error = np.asarray(peg_top, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    return (np.linalg.norm(error[..., :2], axis=-1) < ASSEMBLY_SUCCESS_RADIUS) & (error[..., 2] > 0.0)


def assembly_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """assembly-v3's success test on the handle site and the peg's top, vectorised (for HER).

    The goal view carries positions only, so the nut's centre is taken at the laid-down
    orientation; the wrench tilts a few degrees in the gripper (centre off by up to 6 mm in y on
    scripted episodes), so this agrees with the env's test except within that margin of the 2 cm
    circle (agreement measured in tests/tasks/test_metaworld.py).

    >>> assembly_goal_reached(np.array([[0.13, 0.8, 0.05], [0.13, 0.8, 0.15]]), np.array([0.0, 0.8, 0.1])).tolist()
    [True, False]
    """
    return assembly_success(np.asarray(achieved, dtype=np.float64) + NUT_LAID_DOWN_OFFSET, desired)


ASSEMBLY_GOAL_LAYOUT = GoalLayout(
    observation=slice(0, 36), achieved_goal=FIRST_OBJECT, desired_goal=GOAL, goal_reached=assembly_goal_reached
)


def assembly_features(obs: np.ndarray) -> np.ndarray:
    """hand - wrench handle (3), nut centre - peg top (3), gripper opening (1)."""
    obs = np.asarray(obs, dtype=np.float64)
    handle = obs[..., FIRST_OBJECT]
    return np.concatenate(
        [obs[..., HAND] - handle, nut_centre(obs) - obs[..., GOAL], obs[..., GRIPPER : GRIPPER + 1]], axis=-1
    )


def assembly_spec() -> TaskSpec:
    """assembly: pick the wrench up by its handle and drop its nut over the peg."""
    return TaskSpec(
        task_id="assembly",
        family="metaworld",
        episode_length=EPISODE_LENGTH,
        feature_names=("hand_minus_handle_x", "hand_minus_handle_y", "hand_minus_handle_z",
                       "nut_minus_goal_x", "nut_minus_goal_y", "nut_minus_goal_z", "gripper_opening"),
        # The gripper opening: 1.0 open, 0.48 closed on the handle; the wrench is carried in the
        # fingers. Measured as for peg-insert-side (demo of seed 0, 6 roll-outs each): the expert
        # with action noise 0.1 is proximal on 0.97 of its steps at every weight, with noise 0.3
        # on 0.96 up to weight 0.2 and 0.78-0.80 from 0.5 to 2; the expert with open fingers (it
        # never lifts the wrench) on 0.99-1.00 up to 0.5, 0.46-0.50 at 1 and 0.19-0.25 at 2.
        # 2.0 leaves that dead end mostly unrewarded for the same cost to the expert as 0.5.
        feature_scale=(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0),
        placement_names=("wrench_x", "wrench_y", "wrench_z", "peg_x", "peg_y", "peg_z"),
        # measured (docs/design.md, "Episodes from later demo states"): no run without demo starts ever succeeded
        # (100-150k steps, fourteen variations); with half the episodes from later demo states,
        # seed 0 reached 1.0 at 135k and seed 1 0.7 at 70k at the demo's start/goal
        train_defaults={"demo_starts": 0.5, "steps": 150_000},
        description="Meta-World v3 assembly-v3: pick up a wrench and put its nut over a peg",
        goal_layout=ASSEMBLY_GOAL_LAYOUT,
        extra={"env_name": "assembly-v3", "observation_size": OBSERVATION_SIZE, "action_size": ACTION_SIZE},
    )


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
                if self.placement_mode == "demo" and self.sigma == 0.0:  # drawing again gives the same one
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
    return _relative(obs, obs[..., FIRST_OBJECT])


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
    names = _names("object", "object")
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
