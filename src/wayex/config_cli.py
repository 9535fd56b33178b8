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


class _StoreAction(argparse.Action):
    """argparse's plain ``store`` (its own class is private), to be extended by :func:`_recording`."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        setattr(namespace, self.dest, values)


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


def _recording(action: type[argparse.Action], given: str) -> type[argparse.Action]:
    """``action`` that also adds its field's name to ``namespace.<given>`` when its option is used."""

    class Recording(action):  # type: ignore[misc,valid-type]
        def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                     option_string: str | None = None) -> None:
            super().__call__(parser, namespace, values, option_string)
            setattr(namespace, given, (*getattr(namespace, given, ()), self.dest))

    return Recording


def add_dataclass_options(parser: argparse.ArgumentParser, cls: type, *, skip: set[str] = frozenset(),
                          given: str | None = None) -> None:
    """Add one option per field of ``cls`` (booleans get ``--x/--no-x``).

    >>> from wayex.training import TrainConfig
    >>> parser = argparse.ArgumentParser()
    >>> add_dataclass_options(parser, TrainConfig, skip={"given"}, given="given")
    >>> parser.parse_args(["--demo-starts", "0"]).given, parser.parse_args([]).given
    (('demo_starts',), ())

    :param parser: where to add them.
    :param cls: a dataclass whose annotations are evaluated (no string annotations left unresolved).
    :param skip: fields handled elsewhere (positional arguments, ...).
    :param given: a field that collects the names of the options given on the command line (a
        value equal to the default tells nothing of whether it was given); None: not collected.
    """
    if given is not None:
        parser.set_defaults(**{given: ()})
    hints = typing.get_type_hints(cls)
    docs = field_docstrings(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip or f.name == "extra":
            continue
        tp, optional = _strip_optional(hints[f.name])
        flag = "--" + f.name.replace("_", "-")
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        help_text = f"{docs.get(f.name, '')} (default: {default})"
        store: type[argparse.Action] = argparse.BooleanOptionalAction if tp is bool else _StoreAction
        action = store if given is None else _recording(store, given)
        if tp is bool:
            parser.add_argument(flag, action=action, default=default, help=help_text)
        elif get_origin(tp) is Literal:
            parser.add_argument(flag, action=action, choices=list(get_args(tp)), default=default, help=help_text)
        elif get_origin(tp) is tuple:
            parser.add_argument(flag, action=action, type=get_args(tp)[0], nargs="+", default=default, help=help_text)
        else:
            base = tp if tp in (int, float, str) else str
            convert = _none_or(base) if optional else base
            parser.add_argument(flag, action=action, type=convert, default=default,
                                help=help_text + (" ('none' to unset)" if optional else ""), metavar=f.name.upper())


def dataclass_from_args(cls: type, args: argparse.Namespace, **overrides: Any) -> Any:
    """Build ``cls`` from parsed options (fields absent from ``args`` keep their defaults)."""
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(cls) if hasattr(args, f.name)}
    values.update(overrides)
    return cls(**values)
