"""Turn a config dataclass into argparse options: one ``--field-name`` per field, help from its docstring."""

from __future__ import annotations

import argparse
import ast
import dataclasses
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


def add_dataclass_options(parser: argparse.ArgumentParser, cls: type, *, skip: set[str] = frozenset()) -> None:
    """Add one option per field of ``cls`` (booleans get ``--x/--no-x``).

    :param parser: where to add them.
    :param cls: a dataclass whose annotations are evaluated (no string annotations left unresolved).
    :param skip: fields handled elsewhere (positional arguments, ...).
    """
    hints = typing.get_type_hints(cls)
    docs = field_docstrings(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip or f.name == "extra":
            continue
        tp, optional = _strip_optional(hints[f.name])
        flag = "--" + f.name.replace("_", "-")
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        help_text = f"{docs.get(f.name, '')} (default: {default})"
        if tp is bool:
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=help_text)
        elif get_origin(tp) is Literal:
            parser.add_argument(flag, choices=list(get_args(tp)), default=default, help=help_text)
        elif get_origin(tp) is tuple:
            parser.add_argument(flag, type=get_args(tp)[0], nargs="+", default=default, help=help_text)
        else:
            base = tp if tp in (int, float, str) else str
            convert = _none_or(base) if optional else base
            parser.add_argument(flag, type=convert, default=default, help=help_text + (" ('none' to unset)" if optional else ""),
                                metavar=f.name.upper())


def dataclass_from_args(cls: type, args: argparse.Namespace, **overrides: Any) -> Any:
    """Build ``cls`` from parsed options (fields absent from ``args`` keep their defaults)."""
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(cls) if hasattr(args, f.name)}
    values.update(overrides)
    return cls(**values)
