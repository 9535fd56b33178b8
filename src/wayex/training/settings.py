"""The flat settings of a run, as ``wayex train`` options and sweep files name them, and their
resolution into a :class:`~wayex.training.TrainConfig`.

Each setting (``batch_size``, ``near_window``, ...) has one place in the config's tree
(:data:`SETTINGS`). A part that may be off has a switch among them: ``expansion`` (false: no
knowledge expansion), ``threshold_growth`` (none: no growth), ``near_value_slope``,
``demo_starts`` and ``forward_share`` (0: off), ``inside_value_slope`` and ``inside_progress`` (both 0: off).

:func:`resolve_config` resolves a run's settings once, in three layers, each over the one before:
the preset, then the task's own settings (``TaskSpec.train_defaults``, unless the preset or
``task_defaults=False`` drops them), then what the caller gave. Three settings left at none are
derived last from the method and the target: ``far_bootstrap``, ``observe_waypoints`` and
``learning_starts``. :func:`resolve_settings` also says where each value came from.
"""

from __future__ import annotations

import functools
import re
import typing
from collections.abc import Mapping
from dataclasses import MISSING, dataclass
from typing import Any

from wayex.errors import ConfigError, TaskError
from wayex.training.config import PARTS, REWARD_PARTS, TrainConfig

SETTINGS: dict[str, tuple[str, ...]] = {
    "task": ("task",), "method": ("method",), "preset": ("preset",), "seed": ("seed",), "steps": ("steps",),
    "demos": ("demo", "count"), "demo": ("demo", "path"), "demo_index": ("demo", "index"), "demo_seed": ("demo", "seed"),
    "target": ("target", "kind"), "far_bootstrap": ("target", "far_bootstrap"),
    "floor_on": ("target", "floor_on"), "mc_bound": ("target", "mc_bound"),
    "waypoint_warmup_steps": ("target", "warmup_steps"),
    "initial_threshold": ("reward", "initial_threshold"), "threshold_step_multiplier": ("reward", "step_multiplier"),
    "threshold_steps": ("reward", "threshold_steps"), "feature_scale": ("reward", "feature_scale"),
    "observe_waypoints": ("reward", "observe_waypoints"), "retarget": ("reward", "retarget"),
    "threshold_growth": ("reward", "growth", "eps"), "misses_before_growth": ("reward", "growth", "misses"),
    "growth_window": ("reward", "growth", "window"), "max_threshold_growth": ("reward", "growth", "max_growth"),
    "near_value_slope": ("reward", "near", "slope"), "near_value_radius": ("reward", "near", "radius"),
    "near_window": ("reward", "near", "window"), "near_beyond_window": ("reward", "near", "beyond_window"),
    "inside_value_slope": ("reward", "inside", "slope"), "inside_progress": ("reward", "inside", "progress"),
    "expansion": ("expansion",), "expansion_window": ("expansion", "window_episodes"),
    "expansion_min_success": ("expansion", "min_success_rate"), "expansion_sigma_step": ("expansion", "sigma_step"),
    "expansion_sigma_unit": ("expansion", "sigma_unit"), "expansion_full_share": ("expansion", "full_share"),
    "demo_starts": ("demo_starts", "probability"), "demo_start_step": ("demo_starts", "step"),
    "demo_start_window": ("demo_starts", "window_episodes"), "demo_start_min_success": ("demo_starts", "min_success_rate"),
    "demo_start_target_entropy": ("demo_starts", "target_entropy"), "demo_start_sampler": ("demo_starts", "sampler"),
    "demo_start_count": ("demo_starts", "count"), "demo_start_time_limit": ("demo_starts", "time_limit_ratio"),
    "forward_share": ("forward", "share"), "forward_pool": ("forward", "pool"), "forward_window": ("forward", "window_episodes"),
    **{name: ("agent", name) for name in (
        "algo", "batch_size", "learning_rate", "gamma", "buffer_size", "learning_starts", "tau", "net_arch",
        "critic_net_arch", "ent_coef", "target_entropy", "action_noise", "noise_color", "pretrain_steps",
        "awac_lambda", "her_goals", "device", "torch_threads", "fast_update")},
    "eval_freq": ("eval", "freq"), "eval_episodes": ("eval", "episodes"), "eval_full_episodes": ("eval", "full_episodes"),
    "eval_deterministic": ("eval", "deterministic"),
    "out": ("run", "out"), "checkpoint_freq": ("run", "checkpoint_freq"), "keep_checkpoint": ("run", "keep_checkpoint"),
    "progress": ("run", "progress"), "extra": ("extra",),
}
"""Every setting's place in the config's tree."""

