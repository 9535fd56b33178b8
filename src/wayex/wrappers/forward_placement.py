"""Place a share of the training episodes at the forward curriculum's placements (``--forward-share``; not in the paper)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from wayex.curriculum import started_from_demo
from wayex.forward_curriculum import POOL_KEY, PlacementPool


class ForwardPlacementWrapper(gym.Wrapper):
    """At each reset, :meth:`PlacementPool.draw` decides whether the episode starts/goals at a
    placement of the pool; the episode's end is counted by the pool, as that placement's outcome
    or as one of the other episodes, whose success moves the pool's share.

    Every ``info`` of a pool episode, the reset's included, carries ``forward_placement``: the
    placement's index, and -1 in the other episodes. Knowledge expansion does not count pool
    episodes (their start/goal is not the demo's noised one). The demo-start curriculum, wrapped
    inside this one, leaves a pool episode alone (the reset's ``options`` name its placement) and
    draws its demo starts among the other episodes; a demo-start episode counts for neither. A pool
    placement the task places elsewhere (Meta-World rejects object and goal too close) is never
    drawn again.

    :param env: a task env (:class:`~wayex.tasks.base.TaskEnv` underneath), maybe wrapped by the
        demo-start curriculum.
    :param pool: the curriculum's state (kept outside, so that the run can save it).
    :param seed: seed of the draws (whether an episode is the pool's, and which placement).
    """

    def __init__(self, env: gym.Env, pool: PlacementPool, *, seed: int | None = None) -> None:
        super().__init__(env)
        self.pool = pool
        self.rng = np.random.default_rng(seed)
        self.current = -1

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        index = self.pool.draw(self.rng)
        task = self.env.unwrapped
        if index is not None:
            task.place_next(self.pool.placements[index])  # type: ignore[attr-defined]
            # the demo-start curriculum inside leaves a pool episode at its placement
            kwargs["options"] = {**(kwargs.get("options") or {}), POOL_KEY: index}
        obs, info = self.env.reset(**kwargs)
        self.current = -1
        if index is not None:  # never a demo start: the demo-start wrapper leaves a pool episode alone
            if np.allclose(task.current_placement, self.pool.placements[index]):  # type: ignore[attr-defined]
                self.current = index
            else:
                self.pool.reject(index)
        info[POOL_KEY] = self.current
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info[POOL_KEY] = self.current
        if terminated or truncated:
            success = bool(info.get("is_success", False))
            if self.current >= 0:
                self.pool.record(self.current, success)
            elif not started_from_demo(info):
                self.pool.record_other(success)
        return obs, reward, terminated, truncated, info
