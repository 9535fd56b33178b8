"""Advantage-Weighted Actor-Critic (Nair et al., 2020) on SB3's SAC networks, optionally with MCAC."""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger
from torch.nn import functional as F

from wayex.algorithms.mcac import MCReturnReplayBufferSamples, mcac_target, next_and_tail_values, require_mc_return_buffer
from wayex.algorithms.sac_update import SACUpdate
from wayex.algorithms.train_log import TrainLog
from wayex.algorithms.update_loop import ActorSample

_ACTION_LIMIT = 1.0 - 1e-5


def awac_weights(advantages: th.Tensor, awac_lambda: float, max_weight: float | None) -> th.Tensor:
    """AWAC's policy weights ``w = B softmax(A / lambda)`` over the batch, clipped above at ``max_weight``.

    The softmax is exp(A / lambda) normalised so that the weights average 1 over the batch (rlkit's
    ``normalize_over_batch``), which keeps the actor's step size independent of the scale of Q.

    :param advantages: A(s, a) = Q(s, a) - V(s), shape (B, 1).
    :param awac_lambda: the temperature lambda (beta in rlkit); smaller imitates the best actions more greedily.
    :param max_weight: the largest weight one transition may get, or None for no clip.
    """
    weights = F.softmax(advantages / awac_lambda, dim=0) * advantages.shape[0]
    if max_weight is not None:
        weights = th.clamp(weights, max=max_weight)
    return weights


