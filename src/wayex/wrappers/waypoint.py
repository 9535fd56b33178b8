"""The thin wrapper that feeds every reached state to a :class:`~wayex.reward.WaypointRewarder`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from wayex.reward import WaypointRewarder


class WaypointRewardWrapper(gym.Wrapper):
    """Adds the waypoint score of each state to ``info``; the env's own reward is untouched.

    Per step, ``info`` gets ``waypoint_value`` (Eq. 3 of the state just reached, s_{n+1}),
    ``waypoint_value_prev`` (of s_n), ``waypoint_index``, ``waypoint_proximal`` and
    ``waypoint_advanced`` (s_{n+1} is in the box of a waypoint beyond every box the episode had been
    in before: the transitions that ``floor_on="advance"`` lets the floor bound). At the end of
    an episode it also gets ``waypoint_episode``: the highest waypoint reached while proximal and
    the mean waypoint value. The replay buffer stores these values at collection time.

    The wrapped env must put the state's features in ``info["features"]`` (every
    :class:`~wayex.tasks.TaskEnv` does). Each reset hands the rewarder the episode's first state,
    which a retargeting rewarder scores the episode from, unless the episode starts from a demo
    state (``info["demo_start"] >= 0``, :class:`~wayex.wrappers.DemoStartWrapper`).

    :param env: a task env.
    :param rewarder: the rewarder; its thresholds are updated by every state seen.
    """

    def __init__(self, env: gym.Env, rewarder: WaypointRewarder) -> None:
        super().__init__(env)
        self.rewarder = rewarder
        self._prev_value = rewarder.far_value
        self._best_index = -1
        self._value_sum = 0.0
        self._steps = 0

    def _score(self, info: dict[str, Any]) -> None:
        features = info.get("features")
        if features is None:
            raise KeyError("WaypointRewardWrapper needs info['features'] from the wrapped env (use a wayex TaskEnv)")
        score = self.rewarder.compute(np.asarray(features))
        info["waypoint_value_prev"] = self._prev_value
        info["waypoint_value"] = score.value
        info["waypoint_index"] = score.index
        info["waypoint_proximal"] = score.proximal
        info["waypoint_advanced"] = score.proximal and score.index > self._best_index
        if score.proximal:
            self._best_index = max(self._best_index, score.index)
        self._prev_value = score.value

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        features = info.get("features")
        # an episode restored at a demo state lies on the demo's own path: nothing to retarget
        from_demo_state = info.get("demo_start", -1) >= 0
        self.rewarder.reset(start_features=None if from_demo_state or features is None else np.asarray(features))
        self._best_index, self._value_sum, self._steps = -1, 0.0, 0
        self._prev_value = self.rewarder.far_value
        self._score(info)
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._score(info)
        self._value_sum += info["waypoint_value"]
        self._steps += 1
        if terminated or truncated:
            info["waypoint_episode"] = {
                "best_index": self._best_index,
                "mean_value": self._value_sum / max(self._steps, 1),
                "num_waypoints": self.rewarder.num_waypoints,
            }
        return obs, reward, terminated, truncated, info
