"""A forward curriculum over the task's full start/goal distribution (``--forward-share``; not in the paper).

Knowledge expansion (Eq. 4) widens the noise around the demo's own start/goal; on door-open it
learns the demo's placement and little of the rest (docs/design.md, "The full distribution").
RFCL (Tao et al., ICLR 2024, "Reverse Forward Curriculum Learning") takes a policy that solves the
demo's start to the task's whole initial-state distribution with a forward curriculum: a fixed pool
of start states drawn from that distribution, replayed with priority to those at the edge of the
policy's ability (prioritized level replay, Jiang et al., ICML 2021). Here the pool's episodes take
a share of the training episodes that follows the agent's success on the others: none while the
demo's (noised) start/goal is unsolved, up to ``share`` once it is solved, so that the policy learns
the demo first, as RFCL's reverse stage has it do.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from wayex.success_window import close_window

SCORE_EPISODES = 5
"""A placement's score reads its last this many episodes (RFCL's ``success_once_score``)."""
MASTERED = 0.75
"""A placement is solved when at least this share of those episodes succeeded (RFCL's)."""
EDGE, UNSOLVED, SOLVED = 3, 2, 1
"""The scores: some success but not solved (the edge of the policy's ability, drawn first), no
success, solved (RFCL's ``success_once_score``)."""
TEMPERATURE = 0.1
"""Rank-based priority (1 / rank) ** (1 / TEMPERATURE), equal scores sharing a rank (PLR's rank
transform with RFCL's temperature): nearly every draw goes to the best-scored group."""
STALENESS = 0.1
"""Share of the priority given by how long ago each placement was drawn (PLR's staleness, RFCL's coefficient)."""
POOL_KEY = "forward_placement"
"""The key, in a step's ``info`` and in a reset's ``options``, of the episode's pool placement (its index; -1: none)."""


@dataclass(frozen=True, kw_only=True)
class ForwardCurriculumConfig:
    """The forward curriculum's constants (``--forward-share`` and its options; RFCL's fixed constants
    are this module's)."""

    share: float
    """Most share of the training episodes (0-1] placed at a start/goal of the pool; at any time the share is this times the success rate of the latest window of the other episodes (0 until the first window closes)."""
    pool: int = 100
    """Placements in the pool, drawn once from the task's full distribution with the run's seed."""
    window_episodes: int = 10
    """Episodes outside the pool whose success rate scales the share."""

    def __post_init__(self) -> None:
        if not 0.0 < self.share <= 1.0:
            raise ValueError(f"share is a share of the training episodes, in (0, 1] (0: no forward curriculum); got {self.share}")
        if self.pool < 1 or self.window_episodes < 1:
            raise ValueError(f"pool and window_episodes must be >= 1, got {self.pool} and {self.window_episodes}")


def rank_weights(scores: np.ndarray, temperature: float) -> np.ndarray:
    """PLR's rank transform with equal scores sharing the rank of the group: (1 / rank) ** (1 / T),
    normalised, where the best group's rank is its size + 1.

    >>> rank_weights(np.array([3.0, 1.0, 3.0]), 1.0).round(3).tolist()
    [0.364, 0.273, 0.364]

    :param scores: one score per item (higher: drawn sooner).
    :param temperature: T > 0; small T puts nearly all the weight on the best group.
    """
    scores = np.asarray(scores, dtype=np.float64)
    below = np.searchsorted(np.sort(scores), scores, side="left")  # items with a smaller score
    ranks = scores.size - below + 1
    weights = (1.0 / ranks) ** (1.0 / temperature)
    return weights / weights.sum()


class PlacementPool:
    """The forward curriculum's state: its placements, each one's recent outcomes, and the share of
    the episodes it takes.

    >>> pool = PlacementPool(ForwardCurriculumConfig(share=0.5, pool=3, window_episodes=2), placements=np.zeros((3, 2)))
    >>> pool.share, pool.record_other(True), pool.record_other(False), pool.share
    (0.0, False, True, 0.25)

    :param config: the curriculum's constants.
    :param placements: the pool (N, D), drawn from the task's full distribution.
    """

    def __init__(self, config: ForwardCurriculumConfig, *, placements: np.ndarray) -> None:
        placements = np.asarray(placements, dtype=np.float64)
        if placements.ndim != 2 or len(placements) != config.pool:
            raise ValueError(f"the pool holds {config.pool} placements, got an array of shape {placements.shape}")
        self.config = config
        self.placements = placements
        self.outcomes: list[list[bool]] = [[] for _ in range(len(placements))]
        self.staleness = np.zeros(len(placements))
        self.rejected = np.zeros(len(placements), dtype=bool)
        self.window: list[bool] = []
        self.scale = 0.0
        self.episodes = 0

    @property
    def share(self) -> float:
        """The share of the next episodes placed from the pool."""
        return self.config.share * self.scale

    def scores(self) -> np.ndarray:
        """Each placement's score (:data:`EDGE`, :data:`UNSOLVED` or :data:`SOLVED`) from its last
        :data:`SCORE_EPISODES` episodes, those it has not had yet counting as failures (RFCL's)."""
        rates = np.array([sum(o) / SCORE_EPISODES for o in self.outcomes])
        return np.where(rates >= MASTERED, SOLVED, np.where(rates > 0, EDGE, UNSOLVED)).astype(np.float64)

    def priorities(self) -> np.ndarray:
        """The probability of each placement at the next pool draw (0 for one the task rejected)."""
        weights = (1 - STALENESS) * rank_weights(self.scores(), TEMPERATURE)
        weights += STALENESS * rank_weights(self.staleness, TEMPERATURE)
        weights[self.rejected] = 0.0
        total = weights.sum()
        return weights / total if total > 0 else weights

    def draw(self, rng: np.random.Generator) -> int | None:
        """The pool placement (index) of the next episode, or None: that episode is placed as the paper's are.

        :param rng: the curriculum's generator (one uniform draw always, a second for a pool episode).
        """
        if rng.random() >= self.share or self.rejected.all():
            return None
        index = int(rng.choice(len(self.placements), p=self.priorities()))
        self.staleness += 1
        self.staleness[index] = 0
        return index

    def record(self, index: int, success: bool) -> None:
        """Count a finished episode of pool placement ``index``.

        :param index: the placement.
        :param success: whether it reached the goal.
        """
        self.outcomes[index] = (self.outcomes[index] + [bool(success)])[-SCORE_EPISODES:]
        self.episodes += 1

    def record_other(self, success: bool) -> bool:
        """Count a finished episode placed as the paper's are; the share follows their window's success.

        :param success: whether it reached the goal.
        :return: True when this episode closed a window (the share may have changed).
        """
        rate = close_window(self.window, success, self.config.window_episodes)
        if rate is None:
            return False
        self.scale = rate
        return True

    def reject(self, index: int) -> None:
        """Never draw placement ``index`` again: the task would not place an episode there.

        :param index: the placement.
        """
        self.rejected[index] = True

    def solved_share(self) -> float:
        """The share of the pool's (accepted) placements that are solved."""
        accepted = ~self.rejected
        return float(np.mean(self.scores()[accepted] == SOLVED)) if accepted.any() else 0.0

    def state_dict(self) -> dict[str, Any]:
        """Everything that moves, as plain data (the placements too: what a resumed run checks)."""
        return {
            "placements": self.placements.tolist(), "outcomes": [list(o) for o in self.outcomes],
            "staleness": self.staleness.tolist(), "rejected": self.rejected.tolist(), "window": list(self.window),
            "scale": self.scale, "episodes": self.episodes, "share": self.share, "solved_share": self.solved_share(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output.

        :raises ValueError: if its placements are not this pool's (another seed or task).
        """
        placements = np.asarray(state["placements"], dtype=np.float64)
        if placements.shape != self.placements.shape or not np.allclose(placements, self.placements):
            raise ValueError("the saved forward curriculum has other placements than this run's pool (another seed or task)")
        self.outcomes = [[bool(x) for x in o] for o in state["outcomes"]]
        self.staleness = np.asarray(state["staleness"], dtype=np.float64)
        self.rejected = np.asarray(state["rejected"], dtype=bool)
        self.window = [bool(x) for x in state["window"]]
        self.scale = float(state["scale"])
        self.episodes = int(state["episodes"])


def from_forward_pool(info: Mapping[str, Any]) -> bool:
    """Whether a step's ``info`` (or a reset's ``options``) is of an episode placed from the forward
    curriculum's pool (its ``POOL_KEY`` entry is the placement's index, -1 or absent otherwise)."""
    return info.get(POOL_KEY, -1) >= 0


class ForwardCurriculumCallback(BaseCallback):
    """Logs ``wayex/forward_share`` (the share of the episodes the pool takes) and
    ``wayex/forward_solved`` (the share of its placements solved).

    :param pool: the curriculum's state.
    :param verbose: SB3 verbosity.
    """

    def __init__(self, pool: PlacementPool, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.pool = pool

    def _on_step(self) -> bool:
        if any(self.locals["dones"]):
            self.logger.record("wayex/forward_share", self.pool.share)
            self.logger.record("wayex/forward_solved", self.pool.solved_share())
        return True
