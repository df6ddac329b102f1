"""StagHunt: eat plants alone (+1) or hunt stags together (+5 to every agent).

Agents step onto stags and plants. A plant gives +1 to the agent. A stag gives +5 to every agent
if another agent is next to the stag (Manhattan distance 1) at that moment of the acting order,
else -penalty to the one who stepped. Consumed objects reappear at random free cells at the end
of the step, and the returned observation shows them. Stags cannot be picked up or toggled.
`stag_moves=True` makes every stag take a random step each env step (the paper's moving stag).
"""

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import cells, rng, rules
from jaxja_envs import constants as C
from jaxja_envs.engine import MultiGridEnv, check_range
from jaxja_envs.rules import direction_vector

STAG = np.array([C.BOX, C.GREEN, 0], np.uint8)
PLANT = np.array([C.BALL, C.YELLOW, 0], np.uint8)


class StagHuntState(NamedTuple):
    pending: jax.Array  # uint8[A, 3]: what each agent consumed this step, to respawn


@dataclasses.dataclass(frozen=True)
class StagHunt(MultiGridEnv):
    size: int = 8
    num_agents: int = 2
    max_steps: int = 250
    num_stags: int = 2
    num_plants: int = 3
    num_clutter: int = 0
    exits: bool = False
    penalty: float = 1.0
    stag_moves: bool = False

    event_names = ("plants", "stags_hunted", "stags_alone")

    def validate(self) -> None:
        check_range("num_stags", self.num_stags, 0)
        check_range("num_plants", self.num_plants, 0)
        check_range("num_clutter", self.num_clutter, 0)
        check_range("penalty", self.penalty, 0.0)
        super().validate()

    def object_counts(self) -> dict[str, int]:
        return {"num_stags": self.num_stags, "num_plants": self.num_plants,
                "num_clutter": self.num_clutter}

    def _layout(self, seed):
        objects = np.concatenate([np.tile(STAG, (self.num_stags, 1)),
                                  np.tile(PLANT, (self.num_plants, 1)),
                                  np.tile(C.CLUTTER_CELL, (self.num_clutter, 1))]).reshape(-1, 3)
        return self.place(seed, objects)

    def _init_env(self, seed, state):
        return StagHuntState(pending=jnp.zeros((self.num_agents, 3), jnp.uint8))

    def _consumable(self, ftype, fcol):
        code = jnp.stack([ftype, fcol])
        return cells.matches(code, STAG) | cells.matches(code, PLANT)

    def _on_act(self, state, a, ev, reward, counts):
        eaten = ev.consumed
        plant, stag = cells.matches(eaten, PLANT), cells.matches(eaten, STAG)
        here = cells.read(state.agent_pos, a)  # the stag's cell: the agent has just stepped onto it
        near = jnp.abs(state.agent_pos - here).sum(-1) == 1
        mine = cells.onehot(a, self.num_agents)
        partner = jnp.any(near & ~mine)
        hunted, alone = stag & partner, stag & ~partner
        reward = reward + 5.0 * hunted
        reward = reward + mine * (plant - self.penalty * alone)
        counts = rules.add_counts(counts, plants=plant, stags_hunted=hunted, stags_alone=alone)
        env = StagHuntState(pending=cells.write(state.env.pending, a, eaten))
        return state._replace(env=env), reward, counts

    def _end_step(self, seed, state, reward, counts):
        def respawn(st, i):
            obj = cells.read(st.env.pending, i)
            return self.put_at_free_cell(seed, rng.OBJECT_RESPAWN + i, st, obj,
                                         obj[0] != C.UNSEEN, occupied), None

        occupied = self.occupancy(state.agent_pos)  # agents do not move from here on
        state, _ = jax.lax.scan(respawn, state, jnp.arange(self.num_agents))
        state = state._replace(env=StagHuntState(jnp.zeros_like(state.env.pending)))
        if self.stag_moves and self.num_stags > 0:
            state = self._move_stags(seed, state, occupied)
        return state, reward, jnp.bool_(False), counts

    def _move_stags(self, seed, state, occupied):
        """Each stag, in grid order, steps to a random neighbour if it is free."""
        W = self.width
        is_stag = cells.matches(state.grid.reshape(-1, 3), STAG)
        idx = jnp.where(jnp.arange(self.num_stags) < is_stag.sum(),
                        cells.first_true(is_stag, self.num_stags), -1)
        dirs = rng.randint(seed, rng.STAG_MOVES, (self.num_stags,), 4)

        def move(st, k):
            cell = cells.read(idx, k)
            pos = jnp.stack([cell % W, cell // W])
            to = pos + direction_vector(cells.read(dirs, k))
            to_idx = to[1] * W + to[0]
            go = (cell >= 0) & cells.read(self.free_cells(st, occupied), to_idx)
            flat = st.grid.reshape(-1, 3)
            moved = cells.write(cells.write(flat, cell, C.EMPTY_CELL), to_idx, STAG)
            flat = jnp.where(go, moved, flat)
            return st._replace(grid=flat.reshape(st.grid.shape)), None

        state, _ = jax.lax.scan(move, state, jnp.arange(self.num_stags))
        return state
