"""One training run: (config) -> run folder. The only place that wires the parts together."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shutil
import signal
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from wayex.algorithms.buffer_growth import grow_replay_buffer
from wayex.algorithms.demo_transitions import check_demonstrations
from wayex.curriculum import (
    DemoStartConfig, DemoStartEntropyCallback, DemoStartSchedule, ExpansionConfig, KnowledgeExpansionCallback, SigmaSchedule,
)
from wayex.demo import Demonstration, load_demos, save_demos
from wayex.errors import ConfigError, DemoError, RunFolderError
from wayex.experts import record_demos
from wayex.io import atomic_path, write_bytes_atomic, write_json_atomic, write_yaml_atomic
from wayex.methods import (
    FlatObservationPolicy, build_model, check_task, get_method, replay_capacity, training_class, wrap_env,
)
from wayex.reward import WaypointRewarder
from wayex.tasks import get_task
from wayex.wrappers import DemoStartWrapper, WaypointObservationPolicy
from wayex.training.callbacks import CheckpointCallback, EvaluationCallback, ProgressCallback, WaypointLoggingCallback
import wayex.training.checkpoint as ckpt
from wayex.training.checkpoint import (
    Checkpoint, capture_rng, find_checkpoint, recover_partial, remove_checkpoints, restore_rng, write_checkpoint,
)
from wayex.training.config import TrainConfig
from wayex.training.plots import read_evaluations

CONFIG_FILE = "config.yaml"
MODEL_FILE = "model.zip"
DEMO_FILE = "demo.npz"
REWARDER_FILE = "rewarder_state.npz"
CURRICULUM_FILE = "curriculum_state.json"
SUMMARY_FILE = "summary.json"
EVALUATIONS_FILE = "evaluations.csv"
BEST_MODEL_FILE = "best_model.zip"
BEST_REWARDER_FILE = "best_rewarder_state.npz"
BEST_FILE = "best.json"
"""The evaluation row of ``best_model.zip`` (and of the thresholds it acted with), written after them."""


@dataclass(frozen=True)
class RunResult:
    """Where a run wrote its outputs, and its last evaluation."""

    run_dir: Path
    final_success_demo: float
    evaluations: list[dict[str, float]]
    resumed_from_step: int | None = None
    """The checkpoint's step count when the run was resumed (None: trained from step 0)."""
    already_finished: bool = False
    """True when :func:`resume_run` found the run finished and trained nothing."""


def check_run_dir(config: TrainConfig) -> Path:
    """The run folder a config writes to, refusing one that already holds anything.

    :raises RunFolderError: if the folder exists and is not empty.
    """
    run_dir = Path(config.out) if config.out else Path("runs") / config.run_name
    if run_dir.exists() and (not run_dir.is_dir() or any(run_dir.iterdir())):
        raise RunFolderError(f"run folder {str(run_dir)!r} already exists and is not empty: choose another --out or remove it")
    return run_dir


def resolve_demos(config: TrainConfig) -> tuple[Demonstration, list[Demonstration]]:
    """The demonstrations a run uses, loaded from ``config.demo`` or recorded now.

    :return: the one that gives the start/goal (and WayEx's waypoints), and the ``config.demos``
        that the methods learning from demo transitions read.
    """
    spec = get_task(config.task).spec
    wanted = config.demos if get_method(config.method).learns_from_demo_transitions else 1
    if config.demo is None:
        seed = config.seed if config.demo_seed is None else config.demo_seed
        demos = record_demos(config.task, episodes=max(wanted, config.demo_index + 1), seed=seed)
    else:
        demos = load_demos(config.demo, task_id=config.task, feature_names=spec.feature_names)
        if config.demo_index >= len(demos):
            raise DemoError(f"{config.demo!r} holds {len(demos)} demonstrations; --demo-index {config.demo_index} is out of range")
        if len(demos) < wanted:
            raise DemoError(f"{config.demo!r} holds {len(demos)} demonstrations; --demos {wanted} asks for more")
    demo = demos[config.demo_index]
    if demo.placement is None:
        raise DemoError(f"{config.demo or 'the recorded demo'}: demonstration {config.demo_index} has no start/goal placement, which training needs")
    return demo, demos[:wanted]


