from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from wayex.reward import WaypointRewardConfig, WaypointRewarder
from wayex.wrappers import WaypointObservationPolicy, WaypointObservationWrapper, WaypointRewardWrapper
from wayex.wrappers.waypoint_observation import waypoint_observation


def make_rewarder(states):
    return WaypointRewarder(
        demo_features=states,
        config=WaypointRewardConfig(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0),
    )


class RecordingModel:
    """Keeps every observation it is asked to act on, and does nothing."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def predict(self, observation, deterministic=False):
        self.seen.append(np.array(observation))
        return np.zeros(2, dtype=np.float32), None


def test_observation_carries_the_score_of_the_state_it_belongs_to(point_env, point_demo_states):
    rewarder = make_rewarder(point_demo_states)
    env = WaypointObservationWrapper(WaypointRewardWrapper(point_env, rewarder), rewarder)
    raw_dim = point_env.observation_space.shape[0]
    assert env.observation_space.shape == (raw_dim + 3,)
    obs, info = env.reset(seed=0)
    assert obs[raw_dim:].tolist() == pytest.approx([rewarder.values[0] / abs(rewarder.far_value), 1.0, 0.0])
    obs, _, _, _, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))  # along the demo to waypoint 1
    assert info["waypoint_index"] == 1
    assert obs[raw_dim:].tolist() == pytest.approx([rewarder.values[1] / abs(rewarder.far_value), 1.0, 1 / 8])
    obs, _, _, _, info = env.step(np.array([0.0, 1.0], dtype=np.float32))  # off the demo: the far value, -1
    assert not info["waypoint_proximal"]
    assert obs[raw_dim:2 + raw_dim].tolist() == [-1.0, 0.0]
    assert env.observation_space.contains(obs)


def test_the_wrapped_env_passes_gymnasiums_check(point_env, point_demo_states):
    rewarder = make_rewarder(point_demo_states)
    check_env(WaypointObservationWrapper(WaypointRewardWrapper(point_env, rewarder), rewarder), skip_render_check=True)


def test_the_policy_adapter_appends_what_the_wrapper_appends_and_grows_nothing(point_env, point_demo_states):
    rewarder = make_rewarder(point_demo_states)
    env = WaypointObservationWrapper(WaypointRewardWrapper(point_env, rewarder), rewarder)
    model = RecordingModel()
    seen = model.seen
    adapter = WaypointObservationPolicy(model, rewarder, point_env.features)
    obs, _ = env.reset(seed=0)
    raw = point_env.observation_space.shape[0]
    for action in ([-1.0, 0.0], [0.0, 1.0], [0.0, 1.0]):
        adapter.predict(obs[:raw])
        np.testing.assert_allclose(seen[-1], obs, rtol=1e-6)
        obs, *_ = env.step(np.array(action, dtype=np.float32))
    misses = rewarder.miss_counts.copy()
    adapter.predict(np.stack([obs[:raw]] * 4))  # a batch; scoring for the policy never counts a miss
    assert seen[-1].shape == (4, raw + 3)
    np.testing.assert_array_equal(rewarder.miss_counts, misses)


def test_the_policy_adapter_keeps_the_episodes_progress_for_near_window(point_env, point_demo_states):
    config = WaypointRewardConfig(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0,
                                  near_value_slope=2.0, near_window=1)
    rewarder = WaypointRewarder(demo_features=point_demo_states, config=config)
    env = WaypointObservationWrapper(WaypointRewardWrapper(point_env, rewarder), rewarder)
    model = RecordingModel()
    seen = model.seen
    adapter = WaypointObservationPolicy(model, rewarder, point_env.features)
    raw = point_env.observation_space.shape[0]
    obs, _ = env.reset(seed=0)
    adapter.reset()
    for _ in range(4):  # along the demo to waypoint 4
        adapter.predict(obs[:raw])
        np.testing.assert_allclose(seen[-1], obs, rtol=1e-6)
        obs, *_ = env.step(np.array([-1.0, 0.0], dtype=np.float32))
    adapter.predict(obs[:raw])
    point_env.set_placement("demo", np.array([0.3, 0.03]))  # starts just outside waypoint 5's box
    obs, info = env.reset(seed=1)
    assert not info["waypoint_proximal"] and info["waypoint_value"] == pytest.approx(rewarder.far_value)
    adapter.predict(obs[:raw])  # without a reset it still counts waypoint 4 as reached: the near value
    assert seen[-1][raw] > obs[raw]
    adapter.reset()
    adapter.predict(obs[:raw])
    np.testing.assert_allclose(seen[-1], obs, rtol=1e-6)


def test_needs_the_reward_wrapper_below_it(point_env, point_demo_states):
    rewarder = make_rewarder(point_demo_states)
    with pytest.raises(KeyError, match="wrap a WaypointRewardWrapper"):
        WaypointObservationWrapper(point_env, rewarder).reset(seed=0)


def test_the_policy_adapter_scores_an_episode_from_its_own_start_as_the_wrapper_does(point_env, point_demo_states):
    config = WaypointRewardConfig(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0,
                                  retarget=True)
    rewarder = WaypointRewarder(demo_features=point_demo_states, config=config)
    env = WaypointObservationWrapper(WaypointRewardWrapper(point_env, rewarder), rewarder)
    model = RecordingModel()
    adapter = WaypointObservationPolicy(model, rewarder, point_env.features)
    raw = point_env.observation_space.shape[0]
    point_env.set_placement("demo", np.array([0.4, 0.3]))
    obs, info = env.reset(seed=0)
    assert info["waypoint_proximal"]  # the retargeted start
    adapter.reset()
    for action in ([-0.5, -0.375], [-0.5, -0.375], [0.0, 1.0]):
        adapter.predict(obs[:raw])
        np.testing.assert_allclose(model.seen[-1], obs, rtol=1e-6)
        obs, *_ = env.step(np.array(action, dtype=np.float32))


def test_the_policy_adapter_scores_an_episode_from_a_demo_state_on_the_demos_own_path(point_demo_states):
    config = WaypointRewardConfig(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0,
                                  retarget=True)
    rewarder = WaypointRewarder(demo_features=point_demo_states, config=config)
    model = RecordingModel()
    adapter = WaypointObservationPolicy(model, rewarder, lambda observation: np.asarray(observation, dtype=np.float64))
    state = point_demo_states[4].astype(np.float32)  # restored from the demo: in waypoint 4's box of the demo's path
    adapter.reset(from_demo_state=True)
    adapter.predict(state)
    on_path = rewarder.score(point_demo_states[4])[0]
    assert on_path.proximal and on_path.index == 4
    np.testing.assert_allclose(model.seen[-1][2:], waypoint_observation(rewarder, value=on_path.value, proximal=True, index=4))
    adapter.reset()  # an ordinary episode: the path is carried over to its first state, which is then waypoint 0
    adapter.predict(state)
    assert model.seen[-1][-1] == 0.0
