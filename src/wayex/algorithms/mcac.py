"""Monte Carlo Augmented Actor-Critic (Wilcox et al., NeurIPS 2022) on SB3's SAC.

The critic target is ``max(Bellman target, Monte-Carlo return-to-go)``, where the return-to-go of a
transition is computed once its episode has ended. Unlike the public MCAC code, an episode that ends
by a time-out is bootstrapped from the target critic at its last state, so a truncated episode's
return is not mistaken for the value of a terminal state.
"""

from __future__ import annotations

from collections import deque
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.vec_env import VecNormalize
from stable_baselines3.sac.policies import Actor

from wayex.algorithms.buffers import transition_samples
from wayex.algorithms.sac_loop import CriticTargetSAC
from wayex.algorithms.sac_update import soft_value
from wayex.algorithms.train_log import TrainLog


class MCReturnReplayBufferSamples(NamedTuple):
    """SB3's ``ReplayBufferSamples`` plus the Monte-Carlo return-to-go of each transition."""

    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    dones: th.Tensor
    rewards: th.Tensor
    discounts: th.Tensor | None
    mc_returns: th.Tensor
    """G_t = r_t + gamma r_{t+1} + ... + gamma^(L-1-t) r_{L-1} of the transition's episode; shape (B, 1)."""
    tail_discounts: th.Tensor
    """gamma^(L-t) when the episode was truncated by a time-out, 0 when it terminated; shape (B, 1)."""
    tail_observations: th.Tensor
    """The episode's final next-observation s_L, to bootstrap a truncated tail; shape (B, *obs_shape)."""
    mc_valid: th.Tensor
    """1 where the episode has ended (the MC fields hold), 0 while it is still running; shape (B, 1)."""