def demo_start_schedule(config: TrainConfig, demo: Demonstration, env: Any) -> DemoStartSchedule | None:
    """The run's demo-start curriculum (``--demo-starts``), or None where it is off.

    :param config: the run's config.
    :param demo: the demonstration that gives the start/goal.
    :param env: the training task env.
    :raises DemoError: if the demo cannot give the env its states.
    """
    if config.demo_starts <= 0:
        return None
    probe = env.simulator_state()
    if probe is None:
        raise ConfigError(f"--demo-starts: {config.task!r} cannot restore a simulator state (the Meta-World tasks can)")
    if demo.simulator_states is None:
        raise DemoError(
            f"--demo-starts {config.demo_starts:g} (given, or the task's own: `wayex tasks`) needs the demo's "
            f"simulator states, and this demo (source {demo.source!r}) has none: record one with "
            f"`wayex demo record {config.task}`, leave --demo out to record it, or give --demo-starts 0 to train without it"
        )
    if demo.simulator_states.shape[1] != probe.size:
        raise DemoError(
            f"--demo-starts: the demo's simulator states have {demo.simulator_states.shape[1]} entries, "
            f"{config.task!r} has {probe.size}: it was recorded on another task or version; record it again"
        )
    return DemoStartSchedule(
        DemoStartConfig(
            probability=config.demo_starts, step=config.demo_start_step,
            window_episodes=config.demo_start_window, min_success_rate=config.demo_start_min_success,
        ),
        num_states=demo.num_states,
    )


def build_rewarder(config: TrainConfig, demo: Demonstration) -> WaypointRewarder:
    """The waypoint rewarder of a run."""
    spec = get_task(config.task).spec
    reward_config = config.waypoint_reward_config(episode_length=spec.episode_length)
    scale = config.feature_scale if config.feature_scale is not None else spec.feature_scale
    return WaypointRewarder(demo_features=demo.states, config=reward_config, feature_scale=np.array(scale, dtype=np.float64))


def eval_policy(model: Any, method: Any, spec: Any, config: TrainConfig, rewarder: WaypointRewarder | None, env: Any) -> Any:
    """What acts on the task env's own observations for ``model``: None where the model itself does.

    :param model: the trained model.
    :param method: its method.
    :param spec: the task's spec.
    :param config: the run's config.
    :param rewarder: the run's rewarder (needed with ``observe_waypoints``).
    :param env: a task env of the run's task (its ``features``).
    """
    if method.goal_conditioned:
        return FlatObservationPolicy(model, spec.goal_layout)
    if config.observe_waypoints:
        if rewarder is None:
            raise ValueError("observe_waypoints needs the run's rewarder")
        return WaypointObservationPolicy(model, rewarder, env.unwrapped.features)
    return None


def _run_demos(run_dir: Path, task: str) -> list[Demonstration]:
    """The demonstrations a run folder was trained with, checked against the task's features now.

    :raises RunFolderError: if the task's features have changed since the run was trained (its
        model, rewarder and replay buffer belong to the old features).
    """
    demos = load_demos(run_dir / DEMO_FILE, task_id=task)
    names = get_task(task).spec.feature_names
    if demos[0].feature_names != names:
        raise RunFolderError(
            f"{str(run_dir)!r} was trained with {task!r}'s earlier {demos[0].num_features} features "
            f"({', '.join(demos[0].feature_names)}); {task!r} now has {len(names)} ({', '.join(names)}), so the "
            f"run can be neither loaded nor resumed: train it again with `wayex train {task}`"
        )
    return demos


def _restore_rewarder(rewarder: WaypointRewarder, path: Path) -> None:
    """Put back the thresholds and counters :func:`_save_state` (or a checkpoint) wrote to ``path``."""
    with np.load(path) as state:
        rewarder.load_state_dict(dict(state))


def _save_rewarder(rewarder: WaypointRewarder, path: Path) -> None:
    write_bytes_atomic(path, lambda handle: np.savez(handle, **rewarder.state_dict()))


def _save_state(run_dir: Path, rewarder: WaypointRewarder | None, schedule: SigmaSchedule | None) -> None:
    if rewarder is not None:
        _save_rewarder(rewarder, run_dir / REWARDER_FILE)
    if schedule is not None:
        write_json_atomic(run_dir / CURRICULUM_FILE, schedule.state_dict())


