"""The waypoint rewarder: scores a state by the demonstration waypoint it is near (§III-C).

Pure numpy: it knows nothing of Gymnasium or stable-baselines3. A wrapper feeds it the features of
every state the agent reaches; it returns the waypoint value of Eq. 3 and adapts its thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from wayex.reward.config import WaypointRewardConfig


def waypoint_values(num_waypoints: int, gamma: float) -> np.ndarray:
    """Eq. 3, first case, for every waypoint of a demo of ``num_waypoints`` states s*_0..s*_T.

    Counting chosen so that the values are the Bellman values of the sparse reward along the demo
    (tested on the grid world): a transition pays -1 unless it reaches the goal, where it pays 0 and
    the episode ends. From waypoint t the demo needs T - t transitions, of which the last is free,
    so ``r(t) = -sum_{i=0}^{n_t - 1} gamma^i`` with ``n_t = max(T - t - 1, 0)``. That is Eq. 3 with
    its upper limit read as ``l_D - t`` for ``l_D = T - 2``; taking ``l_D = T`` literally would give
    -1 - gamma - gamma^2 at the goal, where the Bellman value is 0.

    :param num_waypoints: T + 1, the number of demo states (>= 2).
    :param gamma: the discount.
    :return: float64 array of shape (T + 1,), increasing to 0 at the goal.
    """
    if num_waypoints < 2:
        raise ValueError(f"a demonstration needs at least 2 states, got {num_waypoints}")
    last = num_waypoints - 1
    remaining_costs = np.maximum(last - np.arange(num_waypoints) - 1, 0)
    return 0.0 - (1.0 - gamma**remaining_costs) / (1.0 - gamma)  # 0.0 - x: no -0.0 at the goal


@dataclass(frozen=True)
class WaypointScore:
    """What the rewarder says of one state."""

    index: int
    """t: the index of the nearest waypoint (L2 in scaled feature space)."""
    proximal: bool
    """hasProxWP: every feature is within waypoint t's threshold."""
    value: float
    """r of Eq. 3: the waypoint value if proximal, the far value otherwise."""


@dataclass(frozen=True)
class _Path:
    """The waypoints an episode is scored against (scaled units), with what scoring needs of them."""

    waypoints: np.ndarray
    """(T + 1, K)."""
    width_factor: np.ndarray
    """(K,): each box's thresholds are multiplied by this (1 but where a retargeted path stretches)."""
    sq_norms: np.ndarray
    steps_out: np.ndarray
    """The demo's step out of each waypoint, for inside_progress; the goal (and a pause) has none."""
    inv_step_sq: np.ndarray

    @classmethod
    def of(cls, waypoints: np.ndarray, width_factor: np.ndarray) -> _Path:
        steps_out = np.vstack([np.diff(waypoints, axis=0), np.zeros((1, waypoints.shape[1]))])
        step_sq = np.einsum("ij,ij->i", steps_out, steps_out)
        return cls(
            waypoints=waypoints, width_factor=width_factor, sq_norms=np.einsum("ij,ij->i", waypoints, waypoints),
            steps_out=steps_out, inv_step_sq=np.divide(1.0, step_sq, out=np.zeros_like(step_sq), where=step_sq > 0.0),
        )


