"""Resume: checkpoints are complete or ignored, and a killed or interrupted run ends as an uninterrupted one would."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from wayex.cli import main
from wayex.errors import RunFolderError
from wayex.training import TrainConfig, resume_run, train
from wayex.training.checkpoint import (
    CHECKPOINT_DIR, MANIFEST_FILE, PREVIOUS_DIR, capture_rng, find_checkpoint, restore_rng, write_checkpoint,
)

TINY = dict(learning_starts=160, waypoint_warmup_steps=50, eval_freq=200, eval_episodes=1, batch_size=32,
            net_arch=(32, 32), progress=False, buffer_size=2000, torch_threads=1)
TINY_ARGS = ["--learning-starts", "160", "--waypoint-warmup-steps", "50", "--eval-freq", "200", "--eval-episodes", "1",
             "--batch-size", "32", "--net-arch", "32", "32", "--buffer-size", "2000", "--torch-threads", "1", "--no-progress"]


class FakeModel:
    """Just what write_checkpoint calls: save, save_replay_buffer, num_timesteps."""

    def __init__(self, timesteps: int, payload: bytes) -> None:
        self.num_timesteps = timesteps
        self.payload = payload

    def save(self, path: Path) -> None:
        Path(path).write_bytes(self.payload)

    def save_replay_buffer(self, path: Path) -> None:
        Path(path).write_bytes(self.payload * 3)


def test_a_checkpoint_is_found_only_when_complete_and_the_previous_one_covers_a_crash(tmp_path):
    assert find_checkpoint(tmp_path) is None
    write_checkpoint(tmp_path, model=FakeModel(100, b"first"), rewarder=None, schedule=None, state={"a": 1})
    write_checkpoint(tmp_path, model=FakeModel(200, b"second"), rewarder=None, schedule=None, state={"a": 2})
    found = find_checkpoint(tmp_path)
    assert found is not None and found.timesteps == 200 and found.read_state() == {"a": 2}
    assert not (tmp_path / PREVIOUS_DIR).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [CHECKPOINT_DIR]  # no partial folder left behind

    # a crash between the two renames leaves only checkpoint.old: it is the one loaded
    os.replace(tmp_path / CHECKPOINT_DIR, tmp_path / PREVIOUS_DIR)
    assert find_checkpoint(tmp_path).timesteps == 200
    write_checkpoint(tmp_path, model=FakeModel(300, b"third"), rewarder=None, schedule=None, state={})
    assert find_checkpoint(tmp_path).timesteps == 300 and not (tmp_path / PREVIOUS_DIR).exists()

    # a file that does not match the manifest's size makes checkpoint/ incomplete: checkpoint.old is used
    shutil.copytree(tmp_path / CHECKPOINT_DIR, tmp_path / PREVIOUS_DIR)
    manifest = json.loads((tmp_path / PREVIOUS_DIR / MANIFEST_FILE).read_text())
    (tmp_path / PREVIOUS_DIR / MANIFEST_FILE).write_text(json.dumps({**manifest, "timesteps": 250}))
    (tmp_path / CHECKPOINT_DIR / "model.zip").write_bytes(b"th")
    assert find_checkpoint(tmp_path).timesteps == 250
    # the manifest is written last: a folder without one is half-written and never loaded
    (tmp_path / PREVIOUS_DIR / MANIFEST_FILE).unlink()
    assert find_checkpoint(tmp_path) is None


def test_rng_state_round_trips(point_env):
    from types import SimpleNamespace

    import gymnasium as gym

    model = SimpleNamespace(action_space=gym.spaces.Box(-1.0, 1.0, shape=(2,)))
    model.action_space.seed(3)
    point_env.reset(seed=5)
    state = capture_rng(task_env=point_env, model=model)

    def draw():
        return (np.random.rand(), torch.rand(1).item(), point_env.sample_placement().tolist(),
                point_env.np_random.random(), model.action_space.sample().tolist())

    first = draw()
    restore_rng(state, task_env=point_env, model=model)
    assert draw() == first


def _rows(run_dir: Path) -> list[dict[str, float]]:
    with open(run_dir / "evaluations.csv", newline="") as handle:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def _start_training(out: Path, steps: int, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "wayex", "train", "door-open", "--steps", str(steps), "--out", str(out), *TINY_ARGS, *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)


def _wait_for_checkpoint(process: subprocess.Popen, out: Path, timeout: float = 120.0) -> None:
    deadline = time.time() + timeout
    while not (out / CHECKPOINT_DIR / MANIFEST_FILE).is_file():
        if process.poll() is not None:
            raise AssertionError(f"training ended before its first checkpoint: {process.stdout.read().decode()}")
        if time.time() > deadline:
            process.kill()
            raise AssertionError("no checkpoint appeared")
        time.sleep(0.02)


@pytest.mark.integration
def test_a_run_killed_with_sigkill_resumes_to_the_same_steps_and_a_continuous_evaluations_csv(tmp_path):
    out = tmp_path / "run"
    process = _start_training(out, 1000)
    _wait_for_checkpoint(process, out)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    assert not (out / "summary.json").exists()  # killed mid-way
    checkpoint = find_checkpoint(out)
    assert checkpoint is not None and 200 <= checkpoint.timesteps < 1000
    # an evaluation written after the checkpoint (the kill can land between the two): dropped on resume
    with open(out / "evaluations.csv", "a") as handle:
        handle.write(f"{checkpoint.timesteps + 200},0.0,0.0,-150.0,0.0,3,999.0\n")

    result = resume_run(out)
    assert result.resumed_from_step == checkpoint.timesteps
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timesteps"] == 1000 and summary["interrupted"] is False
    rows = _rows(out)
    assert [r["timesteps"] for r in rows] == [0, 200, 400, 600, 800, 1000]
    assert all(a["wall_time"] <= b["wall_time"] for a, b in zip(rows, rows[1:]))  # wall time goes on across the kill
    assert not (out / CHECKPOINT_DIR).exists()  # a finished run keeps no replay buffer

    from wayex.algorithms import WayExSAC

    model = WayExSAC.load(out / "model.zip", device="cpu")
    # as many updates as an uninterrupted run: one per step after learning_starts, none lost or repeated
    assert model.num_timesteps == 1000 and model._n_updates == 1000 - 160

    # a finished run is reported, not trained again
    assert main(["train", "--resume", str(out)]) == 0
    assert resume_run(out).already_finished
    assert main(["train", "--resume", str(out), "--steps", "5"]) == 2  # settings come from config.yaml
    assert main(["train", "pick-and-place", "--resume", str(out)]) == 2


@pytest.mark.integration
def test_ctrl_c_saves_a_checkpoint_exits_cleanly_and_the_run_resumes(tmp_path):
    out = tmp_path / "run"
    process = _start_training(out, 600, "--method", "sac-mcac", "--checkpoint-freq", "0")
    deadline = time.time() + 120
    while not (out / "evaluations.csv").is_file() or len(_rows(out)) < 2:  # past the first evaluation (step 200)
        assert process.poll() is None and time.time() < deadline
        time.sleep(0.02)
    assert find_checkpoint(out) is None  # --checkpoint-freq 0: only an interrupt writes one
    process.send_signal(signal.SIGINT)
    output, _ = process.communicate(timeout=60)
    assert process.returncode == 130, output.decode()
    assert b"--resume" in output
    summary = json.loads((out / "summary.json").read_text())
    checkpoint = find_checkpoint(out)
    assert summary["interrupted"] is True and checkpoint is not None and checkpoint.timesteps == summary["timesteps"] >= 200
    resume_run(out)
    assert [r["timesteps"] for r in _rows(out)] == [0, 200, 400, 600]
    assert json.loads((out / "summary.json").read_text())["timesteps"] == 600


@pytest.mark.integration
def test_a_run_killed_before_its_first_checkpoint_starts_again_in_its_folder(tmp_path):
    out = tmp_path / "run"
    train(TrainConfig(out=str(out), steps=400, seed=1, **TINY))
    (out / "summary.json").unlink()  # as if killed before any checkpoint (a finished run keeps none)
    assert find_checkpoint(out) is None
    result = resume_run(out)
    assert result.resumed_from_step is None and not result.already_finished
    assert [r["timesteps"] for r in _rows(out)] == [0, 200, 400]
    assert json.loads((out / "summary.json").read_text())["timesteps"] == 400


def test_resume_refuses_a_folder_without_a_run(tmp_path):
    with pytest.raises(RunFolderError, match="config.yaml is missing"):
        resume_run(tmp_path)
    assert main(["train"]) == 2  # neither a task nor --resume


def test_checkpoint_freq_must_not_be_negative():
    with pytest.raises(ValueError, match="--checkpoint-freq"):
        TrainConfig(checkpoint_freq=-1)
