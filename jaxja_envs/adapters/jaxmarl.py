"""JaxMARL: jaxja's environments behind JaxMARL's `MultiAgentEnv` interface, pure and jittable.

    env = jaxja_envs.jaxmarl_env("StagHunt")             # obs="flat" (default) or "dict"
    obs, state = env.reset(key)                           # {"agent_0": float32[D], ...}
    actions = {a: env.action_space(a).sample(k) for a in env.agents}
    obs, state, rewards, dones, infos = env.step(key, state, actions)
    dones["__all__"]                                      # the episode ended (all agents)

As in JaxMARL, `step` resets on the terminal step (`dones["__all__"]`): it returns the next
episode's first observation and state with the terminal step's rewards and dones, and
`step(key, state, actions, reset_state=s)` resets to `s` instead. `step_env` is the step
without reset. Observations: `obs="flat"` gives each agent one float32 vector (the image codes
row-major, then direction, position (x, y) and extra), `obs="dict"` the agent's part of jaxja's
Observation as a dict (image, direction, position, extra). Infos hold
`terminated`, `truncated` and the step's event counts as arrays [num_agents] (JaxMARL's
baselines reshape every info leaf to one value per actor).

With jaxmarl installed the class is a `jaxmarl.environments.MultiAgentEnv` and its spaces are
JaxMARL's; without it the same interface stands on jaxja's own spaces (`jaxja_envs.spaces`).
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import registry, spaces
from jaxja_envs.engine import MultiGridEnv
from jaxja_envs.types import Observation
from jaxja_envs.wrappers import reset_where_done

try:  # JaxMARL's own base class and spaces, when it is installed
    from jaxmarl.environments import spaces as _jm_spaces
    from jaxmarl.environments.multi_agent_env import MultiAgentEnv as _Base

    HAVE_JAXMARL = True
except ImportError:  # the same interface on jaxja's spaces
    _jm_spaces = None
    _Base = object
    HAVE_JAXMARL = False

OBS_MODES = ("flat", "dict")


def _convert(space: spaces.Space) -> Any:
    """A jaxja space as JaxMARL's (same bounds, shape and dtype), or itself without jaxmarl."""
    if _jm_spaces is None:
        return space
    if isinstance(space, spaces.Box):
        return _jm_spaces.Box(space.low.astype(space.dtype), space.high.astype(space.dtype),
                              space.shape, space.dtype)
    if isinstance(space, spaces.Discrete):
        return _jm_spaces.Discrete(space.n, space.dtype)
    if isinstance(space, spaces.Dict):
        return _jm_spaces.Dict({k: _convert(s) for k, s in space.spaces.items()})
    raise TypeError(f"no JaxMARL space for {space!r}")


