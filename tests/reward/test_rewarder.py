from __future__ import annotations

import numpy as np
import pytest

from wayex.reward import WaypointRewardConfig, WaypointRewarder, waypoint_values


def make(demo: np.ndarray, **overrides) -> WaypointRewarder:
    overrides.setdefault("growth_window", None)  # the paper's growth rule unless a test says otherwise
    overrides.setdefault("max_threshold_growth", None)
    config = WaypointRewardConfig(
        gamma=overrides.pop("gamma", 0.9),
        max_episode_steps=overrides.pop("max_episode_steps", 10),
        initial_threshold=overrides.pop("initial_threshold", 0.02),
        threshold_step_multiplier=overrides.pop("threshold_step_multiplier", 0.0),
        **overrides,
    )
    return WaypointRewarder(demo_features=demo, config=config)


def test_nearest_matches_brute_force(rng):
    demo = rng.normal(size=(50, 7))
    rewarder = make(demo)
    states = rng.normal(size=(200, 7))
    idx, sq = rewarder.nearest(states)
    brute = ((states[:, None, :] - demo[None]) ** 2).sum(-1)
    np.testing.assert_array_equal(idx, brute.argmin(1))
    np.testing.assert_allclose(sq, brute.min(1), atol=1e-9)


def test_feature_scale_changes_the_nearest_waypoint():
    demo = np.array([[0.0, 0.0], [0.05, 1.0]])
    state = np.array([0.05, 0.6])
    assert make(demo).nearest(state)[0][0] == 1
    scaled = WaypointRewarder(demo_features=demo, config=WaypointRewardConfig(), feature_scale=np.array([1.0, 0.01]))
    assert scaled.nearest(state)[0][0] == 1
    heavy = WaypointRewarder(demo_features=demo, config=WaypointRewardConfig(), feature_scale=np.array([100.0, 1.0]))
    assert heavy.nearest(np.array([0.0, 0.6]))[0][0] == 0


def test_proximal_needs_every_feature_within_threshold(point_demo_states):
    rewarder = make(point_demo_states)
    assert rewarder.compute(np.array([0.41, 0.019])).proximal
    assert not rewarder.compute(np.array([0.41, 0.021])).proximal


def test_values_at_start_goal_and_far():
    gamma, T = 0.9, 8
    rewarder = make(np.stack([np.linspace(0.8, 0, T + 1), np.zeros(T + 1)], 1), gamma=gamma, max_episode_steps=10)
    # from waypoint 0 the demo pays -1 on T-1 moves and 0 on the last one
    assert rewarder.compute(np.array([0.8, 0.0])).value == pytest.approx(-sum(gamma**i for i in range(T - 1)))
    assert rewarder.compute(np.array([0.0, 0.0])).value == 0.0
    assert rewarder.compute(np.array([0.1, 0.0])).value == 0.0  # one move from the goal, which pays 0
    assert rewarder.compute(np.array([0.2, 0.0])).value == pytest.approx(-1.0)
    far = rewarder.compute(np.array([0.45, 0.5]))
    assert not far.proximal
    assert far.value == pytest.approx(-sum(gamma**i for i in range(1, 11)))


def test_waypoint_values_are_increasing_and_zero_at_goal():
    values = waypoint_values(76, 0.99)
    assert values[-1] == 0.0 and values[-2] == 0.0
    assert np.all(np.diff(values) >= 0)
    assert values[0] == pytest.approx(-(1 - 0.99**74) / 0.01)


def test_thresholds_grow_after_exactly_ten_consecutive_misses(point_demo_states):
    rewarder = make(point_demo_states)
    miss = np.array([0.4, 0.05])  # nearest is waypoint 4, outside its 0.02 threshold
    for _ in range(9):
        rewarder.compute(miss)
    assert rewarder.thresholds[4, 1] == pytest.approx(0.02)
    assert rewarder.miss_counts[4] == 9
    rewarder.compute(miss)
    np.testing.assert_allclose(rewarder.thresholds[4], [0.021, 0.021])
    assert rewarder.miss_counts[4] == 0 and rewarder.growth_counts[4] == 1
    np.testing.assert_allclose(rewarder.thresholds[3], [0.02, 0.02])