RESOLUTION_KEYS = ("task_defaults",)
"""Keys that steer the resolution rather than being a setting: ``task_defaults`` (false: no task settings)."""

SWITCHES: dict[tuple[str, ...], tuple[str, ...]] = {
    ("expansion",): ("expansion",), ("reward", "growth"): ("threshold_growth",), ("reward", "near"): ("near_value_slope",),
    ("reward", "inside"): ("inside_value_slope", "inside_progress"), ("demo_starts",): ("demo_starts",),
    ("forward",): ("forward_share",),
}
"""Each part that may be off, and the settings whose values say whether it is on."""

_OFF: dict[str, Any] = {"expansion": False, "threshold_growth": None, "near_value_slope": 0.0, "demo_starts": 0.0,
                        "inside_value_slope": 0.0, "inside_progress": 0.0, "forward_share": 0.0}
"""A switch's value with its part off."""

DERIVED = {
    "far_bootstrap": "on for the targets bound and paper, off for reward, where it makes the critic drift (docs/design.md)",
    "observe_waypoints": "on for wayex, off for the baselines, which have no waypoints",
    "learning_starts": "1000, and 0 for the methods pre-trained on the demos, which act with their pre-trained policy from the first step",
}
"""Settings whose none means: derived from the method and target (what none gives)."""

_SWITCH_DOCS = {
    "expansion": "Knowledge expansion (Eq. 4): grow the start/goal noise sigma while the agent succeeds.",
    "threshold_growth": "eps: threshold growth of a waypoint missed misses_before_growth times in a row (§III-C: 0.001); none: thresholds stay as Eq. 2 sets them (the wayex preset).",
    "near_value_slope": "Score a state just outside its nearest waypoint's box r(t) - slope * (box-widths outside) instead of the far value (0: Eq. 3 as written).",
    "demo_starts": "Share of the training episodes (0-1) that start from a later state of the demo, moved back towards its start as the agent learns to finish from it (a backward curriculum, Salimans and Chen 2018; not in the paper). Needs the simulator states that `wayex demo record` keeps on Meta-World tasks; 0: off, the paper (docs/design.md).",
    "forward_share": "Most share of the training episodes (0-1) placed at a pool of start/goals drawn from the task's full distribution, those at the edge of the policy's ability first (a forward curriculum, RFCL, Tao et al. 2024; not in the paper); the share follows the success of the other episodes, none while the demo is unsolved. 0: off, the paper (docs/design.md).",
}


def _part_class(path: tuple[str, ...]) -> type:
    if path[0] == "reward" and len(path) == 3:
        return REWARD_PARTS[path[1]]
    return PARTS[path[0]] if len(path) > 1 else TrainConfig


@functools.cache
def setting_types() -> dict[str, Any]:
    """Each setting's type as an option or a YAML value takes it."""
    types: dict[str, Any] = {}
    for name, path in SETTINGS.items():
        if name == "expansion":
            types[name] = bool
            continue
        hint = typing.get_type_hints(_part_class(path))[path[-1]]
        if name == "threshold_growth" or name in DERIVED:
            hint = hint | None
        types[name] = hint
    return types


@functools.cache
def setting_docs() -> dict[str, str]:
    """Each setting's help text: the docstring of its field, or its switch's."""
    from wayex.config_cli import field_docstrings

    docs: dict[str, str] = {}
    for name, path in SETTINGS.items():
        text = _SWITCH_DOCS.get(name) or field_docstrings(_part_class(path)).get(path[-1], "")
        if name in DERIVED:
            text += f" none: {DERIVED[name]}."
        docs[name] = text
    return docs


