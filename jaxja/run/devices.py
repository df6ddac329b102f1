"""Placing a run's seeds on devices: a 1-D mesh over the seed axis (`NamedSharding`), one
compiled program whose seeds XLA partitions across the devices (no pmap)."""

from __future__ import annotations

import math
import os

import jax
from jax.sharding import NamedSharding, PartitionSpec

from jaxja.algos.env_split import run_mesh

MAX_HOST_DEVICES = 8


def backend_started(default: bool) -> bool:
    """Whether a JAX backend has started (after that, flags and device counts are fixed);
    `default` when JAX's private registry of backends moves."""
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge._backends)
    except Exception:
        return default


def host_devices_for(num_seeds: int, devices: int | None = None, env_devices: int = 1) -> int:
    """How many host devices `use_host_devices` asks for: `devices` (or, when None, the
    largest divisor of `num_seeds` that keeps the total within MAX_HOST_DEVICES) seed
    devices, times `env_devices`."""
    env_devices = max(1, env_devices)
    if devices is None:
        devices = max(d for d in range(1, max(1, MAX_HOST_DEVICES // env_devices) + 1)
                      if num_seeds % d == 0)
    return max(1, devices) * env_devices


def use_host_devices(num_seeds: int, devices: int | None = None,
                     env_devices: int = 1) -> int | None:
    """Before JAX starts: split the CPU into as many JAX devices as a run of `num_seeds`
    seeds can use (`host_devices_for`), so that its seeds run concurrently.

    XLA:CPU runs one program's ops one after another, each on the cores it can use; our
    updates are many small ops, so one program keeps about 1.3 of 2 cores busy, and a vmap
    over seeds makes the ops bigger but no faster per seed. Seeds on separate host devices
    run as concurrent programs. Measured on 2 cores (ja, `small`, Meetup 8x8): 1 seed 900
    env-steps/s; 2 seeds vmapped on one device 840 in total, on 2 devices 1,290; 5 seeds
    920 on one device, 1,230 on 5. Returns the count set, or None when nothing was changed:
    an accelerator's run, a host device count already chosen (XLA_FLAGS or
    jax_num_cpu_devices), or JAX already started (then the devices cannot change)."""
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return None
    # if the private check fails, assume JAX started (change nothing)
    if jax.config.jax_num_cpu_devices not in (-1, None) or backend_started(default=True):
        return None
    platforms = jax.config.jax_platforms or os.environ.get("JAX_PLATFORMS", "")
    if platforms and "cpu" not in platforms.split(",")[0]:
        return None
    count = host_devices_for(num_seeds, devices, env_devices)
    if count > 1:
        jax.config.update("jax_num_cpu_devices", count)
    return count


def seed_devices(num_seeds: int, devices: int | None = None, env_devices: int = 1) -> int:
    """How many local devices the seeds are split over: `devices`, or (None) all local
    devices when the seeds divide evenly over them, else the most that do; each of them
    with `env_devices` devices for its envs (`jaxja.algos.env_split`)."""
    have = jax.local_device_count()
    available = have // env_devices
    if env_devices > 1 and jax.process_count() > 1:
        raise ValueError(f"env_devices={env_devices}: splitting a seed's envs is for one "
                         "process; with several processes use env_devices=1")
    if available < 1:
        raise ValueError(f"env_devices={env_devices}: this process has {have} "
                         f"{jax.default_backend()} device(s); use env_devices 1..{have} (on "
                         "CPU `jaxja train` makes the host devices itself)")
    if jax.process_count() > 1:
        return _global_devices(num_seeds, devices, available)
    if devices is None:
        return math.gcd(num_seeds, available)
    if not 1 <= devices <= available:
        per = f" for {env_devices} env devices each" if env_devices > 1 else ""
        raise ValueError(f"--devices {devices}: this process has {have} "
                         f"{jax.default_backend()} device(s){per}; use 1..{available}")
    if num_seeds % devices:
        fits = [d for d in range(1, available + 1) if num_seeds % d == 0]
        raise ValueError(f"{num_seeds} seeds do not divide evenly over {devices} devices: "
                         f"use --seeds a multiple of {devices}, or --devices one of {fits}")
    return devices


def _global_devices(num_seeds: int, devices: int | None, available: int) -> int:
    """Several processes: every process gives all its local devices to one global mesh."""
    if devices not in (None, available):
        raise ValueError(f"--devices {devices}: with several processes every process gives "
                         f"all its {available} local device(s); leave --devices out")
    total, procs = jax.device_count(), jax.process_count()
    if num_seeds % total:
        raise ValueError(f"{num_seeds} seeds do not divide evenly over {procs} processes x "
                         f"{available} device(s): use --seeds a multiple of {total}")
    return total


def seed_sharding(num_devices: int, env_devices: int = 1) -> NamedSharding:
    """Leading (seed) axis split over the first `num_devices` local devices (with several
    processes: over every process's devices, process 0's first), on a (seed, env) mesh whose
    env axis (`env_devices` per seed) the PPO update splits each seed's envs over."""
    # Auto axes: XLA propagates the split through the vmapped program (Explicit axes would
    # put the sharding in every array's type and reject reshapes across it).
    return NamedSharding(run_mesh(num_devices, env_devices, _mesh_devices()),
                         PartitionSpec("seed"))


def _mesh_devices() -> list:
    if jax.process_count() > 1:
        return sorted(jax.devices(), key=lambda d: (d.process_index, d.id))
    return jax.local_devices()
