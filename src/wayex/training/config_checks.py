"""The checks of a :class:`~wayex.training.TrainConfig` that span its parts (method and algorithm,
entropy, demo starts, the curricula's shares, the task's family); each part checks its own values."""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from wayex.errors import ConfigError, TaskError

if TYPE_CHECKING:
    from wayex.tasks.base import TaskSpec
    from wayex.training.config import TrainConfig


def _task_spec(task: str) -> TaskSpec | None:
    """The task's spec; None for an unknown task id (the run reports that, with the list of tasks,
    where it looks the task up)."""
    from wayex.tasks import get_task

    try:
        return get_task(task).spec
    except TaskError:
        return None


def check_train_config(config: TrainConfig) -> None:
    """Refuse a combination of settings no run can train with, naming the ``wayex train`` options.

    :param config: the config to check.
    :raises ConfigError: for the first combination at fault.
    """
    from wayex.methods import check_algo, get_method, has_entropy_term
    from wayex.presets import get_preset

    try:
        get_preset(config.preset)
    except ValueError as error:
        raise ConfigError(f"--preset: {error}") from None
    if config.steps < 1:
        raise ConfigError(f"--steps must be >= 1, got {config.steps}")
    spec = _task_spec(config.task)
    method = get_method(config.method)
    agent = config.agent
    check_algo(method, agent.algo)
    method.check_demos(config.demo.count)
    entropy = has_entropy_term(method, agent.algo)
    if (agent.target_entropy is not None or agent.ent_coef not in ("auto", "0")) and not entropy:
        raise ConfigError(f"--ent-coef and --target-entropy apply to SAC, TQC and CrossQ; {config.method} on "
                          f"{agent.algo if not method.pretraining else 'AWAC'} has no entropy term")
    if config.demo.index >= config.demo.count and method.learns_from_demo_transitions:
        raise ConfigError(
            f"--demo-index {config.demo.index}: the demo that gives the start/goal must be one of the "
            f"--demos {config.demo.count} the method learns from (index < {config.demo.count})"
        )
    if agent.noise_color > 0 and (agent.algo != "sac" or method.pretraining):
        raise ConfigError(
            f"--noise-color colors SAC's sampling noise; {config.method} on {'AWAC' if method.pretraining else agent.algo} "
            "has none to color (use --algo sac, or --action-noise for TD3/DDPG)"
        )
    starts = config.demo_starts
    if starts is not None:
        if starts.target_entropy is not None and not (entropy and agent.ent_coef == "auto"):
            raise ConfigError(
                "--demo-start-target-entropy changes the target of SAC's tuned entropy coefficient: it needs "
                f"--algo sac, tqc or crossq with --ent-coef auto (got {config.method} on {agent.algo}, --ent-coef {agent.ent_coef})"
            )
        if spec is not None and not spec.restores_simulator_states:
            raise ConfigError(
                f"--demo-starts restores the demo's simulator states, which only the Meta-World, Fetch and robosuite "
                f"tasks can do; {config.task!r} is a {spec.family} task"
            )
    if config.forward is not None and config.expansion is not None and config.expansion.full_share > 0:
        raise ConfigError(
            f"--forward-share {config.forward.share:g} and --expansion-full-share {config.expansion.full_share:g} both place "
            "training episodes from the full distribution: give one (--forward-share moves with success, the other is fixed)"
        )
    if config.target.floor_on != "every" and not method.uses_waypoints:
        raise ConfigError(f"--floor-on {config.target.floor_on} gates the waypoint floor, and {config.method} has none "
                          "(use --method wayex)")
    if config.target.mc_bound and not method.uses_waypoints:
        raise ConfigError(f"--mc-bound adds a bound to WayEx's waypoint target, and {config.method} has none "
                          "(use --method wayex, or --method sac-mcac for MCAC with the demo's actions)")
    if config.reward.retarget and not method.uses_waypoints:
        raise ConfigError(f"--retarget carries the demo's waypoints over to each episode's start, and {config.method} "
                          "has none (use --method wayex)")
    if config.reward.observe_waypoints and not method.uses_waypoints:
        raise ConfigError(f"--observe-waypoints needs a waypoint rewarder, and {config.method} has none (use --method wayex)")
    try:  # the rewarder's own checks (threshold floor, near settings), before a run folder is made
        config.waypoint_reward_config(episode_length=1)
    except ValueError as error:
        # the rewarder's config names its fields as the settings do; whole names only (threshold_growth
        # is also the tail of max_threshold_growth)
        from wayex.reward import WaypointRewardConfig
        from wayex.training.settings import option

        names = "|".join(sorted(WaypointRewardConfig.__dataclass_fields__, key=len, reverse=True))
        raise ConfigError(re.sub(rf"\b({names})\b", lambda m: option(m.group(1)), str(error))) from None
