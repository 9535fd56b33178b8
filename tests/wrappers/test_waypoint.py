from __future__ import annotations

import numpy as np
import pytest

from wayex.reward import WaypointRewardConfig, WaypointRewarder
from wayex.wrappers import WaypointRewardWrapper


def make_wrapped(point_env, point_demo_states):
    rewarder = WaypointRewarder(
        demo_features=point_demo_states,
        config=WaypointRewardConfig(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0),
    )
    return WaypointRewardWrapper(point_env, rewarder), rewarder


def test_info_carries_both_ends_of_each_transition(point_env, point_demo_states):
    env, rewarder = make_wrapped(point_env, point_demo_states)
    _, info = env.reset(seed=0)
    assert info["waypoint_index"] == 0 and info["waypoint_proximal"]
    start_value = info["waypoint_value"]
    _, reward, _, _, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))  # along the demo to waypoint 1
    assert reward == -1.0  # the task's reward is untouched
    assert info["waypoint_value_prev"] == start_value
    assert info["waypoint_index"] == 1 and info["waypoint_value"] == pytest.approx(rewarder.values[1])
    _, _, _, _, info2 = env.step(np.array([0.0, 1.0], dtype=np.float32))  # off the demo
    assert not info2["waypoint_proximal"] and info2["waypoint_value"] == pytest.approx(rewarder.far_value)
    assert info2["waypoint_value_prev"] == info["waypoint_value"]


def test_episode_summary_at_the_end(point_env, point_demo_states):
    env, _ = make_wrapped(point_env, point_demo_states)
    env.reset(seed=0)
    for _ in range(7):
        _, _, terminated, truncated, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
    assert info["is_success"] and info["waypoint_episode"]["best_index"] >= 7
    assert info["waypoint_episode"]["num_waypoints"] == 9


def test_reset_starts_a_new_episode_for_the_rewarder(point_env, point_demo_states):
    env, rewarder = make_wrapped(point_env, point_demo_states)
    env.reset(seed=0)
    assert rewarder.last_proximal == 0
    env.step(np.array([-1.0, 0.0], dtype=np.float32))
    assert rewarder.last_proximal == 1
    env.reset(seed=1)
    assert rewarder.last_proximal == 0


def test_needs_features_in_info(point_env, point_demo_states):
    import gymnasium as gym

    class NoFeatures(gym.Wrapper):
        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            return obs, {}

    _, rewarder = make_wrapped(point_env, point_demo_states)
    with pytest.raises(KeyError, match="features"):
        WaypointRewardWrapper(NoFeatures(point_env), rewarder).reset(seed=0)


def test_advanced_marks_only_a_box_beyond_every_box_of_the_episode(point_env, point_demo_states):
    env, _ = make_wrapped(point_env, point_demo_states)
    _, info = env.reset(seed=0)
    assert info["waypoint_index"] == 0
    along, back = np.array([-1.0, 0.0], dtype=np.float32), np.array([1.0, 0.0], dtype=np.float32)
    _, _, _, _, info = env.step(along)
    assert info["waypoint_index"] == 1 and info["waypoint_advanced"]
    _, _, _, _, info = env.step(back)  # back in box 0, which the episode began in
    assert info["waypoint_index"] == 0 and info["waypoint_proximal"] and not info["waypoint_advanced"]
    _, _, _, _, info = env.step(along)  # box 1 again: reached before
    assert info["waypoint_index"] == 1 and not info["waypoint_advanced"]
    _, _, _, _, info = env.step(along)
    assert info["waypoint_index"] == 2 and info["waypoint_advanced"]
    _, _, _, _, info = env.step(np.array([0.0, 1.0], dtype=np.float32))  # off every box
    assert not info["waypoint_proximal"] and not info["waypoint_advanced"]
    env.reset(seed=0)  # a new episode: its furthest box is its own
    _, _, _, _, info = env.step(along)
    assert info["waypoint_index"] == 1 and info["waypoint_advanced"]


def test_a_retargeting_rewarder_scores_each_episode_from_its_own_start(point_env, point_demo_states):
    import gymnasium as gym

    rewarder = WaypointRewarder(
        demo_features=point_demo_states,
        config=WaypointRewardConfig(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0,
                                    retarget=True),
    )
    point_env.set_placement("demo", np.array([0.4, 0.3]))  # off the demo's line, half its distance to go
    _, info = WaypointRewardWrapper(point_env, rewarder).reset(seed=0)
    assert info["waypoint_proximal"] and info["waypoint_index"] == 0
    env = WaypointRewardWrapper(point_env, rewarder)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([-0.5, -0.375], dtype=np.float32))  # to the retargeted waypoint 1
    assert info["waypoint_proximal"] and info["waypoint_index"] == 1

    class FromDemoState(gym.Wrapper):
        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            return obs, {**info, "demo_start": 4}

    _, info = WaypointRewardWrapper(FromDemoState(point_env), rewarder).reset(seed=0)
    assert not info["waypoint_proximal"]  # scored against the demo's own states: (0.4, 0.3) is in none of its boxes
