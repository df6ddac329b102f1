"""Reads and writes of single cells and single agents, in one place so the formulation can be
chosen by measurement: on XLA:CPU under vmap a gather of one cell costs ~10 ns an env and a
scatter ~70 ns, while a one-hot compare-and-select costs 130-180 ns (bench/ has the figures).
For several cells at once (agents drawn on the image, layouts) a multi-index scatter also won
inside the env's program, though a one-hot select had measured faster alone.
"""

from typing import Any

import jax
import jax.numpy as jnp


def is_any(x: jax.Array, *codes: int) -> jax.Array:
    """x equals one of `codes` (elementwise)."""
    out = x == codes[0]
    for c in codes[1:]:
        out = out | (x == c)
    return out


def matches(code: jax.Array, obj: Any) -> jax.Array:
    """bool[...]: cells `code` [..., >=2] of the type and colour of `obj` (any state)."""
    return (code[..., 0] == obj[0]) & (code[..., 1] == obj[1])


def equals(code: jax.Array, obj: Any) -> jax.Array:
    """bool[...]: cells `code` [..., 3] equal to `obj` in type, colour and state."""
    return jnp.all(code == jnp.asarray(obj, code.dtype), -1)


def onehot(index: jax.Array, n: int) -> jax.Array:
    return jnp.arange(n, dtype=jnp.int32) == index


def read(table: jax.Array, index: jax.Array) -> jax.Array:
    """table[index] along the leading axis (cells [N, 3], agents [A, ...])."""
    return table[index]


def write(table: jax.Array, index: jax.Array, value: jax.Array) -> jax.Array:
    """table.at[index].set(value)."""
    return table.at[index].set(jnp.asarray(value, table.dtype))


def write_many(table: jax.Array, indices: jax.Array, values: jax.Array,
               keep: jax.Array) -> jax.Array:
    """Write values[i] at indices[i] where keep[i] (distinct indices), as one scatter: the
    writes not kept go out of range and are dropped. (The one-hot select this replaced cost
    ~55% of a Meetup step at 4096 envs inside the env's program: bench/README.md.)"""
    target = jnp.where(keep, indices, table.shape[0])
    return table.at[target].set(jnp.asarray(values, table.dtype), mode="drop")


def first_true(mask: jax.Array, n: int) -> jax.Array:
    """Indices of the first n True entries of a bool vector, in order (0 where missing):
    jnp.nonzero(size=n) without its gather."""
    scores = jnp.where(mask, mask.shape[0] - jnp.arange(mask.shape[0]), 0)

    def take(s, _):
        i = jnp.argmax(s).astype(jnp.int32)
        found = jnp.max(s) > 0
        return jnp.where(jnp.arange(s.shape[0]) == i, 0, s), jnp.where(found, i, 0)

    return jax.lax.scan(take, scores, None, length=n)[1]
