"""Spaces: what `reset` and `step` return and take, as jittable objects (gymnax's interface).

    env = jaxja_envs.make("Meetup")
    space = env.observation_space()      # Dict(image, direction, position, extra), agent axis
    space.contains(obs)                  # jnp bool: shapes and dtypes match, values in bounds
    actions = env.action_space().sample(key)   # int32[num_agents] in 0..6
    space.agent_space()                  # the same without the leading agent axis

`contains` checks shapes and dtypes on the host (they are static) and the bounds with jnp, so
it works under `jit` and `vmap`. The adapters (`jaxja_envs.adapters`) convert these into
Gymnasium's, PettingZoo's and JaxMARL's space objects.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import constants as C


class Space:
    """A set of arrays: `contains(x)`, `sample(key)`, `shape`, `dtype`."""

    shape: tuple[int, ...] = ()
    dtype: Any = None

    def contains(self, x: Any) -> jax.Array:
        raise NotImplementedError

    def sample(self, key: jax.Array) -> Any:
        raise NotImplementedError

    def agent_space(self) -> Space:
        """The space of one agent's part: the leading (agent) axis dropped."""
        raise NotImplementedError

    def _matches(self, x: Any) -> bool:
        dtype = x.dtype if hasattr(x, "dtype") else np.asarray(x).dtype
        return tuple(np.shape(x)) == self.shape and np.dtype(dtype) == np.dtype(self.dtype)


class Box(Space):
    """Arrays of `shape` and `dtype` with low <= x <= high elementwise (bounds broadcast)."""

    def __init__(self, low: Any, high: Any, shape: tuple[int, ...], dtype: Any = jnp.float32):
        self.shape = tuple(int(s) for s in shape)
        self.dtype = np.dtype(dtype)
        bound = np.float64 if np.issubdtype(self.dtype, np.floating) else np.int64
        self.low = np.broadcast_to(np.asarray(low, bound), self.shape).copy()
        self.high = np.broadcast_to(np.asarray(high, bound), self.shape).copy()
        if (self.low > self.high).any():
            raise ValueError(f"Box: low > high somewhere (low {self.low}, high {self.high})")

    def contains(self, x: Any) -> jax.Array:
        if not self._matches(x):
            return jnp.bool_(False)
        x = jnp.asarray(x)
        return jnp.all((x >= self.low.astype(self.dtype)) & (x <= self.high.astype(self.dtype)))

    def sample(self, key: jax.Array) -> jax.Array:
        if np.issubdtype(self.dtype, np.floating):
            low = np.maximum(self.low, -1e6)
            high = np.minimum(self.high, 1e6)
            x = jax.random.uniform(key, self.shape, jnp.float32, low, high)
            return jnp.clip(x, low, high).astype(self.dtype)  # uniform may round up to high
        span = self.high - self.low + 1
        if span.size and span.max() >= 2**31:
            x = jax.random.randint(key, self.shape, self.low, self.high + 1, jnp.int32)
            return x.astype(self.dtype)
        # One draw of bits and a modulo: randint with per-element bounds costs seconds to
        # compile for an image (the modulo's bias is below 2**-20 for these small spans).
        bits = jax.random.bits(key, self.shape, jnp.uint32)
        x = self.low + (bits % span.astype(np.uint32)).astype(jnp.int32)
        return x.astype(self.dtype)

    def agent_space(self) -> Box:
        return Box(self.low[0], self.high[0], self.shape[1:], self.dtype)

    def __repr__(self) -> str:
        def bound(b):
            return b.flat[0].item() if b.size and (b == b.flat[0]).all() else "array"
        return (f"Box(low={bound(self.low)}, high={bound(self.high)}, shape={self.shape}, "
                f"dtype={self.dtype.name})")


