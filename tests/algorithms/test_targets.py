from __future__ import annotations

import pytest
import torch as th

from wayex.algorithms.targets import FloorOn, TargetMode, terminated_return_bound, waypoint_floor, wayex_target


def batch():
    # rows: floor active (critic pessimistic), critic active, terminal transition, time-out (done = 0)
    return dict(
        rewards=th.tensor([[-1.0], [-1.0], [0.0], [-1.0]]),
        dones=th.tensor([[0.0], [0.0], [1.0], [0.0]]),
        discounts=0.9,
        next_values=th.tensor([[-50.0], [-2.0], [-30.0], [-10.0]]),
        waypoint_values=th.tensor([[-10.0], [-20.0], [0.0], [-77.0]]),
        waypoint_values_prev=th.tensor([[-11.0], [-21.0], [-1.0], [-77.0]]),
        waypoint_proximal=th.tensor([[1.0], [1.0], [1.0], [0.0]]),
    )


def test_bound_is_the_bellman_target_lower_bounded_by_the_waypoint_floor():
    y = wayex_target(TargetMode.BOUND, warming_up=False, **batch())
    # row 0: max(-1 + .9 * -10, -1 + .9 * -50) = -10; row 1: max(-19, -2.8) = -2.8
    # row 2: terminal -> 0; row 3: max(-1 - 69.3, -1 - 9) = -10
    th.testing.assert_close(y, th.tensor([[-10.0], [-2.8], [0.0], [-10.0]]))


def test_paper_is_alg1_literally():
    y = wayex_target(TargetMode.PAPER, warming_up=False, **batch())
    # max(W(s), gamma (1 - d) V'(s')): row 0: max(-11, -45) ; row 1: max(-21, -1.8); row 2: max(-1, 0); row 3: max(-77, -9)
    th.testing.assert_close(y, th.tensor([[-11.0], [-1.8], [0.0], [-9.0]]))


def test_warm_up_uses_the_floor_alone():
    for mode in TargetMode:
        data = batch()
        floor = waypoint_floor(mode, **{k: v for k, v in data.items() if k not in ("next_values", "waypoint_proximal")})
        th.testing.assert_close(wayex_target(mode, warming_up=True, **data), floor)
    th.testing.assert_close(
        waypoint_floor(TargetMode.BOUND, **{k: v for k, v in batch().items() if k not in ("next_values", "waypoint_proximal")}),
        th.tensor([[-10.0], [-19.0], [0.0], [-70.3]]),
    )


def test_modes_given_as_strings_act_like_the_enum():
    # SB3 stores the mode as a plain string in model.zip: a loaded model must keep its reading
    for mode in TargetMode:
        th.testing.assert_close(
            wayex_target(mode.value, warming_up=False, **batch()), wayex_target(mode, warming_up=False, **batch())
        )


def test_without_far_bootstrap_far_transitions_learn_the_floor_alone():
    data = batch()
    data["waypoint_proximal"] = th.tensor([[1.0], [0.0], [0.0], [0.0]])
    y = wayex_target(TargetMode.BOUND, warming_up=False, far_bootstrap=False, **data)
    # row 0 proximal: as before; rows 1 and 3 far: floor only; row 2 terminal: 0 whatever the proximity
    th.testing.assert_close(y, th.tensor([[-10.0], [-19.0], [0.0], [-70.3]]))
    del data["waypoint_proximal"]
    with pytest.raises(ValueError, match="waypoint_proximal"):
        wayex_target(TargetMode.BOUND, warming_up=False, far_bootstrap=False, **data)


def test_reward_reading_earns_the_waypoint_value_every_step():
    # y = (1 - gamma) R + gamma (1 - d) V'(s'), R = W(s'); far rows: R = max(W, gamma V') with far bootstrap
    # row 0: .1 * -10 + .9 * -50; row 1: .1 * -20 + .9 * -2; row 2: success -> 0; row 3: R = max(-77, -9)
    y = wayex_target(TargetMode.REWARD, warming_up=False, **batch())
    th.testing.assert_close(y, th.tensor([[-46.0], [-3.8], [0.0], [-9.9]]))
    y = wayex_target(TargetMode.REWARD, warming_up=False, far_bootstrap=False, **batch())
    th.testing.assert_close(y[3], th.tensor([-16.7]))
    th.testing.assert_close(y[:3], th.tensor([[-46.0], [-3.8], [0.0]]))


def test_reward_reading_warms_up_on_the_value_of_earning_the_waypoint_value_for_ever():
    data = {k: v for k, v in batch().items() if k not in ("next_values", "waypoint_proximal")}
    th.testing.assert_close(
        waypoint_floor(TargetMode.REWARD, **data), th.tensor([[-10.0], [-20.0], [0.0], [-77.0]])
    )


