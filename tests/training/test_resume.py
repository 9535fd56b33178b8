"""Resume: checkpoints are complete or ignored, and a killed or interrupted run ends as an uninterrupted one would."""

from __future__ import annotations

import dataclasses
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
import yaml
from stable_baselines3.common.save_util import load_from_pkl

from wayex.cli import main
from wayex.demo import load_demos, save_demos
from wayex.errors import RunFolderError
from wayex.tasks.base import TaskEnv
from wayex.training import TrainConfig, resolve_config, resume_run, train
from wayex.training.callbacks import CheckpointCallback, EvaluationCallback
from wayex.training.checkpoint import (
    BUFFER_FILE, CHECKPOINT_DIR, MANIFEST_FILE, PARTIAL_PREFIX, PREVIOUS_DIR, capture_rng, find_checkpoint, recover_partial,
    restore_rng, write_checkpoint,
)
from wayex.training.plots import read_evaluations

TINY = dict(learning_starts=160, waypoint_warmup_steps=50, eval_freq=200, eval_episodes=1, eval_full_episodes=1, batch_size=32,
            net_arch=(32, 32), progress=False, buffer_size=2000, torch_threads=1)
TINY_ARGS = ["--learning-starts", "160", "--waypoint-warmup-steps", "50", "--eval-freq", "200", "--eval-episodes", "1", "--eval-full-episodes", "1",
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
    return read_evaluations(run_dir / "evaluations.csv")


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
    best = json.loads((out / "best.json").read_text())  # the best policy belongs to an evaluation that was kept
    assert best["timesteps"] in [r["timesteps"] for r in rows] and (out / "best_model.zip").is_file()

    from wayex.algorithms import WayExSAC

    model = WayExSAC.load(out / "model.zip", device="cpu")
    # as many updates as an uninterrupted run: one per step after learning_starts, none lost or repeated
    assert model.num_timesteps == 1000 and model._n_updates == 1000 - 160

    # a finished run is reported, not trained again
    assert main(["train", "--resume", str(out)]) == 0
    assert resume_run(out).already_finished
    assert main(["train", "--resume", str(out), "--seed", "5"]) == 2  # settings come from config.yaml
    assert main(["train", "pick-and-place", "--resume", str(out)]) == 2
    with pytest.raises(RunFolderError, match="--keep-checkpoint"):  # finished, and its checkpoint is gone
        resume_run(out, steps=1200)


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
    train(resolve_config(out=str(out), steps=400, seed=1, **TINY))
    (out / "summary.json").unlink()  # as if killed before any checkpoint (a finished run keeps none)
    header, first, *_ = (out / "evaluations.csv").read_text().splitlines(keepends=True)
    (out / "evaluations.csv").write_text(header + first)  # and so before any evaluation past step 0
    assert find_checkpoint(out) is None
    # the run's own demo is the one it starts again with (not one recorded anew from config.demo)
    demo = load_demos(out / "demo.npz")[0]
    shorter = dataclasses.replace(demo, states=demo.states[:-5], actions=None, observations=None,
                                  simulator_states=demo.simulator_states[:-5])
    save_demos(out / "demo.npz", [shorter])
    result = resume_run(out)
    assert result.resumed_from_step is None and not result.already_finished
    assert [r["timesteps"] for r in _rows(out)] == [0, 200, 400]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timesteps"] == 400 and summary["num_waypoints"] == shorter.num_states == demo.num_states - 5
    assert load_demos(out / "demo.npz")[0].num_states == shorter.num_states  # not overwritten


def test_resume_refuses_a_folder_without_a_run(tmp_path):
    with pytest.raises(RunFolderError, match="config.yaml is missing"):
        resume_run(tmp_path)
    assert main(["train"]) == 2  # neither a task nor --resume


def test_checkpoint_freq_must_not_be_negative():
    with pytest.raises(ValueError, match="--checkpoint-freq"):
        resolve_config(checkpoint_freq=-1)


def _crash_at_the_final_rename(monkeypatch):
    """Make write_checkpoint die where a kill hurts most: its partial folder complete, not yet renamed in."""
    real = os.replace

    def replace(src, dst):
        if Path(src).name.startswith(PARTIAL_PREFIX) and Path(dst).name == CHECKPOINT_DIR:
            raise SystemExit("killed")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)


