"""A fixed-shape ring buffer of multi-agent transitions in device memory, as pure functions.

Every agent sees the same full image, so a transition stores the image once (uint8) and each
agent's small scalars (direction, position, extra) beside it; the next observation likewise.
The buffer keeps exactly the last `capacity` transitions written; `sample` draws uniformly,
with replacement, from the slots written so far.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


class StoredObs(NamedTuple):
    """A compact observation of all agents of one env step (leading dims [...])."""

    image: jax.Array  # uint8[..., H, W, 3], shared by all agents
    direction: jax.Array  # uint8[..., A]
    position: jax.Array  # uint8[..., A, 2] (x, y)
    extra: jax.Array  # float32[..., A, k]


class Transition(NamedTuple):
    obs: StoredObs
    actions: jax.Array  # uint8[..., A]
    rewards: jax.Array  # float32[..., A]
    next_obs: StoredObs  # the true next observation (the final one where the episode ended)
    terminated: jax.Array  # bool[...]: no bootstrap (time-outs are not terminations)


class Buffer(NamedTuple):
    data: Transition  # every leaf has a leading [capacity] axis
    ptr: jax.Array  # int32: the slot the next write starts at
    size: jax.Array  # int32: slots written so far, at most capacity


def compress(obs: Any) -> StoredObs:
    """An env observation with fields [..., A, ...] -> StoredObs (the image of agent 0)."""
    return StoredObs(image=jnp.asarray(obs.image[..., 0, :, :, :], jnp.uint8),
                     direction=jnp.asarray(obs.direction, jnp.uint8),
                     position=jnp.asarray(obs.position, jnp.uint8),
                     extra=jnp.asarray(obs.extra, jnp.float32))


def make_transitions(obs: Any, actions: jax.Array, rewards: jax.Array,
                     info: dict) -> Transition:
    """Transitions of a (vectorised) AutoReset step: obs [N, A, ...] before it, actions and
    rewards [N, A]. The next observation is `info["final_obs"]`, the one the step reached (it
    differs from the returned observation only where an episode ended and was reset), so a
    time-out bootstraps from its final observation; `terminated` stops the bootstrap."""
    return Transition(obs=compress(obs), actions=jnp.asarray(actions, jnp.uint8),
                      rewards=jnp.asarray(rewards, jnp.float32),
                      next_obs=compress(info["final_obs"]),
                      terminated=jnp.asarray(info["terminated"], bool))


def init(capacity: int, example: Transition) -> Buffer:
    """An empty buffer of `capacity` slots shaped like `example` (one transition, no batch)."""
    data = jax.tree.map(lambda x: jnp.zeros((capacity,) + x.shape, x.dtype), example)
    return Buffer(data=data, ptr=jnp.int32(0), size=jnp.int32(0))


def capacity(buffer: Buffer) -> int:
    return buffer.data.terminated.shape[0]


def add(buffer: Buffer, batch: Transition) -> Buffer:
    """Write `batch` (leading axis n) after the newest slot, overwriting the oldest ones.
    A batch longer than the buffer leaves only its last `capacity` rows."""
    cap = capacity(buffer)
    n = batch.terminated.shape[0]
    ptr = buffer.ptr
    if n > cap:  # static: only the last `cap` rows can survive
        batch = jax.tree.map(lambda x: x[n - cap:], batch)
        ptr = (ptr + (n - cap)) % cap
    m = min(n, cap)
    idx = (ptr + jnp.arange(m, dtype=jnp.int32)) % cap
    data = jax.tree.map(lambda buf, x: buf.at[idx].set(x.astype(buf.dtype)), buffer.data,
                        batch)
    return Buffer(data=data, ptr=(ptr + m) % cap, size=jnp.minimum(buffer.size + n, cap))


def sample(buffer: Buffer, key: jax.Array, batch_size: int) -> Transition:
    """`batch_size` transitions drawn uniformly with replacement from the written slots
    (slot 0 while the buffer is empty)."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree.map(lambda x: x[idx], buffer.data)
