"""SB3's SAC update with its critic target as a method, so that variants override only the target.

SB3 forms the target inside ``SAC.train()``; WayEx and MCAC change nothing else. Rather than each
copying the whole loop, both subclass :class:`CriticTargetSAC` and override
:meth:`~CriticTargetSAC._critic_target` (and, to log the critics' estimates,
:meth:`~CriticTargetSAC._observe_critic`).

``fast_update=True`` runs the same loop with less work (:mod:`wayex.algorithms.fast_update`):
same losses, targets and parameters, to float tolerance (tested against the reference loop).

``noise_color=beta`` samples the rollouts' actions with colored noise
(:mod:`wayex.algorithms.colored_noise`) in place of SAC's white noise; the update is unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

from wayex.algorithms.colored_noise import ColoredNoise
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
    :param noise_color: the exponent beta of the rollouts' noise spectrum ``1/f**beta``: 0 is SAC's
        own white noise, 1 pink, 2 red. Only the actions taken in the env change (``tanh(mean +
        std * noise)`` with the policy's own mean and std); the update still draws white noise,
        as in Eberhard et al. (2023). The warm-up's uniform random actions stay as they are.
    :param noise_sequence_length: samples per colored-noise sequence: the task's episode length.
    :param kwargs: every other SAC argument.
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        *,
        fast_update: bool = False,
        noise_color: float = 0.0,
        noise_sequence_length: int = 1000,
        **kwargs: Any,
    ) -> None:
        if not np.isfinite(noise_color) or noise_color < 0:
            raise ValueError(f"noise_color must be >= 0 (0 white, 1 pink, 2 red), got {noise_color}")
        if noise_color > 0 and kwargs.get("use_sde", False):
            raise ValueError("noise_color and use_sde are two kinds of correlated exploration: choose one")
        self.fast_update = fast_update
        self.noise_color = float(noise_color)
        self.noise_sequence_length = int(noise_sequence_length)
        self._colored_noise: ColoredNoise | None = None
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

    def _excluded_save_params(self) -> list[str]:
        # the noise's generator and sequences: a loaded or resumed model draws new ones
        return [*super()._excluded_save_params(), "_colored_noise"]

    def _rollout_noise(self, n_envs: int) -> ColoredNoise:
        noise = self._colored_noise
        if noise is None or noise.n_envs != n_envs:
            action_dim = int(np.prod(self.action_space.shape))  # type: ignore[arg-type]
            noise = ColoredNoise(
                beta=self.noise_color, action_dim=action_dim, sequence_length=self.noise_sequence_length, n_envs=n_envs, seed=self._noise_seed()
            )
            self._colored_noise = noise
        return noise

    def _noise_seed(self) -> list[int] | None:
        # the step count too: a resumed run draws new sequences rather than its first ones again
        return None if self.seed is None else [int(self.seed), int(self.num_timesteps)]

    def _sample_action(self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """SB3's exploration action, with colored noise in place of white where ``noise_color > 0``."""
        # load() runs __init__ before restoring the saved attributes: a model saved before the
        # option existed has noise_color 0 and no noise source
        if self.noise_color == 0.0 or self.num_timesteps < learning_starts or not isinstance(self.action_space, spaces.Box):
            return super()._sample_action(learning_starts, action_noise, n_envs)
        noise = self._rollout_noise(n_envs).sample()
        observation, _ = self.policy.obs_to_tensor(self._last_obs)  # type: ignore[arg-type]
        with th.no_grad():
            mean, log_std, _ = self.actor.get_action_dist_params(observation)
            epsilon = th.as_tensor(noise, dtype=mean.dtype, device=mean.device)
            scaled_action = th.tanh(mean + log_std.exp() * epsilon).cpu().numpy()
        if action_noise is not None:
            scaled_action = np.clip(scaled_action + action_noise(), -1, 1)
        return self.policy.unscale_action(scaled_action), scaled_action

    def _store_transition(self, replay_buffer: Any, buffer_action: np.ndarray, new_obs: Any, reward: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]) -> None:
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        if self._colored_noise is not None:
            for env in np.flatnonzero(dones):
                self._colored_noise.reset(int(env))  # each episode its own sequence, from its start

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
