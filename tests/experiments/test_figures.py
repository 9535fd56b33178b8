"""Curves, figures and the report from hand-written run folders (no simulator)."""

from __future__ import annotations

import csv
import json
import re
import shutil
import warnings
from pathlib import Path
from unittest import mock

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from wayex.cli import main  # noqa: E402
from wayex.errors import WayexError  # noqa: E402
from wayex.experiments.plots import UnequalSeedsWarning, curves, mean_curve, plot_success  # noqa: E402
from wayex.experiments.report import _stratified_bootstrap, iqm_intervals, score_matrices, write_report  # noqa: E402
from wayex.experiments.summary import collect_runs  # noqa: E402
from wayex.io import write_yaml_atomic  # noqa: E402
from wayex.training import resolve_config  # noqa: E402
from wayex.training.callbacks import EVAL_COLUMNS  # noqa: E402


def make_run(root, task, method, seed, points, *, label=None, steps=None, finished=True):
    """A run folder as train() leaves it, with the given (timesteps, success_demo) evaluations."""
    config = resolve_config(task=task, method=method, seed=seed, steps=steps or points[-1][0],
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
    make_run(tmp_path, "door-open", "wayex", 0, [(0, 0.0), (10, 1.0)], label="ours")
    make_run(tmp_path, "door-open", "sac-sparse", 0, [(0, 0.0), (10, 0.0)])
    make_run(tmp_path, "rs-door", "wayex", 0, [(0, 0.0), (10, 1.0)], label="ours")
    matrices, tasks = score_matrices(collect_runs(tmp_path))
    assert tasks == ["door-open"] and matrices["ours"].shape == (1, 1)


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
        folder = make_run(tmp_path / "new", "door-open", "wayex", seed, [(0, 0.0), (100, 0.0)], label="ours")
        rows = list(csv.DictReader(open(folder / "evaluations.csv")))
        with open(folder / "evaluations.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=EVAL_COLUMNS)
            writer.writeheader()
            for row in rows:
                writer.writerow({**row, "eval_best_waypoint": int(reached), "eval_mean_best_waypoint": reached})
        save_demos(folder / "demo.npz", [Demonstration.from_states(np.zeros((length, 7)), task="door-open")])
    old = make_run(tmp_path / "old", "door-open", "sac-sparse", 0, [(0, 0.0), (100, 0.0)], label="old")  # before the columns
    save_demos(old / "demo.npz", [Demonstration.from_states(np.zeros((5, 7)), task="door-open")])

    runs = {(r.label, r.seed): r for r in collect_runs(tmp_path)}
    assert [row["demo_progress"] for row in runs["ours", 0].rows] == [0.5, 0.5]  # waypoint 5 of 0..10
    assert [row["demo_progress"] for row in runs["ours", 1].rows] == [1.0, 1.0]  # the last of 0..20
    assert all(np.isnan(row["demo_progress"]) for row in runs["old", 0].rows)
    _, mean, _, _ = mean_curve([runs["ours", 0], runs["ours", 1]], metric="demo_progress")
    np.testing.assert_allclose(mean, [0.75, 0.75])
    assert plot_success(tmp_path / "new", out=tmp_path / "progress.png", metric="demo_progress").is_file()
    with pytest.raises(WayexError, match="1 of 3 runs has no demo_progress values.*door-open__old__s0"):
        plot_success(tmp_path, out=tmp_path / "all.png", metric="demo_progress")  # the old run's line would be empty


REPO = Path(__file__).resolve().parents[2]
COMMITTED_SWEEP = REPO / "docs" / "results" / "quick_door_pick"


def _figure_of(call):
    """Run a plotting ``call`` and return the figure it drew (kept open to read)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with mock.patch.object(plt, "close"):
        call()
        return plt.gcf()


def write_summary_csv(root, cells, *, columns=("timesteps", "success_demo", "success_sigma", "mean_return", "sigma",
                                               "best_waypoint", "wall_time")):
    """A sweep's summary.csv as an older wayex wrote it: ``cells`` maps a cell name to (status, points)."""
    root.mkdir(parents=True, exist_ok=True)
    header = ["sweep", "cell", "task", "method", "label", "seed", "status", "error", "epoch", *columns]
    with open(root / "summary.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=header)
        writer.writeheader()
        for name, (status, points) in cells.items():
            task, label, seed = name.split("__")
            common = {"sweep": "tiny", "cell": name, "task": task, "method": "wayex" if label.startswith("wayex") else label,
                      "label": label, "seed": seed[1:], "status": status, "error": "boom" if status == "failed" else ""}
            for t, success in points:
                writer.writerow({**common, "epoch": t / 40_000, "timesteps": t, "success_demo": success,
                                 "success_sigma": success, "mean_return": -1.0, "sigma": 0.0, "best_waypoint": 3,
                                 "wall_time": 1.0})
            if not points:
                writer.writerow(common)


def test_a_sweep_kept_as_its_summary_csv_alone_is_plotted_and_reported(tmp_path):
    root = tmp_path / "tiny"
    write_summary_csv(root, {
        "door-open__wayex-bound__s0": ("trained", [(0, 0.0), (100, 1.0)]),
        "door-open__wayex-bound__s1": ("trained", [(0, 0.0), (100, 0.0)]),
        "door-open__sac-sparse__s0": ("interrupted", [(0, 0.0), (100, 0.2)]),
        "door-open__her__s0": ("failed", []),  # never evaluated: no run
        "door-open__sac-dense__s0": ("trained", [(0, 0.0), (100, 0.9)]),  # its folder is there: the table is older
    })
    make_run(root, "door-open", "sac-dense", 0, [(0, 0.0), (100, 0.5)])
    runs = {(r.label, r.seed): r for r in collect_runs(root)}
    assert set(runs) == {("wayex-bound", 0), ("wayex-bound", 1), ("sac-sparse", 0), ("sac-dense", 0)}
    assert runs["sac-dense", 0].rows[-1]["success_demo"] == 0.5  # from the run folder, not the table
    assert runs["wayex-bound", 0].finished and not runs["sac-sparse", 0].finished
    assert runs["wayex-bound", 0].method == "wayex" and runs["wayex-bound", 1].rows[-1]["timesteps"] == 100
    steps, mean, _, _ = mean_curve([runs["wayex-bound", 0], runs["wayex-bound", 1]])
    assert steps.tolist() == [0, 100] and mean.tolist() == [0.0, 0.5]

    assert plot_success(root, out=tmp_path / "fig.png").is_file()
    report = write_report(root, out=tmp_path / "out" / "report.md", reps=50).read_text()
    assert report.startswith("# Sweep `tiny`")  # the sweep's name from summary.csv (there is no cells.json)
    assert "| door-open | WayEx (wayex-bound) | 2 | 0.50 ± 0.50 | 100 | 1/2 |" in report
    assert "| door-open | SAC (S) | 1 (1 unfinished) | 0.20 ± 0.00 | - | 0/1 |" in report
    assert (tmp_path / "out" / "success_steps.png").is_file() and not (root / "report.md").exists()


def test_the_committed_sweep_is_plotted_and_reported_from_its_summary_csv(tmp_path):
    copy = tmp_path / "quick_door_pick"
    copy.mkdir()
    shutil.copy(COMMITTED_SWEEP / "summary.csv", copy / "summary.csv")
    assert len(collect_runs(copy)) == 12
    assert main(["plot", str(copy), "--out", str(tmp_path / "fig.png")]) == 0
    assert main(["report", str(copy), "--out", str(tmp_path / "report.md")]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "12 runs with evaluations (12 finished, 0 unfinished)" in report and "| pick-and-place | SAC (D) | 2 |" in report


def test_a_run_folder_without_its_config_is_read_by_its_run_name(tmp_path):
    folder = make_run(tmp_path, "assembly", "awac", 0, [(0, 0.0), (40, 0.5)], label="awac-d100")
    (folder / "config.yaml").unlink()
    (folder / "summary.json").write_text(json.dumps({"interrupted": False, "run_name": "assembly__awac-mcac-d100__s3",
                                                     "timesteps": 40}))
    [run] = collect_runs(tmp_path)
    assert (run.task, run.method, run.label, run.seed, run.finished) == ("assembly", "awac-mcac", "awac-mcac-d100", 3, True)
    (folder / "summary.json").unlink()
    with pytest.raises(WayexError, match="no config.yaml.*task, method and seed are unknown"):
        collect_runs(tmp_path)


def _unequal(tmp_path):
    make_run(tmp_path, "door-open", "wayex", 0, [(0, 0.0), (50, 0.5), (100, 1.0)])
    make_run(tmp_path, "door-open", "wayex", 1, [(0, 0.0), (50, 0.0)], finished=False)
    return tmp_path


def test_a_mean_over_seeds_of_unequal_length_is_dotted_where_it_has_fewer_seeds_and_warned(tmp_path):
    root = _unequal(tmp_path)
    with pytest.warns(UnequalSeedsWarning, match=r"seed 0: 0-100, seed 1: 0-50\).*all 2 seeds only from 0 to 50 steps"):
        figure = _figure_of(lambda: plot_success(root, out=tmp_path / "fig.png"))
    ax = figure.axes[0]
    solid = [line for line in ax.get_lines() if line.get_linestyle() == "-"]
    dotted = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
    ticks = [line for line in ax.get_lines() if line.get_marker() == "|"]
    drawn = lambda line: np.asarray(line.get_xdata())[np.isfinite(np.asarray(line.get_ydata(), dtype=float))].tolist()  # noqa: E731
    assert [drawn(line) for line in solid] == [[0, 50]]  # both seeds
    assert [drawn(line) for line in dotted] == [[50, 100]]  # seed 0 alone, joined to the solid part
    assert [drawn(line) for line in ticks] == [[50]]  # where the full set ends
    [label] = [t.get_text() for t in ax.get_legend().get_texts()]
    assert label == "WayEx (wayex-bound-ds0.5-fc0.8), n=2 to 50 steps\n(dotted: fewer seeds)"
    [curve] = curves(collect_runs(root))
    assert curve.unequal and curve.all_seeds == (0.0, 50.0)
    plt.close(figure)


def test_seeds_of_equal_length_draw_one_solid_line_without_a_warning(grid, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnequalSeedsWarning)
        figure = _figure_of(lambda: plot_success(grid, out=tmp_path / "fig.png"))
    assert all(line.get_linestyle() == "-" for ax in figure.axes for line in ax.get_lines())
    assert [t.get_text() for t in figure.axes[0].get_legend().get_texts()] == ["WayEx (ours), n=2", "SAC (S), n=2"]
    plt.close(figure)


def test_the_report_marks_seeds_whose_final_success_is_at_different_steps(tmp_path):
    with pytest.warns(UnequalSeedsWarning):
        report = write_report(_unequal(tmp_path), reps=50).read_text()
    assert "| door-open | WayEx (wayex-bound-ds0.5-fc0.8) | 2 (1 unfinished; unequal: last at 50 to 100 steps) |" in report
    assert "mix seeds at different budgets" in report


def test_a_metric_a_run_lacks_is_a_one_line_error_not_an_empty_figure(grid, tmp_path, capsys):
    with pytest.raises(WayexError, match=r"--metric success_full: 8 of 8 runs have no success_full values.*"
                                         r"use --metric success_demo or success_sigma"):
        plot_success(grid, out=tmp_path / "fig.png", metric="success_full")
    with pytest.raises(WayexError, match="success_full"):
        write_report(grid, out=tmp_path / "report.md", metric="success_full")
    assert not (tmp_path / "fig.png").exists() and not (tmp_path / "success_steps.png").exists()
    capsys.readouterr()
    assert main(["plot", str(grid), "--metric", "success_full", "--out", str(tmp_path / "fig.png")]) == 2
    assert main(["report", str(grid), "--metric", "success_full", "--out", str(tmp_path / "report.md")]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 2 and all(e.startswith("wayex: error: --metric success_full: 8 of 8 runs") for e in errors)


def test_success_full_is_plotted_from_the_rows_that_have_it(tmp_path):
    for seed in (0, 1):
        folder = make_run(tmp_path, "door-open", "wayex", seed, [(0, 0.0), (50, 0.0), (100, 0.0)])
        rows = list(csv.DictReader(open(folder / "evaluations.csv")))
        rows[1]["success_full"], rows[2]["success_full"] = 0.2, 0.4 + 0.2 * seed  # the first row predates the column
        with open(folder / "evaluations.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=EVAL_COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
    steps, mean, _, counts = mean_curve(collect_runs(tmp_path), metric="success_full")
    assert steps.tolist() == [50, 100] and counts.tolist() == [2, 2]
    np.testing.assert_allclose(mean, [0.2, 0.5])
    figure = _figure_of(lambda: plot_success(tmp_path, out=tmp_path / "fig.png", metric="success_full"))
    assert figure.axes[0].get_ylabel() == "success rate (full start/goal distribution)"
    plt.close(figure)
    report = write_report(tmp_path, out=tmp_path / "report.md", metric="success_full", reps=50).read_text()
    assert "the task's full start/goal distribution" in report and "| 2 | 0.50 ± 0.10 |" in report
    assert main(["plot", str(tmp_path), "--metric", "success_full", "--out", str(tmp_path / "cli.png")]) == 0