class AWAC(SACUpdate, SAC):
    """AWAC: a critic learnt by TD and an actor that maximises the advantage-weighted likelihood
    ``mean(w * log pi(a | s))`` of the replay buffer's actions (:func:`awac_weights`).

    Built on SAC's actor, critics and policy classes, so it saves and loads as an SB3 model
    (``AWAC.load("model.zip")``). AWAC has no entropy term: ``ent_coef`` is fixed to 0 (passing any
    other value raises), the critic target is ``r + gamma (1 - d) min_i Q'_i(s', a')``, a' ~ pi(s'),
    and the entropy of the actor is not optimised. The value V(s) of the advantage is
    ``min_i Q_i(s, a)`` at one action a ~ pi(s), as in rlkit.

    Demo transitions put in the replay buffer before ``learn()`` are learnt offline by
    :meth:`pretrain` (the paper: 25,000 gradient steps). The update is SAC's loop
    (:class:`~wayex.algorithms.sac_update.SACUpdate`) with AWAC's target and actor loss; as in
    rlkit, the actor's action a ~ pi(s) is drawn after the critic step, not before the target.

    :param policy: as SAC.
    :param env: as SAC.
    :param awac_lambda: the temperature lambda of the advantage weights (beta in rlkit; paper: 1).
    :param awac_max_weight: the clip of the normalised weights (mean 1): no transition counts more than
        this many average ones, so that one overestimated advantage cannot take over the actor's step.
        None for no clip.
    :param use_mcac: AWAC + MCAC: the critic target is :func:`~wayex.algorithms.mcac.mcac_target` and the
        replay buffer an :class:`~wayex.algorithms.mcac.MCReturnReplayBuffer` (set by default).
    :param kwargs: every other SAC argument.
    """

    # the losses first, as every SB3 algorithm records them, so that AWAC's logs line up with the others'
    first_logged_keys = (
        "train/actor_loss",
        "train/critic_loss",
        "awac/advantage_mean",
        "awac/weight_max",
        "awac/clipped_fraction",
        "mcac/mc_active_fraction",
    )
    last_logged_keys = ()

    def __init__(
        self,
        policy: Any,
        env: Any,
        *,
        awac_lambda: float = 1.0,
        awac_max_weight: float | None = 20.0,
        use_mcac: bool = False,
        **kwargs: Any,
    ) -> None:
        if awac_lambda <= 0:
            raise ValueError(f"awac_lambda must be > 0, got {awac_lambda}")
        if awac_max_weight is not None and awac_max_weight <= 0:
            raise ValueError(f"awac_max_weight must be > 0 or None, got {awac_max_weight}")
        ent_coef = kwargs.pop("ent_coef", 0.0)
        if isinstance(ent_coef, str) or float(ent_coef) != 0.0:
            raise ValueError(f"AWAC has no entropy term: ent_coef must be 0, got {ent_coef!r}")
        if use_mcac:
            require_mc_return_buffer(kwargs, owner="AWAC(use_mcac=True)")
        self.awac_lambda = awac_lambda
        self.awac_max_weight = awac_max_weight
        self.use_mcac = use_mcac
        super().__init__(policy, env, ent_coef=0.0, **kwargs)

    def pretrain(self, gradient_steps: int) -> None:
        """Offline gradient steps on what the replay buffer holds now, before the online ``learn()``.

        Leaves ``num_timesteps`` as it is. Before ``learn()`` the model has no logger yet; unless one
        was set with ``set_logger()``, the statistics of the pre-training go to a logger that
        ``learn()`` then replaces.

        :param gradient_steps: how many batches of ``batch_size`` to learn from.
        """
        if gradient_steps < 0:
            raise ValueError(f"gradient_steps must be >= 0, got {gradient_steps}")
        assert self.replay_buffer is not None
        if self.replay_buffer.size() == 0:
            raise ValueError("pretrain needs transitions in the replay buffer: add the demo transitions first")
        if not hasattr(self, "_logger"):
            # not set_logger(): that would mark the logger custom and keep learn() from configuring its own
            self._logger = Logger(folder=None, output_formats=[])
        if gradient_steps > 0:
            self.train(gradient_steps, batch_size=self.batch_size)
            self.logger.dump(step=self.num_timesteps)

    def _sample_actor(self, replay_data: Any, log: TrainLog) -> ActorSample | None:
        # no entropy coefficient to step, and the advantage's action is drawn with the actor's loss
        return None

    def _critic_target(self, replay_data: Any, ent_coef: th.Tensor | None, update: int, log: TrainLog) -> th.Tensor:
        """``r + gamma (1 - d) min_i Q'_i(s', a')``, a' ~ pi(s'), lifted to the MC return with ``use_mcac``.

        :param replay_data: the batch.
        :param ent_coef: None: AWAC has no entropy term.
        :param update: the index of this gradient update since training began.
        :param log: where MCAC's share of lifted targets (``mcac/mc_active_fraction``) goes.
        """
        if not self.use_mcac:
            return self._bellman_target(replay_data, self._next_values(replay_data, 0.0))
        assert isinstance(replay_data, MCReturnReplayBufferSamples)
        next_values, tail_values = next_and_tail_values(self.actor, self.critic_target, replay_data, 0.0)
        bellman = self._bellman_target(replay_data, next_values)
        target_q_values = mcac_target(
            bellman, replay_data.mc_returns, replay_data.tail_discounts, tail_values, replay_data.mc_valid
        )
        log.append("mcac/mc_active_fraction", (target_q_values > bellman).float().mean())
        return target_q_values

    def _actor_loss(self, replay_data: Any, sample: ActorSample | None, log: TrainLog) -> th.Tensor:
        """``-mean(w * log pi(a | s))`` over the batch's own actions a, w from :func:`awac_weights`.

        :param replay_data: the batch.
        :param sample: None: the advantage's action a ~ pi(s) is drawn here.
        :param log: where the advantages' mean, the largest weight and the clipped share go.
        """
        mean_actions, log_std, dist_kwargs = self.actor.get_action_dist_params(replay_data.observations)
        distribution = self.actor.action_dist.proba_distribution(mean_actions, log_std, **dist_kwargs)
        # SAC's actions are tanh-squashed: a buffer action at the bound (e.g. a clipped demo action)
        # has no finite pre-tanh value; this clamp (as jaxrl's AWAC) caps it at atanh = 6.1
        buffer_actions = replay_data.actions.clamp(-_ACTION_LIMIT, _ACTION_LIMIT)
        log_prob = distribution.log_prob(buffer_actions).reshape(-1, 1)
        with th.no_grad():
            actions_pi = distribution.sample()
            q_data = th.cat(self.critic(replay_data.observations, replay_data.actions), dim=1).min(dim=1, keepdim=True)[0]
            v_pi = th.cat(self.critic(replay_data.observations, actions_pi), dim=1).min(dim=1, keepdim=True)[0]
            advantages = q_data - v_pi
            weights = awac_weights(advantages, self.awac_lambda, self.awac_max_weight)
        log.append("awac/advantage_mean", advantages.mean())
        log.append("awac/weight_max", weights.max())
        if self.awac_max_weight is not None:
            log.append("awac/clipped_fraction", (weights >= self.awac_max_weight).float().mean())
        return -(weights * log_prob).mean()