def train(config: TrainConfig) -> RunResult:
    """Train one run and write its folder.

    Folder contents: ``config.yaml``, ``demo.npz`` (the demonstration used), ``model.zip``
    (SB3 format), ``rewarder_state.npz``, ``curriculum_state.json``, ``evaluations.csv``,
    ``learning_curve.png``, ``summary.json`` and TensorBoard logs in ``tb/``; while it trains,
    also ``checkpoint/`` (see :mod:`wayex.training.checkpoint`), from which
    :func:`resume_run` continues a run that was interrupted or killed.

    :param config: the run's configuration.
    :raises KeyboardInterrupt: after Ctrl-C (or SIGTERM), once a checkpoint is saved.
    """
    return _run(config, check_run_dir(config), resume=False)


def resume_run(
    run_dir: str | Path, *, progress: bool | None = None, steps: int | None = None, keep_checkpoint: bool | None = None,
) -> RunResult:
    """Continue an interrupted run from its last complete checkpoint, with the settings of its ``config.yaml``.

    A run killed before its first checkpoint starts again from step 0 in the same folder. A run
    that already finished is not trained again: its result comes back with
    ``already_finished=True``. With ``steps``, the run's budget becomes ``steps`` (written to its
    ``config.yaml``) and it trains on to it from its last checkpoint: an interrupted run, or a
    finished one trained with ``keep_checkpoint``. What a resume restores, exactly or not, is
    listed in ``docs/design.md`` ("What resume restores").

    :param run_dir: the run folder.
    :param progress: show the progress bar (None: as the run's config says).
    :param steps: the new budget in env steps (None: the run's own), more than the checkpoint's step count.
    :param keep_checkpoint: keep a checkpoint when the run finishes (None: as the run's config says).
    :raises RunFolderError: if the folder holds no wayex run, or ``steps`` asks for what its
        checkpoints cannot give.
    """
    folder = Path(run_dir)
    config = read_config(folder)
    if progress is not None:
        config = dataclasses.replace(config, progress=progress)
    changed = config
    if steps is not None and steps != config.steps:
        _check_extension(folder, config, steps)
        changed = dataclasses.replace(changed, steps=steps)
    if keep_checkpoint is not None:
        changed = dataclasses.replace(changed, keep_checkpoint=keep_checkpoint)
    if changed != config:  # saved before training, so that a run interrupted now resumes with them
        write_yaml_atomic(folder / CONFIG_FILE, changed.to_dict())
        config = changed
    if is_finished(folder, config):
        summary = read_summary(folder)
        return RunResult(
            run_dir=folder, final_success_demo=float(summary["final_success_demo"]),
            evaluations=read_evaluations(folder / EVALUATIONS_FILE), already_finished=True,
        )
    return _run(config, folder, resume=True)


def _check_extension(folder: Path, config: TrainConfig, steps: int) -> None:
    """Refuse a new budget ``steps`` that the run folder's checkpoint cannot train on to."""
    if steps < 1:
        raise ConfigError(f"--steps must be >= 1, got {steps}")
    recover_partial(folder)
    checkpoint = find_checkpoint(folder)
    if checkpoint is None and is_finished(folder, config):
        raise RunFolderError(
            f"{str(folder)!r} finished its {config.steps} steps and its checkpoint was removed, so it cannot train on; "
            "train with --keep-checkpoint to be able to extend a finished run"
        )
    reached = checkpoint.timesteps if checkpoint is not None else 0
    if steps <= reached:
        raise RunFolderError(f"--steps {steps}: {str(folder)!r} has already trained {reached} steps; give a budget above that")


def read_config(run_dir: str | Path) -> TrainConfig:
    """The :class:`TrainConfig` saved in a run folder.

    :param run_dir: the run folder.
    :raises RunFolderError: if it has no readable ``config.yaml``.
    """
    import yaml

    path = Path(run_dir) / CONFIG_FILE
    if not path.is_file():
        raise RunFolderError(f"{str(run_dir)!r} is not a wayex run folder: {CONFIG_FILE} is missing")
    try:
        return TrainConfig.from_dict(yaml.safe_load(path.read_text()))
    except (yaml.YAMLError, TypeError, ValueError) as error:
        raise RunFolderError(f"{str(path)!r} cannot be read as a wayex run config ({error})") from None


