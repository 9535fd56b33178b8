"""The forward curriculum (``--forward-share``): its pool, its priorities, its share and its wrapper."""

from __future__ import annotations

import numpy as np
import pytest

from wayex.forward_curriculum import (
    EDGE, SOLVED, UNSOLVED, ForwardCurriculumConfig, PlacementPool, from_forward_pool, rank_weights,
)
from wayex.wrappers import DemoStartWrapper, ForwardPlacementWrapper


def _pool(size: int = 4, **kwargs) -> PlacementPool:
    config = ForwardCurriculumConfig(share=kwargs.pop("share", 1.0), pool=size, **kwargs)
    return PlacementPool(config, placements=np.linspace(-0.9, 0.9, 2 * size).reshape(size, 2))


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="share"):
        ForwardCurriculumConfig(share=0.0)
    with pytest.raises(ValueError, match="share"):
        ForwardCurriculumConfig(share=1.5)
    with pytest.raises(ValueError, match="pool and window_episodes"):
        ForwardCurriculumConfig(share=0.5, pool=0)
    with pytest.raises(ValueError, match="holds 3 placements"):
        PlacementPool(ForwardCurriculumConfig(share=0.5, pool=3), placements=np.zeros((2, 2)))


def test_rank_weights_share_a_rank_among_equal_scores_and_favour_the_best_group():
    weights = rank_weights(np.array([1.0, 3.0, 2.0, 3.0]), 0.1)
    assert weights[1] == weights[3] and weights.sum() == pytest.approx(1.0)
    # ranks: the two best 2 + 1 = 3, then 4, then 5 (RFCL's rankmin), each weighed (1 / rank) ** 10
    expected = np.array([5.0, 3.0, 4.0, 3.0]) ** -10.0
    assert np.allclose(weights, expected / expected.sum())
    assert np.allclose(rank_weights(np.zeros(5), 0.1), 0.2)  # all equal: uniform


def test_scores_follow_the_last_five_episodes_of_each_placement():
    pool = _pool()
    assert pool.scores().tolist() == [UNSOLVED] * 4  # never tried: unsolved, as RFCL marks its seeds
    pool.record(0, True)
    for outcome in (True, True, True, True, False, True, True, True):
        pool.record(1, outcome)
    for _ in range(3):
        pool.record(2, False)
    # 0: one success, the four episodes it has not had count as failures; 1's last five: 4 of 5
    assert pool.scores().tolist() == [EDGE, SOLVED, UNSOLVED, UNSOLVED]
    assert pool.outcomes[1] == [True, False, True, True, True] and pool.episodes == 12
    assert pool.solved_share() == 0.25


def test_the_edge_of_ability_is_drawn_first_and_staleness_reaches_the_others(rng):
    pool = _pool(size=10)
    pool.scale = 1.0
    pool.record(3, True)
    pool.record(3, False)  # some success, not solved: the edge
    draws = [pool.draw(rng) for _ in range(500)]
    counts = np.bincount(draws, minlength=10)
    assert counts[3] > 400  # (1 - staleness) of the draws and more
    assert (counts > 0).sum() >= 5  # staleness draws placements not drawn for long


def test_the_share_follows_the_other_episodes_window_and_draws_nothing_at_zero(rng):
    pool = _pool(window_episodes=4, share=0.5)
    assert all(pool.draw(rng) is None for _ in range(100))  # the demo unsolved: no pool episode
    for outcome in (True, True, True, False):
        pool.record_other(outcome)
    assert pool.share == pytest.approx(0.375)
    assert 0.25 < np.mean([pool.draw(rng) is not None for _ in range(2000)]) < 0.5
    for _ in range(4):
        pool.record_other(False)
    assert pool.share == 0.0


def test_a_rejected_placement_is_never_drawn_and_an_all_rejected_pool_draws_none(rng):
    pool = _pool(size=3)
    pool.scale = 1.0
    pool.reject(1)
    assert 1 not in {pool.draw(rng) for _ in range(300)}
    pool.reject(0), pool.reject(2)
    assert pool.draw(rng) is None and pool.solved_share() == 0.0


def test_state_round_trip_and_a_pool_of_other_placements_is_refused(rng):
    pool = _pool()
    pool.scale = 1.0
    for index in (pool.draw(rng) for _ in range(6)):
        pool.record(index, index % 2 == 0)
    pool.record_other(True)
    pool.reject(2)
    other = _pool()
    other.load_state_dict(pool.state_dict())
    assert other.state_dict() == pool.state_dict()
    assert np.array_equal(other.priorities(), pool.priorities())
    shifted = PlacementPool(pool.config, placements=pool.placements + 0.1)
    with pytest.raises(ValueError, match="other placements"):
        shifted.load_state_dict(pool.state_dict())


