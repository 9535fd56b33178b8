"""What every wayex task provides, whatever simulator it runs on."""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import gymnasium as gym
import numpy as np

PlacementMode = Literal["demo", "uniform"]
SigmaUnit = Literal["absolute", "range"]
"""What sigma measures (knowledge expansion, Eq. 4).

``absolute``: the placement's own units (metres, radians), the paper's reading; the noise is
clipped to the valid range. ``range``: a share of each placement entry's valid range, so one
sigma serves metres and radians alike; the noise is a normal truncated to the range (redrawn
where it falls outside), which tends to the uniform distribution as sigma grows.
"""
"""How a task env places the start and goal at reset.

``demo``: the demonstration's placement perturbed by N(0, sigma) per entry and clipped to the
task's valid range (knowledge expansion, Eq. 4; exactly the demo's at sigma = 0).
``uniform``: the task's own full random start/goal distribution.
"""


@dataclass(frozen=True, kw_only=True)
class GoalLayout:
    """Where a task's goal-conditioned view (for HER) finds its parts in the flat observation.

    >>> import numpy as np
    >>> layout = GoalLayout(observation=slice(0, 2), achieved_goal=slice(2, 4), desired_goal=slice(4, 6),
    ...                     goal_reached=lambda a, d: np.linalg.norm(a - d, axis=-1) <= 0.1)
    >>> bool(layout.goal_reached(np.zeros(2), np.full(2, 0.05)))
    True
    """

    observation: slice
    """The entries that are neither goal: the policy's ``observation`` key."""
    achieved_goal: slice
    """The entries the goal is compared with (the object's position)."""
    desired_goal: slice
    """The goal's entries."""
    goal_reached: Callable[[np.ndarray, np.ndarray], np.ndarray]
    """(achieved (..., G), desired (..., G)) -> bool (...): the task's own success test, vectorised."""


SIMULATOR_STATE_FAMILIES = frozenset({"metaworld", "fetch", "robosuite"})
"""The task families whose envs implement :meth:`TaskEnv.simulator_state` and its restore."""


@dataclass(frozen=True, kw_only=True)
class TaskSpec:
    """The facts of a task that do not need a simulator."""

    task_id: str
    """The name users type (``wayex train door-open``)."""
    family: str
    """Which simulator family builds it (``metaworld``)."""
    episode_length: int
    """l_max: steps per episode, as in the paper's §IV-A."""
    feature_names: tuple[str, ...]
    """One name per column of the relative state features that the waypoint reward compares."""
    feature_scale: tuple[float, ...]
    """Per-feature weight before distances and thresholds (positions in metres stay 1)."""
    placement_names: tuple[str, ...]
    """One name per entry of the start/goal placement vector."""
    description: str = ""
    train_defaults: dict[str, Any] = field(default_factory=dict)
    """``wayex train`` settings (by the names of :data:`wayex.training.settings.SETTINGS`) this task
    starts from instead of the preset's, each measured on the task (docs/design.md, "A task's own train settings"). A
    setting given wins; ``--no-task-defaults`` drops them all. ``target_entropy`` here reaches only
    runs whose SAC or TQC tunes its entropy coefficient (every such method alike)."""
    goal_layout: GoalLayout | None = None
    """How to view the task as goal-conditioned (HER); None where it has no such view."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Family-specific construction arguments (the Meta-World env name, ...)."""

    def __post_init__(self) -> None:
        if len(self.feature_scale) != len(self.feature_names):
            raise ValueError(f"{self.task_id}: {len(self.feature_scale)} scales for {len(self.feature_names)} features")
        if self.episode_length < 1:
            raise ValueError(f"{self.task_id}: episode_length must be >= 1")

    @property
    def num_features(self) -> int:
        """K, the width of a demonstration state."""
        return len(self.feature_names)

    @property
    def restores_simulator_states(self) -> bool:
        """Whether its env puts a recorded simulator state back (``--demo-starts``): the MuJoCo
        families do (Meta-World, Fetch, robosuite), the test families do not."""
        return self.family in SIMULATOR_STATE_FAMILIES


@dataclass(frozen=True)
class TaskEntry:
    """A registered task: its spec and how to build its env (a family module's contribution)."""

    spec: TaskSpec
    make_env: Callable[..., "TaskEnv"]
    """``make_env(*, seed=None) -> TaskEnv``; imports the simulator only when called."""
    features: Callable[[np.ndarray], np.ndarray]
    """Flat observation -> the relative state features (K,)."""


