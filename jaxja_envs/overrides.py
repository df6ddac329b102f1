"""Settings written as text, `key=value`, for every command line of jaxja and jaxja_envs.

Values are Python or JSON literals (8, 0.5, True, true, (1, 4), [1, 4]); lists become tuples
(settings are static and hashable); anything else is kept as a string.
"""

import ast
import json
from collections.abc import Sequence
from typing import Any


def parse_value(text: str) -> Any:
    for parse in (ast.literal_eval, json.loads):
        try:
            value = parse(text)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            continue
        return tuple(value) if isinstance(value, list) else value
    return text


def parse_overrides(items: Sequence[str], flag: str = "--env-arg") -> dict[str, Any]:
    """['size=8', 'num_clutter=5'] -> {'size': 8, 'num_clutter': 5}."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.isidentifier():
            raise ValueError(f"{flag} expects key=value (e.g. size=8), got {item!r}")
        out[name] = parse_value(value)
    return out
