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
    # bool[...]: the episode ended here (terminated or timed out); stored only for n-step
    # returns (None otherwise, so one-step buffers and their checkpoints stay as they were)
    done: jax.Array | None = None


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


def make_transitions(obs: Any, actions: jax.Array, rewards: jax.Array, info: dict,
                     done: jax.Array | None = None) -> Transition:
    """Transitions of a (vectorised) AutoReset step: obs [N, A, ...] before it, actions and
    rewards [N, A]. The next observation is `info["final_obs"]`, the one the step reached (it
    differs from the returned observation only where an episode ended and was reset), so a
    time-out bootstraps from its final observation; `terminated` stops the bootstrap. `done`
    [N] (the step ended the episode) is kept for n-step returns."""
    return Transition(obs=compress(obs), actions=jnp.asarray(actions, jnp.uint8),
                      rewards=jnp.asarray(rewards, jnp.float32),
                      next_obs=compress(info["final_obs"]),
                      terminated=jnp.asarray(info["terminated"], bool),
                      done=None if done is None else jnp.asarray(done, bool))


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


def sample_n_step(buffer: Buffer, key: jax.Array, batch_size: int, n: int, stride: int,
                  gamma: float) -> tuple[Transition, jax.Array]:
    """`batch_size` n-step transitions and their discounts [B], drawn uniformly from the
    written slots whose next n - 1 steps are written too.

    The writes are time-major rows of `stride` envs, so slot j + k * stride (mod capacity) is
    the same env k steps later. A transition's rewards become sum_k gamma^k r_k over the
    window, cut after the step that ends the episode; its next observation and `terminated`
    are that last step's, and the discount is gamma^(steps summed): so the target
    y = rewards + discount * (1 - terminated) * Q'(next_obs) is the uncorrected n-step return
    of the replay's own actions. With n = 1 this is `sample` (discount gamma)."""
    if n == 1:
        return sample(buffer, key, batch_size), jnp.full((batch_size,), gamma, jnp.float32)
    cap, span = capacity(buffer), (n - 1) * stride
    # age 0 is the newest slot; a window starting at age a ends at age a - span >= 0
    age = jax.random.randint(key, (batch_size,), span, jnp.maximum(buffer.size, span + 1))
    start = (buffer.ptr - 1 - age) % cap
    window = (start[:, None] + stride * jnp.arange(n)) % cap  # [B, n]
    done = buffer.data.done[window]
    # alive[:, k]: no episode ended before step k of the window
    alive = jnp.cumprod(jnp.concatenate(
        [jnp.ones_like(done[:, :1]), ~done[:, :-1]], axis=1), axis=1).astype(jnp.float32)
    rewards = buffer.data.rewards[window]  # [B, n, A]
    disc = gamma ** jnp.arange(n, dtype=jnp.float32)
    returns = (rewards * (alive * disc)[..., None]).sum(1)
    steps = alive.sum(1).astype(jnp.int32)  # the window's steps up to the first end
    last = jnp.take_along_axis(window, (steps - 1)[:, None], axis=1)[:, 0]
    data = buffer.data
    batch = Transition(obs=jax.tree.map(lambda x: x[start], data.obs),
                       actions=data.actions[start], rewards=returns,
                       next_obs=jax.tree.map(lambda x: x[last], data.next_obs),
                       terminated=data.terminated[last], done=data.done[last])
    return batch, gamma ** steps.astype(jnp.float32)
