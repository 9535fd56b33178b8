"""Run -> learning: SB3's ``learn()`` under the run's signal handling, then the final files and the summary."""

from __future__ import annotations

import os
import shutil
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from wayex.io import atomic_path
from wayex.training.checkpoint import find_checkpoint, remove_checkpoints
from wayex.training.curricula import sigma_schedule

if TYPE_CHECKING:
    from wayex.training.assemble import Run
    from wayex.training.callbacks import EvaluationCallback


@dataclass(frozen=True)
class RunResult:
    """Where a run wrote its outputs, and its last evaluation."""

    run_dir: Path
    final_success_demo: float
    evaluations: list[dict[str, float]]
    resumed_from_step: int | None = None
    """The checkpoint's step count when the run was resumed (None: trained from step 0)."""
    already_finished: bool = False
    """True when :func:`~wayex.training.run.resume_run` found the run finished and trained nothing."""
    previous_dir: Path | None = None
    """Where :func:`~wayex.training.run.restart_run` moved the run's earlier files (None: nowhere)."""


_interrupt_requested = threading.Event()


def request_interrupt() -> None:
    """Note, process-wide, that this process was asked to stop (a sweep worker's Ctrl-C handler calls it).

    A run that starts after it stops at its first checkpoint point, and
    :func:`~wayex.experiments.runner.run_cell` starts no cell at all: a Ctrl-C that reaches a sweep
    worker between two runs, or before its run installs its own handler, is not lost.
    """
    _interrupt_requested.set()


def interrupt_requested() -> bool:
    """Whether :func:`request_interrupt` was called in this process."""
    return _interrupt_requested.is_set()


class CheckpointCallback(BaseCallback):
    """Writes resumable checkpoints, and stops training cleanly when asked to (Ctrl-C, SIGTERM).

    Checkpoints are written at the start of an SB3 rollout, the one point of the loop where the
    model, its replay buffer and its step count agree: every transition of the steps counted is
    stored and trained on. (SB3 calls ``on_step`` after the env step but before the transition is
    stored, so a checkpoint there would lose the step's transition.)

    :param save: writes one checkpoint of the run.
    :param every: env steps between checkpoints; None: after every evaluation of ``evaluation``;
        0: only when training is stopped.
    :param evaluation: the run's evaluation callback (for ``every=None``).
    """

    def __init__(self, *, save: Callable[[], None], every: int | None, evaluation: EvaluationCallback) -> None:
        super().__init__()
        self.save = save
        self.every = every
        self.evaluation = evaluation
        self.last_saved = -1
        self.stop_requested = False
        self.stopped_at: int | None = None

    def request_stop(self) -> None:
        """Save a checkpoint at the next consistent point, then end ``learn()`` (a signal handler calls it)."""
        self.stop_requested = True

    def _on_training_start(self) -> None:
        self.last_saved = self.num_timesteps  # a resumed run starts from a checkpoint of this step

    def _due(self) -> bool:
        if self.num_timesteps <= self.last_saved:
            return False
        if self.every is None:
            return self.evaluation.last_eval_step > self.last_saved
        return self.every > 0 and self.num_timesteps - self.last_saved >= self.every

    def _on_rollout_start(self) -> None:
        if self.stop_requested:
            if self.num_timesteps != self.last_saved:  # else the checkpoint of this step exists (or step 0: nothing to keep)
                self.save()
                self.last_saved = self.num_timesteps
            self.stopped_at = self.num_timesteps
            self.evaluation.final_evaluation = False  # the run resumes from here: its rows end at the checkpoint
        elif self._due():
            self.save()
            self.last_saved = self.num_timesteps

    def _on_step(self) -> bool:
        return self.stopped_at is None


class StopOnSignals:
    """The run's Ctrl-C and SIGTERM: while it learns, the first asks for a checkpoint and a clean
    stop and a second one aborts; once it writes its final files (:meth:`finishing`), every
    further one is noted and deferred, so that they are written whole.

    Signal handlers belong to the main thread: in another one (a Ray worker runs trials there)
    this does nothing.

    :param checkpointer: the run's checkpoint callback.
    """

    def __init__(self, checkpointer: CheckpointCallback) -> None:
        self.checkpointer = checkpointer
        self.signals = 0
        self._finishing = False
        self._told = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopOnSignals:
        if interrupt_requested():  # one that came before training is the first
            self.signals = 1
            self.checkpointer.request_stop()
        if threading.current_thread() is threading.main_thread():
            self._previous = {sig: signal.signal(sig, self._handle) for sig in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None) -> None:
        for sig, old in self._previous.items():
            signal.signal(sig, old)

    def finishing(self) -> None:
        """From here on the final files are written: signals are deferred, not acted on."""
        self._finishing = True

    def _handle(self, signum: int, frame: Any) -> None:
        if self._finishing:
            request_interrupt()  # a sweep worker then starts no further cell
            if not self._told:
                self._told = True
                # os.write, not print: a handler that prints while the main thread prints raises
                os.write(2, b"wayex: writing the run's final files first; the run ends once they are complete\n")
            return
        self.signals += 1
        if self.signals > 1:
            self._finishing = True  # the final saves follow: a third signal must not cut them short
            raise KeyboardInterrupt("interrupted twice: stopped without a new checkpoint")
        self.checkpointer.request_stop()


