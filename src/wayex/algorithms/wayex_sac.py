"""WayEx on Soft Actor-Critic: SB3's SAC with the waypoint critic target."""

from __future__ import annotations

from typing import Any

import torch as th

from wayex.algorithms.sac_loop import CriticTargetSAC
from wayex.algorithms.train_log import TrainLog
from wayex.algorithms.wayex_base import WayExMixin


class WayExSAC(WayExMixin, CriticTargetSAC):
    """SAC whose critic learns from the WayEx target (:func:`~wayex.algorithms.targets.wayex_target`).

    The env must be wrapped in :class:`~wayex.wrappers.WaypointRewardWrapper`; the replay buffer is
    :class:`~wayex.algorithms.buffers.WaypointReplayBuffer`. Everything else is SB3's SAC, and the
    model saves and loads as one (``WayExSAC.load("model.zip")``). V'(s') is SAC's soft value: the
    minimum of the target critics at a fresh action minus the entropy term. The update is
    :class:`~wayex.algorithms.sac_loop.CriticTargetSAC`'s, with the WayEx target.

    :param policy: as SAC.
    :param env: as SAC.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`).
    :param kwargs: every other SAC argument.
    """

    def _next_values(self, next_observations: th.Tensor, ent_coef: th.Tensor) -> th.Tensor:
        """SAC's V'(s'): min over the target critics at a sampled next action, minus the entropy term.

        :param next_observations: s', shape (B, obs_dim).
        :param ent_coef: the entropy coefficient of this update.
        """
        next_actions, next_log_prob = self.actor.action_log_prob(next_observations)
        next_q_values = th.cat(self.critic_target(next_observations, next_actions), dim=1)
        next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
        return next_q_values - ent_coef * next_log_prob.reshape(-1, 1)

    def _sample_replay(self, batch_size: int) -> Any:
        return self._sample_waypoint_batch(batch_size)

    def _critic_target(self, replay_data: Any, ent_coef: th.Tensor, update: int, log: TrainLog) -> th.Tensor:
        next_values = self._next_values(replay_data.next_observations, ent_coef)
        return self._wayex_critic_target(replay_data, next_values, update=update, log=log)

    def _observe_critic(self, current_q_values: tuple[th.Tensor, ...], log: TrainLog) -> None:
        log.append("train/q_mean", current_q_values[0].mean())
