"""Reading a run folder's ``config.yaml`` back, refusing a damaged or hand-edited one in one line.

``TrainConfig.from_dict`` trusts its input's types: a string where a number belongs, or an int
where a list belongs, only fails deep in a part's checks (a ``TypeError`` about ``<``) or, worse,
later in training or loading. Each key is checked here against the type its field declares (the
flat settings' types for a file of version 1), so that the message names the file and the setting.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, Literal

from wayex.errors import RunFileError, RunFolderError, WayexError
from wayex.training.config import TrainConfig
from wayex.training.config_migration import is_version_1
from wayex.training.settings import RESOLUTION_KEYS, setting_types

_RESTORE = ("it holds the settings the run was trained with, which its model and state depend on: "
            "put back the value `wayex train` wrote, or train the run again")


def _describe(hint: Any) -> str:
    """A type as the message says what a setting must be.

    >>> _describe(int | None), _describe(tuple[int, ...]), _describe(Literal["a", "b"])
    ('a whole number or null', 'a list of whole numbers', "one of 'a', 'b'")
    """
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(arg) for arg in args)
    if origin is Literal:
        return "one of " + ", ".join(repr(arg) for arg in args)
    if origin is tuple:
        return f"a list of {_describe(args[0]).removeprefix('a ').removeprefix('an ')}s"
    if origin is dict:
        return "a mapping"
    names = {type(None): "null", bool: "true or false", int: "a whole number", float: "a number", str: "a string"}
    return names.get(hint, getattr(hint, "__name__", str(hint)))


def _fits(value: Any, hint: Any) -> bool:
    """Whether a value read from YAML has the type ``hint`` declares.

    >>> _fits(3, float), _fits(True, int), _fits("3", int), _fits([32, 32], tuple[int, ...]), _fits(32, tuple[int, ...])
    (True, False, False, True, False)
    """
    if hint is Any:
        return True
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_fits(value, arg) for arg in args)
    if origin is Literal:
        return any(value == arg and type(value) is type(arg) for arg in args)
    if origin is tuple:
        # YAML writes a tuple as a list; tuple[X, ...] is the only form TrainConfig declares
        element = args[0] if args else Any
        return isinstance(value, (list, tuple)) and all(_fits(item, element) for item in value)
    if origin is dict:
        key, item = args if args else (Any, Any)
        return isinstance(value, dict) and all(_fits(k, key) and _fits(v, item) for k, v in value.items())
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:  # YAML reads 1 as an int, which is a fine float
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True  # a type this check does not know: TrainConfig's own checks decide


def _shown(value: Any) -> str:
    """A YAML value as the message quotes it.

    >>> _shown("lots"), _shown(None), _shown(True), _shown(32)
    ("the string 'lots'", 'null', 'true', '32')
    """
    if isinstance(value, str):
        hint = " (YAML reads a number like 1e-4 as a string: write 1.0e-4)" if _looks_numeric(value) else ""
        return f"the string {value!r}{hint}"
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, dict)):
        return f"the {type(value).__name__} {value!r}"
    return repr(value)


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def setting_type_error(key: str, value: Any) -> str | None:
    """What is wrong with a value read from YAML for the setting ``key``, or None if its type fits.

    Shared with the sweep files' ``overrides`` and method options, so that both say it the same way.

    >>> setting_type_error("net_arch", 256), setting_type_error("net_arch", [64, 64])
    ('net_arch must be a list of whole numbers, got 256', None)

    :param key: a setting (:data:`wayex.training.settings.SETTINGS`) or ``task_defaults``.
    :param value: the value as ``yaml.safe_load`` gives it.
    :raises KeyError: if ``key`` is no setting (callers refuse unknown keys first, in their own words).
    """
    hint = bool if key == "task_defaults" else setting_types()[key]
    return None if _fits(value, hint) else f"{key} must be {_describe(hint)}, got {_shown(value)}"


def _tree_error(data: Any, cls: type, where: str) -> str | None:
    """What is wrong with a config.yaml's tree (version 2) against the dataclass ``cls``, or None."""
    hints = typing.get_type_hints(cls)
    declared = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(str(key) for key in data if key not in declared and not (cls is TrainConfig and key == "schema_version"))
    if unknown:
        names = ", ".join(f"{where}{key}" for key in unknown)
        return f"{names} {'is not a setting' if len(unknown) == 1 else 'are not settings'} of this wayex version"
    for key, value in data.items():
        if key == "schema_version":
            continue
        hint = hints[key]
        part = next((arg for arg in (hint, *typing.get_args(hint)) if dataclasses.is_dataclass(arg)), None)
        if part is not None and (value is not None or hint is part):
            if not isinstance(value, dict):
                return f"{where}{key} must be a mapping of its settings, got {_shown(value)}"
            problem = _tree_error(value, part, f"{where}{key}.")
            if problem is not None:
                return problem
        elif not _fits(value, hint):
            return f"{where}{key} must be {_describe(hint)}, got {_shown(value)}"
    return None


def check_config_types(data: Any, path: str | Path) -> None:
    """Refuse a config.yaml's contents unless each key is a setting with a value of its declared type
    (version 1: the flat settings; version 2: the config's tree).

    :param data: what ``yaml.safe_load`` made of the file.
    :param path: the file, for the message.
    :raises RunFileError: naming the file and the first setting at fault.
    """
    where = str(path)
    if not isinstance(data, dict):
        raise RunFileError(f"{where!r} holds {_shown(data)}, not the mapping of settings `wayex train` writes; {_RESTORE}")
    if not is_version_1(data):
        problem = _tree_error(data, TrainConfig, "")
        if problem is not None:
            raise RunFileError(f"{where!r}: {problem}; {_RESTORE}")
        return
    declared = setting_types()
    unknown = sorted(str(key) for key in data if key not in declared and key not in RESOLUTION_KEYS)
    if unknown:
        raise RunFileError(
            f"{where!r}: {', '.join(unknown)} {'is not a setting' if len(unknown) == 1 else 'are not settings'} of this "
            f"wayex version (`wayex train --help` lists them); {_RESTORE}"
        )
    for key, value in data.items():
        problem = setting_type_error(key, value)
        if problem is not None:
            raise RunFileError(f"{where!r}: {problem}; {_RESTORE}")


def read_config(path: str | Path) -> TrainConfig:
    """The :class:`TrainConfig` of a run folder's ``config.yaml``, every setting's type checked first.

    :param path: the ``config.yaml`` file (``RUN_DIR/config.yaml``).
    :raises RunFolderError: if the file is missing (the folder is no wayex run).
    :raises RunFileError: if it is unreadable, not YAML, or a setting has the wrong type or value;
        the one-line message names the file and the setting.
    """
    import yaml

    file = Path(path)
    if not file.is_file():
        raise RunFolderError(f"{str(file.parent)!r} is not a wayex run folder: {file.name} is missing")
    try:
        text = file.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise RunFileError(f"{str(file)!r} cannot be read ({error}); {_RESTORE}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise RunFileError(f"{str(file)!r} is not valid YAML{at} ({problem}); {_RESTORE}") from None
    check_config_types(data, file)
    try:
        return TrainConfig.from_dict(data)
    except (WayexError, TypeError, ValueError) as error:
        # the values have the right types but a combination the run could not have trained with
        message = " ".join(str(error).split())
        raise RunFileError(f"{str(file)!r}: {message}; {_RESTORE}") from None
