"""Names -> environments: the paper's names, their variants, and the original gym ids."""

import dataclasses
import difflib
from collections.abc import Callable
from typing import Any

import numpy as np

from jaxja_envs.engine import MultiGridEnv
from jaxja_envs.envs import ColorGather, Empty, Meetup, StagHunt, TaskList

# name -> (class or factory, settings). Settings not given take the class defaults (the paper's).
_REGISTRY: dict[str, tuple[Callable[..., Any], dict[str, Any]]] = {
    # The paper's environments and its generalisation variants.
    "Empty": (Empty, {}),
    "Meetup": (Meetup, {}),
    "Meetup-Cluttered": (Meetup, dict(num_clutter=10)),  # 10% of the 100 open cells
    "Meetup-SingleTarget": (Meetup, dict(num_landmarks=1)),
    "Meetup-MultiTarget": (Meetup, dict(num_landmarks=5)),
    "ColorGather": (ColorGather, {}),
    "ColorGather-Cluttered": (ColorGather, dict(num_clutter=10)),
    "ColorGather-RandomCoins": (ColorGather, dict(coins_per_color_range=(1, 4))),
    "ColorGather-RandomColors": (ColorGather, dict(num_colors_range=(2, 4))),
    "StagHunt": (StagHunt, {}),
    "StagHunt-Moving": (StagHunt, dict(stag_moves=True)),
    "StagHunt-NoStag": (StagHunt, dict(num_stags=0, num_plants=4)),
    "StagHunt-AllStags": (StagHunt, dict(num_stags=3, num_plants=0)),
    "StagHunt-Cluttered": (StagHunt, dict(num_clutter=4)),  # 10% of the 36 open cells
    "TaskList": (TaskList, {}),
    "TaskList-Sparse": (TaskList, dict(reward_shaping=0.0)),
    "TaskList-Experts": (TaskList, dict(num_agents=3)),  # the paper's 1 expert + 2 novices
}


def _alias(env_id: str, cls: type[MultiGridEnv], **settings: Any) -> None:
    _REGISTRY[env_id] = (cls, settings)


# The original gym_multigrid ids, with the original settings (original-implementation.md §2).
for _id, _s, _a, _k, _c in [
    ("MultiGrid-Meetup-v0", 15, 3, 3, 0), ("MultiGrid-Meetup-Empty-6x6-v0", 6, 3, 3, 0),
    ("MultiGrid-Meetup-Single-6x6-v0", 6, 3, 1, 0),
    ("MultiGrid-Meetup-SingleTarget-6x6-Minigrid-v0", 6, 1, 1, 0),
    ("MultiGrid-Meetup-Empty-6x6-Minigrid-v0", 6, 1, 3, 0),
    ("MultiGrid-Meetup-Random-8x8-v0", 8, 3, 3, 5), ("MultiGrid-Meetup-Single-8x8-v0", 8, 3, 1, 5),
    ("MultiGrid-Meetup-Random-8x8-Minigrid-v0", 8, 1, 3, 5),
    ("MultiGrid-Meetup-Random-10x10-v0", 10, 3, 3, 10),
    ("MultiGrid-Meetup-Empty-12x12-v0", 12, 3, 3, 0),
    ("MultiGrid-Meetup-Random-12x12-v0", 12, 3, 3, 10),
    ("MultiGrid-Meetup-Single-12x12-v0", 12, 3, 1, 0),
    ("MultiGrid-Meetup-Multi-12x12-v0", 12, 3, 5, 0),
    ("MultiGrid-Meetup-Empty-15x15-v0", 15, 3, 3, 0),
]:
    _alias(_id, Meetup, size=_s, num_agents=_a, num_landmarks=_k, num_clutter=_c)

for _id, _s, _a, _n, _col, _c in [
    ("MultiGrid-Gather-v0", 15, 3, 3, 1, 0), ("MultiGrid-Gather-Empty-6x6-v0", 6, 3, 3, 1, 0),
    ("MultiGrid-Gather-Random-8x8-v0", 8, 3, 3, 1, 5),
    ("MultiGrid-Gather-Random-10x10-v0", 10, 3, 3, 1, 10),
    ("MultiGrid-Color-Gather-Empty-6x6-v0", 6, 2, 4, 2, 0),
    ("MultiGrid-Color-Gather-Random-8x8-v0", 8, 2, 4, 2, 5),
    ("MultiGrid-Color-Gather-Empty-10x10-v0", 10, 2, 6, 3, 0),
    ("MultiGrid-Color-Gather-Empty-12x12-v0", 12, 3, 9, 3, 0),
    ("MultiGrid-Color-Gather-Empty-15x15-v0", 15, 3, 12, 4, 0),
]:
    _alias(_id, ColorGather, size=_s, num_agents=_a, num_coins=_n, num_colors=_col,
           num_clutter=_c)