def test_a_hit_resets_the_miss_count(point_demo_states):
    rewarder = make(point_demo_states)
    for _ in range(9):
        rewarder.compute(np.array([0.4, 0.05]))
    rewarder.compute(np.array([0.4, 0.0]))
    assert rewarder.miss_counts[4] == 0
    for _ in range(9):
        rewarder.compute(np.array([0.4, 0.05]))
    assert rewarder.thresholds[4, 0] == pytest.approx(0.02)


def test_step_multiplier_widens_thresholds_where_the_demo_moves_fast():
    demo = np.array([[0.0], [0.01], [0.1], [0.11]])
    rewarder = make(demo, initial_threshold=0.02, threshold_step_multiplier=2.0)
    np.testing.assert_allclose(rewarder.thresholds[:, 0], [0.02, 0.18, 0.18, 0.02])


def test_next_steps_keep_the_waypoint_the_demo_jumps_into_tight():
    demo = np.array([[0.0], [0.01], [0.1], [0.11]])  # a jump of 0.09 into waypoint 2
    rewarder = make(demo, initial_threshold=0.02, threshold_step_multiplier=2.0, threshold_steps="next")
    np.testing.assert_allclose(rewarder.thresholds[:, 0], [0.02, 0.18, 0.02, 0.02])  # the goal has no next move
    assert not rewarder.compute(np.array([0.07])).proximal  # nearest is waypoint 2, 3 cm short of it
    assert make(demo, threshold_step_multiplier=2.0).compute(np.array([0.07])).proximal  # "both" accepts it


def test_threshold_steps_must_be_a_known_rule():
    with pytest.raises(ValueError, match="threshold_steps must be 'both' or 'next'"):
        WaypointRewardConfig(threshold_steps="prev")


def test_state_dict_round_trip_and_reset(point_demo_states):
    rewarder = make(point_demo_states)
    for _ in range(25):
        rewarder.compute(np.array([0.4, 0.05]))
    saved = rewarder.state_dict()
    other = make(point_demo_states)
    other.load_state_dict(saved)
    np.testing.assert_array_equal(other.thresholds, rewarder.thresholds)
    np.testing.assert_array_equal(other.miss_counts, rewarder.miss_counts)
    rewarder.reset()  # a new episode keeps what was learned
    np.testing.assert_array_equal(rewarder.thresholds, other.thresholds)
    rewarder.forget()
    np.testing.assert_array_equal(rewarder.thresholds, rewarder.initial_thresholds)
    with pytest.raises(ValueError, match="another demonstration"):
        make(point_demo_states[:5]).load_state_dict(saved)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"gamma": 1.0}, "gamma"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"initial_threshold": -0.1}, "initial_threshold"),
        ({"initial_threshold": 0.0, "threshold_step_multiplier": 0.0}, "could ever be proximal"),
        ({"misses_before_growth": 0}, "misses_before_growth"),
    ],
)
def test_config_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        WaypointRewardConfig(**kwargs)


def test_rejects_bad_demo_and_features(point_demo_states):
    with pytest.raises(ValueError, match="at least 2|shape"):
        WaypointRewarder(demo_features=np.zeros((1, 2)), config=WaypointRewardConfig())
    with pytest.raises(ValueError, match="NaN"):
        WaypointRewarder(demo_features=np.array([[0.0], [np.nan]]), config=WaypointRewardConfig())
    with pytest.raises(ValueError, match="feature_scale"):
        WaypointRewarder(demo_features=point_demo_states, config=WaypointRewardConfig(), feature_scale=np.ones(3))
    with pytest.raises(ValueError, match="shape"):
        make(point_demo_states).compute(np.zeros(3))


def test_growth_stops_at_the_cap(point_demo_states):
    rewarder = make(point_demo_states, max_threshold_growth=1.5)
    for _ in range(10 * 40):
        rewarder.compute(np.array([0.4, 0.2]))
    np.testing.assert_allclose(rewarder.thresholds[4], [0.03, 0.03])
    unbounded = make(point_demo_states)
    for _ in range(10 * 40):
        unbounded.compute(np.array([0.4, 0.2]))
    np.testing.assert_allclose(unbounded.thresholds[4], [0.06, 0.06])
    with pytest.raises(ValueError, match="max_threshold_growth"):
        WaypointRewardConfig(max_threshold_growth=0.5)


