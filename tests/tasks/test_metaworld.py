from __future__ import annotations

import csv

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from wayex.errors import TaskError
from wayex.experts import record_demos
from wayex.experts.recording import load_expert_success, measure_expert
from wayex.tasks import get_task, make_env, task_ids
from wayex.tasks import metaworld as mw_tasks
from wayex.training import resolve_config, train

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def door_demo():
    return record_demos("door-open", episodes=1, seed=0)[0]


def test_unknown_task_lists_the_known_ones():
    with pytest.raises(TaskError, match="unknown task 'door-opne'.*door-open"):
        get_task("door-opne")


def test_gymnasium_and_sb3_check_env():
    gym_check_env(make_env("door-open", seed=0), skip_render_check=True)
    sb3_check_env(make_env("door-open", seed=0), warn=True)


def test_spaces_and_episode_length():
    env = make_env("door-open", seed=0)
    assert env.observation_space.shape == (39,) and env.action_space.shape == (4,)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and info["features"].shape == (7,)
    for step in range(1, 200):
        obs, reward, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        assert reward == -1.0 and not terminated and not info["is_success"]
        assert "dense_reward" in info
        if truncated:
            break
    assert step == 150


def test_demo_placement_is_exact_at_sigma_zero_and_clipped_otherwise(door_demo):
    env = make_env("door-open", seed=1)
    env.set_placement("demo", door_demo.placement)
    env.reset(seed=5)
    np.testing.assert_allclose(env.current_placement, door_demo.placement)
    env.set_sigma(1.0)
    placements = []
    for seed in range(20):
        env.reset(seed=seed)
        placements.append(env.current_placement)
    placements = np.array(placements)
    assert np.all(placements >= env.placement_low - 1e-12) and np.all(placements <= env.placement_high + 1e-12)
    assert placements[:, 0].std() > 0.01
    with pytest.raises(ValueError, match="3 entries"):
        env.set_placement("demo", np.zeros(2))


def test_scripted_demo_succeeds_and_replays_its_start(door_demo):
    assert door_demo.success and 40 < door_demo.num_states <= 151
    assert door_demo.actions.shape == (door_demo.num_states - 1, 4)
    env = make_env("door-open", seed=3)
    env.set_placement("demo", door_demo.placement)
    _, info = env.reset(seed=0)
    np.testing.assert_allclose(info["features"], door_demo.states[0], atol=1e-6)
    # replaying the recorded actions reaches success and ends the episode there
    for action in door_demo.actions:
        _, reward, terminated, truncated, info = env.step(action.astype(np.float32))
    assert info["is_success"] and terminated and reward == 0.0
    np.testing.assert_allclose(info["features"], door_demo.states[-1], atol=1e-4)


def test_recorded_states_are_copies_not_views(door_demo):
    assert len({tuple(row) for row in np.round(door_demo.states, 6)}) > door_demo.num_states // 2


# ---------------------------------------------------------------------------------------------
# peg-insert-side and assembly

PAPER_TASKS = ["peg-insert-side", "assembly"]
OBJECT_SITE = {"peg-insert-side": "pegHead", "assembly": "RoundNut"}
"""The point each task's success test uses, which the observation does not report directly."""


@pytest.fixture(scope="module")
def paper_demos():
    return {task: record_demos(task, episodes=1, seed=0)[0] for task in PAPER_TASKS}


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_paper_tasks_pass_gymnasium_and_sb3_check_env(task):
    assert task in task_ids()
    gym_check_env(make_env(task, seed=0), skip_render_check=True)
    sb3_check_env(make_env(task, seed=0), warn=True)


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_paper_task_demo_succeeds_and_replays(task, paper_demos):
    demo = paper_demos[task]
    spec = get_task(task).spec
    assert demo.success and demo.feature_names == spec.feature_names and 30 < demo.num_states <= 151
    assert demo.states.shape == (demo.num_states, 7) and demo.actions.shape == (demo.num_states - 1, 4)
    corrected = task == "peg-insert-side"  # Meta-World's own policy puts the lifted peg down (experts/metaworld.py)
    assert demo.source == ("wayex-corrected-metaworld-policy" if corrected else "metaworld-scripted-policy")
    env = make_env(task, seed=3)
    env.set_placement("demo", demo.placement)
    _, info = env.reset(seed=0)
    np.testing.assert_allclose(env.current_placement, demo.placement)  # exact at sigma 0
    np.testing.assert_allclose(info["features"], demo.states[0], atol=1e-6)
    for action in demo.actions:
        _, reward, terminated, _, info = env.step(action.astype(np.float32))
    assert info["is_success"] and terminated and reward == 0.0
    env.set_sigma(1.0)
    placements = np.array([(env.reset(seed=seed), env.current_placement)[1] for seed in range(10)])
    assert np.all(placements >= env.placement_low - 1e-12) and np.all(placements <= env.placement_high + 1e-12)
    assert placements.std(axis=0).max() > 0.01


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_paper_task_features_use_the_point_the_env_tests(task, paper_demos):
    """peg head and nut centre, rebuilt from the observed site and quaternion, are the env's own sites."""
    demo = paper_demos[task]
    env = make_env(task, seed=0)
    env.set_placement("demo", demo.placement)
    obs, info = env.reset(seed=0)
    point = mw_tasks.peg_head if task == "peg-insert-side" else mw_tasks.nut_centre
    for action in demo.actions[::5]:
        obs, _, _, _, info = env.step(action.astype(np.float32))
        site = env.unwrapped_metaworld._get_site_pos(OBJECT_SITE[task])
        np.testing.assert_allclose(point(obs), site, atol=1e-5)
        np.testing.assert_allclose(info["features"][3:6], site - obs[36:39], atol=1e-5)
        np.testing.assert_allclose(info["features"][:3], obs[:3] - obs[4:7], atol=1e-6)
        assert info["features"][6] == pytest.approx(obs[3])
    assert get_task(task).features(obs[None]).shape == (1, 7)  # vectorised over leading axes


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_paper_task_goal_layout_agrees_with_the_env_on_the_demo(task, paper_demos):
    layout = get_task(task).spec.goal_layout
    raw = paper_demos[task].observations
    reached = layout.goal_reached(raw[:, layout.achieved_goal], raw[:, layout.desired_goal])
    # the demo stops at its first success: every earlier state failed the env's test
    assert reached[-1] and not reached[:-1].any()


