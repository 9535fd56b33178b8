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


def test_demo_start_begins_near_the_goal_and_never_draws_the_goal_itself(rng):
    from wayex.curriculum import DemoStartConfig, DemoStartSchedule

    schedule = DemoStartSchedule(DemoStartConfig(probability=1.0, step=5), num_states=81)
    assert schedule.start == 75
    draws = {schedule.draw(rng) for _ in range(500)}
    assert draws == {75, 76, 77, 78, 79}  # state 80 is the goal: an episode there would be over
    short = DemoStartSchedule(DemoStartConfig(probability=1.0, step=5), num_states=3)
    assert short.start == 0 and {short.draw(rng) for _ in range(100)} == {0, 1}


def test_demo_start_moves_back_only_on_windows_at_or_above_the_rate_and_stops_at_the_first_state():
    from wayex.curriculum import DemoStartConfig, DemoStartSchedule

    schedule = DemoStartSchedule(DemoStartConfig(probability=0.5, step=4, window_episodes=5, min_success_rate=0.4), num_states=11)
    assert schedule.start == 6
    for success in (True, False, False, False, False):  # 0.2 < 0.4
        schedule.record(success, state=7)
    assert schedule.start == 6 and schedule.last_window_success_rate == pytest.approx(0.2)
    moved = [schedule.record(success, state=6) for success in (True, True, False, False, False)]  # exactly 0.4
    assert moved == [False, False, False, False, True] and schedule.start == 2
    for _ in range(10):
        schedule.record(True, state=schedule.start)
    assert schedule.start == 0 and schedule.episodes == 20


def test_geometric_draws_favour_the_start_as_rfcl_weights_them(rng):
    from wayex.curriculum import DemoStartConfig, DemoStartSchedule

    schedule = DemoStartSchedule(DemoStartConfig(probability=1.0, step=5, sampler="geometric"), num_states=81)
    draws = np.array([schedule.draw(rng) for _ in range(8000)])
    shares = [np.mean(draws == state) for state in range(75, 80)]
    np.testing.assert_allclose(shares, [0.5, 0.25, 0.125, 0.0625, 0.0625], atol=0.02)
    near_goal = DemoStartSchedule(DemoStartConfig(probability=1.0, step=5, sampler="geometric"), num_states=3)
    assert {near_goal.draw(rng) for _ in range(200)} == {0, 1}  # the goal is never drawn


def test_frontier_counting_moves_the_start_only_on_episodes_from_the_start_itself():
    from wayex.curriculum import DemoStartConfig, DemoStartSchedule

    schedule = DemoStartSchedule(DemoStartConfig(probability=1.0, step=5, window_episodes=3, min_success_rate=1.0,
                                                 count="frontier"), num_states=41)
    assert schedule.start == 35
    for state in (36, 37, 38, 39, 36, 37):  # successes from easier states do not count
        assert not schedule.record(True, state=state)
    assert schedule.start == 35 and schedule.window == [] and schedule.episodes == 6
    assert [schedule.record(True, state=35) for _ in range(3)] == [False, False, True]
    assert schedule.start == 30
    everyone = DemoStartSchedule(DemoStartConfig(probability=1.0, step=5, window_episodes=3, min_success_rate=1.0), num_states=41)
    assert [everyone.record(True, state=state) for state in (36, 37, 38)] == [False, False, True]


def test_the_time_limit_is_rfcls_offset_plus_the_demos_remaining_steps_over_the_ratio():
    from wayex.curriculum import TIME_LIMIT_OFFSET, DemoStartConfig, DemoStartSchedule

    assert DemoStartSchedule(DemoStartConfig(probability=1.0), num_states=91).time_limit(10) is None
    schedule = DemoStartSchedule(DemoStartConfig(probability=1.0, time_limit_ratio=3.0), num_states=91)
    assert TIME_LIMIT_OFFSET == 16
    assert [schedule.time_limit(state) for state in (0, 45, 89)] == [16 + 30, 16 + 15, 16 + 0]


