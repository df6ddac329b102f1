"""Greedy decentralised evaluation: each agent takes the argmax of its own policy."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from jaxja import bonus
from jaxja.agents_io import agent_major


def make_evaluate(env: Any, agents: Any, num_episodes: int, divergence: str = "jsd",
                  aggregation: str = "shared", clip_threshold: float = 0.1):
    """evaluate(params, key) -> dict of scalars over `num_episodes` episodes run in parallel.

    `agents` has `.initial_carry(n)` and `.act_greedy(params, carry, obs_a, starts)` returning
    (carry, actions [A, N], maps [A, N, H, W] or None).
    """
    A = env.num_agents

    def evaluate(params: Any, key: jax.Array) -> dict[str, jax.Array]:
        keys = jax.random.split(key, num_episodes + 1)
        obs, state = jax.vmap(env.reset)(keys[1:])
        carry = agents.initial_carry(num_episodes)
        zeros = {name: jnp.zeros((num_episodes,), jnp.int32) for name in env.event_names}
        init = (state, obs, carry, jnp.ones((num_episodes,), bool),
                jnp.ones((num_episodes,), bool), jnp.zeros((num_episodes, A)),
                jnp.zeros((num_episodes,), jnp.int32), zeros, jnp.zeros(2), keys[0])

        def step(c, _):
            state, obs, carry, alive, starts, ret, length, events, ja, key = c
            key, k = jax.random.split(key)
            carry, actions, maps = agents.act_greedy(params, carry, agent_major(obs), starts)
            if maps is not None:
                per_env = maps.swapaxes(0, 1)  # [N, A, H, W]
                r_ja = bonus.ja_bonus(per_env, divergence, aggregation, clip_threshold)[:, 0]
                div = bonus.mean_pairwise_divergence(per_env, divergence, clip_threshold)
                ja = ja + jnp.stack([(r_ja * alive).sum(), (div * alive).sum()])
            obs, state, reward, done, info = jax.vmap(env.step)(
                jax.random.split(k, num_episodes), state, actions.T)
            ret = ret + reward * alive[:, None]
            length = length + alive
            events = jax.tree.map(lambda e, x: e + x * alive, events, info["events"])
            return (state, obs, carry, alive & ~done, jnp.zeros_like(starts), ret, length,
                    events, ja, key), None

        c, _ = jax.lax.scan(step, init, None, length=env.max_steps)
        _, _, _, _, _, ret, length, events, ja, _ = c
        steps = jnp.maximum(length.sum(), 1)
        out = {"eval_return": ret.sum(-1).mean(), "eval_length": length.mean(),
               "eval_ja_bonus": ja[0] / steps, "eval_divergence": ja[1] / steps}
        if not agents.has_attention:
            out["eval_ja_bonus"] = out["eval_divergence"] = jnp.float32(jnp.nan)
        for name, e in events.items():
            out[f"eval_{name}"] = e.mean()
        return out

    return evaluate



def random_policy_return(env: Any, key: jax.Array, num_episodes: int = 64) -> jax.Array:
    """Mean episode return (summed over agents) of uniformly random actions: the baseline a
    trained policy must beat."""
    keys = jax.random.split(key, num_episodes + 1)
    _, state = jax.vmap(env.reset)(keys[1:])

    def step(c, k):
        state, alive, ret = c
        ka, ks = jax.random.split(k)
        actions = jax.random.randint(ka, (num_episodes, env.num_agents), 0, env.num_actions)
        _, state, reward, done, _ = jax.vmap(env.step)(jax.random.split(ks, num_episodes),
                                                        state, actions)
        return (state, alive & ~done, ret + reward.sum(-1) * alive), None

    init = (state, jnp.ones((num_episodes,), bool), jnp.zeros((num_episodes,)))
    (_, _, ret), _ = jax.lax.scan(step, init, jax.random.split(keys[0], env.max_steps))
    return ret.mean()
