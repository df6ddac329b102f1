"""The multi-agent MiniGrid engine: one pure step for any number of agents.

Agents act one after another in a random order drawn every step, each on the positions left by
those before it (the released gym_multigrid's rule), so no two agents ever share a cell and no
two agents swap. Everything here is static-shaped and works under jit and vmap.

Subclasses (the environments) fill in the hooks `_layout`, `_init_env`, `_consumable`,
`_on_act`, `_end_step` and `_extra`.

RNG streams of one step, all derived from one uint32 seed (see rng.py): 0 the agent order,
16 + a and 2000 + a agent a's respawn cell and direction, 1000 + ... the environment's
end-of-step draws.
"""

import dataclasses
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import checkify

from jaxja_envs import cells, rng
from jaxja_envs import constants as C
from jaxja_envs.types import EnvState, Observation

_EMPTY = jnp.asarray(C.EMPTY_CELL)
_WALL = jnp.asarray(C.WALL_CELL)


def direction_vector(d: jax.Array) -> jax.Array:
    """int32[..., 2] (dx, dy) of direction d, without a table lookup (a gather under vmap)."""
    dx = jnp.where(d == 0, 1, jnp.where(d == 2, -1, 0))
    dy = jnp.where(d == 1, 1, jnp.where(d == 3, -1, 0))
    return jnp.stack([dx, dy], -1).astype(jnp.int32)


def is_any(x: jax.Array, *codes: int) -> jax.Array:
    out = x == codes[0]
    for c in codes[1:]:
        out = out | (x == c)
    return out


def wall_ring(height: int, width: int) -> np.ndarray:
    """uint8[H, W, 3]: an empty room with a one-cell wall ring."""
    grid = np.tile(C.EMPTY_CELL, (height, width, 1))
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = C.WALL_CELL
    return grid


def check_range(name: str, value: Any, low: float, high: float | None = None) -> None:
    """Raise a ValueError naming the setting and its allowed range."""
    ok = value >= low and (high is None or value <= high)
    if not ok:
        allowed = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name}={value!r} is out of range: allowed {allowed}")


