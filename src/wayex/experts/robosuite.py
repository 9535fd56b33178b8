"""Scripted controllers of wayex's own for the robosuite tasks (robosuite ships none).

Each is a small state machine over the flat observation: proportional control of the end
effector's position (and its yaw), the gripper fully open or closed, and a phase that advances when
the hand is where the phase wants it. Over 50 random placements (``uniform``, seeds 0-49) both
succeed in 50 of 50 episodes, rs-lift in 27-39 of its 50 steps, rs-door in 35-39.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import TaskEnv
from wayex.tasks.robosuite import (
    CUBE, CUBE_QUAT, EEF, EEF_QUAT, HANDLE, gripper_opening, import_robosuite,
    quarter_turn_offset, yaw_of,
)

SOURCE = "wayex-scripted-robosuite"

POSITION_GAIN = 40.0
"""Action per metre of position error. The OSC controller moves the target by 5 cm per unit of
action and lags behind it under contact and gravity; a high gain with the action clipped to
[-1, 1] keeps the steady-state error to millimetres (at 10 the hand stalled 2 cm short)."""
ROTATION_GAIN = 4.0
"""Action per radian of orientation error (the controller turns at most 0.5 rad per unit)."""
OPEN, CLOSE = -1.0, 1.0


class _Controller:
    """Shared parts: the phase, and the action that drives the hand to a point at a fixed orientation."""

    def __init__(self) -> None:
        self._transform = import_robosuite().utils.transform_utils
        self.reset()

    def reset(self) -> None:
        """Start a new episode: first phase, orientation chosen at the first observation."""
        self.phase = 0
        self._phase_steps = 0
        self._anchor: np.ndarray | None = None
        self._target_rotation: np.ndarray | None = None
        self._last_opening = np.inf

    def _advance(self, obs: np.ndarray) -> None:
        self.phase += 1
        self._phase_steps = 0
        self._anchor = np.array(obs[EEF], dtype=np.float64)

    def _rotation_error(self, obs: np.ndarray) -> np.ndarray:
        T = self._transform
        current = T.quat2mat(np.asarray(obs[EEF_QUAT], dtype=np.float64))
        return T.quat2axisangle(T.mat2quat(self._target_rotation @ current.T))

    def _action(self, obs: np.ndarray, target: np.ndarray, grip: float) -> np.ndarray:
        action = np.zeros(7)
        action[:3] = np.clip(POSITION_GAIN * (target - obs[EEF]), -1.0, 1.0)
        action[3:6] = np.clip(ROTATION_GAIN * self._rotation_error(obs), -1.0, 1.0)
        action[6] = grip
        return action.astype(np.float32)

    def _turned(self, obs: np.ndarray, yaw: float) -> np.ndarray:
        """The initial hand orientation turned by ``yaw`` about the world's vertical."""
        T = self._transform
        return T.rotation_matrix(yaw, [0.0, 0.0, 1.0])[:3, :3] @ T.quat2mat(np.asarray(obs[EEF_QUAT], dtype=np.float64))


class LiftController(_Controller):
    """Above the cube with the fingers square to its faces, down, close, lift.

    The fingers close along the world y axis at the start; the hand turns by the cube's yaw
    reduced to [-45, 45] degrees, the smallest turn that squares them to a pair of faces.
    """

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if self._target_rotation is None:
            yaw = quarter_turn_offset(yaw_of(obs[CUBE_QUAT]) - np.pi / 2.0)
            self._target_rotation = self._turned(obs, yaw)
        cube, eef = obs[CUBE], obs[EEF]
        self._phase_steps += 1
        if self.phase == 0:  # above the cube, fingers open and square to its faces
            target = cube + np.array([0.0, 0.0, 0.06])
            # a finger that comes down 1-2 cm off centre lands on the cube's top and tips it
            error = target - eef
            if np.linalg.norm(error[:2]) < 0.008 and abs(error[2]) < 0.02 and np.linalg.norm(self._rotation_error(obs)) < 0.1:
                self._advance(obs)
            return self._action(obs, target, OPEN)
        if self.phase == 1:  # down around it
            target = cube + np.array([0.0, 0.0, -0.005])
            if np.linalg.norm(target - eef) < 0.01:
                self._advance(obs)
            return self._action(obs, target, OPEN)
        if self.phase == 2:  # close until the fingers stop on the cube (4-8 steps)
            opening = float(gripper_opening(obs)[0])
            if self._phase_steps >= 8 or (self._phase_steps >= 4 and self._last_opening - opening < 0.001):
                self._advance(obs)
            self._last_opening = opening
            return self._action(obs, cube, CLOSE)
        assert self._anchor is not None
        return self._action(obs, self._anchor + np.array([0.0, 0.0, 0.1]), CLOSE)


class DoorController(_Controller):
    """Hook the handle from behind with closed fingers and pull the door towards the robot.

    The handle is a lever parallel to the door panel, 6.5 cm in front of it. With the hand in its
    initial orientation its 20 cm width spans the robot-to-door direction and the hand meets the
    panel 2 cm short of the lever; turned by -90 degrees about the vertical it fits in the gap
    (at +90 the wrist meets the panel). The door opens towards the robot (+y) and away from it (-x).
    """

    HOOK = np.array([0.03, -0.035, 0.0])
    """From the handle site to the hook point: 3 cm along the lever, 3.5 cm behind it."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if self._target_rotation is None:
            self._target_rotation = self._turned(obs, -np.pi / 2.0)
        hook, eef = obs[HANDLE] + self.HOOK, obs[EEF]
        self._phase_steps += 1
        if self.phase == 0:  # above the gap behind the lever
            target = hook + np.array([0.0, 0.0, 0.07])
            if np.linalg.norm(target - eef) < 0.015:
                self._advance(obs)
            return self._action(obs, target, CLOSE)
        if self.phase == 1:  # down into it
            if np.linalg.norm(hook - eef) < 0.015:
                self._advance(obs)
            return self._action(obs, hook, CLOSE)
        assert self._anchor is not None
        return self._action(obs, self._anchor + np.array([-0.06, 0.15, 0.0]), CLOSE)


def scripted_policy(env: TaskEnv) -> Callable[[np.ndarray], np.ndarray]:
    """The scripted controller of a robosuite task env, as ``obs -> action`` with ``reset()``.

    :param env: an ``rs-lift`` or ``rs-door`` env.
    :raises TaskError: for another task.
    """
    controllers = {"Lift": LiftController, "Door": DoorController}
    name = env.spec_.extra.get("env_name")
    if name not in controllers:
        raise TaskError(f"no scripted robosuite controller for {env.spec_.task_id!r} (robosuite env {name!r})")
    return controllers[name]()
