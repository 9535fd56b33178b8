"""A replay buffer with both the waypoint values and the Monte-Carlo returns of each transition."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecNormalize

from wayex.algorithms.buffers import WaypointReplayBuffer, transition_samples
from wayex.algorithms.mcac import MCReturnReplayBuffer


class WaypointMCReturnReplayBufferSamples(NamedTuple):
    """:class:`~wayex.algorithms.buffers.WaypointReplayBufferSamples` plus the Monte-Carlo fields of
    :class:`~wayex.algorithms.mcac.MCReturnReplayBufferSamples` (same meanings, same shapes)."""

    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    dones: th.Tensor
    rewards: th.Tensor
    discounts: th.Tensor | None
    waypoint_values: th.Tensor
    waypoint_values_prev: th.Tensor
    waypoint_proximal: th.Tensor
    waypoint_advanced: th.Tensor
    mc_returns: th.Tensor
    tail_discounts: th.Tensor
    tail_observations: th.Tensor
    mc_valid: th.Tensor


class WaypointMCReturnReplayBuffer(WaypointReplayBuffer, MCReturnReplayBuffer):
    """The replay buffer of WayEx with the Monte-Carlo bound (``mc_bound=True``).

    It stores what :class:`~wayex.algorithms.buffers.WaypointReplayBuffer` stores and, like
    :class:`~wayex.algorithms.mcac.MCReturnReplayBuffer`, each transition's discounted return-to-go
    once its episode has ended; a sampled transition carries both, read from the same (step, env)
    cell. The episodes are the agent's own: no demo action is needed. Its ``add`` is the two
    parents' in turn: the waypoint columns are stored at ``pos`` before the returns' bookkeeping
    reads it.

    :param buffer_size: as ReplayBuffer.
    :param observation_space: as ReplayBuffer.
    :param action_space: as ReplayBuffer.
    :param device: as ReplayBuffer.
    :param n_envs: as ReplayBuffer.
    :param optimize_memory_usage: as ReplayBuffer.
    :param handle_timeout_termination: as ReplayBuffer.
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
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
            gamma=gamma,
        )

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> WaypointMCReturnReplayBufferSamples:
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        return WaypointMCReturnReplayBufferSamples(
            *transition_samples(self, batch_inds, env_indices, env),
            **self._waypoint_columns(batch_inds, env_indices),
            **self._mc_columns(batch_inds, env_indices, env),
        )
