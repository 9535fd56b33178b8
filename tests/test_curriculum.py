from __future__ import annotations

import numpy as np
import pytest

from wayex.curriculum import ExpansionConfig, SigmaSchedule


def test_sigma_grows_only_on_windows_at_or_above_the_rate():
    schedule = SigmaSchedule(ExpansionConfig())
    # 25 episodes with one success: 0.04 < 0.05 -> no growth
    for i in range(25):
        schedule.record(i == 0)
    assert schedule.sigma == 0.0 and schedule.last_window_success_rate == pytest.approx(0.04)
    # two successes: 0.08 -> +0.001
    for i in range(25):
        schedule.record(i < 2)
    assert schedule.sigma == pytest.approx(0.001)
    # the window is counted exactly every 25 episodes
    for i in range(24):
        assert not schedule.record(True)
    assert schedule.sigma == pytest.approx(0.001)
    assert schedule.record(True)
    assert schedule.sigma == pytest.approx(0.002)


def test_exactly_the_threshold_rate_counts():
    schedule = SigmaSchedule(ExpansionConfig(window_episodes=20, min_success_rate=0.05))
    for i in range(20):
        schedule.record(i == 0)  # 1/20 = 0.05
    assert schedule.sigma == pytest.approx(0.001)


def test_state_round_trip():
    schedule = SigmaSchedule(ExpansionConfig(window_episodes=3))
    for success in (True, True, True, False):
        schedule.record(success)
    other = SigmaSchedule(ExpansionConfig(window_episodes=3))
    other.load_state_dict(schedule.state_dict())
    assert other.sigma == schedule.sigma and other.window == [False] and other.episodes == 4


def test_config_validation():
    with pytest.raises(ValueError, match="window_episodes"):
        ExpansionConfig(window_episodes=0)
    with pytest.raises(ValueError, match="min_success_rate"):
        ExpansionConfig(min_success_rate=1.5)


def test_task_env_applies_sigma_with_clipping(point_env):
    point_env.set_sigma(0.0)
    starts = [point_env.reset(seed=i)[0] for i in range(3)]
    np.testing.assert_allclose(starts, [[0.8, 0.0]] * 3)
    point_env.set_sigma(0.5)
    starts = np.array([point_env.reset(seed=i)[0] for i in range(200)])
    assert starts.max() <= 1.0 and starts.min() >= -1.0
    assert 0.3 < starts[:, 1].std() < 0.6
    again = np.array([point_env.reset(seed=i)[0] for i in range(200)])
    np.testing.assert_array_equal(starts, again)
    with pytest.raises(ValueError, match="sigma"):
        point_env.set_sigma(-1.0)
