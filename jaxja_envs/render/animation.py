"""GIFs and rendered rollouts (host side; the rollout itself is one jitted scan)."""

import functools
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs.render.tiles import render_image
from jaxja_envs.rollout import rollout as rollout_primitive
from jaxja_envs.types import Observation
from jaxja_envs.wrappers import AutoReset


# ----- GIFs ---------------------------------------------------------------------------------------
def write_gif(frames: Sequence[Any], path: str | os.PathLike, fps: float = 4,
              overwrite: bool = False, loop: int = 0) -> Path:
    """Write uint8[H, W, 3] RGB frames as an animated GIF (imageio, Pillow); returns the path.

    Refuses to overwrite an existing file unless overwrite=True, and to create directories.
    Note: Pillow merges consecutive identical frames into one longer frame.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write {path}: directory {path.parent} does not exist")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists; pass overwrite=True (CLI: --overwrite) "
                              "to replace it")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    frames = [np.asarray(f) for f in frames]
    if not frames:
        raise ValueError("write_gif needs at least one frame")
    shape = frames[0].shape
    for i, f in enumerate(frames):
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[-1] != 3 or f.shape != shape:
            raise ValueError(f"frame {i} is {f.dtype}{list(f.shape)}; every frame must be "
                             f"uint8[H, W, 3] of one shape (frame 0: {list(shape)})")
    import imageio.v3 as iio  # only here: rendering needs NumPy alone

    data = iio.imwrite("<bytes>", np.stack(frames), extension=".gif", is_batch=True,
                       duration=1000.0 / fps, loop=loop)
    with open(path, "wb" if overwrite else "xb") as fh:  # "xb": never clobber a racing writer
        fh.write(data)
    return path


# ----- rollouts -----------------------------------------------------------------------------------
class Rollout(NamedTuple):
    """Host (NumPy) arrays of one auto-reset rollout of `steps` steps.

    obs: Observation with a leading axis of steps + 1: obs[0] from reset, obs[t + 1] after step t
        (on a terminal step, the next episode's first observation).
    final_obs: Observation[steps], the observation each step produced before any auto-reset.
    actions: int32[steps, A]; reward: float32[steps, A]; done: bool[steps].
    """

    obs: Observation
    final_obs: Observation
    actions: np.ndarray
    reward: np.ndarray
    done: np.ndarray


def _has_autoreset(env: Any) -> bool:
    while env is not None:
        if isinstance(env, AutoReset):
            return True
        env = env.__dict__.get("env") if hasattr(env, "__dict__") else None
    return False


def random_policy(env: Any) -> Callable[[jax.Array, Observation], jax.Array]:
    """policy(key, obs) -> int32[A]: uniform random actions."""
    shape, n = (env.num_agents,), env.num_actions
    return lambda key, obs: jax.random.randint(key, shape, 0, n, jnp.int32)


def _build_rollout(env: Any, steps: int, policy: Callable | None):
    stepper = env if _has_autoreset(env) else AutoReset(env)
    act = random_policy(env) if policy is None else policy

    def batched(carry, obs, first, key):  # the primitive's batch of one env
        one = jax.tree.map(lambda x: x[0], obs)
        return carry, jnp.asarray(act(key, one), jnp.int32)[None], ()

    def run(key):
        end, traj = rollout_primitive(stepper, batched, key, steps, 1)
        obs = jax.tree.map(lambda t, e: jnp.concatenate([t, e[None]])[:, 0], traj.obs, end.obs)
        final = jax.tree.map(lambda x: x[:, 0], traj.info["final_obs"])
        return obs, (final, traj.actions[:, 0], traj.reward[:, 0], traj.done[:, 0])

    return jax.jit(run)


_cached_rollout = functools.lru_cache(maxsize=32)(_build_rollout)


def rollout(env: Any, key: Any, steps: int, policy: Callable | None = None) -> Rollout:
    """A jitted rollout (one `lax.scan` over `AutoReset(env).step`) as host arrays.

    env: an environment (wrapped in AutoReset here unless it already is). key: a JAX PRNG key
    or an int seed. policy: `policy(key, obs) -> int32[A]`, traceable; default uniform random.
    The compiled program is cached per (env, steps, policy).
    """
    if not isinstance(steps, int | np.integer) or isinstance(steps, bool) or steps < 0:
        raise ValueError(f"steps must be an int >= 0, got {steps!r}")
    if isinstance(key, int | np.integer):
        key = jax.random.key(int(key))
    try:
        fn = _cached_rollout(env, int(steps), policy)
    except TypeError:  # unhashable env or policy: compile without the cache
        fn = _build_rollout(env, int(steps), policy)
    obs, (final_obs, actions, reward, done) = jax.device_get(fn(key))
    obs, final_obs = (jax.tree.map(np.asarray, o) for o in (obs, final_obs))
    return Rollout(obs, final_obs, np.asarray(actions), np.asarray(reward), np.asarray(done))


def render_rollout(ro: Rollout, tile: int = 32, show_final: bool = True) -> list[np.ndarray]:
    """RGB frames of a rollout. With show_final, a terminal step shows its final observation
    before the next episode's first one (so steps + 1 + number of terminal steps frames)."""
    images, finals = ro.obs.image[:, 0], ro.final_obs.image[:, 0]
    frames = [render_image(images[0], tile)]
    for t in range(len(ro.done)):
        if show_final and ro.done[t]:
            frames.append(render_image(finals[t], tile))
        frames.append(render_image(images[t + 1], tile))
    return frames
