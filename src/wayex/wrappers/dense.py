"""The task's own dense reward in place of the sparse one: the SAC (D) baseline."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class DenseRewardWrapper(gym.Wrapper):
    """Pays ``info["dense_reward"]`` and lets episodes run to their time limit.

    A task env ends the episode at success because its sparse reward (0 there, -1 elsewhere) makes
    stopping the best outcome. Dense rewards are positive and largest at the goal, so ending there
    would teach the agent to avoid success; the dense baseline therefore runs every episode for the
    task's full length, as Meta-World's own benchmarks do. ``is_success`` stays true from the first
    step that reached the goal on, so that an episode counts as a success by the same test as the
    sparse-reward methods' (which end there).

    :param env: a task env that puts ``dense_reward`` in ``info``.
    :param episode_length: steps per episode (the task's l_max).
    """

    def __init__(self, env: gym.Env, *, episode_length: int) -> None:
        if episode_length < 1:
            raise ValueError(f"episode_length must be >= 1, got {episode_length}")
        super().__init__(env)
        self.episode_length = episode_length
        self._steps = 0
        self._succeeded = False

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._steps = 0
        self._succeeded = False
        return self.env.reset(**kwargs)

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, _, _, _, info = self.env.step(action)
        if "dense_reward" not in info:
            raise KeyError("DenseRewardWrapper needs info['dense_reward'] from the wrapped env (use a wayex TaskEnv)")
        self._steps += 1
        self._succeeded = self._succeeded or bool(info.get("is_success", False))
        info = {**info, "is_success": self._succeeded}
        return obs, float(info["dense_reward"]), False, self._steps >= self.episode_length, info