def steps_to_success(evaluations: list[dict[str, float]], level: float, key: str = "success_demo") -> int | None:
    """First evaluated step count at which ``key`` reached ``level`` (None: never).

    :param evaluations: ``evaluations.csv``'s rows.
    :param level: the success rate to reach.
    :param key: the column.
    """
    for row in evaluations:
        if row[key] >= level:
            return int(row["timesteps"])
    return None


def learn(run: Run) -> RunResult:
    """Train an assembled run to its budget (or until stopped), then write its final files and summary.

    :param run: the run, its folder written as :func:`~wayex.training.run.train` leaves it.
    :raises KeyboardInterrupt: after Ctrl-C (or SIGTERM), once a checkpoint is saved.
    """
    config, model, checkpointer = run.config, run.model, run.checkpointer
    aborted = False
    with StopOnSignals(checkpointer) as signals:
        try:
            model.learn(
                total_timesteps=config.steps - model.num_timesteps, callback=CallbackList(run.callbacks()),
                tb_log_name="run", reset_num_timesteps=run.checkpoint is None, progress_bar=False,
            )
        except KeyboardInterrupt:
            aborted = True  # a second interrupt: keep the last complete checkpoint, save what was learned below
        finally:
            signals.finishing()
        summary = _finish(run, interrupted=aborted or checkpointer.stopped_at is not None)
    if summary["interrupted"]:
        raise KeyboardInterrupt(
            f"training interrupted at step {summary['timesteps']}; resume with `wayex train --resume {run.folder.path}`"
        )
    return RunResult(
        run_dir=run.folder.path, final_success_demo=summary["final_success_demo"], evaluations=run.evaluation.rows,
        resumed_from_step=summary["resumed_from_step"],
    )


def _finish(run: Run, *, interrupted: bool) -> dict[str, Any]:
    """The final files of an attempt: the latest state, a kept checkpoint, ``summary.json``."""
    config, checkpointer, folder = run.config, run.checkpointer, run.folder.path
    stopped = find_checkpoint(folder, checksums=False) if checkpointer.stopped_at is not None else None
    if stopped is not None and stopped.timesteps == checkpointer.stopped_at:
        # the checkpoint of the stop is the consistent state: make the run folder's files agree with
        # it (the env took one more step after it, which may have moved the rewarder and sigma)
        for name in run.folder_files:
            if stopped.has(name):  # the run folder's names are the checkpoint's
                with atomic_path(folder / name, suffix=Path(name).suffix) as tmp:
                    shutil.copyfile(stopped.path / name, tmp)
    else:  # finished, or stopped before its first step (nothing to checkpoint)
        run.save_latest()
    timesteps = checkpointer.stopped_at if checkpointer.stopped_at is not None else int(run.model.num_timesteps)
    evaluations = run.evaluation.rows
    last = evaluations[-1] if evaluations else {}  # none: interrupted twice during the first evaluation
    schedule = sigma_schedule(run.curricula)
    summary = {
        "interrupted": interrupted,
        "run_name": config.run_name,
        "timesteps": timesteps,
        "final_success_demo": last.get("success_demo"),
        "final_success_sigma": last.get("success_sigma"),
        "steps_to_80pct_demo": steps_to_success(evaluations, 0.8),
        "final_sigma": schedule.sigma if schedule else 0.0,
        "best_waypoint": run.evaluation.best_waypoint,
        "best_evaluation": run.evaluation.best_row,
        "final_eval_best_waypoint": last.get("eval_best_waypoint"),
        "final_eval_mean_best_waypoint": last.get("eval_mean_best_waypoint"),
        "num_waypoints": run.demo.num_states,
        "wall_time_s": last.get("wall_time"),
        "resumed_from_step": run.checkpoint.timesteps if run.checkpoint is not None else None,
    }
    if not interrupted and config.run.keep_checkpoint:
        # after learn() the model, its buffer and its step count agree, as at a rollout's start;
        # written before the summary, so a run killed in between resumes from it and only finishes
        run.save_checkpoint()
    run.folder.write_summary(summary)
    if not interrupted and not config.run.keep_checkpoint:
        remove_checkpoints(folder)  # it holds the replay buffer; only --keep-checkpoint lets a finished run go on
    return summary
