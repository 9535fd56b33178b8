"""Reading a run folder's ``config.yaml`` back, refusing a damaged or hand-edited one in one line.

``TrainConfig.from_dict`` trusts its input's types: a string where a number belongs, or an int
where a list belongs, only fails deep in ``TrainConfig.__post_init__`` (a ``TypeError`` about
``<``) or, worse, later in training or loading. Each key is checked here against the type the
dataclass field declares, so that the message names the file and the setting.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from pathlib import Path
from typing import Any, Literal

from wayex.errors import RunFileError, RunFolderError, WayexError
from wayex.training.config import TrainConfig

_RESTORE = ("it holds the settings the run was trained with, which its model and state depend on: "
            "put back the value `wayex train` wrote, or train the run again")


@functools.cache
def _field_types() -> dict[str, Any]:
    """Each TrainConfig field's declared type (resolved: config.py postpones its annotations)."""
    hints = typing.get_type_hints(TrainConfig)
    return {f.name: hints[f.name] for f in dataclasses.fields(TrainConfig)}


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
    """What is wrong with a value read from YAML for the TrainConfig field ``key``, or None if its type fits.

    Shared with the sweep files' ``overrides`` and method options, so that both say it the same way.

    >>> setting_type_error("net_arch", 256), setting_type_error("net_arch", [64, 64])
    ('net_arch must be a list of whole numbers, got 256', None)

    :param key: a TrainConfig field name.
    :param value: the value as ``yaml.safe_load`` gives it.
    :raises KeyError: if ``key`` is not a TrainConfig field (callers refuse unknown keys first, in their own words).
    """
    hint = _field_types()[key]
    return None if _fits(value, hint) else f"{key} must be {_describe(hint)}, got {_shown(value)}"


def check_config_types(data: Any, path: str | Path) -> None:
    """Refuse a config.yaml's contents unless each key is a TrainConfig field with a value of its declared type.

    :param data: what ``yaml.safe_load`` made of the file.
    :param path: the file, for the message.
    :raises RunFileError: naming the file and the first setting at fault.
    """
    where = str(path)
    if not isinstance(data, dict):
        raise RunFileError(f"{where!r} holds {_shown(data)}, not the mapping of settings `wayex train` writes; {_RESTORE}")
    declared = _field_types()
    unknown = sorted(str(key) for key in data if key not in declared)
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
