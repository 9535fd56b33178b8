"""A replay buffer that stores the waypoint value of every transition at collection time."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize


class WaypointReplayBufferSamples(NamedTuple):
    """SB3's ``ReplayBufferSamples`` plus the waypoint values of both ends of each transition."""

    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    dones: th.Tensor
    rewards: th.Tensor
    discounts: th.Tensor | None
    waypoint_values: th.Tensor
    """Eq. 3 of the state the transition reached, s_{n+1}; shape (B, 1)."""
    waypoint_values_prev: th.Tensor
    """Eq. 3 of the state the transition left, s_n; shape (B, 1)."""
    waypoint_proximal: th.Tensor
    """1 where s_{n+1} was within its nearest waypoint's thresholds, else 0; shape (B, 1)."""
    waypoint_advanced: th.Tensor
    """1 where s_{n+1} was in the box of a waypoint beyond every box its episode had been in before, else 0; shape (B, 1)."""


class WaypointReplayBuffer(ReplayBuffer):
    """SB3 replay buffer that also keeps ``info["waypoint_value"]``, ``info["waypoint_value_prev"]``,
    ``info["waypoint_proximal"]`` and ``info["waypoint_advanced"]``.

    Values are read once, when the transition is added, so later growth of the thresholds does not
    rewrite history (as in Alg. 1, where r is computed during the roll-out).
    Takes the same arguments as :class:`stable_baselines3.common.buffers.ReplayBuffer`.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.waypoint_values = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.waypoint_values_prev = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.waypoint_proximal = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.waypoint_advanced = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)

    def __setstate__(self, state: dict[str, Any]) -> None:
        # a buffer pickled before waypoint_advanced existed: its runs bounded every transition
        # (floor_on="every"), which never reads the column
        self.__dict__.update(state)
        if "waypoint_advanced" not in state:
            self.waypoint_advanced = np.zeros_like(self.waypoint_proximal)

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        try:
            values = [info["waypoint_value"] for info in infos]
            prev = [info["waypoint_value_prev"] for info in infos]
            proximal = [info["waypoint_proximal"] for info in infos]
            advanced = [info["waypoint_advanced"] for info in infos]
        except KeyError:
            raise KeyError(
                "WaypointReplayBuffer needs info['waypoint_value'] from every step: wrap the env in WaypointRewardWrapper"
            ) from None
        self.waypoint_values[self.pos] = np.asarray(values, dtype=np.float32)
        self.waypoint_values_prev[self.pos] = np.asarray(prev, dtype=np.float32)
        self.waypoint_proximal[self.pos] = np.asarray(proximal, dtype=np.float32)
        self.waypoint_advanced[self.pos] = np.asarray(advanced, dtype=np.float32)
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> WaypointReplayBufferSamples:
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        base = transition_samples(self, batch_inds, env_indices, env)
        return WaypointReplayBufferSamples(*base, **self._waypoint_columns(batch_inds, env_indices))

    def _waypoint_columns(self, batch_inds: np.ndarray, env_indices: np.ndarray) -> dict[str, th.Tensor]:
        """The waypoint fields of :class:`WaypointReplayBufferSamples` for the given (step, env) cells.

        :param batch_inds: sampled steps.
        :param env_indices: the env of each sampled step.
        """
        cells = (batch_inds, env_indices)
        # fancy indexing has already copied: hand the fresh arrays over without a second copy
        return {
            "waypoint_values": self.to_torch(self.waypoint_values[cells].reshape(-1, 1), copy=False),
            "waypoint_values_prev": self.to_torch(self.waypoint_values_prev[cells].reshape(-1, 1), copy=False),
            "waypoint_proximal": self.to_torch(self.waypoint_proximal[cells].reshape(-1, 1), copy=False),
            "waypoint_advanced": self.to_torch(self.waypoint_advanced[cells].reshape(-1, 1), copy=False),
        }


def transition_samples(
    buffer: ReplayBuffer, batch_inds: np.ndarray, env_indices: np.ndarray, env: VecNormalize | None
) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor, th.Tensor, None]:
    """SB3's ``ReplayBuffer._get_samples`` with the env indices given, so that a subclass's own columns
    can be read from the same (step, env) cells as the rest of each transition.

    :param buffer: the replay buffer.
    :param batch_inds: sampled steps.
    :param env_indices: the env of each sampled step.
    :param env: the VecNormalize to apply, if any.
    :return: observations, actions, next observations, dones (time-outs excluded), rewards, and
        None for the discounts (single-step returns).
    """
    if buffer.optimize_memory_usage:
        next_obs = buffer._normalize_obs(buffer.observations[(batch_inds + 1) % buffer.buffer_size, env_indices, :], env)
    else:
        next_obs = buffer._normalize_obs(buffer.next_observations[batch_inds, env_indices, :], env)
    data = (
        buffer._normalize_obs(buffer.observations[batch_inds, env_indices, :], env),
        buffer.actions[batch_inds, env_indices, :],
        next_obs,
        (buffer.dones[batch_inds, env_indices] * (1 - buffer.timeouts[batch_inds, env_indices])).reshape(-1, 1),
        buffer._normalize_reward(buffer.rewards[batch_inds, env_indices].reshape(-1, 1), env),
    )
    # every array above is fresh (fancy indexing copies; a VecNormalize returns new arrays): no second copy
    obs, actions, next_o, dones, rewards = (buffer.to_torch(array, copy=False) for array in data)
    return obs, actions, next_o, dones, rewards, None
