"""``wayex train``'s options: one ``--setting-name`` per setting of
:data:`wayex.training.settings.SETTINGS`, grouped by the config's parts, help from the fields' docstrings.

An option not given is absent from the parsed namespace (argparse's ``SUPPRESS``), so what
:func:`given_settings` returns is exactly what the user gave: the last layer of the resolution.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import textwrap
import types
import typing
from typing import Any, Literal, get_args, get_origin


def field_docstrings(cls: type) -> dict[str, str]:
    """The string literal written under each field of a dataclass (its attribute docstring)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, after in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            if isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def _strip_optional(tp: Any) -> tuple[Any, bool]:
    if get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return tp, False


def _none_or(convert: Any) -> Any:
    def parse(text: str) -> Any:
        return None if text.lower() == "none" else convert(text)

    parse.__name__ = getattr(convert, "__name__", "value")  # argparse names the type in its errors
    return parse


_GROUPS = {
    None: "the run", "demo": "demonstration", "reward": "waypoint reward (Eq. 2-3 and its parts beyond them)",
    "target": "critic target (Alg. 1)", "expansion": "knowledge expansion (Eq. 4)", "demo_starts": "demo starts (not in the paper)",
    "forward": "forward curriculum (not in the paper)",
    "agent": "agent (the off-policy algorithm)", "eval": "evaluation", "run": "run folder",
}


def add_setting_options(parser: argparse.ArgumentParser, *, skip: set[str] = frozenset()) -> None:
    """Add one option per setting (booleans get ``--x/--no-x``), in one group per part of the config,
    and ``--task-defaults/--no-task-defaults``; an option not given stays out of the namespace.

    >>> parser = argparse.ArgumentParser()
    >>> add_setting_options(parser)
    >>> given_settings(parser.parse_args(["--demo-starts", "0", "--net-arch", "8", "8"]))
    {'demo_starts': 0.0, 'net_arch': (8, 8)}

    :param parser: where to add them.
    :param skip: settings handled elsewhere (positional arguments, ...).
    """
    from wayex.presets import get_preset
    from wayex.training.settings import SETTINGS, library_settings, option, part_of, setting_docs, setting_types

    hints, docs, defaults = setting_types(), setting_docs(), library_settings()
    recipe = get_preset("wayex").waypoint_settings
    groups = {part: parser.add_argument_group(title) for part, title in _GROUPS.items()}
    groups[None].add_argument("--task-defaults", action=argparse.BooleanOptionalAction, default=argparse.SUPPRESS,
                              help="start from the task's own settings (`wayex tasks` lists them) where the preset "
                                   "takes them; --no-task-defaults: none (default: the preset's: wayex takes them, paper not)")
    for name in SETTINGS:
        if name in skip or name == "extra":
            continue
        tp, optional = _strip_optional(hints[name])
        default = defaults[name]
        help_text = f"{docs[name]} (default: {'none' if default is None else default}"
        help_text += f"; the wayex preset's for WayEx: {recipe[name]})" if name in recipe else ")"
        kwargs: dict[str, Any] = dict(dest=name, default=argparse.SUPPRESS)
        group = groups[part_of(name)]
        if tp is bool:
            group.add_argument(option(name), action=argparse.BooleanOptionalAction, help=help_text, **kwargs)
        elif get_origin(tp) is Literal:
            group.add_argument(option(name), choices=list(get_args(tp)), help=help_text, **kwargs)
        elif get_origin(tp) is tuple:
            group.add_argument(option(name), type=get_args(tp)[0], nargs="+", help=help_text, **kwargs)
        else:
            base = tp if tp in (int, float, str) else str
            group.add_argument(option(name), type=_none_or(base) if optional else base, metavar=name.upper(),
                               help=help_text + (" ('none' to unset)" if optional else ""), **kwargs)


def given_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The settings given on the command line (lists as tuples), by name.

    :param args: parsed by a parser that :func:`add_setting_options` filled.
    """
    from wayex.training.settings import RESOLUTION_KEYS, SETTINGS

    given = {name: value for name, value in vars(args).items() if name in SETTINGS or name in RESOLUTION_KEYS}
    return {name: tuple(value) if isinstance(value, list) else value for name, value in given.items()}