def test_no_complete_checkpoint_is_deleted_before_a_newer_one_is_in_place(tmp_path, monkeypatch):
    write_checkpoint(tmp_path, model=FakeModel(100, b"first"), rewarder=None, schedule=None, state={})
    os.replace(tmp_path / CHECKPOINT_DIR, tmp_path / PREVIOUS_DIR)  # a crash left only checkpoint.old
    with monkeypatch.context() as patch:
        _crash_at_the_final_rename(patch)
        with pytest.raises(SystemExit):
            write_checkpoint(tmp_path, model=FakeModel(200, b"second"), rewarder=None, schedule=None, state={})
    assert find_checkpoint(tmp_path).timesteps == 100  # checkpoint.old survived the crash

    # checkpoint/ half-written, checkpoint.old the good copy: the bad one goes, the good one stays
    (tmp_path / CHECKPOINT_DIR).mkdir()
    (tmp_path / CHECKPOINT_DIR / "model.zip").write_bytes(b"half")
    for path in tmp_path.glob(PARTIAL_PREFIX + "*"):
        shutil.rmtree(path)
    with monkeypatch.context() as patch:
        _crash_at_the_final_rename(patch)
        with pytest.raises(SystemExit):
            write_checkpoint(tmp_path, model=FakeModel(300, b"third"), rewarder=None, schedule=None, state={})
    assert find_checkpoint(tmp_path).timesteps == 100 and not (tmp_path / CHECKPOINT_DIR).exists()

    # the crashed write's partial folder is complete: a resume puts it in place instead of deleting it
    recover_partial(tmp_path)
    found = find_checkpoint(tmp_path)
    assert found.timesteps == 300 and found.path.name == CHECKPOINT_DIR
    assert sorted(p.name for p in tmp_path.iterdir()) == [CHECKPOINT_DIR]
    # a partial folder without its manifest is deleted, and never replaces a complete checkpoint
    (tmp_path / f"{PARTIAL_PREFIX}-1").mkdir()
    recover_partial(tmp_path)
    assert find_checkpoint(tmp_path).timesteps == 300 and sorted(p.name for p in tmp_path.iterdir()) == [CHECKPOINT_DIR]


def _stop_after(monkeypatch, step: int) -> None:
    """As a Ctrl-C once the run has taken ``step`` steps: the checkpointer saves at the next rollout start and stops."""
    original = CheckpointCallback._on_rollout_start

    def on_rollout_start(self):
        if self.num_timesteps >= step:
            self.request_stop()
        original(self)

    monkeypatch.setattr(CheckpointCallback, "_on_rollout_start", on_rollout_start)


@pytest.mark.integration
def test_a_resumed_run_starts_its_first_episode_at_the_restored_sigma_and_placement(tmp_path, monkeypatch):
    out = tmp_path / "run"
    # sigma grows after every episode (150 steps): it is 0.02 at the stop
    config = resolve_config(out=str(out), steps=400, seed=2, expansion_window=1, expansion_min_success=0.0,
                         expansion_sigma_step=0.01, checkpoint_freq=0, **TINY)
    with monkeypatch.context() as patch:
        _stop_after(patch, 320)
        with pytest.raises(KeyboardInterrupt, match="--resume"):
            train(config)
    checkpoint = find_checkpoint(out)
    assert checkpoint is not None and checkpoint.timesteps == 320
    saved = json.loads((checkpoint.path / "curriculum_state.json").read_text())
    assert saved["sigma"] == pytest.approx(0.02)
    # the run folder agrees with the checkpoint of the stop, not with the step taken after it
    for name in ("model.zip", "rewarder_state.npz", "curriculum_state.json"):
        assert (out / name).read_bytes() == (checkpoint.path / name).read_bytes(), name
    rng = checkpoint.read_state()["rng"]["placement"]

    draws = []
    original = TaskEnv.sample_placement

    def sample_placement(self):
        before = dict(self._placement_rng.bit_generator.state)
        placement = original(self)
        draws.append((before, self.sigma, placement, self.placement_low, self.placement_high))
        return placement

    monkeypatch.setattr(TaskEnv, "sample_placement", sample_placement)
    resume_run(out)
    first = next((d for d in draws if d[0] == rng), None)
    assert first is not None, "the first reset after resume did not draw from the restored placement generator"
    _, sigma, placement, low, high = first
    assert sigma == pytest.approx(0.02)  # not the fresh env's 0: the demo's own placement
    demo = load_demos(out / "demo.npz")[0]
    generator = np.random.Generator(np.random.PCG64())
    generator.bit_generator.state = rng
    expected = np.clip(demo.placement + generator.normal(0.0, sigma, size=low.shape), low, high)
    assert np.array_equal(placement, expected) and not np.array_equal(placement, demo.placement)


