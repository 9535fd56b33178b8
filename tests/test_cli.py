"""Smoke tests of the ``wayex`` command, run as a user would (a subprocess per command)."""

from __future__ import annotations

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


def test_train_then_eval(tmp_path, demo_file):
    out = tmp_path / "run"
    result = wayex("train", "door-open", "--demo", str(demo_file), "--demo-index", "1", "--steps", "260", "--learning-starts", "200",
                   "--eval-freq", "130", "--eval-episodes", "1", "--batch-size", "32", "--net-arch", "32", "32",
                   "--no-progress", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "final success at the demo's start/goal" in result.stdout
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
