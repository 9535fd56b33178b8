"""What every WayEx algorithm shares: its options, its replay buffer and its critic target.

Each algorithm (SAC, TD3, DDPG, TQC, CrossQ) runs the shared update loop of
:mod:`wayex.algorithms.update_loop` and computes its own next-state value V'(s') there (from its
target networks in ``_next_values``, CrossQ from its joint batch-norm pass);
:class:`WayExMixin` fills the loop's hook that turns V'(s') into the target
(``_target_from_next``) with :meth:`WayExMixin._wayex_critic_target`, which applies
:func:`~wayex.algorithms.targets.wayex_target` and puts what is logged in the loop's
:class:`~wayex.algorithms.train_log.TrainLog`.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize

from wayex.algorithms.buffers import WaypointReplayBuffer, WaypointReplayBufferSamples
from wayex.algorithms.mcac import require_mc_return_buffer
from wayex.algorithms.targets import FloorOn, TargetMode, terminated_return_bound, waypoint_floor, wayex_target
from wayex.algorithms.waypoint_mc_buffer import WaypointMCReturnReplayBuffer, WaypointMCReturnReplayBufferSamples
from wayex.algorithms.train_log import TrainLog


class WayExMixin:
    """Turns an SB3 off-policy algorithm into its WayEx variant; put it first in the bases.

    It checks the WayEx options, installs :class:`~wayex.algorithms.buffers.WaypointReplayBuffer`
    as the replay buffer and computes the critic target from a batch and the algorithm's V'(s'):
    of the shared update loop (:class:`~wayex.algorithms.update_loop.ActorCriticUpdate`, which
    must follow it in the bases) it fills the hooks that sample the batch, turn V'(s') into the
    target and log ``train/q_mean``.
    The options are plain attributes, so the model saves and loads as its SB3 parent does (the
    reading comes back as a string, which :mod:`wayex.algorithms.targets` accepts).

    :param policy: as the SB3 algorithm.
    :param env: as the SB3 algorithm.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`); None: on for
        ``bound`` and ``paper``, off for ``reward``, where the far max makes the critic drift.
    :param floor_on: which transitions the waypoint floor bounds: ``every`` (the paper) or
        ``advance`` (those into a box beyond the episode's furthest; see :class:`FloorOn`).
    :param mc_bound: also bound each target by the discounted return of the transition's own
        episode where that episode ended by a true termination (a success), once the warm-up is
        over (:func:`~wayex.algorithms.targets.terminated_return_bound`; MCAC's bound without the
        demo's actions, not in the paper). Needs the ``bound`` reading; the replay buffer is then
        :class:`~wayex.algorithms.waypoint_mc_buffer.WaypointMCReturnReplayBuffer`.
    :param kwargs: every other argument of the SB3 algorithm.
    """

    # set by OffPolicyAlgorithm / BaseAlgorithm, which come after this mixin in the bases
    gamma: float
    replay_buffer: ReplayBuffer | None
    _vec_normalize_env: VecNormalize | None

    def __init__(
        self,
        policy: Any,
        env: Any,
        *,
        target_mode: TargetMode | str = TargetMode.BOUND,
        waypoint_warmup_steps: int = 1000,
        far_bootstrap: bool | None = None,
        floor_on: FloorOn | str = FloorOn.EVERY,
        mc_bound: bool = False,
        **kwargs: Any,
    ) -> None:
        name = type(self).__name__
        buffer_class = kwargs.get("replay_buffer_class")
        needed = WaypointMCReturnReplayBuffer if mc_bound else WaypointReplayBuffer
        if buffer_class is not None and not (isinstance(buffer_class, type) and issubclass(buffer_class, needed)):
            raise ValueError(
                f"{name} needs a {needed.__name__} (or a subclass) as replay_buffer_class"
                + (" with mc_bound=True" if mc_bound else "") + f", got {buffer_class!r}"
            )
        if kwargs.get("n_steps", 1) != 1:
            # SB3 would only warn and drop n_steps once a replay_buffer_class is given
            raise ValueError(f"{name} does not support n-step returns: WaypointReplayBuffer stores single steps")
        if waypoint_warmup_steps < 0:
            raise ValueError(f"waypoint_warmup_steps must be >= 0, got {waypoint_warmup_steps}")
        if kwargs.get("replay_buffer_class") is None:
            kwargs["replay_buffer_class"] = needed
        if mc_bound:
            if TargetMode(target_mode) is not TargetMode.BOUND:
                # the other readings' targets are not in the units of a return: G_t bounds nothing there
                raise ValueError(f'{name}: mc_bound bounds the target of target_mode="bound" only, got {TargetMode(target_mode).value!r}')
            require_mc_return_buffer(kwargs, owner=name)
        self.target_mode = TargetMode(target_mode)
        self.mc_bound = mc_bound
        self.waypoint_warmup_steps = waypoint_warmup_steps
        self.far_bootstrap = self.target_mode is not TargetMode.REWARD if far_bootstrap is None else far_bootstrap
        self.floor_on = FloorOn(floor_on)
        if self.floor_on is FloorOn.ADVANCE and self.target_mode is not TargetMode.BOUND:
            raise ValueError(f'{name}: floor_on="advance" gates the floor of target_mode="bound" only, got {self.target_mode.value!r}')
        super().__init__(policy, env, **kwargs)  # type: ignore[call-arg]

    def _sample_waypoint_batch(self, batch_size: int) -> WaypointReplayBufferSamples | WaypointMCReturnReplayBufferSamples:
        """A batch from the replay buffer, with the waypoint values the target needs.

        :param batch_size: number of transitions.
        """
        assert self.replay_buffer is not None
        replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
        needed = (WaypointMCReturnReplayBufferSamples,) if self.mc_bound else (
            WaypointReplayBufferSamples, WaypointMCReturnReplayBufferSamples)
        if not isinstance(replay_data, needed):
            # a replay buffer swapped in after construction (or by a loaded model) would otherwise
            # fail later with an AttributeError on waypoint_values or mc_returns
            buffer = WaypointMCReturnReplayBuffer if self.mc_bound else WaypointReplayBuffer
            raise TypeError(f"{type(self).__name__} needs {buffer.__name__} samples, got {type(replay_data).__name__}")
        return replay_data

    def _sample_replay(self, batch_size: int) -> WaypointReplayBufferSamples | WaypointMCReturnReplayBufferSamples:
        return self._sample_waypoint_batch(batch_size)

    def _target_from_next(self, replay_data: Any, next_values: th.Tensor, update: int, log: TrainLog) -> th.Tensor:
        return self._wayex_critic_target(replay_data, next_values, update=update, log=log)

    def _observe_critic(self, current_q_values: Any, log: TrainLog) -> None:
        log.append("train/q_mean", current_q_values[0].mean())

    def _wayex_critic_target(
        self,
        replay_data: WaypointReplayBufferSamples | WaypointMCReturnReplayBufferSamples,
        next_values: th.Tensor,
        *,
        update: int,
        log: TrainLog,
    ) -> th.Tensor:
        """The WayEx critic target of a batch, shaped like ``next_values``.

        :param replay_data: the batch (with the episodes' returns when ``mc_bound`` is on).
        :param next_values: the algorithm's V'(s') (from its target networks, or CrossQ's joint
            pass), shape (B, 1), or (B, N) for a distributional critic (one column per target quantile).
        :param update: index of this gradient update since training began (0 for the first);
            the first ``waypoint_warmup_steps`` updates learn the floor alone.
        :param log: where the floor's share of the targets (``wayex/floor_active_fraction``),
            the batch's mean W(s') (``wayex/batch_waypoint_value``) and the share the Monte-Carlo
            bound lifts (``wayex/mc_active_fraction``) go; the loop's own, so that
            with a :class:`~wayex.algorithms.train_log.DeviceLog` they stay on the device too.
        """
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        batch = dict(
            rewards=replay_data.rewards,
            dones=replay_data.dones,
            discounts=discounts,
            waypoint_values=replay_data.waypoint_values,
            waypoint_values_prev=replay_data.waypoint_values_prev,
        )
        # a loaded model holds both options as the plain strings SB3 saved
        mode, floor_on = TargetMode(self.target_mode), FloorOn(self.floor_on)
        target = wayex_target(
            mode,
            next_values=next_values,
            warming_up=update < self.waypoint_warmup_steps,
            waypoint_proximal=replay_data.waypoint_proximal,
            far_bootstrap=self.far_bootstrap,
            floor_on=floor_on,
            waypoint_advanced=replay_data.waypoint_advanced,
            **batch,
        )
        # The floor is one value per transition, (B, 1); against (B, N) quantiles it bounds every
        # quantile, and the warm-up's floor-only target becomes a point mass on all of them.
        target = th.broadcast_to(target, th.broadcast_shapes(target.shape, next_values.shape))
        if mode is not TargetMode.REWARD:  # the reward reading has no floor to hold targets up
            floor = waypoint_floor(mode, **batch)
            held_up = target <= floor
            if floor_on is FloorOn.ADVANCE and update >= self.waypoint_warmup_steps:
                # a transition the floor does not bound has the bootstrap as its target, even below the floor
                held_up = held_up & ((replay_data.waypoint_advanced > 0) | (target == floor))
            log.append("wayex/floor_active_fraction", held_up.float().mean())
        log.append("wayex/batch_waypoint_value", replay_data.waypoint_values.mean())
        if self.mc_bound and update >= self.waypoint_warmup_steps:
            bounded = terminated_return_bound(
                target,
                mc_returns=replay_data.mc_returns,
                tail_discounts=replay_data.tail_discounts,
                mc_valid=replay_data.mc_valid,
            )
            log.append("wayex/mc_active_fraction", (bounded > target).float().mean())
            target = bounded
        return target
