"""WayEx on TD3: SB3's TD3 with the waypoint critic target."""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3 import TD3
from torch.nn import functional as F

from wayex.algorithms.buffers import WaypointReplayBufferSamples
from wayex.algorithms.train_log import TrainLog
from wayex.algorithms.update_loop import ActorCriticUpdate, ActorSample, TargetPairs
from wayex.algorithms.wayex_base import WayExMixin


class WayExTD3(WayExMixin, ActorCriticUpdate, TD3):
    """TD3 whose critics learn from the WayEx target (:func:`~wayex.algorithms.targets.wayex_target`).

    The env must be wrapped in :class:`~wayex.wrappers.WaypointRewardWrapper`; the replay buffer is
    :class:`~wayex.algorithms.buffers.WaypointReplayBuffer`. Everything else is SB3's TD3, and the
    model saves and loads as one (``WayExTD3.load("model.zip")``). V'(s') is TD3's clipped double-Q
    value: the minimum of the target critics at the target actor's action plus clipped noise
    (target policy smoothing). The update is SB3's ``TD3.train()`` as the hooks of the shared loop
    (:class:`~wayex.algorithms.update_loop.ActorCriticUpdate`): the critics learn
    ``sum_i MSE(Q_i(s, a), y)``, and every ``policy_delay`` updates the actor maximises
    ``Q_1(s, mu(s))`` and the target networks move.

    :param policy: as TD3.
    :param env: as TD3.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`).
    :param floor_on: ``every`` (the paper) or ``advance``: which transitions the waypoint floor bounds
        (see :class:`~wayex.algorithms.targets.FloorOn`).
    :param mc_bound: also bound the target by the return of the transition's own episode where it
        ended in a success (see :class:`~wayex.algorithms.wayex_base.WayExMixin`).
    :param kwargs: every other TD3 argument.
    """

    first_logged_keys = ("train/actor_loss", "train/critic_loss", "train/q_mean")

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """The shared update loop, with TD3's default batch size.

        :param gradient_steps: number of gradient updates.
        :param batch_size: transitions per update.
        """
        super().train(gradient_steps, batch_size)

    def _optimizers(self) -> list[th.optim.Optimizer]:
        return [self.actor.optimizer, self.critic.optimizer]

    def _target_networks(self) -> TargetPairs:
        return [
            (list(self.critic.parameters()), list(self.critic_target.parameters()), self.tau),
            (list(self.actor.parameters()), list(self.actor_target.parameters()), self.tau),
            (self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0),
            (self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0),
        ]

    def _next_values(self, replay_data: WaypointReplayBufferSamples, ent_coef: th.Tensor | float | None) -> th.Tensor:
        """TD3's V'(s'): min over the target critics at the smoothed target action.

        :param replay_data: the batch (its actions give the shape of the smoothing noise).
        :param ent_coef: None: TD3 has no entropy term.
        """
        noise = replay_data.actions.clone().data.normal_(0, self.target_policy_noise)
        noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
        next_actions = (self.actor_target(replay_data.next_observations) + noise).clamp(-1, 1)
        next_q_values = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
        next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
        return next_q_values

    def _critic_loss(self, current_q_values: Any, target_q_values: th.Tensor) -> th.Tensor:
        critic_loss = sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)
        assert isinstance(critic_loss, th.Tensor)
        return critic_loss

    def _policy_step_due(self, update: int) -> bool:
        # SB3 counts the update before this test, so the first update is 1 and the actor first
        # learns at update policy_delay; the count runs over training, not within a train() call
        return (update + 1) % self.policy_delay == 0

    def _actor_update_due(self, gradient_step: int, update: int) -> bool:
        return self._policy_step_due(update)

    def _actor_loss(self, replay_data: Any, sample: ActorSample | None, log: TrainLog) -> th.Tensor:
        return -self.critic.q1_forward(replay_data.observations, self.actor(replay_data.observations)).mean()

    def _target_update_due(self, gradient_step: int, update: int) -> bool:
        return self._policy_step_due(update)
