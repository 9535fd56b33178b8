"""Reading config.yaml files written by earlier versions of wayex.

Version 1 (no ``schema_version`` key) was one flat mapping of the settings (the names of
:data:`wayex.training.settings.SETTINGS`), resolved by the flat config of that version; a key it
lacks is a setting newer than the file, which the run trained without (:data:`SETTINGS_BEFORE_THEY_EXISTED`)
or at that version's default (:data:`VERSION_1_DEFAULTS`). Migrated, a file holds the run's own
settings, each one given: no preset or task setting of today replaces what it says.
"""

from __future__ import annotations

from typing import Any

from wayex.errors import ConfigError

VERSION_1_DEFAULTS: dict[str, Any] = {
    "task": "door-open", "method": "wayex", "algo": "sac", "preset": "wayex", "demos": 1, "demo": None,
    "demo_index": 0, "demo_seed": None, "steps": 100000, "seed": 0, "target": "bound", "out": None, "batch_size": 256,
    "learning_rate": 0.0003, "gamma": 0.99, "buffer_size": 1000000, "learning_starts": None, "tau": 0.02,
    "net_arch": [256, 256], "critic_net_arch": None, "ent_coef": "auto", "action_noise": 0.1, "noise_color": 0.0,
    "target_entropy": None, "pretrain_steps": 25000, "awac_lambda": 1.0, "her_goals": 4, "far_bootstrap": None,
    "waypoint_warmup_steps": 1000, "initial_threshold": 0.02, "threshold_step_multiplier": 2.0, "threshold_steps": "next",
    "threshold_growth": 0.001, "misses_before_growth": 10, "growth_window": 5, "max_threshold_growth": 1.0,
    "near_value_slope": 5.0, "near_value_radius": None, "near_window": None, "near_beyond_window": "far",
    "inside_value_slope": 0.0, "inside_progress": 0.0, "observe_waypoints": None, "feature_scale": None,
    "retarget": False, "mc_bound": False,
    "expansion": True, "expansion_window": 25, "expansion_min_success": 0.05, "expansion_sigma_step": 0.001,
    "expansion_sigma_unit": "absolute", "expansion_full_share": 0.0, "demo_starts": 0.0, "demo_start_step": 5,
    "demo_start_window": 10, "demo_start_min_success": 0.2, "demo_start_target_entropy": None, "forward_share": 0.0,
    "forward_pool": 100, "forward_window": 10, "eval_freq": 5000,
    "eval_episodes": 10, "eval_full_episodes": 20, "checkpoint_freq": None, "keep_checkpoint": False,
    "eval_deterministic": False, "device": "auto", "torch_threads": 1, "fast_update": False, "progress": True, "extra": {},
}
"""The last flat version's default of every setting (its threshold growth on, capped at 1x: off in effect)."""

SETTINGS_BEFORE_THEY_EXISTED: dict[str, Any] = {
    "observe_waypoints": False, "threshold_steps": "both", "task_defaults": False, "eval_full_episodes": 0,
    "preset": "wayex", "floor_on": "every", "demo_start_sampler": "uniform", "demo_start_count": "all",
    "demo_start_time_limit": None,
}
"""What a version-1 run did where its config.yaml predates an option (0.1.0's behaviour)."""

ADDED_TO_VERSION_2: dict[tuple[str, ...], Any] = {
    ("target", "floor_on"): "every", ("reward", "retarget"): False, ("target", "mc_bound"): False,
    ("demo_starts", "sampler"): "uniform", ("demo_starts", "count"): "all", ("demo_starts", "time_limit_ratio"): None,
}
"""Settings added to version 2's layout after its first files were written, each at what a run
whose file lacks it trained with (the behaviour from before the setting existed)."""


def is_version_1(data: dict[str, Any]) -> bool:
    """Whether a config.yaml's contents are the flat layout of version 1."""
    return "schema_version" not in data


def migrate(data: dict[str, Any]) -> dict[str, Any]:
    """A config.yaml's contents in today's layout (:meth:`~wayex.training.TrainConfig.to_dict`).

    :param data: what ``yaml.safe_load`` made of the file.
    :raises ConfigError: for a version this wayex does not know (a newer one's file).
    :raises ValueError: for a key no version had.
    """
    from wayex.training.config import SCHEMA_VERSION
    from wayex.training.settings import RESOLUTION_KEYS, SETTINGS, resolve_settings

    if not is_version_1(data):
        version = data["schema_version"]
        if version != SCHEMA_VERSION:
            raise ConfigError(f"schema_version {version!r}: this wayex reads versions 1 to {SCHEMA_VERSION} "
                              "(a newer wayex wrote the file: upgrade wayex to read it)")
        return _with_added_settings(data)
    unknown = set(data) - set(SETTINGS) - set(RESOLUTION_KEYS)
    if unknown:
        raise ValueError(f"unknown config keys: {', '.join(sorted(unknown))}")
    return resolve_settings(library=VERSION_1_DEFAULTS, **{**SETTINGS_BEFORE_THEY_EXISTED, **data}).config.to_dict()


def _with_added_settings(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with every setting of :data:`ADDED_TO_VERSION_2` that it lacks, where its part is on."""
    data = dict(data)
    for (*parents, key), value in ADDED_TO_VERSION_2.items():
        parent = data
        for name in parents:
            part = parent.get(name)
            if not isinstance(part, dict):  # a part that is off (None) has no settings to add
                break
            parent[name] = part = dict(part)
            parent = part
        else:
            parent.setdefault(key, value)
    return data