class TaskEnv(gym.Env, abc.ABC):
    """A Gymnasium env with the sparse reward, ``is_success`` and controllable placement.

    Reward: 0 on the step that reaches success (the episode then terminates), -1 otherwise. The
    task's own dense reward is in ``info["dense_reward"]`` for the dense-reward baseline.
    ``info["features"]`` holds the relative state features of the new state.
    """

    spec_: TaskSpec

    def __init__(self) -> None:
        super().__init__()
        self.sigma = 0.0
        self.sigma_unit: SigmaUnit = "absolute"
        self.full_share = 0.0
        self.placement_mode: PlacementMode = "uniform"
        self.demo_placement: np.ndarray | None = None
        self._placement_rng = np.random.default_rng()
        self._next_placement: np.ndarray | None = None
        self.last_placement_source: Literal["given", "uniform", "demo"] = "uniform"
        """Where :meth:`sample_placement`'s last placement came from: :meth:`place_next`, a draw
        from the full range, or the demo's placement with Eq. 4's noise."""

    @abc.abstractmethod
    def features(self, observation: np.ndarray) -> np.ndarray:
        """The relative state features (K,) of an observation of this env."""

    @property
    @abc.abstractmethod
    def placement_low(self) -> np.ndarray:
        """Lower bound of the valid placement vector."""

    @property
    @abc.abstractmethod
    def placement_high(self) -> np.ndarray:
        """Upper bound of the valid placement vector."""

    @property
    @abc.abstractmethod
    def current_placement(self) -> np.ndarray:
        """The placement vector of the episode under way (a copy)."""

    def simulator_state(self) -> np.ndarray | None:
        """The full simulator state of the current step as a flat vector, which
        :meth:`restore_simulator_state` puts back; None where the family cannot restore one
        (``wayex demo record`` keeps it with each demonstration state where it is not None)."""
        return None

    def restore_simulator_state(self, state: np.ndarray, *, placement: np.ndarray) -> tuple[np.ndarray, dict]:
        """Reset to the episode of ``placement``, then put the simulator in ``state``: a
        demonstration's later state becomes an episode's start (``--demo-starts``).

        :param state: a vector from :meth:`simulator_state` of an env of the same task.
        :param placement: the start/goal placement of the episode the state was recorded in.
        :return: the observation and info of the restored state, as :meth:`reset` returns them.
        :raises NotImplementedError: where :meth:`simulator_state` returns None.
        """
        raise NotImplementedError(
            f"{self.spec_.task_id}: restoring a simulator state is implemented for the "
            f"{', '.join(sorted(SIMULATOR_STATE_FAMILIES))} tasks only"
        )

    def set_sigma(self, sigma: float) -> None:
        """Knowledge expansion: std of the noise on the demo's placement from the next reset on.

        :param sigma: a finite number >= 0.
        """
        if not np.isfinite(sigma) or sigma < 0:
            raise ValueError(f"sigma must be a finite number >= 0, got {sigma}")
        self.sigma = float(sigma)

    def set_sigma_unit(self, unit: SigmaUnit) -> None:
        """What :meth:`set_sigma`'s sigma measures from the next reset on (:data:`SigmaUnit`).

        :param unit: ``absolute`` (the paper's) or ``range``.
        """
        if unit not in ("absolute", "range"):
            raise ValueError(f"sigma unit must be 'absolute' or 'range', got {unit!r}")
        self.sigma_unit = unit

    def set_full_share(self, share: float) -> None:
        """The share of the ``demo``-mode resets, from the next on, that draw their placement from
        the task's full distribution (as ``uniform`` does) instead of the demo's noised one: a
        forward curriculum's fixed mix, beyond the paper (docs/design.md).

        :param share: in [0, 1]; 0 (the default) never draws one, so that the placement generator
            gives exactly the paper's sequence.
        """
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"full share must be in [0, 1], got {share}")
        self.full_share = float(share)

    def set_placement(self, mode: PlacementMode, demo_placement: np.ndarray | None = None) -> None:
        """Choose how the next resets place start and goal.

        :param mode: ``demo`` (needs ``demo_placement``, or one given before) or ``uniform``.
        :param demo_placement: the demonstration's placement vector.
        """
        if mode not in ("demo", "uniform"):
            raise ValueError(f"placement mode must be 'demo' or 'uniform', got {mode!r}")
        if demo_placement is not None:
            placement = np.asarray(demo_placement, dtype=np.float64)
            if placement.shape != self.placement_low.shape:
                raise ValueError(
                    f"{self.spec_.task_id}: a placement has {self.placement_low.size} entries "
                    f"({', '.join(self.spec_.placement_names)}), got shape {placement.shape}"
                )
            self.demo_placement = placement
        if mode == "demo" and self.demo_placement is None:
            raise ValueError("placement mode 'demo' needs the demonstration's placement")
        self.placement_mode = mode

    def place_next(self, placement: np.ndarray) -> None:
        """Place the next episode (one reset) at ``placement``, whatever the mode, without a draw
        from the placement generator (the forward curriculum's pool, ``--forward-share``).

        :param placement: a placement vector of this task, inside its range.
        """
        placement = np.asarray(placement, dtype=np.float64)
        if placement.shape != self.placement_low.shape:
            raise ValueError(f"{self.spec_.task_id}: a placement has {self.placement_low.size} entries, got shape {placement.shape}")
        if np.any(placement < self.placement_low - 1e-9) or np.any(placement > self.placement_high + 1e-9):
            raise ValueError(f"{self.spec_.task_id}: placement {np.round(placement, 4).tolist()} is outside the task's range")
        self._next_placement = placement.copy()

    def full_placements(self, count: int, *, seed: int) -> np.ndarray:
        """``count`` placements drawn from the task's full distribution (as ``uniform`` resets draw
        them, the family's rules included) with a generator of their own: the placement generator
        and the mode stay as they were.

        :param count: how many.
        :param seed: seed of their generator.
        :return: (count, D).
        """
        saved = self._placement_rng, self.placement_mode, self._next_placement
        self._placement_rng, self.placement_mode, self._next_placement = np.random.default_rng(seed), "uniform", None
        try:
            return np.stack([self.sample_placement() for _ in range(count)])
        finally:
            self._placement_rng, self.placement_mode, self._next_placement = saved

    def sample_placement(self) -> np.ndarray:
        """The placement for the next episode: the one :meth:`place_next` gave, or one drawn with the
        env's seeded generator."""
        if self._next_placement is not None:
            placement, self._next_placement = self._next_placement, None
            self.last_placement_source = "given"
            return placement
        low, high = self.placement_low, self.placement_high
        if self.placement_mode == "uniform":
            self.last_placement_source = "uniform"
            return self._placement_rng.uniform(low, high)
        assert self.demo_placement is not None
        if self.full_share > 0 and self._placement_rng.random() < self.full_share:
            self.last_placement_source = "uniform"
            return self._placement_rng.uniform(low, high)
        self.last_placement_source = "demo"
        if self.sigma_unit == "range" and self.sigma > 0:
            return truncated_normal(self._placement_rng, self.demo_placement, self.sigma * (high - low), low, high)
        noise = self._placement_rng.normal(0.0, self.sigma, size=low.shape) if self.sigma > 0 else 0.0
        return np.clip(self.demo_placement + noise, low, high)

    def _seed_placement(self, seed: int | None) -> None:
        if seed is not None:
            self._placement_rng = np.random.default_rng(seed)


