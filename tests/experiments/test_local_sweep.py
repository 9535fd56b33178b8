"""A real 2-cell sweep on door-open with the local engine: runs, skips, resumes, reports failures, and is plotted."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
import yaml

from wayex.cli import main
from wayex.experiments import parse_sweep, run_sweep
from wayex.experiments.summary import CELLS_FILE, SUMMARY_FILE
from wayex.training.checkpoint import CHECKPOINT_DIR, MANIFEST_FILE, find_checkpoint

pytestmark = pytest.mark.integration

TINY = {"learning_starts": 160, "waypoint_warmup_steps": 50, "eval_freq": 200, "eval_episodes": 1, "eval_full_episodes": 1, "batch_size": 32,
        "net_arch": [32, 32], "buffer_size": 2000}
SWEEP = {
    "name": "tiny", "tasks": ["door-open"], "seeds": [0], "steps": 400, "overrides": TINY,
    # her needs --learning-starts above the episode length (150): this cell fails when it runs, and must not stop the others
    "methods": ["wayex", "sac-sparse", {"method": "her", "learning_starts": 100}],
}


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    outcomes = run_sweep(parse_sweep(SWEEP), root=root, workers=2)
    return root, outcomes


def _summary(root):
    with open(root / SUMMARY_FILE, newline="") as handle:
        return list(csv.DictReader(handle))


def test_a_local_sweep_runs_every_cell_and_reports_the_failed_one(swept):
    root, outcomes = swept
    status = {o.name: o.status for o in outcomes}
    assert status == {"door-open__wayex-bound-advance-ds0.5-fc0.8__s0": "trained", "door-open__sac-sparse__s0": "trained",
                      "door-open__her__s0": "failed"}
    failed = next(o for o in outcomes if o.status == "failed")
    assert "--learning-starts must exceed the episode length" in failed.error
    assert "Traceback" in (root / "logs" / "door-open__her__s0.log").read_text()
    rows = _summary(root)
    steps = {(r["cell"], r["timesteps"]) for r in rows if r["status"] == "trained"}
    assert steps == {(cell, str(t)) for cell in ("door-open__wayex-bound-advance-ds0.5-fc0.8__s0", "door-open__sac-sparse__s0") for t in (0, 200, 400)}
    assert [r["epoch"] for r in rows if r["cell"] == "door-open__wayex-bound-advance-ds0.5-fc0.8__s0"] == ["0.0", "0.005", "0.01"]
    her = [r for r in rows if r["cell"] == "door-open__her__s0"]
    assert len(her) == 1 and her[0]["timesteps"] == "" and "learning-starts" in her[0]["error"]
    assert json.loads((root / CELLS_FILE).read_text())["cells"][0]["status"] == "trained"


def test_plot_and_report_of_the_sweep(swept, tmp_path):
    root, _ = swept
    assert main(["plot", str(root), "--out", str(tmp_path / "fig.png"), "--x", "epochs", "--band", "sem"]) == 0
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    assert main(["report", str(root)]) == 0
    report = (root / "report.md").read_text()
    assert "| door-open | WayEx (wayex-bound-advance-ds0.5-fc0.8) | 1 | 0.00 ± 0.00 | - | 0/1 |" in report
    assert "IQM" in report and "door-open__her__s0 | failed" in report
    assert (root / "success_steps.png").is_file() and (root / "success_epochs.png").is_file()


def test_rerunning_skips_finished_cells_resumes_unfinished_ones_and_refuses_changed_settings(swept, tmp_path):
    root, _ = swept
    copy = tmp_path / "again"
    shutil.copytree(root, copy)
    killed = copy / "door-open__sac-sparse__s0"  # as if killed before its first checkpoint: evaluated at step 0 only
    (killed / "summary.json").unlink()
    evaluations = (killed / "evaluations.csv").read_text().splitlines(keepends=True)
    (killed / "evaluations.csv").write_text("".join(evaluations[:2]))
    spec = parse_sweep({**SWEEP, "methods": ["wayex", "sac-sparse"]})
    status = {o.name: o.status for o in run_sweep(spec, root=copy, workers=1)}
    assert status == {"door-open__wayex-bound-advance-ds0.5-fc0.8__s0": "skipped", "door-open__sac-sparse__s0": "resumed"}
    assert json.loads((copy / "door-open__sac-sparse__s0" / "summary.json").read_text())["timesteps"] == 400

    changed = parse_sweep({**SWEEP, "methods": ["wayex"], "overrides": {**TINY, "eval_episodes": 2}})
    outcome = run_sweep(changed, root=copy, workers=1)[0]
    assert outcome.status == "failed" and "eval_episodes: 1 -> 2" in outcome.error and "another --root" in outcome.error


def test_the_cli_names_unknown_tasks_before_running_anything(tmp_path):
    sweep = tmp_path / "s.yaml"
    sweep.write_text("tasks: [door-open, no-such-task]\nmethods: [wayex]\nseeds: [0]\nsteps: 10\n")
    assert main(["sweep", str(sweep), "--root", str(tmp_path / "root")]) == 2
    assert not any((tmp_path / "root").glob("*__*"))


def test_ctrl_c_checkpoints_the_running_cells_and_the_next_sweep_resumes_them_from_there(tmp_path):
    sweep = {**SWEEP, "name": "ctrl-c", "steps": 600, "methods": ["wayex", "sac-sparse"]}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(sweep))
    root = tmp_path / "root"
    wayex_cell = root / "door-open__wayex-bound-advance-ds0.5-fc0.8__s0"
    # its own session: the Ctrl-C goes to the sweep and its cells' processes, as a terminal's does
    process = subprocess.Popen(
        [sys.executable, "-m", "wayex", "sweep", str(tmp_path / "s.yaml"), "--root", str(root), "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env={**os.environ, "OMP_NUM_THREADS": "1"}, start_new_session=True,
    )
    deadline = time.time() + 180
    while not (wayex_cell / CHECKPOINT_DIR / MANIFEST_FILE).is_file():  # the checkpoint after the evaluation at 200
        assert process.poll() is None and time.time() < deadline, process.stdout.read().decode() if process.poll() is not None else ""
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)
    output = process.communicate(timeout=120)[0].decode()
    assert process.returncode == 130, output
    checkpoint = find_checkpoint(wayex_cell)
    assert checkpoint is not None and 200 <= checkpoint.timesteps < 600, output
    assert json.loads((wayex_cell / "summary.json").read_text())["interrupted"] is True
    assert {r["status"] for r in _summary(root)} == {"interrupted"}

    outcomes = run_sweep(parse_sweep(sweep), root=root, workers=2)
    assert [(o.status, o.timesteps) for o in outcomes] == [("resumed", 600), ("resumed", 600)]
    summary = json.loads((wayex_cell / "summary.json").read_text())
    assert summary["resumed_from_step"] == checkpoint.timesteps and summary["interrupted"] is False
    with open(wayex_cell / "evaluations.csv", newline="") as handle:
        assert [int(float(r["timesteps"])) for r in csv.DictReader(handle)] == [0, 200, 400, 600]
    assert not (wayex_cell / CHECKPOINT_DIR).exists()