class Discrete(Space):
    """Integers 0 <= x < n, of `shape` (e.g. (num_agents,) for the joint action)."""

    def __init__(self, n: int, shape: tuple[int, ...] = (), dtype: Any = jnp.int32):
        self.n = int(n)
        self.shape = tuple(int(s) for s in shape)
        self.dtype = np.dtype(dtype)

    def contains(self, x: Any) -> jax.Array:
        """Whether `x` has the space's shape, an integer dtype (any width, as `step` takes and
        as Gymnasium's Discrete accepts: NumPy's default int64 included) and values in 0..n-1."""
        dtype = x.dtype if hasattr(x, "dtype") else np.asarray(x).dtype
        if tuple(np.shape(x)) != self.shape or not np.issubdtype(dtype, np.integer):
            return jnp.bool_(False)
        if not isinstance(x, jax.Array):  # host values: compared at their own width
            x = np.asarray(x)
            return jnp.bool_(bool(np.all((x >= 0) & (x < self.n))))
        return jnp.all((x >= 0) & (x < self.n))

    def sample(self, key: jax.Array) -> jax.Array:
        bits = jax.random.bits(key, self.shape, jnp.uint32)
        return (bits % np.uint32(self.n)).astype(self.dtype)

    def agent_space(self) -> Discrete:
        return Discrete(self.n, self.shape[1:], self.dtype)

    def __repr__(self) -> str:
        return f"Discrete({self.n}, shape={self.shape}, dtype={self.dtype.name})"


class Dict(Space):
    """A mapping of named spaces; `contains` takes a mapping or a NamedTuple (an Observation)
    with exactly these fields, `sample` returns a dict."""

    def __init__(self, spaces: Mapping[str, Space]):
        self.spaces = dict(spaces)

    @property
    def shape(self) -> dict[str, tuple[int, ...]]:  # type: ignore[override]
        return {k: s.shape for k, s in self.spaces.items()}

    def _fields(self, x: Any) -> dict[str, Any] | None:
        if hasattr(x, "_asdict"):
            x = x._asdict()
        return dict(x) if isinstance(x, Mapping) else None

    def contains(self, x: Any) -> jax.Array:
        fields = self._fields(x)
        if fields is None or set(fields) != set(self.spaces):
            return jnp.bool_(False)
        ok = jnp.bool_(True)
        for k, space in self.spaces.items():
            ok = ok & space.contains(fields[k])
        return ok

    def sample(self, key: jax.Array) -> dict[str, Any]:
        keys = jax.random.split(key, max(1, len(self.spaces)))
        return {k: s.sample(keys[i]) for i, (k, s) in enumerate(self.spaces.items())}

    def agent_space(self) -> Dict:
        return Dict({k: s.agent_space() for k, s in self.spaces.items()})

    def __getitem__(self, name: str) -> Space:
        return self.spaces[name]

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}: {s!r}" for k, s in self.spaces.items())
        return f"Dict({inner})"


# ----- the environments' spaces ----------------------------------------------------------------
def image_bounds(num_agents: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) int64[3] of an image cell: type 0..10, colour 0..max(5, A - 1) (an agent's
    colour is its index), state 0..3 (doors 0..2, an agent's direction 0..3, boxes show 0)."""
    return (np.zeros(3, np.int64),
            np.array([C.NUM_TYPES - 1, max(C.NUM_COLORS - 1, num_agents - 1), 3], np.int64))


def observation_space(env: Any) -> Dict:
    """The Observation of `env` exactly as reset and step return it (leading agent axis)."""
    A, H, W, k = env.num_agents, env.height, env.width, env.extra_dim
    low, high = image_bounds(A)
    extra_low, extra_high = env.extra_bounds()
    return Dict({
        "image": Box(low, high, (A, H, W, 3), jnp.uint8),
        "direction": Box(0, 3, (A,), jnp.int32),
        "position": Box(0, np.array([W - 1, H - 1]), (A, 2), jnp.int32),
        "extra": Box(extra_low, extra_high, (A, k), jnp.float32),
    })


def action_space(env: Any) -> Discrete:
    """int32[num_agents] in 0..num_actions - 1 (left, right, forward, pickup, drop, toggle,
    done)."""
    return Discrete(env.num_actions, (env.num_agents,), jnp.int32)