def test_growth_window_counts_only_misses_just_ahead_of_the_last_hit(point_demo_states):
    rewarder = make(point_demo_states, growth_window=2)
    miss_at_4 = np.array([0.4, 0.05])
    rewarder.reset()
    for _ in range(20):  # no hit yet this episode: nothing counts
        rewarder.compute(miss_at_4)
    assert rewarder.growth_counts[4] == 0 and rewarder.miss_counts[4] == 0
    rewarder.compute(np.array([0.8, 0.0]))  # hit waypoint 0: 4 is too far ahead
    for _ in range(20):
        rewarder.compute(miss_at_4)
    assert rewarder.growth_counts[4] == 0
    rewarder.compute(np.array([0.2, 0.0]))  # hit waypoint 6: 4 is behind
    for _ in range(20):
        rewarder.compute(miss_at_4)
    assert rewarder.growth_counts[4] == 0
    rewarder.compute(np.array([0.5, 0.0]))  # hit waypoint 3: 4 is next
    for _ in range(10):
        rewarder.compute(miss_at_4)
    assert rewarder.growth_counts[4] == 1
    rewarder.reset()  # a new episode forgets the last hit
    for _ in range(10):
        rewarder.compute(miss_at_4)
    assert rewarder.growth_counts[4] == 1
    with pytest.raises(ValueError, match="growth_window"):
        WaypointRewardConfig(growth_window=0)


def test_default_config_does_not_grow(point_demo_states):
    rewarder = WaypointRewarder(demo_features=point_demo_states, config=WaypointRewardConfig(threshold_step_multiplier=0.0))
    rewarder.reset()
    rewarder.compute(np.array([0.5, 0.0]))
    for _ in range(100):
        rewarder.compute(np.array([0.4, 0.2]))
    np.testing.assert_array_equal(rewarder.thresholds, rewarder.initial_thresholds)
    assert rewarder.growth_counts.sum() == 0 and rewarder.miss_counts[4] == 0  # misses counted, growth capped


def test_near_value_slope_falls_off_with_box_widths(point_demo_states):
    rewarder = make(point_demo_states, near_value_slope=2.0)
    inside = rewarder.score(np.array([0.4, 0.01]))[0]
    one_width_out = rewarder.score(np.array([0.4, 0.04]))[0]  # 0.02 past a 0.02 box: e = 1
    far = rewarder.score(np.array([0.4, 0.5]))[0]
    assert inside.proximal and not one_width_out.proximal
    assert one_width_out.value == pytest.approx(rewarder.values[4] - 2.0)
    assert far.value == pytest.approx(rewarder.far_value)
    assert make(point_demo_states).score(np.array([0.4, 0.04]))[0].value == pytest.approx(rewarder.far_value)


def test_near_window_gives_the_near_value_only_just_past_the_episodes_progress(point_demo_states):
    rewarder = make(point_demo_states, near_value_slope=2.0, near_window=2)
    far, values = rewarder.far_value, rewarder.values

    def just_off(waypoint):  # 0.01 past the waypoint's 0.02 box: e = 0.5, near value r(t) - 1
        return np.array([0.8 - 0.1 * waypoint, 0.03])

    rewarder.reset()
    assert rewarder.compute(just_off(1)).value == pytest.approx(far)  # no box reached yet
    assert rewarder.compute(np.array([0.8, 0.0])).proximal  # waypoint 0
    assert rewarder.compute(just_off(2)).value == pytest.approx(values[2] - 1.0)
    assert rewarder.compute(just_off(3)).value == pytest.approx(far)  # 3 past waypoint 0
    assert rewarder.compute(np.array([0.6, 0.0])).proximal  # waypoint 2
    assert rewarder.compute(just_off(4)).value == pytest.approx(values[4] - 1.0)
    assert rewarder.compute(just_off(1)).value == pytest.approx(values[1] - 1.0)  # behind the progress: near
    rewarder.reset()
    assert rewarder.compute(just_off(2)).value == pytest.approx(far)  # a new episode starts from nothing
    assert rewarder.score(just_off(4), last_proximal=2)[0].value == pytest.approx(values[4] - 1.0)
    assert rewarder.score(just_off(4))[0].value == pytest.approx(far)
    batch = rewarder.score(np.stack([just_off(4)] * 3), last_proximal=np.array([2, 1, -1]))
    assert [s.value for s in batch] == pytest.approx([values[4] - 1.0, far, far])
    assert make(point_demo_states, near_value_slope=2.0).score(just_off(4))[0].value == pytest.approx(values[4] - 1.0)
    with pytest.raises(ValueError, match="near_window"):
        WaypointRewardConfig(near_window=-1, near_value_slope=1.0)
    with pytest.raises(ValueError, match="near_value_slope = 0 gives none"):
        WaypointRewardConfig(near_window=2)