def test_demo_start_state_round_trip_and_validation():
    from wayex.curriculum import DemoStartConfig, DemoStartSchedule

    config = DemoStartConfig(probability=0.5, step=2, window_episodes=3)
    schedule = DemoStartSchedule(config, num_states=20)
    for success in (True, True, True, False):
        schedule.record(success, state=schedule.start)
    other = DemoStartSchedule(config, num_states=20)
    other.load_state_dict(schedule.state_dict())
    assert (other.start, other.window, other.episodes) == (15, [False], 4)
    for bad, match in ((dict(probability=0.0), "probability"), (dict(probability=1.5), "probability"),
                       (dict(probability=0.5, step=0), "step"), (dict(probability=0.5, min_success_rate=2.0), "min_success_rate"),
                       (dict(probability=0.5, sampler="beta"), "sampler"), (dict(probability=0.5, count="some"), "count"),
                       (dict(probability=0.5, time_limit_ratio=0.0), "time_limit_ratio"),
                       (dict(probability=0.5, time_limit_ratio=float("nan")), "time_limit_ratio")):
        with pytest.raises(ValueError, match=match):
            DemoStartConfig(**bad)
    with pytest.raises(ValueError, match="at least 2 states"):
        DemoStartSchedule(config, num_states=1)


def test_range_unit_scales_the_noise_by_each_entry_s_range_and_stays_inside(point_env):
    point_env.set_sigma_unit("range")  # the point's range is 2 wide on both axes
    point_env.set_sigma(0.1)
    starts = np.array([point_env.reset(seed=i)[0] for i in range(400)])
    assert starts.max() <= 1.0 and starts.min() >= -1.0
    assert 0.15 < starts[:, 1].std() < 0.25  # 0.1 of a range of 2
    point_env.set_sigma(50.0)  # far wider than the range: the truncated normal is close to uniform
    wide = np.array([point_env.reset(seed=i)[0] for i in range(2000)])
    counts, _ = np.histogram(wide[:, 1], bins=4, range=(-1.0, 1.0))
    assert counts.min() > 0.8 * counts.max()  # clipping would pile draws up on the edges instead
    with pytest.raises(ValueError, match="sigma unit"):
        point_env.set_sigma_unit("metres")


def test_absolute_unit_is_the_paper_s_clipped_noise_and_the_default(point_env):
    assert point_env.sigma_unit == "absolute"
    point_env.set_sigma(5.0)
    starts = np.array([point_env.reset(seed=i)[0] for i in range(400)])
    on_edges = np.mean(np.isclose(np.abs(starts[:, 1]), 1.0))
    assert on_edges > 0.7  # clipped, as Eq. 4 with the task's valid range



def test_full_share_draws_that_share_of_the_placements_from_the_full_distribution(point_env):
    point_env.set_full_share(0.5)  # the demo's placement is (0.8, 0) at sigma 0
    starts = np.array([point_env.reset(seed=i)[0] for i in range(400)])
    at_demo = np.all(np.isclose(starts, [0.8, 0.0]), axis=1)
    assert 0.4 < at_demo.mean() < 0.6
    assert starts[~at_demo].min() < -0.5 and starts[~at_demo].max() > 0.5  # spread over the whole range
    point_env.set_full_share(1.0)
    assert not np.any(np.all(np.isclose([point_env.reset(seed=i)[0] for i in range(50)], [0.8, 0.0]), axis=1))
    with pytest.raises(ValueError, match="full share"):
        point_env.set_full_share(1.5)


def test_full_share_zero_leaves_the_placement_sequence_the_paper_s(point_env):
    point_env.set_sigma(0.3)
    point_env.set_full_share(0.0)
    other = type(point_env)(seed=0)
    other.set_placement("demo", np.array([0.8, 0.0]))
    other.set_sigma(0.3)
    assert np.array_equal([point_env.reset(seed=i)[0] for i in range(20)], [other.reset(seed=i)[0] for i in range(20)])


class _Recorder:
    """A stand-in vec env that records set_sigma calls as SB3's env_method would make them."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, float]] = []

    def env_method(self, name: str, *args):
        self.calls.append((name, *args))
        return [None]


def test_knowledge_expansion_callback_gives_each_new_sigma_to_the_training_env():
    from wayex.curriculum import KnowledgeExpansionCallback

    schedule = SigmaSchedule(ExpansionConfig(window_episodes=2, sigma_step=0.01))
    callback = KnowledgeExpansionCallback(schedule)
    recorder = _Recorder()
    logger = type("Logger", (), {"record": lambda *args, **kwargs: None})()
    # what the callback reaches through the model: its env and logger
    callback.model = type("Model", (), {"get_env": lambda self: recorder, "logger": logger})()
    callback._on_training_start()
    for success in (True, True, True, False, False, False):
        callback.locals = {"dones": [True], "infos": [{"is_success": success}]}
        callback._on_step()
    assert recorder.calls == [("set_sigma", 0.0), ("set_sigma", 0.01), ("set_sigma", 0.02), ("set_sigma", 0.02)]
