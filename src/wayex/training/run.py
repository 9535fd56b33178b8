"""One training run: (config) -> run folder, in plain steps.

:class:`~wayex.training.folder.RunFolder` locks the folder, :func:`~wayex.training.assemble.assemble`
builds and checks every part of the run without writing anything, the folder is written, and
:func:`~wayex.training.learn.learn` trains and writes the final files. The names other modules
import from here (the file names, ``read_config``, ``build_rewarder``, ...) live in those modules.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

from stable_baselines3.common.vec_env import DummyVecEnv

from wayex.demo import Demonstration, save_demos
from wayex.errors import ConfigError, RunFileError, RunFolderError
from wayex.methods import FlatObservationPolicy, get_method, training_class, wrap_env
from wayex.reward import WaypointRewarder
from wayex.tasks import get_task
from wayex.training.assemble import Run, assemble, build_rewarder, eval_policy, resolve_demos, run_demos
from wayex.training.checkpoint import (
    CHECKPOINT_DIR, CONFIG_COPY_FILE, PREVIOUS_DIR, Checkpoint, find_checkpoint, resume_checkpoint,
)
from wayex.training.config import TrainConfig
from wayex.training.config_migration import is_version_1
from wayex.training.folder import (
    BEST_FILE, BEST_MODEL_FILE, BEST_REWARDER_FILE, CONFIG_FILE, CURRICULUM_FILE, DEMO_FILE, EVALUATIONS_FILE, MODEL_FILE,
    REWARDER_FILE, SUMMARY_FILE, RunFolder, check_run_dir, forget_stale_best, is_finished, read_config, read_summary,
    restore_rewarder, run_dir_of,
)
from wayex.training.learn import RunResult, interrupt_requested, learn, request_interrupt, steps_to_success
from wayex.training.plots import read_evaluations
from wayex.training.settings import flatten, with_settings
from wayex.io import WriteError, disk_problem, write_yaml_atomic

__all__ = [
    "BEST_FILE", "BEST_MODEL_FILE", "BEST_REWARDER_FILE", "CONFIG_FILE", "CURRICULUM_FILE", "DEMO_FILE", "EVALUATIONS_FILE",
    "MODEL_FILE", "REWARDER_FILE", "SUMMARY_FILE", "RunResult", "build_rewarder", "check_run_dir", "eval_policy",
    "interrupt_requested", "is_finished", "load_run", "read_config", "read_summary", "request_interrupt", "resolve_demos",
    "restart_run", "resume_run", "run_rewarder", "steps_to_success", "train",
]
_forget_stale_best = forget_stale_best  # the name tests and older callers import

Start = Literal["new", "resume", "restart"]


def train(config: TrainConfig) -> RunResult:
    """Train one run and write its folder.

    Folder contents: ``config.yaml``, ``demo.npz`` (the demonstration used), ``model.zip``
    (SB3 format), ``rewarder_state.npz``, ``curriculum_state.json``, ``evaluations.csv``,
    ``learning_curve.png``, ``summary.json`` and TensorBoard logs in ``tb/``; while it trains,
    also ``checkpoint/`` (see :mod:`wayex.training.checkpoint`), from which
    :func:`resume_run` continues a run that was interrupted or killed, and the lock ``.wayex.lock``.
    A run that fails before it has a checkpoint leaves nothing behind (the folder too, if it made it).

    :param config: the run's configuration.
    :raises RunFolderError: if the folder holds anything, or another run is training into it.
    :raises WriteError: if a file of the run cannot be written (a full disk), saying what is left to resume from.
    :raises KeyboardInterrupt: after Ctrl-C (or SIGTERM), once a checkpoint is saved.
    """
    # a folder that holds anything is refused before it is touched
    with _disk_trouble(run_dir_of(config)), RunFolder.claim(run_dir_of(config)) as folder:
        return _attempt(config, folder, start="new", checkpoint=None, own_demos=False, write_config=True)


def _settings(
    config: TrainConfig, *, progress: bool | None, steps: int | None, keep_checkpoint: bool | None,
) -> tuple[TrainConfig, bool]:
    """A saved config with the options a resume may change, and whether config.yaml must say so."""
    if progress is not None:  # not saved: it is how this attempt shows itself
        config = with_settings(config, progress=progress)
    changed = config
    if steps is not None and steps != config.steps:
        if steps < 1:
            raise ConfigError(f"--steps must be >= 1, got {steps}")
        changed = dataclasses.replace(changed, steps=steps)
    if keep_checkpoint is not None:
        changed = with_settings(changed, keep_checkpoint=keep_checkpoint)
    return changed, changed != config


def resume_run(
    run_dir: str | Path, *, progress: bool | None = None, steps: int | None = None, keep_checkpoint: bool | None = None,
) -> RunResult:
    """Continue an interrupted run from its last complete checkpoint, with the settings of its ``config.yaml``.

    A run killed before its first checkpoint starts again from step 0 in the same folder; one whose
    evaluations went past step 0 and whose checkpoint is gone is refused (:func:`restart_run`). A run
    that already finished is not trained again: its result comes back with
    ``already_finished=True``. With ``steps``, the run's budget becomes ``steps`` (written to its
    ``config.yaml``) and it trains on to it from its last checkpoint: an interrupted run, or a
    finished one trained with ``keep_checkpoint``. A damaged checkpoint (a file missing, or not
    matching its checksum) is refused and nothing is changed: :func:`restart_run` begins again.
    What a resume restores, exactly or not, is listed in ``docs/design.md`` ("What resume restores").

    :param run_dir: the run folder.
    :param progress: show the progress bar (None: as the run's config says).
    :param steps: the new budget in env steps (None: the run's own), more than the checkpoint's step count.
    :param keep_checkpoint: keep a checkpoint when the run finishes (None: as the run's config says).
    :raises RunFolderError: if the folder holds no wayex run, another run is training into it, or
        ``steps`` asks for what its checkpoints cannot give.
    :raises RunFileError: if its checkpoint is damaged, its ``demo.npz`` is gone, or its ``config.yaml``
        was changed since the checkpoint was written.
    :raises WriteError: if a file of the run cannot be written (a full disk), saying what is left to resume from.
    """
    with _disk_trouble(Path(run_dir)), RunFolder.open(run_dir) as folder:
        config = read_config(folder.path)
        changed, write_config = _settings(config, progress=progress, steps=steps, keep_checkpoint=keep_checkpoint)
        if changed.steps == config.steps and is_finished(folder.path, config):
            if write_config:
                write_yaml_atomic(folder.path / CONFIG_FILE, changed.to_dict())
            summary = read_summary(folder.path)
            return RunResult(
                run_dir=folder.path, final_success_demo=float(summary["final_success_demo"]),
                evaluations=read_evaluations(folder.path / EVALUATIONS_FILE), already_finished=True,
            )
        checkpoint = resume_checkpoint(folder.path)  # a damaged one raises here, before any change
        if checkpoint is not None:
            _refuse_without_demo(folder.path)
            _refuse_changed_settings(folder.path, config, checkpoint)
        if changed.steps != config.steps:
            _check_extension(folder.path, config, changed.steps, checkpoint)
        if checkpoint is None:
            _refuse_to_forget(folder.path)
        folder.remove_temp_files()
        # a resumed run learns from its own demonstrations, start/goal demo first (as train() saved them),
        # even when it starts again from step 0: config.demo may have changed or been recorded anew since
        own_demos = checkpoint is not None or (folder.path / DEMO_FILE).is_file()
        return _attempt(changed, folder, start="resume", checkpoint=checkpoint, own_demos=own_demos, write_config=write_config)


RESUME_MAY_CHANGE = frozenset({"steps", "progress", "keep_checkpoint", "out"})
"""The settings a resume may find changed: ``--steps``, ``--progress`` and ``--keep-checkpoint`` are
options of the resume itself, and ``out`` only says where the folder was when it was made."""


def _refuse_changed_settings(run_dir: Path, config: TrainConfig, checkpoint: Checkpoint) -> None:
    """Refuse a resume whose ``config.yaml`` no longer says what the checkpoint was trained with:
    it would go on with a model, a buffer and thresholds built for other settings, or silently with the old ones.

    :param run_dir: the run folder.
    :param config: its config.yaml as it is now.
    :param checkpoint: the checkpoint it would resume from (one written before checkpoints kept
        their settings is resumed as before).
    :raises RunFileError: naming every changed setting.
    """
    if not checkpoint.has(CONFIG_COPY_FILE):
        return
    # compared setting by setting (the flat names the message can give as options), whichever
    # version of config.yaml's layout the checkpoint's copy has
    copy = json.loads((checkpoint.path / CONFIG_COPY_FILE).read_text())
    trained = flatten(TrainConfig.from_dict(copy))
    if is_version_1(copy):  # a setting newer than the copy: config.yaml alone says what the run did
        trained = {name: value for name, value in trained.items() if name in copy}
    now = flatten(config)
    changed = [name for name in trained if name in now and name not in RESUME_MAY_CHANGE and trained[name] != now[name]]
    if changed:
        what = ", ".join(f"{name} {json.dumps(trained[name])} -> {json.dumps(now[name])}" for name in changed)
        raise RunFileError(
            f"{str(run_dir / CONFIG_FILE)!r} was changed after its checkpoint of step {checkpoint.timesteps} was written "
            f"({what}), but a resume continues a run with the settings it started with: put "
            f"{'that setting' if len(changed) == 1 else 'those settings'} back, or train with the new ones from step 0 "
            f"(`wayex train --resume {run_dir} --restart`, which keeps the old files in previous-<n>/, or a new run)"
        )


def _refuse_without_demo(run_dir: Path) -> None:
    """Refuse a resume of a run whose ``demo.npz`` is gone: its waypoints, thresholds and replay buffer belong to it.

    :param run_dir: the run folder.
    :raises RunFileError: saying to put it back.
    """
    if not (run_dir / DEMO_FILE).is_file():
        raise RunFileError(
            f"{str(run_dir / DEMO_FILE)!r} is missing: a resume goes on learning from the demonstration the run "
            "trained from, and the checkpoint's waypoint thresholds and replay buffer belong to it; put that "
            f"{DEMO_FILE} back into the run folder (from a backup or a copy of the folder)"
        )


@contextlib.contextmanager
def _disk_trouble(run_dir: Path) -> Iterator[None]:
    """A full disk or a refused permission anywhere in a run: one line that names the file and says
    what is left of the run and how to go on once the disk has room again.

    :param run_dir: the run folder.
    """
    try:
        yield
    except OSError as error:
        if isinstance(error, WriteError):
            verb, path, problem, fix = "write", error.path, error.problem, error.fix
        else:  # not one of wayex's own writes (TensorBoard's, say), or a read
            found = disk_problem(error)
            if found is None:
                raise
            verb, path, (problem, fix) = "read or write", error.filename, found
        where = repr(str(path)) if path is not None else f"into {str(run_dir)!r}"
        raise WriteError(f"cannot {verb} {where}: {problem}; {_way_on(run_dir, fix)}", path=path, problem=problem,
                         fix=fix) from error


def _way_on(run_dir: Path, fix: str) -> str:
    """What is left of a run that could not write a file, and how to go on with it (``fix`` first).

    :param run_dir: the run folder.
    :param fix: what to do about the disk, in words.
    """
    if not (run_dir / CONFIG_FILE).is_file():  # a new run that failed before its first checkpoint removed its files
        return f"the run kept no files; {fix}, then run the same command again"
    try:
        checkpoint = find_checkpoint(run_dir, checksums=False)
    except OSError:  # unreadable too
        checkpoint = None
    resume = f"`wayex train --resume {run_dir}`"
    if checkpoint is not None:
        return f"its checkpoint of step {checkpoint.timesteps} is whole: {fix}, then {resume} goes on from it"
    return f"{fix}, then {resume}"


def _refuse_to_forget(run_dir: Path) -> None:
    """Refuse a resume without a checkpoint of a run that has evaluated past step 0: starting it
    again would replace those evaluations, which only an explicit ``--restart`` may do (it keeps them aside).

    :param run_dir: the run folder.
    :raises RunFileError: if its evaluations went past step 0.
    """
    from wayex.errors import RunFileError

    path = run_dir / EVALUATIONS_FILE
    rows = read_evaluations(path) if path.is_file() else []
    reached = max((int(row["timesteps"]) for row in rows), default=0)
    if reached > 0:
        raise RunFileError(
            f"{str(run_dir)!r} has evaluations to step {reached} but no checkpoint ({CHECKPOINT_DIR}/ is gone): "
            "resuming would start again from step 0 over them; `wayex train --resume RUN --restart` does that "
            "explicitly, keeping the old files in previous-<n>/ of the run folder"
        )


def restart_run(
    run_dir: str | Path, *, progress: bool | None = None, steps: int | None = None, keep_checkpoint: bool | None = None,
) -> RunResult:
    """Begin a run again from step 0 with its ``config.yaml`` and ``demo.npz``, its other files
    moved into ``previous-<n>/`` of its folder (nothing is deleted): the way on from a damaged checkpoint.

    :param run_dir: the run folder.
    :param progress: show the progress bar (None: as the run's config says).
    :param steps: a new budget in env steps (None: the run's own).
    :param keep_checkpoint: keep a checkpoint when the run finishes (None: as the run's config says).
    :raises RunFolderError: if the folder holds no wayex run, or another run is training into it.
    :raises WriteError: if a file of the run cannot be written (a full disk).
    """
    with _disk_trouble(Path(run_dir)), RunFolder.open(run_dir) as folder:
        config, write_config = _settings(read_config(folder.path), progress=progress, steps=steps, keep_checkpoint=keep_checkpoint)
        folder.remove_temp_files()
        own_demos = (folder.path / DEMO_FILE).is_file()
        return _attempt(config, folder, start="restart", checkpoint=None, own_demos=own_demos, write_config=write_config)


def _check_extension(folder: Path, config: TrainConfig, steps: int, checkpoint: Checkpoint | None) -> None:
    """Refuse a new budget ``steps`` that the run folder's checkpoint cannot train on to."""
    if checkpoint is None and is_finished(folder, config):
        raise RunFolderError(
            f"{str(folder)!r} finished its {config.steps} steps and its checkpoint was removed, so it cannot train on; "
            "train with --keep-checkpoint to be able to extend a finished run"
        )
    reached = checkpoint.timesteps if checkpoint is not None else 0
    if steps <= reached:
        raise RunFolderError(f"--steps {steps}: {str(folder)!r} has already trained {reached} steps; give a budget above that")


def _attempt(
    config: TrainConfig, folder: RunFolder, *, start: Start, checkpoint: Checkpoint | None, own_demos: bool, write_config: bool,
) -> RunResult:
    """Assemble, write the folder's first files, learn: the one code path of every run."""
    with contextlib.ExitStack() as closing:  # the envs are closed on every way out, a raise included
        try:
            run = assemble(config, folder, checkpoint=checkpoint, own_demos=own_demos, closing=closing)
            previous = _write_start(run, start=start, write_config=write_config)
        except BaseException:
            if start == "new":
                folder.discard()
            raise
        try:
            result = learn(run)
        except Exception:
            if start == "new" and not any((folder.path / name).exists() for name in (CHECKPOINT_DIR, PREVIOUS_DIR)):
                folder.discard()  # nothing to resume from: the corrected command can use the folder again
            raise
    return dataclasses.replace(result, previous_dir=previous)


def _write_start(run: Run, *, start: Start, write_config: bool) -> Path | None:
    """The folder as learning starts: the old run set aside (restart), config.yaml, demo.npz, no stale outputs."""
    folder = run.folder
    previous = folder.set_aside() if start == "restart" else None
    if start == "new" or write_config:  # a resumed run keeps the config.yaml it was started with
        write_yaml_atomic(folder.path / CONFIG_FILE, run.config.to_dict())
    if run.checkpoint is not None:
        forget_stale_best(folder.path, run.evaluation)
        return previous
    if start == "resume":
        folder.clear_outputs()  # killed before its first checkpoint: it starts again from step 0
    if not run.own_demos:
        # the demo that gives the start/goal comes first: load_run reads demonstration 0
        save_demos(folder.path / DEMO_FILE, [run.demo] + [d for d in run.demos if d is not run.demo])
    return previous


def load_run(run_dir: str | Path, *, best: bool = False) -> tuple[TrainConfig, Any, Demonstration]:
    """Config, trained model and demonstration of a finished run folder.

    The model acts on the task env's observations (a HER model comes wrapped in
    :class:`~wayex.methods.FlatObservationPolicy`).

    :param run_dir: the run folder.
    :param best: load the best policy the evaluations saw (``best_model.zip``, with the waypoint
        thresholds it acted with) instead of the last one.
    :raises RunFolderError: if the folder is not a finished wayex run, or has no best policy.
    """
    folder = Path(run_dir)
    model_file = BEST_MODEL_FILE if best else MODEL_FILE
    for name in (CONFIG_FILE, model_file, DEMO_FILE):
        if not (folder / name).is_file():
            what = "holds no best policy (a run trained before best_model.zip was kept)" if name == BEST_MODEL_FILE else (
                "is not a finished wayex run folder")
            raise RunFolderError(f"{str(folder)!r} {what}: {name} is missing")
    config = read_config(folder)
    demo = run_demos(folder, config.task)[0]
    method = get_method(config.method)
    cls = training_class(method, config)
    if method.goal_conditioned:
        # SB3 rebuilds a HerReplayBuffer at load, which needs the env's compute_reward
        entry = get_task(config.task)
        env = DummyVecEnv([lambda: wrap_env(method, entry.make_env(seed=config.seed), entry.spec)])
        model: Any = FlatObservationPolicy(cls.load(folder / model_file, env=env, device="cpu"), entry.spec.goal_layout)
    else:
        model = cls.load(folder / model_file, device="cpu")
    if config.reward.observe_waypoints:
        rewarder = run_rewarder(folder, config, demo, best=best)
        # every task's features are a pure function of the observation: the env can go at once
        entry = get_task(config.task)
        env = entry.make_env(seed=config.seed)
        model = eval_policy(model, method, entry.spec, config, rewarder, env)
        env.close()
    return config, model, demo


def run_rewarder(run_dir: str | Path, config: TrainConfig, demo: Demonstration, *, best: bool = False) -> WaypointRewarder:
    """The waypoint rewarder of a run folder, with the thresholds it trained to (as it was built,
    for a method without waypoints, which writes no rewarder state).

    :param run_dir: the run folder.
    :param config: its config.
    :param demo: its demonstration (the first of :func:`load_run`'s).
    :param best: the thresholds of the best policy's evaluation instead of the last ones.
    """
    rewarder = build_rewarder(config, demo)
    state = Path(run_dir) / (BEST_REWARDER_FILE if best else REWARDER_FILE)
    if state.is_file():
        restore_rewarder(rewarder, state)
    return rewarder