class MCReturnReplayBuffer(ReplayBuffer):
    """SB3 replay buffer that computes every transition's Monte-Carlo return-to-go when its episode ends.

    An episode of env ``i`` ends at the ``add()`` whose ``done[i]`` is true; it was truncated (and its
    tail is bootstrapped) when ``infos[i]["TimeLimit.truncated"]`` is true and the buffer handles
    time-outs (``handle_timeout_termination``, SB3's default), otherwise it terminated. Transitions of
    an episode that has not ended are sampled with ``mc_valid = 0``.

    Transitions of one env form one episode only while they are contiguous: an ``add()`` whose
    observation is not (to float tolerance) the previous next-observation of that env (e.g. the env was reset by a new
    ``learn()`` call mid-episode) abandons the pending episode, whose transitions then never get an
    MC return. Episodes longer than the buffer keep the returns of their transitions still stored.

    :param buffer_size: as ReplayBuffer.
    :param observation_space: as ReplayBuffer.
    :param action_space: as ReplayBuffer.
    :param device: as ReplayBuffer.
    :param n_envs: as ReplayBuffer.
    :param optimize_memory_usage: as ReplayBuffer.
    :param handle_timeout_termination: as ReplayBuffer; when False, time-outs count as terminations
        for the MC returns too, as they do for SB3's Bellman target.
    :param gamma: the discount of the returns; must be the algorithm's gamma.
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        *,
        gamma: float,
    ) -> None:
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
        )
        self.gamma = gamma
        self.mc_returns = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.tail_discounts = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.mc_valid = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        # A copy of s_L per transition rather than an index into next_observations: with
        # optimize_memory_usage the next observation of an episode's last step is overwritten by the
        # next episode's first observation.
        self.tail_observations = np.zeros((self.buffer_size, self.n_envs, *self.obs_shape), dtype=observation_space.dtype)
        self._init_pending()

    def _init_pending(self) -> None:
        self._pending: list[deque[int]] = [deque() for _ in range(self.n_envs)]
        self._pending_next_obs: list[np.ndarray | None] = [None] * self.n_envs

    def reset(self) -> None:
        super().reset()
        self.mc_valid[:] = 0.0
        self._init_pending()

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        pos = self.pos
        # in the stored dtype, so that a float64 observation matches its float32 copy
        obs_arr = np.asarray(obs).reshape((self.n_envs, *self.obs_shape)).astype(self.observations.dtype)
        next_arr = np.array(next_obs).reshape((self.n_envs, *self.obs_shape)).astype(self.observations.dtype)
        done_arr = np.asarray(done).reshape(self.n_envs)
        super().add(obs, next_obs, action, reward, done, infos)
        # the cell now holds a new transition whose episode has not ended
        self.mc_valid[pos] = 0.0
        for env in range(self.n_envs):
            pending = self._pending[env]
            if pending and pending[0] == pos:
                # an episode longer than the buffer: its oldest transition was just overwritten
                pending.popleft()
            last_next = self._pending_next_obs[env]
            # a tolerance for observations computed twice (s + delta against the next s), not for resets
            if pending and last_next is not None and not np.allclose(obs_arr[env], last_next, rtol=1e-5, atol=1e-6):
                pending.clear()
            pending.append(pos)
            self._pending_next_obs[env] = next_arr[env]
            if done_arr[env]:
                truncated = self.handle_timeout_termination and bool(infos[env].get("TimeLimit.truncated", False))
                self._close_episode(env, truncated, next_arr[env])

    def _close_episode(self, env: int, truncated: bool, final_next_obs: np.ndarray) -> None:
        positions = np.fromiter(self._pending[env], dtype=np.int64)
        rewards = self.rewards[positions, env].astype(np.float64)
        returns = np.empty_like(rewards)
        running = 0.0
        for t in range(len(rewards) - 1, -1, -1):
            running = rewards[t] + self.gamma * running
            returns[t] = running
        self.mc_returns[positions, env] = returns
        steps_to_end = np.arange(len(rewards), 0, -1, dtype=np.float64)
        self.tail_discounts[positions, env] = self.gamma**steps_to_end if truncated else 0.0
        self.tail_observations[positions, env] = final_next_obs
        self.mc_valid[positions, env] = 1.0
        self._pending[env].clear()
        self._pending_next_obs[env] = None

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> MCReturnReplayBufferSamples:
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        return MCReturnReplayBufferSamples(
            *transition_samples(self, batch_inds, env_indices, env), **self._mc_columns(batch_inds, env_indices, env)
        )

    def _mc_columns(self, batch_inds: np.ndarray, env_indices: np.ndarray, env: VecNormalize | None) -> dict[str, th.Tensor]:
        """The Monte-Carlo fields of :class:`MCReturnReplayBufferSamples` for the given (step, env) cells.

        :param batch_inds: sampled steps.
        :param env_indices: the env of each sampled step (the same cells as the rest of the transition).
        :param env: the VecNormalize to apply to the tail observations, if any.
        """
        if env is not None and env.norm_reward:
            # the returns are sums of raw rewards: SB3's clipped, per-reward normalisation cannot be applied to them
            raise ValueError("MCReturnReplayBuffer does not support VecNormalize(norm_reward=True)")
        cells = (batch_inds, env_indices)
        return {
            "mc_returns": self.to_torch(self.mc_returns[cells].reshape(-1, 1)),
            "tail_discounts": self.to_torch(self.tail_discounts[cells].reshape(-1, 1)),
            "tail_observations": self.to_torch(self._normalize_obs(self.tail_observations[batch_inds, env_indices, :], env)),
            "mc_valid": self.to_torch(self.mc_valid[cells].reshape(-1, 1)),
        }


def mcac_target(
    bellman_target: th.Tensor,
    mc_returns: th.Tensor,
    tail_discounts: th.Tensor,
    tail_values: th.Tensor,
    mc_valid: th.Tensor,
) -> th.Tensor:
    """The MCAC critic target ``max(y_Bellman, G_t + tail_discount * V'(s_L))`` for a batch.

    :param bellman_target: the algorithm's own target, e.g. ``r + gamma (1 - d) V'(s')``, shape (B, 1).
    :param mc_returns: discounted reward-to-go G_t of each transition, shape (B, 1).
    :param tail_discounts: gamma^(L-t) for truncated episodes, 0 for terminated ones, shape (B, 1).
    :param tail_values: the algorithm's V'(s_L) at each episode's final next-observation, shape (B, 1).
    :param mc_valid: 1 where the episode has ended; elsewhere the Bellman target alone, shape (B, 1).
    """
    # where, not a product with the tail discount: V'(s_L) of a terminated episode is never read
    tail = th.where(tail_discounts > 0, tail_discounts * tail_values, th.zeros_like(tail_values))
    return th.where(mc_valid > 0, th.maximum(bellman_target, mc_returns + tail), bellman_target)


def next_and_tail_values(
    actor: Actor,
    critic_target: ContinuousCritic,
    replay_data: MCReturnReplayBufferSamples,
    ent_coef: th.Tensor | float,
) -> tuple[th.Tensor, th.Tensor]:
    """:func:`~wayex.algorithms.sac_update.soft_value` of the next and the tail observations, in one pass.

    :param actor: the policy's actor.
    :param critic_target: the target critics.
    :param replay_data: a batch from :class:`MCReturnReplayBuffer`.
    :param ent_coef: the entropy coefficient (0 for no entropy term).
    """
    batch = replay_data.next_observations.shape[0]
    both = th.cat([replay_data.next_observations, replay_data.tail_observations], dim=0)
    values = soft_value(actor, critic_target, both, ent_coef)
    return values[:batch], values[batch:]


def require_mc_return_buffer(kwargs: dict[str, Any], *, owner: str) -> None:
    """Make an algorithm's keyword arguments use :class:`MCReturnReplayBuffer` with the algorithm's gamma.

    Sets the class and ``replay_buffer_kwargs["gamma"]`` where they are missing; edits ``kwargs`` in place.

    :param kwargs: the SB3 keyword arguments of the algorithm.
    :param owner: the algorithm's name, for the error messages.
    """
    rb = kwargs.get("replay_buffer_class")
    if rb is not None and not (isinstance(rb, type) and issubclass(rb, MCReturnReplayBuffer)):
        raise ValueError(f"{owner} needs an MCReturnReplayBuffer (or a subclass) as replay_buffer_class")
    kwargs["replay_buffer_class"] = rb or MCReturnReplayBuffer
    gamma = kwargs.get("gamma", 0.99)
    rb_kwargs = dict(kwargs.get("replay_buffer_kwargs") or {})
    # the bound holds only if the returns are discounted as the Bellman target is
    if rb_kwargs.setdefault("gamma", gamma) != gamma:
        raise ValueError(f"{owner}: replay_buffer_kwargs['gamma'] = {rb_kwargs['gamma']} differs from gamma = {gamma}")
    kwargs["replay_buffer_kwargs"] = rb_kwargs


class MCACSAC(CriticTargetSAC):
    """SAC whose critic learns from the MCAC target (:func:`mcac_target`).

    The replay buffer is :class:`MCReturnReplayBuffer` (set by default, with the algorithm's gamma).
    The tail value V'(s_L) is SAC's soft next value: min of the target critics at a ~ pi(s_L) minus
    the entropy term. The MC return itself has no entropy bonus, as in the MCAC paper. Everything else
    is SB3's SAC (the update of :class:`~wayex.algorithms.sac_loop.CriticTargetSAC`), and the model
    saves and loads as one (``MCACSAC.load("model.zip")``).

    :param policy: as SAC.
    :param env: as SAC.
    :param kwargs: every other SAC argument.
    """

    def __init__(self, policy: Any, env: Any, **kwargs: Any) -> None:
        require_mc_return_buffer(kwargs, owner="MCACSAC")
        super().__init__(policy, env, **kwargs)

    def _critic_target(self, replay_data: Any, ent_coef: th.Tensor | None, update: int, log: TrainLog) -> th.Tensor:
        assert ent_coef is not None
        next_values, tail_values = next_and_tail_values(self.actor, self.critic_target, replay_data, ent_coef)
        bellman = self._bellman_target(replay_data, next_values)
        target_q_values = mcac_target(
            bellman, replay_data.mc_returns, replay_data.tail_discounts, tail_values, replay_data.mc_valid
        )
        log.append("mcac/mc_valid_fraction", replay_data.mc_valid.mean())
        log.append("mcac/mc_active_fraction", (target_q_values > bellman).float().mean())
        return target_q_values
