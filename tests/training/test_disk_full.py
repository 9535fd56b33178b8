"""A full disk (or a refused permission) while a run writes: one line naming the file, no partial
file left, every earlier file as it was (the previous checkpoint whole), and the run resumes once
the disk has room again."""

from __future__ import annotations

import errno
import json
import os
import re
from pathlib import Path

import pytest

from wayex.cli import main
from wayex.io import WriteError, atomic_path, write_text_atomic
from wayex.training import resume_run
from wayex.training.checkpoint import CHECKPOINT_DIR, PARTIAL_PREFIX, find_checkpoint, write_checkpoint
from wayex.training.plots import read_evaluations

TINY_ARGS = ["--learning-starts", "160", "--waypoint-warmup-steps", "50", "--eval-freq", "200", "--eval-episodes", "1",
             "--eval-full-episodes", "1", "--batch-size", "32", "--net-arch", "32", "32", "--buffer-size", "2000",
             "--torch-threads", "1", "--no-progress"]


class FakeModel:
    """Just what write_checkpoint calls; ``fail`` makes the replay buffer's write find the disk full."""

    def __init__(self, timesteps: int, *, fail: bool = False) -> None:
        self.num_timesteps = timesteps
        self.fail = fail

    def save(self, path: Path) -> None:
        Path(path).write_bytes(b"model %d" % self.num_timesteps)

    def save_replay_buffer(self, path: Path) -> None:
        Path(path).write_bytes(b"half a buff")
        if self.fail:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _files(folder: Path) -> dict[str, bytes]:
    """Every file a run keeps (not TensorBoard's, not the lock or a temporary file)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not any(part.startswith(".") or part == "tb" for part in p.relative_to(folder).parts)}


def test_a_full_disk_in_an_atomic_write_names_the_file_and_leaves_the_old_one(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text("old")
    for code, said in ((errno.ENOSPC, "its disk is full"), (errno.EDQUOT, "this user's disk quota is full"), (errno.EACCES, "permission denied")):
        with pytest.raises(WriteError, match=re.escape(f"cannot write '{target}': {said}")) as raised:
            with atomic_path(target) as tmp:
                tmp.write_text("new, half")
                raise OSError(code, os.strerror(code))
        assert raised.value.path == target and isinstance(raised.value, OSError)
        assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
    with pytest.raises(OSError, match="something else") as other:  # any other error is not the disk's: as it was
        with atomic_path(target):
            raise OSError(errno.EIO, "something else")
    assert not isinstance(other.value, WriteError)
    write_text_atomic(target, "new")
    assert target.read_text() == "new"


def test_a_full_disk_during_a_checkpoint_removes_its_partial_folder_and_keeps_the_previous_one(tmp_path):
    write_checkpoint(tmp_path, model=FakeModel(100), rewarder=None, state={"a": 1})
    before = _files(tmp_path)
    with pytest.raises(WriteError, match=re.escape(f"cannot write '{tmp_path / CHECKPOINT_DIR / 'replay_buffer.pkl'}': its disk is full")):
        write_checkpoint(tmp_path, model=FakeModel(200, fail=True), rewarder=None, state={"a": 2})
    assert sorted(p.name for p in tmp_path.iterdir()) == [CHECKPOINT_DIR]  # no .checkpoint.partial-PID/
    assert _files(tmp_path) == before and find_checkpoint(tmp_path).timesteps == 100


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from wayex.demo import save_demos
    from wayex.experts import record_demos

    path = tmp_path_factory.mktemp("demo") / "demo.npz"
    save_demos(path, record_demos("door-open", episodes=1, seed=0))
    return path


def _fail_at(monkeypatch: pytest.MonkeyPatch, out: Path, name: str, code: int, after: int) -> dict[str, dict[str, bytes]]:
    """Make the first write of ``name`` once the run has a checkpoint of step ``after`` fail as a full
    disk does, at its fsync (where delayed allocation shows it): ``name`` in the run folder, or
    ``checkpoint/<name>`` in the checkpoint being written. Returns what the folder held at that moment."""
    real_fsync = os.fsync
    seen: dict[str, dict[str, bytes]] = {}

    def fsync(fd: int) -> None:
        path = Path(os.readlink(f"/proc/self/fd/{fd}"))
        if name.startswith(f"{CHECKPOINT_DIR}/"):
            hit = path.parent.name.startswith(PARTIAL_PREFIX) and path.name == name.split("/", 1)[1]
        else:
            hit = path.parent == out.resolve() and path.name.startswith(f".{name}.")
        found = find_checkpoint(out, checksums=False) if hit and after >= 0 else None
        if hit and not seen and (after < 0 or (found is not None and found.timesteps >= after)):
            seen["before"] = _files(out)
            raise OSError(code, os.strerror(code))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    return seen


CASES = {
    # file, errno, the checkpoint the failure waits for, the checkpoint left whole, what the message says
    "checkpoint": ("checkpoint/replay_buffer.pkl", errno.ENOSPC, 200, 200, "its disk is full"),
    "model": ("model.zip", errno.ENOSPC, 300, 300, "its disk is full"),
    "best-model": ("best_model.zip", errno.ENOSPC, 300, 300, "its disk is full"),
    "evaluations-quota": ("evaluations.csv", errno.EDQUOT, 300, 300, "this user's disk quota is full"),
    "evaluations-permission": ("evaluations.csv", errno.EACCES, 300, 300, "permission denied"),
    "summary": ("summary.json", errno.ENOSPC, 300, 300, "its disk is full"),
}


@pytest.mark.integration
@pytest.mark.parametrize("case", list(CASES))
def test_a_full_disk_mid_run_says_so_in_one_line_keeps_every_earlier_file_and_the_run_resumes(
    case, tmp_path, demo_file, monkeypatch, capsys,
):
    import wayex.training.callbacks as callbacks

    name, code, after, kept, said = CASES[case]
    out = tmp_path / "run"
    args = ["train", "door-open", "--demo", str(demo_file), "--steps", "400", "--out", str(out), "--checkpoint-freq", "100",
            *TINY_ARGS]
    with monkeypatch.context() as patch:
        patch.setattr(callbacks, "evaluation_rank", lambda row: row["timesteps"])  # every evaluation a new best
        seen = _fail_at(patch, out, name, code, after)
        assert main(args) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "Traceback" not in error, error
    assert error.startswith(f"wayex: error: cannot write '{out / name}': {said}"), error
    assert f"checkpoint of step {kept} is whole" in error and f"wayex train --resume {out}" in error, error
    assert "free space" in error or "access" in error, error
    # no temporary file, partial checkpoint or lock left; every file as it was before the failed write
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert _files(out) == seen["before"]
    assert find_checkpoint(out).timesteps == kept  # checksums and all
    if name == "best_model.zip":  # the earlier best whole, best.json naming it
        assert json.loads((out / "best.json").read_text())["timesteps"] == 200

    assert resume_run(out).resumed_from_step == kept  # with room again, it goes on from there
    assert [row["timesteps"] for row in read_evaluations(out / "evaluations.csv")] == [0, 200, 400]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timesteps"] == 400 and not summary["interrupted"]


@pytest.mark.integration
def test_a_full_disk_before_the_first_checkpoint_leaves_nothing_and_says_to_run_again(tmp_path, demo_file, monkeypatch, capsys):
    out = tmp_path / "runs" / "run"
    with monkeypatch.context() as patch:
        _fail_at(patch, out, "config.yaml", errno.ENOSPC, -1)
        assert main(["train", "door-open", "--demo", str(demo_file), "--steps", "400", "--out", str(out), *TINY_ARGS]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "Traceback" not in error, error
    assert f"cannot write '{out / 'config.yaml'}': its disk is full" in error, error
    assert "kept no files" in error and "run the same command again" in error, error
    assert not (tmp_path / "runs").exists()  # made by the run: removed with what it wrote


@pytest.mark.integration
def test_a_refused_read_or_write_outside_wayexs_own_writes_is_one_line_too(tmp_path, demo_file, monkeypatch, capsys):
    from wayex.training.folder import RunFolder

    out = tmp_path / "run"

    def refused(self: RunFolder, summary: dict) -> None:
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self.path / "summary.json"))

    with monkeypatch.context() as patch:
        patch.setattr(RunFolder, "write_summary", refused)
        assert main(["train", "door-open", "--demo", str(demo_file), "--steps", "400", "--out", str(out),
                     "--checkpoint-freq", "100", *TINY_ARGS]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "Traceback" not in error, error
    assert f"cannot read or write '{out / 'summary.json'}': permission denied" in error, error
    assert "checkpoint of step 300 is whole" in error and "--resume" in error, error