def test_peg_never_turns_so_its_head_is_a_fixed_offset_from_the_grasp_point(rng):
    env = make_env("peg-insert-side", seed=0)
    env.reset(seed=1)
    sites = env.unwrapped_metaworld
    for _ in range(60):
        obs, *_ = env.step(rng.uniform(-1, 1, size=4).astype(np.float32))
        np.testing.assert_allclose(sites._get_site_pos("pegHead") - obs[4:7], mw_tasks.PEG_HEAD_FROM_GRASP, atol=1e-6)


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_paper_task_trains_a_few_hundred_steps(task, tmp_path):
    result = train(resolve_config(task=task, steps=300, learning_starts=200, batch_size=32, net_arch=(32, 32),
                               eval_freq=300, eval_episodes=1, eval_full_episodes=1, progress=False, out=str(tmp_path / "run")))
    rows = list(csv.DictReader(open(result.run_dir / "evaluations.csv")))
    assert [int(r["timesteps"]) for r in rows] == [0, 300]
    assert (result.run_dir / "model.zip").is_file() and (result.run_dir / "demo.npz").is_file()


def test_peg_insert_side_corrects_metaworlds_policy_and_the_generic_task_keeps_it():
    # from placement seed 0 Meta-World's policy puts the lifted peg down again and times out
    assert measure_expert("peg-insert-side", episodes=1, seed=0) == 1.0
    assert measure_expert("metaworld/peg-insert-side-v3", episodes=1, seed=0) == 0.0


# ---------------------------------------------------------------------------------------------
# metaworld/<name>


def test_generic_ids_cover_every_env_with_a_scripted_policy():
    ids = mw_tasks.generic_task_ids()
    assert len(ids) == 50 and "metaworld/door-open-v3" in ids and "metaworld/peg-insert-side-v3" in ids


def test_generic_task_features_from_the_observation_layout():
    reach = get_task("metaworld/reach-v3").spec
    assert reach.feature_names == ("hand_minus_object_x", "hand_minus_object_y", "hand_minus_object_z",
                                   "object_minus_goal_x", "object_minus_goal_y", "object_minus_goal_z", "gripper_opening")
    assert reach.episode_length == 150 and reach.goal_layout is None
    assert reach.placement_names == ("object_x", "object_y", "object_z", "goal_x", "goal_y", "goal_z")
    hammer = get_task("metaworld/hammer-v3")  # hammer and nail: a second object
    assert hammer.spec.feature_names[-3:] == ("object2_minus_object_x", "object2_minus_object_y", "object2_minus_object_z")
    env = hammer.make_env(seed=0)
    obs, info = env.reset(seed=0)
    assert info["features"].shape == (10,)
    np.testing.assert_allclose(info["features"][7:], obs[11:14] - obs[4:7], atol=1e-6)
    assert get_task("metaworld/door-open-v3").spec.goal_layout is mw_tasks.DOOR_GOAL_LAYOUT


def test_unknown_generic_task_says_where_the_names_are():
    with pytest.raises(TaskError, match=r"unknown Meta-World task 'metaworld/reach-v9'.*metaworld/reach-v3.*wayex tasks --all"):
        get_task("metaworld/reach-v9")


def test_generic_task_records_a_demo():
    demo = record_demos("metaworld/reach-v3", episodes=1, seed=0)[0]
    assert demo.success and demo.task_id == "metaworld/reach-v3" and demo.states.shape[1] == 7
    assert demo.source == "metaworld-scripted-policy"


