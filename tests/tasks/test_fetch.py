"""pick-and-place (gymnasium-robotics FetchPickAndPlace-v4): env contract, placement, expert, training."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from wayex.cli import main as cli_main
from wayex.demo import load_demos
from wayex.evaluate import evaluate_run
from wayex.experts import record_demos
from wayex.experts.fetch import PickAndPlaceController, scripted_policy
from wayex.experts.recording import rollout
from wayex.tasks import get_task, make_env
from wayex.tasks.fetch import GOAL, OBJECT, OBJECT_CLEARANCE, fetch_goal_reached, pick_and_place_features
from wayex.training import load_run, resolve_config, train
from wayex.wrappers import GoalConditionedView

pytestmark = pytest.mark.integration

TASK = "pick-and-place"
TINY = dict(steps=300, learning_starts=120, waypoint_warmup_steps=50, eval_freq=150, eval_episodes=1, eval_full_episodes=1,
            batch_size=32, net_arch=(32, 32), progress=False, buffer_size=1000)


@pytest.fixture(scope="module")
def demo():
    return record_demos(TASK, episodes=1, seed=0)[0]


def test_the_spec_and_features_need_no_simulator():
    code = ("import sys; from wayex.tasks import get_task; spec = get_task('pick-and-place').spec; "
            "assert spec.num_features == 7 and spec.episode_length == 50; "
            "assert 'gymnasium_robotics' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_gymnasium_and_sb3_check_env():
    gym_check_env(make_env(TASK, seed=0), skip_render_check=True)
    sb3_check_env(make_env(TASK, seed=0), warn=True)
    sb3_check_env(GoalConditionedView(make_env(TASK, seed=0), get_task(TASK).spec.goal_layout), warn=True)


def test_sparse_reward_dense_reward_and_truncation_at_50_steps():
    env = make_env(TASK, seed=0)
    assert env.observation_space.shape == (28,) and env.action_space.shape == (4,)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and info["features"].shape == (7,) and not info["is_success"]
    for step in range(1, 80):
        obs, reward, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        assert reward == -1.0 and not terminated and not info["is_success"]
        np.testing.assert_allclose(info["dense_reward"], -np.linalg.norm(obs[OBJECT] - obs[GOAL]), atol=1e-5)
        np.testing.assert_allclose(info["features"], pick_and_place_features(obs), atol=1e-5)
        if truncated:
            break
    assert step == 50


def test_success_pays_zero_and_terminates_without_truncation(demo):
    env = make_env(TASK, seed=3)
    env.set_placement("demo", demo.placement)
    _, info = env.reset(seed=0)
    np.testing.assert_allclose(info["features"], demo.states[0], atol=1e-6)
    rewards = []
    for action in demo.actions:  # the simulator is deterministic: the recorded actions replay the demo
        _, reward, terminated, truncated, info = env.step(action.astype(np.float32))
        rewards.append(reward)
    assert rewards[:-1] == [-1.0] * (len(rewards) - 1) and rewards[-1] == 0.0
    assert terminated and not truncated and info["is_success"]
    np.testing.assert_allclose(info["features"], demo.states[-1], atol=1e-4)


def test_a_demo_state_is_restored_and_the_demo_finishes_from_it(demo):
    assert demo.simulator_states is not None and demo.simulator_states.shape[0] == demo.num_states
    env = make_env(TASK, seed=5)
    env.set_sigma(0.3)  # the restored episode is the demo's, whatever placement the last reset drew
    for start in (0, demo.num_states // 2, demo.num_states - 2):
        env.reset(seed=1)
        obs, info = env.restore_simulator_state(demo.simulator_states[start], placement=demo.placement)
        np.testing.assert_array_equal(env.simulator_state(), demo.simulator_states[start])
        np.testing.assert_allclose(env.current_placement, demo.placement)
        # Fetch reads a step's positions before its last substep, the restore after it
        np.testing.assert_allclose(obs, demo.observations[start], atol=5e-3)
        np.testing.assert_allclose(info["features"], demo.states[start], atol=5e-3)
        for action in demo.actions[start:]:
            obs, reward, terminated, _, info = env.step(action.astype(np.float32))
        np.testing.assert_allclose(obs, demo.observations[-1], atol=5e-3)
        assert info["is_success"] and terminated and reward == 0.0
    with pytest.raises(ValueError, match=r"entries, got \d+: .*Record the demonstration again"):
        env.restore_simulator_state(demo.simulator_states[0][:-1], placement=demo.placement)


def test_features_have_the_documented_meaning(demo):
    names = get_task(TASK).spec.feature_names
    obs = demo.observations[0]
    features = dict(zip(names, demo.states[0]))
    assert features["gripper_minus_object_z"] == pytest.approx(obs[2] - obs[5])
    assert features["object_minus_goal_y"] == pytest.approx(obs[4] - obs[26])
    # the demo opens the hand (about 0.1 m), then holds the 5 cm block
    assert demo.states[:, -1].max() > 0.09 and 0.04 < demo.states[-1, -1] < 0.06


def test_placement_is_exact_at_sigma_zero_and_puts_object_and_goal_there(demo):
    env = make_env(TASK, seed=1)
    env.set_placement("demo", demo.placement)
    obs, _ = env.reset(seed=5)
    np.testing.assert_array_equal(env.current_placement, demo.placement)
    np.testing.assert_allclose(obs[OBJECT][:2], demo.placement[:2], atol=1e-5)
    np.testing.assert_allclose(obs[GOAL], demo.placement[2:5], atol=1e-5)
    with pytest.raises(ValueError, match="5 entries"):
        env.set_placement("demo", np.zeros(3))


def test_placement_is_perturbed_clipped_and_keeps_the_object_off_the_gripper(demo):
    env = make_env(TASK, seed=1)
    env.set_placement("demo", demo.placement)
    env.set_sigma(1.0)
    placements = []
    for seed in range(30):
        obs, _ = env.reset(seed=seed)
        placements.append(env.current_placement)
        np.testing.assert_allclose(obs[GOAL], placements[-1][2:5], atol=1e-5)
    placements = np.array(placements)
    low, high = env.placement_low, env.placement_high
    assert np.all(placements >= low - 1e-12) and np.all(placements <= high + 1e-12)
    assert np.any(placements == low) and np.any(placements == high)  # sigma 1 m: clipping is at work
    gripper_xy = env.unwrapped_fetch.initial_gripper_xpos[:2]
    assert np.all(np.linalg.norm(placements[:, :2] - gripper_xy, axis=1) >= OBJECT_CLEARANCE - 1e-9)
    env.set_sigma(0.01)
    env.reset(seed=0)
    offset = env.current_placement - demo.placement
    assert 0 < np.abs(offset).max() < 0.05


def test_a_placement_under_the_gripper_is_pushed_out_radially():
    env = make_env(TASK, seed=0)
    gripper_xy = env.unwrapped_fetch.initial_gripper_xpos[:2]
    placement = np.concatenate([gripper_xy + [0.03, -0.04], env.placement_low[2:]])
    fixed = env.valid_placement(placement)
    np.testing.assert_allclose(fixed[:2] - gripper_xy, [0.06, -0.08])
    np.testing.assert_array_equal(fixed[2:], placement[2:])


def test_placements_are_reproducible_with_a_seed(demo):
    def episode_starts(mode: str) -> np.ndarray:
        env = make_env(TASK, seed=0)
        env.set_placement(mode, demo.placement)
        env.set_sigma(0.05)
        return np.array([env.reset(seed=seed)[0] for seed in (3, 4, 3)])

    for mode in ("demo", "uniform"):
        first, second = episode_starts(mode), episode_starts(mode)
        np.testing.assert_array_equal(first, second)
        np.testing.assert_array_equal(first[0], first[2])
        assert not np.allclose(first[0], first[1])


def test_uniform_placements_follow_fetchs_distribution():
    env = make_env(TASK, seed=0)
    env.set_placement("uniform")
    env.reset(seed=0)
    samples = np.array([env.sample_placement() for _ in range(400)])
    table_z = env.placement_low[4]
    on_table = samples[:, 4] == table_z
    assert 0.4 < on_table.mean() < 0.6  # target_in_the_air: the goal is lifted half the time
    assert np.all(samples[~on_table, 4] > table_z) and np.all(samples[:, 4] <= table_z + 0.45)
    gripper_xy = env.unwrapped_fetch.initial_gripper_xpos[:2]
    assert np.all(np.linalg.norm(samples[:, :2] - gripper_xy, axis=1) >= OBJECT_CLEARANCE)
    np.testing.assert_allclose(env.placement_high[:4] - env.placement_low[:4], 0.3)
    starts = np.column_stack([samples[:, :2], np.full(len(samples), table_z)])
    assert not fetch_goal_reached(starts, samples[:, 2:5]).any()


def test_goal_layout_scores_a_real_episode_as_the_env_does(demo):
    layout = get_task(TASK).spec.goal_layout
    view = GoalConditionedView(make_env(TASK, seed=0), layout)
    raw = demo.observations
    rewards = view.compute_reward(raw[:, layout.achieved_goal], raw[:, layout.desired_goal], {})
    assert rewards.shape == (len(raw),) and rewards.dtype == np.float32
    np.testing.assert_array_equal(rewards, [-1.0] * (len(raw) - 1) + [0.0])
    obs, _ = view.reset(seed=0)
    assert obs["observation"].shape == (25,) and obs["desired_goal"].shape == (3,)


def test_the_scripted_expert_succeeds_on_at_least_9_of_10_seeded_episodes():
    env = make_env(TASK, seed=0)
    policy = scripted_policy(env)
    assert isinstance(policy, PickAndPlaceController)
    results = [rollout(env, policy, seed)[1] for seed in range(100, 110)]
    assert sum(results) >= 9


def test_demo_record_cli_stores_two_demos_with_actions(tmp_path, capsys):
    out = tmp_path / "demos.npz"
    assert cli_main(["demo", "record", TASK, "--out", str(out), "--episodes", "2", "--seed", "7"]) == 0
    demos = load_demos(out, task_id=TASK)
    assert len(demos) == 2 and {d.source for d in demos} == {"wayex-scripted-fetch"}
    for d in demos:
        assert d.success and d.actions.shape == (d.num_states - 1, 4) and d.placement.shape == (5,)
        assert np.all(np.abs(d.actions) <= 1.0)
    assert "recorded 2 demonstration(s)" in capsys.readouterr().out


@pytest.mark.parametrize("method", ["wayex", "her"])
def test_trains_saves_and_loads(method, tmp_path):
    result = train(resolve_config(task=TASK, method=method, out=str(tmp_path / method), seed=1, **TINY))
    assert [row["timesteps"] for row in result.evaluations] == [0, 150, 300]
    config, model, demo = load_run(result.run_dir)
    assert config.task == TASK and config.method == method and demo.task_id == TASK
    action, _ = model.predict(np.zeros(28, dtype=np.float32), deterministic=True)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1.0)
    report = evaluate_run(result.run_dir, episodes=1, seed=0)
    assert set(report["placements"]) == {"demo", "trained_sigma", "full_distribution"}
