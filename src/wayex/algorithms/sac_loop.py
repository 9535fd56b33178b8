"""SB3's SAC with its update split into hooks, so that variants override only the critic target.

SB3 forms the target inside ``SAC.train()``; WayEx and MCAC change nothing else. Rather than each
copying the whole loop, both subclass :class:`CriticTargetSAC`, whose ``train()`` is the shared
loop of :mod:`wayex.algorithms.update_loop` with SAC's hooks
(:class:`~wayex.algorithms.sac_update.SACUpdate`), and override the target's hook: WayEx
:meth:`~wayex.algorithms.update_loop.ActorCriticUpdate._target_from_next`, MCAC
:meth:`~wayex.algorithms.update_loop.ActorCriticUpdate._critic_target` (and, to log the critics'
estimates, :meth:`~wayex.algorithms.update_loop.ActorCriticUpdate._observe_critic`).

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

from wayex.algorithms.colored_noise import ColoredNoise
from wayex.algorithms.fast_update import with_fused_adam
from wayex.algorithms.sac_update import SACUpdate


class CriticTargetSAC(SACUpdate, SAC):
    """SB3's SAC, with ``train()`` split at the critic target.

    Unchanged, it computes what SB3's SAC computes (tested to identical parameters): its
    ``train()`` is :class:`~wayex.algorithms.update_loop.ActorCriticUpdate`'s loop with SAC's hooks.
    Subclasses override :meth:`_target_from_next` or :meth:`_critic_target`, and to log the
    critics' estimates, :meth:`_observe_critic`; each puts what it logs in the
    :class:`~wayex.algorithms.train_log.TrainLog` it is given, whose means ``train()`` writes
    to the logger.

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
