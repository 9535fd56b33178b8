"""The parts of the fast SAC update (``fast_update=True``) that compute what SB3 computes, with less work.

Each was measured against SB3's own update (``benchmarks/throughput.py``); only what paid is here:

- the actor loss back-propagates into the actor's parameters alone: SB3's ``actor_loss.backward()``
  also fills the critics' weight gradients, which the next critic ``zero_grad()`` throws away, one
  critic backward's worth of matmuls per update;
- Adam runs fused (one kernel for all parameters of an optimizer instead of about ten small ops
  per parameter tensor);
- the target critics' Polyak average is one multi-tensor op per step instead of two per tensor;
- what is logged stays on the device until the end of ``train()``: one host sync per call, not
  several per gradient step (on CUDA each ``.item()`` waits for the GPU).

Tried and dropped (slower on CPU, see the benchmark): both critics as one batched ``bmm`` per
layer, which MKL runs no faster than two ``mm`` and whose weight stacking costs copies.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th


def with_fused_adam(policy_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """``policy_kwargs`` whose Adam optimizers run fused, a copy; any other optimizer is left as it is.

    The flag travels in the policy's ``optimizer_kwargs``, so a saved model reloads (with SB3 or
    wayex) with fused optimizers, and its optimizer state dicts carry ``fused=True`` too.

    :param policy_kwargs: the algorithm's ``policy_kwargs`` (None: SB3's defaults).
    :return: a new dict; ``optimizer_kwargs["fused"]`` is set unless the caller chose a value.

    >>> with_fused_adam({"net_arch": [64]})
    {'net_arch': [64], 'optimizer_kwargs': {'fused': True}}
    >>> with_fused_adam({"optimizer_class": th.optim.SGD})["optimizer_kwargs"]
    {}
    """
    kwargs = dict(policy_kwargs or {})
    optimizer_kwargs = dict(kwargs.get("optimizer_kwargs") or {})
    if kwargs.get("optimizer_class", th.optim.Adam) in (th.optim.Adam, th.optim.AdamW):
        # foreach and fused are exclusive in torch: a caller's foreach choice wins
        if not optimizer_kwargs.get("foreach"):
            optimizer_kwargs.setdefault("fused", True)
    kwargs["optimizer_kwargs"] = optimizer_kwargs
    return kwargs


def optimizer_parameters(optimizer: th.optim.Optimizer) -> list[th.Tensor]:
    """Every parameter an optimizer steps, in its order.

    :param optimizer: a torch optimizer.
    """
    return [param for group in optimizer.param_groups for param in group["params"]]


def soft_update(params: Sequence[th.Tensor], target_params: Sequence[th.Tensor], tau: float) -> None:
    """SB3's :func:`~stable_baselines3.common.utils.polyak_update` as two multi-tensor ops.

    The same arithmetic, ``target = target * (1 - tau) + tau * param``, in the same order, so the
    result is SB3's to the bit.

    :param params: the online parameters.
    :param target_params: the target parameters, updated in place, same length and shapes.
    :param tau: the Polyak coefficient in [0, 1].
    """
    if len(params) != len(target_params):
        raise ValueError(f"soft_update: {len(params)} parameters against {len(target_params)} targets")
    if not params:
        return
    with th.no_grad():
        targets = [target.data for target in target_params]
        th._foreach_mul_(targets, 1 - tau)
        th._foreach_add_(targets, [param.data for param in params], alpha=tau)


class DeviceLog:
    """Per-update scalars kept on the device, turned into means with one host sync.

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
