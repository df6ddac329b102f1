"""The pytrees every environment passes around: observations and states."""

from typing import Any, NamedTuple

import jax


class Observation(NamedTuple):
    """What each agent sees (fully observed): the contract of design.md.

    image: uint8[A, H, W, 3] MiniGrid codes, row = y, column = x, agents drawn as
        (10, index, direction); the same full image for every agent.
    direction: int32[A], 0 right, 1 down, 2 left, 3 up.
    position: int32[A, 2] as (x, y).
    extra: float32[A, k] per-agent scalars beyond position and direction (k = 0 but TaskList).
    """

    image: jax.Array
    direction: jax.Array
    position: jax.Array
    extra: jax.Array


class EnvState(NamedTuple):
    """The whole state of one environment; agents are not written into `grid`.

    grid: uint8[H, W, 3] codes without agents (what lies under an agent stays in the grid).
    agent_pos: int32[A, 2] (x, y); agent_dir: int32[A].
    carrying: uint8[A, 3] code of the carried object, (0, 0, 0) for none.
    step_count: int32, steps taken this episode.
    agent_done: bool[A], sticky: the agent entered a goal or lava this episode.
    env: the environment's own state (landmarks, colour counts, task indices, ...).
    """

    grid: jax.Array
    agent_pos: jax.Array
    agent_dir: jax.Array
    carrying: jax.Array
    step_count: jax.Array
    agent_done: jax.Array
    env: Any
