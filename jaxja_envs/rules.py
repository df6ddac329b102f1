"""MiniGrid's per-action rules for one agent, as pure functions on cells and codes.

The engine (`engine.py`) calls them for each agent in the acting order: `look_ahead` reads the
cell in front, `decide` says what the action does there, `front_after` and `carried_after`
give the cells it leaves, and `respawn` handles agents that entered a goal or lava. What an
action did travels to the environments' hooks as an `Events` record.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import cells, rng
from jaxja_envs import constants as C
from jaxja_envs.types import EnvState

_EMPTY = np.asarray(C.EMPTY_CELL)  # numpy: importing must not start JAX
_WALL = np.asarray(C.WALL_CELL)


class Events(NamedTuple):
    """What one agent's action did: bools, and uint8[3] cell codes ((0, 0, 0): nothing)."""

    front: jax.Array  # the cell in front before the action
    forward_ok: jax.Array  # the action was forward and no agent stood in front
    moved: jax.Array
    goal: jax.Array  # entered a goal (with exits)
    lava: jax.Array
    consumed: jax.Array  # what the agent stepped onto and consumed (StagHunt)
    picked: jax.Array
    dropped: jax.Array
    toggled: jax.Array  # unlocked or flipped a door, or opened a box
    carried_before: jax.Array


class Front(NamedTuple):
    """The agent and the cell in front of it."""

    pos: jax.Array  # int32[2] the agent's (x, y)
    direction: jax.Array  # int32
    target: jax.Array  # int32[2] the front cell's (x, y), possibly off the grid
    index: jax.Array  # flat index of the front cell; H * W when off the grid (writes dropped)
    cell: jax.Array  # uint8[3]; a wall when off the grid
    blocked: jax.Array  # another agent stands there


class Decision(NamedTuple):
    """What an action does to the front cell and the agent (mutually exclusive flags)."""

    forward_ok: jax.Array
    goal: jax.Array
    lava: jax.Array
    move: jax.Array
    consume: jax.Array
    pick: jax.Array
    drop: jax.Array
    unlock: jax.Array
    flip: jax.Array
    open_box: jax.Array

    @property
    def finished(self) -> jax.Array:
        return self.goal | self.lava

    @property
    def toggled(self) -> jax.Array:
        return self.unlock | self.flip | self.open_box


def direction_vector(d: jax.Array) -> jax.Array:
    """int32[..., 2] (dx, dy) of direction d, without a table lookup (a gather under vmap)."""
    dx = jnp.where(d == 0, 1, jnp.where(d == 2, -1, 0))
    dy = jnp.where(d == 1, 1, jnp.where(d == 3, -1, 0))
    return jnp.stack([dx, dy], -1).astype(jnp.int32)


def occupancy(agent_pos: jax.Array, num_cells: int, width: int,
              exclude: jax.Array | None = None) -> jax.Array:
    """bool[num_cells]: cells holding an agent (optionally not counting agent `exclude`)."""
    idx = agent_pos[:, 1] * width + agent_pos[:, 0]
    hit = jnp.arange(num_cells)[None, :] == idx[:, None]
    if exclude is not None:
        hit = hit & (jnp.arange(agent_pos.shape[0]) != exclude)[:, None]
    return hit.any(0)


def look_ahead(state: EnvState, a: jax.Array) -> Front:
    """The cell in front of agent `a`. Off the grid (a layout without a wall ring) is a wall:
    the flat index would wrap to the row's other end, so it reads clamped and writes drop."""
    height, width = state.grid.shape[:2]
    pos, d = cells.read(state.agent_pos, a), cells.read(state.agent_dir, a)
    target = pos + direction_vector(d)
    inside = (target[0] >= 0) & (target[0] < width) & (target[1] >= 0) & (target[1] < height)
    index = jnp.where(inside, target[1] * width + target[0], height * width)
    cell = jnp.where(inside, cells.read(state.grid.reshape(-1, 3), index), _WALL)
    others = ~cells.onehot(a, state.agent_pos.shape[0])
    blocked = jnp.any(jnp.all(state.agent_pos == target, -1) & others)
    return Front(pos, d, target, index, cell, blocked)


