"""The curricula of training episodes' starts.

Knowledge expansion (§III-E, Eq. 4) widens the start/goal noise while the agent succeeds.
Beyond the paper, the demo-start curriculum (``--demo-starts``, Salimans and Chen 2018, "Learning
Montezuma's Revenge from a single demonstration") starts a share of the training episodes from a
later state of the demonstration and moves that state back towards the demo's start as the agent
learns to finish from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from wayex.forward_curriculum import from_forward_pool
from wayex.success_window import close_window


@dataclass(frozen=True, kw_only=True)
class ExpansionConfig:
    """The sigma rule of Eq. 4."""

    window_episodes: int = 25
    """Eq. 4 is applied every this many episodes, on their success rate."""
    min_success_rate: float = 0.05
    """sigma grows when the window's success rate is >= this."""
    sigma_step: float = 0.001
    """How much sigma grows each time."""
    initial_sigma: float = 0.0
    """sigma at the start of training (the paper: 0, the demo's own start and goal)."""
    sigma_unit: Literal["absolute", "range"] = "absolute"
    """What sigma measures: absolute (the placement's own units, metres and radians, the paper's) or range (a share of each placement entry's valid range, the noise a normal truncated to it, so that one rule serves every task and sigma near 1 is close to the full distribution; not in the paper, docs/design.md)."""
    full_share: float = 0.0
    """Share of the training episodes (0-1) whose start/goal is drawn from the task's full placement distribution instead of the demo's noised one (a forward curriculum's fixed mix, not in the paper; 1: train on the full distribution from the first episode; docs/design.md). Their successes count towards the window like the others'."""

    def __post_init__(self) -> None:
        if self.window_episodes < 1:
            raise ValueError(f"window_episodes must be >= 1, got {self.window_episodes}")
        if not 0.0 <= self.min_success_rate <= 1.0:
            raise ValueError(f"min_success_rate must be in [0, 1], got {self.min_success_rate}")
        if self.sigma_step < 0 or self.initial_sigma < 0:
            raise ValueError("sigma_step and initial_sigma must be >= 0")
        if self.sigma_unit not in ("absolute", "range"):
            raise ValueError(f"sigma_unit must be absolute or range, got {self.sigma_unit!r}")
        if not 0.0 <= self.full_share <= 1.0:
            raise ValueError(f"full_share is a share of the training episodes, in [0, 1]; got {self.full_share}")


