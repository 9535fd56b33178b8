"""Expert demonstrations as replay-buffer transitions, for the baselines that learn from them.

WayEx reads only a demonstration's states; SAC + RB, MCAC and AWAC need its raw observations and
actions, scored with the task's sparse reward: -1 per step, 0 on the step that reaches the goal,
which ends the episode (a true termination). A demonstration that did not succeed ends in a time-out.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer

from wayex.demo import Demonstration
from wayex.errors import DemoError


def add_demonstrations(buffer: ReplayBuffer, demos: Sequence[Demonstration], *, method: str = "this method") -> int:
    """Append every transition of ``demos`` to ``buffer``, in order, as one episode per demo.

    Buffers that compute something when an episode ends (the Monte-Carlo returns of MCAC) see the
    same ``done`` / ``TimeLimit.truncated`` signals as from an online episode.

    :param buffer: an SB3 replay buffer with ``n_envs == 1``.
    :param demos: demonstrations with ``observations`` and ``actions``.
    :param method: the method's name, for the error message.
    :return: the number of transitions added.
    :raises DemoError: if a demo lacks observations or actions, or their shapes do not fit the buffer.
    """
    if buffer.n_envs != 1:
        raise ValueError(f"demonstrations go into a single-env buffer, this one has n_envs={buffer.n_envs}")
    check_demonstrations(demos, obs_shape=tuple(buffer.obs_shape), action_dim=buffer.action_dim, method=method)
    added = 0
    for demo in demos:
        observations = np.asarray(demo.observations, dtype=np.float32)
        actions = np.asarray(demo.actions, dtype=np.float32)
        # SB3 stores actions rescaled to [-1, 1]; scripted experts may also exceed the bounds the env clips to
        low, high = buffer.action_space.low, buffer.action_space.high
        actions = 2.0 * (np.clip(actions, low, high) - low) / (high - low) - 1.0
        steps = len(actions)
        for t in range(steps):
            last = t == steps - 1
            reached_goal = last and demo.success
            buffer.add(
                observations[t : t + 1],
                observations[t + 1 : t + 2],
                actions[t : t + 1],
                np.array([0.0 if reached_goal else -1.0], dtype=np.float32),
                np.array([last]),
                [{"TimeLimit.truncated": last and not demo.success}],
            )
            added += 1
    return added


def check_demonstrations(
    demos: Sequence[Demonstration], *, obs_shape: tuple[int, ...], action_dim: int, method: str = "this method"
) -> None:
    """Refuse demonstrations that cannot become transitions of an env with these spaces.

    :param demos: the demonstrations.
    :param obs_shape: the env's observation shape.
    :param action_dim: the env's action size.
    :param method: the method's name, for the error message.
    :raises DemoError: saying which demo is unusable and why.
    """
    for index, demo in enumerate(demos):
        where = f"{method} needs demonstrations with observations and actions; demo {index} of {demo.task_id!r}"
        if demo.observations is None or demo.actions is None:
            raise DemoError(f"{where} has {'no observations' if demo.observations is None else 'no actions'}: record it with `wayex demo record`")
        observations, actions = np.asarray(demo.observations), np.asarray(demo.actions)
        if observations.shape[1:] != tuple(obs_shape) or actions.shape[1:] != (action_dim,):
            raise DemoError(
                f"{where} has observations {observations.shape[1:]} and actions {actions.shape[1:]}, "
                f"the task env has {tuple(obs_shape)} and ({action_dim},): was it recorded on another task?"
            )
