"""``--demo-starts``: training episodes from later demo states (a backward curriculum, not in the paper)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml

from wayex.cli import main
from wayex.demo import Demonstration, load_demos, save_demos
from wayex.errors import ConfigError, DemoError
from wayex.experts import record_demos
from wayex.training import resolve_config, resume_run, train
from wayex.training.checkpoint import find_checkpoint

TINY = dict(learning_starts=160, waypoint_warmup_steps=50, eval_freq=200, eval_episodes=1, eval_full_episodes=1, batch_size=32,
            net_arch=(32, 32), progress=False, buffer_size=2000, torch_threads=1)


@pytest.mark.integration
def test_demo_start_episodes_move_the_start_back_are_not_counted_by_expansion_and_resume(tmp_path):
    out = tmp_path / "run"
    # every episode starts from a demo state, and every window of one episode moves the start back
    config = resolve_config(out=str(out), steps=400, seed=1, demo_starts=1.0, demo_start_window=1, demo_start_min_success=0.0,
                         expansion_window=1, expansion_min_success=0.0, keep_checkpoint=True, **TINY)
    train(config)
    demo_states = load_demos(out / "demo.npz")[0].num_states
    state = find_checkpoint(out).read_state()["demo_starts"]
    first = state["schedule"]
    assert first["episodes"] >= 2 and first["start"] == max(0, demo_states - 1 - 5 * (1 + first["episodes"]))
    # knowledge expansion saw no episode: each started from a demo state, not from the start/goal
    assert json.loads((out / "curriculum_state.json").read_text())["episodes"] == 0
    rows = list(csv.DictReader(open(out / "evaluations.csv")))
    assert {row["best_waypoint"] for row in rows} == {"-1"}  # a demo start's waypoints came for free
    starts = [int(row["demo_start"]) for row in rows]
    assert starts[0] == demo_states - 1 - 5 and starts[-1] == first["start"] and starts == sorted(starts, reverse=True)
    resumed = resume_run(out, steps=700)
    assert resumed.resumed_from_step == 400 and int(resumed.evaluations[-1]["timesteps"]) == 700
    after = find_checkpoint(out).read_state()["demo_starts"]["schedule"]
    assert after["episodes"] > first["episodes"] and after["start"] <= first["start"]


@pytest.mark.integration
@pytest.mark.parametrize("task", ["pick-and-place", "rs-door"])
def test_fetch_and_robosuite_runs_start_episodes_from_their_demos_states(task, tmp_path):
    out = tmp_path / "run"
    tiny = {**TINY, "eval_freq": 150, "learning_starts": 100}
    train(resolve_config(task=task, out=str(out), steps=300, seed=1, demo_starts=1.0, demo_start_window=1,
                         demo_start_min_success=0.0, demo_start_step=2, **tiny))
    demo_states = load_demos(out / "demo.npz")[0].num_states
    starts = [int(row["demo_start"]) for row in csv.DictReader(open(out / "evaluations.csv"))]
    # every episode of a window of one moved the start back by 2 states from the demo's last but one
    assert starts[0] == demo_states - 1 - 2 and starts[-1] < starts[0] and starts == sorted(starts, reverse=True)


@pytest.mark.integration
def test_the_cli_trains_with_demo_starts_and_saves_them_in_the_config(tmp_path):
    out = tmp_path / "cli"
    assert main(["train", "door-open", "--steps", "300", "--demo-starts", "0.5", "--demo-start-step", "3", "--out", str(out),
                 "--demo-start-sampler", "geometric", "--demo-start-count", "frontier", "--demo-start-time-limit", "1.5",
                 "--learning-starts", "160", "--eval-freq", "300", "--eval-episodes", "1", "--eval-full-episodes", "1", "--batch-size", "32",
                 "--net-arch", "32", "32", "--no-progress", "--torch-threads", "1"]) == 0
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["demo_starts"]["probability"] == 0.5 and saved["demo_starts"]["step"] == 3
    assert (saved["demo_starts"]["sampler"], saved["demo_starts"]["count"], saved["demo_starts"]["time_limit_ratio"]) == \
        ("geometric", "frontier", 1.5)
    assert (out / "model.zip").is_file()


@pytest.mark.integration
def test_the_target_entropy_changes_once_the_curriculum_starts_from_the_demos_first_state(tmp_path):
    from stable_baselines3 import SAC

    out = tmp_path / "run"
    # a step as long as the demo: the curriculum starts from state 0 at once
    train(resolve_config(out=str(out), steps=300, seed=1, demo_starts=1.0, demo_start_step=500, target_entropy=1.0,
                      demo_start_target_entropy=-3.0, **TINY))
    assert SAC.load(out / "model.zip", device="cpu").target_entropy == -3.0
    assert yaml.safe_load((out / "config.yaml").read_text())["demo_starts"]["target_entropy"] == -3.0


def test_the_demo_start_entropy_callback_waits_for_the_demos_first_state():
    from types import SimpleNamespace

    from stable_baselines3.common.logger import Logger

    from wayex.curriculum import DemoStartConfig, DemoStartEntropyCallback, DemoStartSchedule

    schedule = DemoStartSchedule(DemoStartConfig(probability=0.5, step=5, window_episodes=1), num_states=11)
    callback = DemoStartEntropyCallback(schedule, target_entropy=-4.0)
    callback.model = SimpleNamespace(logger=Logger(folder=None, output_formats=[]), target_entropy=0.0)
    callback._on_step()
    assert schedule.start == 5 and callback.model.target_entropy == 0.0
    schedule.record(True, state=5)
    callback._on_step()
    assert schedule.start == 0 and callback.model.target_entropy == -4.0
    assert callback.model.logger.name_to_value["wayex/target_entropy"] == -4.0


def test_demo_starts_are_refused_where_they_cannot_work(tmp_path, monkeypatch):
    import dataclasses

    from wayex.tasks import get_task
    from wayex.training import config_checks

    for task in ("pick-and-place", "rs-lift", "rs-door", "door-open"):  # the MuJoCo families restore states
        assert resolve_config(task=task, demo_starts=0.5).demo_starts.probability == 0.5
    fake = dataclasses.replace(get_task("door-open").spec, family="fake")  # a family without a simulator state
    monkeypatch.setattr(config_checks, "_task_spec", lambda task: fake)
    with pytest.raises(ConfigError, match="only the Meta-World, Fetch and robosuite tasks can do; 'door-open' is a fake task"):
        resolve_config(task="door-open", demo_starts=0.5)
    monkeypatch.undo()
    with pytest.raises(ConfigError, match=r"--demo-starts is a share of the training episodes, in \(0, 1\] \(0: no demo starts\)"):
        resolve_config(demo_starts=1.5)
    with pytest.raises(ConfigError, match="--demo-start-step"):
        resolve_config(demo_starts=0.5, demo_start_step=0)
    with pytest.raises(ConfigError, match="--demo-start-target-entropy shapes a part that is off: turn it on with --demo-starts"):
        resolve_config(demo_starts=0, demo_start_target_entropy=-4.0)
    with pytest.raises(ConfigError, match="--algo sac, tqc or crossq with --ent-coef auto"):
        resolve_config(demo_starts=0.5, demo_start_target_entropy=-4.0, ent_coef="0.1")


@pytest.mark.integration
def test_a_demo_file_without_simulator_states_is_refused_before_anything_is_written(tmp_path):
    recorded = record_demos("door-open", episodes=1, seed=0)[0]
    bare = Demonstration.from_states(recorded.states, task="door-open", placement=recorded.placement)
    save_demos(tmp_path / "bare.npz", [bare])
    out = tmp_path / "run"
    with pytest.raises(DemoError, match="simulator states.*wayex demo record door-open"):
        train(resolve_config(out=str(out), steps=300, demo=str(tmp_path / "bare.npz"), demo_starts=0.5, **TINY))
    assert not out.exists()
    np.testing.assert_array_equal(bare.states, recorded.states)


def test_the_progress_callback_keeps_demo_start_episodes_apart():
    from types import SimpleNamespace

    from stable_baselines3.common.logger import Logger

    from wayex.curriculum import DemoStartConfig, DemoStartSchedule
    from wayex.training.callbacks import ProgressCallback

    schedule = DemoStartSchedule(DemoStartConfig(probability=0.5), num_states=30)
    callback = ProgressCallback(100, None, enabled=False, demo_starts=schedule)
    callback.model = SimpleNamespace(logger=Logger(folder=None, output_formats=[]))
    callback.locals = {"dones": [True, True, False], "infos": [
        {"demo_start": 26, "is_success": True, "waypoint_episode": {"best_index": 29}},
        {"demo_start": -1, "is_success": False, "waypoint_episode": {"best_index": 7}},
        {"demo_start": 27},
    ]}
    callback._on_step()
    assert list(callback.successes) == [False] and list(callback.best_waypoints) == [7]
    assert list(callback.demo_start_successes) == [True]
    logged = callback.model.logger.name_to_value
    assert logged["rollout/demo_start_success_rate"] == 1.0 and logged["rollout/train_success_rate"] == 0.0
    assert logged["wayex/demo_start"] == 24
    assert callback.state_dict()["demo_start_successes"] == [True]


def test_the_progress_bar_shows_the_demo_start():
    # rich's add_task takes a `start` argument of its own: a field of that name once crashed the bar.
    import io

    from rich.console import Console

    from wayex.curriculum import DemoStartConfig, DemoStartSchedule
    from wayex.training.callbacks import ProgressCallback

    schedule = DemoStartSchedule(DemoStartConfig(probability=0.5), num_states=30)
    callback = ProgressCallback(100, None, enabled=True, demo_starts=schedule)
    callback._on_training_start()
    screen = io.StringIO()
    Console(file=screen, width=200).print(callback._progress.make_tasks_table(callback._progress.tasks))
    callback._on_training_end()
    assert "demo start 24" in screen.getvalue()
