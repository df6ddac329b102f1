"""Greedy decentralised evaluation: each agent takes the argmax of its own policy."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from jaxja import bonus
from jaxja.agents_io import agent_major
from jaxja_envs.rollout import random_policy, rollout


def greedy_policy(agents: Any, params: Any, divergence: str = "jsd",
                  aggregation: str = "shared", clip_threshold: float = 0.1):
    """A rollout policy of the agents' argmax actions; it records (r_JA [N], divergence [N]) of
    the attention maps when the agents have attention, else nothing."""

    def policy(carry, obs, first, key):
        carry, actions, maps = agents.act_greedy(params, carry, agent_major(obs), first)
        out = ()
        if maps is not None:
            per_env = maps.swapaxes(0, 1)  # [N, A, H, W]
            out = (bonus.ja_bonus(per_env, divergence, aggregation, clip_threshold)[:, 0],
                   bonus.mean_pairwise_divergence(per_env, divergence, clip_threshold))
        return carry, actions.T, out

    return policy


def running_sum(x: jax.Array) -> jax.Array:
    """x [T, ...] summed over T one step after another: float sums in a fixed order, so that
    evaluation metrics do not depend on how XLA would tile a reduction."""
    return jax.lax.scan(lambda acc, xt: (acc + xt, None), jnp.zeros_like(x[0]), x)[0]


def make_evaluate(env: Any, agents: Any, num_episodes: int, divergence: str = "jsd",
                  aggregation: str = "shared", clip_threshold: float = 0.1):
    """evaluate(params, key) -> dict of scalars over `num_episodes` episodes run in parallel.

    `agents` has `.initial_carry(n)` and `.act_greedy(params, carry, obs_a, starts)` returning
    (carry, actions [A, N], maps [A, N, H, W] or None).
    """

    def evaluate(params: Any, key: jax.Array) -> dict[str, jax.Array]:
        policy = greedy_policy(agents, params, divergence, aggregation, clip_threshold)
        _, traj = rollout(env, policy, key, env.max_steps, num_episodes,
                          agents.initial_carry(num_episodes))
        alive = traj.alive  # [T, N]: the episode had not ended before the step
        ret = (traj.reward * alive[..., None]).sum(0)  # [N, A]
        length = alive.sum(0)
        steps = jnp.maximum(length.sum(), 1)
        out = {"eval_return": ret.sum(-1).mean(), "eval_length": length.mean()}
        if agents.has_attention:
            r_ja, div = traj.out
            per_step = jnp.stack([(r_ja * alive).sum(1), (div * alive).sum(1)], -1)  # [T, 2]
            total = running_sum(per_step)
            out["eval_ja_bonus"], out["eval_divergence"] = total[0] / steps, total[1] / steps
        else:
            out["eval_ja_bonus"] = out["eval_divergence"] = jnp.float32(jnp.nan)
        for name, e in traj.info["events"].items():
            out[f"eval_{name}"] = (e * alive).sum(0).mean()
        return out

    return evaluate


def random_policy_return(env: Any, key: jax.Array, num_episodes: int = 64) -> jax.Array:
    """Mean episode return (summed over agents) of uniformly random actions: the baseline a
    trained policy must beat."""
    _, traj = rollout(env, random_policy(env), key, env.max_steps, num_episodes)
    return (traj.reward.sum(-1) * traj.alive).sum(0).mean()