class WaypointRewarder:
    """Nearest-waypoint search, per-waypoint thresholds with growth on misses, and Eq. 3 values.

    >>> import numpy as np
    >>> demo = np.array([[0.0], [0.1], [0.2], [0.3]])
    >>> rewarder = WaypointRewarder(demo_features=demo, config=WaypointRewardConfig(
    ...     gamma=0.5, max_episode_steps=4, initial_threshold=0.02, threshold_step_multiplier=0.0))
    >>> score = rewarder.compute(np.array([0.19]))
    >>> score.index, score.proximal, score.value
    (2, True, 0.0)
    >>> rewarder.compute(np.array([0.05])).value  # between waypoints: far value
    -0.9375

    :param demo_features: the demonstration's states, shape (T + 1, K), already in feature form.
    :param config: thresholds, growth rule and discount.
    :param feature_scale: per-feature weights applied before any distance or threshold test, shape
        (K,); None means all ones. Lets a feature with a large range (a gripper opening) not
        outweigh centimetre-scale positions.
    """

    def __init__(
        self,
        *,
        demo_features: np.ndarray,
        config: WaypointRewardConfig,
        feature_scale: np.ndarray | None = None,
    ) -> None:
        demo = np.asarray(demo_features, dtype=np.float64)
        if demo.ndim != 2 or demo.shape[0] < 2:
            raise ValueError(f"demo_features must have shape (T + 1 >= 2, K), got {demo.shape}")
        if not np.all(np.isfinite(demo)):
            raise ValueError("demo_features contain NaN or inf")
        num_features = demo.shape[1]
        scale = np.ones(num_features) if feature_scale is None else np.asarray(feature_scale, dtype=np.float64)
        if scale.shape != (num_features,) or np.any(scale <= 0) or not np.all(np.isfinite(scale)):
            raise ValueError(f"feature_scale must be {num_features} finite positive numbers, got {scale}")
        self.config = config
        self.feature_scale = scale
        self.waypoints = demo * scale
        self.values = waypoint_values(len(demo), config.gamma)
        self._demo_path = _Path.of(self.waypoints, np.ones(num_features))
        self._episode_path = self._demo_path
        self._value_gain = np.append(np.diff(self.values), 0.0)
        self.far_value = config.far_value
        self.initial_thresholds = self._initial_thresholds()
        # what retargeting needs of the demo alone, once: which features it moves from start to
        # goal (beyond the goal box's threshold), and how far along its path each waypoint lies
        self._span = self.waypoints[0] - self.waypoints[-1]
        self._mapped = np.abs(self._span) > self.initial_thresholds[-1]
        path_length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1))])
        self._progress = path_length / path_length[-1] if path_length[-1] > 0 else np.linspace(0.0, 1.0, len(demo))
        self.thresholds = self.initial_thresholds.copy()
        self.miss_counts = np.zeros(len(demo), dtype=np.int64)
        self.growth_counts = np.zeros(len(demo), dtype=np.int64)
        self.last_proximal: int | None = None

    @property
    def num_waypoints(self) -> int:
        """T + 1."""
        return len(self.waypoints)

    def _initial_thresholds(self) -> np.ndarray:
        cfg = self.config
        thresholds = np.full(self.waypoints.shape, cfg.initial_threshold)
        if cfg.threshold_step_multiplier > 0.0:
            steps = np.abs(np.diff(self.waypoints, axis=0))
            if cfg.threshold_steps == "next":
                step = np.vstack([steps, np.zeros_like(steps[-1:])])  # the goal has no move out of it
            else:  # both: the larger of the moves into and out of each waypoint
                step = np.maximum(np.vstack([steps[:1], steps]), np.vstack([steps, steps[-1:]]))
            thresholds = np.maximum(thresholds, cfg.threshold_step_multiplier * step)
        return thresholds

    def reset(self, start_features: np.ndarray | None = None) -> None:
        """Start a new episode: forget the episode's last proximal waypoint.

        Thresholds and miss counters are learned over the whole run and survive; see :meth:`forget`.

        :param start_features: the episode's first state (unscaled, shape (K,)), where the episode
            starts at a placement of its own; with ``config.retarget`` its states are scored against
            the demo's path carried over to it (:meth:`retargeted_waypoints`). None (an episode
            that starts from a demo state, or no retargeting): against the demo's own states.
        """
        self.last_proximal = None
        self._episode_path = self._path_from(start_features)

    def _path_from(self, start_features: np.ndarray | None) -> _Path:
        if start_features is None or not self.config.retarget:
            return self._demo_path
        waypoints, width_factor = self._retargeted(self._scaled(start_features)[0])
        return _Path.of(waypoints, width_factor)

    def _retargeted(self, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        demo, goal, mapped = self.waypoints, self.waypoints[-1], self._mapped
        stretch = np.divide(start - goal, self._span, out=np.ones_like(self._span), where=mapped)
        affine = goal + (demo - goal) * stretch
        shifted = demo + np.outer(1.0 - self._progress, start - demo[0])
        return np.where(mapped, affine, shifted), np.where(mapped, np.maximum(1.0, np.abs(stretch)), 1.0)

    def retargeted_waypoints(self, start_features: np.ndarray) -> np.ndarray:
        """The waypoints (scaled units, shape (T + 1, K)) that an episode starting at
        ``start_features`` is scored against with ``config.retarget``: the demo's path carried over
        to that start, ending at the demo's goal values (see
        :attr:`~wayex.reward.WaypointRewardConfig.retarget`). The demo's own start gives its own states.

        >>> import numpy as np
        >>> demo = np.array([[0.4], [0.2], [0.0]])
        >>> rewarder = WaypointRewarder(demo_features=demo, config=WaypointRewardConfig(
        ...     initial_threshold=0.02, threshold_step_multiplier=0.0, retarget=True))
        >>> rewarder.retargeted_waypoints(np.array([0.8]))[:, 0].tolist()
        [0.8, 0.4, 0.0]

        :param start_features: an episode's first state, unscaled, shape (K,).
        """
        return self._retargeted(self._scaled(start_features)[0])[0]

    def forget(self) -> None:
        """Forget everything learned online: thresholds and miss counters back to their start."""
        self.last_proximal = None
        self._episode_path = self._demo_path
        self.thresholds = self.initial_thresholds.copy()
        self.miss_counts[:] = 0
        self.growth_counts[:] = 0

    def _scaled(self, features: np.ndarray) -> np.ndarray:
        return np.atleast_2d(np.asarray(features, dtype=np.float64)) * self.feature_scale

    def _nearest_scaled(self, x: np.ndarray, path: _Path | None = None) -> tuple[np.ndarray, np.ndarray]:
        path = self._demo_path if path is None else path
        sq = np.einsum("ij,ij->i", x, x)[:, None] - 2.0 * (x @ path.waypoints.T) + path.sq_norms[None, :]
        idx = np.argmin(sq, axis=1)
        return idx, np.maximum(sq[np.arange(len(x)), idx], 0.0)

    def nearest(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest waypoint of each state, without touching the rewarder's state.

        Uses ``|x|^2 - 2 x.w + |w|^2`` (one matmul) rather than a (N, T, K) broadcast.

        :param features: shape (K,) or (N, K), unscaled.
        :return: (indices, squared distances in scaled units), each of shape (N,).
        """
        return self._nearest_scaled(self._scaled(features))

    def is_proximal(self, features: np.ndarray, indices: np.ndarray) -> np.ndarray:
        """hasProxWP of Eq. 2: every feature within the waypoint's own threshold.

        :param features: shape (N, K), unscaled.
        :param indices: the waypoint to compare each state with, shape (N,).
        """
        return np.all(np.abs(self._scaled(features) - self.waypoints[indices]) <= self.thresholds[indices], axis=1)

    def score(
        self, features: np.ndarray, *, last_proximal: int | np.ndarray | None = None, start_features: np.ndarray | None = None
    ) -> list[WaypointScore]:
        """Eq. 3 for each state, without updating thresholds or counters.

        :param features: shape (K,) or (N, K), unscaled.
        :param last_proximal: with ``config.near_window`` set, the last waypoint whose box each
            state's episode has been in before it (one int for all, or shape (N,); None or a
            negative entry: none yet), which gates the near value as :meth:`compute` does
            (``near_beyond_window``); ignored without ``near_window``.
        :param start_features: with ``config.retarget``, the first state of each state's episode
            (shape (K,) for all, or (N, K); unscaled), whose retargeted path scores it as
            :meth:`reset` would; None: the demo's own states.
        """
        x = self._scaled(features)
        if start_features is None or not self.config.retarget:
            return self._score_batch(x, self._demo_path, last_proximal)
        starts = np.asarray(start_features, dtype=np.float64)
        if starts.ndim == 1:  # one episode's states: one path for all
            return self._score_batch(x, self._path_from(starts), last_proximal)
        starts = np.broadcast_to(starts, x.shape)
        reached = np.broadcast_to(-1 if last_proximal is None else np.asarray(last_proximal), (len(x),))
        return [
            self._score_batch(x[row : row + 1], self._path_from(starts[row]), reached[row : row + 1])[0] for row in range(len(x))
        ]

    def _score_batch(self, x: np.ndarray, path: _Path, last_proximal: int | np.ndarray | None) -> list[WaypointScore]:
        idx, _ = self._nearest_scaled(x, path)
        offsets = np.abs(x - path.waypoints[idx])
        widths = self.thresholds[idx] * path.width_factor
        prox = np.all(offsets <= widths, axis=1)
        vals = np.where(prox, self.values[idx], self.far_value)
        inside = self.config.inside_value_slope
        if inside > 0.0:
            rho = np.sqrt(np.mean(np.square(offsets / widths), axis=1))
            vals = np.where(prox, vals - inside * rho, vals)
        progress = self.config.inside_progress
        if progress > 0.0:
            along = np.einsum("ij,ij->i", x - path.waypoints[idx], path.steps_out[idx]) * path.inv_step_sq[idx]
            vals = np.where(prox, vals + progress * np.clip(along, 0.0, 1.0) * self._value_gain[idx], vals)
        slope = self.config.near_value_slope
        if slope > 0.0:
            scored, gated_far = idx, np.zeros(idx.shape, dtype=bool)
            window = self.config.near_window
            if window is not None:  # the batched twin of _near_scored_waypoint
                reached = np.broadcast_to(-1 if last_proximal is None else np.asarray(last_proximal), idx.shape)
                if self.config.near_beyond_window == "frontier":
                    scored = np.minimum(idx, np.maximum(np.maximum(reached, -1) + window, 0))
                else:
                    gated_far = (reached < 0) | (idx > reached + window)
            if scored is idx:  # measured from the nearest box, as inside it: reuse its offsets
                near_offsets, near_widths = offsets, widths
            else:  # frontier waypoints: measured from their own boxes
                near_offsets = np.abs(x - path.waypoints[scored])
                near_widths = self.thresholds[scored] * path.width_factor
            excess = np.maximum(np.max((near_offsets - near_widths) / near_widths, axis=1), 0.0)
            radius = self.config.near_value_radius
            if radius is not None:
                gated_far = gated_far | (excess > radius)
            near = np.where(gated_far, self.far_value, np.maximum(self.far_value, self.values[scored] - slope * excess))
            vals = np.where(prox, vals, near)
        return [WaypointScore(int(i), bool(p), float(v)) for i, p, v in zip(idx, prox, vals)]

    def _near_scored_waypoint(self, nearest: int, last_proximal: int | None) -> int | None:
        """The waypoint whose box a state near (not within) waypoint ``nearest`` is measured from
        for the near value, under ``near_window``; None: the far value."""
        window = self.config.near_window
        if window is None:
            return nearest
        reached = -1 if last_proximal is None else last_proximal
        if self.config.near_beyond_window == "frontier":
            return min(nearest, max(reached + window, 0))
        return nearest if 0 <= reached and nearest <= reached + window else None

    def _score_one(self, x: np.ndarray) -> WaypointScore:
        """:meth:`score` of one scaled state, in 1-D operations: it runs on every env step, and the
        batched path's per-call overhead (about 3x this one's) is a noticeable share of a
        sub-millisecond Meta-World step (``benchmarks/env_speed.py``)."""
        path = self._episode_path
        t = int(np.argmin(path.sq_norms - 2.0 * (path.waypoints @ x)))  # |x|^2 does not change the argmin
        offsets = np.abs(x - path.waypoints[t])
        widths = self.thresholds[t] * path.width_factor
        proximal = bool(np.all(offsets <= widths))
        cfg = self.config
        if proximal:
            value = float(self.values[t])
            if cfg.inside_value_slope > 0.0:
                value -= cfg.inside_value_slope * float(np.sqrt(np.mean(np.square(offsets / widths))))
            if cfg.inside_progress > 0.0:
                along = float((x - path.waypoints[t]) @ path.steps_out[t]) * path.inv_step_sq[t]
                value += cfg.inside_progress * min(max(along, 0.0), 1.0) * float(self._value_gain[t])
        else:
            value = self.far_value
            scored = self._near_scored_waypoint(t, self.last_proximal) if cfg.near_value_slope > 0.0 else None
            if scored is not None:
                if scored != t:  # a frontier waypoint: measured from its own box
                    offsets, widths = np.abs(x - path.waypoints[scored]), self.thresholds[scored] * path.width_factor
                excess = max(float(np.max((offsets - widths) / widths)), 0.0)
                if cfg.near_value_radius is None or excess <= cfg.near_value_radius:
                    value = max(self.far_value, float(self.values[scored]) - cfg.near_value_slope * excess)
        return WaypointScore(t, proximal, value)

    def compute(self, features: np.ndarray) -> WaypointScore:
        """Score one state reached online and update the miss counter of its nearest waypoint.

        A hit resets that waypoint's counter. A miss counts when the episode's last proximal waypoint
        lies within ``growth_window`` waypoints before the missed one (always, for None); the
        ``misses_before_growth``-th consecutive counted miss grows its thresholds by
        ``threshold_growth`` (up to ``max_threshold_growth`` times their initial value) and
        restarts the count. Call :meth:`reset` at the start of every episode.

        :param features: one state's features, shape (K,), unscaled.
        """
        x = np.asarray(features, dtype=np.float64)
        if x.shape != (self.waypoints.shape[1],):
            raise ValueError(f"expected features of shape ({self.waypoints.shape[1]},), got {x.shape}")
        result = self._score_one(x * self.feature_scale)
        t = result.index
        window = self.config.growth_window
        if result.proximal:
            self.miss_counts[t] = 0
            self.last_proximal = t
        elif window is None or (self.last_proximal is not None and t - window <= self.last_proximal < t):
            self.miss_counts[t] += 1
            if self.miss_counts[t] >= self.config.misses_before_growth:
                grown = self.thresholds[t] + self.config.threshold_growth
                if self.config.max_threshold_growth is not None:
                    grown = np.minimum(grown, self.config.max_threshold_growth * self.initial_thresholds[t])
                if np.any(grown > self.thresholds[t]):
                    self.growth_counts[t] += 1
                self.thresholds[t] = grown
                self.miss_counts[t] = 0
        return result

    def state_dict(self) -> dict[str, Any]:
        """Everything learned online, as arrays (for ``np.savez``)."""
        return {
            "thresholds": self.thresholds.copy(),
            "miss_counts": self.miss_counts.copy(),
            "growth_counts": self.growth_counts.copy(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned.

        :param state: mapping with ``thresholds``, ``miss_counts`` and ``growth_counts``.
        """
        thresholds = np.asarray(state["thresholds"], dtype=np.float64)
        if thresholds.shape != self.thresholds.shape:
            raise ValueError(
                f"saved thresholds have shape {thresholds.shape}, this demo needs {self.thresholds.shape}: "
                "the rewarder state belongs to another demonstration"
            )
        self.thresholds = thresholds.copy()
        self.miss_counts = np.asarray(state["miss_counts"], dtype=np.int64).copy()
        self.growth_counts = np.asarray(state["growth_counts"], dtype=np.int64).copy()
