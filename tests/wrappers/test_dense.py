from __future__ import annotations

import numpy as np
import pytest

from wayex.wrappers import DenseRewardWrapper


def test_pays_the_dense_reward_and_runs_to_the_time_limit_through_success(point_env):
    env = DenseRewardWrapper(point_env, episode_length=30)
    obs, _ = env.reset(seed=0)
    successes, steps = [], 0
    while True:
        obs, reward, terminated, truncated, info = env.step(-np.sign(obs) * np.minimum(np.abs(obs) * 10, 1.0))
        steps += 1
        assert reward == pytest.approx(info["dense_reward"])
        assert not terminated
        successes.append(info["is_success"])
        if truncated:
            break
    assert steps == 30 and any(successes)  # success did not end the episode
    first = successes.index(True)
    assert all(successes[first:])  # and the episode counts as a success, as for the sparse methods


def test_refuses_a_bad_length(point_env):
    with pytest.raises(ValueError, match="episode_length must be >= 1"):
        DenseRewardWrapper(point_env, episode_length=0)
