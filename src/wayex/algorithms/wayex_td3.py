"""WayEx on TD3: SB3's TD3 with the waypoint critic target."""

from __future__ import annotations

import numpy as np
import torch as th
from stable_baselines3 import TD3
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

from wayex.algorithms.buffers import WaypointReplayBufferSamples
from wayex.algorithms.train_log import HostLog, record_means
from wayex.algorithms.wayex_base import WayExMixin


class WayExTD3(WayExMixin, TD3):
    """TD3 whose critics learn from the WayEx target (:func:`~wayex.algorithms.targets.wayex_target`).

    The env must be wrapped in :class:`~wayex.wrappers.WaypointRewardWrapper`; the replay buffer is
    :class:`~wayex.algorithms.buffers.WaypointReplayBuffer`. Everything else is SB3's TD3, and the
    model saves and loads as one (``WayExTD3.load("model.zip")``). V'(s') is TD3's clipped double-Q
    value: the minimum of the target critics at the target actor's action plus clipped noise
    (target policy smoothing).

    :param policy: as TD3.
    :param env: as TD3.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`).
    :param kwargs: every other TD3 argument.
    """

    def _next_values(self, replay_data: WaypointReplayBufferSamples) -> th.Tensor:
        """TD3's V'(s'): min over the target critics at the smoothed target action.

        :param replay_data: the batch (its actions give the shape of the smoothing noise).
        """
        noise = replay_data.actions.clone().data.normal_(0, self.target_policy_noise)
        noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
        next_actions = (self.actor_target(replay_data.next_observations) + noise).clamp(-1, 1)
        next_q_values = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
        next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
        return next_q_values

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])

        actor_losses, critic_losses = [], []
        stats = HostLog()
        for _ in range(gradient_steps):
            # counted first, as in TD3, so that the policy delay sees 1, 2, ...; this update is number _n_updates - 1
            self._n_updates += 1
            replay_data = self._sample_waypoint_batch(batch_size)

            with th.no_grad():
                next_values = self._next_values(replay_data)
                target_q_values = self._wayex_critic_target(
                    replay_data, next_values, update=self._n_updates - 1, log=stats
                )

            current_q_values = self.critic(replay_data.observations, replay_data.actions)
            stats.append("train/q_mean", current_q_values[0].mean())
            critic_loss = sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            if self._n_updates % self.policy_delay == 0:
                actor_loss = -self.critic.q1_forward(replay_data.observations, self.actor(replay_data.observations)).mean()
                actor_losses.append(actor_loss.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()

                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                # running statistics are copied, not averaged (SB3 issue #996)
                polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        record_means(self.logger, stats.means(), first=("train/q_mean",))
