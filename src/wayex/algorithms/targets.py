"""The WayEx critic target R = max(r, gamma * critic(s')) of Alg. 1 / §III-D, written once.

SAC, TD3, DDPG and TQC carry it: each computes its own next-state value V'(s') (with its own
entropy term, clipping or quantiles) and passes it here.
"""

from __future__ import annotations

from enum import Enum

import torch as th


class TargetMode(str, Enum):
    """How the waypoint value and the critic are combined. The paper does not say (docs/design.md).

    ``bound``: ``y = r + gamma (1 - d) max(W(s'), V'(s'))``, i.e. the Bellman target
    ``r + gamma (1 - d) V'(s')`` lower-bounded by the waypoint floor ``r + gamma (1 - d) W(s')``,
    where W(s') is Eq. 3 of the state the transition reaches. The floor is what following the demo
    from s' would return, so it is a sound lower bound of Q(s, a), and it depends on the action
    through s'.

    ``paper``: Alg. 1 literally, ``y = max(W(s), gamma (1 - d) V'(s'))`` with W(s) the waypoint
    value of the state the transition leaves. It has no -1 step cost, so where the floor is not
    active the critic only discounts and drifts upward (seen: -42 to -4), and the floor W(s) is the
    same for every action.

    ``reward``: R of §III-C read as the *reward* ("the final reward R"): every transition earns
    ``R = W(s')`` and the critic learns the ordinary Bellman target ``y = (1 - gamma) R +
    gamma (1 - d) V'(s')``; a true termination (success) earns 0. The factor ``1 - gamma`` keeps Q,
    the discounted average of future R, in the units of W, so that V' and W can be compared. Where
    s' is proximal to no waypoint and ``far_bootstrap`` is on, R is the paper's
    ``max(W(s'), gamma V'(s'))``. Unlike the two floors, this reading charges a policy for every
    step it spends short of the goal: lingering at waypoint t costs W(t) per step, while a floor
    values lingering at t as highly as following the demo from t.
    """

    BOUND = "bound"
    PAPER = "paper"
    REWARD = "reward"


class FloorOn(str, Enum):
    """Which transitions the waypoint floor of the ``bound`` target bounds (not in the paper).

    ``every`` (the paper): every transition's target is at least its floor.

    ``advance``: only a transition into the box of a waypoint beyond every box its episode had
    been in before (``info["waypoint_advanced"]``); every other transition learns the plain
    Bellman target. Why: under ``every`` a state that stays in box t is valued at what following
    the demo from t returns, however long the policy stays there, so that a policy parked at a box
    halfway along the demo is valued as highly as one that finishes off the boxes; on door-open the
    policies that had solved the full distribution collapsed to parking (docs/results.md, "The
    collapse after the peak"). Under ``advance`` the floor pays for reaching a new box once, and
    what follows is valued by what the policy then does.
    """

    EVERY = "every"
    ADVANCE = "advance"


def waypoint_floor(
    mode: TargetMode | str,
    *,
    rewards: th.Tensor,
    dones: th.Tensor,
    discounts: th.Tensor | float,
    waypoint_values: th.Tensor,
    waypoint_values_prev: th.Tensor,
) -> th.Tensor:
    """The waypoint part of the target: what the critic learns alone during the warm-up.

    :param mode: the reading of Alg. 1.
    :param rewards: task rewards r, shape (B, 1).
    :param dones: 1 for true terminations (not time-outs), shape (B, 1).
    :param discounts: gamma (or gamma^n for n-step buffers).
    :param waypoint_values: W(s_{n+1}), shape (B, 1).
    :param waypoint_values_prev: W(s_n), shape (B, 1).
    """
    mode = TargetMode(mode)
    if mode is TargetMode.BOUND:
        return rewards + (1.0 - dones) * discounts * waypoint_values
    if mode is TargetMode.REWARD:
        # the value of earning W(s') for ever (0 after a success): the warm-up's "r alone"
        per_step = (1.0 - dones) * waypoint_values
        return (1.0 - discounts) * per_step + (1.0 - dones) * discounts * per_step
    return waypoint_values_prev


