"""Where a policy works: its success rate on a grid over the two placement entries that vary most.

``wayex eval RUN --map`` evaluates the policy at every point of a grid spanning the valid range of
the task's two widest placement entries (the others at the demo's values), and saves the grid as
CSV and as a heat map with the demo's own placement marked. A placement the simulator rejects
(Meta-World refuses an object too close to its goal) is left blank.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wayex.errors import TaskError
from wayex.io import atomic_path, write_text_atomic
from wayex.tasks.base import TaskEnv
from wayex.training.evaluation import evaluate


@dataclass(frozen=True)
class SuccessMap:
    """Success rates on a grid over two placement entries.

    :param names: the two entries' names (x, then y).
    :param axes: the two entries' indices in the placement vector.
    :param x: the grid's values of the first entry (G,).
    :param y: the grid's values of the second entry (G,).
    :param success: success rate at (y[i], x[j]), shape (G, G); NaN where the placement was rejected.
    :param episodes: episodes per grid point.
    :param demo_placement: the demonstration's placement vector.
    """

    names: tuple[str, str]
    axes: tuple[int, int]
    x: np.ndarray
    y: np.ndarray
    success: np.ndarray
    episodes: int
    demo_placement: np.ndarray

    @property
    def mean_success(self) -> float:
        """The success rate over the grid's accepted placements (NaN if none)."""
        accepted = self.success[np.isfinite(self.success)]
        return float(accepted.mean()) if accepted.size else math.nan

    def to_csv(self) -> str:
        """One row per grid point: the two entries' values, the success rate (empty: rejected), episodes."""
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow([*self.names, "success_rate", "episodes"])
        for i, y in enumerate(self.y):
            for j, x in enumerate(self.x):
                value = self.success[i, j]
                writer.writerow([f"{x:.6g}", f"{y:.6g}", "" if not np.isfinite(value) else f"{value:.4g}", self.episodes])
        return buffer.getvalue()


def widest_axes(low: np.ndarray, high: np.ndarray) -> tuple[int, int]:
    """The indices of the two placement entries with the widest valid range, widest first.

    >>> widest_axes(np.array([0.0, 0.0, 0.0]), np.array([0.1, 0.3, 0.2]))
    (1, 2)

    :param low: the placement's lower bound.
    :param high: its upper bound.
    :raises ValueError: if fewer than two entries vary.
    """
    widths = np.asarray(high, dtype=np.float64) - np.asarray(low, dtype=np.float64)
    order = [int(i) for i in np.argsort(-widths, kind="stable") if widths[i] > 0]
    if len(order) < 2:
        raise ValueError(f"a success map needs two placement entries that vary; this task has {len(order)}")
    return order[0], order[1]


def success_map(
    model: Any, env: TaskEnv, *, demo_placement: np.ndarray, grid: int, episodes: int, seed: int, deterministic: bool,
) -> SuccessMap:
    """Evaluate ``model`` at each point of a ``grid`` x ``grid`` lattice over the two widest placement entries.

    :param model: anything with SB3's ``predict``.
    :param env: an unwrapped task env.
    :param demo_placement: the demonstration's placement; the entries not mapped keep its values.
    :param grid: points per axis (>= 2), spanning each entry's valid range end to end.
    :param episodes: episodes per point.
    :param seed: seed of the first episode (each point uses the same seeds: only the placement differs).
    :param deterministic: use the mean action.
    """
    if grid < 2 or episodes < 1:
        raise ValueError(f"--map-grid must be >= 2 and --episodes >= 1, got {grid} and {episodes}")
    low, high = env.placement_low, env.placement_high
    ax, ay = widest_axes(low, high)
    xs, ys = np.linspace(low[ax], high[ax], grid), np.linspace(low[ay], high[ay], grid)
    success = np.full((grid, grid), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            placement = np.asarray(demo_placement, dtype=np.float64).copy()
            placement[ax], placement[ay] = x, y
            try:
                result = evaluate(model, env, episodes=episodes, placement="demo", sigma=0.0,
                                  demo_placement=placement, deterministic=deterministic, seed=seed)
            except TaskError:  # the simulator refuses this placement (object on its goal, say)
                continue
            success[i, j] = result.success_rate
    names = (env.spec_.placement_names[ax], env.spec_.placement_names[ay])
    return SuccessMap(names=names, axes=(ax, ay), x=xs, y=ys, success=success, episodes=episodes,
                      demo_placement=np.asarray(demo_placement, dtype=np.float64))


def plot_success_map(result: SuccessMap, out_png: str | Path, *, title: str = "") -> None:
    """The map as a heat map (0 to 1, rejected placements blank), the demo's placement marked with a star.

    :param result: a :func:`success_map` output.
    :param out_png: where to write the figure (atomically).
    :param title: figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.6, 4.8))
    dx = (result.x[1] - result.x[0]) / 2
    dy = (result.y[1] - result.y[0]) / 2
    image = ax.imshow(np.ma.masked_invalid(result.success), origin="lower", vmin=0.0, vmax=1.0, cmap="viridis",
                      extent=(result.x[0] - dx, result.x[-1] + dx, result.y[0] - dy, result.y[-1] + dy), aspect="auto")
    demo = result.demo_placement
    ax.plot(demo[result.axes[0]], demo[result.axes[1]], marker="*", markersize=16, color="red",
            markeredgecolor="white", linestyle="none", label="demo's placement")
    ax.set_xlabel(result.names[0])
    ax.set_ylabel(result.names[1])
    ax.legend(loc="upper right", fontsize="small")
    fig.colorbar(image, ax=ax, label=f"success rate ({result.episodes} episodes per cell)")
    ax.set_title(title + ("\n" if title else "") + f"mean {result.mean_success:.2f} over the grid")
    fig.tight_layout()
    with atomic_path(out_png, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def write_success_map(result: SuccessMap, stem: Path, *, title: str = "") -> tuple[Path, Path]:
    """Write ``<stem>.csv`` and ``<stem>.png``, each atomically.

    :param result: a :func:`success_map` output.
    :param stem: the path without its suffix.
    :param title: the figure's title.
    :return: the CSV's and the PNG's paths.
    """
    csv_path, png_path = stem.with_suffix(".csv"), stem.with_suffix(".png")
    write_text_atomic(csv_path, result.to_csv())
    plot_success_map(result, png_path, title=title)
    return csv_path, png_path
