"""Decentralised evaluation: each agent takes the argmax of its own policy (greedy, as in the
paper), and, beside it, a sample from it (stochastic, as in training); on request also the
argmax with a uniform action at a small rate (epsilon-greedy, DQN's evaluation protocol), which
tells an argmax that loops or stalls from one that has not learned."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from jaxja.agents import bonus
from jaxja.agents.io import agent_major
from jaxja.agents.policy import AgentsLike
from jaxja.config.compiler import jit
from jaxja.config.train import CLIP_THRESHOLD
from jaxja_envs.rollout import random_policy, rollout


def epsilon_greedy(key: jax.Array, greedy: jax.Array, num_actions: int,
                   epsilon: float | jax.Array) -> jax.Array:
    """The actions `greedy` int [...], each replaced by a uniform one of `num_actions` with
    probability `epsilon`."""
    k_coin, k_uniform = jax.random.split(key)
    uniform = jax.random.randint(k_uniform, greedy.shape, 0, num_actions)
    coin = jax.random.uniform(k_coin, greedy.shape) < epsilon
    return jnp.where(coin, uniform, greedy).astype(jnp.int32)


def greedy_policy(agents: AgentsLike, params: Any, divergence: str = "jsd",
                  aggregation: str = "shared", clip_threshold: float = CLIP_THRESHOLD,
                  greedy: bool | jax.Array = True, epsilon: float | jax.Array = 0.0):
    """A rollout policy of the agents' argmax actions (epsilon-greedy ones with `epsilon` >
    0; sampled ones where `greedy` is False). `greedy` and `epsilon` may be traced (the
    evaluation vmaps its passes over them); it records (r_JA [N], divergence [N]) of the
    attention maps when the agents have attention, and whether the agents' maps peak on one
    cell [N]."""

    def policy(carry, obs, first, key):
        carry, logits, maps = agents.step(params, carry, agent_major(obs), first)
        argmax = epsilon_greedy(key, jnp.argmax(logits, -1), logits.shape[-1], epsilon)
        sampled = jax.random.categorical(key, logits, -1).astype(jnp.int32)
        actions = jnp.where(greedy, argmax, sampled)
        out = ()
        if maps is not None:
            per_env = maps.swapaxes(0, 1)  # [N, A, H, W]
            out = (bonus.ja_bonus(per_env, divergence, aggregation, clip_threshold)[:, 0],
                   bonus.mean_pairwise_divergence(per_env, divergence, clip_threshold),
                   bonus.shared_top_cell(per_env), bonus.map_entropy(per_env).mean(-1))
        return carry, actions.T, out

    return policy


def running_sum(x: jax.Array) -> jax.Array:
    """x [T, ...] summed over T one step after another: float sums in a fixed order, so that
    evaluation metrics do not depend on how XLA would tile a reduction."""
    return jax.lax.scan(lambda acc, xt: (acc + xt, None), jnp.zeros_like(x[0]), x)[0]


# what `greedy_policy` records of the attention maps, per step, in this order
_ATTENTION_MEASURES = ("ja_bonus", "divergence", "shared_top_cell", "attention_entropy")


def make_evaluate(env: Any, agents: AgentsLike, num_episodes: int, divergence: str = "jsd",
                  aggregation: str = "shared", clip_threshold: float = CLIP_THRESHOLD,
                  stochastic: bool = True, epsilon: float = 0.0):
    """evaluate(params, key) -> dict of scalars over `num_episodes` episodes run in parallel.

    `agents` has `.initial_carry(n)` and `.apply` (recurrent: `jaxja.agents.policy.Agents`) or
    `.logits_of(params, obs_a)` (feed-forward: logits [A, N, n]).

    Greedy (argmax) episodes give `eval_return`, `eval_length`, `eval_<event>`, ... as in the
    paper, and with several agents `eval_return_agent<i>`, agent i's share. With
    `stochastic`, the same number of episodes with actions sampled from the policy
    (as in training) gives the same figures under `eval_stoch_...`: a near-uniform recurrent
    policy's argmax can loop (turning on the spot) or deadlock two agents facing each other for
    the whole episode, so greedy figures alone can hide what the policy has learned. With
    `epsilon` > 0, as many epsilon-greedy episodes give them under `eval_eps_...`.

    The passes are one rollout vmapped over them (greedy flag, epsilon, key): traced and
    compiled once, whatever their number.
    """
    # (prefix, greedy, epsilon, key's fold-in); the greedy pass uses `key` itself
    passes = [("eval_", True, 0.0, None)]
    if stochastic:
        passes.append(("eval_stoch_", False, 0.0, 1))
    if epsilon > 0:
        passes.append(("eval_eps_", True, epsilon, 2))

    def evaluate(params: Any, key: jax.Array) -> dict[str, jax.Array]:
        keys = jnp.stack([key if i is None else jax.random.fold_in(key, i)
                          for *_, i in passes])
        greedy = jnp.array([g for _, g, _, _ in passes])
        eps = jnp.array([e for _, _, e, _ in passes], jnp.float32)
        outs = jax.vmap(run, in_axes=(None, 0, 0, 0))(params, keys, greedy, eps)
        return {prefix + k: v[j] for j, (prefix, *_) in enumerate(passes)
                for k, v in outs.items()}

    def run(params: Any, key: jax.Array, greedy: jax.Array,
            eps: jax.Array) -> dict[str, jax.Array]:
        policy = greedy_policy(agents, params, divergence, aggregation, clip_threshold, greedy,
                               eps)
        _, traj = rollout(env, policy, key, env.max_steps, num_episodes,
                          agents.initial_carry(num_episodes))
        alive = traj.alive  # [T, N]: the episode had not ended before the step
        ret = (traj.reward * alive[..., None]).sum(0)  # [N, A]
        length = alive.sum(0)
        steps = jnp.maximum(length.sum(), 1)
        out = {"return": ret.sum(-1).mean(), "length": length.mean()}
        if ret.shape[-1] > 1:  # who earns it (novices beside experts, for one)
            out.update({f"return_agent{i}": ret[:, i].mean() for i in range(ret.shape[-1])})
        if agents.has_attention:
            per_step = jnp.stack([(x * alive).sum(1) for x in traj.out], -1)  # [T, 4]
            total = running_sum(per_step) / steps
            for name, value in zip(_ATTENTION_MEASURES, total, strict=True):
                out[name] = value
        else:
            out.update({name: jnp.float32(jnp.nan) for name in _ATTENTION_MEASURES})
        for name, e in traj.info["events"].items():
            out[name] = (e * alive).sum(0).mean()
        return out

    return evaluate


def random_policy_return(env: Any, key: jax.Array, num_episodes: int = 64) -> jax.Array:
    """Mean episode return (summed over agents) of uniformly random actions: the baseline a
    trained policy must beat."""
    _, traj = rollout(env, random_policy(env), key, env.max_steps, num_episodes)
    return (traj.reward.sum(-1) * traj.alive).sum(0).mean()


def random_return(env: Any, seed: int = 0, num_episodes: int = 64) -> float:
    """`random_policy_return` compiled and run once, from PRNGKey(seed): the dashed line of
    the runs' curves and of the study's figures."""
    return float(jit(random_policy_return, static_argnums=(0, 2))(
        env, jax.random.PRNGKey(seed), num_episodes))
