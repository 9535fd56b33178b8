"""Curves, figures and the report from hand-written run folders (no simulator)."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from wayex.errors import WayexError
from wayex.experiments.plots import curves, mean_curve, plot_success
from wayex.experiments.report import _stratified_bootstrap, iqm_intervals, score_matrices, write_report
from wayex.experiments.summary import collect_runs
from wayex.io import write_yaml_atomic
from wayex.training import TrainConfig
from wayex.training.callbacks import EVAL_COLUMNS


def make_run(root, task, method, seed, points, *, label=None, steps=None, finished=True):
    """A run folder as train() leaves it, with the given (timesteps, success_demo) evaluations."""
    config = TrainConfig(task=task, method=method, seed=seed, steps=steps or points[-1][0],
                         extra={"label": label} if label else {})
    folder = root / f"{task}__{label or method}__s{seed}"
    folder.mkdir(parents=True)
    write_yaml_atomic(folder / "config.yaml", config.to_dict())
    with open(folder / "evaluations.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=EVAL_COLUMNS)
        writer.writeheader()
        for t, success in points:
            writer.writerow({"timesteps": t, "success_demo": success, "success_sigma": success, "mean_return": -1.0,
                             "sigma": 0.0, "best_waypoint": 3, "wall_time": t / 100})
    if finished:
        (folder / "summary.json").write_text(json.dumps({"interrupted": False, "timesteps": points[-1][0],
                                                         "final_success_demo": points[-1][1]}))
    return folder


@pytest.fixture
def grid(tmp_path):
    """Two tasks, two methods, two seeds; 'ours' reaches 80 % on door-open at 20k and 40k steps."""
    for seed, reach in ((0, 20_000), (1, 40_000)):
        make_run(tmp_path, "door-open", "wayex", seed, [(0, 0.0), (reach, 0.8), (40_000, 1.0)], label="ours")
        make_run(tmp_path, "door-open", "sac-sparse", seed, [(0, 0.0), (20_000, 0.0), (40_000, 0.2 * seed)])
        make_run(tmp_path, "pick-and-place", "wayex", seed, [(0, 0.0), (40_000, 0.5)], label="ours")
        make_run(tmp_path, "pick-and-place", "sac-sparse", seed, [(0, 0.0), (40_000, 0.0)])
    return tmp_path


def test_runs_are_found_below_a_folder_and_grouped_by_label(grid):
    runs = collect_runs(grid)
    assert len(runs) == 8 and {r.label for r in runs} == {"ours", "sac-sparse"}
    assert collect_runs(grid / "door-open__ours__s0")[0].seed == 0  # a single run folder works too
    lines = curves(runs)
    assert [(c.task, c.label, c.seeds) for c in lines] == [
        ("door-open", "ours", 2), ("door-open", "sac-sparse", 2), ("pick-and-place", "ours", 2), ("pick-and-place", "sac-sparse", 2)]


def test_seeds_with_different_evaluation_steps_are_interpolated_never_extrapolated(tmp_path):
    make_run(tmp_path, "door-open", "wayex", 0, [(0, 0.0), (100, 1.0)])
    make_run(tmp_path, "door-open", "wayex", 1, [(0, 0.0), (50, 0.0)], finished=False)  # still running
    steps, mean, half, counts = mean_curve(collect_runs(tmp_path))
    assert steps.tolist() == [0, 50, 100]
    np.testing.assert_allclose(mean, [0.0, 0.25, 1.0])  # at 50: (0.5 + 0.0) / 2; at 100 only seed 0
    np.testing.assert_allclose(half, [0.0, 0.25, 0.0])
    assert counts.tolist() == [2, 2, 1]
    _, _, sem, _ = mean_curve(collect_runs(tmp_path), band="sem")
    np.testing.assert_allclose(sem, [0.0, np.std([0.5, 0.0], ddof=1) / np.sqrt(2), 0.0])


def test_plot_writes_one_panel_per_task(grid, tmp_path):
    import matplotlib.image as mpimg

    out = plot_success(grid, out=tmp_path / "fig.png", x="epochs")
    image = mpimg.imread(out)
    assert image.shape[1] > image.shape[0] * 1.8  # two panels side by side
    with pytest.raises(WayexError, match="no run folder with evaluations"):
        plot_success(tmp_path / "empty")
    with pytest.raises(WayexError, match="--band"):
        plot_success(grid, band="iqr")


def test_the_steps_axis_reads_in_thousands(grid, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from unittest import mock

    import matplotlib.pyplot as plt

    with mock.patch.object(plt, "close"):  # keep the figure open to read its ticks
        plot_success(grid, out=tmp_path / "fig.png")
        figure = plt.gcf()
    labels = [tick.get_text() for tick in figure.axes[0].get_xticklabels()]
    plt.close(figure)
    assert labels and all(re.fullmatch(r"0|-?\d+(\.\d+)?[kM]", label) for label in labels), labels


def test_the_report_tabulates_final_success_steps_to_80_and_iqm(grid):
    report = write_report(grid, reps=200).read_text()
    assert "| door-open | WayEx (ours) | 2 | 1.00 ± 0.00 | 30,000 | 2/2 |" in report  # median of 20k and 40k
    assert "| door-open | SAC (S) | 2 | 0.10 ± 0.10 | - | 0/2 |" in report
    assert "| pick-and-place | WayEx (ours) | 2 | 0.50 ± 0.00 | - | 0/2 |" in report
    # ours: finals [1, 1, 0.5, 0.5] -> IQM 0.75 whatever the resampling within each task
    assert "| WayEx (ours) | 0.75 | [0.75, 0.75] | 2 |" in report
    assert "(success_steps.png)" in report and (grid / "success_epochs.png").is_file()


def test_the_iqm_matrix_keeps_the_tasks_every_method_ran(tmp_path):
    make_run(tmp_path, "door-open", "wayex", 0, [(0, 0.0), (10, 1.0)])
    make_run(tmp_path, "door-open", "sac-sparse", 0, [(0, 0.0), (10, 0.0)])
    make_run(tmp_path, "rs-door", "wayex", 0, [(0, 0.0), (10, 1.0)])
    matrices, tasks = score_matrices(collect_runs(tmp_path))
    assert tasks == ["door-open"] and matrices["wayex-bound"].shape == (1, 1)


def test_the_bootstrap_resamples_runs_within_each_task():
    matrix = np.array([[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]])  # task 0 always fails, task 1 always succeeds
    iqm = lambda x: float(np.mean(np.sort(x.reshape(-1))[1:-1]))  # noqa: E731 - trimmed mean of 6 values
    assert _stratified_bootstrap(matrix, iqm, reps=100, seed=0) == (0.5, 0.5)  # pooled resampling would vary
    estimates, how = iqm_intervals({"a": np.full((4, 2), 0.3)}, reps=50)
    np.testing.assert_allclose(estimates["a"], (0.3, 0.3, 0.3))
    assert "bootstrap" in how


def test_demo_progress_is_the_evaluation_reach_over_the_demo_and_averages_demos_of_any_length(tmp_path):
    from wayex.demo import Demonstration, save_demos

    for seed, length, reached in ((0, 11, 5.0), (1, 21, 20.0)):
        folder = make_run(tmp_path, "door-open", "wayex", seed, [(0, 0.0), (100, 0.0)], label="ours")
        rows = list(csv.DictReader(open(folder / "evaluations.csv")))
        with open(folder / "evaluations.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=EVAL_COLUMNS)
            writer.writeheader()
            for row in rows:
                writer.writerow({**row, "eval_best_waypoint": int(reached), "eval_mean_best_waypoint": reached})
        save_demos(folder / "demo.npz", [Demonstration.from_states(np.zeros((length, 7)), task="door-open")])
    old = make_run(tmp_path, "door-open", "sac-sparse", 0, [(0, 0.0), (100, 0.0)], label="old")  # before the columns
    save_demos(old / "demo.npz", [Demonstration.from_states(np.zeros((5, 7)), task="door-open")])

    runs = {(r.label, r.seed): r for r in collect_runs(tmp_path)}
    assert [row["demo_progress"] for row in runs["ours", 0].rows] == [0.5, 0.5]  # waypoint 5 of 0..10
    assert [row["demo_progress"] for row in runs["ours", 1].rows] == [1.0, 1.0]  # the last of 0..20
    assert all(np.isnan(row["demo_progress"]) for row in runs["old", 0].rows)
    _, mean, _, _ = mean_curve([runs["ours", 0], runs["ours", 1]], metric="demo_progress")
    np.testing.assert_allclose(mean, [0.75, 0.75])
    assert plot_success(tmp_path, out=tmp_path / "progress.png", metric="demo_progress").is_file()
