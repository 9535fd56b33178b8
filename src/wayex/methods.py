"""Every method wayex trains, and what each needs: the registry behind ``--method`` and Table I.

A method is a recipe: which reward the env pays, which algorithm and replay buffer learn from it,
whether demonstration transitions are put in the buffer first, and whether the policy is
pre-trained on them. ``wayex methods`` prints the registry; the paper's Table I is its
``requires_action_space`` / ``requires_pretraining`` / ``expert_demos`` columns. The keyword
arguments a method's model is built with live in :mod:`wayex.method_building`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import gymnasium as gym
import numpy as np

from wayex.demo import Demonstration
from wayex.errors import ConfigError
from wayex.method_building import (  # noqa: F401  (re-exported)
    CROSSQ_ADAM_BETAS,
    ENTROPY_ALGORITHMS,
    algorithm_kwargs,
    has_entropy_term,
    network_architecture,
    replay_capacity,
)
from wayex.tasks.base import TaskSpec

if TYPE_CHECKING:
    from wayex.training.config import TrainConfig

RewardKind = Literal["sparse", "dense", "waypoint"]
ALGORITHMS = ("sac", "td3", "ddpg", "tqc", "crossq")
"""Off-policy algorithms that carry WayEx (``--algo``)."""


@dataclass(frozen=True, kw_only=True)
class MethodSpec:
    """One entry of the registry.

    >>> get_method("sac-mcac").requires_action_space, get_method("wayex").requires_action_space
    (True, False)
    """

    name: str
    """What users type after ``--method``."""
    label: str
    """The paper's name (Table I, Figs. 4-6)."""
    summary: str
    """One line on what it is."""
    reward: RewardKind
    """What the env pays: the sparse task reward, the task's dense reward, or the sparse reward with
    waypoint values for the WayEx target."""
    learns_from_demo_transitions: bool = False
    """Demonstration transitions (observations and actions) go into the replay buffer before training."""
    pretraining: bool = False
    """The policy and critics are trained offline on the demonstrations before going online."""
    monte_carlo_target: bool = False
    """The critic target is lower-bounded by Monte-Carlo returns (MCAC)."""
    goal_conditioned: bool = False
    """Needs the task's goal-conditioned view and relabels goals in hindsight (HER)."""
    uses_waypoints: bool = False
    """Learns from one state-only demonstration through the waypoint reward (WayEx)."""

    @property
    def requires_action_space(self) -> bool:
        """Table I, row 1: whether the demonstrations must hold the expert's actions."""
        return self.learns_from_demo_transitions

    @property
    def requires_pretraining(self) -> bool:
        """Table I, row 2."""
        return self.pretraining

    @property
    def expert_demos(self) -> str:
        """Table I, row 3: how many expert demonstrations it takes."""
        if self.uses_waypoints:
            return "1"
        return "1 or 100" if self.learns_from_demo_transitions else "0"

    def check_demos(self, count: int) -> None:
        """Refuse a number of demonstrations the method cannot use.

        :param count: the ``--demos`` value.
        :raises WayexError: with what to use instead.
        """
        if count < 1:
            raise ConfigError(f"--demos must be >= 1, got {count}")
        if not self.learns_from_demo_transitions and count != 1:
            what = "learns from one state-only demonstration" if self.uses_waypoints else "uses no demonstration (only its start and goal)"
            raise ConfigError(
                f"--demos {count}: {self.name} {what}; --demos applies to "
                f"{', '.join(m.name for m in METHODS.values() if m.learns_from_demo_transitions)}"
            )


METHODS: dict[str, MethodSpec] = {
    spec.name: spec
    for spec in (
        MethodSpec(name="sac-sparse", label="SAC (S)", summary="SAC on the sparse task reward alone", reward="sparse"),
        MethodSpec(name="sac-dense", label="SAC (D)", summary="SAC on the task's own dense reward", reward="dense"),
        MethodSpec(
            name="her", label="HER", summary="SAC with hindsight goal relabelling (SB3 HerReplayBuffer)",
            reward="sparse", goal_conditioned=True,
        ),
        MethodSpec(
            name="sac-rb", label="SAC + RB", summary="SAC whose replay buffer starts with the demo transitions",
            reward="sparse", learns_from_demo_transitions=True,
        ),
        MethodSpec(
            name="sac-mcac", label="SAC + MCAC",
            summary="SAC with y = max(Bellman target, Monte-Carlo return), demos in the buffer",
            reward="sparse", learns_from_demo_transitions=True, monte_carlo_target=True,
        ),
        MethodSpec(
            name="awac", label="AWAC", summary="advantage-weighted actor-critic, pre-trained on the demos, then online",
            reward="sparse", learns_from_demo_transitions=True, pretraining=True,
        ),
        MethodSpec(
            name="awac-mcac", label="AWAC + MCAC", summary="AWAC with the MCAC target",
            reward="sparse", learns_from_demo_transitions=True, pretraining=True, monte_carlo_target=True,
        ),
        MethodSpec(
            name="wayex", label="WayEx", summary="ours: waypoint values from one state-only demo bound the critic",
            reward="waypoint", uses_waypoints=True,
        ),
    )
}


