"""Placing a run's seeds on devices: a 1-D mesh over the seed axis (`NamedSharding`), one
compiled program whose seeds XLA partitions across the devices (no pmap)."""

from __future__ import annotations

import math

import jax
from jax.sharding import NamedSharding, PartitionSpec


def seed_devices(num_seeds: int, devices: int | None = None) -> int:
    """How many local devices the seeds are split over: `devices`, or (None) all local
    devices when the seeds divide evenly over them, else the most that do."""
    available = jax.local_device_count()
    if jax.process_count() > 1:
        return _global_devices(num_seeds, devices, available)
    if devices is None:
        return math.gcd(num_seeds, available)
    if not 1 <= devices <= available:
        raise ValueError(f"--devices {devices}: this process has {available} "
                         f"{jax.default_backend()} device(s); use 1..{available}")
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


def seed_sharding(num_devices: int) -> NamedSharding:
    """Leading (seed) axis split over the first `num_devices` local devices (with several
    processes: over every process's devices, process 0's first)."""
    # Auto axes: XLA propagates the split through the vmapped program (Explicit axes would
    # put the sharding in every array's type and reject reshapes across it).
    mesh = jax.make_mesh((num_devices,), ("seed",), devices=_mesh_devices(num_devices),
                         axis_types=(jax.sharding.AxisType.Auto,))
    return NamedSharding(mesh, PartitionSpec("seed"))


def _mesh_devices(num_devices: int) -> list:
    if jax.process_count() > 1:
        return sorted(jax.devices(), key=lambda d: (d.process_index, d.id))
    return jax.local_devices()[:num_devices]