def wayex_target(
    mode: TargetMode | str,
    *,
    rewards: th.Tensor,
    dones: th.Tensor,
    discounts: th.Tensor | float,
    next_values: th.Tensor,
    waypoint_values: th.Tensor,
    waypoint_values_prev: th.Tensor,
    warming_up: bool,
    waypoint_proximal: th.Tensor | None = None,
    far_bootstrap: bool = True,
    floor_on: FloorOn | str = FloorOn.EVERY,
    waypoint_advanced: th.Tensor | None = None,
) -> th.Tensor:
    """The critic target of WayEx for a batch.

    :param mode: the reading of Alg. 1 (:class:`TargetMode`).
    :param rewards: task rewards r, shape (B, 1).
    :param dones: 1 for true terminations, shape (B, 1).
    :param discounts: gamma (or per-sample discounts).
    :param next_values: the algorithm's V'(s') from its target networks (SAC: min of the target
        critics minus the entropy term), shape (B, 1), or (B, N) for a distributional critic (one
        column per target quantile, TQC); the result then has shape (B, N), except during the
        warm-up, when it is the (B, 1) floor.
    :param waypoint_values: W(s_{n+1}), shape (B, 1).
    :param waypoint_values_prev: W(s_n), shape (B, 1).
    :param warming_up: during the first updates (Alg. 1: 1000 steps) the critic learns from the
        waypoint floor alone.
    :param waypoint_proximal: 1 where s_{n+1} was proximal to its nearest waypoint, shape (B, 1);
        needed when ``far_bootstrap`` is False.
    :param far_bootstrap: True (the paper): every transition may bootstrap from the critic. False:
        a transition into a state near no waypoint learns the floor alone (the far value), so that
        the critic cannot extrapolate demo values into regions no waypoint vouches for.
    :param floor_on: which transitions the floor bounds once the warm-up is over (:class:`FloorOn`);
        ``advance`` needs the ``bound`` reading and ``waypoint_advanced``.
    :param waypoint_advanced: 1 where s_{n+1} was in a box beyond every box its episode had been in
        before, shape (B, 1); needed for ``floor_on="advance"``.
    """
    floor_on = FloorOn(floor_on)
    if floor_on is FloorOn.ADVANCE and TargetMode(mode) is not TargetMode.BOUND:
        # paper's bootstrap has no step cost: a parked policy's values would drift up, not down
        raise ValueError('floor_on="advance" gates the floor of the target bound only')
    floor = waypoint_floor(
        mode,
        rewards=rewards,
        dones=dones,
        discounts=discounts,
        waypoint_values=waypoint_values,
        waypoint_values_prev=waypoint_values_prev,
    )
    if warming_up:
        return floor
    mode = TargetMode(mode)
    if mode is TargetMode.REWARD:
        return _reward_reading_target(
            dones=dones,
            discounts=discounts,
            next_values=next_values,
            waypoint_values=waypoint_values,
            waypoint_proximal=waypoint_proximal,
            far_bootstrap=far_bootstrap,
        )
    if mode is TargetMode.BOUND:
        bootstrap = rewards + (1.0 - dones) * discounts * next_values
    else:
        bootstrap = (1.0 - dones) * discounts * next_values
    target = th.maximum(floor, bootstrap)
    if floor_on is FloorOn.ADVANCE:
        if waypoint_advanced is None:
            raise ValueError('floor_on="advance" needs waypoint_advanced')
        target = th.where(waypoint_advanced > 0, target, bootstrap)
    if far_bootstrap:
        return target
    if waypoint_proximal is None:
        raise ValueError("far_bootstrap=False needs waypoint_proximal")
    keep = th.maximum(waypoint_proximal, dones) > 0
    return th.where(keep, target, floor)


def _reward_reading_target(
    *,
    dones: th.Tensor,
    discounts: th.Tensor | float,
    next_values: th.Tensor,
    waypoint_values: th.Tensor,
    waypoint_proximal: th.Tensor | None,
    far_bootstrap: bool,
) -> th.Tensor:
    if waypoint_proximal is None:
        raise ValueError("the reward reading needs waypoint_proximal")
    reward = waypoint_values
    if far_bootstrap:
        far = waypoint_proximal <= 0
        reward = th.where(far, th.maximum(waypoint_values, discounts * next_values), waypoint_values)
    reward = (1.0 - dones) * reward
    return (1.0 - discounts) * reward + (1.0 - dones) * discounts * next_values


def terminated_return_bound(
    target: th.Tensor,
    *,
    mc_returns: th.Tensor,
    tail_discounts: th.Tensor,
    mc_valid: th.Tensor,
) -> th.Tensor:
    """``max(target, G_t)`` where the transition's own episode ended by a true termination, else ``target``.

    MCAC's bound (Wilcox et al. 2022) on the agent's own episodes, without the demo's actions and
    without MCAC's bootstrapped tail: only an episode that ended by a true termination (on the
    wayex tasks, a success) has a return-to-go G_t that is the discounted sum of rewards actually
    earned to the end, a sound lower bound of Q(s_t, a_t) for the behaviour that earned it. A truncated episode's bound would need
    V'(s_L) from the critic, which the waypoint floor already lifts; so it is left to the
    Bellman target.

    :param target: the WayEx target, shape (B, 1) or (B, N).
    :param mc_returns: G_t of each transition's episode, shape (B, 1).
    :param tail_discounts: 0 where the episode terminated (gamma^(L-t) where it was truncated), shape (B, 1).
    :param mc_valid: 1 where the episode has ended, shape (B, 1).
    """
    terminated = (mc_valid > 0) & (tail_discounts == 0)
    return th.where(terminated, th.maximum(target, mc_returns), target)