def test_near_window_counts_from_the_last_box_not_the_furthest(point_demo_states):
    rewarder = make(point_demo_states, near_value_slope=2.0, near_window=2)
    rewarder.reset()
    assert rewarder.compute(np.array([0.4, 0.0])).index == 4  # waypoint 4's box
    assert rewarder.compute(np.array([0.7, 0.0])).index == 1  # back to waypoint 1's
    assert rewarder.compute(np.array([0.3, 0.03])).value == pytest.approx(rewarder.far_value)  # 5 > 1 + 2
    assert rewarder.score(np.array([0.3, 0.03]), last_proximal=1)[0].value == pytest.approx(rewarder.far_value)


def test_near_value_radius_gives_the_far_value_beyond_it(point_demo_states):
    rewarder = make(point_demo_states, near_value_slope=0.05, near_value_radius=2.0)
    values, far = rewarder.values, rewarder.far_value
    within = rewarder.score(np.array([0.4, 0.06]))[0]  # 0.04 past a 0.02 box: e = 2, on the radius
    beyond = rewarder.score(np.array([0.4, 0.061]))[0]
    assert within.value == pytest.approx(values[4] - 0.05 * 2.0) and within.value > far
    assert beyond.index == 4 and beyond.value == pytest.approx(far)
    unlimited = make(point_demo_states, near_value_slope=0.05)
    assert unlimited.score(np.array([0.4, 0.061]))[0].value == pytest.approx(values[4] - 0.05 * 2.05)
    rewarder.reset()
    assert rewarder.compute(np.array([0.4, 0.061])).value == pytest.approx(far)
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="near_value_radius"):
            WaypointRewardConfig(near_value_radius=bad, near_value_slope=1.0)
    with pytest.raises(ValueError, match="near_value_slope = 0 gives none"):
        WaypointRewardConfig(near_value_radius=2.0)


def test_near_beyond_window_frontier_scores_a_shortcut_from_the_windows_last_box(point_demo_states):
    slope = 0.05  # small enough that none of the values below reach the far value
    rewarder = make(point_demo_states, near_value_slope=slope, near_window=2, near_beyond_window="frontier")
    values, far = rewarder.values, rewarder.far_value

    def just_off(waypoint):  # 0.01 past the waypoint's 0.02 box: e = 0.5
        return np.array([0.8 - 0.1 * waypoint, 0.03])

    rewarder.reset()
    # no box yet: the frontier is waypoint 1 (= -1 + 2), and waypoint 1 itself is scored as usual
    assert rewarder.compute(just_off(1)).value == pytest.approx(values[1] - slope * 0.5)
    assert rewarder.compute(np.array([0.8, 0.0])).proximal  # waypoint 0: the frontier moves to 2
    assert rewarder.compute(just_off(2)).value == pytest.approx(values[2] - slope * 0.5)
    # waypoint 6, 4 past the window's end, is measured from waypoint 2's box: 0.4 away, e = 19
    shortcut = rewarder.compute(just_off(6))
    assert shortcut.index == 6 and not shortcut.proximal
    assert shortcut.value == pytest.approx(values[2] - slope * 19.0) and shortcut.value > far
    assert rewarder.compute(just_off(3)).value == pytest.approx(values[2] - slope * 4.0)  # 0.1 from waypoint 2
    assert rewarder.score(just_off(3), last_proximal=1)[0].value == pytest.approx(values[3] - slope * 0.5)
    batch = rewarder.score(np.stack([just_off(3)] * 3), last_proximal=np.array([1, 0, -1]))
    assert [s.value for s in batch] == pytest.approx([values[3] - slope * 0.5, values[2] - slope * 4.0,
                                                      values[1] - slope * 9.0])
    # the far value still floors it, as for any near value
    steep = make(point_demo_states, near_value_slope=2.0, near_window=2, near_beyond_window="frontier")
    assert steep.score(just_off(6), last_proximal=0)[0].value == pytest.approx(far)
    # past the window nothing pays more than the window's last waypoint, and nearer to its box pays more
    path = np.stack([np.linspace(0.6, 0.0, 61), np.full(61, 0.03)], axis=1)
    capped = np.array([s.value for s in rewarder.score(path, last_proximal=0)])
    assert np.all(capped <= values[2] - slope * 0.5 + 1e-12)
    assert np.all(np.diff(capped) <= 1e-12) and capped[-1] < capped[0]
    with pytest.raises(ValueError, match="near_beyond_window"):
        WaypointRewardConfig(near_beyond_window="clamp")


