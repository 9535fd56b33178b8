from __future__ import annotations

import pytest
import torch as th

from wayex.algorithms.targets import TargetMode, waypoint_floor, wayex_target


def batch():
    # rows: floor active (critic pessimistic), critic active, terminal transition, time-out (done = 0)
    return dict(
        rewards=th.tensor([[-1.0], [-1.0], [0.0], [-1.0]]),
        dones=th.tensor([[0.0], [0.0], [1.0], [0.0]]),
        discounts=0.9,
        next_values=th.tensor([[-50.0], [-2.0], [-30.0], [-10.0]]),
        waypoint_values=th.tensor([[-10.0], [-20.0], [0.0], [-77.0]]),
        waypoint_values_prev=th.tensor([[-11.0], [-21.0], [-1.0], [-77.0]]),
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
        floor = waypoint_floor(mode, **{k: v for k, v in data.items() if k != "next_values"})
        th.testing.assert_close(wayex_target(mode, warming_up=True, **data), floor)
    th.testing.assert_close(
        waypoint_floor(TargetMode.BOUND, **{k: v for k, v in batch().items() if k != "next_values"}),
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
    proximal = th.tensor([[1.0], [0.0], [0.0], [0.0]])
    y = wayex_target(TargetMode.BOUND, warming_up=False, waypoint_proximal=proximal, far_bootstrap=False, **data)
    # row 0 proximal: as before; rows 1 and 3 far: floor only; row 2 terminal: 0 whatever the proximity
    th.testing.assert_close(y, th.tensor([[-10.0], [-19.0], [0.0], [-70.3]]))
    with pytest.raises(ValueError, match="waypoint_proximal"):
        wayex_target(TargetMode.BOUND, warming_up=False, far_bootstrap=False, **data)
