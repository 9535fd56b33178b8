"""The Ray engine: a 2-cell sweep on a local Ray of 2 CPUs (Tune trials of one CPU each)."""

from __future__ import annotations

import csv

import pytest

from wayex.experiments import parse_sweep, run_sweep
from wayex.experiments.summary import SUMMARY_FILE

pytestmark = pytest.mark.integration
pytest.importorskip("ray.tune")

TINY = {"learning_starts": 100, "waypoint_warmup_steps": 20, "eval_freq": 200, "eval_episodes": 1, "eval_full_episodes": 1, "batch_size": 32,
        "net_arch": [32, 32], "buffer_size": 1000}


def test_a_ray_sweep_runs_two_cells_and_skips_them_the_second_time(tmp_path):
    import ray

    spec = parse_sweep({"name": "ray-smoke", "tasks": ["door-open"], "methods": ["wayex", "sac-sparse"], "seeds": [0],
                        "steps": 200, "overrides": TINY})
    outcomes = run_sweep(spec, root=tmp_path, engine="ray", workers=2)
    assert [(o.name, o.status, o.timesteps) for o in outcomes] == [
        ("door-open__wayex-bound-advance-ds0.5-fc0.8__s0", "trained", 200), ("door-open__sac-sparse__s0", "trained", 200)]
    assert not ray.is_initialized()  # the local Ray started for the sweep is stopped again
    with open(tmp_path / SUMMARY_FILE, newline="") as handle:
        assert len(list(csv.DictReader(handle))) == 4  # 2 cells x evaluations at 0 and 200
    # finished cells are skipped without starting Ray at all
    assert {o.status for o in run_sweep(spec, root=tmp_path, engine="ray", workers=2)} == {"skipped"}
