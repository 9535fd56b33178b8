"""The local engine: one spawned process per cell on this machine, ``workers`` at once, one torch thread each."""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from wayex.experiments.runner import CellOutcome, run_cell
from wayex.experiments.sweep import Cell

THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
MAX_WORKER_DEATHS = 2
"""A cell whose own process dies this many times (a simulator crash, the OOM killer) fails."""


@contextlib.contextmanager
def one_thread_per_process() -> Iterator[None]:
    """Set :data:`THREAD_VARIABLES` to 1 in this process's environment while the block runs.

    A spawned process inherits the environment it was started with, so its OpenMP and BLAS read
    the variables when it imports torch: set in the process itself they would come too late (the
    target's module, and torch with it, is imported before any of its code runs).
    """
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    os.environ.update({name: "1" for name in THREAD_VARIABLES})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _on_interrupt(signum: int, frame: Any) -> None:
    from wayex.training.run import request_interrupt

    request_interrupt()


PR_SET_PDEATHSIG = 1
"""prctl(2)'s option: the signal this process gets when the thread that started it ends."""


def _die_with_parent(parent: int) -> None:
    """Have the kernel send this process SIGTERM when the sweep's process ends (Linux only).

    A cell's process outliving its sweep (killed with SIGKILL, or crashed) would go on training
    and hold its run folder's lock, so the sweep run again would find its cells in use. SIGTERM
    is a Ctrl-C to the run: it checkpoints and ends, and a new sweep resumes it.

    :param parent: the pid of the sweep's process, which started this one.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):
            return  # no prctl: the process is only stopped by the sweep's own Ctrl-C
    if os.getppid() != parent:  # the sweep ended before prctl: nobody is left to send it
        os.kill(os.getpid(), signal.SIGTERM)


def _init_worker(parent: int) -> None:
    """In a cell's process, first thing: one torch thread, Ctrl-C and SIGTERM noted rather than
    raised, and SIGTERM when the sweep's process ends.

    The process starts with SIGINT blocked (see :func:`_started`); a Ctrl-C that came while it was
    starting is delivered here, once the handler is in place. The run then stops at its first
    checkpoint point (:func:`~wayex.training.run.request_interrupt`), or no run starts at all.

    :param parent: the pid of the sweep's process.
    """
    import torch

    torch.set_num_threads(1)
    signal.signal(signal.SIGINT, _on_interrupt)
    signal.signal(signal.SIGTERM, _on_interrupt)
    _die_with_parent(parent)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _cell_main(cell: Cell, sender: Connection, runner: Callable[[Cell], CellOutcome], parent: int) -> None:
    """A cell's process: run it and send its outcome back (a crash sends nothing)."""
    _init_worker(parent)
    outcome = runner(cell)
    try:
        sender.send(outcome)
        sender.close()
    except OSError:  # the sweep's process is gone (the run stopped on its SIGTERM): nobody to tell
        pass


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread while the block runs (it is delivered afterwards, not lost)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


@dataclass
class _Running:
    cell: Cell
    process: Any
    receiver: Connection


def _started(context: Any, cell: Cell, runner: Callable[[Cell], CellOutcome]) -> _Running:
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=_cell_main, args=(cell, sender, runner, os.getpid()), name=f"wayex-cell-{cell.name}")
    # the child inherits the blocked signal: a Ctrl-C during its start waits for _init_worker's handler
    with _sigint_blocked():
        process.start()
    sender.close()
    return _Running(cell=cell, process=process, receiver=receiver)


def _received(receiver: Connection) -> CellOutcome | None:
    """The outcome a cell's ended process sent, or None where it died first (the pipe is then closed empty)."""
    try:
        return receiver.recv() if receiver.poll() else None
    except EOFError:
        return None
    finally:
        receiver.close()


def run_local(
    cells: list[Cell],
    *,
    workers: int,
    on_outcome: Callable[[CellOutcome], None] | None = None,
    runner: Callable[[Cell], CellOutcome] = run_cell,
) -> list[CellOutcome]:
    """Run the cells, each in a process of its own (spawned: no simulator or torch state is forked).

    At most ``workers`` cells run at once. A process that dies without an outcome (a simulator
    crash, the OOM killer) costs only its own cell: the cell runs again in a new process (resuming
    from its checkpoint) and fails once its process has died :data:`MAX_WORKER_DEATHS` times.
    Ctrl-C reaches the cells' processes too: each running cell saves a checkpoint and ends
    ``interrupted``, no cell is started any more, the cells not started are reported
    ``interrupted`` and the interrupt is raised again once every process has ended. A second
    Ctrl-C aborts at once (the cells keep their last complete checkpoints).

    :param cells: the cells to run.
    :param workers: processes at once.
    :param on_outcome: called with each outcome as it arrives.
    :param runner: what runs one cell in its process (a module-level function: it is pickled).
    :return: one outcome per cell, in the order of ``cells``.
    """
    outcomes: dict[str, CellOutcome] = {}
    deaths: dict[str, int] = {}
    queue = deque(cells)
    running: dict[Any, _Running] = {}
    context = multiprocessing.get_context("spawn")
    interrupts = 0

    def record(outcome: CellOutcome) -> None:
        outcomes[outcome.name] = outcome
        if on_outcome is not None:
            on_outcome(outcome)

    def on_interrupt(signum: int, frame: Any) -> None:
        nonlocal interrupts
        interrupts += 1
        if interrupts > 1:
            raise KeyboardInterrupt("the sweep was interrupted twice")

    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, on_interrupt) if in_main else None
    try:
        with one_thread_per_process():
            while running or (queue and not interrupts):
                while queue and len(running) < workers and not interrupts:
                    started = _started(context, queue.popleft(), runner)
                    running[started.process.sentinel] = started
                for sentinel in wait(list(running)):
                    ended = running.pop(sentinel)
                    ended.process.join()
                    outcome = _received(ended.receiver)
                    name = ended.cell.name
                    if outcome is not None:
                        record(outcome)
                    elif interrupts:
                        record(CellOutcome(name=name, status="interrupted", error="the sweep was interrupted"))
                    else:
                        deaths[name] = deaths.get(name, 0) + 1
                        if deaths[name] >= MAX_WORKER_DEATHS:
                            record(CellOutcome(name=name, status="failed", error=(
                                f"its process died {deaths[name]} times, last with exit code "
                                f"{ended.process.exitcode} (see its log)")))
                        else:
                            queue.appendleft(ended.cell)  # next: it resumes from its checkpoint
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if interrupts:
        for cell in queue:
            record(CellOutcome(name=cell.name, status="interrupted", error="the sweep was interrupted"))
        raise KeyboardInterrupt("the sweep was interrupted")
    return [outcomes[cell.name] for cell in cells]
