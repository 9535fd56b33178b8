from __future__ import annotations

import numpy as np
import pytest

from wayex.reward import WaypointRewardConfig, WaypointRewarder
from wayex.training.evaluation import BoxShare, box_share, evaluate, highest_entered_waypoint


class TowardsTheOrigin:
    """Moves the point straight at the origin, and counts the episodes it is told of."""

    def __init__(self) -> None:
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def predict(self, observation, deterministic=False):
        direction = -np.asarray(observation, dtype=np.float64)
        return (direction / max(np.linalg.norm(direction), 1e-9)).astype(np.float32), None


def test_evaluate_counts_successes_and_resets_a_policy_that_keeps_episode_state(point_env):
    policy = TowardsTheOrigin()
    result = evaluate(policy, point_env, episodes=3, placement="demo", sigma=0.0, demo_placement=np.array([0.8, 0.0]),
                      deterministic=True, seed=0)
    assert result.success_rate == 1.0 and policy.resets == 3
    assert result.mean_length == 8.0  # 0.8 at 0.1 per step, success below 0.1


def test_evaluate_takes_a_policy_without_reset(point_env):
    class NoReset:
        def predict(self, observation, deterministic=False):
            return np.zeros(2, dtype=np.float32), None

    result = evaluate(NoReset(), point_env, episodes=2, placement="demo", sigma=0.0, demo_placement=np.array([0.8, 0.0]),
                      deterministic=True, seed=0)
    assert result.success_rate == 0.0 and result.mean_length == 20.0


def test_evaluate_measures_how_far_along_the_demo_each_episode_gets(point_env, point_demo_states):
    rewarder = WaypointRewarder(demo_features=point_demo_states,
                                config=WaypointRewardConfig(initial_threshold=0.02, threshold_step_multiplier=0.0))
    before = rewarder.state_dict()
    common = dict(placement="demo", sigma=0.0, demo_placement=np.array([0.8, 0.0]), deterministic=True, seed=0,
                  rewarder=rewarder)
    followed = evaluate(TowardsTheOrigin(), point_env, episodes=2, **common)
    assert followed.best_waypoint == 8 and followed.mean_best_waypoint == 8.0  # the demo's last state, the origin

    class Still:
        def predict(self, observation, deterministic=False):
            return np.zeros(2, dtype=np.float32), None

    stayed = evaluate(Still(), point_env, episodes=2, **common)
    assert stayed.best_waypoint == 0 and stayed.as_dict()["mean_best_waypoint"] == 0.0  # never left the start's box
    for key, value in before.items():  # measuring grows no threshold and counts no miss
        np.testing.assert_array_equal(rewarder.state_dict()[key], value)


def test_evaluate_without_a_rewarder_reports_no_waypoint(point_env):
    result = evaluate(TowardsTheOrigin(), point_env, episodes=1, placement="demo", sigma=0.0,
                      demo_placement=np.array([0.8, 0.0]), deterministic=True, seed=0)
    assert result.best_waypoint == -1 and result.mean_best_waypoint == -1.0


def test_rows_rank_by_success_then_by_how_far_along_the_demo_they_got():
    from wayex.training.callbacks import evaluation_rank

    rows = [
        {"success_demo": 0.0, "eval_mean_best_waypoint": 40.0},
        {"success_demo": 0.0, "eval_mean_best_waypoint": 55.5},
        {"success_demo": 0.1, "eval_mean_best_waypoint": 20.0},
        {"success_demo": 0.1, "eval_mean_best_waypoint": float("nan")},  # a row from before the column
    ]
    assert sorted(range(4), key=lambda i: evaluation_rank(rows[i])) == [0, 1, 3, 2]


def test_rows_rank_by_full_distribution_success_first():
    from wayex.training.callbacks import evaluation_rank

    rows = [
        {"success_full": 0.2, "success_demo": 1.0, "eval_mean_best_waypoint": 90.0},
        {"success_full": 0.4, "success_demo": 0.5, "eval_mean_best_waypoint": 10.0},
        {"success_full": float("nan"), "success_demo": 1.0, "eval_mean_best_waypoint": 90.0},  # not measured
    ]
    assert sorted(range(3), key=lambda i: evaluation_rank(rows[i])) == [2, 0, 1]


