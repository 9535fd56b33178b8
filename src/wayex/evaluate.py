"""Evaluate a finished run folder at the demo's start/goal and on the task's full distribution."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from wayex.io import write_json_atomic
from wayex.tasks import get_task
from wayex.training.evaluation import evaluate
from wayex.training.run import BEST_FILE, CURRICULUM_FILE, load_run, run_rewarder


def evaluate_run(
    run_dir: str | Path, *, episodes: int = 20, seed: int = 12345, deterministic: bool = False, best: bool = False,
) -> dict[str, Any]:
    """Success rate of a trained policy from three placements; writes ``eval_<...>.json`` in the run folder.

    Placements: ``demo`` (the demonstration's start and goal, sigma 0), ``trained_sigma`` (the
    demo's placement with the noise knowledge expansion had reached: at the end of the run, or
    with ``best`` at the best evaluation, ``best.json``'s ``sigma``) and ``full_distribution`` (the
    task's own random start/goal distribution). Each reports, besides the success rate, how far
    along the demo its episodes got (``best_waypoint``, ``mean_best_waypoint``), measured with the
    run's own waypoint boxes.

    :param run_dir: a folder written by ``wayex train``.
    :param episodes: episodes per placement.
    :param seed: placement seed of the first episode.
    :param deterministic: use the mean action.
    :param best: evaluate the best policy the run's evaluations saw (``best_model.zip``), not the last.
    """
    import json

    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    folder = Path(run_dir)
    config, model, demo = load_run(folder, best=best)
    env = get_task(config.task).make_env(seed=seed)
    env.set_sigma_unit(config.expansion_sigma_unit)
    sigma = 0.0
    curriculum = folder / CURRICULUM_FILE
    best_record = folder / BEST_FILE
    if best and best_record.is_file():
        # the best policy was trained up to the sigma of its own evaluation, not to the run's last one
        sigma = float(json.loads(best_record.read_text())["sigma"])
    elif curriculum.is_file():
        sigma = float(json.loads(curriculum.read_text())["sigma"])
    common = dict(episodes=episodes, demo_placement=demo.placement, deterministic=deterministic, seed=seed,
                  rewarder=run_rewarder(folder, config, demo, best=best))
    placements = {
        "demo": evaluate(model, env, placement="demo", sigma=0.0, **common).as_dict(),
        "trained_sigma": {**evaluate(model, env, placement="demo", sigma=sigma, **common).as_dict(), "sigma": sigma},
        "full_distribution": evaluate(model, env, placement="uniform", sigma=0.0, **common).as_dict(),
    }
    env.close()
    path = folder / f"eval_seed{seed}_n{episodes}{'_det' if deterministic else ''}{'_best' if best else ''}.json"
    report = {"run_dir": str(folder), "task": config.task, "deterministic": deterministic, "best": best,
              "placements": placements}
    write_json_atomic(path, report)
    return {**report, "path": str(path)}
