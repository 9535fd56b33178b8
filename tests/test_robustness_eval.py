"""A damaged or hand-edited run folder: `wayex eval` answers with one line naming the file, never a traceback."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

from wayex.cli import main
from wayex.errors import RunFileError, RunFolderError
from wayex.training import resolve_config, train
from wayex.training.config_file import read_config

TINY = dict(steps=300, learning_starts=100, waypoint_warmup_steps=50, eval_freq=150, eval_episodes=1, eval_full_episodes=1,
            batch_size=32, net_arch=(32, 32), progress=False, buffer_size=1000, torch_threads=1)


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished door-open run of 300 steps (seconds), shared: each test tampers with a copy."""
    out = tmp_path_factory.mktemp("runs") / "door-open"
    return train(resolve_config(out=str(out), seed=0, **TINY)).run_dir


@pytest.fixture
def run_copy(trained_run: Path, tmp_path: Path) -> Path:
    folder = tmp_path / "run"
    shutil.copytree(trained_run, folder)
    return folder


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _edit_config(folder: Path, changes: dict[str, object]) -> None:
    """Set each ``part.setting`` of config.yaml's tree (a part that is off, null, made a mapping)."""
    path = folder / "config.yaml"
    data = yaml.safe_load(path.read_text())
    for key, value in changes.items():
        *parts, name = key.split(".")
        node = data
        for part in parts:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[name] = value
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def _eval_error(folder: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> str:
    """`wayex eval`'s stderr, checked to be one `wayex: error:` line with a non-zero exit."""
    capsys.readouterr()
    assert main(["eval", str(folder), "--episodes", "1", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("wayex: error: ") and "Traceback" not in err
    return err


def test_a_healthy_run_folder_passes_every_check(run_copy, capsys):
    assert main(["eval", str(run_copy), "--episodes", "1"]) == 0
    assert main(["eval", str(run_copy), "--episodes", "1", "--best"]) == 0
    captured = capsys.readouterr()
    assert "written:" in captured.out and "warning" not in captured.err
    report = json.loads((run_copy / "eval_seed12345_n1.json").read_text())
    assert report["finished"] is True and report["timesteps"] == 300


@pytest.mark.parametrize("summary", [{"interrupted": True, "timesteps": 150}, None], ids=["interrupted", "in-progress"])
def test_an_unfinished_run_is_evaluated_with_a_warning_and_finished_false(run_copy, capsys, summary):
    path = run_copy / "summary.json"
    if summary is None:  # still training (or killed): no summary yet, its files from the last evaluation
        path.unlink()
    else:
        path.write_text(json.dumps({**json.loads(path.read_text()), **summary}))
    capsys.readouterr()
    assert main(["eval", str(run_copy), "--episodes", "1"]) == 0
    err = capsys.readouterr().err.strip()
    step = 150 if summary else 300
    assert len(err.splitlines()) == 1 and err.startswith("wayex: warning: "), err
    assert f"{run_copy}' has not finished: step {step} of 300" in err, err
    report = json.loads((run_copy / "eval_seed12345_n1.json").read_text())
    assert report["finished"] is False and report["timesteps"] == step


@pytest.mark.parametrize(
    ("damage", "extra", "file", "message"),
    [
        (lambda f: _truncate(f / "model.zip"), (), "model.zip", "is damaged or truncated"),
        (lambda f: _truncate(f / "best_model.zip"), ("--best",), "best_model.zip", "is damaged or truncated"),
        (lambda f: (f / "model.zip").write_bytes(b"not a zip"), (), "model.zip", "is damaged or truncated"),
        (lambda f: _truncate(f / "rewarder_state.npz"), (), "rewarder_state.npz", "is damaged or truncated"),
        (lambda f: _truncate(f / "best_rewarder_state.npz"), ("--best",), "best_rewarder_state.npz", "is damaged or truncated"),
        (lambda f: (f / "curriculum_state.json").write_text('{"sigma": '), (), "curriculum_state.json", "is damaged: it is not JSON"),
        (lambda f: (f / "curriculum_state.json").write_text('{"sigma": "big"}'), (), "curriculum_state.json", "sigma must be a number"),
        (lambda f: (f / "best.json").write_text("[1, 2"), ("--best",), "best.json", "is damaged: it is not JSON"),
        (lambda f: np.savez(f / "rewarder_state.npz", thresholds=np.ones((2, 2))), (), "rewarder_state.npz",
         "does not fit the run's demo.npz and config.yaml"),
    ],
    ids=["model", "best-model", "model-not-a-zip", "rewarder", "best-rewarder", "curriculum", "curriculum-sigma", "best-json",
         "rewarder-of-another-demo"],
)
def test_a_damaged_file_is_named_in_one_line(run_copy, capsys, damage: Callable[[Path], object], extra, file, message):
    damage(run_copy)
    err = _eval_error(run_copy, capsys, *extra)
    assert f"{run_copy / file}'" in err and message in err
    assert "train the run again" in err  # what to do


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"agent.batch_size": "lots"}, "agent.batch_size must be a whole number, got the string 'lots'"),
        ({"agent.learning_rate": "fast"}, "agent.learning_rate must be a number, got the string 'fast'"),
        ({"agent.gamma": "0.99"}, "agent.gamma must be a number, got the string '0.99'"),
        ({"agent.net_arch": 32}, "agent.net_arch must be a list of whole numbers, got 32"),
        ({"agent.net_arch": [32, "wide"]}, "agent.net_arch must be a list of whole numbers"),
        ({"expansion": "yes"}, "expansion must be a mapping of its settings, got the string 'yes'"),
        ({"agent.algo": "ppo"}, "agent.algo must be one of 'sac', 'td3', 'ddpg', 'tqc', 'crossq', got the string 'ppo'"),
        ({"reward.growth.window": 2.5}, "reward.growth.window must be a whole number or null, got 2.5"),
        ({"agent.learning_rte": 0.1}, "agent.learning_rte is not a setting"),
        ({"agent.gamma": 1.5}, "gamma must be in (0, 1), got 1.5"),
        ({"schema_version": 7}, "schema_version 7: this wayex reads versions 1 to 2"),
    ],
    ids=["int-string", "float-string", "float-quoted", "net-arch-int", "net-arch-item", "part-string", "algo-unknown",
         "optional-int", "unknown-key", "out-of-range", "newer-schema"],
)
def test_a_tampered_config_names_config_yaml_and_the_setting(run_copy, capsys, changes, message):
    _edit_config(run_copy, changes)
    err = _eval_error(run_copy, capsys)
    assert f"{run_copy / 'config.yaml'}'" in err and message in err
    assert "put back the value" in err


