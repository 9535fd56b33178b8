from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.vec_env import DummyVecEnv

from wayex.algorithms import MCReturnReplayBuffer, WaypointReplayBuffer, grow_replay_buffer

OBS = gym.spaces.Box(-10, 10, shape=(2,), dtype=np.float32)
ACT = gym.spaces.Box(-1, 1, shape=(1,), dtype=np.float32)


def _info(value: float) -> dict:
    return {"waypoint_value": value, "waypoint_value_prev": value - 1.0, "waypoint_proximal": True, "waypoint_advanced": False}


def _fill(buffer: WaypointReplayBuffer, count: int, start: int = 0) -> None:
    for i in range(start, start + count):
        obs = np.full((1, 2), i, dtype=np.float32)
        buffer.add(obs, obs + 1, np.zeros((1, 1)), np.full(1, -1.0), np.zeros(1), [_info(-float(i))])


def test_a_filled_buffer_grows_keeps_its_rows_and_goes_on_at_the_first_new_row():
    buffer = WaypointReplayBuffer(4, OBS, ACT, device="cpu")
    _fill(buffer, 4)
    assert buffer.full and buffer.pos == 0
    grow_replay_buffer(buffer, 6)
    assert buffer.buffer_size == 6 and not buffer.full and buffer.pos == 4 and buffer.size() == 4
    assert buffer.waypoint_values.shape == (6, 1) and buffer.waypoint_values[:4, 0].tolist() == [0.0, -1.0, -2.0, -3.0]
    _fill(buffer, 2, start=4)  # the new transitions go after the old ones: nothing is overwritten
    assert buffer.full and buffer.observations[:, 0, 0].tolist() == [0, 1, 2, 3, 4, 5]
    assert buffer.waypoint_values_prev[:, 0].tolist() == [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0]
    batch = buffer.sample(64)
    assert set(batch.observations[:, 0].tolist()) <= {0.0, 1.0, 2.0, 3.0, 4.0, 5.0}


def test_a_buffer_not_yet_full_grows_and_samples_only_what_it_holds():
    buffer = MCReturnReplayBuffer(5, OBS, ACT, device="cpu", gamma=0.9)
    for i in range(3):
        obs = np.full((1, 2), i, dtype=np.float32)
        buffer.add(obs, obs + 1, np.zeros((1, 1)), np.full(1, -1.0), np.array([i == 2]), [{}])
    grow_replay_buffer(buffer, 8)
    assert buffer.pos == 3 and buffer.mc_returns.shape == (8, 1) and buffer.tail_observations.shape == (8, 1, 2)
    assert buffer.mc_valid[:3, 0].tolist() == [1.0, 1.0, 1.0] and not buffer.mc_valid[3:].any()
    assert set(buffer.sample(32).observations[:, 0].tolist()) <= {0.0, 1.0, 2.0}


def test_dict_observations_of_a_her_buffer_grow_too():
    space = gym.spaces.Dict({"observation": OBS, "achieved_goal": OBS, "desired_goal": OBS})

    class Tiny(gym.Env):
        observation_space, action_space = space, ACT

        def compute_reward(self, achieved, desired, info):
            return -np.ones(np.shape(achieved)[:-1])

    buffer = HerReplayBuffer(3, space, ACT, env=DummyVecEnv([Tiny]), device="cpu")
    grow_replay_buffer(buffer, 7)
    assert all(v.shape[0] == 7 for v in buffer.observations.values()) and buffer.ep_length.shape[0] == 7


def test_growth_refuses_to_shrink_or_to_reorder_a_wrapped_buffer():
    buffer = WaypointReplayBuffer(3, OBS, ACT, device="cpu")
    with pytest.raises(ValueError, match="cannot shrink"):
        grow_replay_buffer(buffer, 2)
    _fill(buffer, 4)  # the fourth overwrote the first
    with pytest.raises(ValueError, match="wrapped"):
        grow_replay_buffer(buffer, 6)
    grow_replay_buffer(buffer, 3)  # no change asked: nothing to refuse