class SigmaSchedule:
    """The state of Eq. 4: sigma and the episodes of the current window.

    >>> schedule = SigmaSchedule(ExpansionConfig(window_episodes=2))
    >>> schedule.record(True), schedule.record(False)
    (False, True)
    >>> schedule.sigma
    0.001

    :param config: the rule's constants.
    """

    def __init__(self, config: ExpansionConfig) -> None:
        self.config = config
        self.sigma = config.initial_sigma
        self.window: list[bool] = []
        self.last_window_success_rate = float("nan")
        self.episodes = 0

    def record(self, success: bool) -> bool:
        """Count one finished episode; apply Eq. 4 when a window is full.

        :param success: whether the episode reached the goal.
        :return: True when this episode closed a window (sigma may have changed).
        """
        self.episodes += 1
        rate = close_window(self.window, success, self.config.window_episodes)
        if rate is None:
            return False
        self.last_window_success_rate = rate
        if rate >= self.config.min_success_rate:
            self.sigma += self.config.sigma_step
        return True

    def state_dict(self) -> dict[str, Any]:
        """sigma, the open window and the episode count."""
        return {
            "sigma": self.sigma,
            "window": list(self.window),
            "episodes": self.episodes,
            "last_window_success_rate": self.last_window_success_rate,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output."""
        self.sigma = float(state["sigma"])
        self.window = [bool(x) for x in state["window"]]
        self.episodes = int(state["episodes"])
        self.last_window_success_rate = float(state["last_window_success_rate"])


@dataclass(frozen=True, kw_only=True)
class DemoStartConfig:
    """The demo-start curriculum's constants (not in the paper; ``--demo-starts`` and its options)."""

    probability: float
    """Share of the training episodes that start from a state of the demonstration (0-1); the
    others start as the paper's do, from the (noised) start/goal."""
    step: int = 5
    """Demo states the start moves back each time; a demo-start episode starts from one of the
    ``step`` states from the current start on, drawn as ``sampler`` says."""
    window_episodes: int = 10
    """Demo-start episodes whose success rate decides whether the start moves back."""
    min_success_rate: float = 0.2
    """The start moves back when the window's success rate is >= this."""
    sampler: Literal["uniform", "geometric"] = "uniform"
    """How an episode's state is drawn from the ``step`` states from the current start on: uniform, or geometric (RFCL, Tao et al. 2024: the current start with probability 1/2, the next 1/4, and so on, the last taking what is left), which gives most episodes to the hardest state."""
    count: Literal["all", "frontier"] = "all"
    """Which demo-start episodes the window counts: all, or frontier (RFCL): only those from the current start itself, so that the start moves back on the agent's success from the hardest state it is given, not from the easier ones after it."""
    time_limit_ratio: float | None = None
    """Cut a demo-start episode at 16 + (demo steps left from its state) / ratio steps (RFCL's dynamic time limit: a state near the goal gets a short episode, so failures cost fewer steps); none: the task's episode length. RFCL uses 3 with its slow ManiSkill2 demos; 1 allows the demo's own pace plus 16 steps."""
    target_entropy: float | None = None
    """SAC's target entropy from the moment the curriculum starts its episodes from the demo's first state (None: the agent's own throughout). A high target explores the demo's later moves; once the curriculum is done, a lower one makes the policy faster (docs/design.md)."""

    def __post_init__(self) -> None:
        if self.target_entropy is not None and not math.isfinite(self.target_entropy):
            raise ValueError(f"target_entropy must be a finite number, got {self.target_entropy}")
        if not (0.0 < self.probability <= 1.0):
            raise ValueError(f"probability is a share of the training episodes, in (0, 1] (0: no demo starts); got {self.probability}")
        if self.step < 1 or self.window_episodes < 1:
            raise ValueError(f"step and window_episodes must be >= 1, got {self.step} and {self.window_episodes}")
        if not 0.0 <= self.min_success_rate <= 1.0:
            raise ValueError(f"min_success_rate must be in [0, 1], got {self.min_success_rate}")
        if self.sampler not in ("uniform", "geometric"):
            raise ValueError(f"sampler must be uniform or geometric, got {self.sampler!r}")
        if self.count not in ("all", "frontier"):
            raise ValueError(f"count must be all or frontier, got {self.count!r}")
        if self.time_limit_ratio is not None and not (math.isfinite(self.time_limit_ratio) and self.time_limit_ratio > 0):
            raise ValueError(f"time_limit_ratio must be a number > 0 (none: the task's episode length), got {self.time_limit_ratio}")


TIME_LIMIT_OFFSET = 16
"""Steps every demo-start episode gets on top of its share of the demo's remaining steps (RFCL's
constant), so that one from the demo's last states still has room to act."""


class DemoStartSchedule:
    """Which demonstration state the next demo-start episode starts from, moved back as the agent
    learns to finish from it.

    The start begins ``step`` states before the demo's last (the goal): an episode starts from
    one of the states ``start .. start + step - 1`` (``config.sampler``). Each ``window_episodes``
    demo-start episodes that the window counts (``config.count``), if their success rate is
    >= ``min_success_rate``, the start moves ``step`` states back, down to the demo's first state.

    >>> schedule = DemoStartSchedule(DemoStartConfig(probability=0.5, step=5, window_episodes=2), num_states=21)
    >>> schedule.start
    15
    >>> schedule.record(True, state=17), schedule.record(True, state=15), schedule.start
    (False, True, 10)
    >>> frontier = DemoStartSchedule(DemoStartConfig(probability=0.5, window_episodes=1, count="frontier"), num_states=21)
    >>> frontier.record(True, state=16), frontier.start  # not from the start itself: not counted
    (False, 15)

    :param config: the curriculum's constants.
    :param num_states: the demonstration's T + 1.
    """

    def __init__(self, config: DemoStartConfig, *, num_states: int) -> None:
        if num_states < 2:
            raise ValueError(f"a demonstration has at least 2 states, got {num_states}")
        self.config = config
        self.num_states = int(num_states)
        self.start = max(0, self.num_states - 1 - config.step)
        self.window: list[bool] = []
        self.episodes = 0
        self.last_window_success_rate = float("nan")

    def draw(self, rng: np.random.Generator) -> int:
        """The demo state (index) the next demo-start episode starts from; never the last (the goal).

        :param rng: the generator of the draw (one draw from it per call).
        """
        high = min(self.start + self.config.step, self.num_states - 1)
        count = max(high, self.start + 1) - self.start
        if self.config.sampler == "uniform":
            return self.start + int(rng.integers(count))
        return self.start + int(rng.choice(count, p=geometric_weights(count)))

    def time_limit(self, state: int) -> int | None:
        """Steps a demo-start episode from ``state`` may take (``config.time_limit_ratio``), or None:
        the task's episode length.

        >>> DemoStartSchedule(DemoStartConfig(probability=1.0, time_limit_ratio=2.0), num_states=41).time_limit(20)
        26

        :param state: the demo state (index) the episode started from.
        """
        if self.config.time_limit_ratio is None:
            return None
        return TIME_LIMIT_OFFSET + int((self.num_states - 1 - state) / self.config.time_limit_ratio)

    def record(self, success: bool, *, state: int) -> bool:
        """Count one finished demo-start episode (with ``config.count`` frontier, only one from the
        current start).

        :param success: whether it reached the goal.
        :param state: the demo state (index) it started from.
        :return: True when this episode moved the start back.
        """
        self.episodes += 1
        if self.config.count == "frontier" and state != self.start:
            return False
        rate = close_window(self.window, success, self.config.window_episodes)
        if rate is None:
            return False
        self.last_window_success_rate = rate
        if rate >= self.config.min_success_rate and self.start > 0:
            self.start = max(0, self.start - self.config.step)
            return True
        return False

    def state_dict(self) -> dict[str, Any]:
        """The start, the open window and the episode count."""
        return {
            "start": self.start,
            "window": list(self.window),
            "episodes": self.episodes,
            "last_window_success_rate": self.last_window_success_rate,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output."""
        self.start = int(state["start"])
        self.window = [bool(x) for x in state["window"]]
        self.episodes = int(state["episodes"])
        self.last_window_success_rate = float(state["last_window_success_rate"])


def geometric_weights(count: int) -> np.ndarray:
    """RFCL's start weights over ``count`` states: 1/2, 1/4, ..., the last the remainder (so they sum to 1).

    >>> geometric_weights(4).tolist()
    [0.5, 0.25, 0.125, 0.125]

    :param count: how many states (>= 1).
    """
    weights = 0.5 ** np.arange(1, count + 1)
    weights[-1] = 0.5 ** (count - 1)
    return weights


def started_from_demo(info: dict[str, Any]) -> bool:
    """Whether a step's ``info`` is of an episode that :class:`~wayex.wrappers.DemoStartWrapper`
    started from a demo state (its ``info["demo_start"]`` is the state's index, -1 otherwise)."""
    return info.get("demo_start", -1) >= 0


class KnowledgeExpansionCallback(BaseCallback):
    """Applies :class:`SigmaSchedule` to the training envs (``set_sigma``) as episodes end.

    Logs ``wayex/sigma`` and ``wayex/window_success_rate``. Episodes started from a demo state
    (``info["demo_start"] >= 0``, ``--demo-starts``) or placed from the forward curriculum's pool
    (``info["forward_placement"] >= 0``, ``--forward-share``) are not counted.

    :param schedule: the sigma rule's state (kept outside so that it can be saved with the run).
    :param verbose: SB3 verbosity.
    """

    def __init__(self, schedule: SigmaSchedule, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.schedule = schedule

    def _on_training_start(self) -> None:
        # too late for learn()'s first episode (SB3 resets the env before this): the run sets sigma
        # on its env before learn(); this keeps an env given from elsewhere in step
        self.training_env.env_method("set_sigma", self.schedule.sigma)

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done and (started_from_demo(info) or from_forward_pool(info)):
                continue  # from a demo state (--demo-starts) or the forward pool: says nothing of the noised start/goal
            if done and self.schedule.record(bool(info.get("is_success", False))):
                self.training_env.env_method("set_sigma", self.schedule.sigma)
                self.logger.record("wayex/window_success_rate", self.schedule.last_window_success_rate)
        self.logger.record("wayex/sigma", self.schedule.sigma)
        return True


class DemoStartEntropyCallback(BaseCallback):
    """Sets SAC's target entropy to ``target_entropy`` once the demo-start curriculum starts its
    episodes from the demo's first state (``--demo-start-target-entropy``; not in the paper).

    The curriculum needs exploration to cross the demo's later moves; once it is done, the time
    limit rewards a faster, less random policy. The switch follows from the schedule's state, so
    a resumed run that had switched is switched again at its first step. Logs
    ``wayex/target_entropy``.

    :param schedule: the demo-start curriculum (``--demo-starts``).
    :param target_entropy: the entropy the tuned coefficient aims at from then on.
    :param verbose: SB3 verbosity.
    """

    def __init__(self, schedule: DemoStartSchedule, target_entropy: float, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.schedule = schedule
        self.target_entropy = float(target_entropy)

    def _on_step(self) -> bool:
        if self.schedule.start == 0 and float(self.model.target_entropy) != self.target_entropy:
            self.model.target_entropy = self.target_entropy
        self.logger.record("wayex/target_entropy", float(self.model.target_entropy))
        return True
