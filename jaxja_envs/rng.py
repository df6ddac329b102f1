"""Cheap counter-based noise for layouts and respawns.

One threefry draw per env step seeds everything; cells, agents and slots then get their noise
from a 32-bit integer hash of (seed, stream, index). Drawing a threefry number per cell, for
every env at every step (what an auto-reset under vmap does), costs more than the step itself.
"""

import jax
import jax.numpy as jnp
import numpy as np

_GOLDEN = np.uint32(0x9E3779B9)  # numpy: importing must not start JAX (jax.distributed)

# Stream numbers: every draw of a step or a layout, in one place. Draws from one seed with
# distinct streams are independent; "+ agent" streams take the agent's index (at most 16).
AGENT_ORDER = 0  # a step: the acting order
LAYOUT_CELLS = 0  # a layout (its own seed): the cells of objects and agents
AGENT_DIRECTIONS = 1  # a layout: the agents' directions
LANDMARK_ORDER = 0  # Meetup's reset (its own seed): the order of the landmarks
RESPAWN_CELL = 16  # + agent, a step: where an agent that entered a goal or lava reappears
RESPAWN_DIRECTION = 2000  # + agent, a step: its new direction
PALETTE = 1001  # ColorGather layout: which colours
COLOR_COUNT = 1002  # ColorGather layout: how many colours (RandomColors)
COINS_PER_COLOR = 1003  # ColorGather layout: coins of each colour (RandomCoins)
COIN_COLORS = 1004  # ColorGather layout: each coin's colour (random_colors)
OBJECT_RESPAWN = 1100  # + agent, a step: where what the agent consumed reappears
STAG_MOVES = 1200  # StagHunt, a step: each stag's random step


def mix32(x: jax.Array) -> jax.Array:
    """MurmurHash3's 32-bit finaliser: a bijection on uint32 with good avalanche."""
    x = x ^ (x >> 16)
    x = x * jnp.uint32(0x85EBCA6B)
    x = x ^ (x >> 13)
    x = x * jnp.uint32(0xC2B2AE35)
    return x ^ (x >> 16)


def seed_from_key(key: jax.Array) -> jax.Array:
    """A uint32 seed drawn from a JAX key (the only threefry call of a step)."""
    return jax.random.bits(key, (), jnp.uint32)


def noise(seed: jax.Array, stream: int | jax.Array, shape: tuple[int, ...]) -> jax.Array:
    """uint32 noise of `shape`, a deterministic function of (seed, stream, position)."""
    n = 1
    for s in shape:
        n *= s
    idx = jnp.arange(n, dtype=jnp.uint32).reshape(shape)
    base = mix32(seed.astype(jnp.uint32) ^ mix32(jnp.asarray(stream, jnp.uint32) * _GOLDEN + 1))
    return mix32(base + idx * _GOLDEN)


def sample_cell(seed: jax.Array, stream: int | jax.Array, free: jax.Array) -> jax.Array:
    """Flat index of a uniformly drawn True cell of `free` (bool[H, W]); 0 if there is none."""
    scores = jnp.where(free.reshape(-1), noise(seed, stream, (free.size,)) | 1, 0)
    return jnp.argmax(scores).astype(jnp.int32)


def sample_cells(seed: jax.Array, stream: int, free: jax.Array, n: int) -> jax.Array:
    """Flat indices of `n` distinct cells drawn uniformly from `free` (bool[H, W]).

    Repeated masked argmax over one draw of noise: cheaper than top_k or a sort on XLA:CPU.
    """
    scores = jnp.where(free.reshape(-1), noise(seed, stream, (free.size,)) | 1, 0)

    def take(s, _):
        i = jnp.argmax(s).astype(jnp.int32)
        return jnp.where(jnp.arange(s.shape[0]) == i, 0, s), i

    return jax.lax.scan(take, scores, None, length=n)[1]


def randint(seed: jax.Array, stream: int | jax.Array, shape: tuple[int, ...],
            high: int) -> jax.Array:
    """int32 in [0, high) (tiny modulo bias, fine for directions and colour draws)."""
    return (noise(seed, stream, shape) % jnp.uint32(high)).astype(jnp.int32)


def argsort_small(x: jax.Array) -> jax.Array:
    """Stable argsort of a short vector by ranks from an [n, n] comparison: a sort of a few
    elements per env was ~9% of a Meetup step at 4096 envs on XLA:CPU."""
    idx = jnp.arange(x.shape[0])
    xi, xj = x[:, None], x[None, :]
    before = (xj < xi) | ((xj == xi) & (idx[None, :] < idx[:, None]))  # j sorts before i
    rank = before.sum(1)  # rank[i]: element i's place in the sorted order
    return jnp.where(rank[None, :] == idx[:, None], idx[None, :], 0).sum(1).astype(jnp.int32)


def permutation(seed: jax.Array, stream: int, n: int) -> jax.Array:
    """A uniformly drawn permutation of range(n) (n small: agents, landmarks; n * n work)."""
    return argsort_small(noise(seed, stream, (n,)))
