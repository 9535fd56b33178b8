"""WayEx on TQC: sb3-contrib's TQC with the waypoint critic target applied to every quantile."""

from __future__ import annotations

from typing import Any

import torch as th
from sb3_contrib import TQC
from sb3_contrib.common.utils import quantile_huber_loss

from wayex.algorithms.sac_update import SACUpdate
from wayex.algorithms.train_log import TrainLog
from wayex.algorithms.wayex_base import WayExMixin


class WayExTQC(WayExMixin, SACUpdate, TQC):
    """TQC whose quantile critics learn from the WayEx target (:func:`~wayex.algorithms.targets.wayex_target`).

    V'(s') is TQC's: the pooled quantiles of the target critics at a fresh action, sorted, the top
    ``top_quantiles_to_drop_per_net * n_critics`` dropped, minus the entropy term; one column per
    kept quantile, (B, N). The target is taken quantile by quantile: under ``bound`` every target
    quantile is ``max(floor, r + gamma (1 - d) z_i)``, so the floor bounds the whole return
    distribution from below. The update is sb3-contrib's ``TQC.train()``, which is SAC's
    (:class:`~wayex.algorithms.sac_update.SACUpdate`) but for the quantiles: the critics learn the
    quantile Huber loss and the actor maximises the mean quantile. The env must be wrapped in
    :class:`~wayex.wrappers.WaypointRewardWrapper`; the model saves and loads as a TQC model
    (``WayExTQC.load("model.zip")``).

    :param policy: as TQC.
    :param env: as TQC.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`).
    :param floor_on: ``every`` (the paper) or ``advance``: which transitions the waypoint floor bounds
        (see :class:`~wayex.algorithms.targets.FloorOn`).
    :param mc_bound: also bound the target by the return of the transition's own episode where it
        ended in a success (see :class:`~wayex.algorithms.wayex_base.WayExMixin`).
    :param kwargs: every other TQC argument.
    """

    def _next_values(self, replay_data: Any, ent_coef: th.Tensor | float | None) -> th.Tensor:
        """TQC's V'(s') per quantile: the kept (lowest) target quantiles minus the entropy term, (B, N).

        :param replay_data: the batch.
        :param ent_coef: the entropy coefficient of this update.
        """
        assert ent_coef is not None
        next_observations = replay_data.next_observations
        next_actions, next_log_prob = self.actor.action_log_prob(next_observations)
        next_quantiles = self.critic_target(next_observations, next_actions)  # (B, n_critics, n_quantiles)
        n_target_quantiles = self.critic.quantiles_total - self.top_quantiles_to_drop_per_net * self.critic.n_critics
        next_quantiles, _ = th.sort(next_quantiles.reshape(next_quantiles.shape[0], -1))
        return next_quantiles[:, :n_target_quantiles] - ent_coef * next_log_prob.reshape(-1, 1)

    def _observe_critic(self, current_q_values: Any, log: TrainLog) -> None:
        # (B, n_critics, n_quantiles): the first critic is the second axis here, the first of SAC's tuple
        log.append("train/q_mean", current_q_values[:, 0].mean())

    def _critic_loss(self, current_q_values: Any, target_q_values: th.Tensor) -> th.Tensor:
        # the (B, N) target broadcast over the critics, (B, 1, N); not summed over the quantiles, as in TQC
        return quantile_huber_loss(current_q_values, target_q_values.unsqueeze(1), sum_over_quantiles=False)

    def _policy_value(self, observations: th.Tensor, actions: th.Tensor) -> th.Tensor:
        return self.critic(observations, actions).mean(dim=2).mean(dim=1, keepdim=True)