def method_names() -> list[str]:
    """Every method, in the paper's order."""
    return list(METHODS)


def get_method(name: str) -> MethodSpec:
    """Look a method up by name.

    :raises WayexError: for an unknown name, listing the known ones.
    """
    try:
        return METHODS[name]
    except KeyError:
        raise ConfigError(f"unknown method {name!r}; known methods: {', '.join(METHODS)} (see `wayex methods`)") from None


def table_one() -> list[dict[str, str]]:
    """The paper's Table I, computed from the registry: one row per method."""
    mark = {True: "yes", False: "no"}
    return [
        {
            "method": spec.name,
            "label": spec.label,
            "requires action space": mark[spec.requires_action_space],
            "requires pre-training": mark[spec.requires_pretraining],
            "expert demos": spec.expert_demos,
            "reward": spec.reward,
        }
        for spec in METHODS.values()
    ]


def check_algo(method: MethodSpec, algo: str) -> None:
    """Refuse an ``--algo`` the method is not defined on.

    :raises ConfigError: naming what is allowed.
    """
    if algo not in ALGORITHMS:
        raise ConfigError(f"unknown --algo {algo!r}; choose one of {', '.join(ALGORITHMS)}")
    if not method.uses_waypoints and algo != "sac":
        raise ConfigError(f"--algo {algo}: {method.name} is defined on {'AWAC' if method.pretraining else 'SAC'}; --algo applies to wayex")


def model_class(method: MethodSpec, algo: str = "sac") -> type:
    """The SB3 class that trains (and loads) a method.

    :param method: a registered method.
    :param algo: the off-policy algorithm under WayEx (baselines are defined on SAC or AWAC).
    """
    check_algo(method, algo)
    if method.uses_waypoints:
        from wayex.algorithms import WayExCrossQ, WayExDDPG, WayExSAC, WayExTD3, WayExTQC

        return {"sac": WayExSAC, "td3": WayExTD3, "ddpg": WayExDDPG, "tqc": WayExTQC, "crossq": WayExCrossQ}[algo]
    if method.pretraining:
        from wayex.algorithms.awac import AWAC

        return AWAC
    if method.monte_carlo_target:
        from wayex.algorithms.mcac import MCACSAC

        return MCACSAC
    from stable_baselines3 import SAC

    return SAC


def training_class(method: MethodSpec, config: TrainConfig) -> type:
    """The class a run trains, saves and loads with: :func:`model_class`, or SB3's SAC's twin.

    ``--fast-update`` and ``--noise-color`` train the plain-SAC methods with
    :class:`~wayex.algorithms.sac_loop.CriticTargetSAC` (SB3's SAC has neither). Building,
    resuming and loading a run all go through here, so that a resumed run keeps the update it was
    started with rather than falling back to SB3's SAC.

    :param method: a registered method.
    :param config: the run's :class:`~wayex.training.TrainConfig` (its agent's ``algo``, ``fast_update`` and ``noise_color``).
    """
    agent = config.agent
    cls = model_class(method, agent.algo)
    if agent.fast_update or agent.noise_color > 0:
        from stable_baselines3 import SAC

        from wayex.algorithms.sac_loop import CriticTargetSAC

        return CriticTargetSAC if cls is SAC else cls
    return cls