def test_full_distribution_episodes_are_the_same_placements_whatever_the_run_s_seed(point_env):
    from wayex.training.callbacks import FULL_DISTRIBUTION_SEED

    class RecordStarts(TowardsTheOrigin):
        def __init__(self) -> None:
            super().__init__()
            self.starts: list[np.ndarray] = []

        def predict(self, observation, deterministic=False):
            if not self.starts or self.fresh:
                self.starts.append(np.array(observation))
                self.fresh = False
            return super().predict(observation, deterministic)

        def reset(self) -> None:
            super().reset()
            self.fresh = True

    seen = []
    for run_seed in (1, 2):
        policy = RecordStarts()
        env = type(point_env)(seed=run_seed)  # the eval env of a run with another seed
        evaluate(policy, env, episodes=4, placement="uniform", sigma=0.0, demo_placement=None,
                 deterministic=True, seed=FULL_DISTRIBUTION_SEED)
        seen.append(np.stack(policy.starts))
    np.testing.assert_array_equal(seen[0], seen[1])
    assert len({tuple(start) for start in seen[0]}) == 4  # four different placements


def test_the_highest_entered_waypoint_of_a_retargeting_rewarder_counts_from_the_episode_s_start(point_demo_states):
    config = dict(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0)
    retargeting = WaypointRewarder(demo_features=point_demo_states, config=WaypointRewardConfig(**config, retarget=True))
    plain = WaypointRewarder(demo_features=point_demo_states, config=WaypointRewardConfig(**config))
    episode = retargeting.retargeted_waypoints(np.array([0.4, 0.3]))[:6]  # six states along the retargeted path
    assert highest_entered_waypoint(retargeting, episode) == 5
    assert highest_entered_waypoint(plain, episode) == -1


def test_a_feature_weight_shrinks_that_features_box_and_no_other(point_demo_states):
    config = WaypointRewardConfig(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0)
    high = point_demo_states + np.array([0.0, 0.015])  # the demo's path, 1.5 cm off in y
    for scale, in_box in (((1.0, 1.0), 1.0), ((2.0, 1.0), 1.0), ((1.0, 2.0), 0.0)):
        rewarder = WaypointRewarder(demo_features=point_demo_states, config=config, feature_scale=np.array(scale))
        assert box_share(rewarder, high).in_box_share == in_box


def test_an_episode_from_a_demo_state_counts_only_the_states_after_it(point_demo_states):
    rewarder = WaypointRewarder(demo_features=point_demo_states,
                                config=WaypointRewardConfig(gamma=0.9, max_episode_steps=20, initial_threshold=0.02,
                                                            threshold_step_multiplier=0.0))
    off = point_demo_states[3:] + np.array([0.0, 0.05])
    from_third = np.vstack([point_demo_states[2], off])  # restored at the demo's state 2, then off its boxes
    assert box_share(rewarder, from_third, from_demo_state=True) == BoxShare(in_box_share=0.0, highest_waypoint=-1)
    assert box_share(rewarder, from_third) == BoxShare(in_box_share=1 / 7, highest_waypoint=2)  # the start counted
    with pytest.raises(ValueError, match="a state to count"):
        box_share(rewarder, from_third[:1], from_demo_state=True)


def test_the_box_share_of_a_retargeting_rewarder_counts_along_the_path_from_the_episode_s_start(point_demo_states):
    config = dict(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0)
    retargeting = WaypointRewarder(demo_features=point_demo_states, config=WaypointRewardConfig(**config, retarget=True))
    episode = retargeting.retargeted_waypoints(np.array([0.4, 0.3]))[:6]
    assert box_share(retargeting, episode) == BoxShare(in_box_share=1.0, highest_waypoint=5)
    assert box_share(retargeting, episode, from_demo_state=True).in_box_share < 1.0  # the demo's own path instead
