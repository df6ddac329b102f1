"""One rollout primitive: a policy, an env, a key and a length give a trajectory.

    traj = rollout(env, policy, key, num_steps, num_envs)   # traceable: jit or vmap it

`policy(carry, obs, first, key) -> (carry, actions, out)` acts on a batch: `obs` fields
[N, A, ...], `first` bool[N] (the step begins an episode: reset recurrent state there),
`actions` int32[N, A]; `out` is any pytree the caller wants recorded (attention maps, values).
Every trajectory field has leading axes [num_steps, num_envs].

Keys: the envs reset from `split(key, N + 1)[1:]`; each step splits the carried key into the
next one and `k`, steps env n with `split(k, N)[n]` and gives the policy `fold_in(k, N)`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from jaxja_envs.types import Observation

Policy = Callable[[Any, Observation, jax.Array, jax.Array], tuple[Any, jax.Array, Any]]


class Trajectory(NamedTuple):
    obs: Observation  # the observation each step acted on
    first: jax.Array  # bool: the step begins an episode
    alive: jax.Array  # bool: no episode of this env ended before this step
    actions: jax.Array
    reward: jax.Array  # float32[T, N, A]
    done: jax.Array
    info: dict
    out: Any  # what the policy returned beside its actions


class RolloutEnd(NamedTuple):
    obs: Observation  # the observation after the last step
    state: Any
    carry: Any  # the policy's


def random_policy(env: Any) -> Policy:
    """Uniformly random actions; no carry."""
    def policy(carry, obs, first, key):
        n = obs.direction.shape[0]
        actions = jax.random.randint(key, (n, env.num_agents), 0, env.num_actions, jnp.int32)
        return carry, actions, ()
    return policy


def rollout(env: Any, policy: Policy, key: jax.Array, num_steps: int, num_envs: int,
            carry: Any = ()) -> tuple[RolloutEnd, Trajectory]:
    """`num_steps` vectorised steps of `num_envs` fresh episodes of `env` (wrap it in AutoReset
    to keep going after episodes end; without it, steps after the end are recorded with
    alive False). `carry` is the policy's initial state."""
    keys = jax.random.split(key, num_envs + 1)
    obs, state = jax.vmap(env.reset)(keys[1:])
    first = jnp.ones((num_envs,), bool)
    alive = jnp.ones((num_envs,), bool)

    def step(c, _):
        obs, state, carry, first, alive, key = c
        key, k = jax.random.split(key)
        carry, actions, out = policy(carry, obs, first, jax.random.fold_in(k, num_envs))
        actions = jnp.asarray(actions, jnp.int32)
        new_obs, state, reward, done, info = jax.vmap(env.step)(
            jax.random.split(k, num_envs), state, actions)
        record = Trajectory(obs=obs, first=first, alive=alive, actions=actions,
                            reward=reward, done=done, info=info, out=out)
        return (new_obs, state, carry, done, alive & ~done, key), record

    init = (obs, state, carry, first, alive, keys[0])
    (obs, state, carry, *_), traj = jax.lax.scan(step, init, None, length=num_steps)
    return RolloutEnd(obs, state, carry), traj
