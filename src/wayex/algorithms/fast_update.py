"""The parts of the fast SAC update (``fast_update=True``) that compute what SB3 computes, with less work.

- the actor loss back-propagates into the actor's parameters alone: SB3's ``actor_loss.backward()``
  also fills the critics' weight gradients, which the next critic ``zero_grad()`` throws away, one
  critic backward's worth of matmuls per update;
- Adam runs fused (one kernel for all parameters of an optimizer instead of about ten small ops
  per parameter tensor);
- the target critics' Polyak average is one multi-tensor op per step instead of two per tensor;
- what is logged, the losses and the WayEx and MCAC statistics, stays on the device until the end
  of ``train()`` (:class:`~wayex.algorithms.train_log.DeviceLog`): one read of the logged values
  per call instead of an ``.item()`` per value per update. The replay buffer still copies each
  batch to the device with SB3's blocking copy, so on CUDA each update waits for the GPU there.

``benchmarks/throughput.py`` measures the whole fast update against the reference one; it does not
time these parts one by one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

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
