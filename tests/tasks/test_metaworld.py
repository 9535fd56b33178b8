from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from wayex.errors import TaskError
from wayex.experts import record_demos
from wayex.tasks import get_task, make_env

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def door_demo():
    return record_demos("door-open", episodes=1, seed=0)[0]


def test_unknown_task_lists_the_known_ones():
    with pytest.raises(TaskError, match="unknown task 'door-opne'.*door-open"):
        get_task("door-opne")


def test_gymnasium_and_sb3_check_env():
    gym_check_env(make_env("door-open", seed=0), skip_render_check=True)
    sb3_check_env(make_env("door-open", seed=0), warn=True)


def test_spaces_and_episode_length():
    env = make_env("door-open", seed=0)
    assert env.observation_space.shape == (39,) and env.action_space.shape == (4,)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and info["features"].shape == (7,)
    for step in range(1, 200):
        obs, reward, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        assert reward == -1.0 and not terminated and not info["is_success"]
        assert "dense_reward" in info
        if truncated:
            break
    assert step == 150


def test_demo_placement_is_exact_at_sigma_zero_and_clipped_otherwise(door_demo):
    env = make_env("door-open", seed=1)
    env.set_placement("demo", door_demo.placement)
    env.reset(seed=5)
    np.testing.assert_allclose(env.current_placement, door_demo.placement)
    env.set_sigma(1.0)
    placements = []
    for seed in range(20):
        env.reset(seed=seed)
        placements.append(env.current_placement)
    placements = np.array(placements)
    assert np.all(placements >= env.placement_low - 1e-12) and np.all(placements <= env.placement_high + 1e-12)
    assert placements[:, 0].std() > 0.01
    with pytest.raises(ValueError, match="3 entries"):
        env.set_placement("demo", np.zeros(2))


def test_scripted_demo_succeeds_and_replays_its_start(door_demo):
    assert door_demo.success and 40 < door_demo.num_states <= 151
    assert door_demo.actions.shape == (door_demo.num_states - 1, 4)
    env = make_env("door-open", seed=3)
    env.set_placement("demo", door_demo.placement)
    _, info = env.reset(seed=0)
    np.testing.assert_allclose(info["features"], door_demo.states[0], atol=1e-6)
    # replaying the recorded actions reaches success and ends the episode there
    for action in door_demo.actions:
        _, reward, terminated, truncated, info = env.step(action.astype(np.float32))
    assert info["is_success"] and terminated and reward == 0.0
    np.testing.assert_allclose(info["features"], door_demo.states[-1], atol=1e-4)


def test_recorded_states_are_copies_not_views(door_demo):
    assert len({tuple(row) for row in np.round(door_demo.states, 6)}) > door_demo.num_states // 2
