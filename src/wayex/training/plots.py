"""Figures of a run folder."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from wayex.io import atomic_path


def read_evaluations(path: str | Path) -> list[dict[str, float]]:
    """Rows of an ``evaluations.csv`` as floats (NaN where a cell is empty: a column added after the row was written)."""
    with open(path, newline="") as handle:
        return [{k: float(v) if v not in ("", None) else math.nan for k, v in row.items()} for row in csv.DictReader(handle)]


def plot_learning_curve(evaluations_csv: str | Path, out_png: str | Path, *, title: str = "") -> None:
    """Success rate (demo start/goal, current sigma and the full start/goal distribution) and sigma against env steps, and below it
    how far along the demo the runs got (waypoint index) and, with ``--demo-starts``, the demo
    state the curriculum starts training episodes from, as a PNG.

    :param evaluations_csv: a run's ``evaluations.csv``.
    :param out_png: where to write the figure (atomically).
    :param title: figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_evaluations(evaluations_csv)
    steps = [r["timesteps"] for r in rows]
    fig, (ax, reach) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    ax.plot(steps, [r["success_demo"] for r in rows], marker="o", label="demo start/goal")
    ax.plot(steps, [r["success_sigma"] for r in rows], marker="s", label="current sigma")
    full = [r.get("success_full", math.nan) for r in rows]
    if any(math.isfinite(x) for x in full):
        ax.plot(steps, full, marker="^", color="black", label="full distribution")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    twin = ax.twinx()
    twin.plot(steps, [r["sigma"] for r in rows], color="gray", linestyle=":", label="sigma")
    twin.set_ylabel("sigma (knowledge expansion)")
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="upper left")
    ax.set_title(title)
    for key, label, style in (
        ("best_waypoint", "training: best so far", dict(color="gray", linestyle="--")),
        ("eval_best_waypoint", "evaluation: best", dict(marker="o")),
        ("eval_mean_best_waypoint", "evaluation: mean of episodes' best", dict(marker="s")),
    ):
        reach.plot(steps, [r.get(key, math.nan) for r in rows], label=label, **style)
    starts = [r.get("demo_start", math.nan) for r in rows]
    if any(math.isfinite(x) for x in starts):  # --demo-starts: where its training episodes start
        reach.plot(steps, starts, label="demo start of training episodes", color="green", drawstyle="steps-post")
    reach.set_xlabel("environment steps")
    reach.set_ylabel("waypoint box entered")
    reach.grid(alpha=0.3)
    reach.legend(loc="upper left", fontsize="small")
    fig.tight_layout()
    with atomic_path(out_png, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
