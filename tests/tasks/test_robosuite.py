"""rs-lift and rs-door: robosuite 1.5 on a Panda, with wayex's reward, placement and scripted experts."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from wayex.experts import record_demos
from wayex.experts.recording import expert_for, rollout
from wayex.tasks import get_task, make_env, task_ids
from wayex.tasks.robosuite import (
    CUBE, CUBE_QUAT, DOOR_OPEN_ANGLE, EEF_QUAT, HINGE, LIFT_HEIGHT, lift_features, rotation_matrix,
)

pytestmark = pytest.mark.integration

TASKS = ("rs-lift", "rs-door")
OBS_SIZE = {"rs-lift": 54, "rs-door": 57}
NUM_FEATURES = {"rs-lift": 8, "rs-door": 5}


@pytest.fixture(scope="module", params=TASKS)
def env(request):
    env = make_env(request.param, seed=0)
    yield env
    env.close()


def test_both_tasks_are_registered_with_their_spec():
    assert set(TASKS) <= set(task_ids())
    for task in TASKS:
        spec = get_task(task).spec
        assert spec.family == "robosuite" and spec.episode_length == 50 and spec.num_features == NUM_FEATURES[task]
        assert spec.placement_names[2].endswith("_yaw") and spec.goal_layout is not None


def test_gymnasium_and_sb3_check_env(env):
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=True)


def test_spaces_and_time_limit_truncates_instead_of_terminating(env):
    assert env.observation_space.shape == (OBS_SIZE[env.spec_.task_id],) and env.action_space.shape == (7,)
    env.set_placement("uniform")
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and info["features"].shape == (NUM_FEATURES[env.spec_.task_id],)
    for step in range(1, 60):
        obs, reward, terminated, truncated, info = env.step(np.zeros(7, dtype=np.float32))
        assert reward == -1.0 and not terminated and not info["is_success"]
        assert np.isfinite(info["dense_reward"]) and 0.0 <= info["dense_reward"] < 1.0
        if truncated:
            break
    assert step == 50


def test_placement_is_exact_at_sigma_zero_clipped_otherwise_and_reproducible(env):
    env.set_placement("uniform")
    env.reset(seed=11)
    demo_placement = env.current_placement
    assert np.all(demo_placement >= env.placement_low) and np.all(demo_placement <= env.placement_high)
    env.set_placement("demo", demo_placement)
    env.set_sigma(0.0)
    first, _ = env.reset(seed=5)
    np.testing.assert_array_equal(env.current_placement, demo_placement)
    again, _ = env.reset(seed=6)
    np.testing.assert_array_equal(first, again)  # same placement, same start state
    rs = env.unwrapped_robosuite
    if env.spec_.task_id == "rs-lift":  # the cube is where the placement says (it settles 1 cm in z)
        np.testing.assert_allclose(first[CUBE][:2], demo_placement[:2], atol=1e-3)
    else:
        body = rs.sim.model.body_name2id(rs.door.root_body)
        np.testing.assert_allclose(rs.sim.model.body_pos[body][:2], demo_placement[:2] + np.array([-0.2, -0.35]))
    env.set_sigma(1.0)
    placements = []
    for seed in range(12):
        env.reset(seed=seed)
        placements.append(env.current_placement)
    placements = np.array(placements)
    assert np.all(placements >= env.placement_low) and np.all(placements <= env.placement_high)
    assert np.any(placements == env.placement_low) and np.any(placements == env.placement_high)  # clipped
    env.reset(seed=4)
    np.testing.assert_array_equal(env.current_placement, placements[4])
    env.set_sigma(0.0)
    with pytest.raises(ValueError, match="3 entries"):
        env.set_placement("demo", np.zeros(2))


@pytest.mark.parametrize("task", TASKS)
def test_scripted_expert_succeeds_on_nine_of_ten_and_its_last_state_meets_the_goal(task):
    env = make_env(task, seed=0)
    policy, source = expert_for(env)
    assert source == "wayex-scripted-robosuite" and hasattr(policy, "reset")
    layout = env.spec_.goal_layout
    successes = 0
    for seed in range(100, 110):
        demo, success = rollout(env, policy, seed)
        successes += success
        if success:
            last, first = demo.observations[-1], demo.observations[0]
            assert demo.num_states - 1 < 50 and demo.states[-1][3] > 0.0  # height / angle past the goal
            assert layout.goal_reached(last[layout.achieved_goal], last[layout.desired_goal])
            assert not layout.goal_reached(first[layout.achieved_goal], first[layout.desired_goal])
    env.close()
    assert successes >= 9


def test_goal_tests_match_robosuites_success_threshold():
    lift, door = get_task("rs-lift").spec.goal_layout, get_task("rs-door").spec.goal_layout
    heights = np.array([[LIFT_HEIGHT - 1e-3], [LIFT_HEIGHT + 1e-3]])
    np.testing.assert_array_equal(lift.goal_reached(heights, np.full((2, 1), LIFT_HEIGHT)), [False, True])
    angles = np.array([[DOOR_OPEN_ANGLE - 1e-3], [DOOR_OPEN_ANGLE + 1e-3]])
    np.testing.assert_array_equal(door.goal_reached(angles, np.full((2, 1), DOOR_OPEN_ANGLE)), [False, True])
    assert door.achieved_goal == HINGE
    obs = np.zeros(54)
    obs[CUBE] = (0.1, 0.2, LIFT_HEIGHT + 0.01)
    obs[53] = LIFT_HEIGHT
    np.testing.assert_allclose(lift_features(obs)[:4], [-0.1, -0.2, -LIFT_HEIGHT - 0.01, 0.01])


def _quat_xyzw(axis, angle):
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    return np.array([*(np.sin(angle / 2.0) * axis), np.cos(angle / 2.0)])


def _compose(q1, q2):  # the rotation q1 after q2, both (x, y, z, w)
    x1, y1, z1, w1 = q1
    x2, y2, z2, w2 = q2
    return np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])


@pytest.mark.parametrize(("hand_yaw", "cube_yaw", "expected"), [
    (0.0, 0.0, 0.0), (0.3, 0.1, 0.2), (0.1, 0.3, -0.2), (0.0, np.pi / 2.0, 0.0), (0.2, np.pi, 0.2),
    (0.0, np.pi / 2.0 - 0.1, 0.1), (0.9, 0.0, 0.9 - np.pi / 2.0),
])
def test_lift_yaw_feature_is_the_hand_to_cube_turn_modulo_a_quarter(hand_yaw, cube_yaw, expected):
    pointing_down = _quat_xyzw([1.0, 0.0, 0.0], np.pi)
    obs = np.zeros(54)
    obs[EEF_QUAT] = _compose(_quat_xyzw([0.0, 0.0, 1.0], hand_yaw), pointing_down)
    obs[CUBE_QUAT] = _quat_xyzw([0.0, 0.0, 1.0], cube_yaw)
    yaw, tilt_x, tilt_y = lift_features(obs)[5:]
    assert yaw == pytest.approx(expected, abs=1e-9)
    assert (tilt_x, tilt_y) == (pytest.approx(0.0, abs=1e-9), pytest.approx(0.0, abs=1e-9))


@pytest.mark.parametrize(("axis", "expected"), [([0.0, 1.0, 0.0], [-np.sin(0.2), 0.0]), ([1.0, 0.0, 0.0], [0.0, np.sin(0.2)])])
def test_lift_tilt_feature_is_the_approach_axis_off_the_vertical(axis, expected):
    pointing_down = _quat_xyzw([1.0, 0.0, 0.0], np.pi)
    obs = np.zeros(54)
    obs[EEF_QUAT] = _compose(_quat_xyzw(axis, 0.2), pointing_down)  # tipped 0.2 rad about a world axis
    np.testing.assert_allclose(lift_features(obs)[6:], expected, atol=1e-9)


def test_lift_yaw_feature_reads_a_cube_tipped_onto_its_side():
    pointing_down = _quat_xyzw([1.0, 0.0, 0.0], np.pi)
    obs = np.zeros(54)
    obs[EEF_QUAT] = pointing_down
    obs[CUBE_QUAT] = _compose(_quat_xyzw([0.0, 0.0, 1.0], 0.3), _quat_xyzw([0.0, 1.0, 0.0], np.pi / 2.0))
    assert lift_features(obs)[5] == pytest.approx(-0.3, abs=1e-9)  # its x axis points up; its y axis gives the yaw


def test_lift_yaw_feature_stays_within_a_quarter_turn_at_the_jump():
    pointing_down = _quat_xyzw([1.0, 0.0, 0.0], np.pi)
    obs = np.zeros(54)
    for hand_yaw in (np.pi / 4.0 - 1e-6, np.pi / 4.0 + 1e-6):
        obs[EEF_QUAT] = _compose(_quat_xyzw([0.0, 0.0, 1.0], hand_yaw), pointing_down)
        assert abs(lift_features(obs)[5]) == pytest.approx(np.pi / 4.0, abs=1e-5)
    with pytest.raises(ValueError, match="one quaternion"):
        rotation_matrix(np.zeros((2, 4)))


def test_lift_expert_ends_square_to_the_cube():
    demo = record_demos("rs-lift", episodes=1, seed=1)[0]
    names = get_task("rs-lift").spec.feature_names
    yaw = demo.states[:, names.index("hand_minus_cube_yaw")]
    assert abs(yaw[0]) > 0.1 and abs(yaw[-1]) < 0.05  # seed 1's cube starts turned; the hand turns to it


def test_record_two_demos_with_actions():
    demos = record_demos("rs-door", episodes=2, seed=0)
    assert len(demos) == 2 and all(d.success and d.source == "wayex-scripted-robosuite" for d in demos)
    for demo in demos:
        assert demo.actions.shape == (demo.num_states - 1, 7) and demo.observations.shape == (demo.num_states, 57)
        assert demo.placement.shape == (3,) and demo.states.shape == (demo.num_states, NUM_FEATURES["rs-door"])
    assert not np.array_equal(demos[0].placement, demos[1].placement)


@pytest.mark.parametrize("task", TASKS)
def test_a_demo_state_is_restored_and_the_demo_replays_from_it(task):
    demo = record_demos(task, episodes=1, seed=0)[0]
    assert demo.simulator_states is not None and demo.simulator_states.shape[0] == demo.num_states
    env = make_env(task, seed=5)
    env.set_sigma(0.3)  # the restored episode is the demo's, whatever placement the last reset drew
    for start in (0, demo.num_states // 2, demo.num_states - 2):
        env.reset(seed=1)
        env.step(env.action_space.sample())  # a gripper command of another episode, which the state replaces
        obs, info = env.restore_simulator_state(demo.simulator_states[start], placement=demo.placement)
        np.testing.assert_array_equal(env.simulator_state(), demo.simulator_states[start])
        np.testing.assert_allclose(env.current_placement, demo.placement)
        # robosuite reads a step's observation before its last substep, the restore after it
        np.testing.assert_allclose(obs, demo.observations[start], atol=5e-3)
        np.testing.assert_allclose(info["features"], demo.states[start], atol=5e-3)
        for index, action in enumerate(demo.actions[start:], start + 1):
            obs, reward, terminated, _, info = env.step(action.astype(np.float32))
            # up to the solver's warm start, which the episode before leaves (a few 1e-6)
            np.testing.assert_allclose(env.simulator_state(), demo.simulator_states[index], atol=1e-4)
        np.testing.assert_allclose(obs, demo.observations[-1], atol=1e-3)
        assert info["is_success"] and terminated and reward == 0.0
    with pytest.raises(ValueError, match=r"entries, got \d+: .*Record the demonstration again"):
        env.restore_simulator_state(demo.simulator_states[0][:-1], placement=demo.placement)
    env.close()


def test_wayex_trains_a_few_hundred_steps_on_rs_lift_saves_and_loads(tmp_path):
    from wayex.training import load_run, resolve_config, train

    tiny = dict(steps=300, learning_starts=100, waypoint_warmup_steps=50, eval_freq=150, eval_episodes=1, eval_full_episodes=1,
                batch_size=32, net_arch=(32, 32), progress=False, buffer_size=1000)
    result = train(resolve_config(task="rs-lift", out=str(tmp_path / "run"), seed=1, **tiny))
    assert [row["timesteps"] for row in result.evaluations] == [0, 150, 300]
    config, model, demo = load_run(result.run_dir)
    assert config.task == "rs-lift" and demo.task_id == "rs-lift" and demo.actions.shape[1] == 7
    action, _ = model.predict(np.zeros(54, dtype=np.float32), deterministic=True)
    assert action.shape == (7,) and np.all(np.abs(action) <= 1.0)
