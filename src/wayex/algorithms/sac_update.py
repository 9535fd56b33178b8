"""SAC's hooks of the shared update loop, for SAC, TQC and AWAC (which runs on SAC's networks).

SAC's soft next-state value is written once here, :func:`soft_value`: the target of SAC, WayEx-SAC,
MCAC (at s' and at an episode's last state) and AWAC (with no entropy term) all take it.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.sac.policies import Actor
from torch.nn import functional as F

from wayex.algorithms.train_log import TrainLog
from wayex.algorithms.update_loop import ActorCriticUpdate, ActorSample, TargetPairs

# the keys SB3's SAC.train() (and TQC's) records, in its order; a subclass's statistics go between them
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


def soft_value(actor: Actor, critic_target: ContinuousCritic, observations: th.Tensor, ent_coef: th.Tensor | float) -> th.Tensor:
    """SAC's V'(s) = min_i Q'_i(s, a) - ent_coef log pi(a | s), a ~ pi(s), under no_grad by the caller.

    :param actor: the policy's actor.
    :param critic_target: the target critics.
    :param observations: a batch of states, shape (B, *obs_shape).
    :param ent_coef: the entropy coefficient (0 for no entropy term).
    :return: shape (B, 1).
    """
    actions, log_prob = actor.action_log_prob(observations)
    q_values = th.cat(critic_target(observations, actions), dim=1)
    min_q, _ = th.min(q_values, dim=1, keepdim=True)
    return min_q - ent_coef * log_prob.reshape(-1, 1)


class SACUpdate(ActorCriticUpdate):
    """SAC's update (SB3's ``SAC.train()``) as the hooks of :class:`~wayex.algorithms.update_loop.ActorCriticUpdate`.

    Put it before ``SAC`` (or ``TQC``) in the bases. The entropy coefficient takes its step first,
    on the batch's fresh actions; the critics learn ``0.5 sum_i MSE(Q_i(s, a), y)`` towards the
    soft Bellman target; the actor minimises ``alpha log pi(a|s) - min_i Q_i(s, a)``; the target
    critics move every ``target_update_interval`` updates of a ``train()`` call.
    """

    # set by SAC / TQC, which come after this class in the bases
    batch_norm_stats: list[th.Tensor]
    batch_norm_stats_target: list[th.Tensor]
    ent_coef_optimizer: th.optim.Optimizer | None
    tau: float
    target_update_interval: int

    first_logged_keys = FIRST_KEYS
    last_logged_keys = LAST_KEYS

    def _optimizers(self) -> list[th.optim.Optimizer]:
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        return optimizers

    def _target_networks(self) -> TargetPairs:
        return [
            (list(self.critic.parameters()), list(self.critic_target.parameters()), self.tau),
            (self.batch_norm_stats, self.batch_norm_stats_target, 1.0),
        ]

    def _sample_actor(self, replay_data: Any, log: TrainLog) -> ActorSample | None:
        actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
        log_prob = log_prob.reshape(-1, 1)
        ent_coef, ent_coef_loss = entropy_coefficient_step(self, log_prob)
        if ent_coef_loss is not None:
            log.append("train/ent_coef_loss", ent_coef_loss)
        log.append("train/ent_coef", ent_coef)
        return ActorSample(actions_pi, log_prob, ent_coef)

    def _next_values(self, replay_data: Any, ent_coef: th.Tensor | float | None) -> th.Tensor:
        """SAC's V'(s'): :func:`soft_value` of the next states.

        :param replay_data: the batch.
        :param ent_coef: this update's entropy coefficient.
        """
        assert ent_coef is not None
        return soft_value(self.actor, self.critic_target, replay_data.next_observations, ent_coef)

    def _critic_loss(self, current_q_values: Any, target_q_values: th.Tensor) -> th.Tensor:
        critic_loss = 0.5 * sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)
        assert isinstance(critic_loss, th.Tensor)
        return critic_loss

    def _policy_value(self, observations: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """The critics' value of the actor's actions, which the actor maximises: min_i Q_i(s, a), (B, 1).

        :param observations: the batch's states.
        :param actions: the actor's fresh actions there.
        """
        q_values_pi = th.cat(self.critic(observations, actions), dim=1)
        min_qf_pi, _ = th.min(q_values_pi, dim=1, keepdim=True)
        return min_qf_pi

    def _actor_loss(self, replay_data: Any, sample: ActorSample | None, log: TrainLog) -> th.Tensor:
        assert sample is not None
        return (sample.ent_coef * sample.log_prob - self._policy_value(replay_data.observations, sample.actions)).mean()

    def _target_update_due(self, gradient_step: int, update: int) -> bool:
        # SB3 counts the interval within each train() call, not over training
        return gradient_step % self.target_update_interval == 0
