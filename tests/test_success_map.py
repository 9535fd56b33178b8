"""`wayex eval RUN --map`: success over a grid of the two widest placement entries."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from wayex.errors import TaskError
from wayex.success_map import success_map, widest_axes, write_success_map


class GoesRightOnly:
    """Succeeds from starts on the origin's left only: it always pushes +x (the point's goal is the origin)."""

    def predict(self, observation, deterministic=False):
        return np.array([1.0, -np.sign(observation[1]) * min(abs(observation[1]) * 10, 1.0)], dtype=np.float32), None


def test_the_map_spans_both_ranges_and_finds_where_the_policy_works(point_env):
    result = success_map(GoesRightOnly(), point_env, demo_placement=np.array([-0.5, 0.0]), grid=5, episodes=1, seed=0,
                         deterministic=True)
    assert result.names == ("start_x", "start_y") and result.axes == (0, 1)
    np.testing.assert_allclose(result.x, np.linspace(-1, 1, 5))
    row = result.success[2]  # start_y = 0: it passes through the origin's box from the left only
    assert list(row[:2]) == [1.0, 1.0] and list(row[2:]) == [0.0, 0.0, 0.0]  # from x = 0 it steps out at once
    rows = list(csv.DictReader(result.to_csv().splitlines()))
    assert len(rows) == 25 and set(rows[0]) == {"start_x", "start_y", "success_rate", "episodes"}


def test_a_rejected_placement_is_left_blank_and_the_files_are_written(point_env, tmp_path, monkeypatch):
    reset = type(point_env).reset

    def refusing(self, *, seed=None, options=None):
        if self.placement_mode == "demo" and self.demo_placement[0] > 0.9:
            raise TaskError("the simulator rejects this placement")
        return reset(self, seed=seed, options=options)

    monkeypatch.setattr(type(point_env), "reset", refusing)
    result = success_map(GoesRightOnly(), point_env, demo_placement=np.array([-0.5, 0.0]), grid=3, episodes=1, seed=0,
                         deterministic=True)
    assert np.isnan(result.success[:, 2]).all() and np.isfinite(result.success[:, :2]).all()
    csv_path, png_path = write_success_map(result, tmp_path / "map", title="point")
    assert png_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    blank = [row for row in csv.DictReader(open(csv_path)) if row["success_rate"] == ""]
    assert len(blank) == 3


def test_the_widest_axes_and_a_task_with_one_varying_entry():
    assert widest_axes(np.zeros(3), np.array([0.1, 0.1, 0.0])) == (0, 1)
    with pytest.raises(ValueError, match="two placement entries"):
        widest_axes(np.zeros(2), np.array([0.1, 0.0]))


@pytest.mark.integration
def test_wayex_eval_map_writes_the_map_of_a_run(tmp_path, capsys):
    from wayex.cli import main
    from wayex.training import resolve_config, train

    run = train(resolve_config(out=str(tmp_path / "run"), steps=200, learning_starts=100, waypoint_warmup_steps=50,
                            eval_freq=200, eval_episodes=1, eval_full_episodes=1, batch_size=32, net_arch=(32, 32),
                            progress=False, buffer_size=1000)).run_dir
    assert main(["eval", str(run), "--map", "--map-grid", "2", "--map-episodes", "1"]) == 0
    assert "success over door_x x door_y" in capsys.readouterr().out
    assert (run / "map_door_x_door_y_g2_n1.csv").is_file() and (run / "map_door_x_door_y_g2_n1.png").is_file()
