"""What every learner shares: the `Learner` interface, the optimiser, the chunk of updates.

A learner is `init(key) -> state`, `update(state) -> (state, metrics)` and
`chunk(state) -> (state, metrics)`: `chunk` runs `config.updates_per_chunk` updates (a `scan`
of `update`) and one greedy evaluation. The runner jits and vmaps them over seeds;
`make_train` scans `chunk`. The
method-to-learner table is `jaxja.algos.methods.make_learner`, above ppo and maddpg.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

import jaxja_envs
from jaxja.config import TrainConfig

Metrics = dict[str, jax.Array]

# Per-update metrics that add up (over a chunk's updates, or over the devices of an update
# split by jaxja.algos.env_split) and flags that hold only where they hold on every one; the chunk
# summary turns them into its own (not averaged as they are).
SUMMED_METRICS = ("train_return_sum", "train_episodes")
FLAG_METRICS = ("loss_finite", "reward_finite")
_SUMMED = SUMMED_METRICS + FLAG_METRICS


class Learner(NamedTuple):
    config: TrainConfig
    env: Any  # the unwrapped env (no AutoReset, no EpisodeStats)
    agents: Any  # has initial_carry, act_greedy and has_attention (evaluation's interface)
    init: Callable[[jax.Array], Any]
    update: Callable[..., tuple[Any, Metrics]]  # (state, hp=None): one update
    chunk: Callable[..., tuple[Any, Metrics]]  # (state, hp=None): the updates of a chunk
    evaluate: Callable[[Any, jax.Array], Metrics]
    policy_params: Callable[[Any], Any]  # state -> the parameters greedy evaluation uses


def training_env(env: Any) -> Any:
    """The env as learners step it: auto-resetting, with episode returns in `info`."""
    return jaxja_envs.EpisodeStats(jaxja_envs.AutoReset(env))


def finished_episodes(info: dict[str, Any], done: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(the summed return of the episodes that ended at this step, summed over agents, and
    how many ended) from a `training_env` step's info and done [N]."""
    return (info["episode"]["returns"].sum(-1) * done).sum(), done.sum()


def make_optimizer(lr: float, max_grad_norm: float,
                   eps: float = 1e-8) -> optax.GradientTransformation:
    """Adam after global-norm gradient clipping."""
    return optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(lr, eps=eps))


def summarize_chunk(per_update: Metrics, first_update: jax.Array,
                    nan_mean: Collection[str] = ()) -> Metrics:
    """One value per metric over a chunk's updates ([U] each): the mean (NaN-ignoring for the
    keys in `nan_mean`, metrics some updates do not have), the return per finished training
    episode, and the first update whose loss (or env reward) was not finite (-1: none)."""
    out = {k: jnp.nanmean(v) if k in nan_mean else v.mean()
           for k, v in per_update.items() if k not in _SUMMED}
    out["train_return"] = per_update["train_return_sum"].sum() / jnp.maximum(
        per_update["train_episodes"].sum(), 1)
    out["train_episodes"] = per_update["train_episodes"].sum()
    for flag, name in (("loss_finite", "first_nonfinite_update"),
                       ("reward_finite", "first_nonfinite_reward_update")):
        if flag in per_update:
            bad = ~per_update[flag]
            out[name] = jnp.where(bad.any(), first_update + jnp.argmax(bad), -1)
    return out


def run_chunk(update: Callable[[Any, None], tuple[Any, Metrics]], evaluate: Callable,
              policy_params: Callable[[Any], Any], num_updates: int, state: Any,
              nan_mean: Collection[str] = ()) -> tuple[Any, Metrics]:
    """`num_updates` updates, their summary, then a greedy evaluation with a fresh key.
    `state` has `updates`, `env_steps` and `key` fields."""
    first_update = state.updates
    state, per_update = jax.lax.scan(update, state, None, length=num_updates)
    key, k_eval = jax.random.split(state.key)
    metrics = summarize_chunk(per_update, first_update, nan_mean)
    metrics.update(evaluate(policy_params(state), k_eval))
    metrics["env_steps"] = state.env_steps
    return state._replace(key=key), metrics
