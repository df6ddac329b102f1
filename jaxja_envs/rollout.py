"""One rollout primitive: a policy, an env, a key and a length give a trajectory.

    end, traj = rollout(env, policy, key, num_steps, num_envs)   # traceable: jit or vmap it
    end, kept = rollout_from(env, policy, end, num_steps, keep)   # go on from where it ended

`policy(carry, obs, first, key) -> (carry, actions, out)` acts on a batch: `obs` fields
[N, A, ...], `first` bool[N] (the step begins an episode: reset recurrent state there),
`actions` int32[N, A]; `out` is any pytree the caller wants recorded (attention maps, values).
Every trajectory field has leading axes [num_steps, num_envs].

`rollout_from` continues envs (an AutoReset env for training) from a `RolloutEnd` and stores
`keep(step)` of each step's `Trajectory` record, so that a learner keeps what it trains on
(the image once, its own outputs) and nothing else.

Keys: the envs reset from `split(key, N + 1)[1:]`, the steps start from `split(key, N + 1)[0]`;
each step splits the carried key into (the next one, the policy's, the envs'), and steps env
n with `split(envs' key, N)[n]`.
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
    first: jax.Array  # bool[N]: `obs` begins an episode
    key: jax.Array  # what the next step splits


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
    start = RolloutEnd(obs, state, carry, jnp.ones((num_envs,), bool), keys[0])
    return rollout_from(env, policy, start, num_steps)


def rollout_from(env: Any, policy: Policy, start: RolloutEnd, num_steps: int,
                 keep: Callable[[Trajectory], Any] | None = None) -> tuple[RolloutEnd, Any]:
    """`num_steps` vectorised steps from `start` (the envs' observation, state, first flags,
    the policy's carry, the key); `keep(record)` is what is stored of each step (default: the
    whole record). `alive` counts from `start`."""
    keep = keep or (lambda record: record)
    num_envs = start.first.shape[0]

    def step(c, _):
        (obs, state, carry, first, key), alive = c
        key, k_policy, k_env = jax.random.split(key, 3)
        carry, actions, out = policy(carry, obs, first, k_policy)
        actions = jnp.asarray(actions, jnp.int32)
        new_obs, state, reward, done, info = jax.vmap(env.step)(
            jax.random.split(k_env, num_envs), state, actions)
        record = Trajectory(obs=obs, first=first, alive=alive, actions=actions,
                            reward=reward, done=done, info=info, out=out)
        return (RolloutEnd(new_obs, state, carry, done, key), alive & ~done), keep(record)

    (end, _), kept = jax.lax.scan(step, (start, jnp.ones((num_envs,), bool)), None,
                                  length=num_steps)
    return end, kept
