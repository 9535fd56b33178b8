"""Experiments at scale: sweeps of tasks x methods x seeds (local pool or Ray Tune), their summary, figures and report."""

from wayex.experiments.runner import CellOutcome, run_cell, run_sweep
from wayex.experiments.sweep import EPOCH_STEPS, PAPER_TASKS, Cell, MethodEntry, SweepSpec, load_sweep, parse_sweep

__all__ = [
    "EPOCH_STEPS", "PAPER_TASKS", "Cell", "CellOutcome", "MethodEntry", "SweepSpec", "load_sweep", "parse_sweep",
    "run_cell", "run_sweep",
]
