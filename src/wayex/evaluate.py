"""Evaluate a run folder at the demo's start/goal and on the task's full distribution (an unfinished one with a warning)."""

from __future__ import annotations

import contextlib
import json
import math
import pickle
import sys
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from wayex.demo import load_demos
from wayex.errors import ConfigError, RunFileError, WayexError
from wayex.io import write_json_atomic
from wayex.tasks import get_task
from wayex.training.config import TrainConfig
from wayex.training.config_file import read_config
from wayex.training.evaluation import evaluate
from wayex.training.folder import trained_steps
from wayex.training.run import (
    BEST_FILE, BEST_MODEL_FILE, BEST_REWARDER_FILE, CONFIG_FILE, CURRICULUM_FILE, DEMO_FILE, EVALUATIONS_FILE, MODEL_FILE,
    REWARDER_FILE, is_finished, load_run, run_rewarder,
)

_AGAIN = "train the run again (`wayex train`), or copy the run folder again from where it came from"
_LOAD_ERRORS: tuple[type[BaseException], ...] = (
    AssertionError, AttributeError, KeyError, IndexError, RuntimeError, TypeError, ValueError, EOFError, OSError,
    zipfile.BadZipFile, zlib.error, pickle.UnpicklingError,
)
"""What SB3, torch and numpy raise on a file they cannot load (SB3 asserts on a model.zip without
its data, torch raises RuntimeError on a network of another shape)."""


def _one_line(error: BaseException) -> str:
    """An exception as one line of a message: its type, and its text with newlines folded."""
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _policy_module(model_class: type, goal_conditioned: bool) -> str | None:
    """The module of the SB3 policy class a model class builds (None: unknown)."""
    aliases = getattr(model_class, "policy_aliases", {})
    policy = aliases.get("MultiInputPolicy" if goal_conditioned else "MlpPolicy")
    return None if policy is None else str(policy.__module__)


def _algos_of(module: str, method_name: str) -> list[str]:
    """The ``--algo`` values whose models have a policy of ``module`` under a method."""
    from wayex.methods import ALGORITHMS, get_method, model_class

    method = get_method(method_name)
    found = []
    for algo in ALGORITHMS:
        try:
            if _policy_module(model_class(method, algo), method.goal_conditioned) == module:
                found.append(algo)
        except ConfigError:  # an algorithm the method is not defined on
            continue
    return found