def option(name: str) -> str:
    """The ``wayex train`` option of a setting.

    >>> option("near_window")
    '--near-window'
    """
    return "--" + name.replace("_", "-")


def _get(config: Any, path: tuple[str, ...]) -> tuple[bool, Any]:
    """(whether the path's part is on, the value there)."""
    node = config
    for key in path:
        if node is None:
            return False, None
        node = getattr(node, key)
    return True, node


def flatten(config: TrainConfig) -> dict[str, Any]:
    """Every setting of ``config`` by its flat name; a part that is off gives its switch's off value
    and the library's defaults for its other settings.

    >>> flatten(resolve_config(task="door-open"))["threshold_growth"] is None
    True
    """
    values: dict[str, Any] = {}
    library = _part_defaults()
    for name, path in SETTINGS.items():
        if name == "expansion":
            values[name] = config.expansion is not None
            continue
        on, value = _get(config, path)
        if not on:
            value = _OFF.get(name, library.get(name))
        values[name] = list(value) if isinstance(value, tuple) else value
    return values


@functools.cache
def _part_defaults() -> dict[str, Any]:
    """Each setting's default in its part's class (a switch without one, such as ``demo_starts``'s
    probability, has its off value in :data:`_OFF` instead)."""
    values: dict[str, Any] = {}
    for name, path in SETTINGS.items():
        if len(path) > 1:
            default = _part_class(path).__dataclass_fields__[path[-1]].default
            if default is not MISSING:
                values[name] = default
    return values


@functools.cache
def library_settings() -> dict[str, Any]:
    """The library's value of every setting (the first layer, under every preset): the config's
    defaults, with the derived settings none."""
    values = flatten(TrainConfig())
    values.update({name: None for name in DERIVED})
    return values


def build_config(values: Mapping[str, Any], *, given: frozenset[str] | set[str] = frozenset()) -> TrainConfig:
    """The :class:`TrainConfig` of a complete set of flat settings.

    A setting of a part that is off is dropped, unless it was ``given`` with a value other than the
    library's: then the run would not do what was asked, and it is refused.

    :param values: every setting (:data:`SETTINGS`), derived ones resolved.
    :param given: the settings the user gave, for the refusal.
    :raises ConfigError: naming the options at fault.
    """
    library = library_settings()
    parts: dict[tuple[str, ...], dict[str, Any]] = {}
    for name, path in SETTINGS.items():
        if name != "expansion":
            parts.setdefault(path[:-1], {})[path[-1]] = values[name]
    off = {part for part, switches in SWITCHES.items() if all(values[s] == _OFF[s] for s in switches)}
    for part in off:
        stray = [name for name, path in SETTINGS.items() if path[:-1] == part and name in given
                 and name not in SWITCHES[part] and values[name] != library[name]]
        if stray:
            raise ConfigError(f"{', '.join(option(n) for n in stray)} shape{'s' if len(stray) == 1 else ''} a part that "
                              f"is off: turn it on with {' or '.join(option(s) for s in SWITCHES[part])}")

    def make(path: tuple[str, ...], cls: type) -> Any:
        if path in off:
            return None
        kwargs = dict(parts.get(path, {}))
        if cls is PARTS["reward"]:
            kwargs.update({key: make(("reward", key), part) for key, part in REWARD_PARTS.items()})
        try:
            return cls(**kwargs)
        except ValueError as error:
            raise ConfigError(_in_options(str(error), path)) from None

    top = dict(parts[()])
    top.update({name: make((name,), cls) for name, cls in PARTS.items()})
    return TrainConfig(**top)


def _in_options(message: str, path: tuple[str, ...]) -> str:
    """A part's message with its field names as the options that set them."""
    names = {p[-1]: option(n) for n, p in SETTINGS.items() if p[:-1] == path}
    if not names:
        return message
    pattern = re.compile(r"\b(" + "|".join(sorted(names, key=len, reverse=True)) + r")\b")
    return pattern.sub(lambda m: names[m.group(1)], message)


