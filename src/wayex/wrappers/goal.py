"""A goal-conditioned view of a task env, for hindsight experience replay (HER)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from wayex.tasks.base import GoalLayout


class GoalConditionedView(gym.ObservationWrapper):
    """Splits a flat task observation into the ``observation`` / ``achieved_goal`` / ``desired_goal``
    dict that SB3's ``HerReplayBuffer`` relabels, with the matching ``compute_reward``.

    The reward is the task's sparse one (0 where the goal is reached, -1 elsewhere), computed from
    the task's own success test so that relabelled transitions are scored as the task would.

    :param env: a task env with a flat Box observation.
    :param layout: where the parts lie in that observation (:attr:`TaskSpec.goal_layout`).
    """

    def __init__(self, env: gym.Env, layout: GoalLayout) -> None:
        super().__init__(env)
        if not isinstance(env.observation_space, gym.spaces.Box) or len(env.observation_space.shape) != 1:
            raise ValueError(f"GoalConditionedView needs a flat Box observation, got {env.observation_space}")
        self.layout = layout
        space = env.observation_space

        def part(where: slice) -> gym.spaces.Box:
            return gym.spaces.Box(low=space.low[where], high=space.high[where], dtype=space.dtype)

        self.observation_space = gym.spaces.Dict(
            {
                "observation": part(layout.observation),
                "achieved_goal": part(layout.achieved_goal),
                "desired_goal": part(layout.desired_goal),
            }
        )

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        return {
            "observation": observation[self.layout.observation],
            "achieved_goal": observation[self.layout.achieved_goal],
            "desired_goal": observation[self.layout.desired_goal],
        }

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """0 where the goal is reached, -1 elsewhere; vectorised over a batch (HER calls it so)."""
        reached = self.layout.goal_reached(np.asarray(achieved_goal), np.asarray(desired_goal))
        return np.where(reached, 0.0, -1.0).astype(np.float32)
