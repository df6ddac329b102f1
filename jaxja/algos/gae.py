"""Generalised advantage estimation that tells terminations from truncations."""

import jax
import jax.numpy as jnp


def gae(rewards: jax.Array, values: jax.Array, next_values: jax.Array, terminated: jax.Array,
        done: jax.Array, gamma: float, lam: float) -> tuple[jax.Array, jax.Array]:
    """Advantages and value targets over a rollout, time on the leading axis.

    rewards, values: [T, ...]; next_values[t]: the value of the state after step t (for a
    truncated step, of its final observation, so a time-out bootstraps); terminated[t]: the
    episode ended at t (no bootstrap); done[t]: ended by termination or truncation (the
    advantage recursion stops at episode boundaries either way).
    """
    not_term = 1.0 - terminated.astype(values.dtype)
    not_done = 1.0 - done.astype(values.dtype)
    deltas = rewards + gamma * not_term * next_values - values

    def back(acc, xs):
        delta, cont = xs
        acc = delta + gamma * lam * cont * acc
        return acc, acc

    _, adv = jax.lax.scan(back, jnp.zeros_like(values[0]), (deltas, not_done), reverse=True)
    return adv, adv + values
