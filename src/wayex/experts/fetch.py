"""A scripted pick-and-place controller of ours for Fetch (gymnasium-robotics ships none)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import TaskEnv
from wayex.tasks.fetch import GOAL, GRIPPER, OBJECT

SOURCE = "wayex-scripted-fetch"

ACTION_PER_METRE = 1.0 / 0.05
"""Fetch moves its mocap target 0.05 m per unit action: this gain asks for the whole error in one step."""


@dataclass(frozen=True, kw_only=True)
class PickAndPlaceGains:
    """The controller's settings (metres unless said otherwise).

    :param gain: proportional gain, as a fraction of the move that would close the error in one step.
    :param hover: height above the object at which the gripper first lines up.
    :param align_tolerance: x-y error to the object below which the gripper descends.
    :param grasp_depth: how far below the object's centre the grip site aims when descending.
    :param grasp_tolerance: height error at which the gripper starts closing.
    :param close_steps: steps spent closing the fingers before lifting.
    :param lift: height above the grasp point at which the carry starts moving sideways.
    """

    gain: float = 0.8
    hover: float = 0.06
    align_tolerance: float = 0.01
    grasp_depth: float = 0.005
    grasp_tolerance: float = 0.01
    close_steps: int = 3
    lift: float = 0.03

    def __post_init__(self) -> None:
        if not 0 < self.gain <= 1.0:
            raise ValueError(f"gain must be in (0, 1], got {self.gain}")
        if self.close_steps < 1 or min(self.hover, self.align_tolerance, self.grasp_tolerance) <= 0:
            raise ValueError("close_steps must be >= 1 and hover, align_tolerance, grasp_tolerance > 0")


class PickAndPlaceController:
    """Approach above the object, descend, close the gripper, carry the object to the goal.

    Proportional control on the flat observation of :class:`~wayex.tasks.fetch.FetchTaskEnv`.
    The phase advances within an episode and :meth:`reset` starts the next one; the one way back
    is a grasp that slips (object left behind while carrying), which restarts the approach.

    :param gains: the controller's settings.
    """

    APPROACH, DESCEND, CLOSE, CARRY = range(4)

    def __init__(self, *, gains: PickAndPlaceGains | None = None) -> None:
        self.gains = gains or PickAndPlaceGains()
        self.reset()

    def reset(self) -> None:
        """Start a new episode from the approach phase."""
        self.phase = self.APPROACH
        self._closed_for = 0
        self._grasp_z = 0.0

    def _move(self, error: np.ndarray, gripper: float) -> np.ndarray:
        move = np.clip(self.gains.gain * ACTION_PER_METRE * error, -1.0, 1.0)
        return np.append(move, gripper).astype(np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        g = self.gains
        grip, obj, goal = obs[GRIPPER], obs[OBJECT], obs[GOAL]
        if self.phase == self.CARRY and np.linalg.norm(obj - grip) > 0.04:
            self.reset()  # the object slipped out: pick it up again
        if self.phase == self.APPROACH:
            error = obj + np.array([0.0, 0.0, g.hover]) - grip
            if np.linalg.norm(error[:2]) < g.align_tolerance:
                self.phase = self.DESCEND
            else:
                return self._move(error, 1.0)
        if self.phase == self.DESCEND:
            error = obj - np.array([0.0, 0.0, g.grasp_depth]) - grip
            if abs(error[2]) < g.grasp_tolerance:
                self.phase = self.CLOSE
            else:
                return self._move(error, 1.0)
        if self.phase == self.CLOSE:
            self._closed_for += 1
            self._grasp_z = float(obj[2])
            if self._closed_for > g.close_steps:
                self.phase = self.CARRY
            else:
                return self._move(obj - np.array([0.0, 0.0, g.grasp_depth]) - grip, -1.0)
        # CARRY: the object follows the gripper; it travels at least `lift` above where it was
        # grasped until it is over the goal, so that it is not dragged over the table
        error = goal - obj
        if np.linalg.norm(error[:2]) > g.align_tolerance:
            error[2] = max(error[2], self._grasp_z + g.lift - obj[2])
        return self._move(error, -1.0)


def scripted_policy(env: TaskEnv) -> Callable[[np.ndarray], np.ndarray]:
    """Our scripted pick-and-place controller, as ``obs -> action`` with a ``reset()``.

    :param env: a Fetch task env.
    :raises TaskError: for a Fetch task without a scripted controller.
    """
    if env.spec_.task_id != "pick-and-place":
        raise TaskError(f"no scripted Fetch controller for {env.spec_.task_id!r}; only pick-and-place has one")
    return PickAndPlaceController()
