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


# ----- checks of explicit layouts (reset_to) ---------------------------------------------------
# name -> what is allowed, for the messages; the predicates are in `layout_violations`.
LAYOUT_RULES = {
    "type": f"object types 0..{C.LAVA} (MiniGrid's, without agents: they are given apart)",
    "color": f"colours 0..{C.NUM_COLORS - 1} ({', '.join(C.COLOR_NAMES)})",
    "door": "door states 0 open, 1 closed, 2 locked",
    "box": "box contents 0 (empty) or type * 8 + colour of a valid object",
    "off_grid": "agent positions (x, y) inside the grid",
    "blocked": "agents on empty, floor or open-door cells",
    "shared": "one agent per cell",
    "direction": "agent directions 0..3 (right, down, left, up)",
}


def layout_violations(grid: Any, agent_pos: Any, agent_dir: Any, xp: Any = np) -> dict:
    """Rule name -> bool array of where the layout breaks it ([H, W] for cells, [A] for
    agents); `xp` is numpy (concrete layouts) or jax.numpy (under checkify)."""
    grid, pos, dirs = xp.asarray(grid).astype(xp.int32), xp.asarray(agent_pos), agent_dir
    height, width = grid.shape[:2]
    otype, color, state = grid[..., 0], grid[..., 1], grid[..., 2]
    contents_type, contents_color = state >> 3, state & 7
    is_box = otype == C.BOX
    inside = (pos[:, 0] >= 0) & (pos[:, 0] < width) & (pos[:, 1] >= 0) & (pos[:, 1] < height)
    x, y = xp.clip(pos[:, 0], 0, width - 1), xp.clip(pos[:, 1], 0, height - 1)
    under = grid[y, x]
    standable = ((under[:, 0] == C.EMPTY) | (under[:, 0] == C.FLOOR)
                 | ((under[:, 0] == C.DOOR) & (under[:, 2] == C.DOOR_OPEN)))
    flat = y * width + x
    same = (flat[:, None] == flat[None, :]) & ~xp.eye(pos.shape[0], dtype=bool)
    return {
        "type": (otype < 0) | (otype > C.LAVA),
        "color": (color < 0) | (color >= C.NUM_COLORS),
        "door": (otype == C.DOOR) & ((state < 0) | (state > C.DOOR_LOCKED)),
        "box": is_box & (state != 0) & ((contents_type < C.KEY) | (contents_type > C.LAVA)
                                        | (contents_color >= C.NUM_COLORS)),
        "off_grid": ~inside,
        "blocked": inside & ~standable,
        "shared": inside & same.any(1),
        "direction": (xp.asarray(dirs) < 0) | (xp.asarray(dirs) > 3),
    }


def check_layout(grid: Any, agent_pos: Any, agent_dir: Any) -> None:
    """Raise a ValueError naming the first problem of a concrete layout and what is allowed."""
    grid = np.asarray(grid)
    if not np.issubdtype(grid.dtype, np.integer):
        raise ValueError(f"reset_to: grid must hold integer codes (uint8), got dtype {grid.dtype}")
    for name, bad in layout_violations(grid, np.asarray(agent_pos), np.asarray(agent_dir)).items():
        if not bad.any():
            continue
        where = np.argwhere(bad)[0]
        if bad.ndim == 2:
            y, x = where
            what = f"cell (x={x}, y={y}) holds {tuple(int(v) for v in grid[y, x])}"
        else:
            a = int(where[0])
            what = (f"agent {a} at {tuple(int(v) for v in np.asarray(agent_pos)[a])} facing "
                    f"{int(np.asarray(agent_dir)[a])}")
        raise ValueError(f"reset_to: {what}; allowed: {LAYOUT_RULES[name]}")