class JaxMARLEnv(_Base):
    """A jaxja environment with JaxMARL's MultiAgentEnv API (see the module's docstring)."""

    def __init__(self, env: Any, obs: str = "flat"):
        if obs not in OBS_MODES:
            raise ValueError(f"obs={obs!r}: allowed {', '.join(OBS_MODES)}")
        if HAVE_JAXMARL:
            super().__init__(num_agents=env.num_agents)
        self.env, self.obs_mode = env, obs
        self.num_agents = env.num_agents
        self.agents = [f"agent_{i}" for i in range(env.num_agents)]
        self.max_steps = env.max_steps
        unwrapped = getattr(env, "unwrapped", env)
        self._shared_image = (isinstance(unwrapped, MultiGridEnv)
                              and type(unwrapped).get_obs is MultiGridEnv.get_obs)
        agent_space = env.observation_space().agent_space()
        if obs == "flat":
            parts = [agent_space[k] for k in Observation._fields]
            low = np.concatenate([p.low.reshape(-1) for p in parts]).astype(np.float32)
            high = np.concatenate([p.high.reshape(-1) for p in parts]).astype(np.float32)
            agent_space = spaces.Box(low, high, low.shape, jnp.float32)
        self.jaxja_observation_space = agent_space
        self.observation_spaces = {a: _convert(agent_space) for a in self.agents}
        self.action_spaces = {a: _convert(spaces.Discrete(env.num_actions))
                              for a in self.agents}

    @classmethod
    def from_name(cls, name: str, obs: str = "flat", **overrides: Any) -> JaxMARLEnv:
        return cls(registry.make(name, **overrides), obs=obs)

    # ----- spaces and metadata ---------------------------------------------------------------
    def observation_space(self, agent: str) -> Any:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> Any:
        return self.action_spaces[agent]

    @property
    def name(self) -> str:
        return f"jaxja-{type(self.env).__name__}"

    @property
    def agent_classes(self) -> dict[str, list[str]]:
        return {"agent": list(self.agents)}

    # ----- observations, actions ----------------------------------------------------------------
    def _per_agent(self, obs: Observation) -> dict[str, Any]:
        if self.obs_mode == "dict":
            fields = obs._asdict()
            return {a: {k: v[i] for k, v in fields.items()} for i, a in enumerate(self.agents)}
        scalars = jnp.concatenate([obs.direction[:, None].astype(jnp.float32),
                                   obs.position.astype(jnp.float32), obs.extra], axis=-1)
        if self._shared_image:  # the engine's full image, the same for every agent:
            image = obs.image[0].reshape(-1).astype(jnp.float32)  # converted once (2x faster)
            return {a: jnp.concatenate([image, scalars[i]]) for i, a in enumerate(self.agents)}
        images = obs.image.reshape(self.num_agents, -1).astype(jnp.float32)
        return {a: jnp.concatenate([images[i], scalars[i]]) for i, a in enumerate(self.agents)}

    def get_obs(self, state: Any) -> dict[str, Any]:
        return self._per_agent(self.env.get_obs(state))

    def get_avail_actions(self, state: Any) -> dict[str, jax.Array]:
        """Every action is always available (unavailable ones are no-ops in MiniGrid)."""
        return {a: jnp.ones((self.env.num_actions,), bool) for a in self.agents}

    def _joint(self, actions: dict[str, Any]) -> jax.Array:
        return jnp.stack([jnp.asarray(actions[a]).reshape(()) for a in self.agents]
                         ).astype(jnp.int32)

    # ----- the API -------------------------------------------------------------------------------
    @functools.partial(jax.jit, static_argnums=(0,))
    def reset(self, key: jax.Array) -> tuple[dict[str, Any], Any]:
        obs, state = self.env.reset(key)
        return self._per_agent(obs), state

    def step_env(self, key: jax.Array, state: Any, actions: dict[str, Any]):
        """One step without reset: (obs, state, rewards, dones, infos)."""
        obs, state, reward, done, info = self.env.step(key, state, self._joint(actions))
        A = self.num_agents
        rewards = {a: reward[i] for i, a in enumerate(self.agents)}
        dones = {**{a: done for a in self.agents}, "__all__": done}
        infos = {"terminated": jnp.full((A,), info["terminated"]),
                 "truncated": jnp.full((A,), info["truncated"]),
                 "events": {k: jnp.full((A,), v) for k, v in info.get("events", {}).items()}}
        return self._per_agent(obs), state, rewards, dones, infos

    @functools.partial(jax.jit, static_argnums=(0,))
    def step(self, key: jax.Array, state: Any, actions: dict[str, Any],
             reset_state: Any = None):
        """JaxMARL's step: on `dones["__all__"]` the returned obs and state are the next
        episode's (a fresh `reset`, or `reset_state`), rewards and dones the terminal step's."""
        key, key_reset = jax.random.split(key)
        _, state_st, rewards, dones, infos = self.step_env(key, state, actions)
        done = dones["__all__"]
        if reset_state is None:
            # A fresh layout only where (under vmap: only on steps where some env) is done.
            states = reset_where_done(self.env, done, key_reset, state_st)
        else:
            states = jax.tree.map(lambda r, s: jax.lax.select(done, r, s), reset_state,
                                  state_st)
        return self.get_obs(states), states, rewards, dones, infos
