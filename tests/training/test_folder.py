"""The run folder: one run at a time (its lock), nothing half-written by a refused run, no stale temporary files."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from wayex.cli import main
from wayex.errors import RunFolderError
from wayex.training import resolve_config
from wayex.training.folder import LOCK_FILE, RunFolder, check_run_dir
from wayex.training.plots import read_evaluations

TINY_ARGS = ["--learning-starts", "160", "--waypoint-warmup-steps", "50", "--eval-freq", "200", "--eval-episodes", "1",
             "--eval-full-episodes", "1", "--batch-size", "32", "--net-arch", "32", "32", "--buffer-size", "2000",
             "--torch-threads", "1", "--no-progress"]


def _hold_lock(folder: Path, pid: int) -> int:
    """Lock ``folder`` as a run of process ``pid`` would (the test process holds it)."""
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.write(fd, f"{pid}\n".encode())
    return fd


def _dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_run_into_a_locked_folder_is_refused_at_once_with_the_owners_pid(tmp_path, capsys):
    out = tmp_path / "run"
    fd = _hold_lock(out, 424242)
    try:
        start = time.monotonic()
        assert main(["train", "door-open", "--out", str(out), "--steps", "200", *TINY_ARGS]) == 2
        assert "in use by process 424242" in capsys.readouterr().err
        assert time.monotonic() - start < 10  # at once: no demo recorded, no env built
        assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]  # nothing written, the lock untouched
        assert (out / LOCK_FILE).read_text() == "424242\n"

        # a resume into it too, before anything is read or written
        (out / "config.yaml").write_text(yaml.safe_dump(resolve_config(steps=200).to_dict(), sort_keys=False))
        before = _files(out)
        assert main(["train", "--resume", str(out)]) == 2
        assert "in use by process 424242" in capsys.readouterr().err
        assert _files(out) == before
    finally:
        os.close(fd)


def test_a_stale_lock_of_a_killed_run_is_reported_and_taken_over(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    dead = _dead_pid()
    (out / LOCK_FILE).write_text(f"{dead}\n")  # what a run killed with SIGKILL leaves
    (out / ".config.yaml.k3j_a9x2.tmp").write_text("half")  # and a write it cut short
    with RunFolder.claim(out) as folder:
        assert f"process {dead} ended without releasing its lock" in capsys.readouterr().err
        assert (out / LOCK_FILE).read_text() == f"{os.getpid()}\n"
        assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]  # the temporary file is gone
        with pytest.raises(RunFolderError, match=f"in use by process {os.getpid()}"):
            RunFolder.claim(out)  # one run at a time, in one process too
        folder.write_json("summary.json", {})
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]  # released: the lock file goes
    with pytest.raises(RunFolderError, match="already exists and is not empty"):
        check_run_dir(resolve_config(out=str(out)))


def test_a_refused_claim_and_a_discard_leave_what_was_there(tmp_path):
    nested = tmp_path / "a" / "b" / "run"
    folder = RunFolder.claim(nested)
    (nested / "config.yaml").write_text("x")
    (nested / "tb").mkdir()
    folder.discard()  # it made the folder and its parents: all of them go
    assert not (tmp_path / "a").exists()

    empty = tmp_path / "empty"
    empty.mkdir()
    folder = RunFolder.claim(empty)
    (empty / "demo.npz").write_text("x")
    folder.discard()
    assert empty.is_dir() and not any(empty.iterdir())  # it was there before: it stays

    (empty / "notes.txt").write_text("mine")
    with pytest.raises(RunFolderError, match="already exists"):
        RunFolder.claim(empty)
    assert sorted(p.name for p in empty.iterdir()) == ["notes.txt"]


def _write_bad_placement_demo(folder: Path) -> Path:
    import dataclasses

    from wayex.demo import save_demos
    from wayex.experts import record_demos

    demo = record_demos("door-open", episodes=1, seed=0)[0]
    path = folder / "short_placement.npz"
    save_demos(path, [dataclasses.replace(demo, placement=demo.placement[:-1])])
    return path


@pytest.mark.integration
@pytest.mark.parametrize("bad", [["--learning-rate", "-1"], ["--ent-coef", "abc"], ["--device", "tpu"], "placement"])
def test_a_run_whose_checks_fail_writes_nothing_and_the_corrected_command_is_not_refused(tmp_path, bad, capsys):
    from wayex.demo import save_demos
    from wayex.experts import record_demos

    demo = tmp_path / "demo.npz"
    save_demos(demo, record_demos("door-open", episodes=1, seed=0))
    args = ["--demo", str(_write_bad_placement_demo(tmp_path))] if bad == "placement" else ["--demo", str(demo), *bad]
    for out in (tmp_path / "new" / "run", tmp_path / "empty"):
        if out.name == "empty":
            out.mkdir()
        assert main(["train", "door-open", "--out", str(out), "--steps", "200", *TINY_ARGS, *args]) == 2
        error = capsys.readouterr().err
        assert error.startswith("wayex: error:") and "Traceback" not in error, error
        if out.name == "empty":
            assert out.is_dir() and not any(out.iterdir())  # it was there before the run: it stays, empty
        else:
            assert not (tmp_path / "new").exists()  # made by the run: removed with what it wrote
        check_run_dir(resolve_config(out=str(out)))  # the corrected command finds the folder free


@pytest.mark.integration
def test_two_trains_into_one_folder_one_trains_and_the_other_is_refused_with_its_pid(tmp_path):
    out = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "wayex", "train", "door-open", "--steps", "200", "--out", str(out), *TINY_ARGS]
    processes = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env) for _ in range(2)]
    results = [(p.pid, p.returncode, err.decode()) for p, (_, err) in ((p, p.communicate(timeout=300)) for p in processes)]
    codes = sorted(code for _, code, _ in results)
    assert codes == [0, 2], results
    (winner,) = [pid for pid, code, _ in results if code == 0]
    (refused,) = [err for _, code, err in results if code == 2]
    assert f"in use by process {winner}" in refused, refused
    # one run's files: its evaluations once, no lock left, nothing of the refused one
    assert [row["timesteps"] for row in read_evaluations(out / "evaluations.csv")] == [0, 200]
    names = sorted(p.name for p in out.iterdir())
    assert LOCK_FILE not in names and not [n for n in names if n.startswith(".")], names
    assert {"config.yaml", "demo.npz", "model.zip", "summary.json", "evaluations.csv"} <= set(names)