def check_model_file(path: Path, config: TrainConfig) -> None:
    """Refuse a model file that is damaged, or that holds another algorithm than ``config`` says.

    SB3 answers a truncated model.zip with a bare ``AssertionError`` or ``BadZipFile``, and a
    model of another algorithm with an ``AttributeError`` from deep inside torch: this says which
    file is at fault instead.

    :param path: the run's ``model.zip`` or ``best_model.zip``.
    :param config: the run's config (its ``method`` and ``algo`` pick the class that loads it).
    :raises RunFileError: naming the file and what to do.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            broken = archive.testzip()  # reads every member: a cut or overwritten one fails its CRC
            data = json.loads(archive.read("data")) if "data" in names and broken is None else None
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError) as error:
        raise RunFileError(f"{str(path)!r} is damaged or truncated, or no SB3 model ({_one_line(error)}); {_AGAIN}") from None
    if broken is not None or not {"data", "policy.pth"} <= names or not isinstance(data, dict):
        what = f"its part {broken!r} fails its checksum" if broken is not None else "it lacks the data and policy.pth of an SB3 model"
        raise RunFileError(f"{str(path)!r} is damaged or truncated, or no SB3 model ({what}); {_AGAIN}")
    from wayex.methods import get_method, training_class

    method = get_method(config.method)
    saved = data.get("policy_class")
    saved_module = saved.get("__module__") if isinstance(saved, dict) else None
    expected = _policy_module(training_class(method, config), method.goal_conditioned)
    if isinstance(saved_module, str) and expected is not None and saved_module != expected:
        trained = _algos_of(saved_module, config.method)
        what = f"--algo {' or '.join(trained)}" if trained else f"a {saved_module} policy"
        raise RunFileError(
            f"{str(path)!r} holds a model of {what}, but {CONFIG_FILE} says method {config.method!r} with algo "
            f"{config.agent.algo!r}: {CONFIG_FILE} was changed after training; put back the algo (and method) it was trained with"
        )


def _shapes(space: Any) -> Any:
    """An observation space's shape, per key for a dict space (what a policy's input layer depends on)."""
    spaces = getattr(space, "spaces", None)
    if isinstance(spaces, dict):
        return {key: _shapes(value) for key, value in spaces.items()}
    return getattr(space, "shape", None)


def check_observations(model: Any, model_file: Path, config: TrainConfig, rewarder: Any, env: Any) -> None:
    """Refuse a model whose observations are not the ones the run's config gives it.

    A config.yaml edited in a setting of the observation view (``observe_waypoints``) loads, and
    then fails at the first step with SB3's message about an observation shape, which names no file.

    :param model: what :func:`~wayex.training.run.load_run` returned (an SB3 model, or a policy around one).
    :param model_file: the file it came from, for the message.
    :param config: the run's config.
    :param rewarder: the run's waypoint rewarder.
    :param env: a task env of the run's task.
    :raises RunFileError: naming the file and the setting.
    """
    from wayex.methods import get_method, wrap_env

    inner = getattr(model, "model", model)
    trained = _shapes(getattr(inner, "observation_space", None))
    method = get_method(config.method)
    view = wrap_env(method, env, get_task(config.task).spec, rewarder, observe_waypoints=config.reward.observe_waypoints)
    given = _shapes(view.observation_space)
    if trained is not None and trained != given:
        raise RunFileError(
            f"{str(model_file)!r} takes observations of shape {trained}, and {config.task!r} with the settings of "
            f"{CONFIG_FILE} (method {config.method!r}, observe_waypoints {str(config.reward.observe_waypoints).lower()}) "
            f"gives {given}: {CONFIG_FILE} was changed after training, or the task since; put back its settings, or {_AGAIN}"
        )


def check_rewarder_state(folder: Path, config: TrainConfig, *, best: bool) -> None:
    """Refuse a rewarder state that does not fit the run's demonstration, naming the state file.

    :func:`~wayex.training.run.load_run` restores it (for a policy that observes its waypoint
    scores) before it says which file a failure came from. A demo.npz that does not fit the task is
    left to :func:`~wayex.training.run.load_run`, whose message says what changed.

    :param folder: the run folder.
    :param config: its config.
    :param best: check the best policy's thresholds (``best_rewarder_state.npz``).
    :raises RunFileError: naming the state file.
    """
    state_file = folder / (BEST_REWARDER_FILE if best else REWARDER_FILE)
    if not state_file.is_file() or not (folder / DEMO_FILE).is_file():
        return
    check_state_file(state_file)
    try:
        demo = load_demos(folder / DEMO_FILE, task_id=config.task, feature_names=get_task(config.task).spec.feature_names)[0]
    except WayexError:
        return
    try:
        run_rewarder(folder, config, demo, best=best)
    except WayexError:
        raise
    except _LOAD_ERRORS as error:
        raise RunFileError(
            f"{str(state_file)!r} does not fit the run's {DEMO_FILE} and {CONFIG_FILE} ({_one_line(error)}); {_AGAIN}"
        ) from None


def check_state_file(path: Path) -> None:
    """Refuse a rewarder state (.npz) that numpy cannot read whole.

    :param path: the run's ``rewarder_state.npz`` or ``best_rewarder_state.npz``.
    :raises RunFileError: naming the file and what to do.
    """
    try:
        with open(path, "rb") as handle:  # ours, so that it is closed even where np.load fails
            loaded = np.load(handle, allow_pickle=False)
            if not isinstance(loaded, np.lib.npyio.NpzFile):
                raise ValueError("a single array, not an .npz archive of the rewarder's arrays")
            with loaded as state:
                for key in state.files:
                    state[key]
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError) as error:
        raise RunFileError(
            f"{str(path)!r} is damaged or truncated ({_one_line(error)}): it holds the waypoint thresholds the "
            f"policy acted with; {_AGAIN}"
        ) from None


def read_sigma(path: Path, *, fix: str) -> float:
    """The ``sigma`` a JSON file of a run folder records (``curriculum_state.json``, ``best.json``).

    :param path: the file.
    :param fix: what to do if it is damaged, for the message.
    :raises RunFileError: if it is not JSON, or holds no finite sigma >= 0.
    """
    try:
        record = json.loads(path.read_text())
    except (ValueError, OSError) as error:
        raise RunFileError(f"{str(path)!r} is damaged: it is not JSON ({_one_line(error)}); {fix}") from None
    sigma = record.get("sigma") if isinstance(record, dict) else None
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not math.isfinite(sigma) or sigma < 0:
        raise RunFileError(f"{str(path)!r} is damaged: its sigma must be a number >= 0, got {sigma!r}; {fix}")
    return float(sigma)


def warn_if_unfinished(folder: Path, config: TrainConfig) -> bool:
    """Whether a run folder's run finished; where not, a one-line warning on stderr says how far it got.

    A run still training, or interrupted, is evaluated all the same (its policy so far), but its
    numbers are not those of the run's budget.

    :param folder: the run folder.
    :param config: its config.
    """
    finished = is_finished(folder, config)
    if not finished:
        print(f"wayex: warning: {str(folder)!r} has not finished: step {trained_steps(folder)} of {config.steps} "
              f"(still training, or interrupted: `wayex train --resume {folder}` goes on); evaluating its policy so far",
              file=sys.stderr, flush=True)
    return finished


def _checked_run(folder: Path, *, best: bool) -> tuple[TrainConfig, Any, Any, Any, float, Path]:
    """Check every file of a run folder, then load it: config, model, demo, rewarder, trained sigma, model file.

    :param folder: a folder written by ``wayex train``.
    :param best: load the best policy (``best_model.zip``) and its sigma (``best.json``).
    """
    model_file = folder / (BEST_MODEL_FILE if best else MODEL_FILE)
    if (folder / CONFIG_FILE).is_file():  # a missing file is load_run's to report, as a folder that is no run
        config = read_config(folder / CONFIG_FILE)
        if model_file.is_file():
            check_model_file(model_file, config)
        check_rewarder_state(folder, config, best=best)
    sigma = 0.0
    curriculum = folder / CURRICULUM_FILE
    best_record = folder / BEST_FILE
    if best and best_record.is_file():
        # the best policy was trained up to the sigma of its own evaluation, not to the run's last one
        sigma = read_sigma(best_record, fix=f"evaluate the last policy (no --best), or {_AGAIN}")
    elif curriculum.is_file():
        sigma = read_sigma(curriculum, fix=f"it holds the sigma knowledge expansion reached; {_AGAIN}")
    try:
        config, model, demo = load_run(folder, best=best)
    except WayexError:
        raise
    except _LOAD_ERRORS as error:
        raise RunFileError(
            f"{str(model_file)!r} cannot be loaded with the settings of {str(folder / CONFIG_FILE)!r} "
            f"({_one_line(error)}): one of them was damaged or changed after training; put back {CONFIG_FILE}'s "
            f"settings, or {_AGAIN}"
        ) from None
    rewarder = run_rewarder(folder, config, demo, best=best)
    return config, model, demo, rewarder, sigma, model_file


@contextlib.contextmanager
def opened_run(folder: Path, *, best: bool, seed: int) -> Iterator[tuple[TrainConfig, Any, Any, Any, float, bool, Any]]:
    """A checked run folder loaded, with a task env to evaluate it in (closed on exit): config,
    model, demo, rewarder, trained sigma, whether the run finished, env.

    What :func:`evaluate_run`, :func:`map_run` and :func:`profile_run` share, and what a script
    that plays its own episodes with a run's policy needs (``benchmarks/feature_weights.py``).

    :param folder: a folder written by ``wayex train``.
    :param best: the best policy (``best_model.zip``) and its sigma, not the last.
    :param seed: the env's seed.
    """
    config, model, demo, rewarder, sigma, model_file = _checked_run(folder, best=best)
    finished = warn_if_unfinished(folder, config)
    env = get_task(config.task).make_env(seed=seed)
    try:
        check_observations(model, model_file, config, rewarder, env)
        if config.expansion is not None:  # the trained sigma, in the unit it was trained in
            env.set_sigma_unit(config.expansion.sigma_unit)
        yield config, model, demo, rewarder, sigma, finished, env
    finally:
        env.close()


def evaluate_run(
    run_dir: str | Path, *, episodes: int = 20, seed: int = 12345, deterministic: bool = False, best: bool = False,
) -> dict[str, Any]:
    """Success rate of a trained policy from three placements; writes ``eval_<...>.json`` in the run folder.

    Placements: ``demo`` (the demonstration's start and goal, sigma 0), ``trained_sigma`` (the
    demo's placement with the noise knowledge expansion had reached: at the end of the run, or
    with ``best`` at the best evaluation, ``best.json``'s ``sigma``) and ``full_distribution`` (the
    task's own random start/goal distribution). Each reports, besides the success rate, how far
    along the demo its episodes got (``best_waypoint``, ``mean_best_waypoint``), measured with the
    run's own waypoint boxes. The report records whether the run ``finished`` and the step count
    (``timesteps``) of its files: an unfinished run is evaluated too, with a warning on stderr.

    Every file of the run folder is checked before the model is loaded: a damaged, truncated or
    hand-edited one is refused with a one-line :class:`~wayex.errors.RunFileError` that names it.

    :param run_dir: a folder written by ``wayex train``.
    :param episodes: episodes per placement.
    :param seed: placement seed of the first episode.
    :param deterministic: use the mean action.
    :param best: evaluate the best policy the run's evaluations saw (``best_model.zip``), not the last.
    :raises RunFolderError: if the folder holds no trained policy, or one of its files cannot be used.
    """
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    folder = Path(run_dir)
    with opened_run(folder, best=best, seed=seed) as (config, model, demo, rewarder, sigma, finished, env):
        common = dict(episodes=episodes, demo_placement=demo.placement, deterministic=deterministic, seed=seed,
                      rewarder=rewarder)
        placements = {
            "demo": evaluate(model, env, placement="demo", sigma=0.0, **common).as_dict(),
            "trained_sigma": {**evaluate(model, env, placement="demo", sigma=sigma, **common).as_dict(), "sigma": sigma},
            "full_distribution": evaluate(model, env, placement="uniform", sigma=0.0, **common).as_dict(),
        }
    path = folder / f"eval_seed{seed}_n{episodes}{'_det' if deterministic else ''}{'_best' if best else ''}.json"
    report = {"run_dir": str(folder), "task": config.task, "finished": finished, "timesteps": trained_steps(folder),
              "deterministic": deterministic, "best": best, "placements": placements}
    write_json_atomic(path, report)
    return {**report, "path": str(path)}


def map_run(
    run_dir: str | Path, *, grid: int = 6, episodes: int = 4, seed: int = 12345, deterministic: bool = False,
    best: bool = False,
) -> dict[str, Any]:
    """The success map of a trained policy (:mod:`wayex.success_map`): ``map_<x>_<y>_g<grid>_n<episodes>[...].csv``
    and ``.png`` in the run folder.

    :param run_dir: a folder written by ``wayex train``.
    :param grid: points per axis over the two widest placement entries.
    :param episodes: episodes per point.
    :param seed: seed of each point's first episode.
    :param deterministic: use the mean action.
    :param best: map the best policy (``best_model.zip``), not the last.
    :return: the map's names, mean success, the two files' paths and whether the run ``finished``.
    """
    from wayex.success_map import success_map, write_success_map

    folder = Path(run_dir)
    with opened_run(folder, best=best, seed=seed) as (_, model, demo, _, _, finished, env):
        result = success_map(model, env, demo_placement=demo.placement, grid=grid, episodes=episodes, seed=seed,
                             deterministic=deterministic)
    stem = folder / (f"map_{result.names[0]}_{result.names[1]}_g{grid}_n{episodes}"
                     f"{'_det' if deterministic else ''}{'_best' if best else ''}")
    csv_path, png_path = write_success_map(result, stem, title=f"{folder.name}{' (best)' if best else ''}")
    return {"names": list(result.names), "mean_success": result.mean_success, "csv": str(csv_path), "png": str(png_path),
            "finished": finished}


def _curriculum_start(folder: Path, config: TrainConfig, *, best: bool) -> int | None:
    """The demo-start curriculum's position at the evaluated policy's evaluation, for the plot:
    ``best.json``'s with ``best``, else the last row of ``evaluations.csv`` (None: the run had no
    demo starts, or the file is not there).

    :param folder: the run folder.
    :param config: its config.
    :param best: the best policy is evaluated.
    :raises RunFileError: if the file that holds it is damaged.
    """
    from wayex.training.plots import read_evaluations

    if config.demo_starts is None:
        return None
    path = folder / (BEST_FILE if best else EVALUATIONS_FILE)
    if not path.is_file():
        return None
    try:
        if best:
            record = json.loads(path.read_text())
        else:
            rows = read_evaluations(path)
            record = rows[-1] if rows else {}
    except (ValueError, TypeError, OSError) as error:
        raise RunFileError(f"{str(path)!r} is damaged ({_one_line(error)}); {_AGAIN}") from None
    start = record.get("demo_start") if isinstance(record, dict) else None
    if isinstance(start, bool) or not isinstance(start, (int, float)) or not math.isfinite(start) or start < 0:
        return None
    return int(start)


def profile_run(
    run_dir: str | Path, *, stride: int = 5, episodes: int = 4, seed: int = 12345, deterministic: bool = False,
    best: bool = False,
) -> dict[str, Any]:
    """Success from the demo's own states (:mod:`wayex.demo_state_profile`):
    ``demo_states_s<stride>_n<episodes>[...].csv`` and ``.png`` in the run folder.

    :param run_dir: a folder written by ``wayex train``.
    :param stride: demo states between two start states.
    :param episodes: episodes per start state.
    :param seed: seed of the policy's action sampling.
    :param deterministic: use the mean action.
    :param best: profile the best policy (``best_model.zip``), not the last.
    :return: the mean success, the earliest state solved from there on, the curriculum's start,
        the two files' paths and whether the run ``finished``.
    """
    from wayex.demo_state_profile import check_profile_settings, demo_state_profile, write_demo_state_profile

    check_profile_settings(stride=stride, episodes=episodes)
    folder = Path(run_dir)
    with opened_run(folder, best=best, seed=seed) as (config, model, demo, rewarder, _, finished, env):
        result = demo_state_profile(model, env, demo, rewarder=rewarder, stride=stride, episodes=episodes, seed=seed,
                                    deterministic=deterministic,
                                    curriculum_start=_curriculum_start(folder, config, best=best))
    stem = folder / f"demo_states_s{stride}_n{episodes}{'_det' if deterministic else ''}{'_best' if best else ''}"
    csv_path, png_path = write_demo_state_profile(result, stem, title=f"{folder.name}{' (best)' if best else ''}")
    return {"mean_success": result.mean_success, "earliest_solved": result.earliest_solved,
            "curriculum_start": result.curriculum_start, "num_states": result.num_states, "csv": str(csv_path),
            "png": str(png_path), "finished": finished}
