"""The one update loop of SB3's off-policy actor-critics, with a hook at each place they differ.

SB3 writes ``train()`` out once per algorithm: SAC, TD3 (and DDPG) and sb3-contrib's TQC and
CrossQ repeat the same loop (sample a batch, form the critic target, step the critic, maybe step
the actor, maybe move the target networks, log the means) and differ only in a few expressions.
wayex's variants (WayEx, MCAC, AWAC) change fewer still. :class:`ActorCriticUpdate` is that loop,
written once; an algorithm fills in the hooks where it differs:

=========================  ==========================================================
hook                       what it decides
=========================  ==========================================================
``_optimizers``            the optimizers whose learning rate follows the schedule
``_target_networks``       the (online, target, tau) pairs of a target update
``_sample_replay``         where a batch comes from (WayEx checks its waypoint columns)
``_sample_actor``          the actor's fresh actions before the target (SAC's entropy step)
``_next_values``           V'(s'), from the target networks: the one place it is computed
                           (CrossQ, which has none, takes it from its joint pass)
``_target_from_next``      what V'(s') becomes: ``r + gamma (1 - d) V'(s')`` unless overridden
``_critic_target``         the batch's target: ``_target_from_next`` of ``_next_values`` (MCAC:
                           also its Monte-Carlo return)
``_critic_estimates``      the critics' estimates for (s, a) and their target: the critic forward
                           after ``_critic_target``, or (CrossQ) one batch-norm pass for both
``_observe_critic``        statistics of the critics' estimates (WayEx's ``train/q_mean``)
``_critic_loss``           the loss of the estimates against the target
``_actor_update_due``      whether this update steps the actor (TD3's policy delay)
``_actor_loss``            the actor's loss
``_target_update_due``     whether this update moves the target networks
=========================  ==========================================================

The loop runs the hooks in SB3's order, so that each algorithm draws the same random numbers and
computes the same numbers as its SB3 ``train()`` (tested to identical parameters).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.vec_env import VecNormalize

from wayex.algorithms.fast_update import optimizer_parameters, soft_update
from wayex.algorithms.train_log import DeviceLog, HostLog, TrainLog, record_means

TargetPairs = list[tuple[Sequence[th.Tensor], Sequence[th.Tensor], float]]
"""(online tensors, their target copies, Polyak coefficient) for each set a target update moves."""


class ActorSample(NamedTuple):
    """The actor's fresh actions at a batch's states, drawn before the critic target as SAC draws them."""

    actions: th.Tensor
    """a ~ pi(s), shape (B, action_dim), in the graph of the actor's parameters."""
    log_prob: th.Tensor
    """log pi(a|s), shape (B, 1)."""
    ent_coef: th.Tensor
    """the entropy coefficient of this update, as it was before this update's step of it (where it is learnt)."""


