"""The multi-agent MiniGrid engine: one pure step for any number of agents.

Agents act one after another in a random order drawn every step, each on the positions left by
those before it (the released gym_multigrid's rule), so no two agents ever share a cell and no
two agents swap. Everything here is static-shaped and works under jit and vmap.

Subclasses (the environments) fill in the hooks `_layout`, `_init_env`, `_consumable`,
`_on_act`, `_end_step` and `_extra`.

The per-action rules live in rules.py; the sequential loop over agents is `_step`, where the
whole ordering rule reads at once. Every random draw of a step derives from one uint32 seed,
on a named stream of rng.py.
"""

import dataclasses
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import checkify

from jaxja_envs import cells, layout, rng, rules, spaces
from jaxja_envs import constants as C
from jaxja_envs.rules import Events
from jaxja_envs.types import EnvState, Observation


def check_range(name: str, value: Any, low: float, high: float | None = None) -> None:
    """Raise a ValueError naming the setting and its allowed range."""
    ok = value >= low and (high is None or value <= high)
    if not ok:
        allowed = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name}={value!r} is out of range: allowed {allowed}")


def check_fit(env_name: str, size: int, cells: dict[str, tuple[int, int]]) -> None:
    """Raise a ValueError naming the setting that does not fit the free cells of a size x size
    room with a wall ring, and the largest value of it that would."""
    interior = (size - 2) ** 2
    needed = sum(v * c for v, c in cells.values())
    if needed <= interior:
        return
    name, (value, cost) = max(cells.items(), key=lambda kv: kv[1][0] * kv[1][1])
    largest = value + (interior - needed) // cost
    others = ", ".join(f"{k}={v}" for k, (v, _) in cells.items() if k != name)
    fits = f"at most {name}={largest} fits" if largest >= 0 else f"no {name} fits"
    raise ValueError(f"{env_name}: {name}={value} does not fit the {interior} free cells of a "
                     f"size={size} grid: with {others}, {fits}; use a larger size or smaller "
                     "counts")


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
        check_fit(type(self).__name__, self.size, self.layout_cells())

    def layout_cells(self) -> dict[str, tuple[int, int]]:
        """The settings that take cells of a layout: name -> (value, cells per unit)."""
        return {**{k: (v, 1) for k, v in self.object_counts().items()},
                "num_agents": (self.num_agents, 1)}

    def object_counts(self) -> dict[str, int]:
        """How many cells each object setting fills besides the agents (the fit check)."""
        return {}

    @property
    def height(self) -> int:
        return self.size

    @property
    def width(self) -> int:
        return self.size

    @property
    def num_actions(self) -> int:
        return C.NUM_ACTIONS

    # ----- spaces (jaxja_envs/spaces.py) -------------------------------------------------------
    def observation_space(self) -> spaces.Dict:
        """The observation as reset and step return it: Dict(image, direction, position,
        extra) of Boxes with a leading agent axis."""
        return spaces.observation_space(self)

    def action_space(self) -> spaces.Discrete:
        """The actions step takes: int32[num_agents] in 0..6."""
        return spaces.action_space(self)

    def extra_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32[extra_dim] of obs.extra; envs with extra inputs give theirs."""
        return (np.full(self.extra_dim, -np.inf, np.float32),
                np.full(self.extra_dim, np.inf, np.float32))

    # ----- public API -------------------------------------------------------------------------
    def reset(self, key: jax.Array) -> tuple[Observation, EnvState]:
        layout_key, init_key = jax.random.split(key)
        grid, agent_pos, agent_dir = self._layout(rng.seed_from_key(layout_key))
        return self.reset_to(init_key, grid, agent_pos, agent_dir)

    def reset_to(self, key: jax.Array, grid: jax.Array, agent_pos: jax.Array,
                 agent_dir: jax.Array) -> tuple[Observation, EnvState]:
        """An episode from an explicit layout: grid uint8[H, W, 3] without agents,
        agent_pos int32[A, 2] as (x, y), agent_dir int32[A]."""
        self._check_layout(grid, agent_pos, agent_dir)
        grid = jnp.asarray(grid, jnp.uint8)
        agent_pos = jnp.asarray(agent_pos, jnp.int32)
        agent_dir = jnp.asarray(agent_dir, jnp.int32)
        A = self.num_agents
        state = EnvState(
            grid=grid, agent_pos=agent_pos, agent_dir=agent_dir,
            carrying=jnp.zeros((A, 3), jnp.uint8), step_count=jnp.int32(0),
            agent_done=jnp.zeros((A,), bool), env=None)
        state = state._replace(env=self._init_env(rng.seed_from_key(key), state))
        return self.get_obs(state), state

    def _check_layout(self, grid: Any, agent_pos: Any, agent_dir: Any) -> None:
        """ValueErrors for bad concrete layouts; under jit, checkify errors with `debug`."""
        A, shape = self.num_agents, (self.height, self.width, 3)
        shapes = tuple(np.shape(x) for x in (grid, agent_pos, agent_dir))
        if shapes != (shape, (A, 2), (A,)):
            raise ValueError(f"reset_to expects grid {shape}, agent_pos {(A, 2)} and agent_dir "
                             f"{(A,)}; got {shapes[0]}, {shapes[1]}, {shapes[2]}")
        traced = any(isinstance(x, jax.core.Tracer) for x in (grid, agent_pos, agent_dir))
        if not traced:
            layout.check_layout(grid, agent_pos, agent_dir)
            types = np.asarray(grid)[..., 0]
            if not self.exits and np.isin(types, (C.GOAL, C.LAVA)).any():
                raise ValueError(f"{type(self).__name__} was made with exits=False: its grids "
                                 "cannot hold goal or lava cells; make it with exits=True")
        elif self.debug:
            bad = layout.layout_violations(grid, agent_pos, agent_dir, jnp)
            for name, where in bad.items():
                checkify.check(~where.any(), f"reset_to: the layout breaks the rule: "
                               f"{layout.LAYOUT_RULES[name]}")

    def step(self, key: jax.Array, state: EnvState, actions: jax.Array):
        """One simultaneous step: returns (obs, state, reward float32[A], done, info)."""
        seed = rng.seed_from_key(key)  # one threefry draw seeds the whole step
        order = rng.permutation(seed, rng.AGENT_ORDER, self.num_agents)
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

    # ----- the engine's rules (jaxja_envs/rules.py) ---------------------------------------------
    def occupancy(self, agent_pos: jax.Array, exclude: jax.Array | None = None) -> jax.Array:
        """bool[H * W]: cells holding an agent (optionally not counting agent `exclude`)."""
        return rules.occupancy(agent_pos, self.height * self.width, self.width, exclude)

    def free_cells(self, state: EnvState, occupied: jax.Array | None = None) -> jax.Array:
        """bool[H * W]: empty cells without an agent (where MiniGrid's place_obj may put things).
        Pass `occupied` (from `occupancy`) when the agents have not moved since."""
        occupied = self.occupancy(state.agent_pos) if occupied is None else occupied
        return (state.grid.reshape(-1, 3)[:, 0] == C.EMPTY) & ~occupied

    def put_at_free_cell(self, seed: jax.Array, stream: jax.Array, state: EnvState,
                         obj: jax.Array, when: jax.Array, occupied: jax.Array) -> EnvState:
        """`obj` (uint8[3]) written at a random free cell where `when` (a respawned coin,
        stag or plant); `occupied` from `occupancy`."""
        cell = rng.sample_cell(seed, stream, self.free_cells(state, occupied))
        flat = state.grid.reshape(-1, 3)
        flat = jnp.where(when, cells.write(flat, cell, obj), flat)
        return state._replace(grid=flat.reshape(state.grid.shape))

    def _act(self, state: EnvState, a: jax.Array, action: jax.Array, seed: jax.Array):
        """Agent `a` takes `action` on the current state; returns (state, rules.Events).

        Cells and agents are read and written through cells.py (measured: a gather and a
        scatter beat one-hot selects for single cells under vmap on XLA:CPU).
        """
        front = rules.look_ahead(state, a)
        carry = cells.read(state.carrying, a)
        consumable = self._consumable(front.cell[0].astype(jnp.int32),
                                      front.cell[1].astype(jnp.int32))
        d = rules.decide(action, front, carry, consumable, self.exits)
        flat = cells.write(state.grid.reshape(-1, 3), front.index,
                           rules.front_after(front.cell, carry, d))
        carry_new = rules.carried_after(front.cell, carry, d)
        new_pos = jnp.where(d.move, front.target, front.pos)
        new_dir = rules.turn(front.direction, action)
        if self.exits:
            flat, new_pos, new_dir, carry_new = rules.respawn(
                seed, a, state, flat, front, d.finished, new_pos, new_dir, carry_new)
        state = state._replace(
            grid=flat.reshape(state.grid.shape),
            agent_pos=cells.write(state.agent_pos, a, new_pos),
            agent_dir=cells.write(state.agent_dir, a, new_dir),
            carrying=cells.write(state.carrying, a, carry_new),
            agent_done=state.agent_done | (cells.onehot(a, self.num_agents) & d.finished))
        return state, rules.events(front, d, carry)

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

    def _on_act(self, state: EnvState, a: jax.Array, ev: Events, reward: jax.Array,
                counts: dict):
        """The environment's reaction to agent `a`'s action, inside the acting order."""
        return state, reward, counts

    def _end_step(self, seed: jax.Array, state: EnvState, reward: jax.Array, counts: dict):
        """After all agents acted: respawns, rewards, termination."""
        return state, reward, jnp.bool_(False), counts

    def _extra(self, state: EnvState) -> jax.Array:
        return jnp.zeros((self.num_agents, self.extra_dim), jnp.float32)

    # ----- layout helper ---------------------------------------------------------------------
    def place(self, seed: jax.Array, objects: Any, active: Any = None, base: Any = None):
        """`layout.place` in this env's room (a walled empty room by default)."""
        base = layout.wall_ring(self.height, self.width) if base is None else base
        return layout.place(seed, objects, self.num_agents, base, active)