def wrap_env(
    method: MethodSpec, env: gym.Env, task: TaskSpec, rewarder: Any | None = None, *, observe_waypoints: bool = False
) -> gym.Env:
    """The training env of a method: the task env with the method's reward and observation view.

    :param method: a registered method.
    :param env: the task env.
    :param task: its spec.
    :param rewarder: the waypoint rewarder (WayEx only).
    :param observe_waypoints: append the waypoint score to the observations (WayEx only).
    """
    from wayex.wrappers import DenseRewardWrapper, GoalConditionedView, WaypointObservationWrapper, WaypointRewardWrapper

    if observe_waypoints and not method.uses_waypoints:
        raise ConfigError(f"--observe-waypoints needs a waypoint rewarder, and {method.name} has none (use --method wayex)")
    if method.uses_waypoints:
        if rewarder is None:
            raise ValueError("wayex needs a waypoint rewarder")
        scored = WaypointRewardWrapper(env, rewarder)
        return WaypointObservationWrapper(scored, rewarder) if observe_waypoints else scored
    if method.reward == "dense":
        return DenseRewardWrapper(env, episode_length=task.episode_length)
    if method.goal_conditioned:
        return GoalConditionedView(env, goal_layout(method, task))
    return env


def goal_layout(method: MethodSpec, task: TaskSpec) -> Any:
    """The task's goal-conditioned layout, or a clear error where it has none."""
    if task.goal_layout is None:
        raise ConfigError(f"{method.name} needs a goal-conditioned view of the task, and {task.task_id!r} has none")
    return task.goal_layout


def check_task(method: MethodSpec, task: TaskSpec, config: TrainConfig) -> None:
    """Refuse a task / option combination the method cannot train on, before anything is written.

    :raises ConfigError: saying what to change.
    """
    scale = config.reward.feature_scale
    if scale is not None and method.uses_waypoints:
        if len(scale) != task.num_features:
            raise ConfigError(
                f"--feature-scale gives {len(scale)} weights; {task.task_id} has {task.num_features} features "
                f"({', '.join(task.feature_names)})"
            )
        if not all(math.isfinite(w) and w > 0 for w in scale):
            raise ConfigError(f"--feature-scale weights must be finite and > 0, got {list(scale)}")
    if method.goal_conditioned:
        goal_layout(method, task)
        if config.agent.learning_starts <= task.episode_length:
            raise ConfigError(
                f"{method.name} relabels finished episodes only: --learning-starts must exceed the episode "
                f"length of {task.task_id} ({task.episode_length}), got {config.agent.learning_starts}"
            )


def build_model(method: MethodSpec, config: TrainConfig, env: Any, demos: Sequence[Demonstration], *, tensorboard_log: str | None) -> Any:
    """The method's model, with its buffer seeded and its pre-training done.

    :param method: a registered method.
    :param config: the run's :class:`~wayex.training.TrainConfig`.
    :param env: the (vectorised) training env from :func:`wrap_env`.
    :param demos: the run's demonstrations (the methods that read transitions use them all).
    :param tensorboard_log: TensorBoard folder.
    """
    cls = training_class(method, config)
    policy = "MultiInputPolicy" if method.goal_conditioned else "MlpPolicy"
    kwargs = algorithm_kwargs(method, config, config.agent.algo)
    if method.learns_from_demo_transitions:
        # room for the demo transitions next to the online ones: with --buffer-size >= --steps none is overwritten
        kwargs["buffer_size"] += sum(len(demo.actions) for demo in demos if demo.actions is not None)
    if config.agent.algo in ("td3", "ddpg"):
        from stable_baselines3.common.noise import NormalActionNoise

        size = int(np.prod(env.action_space.shape))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(size), np.full(size, config.agent.action_noise))
    model = cls(policy, env, tensorboard_log=tensorboard_log, **kwargs)
    if method.learns_from_demo_transitions:
        from wayex.algorithms.demo_transitions import add_demonstrations

        add_demonstrations(model.replay_buffer, demos, method=method.name)
    if method.pretraining and config.agent.pretrain_steps > 0:
        model.pretrain(config.agent.pretrain_steps)
    return model


class FlatObservationPolicy:
    """Lets a goal-conditioned (HER) model act on the task env's flat observations.

    :param model: an SB3 model trained on :class:`~wayex.wrappers.GoalConditionedView`.
    :param layout: the task's goal layout.
    """

    def __init__(self, model: Any, layout: Any) -> None:
        self.model = model
        self.layout = layout

    def predict(self, observation: Any, deterministic: bool = False) -> Any:
        view = {
            "observation": observation[..., self.layout.observation],
            "achieved_goal": observation[..., self.layout.achieved_goal],
            "desired_goal": observation[..., self.layout.desired_goal],
        }
        return self.model.predict(view, deterministic=deterministic)
