"""The local engine without training: a crashing cell costs only itself, workers get one thread, the CLI says what runs."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import torch

from wayex.cli import main
from wayex.experiments import local, parse_sweep
from wayex.experiments.runner import CellOutcome
from wayex.experiments.sweep import Cell

SPEC = {"name": "fake", "tasks": ["door-open"], "methods": ["wayex", "sac-sparse", "sac-dense"], "seeds": [0], "steps": 10}


def crash_sac_sparse(cell: Cell) -> CellOutcome:
    """Runs in the cell's process: sac-sparse's process dies every time; the others take a while."""
    if "sac-sparse" in cell.name:
        os._exit(3)  # what a simulator's segfault or the OOM killer leaves: no outcome, no cleanup
    time.sleep(1.5)  # still running when sac-sparse's process dies (twice)
    return CellOutcome(name=cell.name, status="trained", timesteps=10)


def report_threads(cell: Cell) -> CellOutcome:
    """Runs in the cell's process: what its environment said at start-up and torch's thread count."""
    environ = dict(line.split(b"=", 1) for line in Path("/proc/self/environ").read_bytes().split(b"\0") if b"=" in line)
    at_start = {name: environ.get(name.encode(), b"").decode() for name in local.THREAD_VARIABLES}
    return CellOutcome(name=cell.name, status="trained", error=f"{at_start} {torch.get_num_threads()}")


def test_a_crashing_cell_fails_alone_and_the_cells_beside_it_finish(tmp_path):
    cells = parse_sweep(SPEC).cells(tmp_path)
    seen: list[str] = []
    outcomes = local.run_local(cells, workers=2, runner=crash_sac_sparse, on_outcome=lambda o: seen.append(o.name))
    status = {o.name: o.status for o in outcomes}
    assert status == {"door-open__wayex-bound-advance-ds0.5-fc0.8__s0": "trained", "door-open__sac-sparse__s0": "failed",
                      "door-open__sac-dense__s0": "trained"}
    failed = outcomes[1]
    assert f"died {local.MAX_WORKER_DEATHS} times" in failed.error and "exit code 3" in failed.error
    assert sorted(seen) == sorted(status)  # each outcome reported once


def test_each_cell_process_starts_with_one_thread_and_the_parent_environment_is_restored(tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    cell = parse_sweep({**SPEC, "methods": ["wayex"]}).cells(tmp_path)[0]
    (outcome,) = local.run_local([cell], workers=1, runner=report_threads)
    assert outcome.error == "{'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1', 'OPENBLAS_NUM_THREADS': '1'} 1"
    assert os.environ["OMP_NUM_THREADS"] == "7" and "MKL_NUM_THREADS" not in os.environ


def test_the_sweep_command_says_how_many_cells_run_at_once(tmp_path, monkeypatch, capsys):
    import wayex.experiments

    monkeypatch.setattr(wayex.experiments, "run_sweep", lambda spec, **kwargs: [])
    sweep = tmp_path / "s.yaml"
    sweep.write_text("tasks: [door-open]\nmethods: [wayex]\nseeds: [0]\nsteps: 10\n")
    main(["sweep", str(sweep), "--root", str(tmp_path / "root"), "--workers", "3"])
    assert "3 at once" in capsys.readouterr().out
    main(["sweep", str(sweep), "--root", str(tmp_path / "root"), "--engine", "ray", "--address", "auto", "--workers", "3"])
    out = capsys.readouterr().out
    assert "3 at once" not in out and "as many at once as the cluster has CPUs" in out


ORPHAN_SWEEP = """
import os, sys, time
from pathlib import Path
from wayex.experiments import local, parse_sweep
from wayex.experiments.runner import CellOutcome

def wait_for_interrupt(cell):
    from wayex.training.run import interrupt_requested
    (cell.run_dir.parent / "cell.pid").write_text(str(os.getpid()))
    deadline = time.time() + 60
    while not interrupt_requested() and time.time() < deadline:
        time.sleep(0.05)
    (cell.run_dir.parent / "cell.end").write_text("interrupted" if interrupt_requested() else "timed out")
    return CellOutcome(name=cell.name, status="interrupted")

if __name__ == "__main__":
    cells = parse_sweep({"name": "orphan", "tasks": ["door-open"], "methods": ["wayex"], "seeds": [0], "steps": 10}).cells(Path(sys.argv[1]))
    local.run_local(cells, workers=1, runner=wait_for_interrupt)
"""


def test_a_cells_process_is_stopped_when_the_sweeps_process_dies(tmp_path):
    script = tmp_path / "sweep.py"
    script.write_text(ORPHAN_SWEEP)
    sweep = subprocess.Popen([sys.executable, str(script), str(tmp_path)])
    deadline = time.time() + 120
    while not (tmp_path / "cell.pid").is_file():
        assert sweep.poll() is None and time.time() < deadline, "the cell never started"
        time.sleep(0.05)
    cell = int((tmp_path / "cell.pid").read_text())
    sweep.kill()  # SIGKILL: the sweep's process cannot tell its cells anything
    sweep.wait()
    try:
        deadline = time.time() + 20
        while not (tmp_path / "cell.end").is_file() and time.time() < deadline:
            time.sleep(0.05)
        # the kernel's SIGTERM is a Ctrl-C to the cell's run: it checkpoints and ends (its lock goes with it)
        assert (tmp_path / "cell.end").is_file() and (tmp_path / "cell.end").read_text() == "interrupted"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(cell, signal.SIGKILL)