# Registered with a broken entry point in the original; this is the class it meant.
_alias("MultiGrid-Color-Gather-RandomCountsColorGatherEnv12x12-12x12-v0", ColorGather, size=12,
       num_agents=3, num_coins=9, num_colors=3, random_colors=True)

for _id, _s, _st, _p, _c in [
    ("MultiGrid-StagHunt-v0", 15, 2, 2, 0), ("MultiGrid-StagHunt-Empty-6x6-v0", 6, 2, 2, 0),
    ("MultiGrid-StagHunt-Empty-8x8-v0", 8, 2, 3, 0),
    ("MultiGrid-StagHunt-Random-8x8-v0", 8, 2, 3, 5),
    ("MultiGrid-StagHunt-NoStag-8x8-v0", 8, 0, 4, 0),
    ("MultiGrid-StagHunt-AllStag-8x8-v0", 8, 3, 0, 0),
    ("MultiGrid-StagHunt-Empty-10x10-v0", 10, 2, 3, 0),
]:
    _alias(_id, StagHunt, size=_s, num_agents=2, num_stags=_st, num_plants=_p, num_clutter=_c)

_alias("MultiGrid-TaskList-8x8-v0", TaskList, size=8, num_agents=2, reward_shaping=1.0)
_alias("MultiGrid-TaskList-Sparse-8x8-v0", TaskList, size=8, num_agents=2, reward_shaping=0.0)
_alias("MultiGrid-TaskList-8x8-Minigrid-v0", TaskList, size=8, num_agents=1, reward_shaping=1.0)


def register(name: str, cls_or_factory: Callable[..., Any], *, overwrite: bool = False,
             **settings: Any) -> None:
    """Add an environment under `name`, with default `settings`; `make(name, **overrides)` then
    builds `cls_or_factory(**{**settings, **overrides})`. A MultiGridEnv subclass gets the
    same setting checks as the built-in envs (unknown names, types, ranges: at once);
    a factory takes whatever keywords it declares. An existing name raises unless
    `overwrite=True`.

    >>> register("Meetup-Tiny", Meetup, size=6, num_agents=2, num_landmarks=1)
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"register: the name must be a non-empty string, got {name!r}")
    if not callable(cls_or_factory):
        raise TypeError(f"register({name!r}): {cls_or_factory!r} is neither an environment "
                        "class nor a factory")
    if name in _REGISTRY and not overwrite:
        raise ValueError(f"register: {name!r} is already registered; pass overwrite=True to "
                         "replace it")
    previous = _REGISTRY.get(name)
    if isinstance(cls_or_factory, type) and dataclasses.is_dataclass(cls_or_factory):
        _REGISTRY[name] = (cls_or_factory, {})
        try:  # the settings get make()'s checks now, not at the first make
            make(name, **settings)
        except Exception:
            if previous is None:
                del _REGISTRY[name]
            else:
                _REGISTRY[name] = previous
            raise
    _REGISTRY[name] = (cls_or_factory, {k: _normalise(v) for k, v in settings.items()})


def registered() -> tuple[str, ...]:
    """Every registered name: the paper's names and variants first, then the original ids."""
    return tuple(_REGISTRY)


def _normalise(value: Any) -> Any:
    """NumPy scalars (parameter sweeps built from arrays) as the Python numbers they hold."""
    return value.item() if isinstance(value, np.generic) else value


def _check_type(cls: type, name: str, value: Any, default: Any) -> None:
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    else:
        return
    if not ok:
        raise TypeError(f"{cls.__name__}.{name} must be a {type(default).__name__}, "
                        f"got {value!r}")


def make(name: str, **overrides: Any) -> MultiGridEnv:
    """Build a registered environment, with keyword overrides of its settings.

    >>> env = make("Meetup", size=8)
    """
    if name not in _REGISTRY:
        close = difflib.get_close_matches(name, _REGISTRY, n=5, cutoff=0.4)
        hint = f" Did you mean: {', '.join(close)}?" if close else ""
        raise ValueError(f"Unknown environment {name!r}.{hint} "
                         "jaxja_envs.registered() lists every name.")
    cls, settings = _REGISTRY[name]
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        return cls(**{**settings, **overrides})  # a factory of register()
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise TypeError(f"{name} has no setting {', '.join(unknown)}; its settings are: "
                        f"{', '.join(sorted(fields))}")
    overrides = {k: _normalise(v) for k, v in overrides.items()}
    for key, value in overrides.items():
        _check_type(cls, key, value, fields[key].default)
    return cls(**{**settings, **overrides})
