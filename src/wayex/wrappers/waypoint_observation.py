"""Let the policy and the critics see the waypoint score of the state they act in (not in the paper).

Why: the waypoint floor is a step function of the state (Eq. 2's box test), and an MLP critic that
sees only the raw observation smooths the step. States just outside a box, a pushed object or a
hand a few centimetres off, then inherit the value of the box next door: on pick-and-place the
critic valued such states at -14 where their floor is -39.1, and the agent parked there for the
rest of the episode (docs/design.md). Given the score as three extra inputs, the critic can put
the step where the rewarder puts it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.reward import WaypointRewarder

WAYPOINT_OBSERVATION_NAMES = ("waypoint_value", "waypoint_proximal", "waypoint_progress")
"""The entries appended to each observation, in order."""


def waypoint_observation(rewarder: WaypointRewarder, *, value: float, proximal: bool, index: int) -> np.ndarray:
    """The three appended entries: the value as a fraction of the far value's magnitude (in
    [-1, 0]), the proximal flag, and the nearest waypoint's index over ``T`` (in [0, 1]).

    >>> from wayex.reward import WaypointRewardConfig
    >>> rewarder = WaypointRewarder(demo_features=np.array([[0.0], [0.1], [0.2]]),
    ...                             config=WaypointRewardConfig(gamma=0.5, max_episode_steps=4))
    >>> waypoint_observation(rewarder, value=rewarder.far_value, proximal=False, index=1).tolist()
    [-1.0, 0.0, 0.5]

    :param rewarder: the run's rewarder (its far value and number of waypoints).
    :param value: the state's waypoint value (Eq. 3).
    :param proximal: whether the state is within its nearest waypoint's box.
    :param index: the nearest waypoint's index t.
    """
    # far_value < 0 (l_max >= 1) and a rewarder has at least 2 waypoints: neither divisor is 0
    progress = index / (rewarder.num_waypoints - 1)
    return np.array([np.clip(value / abs(rewarder.far_value), -1.0, 0.0), float(proximal), progress], dtype=np.float32)


def _augmented_space(space: gym.Space) -> gym.spaces.Box:
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise TypeError(f"observing waypoints needs a flat Box observation space, got {space}")
    low = np.concatenate([space.low, np.array([-1.0, 0.0, 0.0])]).astype(np.float32)
    high = np.concatenate([space.high, np.array([0.0, 1.0, 1.0])]).astype(np.float32)
    return gym.spaces.Box(low=low, high=high, dtype=np.float32)


class WaypointObservationWrapper(gym.Wrapper):
    """Appends the waypoint score of each state (:data:`WAYPOINT_OBSERVATION_NAMES`) to its observation.

    Reads the score that a :class:`~wayex.wrappers.WaypointRewardWrapper` below it put in ``info``,
    so each state is scored (and counted for threshold growth) once.

    :param env: a :class:`~wayex.wrappers.WaypointRewardWrapper`.
    :param rewarder: the rewarder that wrapper drives.
    """

    def __init__(self, env: gym.Env, rewarder: WaypointRewarder) -> None:
        super().__init__(env)
        self.rewarder = rewarder
        self.observation_space = _augmented_space(env.observation_space)

    def _augment(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if "waypoint_value" not in info:
            raise KeyError("WaypointObservationWrapper reads info['waypoint_value']: wrap a WaypointRewardWrapper")
        extra = waypoint_observation(
            self.rewarder, value=info["waypoint_value"], proximal=info["waypoint_proximal"], index=info["waypoint_index"]
        )
        return np.concatenate([np.asarray(obs, dtype=np.float32), extra])

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return self._augment(obs, info), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._augment(obs, info), reward, terminated, truncated, info


class WaypointObservationPolicy:
    """Lets a model trained with :class:`WaypointObservationWrapper` act on the task env's own observations.

    Scores each observation with the rewarder's side-effect-free :meth:`~WaypointRewarder.score`
    (evaluation never grows a threshold) and appends the same entries as the wrapper. It keeps the
    episode's last proximal waypoint itself, which the rewarder keeps in training and a
    ``near_window`` rewarder needs: call :meth:`reset` at the start of every episode
    (:func:`~wayex.training.evaluate` does). One ``reset`` starts every row of a batch afresh, so
    a batch must be envs that start their episodes together.

    :param model: an SB3 model trained on the augmented observations.
    :param rewarder: the run's rewarder, with the thresholds it trained with.
    :param features: the task env's ``features`` (observation -> relative state features).
    """

    def __init__(self, model: Any, rewarder: WaypointRewarder, features: Callable[[np.ndarray], np.ndarray]) -> None:
        self.model = model
        self.rewarder = rewarder
        self.features = features
        self._last_proximal: np.ndarray | None = None
        self._start_features: np.ndarray | None = None
        self._from_demo_state = False

    def reset(self, *, from_demo_state: bool = False) -> None:
        """Start a new episode (of every env of a batch): no waypoint reached yet, and the next
        observation is its first state (from which a retargeting rewarder scores the episode).

        :param from_demo_state: the episode starts from a restored demo state: it is scored against
            the demo's own path, as a demo-start episode is in training.
        """
        self._last_proximal = None
        self._start_features = None
        self._from_demo_state = from_demo_state

    def augment(self, observation: np.ndarray) -> np.ndarray:
        """The observation (one, or a batch along the first axis) with the waypoint entries appended.

        Advances the episode's progress (the last proximal waypoint) by the scored states.
        """
        obs = np.asarray(observation, dtype=np.float32)
        batch = obs.reshape(-1, obs.shape[-1])
        features = np.stack([self.features(o) for o in batch])
        if self._last_proximal is None or self._last_proximal.shape != (len(batch),):
            self._last_proximal = np.full(len(batch), -1, dtype=np.int64)
            self._start_features = None if self._from_demo_state else features
        scores = self.rewarder.score(features, last_proximal=self._last_proximal, start_features=self._start_features)
        for row, s in enumerate(scores):
            if s.proximal:
                self._last_proximal[row] = s.index
        extra = np.stack([waypoint_observation(self.rewarder, value=s.value, proximal=s.proximal, index=s.index) for s in scores])
        return np.concatenate([batch, extra], axis=1).reshape(*obs.shape[:-1], obs.shape[-1] + extra.shape[1])

    def predict(self, observation: Any, deterministic: bool = False) -> Any:
        return self.model.predict(self.augment(observation), deterministic=deterministic)