def test_a_placement_the_env_rejects_is_drawn_again_or_refused():
    """box-close wants lid and box 25 cm apart; frozen, Meta-World's own loop would never end."""
    env = make_env("metaworld/box-close-v3", seed=0)
    for seed in range(15):
        env.reset(seed=seed)
        placement = env.current_placement
        assert np.linalg.norm(placement[:2] - placement[3:5]) >= 0.25
    env.set_placement("demo", env.placement_low)  # 0.21 m apart
    with pytest.raises(TaskError, match="rejects the placement"):
        env.reset(seed=0)
    env.set_sigma(0.05)
    env.reset(seed=0)  # with noise, a new draw
    assert np.linalg.norm(env.current_placement[:2] - env.current_placement[3:5]) >= 0.25


def test_a_rejected_pool_placement_is_followed_by_a_draw_even_at_the_demo_s_sigma_0():
    from wayex.forward_curriculum import ForwardCurriculumConfig, PlacementPool
    from wayex.wrappers import ForwardPlacementWrapper

    env = make_env("metaworld/box-close-v3", seed=0)
    env.reset(seed=0)
    accepted = env.current_placement  # one Meta-World takes
    env.set_placement("demo", accepted)
    pool = PlacementPool(ForwardCurriculumConfig(share=1.0, pool=2), placements=np.stack([env.placement_low, accepted]))
    pool.scale = 1.0
    wrapped = ForwardPlacementWrapper(env, pool, seed=0)
    for _ in range(6):
        _, info = wrapped.reset()
        if info["forward_placement"] == -1:  # the rejected one (0.21 m apart): the demo's placement instead
            assert np.allclose(env.current_placement, accepted)
    assert pool.rejected.tolist() == [True, False]


def test_a_rejected_full_distribution_draw_is_drawn_again_at_the_demo_s_sigma_0():
    """--expansion-full-share at sigma 0: two thirds of box-close's uniform draws are rejected, and
    none of them is the demo's placement, which comes again on every try."""
    env = make_env("metaworld/box-close-v3", seed=0)
    env.reset(seed=0)
    accepted = env.current_placement
    env.set_placement("demo", accepted)
    env.set_full_share(0.9)
    sources = []
    for seed in range(20):
        env.reset(seed=seed)
        sources.append(env.last_placement_source)
        assert np.linalg.norm(env.current_placement[:2] - env.current_placement[3:5]) >= 0.25
    assert {"uniform", "demo"} <= set(sources)
    env.set_full_share(0.0)
    env.set_placement("demo", env.placement_low)  # the demo's own placement rejected: refused, as before
    with pytest.raises(TaskError, match="rejects the placement"):
        env.reset(seed=0)


def test_measure_expert_counts_successes():
    assert measure_expert("metaworld/reach-v3", episodes=3, seed=0) == 1.0
    with pytest.raises(ValueError, match="episodes"):
        measure_expert("door-open", episodes=0)


def test_measured_expert_success_is_committed_for_every_metaworld_task():
    measured = load_expert_success()
    for task in ["door-open", *PAPER_TASKS]:
        assert measured[task]["success_rate"] >= 0.95 and measured[task]["episodes"] >= 50
    for task_id in mw_tasks.generic_task_ids():
        assert measured[task_id]["observation_size"] == 39 and measured[task_id]["episode_length"] == 150
    for task_id in ["metaworld/reach-v3", "metaworld/hammer-v3"]:  # what `wayex tasks --all` lists is the spec's
        assert tuple(measured[task_id]["feature_names"]) == get_task(task_id).spec.feature_names


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_a_demo_state_is_restored_exactly_and_the_demo_finishes_from_it(task, paper_demos):
    demo = paper_demos[task]
    assert demo.simulator_states is not None and demo.simulator_states.shape[0] == demo.num_states
    env = make_env(task, seed=5)
    env.set_sigma(0.3)  # the restored episode is the demo's, whatever placement the last reset drew
    for start in (0, demo.num_states // 2, demo.num_states - 2):
        env.reset(seed=1)
        obs, info = env.restore_simulator_state(demo.simulator_states[start], placement=demo.placement)
        np.testing.assert_allclose(obs, demo.observations[start], atol=1e-6)
        np.testing.assert_allclose(info["features"], demo.states[start], atol=1e-6)
        np.testing.assert_allclose(env.current_placement, demo.placement)
        for action in demo.actions[start:]:
            obs, reward, terminated, _, info = env.step(action.astype(np.float32))
        np.testing.assert_allclose(obs, demo.observations[-1], atol=1e-5)
        assert info["is_success"] and terminated and reward == 0.0
    with pytest.raises(ValueError, match=r"entries, got \d+: .*Record the demonstration again"):
        env.restore_simulator_state(demo.simulator_states[0][:-1], placement=demo.placement)


def test_families_without_state_restore_say_so(point_env):
    assert point_env.simulator_state() is None
    with pytest.raises(NotImplementedError, match="fetch, metaworld, robosuite tasks only"):
        point_env.restore_simulator_state(np.zeros(3), placement=np.zeros(2))
