"""Start a share of the training episodes from a later state of the demonstration (not in the paper).

Why: on peg-insert-side the agent learns the approach and the grasp, then never makes the lift
and carry that the demo makes next, because it never sees those transitions: injected by hand
into about 1 % of the training steps, they took the evaluated policy from waypoint 58 to 68-71 of
80 (docs/design.md, "Episodes from later demo states"). Starting episodes from the demo's own later states gives
the agent those states to explore from, with the waypoint reward and the sparse reward of the
real task (Salimans and Chen 2018). It needs the simulator states that ``wayex demo record``
keeps on Meta-World tasks; a demo of task parameters alone cannot give them.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from wayex.curriculum import DemoStartSchedule
from wayex.demo import Demonstration
from wayex.forward_curriculum import from_forward_pool


class DemoStartWrapper(gym.Wrapper):
    """With probability ``schedule.config.probability``, a reset puts the env in a demonstration
    state drawn by the :class:`~wayex.curriculum.DemoStartSchedule`, and the episode's end
    (success or time-out) is counted by the schedule.

    Every ``info`` of a demo-start episode, the reset's included, carries ``demo_start``: the index
    of the demo state it started from, and -1 in the other episodes. With
    ``schedule.config.time_limit_ratio``, a demo-start episode is truncated after
    :meth:`~wayex.curriculum.DemoStartSchedule.time_limit` steps (RFCL's dynamic time limit; the
    task's own episode length still bounds it, and the others keep it). An episode the forward
    curriculum places from its pool (``--forward-share``: the reset's ``options`` hold
    ``forward_placement``) is left as it is, with no draw. Knowledge expansion does not
    count demo-start episodes (their start is not the start/goal whose noise it widens).

    :param env: a task env whose ``unwrapped`` restores simulator states (Meta-World).
    :param demo: the run's demonstration, with ``simulator_states`` and ``placement``.
    :param schedule: the curriculum (kept outside, so that the run can save it).
    :param seed: seed of the draws (whether an episode starts from the demo, and from where).
    """

    def __init__(self, env: gym.Env, demo: Demonstration, schedule: DemoStartSchedule, *, seed: int | None = None) -> None:
        super().__init__(env)
        if demo.simulator_states is None or demo.placement is None:
            raise ValueError(
                "starting episodes from demo states needs the demo's simulator states and placement: "
                "record it with `wayex demo record` on a Meta-World task"
            )
        if schedule.num_states != demo.num_states:
            raise ValueError(f"the schedule is for {schedule.num_states} demo states, the demo has {demo.num_states}")
        self.demo = demo
        self.schedule = schedule
        self.rng = np.random.default_rng(seed)
        self.current_start = -1
        self.time_limit: int | None = None
        self.steps = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        # the ordinary reset first, always: it takes the seed and advances the placement generator
        # alike in both kinds of episode, so the run stays reproducible
        obs, info = self.env.reset(**kwargs)
        self.current_start, self.time_limit, self.steps = -1, None, 0
        pooled = from_forward_pool(kwargs.get("options") or {})  # the forward curriculum's episode
        if not pooled and self.rng.random() < self.schedule.config.probability:
            self.current_start = self.schedule.draw(self.rng)
            assert self.demo.simulator_states is not None and self.demo.placement is not None
            obs, info = self.env.unwrapped.restore_simulator_state(  # type: ignore[attr-defined]
                self.demo.simulator_states[self.current_start], placement=self.demo.placement
            )
            self.time_limit = self.schedule.time_limit(self.current_start)
        info["demo_start"] = self.current_start
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        info["demo_start"] = self.current_start
        if self.time_limit is not None and self.steps >= self.time_limit and not terminated:
            truncated = True
        if (terminated or truncated) and self.current_start >= 0:
            self.schedule.record(bool(info.get("is_success", False)), state=self.current_start)
        return obs, reward, terminated, truncated, info
