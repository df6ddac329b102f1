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


def _integer(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


# The bounds a setting may declare: name -> (test, what the error says it must be).
BOUNDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "int>=1": (lambda v: _integer(v) and v >= 1, "an integer >= 1"),
    "int>=2": (lambda v: _integer(v) and v >= 2, "an integer >= 2"),
    "4k>=4": (lambda v: _integer(v) and v >= 4 and v % 4 == 0, "a multiple of 4 and >= 4"),
    ">0": (lambda v: v > 0, "> 0"),
    ">=0": (lambda v: v >= 0, ">= 0"),
    "[0,1]": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "bool": (lambda v: isinstance(v, bool), "True or False"),
    "ints>=1": (lambda v: isinstance(v, tuple) and all(_integer(x) and x >= 1 for x in v),
                "a tuple of integers >= 1 (may be empty)"),
}


def setting(default: Any, help: str, choices: tuple[str, ...] | None = None,
            bound: str | None = None) -> Any:
    """A dataclass field with its command-line help, and its allowed values (`choices`) or
    range (`bound`, a key of BOUNDS) that `check_fields` enforces."""
    if bound is not None and bound not in BOUNDS:
        raise KeyError(f"bound {bound!r}: one of {', '.join(BOUNDS)}")
    return dataclasses.field(default=default, metadata={"help": help, "choices": choices,
                                                        "bound": bound})


def check_fields(obj: Any, prefix: str = "") -> None:
    """Raise ValueError at the first field of `obj` outside its declared choices or bound,
    naming it (`prefix` + its name), its value and what is allowed."""
    for f in dataclasses.fields(obj):
        value, choices, bound = getattr(obj, f.name), f.metadata.get("choices"), \
            f.metadata.get("bound")
        if choices and value not in choices:
            raise ValueError(f"{prefix}{f.name}={value!r}: allowed {', '.join(choices)}")
        if bound:
            ok, what = BOUNDS[bound]
            try:
                good = bool(ok(value))
            except TypeError:  # a value of another type (a string for a number, say)
                good = False
            if not good:
                raise ValueError(f"{prefix}{f.name}={value!r}: must be {what}")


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