@pytest.mark.integration
def test_a_fast_update_sac_run_resumes_and_loads_with_the_fast_update(tmp_path, monkeypatch):
    from wayex.algorithms.sac_loop import CriticTargetSAC
    from wayex.training import load_run
    import wayex.training.assemble as assemble_module

    out = tmp_path / "run"
    config = resolve_config(out=str(out), method="sac-sparse", fast_update=True, steps=240, seed=0, expansion=False,
                         **{**TINY, "eval_freq": 120})
    with monkeypatch.context() as patch:
        _stop_after(patch, 180)
        with pytest.raises(KeyboardInterrupt):
            train(config)
    loaded = []
    original = assemble_module.load_checkpoint_model
    monkeypatch.setattr(assemble_module, "load_checkpoint_model", lambda *a: loaded.append(original(*a)) or loaded[-1])
    assert resume_run(out).resumed_from_step == 180
    (model,) = loaded
    assert type(model) is CriticTargetSAC and model.fast_update and model.num_timesteps == 240
    assert model.actor.optimizer.defaults["fused"]
    _, finished, _ = load_run(out)
    assert type(finished) is CriticTargetSAC and finished.fast_update


@pytest.mark.integration
def test_a_double_interrupt_in_the_first_evaluation_writes_a_summary_and_closes_the_envs(tmp_path, monkeypatch):
    closed = []
    original_close = TaskEnv.close
    monkeypatch.setattr(TaskEnv, "close", lambda self: (closed.append(id(self)), original_close(self))[1])

    def interrupted(self):
        raise KeyboardInterrupt("interrupted twice")

    from wayex.experts import record_demos

    save_demos(tmp_path / "demo.npz", record_demos("door-open", episodes=1, seed=0))
    closed.clear()  # the recording's env
    monkeypatch.setattr(EvaluationCallback, "_evaluate", interrupted)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt, match="--resume"):
        train(resolve_config(out=str(out), demo=str(tmp_path / "demo.npz"), steps=400, seed=0, **TINY))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["final_success_demo"] is None and summary["wall_time_s"] is None
    assert len(set(closed)) == 2  # the training env and the evaluation env

    # a raise anywhere (here: in building the model) closes what was opened too
    closed.clear()
    import wayex.training.assemble as assemble_module

    monkeypatch.setattr(assemble_module, "build_model", lambda *a, **k: (_ for _ in ()).throw(RuntimeError("no model")))
    with pytest.raises(RuntimeError, match="no model"):
        train(resolve_config(out=str(tmp_path / "other"), demo=str(tmp_path / "demo.npz"), steps=400, seed=0, **TINY))
    assert len(set(closed)) == 1  # the training env: the evaluation env was not made yet


def test_train_resume_keeps_the_runs_progress_setting_unless_a_flag_is_given(tmp_path, monkeypatch):
    import wayex.training

    from wayex.io import write_yaml_atomic

    write_yaml_atomic(tmp_path / "config.yaml", resolve_config(progress=False).to_dict())
    calls = []

    class Result:
        already_finished, resumed_from_step, run_dir = True, None, tmp_path
        evaluations = [{"success_demo": 1.0, "sigma": 0.0, "success_sigma": 1.0}]

    monkeypatch.setattr(wayex.training, "resume_run",
                        lambda folder, progress, steps, keep_checkpoint: calls.append(progress) or Result())
    monkeypatch.setattr(wayex.training, "train", lambda config: calls.append(config.run.progress) or Result())
    assert main(["train", "--resume", str(tmp_path)]) == 0
    assert main(["train", "--resume", str(tmp_path), "--progress"]) == 0
    assert main(["train", "door-open"]) == 0
    assert main(["train", "door-open", "--no-progress"]) == 0
    assert calls == [None, True, True, False]


