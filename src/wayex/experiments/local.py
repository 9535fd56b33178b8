"""The local engine: a pool of worker processes on this machine, one cell and one torch thread each."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from wayex.experiments.runner import CellOutcome, run_cell
from wayex.experiments.sweep import Cell

THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
MAX_WORKER_DEATHS = 2
"""A cell whose worker process dies this many times fails (a pool that breaks takes every running cell with it)."""


def _init_worker() -> None:
    # before torch is imported in this process: one intra-op thread per cell, so that N workers use N cores
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    import torch

    torch.set_num_threads(1)


def run_local(
    cells: list[Cell], *, workers: int, on_outcome: Callable[[CellOutcome], None] | None = None,
) -> list[CellOutcome]:
    """Run the cells in a process pool (spawned processes: no simulator or torch state is forked).

    A worker that dies (a simulator crash, the OOM killer) breaks the pool: the cells not finished
    run again in a new one (resuming from their checkpoints), and a cell fails once its worker has
    died :data:`MAX_WORKER_DEATHS` times. Ctrl-C reaches the workers too: each running cell saves a
    checkpoint and ends ``interrupted``, the cells not started are reported ``interrupted`` and
    the interrupt is raised again once the pool is down.

    :param cells: the cells to run.
    :param workers: processes at once.
    :param on_outcome: called with each outcome as it arrives.
    :return: one outcome per cell, in the order of ``cells``.
    """
    outcomes: dict[str, CellOutcome] = {}
    broken: dict[str, int] = {}
    pending = list(cells)
    context = multiprocessing.get_context("spawn")

    def record(outcome: CellOutcome) -> None:
        outcomes[outcome.name] = outcome
        if on_outcome is not None:
            on_outcome(outcome)

    while pending:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=context, initializer=_init_worker)
        futures: dict[Future[CellOutcome], Cell] = {pool.submit(run_cell, cell): cell for cell in pending}
        pending = []
        try:
            remaining = set(futures)
            while remaining:
                done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                for future in done:
                    cell = futures[future]
                    try:
                        record(future.result())
                    except BrokenProcessPool:
                        # which cell took the pool down is unknown: every unfinished one goes again (resuming
                        # from its checkpoint) in a new pool, and fails once its worker has died twice
                        broken[cell.name] = broken.get(cell.name, 0) + 1
                        if broken[cell.name] >= MAX_WORKER_DEATHS:
                            record(CellOutcome(name=cell.name, status="failed",
                                               error=f"its worker process died {broken[cell.name]} times (see its log)"))
                        else:
                            pending.append(cell)
        except KeyboardInterrupt:
            pool.shutdown(wait=True, cancel_futures=True)  # running cells stop at their next checkpoint
            for future, cell in futures.items():
                if cell.name in outcomes:
                    continue
                if future.done() and not future.cancelled() and future.exception() is None:
                    record(future.result())
                else:
                    record(CellOutcome(name=cell.name, status="interrupted", error="the sweep was interrupted"))
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return [outcomes[cell.name] for cell in cells]
