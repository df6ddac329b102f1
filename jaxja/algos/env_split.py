"""One seed's envs split over devices: data-parallel PPO within a seed.

Every PPO update runs under the named axis "env", of size `TrainConfig.env_devices` = K:
`jax.shard_map` over the mesh's "env" axis binds it, or for K = 1 (an unsplit run) `vmap`
over one shard (`unsplit`), where the collectives are identities. Every device steps its
num_envs / K envs, draws its own actions and minibatches (device 0 with the run's own key, so
that K = 1 draws what an unsplit update draws; device i > 0 with `fold_in` of its index), and
takes every gradient step with the gradients averaged over the K devices (`pmean`), so the
parameters stay the same on all of them; all carry on with device 0's key. Advantages are
normalised per device, within its share of each minibatch (as data-parallel PPO does under
`pmap`). The evaluation, the checkpoints and the seed axis are untouched: outside the update
the state is one global array per leaf.

Why: XLA:CPU runs a program's ops one after another and our updates are many small ops, so
one seed's program keeps about 1.3 of 2 cores busy (`jaxja.run.devices`); K programs on K host
devices run concurrently. On accelerators the same split spreads one seed over K chips.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from jax.sharding import Mesh
from jax.sharding import PartitionSpec as P

from jaxja.algos.learner import FLAG_METRICS, SUMMED_METRICS

ENV_AXIS = "env"
SEED_AXIS = "seed"


def run_mesh(seed_devices: int, env_devices: int = 1, devices: list | None = None) -> Mesh:
    """The mesh (seed, env) over the first seed_devices x env_devices of `devices` (default:
    the local devices); each seed's env devices are neighbours."""
    need = seed_devices * env_devices
    devices = jax.local_devices() if devices is None else devices
    if len(devices) < need:
        raise ValueError(f"{seed_devices} seed device(s) x env_devices={env_devices} need "
                         f"{need} devices; this process has {len(devices)} "
                         f"{jax.default_backend()} device(s)")
    return jax.make_mesh((seed_devices, env_devices), (SEED_AXIS, ENV_AXIS),
                         devices=devices[:need],
                         axis_types=(jax.sharding.AxisType.Auto,) * 2)


def device_key(key: jax.Array) -> jax.Array:
    """This device's key: the update's own on device 0, `fold_in` of the index elsewhere."""
    i = jax.lax.axis_index(ENV_AXIS)
    return jnp.where(i == 0, key, jax.random.fold_in(key, i))


def first_device(x: jax.Array) -> jax.Array:
    """Device 0's `x`, on every device (exact: the others add zeros)."""
    return jax.lax.psum(jnp.where(jax.lax.axis_index(ENV_AXIS) == 0, x, jnp.zeros_like(x)),
                        ENV_AXIS)


def reduce_metrics(metrics: dict[str, jax.Array]) -> dict[str, jax.Array]:
    """One update's metrics over the env devices: sums added, flags and-ed, means averaged."""
    def reduce(name: str, value: jax.Array) -> jax.Array:
        if name in SUMMED_METRICS:
            return jax.lax.psum(value, ENV_AXIS)
        if name in FLAG_METRICS:
            return jax.lax.pmin(value.astype(jnp.int32), ENV_AXIS).astype(bool)
        return jax.lax.pmean(value, ENV_AXIS)

    return {k: reduce(k, v) for k, v in metrics.items()}


def ppo_state_specs(state: Any) -> Any:
    """PartitionSpecs of a PPOState: the env axis split (axis 0 of the env state, the
    observation and the starts; axis 1 of the recurrent carry), the rest replicated."""
    env0 = lambda tree: jax.tree.map(lambda _: P(ENV_AXIS), tree)  # noqa: E731
    return state._replace(params=jax.tree.map(lambda _: P(), state.params),
                          opt_state=jax.tree.map(lambda _: P(), state.opt_state),
                          env_state=env0(state.env_state), obs=env0(state.obs),
                          starts=P(ENV_AXIS),
                          carry=jax.tree.map(lambda _: P(None, ENV_AXIS), state.carry),
                          key=P(), env_steps=P(), updates=P())


def split_envs(update: Callable[[Any, Any], tuple[Any, dict]],
               mesh: Mesh) -> Callable[[Any, Any], tuple[Any, dict]]:
    """`update(state, x) -> (state, metrics)`, written for one device's share of the envs
    (collectives over ENV_AXIS), as a function of the whole state, split over `mesh`'s "env"
    axis; over one env device, `unsplit(update)`."""
    if mesh.shape[ENV_AXIS] == 1:
        # XLA's SPMD partitioner refuses collectives over a manual axis of size 1 beside a
        # sharded seed axis; vmap binds the same axis, its collectives then exact identities.
        return unsplit(update)

    def whole(state: Any, x: Any = None) -> tuple[Any, dict]:
        specs = ppo_state_specs(state)
        # check_vma off: the update's psums and pmeans make the replicated outputs equal on
        # every device, which JAX's varying-axes check cannot see through optax and scans.
        return jax.shard_map(lambda s: update(s, x), mesh=mesh, in_specs=(specs,),
                             out_specs=(specs, P()), axis_names={ENV_AXIS},
                             check_vma=False)(state)

    return whole


def unsplit(f: Callable[..., Any]) -> Callable[..., Any]:
    """`f` (collectives over ENV_AXIS) on all the envs, as one device's share: under `vmap`
    over an "env" axis of size 1."""
    def whole(*args: Any) -> Any:
        out = jax.vmap(f, axis_name=ENV_AXIS)(*jax.tree.map(lambda x: x[None], args))
        return jax.tree.map(lambda x: x[0], out)

    return whole
