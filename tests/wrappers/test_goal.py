from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from wayex.experts import record_demos
from wayex.tasks import get_task
from wayex.wrappers import GoalConditionedView


def test_splits_the_observation_and_scores_goals_as_the_task_does():
    entry = get_task("door-open")
    layout = entry.spec.goal_layout
    env = GoalConditionedView(entry.make_env(seed=0), layout)
    obs, _ = env.reset(seed=0)
    assert obs["observation"].shape == (36,) and obs["achieved_goal"].shape == obs["desired_goal"].shape == (3,)
    # relabelled rewards agree with the env's own success on a real successful demo
    demo = record_demos("door-open", episodes=1, seed=0)[0]
    raw = demo.observations
    rewards = env.compute_reward(raw[:, layout.achieved_goal], raw[:, layout.desired_goal], {})
    assert rewards.shape == (len(raw),) and rewards[0] == -1.0 and rewards[-1] == 0.0
    assert set(np.unique(rewards)) <= {-1.0, 0.0}
    env.close()


@pytest.mark.integration
def test_passes_sb3_check_env():
    entry = get_task("door-open")
    env = GoalConditionedView(entry.make_env(seed=0), entry.spec.goal_layout)
    check_env(env, warn=False)
    env.close()
