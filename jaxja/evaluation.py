"""Decentralised evaluation: each agent takes the argmax of its own policy (greedy, as in the
paper), and, beside it, a sample from it (stochastic, as in training)."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from jaxja import bonus
from jaxja.agents_io import add_time, agent_major
from jaxja.nets.agents import scalar_inputs


def _sampled_actions(agents: Any, params: Any, carry: Any, obs_a: Any, starts: jax.Array,
                     key: jax.Array):
    """One step of the stochastic policy (the one that acts in training): (carry, actions
    int32[A, N], maps [A, N, H, W] or None). Recurrent agents (`jaxja.policy.Agents`) and
    MADDPG's feed-forward actors (the Gumbel-max sample of training is a categorical sample)."""
    if hasattr(agents, "apply"):
        carry, logits, _, maps = agents.apply(params, carry, add_time(obs_a), starts[None])
        logits, maps = logits[:, 0], None if maps is None else maps[:, 0]
    else:
        logits, maps = agents.logits(params, obs_a.image[0], scalar_inputs(obs_a)), None
    return carry, jax.random.categorical(key, logits, -1).astype(jnp.int32), maps


def make_evaluate(env: Any, agents: Any, num_episodes: int, divergence: str = "jsd",
                  aggregation: str = "shared", clip_threshold: float = 0.1,
                  stochastic: bool = True):
    """evaluate(params, key) -> dict of scalars over `num_episodes` episodes run in parallel.

    `agents` has `.initial_carry(n)` and `.act_greedy(params, carry, obs_a, starts)` returning
    (carry, actions [A, N], maps [A, N, H, W] or None).

    Greedy (argmax) episodes give `eval_return`, `eval_length`, `eval_<event>`, ... as in the
    paper. With `stochastic`, the same number of episodes with actions sampled from the policy
    (as in training) gives the same figures under `eval_stoch_...`: a near-uniform recurrent
    policy's argmax can loop (turning on the spot) or deadlock two agents facing each other for
    the whole episode, so greedy figures alone can hide what the policy has learned.
    """
    A = env.num_agents

    def run(params: Any, key: jax.Array, greedy: bool, prefix: str) -> dict[str, jax.Array]:
        keys = jax.random.split(key, num_episodes + 1)
        obs, state = jax.vmap(env.reset)(keys[1:])
        carry = agents.initial_carry(num_episodes)
        zeros = {name: jnp.zeros((num_episodes,), jnp.int32) for name in env.event_names}
        init = (state, obs, carry, jnp.ones((num_episodes,), bool),
                jnp.ones((num_episodes,), bool), jnp.zeros((num_episodes, A)),
                jnp.zeros((num_episodes,), jnp.int32), zeros, jnp.zeros(2), keys[0])

        def step(c, _):
            state, obs, carry, alive, starts, ret, length, events, ja, key = c
            if greedy:
                key, k = jax.random.split(key)
                carry, actions, maps = agents.act_greedy(params, carry, agent_major(obs),
                                                         starts)
            else:
                key, k, k_act = jax.random.split(key, 3)
                carry, actions, maps = _sampled_actions(agents, params, carry,
                                                        agent_major(obs), starts, k_act)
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
        out = {"return": ret.sum(-1).mean(), "length": length.mean(),
               "ja_bonus": ja[0] / steps, "divergence": ja[1] / steps}
        if not agents.has_attention:
            out["ja_bonus"] = out["divergence"] = jnp.float32(jnp.nan)
        for name, e in events.items():
            out[name] = e.mean()
        return {prefix + k: v for k, v in out.items()}

    def evaluate(params: Any, key: jax.Array) -> dict[str, jax.Array]:
        # The greedy pass uses `key` exactly as before the stochastic pass existed.
        out = run(params, key, True, "eval_")
        if stochastic:
            out.update(run(params, jax.random.fold_in(key, 1), False, "eval_stoch_"))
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
