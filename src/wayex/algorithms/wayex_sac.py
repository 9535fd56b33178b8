"""WayEx on Soft Actor-Critic: SB3's SAC with the waypoint critic target."""

from __future__ import annotations

from wayex.algorithms.sac_loop import CriticTargetSAC
from wayex.algorithms.wayex_base import WayExMixin


class WayExSAC(WayExMixin, CriticTargetSAC):
    """SAC whose critic learns from the WayEx target (:func:`~wayex.algorithms.targets.wayex_target`).

    The env must be wrapped in :class:`~wayex.wrappers.WaypointRewardWrapper`; the replay buffer is
    :class:`~wayex.algorithms.buffers.WaypointReplayBuffer`. Everything else is SB3's SAC, and the
    model saves and loads as one (``WayExSAC.load("model.zip")``). V'(s') is SAC's soft value: the
    minimum of the target critics at a fresh action minus the entropy term
    (:func:`~wayex.algorithms.sac_update.soft_value`). The update is
    :class:`~wayex.algorithms.sac_loop.CriticTargetSAC`'s, with the WayEx target.

    :param policy: as SAC.
    :param env: as SAC.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`).
    :param floor_on: ``every`` (the paper) or ``advance``: which transitions the waypoint floor bounds
        (see :class:`~wayex.algorithms.targets.FloorOn`).
    :param mc_bound: also bound the target by the return of the transition's own episode where it
        ended in a success (see :class:`~wayex.algorithms.wayex_base.WayExMixin`).
    :param kwargs: every other SAC argument.
    """
