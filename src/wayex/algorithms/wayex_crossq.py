"""WayEx on CrossQ (Bhatt et al., ICLR 2024): sb3-contrib's CrossQ with the waypoint critic target.

CrossQ has no target networks. Its critics carry batch renormalisation and see the batch's
(s, a) and (s', a') in one forward pass, so that the normalisation statistics are those of the
two together; the next-state values come out of that same pass. :class:`CrossQUpdate` is
sb3-contrib's ``CrossQ.train()`` as the hooks of the shared loop
(:class:`~wayex.algorithms.update_loop.ActorCriticUpdate`), the joint pass being its
``_critic_estimates``; :class:`WayExCrossQ` applies the WayEx target to the joint pass's V'(s').
"""

from __future__ import annotations

from typing import Any

import torch as th
from sb3_contrib import CrossQ

from wayex.algorithms.sac_update import SACUpdate, entropy_coefficient_step
from wayex.algorithms.train_log import TrainLog
from wayex.algorithms.update_loop import ActorSample, TargetPairs
from wayex.algorithms.wayex_base import WayExMixin


class CrossQUpdate(SACUpdate):
    """CrossQ's update (sb3-contrib's ``CrossQ.train()``) as the hooks of the shared loop.

    Put it before ``CrossQ`` in the bases. It is SAC's update (:class:`~wayex.algorithms.sac_update.SACUpdate`:
    the same critic loss, actor loss and optimizers) but for four things:

    - V'(s') comes from the online critics, in one pass over (s, a) and (s', a') with their batch
      norm in training mode (:meth:`_critic_estimates`); there are no target networks to move;
    - the entropy coefficient is read at the start of each update and takes its step with the
      actor's, not before the target;
    - the actor (and the coefficient) learn every ``policy_delay`` updates, counted over training;
    - each forward pass sets the batch norm's mode as CrossQ does: the actor's statistics follow
      only its own loss's sample, the critics' only the joint pass.
    """

    # set by CrossQ, which comes after this class in the bases
    log_ent_coef: th.Tensor | None
    ent_coef_tensor: th.Tensor
    policy_delay: int

    def _target_networks(self) -> TargetPairs:
        return []

    def _sample_actor(self, replay_data: Any, log: TrainLog) -> ActorSample | None:
        # CrossQ draws the actor's action after the critic step, with its entropy step
        return None

    def _current_ent_coef(self) -> th.Tensor:
        """The entropy coefficient as it is now, detached from the graph of its own loss."""
        if self.log_ent_coef is not None:
            return th.exp(self.log_ent_coef.detach())
        return self.ent_coef_tensor

    def _next_values(self, replay_data: Any, ent_coef: th.Tensor | float | None) -> th.Tensor:
        """Never called: CrossQ's V'(s') comes out of the joint pass of :meth:`_critic_estimates`.

        :param replay_data: the batch.
        :param ent_coef: the entropy coefficient.
        """
        raise TypeError(f"{type(self).__name__} has no target networks: V'(s') comes from the joint pass of _critic_estimates")

    def _critic_estimates(
        self, replay_data: Any, ent_coef: th.Tensor | None, update: int, log: TrainLog
    ) -> tuple[Any, th.Tensor]:
        """CrossQ's joint pass: the critics over (s, a) and (s', a'), a' ~ pi(s'), as one batch.

        The batch norm learns its statistics from the mixture of the two halves, so that (s', a')
        is not out of distribution for it, which is why CrossQ needs no target network. V'(s') is
        the minimum over the critics of the second half minus the entropy term; the target is
        :meth:`_target_from_next` of it (WayEx's under :class:`WayExCrossQ`).

        :param replay_data: the batch.
        :param ent_coef: None: CrossQ reads its coefficient here (:meth:`_sample_actor` draws nothing).
        :param update: the index of this gradient update since training began.
        :param log: where the coefficient (``train/ent_coef``) and the target's statistics go.
        :return: the estimates for (s, a), shape (n_critics, B, 1), in the graph, and the target.
        """
        ent_coef = self._current_ent_coef()
        log.append("train/ent_coef", ent_coef)
        with th.no_grad():
            # the actor's statistics are left to the actor's own loss
            self.actor.set_bn_training_mode(False)
            next_actions, next_log_prob = self.actor.action_log_prob(replay_data.next_observations)
        batch_size = replay_data.observations.shape[0]
        all_obs = th.cat([replay_data.observations, replay_data.next_observations], dim=0)
        all_actions = th.cat([replay_data.actions, next_actions], dim=0)
        self.critic.set_bn_training_mode(True)
        all_q_values = th.cat(self.critic(all_obs, all_actions), dim=1)
        self.critic.set_bn_training_mode(False)
        current_q_values, next_q_values = th.split(all_q_values, batch_size, dim=0)
        # (B, n_critics) -> (n_critics, B, 1): one (B, 1) estimate per critic, as SAC's tuple
        current_q_values = current_q_values.T[..., None]
        with th.no_grad():
            next_values, _ = th.min(next_q_values.detach(), dim=1, keepdim=True)
            next_values = next_values - ent_coef * next_log_prob.reshape(-1, 1)
            target_q_values = self._target_from_next(replay_data, next_values, update, log)
        return current_q_values, target_q_values

    def _actor_update_due(self, gradient_step: int, update: int) -> bool:
        # CrossQ counts the update before this test, over training, as TD3 does
        return (update + 1) % self.policy_delay == 0

    def _actor_loss(self, replay_data: Any, sample: ActorSample | None, log: TrainLog) -> th.Tensor:
        """SAC's actor loss on a fresh sample, after the entropy coefficient's step on that sample.

        The coefficient in the loss is the one of the update's start: its step here changes the next
        update's, as in CrossQ.

        :param replay_data: the batch.
        :param sample: None: the actor's action is drawn here, with its batch norm learning.
        :param log: where the coefficient's loss (``train/ent_coef_loss``) goes.
        """
        self.actor.set_bn_training_mode(True)
        actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
        log_prob = log_prob.reshape(-1, 1)
        self.actor.set_bn_training_mode(False)
        ent_coef, ent_coef_loss = entropy_coefficient_step(self, log_prob)
        if ent_coef_loss is not None:
            log.append("train/ent_coef_loss", ent_coef_loss)
        # the critics judge the actor with their running statistics, which this pass leaves alone
        self.critic.set_bn_training_mode(False)
        return (ent_coef * log_prob - self._policy_value(replay_data.observations, actions_pi)).mean()

    def _target_update_due(self, gradient_step: int, update: int) -> bool:
        return False


