"""Where an update loop puts the scalars it logs: read at once (SB3's way) or kept on the device.

SB3's ``train()`` turns each logged scalar into a float as soon as it is computed
(``loss.item()``); on CUDA every such read waits for the GPU to finish the work queued so far. The
update loops here append tensors to a :class:`TrainLog` instead, and write its means to the logger
at the end of ``train()``: :class:`HostLog` reads each value when it is appended, exactly as SB3
does, and :class:`DeviceLog` keeps them on the device and reads them all in one transfer.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch as th
from stable_baselines3.common.logger import Logger


class TrainLog(Protocol):
    """Per-update scalars of one ``train()`` call, by logger key."""

    def append(self, key: str, value: th.Tensor) -> None:
        """Keep one update's value of ``key``.

        :param key: the logger key, e.g. ``train/actor_loss``.
        :param value: a tensor with one element.
        """

    def means(self) -> dict[str, float]:
        """The mean of each key's values, keys in the order they were first appended."""


class HostLog:
    """Each scalar read to a float when it is appended, the means as SB3's ``np.mean`` of those floats.

    >>> log = HostLog()
    >>> log.append("loss", th.tensor(1.0)); log.append("loss", th.tensor(2.0))
    >>> log.means()
    {'loss': 1.5}
    """

    def __init__(self) -> None:
        self._values: dict[str, list[float]] = {}

    def append(self, key: str, value: th.Tensor) -> None:
        """Read and keep a scalar of this update (a host sync on an accelerator).

        :param key: what it is, e.g. ``train/actor_loss``.
        :param value: a tensor with one element.
        """
        self._values.setdefault(key, []).append(value.item())

    def means(self) -> dict[str, float]:
        """The mean of each key's values."""
        return {key: float(np.mean(values)) for key, values in self._values.items()}


class DeviceLog:
    """Per-update scalars kept on the device, turned into means with one host sync.

    The means are those of :class:`HostLog`: float64 means of the float32 values.

    >>> log = DeviceLog()
    >>> log.append("loss", th.tensor(1.0)); log.append("loss", th.tensor(2.0))
    >>> log.means()
    {'loss': 1.5}
    """

    def __init__(self) -> None:
        self._values: dict[str, list[th.Tensor]] = {}

    def append(self, key: str, value: th.Tensor) -> None:
        """Keep a scalar (any shape with one element) of this update.

        :param key: what it is, e.g. ``train/actor_loss``.
        :param value: the value; detached here, so no graph is kept alive.
        """
        self._values.setdefault(key, []).append(value.detach().reshape(()))

    def means(self) -> dict[str, float]:
        """The mean of each key's values, as SB3 logs them (float64 means of the float32 values)."""
        if not self._values:
            return {}
        keys = list(self._values)
        stacked = th.cat([th.stack(self._values[key]).float() for key in keys]).cpu().numpy()
        means, start = {}, 0
        for key in keys:
            count = len(self._values[key])
            means[key] = float(np.mean(stacked[start : start + count], dtype=np.float64))
            start += count
        return means


def record_means(logger: Logger, means: dict[str, float], *, first: tuple[str, ...] = (), last: tuple[str, ...] = ()) -> None:
    """Write a :class:`TrainLog`'s means to an SB3 logger, some keys first and some last.

    The order is the one SB3's own ``train()`` records its keys in, so that a wayex model's
    console and CSV columns line up with SB3's. A key in ``first`` or ``last`` that was never
    logged is skipped.

    :param logger: the algorithm's logger.
    :param means: from :meth:`TrainLog.means`.
    :param first: keys to record before the others, in this order.
    :param last: keys to record after the others, in this order.

    >>> from stable_baselines3.common.logger import configure
    >>> logger = configure(None, [])
    >>> record_means(logger, {"c": 3.0, "a": 1.0, "b": 2.0}, first=("a", "x"), last=("c",))
    >>> list(logger.name_to_value)
    ['a', 'b', 'c']
    """
    rest = [key for key in means if key not in first and key not in last]
    for key in (*first, *rest, *last):
        if key in means:
            logger.record(key, means[key])
