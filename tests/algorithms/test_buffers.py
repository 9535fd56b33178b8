from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from wayex.algorithms.buffers import WaypointReplayBuffer


def make_buffer(**kw) -> WaypointReplayBuffer:
    return WaypointReplayBuffer(
        16,
        gym.spaces.Box(-1, 1, shape=(2,), dtype=np.float32),
        gym.spaces.Box(-1, 1, shape=(1,), dtype=np.float32),
        device="cpu",
        n_envs=1,
        **kw,
    )


@pytest.mark.parametrize("optimize_memory_usage", [False, True])
def test_samples_carry_the_waypoint_values_of_their_own_transition(optimize_memory_usage):
    buffer = make_buffer(optimize_memory_usage=optimize_memory_usage, handle_timeout_termination=False)
    for i in range(10):
        obs = np.array([[i, 0.0]], dtype=np.float32)
        buffer.add(obs, obs + 1, np.array([[0.0]]), np.array([-float(i)]), np.array([False]),
                   [{"waypoint_value": -10.0 * i, "waypoint_value_prev": -10.0 * i - 1, "waypoint_proximal": i % 2 == 0,
                     "waypoint_advanced": i % 3 == 0}])
    np.random.seed(0)
    data = buffer.sample(64)
    i = data.observations[:, 0]
    th.testing.assert_close(data.rewards[:, 0], -i)
    th.testing.assert_close(data.waypoint_values[:, 0], -10.0 * i)
    th.testing.assert_close(data.waypoint_values_prev[:, 0], -10.0 * i - 1)
    th.testing.assert_close(data.waypoint_proximal[:, 0], (i % 2 == 0).float())
    th.testing.assert_close(data.waypoint_advanced[:, 0], (i % 3 == 0).float())
    assert data.discounts is None


def test_time_outs_are_not_terminations():
    buffer = make_buffer()
    obs = np.zeros((1, 2), dtype=np.float32)
    buffer.add(obs, obs, np.zeros((1, 1)), np.array([-1.0]), np.array([True]),
               [{"waypoint_value": -5.0, "waypoint_value_prev": -6.0, "waypoint_proximal": True, "waypoint_advanced": True,
                "TimeLimit.truncated": True}])
    assert buffer.sample(4).dones.sum() == 0


def test_missing_waypoint_value_says_what_to_do():
    buffer = make_buffer()
    obs = np.zeros((1, 2), dtype=np.float32)
    with pytest.raises(KeyError, match="WaypointRewardWrapper"):
        buffer.add(obs, obs, np.zeros((1, 1)), np.array([-1.0]), np.array([False]), [{}])


def test_a_buffer_pickled_before_the_advanced_column_loads_with_it_zero():
    # a checkpoint's buffer from a run that bounded every transition (floor_on="every")
    buffer = make_buffer()
    obs = np.zeros((1, 2), dtype=np.float32)
    buffer.add(obs, obs, np.zeros((1, 1)), np.array([-1.0]), np.array([False]),
               [{"waypoint_value": -5.0, "waypoint_value_prev": -6.0, "waypoint_proximal": True, "waypoint_advanced": True}])
    state = dict(vars(buffer))
    del state["waypoint_advanced"]
    old = WaypointReplayBuffer.__new__(WaypointReplayBuffer)
    old.__setstate__(state)
    assert old.waypoint_advanced.shape == buffer.waypoint_proximal.shape and not old.waypoint_advanced.any()
    assert pickle.loads(pickle.dumps(buffer)).waypoint_advanced[0, 0] == 1.0