def truncated_normal(
    rng: np.random.Generator, mean: np.ndarray, std: np.ndarray, low: np.ndarray, high: np.ndarray, *, tries: int = 100,
) -> np.ndarray:
    """A draw of N(mean, std) truncated to [low, high], per entry, by rejection.

    An entry whose std is below its range's width proposes from the normal and keeps a draw inside
    the range; a wider one proposes uniformly over the range and keeps a draw with the normal's
    density ratio, so that neither proposal is rejected more than about 2 times in 3 (with the mean
    inside the range). An entry still rejected after ``tries`` rounds is clipped.

    >>> rng = np.random.default_rng(0)
    >>> x = truncated_normal(rng, np.zeros(3), np.full(3, 10.0), np.full(3, -1.0), np.ones(3))
    >>> bool(np.all(np.abs(x) <= 1))
    True

    :param rng: the generator.
    :param mean: centre (N,).
    :param std: standard deviation per entry (N,), >= 0.
    :param low: lower bound (N,).
    :param high: upper bound (N,).
    :param tries: rejection rounds before clipping.
    """
    mean = np.asarray(mean, dtype=np.float64)
    std = np.asarray(std, dtype=np.float64)
    low = np.asarray(low, dtype=np.float64)
    high = np.asarray(high, dtype=np.float64)
    wide = std > (high - low)
    draw = mean.copy()
    pending = std > 0
    for _ in range(tries):
        if not pending.any():
            break
        normal = mean + rng.normal(0.0, 1.0, size=mean.shape) * std
        uniform = rng.uniform(low, high)
        ratio = np.exp(-0.5 * ((uniform - mean) / np.where(std > 0, std, 1.0)) ** 2)
        keep_uniform = rng.uniform(size=mean.shape) < ratio
        proposal = np.where(wide, uniform, normal)
        accepted = pending & np.where(wide, keep_uniform, (normal >= low) & (normal <= high))
        draw[accepted] = proposal[accepted]
        pending &= ~accepted
    draw[pending] = mean[pending]
    return np.clip(draw, low, high)


class StoredPlacementTaskEnv(TaskEnv):
    """A task env that keeps its placement range and current placement itself (Fetch, robosuite).

    Subclasses set ``_low`` and ``_high`` (the valid placement range) in their constructor and
    ``_placement`` at every reset; Meta-World instead reads its own task vector.
    """

    _low: np.ndarray
    _high: np.ndarray
    _placement: np.ndarray

    @property
    def placement_low(self) -> np.ndarray:
        return self._low.copy()

    @property
    def placement_high(self) -> np.ndarray:
        return self._high.copy()

    @property
    def current_placement(self) -> np.ndarray:
        return self._placement.copy()