def test_inside_value_slope_points_at_the_waypoint_and_keeps_the_box_edge(point_demo_states):
    rewarder = make(point_demo_states, inside_value_slope=0.3)
    at_waypoint = rewarder.score(np.array([0.4, 0.0]))[0]
    half_way = rewarder.score(np.array([0.4, 0.01]))[0]  # 0.01 of a 0.02 box on one of 2 features
    corner = rewarder.score(np.array([0.42, 0.02]))[0]  # on the box's corner: rho = 1
    outside = rewarder.score(np.array([0.4, 0.03]))[0]
    assert at_waypoint.value == pytest.approx(rewarder.values[4])
    assert half_way.value == pytest.approx(rewarder.values[4] - 0.3 * np.sqrt(0.5**2 / 2))
    assert corner.proximal and corner.value == pytest.approx(rewarder.values[4] - 0.3)
    assert not outside.proximal and outside.value == pytest.approx(rewarder.far_value)  # outside: Eq. 3 unchanged
    with pytest.raises(ValueError, match="inside_value_slope"):
        WaypointRewardConfig(inside_value_slope=-1.0)


def test_inside_progress_rises_towards_the_next_waypoint_inside_a_box(point_demo_states):
    rewarder = make(point_demo_states, initial_threshold=0.06, inside_progress=0.5)
    gain = rewarder.values[5] - rewarder.values[4]  # the demo steps from 0.4 (waypoint 4) to 0.3
    at_waypoint = rewarder.score(np.array([0.4, 0.0]))[0]
    a_third_on = rewarder.score(np.array([0.3667, 0.02]))[0]  # the sideways offset does not count
    backwards = rewarder.score(np.array([0.43, 0.0]))[0]
    at_goal = rewarder.score(np.array([-0.03, 0.0]))[0]
    outside = rewarder.score(np.array([0.3667, 0.07]))[0]
    assert at_waypoint.value == pytest.approx(rewarder.values[4])
    assert a_third_on.index == 4 and a_third_on.value == pytest.approx(rewarder.values[4] + 0.5 * 0.333 * gain)
    assert backwards.value == pytest.approx(rewarder.values[4])  # lam is clipped at 0
    assert at_goal.index == 8 and at_goal.value == pytest.approx(rewarder.values[8])  # the goal has no next step
    assert not outside.proximal and outside.value == pytest.approx(rewarder.far_value)
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="inside_progress"):
            WaypointRewardConfig(inside_progress=bad)


def test_inside_progress_keeps_waypoints_in_order_along_the_demo(point_demo_states):
    rewarder = make(point_demo_states, initial_threshold=0.06, inside_progress=1.0)
    path = np.stack([np.linspace(0.8, 0.0, 161), np.zeros(161)], axis=1)
    values = np.array([s.value for s in rewarder.score(path)])
    assert np.all(np.diff(values) >= -1e-12) and values[-1] == pytest.approx(rewarder.values[-1])


def test_a_demo_that_pauses_scores_its_repeated_waypoint_flat():
    demo = np.array([[0.2, 0.0], [0.1, 0.0], [0.1, 0.0], [0.0, 0.0]])
    rewarder = make(demo, initial_threshold=0.03, inside_progress=1.0)
    scores = rewarder.score(np.array([[0.1, 0.01], [0.09, 0.0]]))
    assert [s.index for s in scores] == [1, 1]  # the first of the two equal waypoints is the nearest
    assert [s.value for s in scores] == pytest.approx([rewarder.values[1]] * 2)  # it has no step out


@pytest.mark.parametrize("slopes", [{}, {"inside_value_slope": 0.3}, {"near_value_slope": 2.0}, {"inside_progress": 1.0},
                                    {"near_value_slope": 2.0, "near_window": 3},
                                    {"near_value_slope": 2.0, "near_window": 3, "near_beyond_window": "frontier"},
                                    {"near_value_slope": 2.0, "near_value_radius": 1.5}])
