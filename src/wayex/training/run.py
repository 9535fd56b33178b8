"""One training run: (config) -> run folder. The only place that wires the parts together."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from wayex.algorithms.demo_transitions import check_demonstrations
from wayex.curriculum import ExpansionConfig, KnowledgeExpansionCallback, SigmaSchedule
from wayex.demo import Demonstration, load_demos, save_demos
from wayex.errors import DemoError, RunFolderError
from wayex.experts import record_demos
from wayex.io import write_bytes_atomic, write_json_atomic, write_yaml_atomic
from wayex.methods import FlatObservationPolicy, build_model, check_task, get_method, model_class, wrap_env
from wayex.reward import WaypointRewardConfig, WaypointRewarder
from wayex.tasks import get_task
from wayex.training.callbacks import EvaluationCallback, ProgressCallback, WaypointLoggingCallback
from wayex.training.config import TrainConfig

CONFIG_FILE = "config.yaml"
MODEL_FILE = "model.zip"
DEMO_FILE = "demo.npz"
REWARDER_FILE = "rewarder_state.npz"
CURRICULUM_FILE = "curriculum_state.json"
SUMMARY_FILE = "summary.json"


@dataclass(frozen=True)
class RunResult:
    """Where a run wrote its outputs, and its last evaluation."""

    run_dir: Path
    final_success_demo: float
    evaluations: list[dict[str, float]]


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


def build_rewarder(config: TrainConfig, demo: Demonstration) -> WaypointRewarder:
    """The waypoint rewarder of a run."""
    spec = get_task(config.task).spec
    reward_config = WaypointRewardConfig(
        gamma=config.gamma,
        max_episode_steps=spec.episode_length,
        initial_threshold=config.initial_threshold,
        threshold_step_multiplier=config.threshold_step_multiplier,
        threshold_growth=config.threshold_growth,
        misses_before_growth=config.misses_before_growth,
        growth_window=config.growth_window,
        max_threshold_growth=config.max_threshold_growth,
        near_value_slope=config.near_value_slope,
        inside_value_slope=config.inside_value_slope,
    )
    return WaypointRewarder(demo_features=demo.states, config=reward_config, feature_scale=np.array(spec.feature_scale))


def _save_state(run_dir: Path, rewarder: WaypointRewarder | None, schedule: SigmaSchedule | None) -> None:
    if rewarder is not None:
        write_bytes_atomic(run_dir / REWARDER_FILE, lambda handle: np.savez(handle, **rewarder.state_dict()))
    if schedule is not None:
        write_json_atomic(run_dir / CURRICULUM_FILE, schedule.state_dict())


def train(config: TrainConfig) -> RunResult:
    """Train one run and write its folder.

    Folder contents: ``config.yaml``, ``demo.npz`` (the demonstration used), ``model.zip``
    (SB3 format), ``rewarder_state.npz``, ``curriculum_state.json``, ``evaluations.csv``,
    ``learning_curve.png``, ``summary.json`` and TensorBoard logs in ``tb/``.

    :param config: the run's configuration.
    """
    entry = get_task(config.task)
    spec = entry.spec
    method = get_method(config.method)
    run_dir = check_run_dir(config)
    demo, demos = resolve_demos(config)
    demo.check_task(config.task, spec.feature_names)
    check_task(method, spec, config)
    train_env = entry.make_env(seed=config.seed)
    if method.learns_from_demo_transitions:  # refuse state-only or foreign demos before anything is written
        try:
            check_demonstrations(
                demos, obs_shape=train_env.observation_space.shape,
                action_dim=int(np.prod(train_env.action_space.shape)), method=method.name,
            )
        except DemoError:
            train_env.close()
            raise
    run_dir.mkdir(parents=True, exist_ok=True)
    if config.torch_threads is not None:
        th.set_num_threads(config.torch_threads)
    write_yaml_atomic(run_dir / CONFIG_FILE, config.to_dict())
    # the demo that gives the start/goal comes first: load_run reads demonstration 0
    save_demos(run_dir / DEMO_FILE, [demo] + [d for d in demos if d is not demo])

    train_env.set_placement("demo", demo.placement)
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
    wrapped = wrap_env(method, train_env, spec, rewarder)
    vec_env = DummyVecEnv([lambda: Monitor(wrapped)])
    vec_env.seed(config.seed)
    model: Any = build_model(method, config, vec_env, demos, tensorboard_log=str(run_dir / "tb"))

    eval_env = entry.make_env(seed=config.seed + 1)
    callbacks: list[Any] = [
        EvaluationCallback(
            eval_env=eval_env,
            policy=FlatObservationPolicy(model, spec.goal_layout) if method.goal_conditioned else None,
            run_dir=run_dir,
            eval_freq=config.eval_freq,
            episodes=config.eval_episodes,
            demo_placement=demo.placement,
            schedule=schedule,
            deterministic=config.eval_deterministic,
            seed=config.seed * 1_000_003 + 17,
            title=f"{config.run_name}",
            on_evaluation=lambda: (_save_model(model, run_dir / MODEL_FILE), _save_state(run_dir, rewarder, schedule)),
        ),
        ProgressCallback(config.steps, schedule, enabled=config.progress),
    ]
    if schedule is not None:
        callbacks.append(KnowledgeExpansionCallback(schedule))
    if rewarder is not None:
        callbacks.append(WaypointLoggingCallback(rewarder))
    interrupted = False
    try:
        model.learn(total_timesteps=config.steps, callback=CallbackList(callbacks), tb_log_name="run", progress_bar=False)
    except KeyboardInterrupt:
        interrupted = True  # keep what was learned: save below, then let the interrupt through
    _save_model(model, run_dir / MODEL_FILE)
    _save_state(run_dir, rewarder, schedule)
    evaluations = callbacks[0].rows
    summary = {
        "interrupted": interrupted,
        "run_name": config.run_name,
        "timesteps": int(model.num_timesteps),
        "final_success_demo": evaluations[-1]["success_demo"],
        "final_success_sigma": evaluations[-1]["success_sigma"],
        "steps_to_80pct_demo": steps_to_success(evaluations, 0.8),
        "final_sigma": schedule.sigma if schedule else 0.0,
        "best_waypoint": callbacks[0].best_waypoint,
        "num_waypoints": demo.num_states,
        "wall_time_s": evaluations[-1]["wall_time"],
    }
    write_json_atomic(run_dir / SUMMARY_FILE, summary)
    vec_env.close()
    eval_env.close()
    if interrupted:
        raise KeyboardInterrupt(f"training interrupted at step {model.num_timesteps}; model saved in {run_dir}")
    return RunResult(run_dir=run_dir, final_success_demo=summary["final_success_demo"], evaluations=evaluations)


def steps_to_success(evaluations: list[dict[str, float]], level: float, key: str = "success_demo") -> int | None:
    """First evaluated step count at which ``key`` reached ``level`` (None: never)."""
    for row in evaluations:
        if row[key] >= level:
            return int(row["timesteps"])
    return None


def _save_model(model: Any, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.partial.zip")
    model.save(tmp)
    tmp.replace(path)


def load_run(run_dir: str | Path) -> tuple[TrainConfig, Any, Demonstration]:
    """Config, trained model and demonstration of a finished run folder.

    The model acts on the task env's observations (a HER model comes wrapped in
    :class:`~wayex.methods.FlatObservationPolicy`).

    :raises RunFolderError: if the folder is not a finished wayex run.
    """
    import yaml

    folder = Path(run_dir)
    for name in (CONFIG_FILE, MODEL_FILE, DEMO_FILE):
        if not (folder / name).is_file():
            raise RunFolderError(f"{str(folder)!r} is not a finished wayex run folder: {name} is missing")
    config = TrainConfig.from_dict(yaml.safe_load((folder / CONFIG_FILE).read_text()))
    method = get_method(config.method)
    cls = model_class(method, config.algo)
    if method.goal_conditioned:
        # SB3 rebuilds a HerReplayBuffer at load, which needs the env's compute_reward
        entry = get_task(config.task)
        env = DummyVecEnv([lambda: wrap_env(method, entry.make_env(seed=config.seed), entry.spec)])
        model: Any = FlatObservationPolicy(cls.load(folder / MODEL_FILE, env=env, device="cpu"), entry.spec.goal_layout)
    else:
        model = cls.load(folder / MODEL_FILE, device="cpu")
    demo = load_demos(folder / DEMO_FILE, task_id=config.task)[0]
    return config, model, demo


def read_summary(run_dir: str | Path) -> dict[str, Any]:
    """``summary.json`` of a run."""
    return json.loads((Path(run_dir) / SUMMARY_FILE).read_text())