def is_finished(run_dir: str | Path, config: TrainConfig) -> bool:
    """Whether a run folder holds a run that trained its whole budget (not interrupted).

    :param run_dir: the run folder.
    :param config: its config.
    """
    path = Path(run_dir) / SUMMARY_FILE
    if not path.is_file():
        return False
    try:
        summary = json.loads(path.read_text())
    except ValueError:
        return False
    return not summary.get("interrupted", True) and int(summary.get("timesteps", -1)) >= config.steps


def _clear_outputs(run_dir: Path) -> None:
    """Remove what an attempt killed before its first checkpoint wrote (it starts again from step 0)."""
    for name in (EVALUATIONS_FILE, "learning_curve.png", SUMMARY_FILE, MODEL_FILE, REWARDER_FILE, CURRICULUM_FILE,
                 BEST_FILE, BEST_MODEL_FILE, BEST_REWARDER_FILE):
        (run_dir / name).unlink(missing_ok=True)
    if (run_dir / "tb").is_dir():
        shutil.rmtree(run_dir / "tb")
    remove_checkpoints(run_dir)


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


@contextlib.contextmanager
def _stop_on_signals(checkpointer: CheckpointCallback) -> Iterator[None]:
    """While training: the first Ctrl-C (or SIGTERM) asks for a checkpoint and a clean stop, a second one aborts."""
    signals = 1 if interrupt_requested() else 0  # one that came before training is the first
    if signals:
        checkpointer.request_stop()
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers belong to the main thread (a Ray worker runs trials in others)
        return

    def handler(signum: int, frame: Any) -> None:
        nonlocal signals
        signals += 1
        if signals > 1:
            raise KeyboardInterrupt("interrupted twice: stopped without a new checkpoint")
        checkpointer.request_stop()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _run(config: TrainConfig, run_dir: Path, *, resume: bool) -> RunResult:
    """The one code path of a run, fresh (``resume=False``) or continued from ``run_dir``'s checkpoint."""
    with contextlib.ExitStack() as closing:  # the envs are closed on every way out, a raise included
        return _run_closing(config, run_dir, resume=resume, closing=closing)


