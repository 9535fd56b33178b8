"""Results of many runs: finding run folders, and the sweep's summary tables.

``<root>/summary.csv`` has one row per cell and per evaluation (a cell that never evaluated has
one row with its status and error and empty numbers); ``<root>/cells.json`` one entry per cell
with what the last ``wayex sweep`` did to it. Both are written atomically.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wayex.experiments.sweep import EPOCH_STEPS, Cell, SweepSpec
from wayex.io import write_json_atomic, write_text_atomic
from wayex.training.callbacks import EVAL_COLUMNS

SUMMARY_FILE = "summary.csv"
CELLS_FILE = "cells.json"
SUMMARY_COLUMNS = ("sweep", "cell", "task", "method", "label", "seed", "status", "error", "epoch", *EVAL_COLUMNS)
_SKIP_DIRS = {"tb", "checkpoint", "checkpoint.old", "logs"}


@dataclass(frozen=True)
class RunRecord:
    """One run folder, as the figures and the report read it.

    :param folder: the run folder.
    :param task: its task id.
    :param method: its method name.
    :param label: how figures name its method: the sweep's label, else the run name's method tag.
    :param seed: its seed.
    :param rows: its evaluations (``evaluations.csv`` rows as floats).
    :param finished: whether it trained its whole budget.
    :param steps: its budget.
    """

    folder: Path
    task: str
    method: str
    label: str
    seed: int
    rows: list[dict[str, float]]
    finished: bool
    steps: int


def _run_folders(path: Path) -> list[Path]:
    if (path / "config.yaml").is_file():
        return [path]
    found: list[Path] = []
    if not path.is_dir():
        return found
    for child in sorted(path.iterdir()):
        if child.is_dir() and not child.name.startswith(".") and child.name not in _SKIP_DIRS:
            found.extend(_run_folders(child))
    return found


def collect_runs(path: str | Path) -> list[RunRecord]:
    """Every run folder at or below ``path`` that has evaluated at least once.

    :param path: a run folder, a sweep root, or any folder holding either.
    """
    from wayex.training.plots import read_evaluations
    from wayex.training.run import is_finished, read_config

    records = []
    for folder in _run_folders(Path(path)):
        if not (folder / "evaluations.csv").is_file():
            continue
        config = read_config(folder)
        rows = read_evaluations(folder / "evaluations.csv")
        if not rows:
            continue
        label = str(config.extra.get("label") or config.run_name.split("__")[1])
        _add_demo_progress(rows, folder)
        records.append(RunRecord(folder=folder, task=config.task, method=config.method, label=label, seed=config.seed,
                                 rows=rows, finished=is_finished(folder, config), steps=config.steps))
    return records


def _add_demo_progress(rows: list[dict[str, float]], folder: Path) -> None:
    """Add ``demo_progress`` to each row: the evaluation episodes' mean best waypoint as a fraction
    of the demo (0: its start, 1: its last state), so that seeds with demos of different lengths
    average; NaN where the row predates the column or the folder has no demo."""
    from wayex.demo import load_demos

    demo_file = folder / "demo.npz"
    last = load_demos(demo_file)[0].num_states - 1 if demo_file.is_file() else 0
    for row in rows:
        reached = row.get("eval_mean_best_waypoint", math.nan)
        row["demo_progress"] = max(reached, 0.0) / last if last > 0 and not math.isnan(reached) else math.nan


def _format(value: Any) -> Any:
    return "" if value is None else value


def write_summary(root: Path, spec: SweepSpec, cells: Sequence[Cell], outcomes: Sequence[Any]) -> Path:
    """Write ``summary.csv`` and ``cells.json`` of a sweep root.

    :param root: the sweep root.
    :param spec: the sweep.
    :param cells: its cells.
    :param outcomes: one :class:`~wayex.experiments.runner.CellOutcome` per cell, same order.
    :return: the path of ``summary.csv``.
    """
    from wayex.training.plots import read_evaluations

    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=SUMMARY_COLUMNS)
    writer.writeheader()
    entries = []
    for cell, outcome in zip(cells, outcomes, strict=True):
        common = {"sweep": spec.name, "cell": cell.name, "task": cell.task, "method": cell.config.method,
                  "label": cell.label, "seed": cell.seed, "status": outcome.status, "error": _format(outcome.error)}
        evaluations = cell.run_dir / "evaluations.csv"
        rows = read_evaluations(evaluations) if evaluations.is_file() else []
        for row in rows:
            # a run written before a column existed leaves it empty
            numbers = {key: (int(row[key]) if key in ("timesteps", "best_waypoint") else row.get(key, "")) for key in EVAL_COLUMNS}
            writer.writerow({**common, "epoch": row["timesteps"] / EPOCH_STEPS, **numbers})
        if not rows:
            writer.writerow({**common, "epoch": "", **{key: "" for key in EVAL_COLUMNS}})
        entries.append({**outcome.as_dict(), "task": cell.task, "label": cell.label, "seed": cell.seed,
                        "run_dir": str(cell.run_dir)})
    path = root / SUMMARY_FILE
    write_text_atomic(path, buffer.getvalue())
    write_json_atomic(root / CELLS_FILE, {"sweep": spec.name, "steps": spec.steps, "cells": entries})
    return path


def read_cells(root: str | Path) -> dict[str, Any] | None:
    """``cells.json`` of a sweep root (None where there is none).

    :param root: the sweep root.
    """
    path = Path(root) / CELLS_FILE
    return json.loads(path.read_text()) if path.is_file() else None