class ActorCriticUpdate:
    """SB3's off-policy actor-critic ``train()``, once, for SAC, TD3, DDPG, TQC, CrossQ and their variants.

    Put it before the SB3 algorithm in the bases (after any mixin that overrides its hooks). The
    hooks without a default raise :class:`NotImplementedError`; each algorithm's class fills them.
    ``fast_update``, where an algorithm has it, runs the loop of
    :mod:`wayex.algorithms.fast_update`: the logged values kept on the device, the actor's
    backward pass restricted to the actor's parameters and one multi-tensor Polyak step.
    """

    # set by BaseAlgorithm / OffPolicyAlgorithm and the algorithm, which come after this class
    actor: Any
    critic: Any
    critic_target: Any
    gamma: float
    policy: Any
    replay_buffer: ReplayBuffer | None
    use_sde: bool
    _n_updates: int
    _vec_normalize_env: VecNormalize | None
    _update_learning_rate: Callable[[list[th.optim.Optimizer]], None]
    logger: Logger

    first_logged_keys: tuple[str, ...] = ()
    """The keys the algorithm's own SB3 ``train()`` records, in its order; the others follow them."""
    last_logged_keys: tuple[str, ...] = ()
    """Keys recorded after all others (SAC's ``train/ent_coef_loss``)."""

    def _optimizers(self) -> list[th.optim.Optimizer]:
        """The optimizers whose learning rate follows the schedule, in SB3's order."""
        raise NotImplementedError

    def _target_networks(self) -> TargetPairs:
        """What a target update moves, in SB3's order: (online, target, tau) for each set of tensors.

        Batch-norm running statistics come with tau 1: they are copied, not averaged (SB3 issue #996).
        """
        raise NotImplementedError

    def _sample_replay(self, batch_size: int) -> Any:
        """One batch from the replay buffer.

        :param batch_size: transitions in the batch.
        """
        assert self.replay_buffer is not None
        return self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)

    def _sample_actor(self, replay_data: Any, log: TrainLog) -> ActorSample | None:
        """The actor's fresh actions before the critic target, or None where it draws none there.

        SAC draws them first, and steps its entropy coefficient with them, so the target sees the
        coefficient of this update; TD3, AWAC and CrossQ draw their actor's actions after the
        critic step.

        :param replay_data: the batch.
        :param log: where the entropy coefficient's statistics go.
        """
        return None

    def _next_values(self, replay_data: Any, ent_coef: th.Tensor | float | None) -> th.Tensor:
        """V'(s') of the batch from the target networks, shape (B, 1) or (B, N) for quantiles.

        :param replay_data: the batch.
        :param ent_coef: this update's entropy coefficient (None where the algorithm has none).
        """
        raise NotImplementedError

    def _bellman_target(self, replay_data: Any, next_values: th.Tensor) -> th.Tensor:
        """``r + gamma (1 - d) V'(s')``, with the buffer's n-step discounts where it has them.

        :param replay_data: the batch.
        :param next_values: V'(s'), shape (B, 1) or (B, N).
        """
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        return replay_data.rewards + (1 - replay_data.dones) * discounts * next_values

    def _target_from_next(self, replay_data: Any, next_values: th.Tensor, update: int, log: TrainLog) -> th.Tensor:
        """What V'(s') becomes, under no_grad: the Bellman target unless a variant bounds it.

        Apart from :meth:`_critic_target`, so that a target written on V'(s') (WayEx's) applies
        wherever V'(s') comes from: the target networks, or CrossQ's joint pass.

        :param replay_data: the batch.
        :param next_values: V'(s'), shape (B, 1) or (B, N).
        :param update: the index of this gradient update since training began (0 for the first).
        :param log: where a variant puts the statistics of its target.
        """
        return self._bellman_target(replay_data, next_values)

    def _critic_target(self, replay_data: Any, ent_coef: th.Tensor | None, update: int, log: TrainLog) -> th.Tensor:
        """The critic target of the batch, under no_grad: :meth:`_target_from_next` of :meth:`_next_values`.

        MCAC overrides this: its target needs V' at each episode's last state as well as at s'.

        :param replay_data: the batch.
        :param ent_coef: this update's entropy coefficient, None where the algorithm has none.
        :param update: the index of this gradient update since training began (0 for the first).
        :param log: where a variant puts the statistics of its target.
        """
        return self._target_from_next(replay_data, self._next_values(replay_data, ent_coef), update, log)

    def _critic_estimates(
        self, replay_data: Any, ent_coef: th.Tensor | None, update: int, log: TrainLog
    ) -> tuple[Any, th.Tensor]:
        """The critics' estimates for the batch's (s, a), in the graph, and the target they learn.

        The target comes first, under no_grad, as SB3 computes it; the estimates are the online
        critics' forward pass. CrossQ, which has no target networks, overrides this: one pass of the
        critics over (s, a) and (s', a') gives both, so that batch norm sees the two together.

        :param replay_data: the batch.
        :param ent_coef: this update's entropy coefficient, None where the algorithm has none (or,
            as CrossQ, reads it here rather than with the actor's sample).
        :param update: the index of this gradient update since training began (0 for the first).
        :param log: where the target's statistics go.
        :return: the critics' output for (s, a) and the target, from :meth:`_critic_target`.
        """
        with th.no_grad():
            target_q_values = self._critic_target(replay_data, ent_coef, update, log)
        return self.critic(replay_data.observations, replay_data.actions), target_q_values

    def _observe_critic(self, current_q_values: Any, log: TrainLog) -> None:
        """See the critics' estimates for the batch's own actions, to log them (SB3 logs none).

        :param current_q_values: the critics' output for (s, a), still in the graph.
        :param log: where to put what is logged.
        """

    def _critic_loss(self, current_q_values: Any, target_q_values: th.Tensor) -> th.Tensor:
        """The critics' loss against the target.

        :param current_q_values: the critics' output for (s, a).
        :param target_q_values: from :meth:`_critic_estimates`.
        """
        raise NotImplementedError

    def _actor_update_due(self, gradient_step: int, update: int) -> bool:
        """Whether this update steps the actor (every one, unless the algorithm delays it).

        :param gradient_step: the index of the update in this ``train()`` call.
        :param update: the index of the update since training began.
        """
        return True

    def _actor_loss(self, replay_data: Any, sample: ActorSample | None, log: TrainLog) -> th.Tensor:
        """The actor's loss, with the critics just stepped.

        :param replay_data: the batch.
        :param sample: what :meth:`_sample_actor` drew for this update.
        :param log: where the actor's statistics go.
        """
        raise NotImplementedError

    def _target_update_due(self, gradient_step: int, update: int) -> bool:
        """Whether this update moves the target networks towards the online ones.

        :param gradient_step: the index of the update in this ``train()`` call.
        :param update: the index of the update since training began.
        """
        raise NotImplementedError

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """SB3's update loop, step for step, with each algorithm's hooks.

        With ``fast_update`` off it is SB3's to the bit: the same ops in the same order, each
        logged value read as SB3 reads it. The fast loop differs only where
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
        update_targets = soft_update if fast else polyak_update
        target_networks = self._target_networks()

        for gradient_step in range(gradient_steps):
            update = self._n_updates + gradient_step
            replay_data = self._sample_replay(batch_size)
            if self.use_sde:
                self.actor.reset_noise()
            sample = self._sample_actor(replay_data, log)
            ent_coef = None if sample is None else sample.ent_coef

            current_q_values, target_q_values = self._critic_estimates(replay_data, ent_coef, update, log)
            self._observe_critic(current_q_values, log)
            critic_loss = self._critic_loss(current_q_values, target_q_values)
            log.append("train/critic_loss", critic_loss)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            if self._actor_update_due(gradient_step, update):
                actor_loss = self._actor_loss(replay_data, sample, log)
                log.append("train/actor_loss", actor_loss)
                self.actor.optimizer.zero_grad()
                actor_loss.backward(inputs=actor_inputs)
                self.actor.optimizer.step()

            if self._target_update_due(gradient_step, update):
                for params, target_params, tau in target_networks:
                    update_targets(params, target_params, tau)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        record_means(self.logger, log.means(), first=self.first_logged_keys, last=self.last_logged_keys)
