"""Configuration of the waypoint rewarder (paper §III-C, Eq. 2-3)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class WaypointRewardConfig:
    """How states reached online are scored against the demonstration's waypoints.

    Every field cites the part of the paper it comes from; fields the paper leaves open say so and
    give the reason for the default (docs/design.md has the measurements). The defaults here keep
    Eq. 2-3 as close to the paper as the rewarder allows; ``wayex train``
    (:class:`~wayex.training.TrainConfig`) starts from the combination that learned door-open
    instead: ``initial_threshold=0.02``, ``threshold_steps="next"``, ``near_value_slope=5``.
    """

    gamma: float = 0.99
    """Discount gamma of Eq. 3. Must equal the RL algorithm's discount, since the waypoint values
    are read as lower bounds of that algorithm's Q-values."""

    max_episode_steps: int = 150
    """l_max of Eq. 3: the episode length. A state that is not near any waypoint scores
    ``-sum_{i=1}^{l_max} gamma^i``, about the worst return an episode can have."""

    initial_threshold: float = 0.05
    """Initial value of every entry of the threshold vectors d_t (Eq. 2), in scaled feature units.
    The paper gives no number. 5 cm here: with the paper's far-value cliff (``near_value_slope=0``)
    most states are near no waypoint at the prototype's 2 cm and the agent learns slowly; with the
    graded near value, 2 cm (``wayex train``'s default) keeps the boxes from accepting what the
    demo never did (docs/design.md)."""

    threshold_step_multiplier: float = 2.0
    """Not in the paper. If > 0, waypoint t's threshold on feature k starts at
    ``max(initial_threshold, threshold_step_multiplier * step_k(t))`` where ``step_k(t)`` is the
    larger of the demo's own moves on feature k into and out of waypoint t. Fast parts of the demo
    then get regions that overlap their neighbours' instead of leaving gaps between them.
    0 gives the paper's uniform initial thresholds."""

    threshold_steps: str = "both"
    """Not in the paper. Which of the demo's moves set ``step_k(t)`` above: ``both`` (the larger of
    the moves into and out of waypoint t) or ``next`` (the move out of it, towards t + 1, only).
    With ``both`` a waypoint the demo jumps into gets a box as wide as the jump: on
    pick-and-place the grasp waypoint's finger threshold is 0.076 for a jump of 0.038, and its
    box accepts an empty, closed gripper 4 cm above the block. With ``next`` each box stretches
    towards the waypoint after it, and the one the demo jumps into is as tight as the demo is
    slow there (docs/design.md)."""

    threshold_growth: float = 0.001
    """eps of §III-C: added to every entry of d_t when waypoint t is missed
    ``misses_before_growth`` times in a row."""

    misses_before_growth: int = 10
    """§III-C: consecutive misses (the waypoint is the nearest one but the state is not within its
    thresholds) before that waypoint's thresholds grow by ``threshold_growth``."""

    growth_window: int | None = 5
    """Not in the paper. A miss counts towards growth only if the episode's last proximal waypoint
    is one of the ``growth_window`` waypoints just before the missed one: the agent is following the
    demo and narrowly misses its next box. None: every miss counts (the paper's rule), which lets
    a state the demo never passed through grow a far-ahead waypoint's box until it counts as
    proximal (docs/design.md)."""

    max_threshold_growth: float | None = 1.0
    """Not in the paper. Thresholds never grow past this multiple of their initial value; 1.0 (the
    default) turns growth off, None is the paper's unbounded rule. Growth rewards wherever the
    agent lingers near a waypoint it cannot reach: on door-open, pressing the handle from the wrong
    side (waypoint 39) or over-shooting past it (waypoints 32-34) until the dead end counts as
    proximal, and the agent parks there (docs/design.md)."""

    near_value_slope: float = 0.0
    """Not in the paper (0, the default, is Eq. 3). A state that is not within its nearest
    waypoint's box but only ``e`` box-widths outside it (largest over features) scores
    ``max(far_value, r(t) - near_value_slope * e)`` instead of the far value, so that the value
    falls off with the distance from the demo rather than in one cliff."""

    near_value_radius: float | None = None
    """Not in the paper (None, the default: no limit but the far value). Needs ``near_value_slope``
    > 0. A state more than this many box-widths outside its waypoint's box (``e`` above) scores
    the far value. Without it the near value reaches the far value only at
    ``e = (r(t) - far_value) / near_value_slope``, which grows along the demo (about 4 box-widths
    at a Meta-World demo's start, 12 near its end), so a state far off the demo on one feature
    still counts as near a late waypoint. On peg-insert-side and assembly the long runs drag
    the object along the table towards the goal, 6 box-widths below the demo's lift, at a near
    value of the demo's late waypoints. Measured at 2.5 on both tasks: no drag, and slower along
    the demo than without it (docs/design.md)."""

    near_window: int | None = None
    """Not in the paper (None, the default: every waypoint). Needs ``near_value_slope`` > 0. A state
    near (not within) waypoint t gets the near value only if ``t <= last_proximal + near_window``,
    ``last_proximal`` being the last waypoint whose box the episode has been in; otherwise, and
    before the episode has been in any box, it gets the far value. Motivation: the nearest
    waypoint of a state can lie far ahead of the episode's progress. On rs-lift, a hand hovering
    over the cube with its fingers closed is nearest the demo's last waypoints (the cube in the
    closed fingers), at a near value of -4 to -9, where following the demo down with open
    fingers scores -28 to -11; the policy hovered there for the rest of training
    (docs/design.md, "The far value is a plateau"). The window makes the near value a reward for the next few waypoints only,
    as ``growth_window`` does for threshold growth. The gate depends on the episode so far: see
    :meth:`~wayex.reward.WaypointRewarder.score` for scoring outside an episode."""

    near_beyond_window: str = "far"
    """Not in the paper. What a state near a waypoint past ``near_window`` scores: ``far`` (the
    default) the far value; ``frontier`` the near value of the window's last waypoint
    ``c = max(last_proximal + near_window, 0)`` (``last_proximal`` -1 before any box), measured from
    c's own box: ``max(far_value, r(c) - near_value_slope * e_c)``, ``e_c`` >= 0 the box-widths
    outside it. Motivation: with ``far``, on the 90-state Meta-World demos one narrowly missed box
    sends every waypoint past the window to the far value, and the policy that has stepped over
    the window's end gets no direction back (peg-insert-side: best waypoint 40 with a window of 5,
    58 without, docs/design.md, "The far value is a plateau"). ``frontier`` keeps the window's cap on what a shortcut can pay,
    without the cliff: the value points at the next boxes to reach. Measured on both tasks: no
    better than ``far`` (docs/design.md)."""

    inside_value_slope: float = 0.0
    """Not in the paper (0, the default, is Eq. 3: the value is flat inside a box). A proximal
    state scores ``r(t) - inside_value_slope * rho``, where ``rho`` in [0, 1] is its RMS offset
    from waypoint t in box half-widths, so that inside the box the value still points at the
    demo's own state. Motivation: on door-open the agent reaches the contact waypoints at
    box-accepted poses from which the door cannot be opened (4 cm past the handle, or on its
    side) and the flat value does not tell them apart (docs/design.md, "The far value is a plateau"). Keep it below the step
    between neighbouring waypoint values (about gamma^(T-t)) so that the order of waypoints wins."""

    inside_progress: float = 0.0
    """Not in the paper (0, the default, is Eq. 3: the value is flat inside a box). A state inside
    waypoint t's box scores ``r(t) + inside_progress * lam * (r(t + 1) - r(t))``, where ``lam`` in
    [0, 1] is how far its projection onto the demo's step from waypoint t to t + 1 has come, so
    that inside a box the value points at the next waypoint. Motivation: on pick-and-place the
    agent grasped the block and held it, inside the grasp waypoint's box, for the rest of the
    episode; nothing in the flat value said which way the carry went (docs/design.md, "The far value is a plateau"). In
    [0, 1], so that no state of waypoint t's box scores above r(t + 1) and the order of the
    waypoints stays."""

    retarget: bool = False
    """Not in the paper (False, the default: every episode is scored against the demo's own
    states, Eq. 2). True: an episode that starts at a placement of its own is scored against the
    demo's path carried over to that start. Each feature on which the demo's start and goal differ
    by more than the goal box's threshold is mapped affinely, with the demo's goal value fixed:
    ``w'_t = w_T + (w_t - w_T) * s`` with ``s = (x_0 - w_T) / (w_0 - w_T)``, its box widened by
    ``max(1, |s|)``. A feature the demo ends where it starts is shifted by ``x_0 - w_0``, the
    shift fading to 0 along the demo's path length. The demo's own start is left as it is, and so
    is an episode that starts from a demo state (``--demo-starts``). Motivation: on pick-and-place
    the features ``object - goal`` differ between placements by up to 0.45 m, against 2 cm boxes:
    of the expert's episodes from other placements, 0-6 % of the states lie in a box of the demo,
    and 18-100 % in a retargeted one (demo seeds 0-2). Off by default: with it, pick-and-place
    seed 1 learnt the demo sooner but no other placement (docs/design.md, "Retargeting the demo")."""

    def __post_init__(self) -> None:
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"gamma must be in (0, 1), got {self.gamma}")
        if self.max_episode_steps < 1:
            raise ValueError(f"max_episode_steps (l_max) must be >= 1, got {self.max_episode_steps}")
        if self.threshold_steps not in ("both", "next"):
            raise ValueError(f"threshold_steps must be 'both' or 'next', got {self.threshold_steps!r}")
        for name in ("initial_threshold", "threshold_growth", "threshold_step_multiplier", "near_value_slope",
                     "inside_value_slope"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        if not 0.0 <= self.inside_progress <= 1.0:
            raise ValueError(f"inside_progress must be in [0, 1], got {self.inside_progress}")
        if self.initial_threshold == 0.0 and self.threshold_step_multiplier == 0.0:
            raise ValueError("initial_threshold and threshold_step_multiplier are both 0: no state could ever be proximal")
        if self.max_threshold_growth is not None and not self.max_threshold_growth >= 1.0:
            raise ValueError(f"max_threshold_growth must be >= 1 (or None for no cap), got {self.max_threshold_growth}")
        if self.near_window is not None and self.near_window < 0:
            raise ValueError(f"near_window must be >= 0 (or None: every waypoint), got {self.near_window}")
        radius = self.near_value_radius
        if radius is not None and not (math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"near_value_radius must be a finite number >= 0 (or None: no limit), got {radius}")
        if radius is not None and self.near_value_slope == 0.0:
            raise ValueError("near_value_radius limits the near value, and near_value_slope = 0 gives none: "
                             "set both or neither")
        if self.near_beyond_window not in ("far", "frontier"):
            raise ValueError(f"near_beyond_window must be 'far' or 'frontier', "
                             f"got {self.near_beyond_window!r}")
        if self.near_window is not None and self.near_value_slope == 0.0:
            raise ValueError("near_window gates the near value, and near_value_slope = 0 gives none: set both or neither")
        if self.growth_window is not None and self.growth_window < 1:
            raise ValueError(f"growth_window must be >= 1 (or None: every miss counts), got {self.growth_window}")
        if self.misses_before_growth < 1:
            raise ValueError(f"misses_before_growth must be >= 1, got {self.misses_before_growth}")

    @property
    def far_value(self) -> float:
        """Eq. 3, second case: ``-sum_{i=1}^{l_max} gamma^i``."""
        g = self.gamma
        return -g * (1.0 - g**self.max_episode_steps) / (1.0 - g)