def decide(action: jax.Array, front: Front, carry: jax.Array, consumable: jax.Array,
           exits: bool) -> Decision:
    """MiniGrid's rules for `action` facing `front` while carrying `carry` (uint8[3])."""
    ftype, fcol, fst = (front.cell[i].astype(jnp.int32) for i in range(3))
    free = ~front.blocked
    holding = carry[0] != C.UNSEEN
    door = ftype == C.DOOR
    overlap = (cells.is_any(ftype, C.EMPTY, C.FLOOR) | (door & (fst == C.DOOR_OPEN))
               | consumable)
    forward_ok = (action == C.FORWARD) & free
    goal = forward_ok & (ftype == C.GOAL) & exits
    lava = forward_ok & (ftype == C.LAVA) & exits
    move = forward_ok & ~(goal | lava) & overlap
    pick = ((action == C.PICKUP) & free & cells.is_any(ftype, C.KEY, C.BALL, C.BOX)
            & ~consumable & ~holding)
    drop = (action == C.DROP) & free & holding & (ftype == C.EMPTY)
    toggle = (action == C.TOGGLE) & free
    unlock = (toggle & door & (fst == C.DOOR_LOCKED) & (carry[0] == C.KEY)
              & (carry[1] == fcol))
    flip = toggle & door & (fst != C.DOOR_LOCKED)
    open_box = toggle & (ftype == C.BOX) & ~consumable
    return Decision(forward_ok=forward_ok, goal=goal, lava=lava, move=move,
                    consume=move & consumable, pick=pick, drop=drop, unlock=unlock, flip=flip,
                    open_box=open_box)


def front_after(cell: jax.Array, carry: jax.Array, d: Decision) -> jax.Array:
    """The front cell after the action: emptied, the dropped object, a toggled door, or an
    opened box's contents (a box keeps them in its state channel as type * 8 + colour)."""
    fst = cell[2].astype(jnp.int32)
    new_door = jnp.where(d.unlock | (fst == C.DOOR_CLOSED), C.DOOR_OPEN, C.DOOR_CLOSED)
    door_cell = jnp.stack([cell[0], cell[1], new_door.astype(jnp.uint8)])
    contents = jnp.stack([cell[2] >> 3, cell[2] & 7, jnp.uint8(0)])
    box_cell = jnp.where(cell[2] == 0, _EMPTY, contents)
    return jnp.where(d.pick | d.consume, _EMPTY,
                     jnp.where(d.drop, carry,
                               jnp.where(d.unlock | d.flip, door_cell,
                                         jnp.where(d.open_box, box_cell, cell))))


def carried_after(cell: jax.Array, carry: jax.Array, d: Decision) -> jax.Array:
    return jnp.where(d.pick, cell, jnp.where(d.drop, jnp.uint8(0), carry))


def turn(d: jax.Array, action: jax.Array) -> jax.Array:
    return jnp.where(action == C.LEFT, (d + 3) % 4, jnp.where(action == C.RIGHT, (d + 1) % 4, d))


def respawn(seed: jax.Array, a: jax.Array, state: EnvState, flat: jax.Array, front: Front,
            finished: jax.Array, new_pos: jax.Array, new_dir: jax.Array, carry: jax.Array):
    """Goal or lava: the carried object goes to a random free cell (not the agent's own),
    then the agent respawns at a random free cell with a random direction. Both draws share
    one noise vector: the top two of it over their masks. Returns (flat, pos, dir, carry)."""
    width = state.grid.shape[1]
    noise = rng.noise(seed, rng.RESPAWN_CELL + a, (flat.shape[0],)) | 1
    occupied = occupancy(state.agent_pos, flat.shape[0], width)
    empty = flat[:, 0] == C.EMPTY
    obj_cell = jnp.argmax(jnp.where(empty & ~occupied, noise, 0))
    scatter = finished & (carry[0] != C.UNSEEN)
    flat = jnp.where(scatter, cells.write(flat, obj_cell, carry), flat)
    own = jnp.arange(flat.shape[0]) == front.pos[1] * width + front.pos[0]
    free = (flat[:, 0] == C.EMPTY) & (~occupied | own)
    spawn = jnp.argmax(jnp.where(free, noise, 0)).astype(jnp.int32)
    new_pos = jnp.where(finished, jnp.stack([spawn % width, spawn // width]), new_pos)
    new_dir = jnp.where(finished, rng.randint(seed, rng.RESPAWN_DIRECTION + a, (), 4), new_dir)
    carry = jnp.where(finished, jnp.uint8(0), carry)
    return flat, new_pos, new_dir, carry


def events(front: Front, d: Decision, carry: jax.Array) -> Events:
    nothing = jnp.uint8(0)
    return Events(front=front.cell, forward_ok=d.forward_ok, moved=d.move, goal=d.goal,
                  lava=d.lava, consumed=jnp.where(d.consume, front.cell, nothing),
                  picked=jnp.where(d.pick, front.cell, nothing),
                  dropped=jnp.where(d.drop, carry, nothing), toggled=d.toggled,
                  carried_before=carry)


def add_counts(counts: dict[str, jax.Array], **increments: jax.Array) -> dict[str, jax.Array]:
    """The step's event counts with `increments` added (names must be the env's events)."""
    return {**counts, **{k: counts[k] + v for k, v in increments.items()}}
