"""Smoke tests of the ``wayex`` command, run as a user would (a subprocess per command)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.integration


def wayex(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wayex", *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "demo.npz"
    result = wayex("demo", "record", "door-open", "--out", str(path), "--episodes", "2", "--seed", "3")
    assert result.returncode == 0, result.stderr
    assert "recorded 2 demonstration(s)" in result.stdout
    return path


def test_demo_info_names_every_feature(demo_file):
    result = wayex("demo", "info", str(demo_file))
    assert result.returncode == 0, result.stderr
    assert "demos:       2" in result.stdout and "hand_minus_handle_x" in result.stdout and "gripper_opening" in result.stdout
    assert result.stdout.count("with actions and simulator states (--demo-starts)") == 2


def test_train_then_eval(tmp_path, demo_file):
    out = tmp_path / "run"
    result = wayex("train", "door-open", "--demo", str(demo_file), "--demo-index", "1", "--steps", "260", "--learning-starts", "200",
                   "--eval-freq", "130", "--eval-episodes", "1", "--eval-full-episodes", "1", "--batch-size", "32", "--net-arch", "32", "32",
                   "--no-progress", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "final success at the demo's start/goal" in result.stdout
    assert "final success on the full start/goal distribution" in result.stdout
    assert (out / "model.zip").is_file() and (out / "learning_curve.png").is_file()
    result = wayex("eval", str(out), "--episodes", "1")
    assert result.returncode == 0, result.stderr
    assert "full_distribution" in result.stdout
    report = json.loads((out / "eval_seed12345_n1.json").read_text())
    assert report["placements"]["demo"]["episodes"] == 1
    again = wayex("train", "door-open", "--demo", str(demo_file), "--steps", "260", "--out", str(out))
    assert again.returncode == 2 and "already exists" in again.stderr and "Traceback" not in again.stderr


def test_gridworld(tmp_path):
    result = wayex("gridworld", "--size", "5", "--out", str(tmp_path / "g.png"))
    assert result.returncode == 0, result.stderr
    assert "WayEx == Bellman: True" in result.stdout and (tmp_path / "g.png").is_file()


def test_tasks_lists_door_open():
    result = wayex("tasks")
    assert result.returncode == 0 and "door-open" in result.stdout


def _bad_demo(tmp_path, name, **arrays):
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    "make_path, message",
    [
        (lambda p: p / "missing.npz", "does not exist"),
        (lambda p: (p / "text.npz").write_text("nope") and p / "text.npz", "not a wayex demonstration file"),
        (lambda p: _bad_demo(p, "keys.npz", states=np.zeros((3, 7))), "lacks the keys"),
    ],
)
def test_bad_demo_files_give_one_line_errors(tmp_path, make_path, message):
    path = make_path(tmp_path)
    for args in (("demo", "info", str(path)), ("train", "door-open", "--demo", str(path), "--out", str(tmp_path / "r"))):
        result = wayex(*args)
        assert result.returncode == 2
        assert message in result.stderr and "Traceback" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_wrong_feature_count_is_a_one_line_error(tmp_path):
    from wayex.demo import Demonstration, save_demos

    path = tmp_path / "three.npz"
    save_demos(path, [Demonstration(states=np.zeros((4, 3)), feature_names=("a", "b", "c"), task_id="door-open", placement=np.zeros(3))])
    result = wayex("train", "door-open", "--demo", str(path), "--out", str(tmp_path / "r"))
    assert result.returncode == 2 and "has 7 features" in result.stderr and "Traceback" not in result.stderr


def test_unknown_task_is_a_one_line_error(tmp_path):
    result = wayex("train", "door-opne", "--out", str(tmp_path / "r"))
    assert result.returncode == 2
    assert "unknown task 'door-opne'" in result.stderr and "Traceback" not in result.stderr
    result = wayex("demo", "record", "nope", "--out", str(tmp_path / "d.npz"))
    assert result.returncode == 2 and "unknown task" in result.stderr


def test_demo_export_then_import_round_trip(tmp_path, demo_file, monkeypatch):
    from wayex.demo import load_demos

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    result = wayex("demo", "export", str(demo_file), "wayex/door-open-v0")
    assert result.returncode == 0, result.stderr
    assert "exported 2 demonstration(s) of door-open into Minari dataset wayex/door-open-v0" in result.stdout
    back = tmp_path / "back.npz"
    result = wayex("demo", "import", "wayex/door-open-v0", "--task", "door-open", "--out", str(back), "--episodes", "1")
    assert result.returncode == 0, result.stderr
    assert "imported 1 demonstration(s) of door-open" in result.stdout
    (original, _), (imported,) = load_demos(demo_file), load_demos(back)
    np.testing.assert_array_equal(imported.states, original.states)
    np.testing.assert_array_equal(imported.actions, original.actions)
    assert imported.seed == original.seed and imported.source == original.source


def test_demo_import_and_export_errors_are_one_line(tmp_path, monkeypatch):
    from wayex.demo import Demonstration, save_demos

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    states_only = tmp_path / "states.npz"
    save_demos(states_only, [Demonstration.from_states(np.zeros((3, 7)), task="door-open", placement=np.zeros(3))])
    for args, message in (
        (("demo", "import", "nowhere-v0", "--task", "door-open", "--out", str(tmp_path / "d.npz")), "MINARI_DATASETS_PATH"),
        (("demo", "export", str(states_only), "wayex/states-v0"), "has no observations or actions"),
    ):
        result = wayex(*args)
        assert result.returncode == 2 and message in result.stderr and "Traceback" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "d.npz").exists()


def _task_block(out: str, task_id: str) -> str:
    """The lines `wayex tasks` prints for one task: its header and the indented lines after it."""
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"{task_id}: "))
    block = [lines[start]]
    for line in lines[start + 1 :]:
        if not line.startswith("  "):
            break
        block.append(line)
    return "\n".join(block)


def test_tasks_lists_each_task_with_sizes_features_and_measured_expert_success():
    result = wayex("tasks")
    assert result.returncode == 0, result.stderr
    out = result.stdout
    for task in ("door-open", "peg-insert-side", "assembly"):
        assert f"\n{task}: " in "\n" + out
    block = _task_block(out, "peg-insert-side")
    assert "family metaworld, observation 39, action 4, episode length 150" in block
    assert "scripted demo success: 1.00 over 50 episodes" in block
    assert "peg_head_minus_goal_y" in block and "metaworld/" not in out


def test_tasks_all_adds_every_metaworld_env_without_building_their_simulators(monkeypatch, capsys):
    from wayex import cli
    from wayex.tasks import metaworld

    def no_simulator(*args, **kwargs):
        raise AssertionError("`wayex tasks --all` built a simulator; it should read expert_success.json")

    monkeypatch.setattr(metaworld, "MetaWorldTaskEnv", no_simulator)
    assert cli.main(["tasks", "--all"]) == 0
    result = subprocess.CompletedProcess([], 0, stdout=capsys.readouterr().out, stderr="")
    lines = [line for line in result.stdout.splitlines() if line.startswith("metaworld/")]
    assert len(lines) == 50 and "metaworld/reach-v3: " in result.stdout
    assert "object2_minus_object_x" in _task_block(result.stdout, "metaworld/hammer-v3")


def test_tasks_lists_failed_and_unmeasured_experts_as_such(tmp_path, monkeypatch, capsys):
    from wayex.cli import main
    from wayex.experts import recording

    measured = tmp_path / "expert_success.json"
    measured.write_text(json.dumps({
        "door-open": {"success_rate": 0.2, "episodes": 50, "measured": "2025-01-01"},
        "assembly": {"success_rate": None, "episodes": 50, "measured": "2025-01-01", "error": "RuntimeError: boom"},
    }))
    monkeypatch.setattr(recording, "EXPERT_SUCCESS_FILE", measured)
    assert main(["tasks"]) == 0
    out = capsys.readouterr().out
    assert "scripted demo success: 0.20 over 50 episodes (measured 2025-01-01) - FAILED (below 0.50)" in _task_block(out, "door-open")
    assert "scripted demo: FAILED, the expert raised (RuntimeError: boom)" in _task_block(out, "assembly")
    assert "not measured (run `python benchmarks/expert_success.py`)" in _task_block(out, "peg-insert-side")


def test_demo_record_into_an_existing_folder_is_a_one_line_error(tmp_path):
    result = wayex("demo", "record", "door-open", "--out", str(tmp_path))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert f"'{tmp_path}' is a folder, not a file" in result.stderr and str(tmp_path / "demo.npz") in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_demo_with_renamed_feature_columns_is_refused_before_training(tmp_path, demo_file):
    from wayex.demo import load_demos, save_demos

    (demo, _) = load_demos(demo_file)
    renamed = tmp_path / "renamed.npz"
    names = tuple(reversed(demo.feature_names))  # the same names, the same count, the columns mislabelled
    save_demos(renamed, [dataclasses.replace(demo, feature_names=names)])
    out = tmp_path / "r"
    # a few seconds of training where the check is missing, so that the test fails fast there
    result = wayex("train", "door-open", "--demo", str(renamed), "--steps", "200", "--learning-starts", "100",
                   "--eval-freq", "200", "--eval-episodes", "1", "--eval-full-episodes", "1", "--batch-size", "32",
                   "--net-arch", "32", "32", "--no-progress", "--out", str(out))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert "feature column 0 is named 'gripper_opening' where task 'door-open' has 'hand_minus_handle_x'" in result.stderr
    assert not out.exists()


def _raw_demo(tmp_path, demo_file, name, **overrides):
    with np.load(demo_file) as data:
        arrays = {key: data[key] for key in data.files}
    arrays.update(overrides)
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda tmp, demo: _raw_demo(tmp, demo, "strings.npz", states=np.zeros((1, 7)).astype(str)), "states must hold numbers"),
        (lambda tmp, demo: _raw_demo(tmp, demo, "lengths.npz", lengths=np.array([80.0, 80.0])), "lengths must hold whole numbers"),
        (lambda tmp, demo: _raw_demo(tmp, demo, "huge.npz", placements=np.full((2, 3), 1e200)), "placements hold 1e+200"),
        (lambda tmp, demo: (tmp / "text.npz").write_text("nope") and tmp / "text.npz", "wayex demo record TASK --out FILE"),
    ],
    ids=["string-states", "float-lengths", "huge-placement", "not-an-npz"],
)
def test_malformed_demo_files_give_one_line_errors(tmp_path, demo_file, make, message):
    path = make(tmp_path, demo_file)
    result = wayex("demo", "info", str(path))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert message in result.stderr and str(path) in result.stderr and "allow_pickle" not in result.stderr
