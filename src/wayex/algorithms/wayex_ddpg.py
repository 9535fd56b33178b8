"""WayEx on DDPG: TD3 without its tricks, as SB3 builds DDPG, with the waypoint critic target."""

from __future__ import annotations

from typing import Any, TypeVar

from stable_baselines3.common.type_aliases import MaybeCallback

from wayex.algorithms.targets import FloorOn, TargetMode
from wayex.algorithms.wayex_td3 import WayExTD3

SelfWayExDDPG = TypeVar("SelfWayExDDPG", bound="WayExDDPG")

_FIXED_BY_DDPG = ("policy_delay", "target_policy_noise", "target_noise_clip")


class WayExDDPG(WayExTD3):
    """DDPG whose critic learns from the WayEx target (:func:`~wayex.algorithms.targets.wayex_target`).

    Built as :class:`stable_baselines3.DDPG` is: TD3 with the policy updated every step, one
    critic unless ``policy_kwargs["n_critics"]`` says otherwise, and no target policy smoothing
    (the noise is clipped to 0), so V'(s') is the target critic at the target actor's action. It
    saves and loads as a DDPG model (``WayExDDPG.load("model.zip")``).

    :param policy: as DDPG.
    :param env: as DDPG.
    :param target_mode: ``bound`` (default), ``paper`` or ``reward``, see :class:`TargetMode`.
    :param waypoint_warmup_steps: gradient steps on the waypoint floor alone (Alg. 1: 1000).
    :param far_bootstrap: whether transitions into states near no waypoint bootstrap from the
        critic (the paper) or learn the far value alone (see :func:`wayex_target`); None: on for
        ``bound`` and ``paper``, off for ``reward``, where the far max makes the critic drift.
    :param floor_on: ``every`` (the paper) or ``advance``: which transitions the waypoint floor bounds
        (see :class:`~wayex.algorithms.targets.FloorOn`).
    :param mc_bound: also bound the target by the return of the transition's own episode where it
        ended in a success (see :class:`~wayex.algorithms.wayex_base.WayExMixin`).
    :param _init_setup_model: whether to build the networks now (SB3's ``load`` builds them later).
    :param kwargs: every other DDPG argument; ``policy_delay``, ``target_policy_noise`` and
        ``target_noise_clip`` are fixed by DDPG (use :class:`WayExTD3` to set them).
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        *,
        target_mode: TargetMode | str = TargetMode.BOUND,
        waypoint_warmup_steps: int = 1000,
        far_bootstrap: bool | None = None,
        floor_on: FloorOn | str = FloorOn.EVERY,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        fixed = sorted(set(kwargs) & set(_FIXED_BY_DDPG))
        if fixed:
            raise TypeError(f"WayExDDPG fixes {', '.join(fixed)} as DDPG does; use WayExTD3 to choose them")
        super().__init__(
            policy,
            env,
            target_mode=target_mode,
            waypoint_warmup_steps=waypoint_warmup_steps,
            far_bootstrap=far_bootstrap,
            floor_on=floor_on,
            policy_delay=1,
            target_noise_clip=0.0,
            # as in SB3's DDPG: a positive scale for the noise draw, which the clip above zeroes
            target_policy_noise=0.1,
            _init_setup_model=False,
            **kwargs,
        )
        if "n_critics" not in self.policy_kwargs:
            self.policy_kwargs["n_critics"] = 1
        if _init_setup_model:
            self._setup_model()

    def learn(
        self: SelfWayExDDPG,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DDPG",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfWayExDDPG:
        """As :meth:`stable_baselines3.DDPG.learn` (TensorBoard runs are named ``DDPG`` by default).

        :param total_timesteps: as DDPG.
        :param callback: as DDPG.
        :param log_interval: as DDPG.
        :param tb_log_name: as DDPG.
        :param reset_num_timesteps: as DDPG.
        :param progress_bar: as DDPG.
        """
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
