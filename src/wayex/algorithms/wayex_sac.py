"""WayEx on Soft Actor-Critic: SB3's SAC with the waypoint critic target."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

from wayex.algorithms.buffers import WaypointReplayBuffer, WaypointReplayBufferSamples
from wayex.algorithms.targets import TargetMode, waypoint_floor, wayex_target


class WayExSAC(SAC):
    """SAC whose critic learns from the WayEx target (:func:`~wayex.algorithms.targets.wayex_target`).

    The env must be wrapped in :class:`~wayex.wrappers.WaypointRewardWrapper`; the replay buffer is
    :class:`~wayex.algorithms.buffers.WaypointReplayBuffer`. Everything else is SB3's SAC, and the
    model saves and loads as one (``WayExSAC.load("model.zip")``).

    :param policy: as SAC.
    :param env: as SAC.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`).
    :param kwargs: every other SAC argument.
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        *,
        target_mode: TargetMode | str = TargetMode.BOUND,
        waypoint_warmup_steps: int = 1000,
        far_bootstrap: bool = True,
        **kwargs: Any,
    ) -> None:
        if kwargs.get("replay_buffer_class") not in (None, WaypointReplayBuffer):
            rb = kwargs["replay_buffer_class"]
            if not (isinstance(rb, type) and issubclass(rb, WaypointReplayBuffer)):
                raise ValueError("WayExSAC needs a WaypointReplayBuffer (or a subclass) as replay_buffer_class")
        kwargs.setdefault("replay_buffer_class", WaypointReplayBuffer)
        if waypoint_warmup_steps < 0:
            raise ValueError(f"waypoint_warmup_steps must be >= 0, got {waypoint_warmup_steps}")
        self.target_mode = TargetMode(target_mode)
        self.waypoint_warmup_steps = waypoint_warmup_steps
        self.far_bootstrap = far_bootstrap
        super().__init__(policy, env, **kwargs)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)

        ent_coef_losses, ent_coefs, actor_losses, critic_losses = [], [], [], []
        floor_active, floor_means, q_means = [], [], []
        for gradient_step in range(gradient_steps):
            replay_data: WaypointReplayBufferSamples = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[assignment,union-attr]
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            if self.use_sde:
                self.actor.reset_noise()

            actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
            log_prob = log_prob.reshape(-1, 1)

            ent_coef_loss = None
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                assert isinstance(self.target_entropy, float)
                ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
                ent_coef_losses.append(ent_coef_loss.item())
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())
            if ent_coef_loss is not None and self.ent_coef_optimizer is not None:
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()

            with th.no_grad():
                next_actions, next_log_prob = self.actor.action_log_prob(replay_data.next_observations)
                next_q_values = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
                next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
                next_values = next_q_values - ent_coef * next_log_prob.reshape(-1, 1)
                target_q_values = wayex_target(
                    self.target_mode,
                    rewards=replay_data.rewards,
                    dones=replay_data.dones,
                    discounts=discounts,
                    next_values=next_values,
                    waypoint_values=replay_data.waypoint_values,
                    waypoint_values_prev=replay_data.waypoint_values_prev,
                    warming_up=self._n_updates + gradient_step < self.waypoint_warmup_steps,
                    waypoint_proximal=replay_data.waypoint_proximal,
                    far_bootstrap=self.far_bootstrap,
                )
                floor = waypoint_floor(
                    self.target_mode,
                    rewards=replay_data.rewards,
                    dones=replay_data.dones,
                    discounts=discounts,
                    waypoint_values=replay_data.waypoint_values,
                    waypoint_values_prev=replay_data.waypoint_values_prev,
                )
                floor_active.append((target_q_values <= floor).float().mean().item())
                floor_means.append(replay_data.waypoint_values.mean().item())

            current_q_values = self.critic(replay_data.observations, replay_data.actions)
            q_means.append(current_q_values[0].mean().item())
            critic_loss = 0.5 * sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            q_values_pi = th.cat(self.critic(replay_data.observations, actions_pi), dim=1)
            min_qf_pi, _ = th.min(q_values_pi, dim=1, keepdim=True)
            actor_loss = (ent_coef * log_prob - min_qf_pi).mean()
            actor_losses.append(actor_loss.item())
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", np.mean(ent_coefs))
        self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        self.logger.record("train/q_mean", np.mean(q_means))
        self.logger.record("wayex/floor_active_fraction", np.mean(floor_active))
        self.logger.record("wayex/batch_waypoint_value", np.mean(floor_means))
        if ent_coef_losses:
            self.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))
