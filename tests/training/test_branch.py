"""A branch of a run: a new folder that trains on from another run's checkpoint with a few settings changed."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch
import yaml

from wayex.algorithms import WayExSAC
from wayex.cli import main
from wayex.errors import ConfigError, RunFolderError
from wayex.training import TrainConfig, resolve_config, resume_run, train
from wayex.training.branch import BRANCH_FILE, branch_run, read_branch
from wayex.training.checkpoint import find_checkpoint
from wayex.training.plots import read_evaluations

TINY = dict(learning_starts=160, waypoint_warmup_steps=50, eval_freq=200, eval_episodes=1, eval_full_episodes=1, batch_size=32,
            net_arch=(32, 32), progress=False, buffer_size=2000, torch_threads=1)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A door-open run of 400 steps that kept its checkpoint."""
    out = tmp_path_factory.mktemp("source") / "run"
    train(resolve_config(out=str(out), steps=400, seed=2, keep_checkpoint=True, **TINY))
    return out


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _rows(run_dir: Path) -> list[dict[str, float]]:
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in read_evaluations(run_dir / "evaluations.csv")]


def _weights(run_dir: Path) -> dict[str, torch.Tensor]:
    return WayExSAC.load(run_dir / "model.zip", device="cpu").policy.state_dict()


@pytest.mark.integration
def test_a_branch_without_changes_trains_exactly_as_the_resumed_run(finished_run, tmp_path):
    resumed = tmp_path / "resumed"
    shutil.copytree(finished_run, resumed)
    resume_run(resumed, steps=600)
    before = _files(finished_run)
    result = branch_run(finished_run, tmp_path / "branch", changes={}, steps=600)
    assert result.resumed_from_step == 400
    assert _files(finished_run) == before  # the source is only read
    assert _rows(tmp_path / "branch") == _rows(resumed)
    assert [row["timesteps"] for row in _rows(resumed)] == [0, 200, 400, 600]
    for name, value in _weights(resumed).items():
        torch.testing.assert_close(_weights(tmp_path / "branch")[name], value, rtol=0, atol=0)
    assert read_branch(tmp_path / "branch") == {"source": str(finished_run.resolve()), "from_step": 400, "changed": {}}
    assert read_branch(resumed) is None


@pytest.mark.integration
def test_a_branch_trains_on_with_the_changed_settings_and_says_so(finished_run, tmp_path, capsys):
    target = tmp_path / "tau"
    assert main(["train", "--resume", str(finished_run), "--branch", str(target), "--tau", "0.005",
                 "--learning-rate", "0.0001", "--no-far-bootstrap", "--steps", "600"]) == 0
    assert f"branched from {finished_run} at step 400" in capsys.readouterr().out
    model = WayExSAC.load(target / "model.zip", device="cpu")
    assert model.tau == 0.005 and model.learning_rate == 0.0001 and model.far_bootstrap is False
    assert model.actor.optimizer.param_groups[0]["lr"] == 0.0001  # the schedule was rebuilt, not only the attribute
    assert model._n_updates == 600 - 160  # the source's updates go on counting
    config = TrainConfig.from_dict(yaml.safe_load((target / "config.yaml").read_text()))
    assert (config.agent.tau, config.agent.learning_rate, config.target.far_bootstrap, config.steps) == (0.005, 0.0001, False, 600)
    assert config.run.out == str(target)
    assert json.loads((target / BRANCH_FILE).read_text())["changed"] == {
        "learning_rate": [0.0003, 0.0001], "tau": [0.02, 0.005], "far_bootstrap": [True, False],
    }
    assert [row["timesteps"] for row in read_evaluations(target / "evaluations.csv")] == [0, 200, 400, 600]
    assert json.loads((target / "summary.json").read_text())["resumed_from_step"] == 400
    assert find_checkpoint(target) is not None  # keep_checkpoint came with the source's settings
    assert resume_run(target, steps=800).resumed_from_step == 600  # and resumes as a run of its own settings


def test_a_branch_refuses_what_it_cannot_do_before_it_writes_anything(finished_run, tmp_path, capsys):
    before = _files(finished_run)
    target = tmp_path / "branch"
    with pytest.raises(ConfigError, match=r"may change only --learning-rate.*--net-arch needs a new run"):
        branch_run(finished_run, target, changes={"net_arch": (64, 64)}, steps=600)
    with pytest.raises(ConfigError, match="give --steps above 400"):
        branch_run(finished_run, target, changes={"tau": 0.01})  # the source's own budget: nothing left to train
    with pytest.raises(RunFolderError, match="the source run's own folder"):
        branch_run(finished_run, finished_run, changes={}, steps=600)
    assert not target.exists()
    written = tmp_path / "written"
    written.mkdir()
    (written / "notes.txt").write_text("mine")
    with pytest.raises(RunFolderError):
        branch_run(finished_run, written, changes={}, steps=600)
    assert _files(written) == {"notes.txt": b"mine"}
    assert main(["train", "--branch", str(target)]) == 2
    assert "give that run with --resume RUN_DIR" in capsys.readouterr().err
    assert main(["train", "--resume", str(finished_run), "--branch", str(target), "--restart"]) == 2
    assert _files(finished_run) == before and not target.exists()


def test_a_run_without_a_checkpoint_cannot_be_branched(finished_run, tmp_path):
    source = tmp_path / "source"
    shutil.copytree(finished_run, source, ignore=shutil.ignore_patterns("checkpoint*"))
    with pytest.raises(RunFolderError, match="no checkpoint to branch from.*--keep-checkpoint"):
        branch_run(source, tmp_path / "branch", changes={}, steps=600)
    assert not (tmp_path / "branch").exists()