def test_reward_reading_values_lingering_below_advancing():
    # a state that stays at W = -30 for ever against one that moves on to W = -10 and then succeeds
    gamma, lingering, advancing = 0.99, th.tensor([[-30.0]]), th.tensor([[0.0]])
    common = dict(rewards=th.tensor([[-1.0]]), discounts=gamma, waypoint_proximal=th.tensor([[1.0]]))
    stay = wayex_target(
        TargetMode.REWARD, warming_up=False, dones=th.tensor([[0.0]]), next_values=lingering,
        waypoint_values=lingering, waypoint_values_prev=lingering, **common,
    )
    move = wayex_target(
        TargetMode.REWARD, warming_up=False, dones=th.tensor([[0.0]]), next_values=advancing,
        waypoint_values=th.tensor([[-10.0]]), waypoint_values_prev=lingering, **common,
    )
    assert move.item() > stay.item()
    # the floors of the bound reading cannot tell lingering at waypoint t from following the demo from t
    floor_stay = waypoint_floor(
        TargetMode.BOUND, rewards=th.tensor([[-1.0]]), dones=th.tensor([[0.0]]), discounts=gamma,
        waypoint_values=lingering, waypoint_values_prev=lingering,
    )
    th.testing.assert_close(floor_stay, th.tensor([[-1.0 + gamma * -30.0]]))


@pytest.mark.parametrize("far_bootstrap", [True, False])
def test_floor_on_advance_bounds_only_the_transitions_into_a_new_furthest_box(far_bootstrap):
    data = batch()
    data["waypoint_advanced"] = th.tensor([[0.0], [1.0], [0.0], [0.0]])
    every = wayex_target(TargetMode.BOUND, warming_up=False, far_bootstrap=far_bootstrap, **data)
    advance = wayex_target(TargetMode.BOUND, warming_up=False, far_bootstrap=far_bootstrap, floor_on="advance", **data)
    # row 0 stays in a box it had reached: the Bellman target -1 + .9 * -50, not its floor -10;
    # row 1 advances (its floor is below the bootstrap anyway); row 2 a success; row 3 off every box
    th.testing.assert_close(advance[:3], th.tensor([[-46.0], [-2.8], [0.0]]))
    th.testing.assert_close(advance[1:], every[1:])
    th.testing.assert_close(every[0], th.tensor([-10.0]))
    data["waypoint_advanced"] = th.ones(4, 1)
    th.testing.assert_close(wayex_target(TargetMode.BOUND, warming_up=False, far_bootstrap=far_bootstrap,
                                         floor_on=FloorOn.ADVANCE, **data), every)


def test_floor_on_advance_keeps_the_warm_up_on_the_floor():
    data = batch()
    data["waypoint_advanced"] = th.zeros(4, 1)
    th.testing.assert_close(wayex_target(TargetMode.BOUND, warming_up=True, floor_on="advance", **data),
                            wayex_target(TargetMode.BOUND, warming_up=True, **data))


def test_floor_on_advance_says_what_it_needs():
    with pytest.raises(ValueError, match="waypoint_advanced"):
        wayex_target(TargetMode.BOUND, warming_up=False, floor_on="advance", **batch())
    for mode in (TargetMode.REWARD, TargetMode.PAPER):  # no floor to gate; no step cost where it is off
        with pytest.raises(ValueError, match="bound only"):
            wayex_target(mode, warming_up=False, floor_on="advance", waypoint_advanced=th.ones(4, 1), **batch())
    with pytest.raises(ValueError):
        wayex_target(TargetMode.BOUND, warming_up=False, floor_on="sometimes", **batch())


def test_the_terminated_return_bound_lifts_only_what_a_finished_successful_episode_earned():
    target = th.tensor([[-5.0, -6.0], [-5.0, -5.0], [-5.0, -5.0], [-5.0, -5.0]])  # (B, N): quantiles too
    bounded = terminated_return_bound(
        target,
        mc_returns=th.tensor([[-2.0], [-2.0], [-2.0], [-9.0]]),
        # row 0 terminated; row 1 was truncated; row 2 has not ended; row 3 terminated below its target
        tail_discounts=th.tensor([[0.0], [0.81], [0.0], [0.0]]),
        mc_valid=th.tensor([[1.0], [1.0], [0.0], [1.0]]),
    )
    th.testing.assert_close(bounded, th.tensor([[-2.0, -2.0], [-5.0, -5.0], [-5.0, -5.0], [-5.0, -5.0]]))
