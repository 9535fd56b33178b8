"""Success rate of a policy from given placements of start and goal."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from wayex.tasks.base import PlacementMode, TaskEnv


@dataclass(frozen=True)
class EvalResult:
    """What one evaluation measured."""

    success_rate: float
    mean_return: float
    mean_length: float
    episodes: int

    def as_dict(self) -> dict[str, float]:
        return {
            "success_rate": self.success_rate,
            "mean_return": self.mean_return,
            "mean_length": self.mean_length,
            "episodes": self.episodes,
        }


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
    """
    env.set_placement(placement, demo_placement)
    env.set_sigma(sigma)
    successes, returns, lengths = [], [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        if callable(getattr(model, "reset", None)):  # a policy that keeps episode state (WaypointObservationPolicy)
            model.reset()
        total, steps, success = 0.0, 0, False
        while True:
            action, _ = model.predict(obs, deterministic=deterministic)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            steps += 1
            if terminated or truncated:
                success = bool(info.get("is_success", False))
                break
        successes.append(success)
        returns.append(total)
        lengths.append(steps)
    return EvalResult(float(np.mean(successes)), float(np.mean(returns)), float(np.mean(lengths)), episodes)
