"""The Ray engine: every cell is one Ray Tune trial of one CPU, on a local Ray or an existing cluster.

Ray is the optional extra ``wayex[ray]`` and is imported only here, only when asked for. On a
cluster every node needs wayex installed and the sweep root on a file system it shares with
the driver (the cells write their run folders there, as with the local engine).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from wayex.errors import ConfigError
from wayex.experiments.runner import CellOutcome, run_cell
from wayex.experiments.sweep import Cell

TUNE_FOLDER = ".ray_tune"
"""Ray Tune's own experiment state, inside the sweep root."""


def _import_ray() -> tuple[Any, Any]:
    try:
        import ray
        from ray import tune
    except ImportError:
        raise ConfigError("--engine ray needs Ray Tune: pip install 'wayex[ray]' (or use --engine local)") from None
    return ray, tune


def _trial(config: dict[str, Any], cells: list[Cell]) -> None:
    """One Tune trial: run the cell its config names and report its outcome as the trial's result."""
    from ray import tune

    outcome = run_cell(cells[config["cell"]])
    tune.report({key: value for key, value in outcome.as_dict().items() if value is not None})


def run_ray(
    cells: list[Cell],
    *,
    workers: int,
    address: str | None,
    root: Path,
    on_outcome: Callable[[CellOutcome], None] | None = None,
) -> list[CellOutcome]:
    """Run the cells as Ray Tune trials (``tune.Tuner`` over ``tune.with_resources``: one CPU each).

    :param cells: the cells to run.
    :param workers: the CPUs of the local Ray started when ``address`` is None (trials at once);
        with a cluster, its CPUs decide.
    :param address: an existing Ray cluster (``ray://host:10001``, ``auto``, ...); None starts a
        local Ray for this sweep and stops it afterwards. A Ray already initialised in this
        process is used as it is.
    :param root: the sweep root (Tune's state goes to ``root/.ray_tune``).
    :param on_outcome: called with each outcome once all trials ended.
    :return: one outcome per cell, in the order of ``cells``.
    """
    ray, tune = _import_ray()
    started = False
    if not ray.is_initialized():
        options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        if address is not None:
            ray.init(address=address, **options)
        else:
            ray.init(num_cpus=workers, **options)
        started = True
    try:
        trainable = tune.with_resources(tune.with_parameters(_trial, cells=cells), {"cpu": 1})
        tuner = tune.Tuner(
            trainable,
            param_space={"cell": tune.grid_search(list(range(len(cells))))},
            tune_config=tune.TuneConfig(num_samples=1, max_concurrent_trials=None if address else workers),
            run_config=tune.RunConfig(
                name=root.resolve().name,
                storage_path=str((root / TUNE_FOLDER).resolve()),
                failure_config=tune.FailureConfig(max_failures=0),
                verbose=0,
            ),
        )
        results = tuner.fit()
        outcomes: dict[str, CellOutcome] = {}
        for result in results:
            cell = cells[int(result.config["cell"])]
            if result.error is not None:  # the trial itself broke (its worker died): run_cell reports the rest
                outcome = CellOutcome(name=cell.name, status="failed", error=" ".join(f"Ray trial: {result.error}".split())[:500])
            elif result.metrics and "status" in result.metrics:
                outcome = CellOutcome.from_dict({**result.metrics, "name": cell.name})
            else:
                outcome = CellOutcome(name=cell.name, status="failed", error="the Ray trial reported no result")
            outcomes[cell.name] = outcome
    finally:
        if started:
            ray.shutdown()
    ordered = [outcomes.get(cell.name) or CellOutcome(name=cell.name, status="failed", error="no Ray trial ran") for cell in cells]
    if on_outcome is not None:
        for outcome in ordered:
            on_outcome(outcome)
    return ordered
