from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch as th

from wayex.algorithms import WaypointMCReturnReplayBuffer, WaypointMCReturnReplayBufferSamples

GAMMA = 0.9


def make_buffer() -> WaypointMCReturnReplayBuffer:
    return WaypointMCReturnReplayBuffer(
        32,
        gym.spaces.Box(-100, 100, shape=(1,), dtype=np.float32),
        gym.spaces.Box(-1, 1, shape=(1,), dtype=np.float32),
        device="cpu",
        gamma=GAMMA,
    )


def add_episode(buffer: WaypointMCReturnReplayBuffer, first_id: int, length: int, *, success: bool) -> None:
    """An episode of -1 rewards (0 on a successful last step) whose observations are ids first_id, first_id + 1, ..."""
    for t in range(length):
        last = t == length - 1
        obs = np.array([[first_id + t]], dtype=np.float32)
        reward = 0.0 if (last and success) else -1.0
        info = {"waypoint_value": -10.0 * (first_id + t), "waypoint_value_prev": -10.0 * (first_id + t) + 1,
                "waypoint_proximal": t % 2 == 0, "waypoint_advanced": t == 1, "TimeLimit.truncated": last and not success}
        buffer.add(obs, obs + 1, np.zeros((1, 1)), np.array([reward]), np.array([last]), [info])


def test_each_sample_carries_its_own_transitions_waypoint_values_and_return():
    buffer = make_buffer()
    add_episode(buffer, 0, 4, success=True)
    add_episode(buffer, 10, 3, success=False)
    add_episode(buffer, 20, 2, success=False)
    np.random.seed(0)
    data = buffer.sample(256)
    assert isinstance(data, WaypointMCReturnReplayBufferSamples)
    ids = data.observations[:, 0]
    th.testing.assert_close(data.waypoint_values[:, 0], -10.0 * ids)
    th.testing.assert_close(data.waypoint_values_prev[:, 0], -10.0 * ids + 1)
    for i, obs_id in enumerate(ids.tolist()):
        episode, t = divmod(int(obs_id), 10)
        length = (4, 3, 2)[episode]
        assert data.waypoint_proximal[i, 0] == float(t % 2 == 0) and data.waypoint_advanced[i, 0] == float(t == 1)
        # the return-to-go of -1 rewards: the successful episode's last reward is 0, and it ends there
        steps_left = length - t - (1 if episode == 0 else 0)
        np.testing.assert_allclose(data.mc_returns[i, 0].item(), -(1 - GAMMA**steps_left) / (1 - GAMMA), rtol=1e-5)
        np.testing.assert_allclose(data.tail_discounts[i, 0].item(), 0.0 if episode == 0 else GAMMA ** (length - t), rtol=1e-5)
        assert data.mc_valid[i, 0] == 1.0
    assert set(np.unique(ids.numpy() // 10)) == {0.0, 1.0, 2.0}


def test_an_episode_still_running_has_no_return_yet():
    buffer = make_buffer()
    add_episode(buffer, 0, 3, success=True)
    obs = np.array([[50.0]], dtype=np.float32)
    buffer.add(obs, obs + 1, np.zeros((1, 1)), np.array([-1.0]), np.array([False]),
               [{"waypoint_value": -3.0, "waypoint_value_prev": -4.0, "waypoint_proximal": True, "waypoint_advanced": True}])
    np.random.seed(0)
    data = buffer.sample(64)
    running = data.observations[:, 0] == 50.0
    assert running.any() and (data.mc_valid[running] == 0).all() and (data.mc_valid[~running] == 1).all()
    th.testing.assert_close(data.waypoint_values[running], th.full_like(data.waypoint_values[running], -3.0))
