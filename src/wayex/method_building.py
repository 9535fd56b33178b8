"""The constructor arguments of a method's model, from a run's config.

:func:`algorithm_kwargs` turns a :class:`~wayex.training.TrainConfig` into the keyword arguments
of the method's SB3 class (:func:`wayex.methods.model_class`): learning settings, replay buffer,
network widths, entropy tuning, the method's own target or pre-training options, and the fast
update. :func:`wayex.methods.build_model` builds the model with them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from wayex.methods import MethodSpec
    from wayex.training.config import AgentSettings, TrainConfig

ENTROPY_ALGORITHMS = ("sac", "tqc", "crossq")
"""The algorithms of :data:`wayex.methods.ALGORITHMS` that tune an entropy coefficient (``--ent-coef``, ``--target-entropy``)."""

CROSSQ_ADAM_BETAS = (0.5, 0.999)
"""CrossQ's Adam betas, which sb3-contrib sets only when the policy is given no ``optimizer_kwargs``."""


def has_entropy_term(method: MethodSpec, algo: str) -> bool:
    """Whether a method on ``algo`` tunes an entropy coefficient (SAC, TQC and CrossQ; not the
    methods pre-trained with AWAC, which have none).

    >>> from wayex.methods import get_method
    >>> has_entropy_term(get_method("wayex"), "sac"), has_entropy_term(get_method("wayex"), "td3"), has_entropy_term(get_method("awac"), "sac")
    (True, False, False)
    """
    return algo in ENTROPY_ALGORITHMS and not method.pretraining


def replay_capacity(config: TrainConfig) -> int:
    """Rows of a run's replay buffer: ``buffer_size``, but no more than the run's budget needs."""
    return min(config.agent.buffer_size, config.steps)


def network_architecture(agent: AgentSettings) -> list[int] | dict[str, list[int]]:
    """The policy's ``net_arch``: ``net_arch`` for actor and critics, unless the critics have their own width.

    Settings with a ``critic_net_arch`` (not None) give the critics those layers and the actor
    ``net_arch``, as SB3's ``dict(pi=..., qf=...)``; CrossQ's paper trains a [2048, 2048] critic
    with a [256, 256] actor.

    :param agent: the run's agent settings.
    """
    if agent.critic_net_arch is None:
        return list(agent.net_arch)
    return {"pi": list(agent.net_arch), "qf": list(agent.critic_net_arch)}


def algorithm_kwargs(method: MethodSpec, config: TrainConfig, algo: str) -> dict[str, Any]:
    """Constructor arguments of the method's algorithm from a :class:`~wayex.training.TrainConfig`."""
    agent = config.agent
    kwargs: dict[str, Any] = dict(
        learning_rate=agent.learning_rate,
        buffer_size=replay_capacity(config),
        learning_starts=agent.learning_starts,
        batch_size=agent.batch_size,
        tau=agent.tau,
        gamma=agent.gamma,
        policy_kwargs={"net_arch": network_architecture(agent)},
        seed=config.seed,
        device=agent.device,
        verbose=0,
    )
    if algo == "crossq":
        # CrossQ has no target networks, so no Polyak coefficient to take
        del kwargs["tau"]
    if has_entropy_term(method, algo):
        ent_coef: Any = agent.ent_coef
        if not str(ent_coef).startswith("auto"):
            ent_coef = float(ent_coef)
        kwargs["ent_coef"] = ent_coef
        if agent.target_entropy is not None:
            kwargs["target_entropy"] = float(agent.target_entropy)
    if method.uses_waypoints:
        kwargs.update(
            target_mode=config.target.kind,
            waypoint_warmup_steps=config.target.warmup_steps,
            far_bootstrap=config.target.far_bootstrap,
            floor_on=config.target.floor_on,
            mc_bound=config.target.mc_bound,
        )
    if method.monte_carlo_target:
        from wayex.algorithms.mcac import MCReturnReplayBuffer

        kwargs.update(replay_buffer_class=MCReturnReplayBuffer, replay_buffer_kwargs={"gamma": agent.gamma})
    if method.pretraining:
        kwargs.update(awac_lambda=agent.awac_lambda, use_mcac=method.monte_carlo_target)
    if agent.noise_color > 0:
        from wayex.tasks.registry import get_task

        kwargs.update(noise_color=agent.noise_color, noise_sequence_length=get_task(config.task).spec.episode_length)
    if agent.fast_update:
        from wayex.algorithms.fast_update import with_fused_adam

        if algo == "sac" and not method.pretraining:
            # the shared SAC loop's fast update, fused Adam included (CriticTargetSAC sets it)
            kwargs["fast_update"] = True
        else:
            # the other algorithms have no fast loop: fused Adam is all of theirs
            policy_kwargs = kwargs["policy_kwargs"]
            if algo == "crossq":
                # optimizer_kwargs of any kind replace CrossQ's default betas: keep them
                policy_kwargs = {**policy_kwargs, "optimizer_kwargs": {"betas": CROSSQ_ADAM_BETAS}}
            kwargs["policy_kwargs"] = with_fused_adam(policy_kwargs)
    if method.goal_conditioned:
        from stable_baselines3 import HerReplayBuffer

        kwargs.update(
            replay_buffer_class=HerReplayBuffer,
            replay_buffer_kwargs={"n_sampled_goal": agent.her_goals, "goal_selection_strategy": "future"},
        )
    return kwargs


BRANCH_SETTINGS = ("learning_rate", "tau", "batch_size", "target_entropy", "far_bootstrap")
"""The settings a model loaded from a checkpoint takes from the run's config rather than from its
file: those a branch of a run may change (:func:`wayex.training.branch.branch_run`), none of which
changes a network, the replay buffer or the waypoints."""


def loaded_model_kwargs(method: MethodSpec, config: TrainConfig, algo: str, *, action_size: int) -> dict[str, Any]:
    """The arguments of :data:`BRANCH_SETTINGS` that ``cls.load`` sets on a model loaded from a
    checkpoint (SB3's ``load(**kwargs)``: set before ``_setup_model``, so that a new learning rate
    makes a new schedule). On a plain resume they equal what the model was saved with.

    :param method: the run's method.
    :param config: the run's config.
    :param algo: the run's algorithm.
    :param action_size: entries of the task's action (SB3's automatic target entropy is minus that).
    """
    kwargs = algorithm_kwargs(method, config, algo)
    chosen = {name: kwargs[name] for name in ("learning_rate", "tau", "batch_size", "target_entropy") if name in kwargs}
    if has_entropy_term(method, algo) and "target_entropy" not in chosen:
        chosen["target_entropy"] = -float(action_size)  # SB3's "auto", as the model was built with
    if "far_bootstrap" in kwargs:
        from wayex.algorithms.targets import TargetMode

        far = kwargs["far_bootstrap"]
        # WayExBase's own rule for None: __init__ does not run on the loaded attributes
        chosen["far_bootstrap"] = TargetMode(kwargs["target_mode"]) is not TargetMode.REWARD if far is None else bool(far)
    return chosen
