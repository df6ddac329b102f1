"""Wrappers with the environment's own API: auto-reset and episode statistics."""

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from jaxja_envs.types import EnvState, Observation


class Wrapper:
    """Forwards every attribute (num_agents, height, get_obs, ...) to the wrapped env."""

    def __init__(self, env: Any):
        self.env = env

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    @property
    def unwrapped(self) -> Any:
        return getattr(self.env, "unwrapped", self.env)


def _select(done: jax.Array, a: Any, b: Any) -> Any:  # noqa: D103
    return jax.tree.map(lambda x, y: jnp.where(done, x, y), a, b)


def reset_where_done(env: Any, done: jax.Array, key: jax.Array, state: Any) -> Any:
    """`env.reset(fold_in(key, 1))[1]` where `done`, else `state`.

    Under vmap a per-env `lax.cond` turns into a select that computes a fresh layout for every
    env at every step, which costs more than the step. The batched rule below resets the whole
    batch only on steps where some env is done, and selects per env.
    """

    @jax.custom_batching.custom_vmap
    def pick(done, key, state):
        return jax.lax.cond(done, lambda: env.reset(jax.random.fold_in(key, 1))[1],
                            lambda: state)

    @pick.def_vmap
    def pick_batched(axis_size, in_batched, done, key, state):
        done_b, key_b, state_b = in_batched

        def batch(x, b):
            return x if b else jnp.broadcast_to(x, (axis_size,) + x.shape)

        done = batch(done, done_b)
        key = batch(key, key_b)
        state = jax.tree.map(batch, state, state_b)

        def fresh():
            _, new = jax.vmap(lambda k: env.reset(jax.random.fold_in(k, 1)))(key)
            return jax.tree.map(
                lambda n, o: jnp.where(done.reshape((-1,) + (1,) * (o.ndim - 1)), n, o),
                new, state)

        out = jax.lax.cond(jnp.any(done), fresh, lambda: state)
        return out, jax.tree.map(lambda _: True, out)

    return pick(done, key, state)


class AutoReset(Wrapper):
    """On the terminal step, returns the next episode's first observation and state; the final
    observation is kept in `info["final_obs"]`.

    The observation is built once, from the selected state, and under vmap a layout is drawn
    only on steps where some env of the batch is done (`reset_where_done`).
    """

    def step(self, key: jax.Array, state: EnvState, actions: jax.Array):
        # The reset key is derived inside the reset branch: no key work on ordinary steps.
        final_obs, next_state, reward, done, info = self.env.step(key, state, actions)
        state = reset_where_done(self.env, done, key, next_state)
        obs = self.env.get_obs(state)
        return obs, state, reward, done, {**info, "final_obs": final_obs}


class StatsState(NamedTuple):
    env_state: Any
    returns: jax.Array  # float32[A] of the running episode
    length: jax.Array  # int32
    events: dict  # running sums of the env's event counts
    last_returns: jax.Array  # the last finished episode's
    last_length: jax.Array
    last_events: dict
    episodes: jax.Array  # int32: finished episodes so far


class EpisodeStats(Wrapper):
    """Per-agent return, length and the env's event counts (meetings, stags hunted, coins,
    tasks, ...) of the running and of the last finished episode. Wrap it around AutoReset:
    `EpisodeStats(AutoReset(env))`; `info["episode"]` holds the last finished episode's."""

    def _fresh(self, env_state: Any) -> StatsState:
        zeros = {name: jnp.int32(0) for name in self.event_names}
        r = jnp.zeros((self.num_agents,), jnp.float32)
        return StatsState(env_state, r, jnp.int32(0), zeros, r, jnp.int32(0), zeros,
                          jnp.int32(0))

    def reset(self, key: jax.Array) -> tuple[Observation, StatsState]:
        obs, state = self.env.reset(key)
        return obs, self._fresh(state)

    def reset_to(self, key, grid, agent_pos, agent_dir) -> tuple[Observation, StatsState]:
        obs, state = self.env.reset_to(key, grid, agent_pos, agent_dir)
        return obs, self._fresh(state)

    def get_obs(self, state: StatsState) -> Observation:
        return self.env.get_obs(state.env_state)

    def step(self, key: jax.Array, state: StatsState, actions: jax.Array):
        obs, env_state, reward, done, info = self.env.step(key, state.env_state, actions)
        returns = state.returns + reward
        length = state.length + 1
        events = jax.tree.map(lambda a, b: a + b, state.events, info["events"])
        new = StatsState(
            env_state=env_state,
            returns=jnp.where(done, 0.0, returns),
            length=jnp.where(done, 0, length),
            events=jax.tree.map(lambda e: jnp.where(done, 0, e), events),
            last_returns=jnp.where(done, returns, state.last_returns),
            last_length=jnp.where(done, length, state.last_length),
            last_events=_select(done, events, state.last_events),
            episodes=state.episodes + done)
        episode = {"returns": new.last_returns, "length": new.last_length,
                   "events": new.last_events, "done": done, "finished": new.episodes}
        return obs, new, reward, done, {**info, "episode": episode}
