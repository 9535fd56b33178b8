"""config -> :class:`Run`: the demo, the rewarder, the env stack, the model, the curricula and the
callbacks of one run, built and checked before anything is written to its folder."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from wayex.algorithms.buffer_growth import grow_replay_buffer
from wayex.algorithms.demo_transitions import check_demonstrations
from wayex.demo import Demonstration, load_demos
from wayex.errors import ConfigError, DemoError, RunFolderError
from wayex.experts import record_demos
from wayex.methods import FlatObservationPolicy, build_model, check_task, get_method, replay_capacity, training_class, wrap_env
from wayex.method_building import loaded_model_kwargs
from wayex.reward import WaypointRewarder
from wayex.tasks import get_task
from wayex.wrappers import WaypointObservationPolicy
import wayex.training.checkpoint as ckpt
from wayex.training.callbacks import CheckpointCallback, EvaluationCallback, ProgressCallback, WaypointLoggingCallback
from wayex.training.checkpoint import Checkpoint, load_components, save_components
from wayex.training.config import TrainConfig
from wayex.training.curricula import Curriculum, Stateful, build_curricula, demo_start_schedule, forward_pool, sigma_schedule
from wayex.training.folder import (
    BEST_FILE, BEST_MODEL_FILE, BEST_REWARDER_FILE, DEMO_FILE, MODEL_FILE, REWARDER_FILE, TB_DIR, RunFolder, restore_rewarder,
)


@dataclass(kw_only=True, eq=False)
class Run:
    """Everything one training run is made of (:func:`assemble`), its state restored where it resumes."""

    config: TrainConfig
    folder: RunFolder
    demo: Demonstration
    """The demonstration that gives the start/goal (and WayEx's waypoints)."""
    demos: list[Demonstration]
    """The demonstrations the methods learning from demo transitions read (``demo`` first in the run folder)."""
    own_demos: bool
    """The demonstrations came from the run folder's ``demo.npz`` (nothing to write)."""
    task_env: Any
    """The unwrapped training task env."""
    rewarder: WaypointRewarder | None
    curricula: list[Curriculum]
    model: Any
    checkpoint: Checkpoint | None
    """The checkpoint it resumes from (None: it trains from step 0)."""
    evaluation: EvaluationCallback
    progress: ProgressCallback
    checkpointer: CheckpointCallback = field(init=False)

    def __post_init__(self) -> None:
        self.checkpointer = CheckpointCallback(save=self.save_checkpoint, every=self.config.run.checkpoint_freq,
                                               evaluation=self.evaluation)

    @property
    def parts(self) -> list[Stateful]:
        """What a checkpoint keeps besides the model, its buffer, the rewarder and the RNGs."""
        return [self.evaluation, self.progress, *self.curricula]

    @property
    def folder_files(self) -> list[str]:
        """The run folder's files of the latest state (each also in a checkpoint, under the same name)."""
        names = [MODEL_FILE] + ([REWARDER_FILE] if self.rewarder is not None else [])
        return names + [part.state_file for part in self.curricula if part.state_file is not None]

    def callbacks(self) -> list[BaseCallback]:
        """The SB3 callbacks of ``learn()``, in the order they run."""
        # the checkpointer comes first: at a rollout's start it sees the state before any other callback acts
        callbacks: list[BaseCallback] = [self.checkpointer, self.evaluation, self.progress]
        for curriculum in self.curricula:
            callbacks.extend(curriculum.callbacks())
        if self.rewarder is not None:
            callbacks.append(WaypointLoggingCallback(self.rewarder))
        return callbacks

    def save_latest(self) -> None:
        """Write the model, the rewarder's state and the curricula's state files into the run folder."""
        save_latest(self.folder, model=self.model, rewarder=self.rewarder, curricula=self.curricula)

    def save_checkpoint(self) -> None:
        """Write a complete checkpoint of the run (between two SB3 rollouts: see :class:`CheckpointCallback`)."""
        save_components(self.folder.path, model=self.model, rewarder=self.rewarder, task_env=self.task_env, parts=self.parts,
                        config=self.config.to_dict())  # a resume compares config.yaml with it


def save_latest(folder: RunFolder, *, model: Any, rewarder: WaypointRewarder | None, curricula: list[Curriculum]) -> None:
    """Write a run's latest state into its folder: the model, the rewarder's state, the curricula's state files.

    :param folder: the run folder.
    :param model: the SB3 model.
    :param rewarder: the waypoint rewarder, or None.
    :param curricula: the run's curricula.
    """
    # together: an evaluation's files all come from one state, even where the disk fills up among them
    files = {part.state_file: part.state_dict() for part in curricula if part.state_file is not None}
    folder.save_policy(model, rewarder, json_files=files)


def resolve_demos(config: TrainConfig) -> tuple[Demonstration, list[Demonstration]]:
    """The demonstrations a run uses, loaded from ``config.demo.path`` or recorded now.

    :param config: the run's config.
    :return: the one that gives the start/goal (and WayEx's waypoints), and the ``config.demo.count``
        that the methods learning from demo transitions read.
    """
    spec = get_task(config.task).spec
    settings = config.demo
    wanted = settings.count if get_method(config.method).learns_from_demo_transitions else 1
    if settings.path is None:
        seed = config.seed if settings.seed is None else settings.seed
        demos = record_demos(config.task, episodes=max(wanted, settings.index + 1), seed=seed)
    else:
        demos = load_demos(settings.path, task_id=config.task, feature_names=spec.feature_names)
        if settings.index >= len(demos):
            raise DemoError(f"{settings.path!r} holds {len(demos)} demonstrations; --demo-index {settings.index} is out of range")
        if len(demos) < wanted:
            raise DemoError(f"{settings.path!r} holds {len(demos)} demonstrations; --demos {wanted} asks for more")
    demo = demos[settings.index]
    if demo.placement is None:
        raise DemoError(f"{settings.path or 'the recorded demo'}: demonstration {settings.index} has no start/goal placement, which training needs")
    return demo, demos[:wanted]


def run_demos(run_dir: Path, task: str) -> list[Demonstration]:
    """The demonstrations a run folder was trained with, checked against the task's features now.

    :param run_dir: the run folder.
    :param task: its task.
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


def build_rewarder(config: TrainConfig, demo: Demonstration) -> WaypointRewarder:
    """The waypoint rewarder of a run.

    :param config: the run's config.
    :param demo: the demonstration that gives the waypoints.
    """
    spec = get_task(config.task).spec
    reward_config = config.waypoint_reward_config(episode_length=spec.episode_length)
    scale = config.reward.feature_scale if config.reward.feature_scale is not None else spec.feature_scale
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
    if config.reward.observe_waypoints:
        if rewarder is None:
            raise ValueError("observe_waypoints needs the run's rewarder")
        return WaypointObservationPolicy(model, rewarder, env.unwrapped.features)
    return None


def _check_device(device: str) -> None:
    if device == "auto":  # SB3's own: CUDA where there is one
        return
    try:
        th.device(device)
    except (RuntimeError, TypeError):
        raise ConfigError(f"--device {device!r} is no torch device: give auto, cpu, cuda, cuda:N or mps") from None


def load_checkpoint_model(checkpoint: Checkpoint, method: Any, config: TrainConfig, vec_env: Any, folder: RunFolder) -> Any:
    """The model of a checkpoint, with its replay buffer.

    :param checkpoint: the checkpoint.
    :param method: the run's method.
    :param config: the run's config.
    :param vec_env: the run's training vec env.
    :param folder: the run folder (its TensorBoard logs).
    """
    cls = training_class(method, config)  # the class train() built: --fast-update's CriticTargetSAC included
    # force_reset (SB3's default with an env): the env starts a new episode, see docs/design.md
    # the settings a branch may change come from the config; on a plain resume they are the file's own
    model = cls.load(checkpoint.path / ckpt.MODEL_FILE, env=vec_env, device=config.agent.device,
                     **loaded_model_kwargs(method, config, config.agent.algo, action_size=int(np.prod(vec_env.action_space.shape))))
    # load() reseeds the model and asks the vec env to reseed its env at the next reset (SB3's
    # set_random_seed): that reset would replace the placement and np_random generators that
    # restore_rng puts back, so the first episode after a resume draws from the restored ones
    vec_env._reset_seeds()
    model.load_replay_buffer(checkpoint.path / ckpt.BUFFER_FILE, truncate_last_traj=True)
    capacity = replay_capacity(config)
    if capacity > model.replay_buffer.buffer_size:  # trained on past the budget it was built for
        grow_replay_buffer(model.replay_buffer, capacity)
        model.buffer_size = capacity
    model.tensorboard_log = str(folder.path / TB_DIR)  # the folder may have moved since
    return model


def assemble(
    config: TrainConfig, folder: RunFolder, *, checkpoint: Checkpoint | None, own_demos: bool, closing: contextlib.ExitStack,
) -> Run:
    """Build a run, and restore its state from ``checkpoint``: every check of the config, the demo,
    the task and the model runs here, and nothing is written to the folder.

    :param config: the run's config.
    :param folder: the run folder (locked).
    :param checkpoint: the checkpoint to resume from, or None to train from step 0.
    :param own_demos: take the demonstrations from the folder's ``demo.npz`` instead of ``config.demo``.
    :param closing: closes the envs on every way out (a raise included).
    """
    entry = get_task(config.task)
    spec = entry.spec
    method = get_method(config.method)
    _check_device(config.agent.device)
    if own_demos:
        demos = run_demos(folder.path, config.task)
        demo = demos[0]
    else:
        demo, demos = resolve_demos(config)
    demo.check_task(config.task, spec.feature_names)
    check_task(method, spec, config)
    train_env = entry.make_env(seed=config.seed)
    closing.callback(train_env.close)  # it is also the vec env's only env: that one is never closed itself
    if method.learns_from_demo_transitions:  # refuse state-only or foreign demos
        check_demonstrations(
            demos, obs_shape=train_env.observation_space.shape,
            action_dim=int(np.prod(train_env.action_space.shape)), method=method.name,
        )
    curricula = build_curricula(config, demo, train_env)  # refuses a demo without simulator states
    if config.agent.torch_threads is not None:
        th.set_num_threads(config.agent.torch_threads)
    train_env.set_placement("demo", demo.placement)
    rewarder = build_rewarder(config, demo) if method.uses_waypoints else None
    task_view: Any = train_env
    for curriculum in curricula:
        task_view = curriculum.wrap_env(task_view)
    wrapped = wrap_env(method, task_view, spec, rewarder, observe_waypoints=config.reward.observe_waypoints)
    vec_env = DummyVecEnv([lambda: Monitor(wrapped)])
    if checkpoint is None:
        vec_env.seed(config.seed)
        model = build_model(method, config, vec_env, demos, tensorboard_log=str(folder.path / TB_DIR))
    else:
        model = load_checkpoint_model(checkpoint, method, config, vec_env, folder)
        if rewarder is not None:
            if not checkpoint.has(ckpt.REWARDER_FILE):
                raise RunFolderError(f"{str(checkpoint.path)!r} has no rewarder state: it was not written by a WayEx run")
            restore_rewarder(rewarder, checkpoint.path / ckpt.REWARDER_FILE)

    eval_env = entry.make_env(seed=config.seed + 1)
    closing.callback(eval_env.close)
    if config.expansion is not None:  # the evaluations at sigma place as the training episodes do
        eval_env.set_sigma_unit(config.expansion.sigma_unit)

    def save_best(row: dict[str, float]) -> None:
        # best.json last: it names the evaluation that the files beside it belong to, so it goes only
        # once both are written (a full disk in between leaves the earlier best whole, best.json included)
        folder.save_policy(model, rewarder, model_name=BEST_MODEL_FILE, rewarder_name=BEST_REWARDER_FILE,
                           before_replace=lambda: (folder.path / BEST_FILE).unlink(missing_ok=True))
        folder.write_json(BEST_FILE, row)

    schedule, starts, pool = sigma_schedule(curricula), demo_start_schedule(curricula), forward_pool(curricula)
    evaluation = EvaluationCallback(
        eval_env=eval_env,
        policy=eval_policy(model, method, spec, config, rewarder, eval_env),
        run_dir=folder.path,
        eval_freq=config.eval.freq,
        episodes=config.eval.episodes,
        demo_placement=demo.placement,
        schedule=schedule,
        deterministic=config.eval.deterministic,
        seed=config.seed * 1_000_003 + 17,
        title=f"{config.run_name}",
        on_evaluation=lambda: save_latest(folder, model=model, rewarder=rewarder, curricula=curricula),
        # a method without waypoints is measured against the demo's boxes as they start (none grows)
        rewarder=rewarder if rewarder is not None else build_rewarder(config, demo),
        on_best=save_best,
        demo_starts=starts,
        forward=pool,
        full_episodes=config.eval.full_episodes,
    )
    progress = ProgressCallback(config.steps, schedule, enabled=config.run.progress, demo_starts=starts, forward=pool)
    run = Run(
        config=config, folder=folder, demo=demo, demos=demos, own_demos=own_demos, task_env=train_env.unwrapped,
        rewarder=rewarder, curricula=curricula, model=model, checkpoint=checkpoint, evaluation=evaluation, progress=progress,
    )
    if checkpoint is not None:
        # last before learn(): the RNGs go back after every part, and learn()'s first reset draws from them
        load_components(checkpoint, parts=run.parts, task_env=run.task_env, model=model)
    return run