def test_full_placements_leave_the_env_s_generator_and_mode_alone(point_env):
    twin = type(point_env)(seed=0)
    twin.set_placement("demo", np.array([0.8, 0.0]))
    twin.set_sigma(0.3), point_env.set_sigma(0.3)
    placements = point_env.full_placements(50, seed=7)
    assert placements.shape == (50, 2) and placements.min() < -0.5 and placements.max() > 0.5
    assert np.array_equal(placements, point_env.full_placements(50, seed=7))
    assert point_env.placement_mode == "demo"
    assert np.array_equal([point_env.reset()[0] for _ in range(10)], [twin.reset()[0] for _ in range(10)])


def test_place_next_places_one_reset_only_and_checks_the_placement(point_env):
    point_env.place_next(np.array([-0.5, 0.25]))
    assert np.allclose(point_env.reset(seed=0)[0], [-0.5, 0.25])
    assert np.allclose(point_env.reset()[0], [0.8, 0.0])  # the demo's again, sigma 0
    with pytest.raises(ValueError, match="outside the task's range"):
        point_env.place_next(np.array([1.5, 0.0]))
    with pytest.raises(ValueError, match="2 entries"):
        point_env.place_next(np.zeros(3))


def _run_episodes(env, count: int, *, succeed) -> list[dict]:
    infos = []
    for _ in range(count):
        _, info = env.reset()
        reset_info = dict(info)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
            done = terminated or truncated
        infos.append({"reset": reset_info, "end": info, "start": env.unwrapped.current_placement})
    return infos


def test_the_wrapper_places_pool_episodes_tags_them_and_counts_their_ends(point_env):
    pool = _pool(size=5, window_episodes=2, share=1.0)
    env = ForwardPlacementWrapper(point_env, pool, seed=0)
    first = _run_episodes(env, 2, succeed=False)  # share 0: the demo's placement, counted as the others
    assert all(e["reset"]["forward_placement"] == -1 and np.allclose(e["start"], [0.8, 0.0]) for e in first)
    assert pool.scale == 0.0 and pool.episodes == 0
    pool.scale = 1.0  # as if the demo were solved: every episode from the pool
    later = _run_episodes(env, 6, succeed=False)
    for episode in later:
        index = episode["reset"]["forward_placement"]
        assert index >= 0 and from_forward_pool(episode["end"]) and np.allclose(episode["start"], pool.placements[index])
    assert pool.episodes == 6 and sum(len(o) for o in pool.outcomes) == 6


def test_a_pool_placement_the_task_moves_is_rejected(point_env, monkeypatch):
    pool = _pool(size=2, share=1.0)
    pool.scale = 1.0
    env = ForwardPlacementWrapper(point_env, pool, seed=0)
    monkeypatch.setattr(type(point_env), "place_next", lambda self, placement: None)  # the task ignores it
    _, info = env.reset()
    assert info["forward_placement"] == -1 and pool.rejected.sum() == 1


def test_pool_episodes_go_before_demo_starts_and_a_demo_start_counts_for_neither(point_env, point_demo_states):
    from wayex.curriculum import DemoStartConfig, DemoStartSchedule
    from wayex.demo import Demonstration

    class Restoring(type(point_env)):
        def restore_simulator_state(self, state, *, placement):
            self._start = self._pos = np.asarray(state[:2], dtype=np.float64)
            return self._pos.astype(np.float32), {"features": self._pos.copy(), "is_success": False}

    task = Restoring(seed=0)
    task.set_placement("demo", np.array([0.8, 0.0]))
    demo = Demonstration(states=point_demo_states, feature_names=("dx", "dy"), task_id="point", placement=np.array([0.8, 0.0]),
                         simulator_states=point_demo_states.copy())
    schedule = DemoStartSchedule(DemoStartConfig(probability=1.0), num_states=demo.num_states)
    pool = _pool(size=3, share=1.0)
    env = ForwardPlacementWrapper(DemoStartWrapper(task, demo, schedule, seed=0), pool, seed=0)
    for episode in _run_episodes(env, 3, succeed=False):  # the share at 0: every episode a demo start
        assert episode["reset"]["forward_placement"] == -1 and episode["reset"]["demo_start"] >= 0
    assert pool.episodes == 0 and pool.window == [] and schedule.episodes == 3
    pool.scale = 1.0  # every episode the pool's: the demo-start curriculum leaves them alone
    for episode in _run_episodes(env, 3, succeed=False):
        assert episode["reset"]["forward_placement"] >= 0 and episode["reset"]["demo_start"] == -1
    assert pool.episodes == 3 and schedule.episodes == 3
