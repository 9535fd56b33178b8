"""Figures of many runs: success rate against env steps (or 40k-step epochs), as the paper's Figs. 4-6.

One panel per task, one line per method label: the mean over seeds with a shaded band, the
standard deviation (the paper's) or the standard error of the mean. Seeds are put on one grid of
step counts (the union of their evaluation steps, each seed interpolated linearly between its own
evaluations and never extrapolated past its last one), so that runs with different evaluation
steps, or still running, can be averaged; the legend gives the number of seeds of each line.
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from wayex.errors import WayexError
from wayex.experiments.summary import RunRecord, collect_runs
from wayex.experiments.sweep import EPOCH_STEPS, PAPER_TASKS
from wayex.io import atomic_path

Band = Literal["std", "sem"]
XAxis = Literal["steps", "epochs"]
METRICS = ("success_demo", "success_sigma", "demo_progress")
"""What ``wayex plot`` can draw: success at the demo's start/goal or at the current sigma, or how far
along the demo the evaluation episodes got (``demo_progress``: their mean best waypoint over the
demo's last index)."""
_Y_LABELS = {
    "success_demo": "success rate (demo start/goal)",
    "success_sigma": "success rate (current sigma)",
    "demo_progress": "fraction of the demo reached (evaluation)",
}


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
    :param metric: an ``evaluations.csv`` column.
    :param band: ``std`` (population standard deviation over seeds, as numpy's default) or
        ``sem`` (sample standard deviation / sqrt(n)).
    :return: steps, mean, band half-width, and the number of seeds at each step.
    """
    grid = np.unique(np.concatenate([[row["timesteps"] for row in run.rows] for run in runs]).astype(float))
    values = np.full((len(runs), len(grid)), np.nan)
    for i, run in enumerate(runs):
        xs = np.array([row["timesteps"] for row in run.rows], dtype=float)
        ys = np.array([row[metric] for row in run.rows], dtype=float)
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
    """
    if metric not in METRICS:
        raise WayexError(f"--metric must be one of {', '.join(METRICS)}, got {metric!r}")
    if band not in ("std", "sem"):
        raise WayexError(f"--band must be std or sem, got {band!r}")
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
    :raises WayexError: if no run there has evaluated yet.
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
        raise WayexError(f"{str(folder)!r} holds no run folder with evaluations (evaluations.csv)")
    lines = curves(runs, metric=metric, band=band)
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
            xs = curve.steps / scale
            ax.plot(xs, curve.mean, color=colors[curve.label], label=f"{display_name(curve.label, curve.method)}, n={curve.seeds}")
            ax.fill_between(xs, np.clip(curve.mean - curve.band, 0, 1), np.clip(curve.mean + curve.band, 0, 1),
                            color=colors[curve.label], alpha=0.2, linewidth=0)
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
