"""Empty: a walled room with a goal, the engine's rules only (custom layouts, engine tests)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import cells, rules
from jaxja_envs import constants as C
from jaxja_envs.engine import MultiGridEnv
from jaxja_envs.layout import wall_ring


@dataclasses.dataclass(frozen=True)
class Empty(MultiGridEnv):
    """A goal in the bottom-right corner gives MiniGrid's reward 1 - 0.9 t / max_steps.

    Entering a goal or lava respawns the agent (gym_multigrid); with `competitive` (the default
    for one agent, as in the original) the episode ends as soon as an agent enters one.
    """

    size: int = 8
    num_agents: int = 1
    max_steps: int = 100
    goal: bool = True
    competitive: bool | None = None

    event_names = ("goals_reached",)

    def object_counts(self) -> dict[str, int]:
        return {"goal": int(self.goal)}

    @property
    def is_competitive(self) -> bool:
        return self.num_agents == 1 if self.competitive is None else self.competitive

    def _layout(self, seed):
        base = wall_ring(self.height, self.width)
        if self.goal:
            base[self.height - 2, self.width - 2] = (C.GOAL, C.GREEN, 0)
        return self.place(seed, np.zeros((0, 3), np.uint8), base=base)

    def _on_act(self, state, a, ev, reward, counts):
        bonus = 1.0 - 0.9 * state.step_count.astype(jnp.float32) / self.max_steps
        reward = reward + cells.onehot(a, self.num_agents) * jnp.where(ev.goal, bonus, 0.0)
        counts = rules.add_counts(counts, goals_reached=ev.goal)
        return state, reward, counts

    def _end_step(self, seed, state, reward, counts):
        ended = jnp.bool_(False)
        if self.is_competitive:
            ended = jnp.any(state.agent_done)
        return state, reward, jax.numpy.asarray(ended), counts