@dataclass(frozen=True)
class Resolution:
    """A resolved run: its config and where each setting's value came from.

    :param config: the config.
    :param sources: setting -> ``given``, ``task <id>``, ``preset <name>``, ``derived`` or ``default``.
    """

    config: TrainConfig
    sources: dict[str, str]


def resolve_settings(*, library: Mapping[str, Any] | None = None, **given: Any) -> Resolution:
    """Resolve a run's settings: the preset, then the task's own, then ``given``; then the derived ones.

    >>> r = resolve_settings(task="door-open", preset="paper", seed=3)
    >>> r.sources["seed"], r.sources["batch_size"], r.sources["learning_rate"], r.config.agent.batch_size
    ('given', 'preset paper', 'default', 2048)

    :param library: the base layer (None: :func:`library_settings`; a migration passes an earlier version's).
    :param given: settings by flat name (:data:`SETTINGS`), and ``task_defaults=False`` to take no task settings.
    :raises ConfigError: for an unknown setting, or a combination no run can train with.
    """
    from wayex.presets import get_preset

    unknown = set(given) - set(SETTINGS) - set(RESOLUTION_KEYS)
    if unknown:
        raise ConfigError(f"{', '.join(sorted(unknown))} {'is not a train setting' if len(unknown) == 1 else 'are not train settings'}"
                          " (`wayex train --help` lists them)")
    task_defaults = given.pop("task_defaults", None)
    values = dict(library_settings() if library is None else library)
    sources = {name: "default" for name in SETTINGS}
    try:
        preset = get_preset(given.get("preset", values["preset"]))
    except ValueError as error:
        raise ConfigError(f"--preset: {error}") from None
    for name, value in preset.settings_for(uses_waypoints=_uses_waypoints(given.get("method", values["method"]))).items():
        if name == "task_defaults":
            task_defaults = value if task_defaults is None else task_defaults
            continue
        values[name], sources[name] = value, f"preset {preset.name}"
    task = given.get("task", values["task"])
    if task_defaults is not False:
        _take_task_settings(values, sources, task, given)
    for name, value in given.items():
        values[name], sources[name] = value, "given"
    _give_way(values, sources, preset.name)
    _derive(values, sources)
    return Resolution(config=build_config(values, given=set(given)), sources=sources)


def _give_way(values: dict[str, Any], sources: dict[str, str], preset: str) -> None:
    """A preset's or a task's value that a given one makes meaningless or contradicts goes back to the library's.

    The floor on advances gates the ``bound`` target's floor (another ``--target``, and a baseline,
    has none to gate), and a given ``--expansion-full-share`` places episodes from the full
    distribution as the forward curriculum would: a ``floor_on`` or ``forward_share`` not given
    gives way to them, where the same values given by the user are refused
    (:mod:`wayex.training.config_checks`).
    """
    library = library_settings()
    from_preset = f"preset {preset}"
    no_floor = values["target"] != "bound" or not _uses_waypoints(values["method"])
    if sources["floor_on"] != "given" and values["floor_on"] != library["floor_on"] and no_floor:
        values["floor_on"], sources["floor_on"] = library["floor_on"], "derived"
    if sources["forward_share"] == from_preset and sources["expansion_full_share"] == "given" and values["expansion_full_share"] > 0:
        values["forward_share"], sources["forward_share"] = library["forward_share"], "derived"


def _uses_waypoints(method_name: Any) -> bool:
    """Whether a method learns from the waypoint reward (an unknown name: False; TrainConfig refuses it)."""
    from wayex.errors import WayexError
    from wayex.methods import get_method

    try:
        return get_method(method_name).uses_waypoints
    except (WayexError, TypeError):
        return False


def resolve_config(**given: Any) -> TrainConfig:
    """The :class:`TrainConfig` of ``given`` settings (:func:`resolve_settings`).

    >>> resolve_config(task="assembly").demo_starts.probability  # the task's own setting
    0.5
    >>> resolve_config(task="assembly", demo_starts=0).demo_starts is None
    True

    :param given: settings by flat name, and ``task_defaults=False`` to take no task settings.
    """
    return resolve_settings(**given).config


