"""robosuite 1.5 tasks on a Panda arm: ``rs-lift`` (robosuite ``Lift``) and ``rs-door`` (``Door``).

Both run robosuite's default Panda controller (``OSC_POSE``: a 7-dim action of end-effector
position delta, orientation delta as axis-angle and gripper, each in [-1, 1]) at 20 Hz, without a
renderer or cameras, and with ``hard_reset=False``: a reset then restores the simulator state
instead of rebuilding the MuJoCo model (a few ms against about a second here:
``benchmarks/env_speed.py``, docs/results/env_speed.json).

The flat observation is robosuite's low-dimensional state in a fixed order: the robot's
proprioception (:data:`PROPRIO_KEYS`, 43 entries), the object state (:data:`LIFT_OBJECT_KEYS` or
:data:`DOOR_OBJECT_KEYS`) and, last, the task's goal as one number (the height the cube must
exceed; the hinge angle the door must exceed), which robosuite keeps as a constant of the env
and wayex shows so that HER has a goal to relabel. Neither task's goal moves: knowledge
expansion perturbs the object's placement only.

robosuite's ``GymWrapper`` reports the horizon as a termination; here robosuite runs with
``ignore_done=True`` and the env truncates at 50 steps itself (the paper's episode length).
robosuite logs warnings at import about optional parts wayex does not use (``robosuite_models``,
the mink IK controller of the GR1 humanoid, a private macro file); :func:`import_robosuite`
filters exactly those lines and leaves every other robosuite message alone.

The observation layout, features, success tests and task specs live in
:mod:`wayex.tasks.robosuite_specs` (re-exported here); this module holds the env.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from functools import cache
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import StoredPlacementTaskEnv, TaskEntry, TaskEnv, TaskSpec
from wayex.tasks.robosuite_specs import (  # noqa: F401  (re-exported)
    CUBE,
    CUBE_QUAT,
    DOOR_GOAL,
    DOOR_LAYOUT,
    DOOR_OBJECT_KEYS,
    DOOR_OPEN_ANGLE,
    DOOR_RANGES,
    EEF,
    EEF_QUAT,
    EPISODE_LENGTH,
    FINGERS,
    HANDLE,
    HINGE,
    HINGE_TO_HANDLE,
    LIFT_GOAL,
    LIFT_HEIGHT,
    LIFT_LAYOUT,
    LIFT_OBJECT_KEYS,
    LIFT_RANGES,
    PROPRIO_KEYS,
    TABLE_TOP_Z,
    cube_yaw,
    door_features,
    door_goal_reached,
    gripper_opening,
    hand_tilt,
    hand_to_cube_yaw,
    lift_features,
    lift_goal_reached,
    observation_layout,
    quarter_turn_offset,
    rotation_matrix,
    rs_door_spec,
    rs_lift_spec,
    yaw_of,
)

_IMPORT_NOISE = (
    "No private macro file found",
    "It is recommended to use a private macro file",
    "To setup, run:",
    "Could not import robosuite_models",
    "Could not load the mink-based whole-body IK",
    "Loading controller configuration from",
)


PANDA_FINGERS = 2
"""Entries of the Panda gripper's integrated command, one per finger (part of a simulator state)."""


