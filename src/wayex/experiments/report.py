"""The Markdown report of a sweep: figures, final success, steps to 80 % success, and IQM across tasks.

The aggregate is rliable's interquartile mean (IQM) of the final success rates over all runs and
tasks, with a 95 % stratified-bootstrap interval (runs resampled within each task,
``rliable.library.get_interval_estimates``, percentile method). rliable is the optional extra
``wayex[report]`` and is imported only here. Where ``rliable.library`` cannot be imported (its
``arch`` dependency fails against some pandas releases) the same stratified percentile bootstrap
is computed here, and the report says so.
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from wayex.errors import WayexError
from wayex.experiments.plots import (
    UnequalSeedsWarning,
    check_metric,
    display_name,
    metric_series,
    plot_success,
    task_order,
)
from wayex.experiments.summary import RunRecord, collect_runs, read_cells, sweep_name
from wayex.io import write_text_atomic
from wayex.training.run import steps_to_success

REPORT_FILE = "report.md"
SUCCESS_LEVEL = 0.8
BOOTSTRAP_REPS = 2000


def _iqm(scores: np.ndarray) -> float:
    """Interquartile mean of all entries (rliable's aggregate_iqm where importable)."""
    try:
        from rliable import metrics

        return float(metrics.aggregate_iqm(scores))
    except ImportError:
        from scipy import stats

        return float(stats.trim_mean(np.asarray(scores).reshape(-1), proportiontocut=0.25))


def _stratified_bootstrap(matrix: np.ndarray, func: Callable[[np.ndarray], float], *, reps: int, seed: int) -> tuple[float, float]:
    """95 % percentile interval of ``func`` with the runs of each task (column) resampled on their own."""
    rng = np.random.default_rng(seed)
    runs, tasks = matrix.shape
    estimates = np.empty(reps)
    for i in range(reps):
        rows = rng.integers(0, runs, size=(runs, tasks))
        estimates[i] = func(np.take_along_axis(matrix, rows, axis=0))
    low, high = np.percentile(estimates, [2.5, 97.5])
    return float(low), float(high)


def iqm_intervals(
    scores: dict[str, np.ndarray], *, reps: int = BOOTSTRAP_REPS, seed: int = 0,
) -> tuple[dict[str, tuple[float, float, float]], str]:
    """IQM and its 95 % stratified-bootstrap interval per method.

    :param scores: method label -> final scores, shape (runs, tasks).
    :param reps: bootstrap replications.
    :param seed: the bootstrap's seed (the report is reproducible).
    :return: label -> (IQM, low, high), and a sentence saying which implementation computed them.
    """
    try:
        from rliable import library, metrics
    except Exception as error:  # noqa: BLE001 - arch (rliable's dependency) breaks at import with pandas 3
        reason = " ".join(str(error).split())
        out = {label: (_iqm(m), *_stratified_bootstrap(m, _iqm, reps=reps, seed=seed)) for label, m in scores.items()}
        return out, (f"wayex's own stratified percentile bootstrap ({reps} replications), the method of rliable, "
                     f"whose library module could not be imported here ({type(error).__name__}: {reason})")
    points, intervals = library.get_interval_estimates(
        scores, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=reps, random_state=np.random.RandomState(seed),
    )
    out = {label: (float(points[label][0]), float(intervals[label][0, 0]), float(intervals[label][1, 0])) for label in scores}
    return out, f"rliable's get_interval_estimates (stratified bootstrap, percentile method, {reps} replications)"


_WHERE = {
    "success_demo": "the demo's start/goal",
    "success_sigma": "the start/goal noise sigma reached in training",
    "success_full": "the task's full start/goal distribution",
}
"""Where each metric the report can tabulate measures success."""


def _final(run: RunRecord, metric: str) -> float:
    """The run's last value of ``metric`` (rows without one, written before the column existed, are skipped)."""
    _, ys = metric_series(run, metric)
    return float(ys[-1]) if ys.size else float("nan")


def _last_step(run: RunRecord, metric: str) -> float:
    """The step count of the run's last value of ``metric``."""
    xs, _ = metric_series(run, metric)
    return float(xs[-1]) if xs.size else float("nan")


def score_matrices(runs: Sequence[RunRecord], *, metric: str = "success_demo") -> tuple[dict[str, np.ndarray], list[str]]:
    """Final scores per method as (runs, tasks) matrices over the tasks that every method ran.

    A method with unequal seed counts across tasks keeps, on every task, as many of its runs
    (lowest seeds first) as its smallest task has.

    :param runs: run records.
    :param metric: an ``evaluations.csv`` column.
    :return: label -> matrix, and the tasks (columns) in order.
    """
    by: dict[str, dict[str, list[RunRecord]]] = defaultdict(lambda: defaultdict(list))
    for run in runs:
        by[run.label][run.task].append(run)
    if not by:
        return {}, []
    tasks = [t for t in task_order(sorted({r.task for r in runs})) if all(t in per_task for per_task in by.values())]
    matrices = {}
    for label, per_task in sorted(by.items()):
        if not tasks:
            break
        n = min(len(per_task[t]) for t in tasks)
        columns = [[_final(r, metric) for r in sorted(per_task[t], key=lambda r: r.seed)[:n]] for t in tasks]
        matrices[label] = np.array(columns, dtype=float).T
    return matrices, tasks


def _fmt_steps(value: float | None) -> str:
    return "-" if value is None else f"{int(value):,}"


def write_report(sweep_dir: str | Path, *, out: str | Path | None = None, metric: str = "success_demo",
                 reps: int = BOOTSTRAP_REPS) -> Path:
    """Write ``report.md`` and its figures (``success_steps.png``, ``success_epochs.png``) for a sweep.

    :param sweep_dir: a sweep root (or any folder of run folders).
    :param out: the Markdown file (default ``<sweep_dir>/report.md``); figures go beside it.
    :param metric: ``success_demo`` (at the demo's start/goal), ``success_sigma`` or ``success_full``
        (on the task's full start/goal distribution).
    :param reps: bootstrap replications of the IQM interval.
    :return: the report's path.
    :raises WayexError: if the folder holds no evaluated run, or a run has no value of ``metric``.
    """
    if metric not in _WHERE:
        raise WayexError(f"--metric must be one of {', '.join(_WHERE)} for a report, got {metric!r}")
    folder = Path(sweep_dir)
    runs = collect_runs(folder)
    if not runs:
        raise WayexError(f"{str(folder)!r} holds no run folder with evaluations (evaluations.csv), nor a "
                         "sweep's summary.csv with any: nothing to report; give a sweep root that has evaluated")
    check_metric(runs, metric)  # before any file is written
    target = Path(out) if out is not None else folder / REPORT_FILE
    cells = read_cells(folder)
    name = sweep_name(folder) or folder.resolve().name
    figures = {"steps": plot_success(folder, out=target.parent / "success_steps.png", x="steps", band="std",
                                     metric=metric, title=name)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnequalSeedsWarning)  # the same seeds again: the first figure warned
        figures["epochs"] = plot_success(folder, out=target.parent / "success_epochs.png", x="epochs", band="std",
                                         metric=metric, title=name)

    lines = [f"# Sweep `{name}`", ""]
    finished = sum(r.finished for r in runs)
    where = _WHERE[metric]
    lines += [f"{len(runs)} runs with evaluations ({finished} finished, {len(runs) - finished} unfinished) under "
              f"`{folder}`; success rate of the stochastic policy at {where}.", ""]
    lines += [f"![success vs env steps]({figures['steps'].name})", "",
              f"![success vs epochs]({figures['epochs'].name})", "",
              "Lines: mean over seeds; shaded: standard deviation over seeds (as the paper).", ""]

    lines += ["## Final success and steps to 80 % success", "",
              "| task | method | seeds | final success (mean ± std) | steps to 80 % (median) | reached 80 % |",
              "|---|---|---|---|---|---|"]
    groups: dict[tuple[str, str], list[RunRecord]] = defaultdict(list)
    for run in runs:
        groups[(run.task, run.label)].append(run)
    unequal = False
    for task in task_order(sorted({t for t, _ in groups})):
        for label in sorted(label for t, label in groups if t == task):
            members = groups[(task, label)]
            finals = np.array([_final(r, metric) for r in members])
            reached = [s for s in (steps_to_success(r.rows, SUCCESS_LEVEL, key=metric) for r in members) if s is not None]
            median = float(np.median(reached)) if reached else None
            unfinished = sum(not r.finished for r in members)
            notes = [f"{unfinished} unfinished"] if unfinished else []
            ends = sorted({_last_step(r, metric) for r in members})
            if len(ends) > 1:
                # their final success is at different step counts: the mean is not one point of a curve
                notes.append(f"unequal: last at {_fmt_steps(ends[0])} to {_fmt_steps(ends[-1])} steps")
                unequal = True
            note = f" ({'; '.join(notes)})" if notes else ""
            lines.append(f"| {task} | {display_name(label, members[0].method)} | {len(members)}{note} | {finals.mean():.2f} ± {finals.std():.2f} | "
                         f"{_fmt_steps(median)} | {len(reached)}/{len(members)} |")
    lines.append("")
    if unequal:
        lines += ["Final success is each seed's last evaluation. Seeds marked unequal stopped at different step "
                  "counts, so their mean and the IQM below mix seeds at different budgets; in the figures the "
                  "line of such seeds is solid only where all of them have a value.", ""]

    lines += ["## Aggregate across tasks: IQM of the final success", ""]
    matrices, tasks = score_matrices(runs, metric=metric)
    if not tasks:
        lines += ["No task was run by every method: no aggregate.", ""]
    else:
        estimates, how = iqm_intervals(matrices, reps=reps)
        lines += [f"Interquartile mean of the final success over runs x tasks, with a 95 % interval from {how}; "
                  f"tasks: {', '.join(tasks)} (those every method ran).", "",
                  "| method | IQM | 95 % interval | runs per task |", "|---|---|---|---|"]
        methods = {run.label: run.method for run in runs}
        for label, (point, low, high) in estimates.items():
            lines.append(f"| {display_name(label, methods[label])} | {point:.2f} | [{low:.2f}, {high:.2f}] | {matrices[label].shape[0]} |")
        lines.append("")

    if cells:
        failed = [c for c in cells["cells"] if c["status"] in ("failed", "interrupted")]
        if failed:
            lines += ["## Cells that did not finish in the last `wayex sweep`", "", "| cell | status | error |", "|---|---|---|"]
            lines += [f"| {c['name']} | {c['status']} | {str(c.get('error') or '').replace('|', '/')} |" for c in failed]
            lines.append("")
    write_text_atomic(target, "\n".join(lines))
    return target

