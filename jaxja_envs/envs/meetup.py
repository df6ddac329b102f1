"""Meetup: agents choose one of K landmarks together and gather next to it.

Per-agent reward: last step's distance to the selected landmark minus this step's, where the
selected landmark is the one with the least summed Manhattan distance (ties: lowest index),
re-selected every step. When every agent is next to the same landmark (summed distance equals
the number of agents), all get +1 and the episode ends.

`distance_reward` (an option; the default is the original's):

* "previous_target" (default, the original): last step's distance is the one to LAST step's
  selected landmark, so a switch of the selected landmark (mostly caused by the other agents'
  moves) gives a spike of up to the grid's diameter.
* "current_target": last step's distance is measured to THIS step's selected landmark, so every
  agent's distance term is in {-1, 0, +1}: the switches' spikes are gone, the reward still pays
  moving towards the landmark the group is closest to. It is not a potential difference, so a
  cycle can pay: an agent that steps back and forth across a cell where the selection
  switches between two landmarks earns +1 at every step (towards the new target each time),
  forever, without a meeting.
"""

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import cells, rng, rules
from jaxja_envs import constants as C
from jaxja_envs.engine import MultiGridEnv, check_range

LANDMARK = np.array([C.DOOR, C.RED, C.DOOR_LOCKED], np.uint8)
DISTANCE_REWARDS = ("previous_target", "current_target")
_KEEPS_ALL_DISTANCES = ("current_target",)
_FAR = 1 << 20  # distance of a missing landmark (a reset_to layout with fewer than K)


class MeetupState(NamedTuple):
    landmark_pos: jax.Array  # int32[K, 2] (x, y), env order (decides argmin ties)
    landmark_valid: jax.Array  # bool[K]
    past_dist: jax.Array  # int32[A]: last step's distance to the selected landmark
    target: jax.Array  # int32: the selected landmark
    # int32[A, K] last step's distance to every landmark: only with distance_reward
    # "current_target" (None otherwise, so the default state is unchanged)
    past_landmark_dist: jax.Array | None = None


@dataclasses.dataclass(frozen=True)
class Meetup(MultiGridEnv):
    size: int = 12
    num_agents: int = 3
    max_steps: int = 250
    num_landmarks: int = 3
    num_clutter: int = 0
    exits: bool = False
    distance_reward: str = "previous_target"

    event_names = ("meetings",)

    def validate(self) -> None:
        check_range("num_landmarks", self.num_landmarks, 1)
        check_range("num_clutter", self.num_clutter, 0)
        if self.distance_reward not in DISTANCE_REWARDS:
            raise ValueError(f"distance_reward={self.distance_reward!r}: allowed "
                             f"{', '.join(DISTANCE_REWARDS)}")
        super().validate()

    def object_counts(self) -> dict[str, int]:
        return {"num_landmarks": self.num_landmarks, "num_clutter": self.num_clutter}

    def _layout(self, seed):
        objects = np.concatenate([np.tile(LANDMARK, (self.num_landmarks, 1)),
                                  np.tile(C.CLUTTER_CELL, (self.num_clutter, 1))])
        return self.place(seed, objects)

    def _all_distances(self, env: MeetupState, agent_pos: jax.Array) -> jax.Array:
        dist = jnp.abs(agent_pos[:, None, :] - env.landmark_pos[None, :, :]).sum(-1)  # [A, K]
        return jnp.where(env.landmark_valid[None, :], dist, _FAR)

    def _distances(self, env: MeetupState, agent_pos: jax.Array):
        """Every agent's distance to every landmark [A, K], and the selected landmark."""
        dist = self._all_distances(env, agent_pos)
        return dist, jnp.argmin(dist.sum(0)).astype(jnp.int32)

    def _remember(self, env: MeetupState, dist: jax.Array, target: jax.Array) -> MeetupState:
        """Keep this step's distances [A, K] and target for the next step's reward (every
        landmark's distance only for the rewards that need it)."""
        env = env._replace(past_dist=dist[:, target], target=target)
        if self.distance_reward not in _KEEPS_ALL_DISTANCES:
            return env
        return env._replace(past_landmark_dist=dist)

    def _init_env(self, seed, state):
        grid = state.grid
        is_landmark = cells.equals(grid, LANDMARK).reshape(-1)
        idx = cells.first_true(is_landmark, self.num_landmarks)
        valid = jnp.arange(self.num_landmarks) < is_landmark.sum()
        pos = jnp.stack([idx % self.width, idx // self.width], -1).astype(jnp.int32)
        env = MeetupState(pos, valid, jnp.zeros((self.num_agents,), jnp.int32), jnp.int32(0))
        return self._remember(env, *self._distances(env, state.agent_pos))

    def reset(self, key):
        # reset_to reads landmarks in row-major order; a fresh episode shuffles them so that
        # argmin ties go to a random landmark, as with the original's placement order.
        key, perm_key = jax.random.split(key)
        obs, state = super().reset(key)
        env = state.env
        perm = rng.permutation(rng.seed_from_key(perm_key), rng.LANDMARK_ORDER,
                               self.num_landmarks)
        env = env._replace(landmark_pos=env.landmark_pos[perm],
                           landmark_valid=env.landmark_valid[perm])
        env = self._remember(env, *self._distances(env, state.agent_pos))
        return obs, state._replace(env=env)

    def _end_step(self, seed, state, reward, counts):
        env = state.env
        now, target = self._distances(env, state.agent_pos)  # [A, K]
        dist = now[:, target]
        met = dist.sum() == self.num_agents
        if self.distance_reward == "current_target":
            past = env.past_landmark_dist[:, target]  # last step's distance to this target
        else:
            past = env.past_dist  # last step's distance to last step's target (original)
        shaping = (past - dist).astype(jnp.float32)
        reward = reward + shaping + met.astype(jnp.float32)
        counts = rules.add_counts(counts, meetings=met)
        state = state._replace(env=self._remember(env, now, target))
        return state, reward, met, counts
