"""Command-line flags generated from the config dataclasses: one source of truth.

Each field declared with `setting(default, help)` becomes `--field-name`, parsed by its type
annotation, with a help text that names its default. A flag not given is None (the preset's
value, or the dataclass default, stays).
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from collections.abc import Callable, Collection, Mapping
from typing import Any

_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def setting(default: Any, help: str, choices: tuple[str, ...] | None = None) -> Any:
    """A dataclass field with its command-line help (and allowed values)."""
    return dataclasses.field(default=default, metadata={"help": help, "choices": choices})


def parse_bool(text: str) -> bool:
    if text.lower() in _TRUE:
        return True
    if text.lower() in _FALSE:
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def parse_int_tuple(text: str) -> tuple[int, ...]:
    """'64,64' -> (64, 64); '' -> ()."""
    try:
        return tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers (e.g. 64,64), got {text!r}") from None


def parse_int_or_bool(text: str) -> int | bool:
    if text.lower() in _TRUE + _FALSE and not text.isdigit():
        return parse_bool(text)
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer or true/false, got {text!r}") \
            from None


def parser_for(annotation: Any) -> Callable[[str], Any]:
    """The text parser of a field's type annotation."""
    if annotation in (int, float, str):
        return annotation
    if annotation is bool:
        return parse_bool
    if typing.get_origin(annotation) is tuple and typing.get_args(annotation)[0] is int:
        return parse_int_tuple
    if isinstance(annotation, types.UnionType) and set(typing.get_args(annotation)) == {int, bool}:
        return parse_int_or_bool
    raise TypeError(f"no command-line parser for a field of type {annotation!r}")


def flag_name(field: str) -> str:
    return "--" + field.replace("_", "-")


def add_flags(parser: argparse.ArgumentParser, cls: type, skip: Collection[str] = (),
              preset_values: Mapping[str, Mapping[str, Any]] | None = None,
              prefix: str = "") -> list[str]:
    """Add a flag for every field of dataclass `cls` not in `skip`; returns the flags' names
    (`prefix` + field: a nested dataclass's fields, such as maddpg_lr for MaddpgConfig.lr).
    `preset_values` (preset -> field -> value) adds each preset's own value to the help."""
    hints = typing.get_type_hints(cls)
    names = []
    group = parser.add_argument_group(cls.__name__)
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        text = f.metadata.get("help")
        if text is None:
            raise TypeError(f"{cls.__name__}.{f.name} has no help: declare it with setting()")
        choices = f.metadata.get("choices")
        if choices:  # checked by validate(), which names the setting
            text += f": one of {', '.join(choices)}"
        text = f"{text} (default {_show(f.default)}"
        for name, values in (preset_values or {}).items():
            if f.name in values and values[f.name] != f.default:
                text += f"; preset {name}: {_show(values[f.name])}"
        name = prefix + f.name
        group.add_argument(flag_name(name), dest=name, type=parser_for(hints[f.name]),
                           default=None, metavar=name.upper(), help=text + ")")
        names.append(name)
    return names


def given(args: argparse.Namespace, names: Collection[str]) -> dict[str, Any]:
    """The flags among `names` that were given on the command line."""
    return {k: getattr(args, k) for k in names if getattr(args, k) is not None}


def _show(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(map(str, value)) or "''"
    return str(value).replace("%", "%%")  # argparse formats help with %
