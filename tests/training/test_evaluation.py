from __future__ import annotations

import numpy as np

from wayex.training.evaluation import evaluate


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
