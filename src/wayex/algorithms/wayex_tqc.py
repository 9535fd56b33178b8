"""WayEx on TQC: sb3-contrib's TQC with the waypoint critic target applied to every quantile."""

from __future__ import annotations

import torch as th
from sb3_contrib import TQC
from sb3_contrib.common.utils import quantile_huber_loss
from stable_baselines3.common.utils import polyak_update

from wayex.algorithms.sac_loop import FIRST_KEYS, LAST_KEYS, entropy_coefficient_step
from wayex.algorithms.train_log import HostLog, record_means
from wayex.algorithms.wayex_base import WayExMixin


class WayExTQC(WayExMixin, TQC):
    """TQC whose quantile critics learn from the WayEx target (:func:`~wayex.algorithms.targets.wayex_target`).

    V'(s') is TQC's: the pooled quantiles of the target critics at a fresh action, sorted, the top
    ``top_quantiles_to_drop_per_net * n_critics`` dropped, minus the entropy term; one column per
    kept quantile, (B, N). The target is taken quantile by quantile: under ``bound`` every target
    quantile is ``max(floor, r + gamma (1 - d) z_i)``, so the floor bounds the whole return
    distribution from below. The env must be wrapped in
    :class:`~wayex.wrappers.WaypointRewardWrapper`; the model saves and loads as a TQC model
    (``WayExTQC.load("model.zip")``).

    :param policy: as TQC.
    :param env: as TQC.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`).
    :param kwargs: every other TQC argument.
    """

    def _next_values(self, next_observations: th.Tensor, ent_coef: th.Tensor) -> th.Tensor:
        """TQC's V'(s') per quantile: the kept (lowest) target quantiles minus the entropy term, (B, N).

        :param next_observations: s', shape (B, obs_dim).
        :param ent_coef: the entropy coefficient of this update.
        """
        next_actions, next_log_prob = self.actor.action_log_prob(next_observations)
        next_quantiles = self.critic_target(next_observations, next_actions)  # (B, n_critics, n_quantiles)
        n_target_quantiles = self.critic.quantiles_total - self.top_quantiles_to_drop_per_net * self.critic.n_critics
        next_quantiles, _ = th.sort(next_quantiles.reshape(next_quantiles.shape[0], -1))
        return next_quantiles[:, :n_target_quantiles] - ent_coef * next_log_prob.reshape(-1, 1)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)

        stats = HostLog()
        for gradient_step in range(gradient_steps):
            replay_data = self._sample_waypoint_batch(batch_size)
            if self.use_sde:
                self.actor.reset_noise()

            actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
            log_prob = log_prob.reshape(-1, 1)

            ent_coef, ent_coef_loss = entropy_coefficient_step(self, log_prob)
            if ent_coef_loss is not None:
                stats.append("train/ent_coef_loss", ent_coef_loss)
            stats.append("train/ent_coef", ent_coef)

            with th.no_grad():
                next_values = self._next_values(replay_data.next_observations, ent_coef)
                target_quantiles = self._wayex_critic_target(
                    replay_data, next_values, update=self._n_updates + gradient_step, log=stats
                )
                # broadcast over the critics: (B, 1, n_target_quantiles)
                target_quantiles = target_quantiles.unsqueeze(1)

            current_quantiles = self.critic(replay_data.observations, replay_data.actions)
            stats.append("train/q_mean", current_quantiles[:, 0].mean())
            critic_loss = quantile_huber_loss(current_quantiles, target_quantiles, sum_over_quantiles=False)
            stats.append("train/critic_loss", critic_loss)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            qf_pi = self.critic(replay_data.observations, actions_pi).mean(dim=2).mean(dim=1, keepdim=True)
            actor_loss = (ent_coef * log_prob - qf_pi).mean()
            stats.append("train/actor_loss", actor_loss)
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                # running statistics are copied, not averaged (SB3 issue #996)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        record_means(self.logger, stats.means(), first=FIRST_KEYS, last=LAST_KEYS)
