"""Give a loaded replay buffer more room, for a run trained on past the budget it was built for.

Why: a run's buffer holds ``min(buffer_size, steps)`` transitions (a 60k-step run does not
allocate a million rows). A run trained on to a larger budget (``wayex train --resume RUN
--steps N``) loads that smaller buffer from its checkpoint; left as it is, it would start to
overwrite its oldest transitions, which a run built for N steps from the start keeps.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _grown(array: np.ndarray, size: int) -> np.ndarray:
    grown = np.zeros((size, *array.shape[1:]), dtype=array.dtype)
    grown[: len(array)] = array
    return grown


def grow_replay_buffer(buffer: Any, size: int) -> None:
    """Enlarge an SB3 replay buffer (any subclass, dict observations included) to ``size`` rows, in place.

    Every per-row array (the first dimension the buffer's size: observations, actions, rewards,
    SB3's and HER's bookkeeping, a subclass's own columns such as the waypoint values) gets zero
    rows appended; the stored transitions keep their rows, and the next one goes to the first new
    row. Zero rows are never sampled: sampling reads rows below ``pos`` of a buffer that is not full.

    >>> from gymnasium.spaces import Box
    >>> from stable_baselines3.common.buffers import ReplayBuffer
    >>> buffer = ReplayBuffer(2, Box(-1, 1, (3,)), Box(-1, 1, (1,)))
    >>> for _ in range(2):
    ...     buffer.add(np.zeros((1, 3)), np.ones((1, 3)), np.zeros((1, 1)), np.ones(1), np.zeros(1), [{}])
    >>> buffer.full, buffer.pos
    (True, 0)
    >>> grow_replay_buffer(buffer, 5)
    >>> buffer.buffer_size, buffer.full, buffer.pos, buffer.observations.shape, buffer.size()
    (5, False, 2, (5, 1, 3), 2)

    :param buffer: the buffer; it must not have wrapped (overwritten a transition), which a buffer
        as large as its run's budget never has.
    :param size: the new number of rows, at least the present one.
    :raises ValueError: if ``size`` is smaller, or the buffer has wrapped (its rows are no longer in order).
    """
    old = int(buffer.buffer_size)
    if size < old:
        raise ValueError(f"a replay buffer of {old} rows cannot shrink to {size}")
    if size == old:
        return
    if buffer.full and buffer.pos != 0:
        raise ValueError(
            f"the replay buffer has wrapped (its next row is {buffer.pos} of {old}): its transitions are no longer "
            "in the order a larger buffer would hold them"
        )
    for name, value in list(vars(buffer).items()):
        if isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == old:
            setattr(buffer, name, _grown(value, size))
        elif isinstance(value, dict) and value and all(
            isinstance(v, np.ndarray) and v.ndim >= 1 and len(v) == old for v in value.values()
        ):
            setattr(buffer, name, {key: _grown(v, size) for key, v in value.items()})
    if buffer.full:  # exactly filled: the next transition goes to the first new row
        buffer.pos = old
        buffer.full = False
    buffer.buffer_size = size
