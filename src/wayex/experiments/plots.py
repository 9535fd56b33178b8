"""Figures of many runs: success rate against env steps (or 40k-step epochs), as the paper's Figs. 4-6.

One panel per task, one line per method label: the mean over seeds with a shaded band, the
standard deviation (the paper's) or the standard error of the mean. Seeds are put on one grid of
step counts (the union of their evaluation steps, each seed interpolated linearly between its own
evaluations and never extrapolated past its last one), so that runs with different evaluation
steps, or still running, can be averaged.

Where the seeds of a line do not cover the same steps (one stopped, or is still running), the
line is solid only where every seed has a value: beyond, the mean of the seeds left is dotted
with a fainter band, a tick marks where the full set ends, the legend says up to where the line
is the mean of all its seeds, and an :class:`UnequalSeedsWarning` says which seed ends where. The
dotted part is kept rather than cut off because a long seed is still a result, but it is a mean
over other seeds than the solid part, and may jump where a seed drops out.
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from wayex.errors import WayexError
from wayex.experiments.summary import RunRecord, collect_runs
from wayex.experiments.sweep import EPOCH_STEPS, PAPER_TASKS
from wayex.io import atomic_path

if TYPE_CHECKING:
    from matplotlib.axes import Axes

Band = Literal["std", "sem"]
XAxis = Literal["steps", "epochs"]
METRICS = ("success_demo", "success_sigma", "success_full", "demo_progress")
"""What ``wayex plot`` can draw: success at the demo's start/goal, at the current sigma, or on the
task's full start/goal distribution (``success_full``), or how far along the demo the evaluation
episodes got (``demo_progress``: their mean best waypoint over the demo's last index)."""
_Y_LABELS = {
    "success_demo": "success rate (demo start/goal)",
    "success_sigma": "success rate (current sigma)",
    "success_full": "success rate (full start/goal distribution)",
    "demo_progress": "fraction of the demo reached (evaluation)",
}
_MISSING_HINTS = {
    "success_full": "runs evaluated before the column existed, or with eval_full_episodes 0, have none",
    "demo_progress": "it needs the column eval_mean_best_waypoint and the run's demo.npz, which a sweep's "
                     "summary.csv alone does not have",
}
"""Why a run may lack a metric, for the error that says so."""


class UnequalSeedsWarning(UserWarning):
    """The seeds of a line cover different step ranges: part of the line is a mean over fewer seeds."""


@dataclass(frozen=True)
class Curve:
    """One line of a figure: the mean over seeds and its band on a grid of step counts.

    :param task: the panel.
    :param label: the method label.
    :param method: the method's registry name (its paper name goes in the legend).
    :param steps: the grid (env steps).
    :param mean: mean over the seeds evaluated at each step.
    :param band: the band's half-width (std or sem) at each step (0 where one seed).
    :param seeds: the number of seeds of the line.
    :param counts: seeds with a value at each step.
    """

    task: str
    label: str
    method: str
    steps: np.ndarray
    mean: np.ndarray
    band: np.ndarray
    seeds: int
    counts: np.ndarray

    @property
    def all_seeds(self) -> tuple[float, float] | None:
        """The steps from and to which every seed has a value (None: no step has them all)."""
        where = np.flatnonzero(self.counts == self.seeds)
        return (float(self.steps[where[0]]), float(self.steps[where[-1]])) if where.size else None

    @property
    def unequal(self) -> bool:
        """Whether some step of the line has fewer than all its seeds."""
        return bool(np.any(self.counts < self.seeds))


def metric_series(run: RunRecord, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """A run's evaluation steps and values of ``metric``, without the rows that lack it (rows
    written before a column existed leave it empty).

    :param run: the run.
    :param metric: an ``evaluations.csv`` column or ``demo_progress``.
    """
    xs = np.array([row["timesteps"] for row in run.rows], dtype=float)
    ys = np.array([row.get(metric, np.nan) for row in run.rows], dtype=float)
    keep = np.isfinite(ys)
    return xs[keep], ys[keep]


def _has(run: RunRecord, metric: str) -> bool:
    return bool(metric_series(run, metric)[0].size)


def check_metric(runs: Sequence[RunRecord], metric: str) -> None:
    """Raise if a run has no value of ``metric``: a figure would leave its line out, or be empty.

    :param runs: the runs to draw.
    :param metric: one of :data:`METRICS`.
    :raises WayexError: naming the runs that lack it and the metrics they have.
    """
    lacking = [run for run in runs if not _has(run, metric)]
    if not lacking:
        return
    names = ", ".join(run.folder.name for run in lacking[:5]) + (f" and {len(lacking) - 5} more" if len(lacking) > 5 else "")
    others = [m for m in METRICS if m != metric and all(_has(run, m) for run in lacking)]
    hint = f" ({_MISSING_HINTS[metric]})" if metric in _MISSING_HINTS else ""
    fixes = ([f"use --metric {' or '.join(others)}"] if others else []) + (
        ["plot only the runs that have it"] if len(lacking) < len(runs) else [])
    has = "has" if len(lacking) == 1 else "have"
    raise WayexError(f"--metric {metric}: {len(lacking)} of {len(runs)} runs {has} no {metric} values{hint}: "
                     f"{names}" + (f"; {', or '.join(fixes)}" if fixes else ""))


def mean_curve(runs: Sequence[RunRecord], *, metric: str = "success_demo", band: Band = "std") -> tuple[np.ndarray, ...]:
    """Mean and band over seeds on the union grid of their evaluation steps.

    >>> from pathlib import Path
    >>> def run(seed, xs, ys):
    ...     return RunRecord(folder=Path("."), task="t", method="m", label="m", seed=seed, finished=True, steps=xs[-1],
    ...                      rows=[{"timesteps": x, "success_demo": y} for x, y in zip(xs, ys)])
    >>> steps, mean, half, counts = mean_curve([run(0, [0, 10], [0.0, 1.0]), run(1, [0, 10], [0.0, 0.0])])
    >>> steps.tolist(), mean.tolist(), half.tolist()
    ([0.0, 10.0], [0.0, 0.5], [0.0, 0.5])

    :param runs: the seeds of one task and method.
    :param metric: an ``evaluations.csv`` column (rows without a value of it are left out).
    :param band: ``std`` (population standard deviation over seeds, as numpy's default) or
        ``sem`` (sample standard deviation / sqrt(n)).
    :return: steps, mean, band half-width, and the number of seeds at each step.
    :raises WayexError: if a run has no value of ``metric``.
    """
    check_metric(runs, metric)
    series = [metric_series(run, metric) for run in runs]
    grid = np.unique(np.concatenate([xs for xs, _ in series]))
    values = np.full((len(runs), len(grid)), np.nan)
    for i, (xs, ys) in enumerate(series):
        inside = (grid >= xs[0]) & (grid <= xs[-1])
        values[i, inside] = np.interp(grid[inside], xs, ys)
    counts = np.sum(~np.isnan(values), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # ddof=1 over one seed warns; that band is set to 0
        mean = np.nanmean(values, axis=0)
        if band == "std":
            half = np.nanstd(values, axis=0)
        else:
            half = np.where(counts > 1, np.nanstd(values, axis=0, ddof=1) / np.sqrt(np.maximum(counts, 1)), 0.0)
    return grid, mean, np.nan_to_num(half), counts


def display_name(label: str, method: str) -> str:
    """A method label with the paper's name of its method.

    >>> display_name("sac-sparse", "sac-sparse"), display_name("wayex-reward", "wayex")
    ('SAC (S)', 'WayEx (wayex-reward)')

    :param label: the label of the runs (a sweep's, or the run name's method tag).
    :param method: their method's registry name.
    """
    from wayex.methods import get_method

    paper = get_method(method).label
    return paper if label == method else f"{paper} ({label})"


def task_order(tasks: Sequence[str]) -> list[str]:
    """The paper's order for its six tasks, then any others alphabetically.

    >>> task_order(["rs-lift", "zeta", "door-open"])
    ['door-open', 'rs-lift', 'zeta']
    """
    known = [t for t in PAPER_TASKS if t in tasks]
    return known + sorted(set(tasks) - set(known))


def curves(runs: Sequence[RunRecord], *, metric: str = "success_demo", band: Band = "std") -> list[Curve]:
    """One :class:`Curve` per task and method label.

    :param runs: run records (``collect_runs``).
    :param metric: one of :data:`METRICS`.
    :param band: ``std`` or ``sem``.
    :raises WayexError: if the metric or band is unknown, or a run has no value of the metric.
    """
    if metric not in METRICS:
        raise WayexError(f"--metric must be one of {', '.join(METRICS)}, got {metric!r}")
    if band not in ("std", "sem"):
        raise WayexError(f"--band must be std or sem, got {band!r}")
    check_metric(runs, metric)
    groups: dict[tuple[str, str], list[RunRecord]] = defaultdict(list)
    for run in runs:
        groups[(run.task, run.label)].append(run)
    out = []
    for task in task_order(sorted({t for t, _ in groups})):
        for label in sorted(label for t, label in groups if t == task):
            members = sorted(groups[(task, label)], key=lambda r: r.seed)
            steps, mean, half, counts = mean_curve(members, metric=metric, band=band)
            out.append(Curve(task=task, label=label, method=members[0].method, steps=steps, mean=mean, band=half,
                             seeds=len(members), counts=counts))
    return out


def step_label(steps: float, _position: object = None) -> str:
    """An axis tick's env-step count, short enough that ticks at 500,000+ do not run together.

    >>> [step_label(x) for x in (0, 25_000, 550_000, 1_000_000, 1_250_000)]
    ['0', '25k', '550k', '1M', '1.25M']

    :param steps: the tick's value.
    :param _position: the tick's index (matplotlib's ``FuncFormatter`` passes it).
    """
    if abs(steps) >= 1_000_000:
        return f"{steps / 1_000_000:g}M"
    if abs(steps) >= 1_000:
        return f"{steps / 1_000:g}k"
    return f"{steps:g}"


def seed_ranges(runs: Sequence[RunRecord], metric: str) -> str:
    """The step range each seed has values of ``metric`` in, as ``seed 0: 0-50k, seed 1: 0-12k``.

    :param runs: the seeds of one line.
    :param metric: the metric drawn.
    """
    parts = []
    for run in sorted(runs, key=lambda r: r.seed):
        xs, _ = metric_series(run, metric)
        parts.append(f"seed {run.seed}: {step_label(xs[0])}-{step_label(xs[-1])}" if xs.size else f"seed {run.seed}: none")
    return ", ".join(parts)


def legend_label(curve: Curve) -> str:
    """A line's legend entry: its method and seeds, and where seeds are unequal, up to where the
    line is the mean of all of them.

    :param curve: the line.
    """
    name = display_name(curve.label, curve.method)
    if not curve.unequal:
        return f"{name}, n={curve.seeds}"
    full = curve.all_seeds
    if full is None:
        return f"{name}, n={curve.seeds} never all at once\n(dotted: fewer seeds)"
    start = f" from {step_label(full[0])}" if full[0] > curve.steps[0] else ""
    # on its own line: one panel is narrow
    return f"{name}, n={curve.seeds}{start} to {step_label(full[1])} steps\n(dotted: fewer seeds)"


def warn_unequal(curve: Curve, runs: Sequence[RunRecord], metric: str) -> None:
    """Warn that a line's seeds cover different steps, and where each one's values are.

    :param curve: the line.
    :param runs: its seeds.
    :param metric: the metric drawn.
    """
    full = curve.all_seeds
    where = (f"is the mean of all {curve.seeds} seeds only from {step_label(full[0])} to {step_label(full[1])} steps"
             if full is not None else f"never has all {curve.seeds} seeds at one step")
    warnings.warn(f"{curve.task}, {display_name(curve.label, curve.method)}: seeds of unequal length "
                  f"({seed_ranges(runs, metric)}); the line {where}, dotted elsewhere (a mean over fewer seeds)",
                  UnequalSeedsWarning, stacklevel=3)


def _draw(ax: Axes, curve: Curve, *, color: tuple[float, ...], scale: float) -> None:
    """One line and its band: solid where every seed has a value, dotted and fainter where fewer do,
    with a tick where the full set of seeds ends (or starts, past the line's first step).

    :param ax: the matplotlib axes.
    :param curve: the line.
    :param color: its colour.
    :param scale: steps per x unit.
    """
    xs = curve.steps / scale
    low, high = np.clip(curve.mean - curve.band, 0, 1), np.clip(curve.mean + curve.band, 0, 1)
    full = curve.counts == curve.seeds
    ax.plot(xs, np.where(full, curve.mean, np.nan), color=color, label=legend_label(curve))
    ax.fill_between(xs, low, high, where=full, color=color, alpha=0.2, linewidth=0)
    if not curve.unequal:
        return
    # the dotted part starts at the last full point, so that the two parts join
    fewer = ~full
    joined = fewer.copy()
    joined[1:] |= fewer[:-1]
    joined[:-1] |= fewer[1:]
    ax.plot(xs, np.where(joined, curve.mean, np.nan), color=color, linestyle=":", linewidth=1.2)
    ax.fill_between(xs, low, high, where=joined, color=color, alpha=0.07, linewidth=0)
    ends = [i for i in np.flatnonzero(full) if (i > 0 and fewer[i - 1]) or (i + 1 < len(full) and fewer[i + 1])]
    ax.plot(xs[ends], curve.mean[ends], linestyle="none", marker="|", markersize=12, markeredgewidth=1.5, color=color)


def plot_success(
    path: str | Path,
    *,
    out: str | Path | None = None,
    x: XAxis = "steps",
    band: Band = "std",
    metric: str = "success_demo",
    title: str | None = None,
) -> Path:
    """Success rate of every run at or below ``path``: one panel per task, one line per method.

    :param path: a run folder or a folder of them (a sweep root).
    :param out: the PNG to write (atomically; default ``<path>/success_<x>.png``).
    :param x: ``steps`` (env steps) or ``epochs`` (of 40,000 steps, the paper's axis).
    :param band: the shaded band: ``std`` over seeds (the paper) or ``sem``.
    :param metric: one of :data:`METRICS`.
    :param title: the figure's title (default: the folder's name).
    :return: the written file.
    :raises WayexError: if no run there has evaluated yet, or one has no value of ``metric``.
    :warns UnequalSeedsWarning: for each line whose seeds cover different steps.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    if x not in ("steps", "epochs"):
        raise WayexError(f"--x must be steps or epochs, got {x!r}")
    folder = Path(path)
    runs = collect_runs(folder)
    if not runs:
        raise WayexError(f"{str(folder)!r} holds no run folder with evaluations (evaluations.csv), nor a "
                         "sweep's summary.csv with any: give a run folder or a sweep root that has evaluated")
    lines = curves(runs, metric=metric, band=band)
    for curve in lines:
        if curve.unequal:
            warn_unequal(curve, [r for r in runs if r.task == curve.task and r.label == curve.label], metric)
    tasks = task_order(sorted({c.task for c in lines}))
    labels = sorted({c.label for c in lines})
    palette = plt.get_cmap("tab10")
    colors = {label: palette(i % 10) for i, label in enumerate(labels)}
    columns = min(3, len(tasks))
    rows = (len(tasks) + columns - 1) // columns
    fig, axes = plt.subplots(rows, columns, figsize=(4.6 * columns, 3.6 * rows), squeeze=False)
    scale = EPOCH_STEPS if x == "epochs" else 1.0
    for ax, task in zip(axes.flat, tasks):
        for curve in (c for c in lines if c.task == task):
            _draw(ax, curve, color=colors[curve.label], scale=scale)
        ax.set_title(task)
        ax.set_xlabel("epochs (40,000 env steps)" if x == "epochs" else "environment steps")
        if x == "steps":
            ax.xaxis.set_major_formatter(FuncFormatter(step_label))
        ax.set_ylabel(_Y_LABELS[metric])
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    for ax in list(axes.flat)[len(tasks):]:
        ax.axis("off")
    what = "standard deviation" if band == "std" else "standard error of the mean"
    # the folder's name on a line of its own: a long one would push the rest off a one-panel figure
    fig.suptitle(f"{title or folder.resolve().name}\nmean over seeds, shaded: {what}", fontsize=10)
    fig.tight_layout()
    target = Path(out) if out is not None else folder / f"success_{x}.png"
    with atomic_path(target, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return target