@dataclasses.dataclass(frozen=True)
class MultiGridEnv:
    """Base environment: the engine's rules only. See `jaxja_envs.make` for the registry.

    Settings every env takes: `size` (side of the square grid, wall ring included),
    `num_agents`, `max_steps`, `debug` (actions outside 0..6 raise under
    `jax.experimental.checkify.checkify`; otherwise they are a no-op) and `exits` (whether goal
    and lava cells respawn an agent that enters them; envs whose layouts have none default to
    False and compile without that path, and then goal and lava block like walls).
    """

    size: int = 8
    num_agents: int = 1
    max_steps: int = 100
    debug: bool = False
    exits: bool = True

    event_names: ClassVar[tuple[str, ...]] = ()
    extra_dim: ClassVar[int] = 0

    def __post_init__(self) -> None:
        self.validate()

    # ----- settings -------------------------------------------------------------------------
    def validate(self) -> None:
        check_range("size", self.size, 3, 64)
        check_range("num_agents", self.num_agents, 1, 16)
        check_range("max_steps", self.max_steps, 1)
        needed = self.num_objects() + self.num_agents
        interior = (self.size - 2) ** 2
        if needed > interior:
            raise ValueError(
                f"{type(self).__name__}: {needed} objects and agents cannot fit the "
                f"{interior} free cells of a size={self.size} grid; use a larger size or "
                "fewer objects/agents")

    def num_objects(self) -> int:
        """How many cells the layout fills besides the agents (for the fit check)."""
        return 0

    @property
    def height(self) -> int:
        return self.size

    @property
    def width(self) -> int:
        return self.size

    @property
    def num_actions(self) -> int:
        return C.NUM_ACTIONS

    # ----- public API -------------------------------------------------------------------------
    def reset(self, key: jax.Array) -> tuple[Observation, EnvState]:
        layout_key, init_key = jax.random.split(key)
        grid, agent_pos, agent_dir = self._layout(rng.seed_from_key(layout_key))
        return self.reset_to(init_key, grid, agent_pos, agent_dir)

    def reset_to(self, key: jax.Array, grid: jax.Array, agent_pos: jax.Array,
                 agent_dir: jax.Array) -> tuple[Observation, EnvState]:
        """An episode from an explicit layout: grid uint8[H, W, 3] without agents,
        agent_pos int32[A, 2] as (x, y), agent_dir int32[A]."""
        if not self.exits and not isinstance(grid, jax.core.Tracer):
            types = np.asarray(grid)[..., 0]
            if np.isin(types, (C.GOAL, C.LAVA)).any():
                raise ValueError(f"{type(self).__name__} was made with exits=False: its grids "
                                 "cannot hold goal or lava cells; make it with exits=True")
        grid = jnp.asarray(grid, jnp.uint8)
        agent_pos = jnp.asarray(agent_pos, jnp.int32)
        agent_dir = jnp.asarray(agent_dir, jnp.int32)
        A = self.num_agents
        if grid.shape != (self.height, self.width, 3) or agent_pos.shape != (A, 2) \
                or agent_dir.shape != (A,):
            raise ValueError(
                f"reset_to expects grid {(self.height, self.width, 3)}, agent_pos {(A, 2)} and "
                f"agent_dir {(A,)}; got {grid.shape}, {agent_pos.shape}, {agent_dir.shape}")
        state = EnvState(
            grid=grid, agent_pos=agent_pos, agent_dir=agent_dir,
            carrying=jnp.zeros((A, 3), jnp.uint8), step_count=jnp.int32(0),
            agent_done=jnp.zeros((A,), bool), env=None)
        state = state._replace(env=self._init_env(rng.seed_from_key(key), state))
        return self.get_obs(state), state

    def step(self, key: jax.Array, state: EnvState, actions: jax.Array):
        """One simultaneous step: returns (obs, state, reward float32[A], done, info)."""
        seed = rng.seed_from_key(key)  # one threefry draw seeds the whole step
        order = rng.permutation(seed, 0, self.num_agents)
        return self._step(seed, state, actions, order)

    def step_in_order(self, key: jax.Array, state: EnvState, actions: jax.Array,
                      order: jax.Array):
        """`step` with an explicit acting order (order[k] acts k-th): replays and tests."""
        return self._step(rng.seed_from_key(key), state, actions, order)

    def _step(self, seed: jax.Array, state: EnvState, actions: jax.Array, order: jax.Array):
        actions = jnp.asarray(actions, jnp.int32)
        if self.debug:
            checkify.check(jnp.all((actions >= 0) & (actions < C.NUM_ACTIONS)),
                           "actions must lie in 0..6 (left, right, forward, pickup, drop, "
                           "toggle, done); got {a}", a=actions)
        state = state._replace(step_count=state.step_count + 1)
        counts = {name: jnp.int32(0) for name in self.event_names}
        reward = jnp.zeros((self.num_agents,), jnp.float32)

        def act(carry, a):
            st, rew, cnt = carry
            st, ev = self._act(st, a, actions[a], seed)
            st, rew, cnt = self._on_act(st, a, ev, rew, cnt)
            return (st, rew, cnt), None

        (state, reward, counts), _ = jax.lax.scan(
            act, (state, reward, counts), jnp.asarray(order, jnp.int32))
        state, reward, terminated, counts = self._end_step(seed, state, reward, counts)
        truncated = (state.step_count >= self.max_steps) & ~terminated
        info = {"terminated": terminated, "truncated": truncated, "events": counts}
        return self.get_obs(state), state, reward, terminated | truncated, info

    def get_obs(self, state: EnvState) -> Observation:
        A, H, W = self.num_agents, self.height, self.width
        grid = state.grid
        # Boxes keep their contents in the state channel; observations show 0 as MiniGrid.
        grid = jnp.where((grid[..., :1] == C.BOX) & (jnp.arange(3) == 2), jnp.uint8(0), grid)
        codes = jnp.stack([jnp.full((A,), C.AGENT, jnp.int32), jnp.arange(A, dtype=jnp.int32),
                           state.agent_dir], -1).astype(jnp.uint8)
        idx = state.agent_pos[:, 1] * W + state.agent_pos[:, 0]
        image = cells.write_many(grid.reshape(H * W, 3), idx, codes,
                                 jnp.ones((A,), bool)).reshape(H, W, 3)
        return Observation(
            image=jnp.broadcast_to(image, (A, H, W, 3)),
            direction=state.agent_dir,
            position=state.agent_pos,
            extra=self._extra(state))

    # ----- the engine's rules --------------------------------------------------------------------
    def occupancy(self, agent_pos: jax.Array, exclude: jax.Array | None = None) -> jax.Array:
        """bool[H * W]: cells holding an agent (optionally not counting agent `exclude`)."""
        idx = agent_pos[:, 1] * self.width + agent_pos[:, 0]
        cells = jnp.arange(self.height * self.width)
        hit = cells[None, :] == idx[:, None]
        if exclude is not None:
            hit = hit & (jnp.arange(self.num_agents) != exclude)[:, None]
        return hit.any(0)

    def free_cells(self, state: EnvState, occupied: jax.Array | None = None) -> jax.Array:
        """bool[H * W]: empty cells without an agent (where MiniGrid's place_obj may put things).
        Pass `occupied` (from `occupancy`) when the agents have not moved since."""
        occupied = self.occupancy(state.agent_pos) if occupied is None else occupied
        return (state.grid.reshape(-1, 3)[:, 0] == C.EMPTY) & ~occupied

    def _act(self, state: EnvState, a: jax.Array, action: jax.Array, seed: jax.Array):
        """Agent `a` takes `action` on the current state; returns (state, events).

        Cells and agents are read and written through cells.py (measured: a gather and a
        scatter beat one-hot selects for single cells under vmap on XLA:CPU).
        """
        W, A = self.width, self.num_agents
        pos, d = cells.read(state.agent_pos, a), cells.read(state.agent_dir, a)
        fpos = pos + direction_vector(d)
        # Off the grid (a layout without a wall ring) is a wall: the flat index would wrap to
        # the row's other end. Index H * W reads clamped and its write is dropped.
        inside = (fpos[0] >= 0) & (fpos[0] < W) & (fpos[1] >= 0) & (fpos[1] < self.height)
        fidx = jnp.where(inside, fpos[1] * W + fpos[0], self.height * W)
        flat = state.grid.reshape(-1, 3)
        front = jnp.where(inside, cells.read(flat, fidx), _WALL)
        ftype, fcol, fst = (front[i].astype(jnp.int32) for i in range(3))
        blocked = jnp.any(jnp.all(state.agent_pos == fpos, -1) & ~cells.onehot(a, A))
        carry = cells.read(state.carrying, a)
        holding = carry[0] != C.UNSEEN

        consumable = self._consumable(ftype, fcol)
        door = ftype == C.DOOR
        overlap = is_any(ftype, C.EMPTY, C.FLOOR) | (door & (fst == C.DOOR_OPEN)) | consumable
        forward_ok = (action == C.FORWARD) & ~blocked
        goal = forward_ok & (ftype == C.GOAL) & self.exits
        lava = forward_ok & (ftype == C.LAVA) & self.exits
        finished = goal | lava
        move = forward_ok & ~finished & overlap
        consume = move & consumable
        pick = ((action == C.PICKUP) & ~blocked & is_any(ftype, C.KEY, C.BALL, C.BOX)
                & ~consumable & ~holding)
        drop = (action == C.DROP) & ~blocked & holding & (ftype == C.EMPTY)
        toggle = (action == C.TOGGLE) & ~blocked
        unlock = (toggle & door & (fst == C.DOOR_LOCKED) & (carry[0] == C.KEY)
                  & (carry[1] == fcol))
        flip = toggle & door & (fst != C.DOOR_LOCKED)
        open_box = toggle & (ftype == C.BOX) & ~consumable

        new_door = jnp.where(unlock | (fst == C.DOOR_CLOSED), C.DOOR_OPEN, C.DOOR_CLOSED)
        door_cell = jnp.stack([front[0], front[1], new_door.astype(jnp.uint8)])
        contents = jnp.stack([front[2] >> 3, front[2] & 7, jnp.uint8(0)])
        box_cell = jnp.where(front[2] == 0, _EMPTY, contents)
        new_front = jnp.where(pick | consume, _EMPTY,
                              jnp.where(drop, carry,
                                        jnp.where(unlock | flip, door_cell,
                                                  jnp.where(open_box, box_cell, front))))
        flat = cells.write(flat, fidx, new_front)
        carry_new = jnp.where(pick, front, jnp.where(drop, jnp.uint8(0), carry))

        new_pos = jnp.where(move, fpos, pos)
        new_dir = jnp.where(action == C.LEFT, (d + 3) % 4,
                            jnp.where(action == C.RIGHT, (d + 1) % 4, d))
        if self.exits:
            flat, new_pos, new_dir, carry_new = self._respawn(
                seed, state, a, pos, flat, finished, new_pos, new_dir, carry_new)

        state = state._replace(
            grid=flat.reshape(state.grid.shape),
            agent_pos=cells.write(state.agent_pos, a, new_pos),
            agent_dir=cells.write(state.agent_dir, a, new_dir),
            carrying=cells.write(state.carrying, a, carry_new),
            agent_done=state.agent_done | (cells.onehot(a, A) & finished))
        events = dict(front=front, forward_ok=forward_ok, moved=move, goal=goal, lava=lava,
                      consumed=jnp.where(consume, front, jnp.uint8(0)),
                      picked=jnp.where(pick, front, jnp.uint8(0)),
                      dropped=jnp.where(drop, carry, jnp.uint8(0)),
                      toggled=unlock | flip | open_box, carried_before=carry)
        return state, events

    def _respawn(self, seed, state, a, pos, flat, finished, new_pos, new_dir, carry):
        """Goal or lava: the carried object goes to a random free cell (not the agent's own),
        then the agent respawns at a random free cell with a random direction. Both draws
        share one noise vector: the top two of it over their masks."""
        W = self.width
        noise = rng.noise(seed, 16 + a, (flat.shape[0],)) | 1
        occupied = self.occupancy(state.agent_pos)
        empty = flat[:, 0] == C.EMPTY
        obj_cell = jnp.argmax(jnp.where(empty & ~occupied, noise, 0))
        scatter = finished & (carry[0] != C.UNSEEN)
        flat = jnp.where(scatter, cells.write(flat, obj_cell, carry), flat)
        own = jnp.arange(flat.shape[0]) == pos[1] * W + pos[0]
        free = (flat[:, 0] == C.EMPTY) & (~occupied | own)
        spawn = jnp.argmax(jnp.where(free, noise, 0)).astype(jnp.int32)
        new_pos = jnp.where(finished, jnp.stack([spawn % W, spawn // W]), new_pos)
        new_dir = jnp.where(finished, rng.randint(seed, 2000 + a, (), 4), new_dir)
        carry = jnp.where(finished, jnp.uint8(0), carry)
        return flat, new_pos, new_dir, carry

    # ----- hooks -------------------------------------------------------------------------------
    def _layout(self, seed: jax.Array):
        """(grid, agent_pos, agent_dir) of a fresh random episode."""
        return self.place(seed, np.zeros((0, 3), np.uint8))

    def _init_env(self, seed: jax.Array, state: EnvState) -> Any:
        """The environment's own state, read from a layout (reset and reset_to)."""
        return ()

    def _consumable(self, ftype: jax.Array, fcol: jax.Array) -> jax.Array:
        """Objects an agent steps onto and consumes (StagHunt's stags and plants)."""
        return jnp.bool_(False)

    def _on_act(self, state: EnvState, a: jax.Array, ev: dict, reward: jax.Array,
                counts: dict):
        """The environment's reaction to agent `a`'s action, inside the acting order."""
        return state, reward, counts

    def _end_step(self, seed: jax.Array, state: EnvState, reward: jax.Array, counts: dict):
        """After all agents acted: respawns, rewards, termination."""
        return state, reward, jnp.bool_(False), counts

    def _extra(self, state: EnvState) -> jax.Array:
        return jnp.zeros((self.num_agents, self.extra_dim), jnp.float32)

    # ----- layout helper -------------------------------------------------------------------------
    def place(self, seed: jax.Array, objects: Any, active: Any = None, base: Any = None):
        """Objects (uint8[n, 3] codes) and the agents at distinct random free cells of `base`
        (a walled empty room by default), agents with random directions. Objects whose
        `active` flag is False are left out (variable counts with static shapes)."""
        base = wall_ring(self.height, self.width) if base is None else base
        base = jnp.asarray(base, jnp.uint8)
        objects = jnp.asarray(objects, jnp.uint8).reshape(-1, 3)
        n, A = objects.shape[0], self.num_agents
        free = base[..., 0] == C.EMPTY
        spots = rng.sample_cells(seed, 0, free, n + A)
        flat = base.reshape(-1, 3)
        if n:
            keep = jnp.ones((n,), bool) if active is None else jnp.asarray(active, bool)
            flat = cells.write_many(flat, spots[:n], objects, keep)
        spots = spots[n:]
        agent_pos = jnp.stack([spots % self.width, spots // self.width], -1)
        agent_dir = rng.randint(seed, 1, (A,), 4)
        return flat.reshape(base.shape), agent_pos, agent_dir
