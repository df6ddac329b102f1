"""jaxja's environments in the tools multi-agent RL people already use.

    jaxja_envs.pettingzoo_env("Meetup")          # a pettingzoo.ParallelEnv   (extra: pettingzoo)
    jaxja_envs.gymnasium_env("Empty", size=6)    # a gymnasium.Env, one agent (extra: gymnasium)
    jaxja_envs.jaxmarl_env("StagHunt")           # JaxMARL's MultiAgentEnv API, pure and jittable

Each adapter module imports its library only when it is used; `pip install jaxja[pettingzoo]`,
`jaxja[gymnasium]`, `jaxja[jaxmarl]` bring the libraries (`jaxja[dev]` all of them).
"""

from __future__ import annotations

import contextlib
from typing import Any


@contextlib.contextmanager
def _needs(library: str, extra: str):
    """A missing library names the extra that installs it."""
    try:
        yield
    except ModuleNotFoundError as err:
        if err.name != library:
            raise
        raise ModuleNotFoundError(f"this adapter needs {library}: pip install "
                                  f"'jaxja[{extra}]' (or pip install {library})",
                                  name=library) from err


def pettingzoo_env(name: str, render_mode: str | None = None, **overrides: Any):
    """A `pettingzoo.ParallelEnv` of the registered env `name` (with setting overrides):
    agents "agent_0"..., dict observations (image, direction, position, extra) per agent."""
    with _needs("pettingzoo", "pettingzoo"), _needs("gymnasium", "pettingzoo"):
        from jaxja_envs.adapters.pettingzoo import PettingZooEnv

    return PettingZooEnv.from_name(name, render_mode=render_mode, **overrides)


def gymnasium_env(name: str, render_mode: str | None = None, **overrides: Any):
    """A `gymnasium.Env` of a one-agent setting (`Empty`, or any env with `num_agents=1`)."""
    with _needs("gymnasium", "gymnasium"):
        from jaxja_envs.adapters.gymnasium import GymnasiumEnv

    return GymnasiumEnv(name, render_mode=render_mode, **overrides)


def jaxmarl_env(name: str, obs: str = "flat", **overrides: Any):
    """JaxMARL's `MultiAgentEnv` interface (per-agent dicts, `dones["__all__"]`, auto-reset)
    over the registered env `name`; `obs="flat"` gives float32 vectors, `obs="dict"` the
    Observation fields of each agent."""
    from jaxja_envs.adapters.jaxmarl import JaxMARLEnv

    return JaxMARLEnv.from_name(name, obs=obs, **overrides)


__all__ = ["gymnasium_env", "jaxmarl_env", "pettingzoo_env"]
