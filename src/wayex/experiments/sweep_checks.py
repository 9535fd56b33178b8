"""The checks of a sweep file's ``wayex train`` options: each name and type when the file is read,
and, for a cell whose settings TrainConfig refuses, which of the sweep's keys are at fault."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from wayex.errors import ConfigError
from wayex.training.config_file import setting_type_error
from wayex.training.settings import RESOLUTION_KEYS, SETTINGS, resolve_config

SET_BY_SWEEP = frozenset({"task", "method", "seed", "steps", "demos", "out", "extra"})
"""Settings that a sweep sets per cell: not allowed in ``overrides`` or method options."""
_TRAIN_FIELDS = set(SETTINGS) | set(RESOLUTION_KEYS)


def check_options(options: Any, *, where: str) -> dict[str, Any]:
    """The ``wayex train`` options of a sweep key, each name and type checked as config.yaml's are.

    A value's range is checked with the cells (:func:`refusal`), by TrainConfig itself: whether it
    is out of range can depend on the task and method it runs with.

    :param options: the key's value as YAML gives it.
    :param where: the key's path in the sweep file (``overrides``, ``methods: her``), for the message.
    :returns: the options, a number given for a text option (``ent_coef: 0.1``) as its text, as
        ``wayex train --ent-coef 0.1`` reads it (and as the run's config.yaml must hold it to be read back).
    :raises ConfigError: naming ``where`` and the first option at fault.
    """
    if not isinstance(options, Mapping):
        raise ConfigError(f"{where}: must be a mapping of `wayex train` options, got {type(options).__name__}")
    checked: dict[str, Any] = {}
    for key, value in options.items():
        if key not in _TRAIN_FIELDS:
            raise ConfigError(f"{where}: unknown option {key!r} (options are `wayex train` fields with underscores, e.g. eval_freq)")
        if key in SET_BY_SWEEP:
            raise ConfigError(f"{where}: {key!r} is set by the sweep itself (tasks, methods, seeds, demos, steps/epochs)")
        problem = setting_type_error(key, value)
        if problem is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
            if setting_type_error(key, str(value)) is None:
                value, problem = str(value), None
        if problem is not None:
            raise ConfigError(f"{where}: {problem}")
        checked[key] = value
    return checked


_FLAG = re.compile(r"--([a-z][a-z0-9-]*)")


def _as_keys(message: str) -> str:
    """A TrainConfig message with its ``--option-names`` as the sweep file writes them (``option_names``).

    :param message: the message of a refused TrainConfig, on one line.
    """
    def key(match: re.Match[str]) -> str:
        name = match.group(1).replace("-", "_")
        return name if name in _TRAIN_FIELDS else match.group(0)

    return _FLAG.sub(key, message)


def refusal(error: Exception, *, values: Mapping[str, Any], sources: Mapping[str, str], cell: str) -> ConfigError:
    """The one-line ConfigError for a cell whose TrainConfig refused its settings, naming the sweep keys at fault.

    An option that TrainConfig refuses by itself, with only what the sweep sets for the cell (task,
    method, seed, steps, demos), is out of range: the message names it and not the cell (it is wrong
    wherever it runs with that method). Otherwise the options are impossible together: the message names
    the cell and the sweep keys it mentions.

    :param error: what TrainConfig raised.
    :param values: the cell's settings (the sweep's, then the overrides and the method's options).
    :param sources: each name the sweep gives, with its key path in the sweep file (``overrides``,
        ``methods: wayex``, ``smoke: overrides``, ``demos``).
    :param cell: the cell, as the message names it.
    """
    message = _as_keys(" ".join(str(error).split()))
    options = [key for key in sources if key in _TRAIN_FIELDS - SET_BY_SWEEP]
    fixed = {key: value for key, value in values.items() if key not in options}
    for key in options:
        try:
            resolve_config(**fixed, **{key: values[key]})
        except (ValueError, TypeError) as alone:
            if _as_keys(" ".join(str(alone).split())) != message:
                continue
            if re.match(rf"{key}\b", message):
                return ConfigError(f"{sources[key]}: {message}")
            return ConfigError(f"{sources[key]}: {key}: got {values[key]!r}; {message}")
    named: dict[str, list[str]] = {}
    for key, where in sources.items():
        if re.search(rf"\b{key}\b", message):
            named.setdefault(where, []).append(key)
    # a key of the sweep's own (demos) is its own path
    keys = "; ".join(where if names == [where] else f"{where}: {', '.join(names)}" for where, names in named.items())
    return ConfigError(f"{cell} ({keys}): {message}" if keys else f"{cell}: {message}")