def _run_closing(config: TrainConfig, run_dir: Path, *, resume: bool, closing: contextlib.ExitStack) -> RunResult:
    entry = get_task(config.task)
    spec = entry.spec
    method = get_method(config.method)
    if resume:
        recover_partial(run_dir)
    checkpoint = find_checkpoint(run_dir) if resume else None
    # a resumed run learns from its own demonstrations, start/goal demo first (as train() saved them),
    # even when it starts again from step 0: config.demo may have changed or been recorded anew since
    own_demos = checkpoint is not None or (resume and (run_dir / DEMO_FILE).is_file())
    if own_demos:
        demos = _run_demos(run_dir, config.task)
        demo = demos[0]
    else:
        demo, demos = resolve_demos(config)
    demo.check_task(config.task, spec.feature_names)
    check_task(method, spec, config)
    train_env = entry.make_env(seed=config.seed)
    closing.callback(train_env.close)  # it is also the vec env's only env: that one is never closed itself
    if method.learns_from_demo_transitions:  # refuse state-only or foreign demos before anything is written
        check_demonstrations(
            demos, obs_shape=train_env.observation_space.shape,
            action_dim=int(np.prod(train_env.action_space.shape)), method=method.name,
        )
    starts = demo_start_schedule(config, demo, train_env)  # refuse a demo without states before anything is written
    if config.torch_threads is not None:
        th.set_num_threads(config.torch_threads)
    if checkpoint is None:
        if resume:
            _clear_outputs(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        if not resume:  # a resumed run keeps the config.yaml and demo.npz it was started with
            write_yaml_atomic(run_dir / CONFIG_FILE, config.to_dict())
        if not own_demos:
            # the demo that gives the start/goal comes first: load_run reads demonstration 0
            save_demos(run_dir / DEMO_FILE, [demo] + [d for d in demos if d is not demo])

    train_env.set_placement("demo", demo.placement)
    train_env.set_sigma_unit(config.expansion_sigma_unit)
    rewarder: WaypointRewarder | None = None
    schedule = SigmaSchedule(
        ExpansionConfig(
            window_episodes=config.expansion_window,
            min_success_rate=config.expansion_min_success,
            sigma_step=config.expansion_sigma_step,
        )
    ) if config.expansion else None
    if method.uses_waypoints:
        rewarder = build_rewarder(config, demo)
    task_view: Any = train_env if starts is None else DemoStartWrapper(train_env, demo, starts, seed=config.seed + 2)
    wrapped = wrap_env(method, task_view, spec, rewarder, observe_waypoints=config.observe_waypoints)
    vec_env = DummyVecEnv([lambda: Monitor(wrapped)])
    model: Any
    if checkpoint is None:
        vec_env.seed(config.seed)
        model = build_model(method, config, vec_env, demos, tensorboard_log=str(run_dir / "tb"))
    else:
        model = _load_checkpoint(checkpoint, method, config, vec_env, rewarder, schedule, run_dir)
    if schedule is not None:
        # SB3 resets the env in learn() before any callback's on_training_start: sigma (restored
        # from a checkpoint, or the initial one) must be set for that first episode already
        train_env.set_sigma(schedule.sigma)

    eval_env = entry.make_env(seed=config.seed + 1)
    closing.callback(eval_env.close)
    eval_env.set_sigma_unit(config.expansion_sigma_unit)

    def save_best(row: dict[str, float]) -> None:
        # best.json last: it names the evaluation that the files beside it belong to
        (run_dir / BEST_FILE).unlink(missing_ok=True)
        _save_model(model, run_dir / BEST_MODEL_FILE)
        if rewarder is not None:
            _save_rewarder(rewarder, run_dir / BEST_REWARDER_FILE)
        write_json_atomic(run_dir / BEST_FILE, row)

    evaluation = EvaluationCallback(
        eval_env=eval_env,
        policy=eval_policy(model, method, spec, config, rewarder, eval_env),
        run_dir=run_dir,
        eval_freq=config.eval_freq,
        episodes=config.eval_episodes,
        demo_placement=demo.placement,
        schedule=schedule,
        deterministic=config.eval_deterministic,
        seed=config.seed * 1_000_003 + 17,
        title=f"{config.run_name}",
        on_evaluation=lambda: (_save_model(model, run_dir / MODEL_FILE), _save_state(run_dir, rewarder, schedule)),
        # a method without waypoints is measured against the demo's boxes as they start (none grows)
        rewarder=rewarder if rewarder is not None else build_rewarder(config, demo),
        on_best=save_best,
        demo_starts=starts,
        full_episodes=config.eval_full_episodes,
    )
    progress = ProgressCallback(config.steps, schedule, enabled=config.progress, demo_starts=starts)
    task_env = train_env.unwrapped

    def save_checkpoint() -> None:
        state = {
            "rng": capture_rng(task_env=task_env, model=model),
            "evaluation": evaluation.state_dict(),
            "progress": progress.state_dict(),
        }
        if isinstance(task_view, DemoStartWrapper):
            state["demo_starts"] = {"schedule": task_view.schedule.state_dict(), "rng": task_view.rng.bit_generator.state}
        write_checkpoint(run_dir, model=model, rewarder=rewarder, schedule=schedule, state=state)

    checkpointer = CheckpointCallback(save=save_checkpoint, every=config.checkpoint_freq, evaluation=evaluation)
    # the checkpointer comes first: at a rollout's start it sees the state before any other callback acts
    callbacks: list[Any] = [checkpointer, evaluation, progress]
    if schedule is not None:
        callbacks.append(KnowledgeExpansionCallback(schedule))
    if starts is not None and config.demo_start_target_entropy is not None:
        callbacks.append(DemoStartEntropyCallback(starts, config.demo_start_target_entropy))
    if rewarder is not None:
        callbacks.append(WaypointLoggingCallback(rewarder))
    if checkpoint is not None:
        state = checkpoint.read_state()
        evaluation.load_state_dict(state["evaluation"])
        _forget_stale_best(run_dir, evaluation)
        progress.load_state_dict(state["progress"])
        if isinstance(task_view, DemoStartWrapper) and "demo_starts" in state:
            task_view.schedule.load_state_dict(state["demo_starts"]["schedule"])
            task_view.rng.bit_generator.state = state["demo_starts"]["rng"]
        # last before learn(): its first reset draws the placement from the restored generator
        restore_rng(state["rng"], task_env=task_env, model=model)
    aborted = False
    with _stop_on_signals(checkpointer):
        try:
            model.learn(
                total_timesteps=config.steps - model.num_timesteps, callback=CallbackList(callbacks),
                tb_log_name="run", reset_num_timesteps=checkpoint is None, progress_bar=False,
            )
        except KeyboardInterrupt:
            aborted = True  # a second interrupt: keep the last complete checkpoint, save what was learned below
    interrupted = aborted or checkpointer.stopped_at is not None
    stopped = find_checkpoint(run_dir) if checkpointer.stopped_at is not None else None
    if stopped is not None and stopped.timesteps == checkpointer.stopped_at:
        # the checkpoint of the stop is the consistent state: make the run folder's files agree with
        # it (the env took one more step after it, which may have moved the rewarder and sigma)
        for name, suffix in ((MODEL_FILE, ".zip"), (REWARDER_FILE, ".npz"), (CURRICULUM_FILE, ".json")):
            if stopped.has(name):  # the run folder's names are the checkpoint's
                with atomic_path(run_dir / name, suffix=suffix) as tmp:
                    shutil.copyfile(stopped.path / name, tmp)
    else:  # finished, or stopped before its first step (nothing to checkpoint)
        _save_model(model, run_dir / MODEL_FILE)
        _save_state(run_dir, rewarder, schedule)
    timesteps = checkpointer.stopped_at if checkpointer.stopped_at is not None else int(model.num_timesteps)
    evaluations = evaluation.rows
    last = evaluations[-1] if evaluations else {}  # none: interrupted twice during the first evaluation
    summary = {
        "interrupted": interrupted,
        "run_name": config.run_name,
        "timesteps": timesteps,
        "final_success_demo": last.get("success_demo"),
        "final_success_sigma": last.get("success_sigma"),
        "steps_to_80pct_demo": steps_to_success(evaluations, 0.8),
        "final_sigma": schedule.sigma if schedule else 0.0,
        "best_waypoint": evaluation.best_waypoint,
        "best_evaluation": evaluation.best_row,
        "final_eval_best_waypoint": last.get("eval_best_waypoint"),
        "final_eval_mean_best_waypoint": last.get("eval_mean_best_waypoint"),
        "num_waypoints": demo.num_states,
        "wall_time_s": last.get("wall_time"),
        "resumed_from_step": checkpoint.timesteps if checkpoint is not None else None,
    }
    if not interrupted and config.keep_checkpoint:
        # after learn() the model, its buffer and its step count agree, as at a rollout's start;
        # written before the summary, so a run killed in between resumes from it and only finishes
        save_checkpoint()
    write_json_atomic(run_dir / SUMMARY_FILE, summary)
    if not interrupted and not config.keep_checkpoint:
        remove_checkpoints(run_dir)  # it holds the replay buffer; only --keep-checkpoint lets a finished run go on
    if interrupted:
        raise KeyboardInterrupt(
            f"training interrupted at step {timesteps}; resume with `wayex train --resume {run_dir}`"
        )
    return RunResult(
        run_dir=run_dir, final_success_demo=summary["final_success_demo"], evaluations=evaluations,
        resumed_from_step=summary["resumed_from_step"],
    )


def _load_checkpoint(
    checkpoint: Checkpoint, method: Any, config: TrainConfig, vec_env: Any,
    rewarder: WaypointRewarder | None, schedule: SigmaSchedule | None, run_dir: Path,
) -> Any:
    """The model, its replay buffer and the rewarder and curriculum state of a checkpoint."""
    cls = training_class(method, config)  # the class train() built: --fast-update's CriticTargetSAC included
    # force_reset (SB3's default with an env): the env starts a new episode, see docs/design.md
    model = cls.load(checkpoint.path / ckpt.MODEL_FILE, env=vec_env, device=config.device)
    # load() reseeds the model and asks the vec env to reseed its env at the next reset (SB3's
    # set_random_seed): that reset would replace the placement and np_random generators that
    # restore_rng puts back, so the first episode after a resume draws from the restored ones
    vec_env._reset_seeds()
    model.load_replay_buffer(checkpoint.path / ckpt.BUFFER_FILE, truncate_last_traj=True)
    capacity = replay_capacity(config)
    if capacity > model.replay_buffer.buffer_size:  # trained on past the budget it was built for
        grow_replay_buffer(model.replay_buffer, capacity)
        model.buffer_size = capacity
    model.tensorboard_log = str(run_dir / "tb")  # the folder may have moved since
    if rewarder is not None:
        if not checkpoint.has(ckpt.REWARDER_FILE):
            raise RunFolderError(f"{str(checkpoint.path)!r} has no rewarder state: it was not written by a WayEx run")
        _restore_rewarder(rewarder, checkpoint.path / ckpt.REWARDER_FILE)
    if schedule is not None and checkpoint.has(ckpt.CURRICULUM_FILE):
        schedule.load_state_dict(json.loads((checkpoint.path / ckpt.CURRICULUM_FILE).read_text()))
    return model


def steps_to_success(evaluations: list[dict[str, float]], level: float, key: str = "success_demo") -> int | None:
    """First evaluated step count at which ``key`` reached ``level`` (None: never)."""
    for row in evaluations:
        if row[key] >= level:
            return int(row["timesteps"])
    return None


def _forget_stale_best(run_dir: Path, evaluation: EvaluationCallback) -> None:
    """After a resume: keep the best policy's files only if they are the checkpoint's best.

    A run killed after an evaluation that set a new best but before the checkpoint that follows
    it has best files from an evaluation the resumed run drops (and evaluates again). They are
    removed, and the next evaluation sets the best anew.
    """
    saved = json.loads((run_dir / BEST_FILE).read_text()) if (run_dir / BEST_FILE).is_file() else None
    if evaluation.best_row is None or saved is None or int(saved["timesteps"]) != int(evaluation.best_row["timesteps"]):
        for name in (BEST_FILE, BEST_MODEL_FILE, BEST_REWARDER_FILE):
            (run_dir / name).unlink(missing_ok=True)
        evaluation.best_row = None


def _save_model(model: Any, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.partial.zip")
    model.save(tmp)
    tmp.replace(path)


def load_run(run_dir: str | Path, *, best: bool = False) -> tuple[TrainConfig, Any, Demonstration]:
    """Config, trained model and demonstration of a finished run folder.

    The model acts on the task env's observations (a HER model comes wrapped in
    :class:`~wayex.methods.FlatObservationPolicy`).

    :param run_dir: the run folder.
    :param best: load the best policy the evaluations saw (``best_model.zip``, with the waypoint
        thresholds it acted with) instead of the last one.
    :raises RunFolderError: if the folder is not a finished wayex run, or has no best policy.
    """
    import yaml

    folder = Path(run_dir)
    model_file = BEST_MODEL_FILE if best else MODEL_FILE
    for name in (CONFIG_FILE, model_file, DEMO_FILE):
        if not (folder / name).is_file():
            what = "holds no best policy (a run trained before best_model.zip was kept)" if name == BEST_MODEL_FILE else (
                "is not a finished wayex run folder")
            raise RunFolderError(f"{str(folder)!r} {what}: {name} is missing")
    config = TrainConfig.from_dict(yaml.safe_load((folder / CONFIG_FILE).read_text()))
    demo = _run_demos(folder, config.task)[0]
    method = get_method(config.method)
    cls = training_class(method, config)
    if method.goal_conditioned:
        # SB3 rebuilds a HerReplayBuffer at load, which needs the env's compute_reward
        entry = get_task(config.task)
        env = DummyVecEnv([lambda: wrap_env(method, entry.make_env(seed=config.seed), entry.spec)])
        model: Any = FlatObservationPolicy(cls.load(folder / model_file, env=env, device="cpu"), entry.spec.goal_layout)
    else:
        model = cls.load(folder / model_file, device="cpu")
    if config.observe_waypoints:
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
        _restore_rewarder(rewarder, state)
    return rewarder


def read_summary(run_dir: str | Path) -> dict[str, Any]:
    """``summary.json`` of a run."""
    return json.loads((Path(run_dir) / SUMMARY_FILE).read_text())
