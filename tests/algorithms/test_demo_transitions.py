from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from wayex.algorithms.demo_transitions import add_demonstrations
from wayex.demo import Demonstration
from wayex.errors import DemoError


def demo(success: bool = True, steps: int = 4) -> Demonstration:
    states = np.linspace(0.0, 1.0, steps + 1)[:, None].repeat(2, axis=1)
    return Demonstration(
        states=states, task_id="point", feature_names=("x", "y"),
        actions=np.full((steps, 2), 0.5), observations=states, success=success,
    )


def buffer() -> ReplayBuffer:
    box = spaces.Box(-2.0, 2.0, shape=(2,), dtype=np.float32)
    return ReplayBuffer(100, box, box, device="cpu")


def test_a_successful_demo_is_one_terminated_episode_with_the_sparse_reward():
    rb = buffer()
    assert add_demonstrations(rb, [demo(), demo(steps=2)]) == 6
    np.testing.assert_array_equal(rb.rewards[:6, 0], [-1, -1, -1, 0, -1, 0])
    np.testing.assert_array_equal(rb.dones[:6, 0], [0, 0, 0, 1, 0, 1])
    np.testing.assert_array_equal(rb.timeouts[:6, 0], 0)
    np.testing.assert_allclose(rb.next_observations[3, 0], [1.0, 1.0])
    np.testing.assert_allclose(rb.actions[:6, 0], 0.25)  # stored as SB3 does: rescaled from [-2, 2] to [-1, 1]


def test_an_unsuccessful_demo_ends_in_a_time_out_not_a_termination():
    rb = buffer()
    add_demonstrations(rb, [demo(success=False)])
    np.testing.assert_array_equal(rb.rewards[:4, 0], -1)
    assert rb.dones[3, 0] == 1 and rb.timeouts[3, 0] == 1


def test_demos_without_actions_or_of_another_shape_are_refused():
    bare = dataclasses.replace(demo(), actions=None)
    with pytest.raises(DemoError, match="no actions: record it with `wayex demo record`"):
        add_demonstrations(buffer(), [bare], method="sac-rb")
    wide = dataclasses.replace(demo(), observations=np.zeros((5, 3)))
    with pytest.raises(DemoError, match="recorded on another task"):
        add_demonstrations(buffer(), [wide])