@pytest.mark.integration
def test_a_finished_run_that_kept_its_checkpoint_trains_on_to_a_larger_budget(tmp_path):
    out = tmp_path / "run"
    train(resolve_config(out=str(out), steps=400, seed=1, keep_checkpoint=True, **TINY))
    checkpoint = find_checkpoint(out)
    assert checkpoint is not None and checkpoint.timesteps == 400  # the finished run's own state
    first_buffer = load_from_pkl(checkpoint.path / BUFFER_FILE)
    assert first_buffer.buffer_size == 400 and first_buffer.full  # min(buffer_size, steps) rows
    assert resume_run(out).already_finished  # without --steps nothing changes

    assert main(["train", "--resume", str(out), "--steps", "300"]) == 2  # not above the 400 steps trained
    assert main(["train", "--resume", str(out), "--steps", "0"]) == 2
    assert main(["train", "--resume", str(out), "--steps", "300", "--no-keep-checkpoint"]) == 2
    assert yaml.safe_load((out / "config.yaml").read_text())["run"]["keep_checkpoint"] is True  # a refused resume changes nothing
    assert main(["train", "--resume", str(out), "--steps", "600", *TINY_ARGS[-1:]]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timesteps"] == 600 and summary["interrupted"] is False and summary["resumed_from_step"] == 400
    assert [r["timesteps"] for r in _rows(out)] == [0, 200, 400, 600]
    assert TrainConfig.from_dict(yaml.safe_load((out / "config.yaml").read_text())).steps == 600

    from wayex.algorithms import WayExSAC

    # one update per step after learning_starts across the extension: the buffer and counters came back
    assert WayExSAC.load(out / "model.zip", device="cpu")._n_updates == 600 - 160
    assert find_checkpoint(out).timesteps == 600  # still kept: it can be extended again
    # the buffer, built for 400 steps, grew to hold all 600: the first transitions were not overwritten
    grown = load_from_pkl(find_checkpoint(out).path / BUFFER_FILE)
    assert grown.buffer_size == 600 and grown.size() == 600
    np.testing.assert_array_equal(grown.observations[:400], first_buffer.observations)


@pytest.mark.integration
def test_an_interrupted_run_can_be_given_a_larger_budget_and_lose_its_checkpoint_at_the_end(tmp_path):
    out = tmp_path / "run"
    train(resolve_config(out=str(out), steps=400, seed=1, keep_checkpoint=True, **TINY))
    summary = json.loads((out / "summary.json").read_text())
    (out / "summary.json").write_text(json.dumps({**summary, "interrupted": True}))  # as a Ctrl-C at step 400 leaves it
    result = resume_run(out, steps=600, keep_checkpoint=False)
    assert result.resumed_from_step == 400 and [r["timesteps"] for r in _rows(out)] == [0, 200, 400, 600]
    assert find_checkpoint(out) is None  # --no-keep-checkpoint given on the resume


def test_best_files_from_an_evaluation_the_resume_drops_are_removed(tmp_path):
    from types import SimpleNamespace

    from wayex.training.run import _forget_stale_best

    for name in ("best_model.zip", "best_rewarder_state.npz"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "best.json").write_text(json.dumps({"timesteps": 600}))
    kept = SimpleNamespace(best_row={"timesteps": 600})
    _forget_stale_best(tmp_path, kept)
    assert kept.best_row == {"timesteps": 600} and (tmp_path / "best_model.zip").is_file()
    dropped = SimpleNamespace(best_row={"timesteps": 400})  # the checkpoint's best is older than the files
    _forget_stale_best(tmp_path, dropped)
    assert dropped.best_row is None and not any(tmp_path.iterdir())  # the next evaluation sets the best anew


@pytest.fixture(scope="module")
def interrupted_run(tmp_path_factory):
    """A run stopped at step 320 of 400 (as by Ctrl-C), its checkpoint of step 320 in place."""
    out = tmp_path_factory.mktemp("interrupted") / "run"
    config = resolve_config(out=str(out), steps=400, seed=3, checkpoint_freq=0, **TINY)
    with pytest.MonkeyPatch.context() as patch:
        _stop_after(patch, 320)
        with pytest.raises(KeyboardInterrupt):
            train(config)
    assert find_checkpoint(out).timesteps == 320
    return out


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _flip_a_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


DAMAGES = {
    "manifest.json is missing": lambda c: (c / MANIFEST_FILE).unlink(),
    "model.zip is missing": lambda c: (c / "model.zip").unlink(),
    "state.pkl has 10 bytes where the manifest says": lambda c: (c / "state.pkl").write_bytes(b"0123456789"),
    # the same size: only the checksum tells
    "replay_buffer.pkl does not match its SHA-256": lambda c: _flip_a_byte(c / BUFFER_FILE),
}


@pytest.mark.integration
@pytest.mark.parametrize("problem", list(DAMAGES))
def test_a_damaged_checkpoint_is_refused_and_every_file_of_the_run_stays_byte_identical(interrupted_run, tmp_path, capsys, problem):
    out = tmp_path / "run"
    shutil.copytree(interrupted_run, out)
    DAMAGES[problem](out / CHECKPOINT_DIR)
    before = _files(out)
    assert main(["train", "--resume", str(out)]) == 2
    error = capsys.readouterr().err
    assert problem in error and "--restart" in error and "Traceback" not in error, error
    assert _files(out) == before
    with pytest.raises(RunFolderError, match="is damaged"):
        resume_run(out, steps=600)  # a new budget does not get past it either
    assert _files(out) == before


@pytest.mark.integration
def test_a_resume_without_a_checkpoint_never_starts_over_the_evaluations_it_has(interrupted_run, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(interrupted_run, out)
    shutil.rmtree(out / CHECKPOINT_DIR)
    before = _files(out)
    assert main(["train", "--resume", str(out)]) == 2
    error = capsys.readouterr().err
    assert "no checkpoint" in error and "--restart" in error and "Traceback" not in error, error
    assert _files(out) == before


@pytest.mark.integration
def test_restart_sets_the_old_run_aside_and_trains_again_from_step_0(interrupted_run, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(interrupted_run, out)
    (out / CHECKPOINT_DIR / MANIFEST_FILE).unlink()
    before = _files(out)
    assert main(["train", "--resume", str(out), "--restart"]) == 0
    assert "previous-1" in capsys.readouterr().out
    assert _files(out / "previous-1") == before  # nothing deleted: the old files as they were
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timesteps"] == 400 and summary["resumed_from_step"] is None and not summary["interrupted"]
    assert [r["timesteps"] for r in _rows(out)] == [0, 200, 400]
    assert (out / "config.yaml").read_bytes() == before["config.yaml"] and (out / "demo.npz").read_bytes() == before["demo.npz"]
    assert main(["train", "door-open", "--restart"]) == 2  # only with --resume


@pytest.mark.integration
def test_stray_temporary_files_of_killed_writes_go_when_the_run_resumes(interrupted_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(interrupted_run, out)
    stray = [".curriculum_state.json.k3j_a9x2.json.tmp", ".model.partial.zip", ".evaluations.csv.abcdefgh.tmp"]
    mine = [".notes.tmp", "notes.tmp", "partial.zip"]  # not wayex's temporary names: left alone
    for name in stray + mine:
        (out / name).write_bytes(b"x")
    assert resume_run(out).resumed_from_step == 320
    names = {p.name for p in out.iterdir()}
    assert not names & set(stray) and set(mine) <= names


SECOND_SIGTERM = """
import os, signal, sys
from wayex.training.callbacks import CheckpointCallback
from wayex.training.folder import RunFolder

on_rollout_start = CheckpointCallback._on_rollout_start
def stop_at_320(self):
    if self.num_timesteps >= 320 and not self.stop_requested:
        os.kill(os.getpid(), signal.SIGTERM)  # the first: checkpoint and stop
    on_rollout_start(self)
CheckpointCallback._on_rollout_start = stop_at_320

write_summary = RunFolder.write_summary
def second_sigterm(self, summary):
    os.kill(os.getpid(), signal.SIGTERM)  # the second, during the final saves
    os.kill(os.getpid(), signal.SIGTERM)  # and a third
    write_summary(self, summary)
RunFolder.write_summary = second_sigterm

from wayex.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.integration
def test_a_second_sigterm_during_the_final_saves_is_deferred_until_they_are_written(tmp_path):
    out = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-c", SECOND_SIGTERM, "train", "door-open", "--steps", "400", "--out", str(out),
           "--checkpoint-freq", "0", *TINY_ARGS]
    done = subprocess.run(cmd, capture_output=True, env=env, timeout=300)
    error = done.stderr.decode()
    assert done.returncode == 130, error  # the interrupt's own exit, not SIGTERM's 143
    assert error.count("writing the run's final files first") == 1 and "--resume" in error, error
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["timesteps"] == 320
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no temporary file, no lock left
    resume_run(out)
    assert [r["timesteps"] for r in _rows(out)] == [0, 200, 400]


def test_a_checkpoint_carries_a_checksum_per_file_and_resume_refuses_one_that_fails_it(tmp_path):
    from wayex.errors import RunFileError
    from wayex.training.checkpoint import checkpoint_problem, resume_checkpoint

    write_checkpoint(tmp_path, model=FakeModel(100, b"first"), rewarder=None, state={"a": 1})
    manifest = json.loads((tmp_path / CHECKPOINT_DIR / MANIFEST_FILE).read_text())
    assert set(manifest["sha256"]) == set(manifest["files"]) == {"model.zip", BUFFER_FILE, "state.pkl"}
    assert resume_checkpoint(tmp_path).timesteps == 100

    (tmp_path / CHECKPOINT_DIR / "model.zip").write_bytes(b"FIRST")  # same size, other bytes
    assert checkpoint_problem(tmp_path / CHECKPOINT_DIR, checksums=False) is None  # sizes alone do not tell
    assert find_checkpoint(tmp_path) is None
    with pytest.raises(RunFileError, match="model.zip does not match its SHA-256.*--restart"):
        resume_checkpoint(tmp_path)
    assert (tmp_path / CHECKPOINT_DIR / "model.zip").read_bytes() == b"FIRST"  # left as it was

    # a checkpoint of the format before checksums (sizes only) is still resumed
    write_checkpoint(tmp_path / "old", model=FakeModel(200, b"second"), rewarder=None, state={})
    old = tmp_path / "old" / CHECKPOINT_DIR / MANIFEST_FILE
    manifest = json.loads(old.read_text())
    old.write_text(json.dumps({"format": 1, "timesteps": 200, "files": manifest["files"]}))
    assert resume_checkpoint(tmp_path / "old").timesteps == 200


def _edit_config(folder: Path, **changes: object) -> None:
    """Change settings (by their flat names) in a run's config.yaml, as a hand edit would."""
    from wayex.training.settings import with_settings

    path = folder / "config.yaml"
    edited = with_settings(TrainConfig.from_dict(yaml.safe_load(path.read_text())), **changes)
    path.write_text(yaml.safe_dump(edited.to_dict(), sort_keys=False))


@pytest.mark.integration
def test_a_resume_refuses_a_config_yaml_changed_since_its_checkpoint_naming_the_settings(interrupted_run, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(interrupted_run, out)
    _edit_config(out, learning_rate=0.001, batch_size=64)
    before = _files(out)
    assert main(["train", "--resume", str(out)]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "Traceback" not in error, error
    assert f"{out / 'config.yaml'}' was changed after its checkpoint of step 320" in error, error
    assert "learning_rate 0.0003 -> 0.001" in error and "batch_size 32 -> 64" in error, error
    assert "continues a run with the settings it started with" in error and "--restart" in error, error
    assert _files(out) == before  # refused before anything changed
    with pytest.raises(RunFolderError, match="batch_size 32 -> 64"):
        resume_run(out, steps=600)  # a new budget does not get past it either

    # put back; the settings a resume may change (here keep_checkpoint, progress) may differ
    _edit_config(out, learning_rate=0.0003, batch_size=32, keep_checkpoint=True, progress=False)
    assert resume_run(out).resumed_from_step == 320
    assert find_checkpoint(out).timesteps == 400  # keep_checkpoint, as config.yaml now says


@pytest.mark.integration
def test_a_run_of_the_flat_config_layout_resumes_and_still_refuses_a_changed_setting(interrupted_run, tmp_path):
    """A run started by a wayex of config.yaml's version 1 (one flat mapping, in its config.yaml and
    in its checkpoint's copy) resumes with what it trained with."""
    import hashlib

    from wayex.training.checkpoint import CONFIG_COPY_FILE
    from wayex.training.settings import flatten

    out = tmp_path / "run"
    shutil.copytree(interrupted_run, out)
    trained = TrainConfig.from_dict(yaml.safe_load((out / "config.yaml").read_text()))
    flat = {**flatten(trained), "task_defaults": True}
    (out / "config.yaml").write_text(yaml.safe_dump(flat, sort_keys=False))
    copy = out / CHECKPOINT_DIR / CONFIG_COPY_FILE
    copy.write_text(json.dumps(flat))
    manifest_path = out / CHECKPOINT_DIR / MANIFEST_FILE
    manifest = json.loads(manifest_path.read_text())
    manifest["files"][CONFIG_COPY_FILE] = copy.stat().st_size
    manifest["sha256"][CONFIG_COPY_FILE] = hashlib.sha256(copy.read_bytes()).hexdigest()
    manifest_path.write_text(json.dumps(manifest))
    assert TrainConfig.from_dict(flat) == trained  # the flat file reads as the run's own config

    (out / "config.yaml").write_text(yaml.safe_dump({**flat, "batch_size": 64}, sort_keys=False))
    with pytest.raises(RunFolderError, match="batch_size 32 -> 64"):
        resume_run(out)
    (out / "config.yaml").write_text(yaml.safe_dump(flat, sort_keys=False))
    assert resume_run(out).resumed_from_step == 320
    assert [r["timesteps"] for r in _rows(out)] == [0, 200, 400]
    assert TrainConfig.from_dict(yaml.safe_load((out / "config.yaml").read_text())) == trained


@pytest.mark.integration
def test_a_checkpoint_from_before_settings_were_kept_resumes_as_before(interrupted_run, tmp_path):
    from wayex.training.checkpoint import CONFIG_COPY_FILE

    out = tmp_path / "run"
    shutil.copytree(interrupted_run, out)
    manifest_path = out / CHECKPOINT_DIR / MANIFEST_FILE
    manifest = json.loads(manifest_path.read_text())
    assert CONFIG_COPY_FILE in manifest["files"]  # a checkpoint keeps the settings it was trained with
    (out / CHECKPOINT_DIR / CONFIG_COPY_FILE).unlink()  # as an older wayex wrote it: no copy of them
    for key in ("files", "sha256"):
        del manifest[key][CONFIG_COPY_FILE]
    manifest_path.write_text(json.dumps(manifest))
    _edit_config(out, learning_rate=0.001)  # nothing to compare with: not refused
    assert resume_run(out).resumed_from_step == 320
    assert [r["timesteps"] for r in _rows(out)] == [0, 200, 400]


@pytest.mark.integration
def test_a_resume_whose_demo_is_gone_says_to_put_it_back_not_to_record_one(interrupted_run, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(interrupted_run, out)
    (out / "demo.npz").unlink()
    before = _files(out)
    assert main(["train", "--resume", str(out)]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "Traceback" not in error, error
    assert f"{out / 'demo.npz'}' is missing" in error and "the demonstration the run trained from" in error, error
    assert "put that demo.npz back" in error and "demo record" not in error and "record one" not in error, error
    assert _files(out) == before
