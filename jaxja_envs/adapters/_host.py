"""What the host-side adapters (PettingZoo, Gymnasium) share: one compiled reset and step per
env configuration, and per-agent views of an observation."""

from __future__ import annotations

import functools
from typing import Any

import jax
import numpy as np

from jaxja_envs.types import Observation


@functools.cache
def compiled(env: Any, compiler_options: tuple[tuple[str, Any], ...] = ()):
    """(reset, step), jitted once per env configuration (envs are frozen dataclasses, so
    every adapter of the same configuration shares them). The key is split inside, so a step
    is one dispatch: reset(key) -> (key, obs, state); step(key, state, actions) ->
    (key, obs, state, reward, done, info)."""
    # (jit's compiler_options keyword is newer than the oldest JAX we support: pass it only
    # when given.)
    jit = functools.partial(jax.jit, compiler_options=dict(compiler_options)) \
        if compiler_options else jax.jit

    def reset(key):
        key, sub = jax.random.split(key)
        obs, state = env.reset(sub)
        return key, obs, state

    def step(key, state, actions):
        key, sub = jax.random.split(key)
        return (key, *env.step(sub, state, actions))

    return jit(reset), jit(step)


def to_numpy(tree: Any) -> Any:
    """Writable NumPy copies of a pytree of device arrays, in one transfer."""
    return jax.tree.map(np.array, jax.device_get(tree))


def agent_obs(obs: Observation, i: int) -> dict[str, np.ndarray]:
    """Agent i's observation (NumPy, agent axis dropped) as a dict of the Observation fields."""
    return {k: np.asarray(v[i]) for k, v in obs._asdict().items()}


def new_key(rng: np.random.Generator) -> jax.Array:
    """A JAX key drawn from a NumPy generator (the adapters' seeding: reset(seed) -> rng)."""
    return jax.random.key(int(rng.integers(0, 2**31 - 1)))


def events(info: dict) -> dict[str, int]:
    return {k: int(v) for k, v in info.get("events", {}).items()}


def render(render_mode: str | None, env: Any, state: Any, tile: int) -> np.ndarray | None:
    """An adapter's `render()`: the frame of `state` with render_mode 'rgb_array'."""
    if render_mode is None:
        import gymnasium  # both adapters' libraries have it

        gymnasium.logger.warn("render() was called without a render_mode; make the env with "
                              "render_mode='rgb_array'")
        return None
    if state is None:
        raise RuntimeError("call reset() before render()")
    from jaxja_envs.render.tiles import render_state

    return render_state(env, state, tile)
