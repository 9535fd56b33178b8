"""Presets: named starting points for every ``wayex train`` setting.

A run's settings are resolved in three layers, each over the one before
(:func:`wayex.training.settings.resolve_settings`): the preset, then (where the preset takes them)
the task's own settings (``TaskSpec.train_defaults``), then what the user gave.
``wayex train TASK --preset paper --help-config`` prints every resolved setting and the layer it
came from.

``paper`` is the method exactly as the paper (Levy, Saini & Shrivastava) states it: Alg. 1's
target, Eq. 2-3's uniform thresholds growing by eps = 0.001 after 10 misses with no cap or window,
Eq. 3's far-value cliff, Eq. 4's sigma rule in the placement's own units, its batch size of 2048,
no task settings and none of wayex's extensions. Where the paper gives no number (the initial
threshold, SAC's constants) it takes the library's reading of the paper's text (the initial
threshold of 5 cm) or stable-baselines3's SAC default (tau 0.005, 100 random steps), never a
value tuned on a task. ``wayex`` is the project's recipe: the library's defaults, which go beyond
the paper wherever a measurement said so (docs/design.md), for WayEx RFCL's two curricula (demo
starts and the forward curriculum) and the waypoint floor on advances only
(:data:`WAYEX_SETTINGS`), and the task's own settings. The baselines take the library's defaults
under it: they stay the paper's baselines.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

PresetName = Literal["wayex", "paper"]


@dataclass(frozen=True, kw_only=True)
class Preset:
    """A named set of train settings (by the names of :data:`wayex.training.settings.SETTINGS`).

    :param name: what ``--preset`` takes.
    :param description: one line for ``--help``.
    :param settings: the values this preset gives, over the library's defaults.
    :param waypoint_settings: the values it gives, over ``settings``, only to the methods that learn
        from the waypoint reward (WayEx on any algorithm): a baseline under the preset stays the
        paper's baseline.
    """

    name: str
    description: str
    settings: Mapping[str, Any] = field(default_factory=dict)
    waypoint_settings: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "settings", MappingProxyType(dict(self.settings)))
        object.__setattr__(self, "waypoint_settings", MappingProxyType(dict(self.waypoint_settings)))

    def settings_for(self, *, uses_waypoints: bool) -> dict[str, Any]:
        """The values this preset gives a method.

        >>> get_preset("wayex").settings_for(uses_waypoints=False)
        {}

        :param uses_waypoints: whether the method learns from the waypoint reward.
        """
        return {**self.settings, **(self.waypoint_settings if uses_waypoints else {})}


PAPER_SETTINGS: dict[str, Any] = {
    "target": "paper",                    # Alg. 1: R = max(r, gamma * critic(s'))
    "waypoint_warmup_steps": 1000,        # §III-D: 1000 steps on r alone
    "floor_on": "every",                  # Alg. 1: every transition's target is the max
    "mc_bound": False,                    # Alg. 1: no bound but the waypoint value
    "initial_threshold": 0.05,            # Eq. 2: no number in the paper; the library's reading (5 cm)
    "threshold_step_multiplier": 0.0,     # Eq. 2: one uniform threshold per waypoint
    "threshold_steps": "both",            # (unused with a multiplier of 0)
    "threshold_growth": 0.001,            # §III-C: eps = 0.001 (the wayex preset: none, no growth)
    "misses_before_growth": 10,           # §III-C: after 10 consecutive misses
    "growth_window": None,                # §III-C: every miss counts
    "max_threshold_growth": None,         # §III-C: growth is not capped
    "near_value_slope": 0.0,              # Eq. 3: the far value off every box
    "near_value_radius": None,
    "near_window": None,
    "inside_value_slope": 0.0,            # Eq. 3: flat inside a box
    "inside_progress": 0.0,
    "observe_waypoints": False,           # the policy sees the env's observation only
    "retarget": False,                    # Eq. 2: the demo's own states are the waypoints
    "expansion": True,                    # Eq. 4
    "expansion_window": 25,
    "expansion_min_success": 0.05,
    "expansion_sigma_step": 0.001,
    "expansion_sigma_unit": "absolute",
    "expansion_full_share": 0.0,          # Eq. 4 alone widens the placements
    "demo_starts": 0.0,
    "forward_share": 0.0,
    "noise_color": 0.0,
    "target_entropy": None,
    "batch_size": 2048,                   # Fig. 3's caption
    "tau": 0.005,                         # SB3's SAC default (the paper gives none)
    "learning_starts": 100,               # SB3's SAC default (the paper gives none)
    "task_defaults": False,               # one general reward: no task settings
}
"""The paper's method, every constant from its text (§III-C to §III-E, Alg. 1, Fig. 3)."""

WAYEX_SETTINGS: dict[str, Any] = {
    "demo_starts": 0.5,                   # RFCL's reverse curriculum from the demo's states
    "forward_share": 0.8,                 # RFCL's forward curriculum over the task's placements
    "floor_on": "advance",                # the waypoint floor only on a transition into a new box
}
"""The project's recipe for WayEx over the library's defaults (docs/design.md, "The recipe"; the
measurements: docs/results.md): RFCL's two curricula and the floor on advances only."""

PRESETS: dict[str, Preset] = {
    "wayex": Preset(name="wayex", description="the project's recipe: the library's defaults, for WayEx RFCL's two curricula "
                    "and the floor on advances, and the task's own settings", waypoint_settings=WAYEX_SETTINGS),
    "paper": Preset(name="paper", description="the paper's method exactly as written (Eq. 2-4, Alg. 1, batch 2048)",
                    settings=PAPER_SETTINGS),
}
"""Every preset by name; ``wayex`` is the default."""


def get_preset(name: str) -> Preset:
    """The preset called ``name``.

    >>> get_preset("paper").settings["batch_size"]
    2048

    :param name: ``wayex`` or ``paper``.
    :raises ValueError: for another name, listing the presets.
    """
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; the presets are {', '.join(PRESETS)}") from None