def test_a_config_with_a_yaml_syntax_error_says_where(run_copy, capsys):
    with open(run_copy / "config.yaml", "a") as handle:
        handle.write("task: [door\n")
    err = _eval_error(run_copy, capsys)
    assert f"{run_copy / 'config.yaml'}' is not valid YAML at line " in err


def test_a_config_that_is_not_a_mapping_is_refused(run_copy, capsys):
    (run_copy / "config.yaml").write_text("- 1\n- 2\n")
    err = _eval_error(run_copy, capsys)
    assert "config.yaml' holds the list [1, 2], not the mapping of settings" in err


def test_a_changed_algo_is_caught_before_the_model_is_loaded(run_copy, capsys):
    _edit_config(run_copy, {"agent.algo": "td3"})  # a valid algo: only the model tells it from the one trained
    err = _eval_error(run_copy, capsys)
    assert f"{run_copy / 'model.zip'}' holds a model of --algo sac" in err
    assert "config.yaml says method 'wayex' with algo 'td3'" in err and "put back the algo" in err


def test_a_changed_observation_view_is_named(run_copy, capsys):
    _edit_config(run_copy, {"reward.observe_waypoints": False})  # the policy was trained on the waypoint score too
    err = _eval_error(run_copy, capsys)
    assert f"{run_copy / 'model.zip'}' takes observations of shape (42,)" in err and "observe_waypoints false" in err


def test_read_config_round_trips_and_checks_types(tmp_path):
    config = resolve_config(task="door-open", steps=300, net_arch=(32, 32), progress=False)
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(config.to_dict()))
    assert read_config(path) == config
    path.write_text(yaml.safe_dump({**config.to_dict(), "steps": "300"}))
    with pytest.raises(RunFileError, match="config.yaml': steps must be a whole number, got the string '300'"):
        read_config(path)
    path.write_text(yaml.safe_dump({**config.to_dict(), "agent": {**config.to_dict()["agent"], "learning_rate": "1e-4"}}))
    with pytest.raises(RunFileError, match="YAML reads a number like 1e-4 as a string"):
        read_config(path)
    with pytest.raises(RunFolderError, match="is not a wayex run folder: nope.yaml is missing"):
        read_config(tmp_path / "nope.yaml")