class _ImportNoiseFilter(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        return not any(message.startswith(noise) for noise in _IMPORT_NOISE)


@cache
def import_robosuite() -> Any:
    """Import robosuite with its import-time warnings about parts wayex does not use filtered out.

    The filter sits on robosuite's own logger (``robosuite_logs``), so it drops those lines only.

    :raises TaskError: if robosuite is not installed.
    """
    logging.getLogger("robosuite_logs").addFilter(_ImportNoiseFilter())
    try:
        import robosuite
    except ModuleNotFoundError as error:
        raise TaskError(f"the robosuite tasks need robosuite ({error}); install it with `pip install 'wayex[robosuite]'` (robosuite 1.5.1 and h5py)") from None
    return robosuite


@cache
def _sampler_class() -> type:
    import_robosuite()
    from robosuite.utils.placement_samplers import UniformRandomSampler

    class PlacementSampler(UniformRandomSampler):
        """robosuite's uniform sampler with its draws replaced by wayex's placement vector.

        robosuite's samplers draw from the global ``np.random``; wayex draws the placement with
        the task env's seeded generator and hands it over here before each reset.
        """

        placement: np.ndarray = np.zeros(3)

        def _sample_x(self, object_horizontal_radius: float) -> float:
            return float(self.placement[0])

        def _sample_y(self, object_horizontal_radius: float) -> float:
            return float(self.placement[1])

        def _sample_quat(self) -> np.ndarray:
            yaw = float(self.placement[2])
            return np.array([np.cos(yaw / 2.0), 0.0, 0.0, np.sin(yaw / 2.0)])

    return PlacementSampler


class RobosuiteTaskEnv(StoredPlacementTaskEnv):
    """A robosuite Panda env with wayex's sparse reward, a flat observation and placement control.

    Reward 0 at robosuite's own ``_check_success()`` (the episode then terminates), -1 otherwise;
    ``info["dense_reward"]`` is robosuite's shaped reward (``reward_shaping=True``). Placement is
    the object's x, y and yaw, handed to robosuite's placement initializer, relative to robosuite's
    reference point and within robosuite's own ranges (:data:`LIFT_RANGES`, :data:`DOOR_RANGES`).
    The robot always starts at robosuite's initial joint configuration (no initialization
    noise), and the cube's size, which robosuite draws once per env from 2.0-2.2 cm, is drawn with
    a fixed seed: the placement vector is then all that varies between episodes.

    :param spec: the task's spec (``extra`` names the robosuite env, its observation keys, goal
        and placement ranges).
    :param features_fn: flat observation -> the task's features.
    :param seed: seeds the placement generator.
    """

    metadata = {"render_modes": []}

    def __init__(self, *, spec: TaskSpec, features_fn: Callable[[np.ndarray], np.ndarray], seed: int | None = None) -> None:
        super().__init__()
        suite = import_robosuite()
        self.spec_ = spec
        self._features_fn = features_fn
        ranges = np.array(spec.extra["ranges"], dtype=np.float64)
        self._low, self._high = ranges[:, 0].copy(), ranges[:, 1].copy()
        name = spec.extra["env_name"]
        self._sampler = _sampler_class()(
            name="WayexSampler",
            x_range=tuple(ranges[0]),
            y_range=tuple(ranges[1]),
            rotation=tuple(ranges[2]),
            rotation_axis="z",
            ensure_object_boundary_in_range=False,
            ensure_valid_placement=True,
            reference_pos=(0.0, 0.0, TABLE_TOP_Z) if name == "Lift" else (-0.2, -0.35, 0.8),
            z_offset=0.01 if name == "Lift" else 0.0,
        )
        self._sampler.placement = (self._low + self._high) / 2.0
        options: dict[str, Any] = {"use_latch": False} if name == "Door" else {}
        state = np.random.get_state()  # robosuite sizes Lift's cube with the global generator
        np.random.seed(0)
        try:
            self._rs = suite.make(
                name,
                robots="Panda",
                controller_configs=suite.load_composite_controller_config(robot="Panda"),
                initialization_noise=None,
                has_renderer=False,
                has_offscreen_renderer=False,
                use_camera_obs=False,
                use_object_obs=True,
                reward_shaping=True,
                placement_initializer=self._sampler,
                control_freq=20,
                horizon=spec.episode_length,
                ignore_done=True,
                hard_reset=False,
                **options,
            )
        finally:
            np.random.set_state(state)
        self._keys = (*PROPRIO_KEYS, *spec.extra["object_keys"])
        self._goal = np.array([LIFT_HEIGHT if name == "Lift" else DOOR_OPEN_ANGLE])
        low, high = self._rs.action_spec
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=low.shape, dtype=np.float32)
        size = sum(n for _, n in self._keys) + 1
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self._placement = self._sampler.placement.copy()
        self._steps = 0
        self._seed_placement(seed)

    @property
    def unwrapped_robosuite(self) -> Any:
        """The robosuite env inside (for tests)."""
        return self._rs

    def features(self, observation: np.ndarray) -> np.ndarray:
        return self._features_fn(np.asarray(observation, dtype=np.float64))

    def _flatten(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        parts = []
        for key, size in self._keys:
            value = np.atleast_1d(np.asarray(obs[key], dtype=np.float64))
            if value.shape != (size,):
                raise TaskError(f"{self.spec_.task_id}: robosuite's {key!r} has shape {value.shape}, wayex expects ({size},); use robosuite 1.5.1")
            parts.append(value)
        parts.append(self._goal)
        return np.concatenate(parts)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._seed_placement(seed)
        self._placement = self.sample_placement()
        self._sampler.placement = self._placement
        obs = self._flatten(self._rs.reset())
        self._steps = 0
        return obs.astype(np.float32), {"features": self.features(obs), "is_success": False}

    def _grippers(self) -> list[Any]:
        return [gripper for robot in self._rs.robots for _, gripper in sorted(robot.gripper.items())]

    def simulator_state(self) -> np.ndarray:
        """robosuite's flattened MuJoCo state (time, qpos, qvel), then each gripper's integrated
        command (the Panda gripper moves its command by a fixed speed towards the action's sign at
        every step, so the command is state). OSC's goal keeps none: it is set anew from the pose reached."""
        # one command per finger (it starts as one zero for both, before the first step)
        commands = [np.broadcast_to(np.ravel(gripper.current_action), (PANDA_FINGERS,)) for gripper in self._grippers()]
        return np.concatenate([np.asarray(self._rs.sim.get_state().flatten(), dtype=np.float64), *commands])

    def restore_simulator_state(self, state: np.ndarray, *, placement: np.ndarray) -> tuple[np.ndarray, dict]:
        sim = self._rs.sim
        size = self.simulator_state().size
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        if state.size != size:
            raise ValueError(
                f"{self.spec_.task_id}: a simulator state has {size} entries, got {state.size}: "
                "was it recorded on another task or robosuite version? Record the demonstration again"
            )
        # the episode's placement, without a draw from the placement generator
        self._placement = np.asarray(placement, dtype=np.float64).copy()
        self._sampler.placement = self._placement
        self._rs.reset()
        grippers = self._grippers()
        flat_size = size - PANDA_FINGERS * len(grippers)
        sim.set_state_from_flattened(state[:flat_size])
        for index, gripper in enumerate(grippers):
            start = flat_size + PANDA_FINGERS * index
            gripper.current_action = state[start : start + PANDA_FINGERS].copy()
        sim.forward()
        for robot in self._rs.robots:
            controllers = robot.composite_controller
            for part in controllers.part_controllers.values():
                part.update(force=True)  # each controller caches the pose it reads: read the restored one
            controllers.reset()  # OSC's goal and the gripper's from the restored pose
        # A forced read advances each observable's sampling clock by a model step: put the clocks
        # back as the reset left them (the phase every policy step returns to), or later steps
        # would sample their observations at another substep than the demo's did.
        observables = list(self._rs._observables.values())
        clocks = [(o._time_since_last_sample, o._sampled, o._current_delay) for o in observables]
        obs = self._flatten(self._rs._get_observations(force_update=True))
        for observable, (since, sampled, delay) in zip(observables, clocks):
            observable._time_since_last_sample, observable._sampled, observable._current_delay = since, sampled, delay
        self._steps = 0
        return obs.astype(np.float32), {"features": self.features(obs), "is_success": bool(self._rs._check_success())}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        raw, dense, _, _ = self._rs.step(action)
        self._steps += 1
        obs = self._flatten(raw)
        success = bool(self._rs._check_success())
        info = {"is_success": success, "dense_reward": float(dense), "features": self.features(obs)}
        truncated = (not success) and self._steps >= self.spec_.episode_length
        return obs.astype(np.float32), (0.0 if success else -1.0), success, truncated, info

    def close(self) -> None:
        self._rs.close()
        super().close()


def _entry(spec: TaskSpec, features: Callable[[np.ndarray], np.ndarray]) -> TaskEntry:
    def make_env(*, seed: int | None = None) -> TaskEnv:
        return RobosuiteTaskEnv(spec=spec, features_fn=features, seed=seed)

    return TaskEntry(spec=spec, make_env=make_env, features=features)


def task_entries() -> dict[str, TaskEntry]:
    """The paper's robosuite tasks (built without importing robosuite)."""
    return {"rs-door": _entry(rs_door_spec(), door_features), "rs-lift": _entry(rs_lift_spec(), lift_features)}