def test_compute_scores_one_state_as_the_batched_score_does(rng, slopes):
    demo = rng.normal(size=(40, 5)) * 0.1
    config = WaypointRewardConfig(gamma=0.95, max_episode_steps=50, initial_threshold=0.03, **slopes)
    batched = WaypointRewarder(demo_features=demo, config=config, feature_scale=np.array([1, 1, 1, 1, 0.1]))
    online = WaypointRewarder(demo_features=demo, config=config, feature_scale=np.array([1, 1, 1, 1, 0.1]))
    states = demo[rng.integers(0, 40, 300)] + rng.normal(size=(300, 5)) * 0.03
    for step, state in enumerate(states):
        if step % 20 == 0:
            online.reset()
        expected = batched.score(state, last_proximal=online.last_proximal)[0]
        got = online.compute(state)
        assert (got.index, got.proximal) == (expected.index, expected.proximal)
        assert got.value == pytest.approx(expected.value, abs=1e-12)
        batched.thresholds = online.thresholds.copy()  # compute may grow them; keep both alike
    assert any(batched.score(s)[0].proximal for s in states) and not all(batched.score(s)[0].proximal for s in states)


def test_retargeting_from_the_demo_s_own_start_keeps_the_demo(point_demo_states):
    rewarder = make(point_demo_states, retarget=True)
    np.testing.assert_allclose(rewarder.retargeted_waypoints(point_demo_states[0]), point_demo_states)


def test_retargeting_stretches_a_feature_the_demo_moves_and_shifts_one_it_returns():
    # feature 0 goes 0.4 -> 0 (moved); feature 1 goes out to 0.1 and back to 0 (returns where it started)
    demo = np.array([[0.4, 0.0], [0.2, 0.1], [0.0, 0.0]])
    rewarder = make(demo, retarget=True)
    path = rewarder.retargeted_waypoints(np.array([0.8, 0.3]))
    np.testing.assert_allclose(path[:, 0], [0.8, 0.4, 0.0])  # the goal value stays, the path stretches 2x
    # the start's offset of 0.3 fades to 0 along the demo's path length (half of it at waypoint 1)
    np.testing.assert_allclose(path[:, 1], [0.3, 0.1 + 0.15, 0.0])
    rewarder.reset(start_features=np.array([0.8, 0.3]))
    assert rewarder.compute(np.array([0.43, 0.25])).proximal  # 3 cm off waypoint 1: inside its box, widened 2x on feature 0
    assert not rewarder.compute(np.array([0.4, 0.28])).proximal  # 3 cm off on feature 1, whose box is as it was


def test_retargeted_states_score_what_the_demo_s_states_score():
    demo = np.stack([np.linspace(0.8, 0.0, 9), np.full(9, 0.2)], axis=1)  # feature 1: never moved
    rewarder = make(demo, retarget=True)
    start = np.array([0.4, -0.1])
    path = rewarder.retargeted_waypoints(start)
    rewarder.reset(start_features=start)
    online = [rewarder.compute(state) for state in path]
    assert all(score.proximal for score in online) and [score.index for score in online] == list(range(9))
    np.testing.assert_allclose([score.value for score in online], rewarder.values)
    assert rewarder.score(path, start_features=start) == online  # batched, one start for all rows
    assert rewarder.score(path, start_features=np.stack([start] * 9)) == online  # one start per row
    assert not any(score.proximal for score in rewarder.score(path[:-1]))  # the demo's own states: its goal only


def test_without_retarget_an_episode_s_start_changes_nothing(point_demo_states):
    plain = make(point_demo_states)
    plain.reset(start_features=np.array([0.4, 0.3]))
    assert plain.compute(point_demo_states[3]).proximal
    assert plain.score(point_demo_states, start_features=np.array([0.4, 0.3])) == plain.score(point_demo_states)


def test_reset_without_a_start_and_forget_go_back_to_the_demo_s_states(point_demo_states):
    rewarder = make(point_demo_states, retarget=True)
    for back in (lambda: rewarder.reset(), rewarder.forget):
        rewarder.reset(start_features=np.array([0.4, 0.3]))
        assert not rewarder.compute(point_demo_states[3]).proximal
        back()
        assert rewarder.compute(point_demo_states[3]).proximal
