"""Success rate of a policy from given placements of start and goal."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from wayex.reward import WaypointRewarder
from wayex.tasks.base import PlacementMode, TaskEnv


@dataclass(frozen=True)
class EvalResult:
    """What one evaluation measured.

    ``best_waypoint`` and ``mean_best_waypoint`` say how far along the demo the evaluated policy
    got: the highest waypoint whose box (Eq. 2) a state of an episode was in, the highest over the
    episodes and its mean over them (-1: no box entered; both -1 without a rewarder).
    """

    success_rate: float
    mean_return: float
    mean_length: float
    episodes: int
    best_waypoint: int = -1
    mean_best_waypoint: float = -1.0

    def as_dict(self) -> dict[str, float]:
        return {
            "success_rate": self.success_rate,
            "mean_return": self.mean_return,
            "mean_length": self.mean_length,
            "episodes": self.episodes,
            "best_waypoint": self.best_waypoint,
            "mean_best_waypoint": self.mean_best_waypoint,
        }


def highest_entered_waypoint(rewarder: WaypointRewarder, features: np.ndarray, *, from_demo_state: bool = False) -> int:
    """The highest waypoint whose box one of the states is in (-1: none), without side effects.

    >>> from wayex.reward import WaypointRewardConfig
    >>> rewarder = WaypointRewarder(demo_features=np.array([[0.0], [0.1], [0.2]]),
    ...                             config=WaypointRewardConfig(initial_threshold=0.02, threshold_step_multiplier=0))
    >>> highest_entered_waypoint(rewarder, np.array([[0.01], [0.11], [0.16]]))
    1

    :param rewarder: the rewarder whose boxes count (its thresholds as they are now).
    :param features: shape (N, K), one row per state of an episode, unscaled; a retargeting
        rewarder (``config.retarget``) measures them against the demo's path carried over to the
        first of them, as in training.
    :param from_demo_state: the episode started from a demo state (``--demo-starts``): it is
        measured against the demo's own path, as in training.
    """
    states = np.asarray(features, dtype=np.float64)
    if rewarder.config.retarget and not from_demo_state:
        scores = rewarder.score(states, start_features=states[0])
        return max((score.index for score in scores if score.proximal), default=-1)
    nearest, _ = rewarder.nearest(states)
    entered = nearest[rewarder.is_proximal(states, nearest)]
    return int(entered.max()) if entered.size else -1


@dataclass(frozen=True)
class BoxShare:
    """How much of one episode lies in the demo's waypoint boxes (Eq. 2), by :func:`box_share`."""

    in_box_share: float
    """The share of the episode's counted states inside a box."""
    highest_waypoint: int
    """The highest waypoint whose box a counted state is in (-1: none)."""


def box_share(rewarder: WaypointRewarder, features: np.ndarray, *, from_demo_state: bool = False) -> BoxShare:
    """The share of one episode's states inside the demo's boxes and the highest waypoint it entered,
    without side effects.

    >>> from wayex.reward import WaypointRewardConfig
    >>> rewarder = WaypointRewarder(demo_features=np.array([[0.0], [0.1], [0.2]]),
    ...                             config=WaypointRewardConfig(initial_threshold=0.02, threshold_step_multiplier=0))
    >>> box_share(rewarder, np.array([[0.01], [0.11], [0.16], [0.5]]))
    BoxShare(in_box_share=0.5, highest_waypoint=1)

    :param rewarder: the rewarder whose boxes count (its thresholds as they are now).
    :param features: shape (N, K), the episode's features, its first state included, unscaled; a
        retargeting rewarder (``config.retarget``) measures them against the demo's path carried
        over to the first of them, as in training.
    :param from_demo_state: the episode started from one of the demo's own states (``--demo-starts``),
        which lies in its own box: only the states after it count, measured against the demo's own
        path, as in training.
    """
    states = np.asarray(features, dtype=np.float64)
    counted = states[1:] if from_demo_state else states
    if len(counted) == 0:
        raise ValueError(f"box_share needs an episode with a state to count, got features of shape {states.shape}")
    scores = rewarder.score(counted, start_features=None if from_demo_state else states[0])
    return BoxShare(in_box_share=float(np.mean([score.proximal for score in scores])),
                    highest_waypoint=max((score.index for score in scores if score.proximal), default=-1))


@dataclass(frozen=True)
class Episode:
    """One episode played to its end by :func:`play_episode`."""

    success: bool
    total_reward: float
    steps: int
    features: np.ndarray
    """(steps + 1, K): the features of its first state and of every state it reached; (0, 0) if not kept."""


def play_episode(model: Any, env: TaskEnv, obs: np.ndarray, *, deterministic: bool, keep_features: bool) -> Episode:
    """Let ``model`` act in ``env`` from ``obs`` (the observation its reset, or restore, gave) until
    the episode terminates or is truncated.

    :param model: anything with SB3's ``predict(obs, deterministic=...)``.
    :param env: an unwrapped task env, at the start of an episode.
    :param obs: that episode's first observation.
    :param deterministic: use the mean action.
    :param keep_features: keep every state's features (for the waypoints reached).
    """
    features = [env.features(obs)] if keep_features else []
    total, steps = 0.0, 0
    while True:
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, reward, terminated, truncated, info = env.step(action)
        if keep_features:
            features.append(env.features(obs))
        total += float(reward)
        steps += 1
        if terminated or truncated:
            return Episode(success=bool(info.get("is_success", False)), total_reward=total, steps=steps,
                           features=np.stack(features) if features else np.zeros((0, 0)))


def evaluate(
    model: Any,
    env: TaskEnv,
    *,
    episodes: int,
    placement: PlacementMode,
    sigma: float,
    demo_placement: np.ndarray | None,
    deterministic: bool,
    seed: int,
    rewarder: WaypointRewarder | None = None,
) -> EvalResult:
    """Run ``episodes`` episodes of ``model`` in ``env`` and count successes.

    :param model: anything with SB3's ``predict(obs, deterministic=...)``; its ``reset()``, if it has one, is called at
        the start of every episode.
    :param env: an unwrapped task env (its reward is the sparse one).
    :param episodes: how many episodes.
    :param placement: ``demo`` (demo placement + N(0, sigma)) or ``uniform`` (the task's own distribution).
    :param sigma: noise std for ``demo``.
    :param demo_placement: the demo's placement (needed for ``demo``).
    :param deterministic: use the mean action.
    :param seed: placement seed of the first episode (episode i uses ``seed + i``).
    :param rewarder: with one, each episode's states are scored (:meth:`~WaypointRewarder.score`,
        no threshold grows) for the result's ``best_waypoint`` and ``mean_best_waypoint``.
    """
    env.set_placement(placement, demo_placement)
    env.set_sigma(sigma)
    successes, returns, lengths, reached = [], [], [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        if callable(getattr(model, "reset", None)):  # a policy that keeps episode state (WaypointObservationPolicy)
            model.reset()
        episode = play_episode(model, env, obs, deterministic=deterministic, keep_features=rewarder is not None)
        successes.append(episode.success)
        returns.append(episode.total_reward)
        lengths.append(episode.steps)
        if rewarder is not None:
            reached.append(highest_entered_waypoint(rewarder, episode.features))
    return EvalResult(
        float(np.mean(successes)), float(np.mean(returns)), float(np.mean(lengths)), episodes,
        best_waypoint=max(reached, default=-1), mean_best_waypoint=float(np.mean(reached)) if reached else -1.0,
    )