_NOT_TASK_SETTINGS = ("task", "method", "algo", "seed", "preset", "extra")
"""What a run is, rather than how it trains: no task's own settings may set these."""
_ENTROPY_SETTINGS = ("target_entropy", "demo_start_target_entropy")
"""Settings of SAC's tuned entropy coefficient: a task's own reach only a run that has one."""
_WAYPOINT_ONLY_SETTINGS = ("retarget",)
"""Settings that only a method learning from the waypoint reward takes (a baseline refuses them
given): a task's own reach only such a method."""


def _take_task_settings(values: dict[str, Any], sources: dict[str, str], task: str, given: Mapping[str, Any]) -> None:
    """The task's own settings over the preset's. A setting the run's method or algorithm cannot take
    (an entropy target without an entropy term, the demo retargeted for a baseline) is left out, so
    that a task's settings never refuse a run that the library's settings would accept."""
    from wayex.tasks import get_task
    from wayex.methods import get_method, has_entropy_term

    try:
        defaults = get_task(task).spec.train_defaults
    except TaskError:
        return  # the run reports the unknown task where it looks it up
    method, algo = given.get("method", values["method"]), given.get("algo", values["algo"])
    method_spec = get_method(method)
    entropy = has_entropy_term(method_spec, algo) and given.get("ent_coef", values["ent_coef"]) == "auto"
    waypoints = method_spec.uses_waypoints
    for name, value in defaults.items():
        if name not in SETTINGS or name in _NOT_TASK_SETTINGS:
            raise ConfigError(f"task {task!r} sets {name!r}, which is not a train setting a task may set")
        if (name in _ENTROPY_SETTINGS and not entropy) or (name in _WAYPOINT_ONLY_SETTINGS and not waypoints):
            continue
        values[name], sources[name] = value, f"task {task}"


def _derive(values: dict[str, Any], sources: dict[str, str]) -> None:
    from wayex.methods import get_method

    method = get_method(values["method"])
    derived = {"far_bootstrap": values["target"] != "reward", "observe_waypoints": method.uses_waypoints,
               "learning_starts": 0 if method.pretraining else 1000}
    for name, value in derived.items():
        if values[name] is None:
            values[name], sources[name] = value, "derived"
    if method.pretraining and values["ent_coef"] == "auto":
        values["ent_coef"] = "0"  # AWAC has no entropy term: say so in config.yaml
        sources["ent_coef"] = "derived"


def with_settings(config: TrainConfig, **changes: Any) -> TrainConfig:
    """``config`` with some settings changed (by flat name), every other one as it was.

    >>> with_settings(resolve_config(), steps=5).steps
    5
    """
    values = flatten(config)
    values.update(changes)
    return build_config(values, given=set(changes))


def describe_settings(resolution: Resolution) -> str:
    """Every resolved setting, one per line, with where it came from.

    >>> text = describe_settings(resolve_settings(preset="paper"))
    >>> [line for line in text.splitlines() if line.startswith("batch_size")]
    ['batch_size                 2048                  preset paper']

    :param resolution: what :func:`resolve_settings` gave.
    """
    config = resolution.config
    values = flatten(config)
    lines = [f"{config.run_name}: {len(values) - 1} settings (preset {config.preset})"]
    for name, value in values.items():
        if name == "extra":
            continue
        shown = "none" if value is None else format(value, "g") if isinstance(value, float) else str(value)
        lines.append(f"{name:26s} {shown:21s} {resolution.sources.get(name, 'default')}")
    return "\n".join(lines)


def part_of(name: str) -> str | None:
    """The part (sub-config) a setting belongs to, for ``--help``'s groups; None for the run's own
    (task, method, preset, seed, steps).

    >>> part_of("near_window"), part_of("seed")
    ('reward', None)
    """
    path = SETTINGS[name]
    return path[0] if len(path) > 1 or name in PARTS else None


__all__ = ["DERIVED", "RESOLUTION_KEYS", "SETTINGS", "SWITCHES", "Resolution", "build_config", "describe_settings",
           "flatten", "library_settings", "option", "part_of", "resolve_config", "resolve_settings", "setting_docs",
           "setting_types", "with_settings"]
