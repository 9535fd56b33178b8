"""Running a sweep: one cell at a time (whatever the engine), and the whole grid.

A cell's folder decides what happens to it: no folder, a fresh run; a finished run with the same
settings, nothing (skipped); an unfinished one, :func:`~wayex.training.run.resume_run` from its last
checkpoint; a run with other settings, a failure that says so (the sweep never overwrites a run).
A cell that fails is reported with its error and the others go on.
"""

from __future__ import annotations

import contextlib
import os
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from wayex.errors import ConfigError
from wayex.experiments.sweep import Cell, SweepSpec, check_tasks
from wayex.training.config import TrainConfig
from wayex.training.settings import flatten

Status = Literal["trained", "resumed", "skipped", "failed", "interrupted"]
Engine = Literal["local", "ray"]
COMPARED_IGNORES = frozenset({"out", "progress", "torch_threads", "device", "extra"})
"""Settings that may differ between a cell and the run already in its folder."""
LOG_DIR = "logs"


@dataclass(frozen=True)
class CellOutcome:
    """What running one cell did.

    :param name: the cell's folder name.
    :param status: ``trained`` (from step 0), ``resumed`` (from a checkpoint or a restart of an
        unfinished folder), ``skipped`` (already finished), ``failed`` or ``interrupted``.
    :param error: one line on what went wrong (``failed``, ``interrupted``), else None.
    :param timesteps: env steps of the run when the cell ended (None if it never started).
    :param final_success_demo: success at the demo's start/goal at the last evaluation.
    :param seconds: wall time spent on the cell by this sweep.
    """

    name: str
    status: Status
    error: str | None = None
    timesteps: int | None = None
    final_success_demo: float | None = None
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """Plain data (for Ray's result metrics and ``cells.json``)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CellOutcome:
        """Inverse of :meth:`as_dict` (extra keys, such as Ray's own metrics, are ignored).

        :param data: an :meth:`as_dict` output.
        """
        return cls(**{k: data.get(k) for k in ("name", "status", "error", "timesteps", "final_success_demo")},
                   seconds=float(data.get("seconds") or 0.0))


def config_differences(saved: TrainConfig, wanted: TrainConfig) -> list[str]:
    """The settings in which a run folder's config differs from a cell's, as ``key: saved -> wanted``.

    :param saved: the config in the folder.
    :param wanted: the cell's.
    """
    a, b = flatten(saved), flatten(wanted)
    return [f"{key}: {a.get(key)!r} -> {b.get(key)!r}" for key in sorted(set(a) | set(b))
            if key not in COMPARED_IGNORES and a.get(key) != b.get(key)]


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def finished_outcome(cell: Cell) -> CellOutcome | None:
    """The ``skipped`` outcome of a cell whose folder holds its finished run, else None (cheap: reads two files).

    :param cell: the cell.
    """
    from wayex.errors import RunFolderError
    from wayex.training.run import is_finished, read_config, read_summary

    folder = cell.run_dir
    if not (folder / "config.yaml").is_file():
        return None
    try:
        saved = read_config(folder)
    except RunFolderError:
        return None  # run_cell reports it
    if config_differences(saved, cell.config) or not is_finished(folder, saved):
        return None
    summary = read_summary(folder)
    return CellOutcome(name=cell.name, status="skipped", timesteps=int(summary["timesteps"]),
                       final_success_demo=float(summary["final_success_demo"]))


def run_cell(cell: Cell) -> CellOutcome:
    """Run, resume or skip one cell; never raises for a problem of the cell itself.

    Output of the run goes to ``<root>/logs/<cell>.log`` (with the traceback of a failure).

    :param cell: the cell.
    """
    from wayex.training.run import interrupt_requested, is_finished, read_config, read_summary, resume_run, train

    if interrupt_requested():  # Ctrl-C reached this worker before the cell began: do not begin it
        return CellOutcome(name=cell.name, status="interrupted", error="the sweep was interrupted")
    folder = cell.run_dir
    log = folder.parent / LOG_DIR / f"{cell.name}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    start = time.time()
    status: Status = "trained"
    with open(log, "a") as handle, contextlib.redirect_stdout(handle), contextlib.redirect_stderr(handle):
        print(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} cell {cell.name} (pid {os.getpid()})", flush=True)
        try:
            if (folder / "config.yaml").is_file():
                saved = read_config(folder)
                differences = config_differences(saved, cell.config)
                if differences:
                    raise ConfigError(
                        f"{folder} holds a run with other settings ({'; '.join(differences)}): "
                        "remove the folder or run the sweep with another --root"
                    )
                if is_finished(folder, saved):
                    skipped = finished_outcome(cell)
                    assert skipped is not None
                    return skipped
                status = "resumed"
                result = resume_run(folder, progress=False)
            else:
                result = train(cell.config)
            timesteps = int(read_summary(folder)["timesteps"])
            print(f"--- {status}: {timesteps} steps, final success {result.final_success_demo:.2f}", flush=True)
            return CellOutcome(name=cell.name, status=status, timesteps=timesteps,
                               final_success_demo=result.final_success_demo, seconds=round(time.time() - start, 1))
        except KeyboardInterrupt as error:
            return CellOutcome(name=cell.name, status="interrupted", error=_one_line(error) or "interrupted",
                               seconds=round(time.time() - start, 1))
        except Exception as error:  # noqa: BLE001 - a failed cell must not stop the sweep: it is reported
            traceback.print_exc()
            return CellOutcome(name=cell.name, status="failed", error=_one_line(error), seconds=round(time.time() - start, 1))


def default_root(spec: SweepSpec) -> Path:
    """Where a sweep's cells go unless ``--root`` says otherwise: ``runs/sweeps/<name>``."""
    return Path("runs") / "sweeps" / spec.name


def run_sweep(
    spec: SweepSpec,
    *,
    root: str | Path | None = None,
    engine: Engine = "local",
    workers: int = 1,
    address: str | None = None,
    smoke: bool = False,
    on_outcome: Callable[[CellOutcome], None] | None = None,
) -> list[CellOutcome]:
    """Run every cell of a sweep, then write the summary table.

    :param spec: the sweep.
    :param root: the folder of its cells (None: ``runs/sweeps/<name>``, with ``-smoke`` for a smoke run).
    :param engine: ``local`` (a process pool) or ``ray`` (Ray Tune).
    :param workers: cells run at once (local: processes; Ray: the CPUs of a local Ray; ignored with
        ``address``, where the cluster's CPUs decide).
    :param address: Ray: the address of an existing cluster (None: start a local Ray).
    :param smoke: run the sweep's ``smoke`` budget instead (a separate root).
    :param on_outcome: called with each :class:`CellOutcome` as it arrives (progress lines).
    :return: one outcome per cell, in the cells' order.
    :raises ConfigError: for unknown task ids or bad engine arguments, before any cell runs.
    """
    from wayex.experiments.summary import write_summary

    if smoke:
        spec = spec.smoked()
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if address is not None and engine != "ray":
        raise ConfigError("--address names a Ray cluster: use it with --engine ray")
    check_tasks(spec)
    folder = Path(root) if root is not None else default_root(spec)
    folder.mkdir(parents=True, exist_ok=True)
    if engine not in ("local", "ray"):
        raise ConfigError(f"--engine must be local or ray, got {engine!r}")
    cells = spec.cells(folder)
    done: dict[str, CellOutcome] = {}
    for cell in cells:  # finished cells are known here: no worker (nor Ray) is started for them
        outcome = finished_outcome(cell)
        if outcome is not None:
            done[cell.name] = outcome
            if on_outcome is not None:
                on_outcome(outcome)
    todo = [cell for cell in cells if cell.name not in done]

    def arrived(outcome: CellOutcome) -> None:
        done[outcome.name] = outcome  # kept as they come: after Ctrl-C the engine returns nothing
        if on_outcome is not None:
            on_outcome(outcome)

    try:
        if todo and engine == "local":
            from wayex.experiments.local import run_local

            done.update((o.name, o) for o in run_local(todo, workers=workers, on_outcome=arrived))
        elif todo:
            from wayex.experiments.ray_engine import run_ray

            done.update((o.name, o) for o in run_ray(todo, workers=workers, address=address, root=folder, on_outcome=arrived))
    finally:  # after Ctrl-C too: the table shows what is there
        outcomes = [done.get(cell.name) or CellOutcome(name=cell.name, status="interrupted", error="the sweep was interrupted")
                    for cell in cells]
        write_summary(folder, spec, cells, outcomes)
    return outcomes
