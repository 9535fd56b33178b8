"""`wayex eval RUN --demo-states`: success from the demonstration's own states."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from wayex.demo import Demonstration
from wayex.demo_state_profile import demo_state_profile, start_states, write_demo_state_profile
from wayex.reward import WaypointRewardConfig, WaypointRewarder

from conftest import PointTaskEnv


class RestoringPointEnv(PointTaskEnv):
    """The point env whose simulator state is the point's position."""

    def restore_simulator_state(self, state, *, placement):
        self.reset(seed=0)
        self._pos = np.asarray(state, dtype=np.float64).copy()
        return self._pos.astype(np.float32), {"features": self._pos.copy(), "is_success": False}


class FinishesNearTheGoal:
    """Moves to the origin when within 0.45 of it, else stands still: it can only do the demo's second half."""

    def __init__(self):
        self.resets = []

    def reset(self, *, from_demo_state=False):
        self.resets.append(from_demo_state)

    def predict(self, observation, deterministic=False):
        position = np.asarray(observation, dtype=np.float64)
        distance = np.linalg.norm(position)
        step = -position / max(distance, 1e-9) if distance <= 0.45 else np.zeros(2)
        return step.astype(np.float32), None


@pytest.fixture
def straight_demo(point_demo_states):
    return Demonstration(states=point_demo_states, feature_names=("dx", "dy"), task_id="point",
                         placement=np.array([0.8, 0.0]), simulator_states=point_demo_states.copy())


def test_the_profile_finds_where_along_the_demo_the_policy_can_finish(straight_demo, point_demo_states):
    # a retargeting rewarder: an episode from a demo state is still scored on the demo's own path
    rewarder = WaypointRewarder(demo_features=point_demo_states,
                                config=WaypointRewardConfig(initial_threshold=0.02, threshold_step_multiplier=0, retarget=True))
    policy = FinishesNearTheGoal()
    result = demo_state_profile(policy, RestoringPointEnv(seed=0), straight_demo, rewarder=rewarder, stride=2,
                                episodes=2, seed=0, deterministic=True, curriculum_start=4)
    assert result.states.tolist() == [0, 2, 4, 6, 7]
    assert result.success.tolist() == [0.0, 0.0, 1.0, 1.0, 1.0]
    assert result.earliest_solved == 4 and result.mean_success == pytest.approx(0.6)
    # stands in its start's box, or finishes (in the box of the goal, or of the waypoint before it where
    # the success radius is reached first)
    assert result.mean_best_waypoint[:2].tolist() == [0.0, 2.0] and (result.mean_best_waypoint[2:] >= 7).all()
    assert policy.resets == [True] * 10  # every episode is scored on the demo's own path
    rows = list(csv.DictReader(result.to_csv().splitlines()))
    assert [row["demo_state"] for row in rows] == ["0", "2", "4", "6", "7"] and rows[2]["success_rate"] == "1"


def test_the_files_are_written_and_a_policy_that_never_finishes_has_no_solved_state(straight_demo, tmp_path):
    class MovesAway:
        def predict(self, observation, deterministic=False):
            return np.array([1.0, 0.0], dtype=np.float32), None

    result = demo_state_profile(MovesAway(), RestoringPointEnv(seed=0), straight_demo, rewarder=None, stride=4,
                                episodes=1, seed=0, deterministic=True)
    assert result.earliest_solved is None and (result.mean_best_waypoint == -1).all()
    csv_path, png_path = write_demo_state_profile(result, tmp_path / "profile", title="point")
    assert png_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and csv_path.read_text().startswith("demo_state,")


def test_a_demo_without_simulator_states_or_an_env_that_cannot_restore_is_refused(straight_demo, point_demo_states):
    bare = Demonstration(states=point_demo_states, feature_names=("dx", "dy"), task_id="point", placement=np.array([0.8, 0.0]))
    with pytest.raises(ValueError, match="no simulator states"):
        demo_state_profile(FinishesNearTheGoal(), RestoringPointEnv(seed=0), bare, rewarder=None, stride=2, episodes=1,
                           seed=0, deterministic=True)
    with pytest.raises(ValueError, match="no episode can start from a demo state"):
        demo_state_profile(FinishesNearTheGoal(), PointTaskEnv(seed=0), straight_demo, rewarder=None, stride=2,
                           episodes=1, seed=0, deterministic=True)
    with pytest.raises(ValueError, match="--demo-states-episodes"):
        demo_state_profile(FinishesNearTheGoal(), RestoringPointEnv(seed=0), straight_demo, rewarder=None, stride=2,
                           episodes=0, seed=0, deterministic=True)


def test_the_start_states_end_one_before_the_goal():
    assert start_states(9, 1).tolist() == list(range(8))
    with pytest.raises(ValueError, match="--demo-states-stride"):
        start_states(9, 0)


@pytest.mark.integration
def test_wayex_eval_demo_states_profiles_a_run_with_demo_starts(tmp_path, capsys):
    from wayex.cli import main
    from wayex.training import resolve_config, train

    run = train(resolve_config(out=str(tmp_path / "run"), steps=200, learning_starts=100, waypoint_warmup_steps=50,
                            eval_freq=200, eval_episodes=1, eval_full_episodes=1, batch_size=32, net_arch=(32, 32),
                            progress=False, buffer_size=1000, demo_starts=0.5, forward_share=0.0)).run_dir
    assert main(["eval", str(run), "--demo-states", "--demo-states-stride", "40", "--demo-states-episodes", "1"]) == 0
    out = capsys.readouterr().out
    last_start = int(float(list(csv.DictReader(open(run / "evaluations.csv")))[-1]["demo_start"]))
    assert "success from the demo's states" in out and f"the curriculum's last start: state {last_start}" in out
    rows = list(csv.DictReader(open(run / "demo_states_s40_n1.csv")))
    assert rows[0]["demo_state"] == "0" and (run / "demo_states_s40_n1.png").is_file()
    assert main(["eval", str(run), "--demo-states", "--map"]) == 2  # a usage error, as argparse gives
    assert "two different evaluations" in capsys.readouterr().err
    (run / "evaluations.csv").write_text("timesteps,demo_start\n200,x\n")
    assert main(["eval", str(run), "--demo-states", "--demo-states-stride", "40", "--demo-states-episodes", "1"]) == 2
    assert "evaluations.csv' is damaged" in capsys.readouterr().err


def test_the_curriculum_start_is_read_from_the_evaluated_policys_record(tmp_path):
    import json

    from wayex.errors import RunFileError
    from wayex.evaluate import _curriculum_start
    from wayex.training import resolve_config

    config = resolve_config(demo_starts=0.5)
    assert _curriculum_start(tmp_path, config, best=True) is None  # no best.json: no mark, not the last policy's
    (tmp_path / "evaluations.csv").write_text("timesteps,demo_start\n5000,40\n10000,35\n")
    (tmp_path / "best.json").write_text(json.dumps({"timesteps": 5000, "demo_start": 40}))
    assert (_curriculum_start(tmp_path, config, best=False), _curriculum_start(tmp_path, config, best=True)) == (35, 40)
    (tmp_path / "best.json").write_text(json.dumps({"timesteps": 5000, "demo_start": float("nan")}))
    assert _curriculum_start(tmp_path, config, best=True) is None
    assert _curriculum_start(tmp_path, resolve_config(demo_starts=0.0), best=False) is None  # no demo starts
    (tmp_path / "best.json").write_text("{not json")
    with pytest.raises(RunFileError, match="best.json' is damaged"):
        _curriculum_start(tmp_path, config, best=True)
