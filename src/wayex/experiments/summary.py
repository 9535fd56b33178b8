"""Results of many runs: finding run folders, and the sweep's summary tables.

``<root>/summary.csv`` has one row per cell and per evaluation (a cell that never evaluated has
one row with its status and error and empty numbers); ``<root>/cells.json`` one entry per cell
with what the last ``wayex sweep`` did to it. Both are written atomically.

The figures and the report read a sweep from its run folders where they are there, and from
``summary.csv`` for the cells whose folders are not (a sweep's results kept without its runs).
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

from wayex.errors import WayexError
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
    """Run folders at or below ``path``: those with a ``config.yaml`` or an ``evaluations.csv``."""
    if (path / "config.yaml").is_file() or (path / "evaluations.csv").is_file():
        return [path]
    found: list[Path] = []
    if not path.is_dir():
        return found
    for child in sorted(path.iterdir()):
        if child.is_dir() and not child.name.startswith(".") and child.name not in _SKIP_DIRS:
            found.extend(_run_folders(child))
    return found


def _sweep_roots(path: Path) -> list[Path]:
    """Folders at or below ``path`` with a ``summary.csv``, not inside a run folder."""
    if not path.is_dir() or (path / "config.yaml").is_file() or (path / "evaluations.csv").is_file():
        return []
    found = [path] if (path / SUMMARY_FILE).is_file() else []
    for child in sorted(path.iterdir()):
        if child.is_dir() and not child.name.startswith(".") and child.name not in _SKIP_DIRS:
            found.extend(_sweep_roots(child))
    return found


def collect_runs(path: str | Path) -> list[RunRecord]:
    """Every run at or below ``path`` that has evaluated at least once.

    A run is a run folder (its ``config.yaml`` and ``evaluations.csv``; a folder with only
    ``evaluations.csv`` and a ``summary.json`` is read by its run name), or a cell of a sweep's
    ``summary.csv`` whose run folder is not in the sweep root.

    :param path: a run folder, a sweep root, or any folder holding either.
    :raises WayexError: if a folder has ``evaluations.csv`` but nothing that says whose run it is,
        or a ``summary.csv`` that is not a sweep's.
    """
    from wayex.training.plots import read_evaluations
    from wayex.training.run import is_finished, read_config

    records = []
    for folder in _run_folders(Path(path)):
        if not (folder / "evaluations.csv").is_file():
            continue
        rows = read_evaluations(folder / "evaluations.csv")
        if not rows:
            continue
        if (folder / "config.yaml").is_file():
            config = read_config(folder)
            label = str(config.extra.get("label") or config.run_name.split("__")[1])
            record = RunRecord(folder=folder, task=config.task, method=config.method, label=label, seed=config.seed,
                               rows=rows, finished=is_finished(folder, config), steps=config.steps)
        else:
            record = _record_from_run_name(folder, rows)
        _add_demo_progress(record.rows, folder)
        records.append(record)
    for root in _sweep_roots(Path(path)):
        records.extend(summary_runs(root))
    return records


def _method_of_tag(tag: str) -> str | None:
    """The method of a run name's method tag (``wayex-bound-td3``: wayex, ``awac-d100``: awac)."""
    from wayex.methods import METHODS

    if tag.startswith("wayex-"):
        return "wayex"
    # longest first: awac-mcac-d100 is awac-mcac's, not awac's
    for name in sorted(METHODS, key=len, reverse=True):
        if tag == name or tag.startswith(name + "-"):
            return name
    return None


def _record_from_run_name(folder: Path, rows: list[dict[str, float]]) -> RunRecord:
    """A run folder kept without its ``config.yaml``: task, method and seed from the run name in its
    ``summary.json`` (``<task>__<method tag>__s<seed>``)."""
    summary_path = folder / "summary.json"
    summary: dict[str, Any] = {}
    if summary_path.is_file():
        try:
            summary = json.loads(summary_path.read_text())
        except ValueError:
            summary = {}
    name = str(summary.get("run_name") or "")
    parts = name.split("__")
    method = _method_of_tag(parts[1]) if len(parts) == 3 else None
    if method is None or not parts[2].startswith("s") or not parts[2][1:].isdigit():
        raise WayexError(
            f"{str(folder)!r} has evaluations.csv but no config.yaml, and no summary.json with a run name "
            f"<task>__<method tag>__s<seed> (found {name or 'none'!r}): its task, method and seed are unknown; "
            "put its config.yaml back, or move the folder out of the one you plot"
        )
    finished = summary.get("interrupted") is False
    steps = int(summary.get("timesteps") or rows[-1]["timesteps"])
    return RunRecord(folder=folder, task=parts[0], method=method, label=parts[1], seed=int(parts[2][1:]), rows=rows,
                     finished=finished, steps=steps)


_SUMMARY_TEXT = ("sweep", "cell", "task", "method", "label", "seed", "status", "error")
_FINISHED = ("trained", "resumed", "skipped")
"""The cell statuses of a run that trained its whole budget."""


def summary_runs(root: str | Path) -> list[RunRecord]:
    """The cells of a sweep's ``summary.csv`` that have evaluated and whose run folders are not in
    ``root`` (a folder there, even one without evaluations, is newer than the table).

    :param root: the sweep root.
    :raises WayexError: if ``summary.csv`` lacks the columns a sweep writes.
    """
    path = Path(root) / SUMMARY_FILE
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        missing = [c for c in (*_SUMMARY_TEXT, "timesteps") if c not in (reader.fieldnames or [])]
        if missing:
            raise WayexError(f"{str(path)!r} is not a sweep's summary.csv: it lacks the column(s) {', '.join(missing)}; "
                             "plot the sweep root that `wayex sweep` wrote it to, or move the file away")
        table = list(reader)
    cells = read_cells(root)
    budget = int(cells["steps"]) if cells and cells.get("steps") is not None else None
    by_cell: dict[str, list[dict[str, str]]] = {}
    for entry in table:
        by_cell.setdefault(entry["cell"], []).append(entry)
    records = []
    for cell, entries in by_cell.items():
        if (Path(root) / cell).exists():
            continue
        rows = [{k: float(v) if v not in ("", None) else math.nan for k, v in entry.items() if k not in _SUMMARY_TEXT}
                for entry in entries if entry["timesteps"] not in ("", None)]
        if not rows:
            continue  # a cell that failed before its first evaluation
        first = entries[0]
        _add_demo_progress(rows, Path(root) / cell)
        records.append(RunRecord(folder=Path(root) / cell, task=first["task"], method=first["method"],
                                 label=first["label"], seed=int(first["seed"]), rows=rows,
                                 finished=entries[-1]["status"] in _FINISHED,
                                 steps=budget if budget is not None else int(rows[-1]["timesteps"])))
    return records


def sweep_name(root: str | Path) -> str | None:
    """A sweep root's name, from ``cells.json`` or else ``summary.csv`` (None where neither is there).

    :param root: the sweep root.
    """
    cells = read_cells(root)
    if cells:
        return str(cells["sweep"])
    path = Path(root) / SUMMARY_FILE
    if path.is_file():
        with open(path, newline="") as handle:
            first = next(csv.DictReader(handle), None)
        if first and first.get("sweep"):
            return str(first["sweep"])
    return None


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
