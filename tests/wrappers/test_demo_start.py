from __future__ import annotations

import numpy as np
import pytest

from wayex.curriculum import DemoStartConfig, DemoStartSchedule
from wayex.demo import Demonstration
from wayex.experts import record_demos
from wayex.tasks import make_env
from wayex.wrappers import DemoStartWrapper

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def peg_demo() -> Demonstration:
    return record_demos("peg-insert-side", episodes=1, seed=0)[0]


def wrapped(demo: Demonstration, probability: float, seed: int = 0, **config) -> DemoStartWrapper:
    env = make_env("peg-insert-side", seed=0)
    env.set_placement("demo", demo.placement)
    schedule = DemoStartSchedule(DemoStartConfig(probability=probability, **config), num_states=demo.num_states)
    return DemoStartWrapper(env, demo, schedule, seed=seed)


def test_every_reset_starts_from_a_demo_state_of_the_schedules_window(peg_demo):
    env = wrapped(peg_demo, 1.0, step=5)
    window = range(env.schedule.start, env.schedule.start + 5)
    for _ in range(8):
        obs, info = env.reset()
        assert info["demo_start"] in window
        np.testing.assert_allclose(obs, peg_demo.observations[info["demo_start"]], atol=1e-6)
        _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
        assert info["demo_start"] in window


def test_the_share_of_demo_starts_is_the_probability_and_the_draws_are_seeded(peg_demo):
    def starts(seed: int) -> list[int]:
        env = wrapped(peg_demo, 0.3, seed=seed)
        return [env.reset()[1]["demo_start"] for _ in range(200)]

    first = starts(7)
    assert 0.2 < np.mean([s >= 0 for s in first]) < 0.4
    assert first == starts(7) and first != starts(8)
    env = wrapped(peg_demo, 0.3, seed=7)
    ordinary = [obs for obs, info in (env.reset() for _ in range(10)) if info["demo_start"] < 0]
    assert ordinary  # they start where the demo does (sigma 0)
    np.testing.assert_allclose(ordinary[0], peg_demo.observations[0], atol=1e-6)


def test_a_demo_start_episode_that_finishes_moves_the_start_back(peg_demo):
    env = wrapped(peg_demo, 1.0, step=5, window_episodes=1, min_success_rate=1.0)
    first_start = env.schedule.start
    _, info = env.reset()
    terminated = False
    for action in peg_demo.actions[info["demo_start"]:]:  # the demo's own moves finish the task
        _, _, terminated, truncated, step_info = env.step(action.astype(np.float32))
    assert terminated and step_info["is_success"]
    assert env.schedule.episodes == 1 and env.schedule.start == first_start - 5
    _, info = env.reset()
    for _ in range(150):  # standing still times out: a failed window does not move the start
        _, _, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
        if terminated or truncated:
            break
    assert truncated and env.schedule.episodes == 2 and env.schedule.start == first_start - 5


def test_the_dynamic_time_limit_cuts_a_demo_start_episode_and_the_frontier_window_counts_only_its_start(peg_demo):
    env = wrapped(peg_demo, 1.0, step=5, time_limit_ratio=2.0, count="frontier", sampler="geometric")
    env.schedule.start = 10  # before the grasp: from the demo's last states the peg is already in
    lengths, counted = [], []
    for _ in range(4):
        _, info = env.reset()
        start, window_before = info["demo_start"], len(env.schedule.window)
        for steps in range(1, 151):  # standing still never succeeds: only the time limit ends it
            _, _, terminated, truncated, step_info = env.step(np.zeros(4, dtype=np.float32))
            if terminated or truncated:
                break
        assert truncated and not terminated and step_info["demo_start"] == start
        lengths.append((steps, 16 + (peg_demo.num_states - 1 - start) // 2))
        counted.append((len(env.schedule.window) - window_before, start == env.schedule.start))
    assert all(steps == limit for steps, limit in lengths)
    assert all(added == int(at_start) for added, at_start in counted) and env.schedule.episodes == 4


def test_a_demo_without_simulator_states_is_refused(peg_demo):
    env = make_env("peg-insert-side", seed=0)
    bare = Demonstration(states=peg_demo.states, feature_names=peg_demo.feature_names, task_id=peg_demo.task_id, placement=peg_demo.placement)
    schedule = DemoStartSchedule(DemoStartConfig(probability=0.5), num_states=bare.num_states)
    with pytest.raises(ValueError, match="simulator states"):
        DemoStartWrapper(env, bare, schedule)
