"""Layouts: walled rooms, random placement of objects and agents, and maps from text.

Text maps use the original gym_multigrid's two-characters-per-cell format.

Each cell is two characters: an object letter and a colour letter, or an agent index and an
arrow. Objects: W wall, F floor, K key, A ball, B box, G goal, V lava, D closed door,
L locked door, "__" open door, "  " or ".." empty. Colours: R G B P Y E (grey).
Agents: a digit and one of > v < ^ (right, down, left, up), e.g. "0>".
"""

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import cells, rng
from jaxja_envs import constants as C

_OBJECTS = {"W": (C.WALL, 0), "F": (C.FLOOR, 0), "K": (C.KEY, 0), "A": (C.BALL, 0),
            "B": (C.BOX, 0), "G": (C.GOAL, 0), "V": (C.LAVA, 0), "D": (C.DOOR, C.DOOR_CLOSED),
            "L": (C.DOOR, C.DOOR_LOCKED)}
_COLORS = {"R": C.RED, "G": C.GREEN, "B": C.BLUE, "P": C.PURPLE, "Y": C.YELLOW, "E": C.GREY}
_ARROWS = {">": 0, "v": 1, "V": 1, "<": 2, "^": 3}


def wall_ring(height: int, width: int) -> np.ndarray:
    """uint8[H, W, 3]: an empty room with a one-cell wall ring."""
    grid = np.tile(C.EMPTY_CELL, (height, width, 1))
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = C.WALL_CELL
    return grid


def place(seed: jax.Array, objects: Any, num_agents: int, base: Any,
          active: Any = None) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(grid, agent_pos, agent_dir): objects (uint8[n, 3] codes) and `num_agents` agents at
    distinct random free cells of `base` (uint8[H, W, 3]), agents with random directions.
    Objects whose `active` flag is False are left out (variable counts with static shapes)."""
    base = jnp.asarray(base, jnp.uint8)
    width = base.shape[1]
    objects = jnp.asarray(objects, jnp.uint8).reshape(-1, 3)
    n = objects.shape[0]
    free = base[..., 0] == C.EMPTY
    spots = rng.sample_cells(seed, rng.LAYOUT_CELLS, free, n + num_agents)
    flat = base.reshape(-1, 3)
    if n:
        keep = jnp.ones((n,), bool) if active is None else jnp.asarray(active, bool)
        flat = cells.write_many(flat, spots[:n], objects, keep)
    spots = spots[n:]
    agent_pos = jnp.stack([spots % width, spots // width], -1)
    agent_dir = rng.randint(seed, rng.AGENT_DIRECTIONS, (num_agents,), 4)
    return flat.reshape(base.shape), agent_pos, agent_dir


def from_ascii(text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parse a map into (grid uint8[H, W, 3], agent_pos int32[A, 2] (x, y), agent_dir int32[A])
    ready for `env.reset_to`. Rows are lines (leading/trailing blank lines are ignored)."""
    rows = [r for r in text.strip("\n").split("\n")]
    if not rows or any(len(r) != len(rows[0]) or len(r) % 2 for r in rows):
        raise ValueError("every row must have the same even length (two characters a cell)")
    H, W = len(rows), len(rows[0]) // 2
    grid = np.tile(C.EMPTY_CELL, (H, W, 1))
    agents: dict[int, tuple[int, int, int]] = {}
    for y, row in enumerate(rows):
        for x in range(W):
            a, b = row[2 * x], row[2 * x + 1]
            cell = a + b
            if cell in ("  ", ".."):
                continue
            if cell == "__":
                grid[y, x] = (C.DOOR, C.RED, C.DOOR_OPEN)
            elif a.isdigit() and b in _ARROWS:
                if int(a) in agents:
                    raise ValueError(f"agent {a} appears twice")
                agents[int(a)] = (x, y, _ARROWS[b])
            elif a in _OBJECTS and b in _COLORS:
                obj, state = _OBJECTS[a]
                grid[y, x] = (obj, _COLORS[b], state)
            else:
                raise ValueError(f"cannot read cell {cell!r} at (x={x}, y={y}); see "
                                 "jaxja_envs.layout for the format")
    if sorted(agents) != list(range(len(agents))):
        raise ValueError(f"agents must be numbered 0..n-1, got {sorted(agents)}")
    pos = np.array([agents[i][:2] for i in range(len(agents))], np.int32).reshape(-1, 2)
    dirs = np.array([agents[i][2] for i in range(len(agents))], np.int32)
    return grid, pos, dirs