class WayExCrossQ(WayExMixin, CrossQUpdate, CrossQ):
    """CrossQ whose critics learn from the WayEx target (:func:`~wayex.algorithms.targets.wayex_target`).

    V'(s') is CrossQ's: the minimum over the online critics at a' ~ pi(s') minus the entropy term,
    from the joint batch-norm pass over (s, a) and (s', a'); the waypoint floor bounds the target
    built on it as it does SAC's. Everything else is sb3-contrib's CrossQ
    (:class:`CrossQUpdate`): no target networks, the actor every ``policy_delay`` (3) updates,
    Adam with ``betas=(0.5, 0.999)``. The env must be wrapped in
    :class:`~wayex.wrappers.WaypointRewardWrapper`; the model saves and loads as a CrossQ model
    (``WayExCrossQ.load("model.zip")``).

    CrossQ's own default critic is 1024 wide (the paper's 2048, the actor 256): several times the
    cost per update of a 256-wide one on a CPU. ``policy_kwargs["net_arch"]`` as a list sets actor
    and critics alike; ``dict(pi=[256, 256], qf=[2048, 2048])`` is the paper's.

    :param policy: as CrossQ.
    :param env: as CrossQ.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`).
    :param floor_on: ``every`` (the paper) or ``advance``: which transitions the waypoint floor bounds
        (see :class:`~wayex.algorithms.targets.FloorOn`).
    :param mc_bound: also bound the target by the return of the transition's own episode where it
        ended in a success (see :class:`~wayex.algorithms.wayex_base.WayExMixin`).
    :param kwargs: every other CrossQ argument.
    """
