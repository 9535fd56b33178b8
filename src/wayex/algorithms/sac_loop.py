"""SB3's SAC update with its critic target as a method, so that variants override only the target.

SB3 forms the target inside ``SAC.train()``; WayEx and MCAC change nothing else. Rather than each
copying the whole loop, both subclass :class:`CriticTargetSAC` and override
:meth:`~CriticTargetSAC._critic_target` (and, to log the critics' estimates,
:meth:`~CriticTargetSAC._observe_critic`).

``fast_update=True`` runs the same loop with less work (:mod:`wayex.algorithms.fast_update`):
same losses, targets and parameters, to float tolerance (tested against the reference loop).
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

from wayex.algorithms.fast_update import optimizer_parameters, soft_update, with_fused_adam
from wayex.algorithms.train_log import DeviceLog, HostLog, TrainLog, record_means

# the keys SB3's SAC.train() records, in its order; a subclass's statistics go between them
FIRST_KEYS = ("train/ent_coef", "train/actor_loss", "train/critic_loss", "train/q_mean")
LAST_KEYS = ("train/ent_coef_loss",)


def entropy_coefficient_step(model: Any, log_prob: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
    """SAC's (and TQC's) entropy coefficient for this update, tuned one step where it is learnt.

    :param model: an SB3 SAC or TQC model.
    :param log_prob: log pi(a|s) of the batch's fresh actions, shape (B, 1).
    :return: the coefficient to use in this update, and the coefficient's loss, detached (None if
        the coefficient is fixed).
    """
    if model.ent_coef_optimizer is None or model.log_ent_coef is None:
        return model.ent_coef_tensor, None
    ent_coef = th.exp(model.log_ent_coef.detach())
    # SAC stores target_entropy as a float, TQC as a numpy scalar: both broadcast
    ent_coef_loss = -(model.log_ent_coef * (log_prob + model.target_entropy).detach()).mean()
    model.ent_coef_optimizer.zero_grad()
    ent_coef_loss.backward()
    model.ent_coef_optimizer.step()
    return ent_coef, ent_coef_loss.detach()


class CriticTargetSAC(SAC):
    """SB3's SAC, with ``train()`` split at the critic target.

    Unchanged, it computes what SB3's SAC computes (tested to identical parameters). Subclasses
    override :meth:`_critic_target`, and to log the critics' estimates, :meth:`_observe_critic`;
    both put what they log in the :class:`~wayex.algorithms.train_log.TrainLog` they are given,
    whose means ``train()`` writes to the logger.

    :param policy: as SAC.
    :param env: as SAC.
    :param fast_update: run the update of :mod:`wayex.algorithms.fast_update`: fused Adam (set in
        ``policy_kwargs["optimizer_kwargs"]`` here, so it is saved with the model), no critic weight
        gradients in the actor loss, one multi-tensor Polyak step, and every logged value (the
        subclasses' statistics included) kept on the device and read once per ``train()``.
        It computes the same losses, targets and parameters; the model still saves and loads as an
        SB3 SAC model.
    :param kwargs: every other SAC argument.
    """

    def __init__(self, policy: Any, env: Any, *, fast_update: bool = False, **kwargs: Any) -> None:
        self.fast_update = fast_update
        if fast_update:
            kwargs["policy_kwargs"] = with_fused_adam(kwargs.get("policy_kwargs"))
        super().__init__(policy, env, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        # SAC builds the entropy optimizer itself, outside policy_kwargs: it follows the policy's
        # fused flag (on load, the saved state dict brings back the flag it was saved with)
        fused = bool((self.policy_kwargs.get("optimizer_kwargs") or {}).get("fused", False))
        if getattr(self, "fast_update", False) and fused and self.ent_coef_optimizer is not None:
            self.ent_coef_optimizer = th.optim.Adam([self.log_ent_coef], lr=self.lr_schedule(1), fused=True)

    def _sample_replay(self, batch_size: int) -> Any:
        """One batch from the replay buffer."""
        return self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]

    def _critic_target(self, replay_data: Any, ent_coef: th.Tensor, update: int, log: TrainLog) -> th.Tensor:
        """SAC's target ``r + gamma (1 - d) (min_i Q'_i(s', a') - alpha log pi(a'|s'))``, under no_grad.

        :param replay_data: the batch.
        :param ent_coef: this update's entropy coefficient.
        :param update: the index of this gradient update since training began.
        :param log: where a subclass puts the statistics of its target (SAC's has none).
        """
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        next_actions, next_log_prob = self.actor.action_log_prob(replay_data.next_observations)
        next_q_values = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
        next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
        next_q_values = next_q_values - ent_coef * next_log_prob.reshape(-1, 1)
        return replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values

    def _observe_critic(self, current_q_values: tuple[th.Tensor, ...], log: TrainLog) -> None:
        """See the critics' estimates for the batch's own actions (to log them).

        :param current_q_values: each critic's Q(s, a), shape (B, 1) each, still in the graph.
        :param log: where to put what is logged.
        """

    def _optimizers(self) -> list[th.optim.Optimizer]:
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        return optimizers

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """SB3's ``SAC.train()`` with the target from :meth:`_critic_target`, step for step.

        The reference loop (``fast_update=False``) is SB3's to the bit: the same ops in the same
        order, each logged value read as SB3 reads it. The fast loop differs only where
        :mod:`wayex.algorithms.fast_update` says, each difference chosen below by ``fast``.

        :param gradient_steps: number of gradient updates.
        :param batch_size: transitions per update.
        """
        fast = bool(getattr(self, "fast_update", False))
        self.policy.set_training_mode(True)
        self._update_learning_rate(self._optimizers())
        log: TrainLog = DeviceLog() if fast else HostLog()
        # None is backward()'s default, every leaf of the graph: the reference also fills the
        # critics' weight gradients, which the next critic zero_grad() discards unread
        actor_inputs = optimizer_parameters(self.actor.optimizer) if fast else None
        critic_params = list(self.critic.parameters())
        critic_target_params = list(self.critic_target.parameters())
        update_targets = soft_update if fast else polyak_update

        for gradient_step in range(gradient_steps):
            replay_data = self._sample_replay(batch_size)
            if self.use_sde:
                self.actor.reset_noise()

            actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
            log_prob = log_prob.reshape(-1, 1)
            ent_coef, ent_coef_loss = entropy_coefficient_step(self, log_prob)
            if ent_coef_loss is not None:
                log.append("train/ent_coef_loss", ent_coef_loss)
            log.append("train/ent_coef", ent_coef)

            with th.no_grad():
                target_q_values = self._critic_target(replay_data, ent_coef, self._n_updates + gradient_step, log)

            current_q_values = self.critic(replay_data.observations, replay_data.actions)
            self._observe_critic(current_q_values, log)
            critic_loss = 0.5 * sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)
            assert isinstance(critic_loss, th.Tensor)
            log.append("train/critic_loss", critic_loss)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            q_values_pi = th.cat(self.critic(replay_data.observations, actions_pi), dim=1)
            min_qf_pi, _ = th.min(q_values_pi, dim=1, keepdim=True)
            actor_loss = (ent_coef * log_prob - min_qf_pi).mean()
            log.append("train/actor_loss", actor_loss)
            self.actor.optimizer.zero_grad()
            actor_loss.backward(inputs=actor_inputs)
            self.actor.optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                update_targets(critic_params, critic_target_params, self.tau)
                # running statistics are copied, not averaged (SB3 issue #996)
                update_targets(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        record_means(self.logger, log.means(), first=FIRST_KEYS, last=LAST_KEYS)
